//! The compact acoustic frame of a [`Share`]: what actually goes on air between two vehicles' modems.
//!
//! Acoustic modems carry 8–64 bytes per packet, so a share is sent as a dense binary frame rather than
//! the CBOR map the runtime uses between processes. Layout (big-endian):
//!
//! | bytes | field |
//! |---|---|
//! | 1 | version (1) |
//! | 1 | flags: bit 0 state, 1 plan, 2 Γ̂, 3 error, 4 gains, 5 leader |
//! | 2 | sender id |
//! | 2 | step k mod 2¹⁶ (the receiver's age reference) |
//! | 24 | state x_j: 6 × f32 |
//! | 1 + 13·r | plan δũ_j as r runs of (count u8, 3 × f32) — a plan held after N_c is one run |
//! | 6 | Γ̂_j: 3 × u16, Γ̂ = q / 65535 |
//! | 24 | error e_j: 6 × f32 |
//! | 2+2+1+2n+1+6+1+4·18n | gains: sender u16, round u16 (mod 2¹⁶), n u8, n ids u16, settled u8, Γ̂ 3 × u16, count check u8 (= 18n / 6), K_j 18n × f32 |
//! | 13 | leader estimate: pose of x^*(k) 3 × f32, hops u8 (< 255) |
//!
//! Numbers are rounded to f32 (relative 6e-8) and Γ̂ to 1/65535, never truncated; the receiver sees exactly
//! what [`decode`] of [`encode`] gives, which [`quantize`] computes. The semi-decentralized MPC's share is
//! 50 B (fits the 64 B EvoLogics packet), the semi-decentralized game's 60 B, a state-only share of the
//! decentralized schemes 30 B (fits the 32 B WHOI FSK frame); the leader observer adds 13 B to the
//! shares of the vehicles next to an unpinned one (mpc-semi 63 B, still one EvoLogics packet); a gain message is 222 B for a 3-vehicle
//! neighbourhood and only fits a link with larger packets. The central unit's commands to the vehicles go
//! as one broadcast command frame ([`encode_commands`], 46 B for five vehicles). Decoding is strict: a wrong version, a truncated
//! or over-long frame, non-finite numbers or a Γ̂ of 0 are errors, never panics.

use crate::controller::Share;
use crate::messages::GainMessage;
use auv_plant::VehicleId;

/// Frame format version.
pub const VERSION: u8 = 1;
const STATE: u8 = 1;
const PLAN: u8 = 2;
const GAMMA: u8 = 4;
const ERROR: u8 = 8;
const GAINS: u8 = 16;
const LEADER: u8 = 32;

/// Why a frame cannot be encoded or decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// Unknown version byte.
    #[error("frame version {0}, expected {VERSION}")]
    Version(u8),
    /// Unknown flag bits.
    #[error("frame flags {0:#04x} name unknown fields")]
    Flags(u8),
    /// The frame ended early.
    #[error("frame truncated at byte {0}")]
    Truncated(usize),
    /// Bytes left over after the last field.
    #[error("{0} bytes after the end of the frame")]
    Trailing(usize),
    /// A value the format cannot carry or that makes no sense.
    #[error("frame field {field}: {message}")]
    Invalid {
        /// Field.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
}

fn invalid(field: &'static str, message: impl Into<String>) -> FrameError {
    FrameError::Invalid { field, message: message.into() }
}

fn put_f32s(out: &mut Vec<u8>, v: &[f64]) {
    for x in v {
        out.extend_from_slice(&(*x as f32).to_be_bytes());
    }
}

fn gamma_q(g: f64) -> u16 {
    (g.clamp(0.0, 1.0) * 65535.0).round() as u16
}

fn put_gamma(out: &mut Vec<u8>, g: &[f64; 3]) {
    for x in g {
        out.extend_from_slice(&gamma_q(*x).to_be_bytes());
    }
}

/// Encodes `share` of `src` at step `k`. Errors on what the format cannot carry (non-finite numbers, an id
/// or a count beyond its field).
pub fn encode(src: VehicleId, k: u64, share: &Share) -> Result<Vec<u8>, FrameError> {
    let finite = |field: &'static str, v: &[f64]| {
        if v.iter().all(|x| x.is_finite() && x.abs() <= f64::from(f32::MAX)) {
            Ok(())
        } else {
            Err(invalid(field, "non-finite or beyond f32"))
        }
    };
    let mut flags = 0;
    let mut out = vec![VERSION, 0];
    out.extend_from_slice(&src.get().to_be_bytes());
    out.extend_from_slice(&((k & 0xffff) as u16).to_be_bytes());
    if let Some(x) = &share.state {
        finite("state", x)?;
        flags |= STATE;
        put_f32s(&mut out, x);
    }
    if !share.plan.is_empty() {
        flags |= PLAN;
        let mut runs: Vec<(u8, [f64; 3])> = Vec::new();
        for v in &share.plan {
            finite("plan", v)?;
            match runs.last_mut() {
                Some((n, last)) if *last == *v && *n < u8::MAX => *n += 1,
                _ => runs.push((1, *v)),
            }
        }
        let r = u8::try_from(runs.len()).map_err(|_| invalid("plan", format!("{} runs (at most 255)", runs.len())))?;
        out.push(r);
        for (n, v) in runs {
            out.push(n);
            put_f32s(&mut out, &v);
        }
    }
    if let Some(g) = &share.gamma_hat {
        if g.iter().any(|x| !(x.is_finite() && *x > 0.0 && *x <= 1.0)) {
            return Err(invalid("gamma_hat", format!("{g:?}: each Γ̂ must lie in (0, 1]")));
        }
        flags |= GAMMA;
        put_gamma(&mut out, g);
    }
    if let Some(e) = &share.error {
        finite("error", e)?;
        flags |= ERROR;
        put_f32s(&mut out, e);
    }
    if let Some(m) = &share.gains {
        flags |= GAINS;
        let n = m.neighbourhood.len();
        let n8 = u8::try_from(n).map_err(|_| invalid("gains", format!("{n} members (at most 255)")))?;
        if n == 0 || m.gain.len() != 18 * n {
            return Err(invalid("gains", format!("{} gain entries for {n} members (3 × 6n expected)", m.gain.len())));
        }
        finite("gains.gain", &m.gain)?;
        if m.gamma_hat.iter().any(|x| !(x.is_finite() && *x > 0.0 && *x <= 1.0)) {
            return Err(invalid("gains.gamma_hat", format!("{:?}: each Γ̂ must lie in (0, 1]", m.gamma_hat)));
        }
        out.extend_from_slice(&m.from.get().to_be_bytes());
        out.extend_from_slice(&((m.round & 0xffff) as u16).to_be_bytes());
        out.push(n8);
        for id in &m.neighbourhood {
            out.extend_from_slice(&id.get().to_be_bytes());
        }
        out.push(u8::from(m.settled));
        put_gamma(&mut out, &m.gamma_hat);
        out.push(n8.wrapping_mul(3)); // 18n / 6: a cheap consistency byte
        put_f32s(&mut out, &m.gain);
    }
    if let Some(l) = &share.leader {
        finite("leader.pose", &l.pose)?;
        if l.hops == u8::MAX {
            return Err(invalid("leader.hops", "255 (at most 254)"));
        }
        flags |= LEADER;
        put_f32s(&mut out, &l.pose);
        out.push(l.hops);
    }
    out[1] = flags;
    Ok(out)
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], FrameError> {
        let end = self.at.checked_add(n).filter(|e| *e <= self.b.len()).ok_or(FrameError::Truncated(self.b.len()))?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, FrameError> {
        Ok(self.take(1)?[0])
    }
    fn u16(&mut self) -> Result<u16, FrameError> {
        let s = self.take(2)?;
        Ok(u16::from_be_bytes([s[0], s[1]]))
    }
    fn f32s<const N: usize>(&mut self, field: &'static str) -> Result<[f64; N], FrameError> {
        let mut v = [0.0; N];
        for x in &mut v {
            let s = self.take(4)?;
            let f = f32::from_be_bytes([s[0], s[1], s[2], s[3]]);
            if !f.is_finite() {
                return Err(invalid(field, "non-finite number"));
            }
            *x = f64::from(f);
        }
        Ok(v)
    }
    fn gamma(&mut self, field: &'static str) -> Result<[f64; 3], FrameError> {
        let mut g = [0.0; 3];
        for x in &mut g {
            let q = self.u16()?;
            if q == 0 {
                return Err(invalid(field, "Γ̂ = 0"));
            }
            *x = f64::from(q) / 65535.0;
        }
        Ok(g)
    }
    fn id(&mut self, field: &'static str) -> Result<VehicleId, FrameError> {
        let v = self.u16()?;
        VehicleId::new(i64::from(v)).map_err(|e| invalid(field, e.to_string()))
    }
}

/// A decoded frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Sender.
    pub src: VehicleId,
    /// Step k mod 2¹⁶.
    pub step: u16,
    /// The share as carried.
    pub share: Share,
}

/// Decodes a frame (strict).
pub fn decode(bytes: &[u8]) -> Result<Frame, FrameError> {
    let mut r = Reader { b: bytes, at: 0 };
    let version = r.u8()?;
    if version != VERSION {
        return Err(FrameError::Version(version));
    }
    let flags = r.u8()?;
    if flags & !(STATE | PLAN | GAMMA | ERROR | GAINS | LEADER) != 0 {
        return Err(FrameError::Flags(flags));
    }
    let src = r.id("src")?;
    let step = r.u16()?;
    let mut share = Share::default();
    if flags & STATE != 0 {
        share.state = Some(r.f32s::<6>("state")?);
    }
    if flags & PLAN != 0 {
        let runs = r.u8()?;
        if runs == 0 {
            return Err(invalid("plan", "no runs"));
        }
        for _ in 0..runs {
            let n = r.u8()?;
            if n == 0 {
                return Err(invalid("plan", "empty run"));
            }
            let v = r.f32s::<3>("plan")?;
            share.plan.extend(std::iter::repeat_n(v, usize::from(n)));
        }
    }
    if flags & GAMMA != 0 {
        share.gamma_hat = Some(r.gamma("gamma_hat")?);
    }
    if flags & ERROR != 0 {
        share.error = Some(r.f32s::<6>("error")?);
    }
    if flags & GAINS != 0 {
        let from = r.id("gains.from")?;
        let round = u64::from(r.u16()?);
        let n = usize::from(r.u8()?);
        if n == 0 {
            return Err(invalid("gains", "no members"));
        }
        let neighbourhood = (0..n).map(|_| r.id("gains.neighbourhood")).collect::<Result<Vec<_>, _>>()?;
        let settled = match r.u8()? {
            0 => false,
            1 => true,
            v => return Err(invalid("gains.settled", format!("{v} (0 or 1)"))),
        };
        let gamma_hat = r.gamma("gains.gamma_hat")?;
        if usize::from(r.u8()?) != (3 * n) % 256 {
            return Err(invalid("gains", "count byte does not match the members"));
        }
        let mut gain = Vec::with_capacity(18 * n);
        for _ in 0..3 * n {
            gain.extend_from_slice(&r.f32s::<6>("gains.gain")?);
        }
        share.gains = Some(GainMessage { from, round, neighbourhood, gain, gamma_hat, settled });
    }
    if flags & LEADER != 0 {
        let pose = r.f32s::<3>("leader.pose")?;
        let hops = r.u8()?;
        if hops == u8::MAX {
            return Err(invalid("leader.hops", "255 (at most 254)"));
        }
        share.leader = Some(crate::leader::LeaderShare { pose, hops });
    }
    if r.at != bytes.len() {
        return Err(FrameError::Trailing(bytes.len() - r.at));
    }
    Ok(Frame { src, step, share })
}

/// The share as a receiver sees it after the modem: `decode(encode(share))`.
pub fn quantize(src: VehicleId, k: u64, share: &Share) -> Result<(Vec<u8>, Share), FrameError> {
    let bytes = encode(src, k, share)?;
    let frame = decode(&bytes)?;
    Ok((bytes, frame.share))
}

/// Version byte of a command frame (support vessel → vehicles, centralized schemes).
pub const COMMAND_VERSION: u8 = 0x81;
/// Resolution of a commanded force or moment in a command frame [N or N·m] (i16: ±655 N).
pub const COMMAND_LSB: f64 = 0.02;

/// Encodes the central unit's commands of step `k` as one broadcast frame:
/// `[0x81, n, src u16, step u16, n × (vehicle u16, 3 × i16 of 0.02 N)]` — 46 B for five vehicles.
/// Commands beyond ±655 N are an error (the vehicles' limits are 400 N / 100 N·m).
pub fn encode_commands(src: VehicleId, k: u64, commands: &[(VehicleId, [f64; 3])]) -> Result<Vec<u8>, FrameError> {
    let n = u8::try_from(commands.len()).map_err(|_| invalid("commands", "more than 255 vehicles"))?;
    let mut out = vec![COMMAND_VERSION, n];
    out.extend_from_slice(&src.get().to_be_bytes());
    out.extend_from_slice(&((k & 0xffff) as u16).to_be_bytes());
    for (id, tau) in commands {
        out.extend_from_slice(&id.get().to_be_bytes());
        for t in tau {
            let q = (t / COMMAND_LSB).round();
            if !(q.is_finite() && q >= f64::from(i16::MIN) && q <= f64::from(i16::MAX)) {
                return Err(invalid("commands", format!("{t} N is beyond ±{:.0} N", COMMAND_LSB * 32767.0)));
            }
            out.extend_from_slice(&(q as i16).to_be_bytes());
        }
    }
    Ok(out)
}

/// One vehicle's command in a command frame.
pub type VehicleCommand = (VehicleId, [f64; 3]);

/// Decodes a command frame (strict): (sender, step mod 2¹⁶, commands).
pub fn decode_commands(bytes: &[u8]) -> Result<(VehicleId, u16, Vec<VehicleCommand>), FrameError> {
    let mut r = Reader { b: bytes, at: 0 };
    let version = r.u8()?;
    if version != COMMAND_VERSION {
        return Err(FrameError::Version(version));
    }
    let n = r.u8()?;
    let src = r.id("src")?;
    let step = r.u16()?;
    let mut commands = Vec::with_capacity(usize::from(n));
    for _ in 0..n {
        let id = r.id("commands.vehicle")?;
        let mut tau = [0.0; 3];
        for t in &mut tau {
            let q = r.u16()? as i16;
            *t = f64::from(q) * COMMAND_LSB;
        }
        commands.push((id, tau));
    }
    if r.at != bytes.len() {
        return Err(FrameError::Trailing(bytes.len() - r.at));
    }
    Ok((src, step, commands))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn id(v: i64) -> VehicleId {
        VehicleId::new(v).unwrap()
    }

    #[test]
    fn fixed_bytes_and_sizes() {
        let s = Share { state: Some([1.0, -2.0, 0.5, 1.0, 0.0, 0.0]), ..Share::default() };
        let b = encode(id(3), 0x1_0002, &s).unwrap();
        assert_eq!(
            b,
            [
                1, 1, 0, 3, 0, 2, // version, flags = state, src 3, step 2 (mod 2^16)
                0x3f, 0x80, 0, 0, 0xc0, 0, 0, 0, 0x3f, 0, 0, 0, 0x3f, 0x80, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
            ]
        );
        assert_eq!(b.len(), 30, "a state-only share fits a 32-byte WHOI FSK frame");
        // The semi-decentralized MPC's share: state, a 9-step plan held after N_c = 1, Γ̂.
        let mpc = Share { plan: vec![[3.5, -1.0, 0.25]; 9], gamma_hat: Some([0.642, 1.0, 1.0]), ..s.clone() };
        assert_eq!(encode(id(3), 7, &mpc).unwrap().len(), 50);
        // The semi-decentralized game's: state, Γ̂ and error.
        let game = Share { gamma_hat: Some([1.0; 3]), error: Some([0.1; 6]), ..s.clone() };
        assert_eq!(encode(id(3), 7, &game).unwrap().len(), 60);
        // The leader observer's 13 bytes: flag bit 5, pose as 3 × f32, hops.
        let leader = crate::leader::LeaderShare { pose: [2.0, -0.5, 0.25], hops: 3 };
        let with = Share { leader: Some(leader), ..s.clone() };
        let b = encode(id(3), 2, &with).unwrap();
        assert_eq!(b[1], 1 | 32);
        assert_eq!(&b[30..], &[0x40, 0, 0, 0, 0xbf, 0, 0, 0, 0x3e, 0x80, 0, 0, 3]);
        assert_eq!(decode(&b).unwrap().share.leader, Some(leader));
        assert_eq!(encode(id(3), 7, &Share { leader: Some(leader), ..mpc }).unwrap().len(), 63, "one EvoLogics packet");
        let far = crate::leader::LeaderShare { hops: 255, ..leader };
        assert!(encode(id(3), 2, &Share { leader: Some(far), ..s }).is_err());
        let mut bad = b.clone();
        bad[42] = 255;
        assert!(matches!(decode(&bad), Err(FrameError::Invalid { field: "leader.hops", .. })));
    }

    #[test]
    fn bad_frames_and_values_are_errors() {
        let s = Share { state: Some([1.0; 6]), gamma_hat: Some([0.5, 1.0, 1.0]), ..Share::default() };
        let b = encode(id(2), 1, &s).unwrap();
        assert!(matches!(decode(&b[..b.len() - 1]), Err(FrameError::Truncated(_))));
        let mut long = b.clone();
        long.push(0);
        assert_eq!(decode(&long), Err(FrameError::Trailing(1)));
        let mut v = b.clone();
        v[0] = 2;
        assert_eq!(decode(&v), Err(FrameError::Version(2)));
        let mut f = b.clone();
        f[1] |= 0x80;
        assert!(matches!(decode(&f), Err(FrameError::Flags(_))));
        let mut nan = b.clone();
        nan[6..10].copy_from_slice(&f32::NAN.to_be_bytes());
        assert!(matches!(decode(&nan), Err(FrameError::Invalid { field: "state", .. })));
        let n = b.len();
        let mut zero_gamma = b;
        zero_gamma[n - 6..n - 4].copy_from_slice(&[0, 0]);
        assert!(matches!(decode(&zero_gamma), Err(FrameError::Invalid { field: "gamma_hat", .. })));
        assert!(encode(id(2), 1, &Share { state: Some([f64::INFINITY; 6]), ..Share::default() }).is_err());
        assert!(encode(id(2), 1, &Share { gamma_hat: Some([0.0, 1.0, 1.0]), ..Share::default() }).is_err());
    }

    #[test]
    fn command_frames() {
        let cmds = vec![(id(1), [170.0, -0.01, 3.333]), (id(2), [-400.0, 400.0, 100.0])];
        let b = encode_commands(id(999), 0x2_0005, &cmds).unwrap();
        assert_eq!(&b[..6], &[0x81, 2, 0x03, 0xe7, 0, 5]);
        assert_eq!(&b[6..14], &[0, 1, 0x21, 0x34, 0xff, 0xff, 0, 0xa7]); // 170 N = 8500 LSB, -0.01 → -1 (rounds half away), 3.333 → 167
        assert_eq!(encode_commands(id(999), 0, &[(id(1), [0.0; 3]); 5]).unwrap().len(), 46);
        let (src, step, back) = decode_commands(&b).unwrap();
        assert_eq!((src, step), (id(999), 5));
        for ((_, a), (_, b)) in back.iter().zip(&cmds) {
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() <= COMMAND_LSB / 2.0 + 1e-12);
            }
        }
        assert!(encode_commands(id(1), 0, &[(id(2), [700.0, 0.0, 0.0])]).is_err());
        assert!(decode_commands(&b[..b.len() - 1]).is_err());
        assert!(decode(&b).is_err(), "a command frame is not a share frame");
    }

    fn arb_share() -> impl Strategy<Value = Share> {
        let f = -1e4f64..1e4;
        let g = 0.01f64..=1.0;
        (
            proptest::option::of(proptest::array::uniform6(f.clone())),
            proptest::collection::vec(proptest::array::uniform3(f.clone()), 0..12),
            proptest::option::of(proptest::array::uniform3(g.clone())),
            proptest::option::of(proptest::array::uniform6(f.clone())),
            proptest::option::of((1usize..5, 1u16..200, any::<bool>(), proptest::array::uniform3(g), any::<u16>())),
            proptest::option::of((proptest::array::uniform3(f.clone()), 0u8..255)),
        )
            .prop_map(|(state, plan, gamma_hat, error, gains, leader)| Share {
                state,
                plan,
                gamma_hat,
                error,
                gains: gains.map(|(n, from, settled, gamma_hat, round)| GainMessage {
                    from: id(i64::from(from)),
                    round: u64::from(round),
                    neighbourhood: (0..n).map(|j| id(j as i64 + 1)).collect(),
                    gain: (0..18 * n).map(|j| (j as f64 - 9.0) * 0.37).collect(),
                    gamma_hat,
                    settled,
                }),
                leader: leader.map(|(pose, hops)| crate::leader::LeaderShare { pose, hops }),
            })
    }

    proptest! {
        /// Round trip: what arrives is the share rounded to f32 (Γ̂ to 1/65535), and a second pass changes
        /// nothing.
        #[test]
        fn round_trip_is_rounding_only(share in arb_share(), src in 1i64..1000, k in any::<u32>()) {
            let (bytes, back) = quantize(id(src), u64::from(k), &share).unwrap();
            let frame = decode(&bytes).unwrap();
            prop_assert_eq!(frame.src, id(src));
            prop_assert_eq!(u64::from(frame.step), u64::from(k) & 0xffff);
            prop_assert_eq!(back.plan.len(), share.plan.len());
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-6 * b.abs().max(1.0);
            for (a, b) in back.state.iter().flatten().zip(share.state.iter().flatten()) { prop_assert!(close(*a, *b)); }
            for (a, b) in back.plan.iter().flatten().zip(share.plan.iter().flatten()) { prop_assert!(close(*a, *b)); }
            for (a, b) in back.gamma_hat.iter().flatten().zip(share.gamma_hat.iter().flatten()) {
                prop_assert!((a - b).abs() <= 1.0 / 65535.0);
            }
            prop_assert_eq!(back.gains.is_some(), share.gains.is_some());
            prop_assert_eq!(back.leader.map(|l| l.hops), share.leader.map(|l| l.hops));
            for (a, b) in back.leader.iter().flat_map(|l| l.pose).zip(share.leader.iter().flat_map(|l| l.pose)) {
                prop_assert!(close(a, b));
            }
            let (again, twice) = quantize(id(src), u64::from(k), &back).unwrap();
            prop_assert_eq!(again, bytes);
            prop_assert_eq!(twice, back);
        }

        /// Arbitrary bytes never panic the decoders.
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
            let _ = decode(&bytes);
            let _ = decode_commands(&bytes);
        }
    }
}
