"""`spin-sa replay --lerobot DIR`: a LeRobot v3.0 dataset, read back with pyarrow and pandas
(as `lerobot` reads it) and checked column by column against the replay's trace."""

import json
import os
import subprocess

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import spin_sa
from conftest import REPO

FPS = 30.0


def cli(tmp_path, *args):
    exe = os.environ.get("SPIN_RERUN_BIN")
    if not exe:
        pytest.fail("SPIN_RERUN_BIN (the spin-sa binary scripts/test builds) is not set")
    return subprocess.run([exe, *args], capture_output=True, text=True, cwd=tmp_path)


def picks(t, fps):
    """Zero-order hold: frame i takes the last sample at or before t0 + i / fps."""
    n = int(np.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    return np.array([max(np.searchsorted(t, t[0] + i / fps + 1e-9, side="right") - 1, 0) for i in range(n)])


def test_a_replay_exported_as_lerobot_reads_back_column_by_column(tmp_path):
    for seed in ("1", "2"):
        done = cli(tmp_path, "demo", "--scene", "toy", "--seed", seed, "--log", f"s{seed}.csv", "--out", f"demo{seed}")
        assert done.returncode == 0, done.stderr
    run = cli(tmp_path, "replay", "s1.csv", "s2.csv", "--lerobot", "ds", "--fps", str(FPS))
    assert run.returncode == 0, run.stderr
    ds = tmp_path / "ds"
    info = json.loads((ds / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == FPS
    assert info["total_episodes"] == 2 and info["total_tasks"] == 1
    assert info["splits"] == {"train": "0:2"} and info["video_path"] is None
    data = pq.read_table(ds / "data" / "chunk-000" / "file-000.parquet")
    assert data.num_rows == info["total_frames"]
    # Columns: exactly the features, vectors as fixed-size float32 lists, scalars plain.
    assert set(data.column_names) == set(info["features"])
    for name, f in info["features"].items():
        typ = data.schema.field(name).type
        if f["shape"] == [1]:
            assert typ == (pa.float32() if f["dtype"] == "float32" else pa.int64()), name
        else:
            assert typ == pa.list_(pa.float32(), f["shape"][0]), name
            assert len(f["names"]) == f["shape"][0]
    col = lambda name: np.array(data.column(name).to_pylist())
    n = data.num_rows
    assert np.array_equal(col("index"), np.arange(n))
    episodes = pq.read_table(ds / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    assert [e["episode_index"] for e in episodes] == [0, 1]
    assert episodes[0]["dataset_from_index"] == 0
    assert episodes[0]["dataset_to_index"] == episodes[1]["dataset_from_index"]
    assert episodes[1]["dataset_to_index"] == n
    tasks = pd.read_parquet(ds / "meta" / "tasks.parquet")
    task = tasks.index[0]
    assert task.startswith("pick up the ") and tasks.loc[task].task_index == 0
    assert tasks.iloc[0].name == task and episodes[0]["tasks"] == [task]

    for e, seed in zip(episodes, ("1", "2")):
        rows = slice(e["dataset_from_index"], e["dataset_to_index"])
        log = spin_sa.read_log(tmp_path / f"s{seed}.csv")
        _, trace = spin_sa.replay(tmp_path / f"s{seed}.csv", scene=REPO / "scenes" / "toy.toml")
        k = picks(log["t"], FPS)
        assert e["length"] == len(k)
        frames = np.arange(len(k))
        assert np.array_equal(col("frame_index")[rows], frames)
        assert np.array_equal(col("episode_index")[rows], np.full(len(k), e["episode_index"]))
        assert np.array_equal(col("timestamp")[rows], (frames / FPS).astype(np.float32))
        state = np.hstack([trace["q"][k], trace["qd"][k], trace["tool"][k], trace["tool_orientation"][k]])
        assert np.array_equal(col("observation.state")[rows], state.astype(np.float32))
        nxt = np.append(k[1:], k[-1])
        assert np.array_equal(col("action")[rows], trace["q"][nxt].astype(np.float32))
        assert np.array_equal(col("observation.device")[rows], log["axes"][k].astype(np.float32))
        assert np.array_equal(col("observation.buttons")[rows], log["buttons"][k])
        assert np.array_equal(col("observation.operator")[rows], trace["operator_twist"][k].astype(np.float32))
        assert np.array_equal(col("observation.belief")[rows], trace["belief"][k].astype(np.float32))
        assert np.array_equal(col("observation.weights")[rows], trace["weights"][k].astype(np.float32))
    stats = json.loads((ds / "meta" / "stats.json").read_text())
    s = stats["observation.state"]
    assert s["count"] == [n] and len(s["mean"]) == info["features"]["observation.state"]["shape"][0]
    assert np.allclose(s["min"], col("observation.state").min(axis=0))
    assert np.allclose(s["mean"], col("observation.state").astype(np.float64).mean(axis=0))

    # `spin-sa export lerobot` is the same replay, written the same.
    exported = cli(tmp_path, "export", "lerobot", "s1.csv", "s2.csv", "--out", "ds2", "--fps", str(FPS))
    assert exported.returncode == 0, exported.stderr
    assert pq.read_table(tmp_path / "ds2" / "data" / "chunk-000" / "file-000.parquet").equals(data)

    # An existing folder is refused and nothing partial is left.
    again = cli(tmp_path, "replay", "s1.csv", "--lerobot", "ds")
    assert again.returncode != 0 and "exists" in again.stderr
    assert not (tmp_path / "ds.partial").exists()
