//! Actuator effectiveness Γ̂ in a controller's model (chapter 4): the faulty input matrix B·diag(Γ̂) [4.1]
//! and the feed-forward u^*/Γ̂ [4.2]. Every scheme builds both from here, so the LQR, MPC and game
//! redesigns share one definition (and one floating-point operation order).

use auv_plant::Input;
use nalgebra::DMatrix;

/// B · diag(Γ̂): the input matrix of a vehicle with effectiveness Γ̂ ([4.1], B_i^f). Column c of B is
/// scaled by Γ̂_c.
pub(crate) fn faulty_b(b: &DMatrix<f64>, gamma_hat: &[f64; 3]) -> DMatrix<f64> {
    let mut out = b.clone();
    for (c, g) in gamma_hat.iter().enumerate() {
        out.column_mut(c).scale_mut(*g);
    }
    out
}

/// The feed-forward u^*/Γ̂ of a vehicle with believed effectiveness Γ̂ [4.2]: scaled so that the degraded
/// actuator still delivers u^*.
pub(crate) fn feed_forward(u_star: Input, gamma_hat: &[f64; 3]) -> Input {
    u_star.component_div(&Input::from(*gamma_hat))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faulty_b_is_b_times_diag_gamma() {
        let b = DMatrix::from_fn(6, 3, |i, j| (i as f64 + 1.0) * 1e-4 - j as f64 * 3e-5);
        let g = [0.6, 1.0, 0.35];
        let want = &b * DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&g));
        assert_eq!(faulty_b(&b, &g), want);
        assert_eq!(feed_forward(Input::new(170.0, 0.0, -2.0), &[0.5, 1.0, 0.8]), Input::new(340.0, 0.0, -2.5));
    }
}
