//! Frames: the model's and ROS's (REP 103, REP 105).
//!
//! The model is the thesis's (§2.1): the earth-fixed frame {E} is NED (X north, Y east, Z down) and the
//! body frame {B} is FRD (x forward, y starboard, z down); ψ turns from north towards east, and the
//! state is x = [p_x, p_y, p_ψ, v_u, v_v, v_r], the input τ = [τ_u, τ_v, τ_r]. ROS wants `map` ENU (x
//! east, y north, z up) and `base_link` FLU (x forward, y left, z up). The change of frame is a
//! reflection, the same for poses and vectors:
//!
//! | model (NED / FRD) | ROS (ENU / FLU) |
//! |---|---|
//! | p_x (north), p_y (east) | x = p_y, y = p_x |
//! | ψ (from north, clockwise seen from above) | yaw = π/2 − ψ (from east, anticlockwise) |
//! | v_u, v_v (starboard), v_r | linear.x = v_u, linear.y = −v_v, angular.z = −v_r |
//! | τ_u, τ_v, τ_r | force.x = τ_u, force.y = −τ_v, torque.z = −τ_r |
//!
//! Each map is its own inverse up to the heading's offset, which [`ros_command`] undoes for a command
//! coming back.

use super::msgs::PlanarPose;

/// The ENU pose of a model pose (p_x, p_y, ψ).
pub fn enu_pose(p_x: f64, p_y: f64, psi: f64) -> PlanarPose {
    PlanarPose { x: p_y, y: p_x, yaw: wrap(std::f64::consts::FRAC_PI_2 - psi) }
}

/// The FLU twist (linear x, y; yaw rate) of the model's body velocities (v_u, v_v, v_r).
pub fn flu_twist(v_u: f64, v_v: f64, v_r: f64) -> ([f64; 2], f64) {
    ([v_u, -v_v], -v_r)
}

/// The FLU wrench (force, torque) of a model input τ.
pub fn flu_wrench(tau: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    ([tau[0], -tau[1], 0.0], [0.0, 0.0, -tau[2]])
}

/// The model input τ of an FLU wrench (the components out of the plane are ignored).
pub fn ros_command(force: [f64; 3], torque: [f64; 3]) -> [f64; 3] {
    [force[0], -force[1], -torque[2]]
}

/// An angle in (−π, π].
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let w = a - t * (a / t).round();
    if w <= -std::f64::consts::PI { w + t } else { w }
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_plant::model::rotation;
    use nalgebra::Vector3;
    use std::f64::consts::{FRAC_PI_2, PI};

    #[test]
    fn headings_map_to_the_compass() {
        // North in NED (ψ = 0) is +y in ENU (yaw π/2); east (ψ = π/2) is +x (yaw 0); west is yaw π.
        assert!((enu_pose(0.0, 0.0, 0.0).yaw - FRAC_PI_2).abs() < 1e-15);
        assert!(enu_pose(0.0, 0.0, FRAC_PI_2).yaw.abs() < 1e-15);
        assert!((enu_pose(0.0, 0.0, -FRAC_PI_2).yaw - PI).abs() < 1e-15);
        let p = enu_pose(10.0, 3.0, 0.0);
        assert_eq!((p.x, p.y), (3.0, 10.0));
    }

    /// The independent check: a body velocity moved to the earth frame in the model (J(ψ) [2.9], NED)
    /// and then mapped to ENU equals the FLU velocity rotated by the ENU yaw.
    #[test]
    fn velocities_agree_in_both_frames() {
        for (psi, nu) in [(0.3, [1.0, 0.2, 0.0]), (-2.0, [0.5, -0.7, 0.1]), (3.0, [0.0, 1.0, -0.4])] {
            let ned = rotation(psi) * Vector3::new(nu[0], nu[1], nu[2]);
            let (enu_x, enu_y) = (ned[1], ned[0]);
            let yaw = enu_pose(0.0, 0.0, psi).yaw;
            let (lin, r) = flu_twist(nu[0], nu[1], nu[2]);
            let (s, c) = yaw.sin_cos();
            assert!((c * lin[0] - s * lin[1] - enu_x).abs() < 1e-12);
            assert!((s * lin[0] + c * lin[1] - enu_y).abs() < 1e-12);
            // Yaw rates: d(π/2 − ψ)/dt = −ψ̇.
            assert!((r + ned[2]).abs() < 1e-12);
        }
    }

    #[test]
    fn a_command_goes_there_and_back() {
        let tau = [170.0, -3.5, 12.25];
        let (f, t) = flu_wrench(tau);
        assert_eq!(ros_command(f, t), tau);
        assert_eq!(f, [170.0, 3.5, 0.0]);
        assert_eq!(t, [0.0, 0.0, -12.25]);
    }

    #[test]
    fn wrap_lands_in_the_half_open_interval() {
        for a in [-7.0, -PI, -1.0, 0.0, PI, 4.0, 100.0] {
            let w = wrap(a);
            assert!(w > -PI && w <= PI, "{a} → {w}");
            assert!(((a - w) / std::f64::consts::TAU - ((a - w) / std::f64::consts::TAU).round()).abs() < 1e-9);
        }
    }
}
