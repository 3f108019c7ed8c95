//! The registry of formation-control schemes: [`SchemeKind::build`] makes a scheme's control units from a
//! [`TeamDesign`]. It is the top of the crate (it names every scheme); the types the schemes share live below
//! them ([`crate::params`], [`crate::kind`], [`crate::design`]) and are re-exported here for callers.

use crate::controller::{ControlError, Controller};
use crate::design_error::DesignError;
use crate::{game, lqr, mpc};

pub use crate::design::{ControlConfig, Formulation, FormulationReport, TeamDesign};
pub use crate::kind::{SchemeKind, UnknownScheme};
pub use crate::params::{ParamError, Weights};

impl SchemeKind {
    /// Builds the scheme's control units.
    /// With the leader observer on ([`crate::design::ControlConfig::leader_observer_enabled`]), a partially pinned team is
    /// built on [`TeamDesign::with_leader_observer`].
    /// With offset-free tracking on ([`crate::design::ControlConfig::offset_free_enabled`]), every unit is wrapped in the disturbance observer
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
        let mut d = crate::testing::TestTeam::thesis(4).build();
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
        assert!(e.message.contains("\"robust\"") && e.message.contains("\"thesis\""), "{e}");
    }

    #[test]
    fn weights_validation_names_the_field() {
        let w = Weights { q: [1.0; 3], r: [1.0, 0.0, 1.0] };
        assert_eq!(w.validate("control.lqr").unwrap_err().field, "control.lqr.r");
        let w = Weights { q: [f64::NAN, 1.0, 1.0], r: [1.0; 3] };
        assert_eq!(w.validate("control.lqr").unwrap_err().field, "control.lqr.q");
    }
}
