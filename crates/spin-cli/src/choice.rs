//! clap value parsers for the named choices (methods, likelihoods, action spaces, backends):
//! `--help` lists the valid names, a wrong one is refused by clap before anything runs, and
//! the names are read by the libraries' own parsers ([`spin_model::names`]), so the command
//! line, log metadata and the Python module accept the same spellings.

use clap::builder::{PossibleValue, TypedValueParser};
use clap::error::ErrorKind;
use spin_assist::{Likelihood, Method};
use spin_model::names::UnknownName;
use spin_rmp::ActionSpace;
use spin_sim::BackendKind;
use std::ffi::OsStr;
use std::marker::PhantomData;

/// A value spelled by one of a fixed set of names.
pub trait Choice: Sized + Clone + Send + Sync + 'static {
    /// Every name, in the order `--help` lists them.
    const NAMES: &'static [&'static str];
    /// The value of a name (case-insensitive).
    fn parse(text: &str) -> Result<Self, UnknownName>;
}

impl Choice for Method {
    const NAMES: &'static [&'static str] = <Method as strum::VariantNames>::VARIANTS;
    fn parse(text: &str) -> Result<Self, UnknownName> {
        Method::parse(text)
    }
}

impl Choice for Likelihood {
    const NAMES: &'static [&'static str] = <Likelihood as strum::VariantNames>::VARIANTS;
    fn parse(text: &str) -> Result<Self, UnknownName> {
        Likelihood::parse(text)
    }
}

impl Choice for ActionSpace {
    const NAMES: &'static [&'static str] = <ActionSpace as strum::VariantNames>::VARIANTS;
    fn parse(text: &str) -> Result<Self, UnknownName> {
        ActionSpace::parse(text)
    }
}

impl Choice for BackendKind {
    const NAMES: &'static [&'static str] = BackendKind::NAMES;
    fn parse(text: &str) -> Result<Self, UnknownName> {
        BackendKind::parse(text)
    }
}

/// The parser of a [`Choice`], or of a choice or a keyword (`all`, `native`) read as `None`.
#[derive(Clone)]
pub struct Names<T, V> {
    keyword: Option<&'static str>,
    of: PhantomData<fn() -> (T, V)>,
}

/// Parses one of `T`'s names.
pub fn one<T: Choice>() -> Names<T, T> {
    Names {
        keyword: None,
        of: PhantomData,
    }
}

/// Parses one of `T`'s names, or `keyword` as `None`.
pub fn or<T: Choice>(keyword: &'static str) -> Names<T, Option<T>> {
    Names {
        keyword: Some(keyword),
        of: PhantomData,
    }
}

impl<T: Choice, V: Clone + Send + Sync + 'static> Names<T, V> {
    fn read(
        &self,
        cmd: &clap::Command,
        value: &OsStr,
        wrap: fn(T) -> V,
        keyword: fn() -> V,
    ) -> Result<V, clap::Error> {
        let text = value.to_str().unwrap_or_default();
        if self.keyword.is_some_and(|k| k.eq_ignore_ascii_case(text)) {
            return Ok(keyword());
        }
        T::parse(text).map(wrap).map_err(|e| {
            let e = match self.keyword {
                Some(k) => format!("{e}, or {k}"),
                None => e.to_string(),
            };
            clap::Error::raw(ErrorKind::InvalidValue, format!("{e}\n")).with_cmd(cmd)
        })
    }

    fn listed(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(
            T::NAMES
                .iter()
                .chain(self.keyword.as_slice())
                .map(|n| PossibleValue::new(*n)),
        ))
    }
}

impl<T: Choice> TypedValueParser for Names<T, T> {
    type Value = T;
    fn parse_ref(
        &self,
        cmd: &clap::Command,
        _: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<T, clap::Error> {
        self.read(cmd, value, |t| t, || unreachable!("no keyword"))
    }
    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        self.listed()
    }
}

impl<T: Choice> TypedValueParser for Names<T, Option<T>> {
    type Value = Option<T>;
    fn parse_ref(
        &self,
        cmd: &clap::Command,
        _: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<Option<T>, clap::Error> {
        self.read(cmd, value, Some, || None)
    }
    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        self.listed()
    }
}

/// The values of a list that may hold the keyword (read as `None`): every value of `all`
/// where the keyword is there, else the list's own.
pub fn expand<T: Copy>(list: &[Option<T>], all: &[T]) -> Vec<T> {
    if list.iter().any(Option::is_none) {
        all.to_vec()
    } else {
        list.iter().flatten().copied().collect()
    }
}
