//! `auvtb bridge` and `auvtb ecu-sim`: one vehicle's bridge between Zenoh and its thruster ECUs on CAN,
//! and simulated ECUs on a bus ([`auv_testbed::runtime::hil`] holds what they run).

use anyhow::{Result, anyhow};
use auv_bridge::ecu_sim::{EcuConfig, EcuFault, EcuSim};
use auv_bridge::io::CanBus;
use auv_plant::VehicleId;
use auv_plant::wire::TeamId;
use auv_testbed::runtime::hil;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tokio::sync::{mpsc, watch};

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
    let file = hil::bridge_file(a.config.as_deref())?;
    let codec = hil::codec(a.dbc.as_deref())?;
    let cfg = hil::bridge_config(&file)?;
    let zcfg = auv_testbed::runtime::net::role_config(a.zenoh.as_deref())?;
    rt.block_on(async {
        let bus = CanBus::open(&a.iface, hil::log(a.log.as_deref())?)?;
        let session = auv_testbed::runtime::net::open(zcfg).await?;
        let (stop_tx, stop_rx) = watch::channel(false);
        tokio::spawn(async move {
            let _ = tokio::signal::ctrl_c().await;
            let _ = stop_tx.send(true);
        });
        eprintln!(
            "bridge: vehicle {id} on {} ({}); Ctrl-C to stop",
            a.iface,
            if a.engaged { "engaged" } else { "NOT engaged: zeros only" }
        );
        let o = hil::bridge_vehicle(&session, &team, id, bus, codec, cfg, a.engaged, stop_rx).await?;
        eprintln!(
            "bridge: stopped (zeros sent); commands accepted {}, dropped {}, rejected {}; decode {:?}; error frames {}",
            o.last.commands_accepted, o.last.commands_dropped, o.rejected, o.last.decode, o.last.error_frames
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
    let file = hil::bridge_file(config)?;
    let codec = hil::codec(dbc)?;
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
        let bus = CanBus::open(iface, hil::log(log_path)?)?;
        let (ctl_tx, ctl_rx) = mpsc::channel(4);
        let (snap_tx, _snap_rx) = watch::channel(Vec::new());
        let task =
            tokio::spawn(auv_bridge::io::run_ecu_sim(bus, codec, ecus, Duration::from_millis(20), ctl_rx, snap_tx));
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
