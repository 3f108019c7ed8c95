//! The acoustic links of a run as one value: [`LinkSetup`], resolved once from the scenario's `[links]`
//! ([`crate::config::Resolved::links`]) and handed to every runtime — the in-process lockstep, the Zenoh
//! channel role and a central unit's vessel links — which build their engines from it
//! ([`LinkSetup::layer`], [`LinkSetup::vessel`]). The rules of a valid setup (a slot schedule needs TDMA,
//! every vehicle a node of the channel, the vessel's id free) are checked here, once, by [`LinkSetup::new`];
//! [`LinkError`] says what broke.

pub use crate::link_error::LinkError;
use crate::links::{LinkLayer, VESSEL_ID, VesselLink};
use crate::schedule::{ShareSchedule, Trigger};
use auv_agents::link::{AcousticChannel, LinkProfile, frame};
use auv_plant::VehicleId;

/// Everything the acoustic links of a run are built from.
#[derive(Debug, Clone)]
pub struct LinkSetup {
    /// The modem profile (physics switch applied).
    pub profile: LinkProfile,
    /// The vehicles, in team order (the nodes of the agents' channel).
    pub ids: Vec<VehicleId>,
    /// Seed of the channel's random draws.
    pub seed: u64,
    /// Sampling time T_s [s].
    pub ts: f64,
    /// When each vehicle offers its share.
    schedule: ShareSchedule,
    /// Shares older than this many steps count as absent (`links.max_age`).
    pub max_age_steps: u64,
    /// The largest share frame that leaves the air before the next turn ([`ShareSchedule::turn_payload`]).
    pub turn_payload: Option<usize>,
    /// Steps a vessel command stays valid before a vehicle's safe law takes over (`links.command_validity`;
    /// `None`: the default of [`VesselLink`]).
    pub command_validity_steps: Option<u64>,
    /// Event-triggered sharing (`links.trigger`).
    pub trigger: Option<Trigger>,
    /// The vehicles' thrust limits (what a vessel command is saturated to).
    pub tau_max: [f64; 3],
}

impl LinkSetup {
    /// The links of `ids` under `profile` with `schedule`, every option at its default; refuses a slot
    /// schedule without TDMA and a team the channel cannot carry (an override, outage or TDMA slot naming a
    /// vehicle not in the team).
    pub fn new(
        profile: LinkProfile,
        ids: &[VehicleId],
        seed: u64,
        ts: f64,
        schedule: ShareSchedule,
    ) -> Result<Self, LinkError> {
        if schedule == ShareSchedule::Slots && profile.tdma.is_none() {
            return Err(LinkError::SlotsWithoutTdma { profile: profile.name.clone() });
        }
        AcousticChannel::new(profile.clone(), ids, seed)?;
        Ok(Self {
            profile,
            ids: ids.to_vec(),
            seed,
            ts,
            schedule,
            max_age_steps: u64::MAX,
            turn_payload: None,
            command_validity_steps: None,
            trigger: None,
            tau_max: [f64::INFINITY; 3],
        })
    }

    /// When each vehicle offers its share.
    pub fn schedule(&self) -> ShareSchedule {
        self.schedule
    }

    /// The agents' link layer: every vehicle a node of one channel.
    pub fn layer(&self) -> Result<LinkLayer, LinkError> {
        let channel = AcousticChannel::new(self.profile.clone(), &self.ids, self.seed)?;
        Ok(LinkLayer::from_channel(channel, &self.ids, self.ts, self.schedule)
            .with_trigger(self.trigger.clone())
            .with_turn_payload(self.turn_payload))
    }

    /// The support vessel's links of a centralized scheme, or `None` on an ideal profile (nothing emulated:
    /// by behaviour, not by name, so a sweep's "ideal" with a loss rate goes through the channel). Commands
    /// are sent saturated to `tau_max`, which must fit the command frame's ±655 N.
    pub fn vessel(&self) -> Result<Option<VesselLink>, LinkError> {
        if self.profile.is_ideal() {
            return Ok(None);
        }
        let range = frame::COMMAND_LSB * f64::from(i16::MAX);
        if self.tau_max.iter().any(|t| *t > range) {
            return Err(LinkError::CommandRange { tau_max: self.tau_max, range });
        }
        let vessel = VehicleId::new(i64::from(VESSEL_ID)).map_err(|_| LinkError::ReservedVesselId { id: VESSEL_ID })?;
        if self.ids.contains(&vessel) {
            return Err(LinkError::ReservedVesselId { id: VESSEL_ID });
        }
        let mut nodes = self.ids.clone();
        nodes.push(vessel);
        let channel = AcousticChannel::new(self.profile.clone(), &nodes, self.seed)?;
        Ok(Some(VesselLink::from_channel(
            channel,
            vessel,
            (&self.ids, self.ts, self.schedule),
            self.tau_max,
            self.command_validity_steps,
        )))
    }
}
