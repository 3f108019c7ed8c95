//! Ocean-current drift force [2.20] and measurement noise, each from its own seeded stream.
//!
//! Streams are ChaCha12 generators keyed by (seed, vehicle index, purpose), so adding a vehicle or changing
//! how often one stream is read never changes another stream: the realisation depends only on the seed.

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha12Rng;
use rand_distr::{Distribution, StandardNormal};

/// Purpose of a random stream; part of its key.
#[derive(Debug, Clone, Copy)]
#[repr(u64)]
pub enum Stream {
    /// Ocean-current random walk w_d.
    Current = 1,
    /// Measurement noise v.
    Measurement = 2,
}

/// A seeded Gaussian stream.
#[derive(Debug, Clone)]
pub struct GaussianStream {
    rng: ChaCha12Rng,
}

impl GaussianStream {
    /// The stream of `purpose` for vehicle `index` under `seed`.
    pub fn new(seed: u64, index: usize, purpose: Stream) -> Self {
        let mut rng = ChaCha12Rng::seed_from_u64(seed);
        rng.set_stream(((index as u64) << 8) | purpose as u64);
        Self { rng }
    }

    /// One N(0, 1) sample.
    pub fn sample(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }
}

/// The earth-fixed ocean-current load d_c of one vehicle: ḋ_c = w_d [2.20], held over each sampling
/// interval and advanced once per T_s by a Gaussian increment with standard deviation σ_w per axis.
#[derive(Debug, Clone)]
pub struct OceanCurrent {
    /// Current load d_c [N] (earth frame; the z entry is a yaw moment and is normally zero).
    pub load: Vector3<f64>,
    sigma: Vector3<f64>,
    stream: GaussianStream,
}

impl OceanCurrent {
    /// Starts at `mean` with per-step increments of standard deviation `sigma`.
    pub fn new(mean: [f64; 3], sigma: [f64; 3], seed: u64, index: usize) -> Self {
        Self {
            load: Vector3::from(mean),
            sigma: Vector3::from(sigma),
            stream: GaussianStream::new(seed, index, Stream::Current),
        }
    }

    /// Advances the random walk by one sampling interval.
    pub fn advance(&mut self) {
        for i in 0..3 {
            let w = self.stream.sample();
            self.load[i] += self.sigma[i] * w;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_deterministic_and_independent() {
        let a: Vec<f64> =
            (0..5).map(|_| 0.0).scan(GaussianStream::new(7, 0, Stream::Current), |s, _| Some(s.sample())).collect();
        let b: Vec<f64> =
            (0..5).map(|_| 0.0).scan(GaussianStream::new(7, 0, Stream::Current), |s, _| Some(s.sample())).collect();
        let c: Vec<f64> =
            (0..5).map(|_| 0.0).scan(GaussianStream::new(7, 1, Stream::Current), |s, _| Some(s.sample())).collect();
        let d: Vec<f64> =
            (0..5).map(|_| 0.0).scan(GaussianStream::new(8, 0, Stream::Current), |s, _| Some(s.sample())).collect();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }

    #[test]
    fn sample_statistics_are_standard_normal() {
        let mut s = GaussianStream::new(42, 3, Stream::Measurement);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| s.sample()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        // 5-sigma bounds of the sample mean and variance estimators.
        assert!(mean.abs() < 5.0 / (n as f64).sqrt(), "mean {mean}");
        assert!((var - 1.0).abs() < 5.0 * (2.0 / n as f64).sqrt(), "var {var}");
    }

    #[test]
    fn current_random_walk_has_the_configured_spread() {
        // After n steps the walk's displacement has variance n σ²; check over many independent vehicles.
        let sigma = 0.5;
        let n_steps = 100;
        let walkers = 2000;
        let mut sq = 0.0;
        for i in 0..walkers {
            let mut c = OceanCurrent::new([4.0, 4.0, 0.0], [sigma, sigma, 0.0], 1, i);
            for _ in 0..n_steps {
                c.advance();
            }
            sq += (c.load[0] - 4.0).powi(2);
            assert_eq!(c.load[2], 0.0);
        }
        let var = sq / walkers as f64;
        let expect = n_steps as f64 * sigma * sigma;
        assert!((var / expect - 1.0).abs() < 0.15, "variance {var} vs {expect}");
    }
}
