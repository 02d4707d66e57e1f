//! # spin-eval
//!
//! SPIN's evaluation: the grid of methods × scenes × operators × action spaces × seeds run in
//! parallel ([`eval`]), each finished row kept in a [`journal`] so a stopped evaluation
//! resumes, the report (`results.csv`, `summary.md`) and the [`figures`]. The plotting stack
//! lives here only.

pub mod eval;
pub mod figures;
pub mod journal;
pub mod report;
