//! The bridge's config file: thruster layout, one curve per thruster, safety timing.
//!
//! ```toml
//! period_ms = 20
//! [safety]
//! stale_after_ms = 100
//! zero_after_ms = 180
//! [[thruster]]
//! x = 0.3
//! y = 0.2
//! angle_deg = -45.0
//! min = -353.6
//! max = 353.6
//! [[curve]]
//! node = 1
//! mode = "current"
//! points = [[-353.6, -44.2], [0.0, 0.0], [353.6, 44.2]]
//! ```
//!
//! Thruster i is driven through curve i.

use serde::{Deserialize, Serialize};

use crate::allocation::{ThrusterAllocation, ThrusterLayout, ThrusterSpec};
use crate::curve::{CommandMode, ThrustCurve};
use crate::safety::SafetyConfig;

/// Newtons per ampere of the default curves.
pub const DEFAULT_N_PER_A: f64 = 8.0;

/// A bridge config file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BridgeFile {
    /// Command period [ms].
    #[serde(default = "default_period")]
    pub period_ms: u64,
    /// Safety timing.
    #[serde(default)]
    pub safety: SafetyConfig,
    /// The thrusters (allocation layout).
    pub thruster: Vec<ThrusterSpec>,
    /// One curve per thruster, same order.
    pub curve: Vec<ThrustCurve>,
}

fn default_period() -> u64 {
    20
}

/// An invalid bridge config; names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// TOML syntax or shape.
    #[error("bridge config: {0}")]
    Parse(String),
    /// The layout.
    #[error("bridge config: {0}")]
    Layout(#[from] crate::allocation::LayoutError),
    /// A curve.
    #[error("bridge config: {0}")]
    Curve(#[from] crate::curve::CurveError),
    /// Anything else.
    #[error("bridge config: {0}")]
    Invalid(String),
}

impl BridgeFile {
    /// The default vehicle: [`ThrusterLayout::vectored_four`] for `tau_max`, nodes 1..4 in current mode
    /// with [`DEFAULT_N_PER_A`].
    pub fn default_for(tau_max: [f64; 3]) -> Self {
        let layout = ThrusterLayout::vectored_four(tau_max);
        let curve = layout
            .thruster
            .iter()
            .zip(1u8..)
            .map(|(t, node)| ThrustCurve::linear(node, CommandMode::Current, t.min, t.max, DEFAULT_N_PER_A))
            .collect();
        Self { period_ms: default_period(), safety: SafetyConfig::default(), thruster: layout.thruster, curve }
    }

    /// Parses and validates TOML text.
    pub fn parse(text: &str) -> Result<Self, ConfigError> {
        let f: Self = toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        f.validate()?;
        Ok(f)
    }

    /// Checks the whole file.
    pub fn validate(&self) -> Result<(), ConfigError> {
        ThrusterLayout { thruster: self.thruster.clone() }.validate()?;
        if self.curve.len() != self.thruster.len() {
            return Err(ConfigError::Invalid(format!(
                "{} [[curve]] tables for {} [[thruster]] tables: give one curve per thruster",
                self.curve.len(),
                self.thruster.len()
            )));
        }
        for (i, c) in self.curve.iter().enumerate() {
            c.validate()?;
            if self.curve[..i].iter().any(|d| d.node == c.node) {
                return Err(ConfigError::Invalid(format!("curve[{i}].node = {}: duplicate node id", c.node)));
            }
        }
        if self.period_ms == 0 || self.period_ms > self.safety.zero_after_ms {
            return Err(ConfigError::Invalid(format!(
                "period_ms = {}: must be 1..=safety.zero_after_ms ({})",
                self.period_ms, self.safety.zero_after_ms
            )));
        }
        let s = &self.safety;
        if s.stale_after_ms == 0 || s.zero_after_ms < s.stale_after_ms || s.lost_after_ms < s.degraded_after_ms {
            return Err(ConfigError::Invalid(
                "safety: need 0 < stale_after_ms ≤ zero_after_ms and degraded_after_ms ≤ lost_after_ms".into(),
            ));
        }
        Ok(())
    }

    /// The allocation for this layout.
    pub fn allocation(&self) -> Result<ThrusterAllocation, ConfigError> {
        Ok(ThrusterAllocation::new(ThrusterLayout { thruster: self.thruster.clone() })?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_round_trips_through_toml() {
        let d = BridgeFile::default_for([400.0, 400.0, 100.0]);
        d.validate().unwrap();
        let text = toml::to_string(&d).unwrap();
        assert_eq!(BridgeFile::parse(&text).unwrap(), d);
        assert!(d.allocation().is_ok());
    }

    #[test]
    fn errors_name_the_field() {
        let mut d = BridgeFile::default_for([400.0, 400.0, 100.0]);
        d.curve[2].node = 1;
        assert!(d.validate().unwrap_err().to_string().contains("curve[2].node"));
        let mut d = BridgeFile::default_for([400.0, 400.0, 100.0]);
        d.curve.pop();
        assert!(d.validate().unwrap_err().to_string().contains("one curve per thruster"));
        let mut d = BridgeFile::default_for([400.0, 400.0, 100.0]);
        d.period_ms = 500;
        assert!(d.validate().unwrap_err().to_string().contains("period_ms"));
        assert!(matches!(BridgeFile::parse("period_ms = 20\nbogus = 1"), Err(ConfigError::Parse(_))));
    }
}
