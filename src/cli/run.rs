//! `auvtb run`: a scenario in one process (in lockstep over an in-process Zenoh, or directly), and the
//! results every run writes.

use super::net::{net_options, runtime};
use super::{ScenarioArgs, finish_run};
use anyhow::{Context, Result, anyhow};
use auv_plant::PlantModel;
use auv_testbed::runner;
use auv_testbed::runtime::record::RecordLevel;
use clap::ValueEnum;
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum PlantArg {
    Nonlinear,
    Linear,
}

/// `auvtb run` arguments.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
    /// Plant model, overriding the config's.
    #[arg(long, value_enum)]
    pub plant: Option<PlantArg>,
    /// Output directory (default: results/<scenario>-<scheme>-s<seed>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print metrics.json to stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Run plant and controllers in one loop without Zenoh (tests, benchmarks).
    #[arg(long)]
    pub in_process_direct: bool,
    /// Team id used in every Zenoh key.
    #[arg(long, default_value = "t1")]
    pub team: String,
    /// Hardware in the loop on CAN: every vehicle's bridge and simulated ECUs on this interface (`{id}`
    /// is replaced by the vehicle id, e.g. vcan{id}); runs in real time, the scenario's faults are
    /// injected into the ECUs and found by the feedback FDI.
    #[arg(long, conflicts_with = "in_process_direct")]
    pub hil: Option<String>,
    /// HIL: bridge config (thrusters, curves, safety timing; default: four vectored thrusters).
    #[arg(long, requires = "hil")]
    pub bridge_config: Option<PathBuf>,
    /// HIL: directory for one candump log per vehicle bus.
    #[arg(long, requires = "hil")]
    pub can_log: Option<PathBuf>,
    /// What of the run's Zenoh traffic goes into <out>/run.mcap: off, summary (clock, ground truth,
    /// summaries, Foxglove poses) or full (every message; the default over Zenoh).
    #[arg(long, value_parser = parse_level)]
    pub record: Option<RecordLevel>,
    /// Serve the run live to Foxglove (WebSocket, foxglove.websocket.v1) on ADDR [default 127.0.0.1:8765].
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = LIVE_DEFAULT, value_parser = parse_live, conflicts_with = "in_process_direct")]
    pub live: Option<std::net::SocketAddr>,
    #[command(flatten)]
    pub ros2: super::net::Ros2Args,
}

/// `--record` values.
pub fn parse_level(s: &str) -> Result<RecordLevel, auv_testbed::runtime::record::UnknownLevel> {
    s.parse()
}

/// Where `--live` with no address serves (Foxglove's default for a WebSocket connection).
pub const LIVE_DEFAULT: &str = "127.0.0.1:8765";

/// `--live` values: HOST:PORT (an IP address, or a name such as localhost; port 0 picks a free one).
pub fn parse_live(s: &str) -> Result<std::net::SocketAddr, String> {
    use std::net::ToSocketAddrs;
    if let Ok(a) = s.parse() {
        return Ok(a);
    }
    let why = "give HOST:PORT, e.g. 127.0.0.1:8765";
    match s.to_socket_addrs() {
        Ok(mut addrs) => addrs.next().ok_or_else(|| format!("it names no address: {why}")),
        Err(e) => Err(format!("{e}: {why}")),
    }
}

/// `auvtb run`.
pub fn cmd_run(a: RunArgs) -> Result<bool> {
    let mut sc = a.scenario.load()?;
    if let Some(p) = a.plant {
        sc.plant.model = match p {
            PlantArg::Nonlinear => PlantModel::Nonlinear,
            PlantArg::Linear => PlantModel::Linear,
        };
    }
    let r = a.scenario.resolve_from(sc)?;
    if a.in_process_direct && a.record.is_some_and(|l| l != RecordLevel::Off) {
        return Err(anyhow!("--record: a run without Zenoh (--in-process-direct) has no traffic to record; drop one"));
    }
    if a.in_process_direct && a.ros2.ros2 {
        return Err(anyhow!("--ros2: a run without Zenoh (--in-process-direct) has nothing to publish on; drop one"));
    }
    let level = a.record.unwrap_or(if a.in_process_direct { RecordLevel::Off } else { RecordLevel::Full });
    let mut recording = None;
    let result = if a.in_process_direct {
        runner::run(&r).map_err(|e| anyhow!("{e}"))?
    } else {
        let setup = match &a.hil {
            Some(iface) => {
                if let Some(d) = &a.can_log {
                    std::fs::create_dir_all(d).with_context(|| format!("--can-log {}", d.display()))?;
                }
                Some(auv_testbed::runtime::hil::HilSetup::new(
                    iface,
                    a.bridge_config.as_deref(),
                    None,
                    a.can_log.clone(),
                    r.plant.ts,
                )?)
            }
            None => None,
        };
        // HIL runs on the wall clock; a unit must not wait longer than a tick for a silent neighbour.
        let barrier = if setup.is_some() { r.plant.ts.min(10.0) } else { 10.0 };
        let mut opts = net_options(&a.team, barrier, 30.0, false, setup.is_some())?;
        opts.live = a.live;
        opts.ros2 = a.ros2.options();
        let run =
            runtime()?.block_on(auv_testbed::runtime::net::embedded::run_with(&r, &opts, setup.as_ref(), level))?;
        let mut out = run.out;
        out.network = Some(run.stats);
        out.hil = setup.is_some().then_some(run.hardware);
        recording = run.recording;
        out
    };
    finish_run(&r, &result, a.out, a.json, recording)
}
