//! Error type of the library: every failure names *what* went wrong, *where*
//! (file and line, or parameter) and *why*. No function of the library panics on
//! bad input; it returns one of these.
//!
//! Numbers in messages: [`readable`] is the one formatter of a float that a
//! message (error or warning) shows, plain in `[10⁻⁴, 10⁶)` and in exponent
//! form outside (f64's `Display` prints 1e300 with 301 digits);
//! [`Error::param`] applies it to a parameter's value rendered as a float, and
//! the reasons that quote user-given floats call it.

use std::path::PathBuf;

/// All recoverable errors of jamflow.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A parameter given by the caller is out of its domain.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        name: &'static str,
        value: String,
        reason: String,
    },
    /// A file could not be parsed.
    #[error("{}:{line}: field `{field}`: {reason}", file.display())]
    Parse {
        file: PathBuf,
        line: usize,
        field: String,
        reason: String,
    },
    /// The simulation box is too small for the requested neighbour method.
    #[error("box too small for the {method} neighbour method: {reason}")]
    BoxTooSmall {
        method: &'static str,
        reason: String,
    },
    /// A run produced a non-physical state (NaN, runaway energy, ...).
    #[error("run failed: {0}")]
    Blowup(String),
    /// Operating-system I/O failure on a named path.
    #[error("{}: {cause}", path.display())]
    // `cause` is shown in the message and deliberately not a chained `source`.
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
}

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Shorthand for [`Error::InvalidParameter`].
    pub fn param(
        name: &'static str,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> Self {
        // f64's `Display` writes 1e-300 with 300 digits and 1e-13 as
        // 0.0000000000001: a float rendering (a fraction, or too long for an
        // integer) is shown by [`readable`] here, for every parameter; integers
        // (counts, u64::MAX) stay exact.
        let value = value.to_string();
        let value = match value.parse::<f64>() {
            Ok(x) if value.contains('.') || value.len() > 24 => readable(x),
            _ => value,
        };
        Error::InvalidParameter {
            name,
            value,
            reason: reason.into(),
        }
    }

    /// The reason of an error, without the parameter name and value
    /// ([`Error::InvalidParameter`]) or file and line ([`Error::Parse`]) it
    /// carries, for a caller that reports the same rule at its own place (a
    /// file's line, another parameter); other errors whole.
    pub fn into_reason(self) -> String {
        match self {
            Error::InvalidParameter { reason, .. } | Error::Parse { reason, .. } => reason,
            other => other.to_string(),
        }
    }

    /// Shorthand for an I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, cause: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            cause,
        }
    }
}

/// `x` for a message: plain in `[10⁻⁴, 10⁶)` (and 0, ±∞, NaN), in exponent form
/// outside (f64's `Display` would print 1e300 with 301 digits and 1e-300 with
/// 300 zeros). Not for files: decks and tables use exact round-trip forms.
pub fn readable(x: f64) -> String {
    if x == 0.0 || (1e-4..1e6).contains(&x.abs()) || !x.is_finite() {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// Checks that `x` is finite, naming the parameter otherwise.
pub fn finite(name: &'static str, x: f64) -> Result<f64> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(Error::param(name, x, "must be a finite number"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_float_values_are_shortened_in_messages() {
        let e = Error::param("gamma0", 1e-300, "too small").to_string();
        assert!(e.contains("`gamma0` = 1e-300: too small"), "{e}");
        let e = Error::param("nu", 0.5, "x").to_string();
        assert!(e.contains("`nu` = 0.5"), "{e}");
        let e = Error::param("gamma0", 1e-13, "x").to_string();
        assert!(e.contains("`gamma0` = 1e-13: x"), "{e}");
        let e = Error::param("rate", 12345678.5, "x").to_string();
        assert!(e.contains("`rate` = 1.23456785e7: x"), "{e}");
        let e = Error::param("steps", u64::MAX, "x").to_string();
        assert!(e.contains(&u64::MAX.to_string()), "{e}");
    }

    #[test]
    fn readable_uses_exponents_outside_the_plain_range() {
        for (x, want) in [
            (1e300, "1e300"),
            (-1e300, "-1e300"),
            (1e-300, "1e-300"),
            (5e-5, "5e-5"),
            (1e6, "1e6"),
            (999999.5, "999999.5"),
            (1e-4, "0.0001"),
            (0.3, "0.3"),
            (11.700000000000001, "11.700000000000001"),
            (0.0, "0"),
            (f64::INFINITY, "inf"),
        ] {
            assert_eq!(readable(x), want, "{x:e}");
        }
    }
}
