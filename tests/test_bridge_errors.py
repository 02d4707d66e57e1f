"""The Python API refuses bad input with a clear exception and never crashes."""

import numpy as np
import pytest

import spin_sa
from conftest import REPO

PANDA = REPO / "robots" / "panda.urdf"


@pytest.fixture(scope="module")
def panda():
    return spin_sa.Robot.from_urdf(PANDA)


def test_wrong_lengths_name_the_argument(panda):
    with pytest.raises(ValueError, match=r"q has length 3 but robot 'panda' has 9"):
        panda.mass_matrix([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"qd has length 2"):
        panda.bias_forces(np.zeros(9), [1.0, 2.0])
    with pytest.raises(ValueError, match=r"point has length 2"):
        panda.jacobian(np.zeros(9), "panda_tcp", [0.0, 0.1])


def test_non_finite_values_are_refused(panda):
    q = np.zeros(9)
    q[4] = np.nan
    with pytest.raises(ValueError, match=r"q\[4\] is NaN"):
        panda.link_pose(q, "panda_tcp")
    tau = np.zeros(9)
    tau[0] = np.inf
    with pytest.raises(ValueError, match=r"tau\[0\] is inf"):
        panda.forward_dynamics(np.zeros(9), np.zeros(9), tau)


def test_unknown_link_lists_the_known_ones(panda):
    with pytest.raises(ValueError, match=r"unknown link 'gripper'.*panda_tcp"):
        panda.jacobian(np.zeros(9), "gripper")


def test_lists_and_integer_arrays_are_accepted(panda):
    J1 = panda.jacobian([0] * 9, "panda_tcp")
    J2 = panda.jacobian(np.zeros(9, dtype=np.int64), "panda_tcp", point=[0, 0, 0])
    assert J1.shape == (6, 9) and np.array_equal(J1, J2)


def test_urdf_errors_name_file_element_and_line(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text(PANDA.read_text().replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>', 1))
    with pytest.raises(spin_sa.UrdfError, match=r"bad\.urdf:\d+:\d+: joint 'panda_joint1' <axis>: the axis is zero"):
        spin_sa.Robot.from_urdf(bad)
    with pytest.raises(FileNotFoundError, match=r"missing\.urdf"):
        spin_sa.Robot.from_urdf(tmp_path / "missing.urdf")
    with pytest.raises(spin_sa.UrdfError, match=r"not a valid URDF"):
        spin_sa.Robot.from_urdf_string("<robot name='x'><link name='a'>")
    assert issubclass(spin_sa.UrdfError, ValueError)


def test_singular_mass_matrix_is_a_value_error():
    robot = spin_sa.Robot.from_urdf_string(
        """<robot name="r"><link name="b"/><link name="a"/>
        <joint name="j" type="revolute"><parent link="b"/><child link="a"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""
    )
    with pytest.raises(ValueError, match=r"joint 'j'.*singular"):
        robot.forward_dynamics([0.0], [0.0], [1.0])


def test_mimic_relation_is_exposed(panda):
    assert panda.mimic == {"panda_finger_joint2": ("panda_finger_joint1", 1.0, 0.0)}
