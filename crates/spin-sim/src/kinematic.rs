//! The kinematic backend: integrate the commanded joint acceleration.

use crate::{Backend, Fault};

/// Joint state integrated from `q̈` by semi-implicit Euler (as MuJoCo's Euler integrator):
/// `q̇ ← q̇ + Δt q̈`, then `q ← q + Δt q̇`.
#[derive(Clone, Debug, PartialEq)]
pub struct KinematicSim {
    /// Joint positions.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// Time step (s); 1 ms by default.
    pub dt: f64,
    /// Simulated time (s).
    pub t: f64,
}

impl KinematicSim {
    /// At rest at `q`, with step `dt`.
    pub fn new(q: Vec<f64>, dt: f64) -> Self {
        let n = q.len();
        KinematicSim {
            q,
            qd: vec![0.0; n],
            dt,
            t: 0.0,
        }
    }

    /// One step with joint acceleration `qdd` (no fault checks: see [`Backend::step`]).
    pub fn step(&mut self, qdd: &[f64]) {
        assert_eq!(qdd.len(), self.q.len(), "q̈ has the wrong length");
        for ((q, qd), a) in self.q.iter_mut().zip(self.qd.iter_mut()).zip(qdd) {
            *qd += self.dt * a;
            *q += self.dt * *qd;
        }
        self.t += self.dt;
    }
}

impl Backend for KinematicSim {
    fn q(&self) -> &[f64] {
        &self.q
    }
    fn qd(&self) -> &[f64] {
        &self.qd
    }
    fn t(&self) -> f64 {
        self.t
    }
    fn step(&mut self, qdd: &[f64]) -> Result<(), Fault> {
        KinematicSim::step(self, qdd);
        crate::finite_state(&self.q, &self.qd)
    }
}
