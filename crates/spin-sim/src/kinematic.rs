//! The kinematic backend: integrate the commanded joint acceleration.

use crate::{Backend, Fault, JointState};

/// Joint state integrated from `q̈` by semi-implicit Euler (as MuJoCo's Euler integrator):
/// `q̇ ← q̇ + Δt q̈`, then `q ← q + Δt q̇`.
///
/// It dereferences to its [`JointState`]: `sim.q`, `sim.qd` and `sim.t` are the state's.
#[derive(Clone, Debug, PartialEq)]
pub struct KinematicSim {
    /// Joint positions, velocities and simulated time.
    pub state: JointState,
    /// Time step (s); 1 ms by default.
    pub dt: f64,
}

impl KinematicSim {
    /// At rest at `q`, with step `dt`.
    pub fn new(q: Vec<f64>, dt: f64) -> Self {
        KinematicSim {
            state: JointState::at_rest(q),
            dt,
        }
    }

    /// One step with joint acceleration `qdd` (no fault checks: see [`Backend::step`]).
    pub fn step(&mut self, qdd: &[f64]) {
        let s = &mut self.state;
        assert_eq!(qdd.len(), s.q.len(), "q̈ has the wrong length");
        for ((q, qd), a) in s.q.iter_mut().zip(s.qd.iter_mut()).zip(qdd) {
            *qd += self.dt * a;
            *q += self.dt * *qd;
        }
        s.t += self.dt;
    }
}

impl Backend for KinematicSim {
    fn state(&self) -> &JointState {
        &self.state
    }
    fn restore(&mut self, state: &JointState) -> Result<(), String> {
        self.state.set(state)
    }
    fn step(&mut self, qdd: &[f64]) -> Result<(), Fault> {
        KinematicSim::step(self, qdd);
        crate::finite_state(&self.state.q, &self.state.qd)
    }
}
