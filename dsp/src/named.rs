//! Enums named by lowercase words in files and on the command line: one list of the variants and
//! their names ([`Named`]) gives parsing ([`Named::parse`], used by each enum's `FromStr`) and the
//! list of accepted words for error messages and help texts.

/// An enum whose every variant has a fixed lowercase name.
pub trait Named: Copy + Sized + 'static {
    /// What the enum selects, for messages (`clutter filter`).
    const WHAT: &'static str;
    /// Every variant, in the order of help texts.
    const ALL: &'static [Self];

    /// The variant's name.
    fn name(self) -> &'static str;

    /// Every variant's name, in the order of [`Named::ALL`].
    fn names() -> Vec<&'static str> {
        Self::ALL.iter().map(|v| v.name()).collect()
    }

    /// The variant named `text`.
    fn parse(text: &str) -> Result<Self, UnknownName> {
        Self::ALL.iter().copied().find(|v| v.name() == text).ok_or_else(|| UnknownName {
            what: Self::WHAT,
            given: text.to_string(),
            expected: Self::names(),
        })
    }
}

/// A name that no variant has.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} `{given}` (expected one of: {})", expected.join(", "))]
pub struct UnknownName {
    /// What was being named.
    pub what: &'static str,
    /// The name given.
    pub given: String,
    /// The names there are.
    pub expected: Vec<&'static str>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frontend::{ClutterKind, PhaseForm};

    #[test]
    fn names_round_trip_and_unknown_names_list_the_choices() {
        for &kind in ClutterKind::ALL {
            assert_eq!(kind.name().parse::<ClutterKind>(), Ok(kind));
        }
        assert_eq!("sincos".parse::<PhaseForm>(), Ok(PhaseForm::Sincos));
        let err = "median".parse::<ClutterKind>().unwrap_err();
        assert_eq!(err.to_string(), "unknown clutter filter `median` (expected one of: none, mean, diff, centred)");
    }
}
