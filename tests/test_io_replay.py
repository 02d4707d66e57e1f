"""Input logs, the HID parser and replay from Python."""

import numpy as np
import pytest

import spin_sa
from conftest import REPO

LOGS = REPO / "tests" / "logs"


def test_read_log_gives_metadata_samples_and_state():
    log = spin_sa.read_log(LOGS / "toy-planner.csv")
    assert log["metadata"]["method"] == "B-SPIN"
    n = len(log["t"])
    assert log["axes"].shape == (n, 6)
    assert np.all(np.abs(log["axes"]) <= 1.0)
    assert np.all(np.diff(log["t"]) >= 0.0)
    assert log["q"].shape == (n, 2)  # the planar R² robot
    assert np.allclose(log["belief"].sum(axis=1), 1.0, atol=1e-12)
    jl = spin_sa.read_log(LOGS / "l-toy-direct.jsonl")
    assert jl["metadata"]["scene"] == "l-toy"


def test_bad_logs_raise_with_the_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y,z,roll,pitch,yaw\n0,0,0,0,0,0,0\n0.1,2,0,0,0,0,0\n")
    with pytest.raises(spin_sa.LogError, match=r"bad.csv:3: x = 2: out of \[-1, 1\]"):
        spin_sa.read_log(bad)
    assert spin_sa.read_log(bad, lenient=True)["skipped"] == 1
    with pytest.raises(FileNotFoundError):
        spin_sa.read_log(tmp_path / "missing.csv")


def test_hid_reports_both_layouts():
    assert spin_sa.parse_hid_report(bytes([1, 100, 0, 0xFE, 0xFF, 0x5E, 1])) == {
        "kind": "translation",
        "counts": [100, -2, 350],
    }
    six = bytes([1]) + np.array([1, 2, 3, 4, 5, -6], dtype="<i2").tobytes()
    assert spin_sa.parse_hid_report(six)["counts"] == [1, 2, 3, 4, 5, -6]
    assert spin_sa.parse_hid_report(bytes([3, 2, 0]))["buttons"] == 2
    with pytest.raises(ValueError, match="report 1 has 3 bytes"):
        spin_sa.parse_hid_report(bytes([1, 0, 0]))


def test_replay_returns_metrics_and_the_trajectory():
    metrics, trace = spin_sa.replay(LOGS / "toy-planner.csv", scene=REPO / "scenes" / "toy.toml")
    assert metrics["outcome"] == "success"
    assert metrics["verification"].startswith("identical")
    recorded = spin_sa.read_log(LOGS / "toy-planner.csv")
    n = len(recorded["t"])
    # The replay reproduces the recorded joint trajectory exactly.
    assert np.array_equal(trace["q"][:n], recorded["q"])
    assert trace["tool"].shape[1] == 3 and trace["operator_twist"].shape[1] == 6
    # Another method: PT has no "user" hypothesis, so its states differ from the first sample.
    m2, _ = spin_sa.replay(LOGS / "toy-planner.csv", scene=REPO / "scenes" / "toy.toml", method="PT")
    assert m2["verification"] == "differs from sample 0"


def test_replay_honours_the_parameter_file(tmp_path):
    """A session log replays bit for bit under the parameters it was recorded with, and not
    under others: the parameter file reaches the replay."""
    toy = REPO / "scenes" / "toy.toml"
    bundled = REPO / "params" / "spin.toml"
    same, _ = spin_sa.replay(LOGS / "toy-planner.csv", scene=toy, params=bundled)
    assert same["verification"].startswith("identical")
    text = bundled.read_text()
    assert "\nswitch_rate = " in text
    other = tmp_path / "other.toml"
    other.write_text(text.replace("\nswitch_rate = ", "\nswitch_rate = 2.0 * 0 + ", 1))
    with pytest.raises(ValueError, match="other.toml"):
        spin_sa.replay(LOGS / "toy-planner.csv", scene=toy, params=other)
    lines = text.splitlines(keepends=True)
    changed = "".join(
        l.replace(l.split("=")[1], " 0.777\n") if l.startswith("switch_rate") else l for l in lines
    )
    other.write_text(changed)
    differs, _ = spin_sa.replay(LOGS / "toy-planner.csv", scene=toy, params=other)
    assert differs["verification"].startswith("differs")
    with pytest.raises(FileNotFoundError):
        spin_sa.replay(LOGS / "toy-planner.csv", scene=toy, params=tmp_path / "missing.toml")
