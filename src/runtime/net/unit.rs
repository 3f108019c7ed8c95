//! A control unit over Zenoh: an agent (one vehicle) or the central unit (the whole team).
//!
//! Step k: wait for the plant's measurement(s) of step k and, for an agent, the channel's bundle of what
//! reached its vehicle by k·T_s (`link/<id>/rx`, [`super::channel`]); step the controller, then transmit
//! on `link/<id>/tx` and publish the command(s). An agent reads neither ground truth nor other agents'
//! transmissions: what it knows of its neighbours is what the channel delivered, as on a real vehicle.
//! The central unit of a centralized scheme over non-ideal links emulates the vessel's acoustic links
//! itself ([`crate::links::VesselLink`]) and so reads ground truth for their distances.

use super::listen::{Heard, PlantInbox, Resender, Silence, listen};
use super::messages::{FdiMsg, RxMsg, SummaryMsg, TxMsg};
use super::presence::{PLANT_GRACE, PlantWatch};
use super::{NetOptions, Samples, header};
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
use tokio::time::Instant;

/// What the unit has buffered for coming steps.
#[derive(Default)]
struct Inbox {
    plant: PlantInbox,
    meas: BTreeMap<u64, HashMap<VehicleId, State>>,
    /// The channel's bundles by step: (sender, send step, share).
    rx: BTreeMap<u64, Vec<(VehicleId, u64, Share)>>,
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
            Ok(key) if self.plant.take(team, &key, bytes, k) => {}
            Ok(Key::Measurement(id)) => match wire::decode::<MeasurementMsg>(bytes, team, Some(0)) {
                Ok((h, m)) if h.k >= k => {
                    self.meas.entry(h.k).or_default().insert(id, State::from_column_slice(&m.x));
                }
                Ok(_) => {}
                Err(_) => self.plant.rejected += 1,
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
                Err(_) => self.plant.rejected += 1,
            },
            _ => {}
        }
    }

    /// Whether step `step` has everything it needs.
    fn complete(&self, step: u64, watched: &[VehicleId], needs: Needs) -> bool {
        self.meas.get(&step).is_some_and(|m| watched.iter().all(|v| m.contains_key(v)))
            && (!needs.truth || self.plant.truth.contains_key(&step))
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
        self.plant.truth.retain(|s, _| *s >= newest);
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
    driver: UnitDriver,
    opts: &NetOptions,
    modem: Option<super::modem_link::ModemLink>,
) -> Result<()> {
    let mut u = Unit::start(session, r, driver, opts, modem).await?;
    let mut k = 0u64;
    while k < r.steps {
        if !u.await_step(&mut k).await? {
            break;
        }
        u.run_step(k).await?;
        k += 1;
    }
    u.finish().await
}

/// One control unit over Zenoh, from its start to its summary.
struct Unit<'a> {
    session: &'a zenoh::Session,
    r: &'a Resolved,
    opts: &'a NetOptions,
    driver: UnitDriver,
    modem: Option<super::modem_link::ModemLink>,
    role: Role,
    my_id: u16,
    /// The vehicles whose measurements this unit takes: an agent its own, the central unit all.
    watched: Vec<VehicleId>,
    /// A central unit on the support vessel talks to the vehicles over the acoustic links too.
    vessel: Option<Vessel>,
    needs: Needs,
    samples: Samples,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    _digest: zenoh::query::Queryable<()>,
    _token: zenoh::liveliness::LivelinessToken,
    inbox: Inbox,
    /// HIL: the bridges' thrust reports and the feedback FDI of each watched vehicle.
    hil: Option<(Sub, BTreeMap<VehicleId, FeedbackFdi>)>,
    started: Instant,
    /// The freshest share of each neighbour: sender → (send step, share).
    shares: BTreeMap<VehicleId, (u64, Share)>,
    /// Whether the run's first step came (a unit started mid-run joins at the plant's step).
    joined: bool,
    skipped: u64,
    plant: PlantWatch,
    /// What this unit published for its last step, repeated while it waits.
    resender: Resender,
    fdi_published: usize,
}

/// A subscriber of the unit's own (the HIL thrust reports).
type Sub = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

impl<'a> Unit<'a> {
    /// Subscribes to exactly the keys the unit uses, answers the config agreement and declares itself.
    async fn start(
        session: &'a zenoh::Session,
        r: &'a Resolved,
        mut driver: UnitDriver,
        opts: &'a NetOptions,
        modem: Option<super::modem_link::ModemLink>,
    ) -> Result<Self> {
        let team = &opts.team;
        let zerr = |e: zenoh::Error| anyhow!("zenoh: {e}");
        let (role, my_id, watched): (Role, u16, Vec<VehicleId>) = match driver.unit() {
            ControlUnit::Agent(id) => (Role::Agent, id.get(), vec![id]),
            ControlUnit::Central => (Role::Central, 0, r.ids.clone()),
        };
        let vessel = match driver.unit() {
            ControlUnit::Central => Vessel::new(r)?,
            ControlUnit::Agent(_) => None,
        };
        // In lockstep an agent waits for the channel's bundle of its step (determinism). On the wall clock
        // (real time, HIL) it decides on its measurement at once with the shares it has, as a vehicle does:
        // a bundle merges when it comes. Waiting put the channel's extra hop into every command's latency
        // (the HIL run in QEMU: 121 deadline misses, J_x +68 %).
        let on_the_clock = opts.realtime || opts.hil;
        let needs =
            Needs { truth: vessel.is_some(), rx: matches!(driver.unit(), ControlUnit::Agent(_)) && !on_the_clock };
        // Exactly the keys this unit uses: an agent its own measurement and bundle, never ground truth.
        let mut exprs = vec![keys::clock(team), keys::summary_ack(team)];
        match driver.unit() {
            ControlUnit::Agent(id) => exprs.extend([keys::measurement(team, id), keys::link_rx(team, id)]),
            ControlUnit::Central => exprs.extend(r.ids.iter().map(|id| keys::measurement(team, *id))),
        }
        if needs.truth {
            exprs.push(keys::truth(team));
        }
        let (samples, subs) = super::subscribe_all(session, &exprs).await?;
        let digest = super::digest::answer(session, team, role, my_id, r).await?;
        let token = session.liveliness().declare_token(keys::alive(team, role, my_id)).await.map_err(zerr)?;
        // HIL: fault estimates from the bridges' feedback instead of the emulated FDI.
        let hil = if opts.hil {
            driver.disable_emulated_fdi();
            let sub = session.declare_subscriber(keys::thrust_any(team)).await.map_err(zerr)?;
            Some((sub, watched.iter().map(|v| (*v, FeedbackFdi::new(*v, opts.feedback_fdi))).collect()))
        } else {
            None
        };
        Ok(Self {
            session,
            r,
            opts,
            driver,
            modem,
            role,
            my_id,
            watched,
            vessel,
            needs,
            samples,
            _subs: subs,
            _digest: digest,
            _token: token,
            inbox: Inbox::default(),
            hil,
            started: Instant::now(),
            shares: BTreeMap::new(),
            joined: false,
            skipped: 0,
            plant: PlantWatch::new(session, team).await?,
            resender: Resender::new(session),
            fdi_published: 0,
        })
    }

    fn take(&mut self, sample: &zenoh::sample::Sample, k: u64) {
        self.inbox.sample(&self.opts.team, sample.key_expr().as_str(), &sample.payload().to_bytes(), k);
    }

    /// 1. The measurements (and the channel's bundle) of step k. The plant publishes them only after step
    ///    k−1's commands, so no deadline but the startup one: the plant may still be waiting for peers. A
    ///    unit that fell behind (paused, or slower than a real-time plant) moves `k` on to the plant's newest
    ///    step. `false` when the run ended before step k.
    async fn await_step(&mut self, k: &mut u64) -> Result<bool> {
        let (role, my_id) = (self.role, self.my_id);
        let began = Instant::now();
        // Decide the plant's newest step, not the stale ones queued behind it: the plant publishes step k+1
        // only once step k is over, so in lockstep this never skips anything.
        if self.joined {
            while let Ok(sample) = self.samples.try_recv() {
                self.take(&sample, *k);
            }
            self.skipped += self.inbox.catch_up(&self.watched, self.needs, k);
        }
        while !(self.inbox.plant.stopped_before(*k) || self.inbox.complete(*k, &self.watched, self.needs)) {
            let until = self.plant.presence.deadline(began, self.joined, self.opts);
            let sample = match listen(&mut self.samples, &mut self.plant, until, &mut self.resender).await? {
                Ok(Heard::Sample(sample)) => sample,
                Ok(Heard::Resent | Heard::PlantChanged) => continue,
                Err(Silence::Closed) => return Err(anyhow!("{role} {my_id}: the zenoh session closed at step {k}")),
                Err(Silence::PlantLeft) => {
                    return Err(anyhow!(
                        "{role} {my_id}: the plant left at step {k} (its liveliness token was withdrawn {PLANT_GRACE:?} ago and nothing came since); the run ended without this unit"
                    ));
                }
                Err(Silence::TimedOut) => {
                    return Err(anyhow!("{role} {my_id}: {}", missing_for(&self.inbox, *k, &self.watched, self.needs)));
                }
            };
            self.take(&sample, *k);
            // A unit started (or restarted) mid-run joins at the plant's current step; one whose step-k data
            // were lost (its router was away) moves on to the newest step the plant has published.
            if !self.joined {
                if let Some(first) = self.inbox.meas.keys().next().copied()
                    && first > *k
                {
                    *k = first;
                }
            } else {
                self.skipped += self.inbox.catch_up(&self.watched, self.needs, k);
            }
        }
        self.joined = true;
        Ok(!self.inbox.plant.stopped_before(*k))
    }

    /// 2. What reached this vehicle by k·T_s: every bundle up to step k in step order, and the modem's.
    fn gather_shares(&mut self, k: u64) {
        let later = self.inbox.rx.split_off(&(k + 1));
        let bundled = std::mem::replace(&mut self.inbox.rx, later).into_values().flatten();
        let heard: Vec<_> = match &mut self.modem {
            Some(m) => bundled.chain(m.receive(k)).collect(),
            None => bundled.collect(),
        };
        for (src, sent, share) in heard {
            if self.shares.get(&src).is_none_or(|(s, _)| *s <= sent) {
                self.shares.insert(src, (sent, share));
            }
        }
    }

    /// HIL: the feedback FDI's estimates from the thrust the bridges report (only reports of a healthy, live
    /// actuator chain count: zeroed output or stale feedback would look like a loss of effectiveness),
    /// delivered to the controller when the scenario accommodates.
    fn feedback_estimates(&mut self, k: u64) {
        let Some((sub, feedback)) = &mut self.hil else { return };
        let team = &self.opts.team;
        let mut estimates = Vec::new();
        while let Ok(Some(sample)) = sub.try_recv() {
            let Ok(Key::Thrust(vid)) = Key::parse(team, sample.key_expr().as_str()) else { continue };
            let Some(fdi) = feedback.get_mut(&vid) else { continue };
            match wire::decode::<ThrustMsg>(&sample.payload().to_bytes(), team, Some(vid.get())) {
                Ok((_, m)) if m.id == vid.get() && (m.zeroed || m.bus_off || m.health.iter().any(|h| *h != 0)) => {}
                Ok((_, m)) if m.id == vid.get() => {
                    let t = self.started.elapsed().as_secs_f64();
                    let cmd = [m.tau_cmd[0], m.tau_cmd[1], m.tau_cmd[2]];
                    if let Some(e) = fdi.observe(t, cmd, [m.tau[0], m.tau[1], m.tau[2]]) {
                        estimates.push(e);
                    }
                }
                _ => self.inbox.plant.rejected += 1,
            }
        }
        if self.r.scenario.fdi.accommodate {
            for e in estimates {
                self.driver.deliver(k, &e);
            }
        }
    }

    /// Step k once its data are in: the shares, the measurements (through the vessel's links for a central
    /// unit), the controller's step, its fault estimates, then 3. transmit and command.
    async fn run_step(&mut self, k: u64) -> Result<()> {
        let (team, ts, my_id, role) = (&self.opts.team, self.r.plant.ts, self.my_id, self.role);
        let xy = self.inbox.plant.truth.remove(&k);
        self.gather_shares(k);
        let meas = self.inbox.meas.remove(&k).unwrap_or_default();
        let mut measured: Vec<MeasuredState> = self
            .watched
            .iter()
            .filter_map(|v| meas.get(v).map(|x| MeasuredState { vehicle: *v, age: 0, state: *x }))
            .collect();
        // The vehicles' safe local law runs on their own measurements (emulated here, beside the vessel's
        // links, as the command validity is).
        if let Some(v) = &mut self.vessel {
            measured = v.uplink(k, xy.as_deref().unwrap_or(&[]), &measured);
        }
        self.feedback_estimates(k);
        let (own, received) = self.driver.inputs(&self.r.design.graph, k, &measured, &self.shares);
        let out = self.driver.step(k, &own, &received);
        // Every fault estimate the controller took this step (delivered above, or by the emulated FDI
        // inside the step), once each on `<role>/<id>/fdi`.
        for e in &self.driver.fdi_events()[self.fdi_published..] {
            let bytes = wire::encode(header(team, my_id, k, k, ts), &FdiMsg(e.clone()));
            self.resender.outbox().put(&keys::fdi(team, role, my_id), bytes).await?;
        }
        self.fdi_published = self.driver.fdi_events().len();
        // 3. transmit, then command; kept to be repeated while the next step is awaited.
        let mut sent = Vec::new();
        if let ControlUnit::Agent(id) = self.driver.unit() {
            // Over a real modem the share goes on air there; the channel is told this vehicle sent nothing.
            let share = match (&mut self.modem, out.share) {
                (Some(m), Some(s)) => {
                    m.transmit(k, &s);
                    None
                }
                (_, s) => s,
            };
            let bytes = wire::encode(header(team, id.get(), k, k, ts), &TxMsg { share });
            sent.push((keys::link_tx(team, id), bytes));
        }
        let commands = match &mut self.vessel {
            Some(v) => {
                let applied = v.downlink(k, &out.commands);
                self.driver.applied(k, &applied);
                applied
            }
            None => out.commands,
        };
        for (id, tau) in commands {
            let msg = CommandMsg { id: id.get(), tau: vec![tau[0], tau[1], tau[2]] };
            sent.push((keys::command(team, role, id), wire::encode(header(team, my_id, k, k, ts), &msg)));
        }
        self.resender.send(sent).await
    }

    /// The unit's summary, delivered until the plant acknowledges it.
    async fn finish(mut self) -> Result<()> {
        let (team, r, role, my_id) = (&self.opts.team, self.r, self.role, self.my_id);
        let summary = SummaryMsg {
            stats: self.driver.stats(),
            silent_steps: 0,
            skipped_steps: self.skipped,
            rejected: self.inbox.plant.rejected,
            first_error: self.driver.first_error.clone(),
            links: self.vessel.as_ref().map(|v| v.report()),
        };
        let bytes = wire::encode(header(team, my_id, r.steps, r.steps, r.plant.ts), &summary);
        if let Some(m) = &mut self.modem {
            m.receive(r.steps);
            eprintln!("{role} {my_id}: {}", m.report());
        }
        super::summary::deliver(self.session, team, role, my_id, bytes, &mut self.samples, self.opts).await
    }
}

/// Why a unit gave up waiting for step k: what of it never came.
fn missing_for(inbox: &Inbox, k: u64, watched: &[VehicleId], needs: Needs) -> String {
    let have_meas = inbox.meas.get(&k).is_some_and(|m| watched.iter().all(|v| m.contains_key(v)));
    if !have_meas || (needs.truth && !inbox.plant.truth.contains_key(&k)) {
        format!("nothing from the plant for step {k}; is `auvtb plant` running?")
    } else {
        format!("no delivery bundle from the channel for step {k}; is `auvtb channel` running?")
    }
}
