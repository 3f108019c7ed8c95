//! Scenario configuration: typed TOML, validated at the boundary.
//!
//! Every section has the thesis's defaults, so a scenario file states only what it changes; the files under
//! `configs/thesis/` spell everything out for readability. Validation errors name the field and the fix.
//!
//! ```toml
//! [scenario]
//! name = "ch3-nominal"
//! duration = 40.0          # s
//! seed = 1
//! scheme = "lqr"           # see `auvtb schemes`; --scheme overrides
//!
//! [model]                  # prediction model: linearisation [2.23] + ZOH [2.24]
//! ts = 0.2
//! operating_point = { psi = 0.0, velocity = [0.0, 0.0, 0.0] }
//!
//! [team]
//! topology = "ring"                 # or "complete", or { edges = [[1, 2], …] }
//! centralized_topology = "complete" # graph of the centralized schemes
//! leader_gains = [1, 1, 1, 1, 1]    # g_i of G = diag(g_i)
//! [[team.vehicles]]
//! id = 1
//! initial = [0.2, 0.3, 0.2094395, 0.0, 0.0, 0.0]
//!
//! [formation]              # Table 3.3: x_ij^* = d_i − d_j on the pose
//! anchor = { vehicle = 1, offset = [0.0, 0.0, 0.0] }
//! pairs = [{ from = 1, to = 2, offset = [0.0, 2.0, 0.0] }]
//! ```

use auv_agents::scheme::ControlConfig;
use auv_agents::{Formation, FormationGraph, SchemeKind, TeamDesign, Topology};
use auv_plant::metrics::{ErrorStates, MetricsWindow, SettlingBand};
use auv_plant::{
    ActuatorFault, Axis, FaultKind, Input, OperatingPoint, PlantConfig, PlantModel, State, VehicleId, VehicleParams,
    zoh,
};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A configuration problem: the field and what to do about it (the one field error of every configuration).
pub type ConfigError = auv_agents::FieldError;

/// The largest duration/T_s × vehicles a scenario may ask for: 2·10⁷ vehicle-steps (a 3-hour mission of 5
/// vehicles at T_s = 0.2 s is 2.7·10⁵; 20 vehicles for a day is 8.6·10⁶), about 2.4 GB of recording.
pub const MAX_VEHICLE_STEPS: f64 = 2e7;

fn err(field: impl Into<String>, message: impl Into<String>) -> ConfigError {
    ConfigError::new(field, message)
}

mod extends;
mod links;
mod sections;
#[cfg(test)]
mod tests;

pub use sections::*;

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// `[scenario]`.
    pub scenario: ScenarioSection,
    /// `[model]`.
    #[serde(default)]
    pub model: ModelSection,
    /// `[vehicle]` (Table 3.1).
    #[serde(default)]
    pub vehicle: VehicleParams,
    /// `[plant]`.
    #[serde(default)]
    pub plant: PlantSection,
    /// `[team]`.
    pub team: TeamSection,
    /// `[formation]`.
    pub formation: FormationSection,
    /// `[leader]`.
    #[serde(default)]
    pub leader: LeaderSection,
    /// `[[faults]]`.
    #[serde(default)]
    pub faults: Vec<FaultEntry>,
    /// `[fdi]`.
    #[serde(default)]
    pub fdi: FdiSection,
    /// `[links]`.
    #[serde(default)]
    pub links: LinksSection,
    /// `[metrics]`.
    #[serde(default)]
    pub metrics: MetricsSection,
    /// `[control.*]`: scheme parameters.
    #[serde(default)]
    pub control: ControlConfig,
}

/// The thesis scenario of chapter 3, embedded so that `auvtb run` works with no files at all.
pub const DEFAULT_SCENARIO: &str = include_str!("../../../configs/thesis/ch3-nominal.toml");

fn finite(field: &str, v: &[f64]) -> Result<(), ConfigError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(err(format!("{field}[{i}]"), "must be a finite number")),
        None => Ok(()),
    }
}

fn non_negative(field: &str, v: &[f64]) -> Result<(), ConfigError> {
    match v.iter().position(|x| !x.is_finite() || *x < 0.0) {
        Some(i) => Err(err(format!("{field}[{i}]"), "a standard deviation must be finite and ≥ 0")),
        None => Ok(()),
    }
}

/// The validated scenario, with everything the runner needs derived from it.
#[derive(Debug, Clone)]
pub struct Resolved {
    /// The parsed file.
    pub scenario: Scenario,
    /// Chosen scheme.
    pub scheme: SchemeKind,
    /// Vehicle ids in team order.
    pub ids: Vec<VehicleId>,
    /// Initial states.
    pub initial: Vec<State>,
    /// Plant configuration.
    pub plant: PlantConfig,
    /// Design inputs of the scheme (graph already the scheme's own).
    pub design: TeamDesign,
    /// Metrics window.
    pub window: MetricsWindow,
    /// Faults in plant form (team indices).
    pub faults: Vec<ActuatorFault>,
    /// The FDI's estimation error of each fault, in `faults` order (its `fdi_error`, else `[fdi] error`).
    pub fdi_errors: Vec<f64>,
    /// Number of control steps.
    pub steps: u64,
    /// The acoustic links: profile, share schedule, frame bound, command validity, trigger
    /// ([`crate::link_setup::LinkSetup`], resolved from `[links]`; every runtime builds its links from it).
    pub links: crate::link_setup::LinkSetup,
}

impl Resolved {
    /// Whether the run has a channel role: every distributed scheme does (its agents talk over the acoustic
    /// links); a centralized scheme's unit has no modem peers.
    pub fn has_channel(&self) -> bool {
        !self.scheme.is_centralized()
    }

    /// The resolved scenario as TOML, overrides applied (scheme, seed, link profile, plant): `auvtb run
    /// --config results/<run>/scenario.toml` repeats the run.
    pub fn scenario_toml(&self) -> String {
        let mut sc = self.scenario.clone();
        sc.scenario.scheme = self.scheme.name().to_string();
        let head = "# The resolved scenario of this run (auvtb run --config scenario.toml repeats it).\n";
        match toml::to_string(&sc) {
            Ok(t) => format!("{head}{t}"),
            Err(e) => format!("# the scenario could not be written as TOML: {e}\n"),
        }
    }

    /// Warnings for the start of a run (one line each): a partially pinned team in a formulation known to
    /// lose it. In the thesis's formulation the constant current pushes the team's slowest mode, which the
    /// relative errors of a partially pinned team hardly see (agents/FORMATION_NOTES.md): most such teams end
    /// far from the formation. Not an error: the thesis's single-leader scenario is reproduced this way.
    pub fn warnings(&self) -> Vec<String> {
        let c = &self.design.control;
        let unpinned: Vec<String> = self
            .ids
            .iter()
            .zip(self.design.graph.leader_gains())
            .filter(|(_, g)| **g == 0.0)
            .map(|(id, _)| id.to_string())
            .collect();
        let (offset_free, observer) = (c.offset_free_enabled(), c.leader_observer_enabled());
        if unpinned.is_empty() || self.scheme == SchemeKind::Lqr || (offset_free && observer) {
            return Vec::new();
        }
        let off: Vec<&str> = [(!offset_free, "offset-free tracking"), (!observer, "the leader observer")]
            .iter()
            .filter(|(o, _)| *o)
            .map(|(_, n)| *n)
            .collect();
        vec![format!(
            "vehicle(s) {} unpinned (team.leader_gains = 0) and {} off (control.formulation = \"{}\"): a partially \
             pinned team in this formulation is often lost under a current; remove the key (the default, \
             \"robust\", turns both on) unless you are reproducing the thesis",
            unpinned.join(", "),
            off.join(" and "),
            c.formulation
        )]
    }

    /// The emulated FDI of this scenario: its faults, detection delay, per-fault errors and error model.
    pub fn fdi_emulator(&self) -> auv_agents::fdi::FdiEmulator {
        auv_agents::fdi::FdiEmulator::new(
            &self.faults,
            self.scenario.fdi.delay,
            &self.fdi_errors,
            self.scenario.fdi.error_model,
        )
    }
}

impl Scenario {
    /// Parses TOML text (an `extends` in it is relative to the working directory).
    pub fn parse(text: &str) -> Result<Self, ConfigError> {
        Self::from_flat(extends::flatten_text(text)?)
    }

    /// Reads and parses a file, with every base it `extends` merged in ([`extends`]).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::from_flat(extends::flatten_file(path)?)
    }

    /// The file's TOML with every base it `extends` merged in (its own text when it extends nothing): what
    /// [`Scenario::load`] parses, for callers that edit the scenario as a table (the sweep's points).
    pub fn load_text(path: &Path) -> Result<String, ConfigError> {
        match extends::flatten_file(path)? {
            extends::Flat::Text(t) => Ok(t),
            extends::Flat::Merged(t) => toml::to_string(&t).map_err(|e| err(path.display().to_string(), e.to_string())),
        }
    }

    fn from_flat(flat: extends::Flat) -> Result<Self, ConfigError> {
        let (parsed, text) = match &flat {
            extends::Flat::Text(text) => (toml::from_str::<Scenario>(text), Some(text.as_str())),
            extends::Flat::Merged(table) => (toml::Value::Table(table.clone()).try_into::<Scenario>(), None),
        };
        parsed.map_err(|e| {
            let mut msg = e.message().replace('\n', " ");
            if ["scenario", "team", "formation"].iter().any(|s| msg.contains(&format!("missing field `{s}`"))) {
                msg.push_str(
                    "; a scenario needs [scenario], [team] and [formation], in the file or in a base it names with \
                     extends = \"PATH\" (every other section has the thesis's defaults)",
                );
            }
            ConfigError { message: msg, ..auv_agents::field::from_toml(text, &e) }
        })
    }

    /// Validates everything and derives the run's inputs; `scheme` overrides the file's choice.
    pub fn resolve(self, scheme: Option<SchemeKind>) -> Result<Resolved, ConfigError> {
        let s = &self.scenario;
        if s.name.is_empty() || !s.name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.') {
            return Err(err(
                "scenario.name",
                "use letters, digits, '-', '_' or '.' only (it names the results folder)",
            ));
        }
        let ts = self.model.ts;
        if !(ts.is_finite() && ts > 0.0) {
            return Err(err("model.ts", format!("{ts}: the sampling time must be > 0 (the thesis uses 0.2)")));
        }
        if !(s.duration.is_finite() && s.duration >= 2.0 * ts) {
            return Err(err("scenario.duration", format!("{}: must be at least two sampling times", s.duration)));
        }
        // Every step of every vehicle is recorded (≈ 120 B each, plus the plots'), so the run's size is bounded.
        let vehicle_steps = s.duration / ts * self.team.vehicles.len() as f64;
        if vehicle_steps > MAX_VEHICLE_STEPS {
            return Err(err(
                "scenario.duration",
                format!(
                    "{} s × {} vehicles at T_s = {ts} s is {vehicle_steps:.3e} vehicle-steps, above the limit of {MAX_VEHICLE_STEPS:.0e}: shorten the mission or split it into legs",
                    s.duration,
                    self.team.vehicles.len()
                ),
            ));
        }
        let scheme = match scheme {
            Some(k) => k,
            None => s.scheme.parse::<SchemeKind>().map_err(|e| err("scenario.scheme", e.to_string()))?,
        };
        self.vehicle.validate()?;
        let op = &self.model.operating_point;
        finite("model.operating_point.velocity", &op.velocity)?;
        finite("model.operating_point.psi", &[op.psi])?;
        let p = &self.plant;
        if p.substeps < 10 {
            return Err(err("plant.substeps", format!("{}: use at least 10 RK4 sub-steps per Ts", p.substeps)));
        }
        finite("plant.current_mean", &p.current_mean)?;
        non_negative("plant.current_sigma", &p.current_sigma)?;
        non_negative("plant.noise_sigma", &p.noise_sigma)?;
        if !(p.divergence_limit.is_finite() && p.divergence_limit > 0.0) {
            return Err(err("plant.divergence_limit", "must be a finite number > 0"));
        }
        // Team.
        let t = &self.team;
        if t.vehicles.is_empty() {
            return Err(err("team.vehicles", "the team has no vehicles: add [[team.vehicles]] entries"));
        }
        let ids: Vec<VehicleId> = t.vehicles.iter().map(|v| v.id).collect();
        for (i, v) in t.vehicles.iter().enumerate() {
            if ids[..i].contains(&v.id) {
                return Err(err(
                    format!("team.vehicles[{i}].id"),
                    format!("duplicate vehicle id {}: ids must be unique", v.id),
                ));
            }
            finite(&format!("team.vehicles[{i}].initial"), &v.initial)?;
        }
        let base = FormationGraph::new(&ids, &t.topology, &t.leader_gains).map_err(|e| {
            let field = match e {
                auv_agents::GraphError::GainCount { .. }
                | auv_agents::GraphError::BadGain(..)
                | auv_agents::GraphError::NoLeader => "team.leader_gains",
                _ => "team.topology",
            };
            err(field, e.to_string())
        })?;
        let graph = if scheme.is_centralized() {
            base.with_topology(&t.centralized_topology).map_err(|e| err("team.centralized_topology", e.to_string()))?
        } else {
            base
        };
        // Formation.
        let f = &self.formation;
        let k = f.scale;
        if !(k.is_finite() && k > 0.0) {
            return Err(err("formation.scale", format!("{k}: must be a finite factor > 0 (1 keeps the spacing)")));
        }
        let scaled = |o: [f64; 3]| [k * o[0], k * o[1], o[2]];
        let pairs: Vec<_> = f.pairs.iter().map(|p| (p.from, p.to, scaled(p.offset))).collect();
        let formation = Formation::from_pairs(&ids, &pairs, (f.anchor.vehicle, scaled(f.anchor.offset)), 1e-9)
            .map_err(|e| err("formation.pairs", e.to_string()))?;
        finite("leader.initial", &self.leader.initial)?;
        finite("leader.u_star", &self.leader.u_star)?;
        // Faults.
        let mut faults = Vec::new();
        let mut fdi_errors = Vec::new();
        let fdi_error_ok = |field: String, e: f64| {
            if e.is_finite() && e > -1.0 && e < 1.0 {
                Ok(e)
            } else {
                Err(err(field, format!("{e}: the FDI estimation error must lie in (−1, 1); 0.2 means 20 %")))
            }
        };
        for (i, fe) in self.faults.iter().enumerate() {
            let field = format!("faults[{i}]");
            let vehicle = ids
                .iter()
                .position(|x| *x == fe.vehicle)
                .ok_or_else(|| err(format!("{field}.vehicle"), format!("vehicle {} is not in the team", fe.vehicle)))?;
            let need = |name: &str, v: Option<f64>| {
                v.ok_or_else(|| err(format!("{field}.{name}"), format!("kind = {:?} needs `{name}`", fe.kind)))
            };
            let kind = match fe.kind {
                FaultClass::Loe => FaultKind::Loe { loss: need("loss", fe.loss)? },
                FaultClass::Float => FaultKind::Float,
                FaultClass::LockInPlace => FaultKind::LockInPlace { value: need("value", fe.value)? },
                FaultClass::HardOver => match fe.side.as_deref() {
                    Some("max") => FaultKind::HardOver { high: true },
                    Some("min") => FaultKind::HardOver { high: false },
                    _ => {
                        return Err(err(
                            format!("{field}.side"),
                            "kind = \"hard-over\" needs side = \"max\" or \"min\"",
                        ));
                    }
                },
            };
            let fault = ActuatorFault { vehicle, axis: fe.axis, t_f: fe.t_f, kind };
            fault.validate(&self.vehicle).map_err(|e| err(format!("{field}.{}", e.field), e.message))?;
            if faults.iter().any(|g: &ActuatorFault| g.vehicle == vehicle && g.axis == fe.axis) {
                return Err(err(field, "a second fault on the same vehicle and axis: give one fault per actuator"));
            }
            faults.push(fault);
            fdi_errors.push(match fe.fdi_error {
                Some(e) => fdi_error_ok(format!("{field}.fdi_error"), e)?,
                None => self.fdi.error,
            });
        }
        let fdi = &self.fdi;
        if !(fdi.delay.is_finite() && fdi.delay >= 0.0) {
            return Err(err("fdi.delay", format!("{}: the detection delay t_d must be ≥ 0", fdi.delay)));
        }
        fdi_error_ok("fdi.error".into(), fdi.error)?;
        fdi.estimator.validate()?;
        fdi.detector.validate()?;
        self.control.validate()?;
        // Metrics window.
        let [t0, t1] = self.metrics.window.unwrap_or([0.0, s.duration]);
        if !(t0.is_finite() && t1.is_finite() && t0 >= 0.0 && t1 > t0 && t1 <= s.duration + 1e-9) {
            return Err(err(
                "metrics.window",
                format!("[{t0}, {t1}]: need 0 ≤ t0 < t1 ≤ scenario.duration ({})", s.duration),
            ));
        }
        if t1 - t0 < ts {
            return Err(err("metrics.window", "the window must span at least one sampling time"));
        }
        let band = self.metrics.band;
        if !(band.fraction.is_finite() && band.fraction >= 0.0 && band.fraction < 1.0) {
            return Err(err("metrics.band.fraction", "must lie in [0, 1)"));
        }
        if !(band.floor.is_finite() && band.floor >= 0.0) {
            return Err(err("metrics.band.floor", "must be ≥ 0"));
        }
        let window = MetricsWindow { t0, t1, states: self.metrics.states, band };
        let model = zoh(&self.vehicle, op, ts);
        let plant = PlantConfig {
            vehicle: self.vehicle.clone(),
            ts,
            substeps: p.substeps,
            model: p.model,
            operating_point: *op,
            current_mean: p.current_mean,
            current_sigma: p.current_sigma,
            noise_sigma: p.noise_sigma,
            faults: faults.clone(),
            divergence_limit: p.divergence_limit,
            seed: s.seed,
        };
        let design = TeamDesign {
            graph,
            formation,
            model,
            leader_initial: State::from(self.leader.initial),
            leader_estimated: Vec::new(),
            u_star: Input::from(self.leader.u_star),
            vehicle: self.vehicle.clone(),
            control: self.control.clone(),
        };
        let links = self.links.resolve(&self.vehicle, &ids, s.seed, ts, &design)?;
        let initial = t
            .vehicles
            .iter()
            .map(|v| {
                let mut x = v.initial;
                x[0] *= k;
                x[1] *= k;
                State::from(x)
            })
            .collect();
        let steps = (s.duration / ts + 1e-9).floor() as u64;
        Ok(Resolved { scheme, ids, initial, plant, design, window, faults, fdi_errors, steps, links, scenario: self })
    }
}
