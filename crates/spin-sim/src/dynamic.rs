//! The dynamic backend: computed torque from the controller's model, a plant integrated with
//! ABA (semi-implicit Euler, as MuJoCo's), torque limits from the URDF, and an optional model
//! mismatch so that it is not the kinematic backend in disguise.

use crate::{Backend, Fault, JointState};
use spin_model::{aba, bias_forces, crba, Robot, RobotData};

/// How the plant differs from the controller's model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mismatch {
    /// Every plant link inertia is the model's times this (1 = no mismatch).
    pub inertia_scale: f64,
    /// Viscous joint friction of the plant, N·m·s/rad (N·s/m), on every joint.
    pub viscous: f64,
    /// Coulomb joint friction of the plant, N·m (N), smoothed by `tanh(q̇/0.01)`.
    pub coulomb: f64,
}

impl Mismatch {
    /// Plant = model, no friction.
    pub const NONE: Mismatch = Mismatch {
        inertia_scale: 1.0,
        viscous: 0.0,
        coulomb: 0.0,
    };
}

/// Computed torque from the controller's model, clipped to the URDF effort limits:
/// `τ = clip(M̂(q) q̈* + ĥ(q, q̇), ±τ_max)`, into `tau`.
pub(crate) fn computed_torque(
    model: &Robot,
    data: &mut RobotData,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    tau: &mut [f64],
) {
    let m = crba(model, data, q);
    let n = q.len();
    for i in 0..n {
        tau[i] = (0..n).map(|j| m[(i, j)] * qdd[j]).sum();
    }
    let h = bias_forces(model, data, q, qd);
    for (i, joint) in model.joints().iter().enumerate() {
        let limit = joint.limits.effort;
        tau[i] = (tau[i] + h[i]).clamp(-limit, limit);
    }
}

/// Computed-torque control of a rigid-body plant.
#[derive(Clone, Debug)]
pub struct DynamicSim {
    model: Robot,
    model_data: RobotData,
    plant: Robot,
    plant_data: RobotData,
    mismatch: Mismatch,
    state: JointState,
    tau: Vec<f64>,
    dt: f64,
}

impl DynamicSim {
    /// At rest at `q`; `model` is the controller's robot, the plant is it with `mismatch`.
    pub fn new(model: &Robot, q: Vec<f64>, dt: f64, mismatch: Mismatch) -> Self {
        let plant = model.with_scaled_inertia(mismatch.inertia_scale);
        let n = q.len();
        DynamicSim {
            model_data: RobotData::new(model),
            plant_data: RobotData::new(&plant),
            model: model.clone(),
            plant,
            mismatch,
            state: JointState::at_rest(q),
            tau: vec![0.0; n],
            dt,
        }
    }

    /// The last applied joint torques (after the effort limits).
    pub fn torque(&self) -> &[f64] {
        &self.tau
    }
}

impl Backend for DynamicSim {
    fn state(&self) -> &JointState {
        &self.state
    }
    fn restore(&mut self, state: &JointState) -> Result<(), String> {
        self.state.set(state)
    }

    /// `τ = clip(M̂(q) q̈* + ĥ(q, q̇), ±τ_max)` from the model; the plant's
    /// `q̈ = ABA(q, q̇, τ − τ_friction)`; then `q̇ ← q̇ + Δt q̈`, `q ← q + Δt q̇`.
    fn step(&mut self, qdd: &[f64]) -> Result<(), Fault> {
        computed_torque(
            &self.model,
            &mut self.model_data,
            &self.state.q,
            &self.state.qd,
            qdd,
            &mut self.tau,
        );
        for i in 0..self.state.q.len() {
            let friction = self.mismatch.viscous * self.state.qd[i]
                + self.mismatch.coulomb * (self.state.qd[i] / 0.01).tanh();
            self.tau[i] -= friction;
        }
        let acc = aba(
            &self.plant,
            &mut self.plant_data,
            &self.state.q,
            &self.state.qd,
            &self.tau,
        )
        .map_err(|e| Fault::Dynamics(e.to_string()))?;
        for i in 0..self.state.q.len() {
            self.state.qd[i] += self.dt * acc[i];
            self.state.q[i] += self.dt * self.state.qd[i];
        }
        self.state.t += self.dt;
        crate::finite_state(&self.state.q, &self.state.qd)
    }
}
