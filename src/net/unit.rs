//! A control unit over Zenoh: an agent (one vehicle) or the central unit (the whole team).
//!
//! Step k: wait for the measurement(s) of step k and for every neighbour's transmission of step k−1 (a
//! neighbour that has not transmitted within the barrier timeout counts as absent for that step), step the
//! controller, then transmit the share on `link/<id>/tx` and publish the command(s).

use super::messages::{SummaryMsg, TxMsg};
use super::{NetOptions, header};
use crate::config::Resolved;
use crate::runner::UnitDriver;
use anyhow::{Result, anyhow};
use auv_agents::controller::{ControlUnit, MeasuredState, Share};
use auv_plant::wire::{self, ClockMsg, CommandMsg, MeasurementMsg, keys};
use auv_plant::{State, VehicleId};
use std::collections::{BTreeMap, HashMap};
use tokio::time::{Instant, timeout_at};

/// Runs one unit to the end of the scenario and sends its summary.
pub async fn run_unit(session: &zenoh::Session, r: &Resolved, mut driver: UnitDriver, opts: &NetOptions) -> Result<()> {
    let team = &opts.team;
    let graph = &r.design.graph;
    let ts = r.plant.ts;
    let zerr = |e: zenoh::Error| anyhow!("zenoh: {e}");
    let (role, my_id, watched): (&str, u16, Vec<VehicleId>) = match driver.unit() {
        ControlUnit::Agent(id) => ("agent", id.get(), vec![id]),
        ControlUnit::Central => ("central", 0, r.ids.clone()),
    };
    let neighbours: Vec<VehicleId> = match driver.unit() {
        ControlUnit::Agent(id) => graph
            .index_of(id)
            .map(|i| graph.neighbours(i).into_iter().map(|j| graph.ids()[j]).collect())
            .unwrap_or_default(),
        ControlUnit::Central => Vec::new(),
    };
    let meas_sub = session.declare_subscriber(format!("auvtb/{team}/plant/**")).await.map_err(zerr)?;
    let tx_sub = session.declare_subscriber(keys::link_tx_any(team)).await.map_err(zerr)?;
    let _token = session.liveliness().declare_token(keys::alive(team, role, my_id)).await.map_err(zerr)?;

    let mut pending_meas: BTreeMap<u64, HashMap<VehicleId, State>> = BTreeMap::new();
    let mut pending_tx: BTreeMap<u64, HashMap<VehicleId, Option<Share>>> = BTreeMap::new();
    let mut shares: BTreeMap<VehicleId, (u64, Share)> = BTreeMap::new();
    let mut rejected = 0u64;
    let mut absent = 0u64;
    let mut seq = 0u64;

    let mut stopped_at = None;
    'steps: for k in 0..r.steps {
        let deadline = Instant::now() + opts.barrier_timeout;
        // 1. measurements of step k.
        loop {
            if pending_meas.get(&k).is_some_and(|m| watched.iter().all(|v| m.contains_key(v))) {
                break;
            }
            let Ok(Ok(sample)) =
                timeout_at(deadline.max(Instant::now()) + opts.startup_timeout, meas_sub.recv_async()).await
            else {
                return Err(anyhow!(
                    "{role} {my_id}: no measurement for step {k} from the plant; is `auvtb plant` running?"
                ));
            };
            let key = sample.key_expr().as_str().to_string();
            if key.ends_with("/clock") {
                // The plant stops early (divergence) by announcing its last step.
                if let Ok((h, c)) = wire::decode::<ClockMsg>(&sample.payload().to_bytes(), team, Some(0))
                    && c.last
                    && h.k <= k
                {
                    stopped_at = Some(h.k);
                    break 'steps;
                }
                continue;
            }
            if !key.ends_with("/measurement") {
                continue;
            }
            let id = key.split('/').nth(3).and_then(|s| s.parse::<VehicleId>().ok());
            let Some(id) = id.filter(|v| watched.contains(v)) else { continue };
            match wire::decode::<MeasurementMsg>(&sample.payload().to_bytes(), team, Some(0)) {
                Ok((h, m)) if h.k >= k => {
                    let x = State::from_column_slice(&m.x);
                    pending_meas.entry(h.k).or_default().insert(id, x);
                }
                Ok(_) => {}
                Err(_) => rejected += 1,
            }
        }
        // 2. neighbours' transmissions of step k − 1.
        if k > 0 && !neighbours.is_empty() {
            loop {
                if pending_tx.get(&(k - 1)).is_some_and(|m| neighbours.iter().all(|v| m.contains_key(v))) {
                    break;
                }
                match timeout_at(deadline, tx_sub.recv_async()).await {
                    Ok(Ok(sample)) => {
                        let key = sample.key_expr().as_str().to_string();
                        let Some(src) = key.split('/').nth(3).and_then(|s| s.parse::<VehicleId>().ok()) else {
                            continue;
                        };
                        if !neighbours.contains(&src) {
                            continue;
                        }
                        match wire::decode::<TxMsg>(&sample.payload().to_bytes(), team, Some(src.get())) {
                            Ok((h, tx)) if h.k + 1 >= k => {
                                pending_tx.entry(h.k).or_default().insert(src, tx.share);
                            }
                            Ok(_) => {}
                            Err(_) => rejected += 1,
                        }
                    }
                    _ => {
                        let got = pending_tx.get(&(k - 1)).map(|m| m.len()).unwrap_or(0);
                        absent += (neighbours.len() - got.min(neighbours.len())) as u64;
                        break;
                    }
                }
            }
            if let Some(txs) = pending_tx.remove(&(k - 1)) {
                for (src, share) in txs {
                    if let Some(s) = share {
                        shares.insert(src, (k - 1, s));
                    }
                }
            }
            pending_tx.retain(|step, _| *step + 1 >= k);
        }
        let meas = pending_meas.remove(&k).unwrap_or_default();
        let measured: Vec<MeasuredState> = watched
            .iter()
            .filter_map(|v| meas.get(v).map(|x| MeasuredState { vehicle: *v, age: 0, state: *x }))
            .collect();
        let (own, received) = driver.inputs(graph, k, &measured, &shares);
        let out = driver.step(k, &own, &received);
        // 3. transmit, then command.
        if let ControlUnit::Agent(id) = driver.unit() {
            let bytes = wire::encode(header(team, id.get(), seq, k, ts), &TxMsg { share: out.share });
            session.put(keys::link_tx(team, id), bytes).await.map_err(zerr)?;
        }
        for (id, tau) in out.commands {
            let msg = CommandMsg { id: id.get(), tau: vec![tau[0], tau[1], tau[2]] };
            let bytes = wire::encode(header(team, my_id, seq, k, ts), &msg);
            session.put(keys::command(team, role, id), bytes).await.map_err(zerr)?;
        }
        seq += 1;
    }
    let _ = stopped_at;
    let t = &driver.totals;
    let summary = SummaryMsg {
        solve_times: t.solve_times.clone(),
        fallbacks: t.fallbacks,
        failed_steps: t.failed_steps,
        messages_offered: t.messages_offered,
        fdi_deliveries: t.fdi_deliveries,
        riccati_iterations: t.riccati_iterations as u64,
        predicted_spectral_radius: t.predicted_spectral_radius,
        absent_neighbours: absent,
        rejected,
        first_error: driver.first_error.clone(),
    };
    let bytes = wire::encode(header(team, my_id, seq, r.steps, ts), &summary);
    session.put(format!("auvtb/{team}/{role}/{my_id}/summary"), bytes).await.map_err(zerr)?;
    Ok(())
}
