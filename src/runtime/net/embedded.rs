//! The embedded default: an in-process Zenoh router on a free loopback port, the plant server, the
//! acoustic channel and every control unit as tasks, each over its own real Zenoh session — one command, no external daemon.

use super::plant_server::{NetStats, serve};
use super::unit::run_unit;
use super::{NetOptions, apply_defaults, open};
use crate::config::Resolved;
use crate::runner::{RunOutput, UnitDriver};
use crate::runtime::record::RecordLevel;
use anyhow::{Result, anyhow};

fn free_port() -> Result<u16> {
    let l = std::net::TcpListener::bind("127.0.0.1:0").map_err(|e| anyhow!("no free loopback port: {e}"))?;
    Ok(l.local_addr().map_err(|e| anyhow!("{e}"))?.port())
}

fn config(mode: &str, endpoint: &str) -> Result<zenoh::Config> {
    let mut c = zenoh::Config::default();
    let set =
        |c: &mut zenoh::Config, k: &str, v: &str| c.insert_json5(k, v).map_err(|e| anyhow!("zenoh config {k}: {e}"));
    set(&mut c, "mode", &format!("\"{mode}\""))?;
    if mode == "router" {
        set(&mut c, "listen/endpoints", &format!("[\"{endpoint}\"]"))?;
    } else {
        set(&mut c, "connect/endpoints", &format!("[\"{endpoint}\"]"))?;
    }
    apply_defaults(&mut c)?;
    Ok(c)
}

/// Runs the scenario over Zenoh inside this process.
pub async fn run(r: &Resolved, opts: &NetOptions) -> Result<(RunOutput, NetStats)> {
    run_with(r, opts, None, RecordLevel::Off).await.map(|e| (e.out, e.stats))
}

/// What an embedded run gives back.
pub struct EmbeddedRun {
    /// The plant's output.
    pub out: RunOutput,
    /// The plant's network statistics.
    pub stats: NetStats,
    /// HIL: every vehicle's hardware report.
    pub hardware: Vec<crate::runtime::hil::HilVehicleReport>,
    /// The MCAP recording of the run's traffic (unless the level is off).
    pub recording: Option<Vec<u8>>,
}

/// As [`run`]; with `hil`, also every vehicle's bridge and simulated ECUs on its CAN interface (the
/// scenario's faults injected into the ECUs), and `opts.hil` should be set so that plant and units use the
/// hardware's feedback. `record` chooses what of the traffic the plant's session records
/// ([`crate::runtime::record`]).
pub async fn run_with(
    r: &Resolved,
    opts: &NetOptions,
    hil: Option<&crate::runtime::hil::HilSetup>,
    record: RecordLevel,
) -> Result<EmbeddedRun> {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let mut router_cfg = config("router", &endpoint)?;
    if let Some(ros) = opts.ros2.as_ref().and_then(|o| o.router_listen.as_ref()) {
        // ROS 2 nodes connect to the run's router (rmw_zenoh: tcp/localhost:7447 by default).
        router_cfg
            .insert_json5("listen/endpoints", &format!("[\"{endpoint}\", \"{ros}\"]"))
            .map_err(|e| anyhow!("--ros2-listen {ros}: {e}"))?;
    }
    let router = open(router_cfg).await.map_err(|e| anyhow!("{e:#} (with --ros2: is --ros2-listen's port free?)"))?;
    // The plant's session first, with the recorder on it: it is subscribed before any unit exists.
    let plant_session = open(config("client", &endpoint)?).await?;
    let recorder = crate::runtime::record::live::start_in_memory(&plant_session, r, &opts.team, record).await?;
    let live_view = crate::runtime::live_view::server::start_if(&plant_session, r, &opts.team, opts.live).await?;
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let mut hardware = Vec::new();
    if let Some(setup) = hil {
        for id in &r.ids {
            let iface = setup.iface_of(*id);
            if !std::path::Path::new("/sys/class/net").join(&iface).exists() {
                return Err(anyhow!(
                    "HIL: CAN interface {iface} (vehicle {id}) does not exist: create it \
                     (`ip link add dev {iface} type vcan && ip link set {iface} up`) or name others with --hil"
                ));
            }
        }
        let setup = std::sync::Arc::new(setup.clone());
        let faults = crate::runtime::hil::ecu_faults(&r.faults)?;
        for (i, id) in r.ids.iter().enumerate() {
            let session = open(config("client", &endpoint)?).await?;
            let mine: Vec<_> = faults.iter().filter(|(v, _, _)| *v == i).map(|(_, t, f)| (*t, *f)).collect();
            let task = tokio::spawn(crate::runtime::hil::vehicle_hardware(
                session,
                opts.team.clone(),
                *id,
                setup.clone(),
                mine,
                stop_rx.clone(),
            ));
            hardware.push(task);
        }
    }
    let mut opts = opts.clone();
    opts.link_events |= record == RecordLevel::Full || opts.live.is_some();
    let opts = &opts;
    let units: Vec<UnitDriver> =
        r.scheme.build(&r.design).map_err(|e| anyhow!("{e}"))?.into_iter().map(|c| UnitDriver::new(c, r)).collect();
    let mut tasks = Vec::new();
    if r.has_channel() {
        let session = open(config("client", &endpoint)?).await?;
        let (r2, o2) = (r.clone(), opts.clone());
        tasks.push(tokio::spawn(async move {
            let out = super::channel::run_channel(&session, &r2, &o2).await.map_err(|e| anyhow!("channel: {e}"));
            let _ = session.close().await;
            out
        }));
    }
    for driver in units {
        let session = open(config("client", &endpoint)?).await?;
        let (r2, o2) = (r.clone(), opts.clone());
        tasks.push(tokio::spawn(async move {
            let out = run_unit(&session, &r2, driver, &o2).await;
            let _ = session.close().await;
            out
        }));
    }
    let served = serve(&plant_session, r, opts).await;
    for t in tasks {
        match t.await {
            Ok(Ok(())) => {}
            Ok(Err(e)) => tracing_note(&format!("unit: {e}")),
            Err(e) => tracing_note(&format!("unit task: {e}")),
        }
    }
    let _ = stop_tx.send(true);
    let mut reports = Vec::new();
    for t in hardware {
        match t.await {
            Ok(Ok(rep)) => reports.push(rep),
            Ok(Err(e)) => tracing_note(&format!("hardware: {e:#}")),
            Err(e) => tracing_note(&format!("hardware task: {e}")),
        }
    }
    let recording = match recorder {
        Some(live) => live.finish_in_memory().await,
        None => None,
    };
    if let Some(view) = live_view {
        view.finish().await;
    }
    let _ = plant_session.close().await;
    let _ = router.close().await;
    let (out, stats) = served?;
    if hil.is_some() && reports.len() != r.ids.len() {
        return Err(anyhow!(
            "HIL: {} of {} vehicles' hardware failed (see the warnings)",
            r.ids.len() - reports.len(),
            r.ids.len()
        ));
    }
    Ok(EmbeddedRun { out, stats, hardware: reports, recording })
}

fn tracing_note(msg: &str) {
    eprintln!("warning: {msg}");
}
