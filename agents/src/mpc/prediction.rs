//! Condensed prediction [2.31]–[2.33] with the input held after the control horizon [3.9e].
//!
//! For e(h+1) = A e(h) + B v(h) + d(h), h = 0 … N_p − 1, with the decision U = [v(0); …; v(N_c − 1)] and
//! v(h) = v(N_c − 1) for h ≥ N_c, the stacked predictions 𝓔 = [e(1); …; e(N_p)] are
//!
//! ```text
//! 𝓔 = f + Γ U,   f(h) = A f(h−1) + d(h−1), f(0) = e(0)   (free response, [2.31] S^z x(k) plus known inputs)
//! Γ_(h, c) = Σ_{t < h, min(t, N_c−1) = c} A^{h−1−t} B     ([2.33] S^u, the last column summing the held tail)
//! ```
//!
//! d(h) carries inputs the problem does not decide, e.g. the neighbours' previous plans Σ_j w_ij B δũ_j in
//! the semi-decentralized prediction [3.24b].

use nalgebra::{DMatrix, DVector, DVectorView, DVectorViewMut};

/// The condensed prediction matrices of one model.
#[derive(Debug, Clone)]
pub struct Prediction {
    a: DMatrix<f64>,
    gamma: DMatrix<f64>,
    n: usize,
    m: usize,
    np: usize,
    nc: usize,
}

impl Prediction {
    /// Builds Γ for (A, B) over N_p with N_c free moves (callers validate 1 ≤ N_c ≤ N_p, A square, B rows).
    pub fn new(a: &DMatrix<f64>, b: &DMatrix<f64>, np: usize, nc: usize) -> Self {
        let n = a.nrows();
        let m = b.ncols();
        let nc = nc.clamp(1, np.max(1));
        // A^k B for k = 0 … N_p − 1.
        let mut akb = Vec::with_capacity(np);
        let mut cur = b.clone();
        for _ in 0..np {
            akb.push(cur.clone());
            cur = a * &cur;
        }
        let mut gamma = DMatrix::zeros(n * np, m * nc);
        for h in 1..=np {
            for t in 0..h {
                let c = t.min(nc - 1);
                let mut blk = gamma.view_mut(((h - 1) * n, c * m), (n, m));
                blk += &akb[h - 1 - t];
            }
        }
        Self { a: a.clone(), gamma, n, m, np, nc }
    }

    /// State dimension n.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Decision inputs per step m.
    pub fn m(&self) -> usize {
        self.m
    }

    /// N_p.
    pub fn np(&self) -> usize {
        self.np
    }

    /// N_c.
    pub fn nc(&self) -> usize {
        self.nc
    }

    /// A (n × n).
    pub fn a(&self) -> &DMatrix<f64> {
        &self.a
    }

    /// Γ (n N_p × m N_c).
    pub fn gamma(&self) -> &DMatrix<f64> {
        &self.gamma
    }

    /// The rows of Γ that predict e(N_p).
    pub fn gamma_terminal(&self) -> DMatrix<f64> {
        self.gamma.rows((self.np - 1) * self.n, self.n).into_owned()
    }

    /// The free response f = [f(1); …; f(N_p)] from e(0) with known additive terms d(0 … N_p − 1) (missing
    /// entries count as zero).
    pub fn free_response(&self, e0: &DVector<f64>, d: &[DVector<f64>]) -> DVector<f64> {
        // e(h+1) = A e(h) + d(h), written straight into f's blocks (no temporary per step of the horizon).
        let n = self.n;
        let mut f = DVector::zeros(n * self.np);
        let fs = f.as_mut_slice();
        for h in 0..self.np {
            let (done, rest) = fs.split_at_mut(h * n);
            let prev: &[f64] = if h == 0 { e0.as_slice() } else { &done[(h - 1) * n..] };
            let mut cur = DVectorViewMut::from_slice(&mut rest[..n], n);
            cur.gemv(1.0, &self.a, &DVectorView::from_slice(prev, n), 0.0);
            if let Some(dh) = d.get(h) {
                cur += dh;
            }
        }
        f
    }

    pub fn expand(&self, u: &DVector<f64>) -> Vec<DVector<f64>> {
        (0..self.np).map(|h| u.rows(h.min(self.nc - 1) * self.m, self.m).into_owned()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_plant::{OperatingPoint, VehicleParams, zoh};

    #[test]
    fn matches_forward_simulation_with_held_inputs() {
        let d = zoh(&VehicleParams::default(), &OperatingPoint { psi: 0.2, velocity: [1.0, 0.1, 0.0] }, 0.2);
        let a = DMatrix::from_column_slice(6, 6, d.a.as_slice());
        let b = DMatrix::from_column_slice(6, 3, d.b.as_slice());
        for (np, nc) in [(9, 1), (9, 3), (5, 5), (1, 1)] {
            let p = Prediction::new(&a, &b, np, nc);
            let e0 = DVector::from_fn(6, |i, _| 0.3 - 0.1 * i as f64);
            let u = DVector::from_fn(3 * nc, |i, _| 40.0 * ((i as f64) * 1.7).sin());
            let dist: Vec<DVector<f64>> = (0..np).map(|h| DVector::from_fn(6, |i, _| 1e-3 * (h + i) as f64)).collect();
            let pred = p.free_response(&e0, &dist) + p.gamma() * &u;
            // Independent oracle: step the model with the held sequence.
            let mut e = e0.clone();
            for (h, dh) in dist.iter().enumerate() {
                let v = u.rows(h.min(nc - 1) * 3, 3).into_owned();
                e = &a * &e + &b * v + dh;
                let got = pred.rows(h * 6, 6);
                assert!((&e - got).abs().max() < 1e-12, "np {np} nc {nc} h {h}");
            }
            assert!((p.gamma_terminal() * &u + p.free_response(&e0, &dist).rows((np - 1) * 6, 6) - e).norm() < 1e-12);
            assert_eq!(p.expand(&u).len(), np);
            assert_eq!(p.expand(&u)[np - 1], u.rows((nc - 1) * 3, 3).into_owned());
        }
    }
}
