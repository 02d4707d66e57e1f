"""Shared fixtures of the Python test suite: the robots every cross-check runs on."""

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parent.parent
URDFS = sorted((REPO / "robots").glob("*.urdf")) + sorted((REPO / "tests" / "urdf").glob("*.urdf"))


@pytest.fixture(params=URDFS, ids=lambda p: p.stem)
def urdf(request) -> Path:
    return request.param


def random_states(robot, count: int, seed: int):
    """q uniform within the joint limits (continuous joints: ±π), q̇ uniform in ±2."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.position_limits
    lo = np.maximum(lo, -np.pi)
    hi = np.minimum(hi, np.pi)
    for _ in range(count):
        yield rng.uniform(lo, hi), rng.uniform(-2.0, 2.0, robot.dof)
