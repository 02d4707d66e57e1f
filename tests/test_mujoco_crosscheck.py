"""SPIN's kinematics and dynamics against MuJoCo loading the same URDF.

Bars (max abs error, SI units) and why they are what they are: every quantity compared is
O(1)–O(100) and both sides compute it in float64 through a few dozen operations per body,
so the rounding floor is ~1e-15 to 1e-13. MuJoCo stores each body inertia in its principal
frame (an eigendecomposition at compile time, relative error ~1e-16), which is why its own
agreement with Pinocchio is 1e-15 (M) to 1e-13 (ABA) on a Panda. The bars sit two to three
orders of magnitude above those floors and many orders below any modelling mistake (a wrong
axis, frame or inertia term shows at 1e-3 or more):

    FK 1e-12 · J 1e-12 · J̇q̇ 1e-10 · M 1e-12 · bias 1e-11 · q̈ 1e-10 · 2 s trajectory 1e-8 (q)
"""

import mujoco
import numpy as np
import pytest

import spin_sa
from conftest import random_states
from mujoco_model import MjRobot

STATES = 20
POINTS = [np.zeros(3), np.array([0.1, -0.05, 0.2]), np.array([-0.03, 0.08, -0.12])]


def load(urdf):
    robot = spin_sa.Robot.from_urdf(urdf)
    return robot, MjRobot(urdf, robot.joint_names)


def test_link_poses(urdf):
    robot, mj = load(urdf)
    worst = 0.0
    for q, _ in random_states(robot, STATES, seed=10):
        mj.set_state(q)
        for link in robot.link_names:
            worst = max(worst, np.abs(robot.link_pose(q, link) - mj.pose(link)).max())
    print(f"{urdf.stem}: FK max error {worst:.2e}")
    assert worst <= 1e-12


def test_jacobians_of_points(urdf):
    robot, mj = load(urdf)
    worst = 0.0
    for q, _ in random_states(robot, STATES, seed=11):
        mj.set_state(q)
        for link in robot.link_names:
            T = robot.link_pose(q, link)
            for p in POINTS:
                J = robot.jacobian(q, link, p)
                worst = max(worst, np.abs(J - mj.jacobian(link, T[:3, :3] @ p + T[:3, 3])).max())
    print(f"{urdf.stem}: J max error {worst:.2e}")
    assert worst <= 1e-12


def test_jacobian_dot_qdot(urdf):
    robot, mj = load(urdf)
    worst = 0.0
    for q, qd in random_states(robot, STATES, seed=12):
        mj.set_state(q, qd)
        for link in robot.link_names:
            T = robot.link_pose(q, link)
            for p in POINTS:
                ours = robot.jacobian_dot_qdot(q, qd, link, p)
                theirs = mj.jacobian_dot(link, T[:3, :3] @ p + T[:3, 3]) @ qd
                worst = max(worst, np.abs(ours - theirs).max())
    print(f"{urdf.stem}: J̇q̇ max error {worst:.2e}")
    assert worst <= 1e-10


def test_mass_matrix_bias_gravity_and_forward_dynamics(urdf):
    robot, mj = load(urdf)
    rng = np.random.default_rng(13)
    errors = dict(M=0.0, bias=0.0, gravity=0.0, qdd=0.0)
    for q, qd in random_states(robot, STATES, seed=14):
        # A torque that asks for accelerations of ±10 (rad/s² or m/s²): uniform random
        # torques would give q̈ ~ 1e4 on the light distal links (a 1e-3 kg·m² yaw plate),
        # where an absolute 1e-10 bar would test the last bit of float64, not the algorithm.
        tau = robot.bias_forces(q, qd) + robot.mass_matrix(q) @ rng.uniform(-10.0, 10.0, robot.dof)
        mj.set_state(q, qd, tau)
        errors["M"] = max(errors["M"], np.abs(robot.mass_matrix(q) - mj.mass_matrix()).max())
        errors["bias"] = max(errors["bias"], np.abs(robot.bias_forces(q, qd) - mj.to_spin(mj.data.qfrc_bias)).max())
        errors["qdd"] = max(errors["qdd"], np.abs(robot.forward_dynamics(q, qd, tau) - mj.to_spin(mj.data.qacc_smooth)).max())
        # Inverse dynamics closes the loop on MuJoCo's own acceleration.
        tau_back = robot.inverse_dynamics(q, qd, mj.to_spin(mj.data.qacc_smooth))
        assert np.abs(tau_back - tau).max() <= 1e-9
        mj.set_state(q)
        errors["gravity"] = max(errors["gravity"], np.abs(robot.gravity(q) - mj.to_spin(mj.data.qfrc_bias)).max())
    print(f"{urdf.stem}: " + ", ".join(f"{k} {v:.2e}" for k, v in errors.items()))
    assert errors["M"] <= 1e-12
    assert errors["bias"] <= 1e-11
    assert errors["gravity"] <= 1e-11
    assert errors["qdd"] <= 1e-10


def test_armature_enters_the_mass_matrix_and_both_dynamics_as_mujocos(urdf):
    # MuJoCo adds `dof_armature` to qM's diagonal (mj_crb) and so to qacc_smooth; SPIN's
    # `with_armature` to CRBA's diagonal, RNEA's a·q̈ and ABA's D. The same bars as without
    # it: armature of 0.01–0.1 kg·m² only makes M better conditioned.
    bare = spin_sa.Robot.from_urdf(urdf)
    rng = np.random.default_rng(15)
    armature = rng.uniform(0.01, 0.1, bare.dof)
    robot = bare.with_armature(armature)
    assert np.array_equal(robot.armature, armature) and not bare.armature.any()
    mj = MjRobot(urdf, robot.joint_names)
    mj.model.dof_armature[mj.perm] = armature
    errors = dict(M=0.0, qdd=0.0, tau=0.0)
    for q, qd in random_states(robot, STATES, seed=16):
        tau = robot.bias_forces(q, qd) + robot.mass_matrix(q) @ rng.uniform(-10.0, 10.0, robot.dof)
        mj.set_state(q, qd, tau)
        errors["M"] = max(errors["M"], np.abs(robot.mass_matrix(q) - mj.mass_matrix()).max())
        qacc = mj.to_spin(mj.data.qacc_smooth)
        errors["qdd"] = max(errors["qdd"], np.abs(robot.forward_dynamics(q, qd, tau) - qacc).max())
        errors["tau"] = max(errors["tau"], np.abs(robot.inverse_dynamics(q, qd, qacc) - tau).max())
        assert np.abs(robot.mass_matrix(q) - bare.mass_matrix(q) - np.diag(armature)).max() <= 1e-13
    print(f"{urdf.stem} with armature: " + ", ".join(f"{k} {v:.2e}" for k, v in errors.items()))
    assert errors["M"] <= 1e-12
    assert errors["qdd"] <= 1e-10
    assert errors["tau"] <= 1e-9


def test_armature_is_checked_and_pickles(urdf):
    import pickle

    bare = spin_sa.Robot.from_urdf(urdf)
    with pytest.raises(ValueError, match="a rotor inertia is ≥ 0"):
        bare.with_armature(np.full(bare.dof, -0.1))
    with pytest.raises(ValueError, match="length"):
        bare.with_armature(np.zeros(bare.dof + 1))
    robot = bare.with_armature(np.full(bare.dof, 0.05))
    copy = pickle.loads(pickle.dumps(robot))
    q = np.zeros(robot.dof)
    assert np.array_equal(copy.armature, robot.armature)
    assert np.array_equal(copy.mass_matrix(q), robot.mass_matrix(q))


def test_closed_loop_trajectory(urdf):
    """τ = g(q) + PD towards a smooth reference, 2 s at 1 kHz, semi-implicit Euler on both
    sides (MuJoCo's Euler integrator without damping is exactly that). Each engine computes
    its own gravity torque from its own state. The loop is stable and damped, so per-step
    rounding (~1e-15) grows at most linearly-ish with the step count: ≤ 1e-8 in q."""
    robot, mj = load(urdf)
    m, d = mj.model, mj.data
    m.opt.timestep = dt = 1e-3
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    rng = np.random.default_rng(15)
    q0, _ = next(random_states(robot, 1, seed=16))
    lo, hi = robot.position_limits
    amplitude = np.minimum(0.3, 0.25 * np.minimum(hi - lo, 2 * np.pi))
    phase = rng.uniform(0, 2 * np.pi, robot.dof)
    # Matrix gains K = ω² M(q0), D = 2ω M(q0): near q0 every mode has natural frequency
    # ω = 10 rad/s at ζ = 1, whatever the inertia ratios (diagonal gains on a Panda's light
    # wrist make M⁻¹D stiff enough to break the explicit damping limit dt·λ < 2).
    omega_n = 10.0
    inertia = robot.mass_matrix(q0)
    kp, kd = omega_n**2 * inertia, 2 * omega_n * inertia

    def reference(t):
        return q0 + amplitude * np.sin(np.pi * t + phase) - amplitude * np.sin(phase)

    q, qd = q0.copy(), np.zeros(robot.dof)
    mj.set_state(q0)
    gravity_data = mujoco.MjData(m)
    worst = 0.0
    for k in range(2000):
        t = k * dt
        tau = robot.gravity(q) + kp @ (reference(t) - q) - kd @ qd
        qdd = robot.forward_dynamics(q, qd, tau)
        qd = qd + dt * qdd
        q = q + dt * qd

        q_mj, qd_mj = mj.to_spin(d.qpos), mj.to_spin(d.qvel)
        gravity_data.qpos[:] = d.qpos
        gravity_data.qvel[:] = 0.0
        mujoco.mj_forward(m, gravity_data)
        tau_mj = mj.to_spin(gravity_data.qfrc_bias) + kp @ (reference(t) - q_mj) - kd @ qd_mj
        d.qfrc_applied[mj.perm] = tau_mj
        mujoco.mj_step(m, d)
        worst = max(worst, np.abs(q - mj.to_spin(d.qpos)).max())
    moved = np.abs(q - q0).max()
    print(f"{urdf.stem}: 2 s trajectory, max |Δq| {worst:.2e} (the arm moved {moved:.2f})")
    assert moved > 0.05, "the reference must actually move the robot"
    assert worst <= 1e-8


def test_singularity_measures_against_the_svd_of_mujocos_jacobian(urdf):
    """Manipulability and condition number of each link's Jacobian against numpy's SVD of
    MuJoCo's. SPIN takes the singular values as square roots of the eigenvalues of J Jᵀ, whose
    error is ~ε σ₁² absolute, so ~ε κ² relative on σ_r: the bar, 1e-9 relative, holds for
    κ ≤ 10³ (1e-10), and states past that are left out (none of the random ones here)."""
    robot, mj = load(urdf)
    worst = 0.0
    compared = 0
    for q, _ in random_states(robot, STATES, seed=13):
        mj.set_state(q)
        for link in robot.link_names:
            T = robot.link_pose(q, link)
            s = np.linalg.svd(mj.jacobian(link, T[:3, 3]), compute_uv=False)
            r = min(6, len(q))
            s = s[:r]
            w, kappa = robot.singularity(q, link)
            if s[0] == 0:
                continue  # the base: no joint moves it
            if s[-1] <= 1e-12 * s[0]:
                # A link moved in fewer than r directions (panda_link5: by five joints): a
                # singular Jacobian. Its lost eigenvalues of J Jᵀ are rounding, ~ε σ₁², so
                # SPIN's lost σ ≤ √ε σ₁ ≈ 1.5e-8 σ₁ each: κ ≥ ~10⁷, and w at most the kept
                # σ's product times 1e-7 σ₁ per lost direction.
                kept = s[s > 1e-12 * s[0]]
                bound = np.prod(kept) * (1e-7 * s[0]) ** (r - len(kept))
                assert w <= bound and kappa > 1e6, (link, w, bound, kappa)
                continue
            if s[-1] <= 1e-3 * s[0]:
                continue  # κ > 10³: past the bar's reach (none of the random states here)
            worst = max(worst, abs(w / np.prod(s) - 1), abs(kappa / (s[0] / s[-1]) - 1))
            compared += 1
    print(f"{urdf.stem}: singularity measures, {compared} link states moving in r = min(6, n) directions, max relative error {worst:.2e}")
    assert worst <= 1e-9
