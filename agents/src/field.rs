//! One error for every rejected field of a configuration: a scenario (`auv_lockstep::config`), a link profile
//! ([`crate::link::LinkProfile`]) and a scheme's parameters ([`crate::params`]) all name the dotted field at
//! fault and say what to do about it, and a TOML syntax or type error names its line.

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

    /// A TOML error of `text` (when the text it was parsed from is known), located at its line; `toml` when the
    /// parser gives no position. The message is kept on one line.
    pub fn toml(text: Option<&str>, e: &toml::de::Error) -> Self {
        let at = text.and_then(|t| toml_line(t, e)).map(|line| format!("line {line}"));
        Self::new(at.unwrap_or_else(|| "toml".into()), e.message().replace('\n', " "))
    }
}

/// The 1-based line of `text` at which the TOML error `e` starts, when the parser gives its position.
pub fn toml_line(text: &str, e: &toml::de::Error) -> Option<usize> {
    e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_toml_error_names_its_line_and_stays_on_one_line() {
        let text = "a = 1\nb = 2\nc = [1,\n";
        let e = toml::from_str::<toml::Table>(text).unwrap_err();
        let f = FieldError::toml(Some(text), &e);
        assert!(f.field == "line 3" || f.field == "line 4", "{f}");
        assert!(!f.message.contains('\n'));
        assert_eq!(FieldError::toml(None, &e).field, "toml");
        let e = toml::from_str::<toml::Table>("x = 1\nx = 2\n").unwrap_err();
        assert_eq!(toml_line("x = 1\nx = 2\n", &e), Some(2), "the duplicate key is on line 2");
        assert_eq!(FieldError::new("model.ts", "must be > 0").to_string(), "model.ts: must be > 0");
    }
}
