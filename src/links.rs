//! The acoustic link layer of a run: the pure channel engine of `auv_agents::link` fed with every unit's
//! share, in lockstep sim time, with distances from the plant's ground truth.
//!
//! Step k: [`LinkLayer::receive`] advances the channel to k·T_s and hands out what has arrived (each share
//! keeps its send step, so the controller sees its age); after the units have decided,
//! [`LinkLayer::transmit`] offers their shares at k·T_s in vehicle order. Every receiver of a distributed
//! run holds its own copy of the same engine and feeds it the same transmissions, so all copies agree with
//! the in-process run packet for packet; each copy keeps the deliveries addressed to its own vehicle.

use auv_agents::controller::Share;
use auv_agents::link::{AcousticChannel, LinkProfile, LinkStats, SendError, frame};
use auv_plant::VehicleId;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The built-in modem profiles (configs/links/), so a scenario can name one without a file.
pub const BUILT_IN: &[(&str, &str)] = &[
    ("ideal", include_str!("../configs/links/ideal.toml")),
    ("evologics-s2c-im", include_str!("../configs/links/evologics-s2c-im.toml")),
    ("whoi-umodem-fsk", include_str!("../configs/links/whoi-umodem-fsk.toml")),
    ("wl-m64", include_str!("../configs/links/wl-m64.toml")),
];

/// A share that reached a receiver.
#[derive(Debug, Clone, PartialEq)]
pub struct Arrival {
    /// Receiver.
    pub dst: VehicleId,
    /// Sender.
    pub src: VehicleId,
    /// Step the sender sent it at.
    pub sent_step: u64,
    /// Content.
    pub share: Share,
}

/// Per-link figures for metrics.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkReport {
    /// Profile name.
    pub profile: String,
    /// Team totals over every directed link.
    pub totals: LinkStats,
    /// Every directed link `src → dst`.
    pub links: Vec<LinkRow>,
    /// Shares rejected at send (larger than the modem's payload).
    pub too_large: u64,
    /// Encoded size of the largest share offered [bytes] (its compact acoustic frame,
    /// [`auv_agents::link::frame`]).
    pub largest_share_bytes: usize,
    /// Shares the frame format could not carry (non-finite numbers, counts beyond a field); not sent.
    #[serde(default)]
    pub unencodable: u64,
}

/// One directed link's counters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkRow {
    /// Sender.
    pub src: VehicleId,
    /// Receiver.
    pub dst: VehicleId,
    /// Counters.
    #[serde(flatten)]
    pub stats: LinkStats,
    /// Mean delay [s].
    pub mean_delay_s: Option<f64>,
}

/// The link layer.
pub struct LinkLayer {
    channel: AcousticChannel,
    ts: f64,
    in_flight: BTreeMap<u64, (VehicleId, u64, Share)>,
    positions: Vec<BTreeMap<VehicleId, (f64, f64)>>,
    too_large: u64,
    unencodable: u64,
    largest: usize,
    share_every: u64,
    ids: Vec<VehicleId>,
}

impl LinkLayer {
    /// A layer for `ids` under `profile`, random draws keyed by `seed`.
    /// Agents offer a share only every `share_every` steps (the others are not sent at all).
    pub fn new(profile: LinkProfile, ids: &[VehicleId], seed: u64, ts: f64, share_every: u64) -> Result<Self, String> {
        let channel = AcousticChannel::new(profile, ids, seed).map_err(|e| e.to_string())?;
        Ok(Self {
            channel,
            ts,
            share_every: share_every.max(1),
            ids: ids.to_vec(),
            in_flight: BTreeMap::new(),
            positions: Vec::new(),
            too_large: 0,
            unencodable: 0,
            largest: 0,
        })
    }

    /// Records the true horizontal positions of step k (used for propagation delay and range).
    pub fn set_positions(&mut self, k: u64, xy: impl IntoIterator<Item = (VehicleId, (f64, f64))>) {
        let k = k as usize;
        if self.positions.len() <= k {
            self.positions.resize(k + 1, BTreeMap::new());
        }
        self.positions[k] = xy.into_iter().collect();
    }

    /// Advances the channel to step k and returns what arrived by then.
    pub fn receive(&mut self, k: u64) -> Vec<Arrival> {
        let until = k as f64 * self.ts;
        let (positions, ts) = (&self.positions, self.ts);
        let Ok(list) = self.channel.advance(until, |a, b, t| distance(positions, ts, a, b, t)) else {
            return Vec::new();
        };
        list.into_iter()
            .filter_map(|d| {
                self.in_flight.get(&d.msg_id).map(|(src, step, share)| Arrival {
                    dst: d.dst,
                    src: *src,
                    sent_step: *step,
                    share: share.clone(),
                })
            })
            .collect()
    }

    /// Offers `src`'s share of step k as its compact acoustic frame; what arrives is the share as the frame
    /// carries it (rounded to f32). A frame larger than the modem's payload is rejected and counted; a share
    /// the frame cannot carry is counted as unencodable and not sent.
    pub fn transmit(&mut self, k: u64, src: VehicleId, share: Share) -> Result<(), SendError> {
        // Agents take turns: agent i offers at steps ≡ i·n/N (mod n), so that half-duplex modems are not all
        // transmitting (and deaf) at the same moment.
        let idx = self.ids.iter().position(|v| *v == src).unwrap_or(0) as u64;
        let phase = idx * self.share_every / self.ids.len().max(1) as u64;
        if k % self.share_every != phase {
            return Ok(());
        }
        let Ok((bytes, share)) = frame::quantize(src, k, &share) else {
            self.unencodable += 1;
            return Ok(());
        };
        let len = bytes.len();
        self.largest = self.largest.max(len);
        let msg_id = (k << 16) | u64::from(src.get());
        let r = self.channel.offer(k as f64 * self.ts, src, len, msg_id);
        match r {
            Ok(()) => {
                self.in_flight.insert(msg_id, (src, k, share));
            }
            Err(SendError::TooLarge { .. }) => self.too_large += 1,
            Err(_) => {}
        }
        // Forget what can no longer arrive (anything older than the longest conceivable delay: 10 min).
        let horizon = k.saturating_sub((600.0 / self.ts) as u64);
        self.in_flight.retain(|id, _| (id >> 16) >= horizon);
        r
    }

    /// The figures for metrics.json; `only_dst` keeps the links into one receiver.
    pub fn report(&self, only_dst: Option<VehicleId>) -> LinkReport {
        let mut totals = LinkStats::default();
        let mut links = Vec::new();
        for (src, dst, s) in self.channel.link_stats() {
            if only_dst.is_some_and(|d| d != dst) {
                continue;
            }
            totals.merge(s);
            links.push(LinkRow { src, dst, stats: *s, mean_delay_s: s.mean_delay_s() });
        }
        LinkReport {
            profile: self.channel.profile().name.clone(),
            totals,
            links,
            too_large: self.too_large,
            largest_share_bytes: self.largest,
            unencodable: self.unencodable,
        }
    }
}

/// True distance between `a` and `b` at time `t`, from the positions of the step containing `t`.
fn distance(positions: &[BTreeMap<VehicleId, (f64, f64)>], ts: f64, a: VehicleId, b: VehicleId, t: f64) -> f64 {
    let Some(last) = positions.len().checked_sub(1) else { return f64::NAN };
    let k = ((t / ts + 1e-9).floor().max(0.0) as usize).min(last);
    match (positions[k].get(&a), positions[k].get(&b)) {
        (Some(pa), Some(pb)) => (pa.0 - pb.0).hypot(pa.1 - pb.1),
        _ => f64::NAN,
    }
}

impl LinkReport {
    /// Merges the reports of several receivers (each holds the links into itself).
    pub fn merge(parts: Vec<LinkReport>) -> Option<LinkReport> {
        let mut it = parts.into_iter();
        let mut acc = it.next()?;
        for p in it {
            acc.links.extend(p.links);
            acc.too_large = acc.too_large.max(p.too_large);
            acc.unencodable = acc.unencodable.max(p.unencodable);
            acc.largest_share_bytes = acc.largest_share_bytes.max(p.largest_share_bytes);
        }
        acc.links.sort_by_key(|l| (l.src, l.dst));
        let mut totals = LinkStats::default();
        for l in &acc.links {
            totals.merge(&l.stats);
        }
        acc.totals = totals;
        Some(acc)
    }
}

/// Loads a profile by built-in name or file path.
pub fn load_profile(name_or_path: &str) -> Result<LinkProfile, String> {
    if let Some((_, text)) = BUILT_IN.iter().find(|(n, _)| *n == name_or_path) {
        return LinkProfile::from_toml_str(text).map_err(|e| e.to_string());
    }
    let p = std::path::Path::new(name_or_path);
    if p.exists() {
        return LinkProfile::load(p).map_err(|e| e.to_string());
    }
    let names: Vec<&str> = BUILT_IN.iter().map(|(n, _)| *n).collect();
    Err(format!("unknown link profile {name_or_path:?}: use one of {} or a path to a profile file", names.join(", ")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_agents::controller::Share;

    /// With `share_every` = 5 each of 5 agents offers one share per 5 steps, each on a step of its own (the
    /// half-duplex modems take turns); what arrives is the share as its frame carries it (f32).
    #[test]
    fn agents_take_turns_and_receive_the_framed_share() {
        let ids: Vec<VehicleId> = (1..=5).map(|i| VehicleId::new(i).unwrap()).collect();
        let mut l = LinkLayer::new(load_profile("ideal").unwrap(), &ids, 1, 0.2, 5).unwrap();
        let x = [0.1, 0.2, 0.3, 1.0 / 3.0, 0.0, 0.0];
        let mut sent_at = vec![Vec::new(); 5];
        for k in 0..20u64 {
            l.set_positions(k, ids.iter().map(|v| (*v, (0.0, f64::from(v.get())))));
            for id in &ids {
                l.transmit(k, *id, Share { state: Some(x), ..Share::default() }).unwrap();
            }
            for a in l.receive(k + 1) {
                if a.dst == ids[0] {
                    sent_at[ids.iter().position(|v| *v == a.src).unwrap()].push(a.sent_step);
                    assert_eq!(a.share.state.unwrap()[3], f64::from((1.0f64 / 3.0) as f32));
                }
            }
        }
        assert!(sent_at[0].is_empty(), "no self-delivery");
        for (i, steps) in sent_at.iter().enumerate().skip(1) {
            let want: Vec<u64> = (0..4).map(|c| c * 5 + i as u64).collect();
            assert_eq!(steps, &want, "agent {} sends at its own phase", i + 1);
        }
        let r = l.report(None);
        assert_eq!(r.totals.offered, 4 * 5 * 4, "4 shares per agent, 4 receivers each");
        assert_eq!(r.largest_share_bytes, 30);
    }
}
