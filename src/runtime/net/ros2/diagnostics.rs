//! A vehicle's `diagnostic_msgs/DiagnosticArray` of a step (pure): its true actuator effectiveness, the
//! last fault estimate its unit took, and where its command came from.

use super::msgs;
use auv_plant::VehicleId;

/// Where a vehicle's command of a step came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandSource {
    /// Its own control unit (not an external vehicle).
    Unit,
    /// The external controller, for this step.
    External,
    /// The external controller's last command, still valid.
    ExternalHeld,
    /// Its own unit, standing in for a silent external controller.
    Fallback,
}

impl CommandSource {
    /// How the diagnostics name it.
    pub fn as_str(self) -> &'static str {
        match self {
            CommandSource::Unit => "unit",
            CommandSource::External => "external",
            CommandSource::ExternalHeld => "external (held)",
            CommandSource::Fallback => "unit (external controller silent)",
        }
    }
}

/// Vehicle `id`'s diagnostics at time t: the true actuator effectiveness, the last estimate its unit
/// took, where its command came from.
pub fn diagnostics(
    id: VehicleId,
    t: f64,
    index: usize,
    faults: &[auv_plant::fault::ActuatorFault],
    fdi: Option<&auv_agents::stats::FdiEvent>,
    source: Option<CommandSource>,
) -> Vec<msgs::DiagnosticStatus> {
    let hw = format!("auv{}", id.get());
    let mut gamma = [1.0f64; 3];
    for f in faults.iter().filter(|f| f.vehicle == index && t + 1e-9 >= f.t_f) {
        gamma[f.axis.index()] = f.effectiveness();
    }
    let faulty = gamma.iter().any(|g| *g < 1.0);
    let axes = ["x", "y", "yaw"];
    let mut values: Vec<(String, String)> =
        axes.iter().zip(gamma).map(|(a, g)| (format!("gamma.{a}"), format!("{g}"))).collect();
    if let Some(e) = fdi {
        values.extend(axes.iter().zip(e.gamma_hat).map(|(a, g)| (format!("gamma_hat.{a}"), format!("{g}"))));
        values.push(("fdi.step".into(), e.step.to_string()));
    }
    let fault = msgs::DiagnosticStatus {
        level: if faulty { msgs::Level::Warn } else { msgs::Level::Ok },
        name: format!("{hw}/actuators"),
        message: if faulty { "loss of effectiveness".into() } else { "healthy".into() },
        hardware_id: hw.clone(),
        values,
    };
    let source = source.unwrap_or(CommandSource::Unit);
    let command = msgs::DiagnosticStatus {
        level: if source == CommandSource::Fallback { msgs::Level::Warn } else { msgs::Level::Ok },
        name: format!("{hw}/command"),
        message: source.as_str().to_string(),
        hardware_id: hw,
        values: vec![("source".into(), source.as_str().to_string())],
    };
    vec![fault, command]
}
