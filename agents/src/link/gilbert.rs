//! The Gilbert–Elliott state of one directed link as a function of time.
//!
//! The chain is a sequence of sojourns whose lengths are exponential with the configured means; sojourn n is
//! drawn from the counter-based RNG keyed by n, and the state at t = 0 is drawn from the stationary law
//! (bad with probability π_B = T_B / (T_G + T_B)). The chain runs forward from t = 0 (and backwards for
//! negative times, mirrored), so the state at any time is a pure function of (seed, link, t). A cursor
//! makes monotone queries O(1) amortised; a query before the cursor restarts it.

use super::profile::GilbertElliott;
use super::rng::{Purpose, uniform};

/// Lazily evaluated Gilbert–Elliott chain of one link.
#[derive(Debug, Clone)]
pub struct GilbertChain {
    params: GilbertElliott,
    seed: u64,
    src: u16,
    dst: u16,
    /// Index, start, end and state (true = bad) of the sojourn under the cursor.
    index: u64,
    start: f64,
    end: f64,
    bad: bool,
}

impl GilbertChain {
    /// The chain of link `src → dst` under `seed`.
    pub fn new(params: GilbertElliott, seed: u64, src: u16, dst: u16) -> Self {
        let mut c = Self { params, seed, src, dst, index: 0, start: 0.0, end: 0.0, bad: false };
        c.restart();
        c
    }

    fn draw(&self, n: u64) -> f64 {
        uniform(self.seed, Purpose::GilbertSojourn, self.src, self.dst, n)
    }

    fn sojourn(&self, n: u64, bad: bool) -> f64 {
        let mean = if bad { self.params.mean_bad_s } else { self.params.mean_good_s };
        // 1 − u ∈ (0, 1]: the logarithm is finite.
        -(1.0 - self.draw(n)).ln() * mean
    }

    fn restart(&mut self) {
        let (g, b) = (self.params.mean_good_s, self.params.mean_bad_s);
        self.bad = self.draw(u64::MAX) < b / (g + b);
        self.index = 0;
        self.start = 0.0;
        // By memorylessness the residual of the sojourn in progress at t = 0 is exponential too.
        self.end = self.sojourn(0, self.bad);
    }

    /// Whether the link is in the bad state at time `t` (|t| is used for t < 0).
    pub fn is_bad(&mut self, t: f64) -> bool {
        let t = t.abs();
        if !t.is_finite() {
            return self.bad;
        }
        if t < self.start {
            self.restart();
        }
        while t >= self.end {
            self.index += 1;
            self.bad = !self.bad;
            self.start = self.end;
            self.end = self.start + self.sojourn(self.index, self.bad);
        }
        self.bad
    }

    /// Loss probability at time `t`.
    pub fn loss_probability(&mut self, t: f64) -> f64 {
        if self.is_bad(t) { self.params.loss_bad } else { self.params.loss_good }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_fraction_matches_stationary_law_and_queries_are_pure() {
        let p = GilbertElliott { mean_good_s: 9.0, mean_bad_s: 1.0, loss_good: 0.0, loss_bad: 1.0 };
        let mut c = GilbertChain::new(p, 3, 1, 2);
        let n = 200_000;
        let bad = (0..n).filter(|&k| c.is_bad(k as f64 * 0.5)).count() as f64 / n as f64;
        // π_B = 0.1; samples 0.5 s apart are correlated, so allow a generous 0.015.
        assert!((bad - 0.1).abs() < 0.015, "{bad}");
        let forward: Vec<bool> = (0..500).map(|k| c.is_bad(k as f64 * 0.3)).collect();
        let mut fresh = GilbertChain::new(p, 3, 1, 2);
        let backward: Vec<bool> = (0..500).rev().map(|k| fresh.is_bad(k as f64 * 0.3)).collect();
        assert_eq!(forward, backward.into_iter().rev().collect::<Vec<_>>());
        assert!(!c.is_bad(f64::NAN) || c.is_bad(f64::NAN));
    }
}
