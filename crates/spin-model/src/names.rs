//! Names of the choices that files and command lines spell out (methods, likelihoods,
//! action spaces, backends): one way to read them and one error.
//!
//! A choice is an enum deriving `strum`'s `EnumString` (the parser, case-insensitive),
//! `IntoStaticStr` (its name) and `VariantNames`/`VariantArray` (every name, every value);
//! [`Named`] adds what a value is called in messages, and [`parse`] turns strum's bare
//! "variant not found" into an error that names the kind, the text and the valid names.
//!
//! ```
//! use spin_model::names::{self, Named};
//! #[derive(Clone, Copy, Debug, PartialEq, strum::EnumString, strum::IntoStaticStr,
//!          strum::VariantNames, strum::VariantArray)]
//! #[strum(ascii_case_insensitive)]
//! enum Colour { #[strum(serialize = "red")] Red, #[strum(serialize = "blue")] Blue }
//! impl Named for Colour { const WHAT: &'static str = "colour"; }
//!
//! assert_eq!(names::parse::<Colour>("RED"), Ok(Colour::Red));
//! assert_eq!(Colour::Blue.name(), "blue");
//! assert_eq!(
//!     names::parse::<Colour>("green").unwrap_err().to_string(),
//!     "unknown colour 'green'; valid colours: red, blue"
//! );
//! ```

use std::str::FromStr;

/// A choice spelled by name; see the [module](self).
pub trait Named:
    Copy + FromStr + Into<&'static str> + strum::VariantNames + strum::VariantArray + 'static
{
    /// What a value is, for messages: "method", "backend".
    const WHAT: &'static str;

    /// The name files and command lines use (the first of its spellings).
    fn name(self) -> &'static str {
        self.into()
    }
}

/// A name that is none of a choice's.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} '{text}'; valid {what}s: {}", valid.join(", "))]
pub struct UnknownName {
    /// What was being named ("method").
    pub what: &'static str,
    /// The text given.
    pub text: String,
    /// Every valid name, in the choice's order.
    pub valid: &'static [&'static str],
}

/// Reads a `T` from its name, case-insensitively; the error lists the valid names.
pub fn parse<T: Named>(text: &str) -> Result<T, UnknownName> {
    T::from_str(text).map_err(|_| UnknownName {
        what: T::WHAT,
        text: text.to_owned(),
        valid: <T as strum::VariantNames>::VARIANTS,
    })
}
