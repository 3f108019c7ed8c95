//! The spectral radius ρ(M) = max |λ_i(M)|: the stability test of every team closed loop the designs check
//! (the MPC semi-decentralized coupling, the game schemes' predicted team loops, the distributed LQR's
//! coupling gain) and of A − BK after a Riccati solve.
//!
//! Small matrices (n ≤ [`DENSE_MAX`]) take every eigenvalue from a bounded real Schur decomposition,
//! O(n³). A team loop of N vehicles is 9N … 12N wide, so at 100 vehicles that is seconds per check and
//! the coupling search makes 23 of them; larger matrices therefore take only the outermost eigenvalue, from
//! an Arnoldi iteration (Saad, *Numerical Methods for Large Eigenvalue Problems*, §6.2):
//!
//! ```text
//! M V_m = V_m H_m + β_m v_{m+1} e_mᵀ,      ‖M y − θ y‖ = β_m |e_mᵀ z|   for H_m z = θ z, y = V_m z
//! ```
//!
//! H_m (m × m, upper Hessenberg) is small; its largest-modulus eigenvalue θ is accepted once the residual
//! of its Ritz pair is at most [`TOL`]·|θ| and |θ| has stopped moving between two checks. The basis is
//! orthogonalised twice (classical Gram–Schmidt with re-orthogonalisation), an invariant subspace found
//! early is extended by a fresh start vector, and a basis that reaches the full dimension is exact. A
//! spectrum whose outermost eigenvalues are packed close together (long rings and lines of vehicles) is
//! taken through powers of M ([`arnoldi_radius`], [`POWERS`]). When neither pass has converged within
//! [`ARNOLDI_MAX_BASIS`] vectors the dense decomposition decides, so the answer is never a guess: at worst
//! it is as slow as before. A dense matrix is applied through its non-zeros ([`Sparse`]): team loops are
//! block-sparse on the graph.

use nalgebra::{Complex, DMatrix, DVector};

/// Matrices up to this size take the dense Schur decomposition.
pub const DENSE_MAX: usize = 256;

/// The Arnoldi acceptance tolerance, relative to |θ|.
pub const TOL: f64 = 1e-12;

/// The largest Krylov basis before the dense decomposition takes over.
pub const ARNOLDI_MAX_BASIS: usize = 120;

/// Spectral radius of a square matrix (∞ for a non-finite one): dense below [`DENSE_MAX`], Arnoldi on the
/// matrix–vector product above (see the module docs).
pub fn spectral_radius(m: &DMatrix<f64>) -> f64 {
    if m.iter().any(|v| !v.is_finite()) {
        return f64::INFINITY;
    }
    if m.nrows() <= DENSE_MAX {
        return dense_radius(m);
    }
    let sparse = Sparse::of(m);
    operator_radius(m.nrows(), |x, y| sparse.apply(x, y), || m.clone())
}

/// A square matrix by its non-zeros, row by row (compressed sparse rows), for the products of the Arnoldi
/// iteration.
#[derive(Debug, Clone)]
pub struct Sparse {
    starts: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
}

impl Sparse {
    /// The non-zeros of `m`.
    pub fn of(m: &DMatrix<f64>) -> Self {
        let mut starts = Vec::with_capacity(m.nrows() + 1);
        let (mut cols, mut vals) = (Vec::new(), Vec::new());
        starts.push(0);
        for r in 0..m.nrows() {
            for c in 0..m.ncols() {
                let v = m[(r, c)];
                if v != 0.0 {
                    cols.push(c);
                    vals.push(v);
                }
            }
            starts.push(cols.len());
        }
        Self { starts, cols, vals }
    }

    /// y ← M x.
    pub fn apply(&self, x: &DVector<f64>, y: &mut DVector<f64>) {
        for (r, w) in self.starts.windows(2).enumerate() {
            y[r] = self.cols[w[0]..w[1]].iter().zip(&self.vals[w[0]..w[1]]).map(|(c, v)| v * x[*c]).sum();
        }
    }
}

/// ρ of a linear map on ℝ^dim given by its product `apply` (y ← M x) and, for small `dim` or when the
/// Arnoldi iteration does not converge, its dense matrix `dense`: a block-sparse team loop is never
/// assembled on a large team.
pub fn operator_radius(
    dim: usize,
    apply: impl FnMut(&DVector<f64>, &mut DVector<f64>),
    dense: impl FnOnce() -> DMatrix<f64>,
) -> f64 {
    if dim <= DENSE_MAX {
        return dense_radius(&dense());
    }
    arnoldi_radius(dim, apply).unwrap_or_else(|| dense_radius(&dense()))
}

/// ρ from every eigenvalue of a real Schur decomposition.
///
/// `complex_eigenvalues` iterates its Schur decomposition without a bound and can hang on badly scaled
/// matrices (seen on A − BK of a DARE that diverged), so the Schur iteration is bounded here; when it does
/// not converge the radius is estimated by Gelfand's formula ‖M^(2^j)‖^(1/2^j), with rescaling.
pub fn dense_radius(m: &DMatrix<f64>) -> f64 {
    if m.iter().any(|v| !v.is_finite()) {
        return f64::INFINITY;
    }
    if let Some(schur) = nalgebra::linalg::Schur::try_new(m.clone(), f64::EPSILON, 200 * m.nrows().max(1)) {
        return schur.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max);
    }
    gelfand_radius(m)
}

/// The fallback of [`dense_radius`]: Gelfand's ‖M^(2^j)‖^(1/2^j) after 29 squarings, rescaled so that no
/// power overflows.
pub(crate) fn gelfand_radius(m: &DMatrix<f64>) -> f64 {
    // M^(2^j) = e^(log_s) · p, with p kept at unit norm.
    let (mut p, mut log_s) = (m.clone(), 0.0f64);
    let mut estimate = f64::INFINITY;
    for j in 0..30 {
        let norm = p.norm();
        if norm == 0.0 {
            return 0.0;
        }
        estimate = ((log_s + norm.ln()) / f64::powi(2.0, j)).exp();
        p /= norm;
        log_s = 2.0 * (log_s + norm.ln());
        p = &p * &p;
    }
    estimate
}

/// A deterministic start vector with no structure a team matrix could be orthogonal to (a hash of the
/// index, not a random stream: the same matrix gives the same answer bit for bit), unit length.
fn start_vector(n: usize, salt: usize) -> DVector<f64> {
    let v = DVector::from_fn(n, |k, _| {
        let x = ((k as f64 + 1.0) * 12.9898 + (salt as f64 + 1.0) * 78.233).sin() * 43_758.545_3;
        x - x.floor() - 0.5
    });
    let norm = v.norm();
    v / norm
}

/// Orthogonalises `w` against `basis` twice (CGS2), adding the coefficients into `h` when given.
fn orthogonalise(w: &mut DVector<f64>, basis: &[DVector<f64>], mut h: Option<&mut [f64]>) {
    for _ in 0..2 {
        for (i, v) in basis.iter().enumerate() {
            let c = v.dot(w);
            w.axpy(-c, v, 1.0);
            if let Some(h) = h.as_deref_mut() {
                h[i] += c;
            }
        }
    }
}

/// The largest-modulus eigenvalue θ of the Hessenberg `h` (m × m) and the residual β |e_mᵀ z| / ‖z‖ of its
/// Ritz pair, z from two steps of inverse iteration on H − θ I. None when H's Schur iteration fails.
fn top_ritz(h: &DMatrix<f64>, beta: f64) -> Option<(f64, f64)> {
    let m = h.nrows();
    let schur = nalgebra::linalg::Schur::try_new(h.clone(), f64::EPSILON, 200 * m.max(1))?;
    let theta = schur.complex_eigenvalues().iter().copied().max_by(|a, b| a.norm().total_cmp(&b.norm()))?;
    if beta == 0.0 {
        return Some((theta.norm(), 0.0));
    }
    // A shift just off θ keeps H − σI invertible; two solves give z to working accuracy.
    let sigma = theta + Complex::new(theta.norm().max(1e-300) * 1e-10, 0.0);
    let mut shifted: DMatrix<Complex<f64>> = h.map(|x| Complex::new(x, 0.0));
    for i in 0..m {
        shifted[(i, i)] -= sigma;
    }
    let lu = shifted.lu();
    let mut z = DVector::from_element(m, Complex::new(1.0, 0.0));
    for _ in 0..2 {
        z = lu.solve(&z)?;
        let norm = z.norm();
        if !norm.is_finite() || norm == 0.0 {
            return None;
        }
        z /= Complex::new(norm, 0.0);
    }
    Some((theta.norm(), beta * z[m - 1].norm()))
}

/// ρ of the linear map `apply` (y ← M x) on ℝⁿ by the Arnoldi iteration of the module docs: on M with a
/// basis of up to [`ARNOLDI_MAX_BASIS`] vectors, then on M^p for each p of [`POWERS`] (ρ(M) = ρ(M^p)^(1/p)) with up
/// to [`ARNOLDI_MAX_BASIS`] more each. None when neither converged (or a non-finite value came up): the caller then
/// decides densely.
///
/// The power is for the spectra of long, sparse teams: a ring of 100 vehicles has its slowest modes a
/// few 10⁻⁴ apart (the Laplacian's small eigenvalues 2 − 2cos(2πk/N) packed near 0), which the Krylov space
/// of M separates only after ~350 vectors; in M^32 the bulk of the spectrum falls to ~0 and the few modes
/// near ρ stand apart.
pub fn arnoldi_radius(n: usize, mut apply: impl FnMut(&DVector<f64>, &mut DVector<f64>)) -> Option<f64> {
    if let Some(r) = arnoldi(n, &mut apply, TOL) {
        return Some(r);
    }
    let mut buf = DVector::zeros(n);
    for p in POWERS {
        let powered = |x: &DVector<f64>, y: &mut DVector<f64>| {
            apply(x, y);
            for _ in 1..p {
                buf.copy_from(y);
                apply(&buf, y);
            }
        };
        // |θ|^(1/p) has 1/p of θ's relative error: the same accuracy in ρ at p times the tolerance in θ.
        if let Some(theta) = arnoldi(n, powered, TOL * p as f64) {
            return Some(theta.powf(1.0 / p as f64));
        }
    }
    None
}

/// The powers of M the later Arnoldi passes work on, in turn: the gaps between a ring's slowest modes shrink
/// like 1/N², and M^p widens them p-fold.
pub const POWERS: [usize; 2] = [32, 256];

/// The Arnoldi iteration proper: the largest |θ| of `apply`'s Ritz values once converged.
pub(crate) fn arnoldi(n: usize, mut apply: impl FnMut(&DVector<f64>, &mut DVector<f64>), tol: f64) -> Option<f64> {
    if n == 0 {
        return Some(0.0);
    }
    let max_m = ARNOLDI_MAX_BASIS.min(n);
    let mut basis: Vec<DVector<f64>> = Vec::with_capacity(max_m + 1);
    basis.push(start_vector(n, 0));
    let mut h = DMatrix::<f64>::zeros(max_m + 1, max_m);
    let mut w = DVector::<f64>::zeros(n);
    let mut next_check = 24.min(max_m);
    let mut previous = f64::NAN;
    let mut column = vec![0.0; max_m + 1];
    for j in 0..max_m {
        apply(&basis[j], &mut w);
        if !w.iter().all(|x| x.is_finite()) {
            return None;
        }
        let scale = w.norm();
        column.iter_mut().for_each(|c| *c = 0.0);
        orthogonalise(&mut w, &basis, Some(&mut column[..=j]));
        for (i, c) in column[..=j].iter().enumerate() {
            h[(i, j)] = *c;
        }
        let beta = w.norm();
        let m = j + 1;
        if beta <= 1e-13 * scale.max(f64::MIN_POSITIVE) {
            // An invariant subspace: H's eigenvalues so far are exact; go on from a fresh direction.
            h[(m, j)] = 0.0;
            if m < n {
                let mut fresh = start_vector(n, m);
                orthogonalise(&mut fresh, &basis, None);
                let norm = fresh.norm();
                if norm <= 1e-8 {
                    return None; // no direction left to add at working accuracy: decide densely
                }
                basis.push(fresh / norm);
            }
        } else {
            h[(m, j)] = beta;
            basis.push(&w / beta);
        }
        if m == n {
            // The basis spans ℝⁿ: H is similar to M.
            return top_ritz(&h.view((0, 0), (m, m)).into_owned(), 0.0).map(|r| r.0);
        }
        if m == next_check || m == max_m {
            let (theta, residual) = top_ritz(&h.view((0, 0), (m, m)).into_owned(), h[(m, j)])?;
            if residual <= tol * theta.max(f64::MIN_POSITIVE)
                && (theta - previous).abs() <= tol * theta.max(f64::MIN_POSITIVE)
            {
                return Some(theta);
            }
            previous = theta;
            next_check = (m + (m / 4).max(12)).min(max_m);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spectral_radius_of_known_matrices() {
        let rot = DMatrix::from_row_slice(2, 2, &[0.0, -2.0, 2.0, 0.0]); // eigenvalues ±2i
        assert!((spectral_radius(&rot) - 2.0).abs() < 1e-12);
        let tri = DMatrix::from_row_slice(3, 3, &[0.5, 7.0, 1.0, 0.0, -0.9, 3.0, 0.0, 0.0, 0.2]);
        assert!((spectral_radius(&tri) - 0.9).abs() < 1e-12);
        assert_eq!(spectral_radius(&DMatrix::zeros(2, 2)), 0.0);
        assert_eq!(spectral_radius(&DMatrix::from_element(1, 1, f64::NAN)), f64::INFINITY);
        assert_eq!(spectral_radius(&DMatrix::from_element(1, 1, -3.0)), 3.0);
    }

    /// The Schur fallback on its own (nalgebra's bounded Schur iteration converges on every matrix here, so
    /// `spectral_radius` never reaches it in these tests): known spectral radii, a defective (Jordan) matrix
    /// whose powers grow like k·λ^k, and a nilpotent one whose square is zero.
    #[test]
    fn gelfand_fallback_estimates_known_radii() {
        let m = |r: usize, v: &[f64]| DMatrix::from_row_slice(r, r, v);
        let diag = m(3, &[0.5, 0.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0, 1.0]);
        assert!((gelfand_radius(&diag) - 2.0).abs() < 1e-12, "{}", gelfand_radius(&diag));
        let rot = m(2, &[0.0, -2.0, 2.0, 0.0]);
        // ‖M^k‖_F = √2 · 2^k here, so the estimate is 2 · 2^(1/2^30): within 2e-9 of 2.
        assert!((gelfand_radius(&rot) - 2.0).abs() < 2e-9, "{}", gelfand_radius(&rot));
        let small = m(2, &[0.0, -1e-3, 1e-3, 0.0]);
        assert!((gelfand_radius(&small) - 1e-3).abs() < 1e-12, "{}", gelfand_radius(&small));
        let jordan = m(2, &[0.9, 1.0, 0.0, 0.9]);
        assert!((gelfand_radius(&jordan) - 0.9).abs() < 1e-7, "{}", gelfand_radius(&jordan));
        assert_eq!(gelfand_radius(&m(2, &[0.0, 1.0, 0.0, 0.0])), 0.0);
        assert_eq!(gelfand_radius(&DMatrix::zeros(3, 3)), 0.0);
        assert!((gelfand_radius(&m(1, &[-3.0])) - 3.0).abs() < 1e-12);
        let full = m(3, &[0.2, 0.7, -0.1, 0.4, -0.3, 0.5, 0.0, 0.6, 0.1]);
        let want = dense_radius(&full);
        assert!((gelfand_radius(&full) - want).abs() < 1e-7 * want, "{} vs {want}", gelfand_radius(&full));
    }

    /// S diag(λ) S⁻¹ for a well-conditioned S: a matrix whose spectrum is known exactly without any
    /// eigen-solver (2 × 2 rotation-scaling blocks for the complex pairs).
    fn with_spectrum(blocks: &[(f64, f64)], seed: u64) -> DMatrix<f64> {
        let n: usize = blocks.iter().map(|(_, im)| if *im == 0.0 { 1 } else { 2 }).sum();
        let mut d = DMatrix::zeros(n, n);
        let mut i = 0;
        for &(re, im) in blocks {
            if im == 0.0 {
                d[(i, i)] = re;
                i += 1;
            } else {
                d[(i, i)] = re;
                d[(i + 1, i + 1)] = re;
                d[(i, i + 1)] = im;
                d[(i + 1, i)] = -im;
                i += 2;
            }
        }
        let mut state = seed;
        let mut rnd = || {
            state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let s = DMatrix::<f64>::identity(n, n) + DMatrix::from_fn(n, n, |_, _| rnd() * 0.4 / (n as f64).sqrt());
        let s_inv = s.clone().try_inverse().expect("I + a small perturbation is invertible");
        s * d * s_inv
    }

    /// Arnoldi against a spectrum known by construction: a real dominant eigenvalue, a dominant complex pair,
    /// a dominant eigenvalue inside a tight cluster, and a negative one.
    #[test]
    fn arnoldi_finds_the_outermost_eigenvalue_of_known_spectra() {
        let n = 400;
        let interior = |k: usize| -> (f64, f64) {
            let t = k as f64 / n as f64;
            (0.8 * (7.0 * t).cos() * t.sqrt(), 0.0)
        };
        type Case = (&'static str, Vec<(f64, f64)>, f64);
        let cases: Vec<Case> = vec![
            ("real", (0..n - 1).map(interior).chain([(0.97, 0.0)]).collect(), 0.97),
            (
                "complex pair",
                (0..n - 2).map(interior).chain([(0.6, 0.75)]).collect(),
                (0.6f64 * 0.6 + 0.75 * 0.75).sqrt(),
            ),
            ("cluster", (0..n - 8).map(interior).chain((0..8).map(|k| (0.95 - 1e-4 * k as f64, 0.0))).collect(), 0.95),
            ("negative", (0..n - 1).map(interior).chain([(-0.99, 0.0)]).collect(), 0.99),
        ];
        for (name, spectrum, want) in cases {
            let m = with_spectrum(&spectrum, 7);
            assert!(m.nrows() > DENSE_MAX);
            let got = arnoldi_radius(m.nrows(), |x, y| y.gemv(1.0, &m, x, 0.0)).expect("converges");
            assert!((got - want).abs() <= 1e-10, "{name}: {got} vs {want}");
            assert!((spectral_radius(&m) - want).abs() <= 1e-10, "{name}");
            assert!((dense_radius(&m) - want).abs() <= 1e-10, "{name}: dense {}", dense_radius(&m));
        }
    }

    /// A basis that reaches the full dimension is exact, an invariant start subspace is left, and an
    /// operator that yields a NaN defers to the caller.
    #[test]
    fn arnoldi_edge_cases() {
        let m = with_spectrum(&[(0.3, 0.0), (-0.5, 0.2), (0.1, 0.0), (0.45, 0.0)], 3);
        let want = dense_radius(&m);
        let got = arnoldi_radius(m.nrows(), |x, y| y.gemv(1.0, &m, x, 0.0)).unwrap();
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        // The identity: every vector is invariant, every step breaks down.
        let id = DMatrix::<f64>::identity(30, 30) * 0.5;
        assert!((arnoldi_radius(30, |x, y| y.gemv(1.0, &id, x, 0.0)).unwrap() - 0.5).abs() < 1e-14);
        // A block-diagonal matrix: a diagonal block of 2 and a larger one the first directions may miss.
        let mut blk = DMatrix::<f64>::zeros(300, 300);
        for i in 0..300 {
            blk[(i, i)] = if i == 299 { 0.9 } else { 0.1 + 0.5 * (i as f64 / 300.0) };
        }
        assert!((arnoldi_radius(300, |x, y| y.gemv(1.0, &blk, x, 0.0)).unwrap() - 0.9).abs() < 1e-12);
        assert_eq!(arnoldi_radius(300, |_, y| y.fill(f64::NAN)), None);
        assert_eq!(arnoldi_radius(0, |_, _| {}), Some(0.0));
    }
}
