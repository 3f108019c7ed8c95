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

/// A subscriber of the plant (commands, summaries, liveliness, thrust reports).
type Sub = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// What the plant listens to for the whole run.
struct Subscriptions {
    commands: Sub,
    summaries: Sub,
    alive: Sub,
    /// HIL: the bridges' reports of the thrust produced.
    thrust: Option<Sub>,
}

/// Serves the scenario to its end and returns the run's output: presence and agreement, the steps, the
/// summaries.
pub async fn serve(session: &zenoh::Session, r: &Resolved, opts: &NetOptions) -> Result<(RunOutput, NetStats)> {
    let team = &opts.team;
    let zerr = |e: zenoh::Error| anyhow!("zenoh: {e}");
    let _token = session.liveliness().declare_token(keys::alive(team, Role::Plant, 0)).await.map_err(zerr)?;
    let subs = Subscriptions {
        commands: session.declare_subscriber(keys::commands(team)).await.map_err(zerr)?,
        summaries: session.declare_subscriber(keys::summary_any(team)).await.map_err(zerr)?,
        alive: session.liveliness().declare_subscriber(keys::alive_any(team)).history(true).await.map_err(zerr)?,
        thrust: match opts.hil {
            true => Some(session.declare_subscriber(keys::thrust_any(team)).await.map_err(zerr)?),
            false => None,
        },
    };
    let ros2 = match &opts.ros2 {
        Some(o) => Some(super::ros2::Ros2Bridge::start(session, team, &r.ids, r.plant.ts, o).await?),
        None => None,
    };
    let expected = expected_roles(r);
    let mut present = await_units(r, opts, &expected, &subs.alive).await?;
    if let Some(b) = &ros2 {
        b.await_controllers(Instant::now() + opts.startup_timeout).await?;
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
    let mut steps = Steps {
        session,
        r,
        opts,
        subs: &subs,
        plant: PlantLoop::new(&plant_cfg).map_err(|e| anyhow!("{e}"))?,
        stats: NetStats::default(),
        index: r.ids.iter().enumerate().map(|(i, id)| (*id, i)).collect(),
        seq: 0,
        outbox: super::Outbox::new(session),
        taken: BTreeMap::new(),
        ros2,
        sources: Vec::new(),
        commanded: vec![r.design.u_star; r.ids.len()],
    };
    steps.run().await?;
    let summaries = steps.collect_summaries(&expected, &mut present).await?;
    let Steps { plant, mut stats, ros2, .. } = steps;
    stats.ros2 = ros2.map(|b| b.stats);
    let mut out =
        plant.finish(r.scheme, summaries.totals, summaries.first_error).map_err(|e: RunError| anyhow!("{e}"))?;
    out.links = crate::links::LinkReport::merge(summaries.link_parts);
    Ok((out, stats))
}

/// Waits until every expected unit (and, in HIL, every vehicle's bridge) has declared its liveliness;
/// returns the tokens present.
async fn await_units(
    r: &Resolved,
    opts: &NetOptions,
    expected: &[(Role, u16)],
    alive: &Sub,
) -> Result<BTreeSet<String>> {
    let team = &opts.team;
    let mut present: BTreeSet<String> = BTreeSet::new();
    let mut want: BTreeSet<String> = expected.iter().map(|(role, id)| keys::alive(team, *role, *id)).collect();
    if opts.hil {
        want.extend(r.ids.iter().map(|id| keys::alive(team, Role::Bridge, id.get())));
    }
    let start_deadline = Instant::now() + opts.startup_timeout;
    while !want.is_subset(&present) {
        match timeout_at(start_deadline, alive.recv_async()).await {
            Ok(Ok(s)) => track_presence(&mut present, &s),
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
    Ok(present)
}

/// A liveliness sample: a token declared or withdrawn.
fn track_presence(present: &mut BTreeSet<String>, s: &zenoh::sample::Sample) {
    let k = s.key_expr().as_str().to_string();
    match s.kind() {
        SampleKind::Put => present.insert(k),
        SampleKind::Delete => present.remove(&k),
    };
}

/// The plant's half of the lockstep loop over Zenoh.
struct Steps<'a> {
    session: &'a zenoh::Session,
    r: &'a Resolved,
    opts: &'a NetOptions,
    subs: &'a Subscriptions,
    plant: PlantLoop,
    stats: NetStats,
    index: BTreeMap<VehicleId, usize>,
    seq: u64,
    outbox: super::Outbox,
    /// The commands taken for the last steps, by (step, vehicle index): a unit repeats its last commands
    /// while it waits, and a repeat of a command already taken is not a late command.
    taken: BTreeMap<(u64, usize), Input>,
    /// `--ros2`: the plant's ROS 2 node (topics out, external controllers' commands in).
    ros2: Option<super::ros2::Ros2Bridge>,
    /// Where each vehicle's command of the step came from (`--ros2` diagnostics).
    sources: Vec<super::ros2::CommandSource>,
    /// The command each vehicle's unit (or external controller) gave last, held where none came.
    commanded: Vec<Input>,
}

impl Steps<'_> {
    fn realtime(&self) -> bool {
        self.opts.realtime || self.opts.hil
    }

    /// Every step: publish, take the commands (or the thrust produced, in HIL), integrate, keep the pace.
    async fn run(&mut self) -> Result<()> {
        let (team, ts) = (&self.opts.team, self.r.plant.ts);
        let tick_len = std::time::Duration::from_secs_f64(ts);
        let mut tick = Instant::now();
        while self.plant.running() {
            let k = self.plant.step_index();
            let last = k + 1 == self.r.steps;
            let step_msgs = self.step_messages(k, last);
            self.outbox.resend(&step_msgs).await?;
            if let Some(b) = &mut self.ros2 {
                let measured: Vec<auv_plant::State> = self.plant.measurements().iter().map(|m| m.state).collect();
                let reference = self.plant.reference();
                b.publish_state(k as f64 * ts, self.plant.truth(), &measured, &reference).await?;
            }
            self.seq += 1;
            let deadline = if self.realtime() { tick + tick_len } else { Instant::now() + self.opts.barrier_timeout };
            let mut fresh = self.take_commands(k, deadline, &step_msgs).await?;
            self.count_missing(k, &fresh);
            for (c, f) in self.commanded.iter_mut().zip(&fresh) {
                if let Some(u) = f {
                    *c = *u;
                }
            }
            if self.subs.thrust.is_some() {
                // HIL: the thrust actually produced over this tick, the mean of the bridges' reports.
                tokio::time::sleep_until(tick + tick_len).await;
                self.thrust_produced(&mut fresh);
            }
            self.plant.apply(&fresh);
            if let Some(b) = &mut self.ros2 {
                let sources = std::mem::take(&mut self.sources);
                // In HIL the plant ran on the thrust produced; the units' commands are what was asked.
                let achieved = self.subs.thrust.is_some().then(|| self.plant.held());
                let commands = (&self.commanded[..], achieved);
                b.publish_commands(k as f64 * ts, commands, &self.r.plant.faults, &sources).await?;
            }
            if self.realtime() {
                tick += tick_len;
                let now = Instant::now();
                if now > tick + tick_len / 10 {
                    self.stats.overruns += 1;
                    tick = now;
                } else if now < tick {
                    tokio::time::sleep_until(tick).await;
                }
            }
            if !self.plant.running() && !last {
                // Stopped early (divergence): tell every unit.
                let bytes =
                    wire::encode(header(team, 0, self.seq, self.plant.step_index(), ts), &ClockMsg { last: true });
                super::put_lockstep(self.session, keys::clock(team), bytes).await?;
            }
        }
        Ok(())
    }

    /// Step k's ground truth, every vehicle's measurement and the clock.
    fn step_messages(&self, k: u64, last: bool) -> Vec<(String, Vec<u8>)> {
        let (team, ts, seq) = (&self.opts.team, self.r.plant.ts, self.seq);
        let truth = self.plant.truth();
        let xy: Vec<f64> = truth.iter().flat_map(|x| [x[0], x[1]]).collect();
        let t_msg = TruthMsg { ids: self.r.ids.iter().map(|v| v.get()).collect(), xy };
        let mut step_msgs: Vec<(String, Vec<u8>)> =
            vec![(keys::truth(team), wire::encode(header(team, 0, seq, k, ts), &t_msg))];
        for m in self.plant.measurements() {
            let msg = MeasurementMsg { x: m.state.iter().copied().collect() };
            step_msgs.push((keys::measurement(team, m.vehicle), wire::encode(header(team, 0, seq, k, ts), &msg)));
        }
        step_msgs.push((keys::clock(team), wire::encode(header(team, 0, seq, k, ts), &ClockMsg { last })));
        step_msgs
    }

    /// The barrier of step k: one command per vehicle until `deadline`, the step's messages resent while it
    /// waits; a vehicle without one has `None` (it holds its previous command). An external vehicle
    /// (`--ros2 --external-controller`) waits for its command from outside as well; its own unit's command
    /// is its fallback ([`super::ros2::Ros2Bridge::resolve`]).
    async fn take_commands(
        &mut self,
        k: u64,
        deadline: Instant,
        step_msgs: &[(String, Vec<u8>)],
    ) -> Result<Vec<Option<Input>>> {
        let n = self.r.ids.len();
        let mut fresh: Vec<Option<Input>> = vec![None; n];
        let mut outside: BTreeMap<usize, Input> = BTreeMap::new();
        self.taken.retain(|(step, _), _| step + 2 >= k);
        let mut next_resend = Instant::now() + super::RESEND_EVERY;
        loop {
            let waiting_outside = self.ros2.as_ref().is_some_and(|b| !b.waiting_for(&outside).is_empty());
            if fresh.iter().all(Option::is_some) && !waiting_outside {
                break;
            }
            let (subs, ros2) = (self.subs, &mut self.ros2);
            let from_outside = async {
                match ros2.as_mut() {
                    Some(b) if waiting_outside => b.next_command(k).await,
                    _ => std::future::pending().await,
                }
            };
            let sample = tokio::select! {
                s = timeout_at(deadline.min(next_resend), subs.commands.recv_async()) => s,
                Some(c) = from_outside => {
                    outside.insert(c.index, c.tau);
                    continue;
                }
            };
            let sample = match sample {
                Ok(Ok(sample)) => sample,
                Err(_) if Instant::now() < deadline => {
                    self.outbox.resend(step_msgs).await?;
                    next_resend = Instant::now() + super::RESEND_EVERY;
                    continue;
                }
                _ => break,
            };
            self.take_unit_command(k, &sample, &mut fresh);
        }
        if let Some(b) = &mut self.ros2 {
            for c in b.ready_commands(k) {
                outside.insert(c.index, c.tau);
            }
            self.sources = vec![super::ros2::CommandSource::Unit; n];
            for (i, f) in fresh.iter_mut().enumerate() {
                if !b.is_external(i) {
                    continue;
                }
                let (u, source) = b.resolve(k, i, outside.get(&i).copied(), *f);
                *f = u;
                self.sources[i] = source;
            }
        }
        Ok(fresh)
    }

    /// One command sample of a unit, checked: step k's goes into `fresh`, a repeat of one already taken is
    /// ignored, any other of an earlier step is late, anything else rejected.
    fn take_unit_command(&mut self, k: u64, sample: &zenoh::sample::Sample, fresh: &mut [Option<Input>]) {
        let team = &self.opts.team;
        let Ok(Key::Command(role, vid)) = Key::parse(team, sample.key_expr().as_str()) else {
            self.stats.rejected += 1;
            return;
        };
        let src = if role == Role::Central { 0 } else { vid.get() };
        match wire::decode::<CommandMsg>(&sample.payload().to_bytes(), team, Some(src)) {
            Ok((h, c)) if c.id == vid.get() => {
                let i = self.index.get(&vid).copied();
                let tau = Input::new(c.tau[0], c.tau[1], c.tau[2]);
                if h.k == k {
                    if let Some(i) = i {
                        fresh[i] = Some(tau);
                        self.taken.insert((k, i), tau);
                    }
                } else if h.k < k && !i.is_some_and(|i| self.taken.get(&(h.k, i)) == Some(&tau)) {
                    self.stats.late_commands += 1;
                }
            }
            _ => self.stats.rejected += 1,
        }
    }

    /// A step without a command for some vehicle: warned in lockstep, counted (with the runs of consecutive
    /// misses per vehicle) in real time.
    fn count_missing(&mut self, k: u64, fresh: &[Option<Input>]) {
        let ids = &self.r.ids;
        if !self.realtime() {
            if fresh.iter().any(Option::is_none) {
                let held: Vec<String> =
                    fresh.iter().zip(ids).filter(|(f, _)| f.is_none()).map(|(_, id)| id.to_string()).collect();
                eprintln!(
                    "warning: plant: step {k}: no command for vehicle(s) {} within {:?}; holding the previous one",
                    held.join(", "),
                    self.opts.barrier_timeout
                );
            }
            return;
        }
        for (i, _) in fresh.iter().enumerate().filter(|(_, f)| f.is_none()) {
            self.stats.deadline_misses += 1;
            let v = u64::from(ids[i].get());
            match self.stats.missed_runs.iter_mut().rev().find(|m| m[0] == v) {
                Some(run) if run[2] + 1 == k => run[2] = k,
                _ => self.stats.missed_runs.push([v, k, k]),
            }
        }
    }

    /// HIL: replaces each vehicle's command by the mean of the thrust its bridge reported over the tick
    /// (`None` where no report came).
    fn thrust_produced(&mut self, fresh: &mut [Option<Input>]) {
        let Some(sub) = &self.subs.thrust else { return };
        let team = &self.opts.team;
        let mut sum = vec![(Input::zeros(), 0u32); fresh.len()];
        while let Ok(Some(sample)) = sub.try_recv() {
            let Ok(Key::Thrust(vid)) = Key::parse(team, sample.key_expr().as_str()) else {
                self.stats.rejected += 1;
                continue;
            };
            match wire::decode::<auv_bridge::msg::ThrustMsg>(&sample.payload().to_bytes(), team, Some(vid.get())) {
                Ok((_, m)) if m.id == vid.get() => {
                    if let Some(i) = self.index.get(&vid) {
                        sum[*i].0 += Input::new(m.tau[0], m.tau[1], m.tau[2]);
                        sum[*i].1 += 1;
                        self.stats.thrust_reports += 1;
                    }
                }
                _ => self.stats.rejected += 1,
            }
        }
        for (f, (total, count)) in fresh.iter_mut().zip(sum) {
            *f = (count > 0).then(|| total / f64::from(count));
            self.stats.thrust_missing += u64::from(count == 0);
        }
    }
}

/// What the units' summaries add up to.
struct Summaries {
    totals: UnitStats,
    first_error: Option<String>,
    link_parts: Vec<crate::links::LinkReport>,
}

impl Steps<'_> {
    /// The summaries. Each unit repeats its summary until it sees itself in an acknowledgement, and the plant
    /// acknowledges every summary it receives (a repeat included). The plant then stays until every unit has
    /// withdrawn its liveliness token (it has its acknowledgement and left) or the linger bound passes, so
    /// the last acknowledgement is not lost to a closing session either.
    async fn collect_summaries(
        &mut self,
        expected: &[(Role, u16)],
        present: &mut BTreeSet<String>,
    ) -> Result<Summaries> {
        let (session, r, opts, subs, seq) = (self.session, self.r, self.opts, self.subs, self.seq);
        let (team, ts, stats) = (&opts.team, r.plant.ts, &mut self.stats);
        let mut out = Summaries { totals: UnitStats::default(), first_error: None, link_parts: Vec::new() };
        let mut got: BTreeSet<String> = BTreeSet::new();
        let labels: BTreeMap<String, (String, u16)> = expected
            .iter()
            .map(|(role, id)| (keys::summary(team, *role, *id), (SummaryAckMsg::label(*role, *id), *id)))
            .collect();
        let collect_for = super::summary::timeout(opts);
        let deadline = Instant::now() + collect_for;
        let mut acked: Vec<String> = Vec::new();
        while got.len() < expected.len() {
            let Ok(Ok(sample)) = timeout_at(deadline, subs.summaries.recv_async()).await else { break };
            let key = sample.key_expr().as_str().to_string();
            let Some((label, src)) = labels.get(&key) else {
                stats.rejected += 1;
                continue;
            };
            match wire::decode::<SummaryMsg>(&sample.payload().to_bytes(), team, Some(*src)) {
                Ok((_, s)) => {
                    if got.insert(key) {
                        acked.push(label.clone());
                        out.totals.add(&s.stats);
                        stats.silent_steps += s.silent_steps;
                        stats.skipped_steps += s.skipped_steps;
                        out.link_parts.extend(s.links);
                        stats.rejected += s.rejected;
                        if out.first_error.is_none() {
                            out.first_error = s.first_error;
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
            while let Ok(Some(s)) = subs.alive.try_recv() {
                track_presence(present, &s);
            }
            let units_left = expected.iter().all(|(role, id)| !present.contains(&keys::alive(team, *role, *id)));
            if units_left || Instant::now() >= linger_until {
                break;
            }
            let wait = (Instant::now() + std::time::Duration::from_millis(20)).min(linger_until);
            if let Ok(Ok(sample)) = timeout_at(wait, subs.summaries.recv_async()).await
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
        Ok(out)
    }
}
