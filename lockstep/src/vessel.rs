//! The central unit's side of a centralized scheme over acoustic links: the support vessel's links
//! ([`VesselLink`]) and the vehicles' safe local law ([`SafeLaw`]) that takes over where no valid command
//! arrives, as one [`Vessel`] both runtimes (the in-process runner and a central unit over Zenoh) drive.

use crate::config::Resolved;
use crate::links::VesselLink;
use crate::run_error::RunError;
use auv_agents::controller::{MeasuredState, Observation};
use auv_plant::{Input, VehicleId};

/// The safe local law of the vehicles of a centralized scheme on acoustic links
/// ([`VesselLink::commands_in_effect`]): a vehicle without a valid command from the vessel tracks its own
/// lane x_i^* = x^* + its formation offset with the single-vehicle LQR of the scheme's weights (the oracle
/// lane tracker [`auv_agents::lqr`]: its lane is part of the mission the vessel gives it before the dive),
/// and with offset-free tracking on cancels its own disturbance estimate, told the command it really
/// applied (the vessel's while valid, its own otherwise). Γ̂ = 1: the law does not redesign after a fault.
pub struct SafeLaw {
    lanes: Vec<Box<dyn auv_agents::Controller>>,
    observers: Option<Vec<auv_agents::offset_free::DisturbanceObserver>>,
    ids: Vec<VehicleId>,
}

impl SafeLaw {
    /// The law of every vehicle of `r`.
    pub fn new(r: &Resolved) -> Result<Self, RunError> {
        let lanes = auv_agents::lqr::build(&r.design)?;
        let observers = if r.design.control.offset_free_enabled() {
            let o = auv_agents::offset_free::DisturbanceObserver::new(&r.design, &r.design.control.offset_free)?;
            Some(vec![o; r.ids.len()])
        } else {
            None
        };
        Ok(Self { lanes, observers, ids: r.ids.clone() })
    }

    /// Every vehicle's command under the law at step k, from its own measurement (a vehicle without a
    /// measurement is left out, and the caller falls back to u^* for it).
    pub fn commands(&mut self, k: u64, measured: &[MeasuredState]) -> Vec<(VehicleId, Input)> {
        let mut out = Vec::with_capacity(self.ids.len());
        for (i, (id, lane)) in self.ids.iter().zip(self.lanes.iter_mut()).enumerate() {
            let own: Vec<MeasuredState> = measured.iter().filter(|m| m.vehicle == *id).copied().collect();
            let Ok(d) = lane.step(&Observation { step: k, measurements: &own, received: &[] }) else { continue };
            let Some(mut u) = d.commands.iter().find(|(v, _)| v == id).map(|(_, u)| *u) else { continue };
            if let Some(obs) = &mut self.observers {
                let fresh = own.iter().find(|m| m.age == 0).map(|m| m.state);
                u -= obs[i].update(k, fresh.as_ref());
            }
            out.push((*id, u));
        }
        out
    }

    /// Tells each vehicle's disturbance observer the command it applied at this step.
    pub fn applied(&mut self, commands: &[(VehicleId, Input)]) {
        if let Some(obs) = &mut self.observers {
            for (id, u) in commands {
                if let Some(i) = self.ids.iter().position(|v| v == id) {
                    obs[i].applied(*u, [1.0; 3]);
                }
            }
        }
    }
}

/// The central unit's side of a centralized scheme over acoustic links, as both runtimes drive it: the
/// vessel's links ([`VesselLink`]) and the vehicles' safe law ([`SafeLaw`]). Step k: [`Vessel::uplink`]
/// gives what the central unit knows of the vehicles (and runs the law on their own measurements);
/// [`Vessel::downlink`] sends the unit's commands and returns those in effect on the vehicles.
pub struct Vessel {
    link: VesselLink,
    law: SafeLaw,
    /// The law's commands of the current step.
    safe: Vec<(VehicleId, Input)>,
    max_age: u64,
    u_star: Input,
}

impl Vessel {
    /// The vessel side of `r`, or `None` where nothing is emulated (a distributed scheme, an ideal profile).
    pub fn new(r: &Resolved) -> Result<Option<Self>, RunError> {
        if !r.scheme.is_centralized() {
            return Ok(None);
        }
        let Some(link) = r.links.vessel()? else { return Ok(None) };
        let law = SafeLaw::new(r)?;
        Ok(Some(Self { link, law, safe: Vec::new(), max_age: r.links.max_age_steps, u_star: r.design.u_star }))
    }

    /// Step k: the vehicles' safe law on their own measurements, then the measurements offered to the
    /// uplink (the vehicles at `truth_xy`) and what the central unit knows of them by k·T_s.
    pub fn uplink(
        &mut self,
        k: u64,
        truth_xy: &[(VehicleId, (f64, f64))],
        measured: &[MeasuredState],
    ) -> Vec<MeasuredState> {
        self.safe = self.law.commands(k, measured);
        self.link.uplink(k, truth_xy, measured, self.max_age)
    }

    /// Step k: the central unit's `commands` on the downlink; returns the command each vehicle applies
    /// (the vessel's while valid, its safe law's otherwise), which the law is told.
    pub fn downlink(&mut self, k: u64, commands: &[(VehicleId, Input)]) -> Vec<(VehicleId, Input)> {
        self.link.downlink(k, commands);
        let applied = self.link.commands_in_effect(k, &self.safe, self.u_star);
        self.law.applied(&applied);
        applied
    }

    /// The links' figures.
    pub fn report(&self) -> crate::links::LinkReport {
        self.link.report()
    }
}
