//! The `auvtb` command line, one module per command family. The flags every run shares (scenario,
//! scheme, seed, link profile) are declared once, in [`ScenarioArgs`], and flattened into each command.

#[macro_use]
pub mod stdout;

pub mod design;
pub mod hil;
pub mod link_budget;
pub mod net;
pub mod record;
pub mod report;
pub mod run;
pub mod sweep;
pub mod teams;
pub mod zenoh_config;

use anyhow::{Context, Result, anyhow};
use auv_agents::SchemeKind;
use auv_plant::PlantModel;
use auv_testbed::config::{DEFAULT_SCENARIO, Resolved, Scenario};
use auv_testbed::{output, runner};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "auvtb", version, about = "AUV formation-control and fault-accommodation testbed")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The scenario of a run and what may override it: the flags of `run`, `plant`, `agent` and `central`.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct ScenarioArgs {
    /// Scenario file (default: the embedded thesis chapter-3 scenario, configs/thesis/ch3-nominal.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Scheme, overriding the config's (see `auvtb schemes`).
    #[arg(long)]
    pub scheme: Option<String>,
    /// Seed of every random stream, overriding the config's.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Acoustic link profile, overriding the config's (ideal, evologics-s2c-im, whoi-umodem-fsk, wl-m64, or a
    /// file; every role of a distributed run must use the same).
    #[arg(long)]
    pub links: Option<String>,
}

impl ScenarioArgs {
    /// The scenario file, or the embedded default.
    pub fn load(&self) -> Result<Scenario> {
        load(&self.config)
    }

    /// The scenario with the overrides applied, resolved.
    pub fn resolve(&self) -> Result<Resolved> {
        self.resolve_from(self.load()?)
    }

    /// `sc` (this scenario, possibly edited further) with the overrides applied, resolved.
    pub fn resolve_from(&self, mut sc: Scenario) -> Result<Resolved> {
        if let Some(l) = &self.links {
            sc.links.profile = l.clone();
        }
        if let Some(s) = self.seed {
            sc.scenario.seed = s;
        }
        let kind = match &self.scheme {
            Some(s) => Some(s.parse::<SchemeKind>().map_err(|e| anyhow!("--scheme: {e}"))?),
            None => None,
        };
        let name = self.config.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "embedded default".into());
        let r = sc.resolve(kind).map_err(|e| anyhow!("config {name}: {e}"))?;
        for w in r.warnings() {
            eprintln!("warning: {w}");
        }
        Ok(r)
    }
}

/// Reads `--config`, or the embedded default scenario.
pub fn load(config: &Option<PathBuf>) -> Result<Scenario> {
    match config {
        Some(p) => Scenario::load(p).map_err(|e| anyhow!("config {}: {e}", p.display())),
        None => Scenario::parse(DEFAULT_SCENARIO).map_err(|e| anyhow!("embedded default config: {e}")),
    }
}

/// Writes a run's results and prints its table (or metrics.json); `Ok(false)` if the run stopped early.
pub fn finish_run(
    r: &Resolved,
    result: &runner::RunOutput,
    out: Option<PathBuf>,
    json: bool,
    recording: Option<Vec<u8>>,
) -> Result<bool> {
    let dir = out.unwrap_or_else(|| default_dir(r));
    let mut written = output::write_all(&dir, r, result).with_context(|| format!("writing {}", dir.display()))?;
    if let Some(bytes) = recording {
        let path = dir.join("run.mcap");
        auv_testbed::results::atomic::write_atomic(&path, &bytes)
            .with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
        // The link timeline, from the channel's link events in the recording (distributed schemes only).
        let links = output::write_link_timeline(&dir, r, result, &bytes)
            .with_context(|| format!("writing the link timeline into {}", dir.display()))?;
        written.extend(links);
    }
    if json {
        outln!("{}", output::metrics_json(r, result));
    } else {
        out!("{}", output::metric_table(r, result));
        outln!("results: {} ({} files)", dir.display(), written.len());
    }
    if let Some(e) = &result.failure {
        eprintln!("error: {e} (partial results in {})", dir.display());
        return Ok(false);
    }
    Ok(true)
}

fn default_dir(r: &Resolved) -> PathBuf {
    let model = match r.plant.model {
        PlantModel::Nonlinear => "",
        PlantModel::Linear => "-linear",
    };
    PathBuf::from("results").join(format!("{}-{}{}-s{}", r.scenario.scenario.name, r.scheme, model, r.plant.seed))
}

#[derive(Subcommand)]
pub enum Command {
    /// Run a scenario in-process in lockstep, print the metric table and write results/<run>/.
    Run(run::RunArgs),
    /// Serve the plant (the team's clock) over Zenoh; waits for every unit, then runs the scenario.
    Plant {
        #[command(flatten)]
        net: net::NetArgs,
        /// Output directory (default: results/<scenario>-<scheme>-s<seed>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print metrics.json to stdout instead of the table.
        #[arg(long)]
        json: bool,
        /// What of the traffic the plant records into <out>/run.mcap: off, summary or full.
        #[arg(long, value_parser = run::parse_level, default_value = "full")]
        record: auv_testbed::runtime::record::RecordLevel,
        /// Where the acoustic channel of a distributed scheme runs: `here` (a task of this process, on its
        /// session) or `external` (an `auvtb channel` process of its own).
        #[arg(long, value_enum, default_value = "here")]
        channel: net::ChannelPlace,
        /// Serve the run live to Foxglove (WebSocket, foxglove.websocket.v1) on ADDR [default 127.0.0.1:8765].
        #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = run::LIVE_DEFAULT, value_parser = run::parse_live)]
        live: Option<std::net::SocketAddr>,
        #[command(flatten)]
        ros2: net::Ros2Args,
    },
    /// Run the controller of vehicle N over Zenoh (distributed schemes).
    Agent {
        /// Vehicle id.
        #[arg(long)]
        id: auv_plant::VehicleId,
        /// Send and receive this vehicle's shares through a real acoustic modem instead of the channel role:
        /// evologics://HOST[:PORT] (the S2C AT interface over TCP, port 9200 by default).
        #[arg(long)]
        modem: Option<String>,
        #[command(flatten)]
        net: net::NetArgs,
    },
    /// Run the acoustic channel over Zenoh (distributed schemes): the only role besides the plant that reads
    /// ground truth; it takes every agent's transmission and hands each agent what reached it.
    Channel {
        #[command(flatten)]
        net: net::NetArgs,
        /// Do not publish the per-packet outcomes on link/0/events (deliveries with delay, drops with reason).
        #[arg(long)]
        no_link_events: bool,
    },
    /// Run the central unit over Zenoh (centralized schemes).
    Central {
        #[command(flatten)]
        net: net::NetArgs,
    },
    /// Join a deployment as a subscriber and record its traffic live into an MCAP file (start it before the
    /// plant, with the same scenario flags; it stops when every unit's summary is acknowledged, or on Ctrl-C).
    Record(record::RecordArgs),
    /// Re-publish a recording onto Zenoh in simulation-time order (--speed X), or with --check re-run its
    /// scenario over the embedded Zenoh and compare the two recordings byte for byte.
    Replay(record::ReplayArgs),
    /// Run a Zenoh router (for deployments without zenohd).
    Router {
        /// Endpoint to listen on.
        #[arg(long, default_value = "tcp/127.0.0.1:7447")]
        listen: String,
        /// Zenoh config file (JSON5) for the router instead.
        #[arg(long)]
        zenoh: Option<PathBuf>,
    },
    /// Print the prediction model: A_c, B_c, A, B and the eigenvalues of A at the config's operating point.
    Model {
        /// Scenario file (default: the embedded thesis scenario).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Print JSON (matrices as arrays of rows).
        #[arg(long)]
        json: bool,
    },
    /// Print the gain matrices K and cost matrices P of lqr or a game scheme (as designed at start-up, or
    /// accommodated to effectiveness estimates Γ̂).
    Gains {
        /// Scenario file (default: the embedded thesis scenario).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Scheme (default: the config's).
        #[arg(long)]
        scheme: Option<String>,
        /// Design with an estimate: VEHICLE=G (all three axes) or VEHICLE=GU,GV,GR, each in (0, 1]; repeatable.
        #[arg(long)]
        gamma: Vec<String>,
        /// Design with the estimates the config's FDI delivers (its faults, with the FDI error).
        #[arg(long, conflicts_with = "gamma")]
        estimated: bool,
        /// Print JSON (matrices as arrays of rows).
        #[arg(long)]
        json: bool,
    },
    /// List the available schemes.
    Schemes,
    /// Run the schemes on seeded random teams and check that each keeps the formation (see
    /// agents/FORMATION_NOTES.md): it completes, ends within --final-bound m of its place, and has a J_x
    /// within --ratio× of the best scheme on the team. Exits 1 if any run violates it.
    Teams(teams::TeamsArgs),
    /// Run a grid of experiments in process: the product of --set KEY=V1,V2,… axes, schemes and seeds, in
    /// parallel; writes results.csv (one row per run), sweep.json, plots and index.html. `sweep merge`
    /// joins the directories of --shard K/N runs.
    Sweep(sweep::SweepArgs),
    /// Bridge one vehicle's Zenoh commands to its thruster ECUs on a CAN interface (zeros unless --engaged).
    Bridge {
        /// Vehicle id whose commands are bridged.
        #[arg(long)]
        vehicle: u16,
        /// SocketCAN interface.
        #[arg(long, default_value = "can0")]
        iface: String,
        /// DBC file of the wire format (default: the built-in configs/can/vesc.dbc).
        #[arg(long)]
        dbc: Option<PathBuf>,
        /// Bridge config (thruster layout, curves, safety timing; default: four vectored thrusters, nodes 1-4).
        #[arg(long)]
        config: Option<PathBuf>,
        /// candump-format log of every frame.
        #[arg(long)]
        log: Option<PathBuf>,
        /// The vehicle is engaged: commands drive the thrusters (otherwise zeros are sent).
        #[arg(long)]
        engaged: bool,
        /// Team id used in every Zenoh key.
        #[arg(long, default_value = "t1")]
        team: String,
        /// Zenoh config (JSON5); default $ZENOH_CONFIG, else a client of tcp/127.0.0.1:7447.
        #[arg(long)]
        zenoh: Option<PathBuf>,
    },
    /// Simulated VESC thruster ECUs on a CAN interface (first-order lag, 500 ms watchdog, faults).
    EcuSim {
        /// SocketCAN interface.
        #[arg(long, default_value = "can0")]
        iface: String,
        /// Node ids to simulate (each needs a [[curve]] in the bridge config).
        #[arg(long, value_delimiter = ',', default_value = "1,2,3,4")]
        nodes: Vec<u8>,
        /// Inject a fault: NODE=loe:FRACTION, NODE=stuck:THRUST or NODE=dead (repeatable).
        #[arg(long)]
        fault: Vec<String>,
        /// Bridge config with the nodes' curves (default: as `auvtb bridge`).
        #[arg(long)]
        config: Option<PathBuf>,
        /// DBC file (default: the built-in VESC profile).
        #[arg(long)]
        dbc: Option<PathBuf>,
        /// candump-format log of every frame.
        #[arg(long)]
        log: Option<PathBuf>,
    },
    /// Write Zenoh configs: `auvtb zenoh-config field --vehicles 1-5 --out DIR` writes a team's hardened
    /// field kit (TLS, user/password, an ACL with a user per unit) and a README of which file goes where.
    ZenohConfig {
        #[command(subcommand)]
        what: zenoh_config::ZenohConfigCommand,
    },
    /// The sonar equation of a profile's physical layer per range: TL, NL, SNR, Eb/N0, BER, PER, and the
    /// range where PER = 0.5.
    LinkBudget(link_budget::LinkBudgetArgs),
    /// Reproduce a document's results: `auvtb report thesis` re-runs every thesis table and evaluates its claims.
    Report {
        #[command(subcommand)]
        what: report::ReportCommand,
    },
}

/// Runs one command: `Ok(true)` is success, `Ok(false)` a run that completed with a finding (exit 1).
pub fn dispatch(command: Command) -> Result<bool> {
    match command {
        Command::Run(a) => run::cmd_run(a),
        Command::LinkBudget(a) => link_budget::cmd_link_budget(a),
        Command::Plant { net, out, json, record, channel, live, ros2 } => {
            net::cmd_plant(net, out, json, (record, channel, live), &ros2)
        }
        Command::Record(args) => record::cmd_record(args),
        Command::Replay(args) => record::cmd_replay(args),
        Command::Agent { id, net, modem } => net::cmd_unit(net::Role::Agent(id), net, modem),
        Command::Central { net } => net::cmd_unit(net::Role::Central, net, None),
        Command::Channel { net, no_link_events } => net::cmd_channel(net, !no_link_events),
        Command::Router { listen, zenoh } => net::cmd_router(listen, zenoh),
        Command::Model { config, json } => design::cmd_model(config, json).map(|()| true),
        Command::Gains { config, scheme, gamma, estimated, json } => {
            design::cmd_gains(config, scheme, &gamma, estimated, json).map(|()| true)
        }
        Command::Bridge { vehicle, iface, dbc, config, log, engaged, team, zenoh } => net::runtime().and_then(|rt| {
            hil::cmd_bridge(hil::BridgeArgs { vehicle, iface, dbc, config, log, engaged, team, zenoh }, &rt)
        }),
        Command::EcuSim { iface, nodes, fault, config, dbc, log } => net::runtime().and_then(|rt| {
            hil::cmd_ecu_sim(&iface, &nodes, &fault, config.as_deref(), dbc.as_deref(), log.as_deref(), &rt)
        }),
        Command::Report { what } => report::cmd_report(what),
        Command::ZenohConfig { what } => zenoh_config::cmd_zenoh_config(what),
        Command::Teams(args) => teams::cmd_teams(args),
        Command::Sweep(args) => sweep::cmd_sweep(args),
        Command::Schemes => design::cmd_schemes(),
    }
}
