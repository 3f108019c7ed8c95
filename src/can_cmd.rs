//! `auvtb bridge` and `auvtb ecu-sim`: the CAN side of a hardware-in-the-loop run (ARCHITECTURE §7).

use anyhow::{Context, Result, anyhow};
use auv_bridge::codec::VescCodec;
use auv_bridge::config::BridgeFile;
use auv_bridge::ecu_sim::{EcuConfig, EcuFault, EcuSim};
use auv_bridge::io::{BridgeConfig, BridgeInput, BridgeReport, CanBus, CandumpLog, run_bridge, run_ecu_sim};
use auv_bridge::msg::ThrustMsg;
use auv_plant::VehicleId;
use auv_plant::wire::{self, CommandMsg, Header, TeamId, keys};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{mpsc, watch};

fn codec(dbc: Option<&Path>) -> Result<Arc<VescCodec>> {
    let c = match dbc {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("--dbc {}", p.display()))?;
            VescCodec::from_dbc(&text).map_err(|e| anyhow!("--dbc {}: {e}", p.display()))?
        }
        None => VescCodec::vesc_default().map_err(|e| anyhow!("built-in DBC: {e}"))?,
    };
    Ok(Arc::new(c))
}

fn bridge_file(path: Option<&Path>) -> Result<BridgeFile> {
    match path {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("--config {}", p.display()))?;
            BridgeFile::parse(&text).map_err(|e| anyhow!("--config {}: {e}", p.display()))
        }
        None => Ok(BridgeFile::default_for(auv_plant::VehicleParams::default().tau_max)),
    }
}

fn log(path: Option<&Path>) -> Result<Option<CandumpLog>> {
    path.map(|p| CandumpLog::create(p).with_context(|| format!("--log {}", p.display()))).transpose()
}

/// Options of `auvtb bridge`.
pub struct BridgeArgs {
    pub vehicle: u16,
    pub iface: String,
    pub dbc: Option<PathBuf>,
    pub config: Option<PathBuf>,
    pub log: Option<PathBuf>,
    pub engaged: bool,
    pub team: String,
    pub zenoh: Option<PathBuf>,
}

/// Subscribes to the vehicle's commands, drives its thrusters on `iface`, publishes achieved thrust and
/// health after every period; Ctrl-C stops it after sending zeros.
pub fn cmd_bridge(a: BridgeArgs, rt: &tokio::runtime::Runtime) -> Result<bool> {
    let id = VehicleId::new(i64::from(a.vehicle)).map_err(|e| anyhow!("--vehicle: {e}"))?;
    let team = TeamId::new(&a.team).map_err(|e| anyhow!("--team: {e}"))?;
    let file = bridge_file(a.config.as_deref())?;
    let codec = codec(a.dbc.as_deref())?;
    let allocation = file.allocation().map_err(|e| anyhow!("{e}"))?;
    let cfg = BridgeConfig {
        curves: file.curve.clone(),
        safety: file.safety,
        period: Duration::from_millis(file.period_ms),
        allocation: Some(allocation),
    };
    let zcfg = auv_testbed::net::role_config(a.zenoh.as_deref())?;
    rt.block_on(async {
        let bus = CanBus::open(&a.iface, log(a.log.as_deref())?)?;
        let session = auv_testbed::net::open(zcfg).await?;
        let zerr = |e: zenoh::Error| anyhow!("zenoh: {e}");
        let sub = session.declare_subscriber(keys::command_any(&team, id)).await.map_err(zerr)?;
        let _token = session.liveliness().declare_token(keys::alive(&team, "bridge", id.get())).await.map_err(zerr)?;
        let (cmd_tx, cmd_rx) = mpsc::channel(64);
        let (rep_tx, mut rep_rx) = watch::channel(BridgeReport::default());
        let bridge = tokio::spawn(run_bridge(bus, codec, cfg, cmd_rx, rep_tx));
        eprintln!("bridge: vehicle {id} on {} ({}); Ctrl-C to stop", a.iface, if a.engaged { "engaged" } else { "NOT engaged: zeros only" });
        let (mut seq, mut last_k, mut last_t, mut rejected) = (0u64, 0u64, 0.0f64, 0u64);
        loop {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => break,
                s = sub.recv_async() => {
                    let Ok(sample) = s else { break };
                    match wire::decode::<CommandMsg>(&sample.payload().to_bytes(), &team, None) {
                        Ok((h, c)) if c.id == id.get() => {
                            (last_k, last_t) = (h.k, h.t);
                            let tau = [c.tau[0], c.tau[1], c.tau[2]];
                            // The header carries simulation time, so freshness is judged from arrival.
                            let input = BridgeInput::Tau { stamp_us: auv_bridge::io::now_us(), engaged: a.engaged, tau };
                            if cmd_tx.send(input).await.is_err() { break; }
                        }
                        _ => rejected += 1,
                    }
                }
                changed = rep_rx.changed() => {
                    if changed.is_err() { break; }
                    let r = rep_rx.borrow_and_update().clone();
                    let msg = ThrustMsg {
                        id: id.get(),
                        tau: r.achieved_tau.map_or(vec![0.0; 3], |t| t.to_vec()),
                        f: r.measured.clone(),
                        health: r.health.iter().map(|h| ThrustMsg::code(*h)).collect(),
                        zeroed: r.zeroed.is_some(),
                        bus_off: r.bus_off,
                    };
                    seq += 1;
                    let h = Header { v: 0, team: team.clone(), src: id.get(), seq, k: last_k, t: last_t };
                    session.put(keys::thrust(&team, id), wire::encode(h, &msg)).await.map_err(zerr)?;
                }
            }
        }
        drop(cmd_tx);
        let last = bridge.await.map_err(|e| anyhow!("bridge task: {e}"))??;
        eprintln!(
            "bridge: stopped (zeros sent); commands accepted {}, dropped {}, rejected {rejected}; decode {:?}; error frames {}",
            last.commands_accepted, last.commands_dropped, last.decode, last.error_frames
        );
        let _ = session.close().await;
        Ok(true)
    })
}

/// Parses `--fault NODE=SPEC` (SPEC: loe:0.4, stuck:50, dead).
pub fn parse_fault(s: &str) -> Result<(u8, EcuFault)> {
    let (n, f) = s.split_once('=').ok_or_else(|| anyhow!("--fault {s:?}: expected NODE=SPEC, e.g. 3=loe:0.4"))?;
    let node: u8 = n.parse().map_err(|_| anyhow!("--fault {s:?}: node must be 0..=255"))?;
    Ok((node, f.parse().map_err(|e| anyhow!("--fault: {e}"))?))
}

/// Runs simulated ECUs for `nodes` (taken from the bridge config's curves) on `iface` until Ctrl-C.
pub fn cmd_ecu_sim(
    iface: &str,
    nodes: &[u8],
    faults: &[String],
    config: Option<&Path>,
    dbc: Option<&Path>,
    log_path: Option<&Path>,
    rt: &tokio::runtime::Runtime,
) -> Result<bool> {
    let file = bridge_file(config)?;
    let codec = codec(dbc)?;
    let faults: Vec<(u8, EcuFault)> = faults.iter().map(|f| parse_fault(f)).collect::<Result<_>>()?;
    let mut ecus = Vec::new();
    for n in nodes {
        let curve = file
            .curve
            .iter()
            .find(|c| c.node == *n)
            .cloned()
            .ok_or_else(|| anyhow!("--nodes: node {n} has no [[curve]] in the bridge config"))?;
        let mut e = EcuSim::new(EcuConfig::new(curve));
        if let Some((_, f)) = faults.iter().find(|(fnode, _)| fnode == n) {
            e.set_fault(*f);
        }
        ecus.push(e);
    }
    if let Some((n, _)) = faults.iter().find(|(n, _)| !nodes.contains(n)) {
        return Err(anyhow!("--fault: node {n} is not in --nodes"));
    }
    rt.block_on(async {
        let bus = CanBus::open(iface, log(log_path)?)?;
        let (ctl_tx, ctl_rx) = mpsc::channel(4);
        let (snap_tx, _snap_rx) = watch::channel(Vec::new());
        let task = tokio::spawn(run_ecu_sim(bus, codec, ecus, Duration::from_millis(20), ctl_rx, snap_tx));
        eprintln!("ecu-sim: nodes {nodes:?} on {iface}; Ctrl-C to stop");
        tokio::signal::ctrl_c().await.map_err(|e| anyhow!("{e}"))?;
        drop(ctl_tx);
        let snaps = task.await.map_err(|e| anyhow!("ecu-sim task: {e}"))??;
        for s in snaps {
            eprintln!("ecu-sim: node {} commands {} watchdog trips {}", s.node, s.commands, s.watchdog_trips);
        }
        Ok(true)
    })
}
