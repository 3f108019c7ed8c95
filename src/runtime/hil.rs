//! Hardware in the loop (ARCHITECTURE §7): the bridge of one vehicle between its Zenoh commands and its
//! thruster ECUs on CAN (run by `auvtb bridge`, `src/cli/hil.rs`), and the HIL side of an embedded run (a
//! bridge and simulated ECUs per vehicle, the scenario's faults injected into the ECUs).

use anyhow::{Context, Result, anyhow};
use auv_bridge::codec::VescCodec;
use auv_bridge::config::BridgeFile;
use auv_bridge::ecu_sim::{EcuConfig, EcuFault, EcuSim};
use auv_bridge::io::{
    BridgeConfig, BridgeInput, BridgeReport, CanBus, CandumpLog, EcuControl, FrameTap, run_bridge, run_ecu_sim,
};
use auv_bridge::msg::{CanFramesMsg, ThrustMsg};
use auv_plant::VehicleId;
use auv_plant::wire::{self, CommandMsg, Header, TeamId, keys};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{mpsc, watch};

/// The VESC codec: from the DBC at `dbc`, else the built-in one.
pub fn codec(dbc: Option<&Path>) -> Result<Arc<VescCodec>> {
    let c = match dbc {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("--dbc {}", p.display()))?;
            VescCodec::from_dbc(&text).map_err(|e| anyhow!("--dbc {}: {e}", p.display()))?
        }
        None => VescCodec::vesc_default().map_err(|e| anyhow!("built-in DBC: {e}"))?,
    };
    Ok(Arc::new(c))
}

/// The bridge config at `path`, else the default for the thesis's vehicle.
pub fn bridge_file(path: Option<&Path>) -> Result<BridgeFile> {
    match path {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("--config {}", p.display()))?;
            BridgeFile::parse(&text).map_err(|e| anyhow!("--config {}: {e}", p.display()))
        }
        None => Ok(BridgeFile::default_for(auv_plant::VehicleParams::default().tau_max)),
    }
}

/// A candump log at `path`, if one is asked for.
pub fn log(path: Option<&Path>) -> Result<Option<CandumpLog>> {
    path.map(|p| CandumpLog::create(p).with_context(|| format!("--log {}", p.display()))).transpose()
}

/// What a bridge did over its life.
#[derive(Debug, Clone)]
pub struct BridgeOutcome {
    /// The bridge loop's last report.
    pub last: BridgeReport,
    /// Command messages rejected by strict decoding.
    pub rejected: u64,
    /// Thrust messages published.
    pub published: u64,
}

/// How often a bridge publishes the CAN frames its socket saw (`bridge/<id>/can`): one message per 200 ms
/// (ten periods of 20 ms, about 120 frames of the four-thruster layout) rather than one per period, which
/// cost the emulated HIL guest 250 more messages a second for the five vehicles.
pub const CAN_BATCH: Duration = Duration::from_millis(200);

/// The bridge of one vehicle on an open session and bus: subscribes to the vehicle's commands, drives its
/// thrusters, publishes achieved and commanded thrust and health after every period, and the CAN frames its
/// socket saw every [`CAN_BATCH`] (`bridge/<id>/can`), until `stop` turns true (or its sender is dropped);
/// then sends zeros and returns.
#[allow(clippy::too_many_arguments)]
pub async fn bridge_vehicle(
    session: &zenoh::Session,
    team: &TeamId,
    id: VehicleId,
    bus: CanBus,
    codec: Arc<VescCodec>,
    cfg: BridgeConfig,
    engaged: bool,
    mut stop: watch::Receiver<bool>,
) -> Result<BridgeOutcome> {
    let zerr = |e: zenoh::Error| anyhow!("zenoh: {e}");
    let allocation = cfg.allocation.clone();
    let sub = session.declare_subscriber(keys::command_any(team, id)).await.map_err(zerr)?;
    let _token =
        session.liveliness().declare_token(keys::alive(team, keys::Role::Bridge, id.get())).await.map_err(zerr)?;
    let (cmd_tx, cmd_rx) = mpsc::channel(64);
    let (rep_tx, mut rep_rx) = watch::channel(BridgeReport::default());
    let tap = FrameTap::new();
    let iface = bus.iface().to_string();
    let bridge = tokio::spawn(run_bridge(bus.with_tap(tap.clone()), codec, cfg, cmd_rx, rep_tx));
    let (mut seq, mut last_k, mut last_t, mut rejected) = (0u64, 0u64, 0.0f64, 0u64);
    let (mut can_seq, mut can_sent) = (0u64, std::time::Instant::now());
    loop {
        tokio::select! {
            changed = stop.changed() => if changed.is_err() || *stop.borrow() { break },
            s = sub.recv_async() => {
                let Ok(sample) = s else { break };
                match wire::decode::<CommandMsg>(&sample.payload().to_bytes(), team, None) {
                    Ok((h, c)) if c.id == id.get() => {
                        (last_k, last_t) = (h.k, h.t);
                        let tau = [c.tau[0], c.tau[1], c.tau[2]];
                        // The header carries simulation time, so freshness is judged from arrival.
                        let input = BridgeInput::Tau { stamp_us: auv_bridge::io::now_us(), engaged, tau };
                        if cmd_tx.send(input).await.is_err() { break; }
                    }
                    _ => rejected += 1,
                }
            }
            changed = rep_rx.changed() => {
                if changed.is_err() { break; }
                let r = rep_rx.borrow_and_update().clone();
                let tau_cmd = allocation.as_ref().map_or(vec![0.0; 3], |a| a.achieved(&r.commanded).as_slice().to_vec());
                let msg = ThrustMsg {
                    id: id.get(),
                    tau: r.achieved_tau.map_or(vec![0.0; 3], |t| t.to_vec()),
                    tau_cmd,
                    f: r.measured.clone(),
                    health: r.health.iter().map(|h| ThrustMsg::code(*h)).collect(),
                    zeroed: r.zeroed.is_some(),
                    bus_off: r.bus_off,
                };
                seq += 1;
                let h = Header { v: 0, team: team.clone(), src: id.get(), seq, k: last_k, t: last_t };
                session.put(keys::thrust(team, id), wire::encode(h, &msg)).await.map_err(zerr)?;
                // The bus traffic since the last batch, filed at the last command's step (recordings,
                // monitors), every CAN_BATCH: ten bridge periods in one message.
                if can_sent.elapsed() < CAN_BATCH {
                    continue;
                }
                can_sent = std::time::Instant::now();
                if publish_frames(session, team, id, &iface, &tap, (can_seq + 1, last_k, last_t)).await? {
                    can_seq += 1;
                }
            }
        }
    }
    drop(cmd_tx);
    let last = bridge.await.map_err(|e| anyhow!("bridge task: {e}"))??;
    // The zeros sent on the way out, for whoever still records.
    publish_frames(session, team, id, &iface, &tap, (can_seq + 1, last_k, last_t)).await?;
    Ok(BridgeOutcome { last, rejected, published: seq })
}

/// Publishes the frames `tap` holds on `bridge/<id>/can` with the header's (seq, k, t); nothing when it holds
/// none. Returns whether it published.
async fn publish_frames(
    session: &zenoh::Session,
    team: &TeamId,
    id: VehicleId,
    iface: &str,
    tap: &FrameTap,
    (seq, k, t): (u64, u64, f64),
) -> Result<bool> {
    let (frames, lost) = tap.take();
    if frames.is_empty() && lost == 0 {
        return Ok(false);
    }
    let h = Header { v: 0, team: team.clone(), src: id.get(), seq, k, t };
    let msg = CanFramesMsg { id: id.get(), iface: iface.to_string(), frames, lost };
    session.put(keys::can(team, id), wire::encode(h, &msg)).await.map_err(|e| anyhow!("zenoh: {e}"))?;
    Ok(true)
}

/// The bridge configuration of a bridge file (allocation included).
pub fn bridge_config(file: &BridgeFile) -> Result<BridgeConfig> {
    Ok(BridgeConfig {
        curves: file.curve.clone(),
        safety: file.safety,
        period: Duration::from_millis(file.period_ms),
        allocation: Some(file.allocation().map_err(|e| anyhow!("{e}"))?),
    })
}

/// The hardware side of an embedded hardware-in-the-loop run: per vehicle, simulated ECUs and a bridge on
/// the vehicle's CAN interface.
#[derive(Debug, Clone)]
pub struct HilSetup {
    /// Interface name, `{id}` replaced by the vehicle id (`vcan{id}`: one bus per vehicle, as on the
    /// vehicles themselves).
    pub iface: String,
    /// Thrusters, curves and safety timing of every vehicle.
    pub file: BridgeFile,
    /// The CAN codec.
    pub codec: Arc<VescCodec>,
    /// Directory for one candump log per vehicle bus (`<iface>.log`), if any.
    pub log_dir: Option<PathBuf>,
}

impl HilSetup {
    /// From the CLI's options, for a controller that commands every `ts` seconds.
    ///
    /// The bridge's command timeout (`safety.zero_after_ms`, 180 ms by default) is made for command streams
    /// of 50 Hz and more; the thesis's controllers command every T_s = 0.2 s, so a timeout below 2·T_s would
    /// zero the thrusters between two good commands. It is raised to 2·T_s here (and said so on stderr).
    pub fn new(
        iface: &str,
        bridge_config: Option<&Path>,
        dbc: Option<&Path>,
        log_dir: Option<PathBuf>,
        ts: f64,
    ) -> Result<Self> {
        if iface.is_empty() || iface.replace("{id}", "1").len() > 15 {
            return Err(anyhow!("--hil {iface:?}: give an interface name of at most 15 characters, e.g. vcan{{id}}"));
        }
        let mut file = bridge_file(bridge_config)?;
        let min_ms = (2.0 * ts * 1000.0).ceil() as u64;
        if file.safety.zero_after_ms < min_ms {
            eprintln!(
                "note: HIL: commands come every T_s = {ts} s; bridge safety.zero_after_ms raised from {} to {min_ms} ms (2·T_s)",
                file.safety.zero_after_ms
            );
            file.safety.zero_after_ms = min_ms;
        }
        Ok(Self { iface: iface.to_string(), file, codec: codec(dbc)?, log_dir })
    }

    /// The interface of vehicle `id`.
    pub fn iface_of(&self, id: VehicleId) -> String {
        self.iface.replace("{id}", &id.to_string())
    }
}

/// How the scenario's actuator faults are realised in the ECUs: the vectored layout has no thruster of
/// its own per axis, so a fault on any axis of a vehicle becomes the same fault on every thruster of that
/// vehicle (an LOE of 40 % on surge is an LOE of 40 % on all four thrusters, which also weakens sway and
/// yaw); a float is an LOE of 100 %. Lock-in-place and hard-over have no thruster equivalent and are
/// refused. Returns (team index, t_f, fault).
pub fn ecu_faults(faults: &[auv_plant::ActuatorFault]) -> Result<Vec<(usize, f64, EcuFault)>> {
    use auv_plant::FaultKind;
    faults
        .iter()
        .map(|f| match f.kind {
            FaultKind::Loe { loss } => Ok((f.vehicle, f.t_f, EcuFault::Loe(loss))),
            FaultKind::Float => Ok((f.vehicle, f.t_f, EcuFault::Loe(1.0))),
            other => Err(anyhow!(
                "faults: {other:?} on vehicle index {} has no thruster equivalent in a HIL run (use loe or float)",
                f.vehicle
            )),
        })
        .collect()
}

pub use crate::stats::HilVehicleReport;

/// Runs one vehicle's hardware until `stop`: its simulated ECUs and its bridge on their interface, and
/// injects `faults` (t_f, fault) into every ECU when the plant's clock reaches t_f.
pub async fn vehicle_hardware(
    session: zenoh::Session,
    team: TeamId,
    id: VehicleId,
    setup: Arc<HilSetup>,
    faults: Vec<(f64, EcuFault)>,
    stop: watch::Receiver<bool>,
) -> Result<HilVehicleReport> {
    let iface = setup.iface_of(id);
    let log = match &setup.log_dir {
        Some(d) => {
            Some(CandumpLog::create(&d.join(format!("{iface}.log"))).with_context(|| format!("{}", d.display()))?)
        }
        None => None,
    };
    let open = |what: &str| {
        CanBus::open(&iface, log.clone()).with_context(|| format!("{what} of vehicle {id}: CAN interface {iface}"))
    };
    let (ecu_bus, bridge_bus) = (open("ECUs")?, open("bridge")?);
    let nodes: Vec<u8> = setup.file.curve.iter().map(|c| c.node).collect();
    let ecus: Vec<EcuSim> = setup.file.curve.iter().map(|c| EcuSim::new(EcuConfig::new(c.clone()))).collect();
    let (ctl_tx, ctl_rx) = mpsc::channel(16);
    let (snap_tx, _snap_rx) = watch::channel(Vec::new());
    let ecu_task =
        tokio::spawn(run_ecu_sim(ecu_bus, setup.codec.clone(), ecus, Duration::from_millis(20), ctl_rx, snap_tx));

    // Fault injection on the plant's clock.
    let zerr = |e: zenoh::Error| anyhow!("zenoh: {e}");
    let clock = session.declare_subscriber(keys::clock(&team)).await.map_err(zerr)?;
    let mut pending = faults;
    let mut stop_inject = stop.clone();
    let inject_nodes = nodes.clone();
    let team2 = team.clone();
    let injector = tokio::spawn(async move {
        let mut injected = Vec::new();
        while !pending.is_empty() {
            tokio::select! {
                c = stop_inject.changed() => if c.is_err() || *stop_inject.borrow() { break },
                s = clock.recv_async() => {
                    let Ok(s) = s else { break };
                    let Ok((h, _)) = wire::decode::<wire::ClockMsg>(&s.payload().to_bytes(), &team2, Some(0)) else { continue };
                    let (due, rest): (Vec<_>, Vec<_>) = pending.into_iter().partition(|(t_f, _)| h.t + 1e-9 >= *t_f);
                    pending = rest;
                    for (_, fault) in due {
                        for node in &inject_nodes {
                            let _ = ctl_tx.send(EcuControl::SetFault { node: *node, fault }).await;
                        }
                        injected.push(h.t);
                    }
                }
            }
        }
        // Keep the ECUs running until the end of the run.
        while !*stop_inject.borrow() {
            if stop_inject.changed().await.is_err() {
                break;
            }
        }
        drop(ctl_tx);
        injected
    });

    let cfg = bridge_config(&setup.file)?;
    let bridged = bridge_vehicle(&session, &team, id, bridge_bus, setup.codec.clone(), cfg, true, stop).await;
    let injected = injector.await.map_err(|e| anyhow!("fault injector of vehicle {id}: {e}"))?;
    let snaps = ecu_task.await.map_err(|e| anyhow!("ECUs of vehicle {id}: {e}"))??;
    let o = bridged?;
    if let Some(l) = &log {
        l.flush();
    }
    Ok(HilVehicleReport {
        vehicle: id.get(),
        iface,
        commands_accepted: o.last.commands_accepted,
        commands_dropped: o.last.commands_dropped,
        rejected: o.rejected,
        thrust_reports: o.published,
        error_frames: o.last.error_frames,
        decode_rejected: o.last.decode.unknown_id + o.last.decode.wrong_dlc,
        ecu_commands: snaps.iter().map(|s| (s.node, s.commands)).collect(),
        watchdog_trips: snaps.iter().map(|s| s.watchdog_trips).sum(),
        faults_injected_at: injected,
    })
}
