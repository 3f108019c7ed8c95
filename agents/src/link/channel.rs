//! The channel engine: a pure, seeded, event-ordered model of a shared acoustic medium.
//!
//! Two halves, decoupled so that the result never depends on how often the caller looks:
//! - the **transmitter** side (queue, TDMA, airtime) depends only on the offers, and is settled up to `now`
//!   by every `offer` and up to `until` by every `advance`;
//! - the **receiver** side (propagation, range, outages, half-duplex, collisions, loss) is evaluated in
//!   `advance`, which expands every transmission that has started into one arrival per other node and
//!   decides each arrival once everything that could overlap it is known (its end ≤ `until`: any later
//!   transmission starts at ≥ `until` and cannot overlap it).

use super::check::perr;
use super::gilbert::GilbertChain;
use super::profile::{CollisionModel, LinkParams, LinkProfile, Propagation, QueuePolicy};
use super::rng::{Purpose, uniform};
use super::stats::{DropReason, Dropped, LinkStats, NodeStats, Signal};
use super::tdma::TdmaPlan;
use super::{ProfileError, TimeError};
use auv_plant::VehicleId;
use std::collections::VecDeque;

mod receive;

/// A message that reached a receiver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Delivery {
    /// Sender.
    pub src: VehicleId,
    /// Receiver.
    pub dst: VehicleId,
    /// The caller's message id.
    pub msg_id: u64,
    /// Payload length [bytes].
    pub bytes: usize,
    /// When it was offered [s].
    pub sent: f64,
    /// When the receiver has it decoded [s].
    pub arrival: f64,
    /// Physical layer: the received level and the packet's lowest SINR (`None` without it).
    pub signal: Option<Signal>,
}

/// Why a message was not accepted by [`AcousticChannel::offer`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SendError {
    /// The payload exceeds the profile's limit (counted as [`DropReason::TooLarge`] on every link).
    #[error("payload of {len} B exceeds the {max} B limit of the modem: split or compress the message")]
    TooLarge {
        /// Offered length.
        len: usize,
        /// Limit.
        max: usize,
    },
    /// The queue was full under the drop-newest policy (counted as [`DropReason::QueueFull`]).
    #[error("the transmit queue is full: the message was dropped")]
    QueueFull,
    /// The sender is not in the team.
    #[error("vehicle {0} has no modem on this channel")]
    UnknownNode(VehicleId),
    /// The time is not acceptable.
    #[error(transparent)]
    Time(#[from] TimeError),
}

#[derive(Debug, Clone, Copy)]
struct Queued {
    msg_id: u64,
    len: usize,
    airtime: f64,
    offered: f64,
}

#[derive(Debug, Clone, Default)]
struct Transmitter {
    queue: VecDeque<Queued>,
    busy_until: f64,
    last_offer: f64,
    packets: u64,
}

#[derive(Debug, Clone, Copy)]
struct Transmission {
    src: usize,
    packet: u64,
    msg: Queued,
    start: f64,
    end: f64,
}

#[derive(Debug, Clone, Copy)]
struct Arrival {
    src: usize,
    packet: u64,
    msg_id: u64,
    len: usize,
    sent: f64,
    start: f64,
    end: f64,
    processing: f64,
    /// Received level [dB re 1 µPa] under the physical layer (NaN without it).
    level_db: f64,
    /// A reason already known when the arrival was created (range, outage).
    fate: Option<DropReason>,
    /// The loss draws said "lost" (applies only if nothing else killed it first).
    lost: bool,
}

/// An interval of sound at a receiver: (start, end, src, packet, received power re 1 µPa² — 0 without
/// the physical layer).
type Sound = (f64, f64, usize, u64, f64);

#[derive(Debug, Clone, Default)]
struct Receiver {
    pending: Vec<Arrival>,
    /// Audible arrivals that may still overlap an undecided one.
    sounds: Vec<Sound>,
    /// The node's own transmissions that may still overlap an undecided arrival.
    transmitting: Vec<(f64, f64)>,
}

#[derive(Debug, Clone, Copy)]
struct OutageIx {
    src: Option<usize>,
    dst: Option<usize>,
    start: f64,
    end: f64,
}

/// The shared acoustic medium of a team: one modem per node, broadcast transmissions, and for every
/// receiver an independent decision on every packet.
///
/// Times are seconds on the caller's clock (sim time in lockstep). Distances are asked of the caller, as a
/// function of (src, dst, t) evaluated at the start of each transmission; the engine has no clock and no
/// randomness other than counter-based draws keyed by (seed, src, dst, packet number), so the same offers
/// give the same deliveries whatever the granularity of the `advance` calls.
#[derive(Debug, Clone)]
pub struct AcousticChannel {
    profile: LinkProfile,
    seed: u64,
    nodes: Vec<VehicleId>,
    payload_limit: Option<usize>,
    links: Vec<LinkParams>,
    chains: Vec<Option<GilbertChain>>,
    tdma: Option<TdmaPlan>,
    outages: Vec<OutageIx>,
    tx: Vec<Transmitter>,
    started: Vec<Transmission>,
    rx: Vec<Receiver>,
    outbox: Vec<Delivery>,
    horizon: f64,
    stats: Vec<LinkStats>,
    node_stats: Vec<NodeStats>,
    drop_log: Option<Vec<Dropped>>,
    /// In-band noise level of the physical layer [dB re 1 µPa²] (NaN without it).
    noise_db: f64,
}

impl AcousticChannel {
    /// A channel for `nodes` (each with one modem) under `profile`, with every random draw keyed by `seed`.
    /// Fails when the profile is invalid or refers to nodes that are not in the team.
    pub fn new(profile: LinkProfile, nodes: &[VehicleId], seed: u64) -> Result<Self, ProfileError> {
        profile.validate()?;
        if nodes.is_empty() {
            return Err(perr("nodes", "the channel needs at least one node"));
        }
        for (i, v) in nodes.iter().enumerate() {
            if nodes[..i].contains(v) {
                return Err(perr("nodes", format!("vehicle {v} is listed twice")));
            }
        }
        let n = nodes.len();
        let index = |field: String, v: VehicleId| {
            nodes.iter().position(|&x| x == v).ok_or_else(|| perr(field, format!("vehicle {v} is not in the team")))
        };
        for (i, l) in profile.links.iter().enumerate() {
            index(format!("links[{i}].src"), l.src)?;
            index(format!("links[{i}].dst"), l.dst)?;
        }
        let mut outages = Vec::with_capacity(profile.outages.len());
        for (i, o) in profile.outages.iter().enumerate() {
            let src = o.src.map(|v| index(format!("outages[{i}].src"), v)).transpose()?;
            let dst = o.dst.map(|v| index(format!("outages[{i}].dst"), v)).transpose()?;
            outages.push(OutageIx { src, dst, start: o.start, end: o.end });
        }
        let tdma = match &profile.tdma {
            None => None,
            Some(t) => {
                let order: Vec<VehicleId> = t.order.clone().unwrap_or_else(|| nodes.to_vec());
                let mut slots = vec![Vec::new(); n];
                for (k, &v) in order.iter().enumerate() {
                    slots[index(format!("tdma.order[{k}]"), v)?].push(k);
                }
                if let Some(i) = slots.iter().position(Vec::is_empty) {
                    return Err(perr(
                        "tdma.order",
                        format!("vehicle {} owns no slot and could never transmit", nodes[i]),
                    ));
                }
                Some(TdmaPlan {
                    slot_s: t.slot_s,
                    usable_s: t.slot_s - t.guard_s,
                    frame_s: t.slot_s * order.len() as f64,
                    slots,
                })
            }
        };
        let mut links = Vec::with_capacity(n * n);
        let mut chains = Vec::with_capacity(n * n);
        for &s in nodes {
            for &d in nodes {
                let p = profile.link(s, d);
                chains.push(p.loss.gilbert_elliott.map(|g| GilbertChain::new(g, seed, s.get(), d.get())));
                links.push(p);
            }
        }
        Ok(Self {
            noise_db: profile.physical().map_or(f64::NAN, |p| p.noise_db()),
            payload_limit: profile.payload_limit(),
            profile,
            seed,
            nodes: nodes.to_vec(),
            links,
            chains,
            tdma,
            outages,
            tx: vec![Transmitter { last_offer: f64::NEG_INFINITY, ..Default::default() }; n],
            started: Vec::new(),
            rx: vec![Receiver::default(); n],
            outbox: Vec::new(),
            horizon: f64::NEG_INFINITY,
            stats: vec![LinkStats::default(); n * n],
            node_stats: vec![NodeStats::default(); n],
            drop_log: None,
        })
    }

    /// With TDMA: whether one of `node`'s slots begins in [t0, t1) (`None` without TDMA or for a node not in
    /// the team). A sender that offers its data just before its slot sends it fresh, whatever the cycle.
    pub fn slot_begins_in(&self, node: VehicleId, t0: f64, t1: f64) -> Option<bool> {
        let i = self.ix(node)?;
        self.tdma.as_ref().map(|p| p.begins_in(i, t0, t1))
    }

    /// With TDMA: the length of one TDMA frame (every slot once) [s].
    pub fn tdma_frame_s(&self) -> Option<f64> {
        self.tdma.as_ref().map(|p| p.frame_s)
    }

    /// The profile.
    pub fn profile(&self) -> &LinkProfile {
        &self.profile
    }

    /// The nodes, in the order given.
    pub fn nodes(&self) -> &[VehicleId] {
        &self.nodes
    }

    /// The seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Time up to which the channel has been advanced (−∞ before the first call).
    pub fn horizon(&self) -> f64 {
        self.horizon
    }

    /// Starts (or stops) logging every drop; see [`Self::take_drops`].
    pub fn record_drops(&mut self, on: bool) {
        self.drop_log = on.then(|| self.drop_log.take().unwrap_or_default());
    }

    /// The drops logged since the last call.
    pub fn take_drops(&mut self) -> Vec<Dropped> {
        self.drop_log.as_mut().map(std::mem::take).unwrap_or_default()
    }

    fn ix(&self, v: VehicleId) -> Option<usize> {
        self.nodes.iter().position(|&x| x == v)
    }

    /// Counters of the directed link `src → dst`.
    pub fn stats(&self, src: VehicleId, dst: VehicleId) -> Option<&LinkStats> {
        let n = self.nodes.len();
        Some(&self.stats[self.ix(src)? * n + self.ix(dst)?])
    }

    /// Counters of every directed link, sender-major.
    pub fn link_stats(&self) -> impl Iterator<Item = (VehicleId, VehicleId, &LinkStats)> + '_ {
        let n = self.nodes.len();
        self.stats
            .iter()
            .enumerate()
            .filter(move |(k, _)| k / n != k % n)
            .map(move |(k, s)| (self.nodes[k / n], self.nodes[k % n], s))
    }

    /// Team totals over every directed link.
    pub fn totals(&self) -> LinkStats {
        let mut t = LinkStats::default();
        for (_, _, s) in self.link_stats() {
            t.merge(s);
        }
        t
    }

    /// Transmitter counters of one modem.
    pub fn node_stats(&self, node: VehicleId) -> Option<&NodeStats> {
        Some(&self.node_stats[self.ix(node)?])
    }

    /// Packets waiting in a modem's transmit queue (not counting one on air), as of its last settled time.
    pub fn queue_len(&self, node: VehicleId) -> Option<usize> {
        Some(self.tx[self.ix(node)?].queue.len())
    }

    /// Airtime [s] of a payload of `bytes` under the profile, or `None` if it is too large.
    pub fn airtime(&self, bytes: usize) -> Option<f64> {
        if self.payload_limit.is_some_and(|m| bytes > m) { None } else { self.profile.airtime.of(bytes) }
    }

    fn log(&mut self, src: usize, dst: Option<usize>, msg_id: u64, reason: DropReason, time: f64) {
        self.log_heard(src, dst, msg_id, reason, time, None);
    }

    fn log_heard(
        &mut self,
        s: usize,
        d: Option<usize>,
        msg_id: u64,
        reason: DropReason,
        time: f64,
        sig: Option<Signal>,
    ) {
        if let Some(l) = &mut self.drop_log {
            let (src, dst) = (self.nodes[s], d.map(|d| self.nodes[d]));
            l.push(Dropped { src, dst, msg_id, reason, time, signal: sig });
        }
    }

    fn drop_at_sender(&mut self, src: usize, msg_id: u64, reason: DropReason, time: f64) {
        let n = self.nodes.len();
        for d in (0..n).filter(|&d| d != src) {
            self.stats[src * n + d].dropped.add(reason);
        }
        match reason {
            DropReason::TooLarge => self.node_stats[src].too_large += 1,
            _ => self.node_stats[src].queue_full += 1,
        }
        self.log(src, None, msg_id, reason, time);
    }

    fn check_time(t: f64, horizon: f64) -> Result<(), TimeError> {
        if !t.is_finite() {
            return Err(TimeError::NotFinite(t));
        }
        if t < horizon {
            return Err(TimeError::Reversed { t, horizon });
        }
        Ok(())
    }

    /// When the head of `src`'s queue would go on air.
    fn head_start(&self, src: usize) -> Option<f64> {
        let t = &self.tx[src];
        let h = t.queue.front()?;
        let earliest = h.offered.max(t.busy_until);
        Some(match &self.tdma {
            Some(p) => p.next_start(src, earliest, h.airtime),
            None => earliest,
        })
    }

    /// Puts on air every queued packet of `src` that starts at or before `t`.
    fn settle(&mut self, src: usize, t: f64) {
        while let Some(start) = self.head_start(src) {
            if start > t {
                break;
            }
            let tx = &mut self.tx[src];
            let Some(msg) = tx.queue.pop_front() else { break };
            let end = start + msg.airtime;
            tx.busy_until = end;
            let packet = tx.packets;
            tx.packets += 1;
            let ns = &mut self.node_stats[src];
            ns.transmitted += 1;
            ns.bytes_on_air += msg.len as u64;
            ns.airtime_s += msg.airtime;
            self.started.push(Transmission { src, packet, msg, start, end });
        }
    }

    /// Offers a message of `payload_len` bytes from `src` at time `now` (≥ the horizon and ≥ the sender's
    /// previous offer). It is broadcast to every other node as soon as the modem is free (and, with TDMA, in
    /// one of its slots). Too large: rejected with [`SendError::TooLarge`]. A full queue drops per policy.
    pub fn offer(&mut self, now: f64, src: VehicleId, payload_len: usize, msg_id: u64) -> Result<(), SendError> {
        let s = self.ix(src).ok_or(SendError::UnknownNode(src))?;
        Self::check_time(now, self.horizon.max(self.tx[s].last_offer))?;
        self.tx[s].last_offer = now;
        let n = self.nodes.len();
        for d in (0..n).filter(|&d| d != s) {
            self.stats[s * n + d].offered += 1;
        }
        self.node_stats[s].offered += 1;
        let Some(airtime) = self.airtime(payload_len) else {
            self.drop_at_sender(s, msg_id, DropReason::TooLarge, now);
            return Err(SendError::TooLarge { len: payload_len, max: self.payload_limit.unwrap_or(0) });
        };
        self.settle(s, now);
        self.tx[s].queue.push_back(Queued { msg_id, len: payload_len, airtime, offered: now });
        self.settle(s, now);
        if let Some(cap) = self.profile.queue.capacity
            && self.tx[s].queue.len() > cap
        {
            let newest = self.profile.queue.policy == QueuePolicy::DropNewest;
            let q = &mut self.tx[s].queue;
            if let Some(victim) = if newest { q.pop_back() } else { q.pop_front() } {
                self.drop_at_sender(s, victim.msg_id, DropReason::QueueFull, now);
            }
            if newest {
                return Err(SendError::QueueFull);
            }
        }
        Ok(())
    }

    /// Advances the channel to `until` (≥ the horizon) and returns the deliveries with arrival ≤ `until`
    /// that were not returned before, ordered by (arrival, dst, src). `distance(src, dst, t)` is the true
    /// distance [m] between two nodes at time t; it is only called when the propagation model or the range
    /// cut-off needs it. A distance that is not finite or negative counts as out of range.
    pub fn advance(
        &mut self,
        until: f64,
        distance: impl Fn(VehicleId, VehicleId, f64) -> f64,
    ) -> Result<Vec<Delivery>, TimeError> {
        Self::check_time(until, self.horizon)?;
        for s in 0..self.nodes.len() {
            self.settle(s, until);
        }
        let mut started = std::mem::take(&mut self.started);
        started.sort_by(|a, b| a.start.total_cmp(&b.start).then(a.src.cmp(&b.src)).then(a.packet.cmp(&b.packet)));
        for t in started.drain(..) {
            self.expand(t, &distance);
        }
        self.started = started;
        self.horizon = until;
        for d in 0..self.nodes.len() {
            self.decide(d, until);
        }
        self.outbox.sort_by(|a, b| {
            a.arrival
                .total_cmp(&b.arrival)
                .then(a.dst.cmp(&b.dst))
                .then(a.src.cmp(&b.src))
                .then(a.msg_id.cmp(&b.msg_id))
        });
        let k = self.outbox.partition_point(|d| d.arrival <= until);
        Ok(self.outbox.drain(..k).collect())
    }

    /// The next time at which something happens (a packet goes on air, an arrival ends, a delivery is due),
    /// or `None` when the channel is idle. Useful to drive the engine event by event.
    pub fn next_event_time(&self) -> Option<f64> {
        let heads = (0..self.nodes.len()).filter_map(|s| self.head_start(s));
        let started = self.started.iter().map(|t| t.start);
        let arrivals = self.rx.iter().flat_map(|r| r.pending.iter().map(|a| a.end));
        let outbox = self.outbox.iter().map(|d| d.arrival);
        heads.chain(started).chain(arrivals).chain(outbox).reduce(f64::min).map(|t| t.max(self.horizon))
    }

    /// Advances event by event until the channel is idle and returns every remaining delivery.
    pub fn drain(&mut self, distance: impl Fn(VehicleId, VehicleId, f64) -> f64) -> Result<Vec<Delivery>, TimeError> {
        let mut out = Vec::new();
        while let Some(t) = self.next_event_time() {
            out.extend(self.advance(t, &distance)?);
        }
        Ok(out)
    }

    /// Turns a transmission into one arrival per other node, with what is already known about its fate.
    fn expand(&mut self, t: Transmission, distance: &impl Fn(VehicleId, VehicleId, f64) -> f64) {
        let n = self.nodes.len();
        let (s, src) = (t.src, self.nodes[t.src]);
        let physics = self.profile.physical().is_some();
        if self.profile.half_duplex || physics {
            self.rx[s].transmitting.push((t.start, t.end));
        }
        for d in (0..n).filter(|&d| d != s) {
            let dst = self.nodes[d];
            let p = self.links[s * n + d];
            self.stats[s * n + d].bytes_on_air += t.msg.len as u64;
            let needs_distance = p.range_m.is_finite() || p.propagation == Propagation::Distance || physics;
            let dist = if needs_distance { distance(src, dst, t.start) } else { 0.0 };
            let known = dist.is_finite() && dist >= 0.0;
            // Under the physical layer the sonar equation, not the range cut-off, decides who hears.
            let mut fate = (!known || (!physics && dist > p.range_m)).then_some(DropReason::OutOfRange);
            let level_db = self.profile.physical().map_or(f64::NAN, |ph| ph.level_db(dist));
            let prop = match p.propagation {
                Propagation::Fixed { delay_s } => delay_s,
                Propagation::Distance if known => dist / self.profile.sound_speed_mps,
                Propagation::Distance => 0.0,
            };
            let (a, b) = (t.start + prop, t.end + prop);
            if fate.is_none()
                && self
                    .outages
                    .iter()
                    .any(|o| o.src.is_none_or(|x| x == s) && o.dst.is_none_or(|x| x == d) && a < o.end && o.start <= b)
            {
                fate = Some(DropReason::Outage);
            }
            let mut lost = p.loss.bernoulli > 0.0
                && uniform(self.seed, Purpose::Bernoulli, src.get(), dst.get(), t.packet) < p.loss.bernoulli;
            if let Some(chain) = &mut self.chains[s * n + d] {
                let q = chain.loss_probability(t.start);
                lost |= uniform(self.seed, Purpose::GilbertLoss, src.get(), dst.get(), t.packet) < q;
            }
            let r = &mut self.rx[d];
            if fate.is_none() && (physics || self.profile.collisions == CollisionModel::Destructive) {
                let power = if physics { super::physics::acoustics::db_to_power(level_db) } else { 0.0 };
                r.sounds.push((a, b, s, t.packet, power));
            }
            r.pending.push(Arrival {
                src: s,
                packet: t.packet,
                msg_id: t.msg.msg_id,
                len: t.msg.len,
                sent: t.msg.offered,
                start: a,
                end: b,
                processing: p.processing_s,
                level_db,
                fate,
                lost,
            });
        }
    }

    /// Decides every arrival at `d` that has ended by `until`.
    fn decide(&mut self, d: usize, until: f64) {
        let n = self.nodes.len();
        let mut pending = std::mem::take(&mut self.rx[d].pending);
        pending.sort_by(|a, b| a.end.total_cmp(&b.end).then(a.src.cmp(&b.src)).then(a.packet.cmp(&b.packet)));
        let k = pending.partition_point(|a| a.end <= until);
        for a in pending.drain(..k) {
            let (reason, signal) = self.judge(d, &a);
            let st = &mut self.stats[a.src * n + d];
            if let Some(sig) = signal {
                st.sinr_count += 1;
                st.sinr_sum_db += sig.sinr_db;
            }
            match reason {
                Some(why) => {
                    st.dropped.add(why);
                    self.log_heard(a.src, Some(d), a.msg_id, why, a.end, signal);
                }
                None => {
                    let arrival = a.end + a.processing;
                    let delay = arrival - a.sent;
                    st.delivered += 1;
                    st.bytes_delivered += a.len as u64;
                    st.delay_sum_s += delay;
                    st.max_delay_s = st.max_delay_s.max(delay);
                    self.outbox.push(Delivery {
                        src: self.nodes[a.src],
                        dst: self.nodes[d],
                        msg_id: a.msg_id,
                        bytes: a.len,
                        sent: a.sent,
                        arrival,
                        signal,
                    });
                }
            }
        }
        // Forget sounds and transmissions that can no longer overlap an undecided or future arrival.
        let low = pending.iter().map(|a| a.start).fold(self.horizon, f64::min);
        let r = &mut self.rx[d];
        r.pending = pending;
        r.sounds.retain(|s| s.1 > low);
        r.transmitting.retain(|t| t.1 > low);
    }
}
