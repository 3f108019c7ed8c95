//! Per-thruster thrust ↔ command curves (piecewise linear, from config).
//!
//! ```toml
//! [[curve]]
//! node = 1
//! mode = "current"                  # current [A] | rpm [ERPM] | duty [-1, 1]
//! points = [[-212.0, -40.0], [0.0, 0.0], [353.6, 44.2]]   # [thrust N, command]
//! ```
//!
//! Points are sorted by thrust, strictly increasing in both thrust and command, and include `[0, 0]` so
//! that zero thrust is always a zero command. Outside the table the end values are held.

use serde::{Deserialize, Serialize};

use crate::codec::{Command, Feedback};

/// Which VESC command a thruster is driven with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandMode {
    /// SET_CURRENT [A]; feedback from STATUS current.
    Current,
    /// SET_RPM [ERPM]; feedback from STATUS erpm.
    Rpm,
    /// SET_DUTY; feedback from STATUS duty.
    Duty,
}

/// One thruster's curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThrustCurve {
    /// VESC controller id.
    pub node: u8,
    /// Command kind.
    pub mode: CommandMode,
    /// `[thrust N, command]` pairs.
    pub points: Vec<[f64; 2]>,
}

/// An invalid curve; names the node and the fix.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("curve for node {node}: {fix}")]
pub struct CurveError {
    /// Node id.
    pub node: u8,
    /// What is wrong.
    pub fix: &'static str,
}

fn interp(points: &[[f64; 2]], x: f64, from: usize, to: usize) -> f64 {
    let (Some(first), Some(last)) = (points.first(), points.last()) else { return 0.0 };
    if !x.is_finite() {
        return 0.0;
    }
    if x <= first[from] {
        return first[to];
    }
    if x >= last[from] {
        return last[to];
    }
    for w in points.windows(2) {
        let (a, b) = (w[0], w[1]);
        if x <= b[from] {
            let t = (x - a[from]) / (b[from] - a[from]);
            return a[to] + t * (b[to] - a[to]);
        }
    }
    last[to]
}

impl ThrustCurve {
    /// A linear curve `command = thrust / gain` between `min` and `max` thrust.
    pub fn linear(node: u8, mode: CommandMode, min: f64, max: f64, newton_per_unit: f64) -> Self {
        Self { node, mode, points: vec![[min, min / newton_per_unit], [0.0, 0.0], [max, max / newton_per_unit]] }
    }

    /// Checks the table.
    pub fn validate(&self) -> Result<(), CurveError> {
        let err = |fix| Err(CurveError { node: self.node, fix });
        if self.points.len() < 2 {
            return err("needs at least 2 points");
        }
        if self.points.iter().flatten().any(|v| !v.is_finite()) {
            return err("points must be finite");
        }
        if !self.points.windows(2).all(|w| w[1][0] > w[0][0] && w[1][1] > w[0][1]) {
            return err("points must be strictly increasing in thrust and in command");
        }
        if !self.points.iter().any(|p| p[0] == 0.0 && p[1] == 0.0) {
            return err("must contain the point [0.0, 0.0] (zero thrust is a zero command)");
        }
        Ok(())
    }

    /// Thrust [N] ↦ command value.
    pub fn command_value(&self, thrust: f64) -> f64 {
        interp(&self.points, thrust, 0, 1)
    }

    /// Thrust [N] ↦ VESC command.
    pub fn command(&self, thrust: f64) -> Command {
        let v = self.command_value(thrust);
        match self.mode {
            CommandMode::Current => Command::Current(v),
            CommandMode::Rpm => Command::Rpm(v),
            CommandMode::Duty => Command::Duty(v),
        }
    }

    /// Command value ↦ thrust [N].
    pub fn thrust(&self, command_value: f64) -> f64 {
        interp(&self.points, command_value, 1, 0)
    }

    /// Thrust measured from a STATUS frame (None for other feedback).
    pub fn thrust_from_feedback(&self, fb: &Feedback) -> Option<f64> {
        match (*fb, self.mode) {
            (Feedback::Status { current, .. }, CommandMode::Current) => Some(self.thrust(current)),
            (Feedback::Status { erpm, .. }, CommandMode::Rpm) => Some(self.thrust(erpm)),
            (Feedback::Status { duty, .. }, CommandMode::Duty) => Some(self.thrust(duty)),
            _ => None,
        }
    }

    /// The command value carried by a command of this curve's mode (None for another mode).
    pub fn value_of(&self, c: &Command) -> Option<f64> {
        match (*c, self.mode) {
            (Command::Current(v), CommandMode::Current)
            | (Command::Rpm(v), CommandMode::Rpm)
            | (Command::Duty(v), CommandMode::Duty) => Some(v),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn asymmetric_curve_round_trips() {
        let c = ThrustCurve {
            node: 3,
            mode: CommandMode::Current,
            points: vec![[-200.0, -40.0], [0.0, 0.0], [350.0, 40.0]],
        };
        c.validate().unwrap();
        assert_eq!(c.command(175.0), Command::Current(20.0));
        assert_eq!(c.command(-100.0), Command::Current(-20.0));
        assert_eq!(c.command(1e6), Command::Current(40.0));
        assert_eq!(c.command(0.0), Command::Current(0.0));
        assert_eq!(c.command(f64::NAN), Command::Current(0.0));
        for f in [-200.0, -37.0, 0.0, 12.5, 350.0] {
            assert!((c.thrust(c.command_value(f)) - f).abs() < 1e-9);
        }
        assert_eq!(c.thrust_from_feedback(&Feedback::Status { erpm: 0.0, current: 20.0, duty: 0.0 }), Some(175.0));
    }

    #[test]
    fn bad_curves_named() {
        let mut c = ThrustCurve::linear(7, CommandMode::Rpm, -100.0, 100.0, 0.01);
        c.validate().unwrap();
        c.points[0] = [-100.0, 5.0];
        assert!(c.validate().unwrap_err().to_string().contains("node 7"));
        let no_zero = ThrustCurve { node: 1, mode: CommandMode::Duty, points: vec![[-1.0, -0.1], [1.0, 0.1]] };
        assert!(no_zero.validate().is_err());
        let t: Result<ThrustCurve, _> = toml::from_str("node = 1\nmode = \"torque\"\npoints = []");
        assert!(t.is_err());
    }
}
