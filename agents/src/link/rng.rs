//! Counter-based randomness: every draw is a pure function of its key, so the realisation depends only on
//! the seed and on which packet (or sojourn) is asked about — never on the order or the granularity of calls.

/// What a draw is for; part of its key, so streams never share numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    /// Bernoulli loss of packet n on a link.
    Bernoulli = 1,
    /// Gilbert–Elliott loss draw of packet n on a link.
    GilbertLoss = 2,
    /// Gilbert–Elliott sojourn n on a link (duration and initial state).
    GilbertSojourn = 3,
    /// Physical-layer decoding draw of packet n on a link (compared with its PER).
    Physics = 4,
}

/// SplitMix64 finaliser: a bijective 64-bit mixer with full avalanche.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The 64 random bits keyed by (seed, purpose, src, dst, counter).
pub fn bits(seed: u64, purpose: Purpose, src: u16, dst: u16, counter: u64) -> u64 {
    let link = (purpose as u64) << 32 | u64::from(src) << 16 | u64::from(dst);
    splitmix64(splitmix64(splitmix64(seed) ^ link) ^ counter)
}

/// A uniform number in [0, 1) keyed by (seed, purpose, src, dst, counter).
pub fn uniform(seed: u64, purpose: Purpose, src: u16, dst: u16, counter: u64) -> f64 {
    (bits(seed, purpose, src, dst, counter) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keyed_draws_are_pure_and_uniform() {
        assert_eq!(uniform(7, Purpose::Bernoulli, 1, 2, 5), uniform(7, Purpose::Bernoulli, 1, 2, 5));
        assert_ne!(uniform(7, Purpose::Bernoulli, 1, 2, 5), uniform(7, Purpose::Bernoulli, 2, 1, 5));
        assert_ne!(uniform(7, Purpose::Bernoulli, 1, 2, 5), uniform(8, Purpose::Bernoulli, 1, 2, 5));
        assert_ne!(uniform(7, Purpose::Bernoulli, 1, 2, 5), uniform(7, Purpose::GilbertLoss, 1, 2, 5));
        // Mean and variance of 100 000 draws: 1/2 ± 6σ, 1/12 ± 3 %.
        let n = 100_000;
        let xs: Vec<f64> = (0..n).map(|k| uniform(1, Purpose::Bernoulli, 3, 4, k)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 6.0 * (1.0f64 / 12.0 / n as f64).sqrt(), "{mean}");
        assert!((var * 12.0 - 1.0).abs() < 0.03, "{var}");
        assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
    }
}
