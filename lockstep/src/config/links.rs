//! `[links]` resolved: the profile (with the physics switch), the share schedule, the frame bound of a turn,
//! the command validity and the trigger, as one [`LinkSetup`] every runtime builds its links from.

use super::{ConfigError, LinksSection, err};
use crate::link_setup::{LinkError, LinkSetup};
use crate::links::{ShareSchedule, Trigger};
use auv_agents::TeamDesign;
use auv_agents::link::{LinkProfile, Propagation, SharePeriod};
use auv_plant::{VehicleId, VehicleParams};

impl LinksSection {
    /// The run's links: `[links]` over the named profile, for the team `ids` of `design` at T_s = `ts`.
    pub(super) fn resolve(
        &self,
        vehicle: &VehicleParams,
        ids: &[VehicleId],
        seed: u64,
        ts: f64,
        design: &TeamDesign,
    ) -> Result<LinkSetup, ConfigError> {
        let profile = self.profile()?;
        if !(self.max_age.is_finite() && self.max_age >= ts) {
            return Err(err("links.max_age", format!("{}: must be at least one sampling time ({ts} s)", self.max_age)));
        }
        let (share_field, schedule) = self.schedule(&profile, ts)?;
        let command_validity_steps = self.command_validity_steps(ts)?;
        let trigger = self.trigger(ts, design)?;
        // The setup checks that the schedule suits the profile and that overrides, outages and TDMA slots
        // name vehicles of this team.
        let mut setup = LinkSetup::new(profile, ids, seed, ts, schedule).map_err(|e| match e {
            LinkError::SlotsWithoutTdma { .. } => err(share_field, e.to_string()),
            e => err("links.profile", e.to_string()),
        })?;
        setup.turn_payload = turn_payload(&setup, schedule, design);
        setup.max_age_steps = (self.max_age / ts + 1e-9).floor() as u64;
        setup.command_validity_steps = command_validity_steps;
        setup.trigger = trigger;
        setup.tau_max = vehicle.tau_max;
        Ok(setup)
    }

    /// The named profile, its physical layer switched as `links.physics` says.
    fn profile(&self) -> Result<LinkProfile, ConfigError> {
        let mut profile = crate::links::load_profile(&self.profile).map_err(|e| err("links.profile", e.to_string()))?;
        match (self.physics, profile.physics.as_mut()) {
            (Some(on), Some(p)) => p.enabled = on,
            (Some(true), None) => {
                return Err(err(
                    "links.physics",
                    format!(
                        "profile {} has no [physics] section: use one that has (evologics-s2c-im, whoi-umodem-fsk, \
                         wl-m64) or remove the key",
                        profile.name
                    ),
                ));
            }
            _ => {}
        }
        Ok(profile)
    }

    /// The share schedule (`links.share_period`, else the profile's documented period, else every step) and
    /// the field an error of it names.
    fn schedule(&self, profile: &LinkProfile, ts: f64) -> Result<(&'static str, ShareSchedule), ConfigError> {
        let (field, period) = match (self.share_period, profile.share_period) {
            (Some(p), _) => ("links.share_period", Some(p)),
            (None, p) => ("links.profile", p),
        };
        let schedule = match period {
            None => ShareSchedule::Every(1),
            Some(SharePeriod::Seconds(p)) => {
                let n = (p / ts).round();
                if !(p.is_finite() && n >= 1.0 && (n * ts - p).abs() <= 1e-6 * p.max(1.0) && n <= 1e6) {
                    return Err(err(
                        field,
                        format!("share period {p}: must be a positive multiple of the sampling time ({ts} s)"),
                    ));
                }
                ShareSchedule::Every(n as u64)
            }
            Some(SharePeriod::Slot) => ShareSchedule::Slots,
        };
        Ok((field, schedule))
    }

    /// `links.command_validity` in steps.
    fn command_validity_steps(&self, ts: f64) -> Result<Option<u64>, ConfigError> {
        match self.command_validity {
            None => Ok(None),
            Some(v) if v.is_finite() && v >= ts && v / ts <= 1e9 => Ok(Some((v / ts + 1e-9).floor() as u64)),
            Some(v) => Err(err(
                "links.command_validity",
                format!(
                    "{v}: must be at least one sampling time ({ts} s); leave it out for the command frame's time to reach a vehicle plus one step"
                ),
            )),
        }
    }

    /// `links.trigger`, built for the design's model and u^*.
    fn trigger(&self, ts: f64, design: &TeamDesign) -> Result<Option<Trigger>, ConfigError> {
        let Some(t) = self.trigger else { return Ok(None) };
        if !(t.threshold.is_finite() && t.threshold > 0.0) {
            return Err(err("links.trigger.threshold", format!("{}: must be a positive distance [m]", t.threshold)));
        }
        if !(t.heartbeat.is_finite() && t.heartbeat >= ts && t.heartbeat / ts <= 1e9) {
            return Err(err(
                "links.trigger.heartbeat",
                format!("{}: must be at least one sampling time ({ts} s)", t.heartbeat),
            ));
        }
        Ok(Some(Trigger {
            threshold: t.threshold,
            heartbeat_steps: (t.heartbeat / ts + 1e-9).floor() as u64,
            model: design.model.clone(),
            u_star: design.u_star,
        }))
    }
}

/// The largest share frame that ends before the next vehicle's turn ([`ShareSchedule::turn_payload`]), the
/// team's propagation delay taken across the formation.
fn turn_payload(setup: &LinkSetup, schedule: ShareSchedule, design: &TeamDesign) -> Option<usize> {
    let offsets = design.formation.offsets();
    let across =
        offsets.iter().flat_map(|a| offsets.iter().map(move |b| (a[0] - b[0]).hypot(a[1] - b[1]))).fold(0.0, f64::max);
    let guard_s = match setup.profile.propagation {
        Propagation::Distance => across / setup.profile.sound_speed_mps,
        Propagation::Fixed { delay_s } => delay_s,
    };
    schedule.turn_payload(&setup.profile, setup.ts, setup.ids.len(), guard_s)
}
