//! End-to-end tests of the `spin-sa` binary.

use std::process::Command;

fn spin(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_spin-sa"))
        .args(args)
        .output()
        .expect("run spin");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `spin-sa args` fails, saying `needle`.
fn fails_with(args: &[&str], needle: &str) {
    let (ok, _, err) = spin(args);
    assert!(!ok && err.contains(needle), "spin-sa {args:?}: {err}");
}

fn repo(path: &str) -> String {
    format!("{}/../../{path}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn inspect_defaults_to_the_bundled_panda() {
    let (ok, out, err) = spin(&["inspect"]);
    assert!(ok, "{err}");
    assert!(
        out.contains("robot 'panda'") && out.contains("9 dof"),
        "{out}"
    );
    assert!(
        out.contains("panda_finger_joint1 × 1 + 0"),
        "mimic shown: {out}"
    );
    // At q = 0 the Panda's TCP hangs at 0.333 + 0.316 + 0.384 − 0.107 − 0.1034 = 0.8226 m.
    assert!(out.contains("xyz (+0.0880, -0.0000, +0.8226)"), "{out}");
    assert!(out.contains("[outside limits: panda_joint4]"), "{out}");
}

#[test]
fn inspect_json_has_the_state_at_q() {
    let q = "0,-0.785,0,-2.356,0,1.571,0.785,0.02,0.02";
    let (ok, out, err) = spin(&["inspect", &repo("robots/panda.urdf"), "--q", q, "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["dof"], 9);
    assert_eq!(v["tcp"], "panda_tcp");
    let m = v["state"]["mass_matrix"].as_array().unwrap();
    assert_eq!(m.len(), 9);
    assert_eq!(v["state"]["jacobian"].as_array().unwrap().len(), 6);
    // At qd = 0 the bias forces are gravity only: joint 1's axis is vertical, so zero torque.
    assert!(v["state"]["bias_forces"][0].as_f64().unwrap().abs() < 1e-12);
}

#[test]
fn inspect_reports_bad_input_and_exits_non_zero() {
    fails_with(
        &["inspect", "missing.urdf"],
        "missing.urdf: cannot read the file",
    );
    fails_with(
        &["inspect", "--q", "1,2"],
        "--q has 2 values but the robot has 9",
    );
    fails_with(
        &["inspect", "--q", "1,2,x,4,5,6,7,8,9"],
        "'x' is not a finite number",
    );
    let dir = std::env::temp_dir().join(format!("spin-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.urdf");
    std::fs::write(
        &bad,
        "<robot name='r'>\n<link name='a'/>\n<link name='a'/>\n</robot>",
    )
    .unwrap();
    fails_with(
        &["inspect", bad.to_str().unwrap()],
        "bad.urdf:3:1: link 'a'",
    );
}

#[test]
fn inspect_handles_branching_trees() {
    let (ok, out, err) = spin(&["inspect", &repo("tests/urdf/two_arms.urdf")]);
    assert!(ok, "{err}");
    assert!(
        out.contains("7 dof") && out.contains("── right_elbow → right_fore"),
        "{out}"
    );
}

#[test]
fn bench_json_has_every_kernel() {
    let (ok, out, err) = spin(&["bench", "--samples", "3", "--json"]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["robot"], "panda");
    assert_eq!(v["dof"], 9);
    for k in [
        "fk",
        "jacobians",
        "jacobian_dot_qdot",
        "rnea",
        "crba",
        "aba",
    ] {
        assert!(v["kernels"][k]["median_ns"].as_f64().unwrap() > 0.0, "{k}");
    }
}

#[test]
fn demo_runs_an_episode_and_writes_the_belief() {
    let out = std::env::temp_dir().join(format!("spin-demo-{}", std::process::id()));
    let (ok, stdout, err) = spin(&[
        "demo",
        "--backend",
        "kinematic",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(
        stdout.contains("method B-SPIN")
            && stdout.contains("outcome:")
            && stdout.contains("metrics: TCT"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(out.join("belief.csv")).unwrap();
    assert!(
        csv.starts_with("t,user,mug,can,box\n") && csv.lines().count() > 100,
        "{}",
        &csv[..80.min(csv.len())]
    );
}

#[test]
fn demo_refuses_unknown_names_and_lists_the_valid_ones() {
    fails_with(
        &["demo", "--method", "magic"],
        "valid methods: B-SPIN, A-SPIN, SC-SPIN, O-SA, PT, PA, ORACLE",
    );
    fails_with(
        &["demo", "--operator", "robot"],
        "valid profiles: planner, direct",
    );
    fails_with(
        &["demo", "--backend", "bullet"],
        "valid backends: kinematic, dynamic, rapier",
    );
}

#[test]
fn eval_writes_results_and_summary() {
    let out = std::env::temp_dir().join(format!("spin-eval-{}", std::process::id()));
    let (ok, stdout, err) = spin(&[
        "eval",
        "--scenes",
        "toy",
        "--methods",
        "PT,ORACLE",
        "--operators",
        "planner",
        "--seeds",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(
        stdout.contains("## toy") && stdout.contains("| ORACLE | 1 |"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3);
    assert!(std::fs::read_to_string(out.join("summary.md"))
        .unwrap()
        .contains("| PT | 1 |"));
    fails_with(
        &["eval", "--scenes", "toy", "--methods", "XYZ"],
        "valid methods",
    );
}

/// A scratch folder of this test process.
fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("spin-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn fixture_logs_replay_bit_for_bit_with_their_recorded_metrics() {
    // The fixtures are sessions of the synthetic operators (tests/logs/README.md); replayed
    // under their own method they reproduce every recorded state, and end as recorded.
    for (log, outcome) in [
        ("tests/logs/toy-planner.csv", "success at 6.26 s"),
        ("tests/logs/l-toy-direct.jsonl", "success at 14.31 s"),
        ("tests/logs/toy-se2-fickle.csv", "success at 7.54 s"),
    ] {
        let (ok, out, err) = spin(&["replay", &repo(log)]);
        assert!(ok, "{log}: {err}");
        assert!(out.contains(outcome), "{log}: {out}");
        assert!(
            out.contains("recorded states identical bit for bit"),
            "{log}: {out}"
        );
    }
}

#[test]
fn a_dataset_of_a_method_without_the_user_hypothesis_names_its_belief_and_methods_do_not_mix() {
    // PT's belief has no "user" entry: the LeRobot features say so (the export used to panic
    // on it, leaving DIR.partial), and replays of methods with different beliefs are refused
    // with nothing written.
    let dir = scratch("dataset-belief");
    let log = repo("tests/logs/toy-planner.csv");
    let out = dir.join("pt");
    let (ok, _, err) = spin(&[
        "export",
        "lerobot",
        &log,
        "--method",
        "PT",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("meta/info.json")).unwrap())
            .unwrap();
    let names = &info["features"]["observation.belief"]["names"];
    assert_eq!(names.as_array().unwrap().len(), 3, "{names}");
    assert!(!names.to_string().contains("user"), "{names}");
    let mixed = dir.join("mixed.hdf5");
    fails_with(
        &[
            "replay",
            &log,
            "--method",
            "B-SPIN,PT",
            "--robomimic",
            mixed.to_str().unwrap(),
        ],
        "one dataset holds the replays of methods with one belief",
    );
    assert!(!mixed.exists() && !dir.join("mixed.hdf5.partial").exists());
    // An existing output is refused before the replays.
    fails_with(
        &["export", "lerobot", &log, "--out", out.to_str().unwrap()],
        "exists; give a new name for the dataset",
    );
    // Reading options without a played log are refused, not ignored.
    fails_with(
        &["teleop", "--topic", "/spacenav/joy"],
        "say how --input log:FILE is read",
    );
}

#[test]
fn a_dataset_rate_or_task_without_a_dataset_is_refused() {
    // --fps and --task say how a dataset is written: alone they would be ignored.
    for flag in [["--fps", "10"], ["--task", "pick"]] {
        let log = repo("tests/logs/toy-planner.csv");
        fails_with(
            &["replay", &log, flag[0], flag[1]],
            "<--lerobot <DIR>|--robomimic <FILE>>",
        );
    }
}

#[test]
fn replay_through_all_methods_writes_results_and_says_counterfactual() {
    let dir = scratch("replay-all");
    let (ok, out, err) = spin(&[
        "replay",
        &repo("tests/logs/toy-planner.csv"),
        "--method",
        "all",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("open-loop counterfactual"), "{out}");
    assert!(out.contains("PT (counterfactual)"), "{out}");
    let csv = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + spin_assist::Method::ALL.len(),
        "{csv}"
    );
    let figures = std::fs::read_dir(&dir)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "png")
        })
        .count();
    assert_eq!(
        figures,
        spin_assist::Method::ALL.len(),
        "one figure per method"
    );
}

#[test]
fn replay_reports_bad_logs_by_line_and_lenient_skips() {
    let dir = scratch("bad-logs");
    let bad = dir.join("bad.csv");
    std::fs::write(
        &bad,
        "t,x,y,z,roll,pitch,yaw\n0,0,0,0,0,0,0\n0.01,0,NaN,0,0,0,0\n0.02,0,0,0,0,0,0\n",
    )
    .unwrap();
    let (ok, _, err) = spin(&[
        "replay",
        bad.to_str().unwrap(),
        "--scene",
        "toy",
        "--method",
        "pt",
    ]);
    assert!(!ok);
    assert!(err.contains("bad.csv:3: y = NaN: not finite"), "{err}");
    let (ok, out, err) = spin(&[
        "replay",
        bad.to_str().unwrap(),
        "--scene",
        "toy",
        "--method",
        "pt",
        "--lenient",
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("skipped 1 malformed line(s)"), "{out}");
    // Other column order, missing columns, no metadata, empty.
    let cases = [
        (
            "order.csv",
            "yaw,pitch,roll,z,y,x,t\n0,0,0,0,0,0.5,0\n0,0,0,0,0,0.5,0.01\n",
            None,
        ),
        (
            "missing.csv",
            "t,x,y\n0,0,0\n",
            Some("missing required column(s) z, roll, pitch, yaw"),
        ),
        ("empty.jsonl", "", Some("empty log: no samples")),
    ];
    for (name, text, error) in cases {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        let (ok, out, err) = spin(&[
            "replay",
            p.to_str().unwrap(),
            "--scene",
            "toy",
            "--method",
            "pt",
        ]);
        match error {
            None => assert!(
                ok && out.contains("no recorded state"),
                "{name}: {out}{err}"
            ),
            Some(e) => assert!(!ok && err.contains(e), "{name}: {err}"),
        }
    }
    let order = dir.join("order.csv");
    fails_with(
        &["replay", order.to_str().unwrap(), "--method", "pt"],
        "the log names no scene",
    );
}

#[test]
fn teleop_plays_a_log_in_real_time_and_its_session_log_replays() {
    let dir = scratch("teleop");
    let log = dir.join("session.jsonl");
    // The first 2 s of a fixture, live: 1 kHz in real time, so this takes about 2 s.
    let (ok, out, err) = spin(&[
        "teleop",
        "--scene",
        &repo("scenes/toy.toml"),
        "--input",
        &format!("log:{}", repo("tests/logs/toy-planner.csv")),
        "--backend",
        "kinematic",
        "--action-space",
        "translation",
        "--duration",
        "2",
        "--log",
        log.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("session ended: timeout"), "{out}");
    assert!(out.contains("session log:"), "{out}");
    let (ok, out, err) = spin(&["replay", log.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("identical bit for bit"), "{out}");
    // Every sample keeps the raw device sample beside the twist the mapping made of it and the
    // leaf weights (toy: the operator and three goals), and the replay checks them too: a twist
    // changed in the log is found.
    let text = std::fs::read_to_string(&log).unwrap();
    let rows: Vec<serde_json::Value> = text
        .lines()
        .skip(1)
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(rows.len() > 100, "{} samples", rows.len());
    for r in &rows {
        assert_eq!(r["twist"].as_array().unwrap().len(), 6, "{r}");
        assert_eq!(r["weights"].as_array().unwrap().len(), 4, "{r}");
    }
    let moving = rows
        .iter()
        .position(|r| r["x"].as_f64() != Some(0.0) || r["y"].as_f64() != Some(0.0))
        .expect("the fixture moves");
    let vx = rows[moving]["twist"][0].as_f64().unwrap();
    assert!(vx != 0.0 || rows[moving]["twist"][1].as_f64() != Some(0.0));
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut tampered = rows[moving].clone();
    tampered["twist"][5] = serde_json::json!(0.125);
    lines[moving + 1] = tampered.to_string();
    std::fs::write(&log, lines.join("\n") + "\n").unwrap();
    let (_, out, _) = spin(&["replay", log.to_str().unwrap()]);
    assert!(
        out.contains(&format!("DIFFERS from the recording at sample {moving} "))
            && out.contains("twist; q equal"),
        "{out}"
    );
    fails_with(
        &["teleop", "--input", "joystick"],
        "valid: keyboard, spacemouse, spacenavd, log:FILE",
    );
}

#[test]
fn a_device_lost_mid_session_stops_the_arm_and_keeps_the_log() {
    use std::io::Write as _;
    // A stand-in spacenavd: pushes the cap for 0.3 s of events, then disappears.
    let dir = scratch("unplugged");
    let socket = dir.join("spnav.sock");
    let listener = std::os::unix::net::UnixListener::bind(&socket).unwrap();
    let server = std::thread::spawn(move || {
        let (mut c, _) = listener.accept().unwrap();
        for _ in 0..20 {
            let mut e = [0u8; 32];
            for (k, v) in [0i32, 0, 0, 175, 0, 0, 0, 16].iter().enumerate() {
                e[4 * k..4 * k + 4].copy_from_slice(&v.to_ne_bytes());
            }
            if c.write_all(&e).is_err() {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(16));
        }
    });
    let log = dir.join("session.csv");
    let (ok, out, err) = spin(&[
        "teleop",
        "--scene",
        "shelf-toy",
        "--input",
        "spacenavd",
        "--spacenavd-socket",
        socket.to_str().unwrap(),
        "--backend",
        "kinematic",
        "--duration",
        "10",
        "--log",
        log.to_str().unwrap(),
    ]);
    server.join().unwrap();
    assert!(ok, "{err}");
    assert!(
        out.contains("input lost") && out.contains("the watchdog stopped the arm"),
        "{out}"
    );
    // The log is whole and ends with the watchdog's zero sample.
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.contains("# end: input lost"), "{text:.300}");
    let last = text.lines().last().unwrap();
    let fields: Vec<&str> = last.split(',').collect();
    assert!(
        fields[1..7]
            .iter()
            .all(|v| v.parse::<f64>().unwrap() == 0.0),
        "{last}"
    );
    // The arm stops when the connection closes, not a watchdog period later: the first zero
    // sample follows the last pushed one within one event period (16 ms) and a few control
    // periods.
    let rows: Vec<(f64, bool)> = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('t'))
        .map(|l| {
            let f: Vec<f64> = l.split(',').take(7).map(|v| v.parse().unwrap()).collect();
            (f[0], f[1..].iter().any(|a| *a != 0.0))
        })
        .collect();
    let last_push = rows.iter().rposition(|r| r.1).unwrap();
    let stop = rows[last_push + 1].0 - rows[last_push].0;
    assert!(stop <= 0.025, "zero input {stop} s after the last push");
    let (ok, out, err) = spin(&["replay", log.to_str().unwrap()]);
    assert!(ok && out.contains("identical bit for bit"), "{out}{err}");
}

#[test]
fn a_demo_is_the_matching_eval_row() {
    // The example: shelf-l, B-SPIN, operator 'direct', seed 1, dynamic backend
    // (demo TCT 11.76 s against the row's 11.718 s when each built its own session).
    let dir = std::env::temp_dir().join(format!("spin-demo-row-{}", std::process::id()));
    let (demo, eval) = (dir.join("demo"), dir.join("eval"));
    let (ok, out, err) = spin(&[
        "demo",
        "--scene",
        "shelf-l",
        "--method",
        "B-SPIN",
        "--operator",
        "direct",
        "--seed",
        "1",
        "--backend",
        "dynamic",
        "--out",
        demo.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let (ok, _, err) = spin(&[
        "eval",
        "--scenes",
        "shelf-l",
        "--methods",
        "B-SPIN",
        "--operators",
        "direct",
        "--seeds",
        "2",
        "--backend",
        "dynamic",
        "--likelihoods",
        "myopic",
        "--out",
        eval.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let csv = std::fs::read_to_string(eval.join("results.csv")).unwrap();
    let row: Vec<&str> = csv
        .lines()
        .find(|l| l.contains(",direct,translation,1,"))
        .expect("the seed-1 row")
        .split(',')
        .collect();
    // Columns: ... 9 tct_s, 10 ts, 11 sparc, 12 al_linear, 14 oe_s, 15 min_clearance_m.
    let clearance_mm = format!("{:.2} mm", row[15].parse::<f64>().unwrap() * 1e3);
    let want = format!(
        "metrics: TCT {} s  TS {}  SPARC {}  AL {}  OE {} s  min clearance {clearance_mm}",
        row[9], row[10], row[11], row[12], row[14]
    );
    assert!(
        out.contains(&want),
        "demo printed\n{out}\nthe row says\n{want}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// From the bare URDF to an assisted episode in two commands: `robot init` drafts the
/// Panda's robot file (its named TCP, a tool-down home, the hand from the finger joints),
/// `scene init` scales the shelf template to it (scale 1: the same arm) and the demo
/// succeeds on it.
#[test]
fn robot_init_then_scene_init_give_a_scene_the_demo_succeeds_on() {
    let dir = scratch("init");
    let robot = dir.join("panda.toml");
    let (ok, out, err) = spin(&[
        "robot",
        "init",
        &repo("robots/panda.urdf"),
        "--out",
        robot.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("tcp: 'panda_tcp'"), "{out}");
    assert!(
        out.contains(
            "hand: 'panda_finger_joint1', 'panda_finger_joint2' (prismatic), closed [0.0, 0.0]"
        ),
        "{out}"
    );
    let text = std::fs::read_to_string(&robot).unwrap();
    assert!(
        text.contains("[hand]") && text.contains("gripper_links = [\"panda_hand\""),
        "{text}"
    );
    // The Panda is the arm the parameters were tuned on: its size is 1.
    assert!(text.contains("\nlength_scale = 1.000\n"), "{text}");
    assert!(out.contains("length_scale: 1.000, the reach"), "{out}");
    // Errors name the file once, and the place.
    let (ok, _, err) = spin(&[
        "robot",
        "init",
        "/no/such.urdf",
        "--out",
        robot.to_str().unwrap(),
        "--force",
    ]);
    assert!(!ok && err.matches("/no/such.urdf").count() == 1, "{err}");
    let bad = dir.join("bad-fit.toml");
    let body = format!(
        "urdf = {:?}\ntcp = \"panda_tcp\"\nsphere_fit = {{ voxel = 0.0001 }}\n",
        repo("robots/panda.urdf")
    );
    std::fs::write(&bad, body).unwrap();
    fails_with(
        &["robot", "spheres", bad.to_str().unwrap()],
        "bad-fit.toml:3:14: sphere_fit: voxel must be",
    );
    let body = format!(
        "urdf = {:?}\ntcp = \"panda_tcp\"\nlength_scale = 0.0\n",
        repo("robots/panda.urdf")
    );
    std::fs::write(&bad, body).unwrap();
    fails_with(
        &["robot", "spheres", bad.to_str().unwrap()],
        "bad-fit.toml:3:16: length_scale must be within 0.04 … 20",
    );
    // A second init does not overwrite it.
    fails_with(
        &[
            "robot",
            "init",
            &repo("robots/panda.urdf"),
            "--out",
            robot.to_str().unwrap(),
        ],
        "exists; pass --force",
    );
    let scene = dir.join("shelf.toml");
    let (ok, out, err) = spin(&[
        "scene",
        "init",
        "--robot",
        robot.to_str().unwrap(),
        "--template",
        "shelf",
        "--out",
        scene.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(
        out.contains("scale 1.000") && out.contains("valid"),
        "{out}"
    );
    assert!(
        out.contains("c            xyz (+0.450, +0.000, +0.070)"),
        "{out}"
    );
    // The drafted Panda's open hand (2 % short of its limit) round shelf's 5 cm objects:
    // 14.2 mm a side, no warning.
    assert!(
        out.contains("open hand clears it by 14.2 mm") && !out.contains("warning: target"),
        "{out}"
    );
    // The task can be done: ORACLE does it on the template's own obstacles.
    assert!(
        out.contains("ORACLE (told the true target; kinematic, the direct operator) succeeds on the template's obstacles"),
        "{out}"
    );
    let (ok, out, err) = spin(&[
        "demo",
        "--scene",
        scene.to_str().unwrap(),
        "--backend",
        "kinematic",
        "--out",
        dir.join("demo").to_str().unwrap(),
    ]);
    assert!(ok && out.contains("outcome: success"), "{out}{err}");
}

/// `scene check` reports the open hand's clearance round each target's object at its grasp
/// pose and warns where it is tighter than the operators' line-up: shelf-l with a 7 cm mug
/// (radius 0.035 instead of 0.03) leaves the Panda's open fingers 4.0 mm a side (9.0 mm
/// round the 6 cm one), under the 7 mm the operators come down within.
#[test]
fn scene_check_warns_of_an_open_hand_tighter_than_the_operators_line_up() {
    let dir = scratch("tight");
    let text = std::fs::read_to_string(repo("scenes/shelf-l.toml"))
        .unwrap()
        .replace("../robots/panda.toml", &repo("robots/panda.toml"));
    let wide = text.replacen("radius = 0.03,", "radius = 0.035,", 1);
    assert_ne!(wide, text, "shelf-l's mug is a 0.03 m cylinder");
    let scene = dir.join("wide-mug.toml");
    std::fs::write(&scene, wide).unwrap();
    let (ok, out, err) = spin(&["scene", "check", scene.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("open hand clears it by 4.0 mm"), "{out}");
    assert!(
        out.contains("warning: target 'mug': the open hand clears its object by only 4.0 mm at the grasp pose (under the operators' 7.0 mm line-up)"),
        "{out}"
    );
    assert!(!out.contains("warning: target 'can'"), "{out}");
}

/// `spin-sa demo` of a bundled scene on a backend succeeds, judged by the rule `rule`.
fn demo_succeeds(dir: &std::path::Path, scene: &str, backend: &str, rule: &str) {
    let (ok, out, err) = spin(&[
        "demo",
        "--scene",
        scene,
        "--backend",
        backend,
        "--out",
        dir.join(format!("{scene}-{backend}")).to_str().unwrap(),
    ]);
    assert!(ok, "{scene} {backend}: {err}");
    assert!(
        out.contains(rule) && out.contains("outcome: success"),
        "{scene} {backend}: {out}"
    );
}

/// The bundled UR5e (a real description: ros-industrial's ur_description, its collision
/// meshes fitted with spheres) on its three scenes made by `scene init`: one closed-loop
/// episode per backend on the shelf, one on the clutter and one behind the (mirrored) L,
/// each a success (a reach task: the arm has no hand).
#[test]
fn the_bundled_ur5e_succeeds_on_its_scenes_on_every_backend() {
    let dir = scratch("ur5e");
    for backend in ["kinematic", "dynamic", "rapier"] {
        demo_succeeds(&dir, "ur5e-shelf", backend, "success: the reach test");
    }
    demo_succeeds(&dir, "ur5e-clutter", "dynamic", "success: the reach test");
    demo_succeeds(&dir, "ur5e-l-shelf", "kinematic", "success: the reach test");
}

/// `scene init` mirrors a template left to right when ORACLE cannot do its task on its own
/// side, however low its walls: the UR5e's shoulder and elbow offsets carry its forearm
/// about 20 cm beside its tool, over shelf-l's side board, and ORACLE's tool stops 14 cm
/// above the mug behind the template's board (the forearm on both boards' top edges), 3 cm
/// off it with the boards 12 cm lower (the forearm on the side board's edge). Mirrored, with
/// the board 8 cm (the template's) lower, ORACLE succeeds. The bundled ur5e-l-shelf is that
/// draft, to the byte.
#[test]
fn scene_init_mirrors_the_template_when_its_side_wall_holds_the_arm() {
    scene_init_makes_the_bundled(
        "robots/ur5e.toml",
        "scenes/ur5e-l-shelf.toml",
        &[
            "mirrored left to right (y → −y)",
            "ORACLE (told the true target; kinematic, the direct operator) succeeds with the obstacles up to 8 cm (the template's) lower",
        ],
    );
}

/// The bundled FR3 with its Franka Hand (frankaemika's franka_description: mesh links, box
/// fingers) on its scenes made by `scene init`: the rapier episode picks the true target up
/// (the hand closes on it and lifts), the dynamic one passes the grasp test.
#[test]
fn the_bundled_fr3_picks_up_and_grasps_on_its_scenes() {
    let dir = scratch("fr3");
    let lifted = "success: the true target's object held by the closed hand and lifted";
    demo_succeeds(&dir, "fr3-shelf", "rapier", lifted);
    demo_succeeds(&dir, "fr3-clutter", "dynamic", "success: the grasp test");
    demo_succeeds(&dir, "fr3-l-shelf", "kinematic", "success: the grasp test");
}

/// `scene init` lowers a template's obstacles while ORACLE cannot do the task: the FR3's
/// fitted spheres and its collision meshes are centimetres wider than the Panda's spheres
/// (its forearm's 22 mm into shelf-l's board where the Panda's clear it by 28 mm, at the
/// Panda's grasp posture), and ORACLE times out behind the template's 30 cm board; with it
/// 6 cm lower ORACLE succeeds. The bundled fr3-l-shelf is that draft, to the byte.
#[test]
fn scene_init_lowers_the_walls_until_oracle_can_do_the_task() {
    scene_init_makes_the_bundled(
        "robots/fr3.toml",
        "scenes/fr3-l-shelf.toml",
        &[
            "'shelf' lowered by 0.0598 m (the template's 0.0600 m, scaled; no top below the objects')",
            "ORACLE (told the true target; kinematic, the direct operator) succeeds with the obstacles up to 6 cm (the template's) lower",
        ],
    );
}

/// `scene init --template l-shelf` for the robot file `robot` reports each of `notes` and
/// writes `bundled` (both paths from the repository), to the byte but for its `robot` line
/// (a path relative to where it is written).
fn scene_init_makes_the_bundled(robot: &str, bundled: &str, notes: &[&str]) {
    let dir = scratch(&format!("init-{}", robot.replace('/', "-")));
    let scene = dir.join("made.toml");
    let (ok, out, err) = spin(&[
        "scene",
        "init",
        "--robot",
        &repo(robot),
        "--template",
        "l-shelf",
        "--out",
        scene.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    for note in notes {
        assert!(out.contains(note), "{note}:\n{out}");
    }
    let made = std::fs::read_to_string(&scene).unwrap();
    let expected = std::fs::read_to_string(repo(bundled)).unwrap();
    let robot_line = |t: &str| t.lines().any(|l| l.starts_with("robot = "));
    let without_robot = |t: &str| {
        t.lines()
            .filter(|l| !l.starts_with("robot = "))
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert!(robot_line(&made));
    assert_eq!(without_robot(&made), without_robot(&expected));
}

/// The bundled xArm7 with the xArm Gripper (UFACTORY's xarm_description: mesh links, a
/// six-joint linkage gripper found by `package_dirs`) on its scenes made by `scene init`:
/// the rapier episode behind the L-shaped shelf picks the true target up (the linkage's two
/// fingers pinch it, its knuckles touch nothing), the kinematic one on the same scene and
/// the dynamic one on the shelf pass the grasp test.
#[test]
fn the_bundled_xarm7_picks_up_behind_the_l_shelf() {
    let dir = scratch("xarm7");
    let lifted = "success: the true target's object held by the closed hand and lifted";
    demo_succeeds(&dir, "xarm7-l-shelf", "rapier", lifted);
    demo_succeeds(
        &dir,
        "xarm7-l-shelf",
        "kinematic",
        "success: the grasp test",
    );
    demo_succeeds(&dir, "xarm7-shelf", "dynamic", "success: the grasp test");
}

#[test]
fn a_live_study_trial_runs_teleop_and_asks_the_questionnaires_in_the_terminal() {
    use std::io::Write as _;
    let dir = std::env::temp_dir().join(format!("spin-study-live-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let study = dir.join("study.toml");
    let (ok, _, err) = spin(&[
        "study",
        "plan",
        "--participants",
        "1",
        "--methods",
        "PT",
        "--scenes",
        "toy",
        "--trials",
        "1",
        "--practice",
        "0",
        "--backend",
        "kinematic",
        "--action-space",
        "translation",
        "--timeout",
        "30",
        "--out",
        study.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    // A participant whose device is a played log (real time), who presses Enter, then
    // answers the TLX (a word and 150 first: asked again) and the SUS in the terminal.
    let mut child = Command::new(env!("CARGO_BIN_EXE_spin-sa"))
        .args([
            "study",
            "run",
            study.to_str().unwrap(),
            "--participant",
            "P01",
            "--input",
        ])
        .arg(format!("log:{}", repo("tests/logs/toy-planner.csv")))
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let answers = "\nabc\n150\n70\n20\n50\n30\n60\n40\n4\n2\n4\n1\n3\n2\n5\n2\n4\n3\n";
    child
        .stdin
        .take()
        .unwrap()
        .write_all(answers.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stderr}");
    assert!(
        stdout.contains("condition 1 of 1, trial 1 of 1  t "),
        "the status line: {stdout:.600}"
    );
    // Blinded: neither the header, the status line nor an account names the method.
    assert!(
        stdout.contains("method (not shown)") && !stdout.contains("PT"),
        "{stdout:.2000}"
    );
    assert!(
        stderr.contains("'abc': a whole number from 0 to 100"),
        "{stderr}"
    );
    let cond = dir.join("study/P01/c1-PT");
    let tlx = std::fs::read_to_string(cond.join("tlx.json")).unwrap();
    assert!(tlx.contains("\"raw\": 45.0"), "{tlx}");
    let sus = std::fs::read_to_string(cond.join("sus.json")).unwrap();
    assert!(sus.contains("\"score\": 75.0"), "{sus}");
    let record = std::fs::read_to_string(cond.join("trial-01.json")).unwrap();
    assert!(record.contains("\"log\": \"trial-01.csv\""), "{record}");
    // The trial's log replays under its session (its target recorded) to the same states.
    let (ok, replayed, err) = spin(&["replay", cond.join("trial-01.csv").to_str().unwrap()]);
    assert!(ok && replayed.contains("identical"), "{replayed}{err}");
    let log = std::fs::read_to_string(cond.join("trial-01.csv")).unwrap();
    assert!(log.contains("true_target"), "{:.400}", log);
    // Nothing more to do: a second run asks nothing and runs nothing.
    let (ok, again, err) = spin(&[
        "study",
        "run",
        study.to_str().unwrap(),
        "--participant",
        "P01",
    ]);
    assert!(
        ok && again.contains("0 trials run now, 1 kept"),
        "{again}{err}"
    );
    // A termination signal mid-trial: the trial is not recorded, and the next run redoes it.
    let data = dir.join("stopped");
    let child = Command::new(env!("CARGO_BIN_EXE_spin-sa"))
        .args([
            "study",
            "run",
            study.to_str().unwrap(),
            "--participant",
            "P01",
            "--data",
        ])
        .arg(&data)
        .arg("--input")
        .arg(format!("log:{}", repo("tests/logs/toy-planner.csv")))
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.as_ref().unwrap().write_all(b"\n").unwrap();
    let partial = data.join("P01/c1-PT/trial-01.csv.partial");
    let started = std::time::Instant::now();
    while !partial.exists() && started.elapsed().as_secs() < 30 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    let sent = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("the trial is not done"),
        "{err}"
    );
    assert!(!data.join("P01/c1-PT/trial-01.json").exists());
    assert!(
        data.join("P01/c1-PT/trial-01.csv").exists(),
        "the stopped trial's log is kept"
    );
    let (ok, _, err) = spin(&[
        "study",
        "run",
        study.to_str().unwrap(),
        "--participant",
        "P09",
    ]);
    assert!(
        !ok && err.contains("no participant 'P09'") && err.contains("P01"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn scene_check_takes_a_bundled_scene_by_name_as_every_command_does() {
    let (ok, out, err) = spin(&["scene", "check", "toy"]);
    assert!(
        ok && out.contains("scene 'toy'") && out.contains("valid"),
        "{out}{err}"
    );
    fails_with(&["scene", "check", "no-such-scene"], "no-such-scene.toml");
}
