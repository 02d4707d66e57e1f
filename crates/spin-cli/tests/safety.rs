//! Bad input that used to hang, abort, panic or read without end (issue 12): each case runs
//! the `spin-sa` binary under `timeout` and a 2 GiB address-space limit, and must end at once
//! with exit code 1 and an error naming the problem.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs `spin args` with at most `secs` seconds and 2 GiB of address space: (exit code,
/// stdout, stderr). Exit code 124 is the timeout, 134 an abort, 101 a panic.
fn bounded(args: &[&str], secs: u32) -> (i32, String, String) {
    let quoted: Vec<String> = args.iter().map(|a| format!("'{a}'")).collect();
    let script = format!(
        "ulimit -v 2097152; exec timeout -k 2 {secs} '{}' {}",
        env!("CARGO_BIN_EXE_spin-sa"),
        quoted.join(" ")
    );
    let out = Command::new("sh")
        .arg("-c")
        .arg(script)
        .output()
        .expect("run sh");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Exits 1 (a clean error) with every one of `needles` in stderr.
fn refused(args: &[&str], needles: &[&str]) {
    let (code, out, err) = bounded(args, 30);
    assert_eq!(code, 1, "spin {args:?}: exit {code}\n{out}\n{err}");
    for n in needles {
        assert!(err.contains(n), "spin {args:?}: no '{n}' in\n{err}");
    }
}

fn repo(path: &str) -> String {
    format!("{}/../../{path}", env!("CARGO_MANIFEST_DIR"))
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("spin-safety-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn mkfifo(path: &Path) -> bool {
    Command::new("mkfifo")
        .arg(path)
        .status()
        .is_ok_and(|s| s.success())
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The arguments of a one-episode `spin-sa eval` (toy, PT, direct, 1 seed) into `out`.
fn small_eval(out: &Path) -> [&str; 11] {
    [
        "eval",
        "--scenes",
        "toy",
        "--methods",
        "pt",
        "--operators",
        "direct",
        "--seeds",
        "1",
        "--out",
        s(out),
    ]
}

/// `spin-sa demo` on the toy scene into `out` is refused with `needles` in its error.
fn demo_refused(out: &Path, needles: &[&str]) {
    refused(
        &[
            "demo",
            "--scene",
            "toy",
            "--backend",
            "kinematic",
            "--out",
            s(out),
        ],
        needles,
    );
}

/// The bundled parameter file with the lines starting with `start` replaced by `with`.
fn params_with(start: &str, with: &str) -> String {
    let text = std::fs::read_to_string(repo("params/spin.toml")).unwrap();
    let lines: Vec<&str> = text
        .lines()
        .map(|l| if l.starts_with(start) { with } else { l })
        .collect();
    lines.join("\n")
}

/// Writes a scene file for the planar R² robot with `extra` TOML after its start.
fn planar_scene(path: &Path, extra: &str) {
    let robot = repo("robots/planar-r2.toml");
    let text = format!("name = \"t\"\nrobot = \"{robot}\"\nstart = [0.0, -0.5]\n{extra}");
    std::fs::write(path, text).unwrap();
}

#[test]
fn a_huge_coordinate_is_refused_with_its_place_not_looped_on() {
    let dir = scratch("huge");
    let scene = dir.join("huge.toml");
    planar_scene(
        &scene,
        "[[target]]\nname = \"g\"\nxyz = [5e307, 0.5, 0.0]\n",
    );
    refused(
        &["scene", "check", s(&scene)],
        &["huge.toml:6:", "magnitude at most 1e6"],
    );
    refused(&["demo", "--scene", s(&scene)], &["huge.toml:6:"]);
}

#[test]
fn a_very_long_thin_collision_cylinder_loads_at_once() {
    let dir = scratch("needle");
    let urdf = std::fs::read_to_string(repo("robots/panda.urdf")).unwrap();
    // Every cylinder of the Panda 1 nm thin and 100 m long: 10¹¹ spheres each before the cap.
    let needle = regex_free_replace_cylinders(&urdf, "<cylinder radius=\"1e-9\" length=\"100\"/>");
    assert_ne!(needle, urdf, "the Panda has cylinders");
    let path = dir.join("needle.urdf");
    std::fs::write(&path, needle).unwrap();
    let (code, out, err) = bounded(&["inspect", s(&path)], 30);
    assert_eq!(code, 0, "{out}{err}");
    let scene = dir.join("needle.toml");
    std::fs::write(
        &scene,
        format!(
            "name = \"needle\"\nrobot = \"{}\"\nstart = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.039, 0.039]\n[[target]]\nname = \"g\"\nxyz = [0.5, 0.0, 0.3]\nrpy = [3.14159, 0, 0]\n",
            s(&path)
        ),
    )
    .unwrap();
    // Loaded (valid, or refused for a start in collision with 100 m long links): no hang.
    let (code, out, err) = bounded(&["scene", "check", s(&scene)], 30);
    assert!(code == 0 || code == 1, "exit {code}: {out}{err}");
}

/// `text` with every `<cylinder .../>` element replaced by `with`.
fn regex_free_replace_cylinders(text: &str, with: &str) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(i) = rest.find("<cylinder") {
        out.push_str(&rest[..i]);
        let end = rest[i..].find("/>").expect("self-closing") + i + 2;
        out.push_str(with);
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
}

#[test]
fn fifos_and_devices_are_not_read() {
    let dir = scratch("fifo");
    let fifo = dir.join("scene.toml");
    if !mkfifo(&fifo) {
        eprintln!("no mkfifo here: the FIFO cases are not run");
    } else {
        refused(&["scene", "check", s(&fifo)], &["not a regular file"]);
        let log = dir.join("log.csv");
        assert!(mkfifo(&log));
        refused(&["replay", s(&log)], &["log.csv", "not a regular file"]);
        let params = dir.join("params.toml");
        assert!(mkfifo(&params));
        refused(
            &["eval", "--scenes", "toy", "--params", s(&params)],
            &["params.toml", "not a regular file"],
        );
    }
    // A log whose metadata names /dev/zero as its scene grew memory at 1 GB/s.
    let log = dir.join("zero.csv");
    std::fs::write(
        &log,
        "# scene: /dev/zero\nt,x,y,z,roll,pitch,yaw\n0,0,0,0,0,0,0\n0.01,0,0,0,0,0,0\n",
    )
    .unwrap();
    refused(&["replay", s(&log)], &["/dev/zero", "not a regular file"]);
    // A mesh obstacle that is a device.
    let scene = dir.join("mesh.toml");
    planar_scene(
        &scene,
        "[[obstacle]]\nname = \"z\"\nshape = \"mesh\"\nfile = \"/dev/zero\"\n[[target]]\nname = \"g\"\nxyz = [0.5, 0.5, 0.0]\n",
    );
    refused(
        &["scene", "check", s(&scene)],
        &["/dev/zero", "not a regular file"],
    );
}

#[test]
fn durations_and_grids_beyond_what_can_run_are_refused_up_front() {
    refused(
        &["demo", "--timeout", "1e9"],
        &["--timeout", "at most 86400"],
    );
    refused(&["demo", "--timeout", "1e20"], &["--timeout"]);
    refused(
        &["teleop", "--duration", "1e12"],
        &["--duration", "at most 86400"],
    );
    refused(
        &["eval", "--seeds", "1000000000"],
        &["episodes", "at most 1000000"],
    );
    let dir = scratch("spans");
    for (tag, last) in [("nine", "1e9"), ("big", "1e300")] {
        let log = dir.join(format!("{tag}.csv"));
        std::fs::write(
            &log,
            format!("t,x,y,z,roll,pitch,yaw\n0,0,0,0,0,0,0\n{last},0,0,0,0,0,0\n"),
        )
        .unwrap();
        refused(
            &["replay", s(&log), "--scene", "toy"],
            &[&format!("{tag}.csv: the log's time span"), "at most 86400"],
        );
    }
    let params = dir.join("params.toml");
    std::fs::write(&params, params_with("cell = ", "cell = 1e-6")).unwrap();
    refused(
        &["eval", "--scenes", "toy", "--params", s(&params)],
        &["[guidance] cell = 0.000001", "between 0.005 and 1 m"],
    );
}

#[test]
fn planted_links_are_never_written_through() {
    let dir = scratch("links");
    let victim = dir.join("victim.txt");
    std::fs::write(&victim, "precious").unwrap();
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    for name in ["results.csv.partial", "results.csv", "tsr.svg", "tsr.png"] {
        std::os::unix::fs::symlink(&victim, out.join(name)).unwrap();
    }
    let (code, o, e) = bounded(&small_eval(&out), 60);
    assert_eq!(code, 0, "{o}{e}");
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    let tsr = std::fs::symlink_metadata(out.join("tsr.svg")).unwrap();
    assert!(tsr.is_file(), "the link was replaced by the figure");
    // A session log's partial name planted as a link: refused, the link's target untouched.
    let demo = dir.join("demo");
    std::fs::create_dir_all(&demo).unwrap();
    std::os::unix::fs::symlink(&victim, demo.join("session.csv.partial")).unwrap();
    demo_refused(&demo, &["session.csv.partial", "exists"]);
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
}

#[test]
fn parameter_values_are_checked_by_every_command_that_takes_them() {
    let dir = scratch("params");
    let text = std::fs::read_to_string(repo("params/spin.toml")).unwrap();
    let bad = dir.join("nan.toml");
    std::fs::write(&bad, params_with("kp = 900.0", "kp = nan")).unwrap();
    let needle = [
        "nan.toml",
        "[rmp.operator] kp = NaN: must be a finite number ≥ 0",
    ];
    refused(&["demo", "--params", s(&bad)], &needle);
    refused(&["teleop", "--params", s(&bad)], &needle);
    refused(&["eval", "--scenes", "toy", "--params", s(&bad)], &needle);
    refused(
        &[
            "replay",
            &repo("tests/logs/toy-planner.csv"),
            "--params",
            s(&bad),
        ],
        &needle,
    );
    // A good file other than the bundled one: the session log records its hash.
    let good = dir.join("good.toml");
    std::fs::write(&good, format!("{text}\n# a copy\n")).unwrap();
    let out = dir.join("demo");
    let (code, o, e) = bounded(
        &[
            "demo",
            "--scene",
            "toy",
            "--backend",
            "kinematic",
            "--params",
            s(&good),
            "--out",
            s(&out),
        ],
        60,
    );
    assert_eq!(code, 0, "{o}{e}");
    let log = std::fs::read_to_string(out.join("session.csv")).unwrap();
    let bundled = spin_session::spec::fnv1a(&text);
    assert!(
        log.contains("# params_hash: ") && !log.contains(&bundled),
        "{log:.400}"
    );
}

#[test]
fn an_unwritable_output_folder_is_found_before_the_work() {
    // Under a regular file no folder can be made, whoever runs the test (root writes a
    // read-only folder).
    let dir = scratch("unwritable");
    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let out = file.join("out");
    let started = std::time::Instant::now();
    refused(
        &["eval", "--seeds", "20", "--out", s(&out)],
        &["a-file/out", "the output folder"],
    );
    // Before the 10 800 episodes of that grid, not after them.
    assert!(started.elapsed().as_secs_f64() < 5.0);
    refused(&["demo", "--out", s(&out)], &["the output folder"]);
    refused(
        &[
            "replay",
            &repo("tests/logs/toy-planner.csv"),
            "--out",
            s(&out),
        ],
        &["the output folder"],
    );
}

#[test]
fn a_replay_that_differs_from_its_recording_fails_and_figures_do_not_collide() {
    let dir = scratch("differs");
    let text = std::fs::read_to_string(repo("tests/logs/toy-planner.csv")).unwrap();
    // One recorded joint position changed in the 50th sample.
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let header = lines.iter().position(|l| l.starts_with("t,")).unwrap();
    let q0 = lines[header].split(',').position(|c| c == "q.0").unwrap();
    let mut row: Vec<String> = lines[header + 50].split(',').map(str::to_string).collect();
    row[q0] = format!("{}", row[q0].parse::<f64>().unwrap() + 1e-3);
    lines[header + 50] = row.join(",");
    let bad = dir.join("run.1.csv");
    std::fs::write(&bad, lines.join("\n")).unwrap();
    std::fs::copy(repo("tests/logs/toy-planner.csv"), dir.join("run.2.csv")).unwrap();
    let out = dir.join("out");
    let (code, o, e) = bounded(
        &[
            "replay",
            s(&bad),
            s(&dir.join("run.2.csv")),
            "--out",
            s(&out),
        ],
        60,
    );
    assert_eq!(code, 1, "{o}{e}");
    assert!(o.contains("DIFFERS from the recording at sample 49"), "{o}");
    assert!(e.contains("1 replay(s) differ from their recording"), "{e}");
    // Both logs' figures, under names of their own (run.1 and run.2 both became run.svg).
    let svgs = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|f| f.ok())
        .filter(|f| f.file_name().to_string_lossy().ends_with(".svg"))
        .count();
    assert_eq!(svgs, 2, "{o}");
}

#[test]
fn sigterm_ends_a_session_like_ctrl_c_and_its_log_is_whole() {
    let dir = scratch("sigterm");
    let log = dir.join("session.csv");
    let child = Command::new(env!("CARGO_BIN_EXE_spin-sa"))
        .args([
            "teleop",
            "--scene",
            "toy",
            "--input",
            &format!("log:{}", repo("tests/logs/toy-planner.csv")),
            "--backend",
            "kinematic",
            "--log",
            s(&log),
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let killed = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("termination signal"),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(log.exists(), "the log is written");
    let mut partial = log.as_os_str().to_owned();
    partial.push(".partial");
    assert!(!Path::new(&partial).exists(), "no partial log left");
}

#[test]
fn a_scene_given_twice_is_refused() {
    refused(
        &["eval", "--scenes", "toy,toy"],
        &["scene 'toy' is given twice"],
    );
}

#[test]
fn replay_results_are_not_written_among_the_logs() {
    let dir = scratch("among");
    std::fs::copy(repo("tests/logs/toy-planner.csv"), dir.join("a.csv")).unwrap();
    refused(
        &["replay", s(&dir), "--out", s(&dir)],
        &["is where the logs are", "choose another folder"],
    );
    refused(
        &["replay", s(&dir.join("a.csv")), "--out", s(&dir)],
        &["is where the logs are"],
    );
    // Elsewhere it is fine, and the folder replays again afterwards.
    let out = dir.join("out");
    let (code, o, e) = bounded(&["replay", s(&dir), "--out", s(&out)], 60);
    assert_eq!(code, 0, "{o}{e}");
    let (code, o, e) = bounded(&["replay", s(&dir)], 60);
    assert_eq!(code, 0, "{o}{e}");
}

#[test]
fn an_interrupted_demo_leaves_no_old_belief_beside_a_new_log() {
    let dir = scratch("pair");
    std::fs::write(dir.join("belief.csv"), "t,old\n").unwrap();
    // The session log cannot be written (a partial one is in the way): the run stops there.
    std::fs::write(dir.join("session.csv.partial"), "").unwrap();
    demo_refused(&dir, &["session.csv.partial"]);
    assert!(
        !dir.join("belief.csv").exists(),
        "the previous run's belief.csv would pair with whatever log comes next"
    );
}

#[test]
fn one_run_per_output_folder_and_no_stale_figures() {
    let dir = scratch("lock");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    // A figure an earlier run wrote and this one will not (PT alone has no belief).
    std::fs::write(out.join("belief.svg"), "<svg>old</svg>").unwrap();
    let args = small_eval(&out);
    let (code, o, e) = bounded(&args, 60);
    assert_eq!(code, 0, "{o}{e}");
    assert!(!out.join("belief.svg").exists(), "the stale figure is gone");
    assert!(out.join("tsr.svg").exists() && !out.join(".spin.lock").exists());
    // Another run holds the folder (this test's own process stands in for it).
    let me = std::process::id();
    std::fs::write(out.join(".spin.lock"), format!("{me}\n")).unwrap();
    let held = format!("another run is writing this folder (process {me})");
    refused(&args, &[&held]);
    assert!(out.join("tsr.svg").exists(), "its files untouched");
    // A lock left by a process that is gone is taken over.
    std::fs::write(out.join(".spin.lock"), "999999999\n").unwrap();
    let (code, o, e) = bounded(&args, 60);
    assert_eq!(code, 0, "{o}{e}");
}

#[test]
fn inputs_at_a_scale_no_robot_or_session_has_are_refused_at_once() {
    let dir = scratch("scale");
    // A 10 000-link chain.
    let mut urdf = String::from("<robot name=\"long\"><link name=\"l0\"/>");
    for k in 1..10_000 {
        urdf.push_str(&format!(
            "<link name=\"l{k}\"/><joint name=\"j{k}\" type=\"fixed\"><parent link=\"l{}\"/><child link=\"l{k}\"/></joint>",
            k - 1
        ));
    }
    urdf.push_str("</robot>");
    let path = dir.join("long.urdf");
    std::fs::write(&path, urdf).unwrap();
    refused(&["inspect", s(&path)], &["10000 links", "at most 1024"]);
    // A log header of 100 000 columns.
    let mut header: Vec<String> = ["t", "x", "y", "z", "roll", "pitch", "yaw"]
        .iter()
        .map(|c| c.to_string())
        .collect();
    header.extend((0..100_000).map(|k| format!("c{k}")));
    let log = dir.join("wide.csv");
    std::fs::write(&log, format!("{}\n", header.join(","))).unwrap();
    let started = std::time::Instant::now();
    refused(
        &["replay", s(&log), "--scene", "toy"],
        &["100007 columns", "at most 1024"],
    );
    assert!(started.elapsed().as_secs_f64() < 5.0);
    // A million random variants: refused by the argument parser (exit 2).
    let (code, _, err) = bounded(&["eval", "--randomize", "1000000"], 30);
    assert!(code == 2 && err.contains("1000000"), "exit {code}: {err}");
}

/// Waits (up to a minute) until the journal at `path` holds a row.
fn wait_for_rows(path: &std::path::Path) {
    let started = std::time::Instant::now();
    while started.elapsed().as_secs() < 60 {
        let rows = std::fs::read_to_string(path).map_or(0, |t| t.lines().count().saturating_sub(1));
        if rows > 0 {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    panic!("no row in {} after a minute", path.display());
}

#[test]
fn an_eval_stopped_early_writes_what_finished_and_says_so() {
    let dir = scratch("stopped");
    let out = dir.join("out");
    // The default grid (1080 episodes: eight methods), stopped once some of its episodes have finished.
    let child = Command::new(env!("CARGO_BIN_EXE_spin-sa"))
        .args(["eval", "--out", s(&out)])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Once some episodes have finished (their rows are in the journal), whatever the load.
    wait_for_rows(&out.join("episodes.journal"));
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let done = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(1), "{err}");
    assert!(
        err.contains("stopped early") && err.contains("of 1080 episodes"),
        "{err}"
    );
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.starts_with("> **Stopped early**"), "{summary:.300}");
    let rows = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let n = rows.lines().count() - 1;
    assert!(n > 0 && n < 1080, "{n} rows");
    assert!(!out.join(".spin.lock").exists());
}

#[test]
fn an_eval_killed_mid_run_resumes_to_the_outputs_of_one_that_never_stopped() {
    let dir = scratch("resumed");
    let grid = ["eval", "--scenes", "toy,l-toy", "--seeds", "3", "--out"];
    let whole = dir.join("whole");
    let (code, _, err) = bounded(&[&grid[..], &[s(&whole)]].concat(), 300);
    assert_eq!(code, 0, "{err}");
    assert!(
        !whole.join("episodes.journal").exists(),
        "the journal is removed once done"
    );
    // The same grid killed outright (no handler runs) part of the way through.
    let out = dir.join("killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_spin-sa"))
        .args([&grid[..], &[s(&out)]].concat())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    wait_for_rows(&out.join("episodes.journal"));
    child.kill().unwrap();
    child.wait().unwrap();
    let journal = std::fs::read_to_string(out.join("episodes.journal")).unwrap();
    let kept = journal.lines().count() - 1;
    assert!(kept > 0 && kept < 648, "{kept} rows in the journal");
    assert!(!out.join("results.csv").exists());
    // A record cut short by the kill (as a write torn at any byte would leave it).
    let torn = format!("{journal},toy,PT,myop");
    std::fs::write(out.join("episodes.journal"), torn).unwrap();
    // Without --resume the journal is neither used nor thrown away.
    let (code, _, err) = bounded(&[&grid[..], &[s(&out)]].concat(), 60);
    assert!(code == 1 && err.contains("--resume"), "exit {code}: {err}");
    // Another grid's journal is refused.
    let (code, _, err) = bounded(
        &[
            "eval",
            "--scenes",
            "toy",
            "--seeds",
            "3",
            "--resume",
            "--out",
            s(&out),
        ],
        60,
    );
    assert!(
        code == 1 && err.contains("another evaluation"),
        "exit {code}: {err}"
    );
    let (code, _, err) = bounded(&[&grid[..], &[s(&out), "--resume"]].concat(), 300);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains(&format!("{kept} of 648 episodes are in")),
        "{err}"
    );
    let mut names: Vec<_> = std::fs::read_dir(&whole)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    assert_eq!(names.len(), 14, "{names:?}");
    for name in names {
        let (a, b) = (whole.join(&name), out.join(&name));
        assert!(
            std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
            "{} differs from the uninterrupted run's",
            b.display()
        );
    }
    assert!(!out.join("episodes.journal").exists());
}

#[test]
fn shards_of_a_grid_merge_to_the_one_machine_outputs_byte_for_byte() {
    let dir = scratch("shards");
    // Two settings of a sweep (rows are written setting by setting), six operators, a
    // belief figure whose episodes fall in different shards: 48 episodes.
    let grid = [
        "eval",
        "--scenes",
        "toy",
        "--methods",
        "PT,B-SPIN",
        "--likelihoods",
        "myopic",
        "--sweep",
        "belief.user_threshold=0.6,0.3",
        "--out",
    ];
    let run = |out: &Path, extra: &[&str]| {
        let (code, _, err) = bounded(&[&grid[..], &[s(out)], extra].concat(), 300);
        assert_eq!(code, 0, "{err}");
        err
    };
    let whole = dir.join("whole");
    run(&whole, &[]);
    let shard = |i: usize| dir.join(format!("shard-{i}"));
    for i in 1..=3 {
        let err = run(&shard(i), &["--shard", &format!("{i}/3")]);
        assert!(err.contains(&format!("shard {i}/3 done")), "{err}");
        let summary = std::fs::read_to_string(shard(i).join("summary.md")).unwrap();
        assert!(
            summary.starts_with(&format!("> **Shard {i}/3**: 16 of the grid's 48 episodes")),
            "{summary:.200}"
        );
        assert!(
            shard(i).join("shard.json").exists() && !shard(i).join("episodes.journal").exists()
        );
    }
    let merge = |dirs: &[PathBuf], out: &Path| {
        let mut args = vec!["eval", "merge"];
        args.extend(dirs.iter().map(|d| s(d)));
        args.extend(["--out", s(out)]);
        bounded(&args, 60)
    };
    let merged = dir.join("merged");
    let (code, out, err) = merge(&[shard(3), shard(1), shard(2)], &merged);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("48 episodes merged from 3 shards"), "{out}");
    let names = |d: &Path| {
        let mut n: Vec<_> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        n.sort();
        n
    };
    assert_eq!(names(&whole).len(), 14, "{:?}", names(&whole));
    assert_eq!(names(&whole), names(&merged));
    for name in names(&whole) {
        assert!(
            std::fs::read(whole.join(&name)).unwrap() == std::fs::read(merged.join(&name)).unwrap(),
            "{name:?} of the merged shards differs from the one-machine run's"
        );
    }
    // What merge refuses, each with the folder and the reason.
    let refused = |dirs: &[PathBuf], needle: &str| {
        let (code, _, err) = merge(dirs, &dir.join("refused"));
        assert!(code == 1 && err.contains(needle), "exit {code}: {err}");
    };
    refused(&[shard(1), shard(2)], "shard 3/3 missing");
    let (code, _, err) = merge(&[shard(1), shard(2), shard(3)], &shard(2));
    assert!(
        code == 1 && err.contains("is the shard folder"),
        "exit {code}: {err}"
    );
    assert!(shard(2).join("shard.journal").exists());
    refused(
        &[shard(1), shard(2), shard(2), shard(3)],
        "shard 2/3 is given twice",
    );
    refused(&[shard(1), whole.clone(), shard(3)], "shard.json");
    let other = dir.join("other");
    let (code, _, err) = bounded(
        &[
            "eval",
            "--scenes",
            "toy",
            "--methods",
            "PT",
            "--shard",
            "2/3",
            "--out",
            s(&other),
        ],
        120,
    );
    assert_eq!(code, 0, "{err}");
    refused(
        &[shard(1), other.clone(), shard(3)],
        "another grid fingerprint",
    );
    let rows = shard(2).join("shard.journal");
    let text = std::fs::read_to_string(&rows).unwrap();
    let cut = text
        .lines()
        .take(5)
        .map(|l| format!("{l}\n"))
        .collect::<String>();
    std::fs::write(&rows, cut).unwrap();
    refused(
        &[shard(1), shard(2), shard(3)],
        "4 rows, the shard has 16 episodes",
    );
    std::fs::write(&rows, &text[..text.len() - 3]).unwrap();
    refused(&[shard(1), shard(2), shard(3)], "cut short");
    // An episode given twice (its key is its identity) is refused before anything runs.
    let (code, _, err) = bounded(&["eval", "--methods", "PT,pt", "--out", s(&other)], 30);
    assert!(
        code == 1 && err.contains("'PT' is given twice"),
        "exit {code}: {err}"
    );
    let (code, _, err) = bounded(&[&grid[..], &[s(&other), "--shard", "4/3"]].concat(), 30);
    assert!(code == 2 && err.contains("I/N"), "exit {code}: {err}");
}

#[test]
fn a_robot_at_the_link_limit_is_inspected_and_checked_in_seconds_with_output_to_match() {
    let dir = scratch("link-limit");
    // 1024 links, 1023 revolute joints, each with a collision box: the largest robot loaded.
    let mut urdf = String::from(
        "<robot name=\"long\"><link name=\"l0\"><collision><geometry><box size=\"0.05 0.05 0.05\"/></geometry></collision></link>",
    );
    for k in 1..1024 {
        urdf.push_str(&format!(
            "<link name=\"l{k}\"><inertial><mass value=\"0.1\"/><inertia ixx=\"1e-3\" iyy=\"1e-3\" izz=\"1e-3\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial><collision><geometry><box size=\"0.05 0.05 0.05\"/></geometry></collision></link><joint name=\"j{k}\" type=\"revolute\"><origin xyz=\"0 0 0.01\"/><parent link=\"l{}\"/><child link=\"l{k}\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>",
            k - 1
        ));
    }
    urdf.push_str("</robot>");
    std::fs::write(dir.join("long.urdf"), urdf).unwrap();
    let home = format!("[{}]", vec!["0.0"; 1023].join(","));
    std::fs::write(
        dir.join("long.toml"),
        format!("urdf = \"long.urdf\"\ntcp = \"l1023\"\nhome = {home}\n"),
    )
    .unwrap();
    let scene = dir.join("scene.toml");
    std::fs::write(
        &scene,
        format!("name = \"long\"\nrobot = \"long.toml\"\nstart = {home}\n[[obstacle]]\nname = \"wall\"\nshape = \"box\"\nsize = [0.1, 0.1, 0.1]\nxyz = [2, 0, 0]\n"),
    )
    .unwrap();
    // A line per joint and link (1.7 MB; 10 000 links printed 151 MB before the limit).
    let (code, out, err) = bounded(&["inspect", s(&dir.join("long.urdf"))], 60);
    assert_eq!(code, 0, "{err}");
    assert!(out.len() < 4 << 20, "{} bytes", out.len());
    // The scene check: 3 s here in release; the 7133 home-overlapping link pairs are one
    // warning, not 7133 lines.
    let started = std::time::Instant::now();
    let (code, out, err) = bounded(&["scene", "check", s(&scene)], 120);
    assert_eq!(code, 0, "{err}");
    assert!(started.elapsed().as_secs_f64() < 60.0);
    assert!(out.lines().count() < 20 && out.len() < 4096, "{out:.2000}");
    assert!(out.contains("link pairs whose spheres overlap"), "{out}");
}

/// An evaluation whose executable file is removed while it runs (as `cargo build` replaces
/// it) still hashes its own build and finishes: the hash reads `/proc/self/exe`. Before, the
/// path read back as "… (deleted)" and the run failed.
#[test]
fn an_eval_whose_program_file_is_replaced_while_it_runs_finishes() {
    let dir = scratch("exe-replaced");
    let copy = dir.join("spin-sa-copy");
    std::fs::copy(env!("CARGO_BIN_EXE_spin-sa"), &copy).unwrap();
    let out = dir.join("eval");
    let child = Command::new(&copy)
        .args(small_eval(&out))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run the copy");
    // The program is running (spawn returns once it is exec'd); its file goes away.
    std::fs::remove_file(&copy).unwrap();
    let done = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&done.stderr);
    assert!(done.status.success(), "{err}");
    assert!(out.join("results.csv").exists(), "{err}");
}
