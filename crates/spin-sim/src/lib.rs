//! # spin-sim
//!
//! The physics SPIN's sessions run on, behind one [`Backend`] trait: [`KinematicSim`]
//! integrates the commanded `q̈`; [`DynamicSim`] applies computed torque from the
//! controller's model to a rigid-body plant that may differ from it ([`Mismatch`]);
//! [`RapierSim`] makes the arm a rapier multibody among the scene's colliders, with the
//! targets' objects as bodies and a hand that grips. [`BackendKind`] is the one factory.
//! Episodes, operators and the task judge live above, in `spin-session`.

#![warn(missing_docs)]

mod backend;
mod dynamic;
mod kinematic;
mod rapier;

pub use backend::BackendKind;

pub use dynamic::{DynamicSim, Mismatch};
pub use kinematic::KinematicSim;
pub use rapier::RapierSim;

/// Why a simulation step failed.
#[derive(Clone, Debug, PartialEq)]
pub enum Fault {
    /// A joint position or velocity became NaN or infinite.
    NonFinite,
    /// The dynamics could not be evaluated (a singular mass matrix).
    Dynamics(String),
    /// The physics engine's state is not physical: bodies interpenetrate, or a body moves
    /// faster than anything in the scene can drive it (an exploding step).
    Physics(String),
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::NonFinite => write!(f, "the state became non-finite"),
            Fault::Dynamics(why) => write!(f, "dynamics failed: {why}"),
            Fault::Physics(why) => write!(f, "physics failed: {why}"),
        }
    }
}

/// `Ok` if every joint position and velocity is finite, else [`Fault::NonFinite`].
pub fn finite_state(q: &[f64], qd: &[f64]) -> Result<(), Fault> {
    if q.iter().chain(qd).all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Fault::NonFinite)
    }
}

/// The state every backend advances: joint positions and velocities, and the time.
#[derive(Clone, Debug, PartialEq)]
pub struct JointState {
    /// Joint positions.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// Simulated time (s).
    pub t: f64,
}

impl JointState {
    /// At rest at `q`, at time zero.
    pub fn at_rest(q: Vec<f64>) -> Self {
        JointState {
            qd: vec![0.0; q.len()],
            q,
            t: 0.0,
        }
    }

    /// Becomes `state`, if it is of as many joints.
    pub fn set(&mut self, state: &JointState) -> Result<(), String> {
        let n = self.q.len();
        if state.q.len() != n || state.qd.len() != n {
            return Err(format!(
                "a state of {} and {} joints for a robot of {n}",
                state.q.len(),
                state.qd.len()
            ));
        }
        self.clone_from(state);
        Ok(())
    }
}

/// A simulation backend: a joint state advanced by a commanded joint acceleration.
pub trait Backend {
    /// The joint state now.
    fn state(&self) -> &JointState;

    /// Puts the backend in `state` (same number of joints), where its state is all in it:
    /// the step after is then the step it took from there. A backend with more state than
    /// that (rapier: its objects, contacts, motors) refuses, saying why.
    fn restore(&mut self, _state: &JointState) -> Result<(), String> {
        Err(
            "this backend's state is more than q, q̇ and t (bodies, contacts, motors): it \
             cannot be set from them"
                .into(),
        )
    }
    /// Joint positions.
    fn q(&self) -> &[f64] {
        &self.state().q
    }
    /// Joint velocities.
    fn qd(&self) -> &[f64] {
        &self.state().qd
    }
    /// Simulated time (s).
    fn t(&self) -> f64 {
        self.state().t
    }
    /// Advances one step with the commanded `q̈`.
    fn step(&mut self, qdd: &[f64]) -> Result<(), Fault>;

    /// The objects this backend simulates as bodies, by target name, with their poses (base
    /// frame); none unless the backend has physics for them.
    fn object_poses(&self) -> Vec<(String, spin_model::spatial::Se3)> {
        Vec::new()
    }

    /// The grasp command: close the hand (`true`) or open it. A backend without a hand of its
    /// own ignores it: there the policy's hand leaf moves the fingers like any other joint.
    fn set_grasp(&mut self, _closed: bool) {}

    /// Whether target `target`'s object is a body here: then the task is to lift it (the
    /// session judges that from [`Backend::grip`]) instead of reaching the grasp pose.
    fn has_object(&self, _target: usize) -> bool {
        false
    }

    /// The physical facts about target `target`'s object a task judge needs: whether the
    /// closed hand holds it (pinches it: two of the hand's bodies touch it from opposite
    /// sides), the height of its body frame, and the height it rested at. `None` where the
    /// object is not a body here.
    fn grip(&self, _target: usize) -> Option<Grip> {
        None
    }

    /// Contact points now (base frame), for recordings; none without physics.
    fn contact_points(&self) -> Vec<[f64; 3]> {
        Vec::new()
    }
}

/// What a backend with physics says of an object in the hand ([`Backend::grip`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grip {
    /// The closed hand pinches it: two of the hand's bodies touch it from opposite sides.
    pub held: bool,
    /// The height of its body frame now (m, base frame).
    pub height: f64,
    /// The height it rested at before anything moved it (m).
    pub rest: f64,
}
