"""MuJoCo as the plant of SPIN's controller, from Python: closed loop, contacts off.

The controller (B-SPIN, belief and all) runs twice on the same operator input: once driving
SPIN's own `dynamic` backend (computed torque from the model, ABA plant, semi-implicit Euler),
once driving MuJoCo through the same computed torque (`qfrc_applied`, Euler integrator,
contacts, limits and the mimic equality off). The two plants' forward dynamics agree to
~1e-13 (test_mujoco_crosscheck); the controller's feedback is smooth, so over 2 s the
trajectories must agree to 1e-6 rad — the issue's bar, far above the ~1e-12 rounding
growth and far below any difference in the plants' physics (gravity or an inertia term
would show at 1e-3).
"""

import mujoco
import numpy as np

import spin_sa
from conftest import REPO
from mujoco_model import MjRobot

SCENE = REPO / "scenes" / "shelf-toy.toml"


def operator(t):
    """A person pushing the tool forward and down towards the objects, then sideways."""
    v = np.array([0.06, 0.0, -0.05, 0.0, 0.0, 0.0]) if t < 1.0 else np.array([0.0, 0.05, -0.02, 0.0, 0.0, 0.0])
    return v, np.linalg.norm(v[:3]) / 0.15


def test_spin_controller_on_mujoco_matches_the_dynamic_backend():
    scene = spin_sa.Scene.load(SCENE)
    robot = scene.robot
    urdf = REPO / "robots" / "panda.urdf"
    mj = MjRobot(urdf, robot.joint_names)
    m, d = mj.model, mj.data
    m.opt.timestep = dt = 1e-3
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    effort = np.array([87, 87, 87, 87, 12, 12, 12, 100, 100], dtype=float)

    rust_ctl = spin_sa.Controller(scene, method="B-SPIN")
    mj_ctl = spin_sa.Controller(scene, method="B-SPIN")
    sim = spin_sa.Sim(scene, backend="dynamic", dt=dt, inertia_scale=1.0, viscous_rate=0.0, coulomb_accel=0.0)
    rust_ctl.reset(sim.q)
    mj_ctl.reset(scene.start)
    mj.set_state(scene.start)

    worst = 0.0
    for k in range(2000):
        t = k * dt
        twist, deflection = operator(t)
        qdd = rust_ctl.step(t, sim.q, sim.qd, twist=twist, deflection=deflection)
        sim.step(qdd)

        q, qd = mj.to_spin(d.qpos), mj.to_spin(d.qvel)
        qdd_mj = mj_ctl.step(t, q, qd, twist=twist, deflection=deflection)
        tau = robot.mass_matrix(q) @ qdd_mj + robot.bias_forces(q, qd)
        d.qfrc_applied[mj.perm] = np.clip(tau, -effort, effort)
        mujoco.mj_step(m, d)
        worst = max(worst, np.abs(sim.q - mj.to_spin(d.qpos)).max())
    moved = np.abs(sim.q - scene.start).max()
    print(f"MuJoCo plant vs dynamic backend over 2 s: max |Δq| {worst:.2e} rad (the arm moved {moved:.2f} rad)")
    assert moved > 0.05
    assert worst <= 1e-6
    assert np.all(np.isfinite(rust_ctl.belief)) and abs(rust_ctl.belief.sum() - 1) < 1e-12


def test_controller_and_sim_refuse_bad_input():
    scene = spin_sa.Scene.load(SCENE)
    import pytest

    with pytest.raises(ValueError, match="valid methods"):
        spin_sa.Controller(scene, method="nope")
    with pytest.raises(ValueError, match="unknown backend 'bullet'.*rapier"):
        spin_sa.Sim(scene, backend="bullet")
    c = spin_sa.Controller(scene)
    with pytest.raises(ValueError, match="q has length 2"):
        c.step(0.0, [0, 0], [0, 0])
    s = spin_sa.Sim(scene, backend="kinematic")
    with pytest.raises(ValueError, match=r"qdd\[0\] is NaN"):
        s.step(np.full(9, np.nan))


def test_an_explicit_confirmation_is_evidence_for_e_spin_only():
    """E-SPIN's `select="confirm"` at rest: the target pointed at (along the tool's approach
    axis) gains S(1 − e^{−(t − t_press)/T}) nats over each other goal; B-SPIN ignores it."""
    scene = spin_sa.Scene.load(REPO / "scenes" / "clutter.toml")
    q0 = np.array(scene.start)
    qd = np.zeros_like(q0)
    beliefs = {}
    for method in ["E-SPIN", "B-SPIN"]:
        c = spin_sa.Controller(scene, method=method)
        c.reset(q0)
        c.step(0.0, q0, qd)
        c.step(0.01, q0, qd, select="confirm")
        for k in range(2, 60):
            c.step(0.01 * k, q0, qd)
        beliefs[method] = (c.belief, c.pointed_target, c.selection)
    b, pointed, selection = beliefs["E-SPIN"]
    assert pointed == 2 and selection == (2, 0.01)  # t3, straight below the tool
    goals = b[1:]
    others = np.delete(goals, 2)
    # 0.58 s of T = 0.3 s: 86 % of S = 5 nats given, less the sticky prediction's mixing.
    assert np.all(goals[2] / others > np.exp(3.0)), b
    assert abs(b[0] - 1 / 6) < 1e-12  # the press says which target, not who drives
    b, _, selection = beliefs["B-SPIN"]
    assert selection is None and np.allclose(b, 1 / 6, rtol=0, atol=1e-12)
    with __import__("pytest").raises(ValueError, match="expected 'confirm', 'cycle' or None"):
        spin_sa.Controller(scene, method="E-SPIN").step(0.0, q0, qd, select="that one")


def test_rapier_backend_against_mujoco_contact_free(tmp_path):
    """The rapier multibody under computed torque against MuJoCo under the same torques.

    Both are driven by the same open-loop q̈ command (a sinusoid per arm joint) through
    computed torque from SPIN's model (clipped to the same effort limits); contacts off in
    MuJoCo, and a scene with no obstacles for rapier. MuJoCo's Euler step equals SPIN's
    dynamic backend (test above, ~1e-16); rapier treats Coriolis and gyroscopic terms linearly implicitly, a first-order difference in Δt
    (the Rust test shows it halving with Δt): 1.3e-3 rad after 1 s at 1 kHz, so the bar is
    2e-3 rad; a wrong frame, axis or inertia would show at 1e-1.
    """
    free = tmp_path / "free.toml"
    free.write_text(
        f'name = "free"\nrobot = "{REPO / "robots" / "panda.toml"}"\n'
        "start = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.035, 0.035]\n\n"
        '[[target]]\nname = "t"\nxyz = [0.5, 0.0, 0.4]\nrpy = [3.141592653589793, 0, 0]\n'
    )
    panda = spin_sa.Scene.load(free)
    robot = panda.robot
    mj = MjRobot(REPO / "robots" / "panda.urdf", robot.joint_names)
    m, d = mj.model, mj.data
    m.opt.timestep = dt = 1e-3
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    effort = np.array([87, 87, 87, 87, 12, 12, 12, 100, 100], dtype=float)
    sim = spin_sa.Sim(panda, backend="rapier", dt=dt)
    mj.set_state(panda.start)
    n = robot.dof
    worst = 0.0
    for k in range(1000):
        t = k * dt
        qdd = np.array([2.0 * np.sin((1 + j) * 3.0 * t) * (0.01 if j >= 7 else 1.0) for j in range(n)])
        sim.step(qdd)
        q, qd = mj.to_spin(d.qpos), mj.to_spin(d.qvel)
        tau = robot.mass_matrix(q) @ qdd + robot.bias_forces(q, qd)
        d.qfrc_applied[mj.perm] = np.clip(tau, -effort, effort)
        mujoco.mj_step(m, d)
        worst = max(worst, np.abs(sim.q[:7] - mj.to_spin(d.qpos)[:7]).max())
    print(f"rapier vs MuJoCo, 1 s torque-driven, contacts off: max |Δq| {worst:.2e} rad")
    assert worst < 2e-3


def test_sim_dynamic_is_the_plant_the_cli_builds():
    """`Sim(scene, "dynamic")` is `spin-sa replay --backend dynamic`'s plant: 5 % heavier
    than the model, viscous friction at 0.2/s and Coulomb friction of 0.05 rad/s², each
    times the joint's inertia (one factory
    builds both); the mismatch arguments replace it, and are refused for other backends."""
    scene = spin_sa.Scene.load(SCENE)
    named = spin_sa.Sim(scene, backend="dynamic")
    spelled = spin_sa.Sim(scene, backend="dynamic", inertia_scale=1.05, viscous_rate=0.2, coulomb_accel=0.05)
    perfect = spin_sa.Sim(scene, backend="dynamic", inertia_scale=1.0, viscous_rate=0.0, coulomb_accel=0.0)
    n = scene.robot.dof
    for k in range(300):
        qdd = np.array([np.sin(0.01 * k * (1 + j)) for j in range(n)])
        for s in (named, spelled, perfect):
            s.step(qdd)
    assert np.array_equal(named.q, spelled.q) and np.array_equal(named.qd, spelled.qd)
    assert np.max(np.abs(named.q - perfect.q)) > 1e-6
    import pytest

    with pytest.raises(ValueError, match="dynamic plant"):
        spin_sa.Sim(scene, backend="kinematic", viscous_rate=0.5)
