//! The motion policy of one robot in one scene: task maps of every leaf, pulled back and
//! resolved into a joint acceleration (the RMPflow tree with one level of leaves).
//!
//! One [`Policy::step`] reads as a pipeline (MuJoCo-style stages, each a method in one of
//! the modules below): kinematics → spheres → collision leaves → self-collision leaves →
//! joint-space leaves (together the *base* RMP, [`Policy::prepare`]) → operator leaf → goal
//! leaves → resolve ([`Policy::finish`]). Goal predictions ([`Policy::predict_goal`]) reuse
//! the base RMP: the state is evaluated once per step, each hypothesis adds only its own
//! leaves and a resolve. It allocates nothing: every buffer is in [`PolicyData`], made once
//! by [`PolicyData::new`].
//!
//! The code follows that pipeline: [`input`] is what a step is told, [`model`] the immutable
//! policy built from the scene, [`data`] the workspace a step writes, [`step`] the pipeline
//! itself, whose stages are [`kinematics`], [`collision`], [`joint`] and [`task`], and
//! [`report`] what a step tells back (its report and its stage laps).

mod collision;
mod data;
mod input;
mod joint;
mod kinematics;
mod model;
mod report;
mod step;
mod task;

pub use data::PolicyData;
pub use input::{ActionSpace, LeafWeights, StepInput};
pub use model::Policy;
pub use report::{NoClock, Stage, StageClock, StepReport};
