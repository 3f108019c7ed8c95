//! A control unit over Zenoh: an agent (one vehicle) or the central unit (the whole team).
//!
//! Step k: wait for the plant's measurement(s) of step k and, for an agent, the channel's bundle of what
//! reached its vehicle by k·T_s (`link/<id>/rx`, [`super::channel`]); step the controller, then transmit
//! on `link/<id>/tx` and publish the command(s). An agent reads neither ground truth nor other agents'
//! transmissions: what it knows of its neighbours is what the channel delivered, as on a real vehicle.
//! The central unit of a centralized scheme over non-ideal links emulates the vessel's acoustic links
//! itself ([`crate::links::VesselLink`]) and so reads ground truth for their distances.

use super::messages::{FdiMsg, RxMsg, SummaryMsg, TxMsg};
use super::presence::{PLANT_GRACE, PlantWatch};
use super::{NetOptions, Positions, header};
use crate::config::Resolved;
use crate::runner::UnitDriver;
use crate::runner::Vessel;
use anyhow::{Result, anyhow};
use auv_agents::controller::{ControlUnit, MeasuredState, Share};
use auv_agents::fdi::FeedbackFdi;
use auv_bridge::msg::ThrustMsg;
use auv_plant::wire::keys::{self, Key, Role};
use auv_plant::wire::{self, CommandMsg, MeasurementMsg};
use auv_plant::{State, VehicleId};
use std::collections::{BTreeMap, HashMap};
use tokio::time::{Instant, timeout_at};

/// What the unit has buffered for coming steps.
#[derive(Default)]
struct Inbox {
    meas: BTreeMap<u64, HashMap<VehicleId, State>>,
    truth: BTreeMap<u64, Positions>,
    /// The channel's bundles by step: (sender, send step, share).
    rx: BTreeMap<u64, Vec<(VehicleId, u64, Share)>>,
    rejected: u64,
    stop_at: Option<u64>,
}

/// What a step needs besides the measurements of the watched vehicles.
#[derive(Clone, Copy)]
struct Needs {
    /// Ground truth (the central unit's vessel links).
    truth: bool,
    /// The channel's bundle (an agent).
    rx: bool,
}

impl Inbox {
    fn sample(&mut self, team: &wire::TeamId, key: &str, bytes: &[u8], k: u64) {
        match Key::parse(team, key) {
            Ok(key @ (Key::Clock | Key::Truth)) => match super::plant_news(team, &key, bytes, k) {
                super::PlantNews::Stop(step) => self.stop_at = Some(step),
                super::PlantNews::Truth(step, xy) => {
                    self.truth.insert(step, xy);
                }
                super::PlantNews::Nothing => {}
                super::PlantNews::Rejected => self.rejected += 1,
            },
            Ok(Key::Measurement(id)) => match wire::decode::<MeasurementMsg>(bytes, team, Some(0)) {
                Ok((h, m)) if h.k >= k => {
                    self.meas.entry(h.k).or_default().insert(id, State::from_column_slice(&m.x));
                }
                Ok(_) => {}
                Err(_) => self.rejected += 1,
            },
            Ok(Key::LinkRx(_)) => match wire::decode::<RxMsg>(bytes, team, Some(0)) {
                // Any step's: one already merged merges again to the same shares (the newest per sender wins).
                Ok((h, b)) => {
                    let arrivals = b
                        .arrivals
                        .into_iter()
                        .filter_map(|a| VehicleId::new(i64::from(a.src)).ok().map(|v| (v, a.sent_step, a.share)))
                        .collect();
                    self.rx.insert(h.k, arrivals);
                }
                Err(_) => self.rejected += 1,
            },
            _ => {}
        }
    }

    /// Whether step `step` has everything it needs.
    fn complete(&self, step: u64, watched: &[VehicleId], needs: Needs) -> bool {
        self.meas.get(&step).is_some_and(|m| watched.iter().all(|v| m.contains_key(v)))
            && (!needs.truth || self.truth.contains_key(&step))
            && (!needs.rx || self.rx.contains_key(&step))
    }

    /// Moves `k` to the newest step after it that is complete, forgets the measurements and truth of the
    /// steps before it (the channel's bundles stay: their shares are still news), and returns how many
    /// steps were skipped.
    fn catch_up(&mut self, watched: &[VehicleId], needs: Needs, k: &mut u64) -> u64 {
        let Some(newest) = self.meas.keys().rev().find(|s| **s > *k && self.complete(**s, watched, needs)).copied()
        else {
            return 0;
        };
        let skipped = newest - *k;
        *k = newest;
        self.meas.retain(|s, _| *s >= newest);
        self.truth.retain(|s, _| *s >= newest);
        skipped
    }
}

/// Runs one unit to the end of the scenario and sends its summary.
pub async fn run_unit(session: &zenoh::Session, r: &Resolved, driver: UnitDriver, opts: &NetOptions) -> Result<()> {
    run_unit_with_modem(session, r, driver, opts, None).await
}

/// As [`run_unit`]; an agent given a `modem` sends its shares through it and takes its neighbours' shares
/// from it as well as from the channel's bundles ([`super::modem_link`]).
pub async fn run_unit_with_modem(
    session: &zenoh::Session,
    r: &Resolved,
    mut driver: UnitDriver,
    opts: &NetOptions,
    mut modem: Option<super::modem_link::ModemLink>,
) -> Result<()> {
    let team = &opts.team;
    let graph = &r.design.graph;
    let ts = r.plant.ts;
    let zerr = |e: zenoh::Error| anyhow!("zenoh: {e}");
    let (role, my_id, watched): (Role, u16, Vec<VehicleId>) = match driver.unit() {
        ControlUnit::Agent(id) => (Role::Agent, id.get(), vec![id]),
        ControlUnit::Central => (Role::Central, 0, r.ids.clone()),
    };
    // A central unit on the support vessel talks to the vehicles over the acoustic links too.
    let mut vessel = match driver.unit() {
        ControlUnit::Central => Vessel::new(r)?,
        ControlUnit::Agent(_) => None,
    };
    // In lockstep an agent waits for the channel's bundle of its step (determinism). On the wall clock
    // (real time, HIL) it decides on its measurement at once with the shares it has, as a vehicle does:
    // a bundle merges when it comes. Waiting put the channel's extra hop into every command's latency
    // (the HIL run in QEMU: 121 deadline misses, J_x +68 %).
    let on_the_clock = opts.realtime || opts.hil;
    let needs = Needs { truth: vessel.is_some(), rx: matches!(driver.unit(), ControlUnit::Agent(_)) && !on_the_clock };
    // Exactly the keys this unit uses: an agent its own measurement and bundle, never ground truth.
    let mut exprs = vec![keys::clock(team), keys::summary_ack(team)];
    match driver.unit() {
        ControlUnit::Agent(id) => exprs.extend([keys::measurement(team, id), keys::link_rx(team, id)]),
        ControlUnit::Central => exprs.extend(r.ids.iter().map(|id| keys::measurement(team, *id))),
    }
    if needs.truth {
        exprs.push(keys::truth(team));
    }
    let (mut samples, _subs) = super::subscribe_all(session, &exprs).await?;
    let _digest = super::digest::answer(session, team, role, my_id, r).await?;
    let _token = session.liveliness().declare_token(keys::alive(team, role, my_id)).await.map_err(zerr)?;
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

    let mut k = 0u64;
    let mut joined = false;
    let mut skipped = 0u64;
    let mut plant = PlantWatch::new(session, team).await?;
    // What this unit published for its last step, and when to repeat it while waiting.
    let mut last_sent: Vec<(String, Vec<u8>)> = Vec::new();
    let outbox = super::Outbox::new(session);
    let mut fdi_published = 0;
    let mut next_resend = Instant::now() + super::RESEND_EVERY;
    while k < r.steps {
        // 1. measurements (and the channel's bundle) of step k. The plant publishes them only after step
        //    k−1's commands, so no deadline but the startup one: the plant may still be waiting for peers.
        let began = Instant::now();
        // A unit that fell behind (paused, or slower than a real-time plant) decides the plant's newest step,
        // not the stale ones queued behind it: the plant publishes step k+1 only once step k is over, so in
        // lockstep this never skips anything.
        if joined {
            while let Ok(sample) = samples.try_recv() {
                inbox.sample(team, sample.key_expr().as_str(), &sample.payload().to_bytes(), k);
            }
            skipped += inbox.catch_up(&watched, needs, &mut k);
        }
        loop {
            if inbox.stop_at.is_some_and(|s| s < k) || inbox.complete(k, &watched, needs) {
                break;
            }
            let until = plant.presence.deadline(began, joined, opts);
            let sample = tokio::select! {
                // While waiting, repeat what this unit last sent (see `RESEND_EVERY`).
                _ = tokio::time::sleep_until(next_resend), if !last_sent.is_empty() => {
                    outbox.resend(&last_sent).await?;
                    next_resend = Instant::now() + super::RESEND_EVERY;
                    continue;
                }
                s = timeout_at(until, samples.recv()) => match s {
                    Ok(Some(sample)) => sample,
                    _ if plant.presence.gone().is_some() => {
                        return Err(anyhow!(
                            "{role} {my_id}: the plant left at step {k} (its liveliness token was withdrawn {PLANT_GRACE:?} ago and nothing came since); the run ended without this unit"
                        ));
                    }
                    _ => return Err(anyhow!("{role} {my_id}: {}", missing_for(&inbox, k, &watched, needs))),
                },
                open = plant.changed() => {
                    if !open {
                        return Err(anyhow!("{role} {my_id}: the zenoh session closed at step {k}"));
                    }
                    continue;
                }
            };
            inbox.sample(team, sample.key_expr().as_str(), &sample.payload().to_bytes(), k);
            // A unit started (or restarted) mid-run joins at the plant's current step; one whose step-k data
            // were lost (its router was away) moves on to the newest step the plant has published.
            if !joined {
                if let Some(first) = inbox.meas.keys().next().copied()
                    && first > k
                {
                    k = first;
                }
            } else {
                skipped += inbox.catch_up(&watched, needs, &mut k);
            }
        }
        joined = true;
        if inbox.stop_at.is_some_and(|s| s < k) {
            break;
        }
        let xy = inbox.truth.remove(&k);
        // 2. what reached this vehicle by k·T_s (every bundle up to step k, in step order).
        let later = inbox.rx.split_off(&(k + 1));
        for (_, bundle) in std::mem::replace(&mut inbox.rx, later) {
            for (src, sent, share) in bundle {
                if shares.get(&src).is_none_or(|(s, _)| *s <= sent) {
                    shares.insert(src, (sent, share));
                }
            }
        }
        if let Some(m) = &mut modem {
            for (src, sent, share) in m.receive(k) {
                if shares.get(&src).is_none_or(|(s, _)| *s <= sent) {
                    shares.insert(src, (sent, share));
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
        if let Some(v) = &mut vessel {
            measured = v.uplink(k, xy.as_deref().unwrap_or(&[]), &measured);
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
        // Every fault estimate the controller took this step (delivered above, or by the emulated FDI
        // inside the step), once each on `<role>/<id>/fdi`.
        for e in &driver.fdi_events()[fdi_published..] {
            let bytes = wire::encode(header(team, my_id, k, k, ts), &FdiMsg(e.clone()));
            outbox.put(&keys::fdi(team, role, my_id), bytes).await?;
        }
        fdi_published = driver.fdi_events().len();
        // 3. transmit, then command; kept to be repeated while the next step is awaited.
        last_sent.clear();
        if let ControlUnit::Agent(id) = driver.unit() {
            // Over a real modem the share goes on air there; the channel is told this vehicle sent nothing.
            let share = match (&mut modem, out.share) {
                (Some(m), Some(s)) => {
                    m.transmit(k, &s);
                    None
                }
                (_, s) => s,
            };
            let bytes = wire::encode(header(team, id.get(), k, k, ts), &TxMsg { share });
            last_sent.push((keys::link_tx(team, id), bytes));
        }
        let commands = match &mut vessel {
            Some(v) => {
                let applied = v.downlink(k, &out.commands);
                driver.applied(k, &applied);
                applied
            }
            None => out.commands,
        };
        for (id, tau) in commands {
            let msg = CommandMsg { id: id.get(), tau: vec![tau[0], tau[1], tau[2]] };
            let bytes = wire::encode(header(team, my_id, k, k, ts), &msg);
            last_sent.push((keys::command(team, role, id), bytes));
        }
        outbox.resend(&last_sent).await?;
        next_resend = Instant::now() + super::RESEND_EVERY;
        k += 1;
    }
    let summary = SummaryMsg {
        stats: driver.stats(),
        silent_steps: 0,
        skipped_steps: skipped,
        rejected: inbox.rejected,
        first_error: driver.first_error.clone(),
        links: vessel.as_ref().map(|v| v.report()),
    };
    let bytes = wire::encode(header(team, my_id, r.steps, r.steps, ts), &summary);
    if let Some(m) = &mut modem {
        m.receive(r.steps);
        eprintln!("{role} {my_id}: {}", m.report());
    }
    super::summary::deliver(session, team, role, my_id, bytes, &mut samples, opts).await
}

/// Why a unit gave up waiting for step k: what of it never came.
fn missing_for(inbox: &Inbox, k: u64, watched: &[VehicleId], needs: Needs) -> String {
    let have_meas = inbox.meas.get(&k).is_some_and(|m| watched.iter().all(|v| m.contains_key(v)));
    if !have_meas || (needs.truth && !inbox.truth.contains_key(&k)) {
        format!("nothing from the plant for step {k}; is `auvtb plant` running?")
    } else {
        format!("no delivery bundle from the channel for step {k}; is `auvtb channel` running?")
    }
}
