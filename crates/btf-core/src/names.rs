//! The error of every `FromStr` in btf-core: a name that is none of a type's values. At the
//! bottom of the crate, so that the plain types of every layer can parse their names.

/// A name that is none of a type's values (`"bc9".parse::<BlockFormat>()`): every `FromStr` in
/// btf-core fails with it.
///
/// [`BlockFormat`]: crate::bc::BlockFormat
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} '{value}': expected {expected}")]
pub struct UnknownName {
    /// What was being named ("encoding", "block format").
    pub what: &'static str,
    /// The name given.
    pub value: String,
    /// The names taken.
    pub expected: String,
}

impl UnknownName {
    /// `value`, which is no `what`; `expected` lists the names taken.
    pub fn new(what: &'static str, value: &str, expected: impl Into<String>) -> UnknownName {
        UnknownName {
            what,
            value: value.to_string(),
            expected: expected.into(),
        }
    }
}
