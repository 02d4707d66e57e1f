"""Rerun recordings: the .rrd file `spin-sa` writes is valid and holds the expected entities.

Needs `spin-sa` built with the `rerun` feature (scripts/test builds it and sets SPIN_RERUN_BIN)
and the Rerun SDK's command line (`rerun rrd verify`, `rerun rrd print`, from rerun-sdk in
tests/requirements.txt).
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO


def rerun_cli() -> list:
    exe = Path(sys.executable).with_name("rerun")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("rerun")
    if found is None:
        pytest.fail("the rerun command line is missing: pip install rerun-sdk==0.36.3")
    return [found]


@pytest.fixture(scope="module", autouse=True)
def no_analytics():
    # The Rerun CLI asks to send usage data; this machine has no network for it anyway.
    subprocess.run(rerun_cli() + ["analytics", "disable"], capture_output=True)


@pytest.fixture(scope="module")
def spin_with_rerun() -> str:
    exe = os.environ.get("SPIN_RERUN_BIN")
    if not exe or not Path(exe).exists():
        pytest.fail(
            "set SPIN_RERUN_BIN to a spin-sa built with `cargo build --release -p spin-cli "
            "--features rerun` (scripts/test does)"
        )
    return exe


def test_demo_recording_is_valid_and_has_the_entities(spin_with_rerun, tmp_path):
    rrd = tmp_path / "demo.rrd"
    out = subprocess.run(
        [
            spin_with_rerun, "demo", "--scene", str(REPO / "scenes" / "shelf-toy.toml"),
            "--backend", "kinematic", "--out", str(tmp_path), "--rerun", str(rrd),
        ],
        capture_output=True, text=True, check=True,
    ).stdout
    assert "Rerun recording:" in out
    assert rrd.stat().st_size > 10_000
    subprocess.run(rerun_cli() + ["rrd", "verify", str(rrd)], check=True, capture_output=True)
    printed = subprocess.run(
        rerun_cli() + ["rrd", "print", str(rrd)],
        check=True, capture_output=True, text=True,
    )
    text = printed.stdout + printed.stderr
    for entity in [
        "/world/robot/panda_link3",
        "/world/robot/panda_hand",
        "/world/obstacles/table",
        "/world/targets/a",
        "/plots/weights/a",
        "/world/tool/trace",
        "/world/tool/operator_twist",
        "/world/tool/executed_twist",
        "/plots/belief/user",
        "/plots/w_c",
        "/plots/weights/operator",
    ]:
        assert entity in text, f"{entity} missing from the recording"


def test_replay_writes_one_recording_per_replay(spin_with_rerun, tmp_path):
    subprocess.run(
        [
            spin_with_rerun, "replay", str(REPO / "tests" / "logs" / "toy-planner.csv"),
            "--method", "B-SPIN,PT", "--out", str(tmp_path), "--rerun",
        ],
        capture_output=True, text=True, check=True,
    )
    recordings = sorted(tmp_path.glob("*.rrd"))
    assert len(recordings) == 2
    for r in recordings:
        subprocess.run(rerun_cli() + ["rrd", "verify", str(r)], check=True, capture_output=True)


def test_rapier_recording_moves_the_objects_and_shows_the_contacts(spin_with_rerun, tmp_path):
    # PT picks clutter's true target up on the rapier backend: the recording has the objects'
    # poses over time (a transform per frame on each object) and the contact points.
    rrd = tmp_path / "rapier.rrd"
    out = subprocess.run(
        [
            spin_with_rerun, "demo", "--scene", str(REPO / "scenes" / "clutter.toml"),
            "--backend", "rapier", "--method", "PT", "--operator", "planner",
            "--out", str(tmp_path), "--rerun", str(rrd),
        ],
        capture_output=True, text=True, check=True,
    ).stdout
    assert "outcome: success" in out, out
    subprocess.run(rerun_cli() + ["rrd", "verify", str(rrd)], check=True, capture_output=True)
    printed = subprocess.run(
        rerun_cli() + ["rrd", "print", str(rrd)],
        check=True, capture_output=True, text=True,
    )
    lines = (printed.stdout + printed.stderr).splitlines()
    moving = [
        line for line in lines
        if "/object - " in line and "Transform3D" in line and " with 1 rows" not in line
    ]
    # One transform series per object. The SDK's batcher cuts a series into chunks by time as
    # well as size (its flush tick), so count the objects, not the chunks.
    objects = {line.split(" - ")[1] for line in moving}
    assert len(objects) == 5, "one transform series per object expected:\n" + "\n".join(moving)
    assert any("/world/contacts - " in line and "Points3D" in line for line in lines)
    # No object transform may be static: static data hides every pose logged over time.
    verbose = subprocess.run(
        rerun_cli() + ["rrd", "print", "-vv", str(rrd)],
        check=True, capture_output=True, text=True,
    ).stdout
    for chunk in verbose.split("Chunk(")[1:]:
        header = chunk.splitlines()[0]
        if "/object - " in header and "Transform3D" in chunk:
            assert "sim_time" in chunk, "a static object transform: " + header


def test_sphere_recording_shows_the_fitted_spheres_over_the_meshes(spin_with_rerun, tmp_path):
    # `robot spheres --rerun`: the bundled UR5e at home, each link's collision mesh as a
    # Mesh3D and its fitted spheres as ellipsoids, one entity per link.
    rrd = tmp_path / "ur5e-spheres.rrd"
    out = subprocess.run(
        [spin_with_rerun, "robot", "spheres", str(REPO / "robots" / "ur5e.toml"), "--rerun", str(rrd)],
        capture_output=True, text=True, check=True,
    ).stdout
    assert "Rerun recording:" in out and "coverage" in out
    subprocess.run(rerun_cli() + ["rrd", "verify", str(rrd)], check=True, capture_output=True)
    printed = subprocess.run(
        rerun_cli() + ["rrd", "print", str(rrd)], check=True, capture_output=True, text=True,
    )
    lines = (printed.stdout + printed.stderr).splitlines()
    for link in ["shoulder_link", "upper_arm_link", "forearm_link", "wrist_3_link"]:
        assert any(f"/world/robot/{link}/spheres - " in l and "Ellipsoids3D" in l for l in lines), link
        assert any(f"/world/robot/{link}/geometry/0 - " in l and "Mesh3D" in l for l in lines), link
