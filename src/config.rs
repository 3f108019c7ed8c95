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

/// A configuration problem: the field and what to do about it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct ConfigError {
    /// Dotted path of the offending field.
    pub field: String,
    /// What is wrong and how to fix it.
    pub message: String,
}

/// The largest duration/T_s × vehicles a scenario may ask for: 2·10⁷ vehicle-steps (a 3-hour mission of 5
/// vehicles at T_s = 0.2 s is 2.7·10⁵; 20 vehicles for a day is 8.6·10⁶), about 2.4 GB of recording.
pub const MAX_VEHICLE_STEPS: f64 = 2e7;

fn err(field: impl Into<String>, message: impl Into<String>) -> ConfigError {
    ConfigError { field: field.into(), message: message.into() }
}

/// `[scenario]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSection {
    /// Run name (results go to `results/<name>-<scheme>-s<seed>/`).
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Simulated time [s].
    pub duration: f64,
    /// Seed of every random stream.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Scheme name (see `auvtb schemes`).
    #[serde(default = "default_scheme")]
    pub scheme: String,
    /// Thesis table this scenario reproduces (e.g. "3.6"), for the thesis's numbers in report.md.
    #[serde(default)]
    pub thesis_table: Option<String>,
}

fn default_seed() -> u64 {
    1
}
fn default_scheme() -> String {
    "lqr".into()
}

/// `[model]`: the prediction model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSection {
    /// Sampling time T_s [s].
    #[serde(default = "default_ts")]
    pub ts: f64,
    /// Linearisation point (at rest by default, as in the thesis).
    #[serde(default)]
    pub operating_point: OperatingPoint,
}

fn default_ts() -> f64 {
    0.2
}

impl Default for ModelSection {
    fn default() -> Self {
        Self { ts: default_ts(), operating_point: OperatingPoint::default() }
    }
}

/// `[plant]`: what the simulated team integrates and the environment it meets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSection {
    /// "nonlinear" (the truth, default) or "linear" (the prediction model itself).
    #[serde(default)]
    pub model: PlantModel,
    /// RK4 sub-steps per T_s (≥ 10).
    #[serde(default = "default_substeps")]
    pub substeps: u32,
    /// Initial mean of the earth-fixed current drift force d_c [N] [2.19].
    #[serde(default = "default_current_mean")]
    pub current_mean: [f64; 3],
    /// Standard deviation of w_d per T_s [N] [2.20].
    #[serde(default = "default_current_sigma")]
    pub current_sigma: [f64; 3],
    /// Measurement-noise standard deviation per state [m, m, rad, m/s, m/s, rad/s].
    #[serde(default = "default_noise")]
    pub noise_sigma: [f64; 6],
    /// State magnitude that counts as divergence.
    #[serde(default = "default_divergence")]
    pub divergence_limit: f64,
}

fn default_substeps() -> u32 {
    10
}
fn default_current_mean() -> [f64; 3] {
    [4.0, 4.0, 0.0]
}
fn default_current_sigma() -> [f64; 3] {
    [5e-3, 5e-3, 0.0]
}
fn default_noise() -> [f64; 6] {
    [5e-3, 5e-3, 5e-3, 0.0, 0.0, 0.0]
}
fn default_divergence() -> f64 {
    1e4
}

impl Default for PlantSection {
    fn default() -> Self {
        Self {
            model: PlantModel::default(),
            substeps: default_substeps(),
            current_mean: default_current_mean(),
            current_sigma: default_current_sigma(),
            noise_sigma: default_noise(),
            divergence_limit: default_divergence(),
        }
    }
}

/// One `[[team.vehicles]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleEntry {
    /// Vehicle id (1 ..= 999).
    pub id: VehicleId,
    /// Initial state [p_x, p_y, p_ψ, v_u, v_v, v_r] (Table 3.2).
    pub initial: [f64; 6],
}

/// `[team]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeamSection {
    /// Graph of the semi-decentralized and decentralized schemes.
    #[serde(default = "default_topology")]
    pub topology: Topology,
    /// Graph of the centralized schemes.
    #[serde(default = "default_central_topology")]
    pub centralized_topology: Topology,
    /// g_i of every vehicle, in the order of `vehicles`.
    pub leader_gains: Vec<f64>,
    /// The vehicles, in team order.
    pub vehicles: Vec<VehicleEntry>,
}

fn default_topology() -> Topology {
    Topology::Ring
}
fn default_central_topology() -> Topology {
    Topology::Complete
}

/// A pair of Table 3.3: x_from^* − x_to^* = offset on the pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairOffset {
    /// i.
    pub from: VehicleId,
    /// j.
    pub to: VehicleId,
    /// (p_x, p_y, p_ψ) of x_ij^*.
    pub offset: [f64; 3],
}

/// Where the formation sits relative to the virtual leader.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Anchor {
    /// Vehicle whose offset is given.
    pub vehicle: VehicleId,
    /// d_vehicle.
    pub offset: [f64; 3],
}

/// `[formation]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FormationSection {
    /// The anchor.
    pub anchor: Anchor,
    /// Pairwise offsets; they must link every vehicle and close around every cycle.
    pub pairs: Vec<PairOffset>,
}

/// `[leader]`: the virtual leader [3.2].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeaderSection {
    /// x^*(0).
    #[serde(default = "default_leader_initial")]
    pub initial: [f64; 6],
    /// u^* (d_u · 1 m/s = 170 N along surge in the thesis).
    #[serde(default = "default_u_star")]
    pub u_star: [f64; 3],
}

fn default_leader_initial() -> [f64; 6] {
    [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]
}
fn default_u_star() -> [f64; 3] {
    [170.0, 0.0, 0.0]
}

impl Default for LeaderSection {
    fn default() -> Self {
        Self { initial: default_leader_initial(), u_star: default_u_star() }
    }
}

/// Fault class names of `[[faults]]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultClass {
    /// Loss of effectiveness (needs `loss`).
    Loe,
    /// Float.
    Float,
    /// Lock-in-place (needs `value`).
    LockInPlace,
    /// Hard-over to the maximum (`side = "max"`) or minimum.
    HardOver,
}

/// One `[[faults]]` entry [2.25].
///
/// ```toml
/// [[faults]]
/// vehicle = 2
/// axis = "x"        # x | y | yaw
/// t_f = 40.0
/// kind = "loe"      # loe | float | lock-in-place | hard-over
/// loss = 0.2        # loe: lost fraction;   lock-in-place: value = 50.0;   hard-over: side = "max" | "min"
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultEntry {
    /// Faulty vehicle.
    pub vehicle: VehicleId,
    /// Faulty axis.
    pub axis: Axis,
    /// Fault time [s].
    pub t_f: f64,
    /// Fault class.
    pub kind: FaultClass,
    /// LOE: lost fraction in (0, 1).
    #[serde(default)]
    pub loss: Option<f64>,
    /// Lock-in-place: the stuck level.
    #[serde(default)]
    pub value: Option<f64>,
    /// Hard-over: "max" or "min".
    #[serde(default)]
    pub side: Option<String>,
}

/// `[fdi]`: the emulated fault detection and isolation module (chapter 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FdiSection {
    /// Whether controllers are redesigned with the estimate ("no recovery" is `false`, scenario 1).
    #[serde(default = "default_true")]
    pub accommodate: bool,
    /// Detection delay t_d [s]: Γ̂ is reported at t_f + t_d.
    #[serde(default = "default_delay")]
    pub delay: f64,
    /// Relative estimation error ε: the FDI reports Γ̂ = Γ · (1 + ε) (clamped to ≤ 1).
    #[serde(default)]
    pub error: f64,
}

fn default_true() -> bool {
    true
}
fn default_delay() -> f64 {
    4.0
}

impl Default for FdiSection {
    fn default() -> Self {
        Self { accommodate: true, delay: default_delay(), error: 0.0 }
    }
}

/// `[links]`: the acoustic links between vehicles.
///
/// ```toml
/// [links]
/// profile = "evologics-s2c-im"   # ideal | evologics-s2c-im | whoi-umodem-fsk | wl-m64 | path/to/profile.toml
/// max_age = 5.0                  # s: older neighbour data counts as absent
/// share_period = 4.0             # s: each agent offers its share every 4 s (default: every T_s)
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinksSection {
    /// Built-in profile name or a profile file (configs/links/).
    #[serde(default = "default_profile")]
    pub profile: String,
    /// Neighbour data older than this [s] counts as absent.
    #[serde(default = "default_max_age")]
    pub max_age: f64,
    /// How often an agent offers its share to its modem [s] (a multiple of T_s; default every step). Slow
    /// modems need it: an EvoLogics instant message of 44 B is on air 0.64 s, so five agents sending every
    /// 0.2 s saturate the shared medium.
    #[serde(default)]
    pub share_period: Option<f64>,
}

fn default_profile() -> String {
    "ideal".into()
}
fn default_max_age() -> f64 {
    5.0
}

impl Default for LinksSection {
    fn default() -> Self {
        Self { profile: default_profile(), max_age: default_max_age(), share_period: None }
    }
}

/// `[metrics]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct MetricsSection {
    /// Evaluation window [t0, t1] (default [0, duration]).
    #[serde(default)]
    pub window: Option<[f64; 2]>,
    /// "full" (six states, default) or "pose".
    #[serde(default)]
    pub states: ErrorStates,
    /// Settling band.
    #[serde(default)]
    pub band: SettlingBand,
}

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
pub const DEFAULT_SCENARIO: &str = include_str!("../configs/thesis/ch3-nominal.toml");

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
    /// Number of control steps.
    pub steps: u64,
    /// The acoustic link profile.
    pub link_profile: auv_agents::link::LinkProfile,
    /// Neighbour data older than this many steps counts as absent.
    pub max_age_steps: u64,
    /// Steps between two shares an agent offers (`links.share_period`, ≥ 1).
    pub share_every_steps: u64,
}

impl Scenario {
    /// Parses TOML text; `origin` names the source in errors.
    pub fn parse(text: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| {
            let msg = e.message().replace('\n', " ");
            let at = e.span().map(|s| {
                let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
                format!("line {line}")
            });
            err(at.unwrap_or_else(|| "toml".into()), msg)
        })
    }

    /// Reads and parses a file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| err(path.display().to_string(), format!("cannot read the config file: {e}")))?;
        Self::parse(&text)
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
        self.vehicle.validate().map_err(|m| err("vehicle", m))?;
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
        let pairs: Vec<_> = f.pairs.iter().map(|p| (p.from, p.to, p.offset)).collect();
        let formation = Formation::from_pairs(&ids, &pairs, (f.anchor.vehicle, f.anchor.offset), 1e-9)
            .map_err(|e| err("formation.pairs", e.to_string()))?;
        finite("leader.initial", &self.leader.initial)?;
        finite("leader.u_star", &self.leader.u_star)?;
        // Faults.
        let mut faults = Vec::new();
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
            fault.validate(&self.vehicle).map_err(|m| err(field.clone(), m))?;
            if faults.iter().any(|g: &ActuatorFault| g.vehicle == vehicle && g.axis == fe.axis) {
                return Err(err(field, "a second fault on the same vehicle and axis: give one fault per actuator"));
            }
            faults.push(fault);
        }
        let fdi = &self.fdi;
        if !(fdi.delay.is_finite() && fdi.delay >= 0.0) {
            return Err(err("fdi.delay", format!("{}: the detection delay t_d must be ≥ 0", fdi.delay)));
        }
        if !(fdi.error.is_finite() && fdi.error > -1.0 && fdi.error < 1.0) {
            return Err(err("fdi.error", format!("{}: the relative estimation error must lie in (−1, 1)", fdi.error)));
        }
        self.control.validate().map_err(|m| {
            let (field, rest) = m.split_once(' ').unwrap_or(("control", m.as_str()));
            err(field.to_string(), rest.to_string())
        })?;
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
        let link_profile = crate::links::load_profile(&self.links.profile).map_err(|m| err("links.profile", m))?;
        let max_age = self.links.max_age;
        if !(max_age.is_finite() && max_age >= ts) {
            return Err(err("links.max_age", format!("{max_age}: must be at least one sampling time ({ts} s)")));
        }
        let max_age_steps = (max_age / ts + 1e-9).floor() as u64;
        let share_every_steps = match self.links.share_period {
            None => 1,
            Some(p) => {
                let n = (p / ts).round();
                if !(p.is_finite() && n >= 1.0 && (n * ts - p).abs() <= 1e-6 * p.max(1.0) && n <= 1e6) {
                    return Err(err(
                        "links.share_period",
                        format!("{p}: must be a positive multiple of the sampling time ({ts} s)"),
                    ));
                }
                n as u64
            }
        };
        // The channel checks that overrides, outages and TDMA slots name vehicles of this team.
        auv_agents::link::AcousticChannel::new(link_profile.clone(), &ids, s.seed)
            .map_err(|e| err("links.profile", e.to_string()))?;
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
            u_star: Input::from(self.leader.u_star),
            vehicle: self.vehicle.clone(),
            control: self.control.clone(),
        };
        let initial = t.vehicles.iter().map(|v| State::from(v.initial)).collect();
        let steps = (s.duration / ts + 1e-9).floor() as u64;
        Ok(Resolved {
            scheme,
            ids,
            initial,
            plant,
            design,
            window,
            faults,
            steps,
            link_profile,
            max_age_steps,
            share_every_steps,
            scenario: self,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_default_resolves() {
        let r = Scenario::parse(DEFAULT_SCENARIO).unwrap().resolve(None).unwrap();
        assert_eq!(r.ids.len(), 5);
        assert_eq!(r.steps, 200);
        assert_eq!(r.design.graph.neighbours(0), vec![1, 4]);
    }

    #[test]
    fn a_three_hour_mission_is_accepted_and_the_bound_is_where_it_says() {
        let hours = |h: f64| {
            DEFAULT_SCENARIO
                .replace("duration = 40.0", &format!("duration = {:?}", h * 3600.0))
                .replace("window = [0.0, 40.0]", &format!("window = [0.0, {:?}]", h * 3600.0))
        };
        let r = Scenario::parse(&hours(3.0)).unwrap().resolve(None).unwrap();
        assert_eq!(r.steps, 54_000);
        // 5 vehicles at 0.2 s: 2e7 vehicle-steps is 800 000 s ≈ 222 h.
        assert!(Scenario::parse(&hours(222.0)).unwrap().resolve(None).is_ok());
        let e = Scenario::parse(&hours(223.0)).unwrap().resolve(None).unwrap_err();
        assert!(e.to_string().contains("vehicle-steps"), "{e}");
    }

    fn rejected(text: &str) -> ConfigError {
        match Scenario::parse(text) {
            Err(e) => e,
            Ok(s) => s.resolve(None).expect_err("config should have been rejected"),
        }
    }

    #[test]
    fn broken_configs_name_the_field() {
        let d = DEFAULT_SCENARIO;
        let lqr = "[control.lqr]\nq = [1e5, 1e5, 1e5]\nr = [1.0, 1.0, 1.0]";
        let cases = [
            (d.replace("ts = 0.2", "ts = -0.2"), "model.ts"),
            (d.replace("scheme = \"lqr\"", "scheme = \"warp-drive\""), "scenario.scheme"),
            (d.replace("id = 5", "id = 4"), "team.vehicles[4].id"),
            (
                d.replace("leader_gains = [1.0, 1.0, 1.0, 1.0, 1.0]", "leader_gains = [0.0, 0.0, 0.0, 0.0, 0.0]"),
                "team.leader_gains",
            ),
            (d.replace("leader_gains = [1.0, 1.0, 1.0, 1.0, 1.0]", "leader_gains = [1.0, 1.0]"), "team.leader_gains"),
            (d.replace("offset = [0.0, 4.0, 0.0]", "offset = [0.0, 5.0, 0.0]"), "formation.pairs"),
            (d.replace("topology = \"ring\"", "topology = { edges = [[1, 2], [3, 4], [4, 5]] }"), "team.topology"),
            (d.replace(lqr, "[control.lqr]\nq = [1e5, 1e5, 1e5]\nr = [1.0, -1.0, 1.0]"), "control.lqr.r"),
            (d.replace("substeps = 10", "substeps = 2"), "plant.substeps"),
            (d.replace("duration = 40.0", "duration = 10.0"), "metrics.window"),
            (d.replace("id = 3", "id = 0"), "line"),
            (format!("{d}\n[bogus]\nx = 1\n"), "line"),
            (d.replace("[metrics]", "[links]\nshare_period = 0.3\n\n[metrics]"), "links.share_period"),
            (format!("{d}\n[[faults]]\nvehicle = 9\naxis = \"x\"\nt_f = 1.0\nkind = \"float\"\n"), "faults[0].vehicle"),
            (format!("{d}\n[[faults]]\nvehicle = 2\naxis = \"x\"\nt_f = 1.0\nkind = \"loe\"\n"), "faults[0].loss"),
            (
                format!("{d}\n[[faults]]\nvehicle = 2\naxis = \"x\"\nt_f = 1.0\nkind = \"loe\"\nloss = 1.5\n"),
                "faults[0]",
            ),
            (format!("{d}\n[fdi]\nerror = 2.0\n"), "fdi.error"),
            (d.replace("duration = 40.0", "duration = 1e300"), "scenario.duration"),
            (d.replace("duration = 40.0", "duration = 9e5"), "scenario.duration"),
        ];
        for (text, field) in cases {
            assert_ne!(text, d, "the edit for {field} did not apply");
            let e = rejected(&text);
            assert!(e.field.starts_with(field), "expected field {field}, got {e}");
            assert!(!e.to_string().contains('\n'));
        }
    }
}
