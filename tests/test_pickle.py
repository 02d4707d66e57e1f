"""Pickling the bridge's classes, so that they travel to worker processes (multiprocessing,
Ray): each copy is rebuilt from what the original was made of and behaves as it does.

Robot: from its URDF file, its URDF text or its scene. Scene: from its file (absolute path).
Policy: scene and parameter file, the copy as after reset(). Controller: its configuration
and the q of its last reset, the copy reset there. Sim: its construction and its whole state
(kinematic: q, q̇, t; dynamic and rapier: the recorded commands, replayed)."""

import copy
import multiprocessing
import pickle

import numpy as np
import pytest

import spin_sa
from conftest import REPO, random_states

SCENES = REPO / "scenes"
PANDA = REPO / "robots" / "panda.toml"


def roundtrip(x):
    return pickle.loads(pickle.dumps(x))


def assert_same_robot(a, b, seed=0):
    assert (a.name, a.dof, a.joint_names, a.link_names) == (b.name, b.dof, b.joint_names, b.link_names)
    assert np.array_equal(a.gravity_vector, b.gravity_vector)
    for q, qd in random_states(a, 5, seed):
        for link in a.link_names:
            assert np.array_equal(a.link_pose(q, link), b.link_pose(q, link))
            assert np.array_equal(a.jacobian(q, link, [0.01, 0.02, 0.03]), b.jacobian(q, link, [0.01, 0.02, 0.03]))
        assert np.array_equal(a.mass_matrix(q), b.mass_matrix(q))
        assert np.array_equal(a.bias_forces(q, qd), b.bias_forces(q, qd))


# --- Robot ---------------------------------------------------------------------------------


def test_a_robot_from_a_urdf_file_round_trips(urdf):
    robot = spin_sa.Robot.from_urdf(urdf)
    assert_same_robot(robot, roundtrip(robot))


def test_a_robot_from_urdf_text_carries_the_text(tmp_path):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text((REPO / "tests" / "urdf" / "chain_features.urdf").read_text())
    robot = spin_sa.Robot.from_urdf_string(urdf.read_text())
    data = pickle.dumps(robot)
    urdf.unlink()  # the text travels, not a path
    assert_same_robot(robot, pickle.loads(data))


def test_a_relative_path_is_carried_as_an_absolute_one(tmp_path, monkeypatch):
    monkeypatch.chdir(REPO)
    robot = spin_sa.Robot.from_urdf("robots/panda.urdf")
    scene = spin_sa.Scene.load("scenes/shelf-toy.toml")
    data = pickle.dumps((robot, scene))
    monkeypatch.chdir(tmp_path)
    robot2, scene2 = pickle.loads(data)
    assert_same_robot(robot, robot2)
    assert scene2.name == "shelf-toy"


def test_a_scene_robot_keeps_the_scene_gravity(tmp_path):
    # The base is tilted: the scene's robot has gravity in its base frame, which a robot
    # rebuilt from the URDF alone would not.
    scene_file = tmp_path / "tilted.toml"
    scene_file.write_text(
        f'name = "tilted"\nrobot = "{PANDA}"\n'
        "start = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.035, 0.035]\n\n"
        "[base]\nxyz = [0.0, 0.0, 0.0]\nrpy = [0.3, 0.0, 0.0]\n\n"
        '[[target]]\nname = "t"\nxyz = [0.5, 0.0, 0.4]\nrpy = [3.141592653589793, 0, 0]\n'
    )
    robot = spin_sa.Scene.load(scene_file).robot
    assert not np.allclose(robot.gravity_vector, [0.0, 0.0, -9.81])
    copy_ = roundtrip(robot)
    assert_same_robot(robot, copy_)
    q = np.zeros(robot.dof)
    assert np.array_equal(robot.gravity(q), copy_.gravity(q))


# --- Scene ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["toy", "l-toy", "toy-se2", "shelf-toy", "shelf-l", "clutter"])
def test_a_scene_round_trips(name):
    scene = spin_sa.Scene.load(SCENES / f"{name}.toml")
    other = roundtrip(scene)
    assert (other.name, other.targets, other.obstacles, other.tcp, other.true_target) == (
        scene.name,
        scene.targets,
        scene.obstacles,
        scene.tcp,
        scene.true_target,
    )
    assert np.array_equal(other.start, scene.start)
    for i in range(len(scene.targets)):
        assert np.array_equal(other.target_pose(i), scene.target_pose(i))
    robot = scene.robot
    states = [scene.start] + [q for q, _ in random_states(robot, 10, 1)]
    for q in states:
        assert other.nearest_contact(q) == scene.nearest_contact(q)
        assert other.sphere_distances(q, cutoff=0.1) == scene.sphere_distances(q, cutoff=0.1)
    assert_same_robot(robot, roundtrip(robot))


def test_a_scene_is_pickled_once_with_what_shares_it():
    scene = spin_sa.Scene.load(SCENES / "shelf-toy.toml")
    scene2, policy, sim = roundtrip((scene, spin_sa.Policy(scene), spin_sa.Sim(scene)))
    assert isinstance(policy, spin_sa.Policy) and isinstance(sim, spin_sa.Sim)
    assert scene2.name == "shelf-toy"


# --- Policy --------------------------------------------------------------------------------


def policy_inputs(scene, steps, seed):
    rng = np.random.default_rng(seed)
    n = scene.robot.dof
    for k in range(steps):
        q = scene.start + rng.normal(0.0, 0.02, n)
        qd = rng.normal(0.0, 0.1, n)
        twist = rng.normal(0.0, 0.05, 6)
        yield q, qd, twist, k


@pytest.mark.parametrize("params", [None, REPO / "params" / "spin.toml"])
def test_a_policy_steps_as_the_original_after_reset(params):
    scene = spin_sa.Scene.load(SCENES / "shelf-toy.toml")
    policy = spin_sa.Policy(scene, params)
    w = np.zeros(len(scene.targets))
    w[1] = 0.5
    for q, qd, twist, _ in policy_inputs(scene, 20, 2):  # mid-episode when pickled
        policy.step(q, qd, twist=twist, goal_weights=w, action_space="translation")
    other = roundtrip(policy)
    policy.reset()
    for q, qd, twist, k in policy_inputs(scene, 50, 3):
        args = dict(twist=twist if k % 7 else None, goal_weights=w, action_space="translation", grasp=k > 40)
        assert np.array_equal(policy.step(q, qd, **args), other.step(q, qd, **args))
        assert policy.report == other.report
        assert np.array_equal(policy.tcp_pose, other.tcp_pose)


# --- Controller ----------------------------------------------------------------------------


def operator(k):
    """A twist that turns round over the steps, and its deflection."""
    a = 0.01 * k
    return np.array([0.05 * np.cos(a), 0.05 * np.sin(a), -0.02, 0.0, 0.0, 0.1]), 0.5


def run_controller(ctl, sim, steps, t0=0.0, dt=1e-3):
    out = []
    for k in range(steps):
        twist, deflection = operator(k)
        qdd = ctl.step(t0 + k * dt, sim.q, sim.qd, twist=twist, deflection=deflection)
        sim.step(qdd)
        out.append(qdd)
    return np.array(out)


CONTROLLERS = [
    dict(method="B-SPIN"),
    dict(method="A-SPIN", action_space="se3", likelihood="javdani"),
    dict(method="ORACLE", true_target=2),
    dict(method="B-SPIN", likelihood="geodesic"),
]


@pytest.mark.parametrize("config", CONTROLLERS, ids=lambda c: "-".join(str(v) for v in c.values()))
def test_a_controller_steps_as_the_original_after_reset(config):
    scene = spin_sa.Scene.load(SCENES / "shelf-toy.toml")
    ctl = spin_sa.Controller(scene, **config)
    ctl.reset(scene.start)
    run_controller(ctl, spin_sa.Sim(scene, "kinematic"), 30)  # mid-episode when pickled
    other = roundtrip(ctl)
    q0 = scene.start + 0.01
    ctl.reset(q0)
    other.reset(q0)
    a = run_controller(ctl, spin_sa.Sim(scene, "kinematic"), 200)
    b = run_controller(other, spin_sa.Sim(scene, "kinematic"), 200)
    assert np.array_equal(a, b)
    assert np.array_equal(ctl.belief, other.belief)
    assert ctl.weights[0] == other.weights[0] and np.array_equal(ctl.weights[1], other.weights[1])


def test_a_controller_pickled_after_reset_is_reset_there():
    scene = spin_sa.Scene.load(SCENES / "shelf-toy.toml")
    ctl = spin_sa.Controller(scene, method="B-SPIN")
    never_reset = roundtrip(ctl)
    assert np.array_equal(never_reset.belief, ctl.belief)
    ctl.reset(scene.start)
    other = roundtrip(ctl)  # no reset() on the copy: it was reset at the same q
    a = run_controller(ctl, spin_sa.Sim(scene, "kinematic"), 100)
    b = run_controller(other, spin_sa.Sim(scene, "kinematic"), 100)
    assert np.array_equal(a, b) and np.array_equal(ctl.belief, other.belief)


# --- Sim -----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def drop_scene(tmp_path_factory):
    """A box dropped 4 cm onto a table next to the arm: the rapier state has a moving body."""
    scene_file = tmp_path_factory.mktemp("scenes") / "drop.toml"
    scene_file.write_text(
        f'name = "drop"\nrobot = "{PANDA}"\n'
        "start = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.035, 0.035]\n\n"
        '[[obstacle]]\nname = "table"\nshape = "halfspace"\nnormal = [0, 0, 1]\n\n'
        '[[target]]\nname = "box"\nxyz = [0.5, 0.3, 0.07]\nrpy = [3.141592653589793, 0, 0]\n'
        'object = { shape = "box", size = [0.05, 0.05, 0.1], xyz = [0, 0, -0.02] }\n'
        "object_mass = 0.3\nobject_friction = 0.8\n"
    )
    return spin_sa.Scene.load(scene_file)


def sim_state(sim):
    poses = {k: (p.copy(), r.copy()) for k, (p, r) in sim.object_poses().items()}
    return sim.q.copy(), sim.qd.copy(), sim.t, sim.grasp, poses, sim.lifted()


def assert_same_sim(a, b):
    qa, qda, ta, ga, pa, la = sim_state(a)
    qb, qdb, tb, gb, pb, lb = sim_state(b)
    assert np.array_equal(qa, qb) and np.array_equal(qda, qdb) and ta == tb
    assert ga == gb and la == lb and pa.keys() == pb.keys()
    for k in pa:
        assert np.array_equal(pa[k][0], pb[k][0]) and np.array_equal(pa[k][1], pb[k][1])


SIMS = [
    dict(backend="kinematic"),
    dict(backend="dynamic"),
    dict(backend="dynamic", dt=2e-3, inertia_scale=1.1, viscous_rate=0.5),
]


@pytest.mark.parametrize("config", SIMS, ids=lambda c: "-".join(str(v) for v in c.values()))
def test_a_sim_steps_on_as_the_original(config, drop_scene):
    """A kinematic or dynamic sim's state is q, q̇ and t: its copy steps on bit for bit."""
    scene = drop_scene
    sim = spin_sa.Sim(scene, **config)
    ctl = spin_sa.Controller(scene, method="PT", action_space="se3")
    ctl.reset(sim.q)
    run_controller(ctl, sim, 150)
    sim.set_grasp(True)
    run_controller(ctl, sim, 150, t0=0.15)
    assert sim.grasp and sim.t > 0.29
    other = roundtrip(sim)
    assert_same_sim(sim, other)
    assert other.dynamic == sim.dynamic
    again = roundtrip(other)
    rng = np.random.default_rng(4)
    for _ in range(300):
        qdd = rng.normal(0.0, 0.5, scene.robot.dof)
        for s in (sim, other, again):
            s.step(qdd)
    assert_same_sim(sim, other)
    assert_same_sim(sim, again)
    assert_same_sim(sim, copy.deepcopy(sim))


def test_a_rapier_sim_pickles_before_its_first_step_only(drop_scene):
    """A rapier sim's state is more than q, q̇ and t (the objects' bodies, the contacts, the
    hand's motors): pickled unstepped, the copy steps as the original; stepped, it refuses."""
    sim = spin_sa.Sim(drop_scene, backend="rapier")
    sim.set_grasp(True)
    other = roundtrip(sim)
    assert other.grasp
    for _ in range(200):
        for s in (sim, other):
            s.step(np.zeros(drop_scene.robot.dof))
    assert_same_sim(sim, other)
    assert sim.q[7] < 0.03  # the hand closed in both
    with pytest.raises(TypeError, match="before its first step only"):
        pickle.dumps(sim)


def test_a_malformed_sim_state_is_refused(drop_scene):
    sim = spin_sa.Sim(drop_scene, backend="dynamic")
    for _ in range(20):
        sim.step(np.full(drop_scene.robot.dof, 0.1))
    cls, args, state = sim.__reduce__()
    with pytest.raises(TypeError):
        cls(*args).__setstate__(42)
    short = dict(state, q=state["q"][:3])
    with pytest.raises(ValueError, match="joints for a robot of"):
        cls(*args).__setstate__(short)
    del state["t"]
    with pytest.raises(TypeError, match="Sim state has no 't'"):
        cls(*args).__setstate__(state)


# --- To a worker process -------------------------------------------------------------------


def worker(scene, controller, q):
    """In the worker: the scene's nearest contact at q and the controller's first q̈ there."""
    controller.reset(q)
    twist, deflection = operator(0)
    qdd = controller.step(0.0, q, np.zeros(len(q)), twist=twist, deflection=deflection)
    return scene.nearest_contact(q), qdd


def test_a_scene_and_a_controller_travel_to_a_spawned_worker():
    scene = spin_sa.Scene.load(SCENES / "clutter.toml")
    controller = spin_sa.Controller(scene, method="B-SPIN", action_space="se3")
    q = scene.start + 0.05
    expected = worker(scene, roundtrip(controller), q)
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        contact, qdd = pool.apply(worker, (scene, controller, q))
    assert contact == expected[0] and contact is not None
    assert np.array_equal(qdd, expected[1])
