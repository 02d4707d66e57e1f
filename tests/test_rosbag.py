"""ROS 2 bags and MCAP through spin_sa.read_log and replay, against independent writers:
`rosbags` (rosbag2 directories, MCAP and sqlite3 storage, rosbag2's zstd compression) and
`mcap` (MCAP files with lz4 or zstd chunks), and SPIN's own MCAP sessions written by the CLI."""

import os
import subprocess

import numpy as np
import pytest
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

import spin_sa
from conftest import REPO

TYPES = get_typestore(Stores.ROS2_HUMBLE)
Joy = TYPES.types["sensor_msgs/msg/Joy"]
Twist = TYPES.types["geometry_msgs/msg/Twist"]
Vector3 = TYPES.types["geometry_msgs/msg/Vector3"]
Header = TYPES.types["std_msgs/msg/Header"]
Time = TYPES.types["builtin_interfaces/msg/Time"]
T0 = 1_700_000_000_123_456_789  # ns since the epoch
FULL_SCALE = 512.0  # spacenav_node's default full_scale
DEVICE_FULL_SCALE = 350.0  # SPIN's HID normalisation

# spacenavd events (x, y, z, rx, ry, rz counts in its own frame), 10 ms apart, with buttons.
RNG = np.random.default_rng(7)
COUNTS = RNG.integers(-420, 421, size=(40, 6))
BUTTONS = RNG.integers(0, 2, size=(40, 2))


def joy_axes(m):
    """What spacenav_node publishes: (z, −x, y, rz, −rx, ry) / full_scale, as float32."""
    return np.array([m[2], -m[0], m[1], m[5], -m[3], m[4]], dtype=np.float64) / FULL_SCALE


def expected_axes(m):
    """SPIN's device axes for spacenavd counts m: the HID frame (x, −z, −y, rx, −rz, −ry) / 350,
    clipped, as SPIN's own spacenavd and HID readers give them."""
    hid = np.array([m[0], -m[2], -m[1], m[3], -m[5], -m[4]], dtype=np.float64)
    return np.clip(hid / DEVICE_FULL_SCALE, -1.0, 1.0)


def joy(k):
    t = T0 + k * 10_000_000
    msg = Joy(
        header=Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id="spacenav"),
        axes=joy_axes(COUNTS[k]).astype(np.float32),
        buttons=BUTTONS[k].astype(np.int32),
    )
    return t, TYPES.serialize_cdr(msg, Joy.__msgtype__)


def write_bag(path, storage, mode=None, topics=("/spacenav/joy",), messages=True):
    w = Writer(path, version=8, storage_plugin=storage)
    if mode is not None:
        w.set_compression(mode, CompressionFormat.ZSTD)
    with w:
        conns = [w.add_connection(t, Joy.__msgtype__, typestore=TYPES) for t in topics]
        if messages:
            for k in range(len(COUNTS)):
                # Logged 3 ms after the stamp: the stamp, not the log time, is the sample time.
                t, data = joy(k)
                for c in conns:
                    w.write(c, t + 3_000_000, data)
    return path


def check_samples(log):
    n = len(COUNTS)
    assert log["axes"].shape == (n, 6)
    expected_t = np.array([(k * 10_000_000) / 1e9 for k in range(n)])
    assert np.array_equal(log["t"], expected_t)
    assert np.array_equal(log["axes"], np.array([expected_axes(m) for m in COUNTS]))
    bits = BUTTONS[:, 0] + 2 * BUTTONS[:, 1]
    assert np.array_equal(log["buttons"], bits)


CASES = [
    ("mcap", StoragePlugin.MCAP, None),
    ("mcap-zstd-chunks", StoragePlugin.MCAP, CompressionMode.STORAGE),
    ("mcap-zstd-file", StoragePlugin.MCAP, CompressionMode.FILE),
    ("sqlite3", StoragePlugin.SQLITE3, None),
    ("sqlite3-zstd-file", StoragePlugin.SQLITE3, CompressionMode.FILE),
    ("sqlite3-zstd-message", StoragePlugin.SQLITE3, CompressionMode.MESSAGE),
]


@pytest.mark.parametrize("name,storage,mode", CASES, ids=[c[0] for c in CASES])
def test_a_rosbag2_joy_bag_reads_as_the_device_counts_it_recorded(tmp_path, name, storage, mode):
    bag = write_bag(tmp_path / name, storage, mode)
    log = spin_sa.read_log(bag)
    check_samples(log)
    assert log["metadata"]["topic"] == "/spacenav/joy"
    # The bare storage file reads the same (uncompressed ones: rosbag2's own compression is
    # described by metadata.yaml only).
    if mode in (None, CompressionMode.STORAGE):
        (storage_file,) = [p for p in bag.iterdir() if p.suffix in (".mcap", ".db3")]
        check_samples(spin_sa.read_log(storage_file))


@pytest.mark.parametrize("compression", [CompressionType.LZ4, CompressionType.ZSTD, CompressionType.NONE])
def test_an_mcap_file_of_another_writer_with_lz4_or_zstd_chunks(tmp_path, compression):
    path = tmp_path / "joy.mcap"
    definition = TYPES.generate_msgdef(Joy.__msgtype__, ros_version=2)[0].encode()
    with open(path, "wb") as f:
        w = McapWriter(f, compression=compression, chunk_size=512)
        w.start(profile="ros2", library="test")
        schema = w.register_schema("sensor_msgs/msg/Joy", "ros2msg", definition)
        channel = w.register_channel("/spacenav/joy", "cdr", schema)
        for k in range(len(COUNTS)):
            t, data = joy(k)
            w.add_message(channel, log_time=t, publish_time=t, data=data, sequence=k)
        w.finish()
    check_samples(spin_sa.read_log(path))


def test_twist_topics_take_the_log_time(tmp_path):
    path = tmp_path / "twist"
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/spacenav/twist", Twist.__msgtype__, typestore=TYPES)
        for k in range(5):
            a = joy_axes(COUNTS[k])
            msg = Twist(linear=Vector3(x=a[0], y=a[1], z=a[2]), angular=Vector3(x=a[3], y=a[4], z=a[5]))
            w.write(c, T0 + k * 20_000_000, TYPES.serialize_cdr(msg, Twist.__msgtype__))
    log = spin_sa.read_log(path)
    assert np.array_equal(log["t"], np.array([k * 20_000_000 / 1e9 for k in range(5)]))
    assert np.array_equal(log["axes"], np.array([expected_axes(m) for m in COUNTS[:5]]))
    assert np.all(log["buttons"] == 0)


def test_a_bag_and_the_csv_of_its_samples_replay_identically(tmp_path):
    bag = write_bag(tmp_path / "bag", StoragePlugin.MCAP)
    log = spin_sa.read_log(bag)
    csv = tmp_path / "same.csv"
    rows = ["t,x,y,z,roll,pitch,yaw,buttons"]
    for t, a, b in zip(log["t"], log["axes"], log["buttons"]):
        rows.append(",".join([repr(float(t))] + [repr(float(v)) for v in a] + [str(int(b))]))
    csv.write_text("\n".join(rows) + "\n")
    toy = REPO / "scenes" / "toy.toml"
    from_bag, bag_trace = spin_sa.replay(bag, scene=toy, method="PT")
    from_csv, csv_trace = spin_sa.replay(csv, scene=toy, method="PT")
    assert from_bag == from_csv
    for key in csv_trace:
        assert np.array_equal(bag_trace[key], csv_trace[key]), key


def test_a_session_written_as_mcap_replays_bit_for_bit(tmp_path):
    cli = os.environ.get("SPIN_RERUN_BIN")
    if not cli:
        pytest.fail("SPIN_RERUN_BIN (the spin-sa binary scripts/test builds) is not set")
    run = lambda *a: subprocess.run([cli, *a], check=True, capture_output=True, text=True, cwd=tmp_path)
    run("demo", "--scene", "toy", "--log", "s.mcap", "--out", "demo")
    run("demo", "--scene", "toy", "--log", "s.csv", "--out", "demo")
    mcap, csv = spin_sa.read_log(tmp_path / "s.mcap"), spin_sa.read_log(tmp_path / "s.csv")
    assert mcap["metadata"] == csv["metadata"]
    # The raw device sample and the twist the mapping made of it, side by side, and the leaf
    # weights (toy: the operator and three goals).
    assert mcap["operator_twist"].shape == (len(mcap["t"]), 6) and mcap["weights"].shape[1] == 4
    assert np.any(mcap["operator_twist"] != 0.0)
    for key in ("t", "axes", "buttons", "q", "belief", "operator_twist", "weights"):
        assert np.array_equal(mcap[key], csv[key]), key
    metrics, _ = spin_sa.replay(tmp_path / "s.mcap", scene=REPO / "scenes" / "toy.toml")
    assert metrics["verification"].startswith("identical"), metrics["verification"]
    out = run("replay", "s.mcap").stdout
    assert "identical bit for bit" in out, out


def test_teleop_plays_the_bag_topic_that_topic_names(tmp_path):
    cli = os.environ.get("SPIN_RERUN_BIN")
    if not cli:
        pytest.fail("SPIN_RERUN_BIN (the spin-sa binary scripts/test builds) is not set")
    bag = write_bag(tmp_path / "two", StoragePlugin.MCAP, topics=("/left/joy", "/right/joy"))
    teleop = [cli, "teleop", "--scene", "toy", "--backend", "kinematic", "--input", f"log:{bag}",
              "--duration", "1", "--log", "s.csv"]
    refused = subprocess.run(teleop, capture_output=True, text=True, cwd=tmp_path)
    assert refused.returncode != 0
    assert "/left/joy" in refused.stderr and "/right/joy" in refused.stderr, refused.stderr
    # The bag (0.39 s of samples) in real time, at 1 kHz: each control tick takes the newest
    # sample, so the session log's device samples are the bag's, held between messages.
    out = subprocess.run(teleop + ["--topic", "/right/joy", "--mapping", "ros-spacenav"],
                         check=True, capture_output=True, text=True, cwd=tmp_path).stdout
    # The bag's button 1 (assistance on/off in the ros-spacenav preset; the spin presets have
    # E-SPIN's confirm there) switches B-SPIN to PT, whose belief has no "user" hypothesis: the
    # state is recorded up to there, the samples to the end, and the replay verifies what was
    # recorded.
    assert "its state is recorded for the first 2 samples" in out, out
    session = spin_sa.read_log(tmp_path / "s.csv")
    assert len(session["q"]) == 2 and len(session["t"]) == 41
    metrics, _ = spin_sa.replay(tmp_path / "s.csv")
    assert metrics["verification"].startswith("identical"), metrics["verification"]
    played = {tuple(a) for a in spin_sa.read_log(bag, topic="/right/joy")["axes"]}
    seen = {tuple(a) for a in session["axes"]}
    assert seen - {(0.0,) * 6} <= played and len(seen & played) >= 30, len(seen & played)
    assert session["operator_twist"].shape == (2, 6) and session["weights"].shape == (2, 4)


def test_malformed_bags_are_refused_with_the_file_and_the_place(tmp_path):
    bag = write_bag(tmp_path / "bag", StoragePlugin.MCAP)
    storage = bag / "bag.mcap"
    data = storage.read_bytes()
    # Truncated MCAP.
    storage.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(spin_sa.LogError, match=r"bag\.mcap: MCAP: .*truncated"):
        spin_sa.read_log(bag)
    # A missing metadata.yaml: the folder is not a bag.
    storage.write_bytes(data)
    (bag / "metadata.yaml").unlink()
    with pytest.raises(spin_sa.LogError, match="without metadata.yaml is not a rosbag2 bag"):
        spin_sa.read_log(bag)
    # A wrong schema: a "Joy" whose definition has other fields.
    wrong = tmp_path / "wrong.mcap"
    with open(wrong, "wb") as f:
        w = McapWriter(f)
        w.start(profile="ros2", library="test")
        schema = w.register_schema("sensor_msgs/msg/Joy", "ros2msg", b"float64[] axes\nint32[] buttons\n")
        channel = w.register_channel("/spacenav/joy", "cdr", schema)
        t, payload = joy(0)
        w.add_message(channel, log_time=t, publish_time=t, data=payload)
        w.finish()
    with pytest.raises(spin_sa.LogError, match=r"wrong\.mcap: topic '/spacenav/joy'.*definition has fields \[float64\[\] axes"):
        spin_sa.read_log(wrong)
    # An empty topic.
    empty = write_bag(tmp_path / "empty", StoragePlugin.SQLITE3, messages=False)
    with pytest.raises(spin_sa.LogError, match="topic '/spacenav/joy' has no messages"):
        spin_sa.read_log(empty)
    # Two Joy topics: which one?
    two = write_bag(tmp_path / "two", StoragePlugin.MCAP, topics=("/a/joy", "/b/joy"))
    with pytest.raises(spin_sa.LogError, match="several input topics: /a/joy, /b/joy; pick one with --topic"):
        spin_sa.read_log(two)
    check_samples(spin_sa.read_log(two, topic="/b/joy"))
    with pytest.raises(spin_sa.LogError, match=r"no topic '/c'; the bag has: /a/joy \(sensor_msgs/msg/Joy\)"):
        spin_sa.read_log(two, topic="/c")
    # A corrupt message: its number.
    db = write_bag(tmp_path / "db", StoragePlugin.SQLITE3)
    import sqlite3

    con = sqlite3.connect(db / "db.db3")
    con.execute("UPDATE messages SET data = x'00010000ff' WHERE id = 7")
    con.commit()
    con.close()
    with pytest.raises(spin_sa.LogError, match=r"db\.db3: message 7 on '/spacenav/joy': CDR"):
        spin_sa.read_log(db)
    assert spin_sa.read_log(db, lenient=True)["skipped"] == 1
