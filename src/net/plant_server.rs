//! The plant server: the team's clock in lockstep.
//!
//! It waits until every expected unit is present (liveliness) and agrees on what to run
//! ([`super::digest`]), then for each step k publishes ground
//! truth, every vehicle's measurement and the clock, waits for one command per vehicle (barrier with a
//! timeout: a missing command holds the previous one and is counted), and integrates to k+1. At the end
//! it collects every unit's summary and computes the metrics.

use super::messages::SummaryMsg;
use super::{NetOptions, header};
use crate::config::Resolved;
use crate::runner::{PlantLoop, RunError, RunOutput};
pub use crate::stats::NetStats;
use anyhow::{Result, anyhow};
use auv_agents::controller::ControlUnit;
use auv_agents::stats::UnitStats;
use auv_plant::wire::keys::{self, Key, Role};
use auv_plant::wire::{self, ClockMsg, CommandMsg, MeasurementMsg, SummaryAckMsg, TruthMsg};
use auv_plant::{Input, VehicleId};
use std::collections::{BTreeMap, BTreeSet};
use tokio::time::{Instant, timeout_at};
use zenoh::sample::SampleKind;

/// Which units the plant expects.
pub fn expected_units(r: &Resolved) -> Vec<ControlUnit> {
    if r.scheme.is_centralized() {
        vec![ControlUnit::Central]
    } else {
        r.ids.iter().map(|id| ControlUnit::Agent(*id)).collect()
    }
}

/// Every role the plant waits for and takes a summary from, as (role, id): the control units and, for a
/// distributed scheme, the channel ([`super::channel`]).
pub fn expected_roles(r: &Resolved) -> Vec<(Role, u16)> {
    let mut roles: Vec<(Role, u16)> = expected_units(r).iter().map(alive_key).collect();
    if r.has_channel() {
        roles.push((Role::Channel, 0));
    }
    roles
}

/// The labels of the expected roles as a summary acknowledgement names them (`agent/3`, `central/0`,
/// `channel/0`).
pub fn expected_labels(r: &Resolved) -> Vec<String> {
    expected_roles(r).into_iter().map(|(role, id)| SummaryAckMsg::label(role, id)).collect()
}

fn alive_key(u: &ControlUnit) -> (Role, u16) {
    match u {
        ControlUnit::Agent(id) => (Role::Agent, id.get()),
        ControlUnit::Central => (Role::Central, 0),
    }
}

/// How long the plant stays, after it holds every summary, for the units to take their acknowledgement and
/// leave.
const LINGER: std::time::Duration = std::time::Duration::from_secs(3);

/// Acknowledges the summaries of `units`; stamped with the run's end, step `steps` (as the summaries are),
/// so that a recording's timeline has it after the last step.
async fn acknowledge(
    session: &zenoh::Session,
    team: &wire::TeamId,
    (ts, steps): (f64, u64),
    seq: u64,
    units: &[String],
) -> Result<()> {
    let bytes = wire::encode(header(team, 0, seq, steps, ts), &SummaryAckMsg { units: units.to_vec() });
    super::put_lockstep(session, keys::summary_ack(team), bytes).await
}

/// Serves the scenario to its end and returns the run's output.
pub async fn serve(session: &zenoh::Session, r: &Resolved, opts: &NetOptions) -> Result<(RunOutput, NetStats)> {
    let team = &opts.team;
    let ts = r.plant.ts;
    let zerr = |e: zenoh::Error| anyhow!("zenoh: {e}");
    let _token = session.liveliness().declare_token(keys::alive(team, Role::Plant, 0)).await.map_err(zerr)?;
    let cmd_sub = session.declare_subscriber(keys::commands(team)).await.map_err(zerr)?;
    let sum_sub = session.declare_subscriber(keys::summary_any(team)).await.map_err(zerr)?;
    let alive = session.liveliness().declare_subscriber(keys::alive_any(team)).history(true).await.map_err(zerr)?;
    let thrust_sub = match opts.hil {
        true => Some(session.declare_subscriber(keys::thrust_any(team)).await.map_err(zerr)?),
        false => None,
    };

    // Presence of every expected unit (and, in HIL, every vehicle's bridge).
    let expected = expected_roles(r);
    let mut present: BTreeSet<String> = BTreeSet::new();
    let mut want: BTreeSet<String> = expected.iter().map(|(role, id)| keys::alive(team, *role, *id)).collect();
    if opts.hil {
        want.extend(r.ids.iter().map(|id| keys::alive(team, Role::Bridge, id.get())));
    }
    let start_deadline = Instant::now() + opts.startup_timeout;
    while !want.is_subset(&present) {
        match timeout_at(start_deadline, alive.recv_async()).await {
            Ok(Ok(s)) => {
                let k = s.key_expr().as_str().to_string();
                match s.kind() {
                    SampleKind::Put => present.insert(k),
                    SampleKind::Delete => present.remove(&k),
                };
            }
            _ => {
                let missing: Vec<String> = want
                    .difference(&present)
                    .map(|k| match Key::parse(team, k) {
                        Ok(Key::Alive(role, id)) => format!("{role} {id}"),
                        _ => k.clone(),
                    })
                    .collect();
                return Err(anyhow!(
                    "plant: {} not present after {:?}: start them (e.g. `auvtb agent --id N`, `auvtb channel`, `auvtb bridge --vehicle N`) against the same router",
                    missing.join(", "),
                    opts.startup_timeout
                ));
            }
        }
    }
    // Config agreement: every unit runs what the plant runs, or the run does not start.
    super::digest::check_agreement(
        session,
        team,
        r,
        &expected,
        opts.startup_timeout.min(super::summary::timeout(opts)),
    )
    .await?;

    if opts.realtime || opts.hil {
        // The operator's (and the chaos tests') sign that the wall clock now runs.
        eprintln!("plant: every unit present; real-time run of {} steps at T_s = {} s started", r.steps, r.plant.ts);
    }
    // In HIL the actuators are hardware: the scenario's faults happen there (injected into the ECUs), not
    // in the simulated plant.
    let mut plant_cfg = r.clone();
    if opts.hil {
        plant_cfg.plant.faults.clear();
    }
    let mut plant = PlantLoop::new(&plant_cfg).map_err(|e| anyhow!("{e}"))?;
    let realtime = opts.realtime || opts.hil;
    let mut stats = NetStats::default();
    let n = r.ids.len();
    let index: BTreeMap<VehicleId, usize> = r.ids.iter().enumerate().map(|(i, id)| (*id, i)).collect();
    let mut seq = 0u64;
    let outbox = super::Outbox::new(session);
    // The commands taken for the last steps, by (step, vehicle index): a unit repeats its last commands while
    // it waits, and a repeat of a command already taken is not a late command.
    let mut taken: BTreeMap<(u64, usize), Input> = BTreeMap::new();
    let tick_len = std::time::Duration::from_secs_f64(ts);
    let mut tick = Instant::now();
    while plant.running() {
        let k = plant.step_index();
        let truth = plant.truth();
        let xy: Vec<f64> = truth.iter().flat_map(|x| [x[0], x[1]]).collect();
        let t_msg = TruthMsg { ids: r.ids.iter().map(|v| v.get()).collect(), xy };
        let mut step_msgs: Vec<(String, Vec<u8>)> =
            vec![(keys::truth(team), wire::encode(header(team, 0, seq, k, ts), &t_msg))];
        for m in plant.measurements() {
            let msg = MeasurementMsg { x: m.state.iter().copied().collect() };
            step_msgs.push((keys::measurement(team, m.vehicle), wire::encode(header(team, 0, seq, k, ts), &msg)));
        }
        let last = k + 1 == r.steps;
        step_msgs.push((keys::clock(team), wire::encode(header(team, 0, seq, k, ts), &ClockMsg { last })));
        outbox.resend(&step_msgs).await?;
        seq += 1;
        let mut fresh: Vec<Option<Input>> = vec![None; n];
        let deadline = if realtime { tick + tick_len } else { Instant::now() + opts.barrier_timeout };
        taken.retain(|(step, _), _| step + 2 >= k);
        let mut next_resend = Instant::now() + super::RESEND_EVERY;
        while fresh.iter().any(Option::is_none) {
            let sample = match timeout_at(deadline.min(next_resend), cmd_sub.recv_async()).await {
                Ok(Ok(sample)) => sample,
                Err(_) if Instant::now() < deadline => {
                    outbox.resend(&step_msgs).await?;
                    next_resend = Instant::now() + super::RESEND_EVERY;
                    continue;
                }
                _ => break,
            };
            let key = sample.key_expr().as_str().to_string();
            let (role, vid) = match Key::parse(team, &key) {
                Ok(Key::Command(role, vid)) => (role, vid),
                _ => {
                    stats.rejected += 1;
                    continue;
                }
            };
            let src = if role == Role::Central { 0 } else { vid.get() };
            match wire::decode::<CommandMsg>(&sample.payload().to_bytes(), team, Some(src)) {
                Ok((h, c)) if c.id == vid.get() => {
                    let i = index.get(&vid).copied();
                    let tau = Input::new(c.tau[0], c.tau[1], c.tau[2]);
                    if h.k == k {
                        if let Some(i) = i {
                            fresh[i] = Some(tau);
                            taken.insert((k, i), tau);
                        }
                    } else if h.k < k && !i.is_some_and(|i| taken.get(&(h.k, i)) == Some(&tau)) {
                        stats.late_commands += 1;
                    }
                }
                _ => stats.rejected += 1,
            }
        }
        if !realtime && fresh.iter().any(Option::is_none) {
            let held: Vec<String> =
                fresh.iter().zip(&r.ids).filter(|(f, _)| f.is_none()).map(|(_, id)| id.to_string()).collect();
            eprintln!(
                "warning: plant: step {k}: no command for vehicle(s) {} within {:?}; holding the previous one",
                held.join(", "),
                opts.barrier_timeout
            );
        }
        if realtime {
            for (i, _) in fresh.iter().enumerate().filter(|(_, f)| f.is_none()) {
                stats.deadline_misses += 1;
                let v = u64::from(r.ids[i].get());
                match stats.missed_runs.iter_mut().rev().find(|m| m[0] == v) {
                    Some(run) if run[2] + 1 == k => run[2] = k,
                    _ => stats.missed_runs.push([v, k, k]),
                }
            }
        }
        if let Some(sub) = &thrust_sub {
            // HIL: the thrust actually produced over this tick, the mean of the bridges' reports.
            tokio::time::sleep_until(tick + tick_len).await;
            let mut sum = vec![(Input::zeros(), 0u32); n];
            while let Ok(Some(sample)) = sub.try_recv() {
                let Ok(Key::Thrust(vid)) = Key::parse(team, sample.key_expr().as_str()) else {
                    stats.rejected += 1;
                    continue;
                };
                match wire::decode::<auv_bridge::msg::ThrustMsg>(&sample.payload().to_bytes(), team, Some(vid.get())) {
                    Ok((_, m)) if m.id == vid.get() => {
                        if let Some(i) = index.get(&vid) {
                            sum[*i].0 += Input::new(m.tau[0], m.tau[1], m.tau[2]);
                            sum[*i].1 += 1;
                            stats.thrust_reports += 1;
                        }
                    }
                    _ => stats.rejected += 1,
                }
            }
            for (f, (total, count)) in fresh.iter_mut().zip(sum) {
                *f = (count > 0).then(|| total / f64::from(count));
                stats.thrust_missing += u64::from(count == 0);
            }
        }
        plant.apply(&fresh);
        if realtime {
            tick += tick_len;
            let now = Instant::now();
            if now > tick + tick_len / 10 {
                stats.overruns += 1;
                tick = now;
            } else if now < tick {
                tokio::time::sleep_until(tick).await;
            }
        }
        if !plant.running() && !last {
            // Stopped early (divergence): tell every unit.
            let bytes = wire::encode(header(team, 0, seq, plant.step_index(), ts), &ClockMsg { last: true });
            super::put_lockstep(session, keys::clock(team), bytes).await?;
        }
    }

    // Summaries. Each unit repeats its summary until it sees itself in an acknowledgement, and the plant
    // acknowledges every summary it receives (a repeat included). The plant then stays until every unit has
    // withdrawn its liveliness token (it has its acknowledgement and left) or the linger bound passes, so
    // the last acknowledgement is not lost to a closing session either.
    let mut totals = UnitStats::default();
    let mut first_error = None;
    let mut got: BTreeSet<String> = BTreeSet::new();
    let mut link_parts = Vec::new();
    let labels: BTreeMap<String, (String, u16)> = expected
        .iter()
        .map(|(role, id)| (keys::summary(team, *role, *id), (SummaryAckMsg::label(*role, *id), *id)))
        .collect();
    let collect_for = super::summary::timeout(opts);
    let deadline = Instant::now() + collect_for;
    let mut acked: Vec<String> = Vec::new();
    while got.len() < expected.len() {
        let Ok(Ok(sample)) = timeout_at(deadline, sum_sub.recv_async()).await else { break };
        let key = sample.key_expr().as_str().to_string();
        let Some((label, src)) = labels.get(&key) else {
            stats.rejected += 1;
            continue;
        };
        match wire::decode::<SummaryMsg>(&sample.payload().to_bytes(), team, Some(*src)) {
            Ok((_, s)) => {
                if got.insert(key) {
                    acked.push(label.clone());
                    totals.add(&s.stats);
                    stats.silent_steps += s.silent_steps;
                    stats.skipped_steps += s.skipped_steps;
                    link_parts.extend(s.links);
                    stats.rejected += s.rejected;
                    if first_error.is_none() {
                        first_error = s.first_error;
                    }
                }
                acknowledge(session, team, (ts, r.steps), seq, &acked).await?;
            }
            Err(_) => stats.rejected += 1,
        }
    }
    // Linger: answer repeats until the units have left.
    let linger_until = Instant::now() + LINGER.min(collect_for);
    loop {
        while let Ok(Some(s)) = alive.try_recv() {
            let k = s.key_expr().as_str().to_string();
            match s.kind() {
                SampleKind::Put => present.insert(k),
                SampleKind::Delete => present.remove(&k),
            };
        }
        let units_left = expected.iter().all(|(role, id)| !present.contains(&keys::alive(team, *role, *id)));
        if units_left || Instant::now() >= linger_until {
            break;
        }
        let wait = (Instant::now() + std::time::Duration::from_millis(20)).min(linger_until);
        if let Ok(Ok(sample)) = timeout_at(wait, sum_sub.recv_async()).await
            && got.contains(sample.key_expr().as_str())
        {
            acknowledge(session, team, (ts, r.steps), seq, &acked).await?;
        }
    }
    stats.missing_summary_units =
        labels.iter().filter(|(k, _)| !got.contains(*k)).map(|(_, (l, _))| l.clone()).collect();
    if !stats.missing_summary_units.is_empty() {
        eprintln!(
            "warning: plant: no summary within {collect_for:?} from {}: their statistics are missing from metrics.json \
             (did the unit crash? see its log)",
            stats.missing_summary_units.join(", ")
        );
    }
    stats.missing_summaries = (expected.len() - got.len()) as u64;
    let mut out = plant.finish(r.scheme, totals, first_error).map_err(|e: RunError| anyhow!("{e}"))?;
    out.links = crate::links::LinkReport::merge(link_parts);
    Ok((out, stats))
}
