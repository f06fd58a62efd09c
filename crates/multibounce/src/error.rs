//! Validation errors of the library's constructors.

use std::fmt;

/// A parameter that a validating constructor refused. The message names the parameter,
/// the value and what would be accepted.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamError {
    /// A number outside its accepted range (or not finite).
    OutOfRange { name: &'static str, value: f64, accepted: &'static str },
    /// A name that is not known (model, preset, distribution...).
    Unknown { what: &'static str, value: String, accepted: &'static str },
    /// A value that could not be read.
    Malformed { what: &'static str, value: String, expected: &'static str },
    /// An option given to a model that does not take it.
    Unsupported { model: &'static str, option: &'static str, accepted: &'static str },
    /// A dielectric Fresnel given to a conductor model (the registry says which have a
    /// dielectric version).
    NoDielectric { model: &'static str },
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::OutOfRange { name, value, accepted } => {
                write!(f, "invalid {name} {value}: expected {accepted}")
            }
            Self::Unknown { what, value, accepted } => {
                write!(f, "unknown {what} '{value}': expected one of {accepted}")
            }
            Self::Malformed { what, value, expected } => {
                write!(f, "malformed {what} '{value}': expected {expected}")
            }
            Self::Unsupported { model, option, accepted } => {
                write!(f, "{model} does not take the option {option} (its options: {accepted})")
            }
            Self::NoDielectric { model } => write!(
                f,
                "{model} is a conductor model and takes no dielectric Fresnel (the models with a dielectric version: {})",
                crate::models::dielectric_models()
            ),
        }
    }
}

impl std::error::Error for ParamError {}

/// Longest user-supplied token a message repeats; longer ones are cut (a scene file can
/// hold a 50 MB string).
pub const MAX_TOKEN_IN_MESSAGE: usize = 64;

/// `s` cut to [`MAX_TOKEN_IN_MESSAGE`] characters, with an ellipsis and its length when cut.
#[must_use]
pub fn cut(s: &str) -> String {
    if s.chars().count() <= MAX_TOKEN_IN_MESSAGE {
        return s.to_string();
    }
    let head: String = s.chars().take(MAX_TOKEN_IN_MESSAGE).collect();
    format!("{head}... ({} characters)", s.chars().count())
}
