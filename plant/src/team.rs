//! The team simulation: N vehicles, held inputs, saturation, actuator faults, ocean currents and noisy
//! measurements (thesis §3.5 and §4.5).
//!
//! `PlantModel::Nonlinear` (the default, the truth) integrates [2.7]/[2.19] with fixed-step RK4 and at least
//! ten sub-steps per T_s; `PlantModel::Linear` propagates the ZOH prediction model [2.24] itself, with the
//! current entering as an input force, which is most likely what the thesis's own study simulated.

use crate::discretize::{Discretization, zoh};
use crate::disturbance::{GaussianStream, OceanCurrent, Stream};
use crate::fault::ActuatorFault;
use crate::model::{self, Input, OperatingPoint, State};
use crate::params::VehicleParams;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Which model the plant integrates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PlantModel {
    /// Nonlinear 3-DOF dynamics [2.7] by RK4 (the truth).
    #[default]
    Nonlinear,
    /// The linear ZOH prediction model [2.24] about the configured operating point.
    Linear,
}

/// Everything the plant needs besides the initial states.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantConfig {
    /// Vehicle parameters (all vehicles alike, as in the thesis).
    pub vehicle: VehicleParams,
    /// Sampling time T_s [s].
    pub ts: f64,
    /// RK4 sub-steps per T_s (≥ 10).
    pub substeps: u32,
    /// Integrated model.
    pub model: PlantModel,
    /// Linearisation point used by `PlantModel::Linear`.
    pub operating_point: OperatingPoint,
    /// Initial mean of the earth-fixed drift force d_c [N].
    pub current_mean: [f64; 3],
    /// Standard deviation of the per-step increment w_d [N].
    pub current_sigma: [f64; 3],
    /// Standard deviation of the additive measurement noise on each state.
    pub noise_sigma: [f64; 6],
    /// Actuator faults.
    pub faults: Vec<ActuatorFault>,
    /// A pose error to the reference beyond this magnitude (m, rad; see [`TeamSim::check_tracking`]) or a
    /// velocity beyond it (m/s, rad/s) is a divergence.
    pub divergence_limit: f64,
    /// Seed of every random stream.
    pub seed: u64,
}

impl PlantConfig {
    /// The thesis's plant (Table 3.1, §3.5) with `seed`.
    pub fn thesis(seed: u64) -> Self {
        Self {
            vehicle: VehicleParams::default(),
            ts: 0.2,
            substeps: 10,
            model: PlantModel::Nonlinear,
            operating_point: OperatingPoint::default(),
            current_mean: [4.0, 4.0, 0.0],
            current_sigma: [5e-3, 5e-3, 0.0],
            noise_sigma: [5e-3, 5e-3, 5e-3, 0.0, 0.0, 0.0],
            faults: Vec::new(),
            divergence_limit: 1e4,
            seed,
        }
    }
}

/// Why the plant stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// The configuration is unusable.
    #[error("plant config: {0}")]
    Config(#[from] crate::FieldError),
    /// A command vector had the wrong length.
    #[error("expected {expected} commands, got {got}")]
    CommandCount {
        /// Team size.
        expected: usize,
        /// Received.
        got: usize,
    },
    /// A command was NaN or infinite.
    #[error("command for vehicle index {vehicle} at step {step} is not finite: {value:?}")]
    NonFiniteCommand {
        /// Vehicle index.
        vehicle: usize,
        /// Step.
        step: u64,
        /// The command.
        value: [f64; 3],
    },
    /// The simulation left the physically meaningful range.
    #[error(
        "simulation diverged: vehicle index {vehicle} at step {step} (t = {t:.1} s) has state {state:?}; the controller is unstable on this plant (try plant.model = \"linear\" to compare, or another scheme)"
    )]
    Diverged {
        /// Vehicle index.
        vehicle: usize,
        /// Step at which it was detected.
        step: u64,
        /// Simulation time.
        t: f64,
        /// The offending state.
        state: [f64; 6],
    },
}

/// A noisy measurement of one vehicle's state at step `step`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Step k.
    pub step: u64,
    /// Time k·T_s.
    pub t: f64,
    /// Measured state (pose with noise; velocities with the configured noise, zero by default).
    pub state: State,
}

/// What one plant step did.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// The saturated command of each vehicle.
    pub saturated: Vec<Input>,
    /// The force each actuator set actually produced (after faults).
    pub applied: Vec<Input>,
}

/// The simulated team.
#[derive(Debug, Clone)]
pub struct TeamSim {
    cfg: PlantConfig,
    states: Vec<State>,
    currents: Vec<OceanCurrent>,
    noise: Vec<GaussianStream>,
    measurements: Vec<Measurement>,
    linear: Option<Discretization>,
    step: u64,
}

impl TeamSim {
    /// A team starting at `initial` (one state per vehicle).
    pub fn new(cfg: PlantConfig, initial: Vec<State>) -> Result<Self, PlantError> {
        cfg.vehicle.validate()?;
        if !(cfg.ts.is_finite() && cfg.ts > 0.0) {
            return Err(crate::FieldError::new("ts", format!("= {}: must be > 0", cfg.ts)).into());
        }
        if cfg.substeps < 10 {
            return Err(crate::FieldError::new(
                "substeps",
                format!("= {}: use at least 10 RK4 sub-steps per Ts", cfg.substeps),
            )
            .into());
        }
        if initial.is_empty() {
            return Err(crate::FieldError::new("initial", "the team has no vehicles").into());
        }
        if let Some((i, _)) = initial.iter().enumerate().find(|(_, x)| x.iter().any(|v| !v.is_finite())) {
            return Err(crate::FieldError::new(format!("initial[{i}]"), "the initial state is not finite").into());
        }
        for f in &cfg.faults {
            if f.vehicle >= initial.len() {
                return Err(crate::FieldError::new(
                    "faults",
                    format!("fault on vehicle index {} but the team has {}", f.vehicle, initial.len()),
                )
                .into());
            }
            f.validate(&cfg.vehicle)?;
        }
        let n = initial.len();
        let currents = (0..n).map(|i| OceanCurrent::new(cfg.current_mean, cfg.current_sigma, cfg.seed, i)).collect();
        let noise = (0..n).map(|i| GaussianStream::new(cfg.seed, i, Stream::Measurement)).collect();
        let linear = (cfg.model == PlantModel::Linear).then(|| zoh(&cfg.vehicle, &cfg.operating_point, cfg.ts));
        let mut sim = Self { cfg, states: initial, currents, noise, measurements: Vec::new(), linear, step: 0 };
        sim.measure();
        Ok(sim)
    }

    fn measure(&mut self) {
        let t = self.time();
        let step = self.step;
        self.measurements = self
            .states
            .iter()
            .zip(self.noise.iter_mut())
            .map(|(x, rng)| {
                let mut y = *x;
                for (j, s) in self.cfg.noise_sigma.iter().enumerate() {
                    if *s != 0.0 {
                        y[j] += s * rng.sample();
                    }
                }
                Measurement { step, t, state: y }
            })
            .collect();
    }

    /// Team size.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// Whether the team is empty (never, once constructed).
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// Current step k.
    pub fn step_index(&self) -> u64 {
        self.step
    }

    /// Current time k·T_s.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.cfg.ts
    }

    /// The configuration.
    pub fn config(&self) -> &PlantConfig {
        &self.cfg
    }

    /// Ground truth of every vehicle.
    pub fn truth(&self) -> &[State] {
        &self.states
    }

    /// The current drift force of every vehicle (earth frame).
    pub fn currents(&self) -> Vec<Vector3<f64>> {
        self.currents.iter().map(|c| c.load).collect()
    }

    /// The measurements of step k (drawn once per step, so reading them twice gives the same numbers).
    pub fn measurements(&self) -> &[Measurement] {
        &self.measurements
    }

    /// The actuator effectiveness Γ of each vehicle's three axes at the current time (1 = healthy).
    pub fn effectiveness(&self) -> Vec<[f64; 3]> {
        let t = self.time();
        let mut g = vec![[1.0; 3]; self.len()];
        for f in self.cfg.faults.iter().filter(|f| t + 1e-9 >= f.t_f) {
            g[f.vehicle][f.axis.index()] = f.effectiveness();
        }
        g
    }

    /// Applies `commands` (held over T_s), integrates to step k+1 and draws the next measurements.
    pub fn step(&mut self, commands: &[Input]) -> Result<StepReport, PlantError> {
        if commands.len() != self.len() {
            return Err(PlantError::CommandCount { expected: self.len(), got: commands.len() });
        }
        let t = self.time();
        let p = self.cfg.vehicle.clone();
        let mut saturated = Vec::with_capacity(self.len());
        let mut applied = Vec::with_capacity(self.len());
        for (i, u) in commands.iter().enumerate() {
            if u.iter().any(|v| !v.is_finite()) {
                return Err(PlantError::NonFiniteCommand { vehicle: i, step: self.step, value: [u[0], u[1], u[2]] });
            }
            let us = p.saturate(u);
            let mut ua = us;
            for f in self.cfg.faults.iter().filter(|f| f.vehicle == i) {
                f.apply(t, &p, &mut ua);
            }
            saturated.push(us);
            applied.push(ua);
        }
        for ((x, current), u) in self.states.iter_mut().zip(self.currents.iter_mut()).zip(&applied) {
            let dc = current.load;
            *x = match &self.linear {
                Some(d) => d.step(x, &(u + model::rotation(x[2]).transpose() * dc)),
                None => rk4(&p, x, u, &dc, self.cfg.ts, self.cfg.substeps),
            };
            current.advance();
        }
        self.step += 1;
        // Positions are judged against the reference by `check_tracking` (a long mission travels far);
        // velocities have no such excuse.
        let lim = self.cfg.divergence_limit;
        for (i, x) in self.states.iter().enumerate() {
            if x.iter().any(|v| !v.is_finite()) || x.fixed_rows::<3>(3).iter().any(|v| v.abs() > lim) {
                return Err(PlantError::Diverged { vehicle: i, step: self.step, t: self.time(), state: (*x).into() });
            }
        }
        self.measure();
        Ok(StepReport { saturated, applied })
    }
}

impl TeamSim {
    /// Divergence judged on the tracking error: a vehicle whose pose error to `reference` (its desired
    /// state at the current step; heading error wrapped to (−π, π]) exceeds `divergence_limit` has diverged.
    /// A vehicle far from the origin but in formation has not, however long the mission.
    pub fn check_tracking(&self, reference: &[State]) -> Result<(), PlantError> {
        let lim = self.cfg.divergence_limit;
        for (i, (x, r)) in self.states.iter().zip(reference).enumerate() {
            let e = [x[0] - r[0], x[1] - r[1], crate::metrics::wrap_angle(x[2] - r[2])];
            if e.iter().any(|v| !v.is_finite() || v.abs() > lim) {
                return Err(PlantError::Diverged { vehicle: i, step: self.step, t: self.time(), state: (*x).into() });
            }
        }
        Ok(())
    }
}

/// Fixed-step classical Runge–Kutta over `ts` in `n` sub-steps with input and current held.
pub fn rk4(p: &VehicleParams, x: &State, u: &Input, dc: &Vector3<f64>, ts: f64, n: u32) -> State {
    let h = ts / f64::from(n);
    let mut x = *x;
    for _ in 0..n {
        let k1 = model::dynamics(p, &x, u, dc);
        let k2 = model::dynamics(p, &(x + k1 * (h / 2.0)), u, dc);
        let k3 = model::dynamics(p, &(x + k2 * (h / 2.0)), u, dc);
        let k4 = model::dynamics(p, &(x + k3 * h), u, dc);
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fault::{Axis, FaultKind};
    use nalgebra::Vector6;

    fn quiet(model: PlantModel) -> PlantConfig {
        PlantConfig {
            current_mean: [0.0; 3],
            current_sigma: [0.0; 3],
            noise_sigma: [0.0; 6],
            model,
            ..PlantConfig::thesis(1)
        }
    }

    #[test]
    fn steady_surge_under_u_star() {
        // τ_u = d_u · 1 m/s holds 1 m/s: the position advances Ts per step.
        let x0 = Vector6::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        for model in [PlantModel::Nonlinear, PlantModel::Linear] {
            let mut sim = TeamSim::new(quiet(model), vec![x0]).unwrap();
            for _ in 0..50 {
                sim.step(&[Input::new(170.0, 0.0, 0.0)]).unwrap();
            }
            let x = sim.truth()[0];
            assert!((x[0] - 10.0).abs() < 1e-9 && (x[3] - 1.0).abs() < 1e-12, "{model:?}: {x:?}");
        }
    }

    #[test]
    fn rk4_converges_at_fourth_order() {
        let p = VehicleParams::default();
        let x0 = Vector6::new(0.1, -0.2, 0.3, 1.0, 0.2, 0.3);
        let u = Input::new(300.0, -100.0, 40.0);
        let dc = Vector3::new(4.0, 4.0, 0.0);
        let reference = rk4(&p, &x0, &u, &dc, 2.0, 4000);
        let e1 = (rk4(&p, &x0, &u, &dc, 2.0, 20) - reference).norm();
        let e2 = (rk4(&p, &x0, &u, &dc, 2.0, 40) - reference).norm();
        let order = (e1 / e2).log2();
        assert!((order - 4.0).abs() < 0.3, "observed order {order}");
    }

    #[test]
    fn saturation_then_fault() {
        let mut cfg = quiet(PlantModel::Nonlinear);
        cfg.faults.push(ActuatorFault { vehicle: 0, axis: Axis::X, t_f: 0.2, kind: FaultKind::Loe { loss: 0.4 } });
        let mut sim = TeamSim::new(cfg, vec![State::zeros()]).unwrap();
        let r = sim.step(&[Input::new(1000.0, -1000.0, 500.0)]).unwrap();
        assert_eq!(r.saturated[0], Input::new(400.0, -400.0, 100.0));
        assert_eq!(r.applied[0], r.saturated[0]);
        assert_eq!(sim.effectiveness()[0], [0.6, 1.0, 1.0]);
        let r = sim.step(&[Input::new(1000.0, 0.0, 0.0)]).unwrap();
        assert!((r.applied[0][0] - 240.0).abs() < 1e-12);
    }

    #[test]
    fn same_seed_same_run_other_seed_other_noise() {
        let run = |seed| {
            let mut sim = TeamSim::new(PlantConfig::thesis(seed), vec![State::zeros(); 3]).unwrap();
            let mut out = Vec::new();
            for _ in 0..20 {
                out.extend(sim.measurements().iter().map(|m| m.state));
                sim.step(&[Input::new(10.0, 0.0, 0.0); 3]).unwrap();
            }
            out
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }

    #[test]
    fn divergence_is_an_error_not_nan() {
        let mut cfg = quiet(PlantModel::Nonlinear);
        cfg.divergence_limit = 5.0;
        let mut sim = TeamSim::new(cfg, vec![State::zeros()]).unwrap();
        // Against a reference that stays at the origin, full surge leaves it by more than 5 m.
        let err = (0..100)
            .find_map(|_| {
                sim.step(&[Input::new(400.0, 0.0, 0.0)]).unwrap();
                sim.check_tracking(&[State::zeros()]).err()
            })
            .unwrap();
        assert!(matches!(err, PlantError::Diverged { vehicle: 0, .. }), "{err}");
        assert!(sim.truth()[0][0] > 5.0 && sim.truth()[0][0] < 6.0, "{:?}", sim.truth()[0]);
        // The same state against a reference travelling with it is in formation, however far out.
        let mut along = sim.truth()[0];
        along[0] -= 4.0;
        along[2] += 4.0 * std::f64::consts::TAU; // heading wound up by four turns: wrapped, not an error
        assert!(sim.check_tracking(&[along]).is_ok());
        along[0] -= 1.5;
        assert!(sim.check_tracking(&[along]).is_err());
        // A velocity beyond the limit is a divergence whatever the reference.
        let mut fast = quiet(PlantModel::Nonlinear);
        fast.divergence_limit = 0.5;
        let mut sim = TeamSim::new(fast, vec![State::zeros()]).unwrap();
        let err = (0..100).find_map(|_| sim.step(&[Input::new(400.0, 0.0, 0.0)]).err()).unwrap();
        assert!(matches!(err, PlantError::Diverged { state, .. } if state[3] > 0.5), "{err}");
        let mut sim = TeamSim::new(quiet(PlantModel::Nonlinear), vec![State::zeros()]).unwrap();
        assert!(matches!(sim.step(&[Input::new(f64::NAN, 0.0, 0.0)]), Err(PlantError::NonFiniteCommand { .. })));
        assert!(matches!(sim.step(&[]), Err(PlantError::CommandCount { .. })));
    }

    #[test]
    fn bad_configs_are_rejected() {
        let mut c = quiet(PlantModel::Nonlinear);
        c.substeps = 3;
        assert!(TeamSim::new(c, vec![State::zeros()]).is_err());
        let mut c = quiet(PlantModel::Nonlinear);
        c.ts = 0.0;
        assert!(TeamSim::new(c, vec![State::zeros()]).is_err());
        assert!(TeamSim::new(quiet(PlantModel::Nonlinear), vec![]).is_err());
    }
}
