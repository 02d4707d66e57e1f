"""Evaluations beyond one process: the grid's episodes as plain specs (`spin_sa.eval_grid`),
each run alone (`spin_sa.run_episode`), here as Ray tasks on a local Ray, and the rows written
(`spin_sa.write_eval`) byte-identical to `spin-sa eval` with the same options."""

import os
import pickle
import subprocess
import sys
from pathlib import Path

import pytest
import spin_sa

REPO = Path(__file__).resolve().parent.parent

# Two settings of a sweep, a random variant, two methods, the six operators: 48 episodes.
OPTIONS = ["--scenes", "toy", "--seeds", "1", "--likelihoods", "myopic", "--methods", "PT,B-SPIN",
           "--randomize", "1", "--sweep", "belief.user_threshold=0.6,0.3"]


def cli():
    exe = os.environ.get("SPIN_RERUN_BIN")
    if not exe:
        pytest.fail("SPIN_RERUN_BIN (the spin-sa binary scripts/test builds) is not set")
    return exe


def test_the_grid_is_plain_picklable_specs_in_the_global_order():
    specs = spin_sa.eval_grid(scenes=["toy"], seeds=2, likelihoods=["myopic"], methods=["PT", "b-spin"])
    # 2 methods × 6 operators × 2 seeds, in the grid's loop order: method, operator, seed.
    assert len(specs) == 24
    first, second = specs[0]["operator"], specs[2]["operator"]
    assert first != second
    assert [(s["method"], s["operator"], s["seed"]) for s in specs[:3]] == [
        ("PT", first, 0), ("PT", first, 1), ("PT", second, 0)]
    assert {s["method"] for s in specs} == {"PT", "B-SPIN"}
    assert pickle.loads(pickle.dumps(specs)) == specs
    # The belief figure's episode of the inferring method: its first, kept traced.
    assert [(s["method"], s["seed"]) for s in specs if s["record_belief"]] == [("B-SPIN", 0)]
    row = spin_sa.run_episode(pickle.loads(pickle.dumps(specs[0])))
    assert row["outcome"] == "success" and row["tct"] > 0 and row["record"].endswith("\n")
    assert (row["scene"], row["method"], row["operator"], row["seed"]) == ("toy", "PT", first, 0)


def test_the_defaults_are_spin_sa_evals():
    # spin-sa eval's default grid: 5 scenes × (5 inferring methods × 3 likelihoods + 3 others)
    # × 6 operators × 2 seeds = 1080 episodes, in the same order as its results.csv.
    specs = spin_sa.eval_grid()
    assert len(specs) == 1080 and specs[0]["total"] == 1080
    assert {s["scene"] for s in specs} == {"toy", "l-toy", "shelf-toy", "shelf-l", "clutter"}
    assert {s["likelihood"] for s in specs} == {"myopic", "geodesic", "javdani"}
    assert {(s["backend"], s["timeout"], s["mapping"], s["action_space"]) for s in specs} == {
        ("kinematic", 30.0, "spin", "translation")}


def test_bad_options_and_specs_are_refused_with_the_reason(tmp_path):
    with pytest.raises(ValueError, match="nowhere"):
        spin_sa.eval_grid(scenes=["nowhere"])
    with pytest.raises(ValueError, match="B-PSIN"):
        spin_sa.eval_grid(methods=["B-PSIN"])
    with pytest.raises(ValueError, match="seeds"):
        spin_sa.eval_grid(scenes=["toy"], seeds=0)
    spec = spin_sa.eval_grid(scenes=["toy"], seeds=1, methods=["PT"], operators=["direct"])[0]
    with pytest.raises(KeyError, match="scene_file"):
        spin_sa.run_episode({k: v for k, v in spec.items() if k != "scene_file"})
    with pytest.raises(ValueError, match="an evaluation needs targets|No such file|not found"):
        spin_sa.run_episode({**spec, "scene_file": str(tmp_path / "missing.toml")})
    row = spin_sa.run_episode(spec)
    two = spin_sa.eval_grid(scenes=["toy"], seeds=2, methods=["PT"], operators=["direct"])
    with pytest.raises(ValueError, match="1 rows of the grid's 2 episodes"):
        spin_sa.write_eval([spin_sa.run_episode(two[0])], tmp_path / "out")
    with pytest.raises(ValueError, match="another grid"):
        spin_sa.write_eval([row, spin_sa.run_episode(two[1])], tmp_path / "out")
    with pytest.raises(ValueError, match="given twice"):
        spin_sa.write_eval([row, row], tmp_path / "out")
    with pytest.raises(ValueError, match="row 0"):
        spin_sa.write_eval([{**row, "record": "not,a,row\n"}], tmp_path / "out")


def test_a_grid_run_as_ray_tasks_writes_what_spin_sa_eval_writes_byte_for_byte(tmp_path):
    whole, on_ray = tmp_path / "spin-sa", tmp_path / "ray"
    subprocess.run([cli(), "eval", *OPTIONS, "--out", str(whole)], check=True,
                   capture_output=True)
    done = subprocess.run(
        [sys.executable, str(REPO / "examples" / "ray_eval.py"), *OPTIONS, "--num-cpus", "2",
         "--out", str(on_ray)], capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "48 episodes as Ray tasks" in done.stdout, done.stdout[-500:]
    names = sorted(p.name for p in whole.iterdir())
    assert len(names) == 14 and names == sorted(p.name for p in on_ray.iterdir())
    for name in names:
        assert (whole / name).read_bytes() == (on_ray / name).read_bytes(), name
