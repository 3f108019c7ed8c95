//! One error for every rejected field of a configuration: the vehicle's parameters and faults here, a
//! scenario, a link profile and a scheme's parameters above (`auv_agents::field`, `auv_lockstep::config`) all
//! name the dotted field at fault and say what to do about it.

/// A rejected field: its dotted path and the problem with its fix, displayed as one line
/// ("control.mpc.np: = 0: the prediction horizon must be at least 1", "line 7: invalid type …").
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct FieldError {
    /// Dotted path of the offending field (`control.mpc.np`, `airtime.bitrate_bps`, `links[2].src`), or
    /// `line N` for a TOML syntax error.
    pub field: String,
    /// What is wrong and how to fix it.
    pub message: String,
}

impl FieldError {
    /// A rejected `field`.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self { field: field.into(), message: message.into() }
    }
}
