//! Modem profiles: typed, validated configuration of the channel engine (one TOML file per profile in
//! `configs/links/`). Every field is documented in the module README; validation errors name the field.

pub use super::check::ProfileError;
use super::check::{nonneg, perr, positive, prob, range};
use super::physics::Physics;
pub use super::share_period::SharePeriod;
use auv_plant::VehicleId;
use serde::{Deserialize, Serialize};

/// A complete modem profile.
///
/// ```toml
/// name = "evologics-s2c-im"
/// max_payload = 64            # bytes; omit for unlimited
/// processing_s = 0.05         # receiver decode delay after the last bit
/// sound_speed_mps = 1500.0
/// half_duplex = true
/// collisions = "destructive"  # or "none"
/// range_m = 1000.0            # omit for unlimited
/// airtime = { preamble_s = 0.15, bitrate_bps = 720.0 }
/// propagation = { model = "distance" }
/// queue = { capacity = 4, policy = "drop-oldest" }
/// loss = { bernoulli = 0.02, gilbert_elliott = { mean_good_s = 60.0, mean_bad_s = 4.0, loss_good = 0.0, loss_bad = 0.7 } }
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkProfile {
    /// Profile name (free text, used in reports).
    pub name: String,
    /// Free text: where the numbers come from.
    #[serde(default)]
    pub description: String,
    /// Largest payload per packet [bytes]; `None` = unlimited. Larger messages are rejected at send.
    #[serde(default)]
    pub max_payload: Option<usize>,
    /// Time on air of a packet.
    #[serde(default)]
    pub airtime: Airtime,
    /// Receiver processing (decode) delay after the last bit arrives [s].
    #[serde(default)]
    pub processing_s: f64,
    /// Speed of sound [m/s] for distance-based propagation.
    #[serde(default = "default_sound_speed")]
    pub sound_speed_mps: f64,
    /// Propagation delay model.
    #[serde(default)]
    pub propagation: Propagation,
    /// A modem cannot receive while it transmits.
    #[serde(default)]
    pub half_duplex: bool,
    /// What overlapping arrivals at one receiver do.
    #[serde(default)]
    pub collisions: CollisionModel,
    /// Receivers farther than this [m] hear nothing; `None` = unlimited.
    #[serde(default)]
    pub range_m: Option<f64>,
    /// Bounded transmit queue.
    #[serde(default)]
    pub queue: QueueConfig,
    /// Random packet loss.
    #[serde(default)]
    pub loss: LossConfig,
    /// Optional TDMA medium access; without it a modem transmits as soon as it is idle (ALOHA).
    #[serde(default)]
    pub tdma: Option<Tdma>,
    /// Scheduled outages and deaf / mute nodes.
    #[serde(default)]
    pub outages: Vec<Outage>,
    /// Per-directed-link overrides of the receiver-side parameters.
    #[serde(default)]
    pub links: Vec<LinkOverride>,
    /// How often a team's vehicles can offer their shares on this modem (documented with the profile: a
    /// period in seconds that fits the airtime, or `"slot"` for once per own TDMA slot). A scenario's
    /// `links.share_period` overrides it; without either, a share is offered every step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub share_period: Option<SharePeriod>,
    /// The physical layer (sonar equation, SINR, BER/PER; `physics/`): on when present with `enabled`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physics: Option<Physics>,
}

fn default_sound_speed() -> f64 {
    1500.0
}

/// Airtime of a packet: `preamble_s + 8·bytes / bitrate_bps`, or a per-size table (frames are padded to the
/// smallest entry that holds the payload). All defaults: zero airtime.
///
/// ```toml
/// airtime = { preamble_s = 0.15, bitrate_bps = 720.0 }
/// airtime = { table = [{ bytes = 32, seconds = 3.2 }] }
/// ```
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Airtime {
    /// Fixed part [s]: preamble, synchronisation, header.
    #[serde(default)]
    pub preamble_s: f64,
    /// Payload bit rate [bit/s]; `None` = payload bits take no time.
    #[serde(default)]
    pub bitrate_bps: Option<f64>,
    /// Per-size table, sorted by `bytes`; excludes `preamble_s` / `bitrate_bps`.
    #[serde(default)]
    pub table: Option<Vec<AirtimeEntry>>,
}

/// One frame size of a per-size airtime table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirtimeEntry {
    /// Frame payload capacity [bytes].
    pub bytes: usize,
    /// Time on air of such a frame [s].
    pub seconds: f64,
}

impl Airtime {
    /// Airtime [s] of a payload of `bytes`, or `None` when no table entry is large enough.
    pub fn of(&self, bytes: usize) -> Option<f64> {
        match &self.table {
            Some(t) => t.iter().find(|e| e.bytes >= bytes).map(|e| e.seconds),
            None => Some(self.preamble_s + self.bitrate_bps.map_or(0.0, |r| 8.0 * bytes as f64 / r)),
        }
    }

    /// Bytes on air for a payload of `bytes`: the table frame that holds it (padded), else the payload.
    pub fn frame_bytes(&self, bytes: usize) -> usize {
        self.table.as_ref().and_then(|t| t.iter().find(|e| e.bytes >= bytes)).map_or(bytes, |e| e.bytes)
    }

    fn validate(&self, field: &str) -> Result<(), ProfileError> {
        if let Some(t) = &self.table {
            if self.preamble_s != 0.0 || self.bitrate_bps.is_some() {
                return Err(perr(field, "give either `table` or `preamble_s`/`bitrate_bps`, not both"));
            }
            if t.is_empty() {
                return Err(perr(format!("{field}.table"), "is empty: add at least one { bytes, seconds } entry"));
            }
            for (i, e) in t.iter().enumerate() {
                if e.bytes == 0 {
                    return Err(perr(format!("{field}.table[{i}].bytes"), "must be ≥ 1"));
                }
                nonneg(&format!("{field}.table[{i}].seconds"), e.seconds)?;
                if i > 0 && (e.bytes <= t[i - 1].bytes || e.seconds < t[i - 1].seconds) {
                    return Err(perr(
                        format!("{field}.table[{i}]"),
                        "entries must be sorted by strictly increasing `bytes` with non-decreasing `seconds`",
                    ));
                }
            }
        } else {
            nonneg(&format!("{field}.preamble_s"), self.preamble_s)?;
            if let Some(r) = self.bitrate_bps
                && !(r.is_finite() && r > 0.0)
            {
                return Err(perr(format!("{field}.bitrate_bps"), format!("{r}: must be a finite number > 0")));
            }
        }
        Ok(())
    }
}

/// Propagation delay model.
///
/// ```toml
/// propagation = { model = "distance" }              # distance / sound_speed_mps
/// propagation = { model = "fixed", delay_s = 0.4 }  # a constant, whatever the geometry
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Propagation {
    /// Delay = distance / sound speed, with the distance supplied by the caller (ground truth).
    #[default]
    Distance,
    /// A fixed delay [s].
    Fixed {
        /// The delay [s].
        delay_s: f64,
    },
}

/// What overlapping arrivals at one receiver do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CollisionModel {
    /// Arrivals never interfere (an idealised multi-user receiver).
    #[default]
    None,
    /// Simple model: any two audible arrivals that overlap in time at a receiver are both lost.
    Destructive,
}

/// Which packet a full queue sacrifices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QueuePolicy {
    /// Evict the oldest waiting packet (keeps the freshest state: usually right for control).
    #[default]
    DropOldest,
    /// Reject the new packet (keeps order and age of what is queued).
    DropNewest,
}

/// Bounded transmit queue of each modem. The packet on air is not counted.
///
/// ```toml
/// queue = { capacity = 4, policy = "drop-oldest" }   # omit capacity for unbounded
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QueueConfig {
    /// Packets that may wait for the modem; `None` = unbounded.
    #[serde(default)]
    pub capacity: Option<usize>,
    /// Which packet to drop when full.
    #[serde(default)]
    pub policy: QueuePolicy,
}

/// Random loss of a packet at a receiver: Bernoulli and/or Gilbert–Elliott, drawn independently (a packet
/// survives only if it survives both).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossConfig {
    /// Independent per-packet loss probability.
    #[serde(default)]
    pub bernoulli: f64,
    /// Bursty loss from a two-state channel.
    #[serde(default)]
    pub gilbert_elliott: Option<GilbertElliott>,
}

impl LossConfig {
    fn validate(&self, field: &str) -> Result<(), ProfileError> {
        prob(&format!("{field}.bernoulli"), self.bernoulli)?;
        if let Some(g) = &self.gilbert_elliott {
            let f = format!("{field}.gilbert_elliott");
            positive(&format!("{f}.mean_good_s"), g.mean_good_s)?;
            positive(&format!("{f}.mean_bad_s"), g.mean_bad_s)?;
            prob(&format!("{f}.loss_good"), g.loss_good)?;
            prob(&format!("{f}.loss_bad"), g.loss_bad)?;
        }
        Ok(())
    }
}

/// Gilbert–Elliott channel in continuous time: the link alternates between a good and a bad state with
/// exponentially distributed sojourns of the given means; a packet is lost with the loss probability of the
/// state the link is in when the packet goes on air. The long-run bad fraction is
/// π_B = mean_bad_s / (mean_good_s + mean_bad_s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GilbertElliott {
    /// Mean duration of a good period [s].
    pub mean_good_s: f64,
    /// Mean duration of a bad period (a burst) [s].
    pub mean_bad_s: f64,
    /// Loss probability in the good state.
    #[serde(default)]
    pub loss_good: f64,
    /// Loss probability in the bad state.
    #[serde(default = "one")]
    pub loss_bad: f64,
}

fn one() -> f64 {
    1.0
}

/// TDMA: time is cut into frames of `order.len()` slots of `slot_s`; a node transmits only inside a slot it
/// owns, and a packet must end `guard_s` before its slot ends (the guard absorbs propagation).
///
/// ```toml
/// tdma = { slot_s = 4.0, guard_s = 0.8 }                   # one slot per node, in team order
/// tdma = { slot_s = 4.0, guard_s = 0.8, order = [1, 2, 1, 3] }
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tdma {
    /// Slot length [s].
    pub slot_s: f64,
    /// Guard at the end of each slot [s].
    #[serde(default)]
    pub guard_s: f64,
    /// Owner of each slot of a frame; omitted: one slot per node in the order the team is given.
    #[serde(default)]
    pub order: Option<Vec<VehicleId>>,
}

/// A scheduled outage: receptions overlapping `[start, end)` on the matching links are lost. `src` and `dst`
/// select the links (omitted = any): `dst` alone makes a node deaf, `src` alone makes it mute, both select one
/// directed link, neither silences the whole channel.
///
/// ```toml
/// [[outages]]
/// start = 10.0
/// end = 25.0
/// dst = 3      # vehicle 3 hears nothing for 15 s
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Outage {
    /// Start [s].
    pub start: f64,
    /// End [s] (may be `inf`).
    pub end: f64,
    /// Sender selected; omitted = any.
    #[serde(default)]
    pub src: Option<VehicleId>,
    /// Receiver selected; omitted = any.
    #[serde(default)]
    pub dst: Option<VehicleId>,
}

impl Outage {
    /// Whether this outage covers the link `src → dst`.
    pub fn covers(&self, src: VehicleId, dst: VehicleId) -> bool {
        self.src.is_none_or(|s| s == src) && self.dst.is_none_or(|d| d == dst)
    }

    /// Whether the closed reception interval `[a, b]` meets `[start, end)`.
    pub fn overlaps(&self, a: f64, b: f64) -> bool {
        a < self.end && self.start <= b
    }
}

/// Overrides of the receiver-side parameters of one directed link `src → dst` (transmitter-side ones —
/// payload, airtime, queue, TDMA — belong to the sending modem and are the profile's).
///
/// ```toml
/// [[links]]
/// src = 1
/// dst = 4
/// range_m = 300.0
/// loss = { bernoulli = 0.3 }
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkOverride {
    /// Sender.
    pub src: VehicleId,
    /// Receiver.
    pub dst: VehicleId,
    /// Propagation model of this link.
    #[serde(default)]
    pub propagation: Option<Propagation>,
    /// Processing delay at this receiver [s].
    #[serde(default)]
    pub processing_s: Option<f64>,
    /// Range cut-off [m] (`inf` lifts the profile's).
    #[serde(default)]
    pub range_m: Option<f64>,
    /// Loss of this link (replaces the profile's loss as a whole).
    #[serde(default)]
    pub loss: Option<LossConfig>,
}

/// The receiver-side parameters of one directed link, after overrides.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkParams {
    /// Propagation model.
    pub propagation: Propagation,
    /// Processing delay [s].
    pub processing_s: f64,
    /// Range cut-off [m] (infinite = none).
    pub range_m: f64,
    /// Loss.
    pub loss: LossConfig,
}

fn propagation(field: &str, p: &Propagation) -> Result<(), ProfileError> {
    match p {
        Propagation::Distance => Ok(()),
        Propagation::Fixed { delay_s } => nonneg(&format!("{field}.delay_s"), *delay_s),
    }
}

impl LinkProfile {
    /// Parses and validates a profile from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, ProfileError> {
        let p: Self = toml::from_str(text).map_err(|e| crate::field::from_toml(Some(text), &e))?;
        p.validate()?;
        Ok(p)
    }

    /// Reads, parses and validates a profile file.
    pub fn load(path: &std::path::Path) -> Result<Self, ProfileError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| perr(path.display().to_string(), format!("cannot read the profile: {e}")))?;
        Self::from_toml_str(&text)
    }

    /// Whether this profile behaves as [`LinkProfile::ideal`] whatever its name: every field but the name
    /// and description equal (a renamed ideal profile is ideal; an "ideal" with a loss rate is not).
    pub fn is_ideal(&self) -> bool {
        let named = Self {
            name: self.name.clone(),
            description: self.description.clone(),
            share_period: self.share_period,
            ..Self::ideal()
        };
        *self == named
    }

    /// The thesis's assumption: instant, lossless, unlimited payload, no medium contention.
    pub fn ideal() -> Self {
        Self {
            name: "ideal".into(),
            description: String::new(),
            max_payload: None,
            airtime: Airtime::default(),
            processing_s: 0.0,
            sound_speed_mps: default_sound_speed(),
            propagation: Propagation::Fixed { delay_s: 0.0 },
            half_duplex: false,
            collisions: CollisionModel::None,
            range_m: None,
            queue: QueueConfig::default(),
            loss: LossConfig::default(),
            tdma: None,
            outages: Vec::new(),
            links: Vec::new(),
            share_period: None,
            physics: None,
        }
    }

    /// The largest payload a packet can carry (the tighter of `max_payload` and the airtime table).
    pub fn payload_limit(&self) -> Option<usize> {
        let table = self.airtime.table.as_ref().and_then(|t| t.last()).map(|e| e.bytes);
        match (self.max_payload, table) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// The physical layer, if the profile has one and it is on.
    pub fn physical(&self) -> Option<&Physics> {
        self.physics.as_ref().filter(|p| p.enabled)
    }

    /// Bits on air of a packet of `bytes` payload under the physical layer: 8 × its frame plus the overhead.
    pub fn frame_bits(&self, bytes: usize) -> f64 {
        let overhead = self.physics.as_ref().map_or(0, |p| p.overhead_bits);
        8.0 * self.airtime.frame_bytes(bytes) as f64 + f64::from(overhead)
    }

    /// Airtime [s] of the largest packet, if payloads are bounded.
    pub fn max_airtime(&self) -> Option<f64> {
        self.payload_limit().and_then(|n| self.airtime.of(n))
    }

    /// Checks ranges and combinations that do not depend on the team.
    pub fn validate(&self) -> Result<(), ProfileError> {
        if self.name.trim().is_empty() {
            return Err(perr("name", "must not be empty"));
        }
        if self.max_payload == Some(0) {
            return Err(perr("max_payload", "must be ≥ 1 byte (omit it for unlimited)"));
        }
        self.airtime.validate("airtime")?;
        if let (Some(m), Some(last)) = (self.max_payload, self.airtime.table.as_ref().and_then(|t| t.last()))
            && m > last.bytes
        {
            return Err(perr(
                "max_payload",
                format!(
                    "{m} B exceeds the largest airtime table frame ({} B): lower it or extend the table",
                    last.bytes
                ),
            ));
        }
        nonneg("processing_s", self.processing_s)?;
        positive("sound_speed_mps", self.sound_speed_mps)?;
        propagation("propagation", &self.propagation)?;
        if let Some(r) = self.range_m {
            range("range_m", r)?;
        }
        self.loss.validate("loss")?;
        if let Some(t) = &self.tdma {
            positive("tdma.slot_s", t.slot_s)?;
            nonneg("tdma.guard_s", t.guard_s)?;
            if t.guard_s >= t.slot_s {
                return Err(perr("tdma.guard_s", "must be shorter than tdma.slot_s"));
            }
            let Some(a) = self.max_airtime() else {
                return Err(perr("max_payload", "TDMA needs a bounded payload so that every packet fits a slot"));
            };
            if a > t.slot_s - t.guard_s + 1e-9 {
                return Err(perr(
                    "tdma.slot_s",
                    format!(
                        "a full packet takes {a} s on air but a slot leaves {} s: lengthen the slot or shrink the guard",
                        t.slot_s - t.guard_s
                    ),
                ));
            }
            if t.order.as_ref().is_some_and(|o| o.is_empty()) {
                return Err(perr("tdma.order", "is empty: list the owner of each slot, or omit it"));
            }
        }
        match self.share_period {
            Some(SharePeriod::Seconds(p)) if !(p.is_finite() && p > 0.0) => {
                return Err(perr("share_period", format!("{p}: must be a positive number of seconds, or \"slot\"")));
            }
            Some(SharePeriod::Slot) if self.tdma.is_none() => {
                return Err(perr("share_period", "\"slot\" needs TDMA (tdma = { slot_s, guard_s }): give seconds"));
            }
            _ => {}
        }
        if let Some(p) = &self.physics {
            p.validate("physics")?;
        }
        for (i, o) in self.outages.iter().enumerate() {
            if !o.start.is_finite() {
                return Err(perr(format!("outages[{i}].start"), format!("{}: must be finite", o.start)));
            }
            if o.end.is_nan() || o.end <= o.start {
                return Err(perr(format!("outages[{i}].end"), format!("{}: must be after start ({})", o.end, o.start)));
            }
        }
        for (i, l) in self.links.iter().enumerate() {
            let f = format!("links[{i}]");
            if l.src == l.dst {
                return Err(perr(format!("{f}.dst"), "a link joins two different nodes"));
            }
            if self.links[..i].iter().any(|m| m.src == l.src && m.dst == l.dst) {
                return Err(perr(f, format!("a second override of link {} → {}: merge them", l.src, l.dst)));
            }
            if let Some(p) = &l.propagation {
                propagation(&format!("{f}.propagation"), p)?;
            }
            if let Some(p) = l.processing_s {
                nonneg(&format!("{f}.processing_s"), p)?;
            }
            if let Some(r) = l.range_m {
                range(&format!("{f}.range_m"), r)?;
            }
            if let Some(loss) = &l.loss {
                loss.validate(&format!("{f}.loss"))?;
            }
        }
        Ok(())
    }

    /// The receiver-side parameters of `src → dst` after overrides.
    pub fn link(&self, src: VehicleId, dst: VehicleId) -> LinkParams {
        let mut p = LinkParams {
            propagation: self.propagation,
            processing_s: self.processing_s,
            range_m: self.range_m.unwrap_or(f64::INFINITY),
            loss: self.loss,
        };
        if let Some(o) = self.links.iter().find(|l| l.src == src && l.dst == dst) {
            p.propagation = o.propagation.unwrap_or(p.propagation);
            p.processing_s = o.processing_s.unwrap_or(p.processing_s);
            p.range_m = o.range_m.unwrap_or(p.range_m);
            p.loss = o.loss.unwrap_or(p.loss);
        }
        p
    }
}

#[cfg(test)]
mod tests;
