//! Offset-free tracking: an input-disturbance observer around any scheme's control unit.
//!
//! Under the thesis's constant current (4 N on each horizontal axis [2.19]) every scheme of the thesis keeps
//! a steady offset, because none has integral action: the current is a constant input disturbance d that
//! the proportional feedback of an MPC or a Nash gain can only balance with a non-zero error. The standard
//! remedy of offset-free MPC (Muske & Badgwell 2002; Pannocchia & Rawlings 2003) augments the model with
//! the disturbance and estimates it:
//!
//! ```text
//! [x; d](k+1) = [A  B; 0  I] [x; d](k) + [B Γ̂; 0] u(k),      y(k) = [I  0] [x; d](k) + v(k)
//! ```
//!
//! The disturbance enters through B, i.e. it is *matched*: the vehicle has an actuator on every axis it
//! acts on (surge, sway, yaw). For a matched disturbance the offset-free target of the augmented MPC is
//! x_s = x^*, u_s = u^* − d̂, so every scheme becomes offset-free by cancelling the estimate at its input,
//! u = u_scheme − d̂ ⊘ Γ̂, and keeps its own prediction model, weights and gains unchanged. This is
//! also the LQR/game counterpart (a disturbance-feedforward with an observer; with a constant d the loop
//! has integral action through the d̂ integrator). What an agent needs is its own: its own measurements,
//! its own commands and its own Γ̂ — nothing from the leader or the neighbours.
//!
//! The observer is the steady-state Kalman filter of the augmented model (its gain from the dual DARE),
//! run per commanded vehicle. A measurement older than this step is not used for the correction: the
//! estimate is then only predicted. Commands are saturated at ±τ_max before they enter the model, as the
//! plant saturates them.

use crate::controller::{ControlError, ControlUnit, Controller, Decision, Observation};
use crate::design::TeamDesign;
use crate::design_error::{DesignError, RiccatiProblem};
use crate::fdi::FaultEstimate;
use crate::formation::wrap_angle;
pub use crate::params::OffsetFreeParams;
use crate::riccati;
use crate::stats::UnitStats;
use auv_plant::{Input, State, VehicleId};
use nalgebra::{DMatrix, SMatrix, SVector};

type Aug = SMatrix<f64, 9, 9>;
type AugVec = SVector<f64, 9>;

/// The steady-state Kalman filter of the augmented model [x; d] of one vehicle.
#[derive(Debug, Clone)]
pub struct DisturbanceObserver {
    a: Aug,
    /// B of the augmented model for the nominal vehicle (Γ̂ scales its columns at run time).
    b: SMatrix<f64, 6, 3>,
    /// The a-priori → a-posteriori gain M = P Cᵀ (C P Cᵀ + V)⁻¹ (9 × 6).
    m: SMatrix<f64, 9, 6>,
    tau_max: [f64; 3],
    z: Option<AugVec>,
    /// The command applied since the last update (saturated), and Γ̂ at that time.
    last: Option<(Input, [f64; 3])>,
    last_step: Option<u64>,
}

impl DisturbanceObserver {
    /// Designs the filter for the design's model and `params`.
    pub fn new(design: &TeamDesign, params: &OffsetFreeParams) -> Result<Self, ControlError> {
        params.validate().map_err(|e| ControlError::Design(DesignError::InvalidParameters(e)))?;
        let a6 = design.model.a;
        let b6 = design.model.b;
        let mut a = Aug::zeros();
        a.fixed_view_mut::<6, 6>(0, 0).copy_from(&a6);
        a.fixed_view_mut::<6, 3>(0, 6).copy_from(&b6);
        a.fixed_view_mut::<3, 3>(6, 6).copy_from(&SMatrix::<f64, 3, 3>::identity());
        let mut c = SMatrix::<f64, 6, 9>::zeros();
        c.fixed_view_mut::<6, 6>(0, 0).copy_from(&SMatrix::<f64, 6, 6>::identity());
        let mut w = Aug::zeros();
        for i in 0..6 {
            w[(i, i)] = params.model_sigma.powi(2);
        }
        for i in 6..9 {
            w[(i, i)] = params.disturbance_sigma.powi(2);
        }
        let v = SMatrix::<f64, 6, 6>::identity() * params.measurement_sigma.powi(2);
        // Duality: the filter's a-priori covariance is the DARE solution of (Aᵀ, Cᵀ, W, V).
        let dyn_ = |m: &[f64], r: usize, c: usize| DMatrix::from_column_slice(r, c, m);
        let sol = riccati::dare(
            &dyn_(a.transpose().as_slice(), 9, 9),
            &dyn_(c.transpose().as_slice(), 9, 6),
            &dyn_(w.as_slice(), 9, 9),
            &dyn_(v.as_slice(), 6, 6),
            1e-12,
            200,
        )
        .map_err(|source| {
            ControlError::Design(DesignError::Riccati { problem: RiccatiProblem::OffsetFreeObserver, source })
        })?;
        let p = Aug::from_column_slice(sol.p.as_slice());
        let s = c * p * c.transpose() + v;
        let s_inv = s.try_inverse().ok_or(ControlError::Design(DesignError::ObserverInnovationSingular))?;
        let m = p * c.transpose() * s_inv;
        Ok(Self { a, b: b6, m, tau_max: design.vehicle.tau_max, z: None, last: None, last_step: None })
    }

    /// Spectral radius of the a-posteriori error dynamics (I − M C) A: below 1 for a working filter.
    pub fn error_spectral_radius(&self) -> f64 {
        let mut c = SMatrix::<f64, 6, 9>::zeros();
        c.fixed_view_mut::<6, 6>(0, 0).copy_from(&SMatrix::<f64, 6, 6>::identity());
        let e = (Aug::identity() - self.m * c) * self.a;
        riccati::spectral_radius(&DMatrix::from_column_slice(9, 9, e.as_slice()))
    }

    /// Takes the measurement of step `k` (`None`: no fresh one) and returns the disturbance estimate d̂(k).
    pub fn update(&mut self, k: u64, y: Option<&State>) -> Input {
        // Predict across the steps since the last update with the command that was held.
        if let (Some(z), Some(prev)) = (self.z.as_mut(), self.last_step) {
            let (u, g) = self.last.unwrap_or((Input::zeros(), [1.0; 3]));
            let bu = self.b * u.component_mul(&Input::from(g));
            for _ in prev..k {
                let mut next = self.a * *z;
                for r in 0..6 {
                    next[r] += bu[r];
                }
                *z = next;
            }
        }
        if let Some(y) = y.filter(|y| y.iter().all(|v| v.is_finite())) {
            match self.z.as_mut() {
                None => {
                    let mut z = AugVec::zeros();
                    z.fixed_rows_mut::<6>(0).copy_from(y);
                    self.z = Some(z);
                }
                Some(z) => {
                    let mut innov: State = y - z.fixed_rows::<6>(0);
                    innov[2] = wrap_angle(innov[2]);
                    *z += self.m * innov;
                }
            }
        }
        self.last_step = Some(k);
        self.disturbance()
    }

    /// d̂ (zero before the first measurement).
    pub fn disturbance(&self) -> Input {
        self.z.map_or(Input::zeros(), |z| Input::new(z[6], z[7], z[8]))
    }

    /// Records the command sent at this step (as the plant will apply it: saturated) and the Γ̂ believed.
    pub fn applied(&mut self, u: Input, gamma_hat: [f64; 3]) {
        let sat = Input::from_fn(|i, _| u[i].clamp(-self.tau_max[i], self.tau_max[i]));
        self.last = Some((sat, gamma_hat));
    }
}

/// A control unit with offset-free tracking: the scheme decides, then each command is corrected by the
/// disturbance estimate of its vehicle.
pub struct OffsetFree {
    inner: Box<dyn Controller>,
    vehicles: Vec<(VehicleId, DisturbanceObserver, [f64; 3])>,
}

impl OffsetFree {
    /// Wraps `inner`, with one observer per vehicle it commands.
    pub fn new(inner: Box<dyn Controller>, design: &TeamDesign) -> Result<Self, ControlError> {
        let params = &design.control.offset_free;
        let ids: Vec<VehicleId> = match inner.unit() {
            ControlUnit::Agent(id) => vec![id],
            ControlUnit::Central => design.graph.ids().to_vec(),
        };
        let obs = DisturbanceObserver::new(design, params)?;
        Ok(Self { inner, vehicles: ids.into_iter().map(|id| (id, obs.clone(), [1.0; 3])).collect() })
    }

    /// d̂ of every commanded vehicle.
    pub fn disturbances(&self) -> Vec<(VehicleId, Input)> {
        self.vehicles.iter().map(|(id, o, _)| (*id, o.disturbance())).collect()
    }
}

/// Wraps every unit when offset-free tracking is on ([`crate::design::ControlConfig::offset_free_enabled`]);
/// returns them unchanged otherwise.
pub fn wrap_all(
    units: Vec<Box<dyn Controller>>,
    design: &TeamDesign,
) -> Result<Vec<Box<dyn Controller>>, ControlError> {
    if !design.control.offset_free_enabled() {
        return Ok(units);
    }
    units.into_iter().map(|u| OffsetFree::new(u, design).map(|c| Box::new(c) as Box<dyn Controller>)).collect()
}

impl Controller for OffsetFree {
    fn unit(&self) -> ControlUnit {
        self.inner.unit()
    }

    fn step(&mut self, obs: &Observation<'_>) -> Result<Decision, ControlError> {
        let k = obs.step;
        let mut d_hat = Vec::with_capacity(self.vehicles.len());
        for (id, o, _) in &mut self.vehicles {
            let fresh = obs.measurements.iter().find(|m| m.vehicle == *id && m.age == 0).map(|m| m.state);
            d_hat.push(o.update(k, fresh.as_ref()));
        }
        let mut decision = self.inner.step(obs)?;
        for (id, u) in &mut decision.commands {
            if let Some(p) = self.vehicles.iter().position(|(v, _, _)| v == id) {
                let g = self.vehicles[p].2;
                *u -= d_hat[p].component_div(&Input::from(g));
                self.vehicles[p].1.applied(*u, g);
            }
        }
        Ok(decision)
    }

    fn design_report(&self) -> UnitStats {
        self.inner.design_report()
    }

    fn predicted_cost(&self) -> Option<crate::game::index::PredictedCost> {
        self.inner.predicted_cost()
    }

    fn on_fault_estimate(&mut self, estimate: &FaultEstimate) -> Result<(), ControlError> {
        self.inner.on_fault_estimate(estimate)?;
        if let Some(v) = self.vehicles.iter_mut().find(|(id, _, _)| *id == estimate.vehicle) {
            v.2 = estimate.gamma_hat;
        }
        Ok(())
    }
}

/// The estimate of a constant input disturbance as a column, for tests.
#[cfg(test)]
fn as_vec(u: &Input) -> nalgebra::DVector<f64> {
    nalgebra::DVector::from_column_slice(u.as_slice())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::TestTeam;
    use nalgebra::{Vector3, Vector6};

    /// Three vehicles on a ring, all at the leader's place, vehicle 1 pinned, offset-free tracking on.
    fn design() -> TeamDesign {
        let mut control = crate::design::ControlConfig::default();
        control.offset_free.enabled = Some(true);
        TestTeam::thesis(3).pinning(&[1.0, 0.0, 0.0]).offsets(|_| Vector3::zeros()).control(control).build()
    }

    /// On the linear model with a constant input disturbance and arbitrary commands, d̂ converges to d:
    /// the observer is unbiased whatever the controller does.
    #[test]
    fn estimates_a_constant_input_disturbance() {
        let d = design();
        let mut o =
            DisturbanceObserver::new(&d, &OffsetFreeParams { enabled: Some(true), ..Default::default() }).unwrap();
        assert!(o.error_spectral_radius() < 1.0);
        let dist = Input::new(4.0, -3.0, 0.5);
        let mut x = Vector6::new(1.0, -2.0, 0.1, 0.5, 0.0, 0.0);
        for k in 0..400u64 {
            o.update(k, Some(&x));
            let u = Input::new(100.0 * (k as f64 * 0.1).sin(), 20.0, -5.0 * (k as f64 * 0.05).cos());
            o.applied(u, [1.0; 3]);
            x = d.model.a * x + d.model.b * (u + dist);
        }
        let err = as_vec(&(o.disturbance() - dist)).amax();
        assert!(err < 1e-6, "d̂ = {:?}, d = {dist:?}", o.disturbance());
    }

    /// Cancelling d̂ removes the steady offset of a proportional controller (here the LQR baseline).
    #[test]
    fn cancelling_the_estimate_removes_the_offset() {
        let d = design();
        let dist = Input::new(4.0, 4.0, 0.0);
        let run = |offset_free: bool| {
            let mut dd = d.clone();
            dd.control.offset_free.enabled = Some(offset_free);
            let units = wrap_all(crate::lqr::build(&dd).unwrap(), &dd).unwrap();
            let mut unit = units.into_iter().next().unwrap();
            let mut leader = crate::formation::VirtualLeader::new(dd.model.clone(), dd.leader_initial, dd.u_star);
            let mut x = dd.leader_initial + Vector6::new(0.3, 0.3, 0.1, 0.0, 0.0, 0.0);
            for k in 0..300u64 {
                let m = [crate::controller::MeasuredState { vehicle: dd.graph.ids()[0], age: 0, state: x }];
                let dec = unit.step(&Observation { step: k, measurements: &m, received: &[] }).unwrap();
                x = dd.model.a * x + dd.model.b * (dec.commands[0].1 + dist);
            }
            (x - leader.at(300)).amax()
        };
        let (with, without) = (run(true), run(false));
        assert!(without > 1e-4, "the proportional loop keeps an offset: {without}");
        assert!(with < 1e-6, "offset-free: {with}");
    }
}
