//! The registry of formation-control schemes and the team-level design inputs they share.

use crate::controller::{ControlError, Controller};
use crate::design_error::DesignError;
use crate::formation::Formation;
use crate::game;
use crate::graph::FormationGraph;
use crate::lqr::{self, LqrParams};
use crate::mpc::{self, MpcParams};
use auv_plant::{Discretization, Input, State, VehicleParams};
use nalgebra::{DMatrix, Matrix3};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A diagonal weight pair (Table 3.4): output penalty Q on z = C e and input penalty R on δu.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Weights {
    /// diag(Q).
    pub q: [f64; 3],
    /// diag(R).
    pub r: [f64; 3],
}

impl Weights {
    /// Checks Q ⪰ 0 and R ≻ 0; `field` names the config section in the error.
    pub fn validate(&self, field: &str) -> Result<(), ParamError> {
        if let Some(v) = self.q.iter().find(|v| !v.is_finite() || **v < 0.0) {
            return Err(ParamError::new(
                format!("{field}.q"),
                format!("contains {v}: Q must be positive semidefinite (finite entries ≥ 0)"),
            ));
        }
        if let Some(v) = self.r.iter().find(|v| !v.is_finite() || **v <= 0.0) {
            return Err(ParamError::new(
                format!("{field}.r"),
                format!("contains {v}: R must be positive definite (finite entries > 0)"),
            ));
        }
        Ok(())
    }

    /// Q as a matrix.
    pub fn q_matrix(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&self.q.into())
    }

    /// R as a matrix.
    pub fn r_matrix(&self) -> DMatrix<f64> {
        DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&self.r))
    }
}

/// A scheme parameter its validation rejected: the dotted config field and what is wrong with it
/// (displayed as one line, "control.mpc.np = 0: the prediction horizon must be at least 1").
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} {problem}")]
pub struct ParamError {
    /// Dotted path of the field in the scenario file, e.g. `control.mpc.np`.
    pub field: String,
    /// The value's problem and its fix.
    pub problem: String,
}

impl ParamError {
    /// A rejected `field`.
    pub fn new(field: impl Into<String>, problem: impl Into<String>) -> Self {
        Self { field: field.into(), problem: problem.into() }
    }
}

/// `[control] formulation`: the problem every scheme solves.
///
/// `robust` (the default) is what keeps a team a user writes in formation at sea: offset-free tracking
/// ([`crate::offset_free`], an input-disturbance observer in every unit) and the leader observer
/// ([`crate::leader`], unpinned agents learn x^* from their neighbours' shares). With both, seeded random
/// teams of 2–20 vehicles on any connected graph, partially pinned, with and without LOE faults, keep the
/// formation in every scheme (`auvtb teams`, agents/FORMATION_NOTES.md). `thesis` is the thesis's literal
/// formulation (no integral action, an unpinned agent never knows x^*), kept for reproducing its tables:
/// every file in `configs/thesis/` states it. The switches `[control.offset_free] enabled` and
/// `[control.leader_observer] enabled` override the formulation one by one.
///
/// ```toml
/// [control]
/// formulation = "thesis"   # or "robust" (the default)
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Formulation {
    /// The thesis's formulation (chapters 3–4 as written).
    Thesis,
    /// Offset-free tracking and the leader observer on (the default).
    #[default]
    Robust,
}

impl Formulation {
    /// Both, in report order.
    pub const ALL: &'static [Formulation] = &[Formulation::Thesis, Formulation::Robust];

    /// The config name.
    pub fn name(self) -> &'static str {
        match self {
            Formulation::Thesis => "thesis",
            Formulation::Robust => "robust",
        }
    }
}

impl fmt::Display for Formulation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Formulation {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "thesis" => Ok(Formulation::Thesis),
            "robust" => Ok(Formulation::Robust),
            other => Err(ParamError::new(
                "control.formulation",
                format!("= {other:?} is not a formulation: use \"robust\" (the default) or \"thesis\""),
            )),
        }
    }
}

/// The formulation a run used, as the result files state it (metrics.json's `formulation`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct FormulationReport {
    /// `[control] formulation`.
    pub name: Formulation,
    /// The name, or the name with the switches where a config overrode one ("thesis (offset-free on, leader
    /// observer off)").
    pub label: String,
    /// Whether offset-free tracking ran.
    pub offset_free: bool,
    /// Whether the leader observer ran (it acts only on partially pinned teams).
    pub leader_observer: bool,
}

/// Parameters of every scheme, by family; each has the thesis's defaults.
///
/// ```toml
/// [control]
/// formulation = "robust"
///
/// [control.lqr]
/// q = [1e5, 1e5, 1e5]
/// r = [1.0, 1.0, 1.0]
///
/// [control.mpc]
/// np = 9
/// nc = 1
/// terminal = "dare"
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// The formulation (offset-free tracking and the leader observer on or off together).
    #[serde(default)]
    pub formulation: Formulation,
    /// The baseline LQR.
    #[serde(default)]
    pub lqr: LqrParams,
    /// The MPC schemes (chapter 3).
    #[serde(default)]
    pub mpc: MpcParams,
    /// The dynamic-game schemes.
    #[serde(default)]
    pub game: crate::game::GameParams,
    /// Offset-free tracking (every scheme): the input-disturbance observer and its switch.
    #[serde(default)]
    pub offset_free: crate::offset_free::OffsetFreeParams,
    /// The leader observer of the distributed schemes ([`crate::leader`]).
    #[serde(default)]
    pub leader_observer: crate::leader::LeaderObserverParams,
}

impl ControlConfig {
    /// Validates every family's parameters.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.lqr.validate()?;
        self.mpc.validate()?;
        self.game.validate()?;
        self.offset_free.validate()?;
        self.leader_observer.validate()
    }

    /// The thesis's literal formulation: both switches follow it unless set.
    pub fn thesis() -> Self {
        Self { formulation: Formulation::Thesis, ..Self::default() }
    }

    /// Whether every unit estimates and cancels the input disturbance: `[control.offset_free] enabled`
    /// where the config sets it, else the formulation's choice.
    pub fn offset_free_enabled(&self) -> bool {
        self.offset_free.enabled.unwrap_or(self.formulation == Formulation::Robust)
    }

    /// Whether unpinned agents estimate the leader: `[control.leader_observer] enabled` where the config
    /// sets it, else the formulation's choice.
    pub fn leader_observer_enabled(&self) -> bool {
        self.leader_observer.enabled.unwrap_or(self.formulation == Formulation::Robust)
    }

    /// What ran, for the result files: the formulation and the two switches as they took effect.
    pub fn formulation_report(&self) -> FormulationReport {
        let (offset_free, leader_observer) = (self.offset_free_enabled(), self.leader_observer_enabled());
        let robust = self.formulation == Formulation::Robust;
        let label = if offset_free == robust && leader_observer == robust {
            self.formulation.name().to_string()
        } else {
            let on = |b: bool| if b { "on" } else { "off" };
            format!("{} (offset-free {}, leader observer {})", self.formulation, on(offset_free), on(leader_observer))
        };
        FormulationReport { name: self.formulation, label, offset_free, leader_observer }
    }

    /// Sets both switches, explicitly, as the formulation `f` would (the report and the random-team
    /// property compare the two formulations on the same scenario).
    pub fn set_formulation(&mut self, f: Formulation) {
        self.formulation = f;
        self.offset_free.enabled = None;
        self.leader_observer.enabled = None;
    }
}

/// Everything a scheme's design needs to know about the team and the mission.
#[derive(Debug, Clone)]
pub struct TeamDesign {
    /// The scheme's information-exchange graph.
    pub graph: FormationGraph,
    /// Desired offsets from the virtual leader.
    pub formation: Formation,
    /// The discrete prediction model (A, B) [2.24].
    pub model: Discretization,
    /// x^*(0) of the virtual leader.
    pub leader_initial: State,
    /// u^* [3.2].
    pub u_star: Input,
    /// Vehicle parameters (input bounds).
    pub vehicle: VehicleParams,
    /// Scheme parameters.
    pub control: ControlConfig,
    /// The agents that estimate the leader from their neighbours' shares (index i: agent i). Empty unless
    /// [`TeamDesign::with_leader_observer`] made this design; their gains in `graph` are then G′.
    pub leader_estimated: Vec<bool>,
}

impl TeamDesign {
    /// Whether agent i estimates the leader ([`crate::leader`]).
    pub fn estimates_leader(&self, i: usize) -> bool {
        self.leader_estimated.get(i).copied().unwrap_or(false)
    }

    /// The design scheme `kind` runs on. With the leader observer on and some vehicle unpinned: the same team
    /// with every unpinned vehicle pinned at the observer's gain g′ (W = ℒ + G′); in a distributed scheme
    /// those agents are marked as estimating the leader, while a central unit, which sees x^* for every
    /// vehicle, simply forms every vehicle's pinning term. Otherwise (and for the oracle lqr, which uses no
    /// graph) None: the design as it is.
    pub fn with_leader_observer(&self, kind: SchemeKind) -> Result<Option<TeamDesign>, ControlError> {
        let obs = self.control.leader_observer;
        let g = self.graph.leader_gains();
        if !self.control.leader_observer_enabled() || kind == SchemeKind::Lqr || g.iter().all(|v| *v > 0.0) {
            return Ok(None);
        }
        if kind.is_distributed() && crate::leader::cruise_velocity(&self.model, &self.u_star).is_none() {
            return Err(ControlError::Design(DesignError::LeaderObserver { scheme: kind }));
        }
        let g_prime: Vec<f64> = g.iter().map(|v| if *v > 0.0 { *v } else { obs.gain }).collect();
        let graph = self.graph.with_leader_gains(&g_prime).map_err(|e| {
            ControlError::Design(DesignError::InvalidParameters(ParamError::new(
                "control.leader_observer",
                e.to_string(),
            )))
        })?;
        let leader_estimated = g.iter().map(|v| kind.is_distributed() && *v == 0.0).collect();
        Ok(Some(TeamDesign { graph, leader_estimated, ..self.clone() }))
    }
}

/// The available schemes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SchemeKind {
    /// Each vehicle an infinite-horizon LQR on its own tracking error x_i − x_i^*: an oracle lane tracker
    /// (it needs x^* on every vehicle, which an unpinned vehicle cannot know; no communication).
    Lqr,
    /// The honest baseline: a distributed LQR on the formation error, δu_i = −c K e_i, states shared.
    LqrDistributed,
    /// Centralized MPC, Problem 3.1: one QP for the whole team over the complete graph.
    MpcCentralized,
    /// Semi-decentralized MPC, Problem 3.4: own QP, neighbours' previous plans in the prediction.
    MpcSemi,
    /// Decentralized MPC, Problem 3.6: own QP over the closed neighbourhood's inputs, states exchanged.
    MpcDecentralized,
    /// Centralized non-cooperative Nash game over the complete graph [3.10]–[3.14] / Problem 4.2.
    GameCentralized,
    /// Centralized cooperative game: Pareto control with Nash bargaining, Algorithm 3.1 / Problem 4.3.
    GameCooperative,
    /// Semi-decentralized local Nash game, gains exchanged with neighbours [3.25]–[3.30] / Problem 4.5.
    GameSemi,
    /// Decentralized game: |N̄_i| local coupled AREs, states exchanged [3.34]–[3.38] / Problem 4.7.
    GameDecentralized,
}

impl SchemeKind {
    /// Every scheme, in the order `auvtb schemes` lists them.
    pub const ALL: &'static [SchemeKind] = &[
        SchemeKind::Lqr,
        SchemeKind::LqrDistributed,
        SchemeKind::MpcCentralized,
        SchemeKind::MpcSemi,
        SchemeKind::MpcDecentralized,
        SchemeKind::GameCentralized,
        SchemeKind::GameCooperative,
        SchemeKind::GameSemi,
        SchemeKind::GameDecentralized,
    ];

    /// Command-line and config name.
    pub fn name(self) -> &'static str {
        match self {
            SchemeKind::Lqr => "lqr",
            SchemeKind::LqrDistributed => "lqr-distributed",
            SchemeKind::MpcCentralized => "mpc-centralized",
            SchemeKind::MpcSemi => "mpc-semi",
            SchemeKind::MpcDecentralized => "mpc-decentralized",
            SchemeKind::GameCentralized => "game-centralized",
            SchemeKind::GameCooperative => "game-cooperative",
            SchemeKind::GameSemi => "game-semi",
            SchemeKind::GameDecentralized => "game-decentralized",
        }
    }

    /// One line on what it is.
    pub fn description(self) -> &'static str {
        match self {
            SchemeKind::Lqr => {
                "oracle lane tracker: each vehicle an LQR on its own tracking error x_i − x_i^*; needs x^* on every vehicle (no communication)"
            }
            SchemeKind::LqrDistributed => {
                "baseline: distributed LQR on the formation error, δu_i = −c K e_i, c chosen from the graph; states shared"
            }
            SchemeKind::MpcCentralized => {
                "centralized MPC (Problem 3.1): one QP for the whole team over the complete graph, on a central unit"
            }
            SchemeKind::MpcSemi => {
                "semi-decentralized MPC (Problem 3.4): own QP per agent; neighbours' states and previous plans shared"
            }
            SchemeKind::MpcDecentralized => {
                "decentralized MPC (Problem 3.6): own QP over the closed neighbourhood's inputs; only states shared"
            }
            SchemeKind::GameCentralized => {
                "centralized non-cooperative Nash game: N coupled AREs on the team error over the complete graph [3.13]–[3.14]"
            }
            SchemeKind::GameCooperative => {
                "centralized cooperative game: Pareto-efficient control at Nash-bargaining weights α (Algorithm 3.1)"
            }
            SchemeKind::GameSemi => {
                "semi-decentralized local Nash game: gains exchanged with neighbours to a fixed point [3.29]–[3.30]"
            }
            SchemeKind::GameDecentralized => {
                "decentralized game: |N̄_i| local coupled AREs solved alone, only states exchanged [3.36]–[3.38]"
            }
        }
    }

    /// Whether it runs on a central unit (and so over the complete graph).
    pub fn is_centralized(self) -> bool {
        matches!(self, SchemeKind::MpcCentralized | SchemeKind::GameCentralized | SchemeKind::GameCooperative)
    }

    /// Whether its agents run on the vehicles and exchange data with their neighbours (not the oracle lqr,
    /// not a centralized scheme).
    pub fn is_distributed(self) -> bool {
        !self.is_centralized() && self != SchemeKind::Lqr
    }

    /// Builds the scheme's control units.
    /// With the leader observer on ([`ControlConfig::leader_observer_enabled`]), a partially pinned team is
    /// built on [`TeamDesign::with_leader_observer`].
    /// With offset-free tracking on ([`ControlConfig::offset_free_enabled`]), every unit is wrapped in the disturbance observer
    /// ([`crate::offset_free`]).
    pub fn build(self, design: &TeamDesign) -> Result<Vec<Box<dyn Controller>>, ControlError> {
        let observed = design.with_leader_observer(self)?;
        let design = observed.as_ref().unwrap_or(design);
        let units = match self {
            SchemeKind::Lqr => lqr::build(design),
            SchemeKind::LqrDistributed => crate::lqr_distributed::build(design),
            SchemeKind::MpcCentralized => mpc::centralized::build(design),
            SchemeKind::MpcSemi => mpc::semi::build(design),
            SchemeKind::MpcDecentralized => mpc::decentralized::build(design),
            SchemeKind::GameCentralized => game::centralized::build(design, game::centralized::Mode::NonCooperative),
            SchemeKind::GameCooperative => game::centralized::build(design, game::centralized::Mode::Cooperative),
            SchemeKind::GameSemi => game::semi::build(design),
            SchemeKind::GameDecentralized => game::decentralized::build(design),
        }?;
        // A design that predicts an unstable team loop is refused here, before the mission, never found by a
        // diverging run.
        if let Some(rho) =
            units.iter().filter_map(|u| u.design_report().predicted_spectral_radius).find(|r| r.is_nan() || *r >= 1.0)
        {
            return Err(ControlError::Design(DesignError::UnstableTeamLoop { scheme: self, rho }));
        }
        crate::offset_free::wrap_all(units, design)
    }
}

impl fmt::Display for SchemeKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown scheme name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown scheme \"{0}\": choose one of {list} (see `auvtb schemes`)", list = SchemeKind::ALL.iter().map(|s| s.name()).collect::<Vec<_>>().join(", "))]
pub struct UnknownScheme(pub String);

impl FromStr for SchemeKind {
    type Err = UnknownScheme;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        SchemeKind::ALL.iter().copied().find(|k| k.name() == s).ok_or_else(|| UnknownScheme(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for k in SchemeKind::ALL {
            assert_eq!(k.name().parse::<SchemeKind>().unwrap(), *k);
        }
        let e = "mpc-bogus".parse::<SchemeKind>().unwrap_err();
        assert!(e.to_string().contains("lqr"));
    }

    #[test]
    fn the_leader_observer_pins_the_unpinned_and_marks_who_estimates() {
        let mut d = crate::mpc::tests::thesis_design(4, crate::mpc::MpcParams::default());
        d.graph = d.graph.with_leader_gains(&[0.0, 2.0, 0.0, 0.0]).unwrap();
        assert!(d.with_leader_observer(SchemeKind::MpcSemi).unwrap().is_none(), "off in the thesis formulation");
        d.control.leader_observer.enabled = Some(true);
        d.control.leader_observer.gain = 0.5;
        let semi = d.with_leader_observer(SchemeKind::GameSemi).unwrap().unwrap();
        assert_eq!(semi.graph.leader_gains(), &[0.5, 2.0, 0.5, 0.5]);
        assert_eq!(semi.leader_estimated, vec![true, false, true, true]);
        assert!(semi.estimates_leader(0) && !semi.estimates_leader(1) && !semi.estimates_leader(9));
        let central = d.with_leader_observer(SchemeKind::GameCooperative).unwrap().unwrap();
        assert_eq!(central.graph.leader_gains(), &[0.5, 2.0, 0.5, 0.5]);
        assert!(central.leader_estimated.iter().all(|e| !e), "a central unit sees x^* itself");
        assert!(d.with_leader_observer(SchemeKind::Lqr).unwrap().is_none(), "the oracle uses no graph");
        let mut pinned = d.clone();
        pinned.graph = d.graph.with_leader_gains(&[1.0; 4]).unwrap();
        assert!(pinned.with_leader_observer(SchemeKind::MpcSemi).unwrap().is_none(), "nothing to estimate");
        // A model whose velocity rows see the pose cannot carry x^* in a pose: refused, with the fix.
        d.model.a[(3, 0)] = 1e-3;
        let e = d.with_leader_observer(SchemeKind::MpcDecentralized).unwrap_err().to_string();
        assert!(e.contains("leader_observer.enabled = false"), "{e}");
        d.control.leader_observer.gain = -1.0;
        assert_eq!(d.control.validate().unwrap_err().field, "control.leader_observer.gain");
    }

    #[test]
    fn the_formulation_sets_both_switches_and_each_switch_overrides_it() {
        let robust = ControlConfig::default();
        assert_eq!(robust.formulation, Formulation::Robust, "robust unless a config says otherwise");
        assert!(robust.offset_free_enabled() && robust.leader_observer_enabled());
        let thesis = ControlConfig::thesis();
        assert!(!thesis.offset_free_enabled() && !thesis.leader_observer_enabled());
        let mut c = ControlConfig::thesis();
        c.offset_free.enabled = Some(true);
        assert!(c.offset_free_enabled() && !c.leader_observer_enabled(), "one switch at a time");
        let mut c = ControlConfig::default();
        c.leader_observer.enabled = Some(false);
        assert!(c.offset_free_enabled() && !c.leader_observer_enabled());
        c.set_formulation(Formulation::Thesis);
        assert!(!c.offset_free_enabled() && !c.leader_observer_enabled(), "set_formulation clears the overrides");
        assert_eq!(c.formulation_report().label, "thesis");
        c.offset_free.enabled = Some(true);
        let r = c.formulation_report();
        assert_eq!(r.label, "thesis (offset-free on, leader observer off)");
        assert!(r.offset_free && !r.leader_observer && r.name == Formulation::Thesis);
        assert_eq!(ControlConfig::default().formulation_report().label, "robust");
        for f in Formulation::ALL {
            assert_eq!(f.name().parse::<Formulation>().unwrap(), *f);
        }
        let e = "offset-free".parse::<Formulation>().unwrap_err();
        assert_eq!(e.field, "control.formulation");
        assert!(e.problem.contains("\"robust\"") && e.problem.contains("\"thesis\""), "{e}");
    }

    #[test]
    fn weights_validation_names_the_field() {
        let w = Weights { q: [1.0; 3], r: [1.0, 0.0, 1.0] };
        assert_eq!(w.validate("control.lqr").unwrap_err().field, "control.lqr.r");
        let w = Weights { q: [f64::NAN, 1.0, 1.0], r: [1.0; 3] };
        assert_eq!(w.validate("control.lqr").unwrap_err().field, "control.lqr.q");
    }
}
