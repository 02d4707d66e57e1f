"""Input logs, the HID parser and replay from Python."""

import numpy as np
import pytest

import spin
from conftest import REPO

LOGS = REPO / "tests" / "logs"


def test_read_log_gives_metadata_samples_and_state():
    log = spin.read_log(LOGS / "toy-planner.csv")
    assert log["metadata"]["method"] == "B-SPIN"
    n = len(log["t"])
    assert log["axes"].shape == (n, 6)
    assert np.all(np.abs(log["axes"]) <= 1.0)
    assert np.all(np.diff(log["t"]) >= 0.0)
    assert log["q"].shape == (n, 2)  # the planar R² robot
    assert np.allclose(log["belief"].sum(axis=1), 1.0, atol=1e-12)
    jl = spin.read_log(LOGS / "l-toy-direct.jsonl")
    assert jl["metadata"]["scene"] == "l-toy"


def test_bad_logs_raise_with_the_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y,z,roll,pitch,yaw\n0,0,0,0,0,0,0\n0.1,2,0,0,0,0,0\n")
    with pytest.raises(spin.LogError, match=r"bad.csv:3: x = 2: out of \[-1, 1\]"):
        spin.read_log(bad)
    assert spin.read_log(bad, lenient=True)["skipped"] == 1
    with pytest.raises(FileNotFoundError):
        spin.read_log(tmp_path / "missing.csv")


def test_hid_reports_both_layouts():
    assert spin.parse_hid_report(bytes([1, 100, 0, 0xFE, 0xFF, 0x5E, 1])) == {
        "kind": "translation",
        "counts": [100, -2, 350],
    }
    six = bytes([1]) + np.array([1, 2, 3, 4, 5, -6], dtype="<i2").tobytes()
    assert spin.parse_hid_report(six)["counts"] == [1, 2, 3, 4, 5, -6]
    assert spin.parse_hid_report(bytes([3, 2, 0]))["buttons"] == 2
    with pytest.raises(ValueError, match="report 1 has 3 bytes"):
        spin.parse_hid_report(bytes([1, 0, 0]))


def test_replay_returns_metrics_and_the_trajectory():
    metrics, trace = spin.replay(LOGS / "toy-planner.csv", scene=REPO / "scenes" / "toy.toml")
    assert metrics["outcome"] == "success"
    assert metrics["verification"].startswith("identical")
    recorded = spin.read_log(LOGS / "toy-planner.csv")
    n = len(recorded["t"])
    # The replay reproduces the recorded joint trajectory exactly.
    assert np.array_equal(trace["q"][:n], recorded["q"])
    assert trace["tool"].shape[1] == 3 and trace["operator_twist"].shape[1] == 6
    # Another method: PT has no "user" hypothesis, so its states differ from the first sample.
    m2, _ = spin.replay(LOGS / "toy-planner.csv", scene=REPO / "scenes" / "toy.toml", method="PT")
    assert m2["verification"] == "differs from sample 0"
