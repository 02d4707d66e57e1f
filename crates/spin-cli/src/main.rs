//! `spin-sa`: the command-line front end of SPIN.

mod bench;
mod choice;
mod dataset;
mod demo;
mod eval;
mod inspect;
mod lerobot;
#[cfg(feature = "rerun")]
mod recording;
mod replay;
mod robomimic;
mod robot;
mod scene;
mod study;
mod teleop;

use clap::{Parser, Subcommand};
use std::path::Path;
use std::process::ExitCode;

/// SPIN: geometry-aware probabilistic shared autonomy with Riemannian Motion Policies.
#[derive(Parser)]
#[command(name = "spin-sa", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one assisted episode: the bundled Panda on shelf-l, a synthetic operator, B-SPIN
    /// (the defaults); prints the outcome and metrics and writes the belief over time.
    Demo(demo::Args),
    /// Compare the arbitration methods: scenes × methods × operators × action spaces × seeds,
    /// in parallel; writes results.csv (one row per episode) and summary.md.
    Eval(eval::Args),
    /// Print a robot's joints, limits, masses, link tree and TCP pose.
    ///
    /// With --q, also the TCP pose, its Jacobian, the mass matrix and the bias forces at that
    /// configuration (and --qd). Example: spin-sa inspect robots/panda.urdf --q 0,-0.785,0,-2.356,0,1.571,0.785,0.02,0.02
    Inspect(inspect::Args),
    /// Time the kinematics and dynamics kernels on a robot (median ns per call).
    ///
    /// Kernels: fk (forward kinematics), jacobians (all joint Jacobians), jacobian_dot_qdot
    /// (velocity kinematics + J̇q̇ of the TCP), rnea, crba, aba. Build with --release: debug
    /// timings are meaningless.
    Bench(bench::Args),
    /// Teleoperate the simulated arm: SpaceMouse (hidraw or spacenavd), keyboard, or a log
    /// played in real time; controller and simulation at 1 kHz; writes the session log.
    ///
    /// Keys (keyboard input): w/s a/d r/f move along x/y/z (base frame), u/o i/k j/l roll,
    /// pitch, yaw; +/- speed; space grasp; c confirm the target the tool points at or heads to
    /// and n the next target in the belief's order (E-SPIN: evidence, not a mode); t
    /// assistance on/off; m next method; backspace reset; q, Esc or Ctrl-C quit. Example: spin-sa teleop --scene shelf-l --method B-SPIN
    Teleop(teleop::Args),
    /// Replay input logs through a method (or all eight) at the logs' own timing; prints the
    /// metrics, verifies a session replayed under its own method, writes results and plots.
    ///
    /// Example: spin-sa replay out/demo/session.csv --method all --out out/replay
    Replay(replay::Args),
    /// Scene files: validate, report reachability and clearances.
    #[command(subcommand)]
    Scene(scene::Command),
    /// Robot files: write one for a bare URDF, report the fitted collision spheres.
    #[command(subcommand)]
    Robot(robot::Command),
    /// User studies: plan one (a balanced Latin-square order per participant), run a
    /// participant through it (teleoperation, NASA-TLX and SUS in the terminal; resumable),
    /// analyse it (Friedman, Wilcoxon with Holm, effect sizes).
    #[command(subcommand)]
    Study(study::Command),
    /// Export sessions as training datasets: each log replayed under its recorded settings,
    /// its trace written out.
    #[command(subcommand)]
    Export(replay::Export),
}

/// Writes the Rerun recording of `trace` to `path`, or says how to get the feature.
pub fn write_recording(
    path: &Path,
    scene: &spin_scene::Scene,
    trace: &spin_session::episode::Trace,
    models_user: bool,
) -> Result<(), String> {
    let hypotheses: Vec<String> = models_user
        .then(|| "user".to_string())
        .into_iter()
        .chain(scene.targets.iter().map(|t| t.name.clone()))
        .collect();
    #[cfg(feature = "rerun")]
    {
        recording::write_trace(path, scene, trace, hypotheses)
    }
    #[cfg(not(feature = "rerun"))]
    {
        let _ = (path, scene, trace, hypotheses);
        Err(NO_RERUN.into())
    }
}

/// Writes the Rerun recording of a robot's collision spheres over its geometry to `path`, or
/// says how to get the feature.
pub fn write_sphere_recording(path: &Path, model: &spin_scene::RobotModel) -> Result<(), String> {
    #[cfg(feature = "rerun")]
    {
        recording::write_spheres(path, model)
    }
    #[cfg(not(feature = "rerun"))]
    {
        let _ = (path, model);
        Err(NO_RERUN.into())
    }
}

/// What `--rerun` says in a build without the feature.
#[cfg(not(feature = "rerun"))]
pub const NO_RERUN: &str = "this spin was built without Rerun recordings: rebuild with `--features rerun` (the Rerun SDK takes 6–10 minutes to build), e.g. cargo run --release -p spin-cli --features rerun -- demo --rerun out/demo/demo.rrd";

pub use spin_eval::plan::scene_path;

/// The bundled Panda, built into the binary so `spin-sa` works from any directory.
const DEFAULT_ROBOT: &str = include_str!("../../../robots/panda.urdf");
const DEFAULT_ROBOT_NAME: &str = "robots/panda.urdf (built in)";

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo(args) => demo::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Inspect(args) => inspect::run(args),
        Command::Bench(args) => bench::run(args),
        Command::Scene(command) => scene::run(command),
        Command::Robot(command) => robot::run(command),
        Command::Teleop(args) => teleop::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Export(export) => replay::export(export),
        Command::Study(command) => study::run(command),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {}", printable(&message, MAX_ERROR));
            ExitCode::FAILURE
        }
    }
}

/// The longest error message printed (bytes): an error quoting a 50 MB field printed 50 MB.
const MAX_ERROR: usize = 4000;

/// `text` safe for a terminal: control characters other than newline, carriage return and
/// tab shown escaped (`\u{1b}`: a scene name or log metadata could carry escape sequences),
/// and cut after `limit` bytes with the length of the rest.
pub fn printable(text: &str, limit: usize) -> String {
    let mut out = String::with_capacity(text.len().min(limit) + 32);
    for (i, c) in text.char_indices() {
        if i >= limit {
            let _ = std::fmt::Write::write_fmt(
                &mut out,
                format_args!("… ({} more bytes)", text.len() - i),
            );
            break;
        }
        if c.is_control() && !matches!(c, '\n' | '\r' | '\t') {
            out.extend(c.escape_unicode());
        } else {
            out.push(c);
        }
    }
    out
}

/// Parses a joint vector given as `a,b,c` (commas and/or spaces) of length `n`.
pub fn parse_vector(what: &str, text: &str, n: usize) -> Result<Vec<f64>, String> {
    let values = text
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("{what}: '{s}' is not a finite number"))
        })
        .collect::<Result<Vec<f64>, String>>()?;
    if values.len() != n {
        return Err(format!(
            "{what} has {} values but the robot has {n} degrees of freedom",
            values.len()
        ));
    }
    Ok(values)
}

/// Loads the robot at `path`, or the bundled Panda; returns it with the name to show.
pub fn load_robot(path: Option<&Path>) -> Result<(spin_model::Robot, String), String> {
    let robot = match path {
        Some(p) => spin_model::Robot::from_urdf_file(p),
        None => spin_model::Robot::from_urdf_str_at(DEFAULT_ROBOT, Path::new(DEFAULT_ROBOT_NAME)),
    };
    let shown = path.map_or(DEFAULT_ROBOT_NAME.to_string(), |p| p.display().to_string());
    robot.map(|r| (r, shown)).map_err(|e| e.to_string())
}

/// The tool link: `--tcp` if given, else the first link whose name ends in "tcp", else the
/// last link in depth-first order (a leaf).
pub fn tcp_link(robot: &spin_model::Robot, name: Option<&str>) -> Result<usize, String> {
    match name {
        Some(n) => robot
            .link_index(n)
            .ok_or_else(|| format!("unknown link '{n}'")),
        None => Ok(robot
            .links()
            .iter()
            .position(|l| l.name.ends_with("tcp"))
            .unwrap_or(robot.links().len() - 1)),
    }
}

/// Writes the command's output to stdout ([`printable`]: control characters escaped); a
/// closed pipe (`spin … | head`) is not an error.
pub fn emit(text: &str) -> Result<(), String> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let text = printable(text, usize::MAX);
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(format!("cannot write the output: {e}"))
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn printable_escapes_control_characters_and_cuts_long_text() {
        assert_eq!(
            super::printable("scene '\u{1b}[2Jx'\tok\n", 100),
            "scene '\\u{1b}[2Jx'\tok\n"
        );
        let long = "a".repeat(10_000);
        let cut = super::printable(&long, 4000);
        assert!(cut.starts_with(&"a".repeat(4000)) && cut.ends_with("… (6000 more bytes)"));
    }
}
