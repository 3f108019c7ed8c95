//! The typed sections of a scenario file, one per TOML table, each with the thesis's defaults.

use super::*;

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
    /// Multiplies every formation offset and every vehicle's initial position (p_x, p_y; headings kept):
    /// the spacing axis of link experiments (`formation.scale`). 1 (the default) leaves the scenario as written.
    #[serde(default = "unit_scale", skip_serializing_if = "is_unit_scale")]
    pub scale: f64,
}

fn unit_scale() -> f64 {
    1.0
}

fn is_unit_scale(s: &f64) -> bool {
    *s == 1.0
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
/// fdi_error = 0.2   # optional: this fault's FDI estimation error (default: [fdi] error)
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
    /// The FDI's estimation error for this fault, read by `[fdi] error_model` (default: `[fdi] error`). The
    /// thesis's Scenario 5 gives each faulty vehicle its own: 7 % for the 40 % faults, 20 % for the 20 % one.
    #[serde(default)]
    pub fdi_error: Option<f64>,
}

/// `[fdi]`: the fault detection and isolation module (chapter 4): emulated (the thesis's oracle, default),
/// estimated from each vehicle's motion, or from actuator feedback (hardware-in-the-loop).
///
/// ```toml
/// [fdi]
/// mode = "estimated"          # emulated (default) | estimated | feedback
/// [fdi.estimator]             # docs/fdi-estimator.md
/// forgetting = 0.9
/// [fdi.detector]
/// threshold = 0.1
/// hold = 1.0
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FdiSection {
    /// Where the estimates come from: "emulated" (the true Γ at t_f + t_d with the configured error, the
    /// thesis's default), "estimated" (the model-based LOE estimator of each vehicle, `auv_agents::fdi::
    /// LoeEstimator`; delay and error become results) or "feedback" (only the actuator-feedback FDI of a
    /// hardware-in-the-loop run; a simulated run gets no estimate).
    #[serde(default)]
    pub mode: auv_agents::fdi::FdiMode,
    /// The estimator's tuning (mode = "estimated").
    #[serde(default)]
    pub estimator: auv_agents::fdi::EstimatorConfig,
    /// The detector's tuning (mode = "estimated").
    #[serde(default)]
    pub detector: auv_agents::fdi::DetectorConfig,
    /// Whether controllers are redesigned with the estimate ("no recovery" is `false`, scenario 1).
    #[serde(default = "default_true")]
    pub accommodate: bool,
    /// Detection delay t_d [s]: Γ̂ is reported at t_f + t_d.
    #[serde(default = "default_delay")]
    pub delay: f64,
    /// Estimation error e of every fault without its own `fdi_error`; e > 0 under-estimates the fault
    /// (Γ̂ > Γ), e < 0 over-estimates it.
    #[serde(default)]
    pub error: f64,
    /// How e is read: "loss-relative" (default, Γ̂ = 1 − (1 − Γ)(1 − e)), "gamma-relative" (Γ̂ = Γ(1 + e))
    /// or "absolute" (Γ̂ = Γ + e); Γ̂ clamped to [0.05, 1]. See `auv_agents::fdi::ErrorModel`.
    #[serde(default)]
    pub error_model: auv_agents::fdi::ErrorModel,
}

fn default_true() -> bool {
    true
}
fn default_delay() -> f64 {
    4.0
}

impl Default for FdiSection {
    fn default() -> Self {
        Self {
            mode: Default::default(),
            estimator: Default::default(),
            detector: Default::default(),
            accommodate: true,
            delay: default_delay(),
            error: 0.0,
            error_model: Default::default(),
        }
    }
}

/// `[links]`: the acoustic links between vehicles.
///
/// ```toml
/// [links]
/// profile = "evologics-s2c-im"   # ideal | evologics-s2c-im | whoi-umodem-fsk | wl-m64 | path/to/profile.toml
/// max_age = 5.0                  # s: older neighbour data counts as absent
/// share_period = 4.0             # s: each agent offers its share every 4 s, or "slot" (once per own TDMA
///                                # slot); default: the profile's documented period, else every T_s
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
    /// How often an agent offers its share to its modem: a period [s] (a multiple of T_s), or `"slot"` on a
    /// TDMA profile (once per own slot, just before it begins). Default: the profile's documented
    /// `share_period`, else every step. Slow modems need it: an EvoLogics instant message of 44 B is on air
    /// 0.64 s, so five agents sending every 0.2 s saturate the shared medium.
    #[serde(default)]
    pub share_period: Option<auv_agents::link::SharePeriod>,
    /// How long a vehicle of a centralized scheme applies a command received over the acoustic link [s]
    /// (counted from the step it was computed for); after that it falls back to its safe local law (it
    /// tracks its own lane with the single-vehicle LQR and, with offset-free tracking, its own disturbance
    /// estimate: `runner::SafeLaw`) until a newer command arrives. Default: the time a command frame takes to
    /// reach a vehicle (airtime, processing, propagation across the profile's range), at least one step (a
    /// command arrives one step after it was computed at the earliest), so a command is used only while fresh.
    #[serde(default)]
    pub command_validity: Option<f64>,
    /// Event-triggered sharing: on its turns, a vehicle offers its share only when its position has moved
    /// more than `threshold` from where its neighbours predict it (their carry-forward of its last share),
    /// when the share carries something new (a gain message, Γ̂, a leader estimate), or after `heartbeat`
    /// seconds without a share. Off by default (a share on every turn).
    #[serde(default)]
    pub trigger: Option<TriggerSection>,
    /// Turns the profile's physical layer (`[physics]`, `agents/src/link/physics/README.md`) on (`true`) or
    /// off (`false`) for this scenario, whatever the profile's `physics.enabled` says; absent: as the profile
    /// says (the shipped ones: off). A profile without `[physics]` cannot have it on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physics: Option<bool>,
}

/// `[links.trigger]`: event-triggered sharing.
///
/// ```toml
/// [links]
/// trigger = { threshold = 0.1, heartbeat = 8.0 }   # m, s
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TriggerSection {
    /// Position deviation [m] from the neighbours' prediction that triggers a share.
    pub threshold: f64,
    /// Longest time [s] between two shares whatever the deviation.
    pub heartbeat: f64,
}

fn default_profile() -> String {
    "ideal".into()
}
fn default_max_age() -> f64 {
    5.0
}

impl Default for LinksSection {
    fn default() -> Self {
        Self {
            profile: default_profile(),
            max_age: default_max_age(),
            share_period: None,
            command_validity: None,
            trigger: None,
            physics: None,
        }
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
