//! The 8-byte compact frame: a share for modems whose packet is too small for the standard frame
//! ([`super::frame`], a state alone is 30 B there), such as the Water Linked M64 (8 B per packet).
//!
//! It carries one of two things, each quantised into 64 bits (big-endian, fields from the most significant
//! bit):
//!
//! | bits | state frame (kind 0) | leader frame (kind 1) |
//! |---|---|---|
//! | 1 | kind | kind |
//! | 6 | step k mod 64 | step k mod 64 |
//! | 13 + 13 | x, y mod 409.6 m (0.05 m) | x^*, y^* mod 409.6 m (0.05 m) |
//! | 9 | ψ mod 2π (2π/512) | ψ^* mod 2π (2π/512) |
//! | 8 + 7 + 7 | u, v, r companded (asinh) | hops (5 bits, < 31), 17 zero bits |
//!
//! Nothing names the sender: on a TDMA link the slot does, and addressed modems (the M64 pairs, EvoLogics)
//! give the source in their own header. The receiver restores what the modular fields lost with what it
//! knows itself ([`Near`]):
//! - positions and headings are unwrapped to the value nearest its own pose, which is exact while the
//!   sender (or the leader estimate) lies within ±204.8 m of it in x and y (a modem range of 200 m);
//! - the step is the latest step ≤ its own that matches k mod 64, exact for ages below 64 steps (12.8 s at
//!   T_s = 0.2 s); an older frame is mis-aged, which the link layer counts against the frame, not the share.
//!
//! Velocities are companded, v = s · sinh(q · asinh(v_max / s) / q_max), so that small velocities keep a
//! fine resolution: u, v within ±4 m/s (s = 0.05 m/s) and r within ±2 rad/s (s = 0.01 rad/s); the steps at
//! 0, 0.5 and 1 m/s are 2, 20 and 40 mm/s for u. Values beyond the ranges (or non-finite) cannot be
//! encoded. Decoding is strict: a wrong length, the unused velocity codes −2^(b−1) or non-zero spare bits are
//! errors, never panics.

use super::frame::FrameError;
use crate::controller::Share;
use crate::leader::LeaderShare;

/// Bytes of a compact frame.
pub const LEN: usize = 8;
/// Position resolution [m].
pub const POS_LSB: f64 = 0.05;
/// The period of the modular position fields [m] (13 bits of 0.05 m).
pub const POS_PERIOD: f64 = POS_LSB * 8192.0;
/// Step numbers are carried modulo this.
pub const STEP_MOD: u64 = 64;
/// Largest |u|, |v| [m/s] and |r| [rad/s] a state frame carries.
pub const VELOCITY_MAX: [f64; 3] = [4.0, 4.0, 2.0];
/// The companding scales of u, v, r.
const VELOCITY_SCALE: [f64; 3] = [0.05, 0.05, 0.01];
/// Bits of u, v, r.
const VELOCITY_BITS: [u32; 3] = [8, 7, 7];
/// Largest hop count of a leader frame.
pub const HOPS_MAX: u8 = 30;

/// What a compact frame carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Compact {
    /// The sender's state x_j = (x, y, ψ, u, v, r).
    State([f64; 6]),
    /// The sender's leader estimate.
    Leader(LeaderShare),
}

impl Compact {
    /// The content of `share` if it can go as a compact frame: a state alone, or a leader estimate alone.
    pub fn of_share(share: &Share) -> Option<Self> {
        let others =
            !share.plan.is_empty() || share.gamma_hat.is_some() || share.error.is_some() || share.gains.is_some();
        match (share.state, share.leader) {
            _ if others => None,
            (Some(x), None) => Some(Self::State(x)),
            (None, Some(l)) => Some(Self::Leader(l)),
            _ => None,
        }
    }

    /// The share that carries this content.
    pub fn into_share(self) -> Share {
        match self {
            Self::State(x) => Share { state: Some(x), ..Share::default() },
            Self::Leader(l) => Share { leader: Some(l), ..Share::default() },
        }
    }
}

/// What the receiver knows that the frame leaves out: its own step and pose (x, y, ψ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Near {
    /// The receiver's step.
    pub k: u64,
    /// The receiver's position and heading.
    pub pose: [f64; 3],
}

fn invalid(field: &'static str, message: impl Into<String>) -> FrameError {
    FrameError::Invalid { field, message: message.into() }
}

struct Bits(u64, u32);

impl Bits {
    fn put(&mut self, value: u64, bits: u32) {
        self.0 = (self.0 << bits) | (value & ((1 << bits) - 1));
        self.1 += bits;
    }
}

struct Unbits(u64, u32);

impl Unbits {
    fn take(&mut self, bits: u32) -> u64 {
        self.1 -= bits;
        (self.0 >> self.1) & ((1 << bits) - 1)
    }
}

fn position_q(field: &'static str, x: f64) -> Result<u64, FrameError> {
    if !x.is_finite() || x.abs() > 1e12 {
        return Err(invalid(field, format!("{x}: not a finite position")));
    }
    Ok(((x / POS_LSB).round() as i64).rem_euclid(8192) as u64)
}

fn heading_q(field: &'static str, psi: f64) -> Result<u64, FrameError> {
    if !psi.is_finite() || psi.abs() > 1e9 {
        return Err(invalid(field, format!("{psi}: not a finite heading")));
    }
    let lsb = std::f64::consts::TAU / 512.0;
    Ok(((psi / lsb).round() as i64).rem_euclid(512) as u64)
}

/// The value ≡ `value` (mod `period`) nearest `near`.
fn unwrap(value: f64, near: f64, period: f64) -> f64 {
    near + (value - near + period / 2.0).rem_euclid(period) - period / 2.0
}

fn velocity_q(axis: usize, v: f64) -> Result<u64, FrameError> {
    let (vmax, s, bits) = (VELOCITY_MAX[axis], VELOCITY_SCALE[axis], VELOCITY_BITS[axis]);
    if !(v.is_finite() && v.abs() <= vmax) {
        return Err(invalid(["u", "v", "r"][axis], format!("{v}: beyond ±{vmax}")));
    }
    let qmax = f64::from((1u32 << (bits - 1)) - 1);
    let q = ((v / s).asinh() / (vmax / s).asinh() * qmax).round() as i64;
    Ok((q as u64) & ((1 << bits) - 1))
}

fn velocity_of(axis: usize, raw: u64) -> Result<f64, FrameError> {
    let (vmax, s, bits) = (VELOCITY_MAX[axis], VELOCITY_SCALE[axis], VELOCITY_BITS[axis]);
    let half = 1i64 << (bits - 1);
    let q = if raw as i64 >= half { raw as i64 - 2 * half } else { raw as i64 };
    if q == -half {
        return Err(invalid(["u", "v", "r"][axis], "the unused code −2^(b−1)"));
    }
    let qmax = (half - 1) as f64;
    // The full-scale code decodes to v_max itself (sinh ∘ asinh may round a hair beyond it).
    Ok((s * (q as f64 * (vmax / s).asinh() / qmax).sinh()).clamp(-vmax, vmax))
}

/// Encodes `content` of step `k`.
pub fn encode(k: u64, content: &Compact) -> Result<[u8; LEN], FrameError> {
    let mut b = Bits(0, 0);
    let (kind, pose) = match content {
        Compact::State(x) => (0, [x[0], x[1], x[2]]),
        Compact::Leader(l) => (1, l.pose),
    };
    b.put(kind, 1);
    b.put(k % STEP_MOD, 6);
    b.put(position_q("x", pose[0])?, 13);
    b.put(position_q("y", pose[1])?, 13);
    b.put(heading_q("psi", pose[2])?, 9);
    match content {
        Compact::State(x) => {
            for axis in 0..3 {
                b.put(velocity_q(axis, x[3 + axis])?, VELOCITY_BITS[axis]);
            }
        }
        Compact::Leader(l) => {
            if l.hops > HOPS_MAX {
                return Err(invalid("leader.hops", format!("{} (at most {HOPS_MAX})", l.hops)));
            }
            b.put(u64::from(l.hops), 5);
            b.put(0, 17);
        }
    }
    debug_assert_eq!(b.1, 64);
    Ok(b.0.to_be_bytes())
}

/// Decodes a compact frame as the receiver `near` sees it: the step it was sent at and its content.
pub fn decode(bytes: &[u8], near: Near) -> Result<(u64, Compact), FrameError> {
    let word: [u8; LEN] = match bytes.len() {
        LEN => bytes.try_into().map_err(|_| FrameError::Truncated(bytes.len()))?,
        n if n < LEN => return Err(FrameError::Truncated(n)),
        n => return Err(FrameError::Trailing(n - LEN)),
    };
    let mut r = Unbits(u64::from_be_bytes(word), 64);
    let kind = r.take(1);
    let step_mod = r.take(6);
    let sent = near.k - (near.k.wrapping_sub(step_mod) % STEP_MOD).min(near.k);
    let x = unwrap(r.take(13) as f64 * POS_LSB, near.pose[0], POS_PERIOD);
    let y = unwrap(r.take(13) as f64 * POS_LSB, near.pose[1], POS_PERIOD);
    let tau = std::f64::consts::TAU;
    let psi = unwrap(r.take(9) as f64 * tau / 512.0, near.pose[2], tau);
    let content = if kind == 0 {
        let mut v = [0.0; 3];
        for (axis, v) in v.iter_mut().enumerate() {
            *v = velocity_of(axis, r.take(VELOCITY_BITS[axis]))?;
        }
        Compact::State([x, y, psi, v[0], v[1], v[2]])
    } else {
        let hops = r.take(5) as u8;
        if hops > HOPS_MAX {
            return Err(invalid("leader.hops", format!("{hops} (at most {HOPS_MAX})")));
        }
        if r.take(17) != 0 {
            return Err(invalid("leader", "spare bits set"));
        }
        Compact::Leader(LeaderShare { pose: [x, y, psi], hops })
    };
    Ok((sent, content))
}

/// The compact frame of `share` at step k (when [`Compact::of_share`] takes it) and the share as a receiver
/// next to the sender decodes it (every value rounded to its field, nothing unwrapped wrongly).
pub fn quantize(k: u64, share: &Share) -> Result<([u8; LEN], Share), FrameError> {
    let content = Compact::of_share(share)
        .ok_or_else(|| invalid("share", "only a state alone or a leader estimate alone fits a compact frame"))?;
    let pose = match content {
        Compact::State(x) => [x[0], x[1], x[2]],
        Compact::Leader(l) => l.pose,
    };
    let bytes = encode(k, &content)?;
    let (_, back) = decode(&bytes, Near { k, pose })?;
    Ok((bytes, back.into_share()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const HERE: Near = Near { k: 1000, pose: [0.0, 0.0, 0.0] };

    /// Fixed byte vectors, worked by hand from the layout.
    #[test]
    fn fixed_vectors() {
        // State at step 65 (≡ 1): x = 1.0 m (q 20), y = −0.05 m (q 8191), ψ = 0, u = v = r = 0.
        let b = encode(65, &Compact::State([1.0, -0.05, 0.0, 0.0, 0.0, 0.0])).unwrap();
        // kind 0 | step 000001 | x 0000000010100 | y 1111111111111 | ψ 0 | 0 | 0 | 0
        let word: u64 = (1 << 57) | (20 << 44) | (8191 << 31);
        assert_eq!(b, word.to_be_bytes());
        assert_eq!(b, [0x02, 0x01, 0x4f, 0xff, 0x80, 0, 0, 0], "docs/wire.md §7");
        // Full-scale velocities take the largest codes: u = 4 → 127, v = −4 → −63, r = 2 → 63.
        let b = encode(0, &Compact::State([0.0, 0.0, 0.0, 4.0, -4.0, 2.0])).unwrap();
        assert_eq!(u64::from_be_bytes(b) & ((1 << 22) - 1), (127 << 14) | ((128 - 63) << 7) | 63);
        // Leader, 3 hops, at (−1, 2), ψ = π/2 (q 128), step 3.
        let l = LeaderShare { pose: [-1.0, 2.0, std::f64::consts::FRAC_PI_2], hops: 3 };
        let b = encode(3, &Compact::Leader(l)).unwrap();
        let word: u64 = (1 << 63) | (3 << 57) | ((8192 - 20) << 44) | (40 << 31) | (128 << 22) | (3 << 17);
        assert_eq!(b, word.to_be_bytes());
        let (sent, back) = decode(&b, Near { k: 67, pose: [0.0; 3] }).unwrap();
        assert_eq!(sent, 67);
        let Compact::Leader(m) = back else { panic!("{back:?}") };
        assert_eq!(m.hops, 3);
        assert!((m.pose[0] + 1.0).abs() < 1e-9 && (m.pose[1] - 2.0).abs() < 1e-9);
        assert!((m.pose[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    /// The receiver unwraps positions, headings and the step to what it knows.
    #[test]
    fn the_receiver_unwraps_what_the_fields_wrap() {
        let x = [1234.5, -987.65, 7.0, 0.3, -0.1, 0.02];
        let b = encode(1_000_003, &Compact::State(x)).unwrap();
        // A receiver 150 m off in x and 180 m in y, 9.9 steps later, heading one turn on.
        let near = Near { k: 1_000_012, pose: [1384.0, -807.0, 7.0 + std::f64::consts::TAU] };
        let (sent, Compact::State(y)) = decode(&b, near).unwrap() else { panic!() };
        assert_eq!(sent, 1_000_003);
        assert!((y[0] - x[0]).abs() <= POS_LSB / 2.0 + 1e-9 && (y[1] - x[1]).abs() <= POS_LSB / 2.0 + 1e-9, "{y:?}");
        assert!((y[2] - (x[2] + std::f64::consts::TAU)).abs() < 0.007, "{y:?}");
        // Beyond half the period the position comes out one period off: the documented limit.
        let far = Near { k: 1_000_012, pose: [x[0] + 210.0, x[1], x[2]] };
        let (_, Compact::State(z)) = decode(&b, far).unwrap() else { panic!() };
        assert!((z[0] - (x[0] + POS_PERIOD)).abs() < 0.05, "{z:?}");
        // A frame older than 64 steps is mis-aged by 64.
        let (late, _) = decode(&b, Near { k: 1_000_003 + 70, ..near }).unwrap();
        assert_eq!(late, 1_000_003 + 64);
        // Early in the mission nothing underflows.
        let (s0, _) = decode(&encode(60, &Compact::State(x)).unwrap(), Near { k: 2, ..near }).unwrap();
        assert_eq!(s0, 0);
    }

    #[test]
    fn what_cannot_be_carried_is_refused() {
        let st = |x: [f64; 6]| encode(0, &Compact::State(x));
        assert!(st([f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]).is_err());
        assert!(st([0.0, 0.0, 0.0, 4.01, 0.0, 0.0]).is_err());
        assert!(st([0.0, 0.0, 0.0, 0.0, 0.0, -2.5]).is_err());
        let l = LeaderShare { pose: [0.0; 3], hops: 31 };
        assert!(encode(0, &Compact::Leader(l)).is_err());
        assert!(matches!(decode(&[0; 7], HERE), Err(FrameError::Truncated(7))));
        assert!(matches!(decode(&[0; 9], HERE), Err(FrameError::Trailing(1))));
        // The unused velocity code, spare bits of a leader frame, a hop count of 31.
        assert!(decode(&(1u64 << 21).to_be_bytes(), HERE).is_err());
        assert!(decode(&((1u64 << 63) | 1).to_be_bytes(), HERE).is_err());
        assert!(decode(&((1u64 << 63) | (31 << 17)).to_be_bytes(), HERE).is_err());
        // Only a state alone or a leader estimate alone is compact.
        let both = Share { state: Some([0.0; 6]), leader: Some(l), ..Share::default() };
        assert!(Compact::of_share(&both).is_none() && quantize(0, &both).is_err());
        assert!(Compact::of_share(&Share::default()).is_none());
        let err = Share { state: Some([0.0; 6]), error: Some([0.0; 6]), ..Share::default() };
        assert!(Compact::of_share(&err).is_none());
    }

    /// Velocity steps: fine near zero, coarser at speed (the documented 2, 20 and 40 mm/s for u).
    #[test]
    fn companded_velocity_steps() {
        let step = |v: f64| {
            let q = velocity_q(0, v).unwrap();
            velocity_of(0, q + 1).unwrap() - velocity_of(0, q).unwrap()
        };
        assert!((step(0.0) - 0.002).abs() < 0.0005, "{}", step(0.0));
        assert!((step(0.5) - 0.020).abs() < 0.003, "{}", step(0.5));
        assert!((step(1.0) - 0.040).abs() < 0.004, "{}", step(1.0));
    }

    /// Every velocity on a fine grid of each axis's range decodes to within half a code in the companded
    /// domain, |asinh(v̂/s) − asinh(v/s)| ≤ asinh(v_max/s) / (2 q_max) (the codes are uniform there; in
    /// metres per second they widen with |v|).
    #[test]
    fn velocities_round_to_the_nearest_code() {
        for axis in 0..3 {
            let (vmax, sc, bits) = (VELOCITY_MAX[axis], VELOCITY_SCALE[axis], VELOCITY_BITS[axis]);
            let half = (vmax / sc).asinh() / f64::from((1u32 << (bits - 1)) - 1) / 2.0;
            for i in -20_000..=20_000 {
                let v = vmax * f64::from(i) / 20_000.0;
                let back = velocity_of(axis, velocity_q(axis, v).unwrap()).unwrap();
                let err = ((back / sc).asinh() - (v / sc).asinh()).abs();
                assert!(err <= half + 1e-12, "axis {axis}: {v} → {back}");
            }
        }
    }

    proptest! {
        /// Any state within range survives to half a step of each field, for any receiver within ±200 m
        /// and 63 steps.
        #[test]
        fn round_trip_within_the_resolution(
            x in -1e5f64..1e5, y in -1e5f64..1e5, psi in -50.0f64..50.0,
            u in -4.0f64..4.0, v in -4.0f64..4.0, r in -2.0f64..2.0,
            dx in -200.0f64..200.0, dy in -200.0f64..200.0, dpsi in -3.0f64..3.0,
            k in 0u64..1_000_000, age in 0u64..64,
        ) {
            let s = [x, y, psi, u, v, r];
            let b = encode(k, &Compact::State(s)).unwrap();
            let near = Near { k: k + age, pose: [x + dx, y + dy, psi + dpsi] };
            let (sent, c) = decode(&b, near).unwrap();
            prop_assert_eq!(sent, k);
            let Compact::State(t) = c else { panic!("{c:?}") };
            prop_assert!((t[0] - x).abs() <= POS_LSB / 2.0 + 1e-6 && (t[1] - y).abs() <= POS_LSB / 2.0 + 1e-6);
            prop_assert!((t[2] - psi).abs() <= std::f64::consts::PI / 512.0 + 1e-9);
            for axis in 0..3 {
                let (vmax, sc, bits) = (VELOCITY_MAX[axis], VELOCITY_SCALE[axis], VELOCITY_BITS[axis]);
                let qmax = f64::from((1u32 << (bits - 1)) - 1);
                // Half a code in the companded domain, where the codes are uniform.
                let half = (vmax / sc).asinh() / qmax / 2.0 + 1e-9;
                let err = ((t[3 + axis] / sc).asinh() - (s[3 + axis] / sc).asinh()).abs();
                prop_assert!(err <= half, "axis {} {} → {}", axis, s[3 + axis], t[3 + axis]);
            }
            // What quantize gives is what a receiver next to the sender decodes.
            let (qb, qs) = quantize(k, &Share { state: Some(s), ..Share::default() }).unwrap();
            prop_assert_eq!(qb, b);
            let q = qs.state.unwrap();
            prop_assert!(q.iter().zip(&t).all(|(a, b)| (a - b).abs() < 1e-6), "{:?} vs {:?}", q, t);
        }

        /// Decoding never panics, and whatever decodes re-encodes to the same bytes.
        #[test]
        fn arbitrary_words_decode_or_refuse(word: u64, k in 64u64..1_000_000) {
            if let Ok((sent, c)) = decode(&word.to_be_bytes(), Near { k, pose: [0.0; 3] }) {
                prop_assert_eq!(encode(sent, &c).unwrap(), word.to_be_bytes());
            }
        }
    }
}
