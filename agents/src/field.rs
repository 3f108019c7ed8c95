//! One error for every rejected field of a configuration: a scenario (`auv_lockstep::config`), a link profile
//! ([`crate::link::LinkProfile`]) and a scheme's parameters ([`crate::params`]) all name the dotted field at
//! fault and say what to do about it, and a TOML syntax or type error names its line.

pub use auv_plant::field::FieldError;

/// A TOML error of `text` (when the text it was parsed from is known) as a [`FieldError`] located at its line;
/// `toml` when the parser gives no position. The message is kept on one line.
pub fn from_toml(text: Option<&str>, e: &toml::de::Error) -> FieldError {
    let at = text.and_then(|t| toml_line(t, e)).map(|line| format!("line {line}"));
    FieldError::new(at.unwrap_or_else(|| "toml".into()), e.message().replace('\n', " "))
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
        let f = from_toml(Some(text), &e);
        assert!(f.field == "line 3" || f.field == "line 4", "{f}");
        assert!(!f.message.contains('\n'));
        assert_eq!(from_toml(None, &e).field, "toml");
        let e = toml::from_str::<toml::Table>("x = 1\nx = 2\n").unwrap_err();
        assert_eq!(toml_line("x = 1\nx = 2\n", &e), Some(2), "the duplicate key is on line 2");
        assert_eq!(FieldError::new("model.ts", "must be > 0").to_string(), "model.ts: must be > 0");
    }
}
