//! The task judge where the backend simulates the objects: an object is picked when the
//! closed hand holds it (the backend's [`Grip`]) and it is [`LIFT_HEIGHT`] above where it
//! rested. Physics reports the facts; the session decides what they mean for the task.

use spin_sim::{Backend, Grip};

/// How high an object must be lifted off its rest to count as picked (m, issue 6).
pub const LIFT_HEIGHT: f64 = 0.05;

/// Whether target `target`'s object is held and lifted at least [`LIFT_HEIGHT`] above its
/// rest (never where the backend has no body for it).
pub fn lifted(backend: &dyn Backend, target: usize) -> bool {
    backend
        .grip(target)
        .is_some_and(|Grip { held, height, rest }| height >= rest + LIFT_HEIGHT && held)
}
