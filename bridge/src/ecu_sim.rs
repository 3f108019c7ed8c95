//! A simulated VESC thruster ECU (pure: time passed in, in µs of a monotonic clock).
//!
//! The thrust follows the commanded thrust with a first-order lag; without a command for 500 ms the
//! ECU's own watchdog sets the target to zero. Faults make the "hardware" misbehave:
//! loss of effectiveness (`loe:0.4` ⇒ 60 % of the thrust), stuck at a thrust (`stuck:50`), or dead
//! (`dead`: no thrust and no feedback).

use std::str::FromStr;

use crate::codec::{Command, Feedback};
use crate::curve::{CommandMode, ThrustCurve};

/// An injectable ECU fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EcuFault {
    /// Healthy.
    None,
    /// Loss of effectiveness: the thrust is `(1 − fraction)` of the healthy one.
    Loe(f64),
    /// The thrust is stuck at this value [N], whatever is commanded.
    Stuck(f64),
    /// No thrust, no feedback.
    Dead,
}

/// A fault specification that could not be parsed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("fault {0:?}: expected none, loe:<fraction 0..1>, stuck:<thrust N> or dead")]
pub struct FaultParseError(pub String);

impl FromStr for EcuFault {
    type Err = FaultParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = || FaultParseError(s.to_string());
        let (kind, arg) = s.split_once(':').map_or((s, None), |(k, a)| (k, Some(a)));
        let num = || arg.and_then(|a| a.parse::<f64>().ok()).filter(|v| v.is_finite()).ok_or_else(err);
        match kind {
            "none" if arg.is_none() => Ok(Self::None),
            "dead" if arg.is_none() => Ok(Self::Dead),
            "loe" => num().and_then(|v| if (0.0..=1.0).contains(&v) { Ok(Self::Loe(v)) } else { Err(err()) }),
            "stuck" => num().map(Self::Stuck),
            _ => Err(err()),
        }
    }
}

/// ECU parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct EcuConfig {
    /// Thrust ↔ command curve (also gives the node id and command mode).
    pub curve: ThrustCurve,
    /// Time constant of the thrust lag [s].
    pub lag_s: f64,
    /// The ECU's own command watchdog [ms].
    pub watchdog_ms: u64,
    /// Supply voltage reported in STATUS_5 [V].
    pub v_in: f64,
}

impl EcuConfig {
    /// Defaults: 0.1 s lag, 500 ms watchdog, 16 V.
    pub fn new(curve: ThrustCurve) -> Self {
        Self { curve, lag_s: 0.1, watchdog_ms: 500, v_in: 16.0 }
    }
}

/// One simulated ECU.
#[derive(Debug, Clone)]
pub struct EcuSim {
    cfg: EcuConfig,
    fault: EcuFault,
    target: f64,
    healthy_thrust: f64,
    last_cmd_us: Option<u64>,
    last_step_us: Option<u64>,
    tacho: f64,
    /// Commands received (of the right mode).
    pub commands: u64,
    /// Commands of the wrong mode (ignored).
    pub wrong_mode: u64,
    /// Times the watchdog fired.
    pub watchdog_trips: u64,
    watchdog_tripped: bool,
}

impl EcuSim {
    /// A healthy ECU at rest.
    pub fn new(cfg: EcuConfig) -> Self {
        Self {
            cfg,
            fault: EcuFault::None,
            target: 0.0,
            healthy_thrust: 0.0,
            last_cmd_us: None,
            last_step_us: None,
            tacho: 0.0,
            commands: 0,
            wrong_mode: 0,
            watchdog_trips: 0,
            watchdog_tripped: false,
        }
    }

    /// The VESC node id.
    pub fn node(&self) -> u8 {
        self.cfg.curve.node
    }

    /// Injects (or clears, with `EcuFault::None`) a fault.
    pub fn set_fault(&mut self, fault: EcuFault) {
        self.fault = fault;
    }

    /// The current fault.
    pub fn fault(&self) -> EcuFault {
        self.fault
    }

    /// A command arrives.
    pub fn on_command(&mut self, now_us: u64, c: &Command) {
        if self.fault == EcuFault::Dead {
            return;
        }
        match self.cfg.curve.value_of(c) {
            Some(v) => {
                self.target = self.cfg.curve.thrust(v);
                self.last_cmd_us = Some(now_us);
                self.watchdog_tripped = false;
                self.commands += 1;
            }
            None => self.wrong_mode += 1,
        }
    }

    /// The commanded thrust the ECU is currently tracking [N].
    pub fn target(&self) -> f64 {
        self.target
    }

    /// Advances the lag to `now_us`.
    pub fn step(&mut self, now_us: u64) {
        let wd = self.cfg.watchdog_ms * 1000;
        let expired = self.last_cmd_us.is_none_or(|t| now_us.saturating_sub(t) > wd);
        if expired {
            if !self.watchdog_tripped && self.last_cmd_us.is_some() {
                self.watchdog_trips += 1;
            }
            self.watchdog_tripped = self.last_cmd_us.is_some();
            self.target = 0.0;
        }
        let dt = self.last_step_us.map_or(0.0, |t| now_us.saturating_sub(t) as f64 * 1e-6);
        self.last_step_us = Some(now_us);
        let a = if self.cfg.lag_s > 0.0 { 1.0 - (-dt / self.cfg.lag_s).exp() } else { 1.0 };
        self.healthy_thrust += (self.target - self.healthy_thrust) * a;
        let thrust = self.thrust();
        self.tacho += thrust.abs() * dt;
    }

    /// The thrust the ECU actually produces [N].
    pub fn thrust(&self) -> f64 {
        match self.fault {
            EcuFault::None => self.healthy_thrust,
            EcuFault::Loe(k) => (1.0 - k) * self.healthy_thrust,
            EcuFault::Stuck(f) => f,
            EcuFault::Dead => 0.0,
        }
    }

    /// The STATUS frame's content for the actual thrust (None when dead). The signal of the curve's mode
    /// carries the thrust through the curve; the others are zero.
    pub fn status(&self) -> Option<Feedback> {
        if self.fault == EcuFault::Dead {
            return None;
        }
        let v = self.cfg.curve.command_value(self.thrust());
        let (erpm, current, duty) = match self.cfg.curve.mode {
            CommandMode::Current => (0.0, v, 0.0),
            CommandMode::Rpm => (v, 0.0, 0.0),
            CommandMode::Duty => (0.0, 0.0, v),
        };
        Some(Feedback::Status { erpm, current, duty })
    }

    /// STATUS_5 content (None when dead).
    pub fn status5(&self) -> Option<Feedback> {
        (self.fault != EcuFault::Dead)
            .then_some(Feedback::Status5 { tachometer: self.tacho.round(), v_in: self.cfg.v_in })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1000;

    fn ecu() -> EcuSim {
        EcuSim::new(EcuConfig::new(ThrustCurve::linear(23, CommandMode::Current, -200.0, 200.0, 5.0)))
    }

    fn run(e: &mut EcuSim, from_ms: u64, to_ms: u64) {
        for t in from_ms..=to_ms {
            e.step(t * MS);
        }
    }

    #[test]
    fn first_order_lag() {
        let mut e = ecu();
        e.step(0);
        e.on_command(0, &Command::Current(20.0)); // 100 N
        run(&mut e, 1, 100);
        assert!((e.thrust() - 100.0 * (1.0 - (-1.0f64).exp())).abs() < 1e-6, "{}", e.thrust());
        run(&mut e, 101, 400);
        e.on_command(400 * MS, &Command::Current(20.0));
        run(&mut e, 401, 800);
        assert!((e.thrust() - 100.0).abs() < 0.1);
        let Some(Feedback::Status { current, .. }) = e.status() else { panic!() };
        assert!((current - 20.0).abs() < 0.02);
    }

    #[test]
    fn watchdog_zeroes_after_500_ms() {
        let mut e = ecu();
        e.step(0);
        e.on_command(0, &Command::Current(20.0));
        run(&mut e, 1, 500);
        assert_eq!(e.target(), 100.0);
        e.step(501 * MS);
        assert_eq!(e.target(), 0.0);
        run(&mut e, 502, 2000);
        assert!(e.thrust().abs() < 1e-3);
        assert_eq!(e.watchdog_trips, 1);
        // Wrong-mode commands are ignored, not obeyed.
        e.on_command(2000 * MS, &Command::Rpm(1000.0));
        assert_eq!((e.target(), e.wrong_mode), (0.0, 1));
    }

    #[test]
    fn faults() {
        let mut e = ecu();
        e.step(0);
        e.on_command(0, &Command::Current(20.0));
        run(&mut e, 1, 400);
        e.set_fault(EcuFault::Loe(0.4));
        assert!((e.thrust() - 0.6 * e.target() * (1.0 - (-4.0f64).exp())).abs() < 1e-6);
        e.set_fault(EcuFault::Stuck(-30.0));
        e.on_command(400 * MS, &Command::Current(0.0));
        run(&mut e, 401, 450);
        assert_eq!(e.thrust(), -30.0);
        let Some(Feedback::Status { current, .. }) = e.status() else { panic!() };
        assert!((current + 6.0).abs() < 1e-9);
        e.set_fault(EcuFault::Dead);
        assert_eq!((e.thrust(), e.status(), e.status5()), (0.0, None, None));
        e.on_command(450 * MS, &Command::Current(10.0));
        assert_eq!(e.commands, 2);
    }

    #[test]
    fn fault_specs() {
        assert_eq!("loe:0.4".parse::<EcuFault>(), Ok(EcuFault::Loe(0.4)));
        assert_eq!("stuck:-12.5".parse::<EcuFault>(), Ok(EcuFault::Stuck(-12.5)));
        assert_eq!("dead".parse::<EcuFault>(), Ok(EcuFault::Dead));
        assert_eq!("none".parse::<EcuFault>(), Ok(EcuFault::None));
        for bad in ["loe:1.5", "loe", "stuck:nan", "dead:1", "burnt"] {
            assert!(bad.parse::<EcuFault>().is_err(), "{bad}");
        }
    }
}
