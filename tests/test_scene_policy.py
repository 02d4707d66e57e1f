"""The Python API of scenes and motion policies: loading, distance queries, one policy step,
a closed loop in Python, and clear errors on bad input."""

import numpy as np
import pytest

import spin_sa
from conftest import REPO

SCENES = REPO / "scenes"


def test_every_bundled_scene_loads():
    for name in ["toy", "l-toy", "shelf-toy", "shelf-l", "clutter"]:
        s = spin_sa.Scene.load(SCENES / f"{name}.toml")
        assert s.name == name and len(s.targets) >= 3
        assert s.start.shape == (s.robot.dof,)


def test_distances_agree_with_the_nearest_contact():
    s = spin_sa.Scene.load(SCENES / "clutter.toml")
    pairs = s.sphere_distances(s.start)
    nearest = min(d for _, _, d, _, _ in pairs)
    # nearest_contact also looks at self-collision pairs: it can only be nearer.
    assert s.nearest_contact(s.start)[0] <= nearest + 1e-15
    for _, _, d, normal, witness in pairs:
        assert np.isclose(np.linalg.norm(normal), 1.0, atol=1e-12)
    close = s.sphere_distances(s.start, cutoff=0.05)
    assert all(d <= 0.05 for _, _, d, _, _ in close) and len(close) < len(pairs)


def test_policy_reaches_the_true_target_in_a_python_loop():
    s = spin_sa.Scene.load(SCENES / "shelf-toy.toml")
    p = spin_sa.Policy(s)
    q, qd = s.start.copy(), np.zeros(s.robot.dof)
    w = np.zeros(len(s.targets))
    w[s.true_target] = 1.0
    for _ in range(4000):  # 4 s at 1 kHz, semi-implicit Euler
        qdd = p.step(q, qd, operator_weight=0.0, goal_weights=w, active_target=s.true_target)
        qd += 1e-3 * qdd
        q += 1e-3 * qd
    goal = s.target_pose(s.true_target)
    assert np.linalg.norm(p.tcp_pose[:3, 3] - goal[:3, 3]) < 2e-3
    assert p.report["min_clearance"] > 0 and p.report["clipped"] == 0.0
    assert p.report["speed_limited"] == 0.0


def test_a_joint_past_its_speed_limit_is_braked_and_the_report_says_so(tmp_path):
    s = spin_sa.Scene.load(SCENES / "shelf-toy.toml")
    q, qd = s.start.copy(), np.zeros(s.robot.dof)
    qd[0] = 3.0  # past panda_joint1's 2.175 rad/s: back within it takes -825 rad/s² over 1 ms
    # The bundled bound (100 rad/s²) brakes it at the bound; the velocity cap already asks
    # for that much, so the clamp changes nothing.
    p = spin_sa.Policy(s)
    qdd = p.step(q, qd, dt=1e-3)
    assert qdd[0] == -100.0 and p.report["speed_limited"] == 0.0
    # With a bound far above it, the clamp brakes the joint exactly onto its limit.
    text = (REPO / "params" / "spin.toml").read_text()
    assert "max_joint_acceleration = 100.0" in text
    loose = tmp_path / "loose.toml"
    loose.write_text(text.replace("max_joint_acceleration = 100.0", "max_joint_acceleration = 1e6"))
    p = spin_sa.Policy(s, loose)
    qdd = p.step(q, qd, dt=1e-3)
    assert p.report["speed_limited"] == 1.0
    assert abs(qd[0] + 1e-3 * qdd[0] - 2.175) < 1e-12
    # Within the limits nothing needs it.
    p.step(q, np.zeros(s.robot.dof), dt=1e-3)
    assert p.report["speed_limited"] == 0.0


def test_zero_twist_holds_and_bad_arguments_are_value_errors():
    s = spin_sa.Scene.load(SCENES / "shelf-toy.toml")
    p = spin_sa.Policy(s)
    q, qd = s.start.copy(), np.zeros(s.robot.dof)
    qdd = p.step(q, qd, twist=np.zeros(6))
    # At rest at home with zero input only weak pushes remain: the table 18 mm under link 1's
    # spheres on the arm joints (mrad/s²); on the fingers, open 1 mm inside their 4 cm stop,
    # the limit barrier (0.55 m/s² inwards), which the hand leaf (kv·kp = 1000 s⁻² per metre
    # off its open value) balances 0.55 mm further in — under 1 m/s².
    assert np.all(np.isfinite(qdd)) and np.abs(qdd[:7]).max() < 0.01 and np.abs(qdd[7:]).max() < 1.0
    with pytest.raises(ValueError, match="twist has length 3"):
        p.step(q, qd, twist=[0, 0, 0])
    with pytest.raises(ValueError, match="goal_weights has length 2 but the scene has 5"):
        p.step(q, qd, goal_weights=[1, 0])
    with pytest.raises(ValueError, match="unknown action space 'joint'; valid action spaces: translation, se3"):
        p.step(q, qd, action_space="joint")
    with pytest.raises(ValueError, match=r"q\[0\] is NaN"):
        p.step(np.full(s.robot.dof, np.nan), qd)
    with pytest.raises(ValueError, match="active_target"):
        p.step(q, qd, active_target=9)


def test_scene_errors_name_the_place(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(f'robot = "{REPO / "robots" / "planar-r2.toml"}"\nname = "x"\nstart = [0.0, 5.0]\n')
    with pytest.raises(spin_sa.SceneError, match=r"bad\.toml:3:9: start: joint 'y' = 5 is outside its limits"):
        spin_sa.Scene.load(bad)
    with pytest.raises(FileNotFoundError):
        spin_sa.Scene.load(tmp_path / "missing.toml")
    assert issubclass(spin_sa.SceneError, ValueError)
