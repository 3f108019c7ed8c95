//! The team-level design inputs every scheme shares: `[control]` ([`ControlConfig`], with its
//! [`Formulation`]) and [`TeamDesign`], everything a scheme's design needs to know about the team and the
//! mission.

use crate::controller::ControlError;
use crate::design_error::DesignError;
use crate::formation::Formation;
use crate::game::params::GameParams;
use crate::graph::FormationGraph;
use crate::kind::SchemeKind;
use crate::mpc::params::MpcParams;
use crate::params::{LeaderObserverParams, LqrParams, OffsetFreeParams, ParamError};
use auv_plant::{Discretization, Input, State, VehicleParams};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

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
    pub game: GameParams,
    /// Offset-free tracking (every scheme): the input-disturbance observer and its switch.
    #[serde(default)]
    pub offset_free: OffsetFreeParams,
    /// The leader observer of the distributed schemes ([`crate::leader`]).
    #[serde(default)]
    pub leader_observer: LeaderObserverParams,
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
        if kind.is_distributed() && crate::formation::cruise_velocity(&self.model, &self.u_star).is_none() {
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
