//! The nonlinear 3-DOF model of the thesis and its linearisation.
//!
//! State x = [p_x, p_y, p_ψ, v_u, v_v, v_r] (earth-fixed pose, body-fixed velocities), input
//! τ = [τ_u, τ_v, τ_r].

use crate::params::VehicleParams;
use nalgebra::{Matrix3, Matrix6, Matrix6x3, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// Vehicle state [p_x, p_y, p_ψ, v_u, v_v, v_r].
pub type State = Vector6<f64>;
/// Generalised force [τ_u, τ_v, τ_r].
pub type Input = Vector3<f64>;

/// Rotation J(p_ψ) from body to earth frame [2.9].
pub fn rotation(psi: f64) -> Matrix3<f64> {
    let (s, c) = psi.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Coriolis and centripetal matrix C(ν) [2.12].
pub fn coriolis(p: &VehicleParams, nu: &Vector3<f64>) -> Matrix3<f64> {
    let [mu, mv, _] = p.mass;
    Matrix3::new(0.0, 0.0, -mv * nu[1], 0.0, 0.0, mu * nu[0], mv * nu[1], -mu * nu[0], 0.0)
}

/// ẋ = f(x, τ) of [2.7], with the ocean-current drift force of Method 2 [2.19a]: the earth-fixed load
/// `current` enters the body frame as J(p_ψ)⁻¹ d_c.
pub fn dynamics(p: &VehicleParams, x: &State, tau: &Input, current: &Vector3<f64>) -> State {
    let psi = x[2];
    let nu = Vector3::new(x[3], x[4], x[5]);
    let j = rotation(psi);
    let eta_dot = j * nu; // [2.8b]
    let m = Vector3::from(p.mass);
    let d = Vector3::from(p.damping);
    let force = tau + j.transpose() * current - coriolis(p, &nu) * nu - d.component_mul(&nu);
    let nu_dot = force.component_div(&m); // [2.8a], M diagonal
    Vector6::new(eta_dot[0], eta_dot[1], eta_dot[2], nu_dot[0], nu_dot[1], nu_dot[2])
}

/// Operating point (x_o, u_o) of the linearisation [2.22]. Positions do not enter the Jacobians; the
/// heading and the body velocities do.
///
/// ```toml
/// [model.operating_point]
/// psi = 0.0           # rad
/// velocity = [0.0, 0.0, 0.0]  # v_u, v_v, v_r: [0,0,0] is the thesis's at-rest model, [1,0,0] cruise
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct OperatingPoint {
    /// Heading p_ψo.
    #[serde(default)]
    pub psi: f64,
    /// Body velocities v_uo, v_vo, v_ro.
    #[serde(default)]
    pub velocity: [f64; 3],
}

impl OperatingPoint {
    /// The state x_o (at the origin of the earth frame).
    pub fn state(&self) -> State {
        Vector6::new(0.0, 0.0, self.psi, self.velocity[0], self.velocity[1], self.velocity[2])
    }

    /// The input u_o that holds the body velocities steady: C(ν_o)ν_o + Dν_o.
    pub fn input(&self, p: &VehicleParams) -> Input {
        let nu = Vector3::from(self.velocity);
        coriolis(p, &nu) * nu + Vector3::from(p.damping).component_mul(&nu)
    }
}

/// A_c = ∂f/∂x at the operating point [2.23a].
pub fn jacobian_state(p: &VehicleParams, op: &OperatingPoint) -> Matrix6<f64> {
    let [mu, mv, mr] = p.mass;
    let [du, dv, dr] = p.damping;
    let (s, c) = op.psi.sin_cos();
    let [u0, v0, r0] = op.velocity;
    let mut a = Matrix6::zeros();
    a[(0, 2)] = -v0 * c - u0 * s;
    a[(0, 3)] = c;
    a[(0, 4)] = -s;
    a[(1, 2)] = u0 * c - v0 * s;
    a[(1, 3)] = s;
    a[(1, 4)] = c;
    a[(2, 5)] = 1.0;
    a[(3, 3)] = -du / mu;
    a[(3, 4)] = mv / mu * r0;
    a[(3, 5)] = mv / mu * v0;
    a[(4, 3)] = -mu / mv * r0;
    a[(4, 4)] = -dv / mv;
    a[(4, 5)] = -mu / mv * u0;
    a[(5, 3)] = (mu - mv) / mr * v0;
    a[(5, 4)] = (mu - mv) / mr * u0;
    a[(5, 5)] = -dr / mr;
    a
}

/// B_c = ∂f/∂u [2.23b].
pub fn jacobian_input(p: &VehicleParams) -> Matrix6x3<f64> {
    let mut b = Matrix6x3::zeros();
    for i in 0..3 {
        b[(3 + i, i)] = 1.0 / p.mass[i];
    }
    b
}

/// Output matrix C of [2.23c]: the pose.
pub fn output_matrix() -> nalgebra::Matrix3x6<f64> {
    let mut c = nalgebra::Matrix3x6::zeros();
    for i in 0..3 {
        c[(i, i)] = 1.0;
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd_jacobian(p: &VehicleParams, x0: &State, u0: &Input) -> (Matrix6<f64>, Matrix6x3<f64>) {
        let h = 1e-6;
        let zero = Vector3::zeros();
        let mut a = Matrix6::zeros();
        for j in 0..6 {
            let mut xp = *x0;
            let mut xm = *x0;
            xp[j] += h;
            xm[j] -= h;
            let col = (dynamics(p, &xp, u0, &zero) - dynamics(p, &xm, u0, &zero)) / (2.0 * h);
            a.set_column(j, &col);
        }
        let mut b = Matrix6x3::zeros();
        for j in 0..3 {
            let mut up = *u0;
            let mut um = *u0;
            up[j] += h;
            um[j] -= h;
            let col = (dynamics(p, x0, &up, &zero) - dynamics(p, x0, &um, &zero)) / (2.0 * h);
            b.set_column(j, &col);
        }
        (a, b)
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let p = VehicleParams::default();
        for op in [
            OperatingPoint::default(),
            OperatingPoint { psi: 0.0, velocity: [1.0, 0.0, 0.0] },
            OperatingPoint { psi: 0.7, velocity: [0.8, -0.3, 0.2] },
            OperatingPoint { psi: -2.1, velocity: [-0.4, 0.5, -0.6] },
        ] {
            let (a_fd, b_fd) = fd_jacobian(&p, &op.state(), &op.input(&p));
            let a = jacobian_state(&p, &op);
            let b = jacobian_input(&p);
            assert!((a - a_fd).abs().max() < 1e-7, "A_c mismatch at {op:?}: {}", (a - a_fd).abs().max());
            assert!((b - b_fd).abs().max() < 1e-7);
        }
    }

    #[test]
    fn coriolis_is_skew_symmetric() {
        let p = VehicleParams::default();
        let c = coriolis(&p, &Vector3::new(0.3, -1.2, 0.5));
        assert!((c + c.transpose()).abs().max() < 1e-12);
    }

    #[test]
    fn operating_input_is_an_equilibrium_of_the_velocities() {
        let p = VehicleParams::default();
        let op = OperatingPoint { psi: 0.3, velocity: [1.0, 0.1, 0.05] };
        let f = dynamics(&p, &op.state(), &op.input(&p), &Vector3::zeros());
        assert!(f.fixed_rows::<3>(3).abs().max() < 1e-12);
        // At rest with u_o = [170, 0, 0] the surge settles at 1 m/s (the thesis's u*).
        let cruise = OperatingPoint { psi: 0.0, velocity: [1.0, 0.0, 0.0] };
        assert!((cruise.input(&p) - Vector3::new(170.0, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn current_enters_through_the_inverse_rotation() {
        let p = VehicleParams::default();
        let x = Vector6::new(0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0);
        // NED/FRD (thesis §2.1): heading east (ψ = π/2), an earth-fixed force along +X (north) pushes the
        // body to port (−sway, y being starboard).
        let f = dynamics(&p, &x, &Vector3::zeros(), &Vector3::new(10.0, 0.0, 0.0));
        assert!(f[3].abs() < 1e-12);
        assert!((f[4] + 10.0 / 250.0).abs() < 1e-12);
    }
}
