//! A control unit over Zenoh: an agent (one vehicle) or the central unit (the whole team).
//!
//! Step k: wait for the plant's ground truth and measurement(s) of step k and for every agent's modem
//! transmission of step k−1 (an agent silent past the barrier timeout is treated as not having
//! transmitted), feed the transmissions to this unit's copy of the acoustic channel, take the shares that
//! reached this vehicle by k·T_s, step the controller, then transmit on `link/<id>/tx` and publish the
//! command(s). Every agent's copy of the channel sees the same transmissions in the same order, so the
//! distributed run reproduces the in-process one.

use super::messages::{SummaryMsg, TxMsg};
use super::{NetOptions, header};
use crate::config::Resolved;
use crate::links::{LinkLayer, VesselLink};
use crate::runner::SafeLaw;
use crate::runner::UnitDriver;
use anyhow::{Result, anyhow};
use auv_agents::controller::{ControlUnit, MeasuredState, Share};
use auv_agents::fdi::FeedbackFdi;
use auv_bridge::msg::ThrustMsg;
use auv_plant::wire::keys::{self, Key, Role};
use auv_plant::wire::{self, ClockMsg, CommandMsg, MeasurementMsg, SummaryAckMsg, TruthMsg};
use auv_plant::{State, VehicleId};
use std::collections::{BTreeMap, HashMap};
use tokio::time::{Instant, timeout_at};
use zenoh::sample::SampleKind;

/// How long a unit waits for a plant whose liveliness token was withdrawn (a router restart withdraws it
/// too, and gives it back on reconnection).
const PLANT_GRACE: std::time::Duration = std::time::Duration::from_secs(5);

/// Horizontal positions of the team at one step.
type Positions = Vec<(VehicleId, (f64, f64))>;

/// What the unit has buffered for coming steps.
#[derive(Default)]
struct Inbox {
    meas: BTreeMap<u64, HashMap<VehicleId, State>>,
    truth: BTreeMap<u64, Positions>,
    tx: BTreeMap<u64, BTreeMap<VehicleId, Option<Share>>>,
    rejected: u64,
    stop_at: Option<u64>,
}

impl Inbox {
    fn plant_sample(&mut self, team: &wire::TeamId, key: &str, bytes: &[u8], k: u64) {
        match Key::parse(team, key) {
            Ok(Key::Clock) => {
                if let Ok((h, c)) = wire::decode::<ClockMsg>(bytes, team, Some(0))
                    && c.last
                    && h.k < k
                {
                    self.stop_at = Some(h.k);
                }
            }
            Ok(Key::Truth) => match wire::decode::<TruthMsg>(bytes, team, Some(0)) {
                Ok((h, t)) if h.k >= k => {
                    let xy = t
                        .ids
                        .iter()
                        .enumerate()
                        .filter_map(|(i, id)| {
                            VehicleId::new(i64::from(*id)).ok().map(|v| (v, (t.xy[2 * i], t.xy[2 * i + 1])))
                        })
                        .collect();
                    self.truth.insert(h.k, xy);
                }
                Ok(_) => {}
                Err(_) => self.rejected += 1,
            },
            Ok(Key::Measurement(id)) => match wire::decode::<MeasurementMsg>(bytes, team, Some(0)) {
                Ok((h, m)) if h.k >= k => {
                    self.meas.entry(h.k).or_default().insert(id, State::from_column_slice(&m.x));
                }
                Ok(_) => {}
                Err(_) => self.rejected += 1,
            },
            _ => {}
        }
    }

    /// Moves `k` to the newest step after it whose measurements (of every `watched` vehicle) and ground
    /// truth are all here, forgets the steps before it, and returns how many steps were skipped.
    fn catch_up(&mut self, watched: &[VehicleId], k: &mut u64) -> u64 {
        let complete = |step: &u64, m: &HashMap<VehicleId, State>| {
            *step > *k && watched.iter().all(|v| m.contains_key(v)) && self.truth.contains_key(step)
        };
        let Some(newest) = self.meas.iter().rev().find(|(s, m)| complete(s, m)).map(|(s, _)| *s) else {
            return 0;
        };
        let skipped = newest - *k;
        *k = newest;
        self.meas.retain(|s, _| *s >= newest);
        self.truth.retain(|s, _| *s >= newest);
        skipped
    }

    fn tx_sample(&mut self, team: &wire::TeamId, key: &str, bytes: &[u8], k: u64) {
        let Ok(Key::LinkTx(src)) = Key::parse(team, key) else { return };
        match wire::decode::<TxMsg>(bytes, team, Some(src.get())) {
            Ok((h, tx)) if h.k + 1 >= k => {
                self.tx.entry(h.k).or_default().insert(src, tx.share);
            }
            Ok(_) => {}
            Err(_) => self.rejected += 1,
        }
    }
}

/// Runs one unit to the end of the scenario and sends its summary.
pub async fn run_unit(session: &zenoh::Session, r: &Resolved, mut driver: UnitDriver, opts: &NetOptions) -> Result<()> {
    let team = &opts.team;
    let graph = &r.design.graph;
    let ts = r.plant.ts;
    let zerr = |e: zenoh::Error| anyhow!("zenoh: {e}");
    let (role, my_id, watched): (Role, u16, Vec<VehicleId>) = match driver.unit() {
        ControlUnit::Agent(id) => (Role::Agent, id.get(), vec![id]),
        ControlUnit::Central => (Role::Central, 0, r.ids.clone()),
    };
    // Agents of a distributed scheme all transmit every step; the central unit has no modem peers.
    let transmitters: Vec<VehicleId> = match driver.unit() {
        ControlUnit::Agent(_) => r.ids.clone(),
        ControlUnit::Central => Vec::new(),
    };
    let plant_sub = session.declare_subscriber(keys::plant_any(team)).await.map_err(zerr)?;
    let tx_sub = session.declare_subscriber(keys::link_tx_any(team)).await.map_err(zerr)?;
    let _token = session.liveliness().declare_token(keys::alive(team, role, my_id)).await.map_err(zerr)?;
    let mut link = LinkLayer::new(r.link_profile.clone(), &r.ids, r.plant.seed, ts, r.share_schedule)
        .map_err(|e| anyhow!(e))?
        .with_trigger(r.trigger.clone())
        .with_turn_payload(r.share_turn_payload);
    // A central unit on the support vessel talks to the vehicles over the acoustic links too.
    let mut vessel = match driver.unit() {
        ControlUnit::Central => VesselLink::new(
            r.link_profile.clone(),
            &r.ids,
            r.plant.seed,
            ts,
            r.share_schedule,
            r.command_validity_steps,
            r.plant.vehicle.tau_max,
        )
        .map_err(|e| anyhow!(e))?
        .map(|v| SafeLaw::new(r).map(|law| (v, law)))
        .transpose()
        .map_err(|e| anyhow!(e))?,
        ControlUnit::Agent(_) => None,
    };
    let mut inbox = Inbox::default();
    // HIL: fault estimates from the bridges' feedback instead of the emulated FDI.
    let thrust_sub = match opts.hil {
        true => Some(session.declare_subscriber(keys::thrust_any(team)).await.map_err(zerr)?),
        false => None,
    };
    let mut feedback: BTreeMap<VehicleId, FeedbackFdi> = BTreeMap::new();
    if opts.hil {
        driver.disable_emulated_fdi();
        for v in &watched {
            feedback.insert(*v, FeedbackFdi::new(*v, opts.feedback_fdi));
        }
    }
    let started = Instant::now();
    let mut shares: BTreeMap<VehicleId, (u64, Share)> = BTreeMap::new();
    let mut silent = 0u64;

    let mut k = 0u64;
    let mut joined = false;
    let mut skipped = 0u64;
    let plant_alive =
        session.liveliness().declare_subscriber(keys::alive(team, Role::Plant, 0)).history(true).await.map_err(zerr)?;
    let mut plant_gone: Option<Instant> = None;
    // What this unit published for its last step, and when to repeat it while waiting.
    let mut last_sent: Vec<(String, Vec<u8>)> = Vec::new();
    let mut next_resend = Instant::now() + super::RESEND_EVERY;
    while k < r.steps {
        // 1. ground truth and measurements of step k (the plant publishes them only after step k−1's
        //    commands, so no deadline but the startup one: the plant may still be waiting for peers).
        let wait_until = Instant::now() + opts.startup_timeout + opts.barrier_timeout;
        // A unit that fell behind (paused, or slower than a real-time plant) decides the plant's newest step,
        // not the stale ones queued behind it: the plant publishes step k+1 only once step k is over, so in
        // lockstep this never skips anything.
        if joined {
            while let Ok(Some(sample)) = plant_sub.try_recv() {
                inbox.plant_sample(team, sample.key_expr().as_str(), &sample.payload().to_bytes(), k);
            }
            skipped += inbox.catch_up(&watched, &mut k);
        }
        loop {
            if inbox.stop_at.is_some_and(|s| s < k) {
                break;
            }
            let have_meas = inbox.meas.get(&k).is_some_and(|m| watched.iter().all(|v| m.contains_key(v)));
            if have_meas && inbox.truth.contains_key(&k) {
                break;
            }
            let until = match plant_gone {
                Some(t) => wait_until.min(t + PLANT_GRACE),
                None => wait_until,
            };
            let sample = tokio::select! {
                // While waiting, repeat what this unit last sent (see `RESEND_EVERY`).
                _ = tokio::time::sleep_until(next_resend), if !last_sent.is_empty() => {
                    super::resend(session, &last_sent).await?;
                    next_resend = Instant::now() + super::RESEND_EVERY;
                    continue;
                }
                s = timeout_at(until, plant_sub.recv_async()) => match s {
                    Ok(Ok(sample)) => sample,
                    _ if plant_gone.is_some() => {
                        return Err(anyhow!(
                            "{role} {my_id}: the plant left at step {k} (its liveliness token was withdrawn {PLANT_GRACE:?} ago and nothing came since); the run ended without this unit"
                        ));
                    }
                    _ => return Err(anyhow!("{role} {my_id}: nothing from the plant for step {k}; is `auvtb plant` running?")),
                },
                a = plant_alive.recv_async() => {
                    if let Ok(a) = a {
                        plant_gone = match a.kind() {
                            SampleKind::Delete => Some(Instant::now()),
                            SampleKind::Put => None,
                        };
                    }
                    continue;
                }
            };
            inbox.plant_sample(team, sample.key_expr().as_str(), &sample.payload().to_bytes(), k);
            // A unit started (or restarted) mid-run joins at the plant's current step; one whose step-k data
            // were lost (its router was away) moves on to the newest step the plant has published.
            if !joined {
                if let Some(first) = inbox.meas.keys().next().copied()
                    && first > k
                {
                    k = first;
                }
            } else {
                skipped += inbox.catch_up(&watched, &mut k);
            }
        }
        joined = true;
        if inbox.stop_at.is_some_and(|s| s < k) {
            break;
        }
        // 2. every agent's transmission of step k − 1.
        if k > 0 && !transmitters.is_empty() {
            let deadline = Instant::now() + opts.barrier_timeout;
            while !inbox.tx.get(&(k - 1)).is_some_and(|m| transmitters.iter().all(|v| m.contains_key(v))) {
                match timeout_at(deadline.min(next_resend), tx_sub.recv_async()).await {
                    Ok(Ok(sample)) => {
                        inbox.tx_sample(team, sample.key_expr().as_str(), &sample.payload().to_bytes(), k)
                    }
                    Err(_) if Instant::now() < deadline => {
                        super::resend(session, &last_sent).await?;
                        next_resend = Instant::now() + super::RESEND_EVERY;
                    }
                    _ => {
                        silent += 1;
                        if !opts.realtime {
                            let have = inbox.tx.get(&(k - 1));
                            let missing: Vec<String> = transmitters
                                .iter()
                                .filter(|v| !have.is_some_and(|m| m.contains_key(v)))
                                .map(ToString::to_string)
                                .collect();
                            eprintln!(
                                "warning: {role} {my_id}: step {k}: no transmission of step {} from agent(s) {} within {:?}; going on without",
                                k - 1,
                                missing.join(", "),
                                opts.barrier_timeout
                            );
                        }
                        break;
                    }
                }
            }
            let txs = inbox.tx.remove(&(k - 1)).unwrap_or_default();
            for (src, share) in txs {
                if let Some(s) = share {
                    let _ = link.transmit(k - 1, src, s);
                }
            }
            inbox.tx.retain(|step, _| *step + 1 >= k);
        }
        let xy = inbox.truth.remove(&k);
        if let Some(xy) = &xy {
            link.set_positions(k, xy.clone());
        }
        if let ControlUnit::Agent(me) = driver.unit() {
            for a in link.receive(k).into_iter().filter(|a| a.dst == me) {
                if shares.get(&a.src).is_none_or(|(sent, _)| *sent <= a.sent_step) {
                    shares.insert(a.src, (a.sent_step, a.share));
                }
            }
        }
        let meas = inbox.meas.remove(&k).unwrap_or_default();
        let mut measured: Vec<MeasuredState> = watched
            .iter()
            .filter_map(|v| meas.get(v).map(|x| MeasuredState { vehicle: *v, age: 0, state: *x }))
            .collect();
        // The vehicles' safe local law runs on their own measurements (emulated here, beside the vessel's
        // links, as the command validity is).
        let mut safe = Vec::new();
        if let Some((v, law)) = &mut vessel {
            safe = law.commands(k, &measured);
            measured = v.uplink(k, xy.as_deref().unwrap_or(&[]), &measured, r.max_age_steps);
        }
        if let Some(sub) = &thrust_sub {
            let mut estimates = Vec::new();
            while let Ok(Some(sample)) = sub.try_recv() {
                let Ok(Key::Thrust(vid)) = Key::parse(team, sample.key_expr().as_str()) else { continue };
                let Some(fdi) = feedback.get_mut(&vid) else { continue };
                match wire::decode::<ThrustMsg>(&sample.payload().to_bytes(), team, Some(vid.get())) {
                    // Only reports of a healthy, live actuator chain count: zeroed output (no fresh
                    // command) or stale feedback would look like a loss of effectiveness.
                    Ok((_, m)) if m.id == vid.get() && (m.zeroed || m.bus_off || m.health.iter().any(|h| *h != 0)) => {}
                    Ok((_, m)) if m.id == vid.get() => {
                        let t = started.elapsed().as_secs_f64();
                        let cmd = [m.tau_cmd[0], m.tau_cmd[1], m.tau_cmd[2]];
                        if let Some(e) = fdi.observe(t, cmd, [m.tau[0], m.tau[1], m.tau[2]]) {
                            estimates.push(e);
                        }
                    }
                    _ => inbox.rejected += 1,
                }
            }
            if r.scenario.fdi.accommodate {
                for e in estimates {
                    driver.deliver(k, &e);
                }
            }
        }
        let (own, received) = driver.inputs(graph, k, &measured, &shares);
        let out = driver.step(k, &own, &received);
        // 3. transmit, then command. Kept to be repeated while the next step is awaited, with the previous
        // step's transmission: a neighbour that lost it (its session was reconnecting) still needs it for
        // its step k, while this unit already waits for step k + 1.
        let previous_tx =
            last_sent.iter().rev().find(|(key, _)| matches!(Key::parse(team, key), Ok(Key::LinkTx(_)))).cloned();
        last_sent.clear();
        last_sent.extend(previous_tx);
        if let ControlUnit::Agent(id) = driver.unit() {
            let bytes = wire::encode(header(team, id.get(), k, k, ts), &TxMsg { share: out.share });
            last_sent.push((keys::link_tx(team, id), bytes));
        }
        let commands = match &mut vessel {
            Some((v, law)) => {
                v.downlink(k, &out.commands);
                let applied = v.commands_in_effect(k, &safe, r.design.u_star);
                law.applied(&applied);
                applied
            }
            None => out.commands,
        };
        for (id, tau) in commands {
            let msg = CommandMsg { id: id.get(), tau: vec![tau[0], tau[1], tau[2]] };
            let bytes = wire::encode(header(team, my_id, k, k, ts), &msg);
            last_sent.push((keys::command(team, role, id), bytes));
        }
        super::resend(session, &last_sent).await?;
        next_resend = Instant::now() + super::RESEND_EVERY;
        k += 1;
    }
    let links = match driver.unit() {
        ControlUnit::Agent(me) => Some(link.report(Some(me))),
        ControlUnit::Central => vessel.as_ref().map(|(v, _)| v.report()),
    };
    let summary = SummaryMsg {
        stats: driver.stats(),
        silent_steps: silent,
        skipped_steps: skipped,
        rejected: inbox.rejected,
        first_error: driver.first_error.clone(),
        links,
    };
    let bytes = wire::encode(header(team, my_id, r.steps, r.steps, ts), &summary);
    deliver_summary(session, team, role, my_id, bytes, &plant_sub, opts).await
}

/// Sends this unit's summary until the plant acknowledges it (`plant/0/summary_ack` naming this unit),
/// repeating it with a growing interval; fails with a clear error if no acknowledgement comes within
/// [`super::plant_server::summary_timeout`].
async fn deliver_summary(
    session: &zenoh::Session,
    team: &wire::TeamId,
    role: Role,
    id: u16,
    bytes: Vec<u8>,
    plant_sub: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    opts: &NetOptions,
) -> Result<()> {
    let me = SummaryAckMsg::label(role, id);
    let ack_key = keys::summary_ack(team);
    let key = keys::summary(team, role, id);
    let limit = super::plant_server::summary_timeout(opts);
    let deadline = Instant::now() + limit;
    let mut interval = std::time::Duration::from_millis(100);
    loop {
        super::put_lockstep(session, key.clone(), bytes.clone()).await?;
        let resend = (Instant::now() + interval).min(deadline);
        interval = (interval * 2).min(std::time::Duration::from_secs(1));
        loop {
            match timeout_at(resend, plant_sub.recv_async()).await {
                Ok(Ok(sample)) if sample.key_expr().as_str() == ack_key => {
                    if let Ok((_, ack)) = wire::decode::<SummaryAckMsg>(&sample.payload().to_bytes(), team, Some(0))
                        && ack.units.contains(&me)
                    {
                        return Ok(());
                    }
                }
                Ok(Ok(_)) => {}
                Ok(Err(_)) => {
                    return Err(anyhow!(
                        "{role} {id}: the zenoh session closed before the plant acknowledged this unit's summary"
                    ));
                }
                Err(_) => break,
            }
        }
        if Instant::now() >= deadline {
            return Err(anyhow!(
                "{role} {id}: the plant did not acknowledge this unit's summary within {limit:?}: its statistics are missing from the run's metrics.json (is `auvtb plant` still running?)"
            ));
        }
    }
}
