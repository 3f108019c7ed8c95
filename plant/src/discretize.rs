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
