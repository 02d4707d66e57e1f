//! The dynamic backend: computed torque from the controller's model, a plant integrated with
//! ABA (semi-implicit Euler, as MuJoCo's), torque limits from the URDF, and an optional model
//! mismatch so that it is not the kinematic backend in disguise.

use crate::{Backend, Fault, JointState};
use spin_model::{aba, bias_forces, crba, Robot, RobotData};

/// How the plant differs from the controller's model, relative to the robot's own masses and
/// limits, so that one mismatch means the same on a 1 kg desk arm as on an 18 kg Panda.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mismatch {
    /// Every plant link inertia is the model's times this (1 = no mismatch); the drives'
    /// armature is not scaled (it is the motor's, not the link's), so on a joint whose
    /// armature outweighs its link the mismatch in `M_jj` is that much smaller.
    pub inertia_scale: f64,
    /// Viscous joint friction as a rate (1/s): joint j's coefficient is this times the
    /// plant's joint-space inertia `M_jj` at the start posture (N·m·s/rad, N·s/m), so a
    /// joint moving alone loses velocity at this rate on every robot. (A fixed coefficient
    /// does not scale: 0.05 N·m·s/rad on a 2·10⁻⁵ kg·m² servo horn is a 0.4 ms decay, which
    /// 1 ms explicit steps cannot integrate.)
    pub viscous_rate: f64,
    /// Coulomb joint friction as a deceleration (rad/s², m/s²): joint j's force is this times
    /// `M_jj` at the start, smoothed by `tanh(q̇/0.01)`. (Not a fraction of the URDF's
    /// effort limit: those are often nominal, 10 N·m on a servo that needs 0.5.)
    pub coulomb_accel: f64,
}

impl Mismatch {
    /// Plant = model, no friction.
    pub const NONE: Mismatch = Mismatch {
        inertia_scale: 1.0,
        viscous_rate: 0.0,
        coulomb_accel: 0.0,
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
    /// Per joint: viscous coefficient and Coulomb force of [`Mismatch`].
    viscous: Vec<f64>,
    coulomb: Vec<f64>,
    state: JointState,
    tau: Vec<f64>,
    dt: f64,
}

impl DynamicSim {
    /// At rest at `q`; `model` is the controller's robot, the plant is it with `mismatch`
    /// (its friction coefficients read off the plant at `q`).
    pub fn new(model: &Robot, q: Vec<f64>, dt: f64, mismatch: Mismatch) -> Self {
        let plant = model.with_scaled_inertia(mismatch.inertia_scale);
        let mut plant_data = RobotData::new(&plant);
        let inertia = crba(&plant, &mut plant_data, &q).diagonal();
        let n = q.len();
        DynamicSim {
            model_data: RobotData::new(model),
            viscous: inertia.iter().map(|m| mismatch.viscous_rate * m).collect(),
            coulomb: inertia.iter().map(|m| mismatch.coulomb_accel * m).collect(),
            plant_data,
            model: model.clone(),
            plant,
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
            let friction = self.viscous[i] * self.state.qd[i]
                + self.coulomb[i] * (self.state.qd[i] / 0.01).tanh();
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::BackendKind;

    /// A desk-sized two-joint arm: 20 g links with inertias of 10⁻⁶…10⁻⁵ kg·m² and 1 N·m
    /// motors (an SO-101's scale: its gripper's `M_jj` is 2·10⁻⁵ kg·m²).
    const SMALL: &str = r#"<robot name="small">
      <link name="base"/>
      <link name="a"><inertial><origin xyz="0 0 0.05"/><mass value="0.02"/>
        <inertia ixx="1e-5" iyy="1e-5" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <link name="b"><inertial><origin xyz="0 0 0.01"/><mass value="0.005"/>
        <inertia ixx="2e-6" iyy="2e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
        <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="5"/></joint>
      <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
        <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="5"/></joint>
    </robot>"#;

    /// The CLI's `dynamic` mismatch on a desk arm: friction scaled to its own joint
    /// inertia, so 1 ms steps integrate it (a fixed 0.05 N·m·s/rad on the second joint,
    /// M₂₂ ≈ 3·10⁻⁶ kg·m², is a decay of 0.06 ms: semi-implicit Euler diverges in a few steps).
    #[test]
    fn the_named_mismatch_scales_with_the_robot() {
        let robot = Robot::from_urdf_str(SMALL).unwrap();
        let BackendKind::Dynamic(mismatch) = BackendKind::DYNAMIC else {
            unreachable!()
        };
        let mut sim = DynamicSim::new(&robot, vec![0.3, 0.0], 1e-3, mismatch);
        let mut data = RobotData::new(&sim.plant);
        let m = crba(&sim.plant, &mut data, &[0.3, 0.0]).diagonal();
        for j in 0..2 {
            assert_eq!(sim.viscous[j], mismatch.viscous_rate * m[j]);
            assert_eq!(sim.coulomb[j], mismatch.coulomb_accel * m[j]);
        }
        // Two seconds of tracking a sinusoid under PD feedback (as the controller closes the
        // loop, critically damped at 50 rad/s): the plant's disturbance — 4.8 % of the
        // gravity and inertial accelerations (gravity: 0.015 N·m on M₁₁ ≈ 1.2·10⁻⁴ kg·m²,
        // 126 rad/s²; the reference's ≤ 4.5 rad/s²) plus the friction (≲ 0.2·|q̇| + 0.05
        // rad/s², |q̇| ≤ 1.5 rad/s) — is ≲ 6.6 rad/s², over k_p = 2500/s² an error of
        // ≲ 2.6 mrad (measured: 2.1); asserted to twice that. A mismatch at
        // the Panda's scale (a fixed 0.05 N·m·s/rad on M₂₂ ≈ 3·10⁻⁶ kg·m²) diverges in a few
        // steps instead.
        let (kp, kd) = (2500.0, 100.0);
        let mut worst: f64 = 0.0;
        for k in 0..2000 {
            let t = k as f64 * 1e-3;
            let reference = |j: usize| {
                let w = 2.0 + j as f64;
                (
                    0.3 + 0.5 * (w * t).sin(),
                    0.5 * w * (w * t).cos(),
                    -0.5 * w * w * (w * t).sin(),
                )
            };
            let state = sim.state().clone();
            let qdd: Vec<f64> = (0..2)
                .map(|j| {
                    let (q, qd, qdd) = reference(j);
                    qdd + kp * (q - state.q[j]) + kd * (qd - state.qd[j])
                })
                .collect();
            sim.step(&qdd).expect("the small arm's plant steps");
            if t > 0.5 {
                worst = (0..2)
                    .map(|j| (sim.state().q[j] - reference(j).0).abs())
                    .fold(worst, f64::max);
            }
        }
        assert!(worst < 5.2e-3, "tracking error {worst} rad");
    }
}
