//! The emulated acoustic channel as a [`Modem`], so that code written against `auv_modem::Modem` runs
//! unchanged on the channel engine of `auv_agents::link` and on a real modem driver. [`EmulatedWater`] owns
//! one [`AcousticChannel`] shared by a team, the payloads on their way and every node's queue of events;
//! [`EmulatedWater::modem`] gives one node its [`EmulatedModem`]. The channel broadcasts every frame; a frame
//! to one node is received by that node alone (the others' receptions are discarded).
//!
//! Contract (nothing lost silently): every frame [`Modem::send`] accepts yields exactly one terminal event
//! at its sender, or is still counted by [`Modem::pending`]:
//! - to one node: [`ModemEvent::Delivered`] when it reaches that node (the emulated acknowledgement takes no
//!   time), or [`ModemEvent::Failed`] with [`FailReason::NotAcknowledged`] when the channel drops it there
//!   (loss, collision, range, outage, half-duplex), when that is decided;
//! - to [`BROADCAST`]: [`ModemEvent::Sent`] when it goes on air (there is no acknowledgement);
//! - either: [`ModemEvent::Failed`] with [`FailReason::Canceled`] when the transmit queue evicts it
//!   (`queue.policy = "drop-oldest"`) before it went on air.
//!
//! A refused frame ([`ModemError`]) is not queued and has no id. Why a frame was dropped is in the channel's
//! counters ([`EmulatedWater::with_channel`]). Times: `Received` and `Delivered` at the arrival, `Failed`
//! when the channel decides the drop, `Sent` when the frame goes on air. Deterministic: the same calls with
//! the same seed give the same events. The channel is advanced through its own event times, so how often the
//! nodes poll changes no event, only when it is returned (unless a node sends at a time that another node's
//! poll has passed: the frame is then offered at the water's time).

use std::cell::RefCell;
use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::rc::Rc;

use auv_agents::link::{
    AcousticChannel, Delivery, DropReason, Dropped, LinkProfile, ProfileError, Propagation, SendError, TimeError,
};
use auv_modem::{BROADCAST, FailReason, FrameId, Modem, ModemError, ModemEvent, Received, RxMeta};
use auv_plant::VehicleId;

/// [`Modem::max_payload`] under a profile that sets no payload limit (e.g. `ideal`), in bytes.
pub const DEFAULT_MAX_PAYLOAD: usize = 4096;

/// Why an [`EmulatedWater`] or an [`EmulatedModem`] could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EmulatedError {
    /// The profile is invalid or names vehicles that are not in the team.
    #[error("link profile: {0}")]
    Profile(#[from] ProfileError),
    /// A vehicle's id is the broadcast address: a frame to it could not be told from a broadcast.
    #[error("vehicle {0} cannot have an emulated modem: {BROADCAST} is the broadcast address; renumber it")]
    BroadcastId(VehicleId),
    /// [`EmulatedWater::modem`] for a vehicle that is not on this water.
    #[error("vehicle {0} has no modem on this water: list it in EmulatedWater::new")]
    UnknownNode(VehicleId),
    /// [`EmulatedWater::modem`] for a vehicle whose modem handle is still alive (each event goes to one handle).
    #[error("vehicle {0} already has a modem handle: use that one, or drop it first")]
    Taken(VehicleId),
}

/// A frame whose receivers the channel has not all reported yet.
#[derive(Debug)]
struct Frame {
    /// Sender (node index), destination as given to `send`.
    src: usize,
    dst: u16,
    payload: Vec<u8>,
    /// Receivers whose arrival the channel has not reported yet (all others once on air); terminal event queued.
    undecided: usize,
    settled: bool,
}

/// One node's modem state.
#[derive(Debug)]
struct Node {
    id: VehicleId,
    /// Frames offered and not yet seen on air, oldest first; transmissions seen (the channel's counter).
    waiting: VecDeque<u64>,
    seen_on_air: u64,
    /// Time of the latest offer (the channel refuses earlier ones).
    last_offer: f64,
    /// Frames sent whose terminal event `poll` has not returned yet.
    pending: BTreeSet<u64>,
    /// Events not yet polled, by time.
    events: Vec<ModemEvent>,
    /// A modem handle is alive.
    claimed: bool,
}

/// Horizontal positions (m) in force from a time on.
type Positions = (f64, BTreeMap<VehicleId, (f64, f64)>);

#[derive(Debug)]
struct Water {
    channel: AcousticChannel,
    nodes: Vec<Node>,
    frames: BTreeMap<u64, Frame>,
    next_id: u64,
    /// Sorted by time; only the entry in force at the channel's horizon and later ones are kept.
    positions: Vec<Positions>,
    max_payload: usize,
}

/// The shared water of a team: one [`AcousticChannel`] and every node's modem state. Cloning gives another
/// handle to the same water. Single-threaded (`Rc`): each process of a distributed run holds its own.
#[derive(Debug, Clone)]
pub struct EmulatedWater {
    water: Rc<RefCell<Water>>,
}

/// One node's modem on an [`EmulatedWater`] (see the module's contract).
///
/// [`Modem::address`] is the vehicle id; [`Modem::max_payload`] the profile's payload limit, or
/// [`DEFAULT_MAX_PAYLOAD`] without one. [`Modem::send`] refuses (nothing queued) a non-finite `now`, an empty
/// payload, one over `max_payload`, a destination that is neither [`BROADCAST`] nor another node of the
/// water ([`ModemError::InvalidAddress`] with the highest node id), and a frame the full transmit queue
/// refuses (`queue.policy = "drop-newest"`: [`ModemError::QueueFull`]). A `now` before what the water has
/// already processed (another node polled further) is offered at the water's time. [`Modem::poll`] advances
/// the shared channel to `now` (distances from [`EmulatedWater::set_positions`]) and returns this node's
/// events up to `now` in time order; a non-finite `now` returns nothing (the events stay queued). Each
/// [`ModemEvent::Received`] carries the exact bytes sent, the arrival time, and in its [`RxMeta`] the
/// duration (the frame's airtime), whether an acknowledgement was asked (unicast), and the propagation time
/// under a fixed-delay profile; what the channel does not model (RSSI, integrity, velocity, and the
/// propagation time of the distance model) is `None`.
#[derive(Debug)]
pub struct EmulatedModem {
    water: Rc<RefCell<Water>>,
    ix: usize,
    id: VehicleId,
}

impl EmulatedWater {
    /// The water of `nodes` under `profile`, every random draw keyed by `seed` (as
    /// [`AcousticChannel::new`]). Refuses an invalid profile and a vehicle whose id is [`BROADCAST`].
    pub fn new(profile: LinkProfile, nodes: &[VehicleId], seed: u64) -> Result<Self, EmulatedError> {
        if let Some(&v) = nodes.iter().find(|v| v.get() == BROADCAST) {
            return Err(EmulatedError::BroadcastId(v));
        }
        let max_payload = profile.payload_limit().unwrap_or(DEFAULT_MAX_PAYLOAD);
        let mut channel = AcousticChannel::new(profile, nodes, seed)?;
        channel.record_drops(true);
        let node = |&id| Node {
            id,
            waiting: VecDeque::new(),
            seen_on_air: 0,
            last_offer: f64::NEG_INFINITY,
            pending: BTreeSet::new(),
            events: Vec::new(),
            claimed: false,
        };
        let nodes = nodes.iter().map(node).collect();
        let water = Water { channel, nodes, frames: BTreeMap::new(), next_id: 0, positions: Vec::new(), max_payload };
        Ok(Self { water: Rc::new(RefCell::new(water)) })
    }

    /// The modem of vehicle `id`. One handle per vehicle at a time ([`EmulatedError::Taken`]); dropping it
    /// frees the vehicle for a new one, which finds the events the old one left.
    pub fn modem(&self, id: VehicleId) -> Result<EmulatedModem, EmulatedError> {
        let mut w = self.water.borrow_mut();
        let ix = w.nodes.iter().position(|n| n.id == id).ok_or(EmulatedError::UnknownNode(id))?;
        if w.nodes[ix].claimed {
            return Err(EmulatedError::Taken(id));
        }
        w.nodes[ix].claimed = true;
        Ok(EmulatedModem { water: Rc::clone(&self.water), ix, id })
    }

    /// Records the true horizontal positions (m) in force from time `t` on (times must not go back; the
    /// same `t` again replaces). The channel asks the distance between two nodes at the start of each
    /// transmission: from the latest positions set at or before it; NaN (out of range, when the profile
    /// needs distances) for a node not given or a time before the first positions.
    pub fn set_positions(
        &self,
        t: f64,
        xy: impl IntoIterator<Item = (VehicleId, (f64, f64))>,
    ) -> Result<(), TimeError> {
        if !t.is_finite() {
            return Err(TimeError::NotFinite(t));
        }
        let mut w = self.water.borrow_mut();
        match w.positions.last() {
            Some(&(last, _)) if t < last => return Err(TimeError::Reversed { t, horizon: last }),
            Some(&(last, _)) if t == last => drop(w.positions.pop()),
            _ => {}
        }
        w.positions.push((t, xy.into_iter().collect()));
        Ok(())
    }

    /// Reads the channel (its counters, horizon, profile) without changing it; `f` must not use the modems.
    pub fn with_channel<R>(&self, f: impl FnOnce(&AcousticChannel) -> R) -> R {
        f(&self.water.borrow().channel)
    }

    /// Frames some of whose receivers the channel has not reported yet (on air, being decoded, or queued).
    pub fn in_flight(&self) -> usize {
        self.water.borrow().frames.len()
    }
}

impl Water {
    fn send(&mut self, s: usize, now: f64, dst: u16, payload: &[u8]) -> Result<FrameId, ModemError> {
        if !now.is_finite() {
            return Err(ModemError::InvalidTime(now));
        }
        if payload.is_empty() {
            return Err(ModemError::EmptyPayload);
        }
        if payload.len() > self.max_payload {
            return Err(ModemError::PayloadTooLarge { len: payload.len(), max: self.max_payload });
        }
        let src = self.nodes[s].id;
        if dst != BROADCAST && (dst == src.get() || !self.nodes.iter().any(|n| n.id.get() == dst)) {
            let max = self.nodes.iter().map(|n| n.id.get()).max().unwrap_or(0);
            return Err(ModemError::InvalidAddress { dst, max });
        }
        let t = now.max(self.channel.horizon()).max(self.nodes[s].last_offer);
        // Frames ahead of this one go on air, and are seen to, at their own times.
        self.advance_to(t);
        let id = self.next_id;
        self.next_id += 1;
        let offered = self.channel.offer(t, src, payload.len(), id);
        self.nodes[s].last_offer = t;
        if offered.is_ok() {
            let frame = Frame { src: s, dst, payload: payload.to_vec(), undecided: 0, settled: false };
            self.frames.insert(id, frame);
            self.nodes[s].waiting.push_back(id);
            self.nodes[s].pending.insert(id);
        }
        // A refused offer's own drop record names a frame that was never registered: it is skipped.
        let drops = self.channel.take_drops();
        self.absorb(Vec::new(), drops, t);
        match offered {
            Ok(()) => Ok(FrameId(id)),
            Err(SendError::TooLarge { len, max }) => Err(ModemError::PayloadTooLarge { len, max }),
            Err(SendError::QueueFull) => {
                Err(ModemError::QueueFull { capacity: self.channel.profile().queue.capacity.unwrap_or(0) })
            }
            Err(SendError::Time(_)) => Err(ModemError::InvalidTime(now)),
            // Cannot happen: every handle is a node of the channel.
            Err(SendError::UnknownNode(_)) => Err(ModemError::Closed),
        }
    }

    fn poll(&mut self, s: usize, now: f64) -> Vec<ModemEvent> {
        if !now.is_finite() {
            return Vec::new();
        }
        self.advance_to(now);
        let node = &mut self.nodes[s];
        let k = node.events.partition_point(|e| e.at() <= now);
        let out: Vec<ModemEvent> = node.events.drain(..k).collect();
        for id in out.iter().filter_map(ModemEvent::terminal) {
            node.pending.remove(&id.0);
        }
        out
    }

    /// Advances the channel to `until` (nothing if that is before its horizon) through its own event times,
    /// so that every frame is seen going on air when it does (the channel's outcomes do not depend on the
    /// steps).
    fn advance_to(&mut self, until: f64) {
        if until.is_nan() || until < self.channel.horizon() {
            return;
        }
        let mut last = self.channel.horizon();
        while let Some(t) = self.channel.next_event_time() {
            if t <= last || t >= until {
                break;
            }
            self.step(t);
            last = t;
        }
        self.step(until);
    }

    /// One `advance` of the channel to `t` (≥ its horizon, finite), its outcomes turned into events.
    fn step(&mut self, t: f64) {
        let positions = &self.positions;
        // Cannot fail: `t` is finite and not before the horizon.
        if let Ok(list) = self.channel.advance(t, |a, b, at| distance(positions, a, b, at)) {
            let drops = self.channel.take_drops();
            self.absorb(list, drops, t);
        }
        // Later transmissions start at or after `t`: keep the positions in force then, and later ones.
        let k = self.positions.partition_point(|(from, _)| *from <= t);
        self.positions.drain(..k.saturating_sub(1));
    }

    /// Turns what the channel reported (at time `at`) into events.
    fn absorb(&mut self, deliveries: Vec<Delivery>, drops: Vec<Dropped>, at: f64) {
        let (at_sender, at_receivers): (Vec<Dropped>, Vec<Dropped>) = drops.into_iter().partition(|d| d.dst.is_none());
        // Evictions first: an evicted frame never goes on air, so the rest of the queue goes on air in order.
        for d in at_sender {
            let Some(f) = self.frames.remove(&d.msg_id) else { continue };
            self.nodes[f.src].waiting.retain(|&m| m != d.msg_id);
            let reason = match d.reason {
                DropReason::QueueFull => FailReason::Canceled,
                other => FailReason::Rejected { reply: format!("dropped at the sender: {other:?}") },
            };
            self.nodes[f.src].events.push(ModemEvent::Failed { id: FrameId(d.msg_id), at: d.time, reason });
        }
        let n = self.nodes.len();
        for s in 0..n {
            let on_air = self.channel.node_stats(self.nodes[s].id).map_or(0, |st| st.transmitted);
            while self.nodes[s].seen_on_air < on_air {
                self.nodes[s].seen_on_air += 1;
                let Some(m) = self.nodes[s].waiting.pop_front() else { break };
                let Some(f) = self.frames.get_mut(&m) else { continue };
                f.undecided = n - 1;
                if f.dst == BROADCAST {
                    f.settled = true;
                    self.nodes[s].events.push(ModemEvent::Sent { id: FrameId(m), at });
                }
                if n == 1 {
                    self.frames.remove(&m);
                }
            }
        }
        for (d, dst) in at_receivers.iter().filter_map(|d| Some((d, d.dst?))) {
            self.reached(d.msg_id, dst, d.time, None);
        }
        for d in deliveries {
            self.reached(d.msg_id, d.dst, d.arrival, Some(&d));
        }
        for node in &mut self.nodes {
            node.events.sort_by(|a, b| a.at().total_cmp(&b.at()));
        }
    }

    /// The channel decided frame `m` at node `dst` at time `at`: delivered, or dropped (`None`).
    fn reached(&mut self, m: u64, dst: VehicleId, at: f64, delivered: Option<&Delivery>) {
        let Some(d) = self.nodes.iter().position(|n| n.id == dst) else { return };
        let Some(f) = self.frames.get_mut(&m) else { return };
        f.undecided = f.undecided.saturating_sub(1);
        let (src, to, unicast_here) = (f.src, f.dst, f.dst == dst.get() && !f.settled);
        if unicast_here {
            f.settled = true;
        }
        let payload = match (delivered, f.undecided == 0) {
            (_, true) => self.frames.remove(&m).map(|f| f.payload).unwrap_or_default(),
            (Some(_), false) if to == BROADCAST || to == dst.get() => f.payload.clone(),
            _ => Vec::new(),
        };
        let id = FrameId(m);
        match delivered {
            Some(dv) if to == BROADCAST || to == dst.get() => {
                let link = self.channel.profile().link(self.nodes[src].id, dst);
                let meta = RxMeta {
                    propagation_time_s: match link.propagation {
                        Propagation::Fixed { delay_s } => Some(delay_s),
                        Propagation::Distance => None,
                    },
                    duration_s: self.channel.airtime(dv.bytes),
                    ack_requested: Some(to != BROADCAST),
                    ..RxMeta::default()
                };
                let rx = Received { src: dv.src.get(), dst: to, at, payload, meta };
                self.nodes[d].events.push(ModemEvent::Received(rx));
                if unicast_here {
                    self.nodes[src].events.push(ModemEvent::Delivered { id, at });
                }
            }
            None if unicast_here => {
                self.nodes[src].events.push(ModemEvent::Failed { id, at, reason: FailReason::NotAcknowledged });
            }
            _ => {}
        }
    }
}

/// The distance (m) between `a` and `b` at `t` from the latest positions in force (NaN when unknown).
fn distance(positions: &[Positions], a: VehicleId, b: VehicleId, t: f64) -> f64 {
    let k = positions.partition_point(|(from, _)| *from <= t);
    let Some((_, xy)) = k.checked_sub(1).and_then(|k| positions.get(k)) else { return f64::NAN };
    match (xy.get(&a), xy.get(&b)) {
        (Some(pa), Some(pb)) => (pa.0 - pb.0).hypot(pa.1 - pb.1),
        _ => f64::NAN,
    }
}

impl Modem for EmulatedModem {
    fn address(&self) -> u16 {
        self.id.get()
    }

    fn send(&mut self, now: f64, dst: u16, payload: &[u8]) -> Result<FrameId, ModemError> {
        self.water.borrow_mut().send(self.ix, now, dst, payload)
    }

    fn poll(&mut self, now: f64) -> Vec<ModemEvent> {
        self.water.borrow_mut().poll(self.ix, now)
    }

    fn max_payload(&self) -> usize {
        self.water.borrow().max_payload
    }

    fn pending(&self) -> usize {
        self.water.borrow().nodes.get(self.ix).map_or(0, |n| n.pending.len())
    }
}

impl Drop for EmulatedModem {
    fn drop(&mut self) {
        if let Ok(mut w) = self.water.try_borrow_mut()
            && let Some(n) = w.nodes.get_mut(self.ix)
        {
            n.claimed = false;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::links::load_profile;

    fn ids(n: u16) -> Vec<VehicleId> {
        (1..=n).map(|i| VehicleId::new(i64::from(i)).unwrap()).collect()
    }

    /// `n` modems 300 m apart on a line.
    fn team(profile: LinkProfile, n: u16, seed: u64) -> (EmulatedWater, Vec<EmulatedModem>) {
        let water = EmulatedWater::new(profile, &ids(n), seed).unwrap();
        water.set_positions(0.0, ids(n).into_iter().map(|v| (v, (300.0 * f64::from(v.get() - 1), 0.0)))).unwrap();
        let modems = ids(n).into_iter().map(|v| water.modem(v).unwrap()).collect();
        (water, modems)
    }

    fn received(events: &[ModemEvent]) -> Vec<&Received> {
        events.iter().filter_map(|e| if let ModemEvent::Received(r) = e { Some(r) } else { None }).collect()
    }

    /// On `ideal`, and on it with airtime, a fixed delay and processing: the bytes, the channel's own arrival
    /// time (the bare channel fed the same offer) and the metadata it knows; the sender gets `Sent` alone.
    #[test]
    fn a_broadcast_reaches_every_other_node_with_its_bytes_at_the_channels_arrival_time() {
        let mut slow = load_profile("ideal").unwrap();
        slow.airtime.preamble_s = 0.2;
        slow.propagation = Propagation::Fixed { delay_s: 0.4 };
        slow.processing_s = 0.05;
        for (profile, delay, airtime) in [(load_profile("ideal").unwrap(), 0.0, 0.0), (slow, 0.4, 0.2)] {
            let mut bare = AcousticChannel::new(profile.clone(), &ids(3), 7).unwrap();
            bare.offer(1.5, ids(3)[0], 9, 0).unwrap();
            let want = bare.advance(5.0, |_, _, _| 0.0).unwrap();
            assert_eq!(want.len(), 2);
            let (_water, mut m) = team(profile, 3, 7);
            let payload = b"a,b\r\n\x00\xffOK".to_vec();
            let id = m[0].send(1.5, BROADCAST, &payload).unwrap();
            for (node, arrival) in [(1, want[0].arrival), (2, want[1].arrival)] {
                assert!(arrival >= 1.5 + delay + airtime);
                let (propagation_time_s, duration_s, ack_requested) = (Some(delay), Some(airtime), Some(false));
                let meta = RxMeta { propagation_time_s, duration_s, ack_requested, ..RxMeta::default() };
                let rx = Received { src: 1, dst: BROADCAST, at: arrival, payload: payload.clone(), meta };
                assert_eq!(m[node].poll(5.0), vec![ModemEvent::Received(rx)]);
            }
            assert_eq!(m[0].poll(5.0), vec![ModemEvent::Sent { id, at: 1.5 }]);
            assert_eq!((m[0].pending(), m[0].poll(9.0)), (0, vec![]));
        }
    }

    /// 1 → 2: delivered at 1, received at 2; 3 hears it on the channel but gets nothing.
    #[test]
    fn a_unicast_is_delivered_to_its_destination_alone() {
        let (water, mut m) = team(load_profile("ideal").unwrap(), 3, 1);
        let id = m[0].send(0.0, 2, b"to two").unwrap();
        assert_eq!(m[0].pending(), 1);
        assert_eq!(m[0].poll(1.0), vec![ModemEvent::Delivered { id, at: 0.0 }]);
        let at2 = m[1].poll(1.0);
        let rx = received(&at2);
        assert_eq!((at2.len(), rx[0].src, rx[0].dst, rx[0].payload.as_slice()), (1, 1, 2, &b"to two"[..]));
        assert_eq!(rx[0].meta.ack_requested, Some(true));
        assert_eq!(m[2].poll(1.0), vec![]);
        assert_eq!(water.with_channel(|c| c.stats(ids(3)[0], ids(3)[2]).map(|s| s.delivered)), Some(1));
        assert_eq!((m[0].pending(), water.in_flight()), (0, 0));
    }

    type Events = Vec<ModemEvent>;

    /// Sender, destination (`BROADCAST` or a node), payload → frame id.
    type Log = BTreeMap<Vec<u8>, (usize, u16, FrameId)>;

    /// Three EvoLogics modems (loss, collisions, half-duplex, a queue of 4 evicting the oldest), bursts of
    /// frames of all three, polled every 0.3 s, then drained.
    fn lossy_run(seed: u64, every: u64) -> (Vec<Vec<ModemEvent>>, Log) {
        let (water, mut m) = team(load_profile("evologics-s2c-im").unwrap(), 3, seed);
        let (mut log, mut events) = (Log::new(), vec![Vec::new(); 3]);
        for k in 0..300u64 {
            let s = (k % 3) as usize;
            let dst = if k % 4 == 0 { BROADCAST } else { ((s + 1 + (k / 3) as usize % 2) % 3 + 1) as u16 };
            for b in 0..if k % 25 == 0 { 6 } else { 1 } {
                let payload: Vec<u8> = [&k.to_le_bytes()[..], &[b; 12]].concat();
                log.insert(payload.clone(), (s, dst, m[s].send(k as f64 * 0.3, dst, &payload).unwrap()));
            }
            for (i, mi) in m.iter_mut().enumerate().filter(|_| (k + 1) % every == 0) {
                events[i].extend(mi.poll((k + 1) as f64 * 0.3));
            }
        }
        for (i, mi) in m.iter_mut().enumerate() {
            events[i].extend(mi.poll(500.0));
            assert_eq!(mi.pending(), 0);
        }
        assert_eq!(water.in_flight(), 0);
        (events, log)
    }

    #[test]
    fn over_a_lossy_channel_every_frame_ends_once_and_the_counts_add_up() {
        let (events, log) = lossy_run(5, 1);
        let ends: Vec<(usize, &ModemEvent)> =
            events.iter().enumerate().flat_map(|(i, e)| e.iter().map(move |e| (i, e))).collect();
        let (mut delivered, mut failed, mut canceled, mut sent) = (0, 0, 0, 0);
        for &(s, dst, id) in log.values() {
            let mine: Vec<_> = ends.iter().filter(|(_, e)| e.terminal() == Some(id)).collect();
            assert_eq!(mine.len(), 1, "{id}: {mine:?}");
            assert_eq!(mine[0].0, s, "{id} settled at its sender");
            match (mine[0].1, dst == BROADCAST) {
                (ModemEvent::Delivered { .. }, false) => delivered += 1,
                (ModemEvent::Sent { .. }, true) => sent += 1,
                (ModemEvent::Failed { reason: FailReason::NotAcknowledged, .. }, false) => failed += 1,
                (ModemEvent::Failed { reason: FailReason::Canceled, .. }, _) => canceled += 1,
                (other, _) => panic!("{id} to {dst}: {other:?}"),
            }
        }
        assert_eq!(ends.iter().filter(|(_, e)| e.terminal().is_some()).count(), log.len());
        let mut unicast_received = 0;
        for (i, evs) in events.iter().enumerate() {
            assert!(evs.windows(2).all(|w| w[0].at() <= w[1].at()), "node {i}: out of time order");
            for r in received(evs) {
                let &(s, dst, _) = &log[&r.payload];
                assert_eq!((r.src, r.dst), (s as u16 + 1, dst));
                assert!(dst == BROADCAST || dst == i as u16 + 1, "node {i} got a frame for {dst}");
                unicast_received += usize::from(dst != BROADCAST);
            }
        }
        let unicasts = log.values().filter(|v| v.1 != BROADCAST).count();
        assert_eq!(unicast_received, delivered);
        assert_eq!(unicast_received + failed + canceled + sent, log.len());
        assert!(unicasts > delivered + failed, "some unicasts evicted from the queue");
        assert!(delivered > 0 && failed > 0 && canceled > 0 && sent > 0, "{delivered} {failed} {canceled} {sent}");
        assert_eq!(lossy_run(5, 1).0, events, "same seed, same events");
        assert_eq!(lossy_run(5, 7).0, events, "however often the nodes poll");
        assert_ne!(lossy_run(6, 1).0, events, "the seed matters");
    }

    #[test]
    fn what_the_modem_cannot_send_is_refused_at_once() {
        let (water, mut m) = team(load_profile("evologics-s2c-im").unwrap(), 2, 1);
        assert_eq!(m[0].max_payload(), 64);
        assert_eq!(m[0].send(0.0, 2, &[1; 65]), Err(ModemError::PayloadTooLarge { len: 65, max: 64 }));
        assert_eq!(m[0].send(0.0, 1, b"me"), Err(ModemError::InvalidAddress { dst: 1, max: 2 }));
        assert_eq!(m[0].send(0.0, 9, b"who"), Err(ModemError::InvalidAddress { dst: 9, max: 2 }));
        assert_eq!(m[0].send(0.0, 2, b""), Err(ModemError::EmptyPayload));
        assert!(matches!(m[0].send(f64::NAN, 2, b"x"), Err(ModemError::InvalidTime(_))));
        assert!(m[0].send(0.0, 2, &[1; 64]).is_ok() && m[0].pending() == 1);
        assert_eq!(water.with_channel(|c| c.node_stats(ids(2)[0]).map(|s| (s.offered, s.too_large))), Some((1, 0)));
        let (_, mut ideal) = team(load_profile("ideal").unwrap(), 2, 1);
        let len = DEFAULT_MAX_PAYLOAD + 1;
        assert_eq!(ideal[0].send(0.0, 2, &vec![0; len]), Err(ModemError::PayloadTooLarge { len, max: len - 1 }));
        assert_eq!(water.modem(ids(2)[0]).err(), Some(EmulatedError::Taken(ids(2)[0])));
        let v255 = VehicleId::new(255).unwrap();
        assert!(matches!(EmulatedWater::new(LinkProfile::ideal(), &[v255], 1), Err(EmulatedError::BroadcastId(_))));
    }

    /// `Sent` when the frame goes on air: the second of two frames offered together waits for the first,
    /// and is seen to go on air when it does, however seldom the sender polls.
    #[test]
    fn a_queued_broadcast_is_sent_when_it_goes_on_air() {
        let (water, mut m) = team(load_profile("evologics-s2c-im").unwrap(), 2, 1);
        let first = m[0].send(1.0, BROADCAST, &[1; 18]).unwrap();
        let second = m[0].send(1.0, BROADCAST, &[2; 18]).unwrap();
        let airtime = water.with_channel(|c| c.airtime(18)).unwrap();
        let sent = [ModemEvent::Sent { id: first, at: 1.0 }, ModemEvent::Sent { id: second, at: 1.0 + airtime }];
        assert_eq!(m[0].poll(30.0), sent);
        assert_eq!(received(&m[1].poll(30.0)).len(), 2);
    }

    /// Written against the trait alone: `a` sends to `b`, both are polled until `a`'s frame has ended.
    fn exchange<M: Modem>(a: &mut M, b: &mut M, now: f64, payload: &[u8]) -> (FrameId, Events, Events) {
        let id = a.send(now, b.address(), payload).unwrap_or(FrameId(u64::MAX));
        let (mut at_a, mut at_b, mut t) = (Vec::new(), Vec::new(), now);
        while a.pending() > 0 && t < now + 60.0 {
            t += 0.25;
            at_a.extend(a.poll(t));
            at_b.extend(b.poll(t));
        }
        (id, at_a, at_b)
    }

    /// The generic helper runs on the emulated modem; the delay is the EvoLogics airtime of 5 bytes, 300 m
    /// of propagation and the decoding time.
    #[test]
    fn generic_code_drives_the_emulated_modem() {
        let mut lossless = load_profile("evologics-s2c-im").unwrap();
        lossless.loss = Default::default();
        let (_water, mut m) = team(lossless, 2, 3);
        let (left, right) = m.split_at_mut(1);
        let (id, at_a, at_b) = exchange(&mut left[0], &mut right[0], 2.0, b"hello");
        let at = 2.0 + (0.15 + 40.0 / 720.0) + 300.0 / 1500.0 + 0.05;
        let [ModemEvent::Delivered { id: got, at: t }] = at_a.as_slice() else { panic!("{at_a:?}") };
        assert!(*got == id && (t - at).abs() < 1e-9, "{at_a:?}");
        let rx: Vec<(f64, &[u8])> = received(&at_b).iter().map(|r| (r.at, r.payload.as_slice())).collect();
        assert_eq!(rx, [(*t, &b"hello"[..])]);
    }
}
