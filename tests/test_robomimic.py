"""`spin-sa export robomimic` (and `replay --robomimic FILE`): a robomimic HDF5 dataset written
by hdf5-pure, read back with h5py (the reader robomimic uses, on the HDF5 C library) and
checked dataset by dataset against the replay's trace."""

import json

import h5py
import numpy as np

import spin_sa
from conftest import REPO
from test_lerobot import cli, picks

FPS = 20.0


def test_a_replay_exported_as_robomimic_reads_back_with_h5py(tmp_path):
    for seed in ("1", "2"):
        done = cli(tmp_path, "demo", "--scene", "toy", "--seed", seed, "--log", f"s{seed}.csv", "--out", f"demo{seed}")
        assert done.returncode == 0, done.stderr
    run = cli(tmp_path, "export", "robomimic", "s1.csv", "s2.csv", "--out", "ds.hdf5", "--fps", str(FPS))
    assert run.returncode == 0, run.stderr
    assert "robomimic dataset: ds.hdf5 (2 demos at 20 fps)" in run.stdout
    with h5py.File(tmp_path / "ds.hdf5", "r") as f:
        data = f["data"]
        env = json.loads(data.attrs["env_args"])
        assert env["env_name"] == "toy" and env["type"] is None and env["env_kwargs"]["fps"] == FPS
        assert sorted(data.keys()) == ["demo_0", "demo_1"]
        assert [m.decode() for m in f["mask"]["train"][()]] == ["demo_0", "demo_1"]
        total = 0
        for name, seed in (("demo_0", "1"), ("demo_1", "2")):
            demo = data[name]
            log = spin_sa.read_log(tmp_path / f"s{seed}.csv")
            metrics, trace = spin_sa.replay(tmp_path / f"s{seed}.csv", scene=REPO / "scenes" / "toy.toml")
            k = picks(log["t"], FPS)
            n = len(k)
            assert demo.attrs["num_samples"] == n
            total += n
            assert demo.attrs["success"] == int(metrics["outcome"] == "success")
            nxt = np.append(k[1:], k[-1])
            assert demo["actions"].dtype == np.float64
            assert np.array_equal(demo["actions"][()], trace["q"][nxt])
            assert np.array_equal(demo["states"][()], np.hstack([trace["q"][k], trace["qd"][k]]))
            rewards = np.zeros(n)
            rewards[-1] = float(metrics["outcome"] == "success")
            assert np.array_equal(demo["rewards"][()], rewards)
            dones = np.zeros(n, dtype=np.int64)
            dones[-1] = 1
            assert np.array_equal(demo["dones"][()], dones)
            expected = {
                "robot0_joint_pos": trace["q"],
                "robot0_joint_vel": trace["qd"],
                "robot0_eef_pos": trace["tool"],
                "robot0_eef_quat": trace["tool_orientation"],
                "operator_twist": trace["operator_twist"],
                "device": log["axes"],
                "buttons": log["buttons"],
                "belief": trace["belief"],
                "weights": trace["weights"],
            }
            assert sorted(demo["obs"].keys()) == sorted(expected)
            for key, values in expected.items():
                assert np.array_equal(demo["obs"][key][()], values[k]), key
                assert np.array_equal(demo["next_obs"][key][()], values[nxt]), key
        assert data.attrs["total"] == total

    # replay --robomimic writes the same file; an existing file is refused, nothing partial left.
    again = cli(tmp_path, "replay", "s1.csv", "s2.csv", "--robomimic", "ds2.hdf5", "--fps", str(FPS))
    assert again.returncode == 0, again.stderr
    with h5py.File(tmp_path / "ds.hdf5", "r") as a, h5py.File(tmp_path / "ds2.hdf5", "r") as b:
        for name in ("demo_0", "demo_1"):
            assert np.array_equal(a["data"][name]["actions"][()], b["data"][name]["actions"][()])
    refused = cli(tmp_path, "export", "robomimic", "s1.csv", "--out", "ds.hdf5")
    assert refused.returncode != 0 and "ds.hdf5: exists" in refused.stderr
    assert not (tmp_path / "ds.hdf5.partial").exists()
