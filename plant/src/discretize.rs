//! Zero-order-hold discretisation [2.24] by the augmented-matrix exponential.
//!
//! For ẋ = A_c x + B_c u + c with u held over [0, T_s]:
//!
//! ```text
//! exp( [A_c B_c c; 0 0 0] T_s ) = [A B b; 0 I 0; 0 0 1],  A = e^{A_c T_s},  B = ∫₀^{T_s} e^{A_c t} dt B_c
//! ```
//!
//! The affine column b carries f(x_o, u_o) − A_c x_o − B_c u_o of a linearisation away from an
//! equilibrium (it is zero at rest and on straight cruise).

use crate::model::{self, Input, OperatingPoint, State};
use crate::params::VehicleParams;
use nalgebra::{DMatrix, Matrix6, Matrix6x3, Vector3, Vector6};
use serde::Serialize;

/// The discrete-time prediction model x(k+1) = A x(k) + B u(k) + b.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Discretization {
    /// Continuous-time state matrix A_c [2.23a].
    pub ac: Matrix6<f64>,
    /// Continuous-time input matrix B_c [2.23b].
    pub bc: Matrix6x3<f64>,
    /// A = e^{A_c T_s} [2.24].
    pub a: Matrix6<f64>,
    /// B = ∫₀^{T_s} e^{A_c t} dt B_c [2.24].
    pub b: Matrix6x3<f64>,
    /// Affine term b of the absolute-coordinate model (zero at an equilibrium).
    pub affine: Vector6<f64>,
    /// Sampling time T_s.
    pub ts: f64,
}

/// ZOH of the linearisation of the vehicle at `op` over `ts` seconds.
pub fn zoh(p: &VehicleParams, op: &OperatingPoint, ts: f64) -> Discretization {
    let ac = model::jacobian_state(p, op);
    let bc = model::jacobian_input(p);
    let xo: State = op.state();
    let uo: Input = op.input(p);
    let c = model::dynamics(p, &xo, &uo, &Vector3::zeros()) - ac * xo - bc * uo;
    let mut m = DMatrix::<f64>::zeros(10, 10);
    m.view_mut((0, 0), (6, 6)).copy_from(&ac);
    m.view_mut((0, 6), (6, 3)).copy_from(&bc);
    m.view_mut((0, 9), (6, 1)).copy_from(&c);
    let e = (m * ts).exp();
    Discretization {
        ac,
        bc,
        a: e.fixed_view::<6, 6>(0, 0).into_owned(),
        b: e.fixed_view::<6, 3>(0, 6).into_owned(),
        affine: e.fixed_view::<6, 1>(0, 9).into_owned(),
        ts,
    }
}

impl Discretization {
    /// One step of the linear model.
    pub fn step(&self, x: &State, u: &Input) -> State {
        self.a * x + self.b * u + self.affine
    }

    /// Eigenvalues of A as (re, im) pairs, sorted by modulus then real part.
    pub fn eigenvalues(&self) -> Vec<(f64, f64)> {
        let mut ev: Vec<(f64, f64)> = self.a.complex_eigenvalues().iter().map(|z| (z.re, z.im)).collect();
        ev.sort_by(|x, y| {
            let mx = x.0.hypot(x.1);
            let my = y.0.hypot(y.1);
            mx.total_cmp(&my).then(x.0.total_cmp(&y.0)).then(x.1.total_cmp(&y.1))
        });
        ev
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Independent oracle: A = Σ (A_c T)^k / k!, B = Σ A_c^k T^{k+1}/(k+1)! B_c, summed far past convergence.
    fn series(ac: &Matrix6<f64>, bc: &Matrix6x3<f64>, ts: f64) -> (Matrix6<f64>, Matrix6x3<f64>) {
        let mut a = Matrix6::identity();
        let mut gamma = Matrix6::identity() * ts;
        let mut term = Matrix6::identity();
        for k in 1..60 {
            term = term * ac * ts / k as f64; // (A_c T)^k / k!
            a += term;
            gamma += term * ts / (k as f64 + 1.0); // A_c^k T^{k+1}/(k+1)!
        }
        (a, gamma * bc)
    }

    #[test]
    fn zoh_matches_series_expansion() {
        let p = VehicleParams::default();
        for op in [
            OperatingPoint::default(),
            OperatingPoint { psi: 0.0, velocity: [1.0, 0.0, 0.0] },
            OperatingPoint { psi: 1.1, velocity: [0.6, 0.2, -0.1] },
        ] {
            let d = zoh(&p, &op, 0.2);
            let (a, b) = series(&d.ac, &d.bc, 0.2);
            assert!((d.a - a).abs().max() < 1e-12, "A: {}", (d.a - a).abs().max());
            assert!((d.b - b).abs().max() < 1e-12, "B: {}", (d.b - b).abs().max());
        }
    }

    /// Independent oracle for A, B, b and `step`: RK4 on ẋ = A_c x + B_c u + c, where the affine c makes the
    /// linear model agree with the nonlinear f at the operating point (c = f(x_o, u_o) − A_c x_o − B_c u_o).
    fn rk4_affine(p: &VehicleParams, op: &OperatingPoint, x0: &State, u: &Input, ts: f64) -> State {
        let ac = model::jacobian_state(p, op);
        let bc = model::jacobian_input(p);
        let (xo, uo) = (op.state(), op.input(p));
        let f0 = model::dynamics(p, &xo, &uo, &Vector3::zeros());
        let f = |x: &State| ac * (x - xo) + bc * (u - uo) + f0;
        let n = 2000;
        let h = ts / n as f64;
        let mut x = *x0;
        for _ in 0..n {
            let k1 = f(&x);
            let k2 = f(&(x + k1 * (h / 2.0)));
            let k3 = f(&(x + k2 * (h / 2.0)));
            let k4 = f(&(x + k3 * h));
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        x
    }

    #[test]
    fn step_matches_the_integrated_affine_model() {
        let p = VehicleParams::default();
        // Away from an equilibrium of the positions (ψ ≠ 0, sway and yaw rate ≠ 0), so the affine term is not zero.
        let op = OperatingPoint { psi: 0.7, velocity: [0.8, -0.3, 0.2] };
        let d = zoh(&p, &op, 0.5);
        assert_eq!(d.ts, 0.5);
        assert!(d.affine.abs().max() > 1e-3, "{}", d.affine);
        let x0 = Vector6::new(1.0, -2.0, 0.5, 0.6, 0.1, -0.05);
        let u = Input::new(120.0, -15.0, 4.0);
        let want = rk4_affine(&p, &op, &x0, &u, 0.5);
        let got = d.step(&x0, &u);
        assert!((got - want).abs().max() < 1e-10, "{}", (got - want).abs().max());
        // From x_o with u_o the affine model follows the nonlinear one to first order: ẋ(0) = f(x_o, u_o).
        let xo = op.state();
        let uo = op.input(&p);
        let f0 = model::dynamics(&p, &xo, &uo, &Vector3::zeros());
        let tiny = zoh(&p, &op, 1e-6);
        let slope = (tiny.step(&xo, &uo) - xo) / 1e-6;
        assert!((slope - f0).abs().max() < 1e-5, "{}", (slope - f0).abs().max());
    }

    #[test]
    fn eigenvalues_are_sorted_by_modulus() {
        let p = VehicleParams::default();
        let d = zoh(&p, &OperatingPoint { psi: 0.0, velocity: [1.0, 0.0, 0.0] }, 0.2);
        let ev = d.eigenvalues();
        assert_eq!(ev.len(), 6);
        for w in ev.windows(2) {
            assert!(w[0].0.hypot(w[0].1) <= w[1].0.hypot(w[1].1) + 1e-15, "{ev:?}");
        }
        // The product of the eigenvalues is det A = e^{tr(A_c) T_s}.
        let det = (d.ac.trace() * 0.2).exp();
        let prod = ev.iter().fold((1.0, 0.0), |(re, im), (a, b)| (re * a - im * b, re * b + im * a));
        assert!((prod.0 - det).abs() < 1e-12 && prod.1.abs() < 1e-12, "{prod:?} vs {det}");
    }

    #[test]
    fn at_rest_three_modes_on_the_unit_circle() {
        let p = VehicleParams::default();
        let d = zoh(&p, &OperatingPoint::default(), 0.2);
        let ev = d.eigenvalues();
        let ones = ev.iter().filter(|(re, im)| (re - 1.0).abs() < 1e-9 && im.abs() < 1e-9).count();
        assert_eq!(ones, 3, "{ev:?}");
        let stable = ev.iter().filter(|(re, im)| re.hypot(*im) < 1.0 - 1e-3).count();
        assert_eq!(stable, 3);
        // The stable ones are e^{-d/m T_s}.
        for (i, want) in [(-170.0f64 / 200.0), (-100.0 / 250.0), (-50.0 / 80.0)].iter().enumerate() {
            let target = (want * 0.2).exp();
            assert!(ev.iter().any(|(re, im)| (re - target).abs() < 1e-12 && im.abs() < 1e-12), "mode {i}");
        }
        assert_eq!(d.affine, Vector6::zeros());
    }

    #[test]
    fn cruise_exposes_the_sway_yaw_instability() {
        let p = VehicleParams::default();
        let d = zoh(&p, &OperatingPoint { psi: 0.0, velocity: [1.0, 0.0, 0.0] }, 0.2);
        let ev = d.eigenvalues();
        let (re, im) = *ev.last().unwrap();
        assert!(im.abs() < 1e-12);
        assert!((re - 1.0415).abs() < 5e-5, "largest eigenvalue {re}");
        // Straight cruise is an equilibrium of the velocities and the position rows are linear in v.
        assert!(d.affine.abs().max() < 1e-12);
    }
}
