//! Model-based estimator of the actuator effectiveness Γ of one vehicle, from its own motion and the τ it
//! applied (issue 32; docs/fdi-estimator.md).
//!
//! The regression. Over one sampling interval the nonlinear 3-DOF model [2.7]/[2.19] with the effective
//! input Γ⊙τ and the earth-fixed current load d_c gives, to first order in the input,
//!
//! ```text
//! y_k = ν_{k+1} − F_ν(x_k, 0, 0)  =  Φ_k Γ + G_k d + e_k                                   (E.1)
//! Φ_k[:, a] = F_ν(x_k, τ_a e_a, 0) − F_ν(x_k, 0, 0)      (≈ T_s M⁻¹ τ_a e_a, a = u, v, r)
//! G_k[:, j] = F_ν(x_k, 0, s_d e_j) − F_ν(x_k, 0, 0)      (≈ T_s M⁻¹ J(ψ_k)ᵀ s_d e_j, j = x, y)
//! ```
//!
//! where F is one step of the model's own RK4 (10 sub-steps, the plant's), τ_k the saturated command held
//! over the step (the plant saturates before a fault acts), d = d_c / s_d the current in units of
//! s_d = [`CURRENT_SCALE`] and e_k what the model does not explain (measurement noise, the current's drift).
//! The parameters θ = [Γ_u, Γ_v, Γ_r, d_x, d_y] are estimated by recursive least squares with *selective*
//! forgetting: each step P ← Λ⁻½ P Λ⁻½ with Λ = diag(μ, μ, μ, μ_d, μ_d), then
//!
//! ```text
//! r = y − H θ̂,  H = [Φ  G],  S = I + H P Hᵀ,  K = P Hᵀ S⁻¹,  θ̂ ← θ̂ + K r,  P ← (I − K H) P   (E.2)
//! ```
//!
//! Identifiability: on a constant command an LOE and a change of the current move the vehicle alike. The
//! current is earth-fixed and drifts slowly ([2.20]: σ_w = 5·10⁻³ N per step), the fault is a step on a
//! commanded body axis. So d is learnt while the command varies (the start-up transient, every manoeuvre,
//! every heading change, which turns d_c across the body axes; the sway row, whose command is small, sees
//! it alone) and forgotten slowly (μ_d, time constant T_s/(1 − μ_d) ≈ 200 s), while Γ's information is
//! forgotten fast (μ, T_s/(1 − μ) ≈ 2 s): a sudden change on a commanded axis goes to Γ because Γ's
//! covariance is two orders of magnitude larger than d's at that moment. No excitation is added.
//!
//! Freezing: an axis whose |τ_a| is below `excitation`·τ_max,a carries no information on Γ_a; its column is
//! left out of the update, it is not forgotten and its cross-covariances are dropped, so Γ̂_a and P_aa stay
//! exactly as they were. Each diagonal entry of P is bounded by `covariance_max` (a congruence by a diagonal
//! scaling, which keeps P positive semi-definite). Γ̂ is kept in [Γ_min, 2] (2 lets a hard-over show as an
//! excess) and reported clipped to [Γ_min, 1].
//!
//! Expected behaviour (steady state, constant regressor φ on an axis, white e of std σ_e):
//! time constant T_s/(1 − μ) (Γ̂ − Γ decays as μⁿ after a step), lag ρ μ/(1 − μ) behind a ramp of ρ per
//! step, and std(Γ̂) = (σ_e/|φ|)·√((1 − μ)/(1 + μ)).                                          (E.3)

use super::GAMMA_MIN;
use auv_plant::model::State;
use auv_plant::team::rk4;
use auv_plant::{Input, VehicleParams};
use nalgebra::{SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

/// Scale s_d of the current parameters [N]: d = d_c / s_d, so that their regressors are of the order of Γ's.
pub const CURRENT_SCALE: f64 = 100.0;
/// Largest raw Γ̂ the estimator keeps (a hard-over looks like Γ > 1).
pub const GAMMA_RAW_MAX: f64 = 2.0;
/// RK4 sub-steps of the estimator's model step F (the plant's default and minimum).
const SUBSTEPS: u32 = 10;

type P5 = SMatrix<f64, 5, 5>;
type H35 = SMatrix<f64, 3, 5>;
type V5 = SVector<f64, 5>;

/// Settings of [`LoeEstimator`] (`[fdi.estimator]`).
///
/// ```toml
/// [fdi.estimator]
/// forgetting = 0.9            # μ of Γ: time constant T_s/(1 − μ) = 2 s at T_s = 0.2 s
/// current_forgetting = 0.999  # μ_d of the current: 200 s
/// excitation = 0.1            # freeze an axis while |τ_a| < 0.1 τ_max,a
/// covariance_max = 1000.0     # bound of each diagonal entry of P
/// initial_covariance = 1.0    # P(0) of every parameter (Γ̂(0) = 1, d̂(0) = 0)
/// estimate_current = true     # false: no current in the regression (it then shows in Γ̂)
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorConfig {
    /// Forgetting factor μ of the effectiveness, in (0, 1].
    pub forgetting: f64,
    /// Forgetting factor μ_d of the current, in (0, 1].
    pub current_forgetting: f64,
    /// Fraction of τ_max below which an axis is frozen, in [0, 1).
    pub excitation: f64,
    /// Bound of each diagonal entry of the covariance P (> 0).
    pub covariance_max: f64,
    /// P(0) of every parameter (> 0, ≤ `covariance_max`).
    pub initial_covariance: f64,
    /// Whether the current is a parameter.
    pub estimate_current: bool,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            forgetting: 0.9,
            current_forgetting: 0.999,
            excitation: 0.1,
            covariance_max: 1e3,
            initial_covariance: 1.0,
            estimate_current: true,
        }
    }
}

impl EstimatorConfig {
    /// Checks the ranges; the error names the field (under `fdi.estimator`).
    pub fn validate(&self) -> Result<(), crate::FieldError> {
        let f = |name: &str| format!("fdi.estimator.{name}");
        for (name, v) in [("forgetting", self.forgetting), ("current_forgetting", self.current_forgetting)] {
            if !(v.is_finite() && v > 0.0 && v <= 1.0) {
                return Err(crate::FieldError::new(f(name), format!("{v}: a forgetting factor must lie in (0, 1]")));
            }
        }
        if !(self.excitation.is_finite() && (0.0..1.0).contains(&self.excitation)) {
            return Err(crate::FieldError::new(
                f("excitation"),
                format!("{}: a fraction of τ_max in [0, 1)", self.excitation),
            ));
        }
        if !(self.covariance_max.is_finite() && self.covariance_max > 0.0) {
            return Err(crate::FieldError::new(
                f("covariance_max"),
                format!("{}: must be finite and > 0", self.covariance_max),
            ));
        }
        let p0 = self.initial_covariance;
        if !(p0.is_finite() && p0 > 0.0 && p0 <= self.covariance_max) {
            return Err(crate::FieldError::new(
                f("initial_covariance"),
                format!("{p0}: must lie in (0, covariance_max]"),
            ));
        }
        Ok(())
    }

    /// The estimator's time constant T_s/(1 − μ) [s] (infinite at μ = 1).
    pub fn time_constant(&self, ts: f64) -> f64 {
        ts / (1.0 - self.forgetting)
    }
}

/// One step's regression (E.1): y = H θ + e.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Regression {
    /// y_k = ν_{k+1} − F_ν(x_k, 0, 0).
    pub y: Vector3<f64>,
    /// H_k = [Φ_k G_k].
    pub h: H35,
    /// The saturated command τ_k behind Φ_k.
    pub tau: Input,
}

/// The RLS estimator (E.2) of one vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct LoeEstimator {
    cfg: EstimatorConfig,
    params: VehicleParams,
    ts: f64,
    theta: V5,
    p: P5,
    /// (step, measured state, saturated command) of the last step whose command is known.
    pending: Option<(u64, State, Input)>,
    frozen: [bool; 3],
    updates: u64,
}

impl LoeEstimator {
    /// An estimator of a vehicle with `params`, sampled every `ts` seconds: Γ̂ = 1, d̂ = 0, P = P(0) I.
    pub fn new(cfg: EstimatorConfig, params: VehicleParams, ts: f64) -> Self {
        Self {
            cfg,
            params,
            ts,
            theta: V5::new(1.0, 1.0, 1.0, 0.0, 0.0),
            p: P5::identity() * cfg.initial_covariance,
            pending: None,
            frozen: [true; 3],
            updates: 0,
        }
    }

    /// The settings.
    pub fn config(&self) -> &EstimatorConfig {
        &self.cfg
    }

    /// Γ̂ as reported: clipped to [Γ_min, 1].
    pub fn gamma(&self) -> [f64; 3] {
        std::array::from_fn(|a| self.theta[a].clamp(GAMMA_MIN, 1.0))
    }

    /// Γ̂ as estimated, in [Γ_min, 2] (above 1: the axis produces more than commanded, e.g. a hard-over).
    pub fn gamma_raw(&self) -> [f64; 3] {
        std::array::from_fn(|a| self.theta[a])
    }

    /// The estimated earth-fixed current load d̂_c [N] (x, y).
    pub fn current(&self) -> [f64; 2] {
        [self.theta[3] * CURRENT_SCALE, self.theta[4] * CURRENT_SCALE]
    }

    /// The covariance's diagonal (Γ_u, Γ_v, Γ_r, d_x/s_d, d_y/s_d).
    pub fn covariance_diagonal(&self) -> [f64; 5] {
        std::array::from_fn(|i| self.p[(i, i)])
    }

    /// Which axes were frozen at the last update.
    pub fn frozen(&self) -> [bool; 3] {
        self.frozen
    }

    /// How many regressions were taken.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The command the vehicle applied at step `k` (from the state measured at step `k`, passed to
    /// [`LoeEstimator::measured`] before): kept, saturated, for the regression of the step k → k+1.
    pub fn commanded(&mut self, k: u64, tau: &Input) {
        if let Some((step, _, u)) = &mut self.pending
            && *step == k
            && tau.iter().all(|v| v.is_finite())
        {
            *u = self.params.saturate(tau);
        }
    }

    /// The state measured at step `k`. With the previous step's state and command known, takes the
    /// regression k−1 → k; then waits for step k's command. A non-finite measurement is ignored (and breaks
    /// the chain: no regression spans it).
    pub fn measured(&mut self, k: u64, x: &State) {
        if x.iter().any(|v| !v.is_finite()) {
            self.pending = None;
            return;
        }
        if let Some((step, x0, u)) = self.pending.take()
            && step + 1 == k
        {
            let reg = self.regression(&x0, &u, x);
            self.update(&reg);
        }
        // The command of step k is not known yet: NaN until `commanded` tells it.
        self.pending = Some((k, *x, Input::repeat(f64::NAN)));
    }

    /// The regression (E.1) of the step from `x0` under the saturated command `tau` to the measured `x1`.
    pub fn regression(&self, x0: &State, tau: &Input, x1: &State) -> Regression {
        let p = &self.params;
        let zero = Vector3::zeros();
        let nu = |x: &State| Vector3::new(x[3], x[4], x[5]);
        let base = nu(&rk4(p, x0, &zero, &zero, self.ts, SUBSTEPS));
        let mut h = H35::zeros();
        for a in 0..3 {
            let mut u = Input::zeros();
            u[a] = tau[a];
            h.set_column(a, &(nu(&rk4(p, x0, &u, &zero, self.ts, SUBSTEPS)) - base));
        }
        for j in 0..2 {
            let mut d = Vector3::zeros();
            d[j] = CURRENT_SCALE;
            h.set_column(3 + j, &(nu(&rk4(p, x0, &zero, &d, self.ts, SUBSTEPS)) - base));
        }
        Regression { y: nu(x1) - base, h, tau: *tau }
    }

    /// One RLS step (E.2) on `reg`, with freezing, selective forgetting and the covariance bound. A
    /// regression with a non-finite entry (an unknown command) is skipped.
    pub fn update(&mut self, reg: &Regression) {
        if reg.y.iter().chain(reg.h.iter()).chain(reg.tau.iter()).any(|v| !v.is_finite()) {
            return;
        }
        let tmax = self.params.tau_max;
        self.frozen = std::array::from_fn(|a| reg.tau[a].abs() < self.cfg.excitation * tmax[a]);
        let active: [bool; 5] = std::array::from_fn(|i| match i {
            0..3 => !self.frozen[i],
            _ => self.cfg.estimate_current,
        });
        // The residual with every parameter's contribution, frozen or not.
        let r = reg.y - reg.h * self.theta;
        let mut h = reg.h;
        for (i, on) in active.iter().enumerate() {
            if !on {
                h.set_column(i, &Vector3::zeros());
                // Decoupled: the parameter's row and column keep only its own variance.
                let keep = self.p[(i, i)];
                self.p.set_row(i, &SMatrix::<f64, 1, 5>::zeros());
                self.p.set_column(i, &V5::zeros());
                self.p[(i, i)] = keep;
            }
        }
        // Selective forgetting of the active parameters.
        let lam: V5 = V5::from_fn(|i, _| match (active[i], i) {
            (false, _) => 1.0,
            (true, 0..3) => 1.0 / self.cfg.forgetting.sqrt(),
            (true, _) => 1.0 / self.cfg.current_forgetting.sqrt(),
        });
        let d = P5::from_diagonal(&lam);
        self.p = d * self.p * d;
        let s = SMatrix::<f64, 3, 3>::identity() + h * self.p * h.transpose();
        let Some(s_inv) = s.try_inverse() else { return };
        let k = self.p * h.transpose() * s_inv;
        self.theta += k * r;
        self.p -= k * h * self.p;
        self.p = (self.p + self.p.transpose()) * 0.5;
        // Covariance bound: P ← D P D, D_ii = √(p_max / P_ii) where P_ii > p_max.
        let pmax = self.cfg.covariance_max;
        let scale: V5 = V5::from_fn(|i, _| {
            let pii = self.p[(i, i)];
            if pii > pmax { (pmax / pii).sqrt() } else { 1.0 }
        });
        if scale.iter().any(|s| *s < 1.0) {
            let d = P5::from_diagonal(&scale);
            self.p = d * self.p * d;
        }
        for a in 0..3 {
            self.theta[a] = self.theta[a].clamp(GAMMA_MIN, GAMMA_RAW_MAX);
        }
        self.updates += 1;
    }
}

#[cfg(test)]
#[path = "estimator_tests.rs"]
mod tests;
