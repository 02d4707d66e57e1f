//! End-to-end tests of the `spin` binary.

use std::process::Command;

fn spin(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_spin"))
        .args(args)
        .output()
        .expect("run spin");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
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
    let (ok, _, err) = spin(&["inspect", "missing.urdf"]);
    assert!(
        !ok && err.contains("missing.urdf: cannot read the file"),
        "{err}"
    );
    let (ok, _, err) = spin(&["inspect", "--q", "1,2"]);
    assert!(
        !ok && err.contains("--q has 2 values but the robot has 9"),
        "{err}"
    );
    let (ok, _, err) = spin(&["inspect", "--q", "1,2,x,4,5,6,7,8,9"]);
    assert!(!ok && err.contains("'x' is not a finite number"), "{err}");
    let dir = std::env::temp_dir().join(format!("spin-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.urdf");
    std::fs::write(
        &bad,
        "<robot name='r'>\n<link name='a'/>\n<link name='a'/>\n</robot>",
    )
    .unwrap();
    let (ok, _, err) = spin(&["inspect", bad.to_str().unwrap()]);
    assert!(!ok && err.contains("bad.urdf:3:1: link 'a'"), "{err}");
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
    let (ok, _, err) = spin(&["demo", "--method", "magic"]);
    assert!(
        !ok && err.contains("valid methods: B-SPIN, A-SPIN, SC-SPIN, O-SA, PT, PA, ORACLE"),
        "{err}"
    );
    let (ok, _, err) = spin(&["demo", "--operator", "robot"]);
    assert!(
        !ok && err.contains("valid profiles: planner, direct"),
        "{err}"
    );
    let (ok, _, err) = spin(&["demo", "--backend", "rapier"]);
    assert!(
        !ok && err.contains("valid backends: kinematic, dynamic"),
        "{err}"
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
    let (ok, _, err) = spin(&["eval", "--scenes", "toy", "--methods", "XYZ"]);
    assert!(!ok && err.contains("valid methods"), "{err}");
}
