//! A run's statistics beside the Table 3.5 measures: the units' merged [`UnitStats`] with the solve-time
//! summary, the network side of a Zenoh run, and the hardware side of a HIL run. These are the `stats`,
//! `network` and `hil` objects of `metrics.json`.

use auv_agents::stats::UnitStats;
use serde::Serialize;

/// Run-time figures: the units' statistics merged, and what only the plant sees.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct RunStats {
    /// Control steps run.
    pub steps: u64,
    /// Mean solve time of one unit's step [s] (t_solve of the thesis's tables).
    pub t_solve_mean: f64,
    /// Median solve time of one unit's step [s].
    pub t_solve_median: f64,
    /// Largest solve time of one unit's step [s].
    pub t_solve_max: f64,
    /// Vehicle steps without a fresh command (previous command held).
    pub held_commands: u64,
    /// Every unit's figures, merged (their solve times are summarised above, not listed).
    #[serde(flatten)]
    pub units: UnitStats,
    /// Wall time of the whole run [s].
    pub wall_time: f64,
}

impl RunStats {
    /// Takes in the units' merged statistics: summarises their solve times and orders the FDI events by
    /// step, then vehicle.
    pub fn set_units(&mut self, mut units: UnitStats) {
        let mut times = std::mem::take(&mut units.solve_times);
        times.sort_by(f64::total_cmp);
        if let Some(last) = times.last() {
            self.t_solve_mean = times.iter().sum::<f64>() / times.len() as f64;
            self.t_solve_median = times[times.len() / 2];
            self.t_solve_max = *last;
        }
        units.fdi_events.sort_by(|a, b| a.step.cmp(&b.step).then(a.vehicle.cmp(&b.vehicle)));
        self.units = units;
    }
}

/// Figures of the network side of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct NetStats {
    /// Commands that arrived after their step's barrier.
    pub late_commands: u64,
    /// Messages the plant rejected by strict decoding.
    pub rejected: u64,
    /// Steps on which a unit waited in vain for some agent's transmission (barrier timeout).
    pub silent_steps: u64,
    /// Steps some unit never decided because the plant had moved past them (their data were lost).
    pub skipped_steps: u64,
    /// Units whose summary never arrived.
    pub missing_summaries: u64,
    /// Which units those are (`"agent/3"`, `"central/0"`).
    pub missing_summary_units: Vec<String>,
    /// Real-time mode: vehicle commands that missed their tick (held).
    pub deadline_misses: u64,
    /// Real-time mode: the missed ticks as runs `[vehicle, first step, last step]` (consecutive steps on which
    /// that vehicle's command was held), so a vehicle that dropped out and rejoined shows as one run.
    pub missed_runs: Vec<[u64; 3]>,
    /// Real-time mode: ticks on which the plant itself overran T_s.
    pub overruns: u64,
    /// HIL: thrust reports integrated (bridge → plant).
    pub thrust_reports: u64,
    /// HIL: vehicle ticks without any thrust report (the previous thrust was held).
    pub thrust_missing: u64,
    /// ROS 2 (`--ros2`): what the plant's ROS 2 node published and took from outside.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ros2: Option<Ros2Stats>,
}

/// What the bridge counted; part of the run's network statistics (`metrics.json` → `network.ros2`): `--ros2` on the plant.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Ros2Stats {
    /// ROS 2 samples published.
    pub published: u64,
    /// External commands taken for their step.
    pub external_commands: u64,
    /// Steps an external vehicle held its last valid external command (none for the step).
    pub external_held: u64,
    /// Steps an external vehicle ran on its own unit's command (no valid external command).
    pub external_fallback: u64,
    /// Commands from outside that came too late for their step (or for an unknown step).
    pub external_late: u64,
    /// Samples dropped: not a `WrenchStamped` CDR payload.
    pub rejected_malformed: u64,
    /// Samples dropped: the key's type or type hash is not `geometry_msgs/msg/WrenchStamped`'s.
    pub rejected_type: u64,
    /// Samples dropped: a command for a vehicle that is not in the team or not external.
    pub rejected_vehicle: u64,
    /// Samples dropped: a force or torque that is not finite.
    pub rejected_value: u64,
}

impl Ros2Stats {
    /// Every sample from outside that was dropped.
    pub fn rejected(&self) -> u64 {
        self.rejected_malformed + self.rejected_type + self.rejected_vehicle + self.rejected_value
    }
}

/// What one vehicle's hardware did in a HIL run.
#[derive(Debug, Clone, Serialize)]
pub struct HilVehicleReport {
    /// Vehicle.
    pub vehicle: u16,
    /// CAN interface.
    pub iface: String,
    /// Commands the bridge's gate accepted / dropped.
    pub commands_accepted: u64,
    /// Stale or out-of-order commands dropped.
    pub commands_dropped: u64,
    /// Command messages rejected by strict decoding.
    pub rejected: u64,
    /// Thrust reports published.
    pub thrust_reports: u64,
    /// Error frames seen.
    pub error_frames: u64,
    /// Feedback frames the codec rejected (wrong DLC, unknown id).
    pub decode_rejected: u64,
    /// Commands each ECU received, by node.
    pub ecu_commands: Vec<(u8, u64)>,
    /// ECU watchdog trips, all nodes.
    pub watchdog_trips: u64,
    /// Simulation times at which faults were injected into the ECUs [s].
    pub faults_injected_at: Vec<f64>,
}
