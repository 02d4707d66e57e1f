//! # spin-eval
//!
//! SPIN's evaluation: what a grid runs ([`plan`]: every episode in one global order, each
//! as a plain spec any process can run), the grid of methods × scenes × operators × action
//! spaces × seeds run in parallel ([`eval`]), each finished row kept in a [`journal`] so a
//! stopped evaluation resumes, [`shard`]s of a grid and their merge, the report
//! (`results.csv`, `summary.md`) and the [`figures`]; and user [`study`] designs and their
//! analysis with the [`stats`] of within-subjects tests. The plotting stack lives here only.
//!
//! ```
//! use spin_assist::{Likelihood, Method};
//! use spin_eval::eval::{run, Grid};
//! use spin_rmp::ActionSpace;
//! use spin_session::{episode::EpisodeConfig, operators::profile, Params};
//!
//! let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/toy.toml");
//! let scenes = [spin_scene::Scene::load(std::path::Path::new(path)).unwrap()];
//! let params = Params::load(None).unwrap(); // the bundled params/spin.toml
//! let grid = Grid {
//!     scenes: &scenes,
//!     methods: &[Method::Pt, Method::BSpin],
//!     operators: &[profile("direct").unwrap()],
//!     action_spaces: &[Some(ActionSpace::Translation)],
//!     likelihoods: &[Likelihood::Myopic],
//!     seeds: 1,
//!     backend: spin_sim::BackendKind::Kinematic,
//!     episode: EpisodeConfig::default(),
//!     params: &params,
//!     mapping: spin_session::spec::default_mapping(), // the `spin` preset
//!     setting: "",
//!     belief_traces: false,
//! };
//! let rows = run(&grid, &|| {});
//! assert_eq!(rows.len(), 2); // one episode per method
//! let csv = spin_eval::report::csv(&rows); // results.csv
//! assert!(csv.starts_with("setting,scene,method,"));
//! ```

#![warn(missing_docs)]

pub mod eval;
pub mod figures;
pub mod journal;
pub mod plan;
pub mod report;
pub mod shard;
pub mod stats;
pub mod study;
