//! Error types: one problem ([`ParamsError`]) and a batch of them ([`ParamsErrors`]).

use std::fmt;

/// One problem with a node's parameters.
///
/// It names where the value came from (`source_name`: a file path, `"<string>"`, `"-p override"`
/// or `"<defaults>"`), the dotted parameter key (e.g. `idm.aggressive.time_headway`; empty for
/// problems with a whole file such as a YAML syntax error) and what is wrong.
///
/// Display: `config/sim.yaml: parameter `idm.aggressive.time_headway` = -1: must be > 0 [s]`.
/// A message starting with `"= "` (the offending value, as the [`Validator`](crate::Validator)
/// writes it) follows the key after a space, any other message after a colon.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamsError {
    /// Where the offending value came from: a file path, `"<string>"`, `"-p override"`, `"<defaults>"`.
    pub source_name: String,
    /// Dotted parameter key, e.g. `idm.aggressive.time_headway`; empty for whole-file problems.
    pub key: String,
    /// What is wrong, e.g. `= -1: must be > 0 [s]` or `unknown field ...`.
    pub message: String,
}

impl ParamsError {
    /// Builds an error from its three parts.
    pub fn new(source_name: impl Into<String>, key: impl Into<String>, message: impl Into<String>) -> Self {
        Self { source_name: source_name.into(), key: key.into(), message: message.into() }
    }
}

impl fmt::Display for ParamsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.source_name)?;
        if self.key.is_empty() {
            return f.write_str(&self.message);
        }
        write!(f, "parameter `{}`", self.key)?;
        if self.message.starts_with("= ") { write!(f, " {}", self.message) } else { write!(f, ": {}", self.message) }
    }
}

impl std::error::Error for ParamsError {}

/// Several parameter problems at once (validation reports all of them, not just the first).
///
/// Display lists each error on its own line. Never empty when returned by this crate.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamsErrors(pub Vec<ParamsError>);

impl ParamsErrors {
    /// The individual errors.
    pub fn errors(&self) -> &[ParamsError] {
        &self.0
    }
}

impl fmt::Display for ParamsErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str("\n")?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ParamsErrors {}

impl From<ParamsError> for ParamsErrors {
    fn from(e: ParamsError) -> Self {
        Self(vec![e])
    }
}

impl From<Vec<ParamsError>> for ParamsErrors {
    fn from(v: Vec<ParamsError>) -> Self {
        Self(v)
    }
}

impl IntoIterator for ParamsErrors {
    type Item = ParamsError;
    type IntoIter = std::vec::IntoIter<ParamsError>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.into_iter()
    }
}
