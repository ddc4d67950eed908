//! Validation helpers shared by the asset specs: a `SpecError` that names the field and the
//! problem, and small checks that build it.
//! May import: thiserror.

use thiserror::Error;

/// Largest coordinate magnitude anywhere on a track (m).
pub const WORLD_LIMIT: f32 = 10_000.0;

/// A problem in a spec, naming the field path (e.g. `wheels[2].radius`) and what is wrong.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{field}: {problem}")]
pub struct SpecError {
    /// Path of the offending field inside the spec.
    pub field: String,
    /// What is wrong with it.
    pub problem: String,
}

impl SpecError {
    /// A new error for `field`.
    pub fn new(field: impl Into<String>, problem: impl Into<String>) -> SpecError {
        SpecError {
            field: field.into(),
            problem: problem.into(),
        }
    }

    /// Prefixes the field path, for errors raised inside a nested spec.
    pub fn within(mut self, prefix: &str) -> SpecError {
        self.field = if self.field.is_empty() {
            prefix.to_string()
        } else {
            format!("{prefix}.{}", self.field)
        };
        self
    }
}

/// Checks that `value` is finite and inside `min..=max`.
pub fn in_range(field: &str, value: f32, min: f32, max: f32) -> Result<(), SpecError> {
    if !value.is_finite() {
        return Err(SpecError::new(field, format!("must be a finite number, got {value}")));
    }
    if value < min || value > max {
        return Err(SpecError::new(
            field,
            format!("must be between {min} and {max}, got {value}"),
        ));
    }
    Ok(())
}

/// Checks that every component of a vector is finite and its magnitude at most `max_abs`.
pub fn finite_vec(field: &str, v: [f32; 3], max_abs: f32) -> Result<(), SpecError> {
    for (i, c) in v.iter().enumerate() {
        if !c.is_finite() || c.abs() > max_abs {
            return Err(SpecError::new(
                format!("{field}[{i}]"),
                format!("must be a finite number within +-{max_abs}, got {c}"),
            ));
        }
    }
    Ok(())
}

/// Checks that a list's length is inside `min..=max`.
pub fn len_between(field: &str, len: usize, min: usize, max: usize) -> Result<(), SpecError> {
    if len < min || len > max {
        return Err(SpecError::new(
            field,
            format!("must have between {min} and {max} entries, has {len}"),
        ));
    }
    Ok(())
}

/// Checks that a name is 1..=32 characters of `[a-z0-9_-]`.
pub fn name(field: &str, value: &str) -> Result<(), SpecError> {
    let ok = !value.is_empty()
        && value.len() <= 32
        && value
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_' || b == b'-');
    if ok {
        Ok(())
    } else {
        Err(SpecError::new(
            field,
            format!("must be 1 to 32 characters of a-z, 0-9, '_' or '-', got {value:?}"),
        ))
    }
}
