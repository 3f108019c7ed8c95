//! The acoustic channel as its own role (`auvtb channel`, or a task of the embedded run).
//!
//! It stands for the water and the vehicles' modems: besides the plant it is the only unit that reads
//! ground truth (for propagation delays and range). Step k: wait for the plant's ground truth of step k
//! and for every agent's transmission of step k − 1 (an agent silent past the barrier timeout is taken as
//! not having transmitted), offer the transmissions to the seeded channel engine in vehicle order, advance
//! it to k·T_s and hand each agent, on `link/<id>/rx`, one bundle of what reached it by then: every
//! step's bundle is sent, empty ones included, so an agent knows when a step's deliveries are complete.
//! One engine sees every transmission once, in the same order as the in-process run, so the deliveries
//! agree with it packet for packet.
//!
//! A bundle carries only the shares of the receiver's neighbours in the formation graph: a receiver's
//! controller discards every other sender's share ([`crate::runner::UnitDriver::inputs`]), so this only
//! saves the traffic (a 100-vehicle team on ideal links would otherwise move N² shares a step). The
//! engine itself still counts every directed link. The per-packet outcomes on `link/0/events` (when
//! asked for: recordings) are those of the same links, the graph's.

use super::listen::{Heard, PlantInbox, Resender, Silence, listen};
use super::messages::{DeliveryEvent, LinkEventsMsg, RxMsg, RxShare, SummaryMsg, TxMsg};
use super::presence::{PLANT_GRACE, PlantWatch};
use super::{NetOptions, Samples, header};
use crate::config::Resolved;
use crate::links::LinkLayer;
use anyhow::{Result, anyhow};
use auv_agents::controller::Share;
use auv_agents::stats::UnitStats;
use auv_plant::VehicleId;
use auv_plant::wire;
use auv_plant::wire::keys::{self, Key, Role};
use std::collections::{BTreeMap, BTreeSet};
use tokio::time::Instant;

/// What the channel has buffered for coming steps.
#[derive(Default)]
struct Inbox {
    plant: PlantInbox,
    tx: BTreeMap<u64, BTreeMap<VehicleId, Option<Share>>>,
}

impl Inbox {
    fn sample(&mut self, team: &wire::TeamId, key: &str, bytes: &[u8], k: u64) {
        match Key::parse(team, key) {
            Ok(key) if self.plant.take(team, &key, bytes, k) => {}
            Ok(Key::LinkTx(src)) => match wire::decode::<TxMsg>(bytes, team, Some(src.get())) {
                Ok((h, tx)) if h.k + 1 >= k => {
                    self.tx.entry(h.k).or_default().insert(src, tx.share);
                }
                Ok(_) => {}
                Err(_) => self.plant.rejected += 1,
            },
            Ok(Key::SummaryAck) => {}
            _ => self.plant.rejected += 1,
        }
    }
}

/// Runs the channel to the end of the scenario and sends its summary (the link figures of the run).
pub async fn run_channel(session: &zenoh::Session, r: &Resolved, opts: &NetOptions) -> Result<()> {
    let team = &opts.team;
    if !r.has_channel() {
        return Err(anyhow!(
            "channel: scheme {} is centralized: its unit has no modem peers, so there is no channel to run (start only the plant and `auvtb central`)",
            r.scheme.name()
        ));
    }
    let (samples, _subs) = super::subscribe_all(
        session,
        &[keys::truth(team), keys::clock(team), keys::summary_ack(team), keys::link_tx_any(team)],
    )
    .await?;
    let plant = PlantWatch::new(session, team).await?;
    let zerr = |e: zenoh::Error| anyhow!("zenoh: {e}");
    let _token = session.liveliness().declare_token(keys::alive(team, Role::Channel, 0)).await.map_err(zerr)?;
    let _digest = super::digest::answer(session, team, Role::Channel, 0, r).await?;
    let mut link = r.links.layer()?;
    if opts.link_events {
        link.log_drops();
    }
    // Each receiver's neighbours: the senders whose shares its controller uses.
    let graph = &r.design.graph;
    let neighbours = r
        .ids
        .iter()
        .enumerate()
        .map(|(i, id)| (*id, graph.neighbours(i).into_iter().map(|j| graph.ids()[j]).collect()))
        .collect();
    // In real time the plant publishes truth(k) at tick k whatever came, and an agent on time sent its
    // transmission of step k − 1 before its command, so by then it is here: the channel takes what has
    // come and hands out the bundles at once; a later transmission is lost, as on the water. Waiting for a
    // silent agent delays every agent's bundle: a wait of one tick made all five agents miss 23 ticks
    // while one was paused, and one of T_s/10 cost the HIL run in QEMU 121 deadline misses.
    let realtime = opts.realtime || opts.hil;
    let mut ch = Channel {
        r,
        opts,
        samples,
        plant,
        link,
        neighbours,
        inbox: Inbox::default(),
        silent: 0,
        barrier: if realtime { std::time::Duration::ZERO } else { opts.barrier_timeout },
        realtime,
        resender: Resender::new(session),
    };
    let mut k = 0u64;
    while k < r.steps {
        ch.await_truth(k).await?;
        if ch.inbox.plant.stopped_before(k) {
            break;
        }
        if k > 0 {
            ch.transmit(k).await?;
        }
        ch.hand_out(k).await?;
        k += 1;
    }
    let summary = SummaryMsg {
        stats: UnitStats::default(),
        silent_steps: ch.silent,
        skipped_steps: 0,
        rejected: ch.inbox.plant.rejected,
        first_error: None,
        links: Some(ch.link.report(None)),
    };
    let bytes = wire::encode(header(team, 0, r.steps, r.steps, r.plant.ts), &summary);
    super::summary::deliver(session, team, Role::Channel, 0, bytes, &mut ch.samples, opts).await
}

/// The channel role's state over the run.
struct Channel<'a> {
    r: &'a Resolved,
    opts: &'a NetOptions,
    samples: Samples,
    plant: PlantWatch,
    link: LinkLayer,
    /// Each receiver's neighbours in the formation graph.
    neighbours: BTreeMap<VehicleId, BTreeSet<VehicleId>>,
    inbox: Inbox,
    /// Steps on which some agent's transmission did not come within the barrier.
    silent: u64,
    /// How long to wait for the agents' transmissions of a step (zero in real time).
    barrier: std::time::Duration,
    realtime: bool,
    /// The last bundles handed out, repeated while the channel waits.
    resender: Resender,
}

impl Channel<'_> {
    fn take(&mut self, s: &zenoh::sample::Sample, k: u64) {
        self.inbox.sample(&self.opts.team, s.key_expr().as_str(), &s.payload().to_bytes(), k);
    }

    /// 1. Ground truth of step k (published after step k − 1's commands: no deadline but the startup one).
    async fn await_truth(&mut self, k: u64) -> Result<()> {
        let began = Instant::now();
        while !self.inbox.plant.truth.contains_key(&k) && self.inbox.plant.stop_at.is_none_or(|s| s >= k) {
            let until = self.plant.presence.deadline(began, k > 0, self.opts);
            match listen(&mut self.samples, &mut self.plant, until, &mut self.resender).await? {
                Ok(Heard::Sample(s)) => self.take(&s, k),
                Ok(Heard::Resent | Heard::PlantChanged) => {}
                Err(Silence::Closed) => return Err(anyhow!("channel: the zenoh session closed at step {k}")),
                Err(Silence::PlantLeft) => {
                    return Err(anyhow!(
                        "channel: the plant left at step {k} (its liveliness token was withdrawn {PLANT_GRACE:?} ago and nothing came since)"
                    ));
                }
                Err(Silence::TimedOut) => {
                    return Err(anyhow!(
                        "channel: no ground truth from the plant for step {k}; is `auvtb plant` running?"
                    ));
                }
            }
        }
        Ok(())
    }

    /// 2. Every agent's transmission of step k − 1, offered to the engine in vehicle order; an agent silent
    ///    past the barrier is taken as not having transmitted.
    async fn transmit(&mut self, k: u64) -> Result<()> {
        let ids = &self.r.ids;
        let deadline = Instant::now() + self.barrier;
        while self.inbox.tx.get(&(k - 1)).is_none_or(|m| m.len() != ids.len()) {
            match listen(&mut self.samples, &mut self.plant, deadline, &mut self.resender).await? {
                Ok(Heard::Sample(s)) => self.take(&s, k),
                Ok(Heard::Resent | Heard::PlantChanged) => {}
                Err(Silence::Closed) => return Err(anyhow!("channel: the zenoh session closed at step {k}")),
                Err(Silence::PlantLeft | Silence::TimedOut) => {
                    self.silent += 1;
                    if !self.realtime {
                        let have = self.inbox.tx.get(&(k - 1));
                        let missing: Vec<String> = ids
                            .iter()
                            .filter(|v| !have.is_some_and(|m| m.contains_key(v)))
                            .map(ToString::to_string)
                            .collect();
                        eprintln!(
                            "warning: channel: step {k}: no transmission of step {} from agent(s) {} within {:?}; going on without",
                            k - 1,
                            missing.join(", "),
                            self.barrier
                        );
                    }
                    break;
                }
            }
        }
        for (src, share) in self.inbox.tx.remove(&(k - 1)).unwrap_or_default() {
            if let Some(s) = share {
                let _ = self.link.transmit(k - 1, src, s);
            }
        }
        self.inbox.tx.retain(|step, _| *step + 1 >= k);
        Ok(())
    }

    /// 3. Advances the engine to k·T_s and hands each agent the bundle of what reached it (and, when asked,
    ///    the step's per-packet outcomes of the graph's links).
    async fn hand_out(&mut self, k: u64) -> Result<()> {
        let (team, ts) = (&self.opts.team, self.r.plant.ts);
        if let Some(xy) = self.inbox.plant.truth.remove(&k) {
            self.link.set_positions(k, xy);
        }
        self.inbox.plant.truth.retain(|step, _| *step > k);
        let arrivals = self.link.receive(k);
        let mut bundles: BTreeMap<VehicleId, Vec<RxShare>> = self.r.ids.iter().map(|id| (*id, Vec::new())).collect();
        let mut delivered = Vec::new();
        for a in arrivals {
            if !self.neighbours.get(&a.dst).is_some_and(|n| n.contains(&a.src)) {
                continue;
            }
            if self.opts.link_events {
                let (src, dst, sent_step, delay_s) = (a.src.get(), a.dst.get(), a.sent_step, a.delay_s);
                let (level_db, sinr_db) = (a.signal.map(|s| s.level_db), a.signal.map(|s| s.sinr_db));
                delivered.push(DeliveryEvent { src, dst, sent_step, delay_s, level_db, sinr_db });
            }
            if let Some(b) = bundles.get_mut(&a.dst) {
                b.push(RxShare { src: a.src.get(), sent_step: a.sent_step, share: a.share });
            }
        }
        let bundles = bundles
            .into_iter()
            .map(|(dst, arrivals)| {
                (keys::link_rx(team, dst), wire::encode(header(team, 0, k, k, ts), &RxMsg { arrivals }))
            })
            .collect();
        self.resender.send(bundles).await?;
        if self.opts.link_events {
            // The graph's links (and the drops at a sender, which concern them all).
            let neighbours = &self.neighbours;
            let dropped = self
                .link
                .take_drops()
                .into_iter()
                .filter(|d| d.dst.is_none_or(|dst| neighbours.get(&dst).is_some_and(|n| n.contains(&d.src))))
                .collect();
            let events = LinkEventsMsg { delivered, dropped };
            let bytes = wire::encode(header(team, 0, k, k, ts), &events);
            self.resender.outbox().put(&keys::link_events(team), bytes).await?;
        }
        Ok(())
    }
}
