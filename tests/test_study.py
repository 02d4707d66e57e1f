"""A whole synthetic user study, end to end: `spin-sa study plan`, every participant run by
`spin-sa study run` (a synthetic operator, scripted NASA-TLX and SUS answers), one of them
killed mid-run and resumed, then `spin-sa study analyze`, whose statistics are checked
against SciPy's on the trial records the run left."""

import itertools
import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

METHODS = ["PT", "B-SPIN", "E-SPIN"]
PROFILES = ["planner", "direct", "hesitant", "eager", "fickle", "novice"]
TLX_PAIRS = list(itertools.combinations(range(6), 2))
# summary.md prints statistics with 4 decimals: half a unit of the last, with a float's room.
HALF_UNIT = 0.5e-4 * (1 + 1e-9)


def cli():
    exe = os.environ.get("SPIN_RERUN_BIN")
    if not exe:
        pytest.fail("SPIN_RERUN_BIN (the spin-sa binary scripts/test builds) is not set")
    return exe


def answers(path, k):
    """Participant k's scripted questionnaires: a different workload per method and person."""
    lines = []
    for m, method in enumerate(METHODS):
        tlx = [(20 + 11 * m + 7 * k + 5 * s) % 101 for s in range(6)]
        choices = [a if (a + b + k + m) % 3 else b for a, b in TLX_PAIRS]
        sus = [1 + (k + m + i) % 5 for i in range(10)]
        lines += [f'["{method}"]', f"tlx = {tlx}", f"tlx_choices = {choices}", f"sus = {sus}"]
    path.write_text("\n".join(lines) + "\n")
    return path


def run(study, participant, k, data, **kw):
    return subprocess.Popen(
        [cli(), "study", "run", str(study), "--participant", participant,
         "--operator", PROFILES[k], "--answers", str(answers(study.parent / f"answers-{k}.toml", k)),
         "--data", str(data)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def finished(p):
    out, err = p.communicate(timeout=600)
    assert p.returncode == 0, err[-2000:]
    return out


def tree(d):
    return {str(f.relative_to(d)): f.read_bytes() for f in sorted(d.rglob("*")) if f.is_file()
            and f.name != ".spin.lock"}


def holm(p):
    order = np.argsort(p, kind="stable")
    out, running = np.empty(len(p)), 0.0
    for i, j in enumerate(order):
        running = max(running, min(1.0, (len(p) - i) * p[j]))
        out[j] = running
    return out


def test_a_synthetic_study_runs_resumes_after_a_kill_and_matches_scipy(tmp_path):
    study = tmp_path / "study.toml"
    subprocess.run([cli(), "study", "plan", "--participants", "6", "--methods", ",".join(METHODS),
                    "--scenes", "clutter", "--trials", "2", "--practice", "1", "--backend",
                    "kinematic", "--tlx-weights", "--out", str(study)], check=True,
                   capture_output=True)
    # A study file is never overwritten.
    again = subprocess.run([cli(), "study", "plan", "--participants", "6", "--out", str(study)],
                           capture_output=True, text=True)
    assert again.returncode == 1 and "exists" in again.stderr
    data = tmp_path / "study"
    for k in range(6):
        if k != 1:
            finished(run(study, f"P{k + 1:02}", k, data))
    # P02 killed outright once its first trial is recorded, then resumed.
    # (A record's hidden temporary, `.trial-01.json.PID.N.partial.json`, is not a record: the
    # glob's names start with the record's.)
    def records():
        return [f for pattern in ("trial-*.json", "practice-*.json")
                for f in (data / "P02").rglob(pattern)]

    p = run(study, "P02", 1, data)
    deadline = time.monotonic() + 120
    while not records() and time.monotonic() < deadline:
        time.sleep(0.02)
    p.send_signal(signal.SIGKILL)
    p.communicate()
    kept = len(records())
    assert 0 < kept < 9, kept
    out = finished(run(study, "P02", 1, data))
    assert f"{kept} kept from before" in out and f"{9 - kept} trials run now" in out, out
    # The resumed participant's data is an uninterrupted run's, byte for byte.
    whole = tmp_path / "uninterrupted"
    finished(run(study, "P02", 1, whole))
    assert tree(data / "P02") == tree(whole / "P02")
    # Each trial's log replays to its record's outcome.
    first = sorted((data / "P02").rglob("trial-01.json"))[0]
    record = json.loads(first.read_text())
    replay = subprocess.run([cli(), "replay", str(first.parent / record["log"])],
                            capture_output=True, text=True)
    assert replay.returncode == 0 and "identical" in replay.stdout + replay.stderr, replay.stderr

    out = tmp_path / "analysis"
    analyzed = subprocess.run([cli(), "study", "analyze", str(study), "--out", str(out)],
                              capture_output=True, text=True)
    assert analyzed.returncode == 0, analyzed.stderr
    summary = (out / "summary.md").read_text()
    assert "Participants analysed: 6 of 6" in summary
    assert (out / "study.svg").exists() and (out / "study.png").exists()

    # The reference: per participant and method, from the records the run left.
    values = {}  # measure -> participant -> [per method]
    for person in sorted(data.iterdir()):
        if not person.name.startswith("P"):
            continue
        for cond in person.iterdir():
            method = cond.name.split("-", 1)[1]
            trials = [json.loads(f.read_text()) for f in sorted(cond.glob("trial-*.json"))]
            ok = [t for t in trials if t["outcome"] == "success"]
            tlx = json.loads((cond / "tlx.json").read_text())
            sus = json.loads((cond / "sus.json").read_text())
            row = {
                "TSR (%)": 100 * len(ok) / len(trials),
                "TCT (s)": np.mean([t["tct"] for t in ok]) if ok else None,
                "OE (s)": np.mean([t["oe"] for t in ok]) if ok else None,
                "NASA-TLX": tlx["weighted"],
                "SUS": sus["score"],
            }
            # The weighted TLX as Hart & Staveland define it.
            w = np.bincount(tlx["choices"], minlength=6)
            assert w.sum() == 15 and np.isclose(tlx["weighted"], w @ np.array(tlx["ratings"]) / 15)
            for measure, v in row.items():
                values.setdefault(measure, {}).setdefault(person.name, {})[method] = v
    checked = 0
    for measure, people in values.items():
        blocks = [[people[p][m] for m in METHODS] for p in sorted(people)
                  if all(people[p][m] is not None for m in METHODS)]
        section = summary.split(f"## {measure} (")[1].split("\n## ")[0]
        assert f"n = {len(blocks)})" in section
        b = np.array(blocks, dtype=float)
        if len(b) >= 2 and not all(len(set(r)) == 1 for r in b):
            f = stats.friedmanchisquare(*b.T)
            m = re.search(r"Friedman χ²\(2\) = ([\d.]+), p = ([\d.]+), Kendall's W = ([\d.]+)", section)
            assert m, section
            assert float(m[1]) == pytest.approx(f.statistic, abs=HALF_UNIT)
            assert float(m[2]) == pytest.approx(f.pvalue, abs=HALF_UNIT)
            assert float(m[3]) == pytest.approx(f.statistic / (len(b) * 2), abs=HALF_UNIT)
            checked += 1
        pairs = list(itertools.combinations(range(3), 2))
        tested = [(i, j) for i, j in pairs if np.any(b[:, i] != b[:, j])]
        if not tested:
            continue
        ws = [stats.wilcoxon(b[:, i], b[:, j]) for i, j in tested]
        adjusted = holm(np.array([w.pvalue for w in ws]))
        for (i, j), w, padj in zip(tested, ws, adjusted):
            row = re.search(rf"\| {re.escape(METHODS[i])} – {re.escape(METHODS[j])} \| ([\d.-]+) \| ([\d.]+) \| ([\d.]+) \|", section)
            assert row, section
            assert float(row[1]) == pytest.approx(w.statistic, abs=0.05)
            assert float(row[2]) == pytest.approx(w.pvalue, abs=HALF_UNIT)
            assert float(row[3]) == pytest.approx(padj, abs=HALF_UNIT)
            checked += 1
    assert checked >= 10, checked
