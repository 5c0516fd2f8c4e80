//! Checks of parameter values, shared by the `validate` of every parameter struct: a value is finite
//! and in its range, or the error names the key and what was expected.

/// A parameter value out of its range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("`{key}`: expected {expected}, got {got}")]
pub struct InvalidParameter {
    /// The key (relative to its section until [`InvalidParameter::in_section`] names the section).
    pub key: String,
    pub expected: String,
    pub got: String,
}

impl InvalidParameter {
    /// The same error with the key prefixed by its section (`mu` becomes `law.mu`).
    pub fn in_section(self, section: &str) -> Self {
        InvalidParameter {
            key: format!("{section}.{}", self.key),
            ..self
        }
    }
}

/// `value` is finite and `ok(value)` holds, or the error says `expected`.
pub fn check(
    key: &str,
    value: f64,
    expected: &str,
    ok: impl Fn(f64) -> bool,
) -> Result<(), InvalidParameter> {
    if value.is_finite() && ok(value) {
        Ok(())
    } else {
        Err(InvalidParameter {
            key: key.to_string(),
            expected: expected.to_string(),
            got: value.to_string(),
        })
    }
}

/// A finite number > 0.
pub fn positive(key: &str, value: f64) -> Result<(), InvalidParameter> {
    check(key, value, "a finite number > 0", |x| x > 0.0)
}

/// A finite number >= 0.
pub fn non_negative(key: &str, value: f64) -> Result<(), InvalidParameter> {
    check(key, value, "a finite number >= 0", |x| x >= 0.0)
}

/// A whole number >= 1 (given as `f64`).
pub fn at_least_one(key: &str, value: f64) -> Result<(), InvalidParameter> {
    check(key, value, "an integer >= 1", |x| x >= 1.0)
}
