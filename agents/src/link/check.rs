//! The link layer's validation: [`ProfileError`] names the offending field of a profile, and the range
//! checks every part of a profile (airtime, loss, physics) applies.

pub use crate::field::FieldError;

/// A profile problem: the field and what to do about it (the one [`FieldError`] of every configuration).
pub type ProfileError = FieldError;

pub(crate) fn perr(field: impl Into<String>, message: impl Into<String>) -> ProfileError {
    FieldError::new(field, message)
}

pub(crate) fn nonneg(field: &str, v: f64) -> Result<(), ProfileError> {
    if v.is_finite() && v >= 0.0 { Ok(()) } else { Err(perr(field, format!("{v}: must be a finite number ≥ 0"))) }
}

pub(crate) fn positive(field: &str, v: f64) -> Result<(), ProfileError> {
    if v.is_finite() && v > 0.0 { Ok(()) } else { Err(perr(field, format!("{v}: must be a finite number > 0"))) }
}

pub(crate) fn prob(field: &str, v: f64) -> Result<(), ProfileError> {
    if (0.0..=1.0).contains(&v) { Ok(()) } else { Err(perr(field, format!("{v}: a probability must be in [0, 1]"))) }
}

pub(crate) fn range(field: &str, v: f64) -> Result<(), ProfileError> {
    if v > 0.0 { Ok(()) } else { Err(perr(field, format!("{v}: must be > 0 (inf for unlimited)"))) }
}
