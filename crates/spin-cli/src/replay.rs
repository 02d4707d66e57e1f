//! `spin-sa replay`: feed input logs through the controller and a simulator at the logs' own
//! timing, and report the metrics per method.

use crate::{choice, emit, scene_path};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use spin_assist::geodesic::GeodesicField;
use spin_assist::{Attractor, Controller, Likelihood, Method};
use spin_io::log::{self, InputLog, ReadOptions};
use spin_io::mapping::Mapping;
use spin_rmp::ActionSpace;
use spin_scene::Scene;
use spin_session::episode::Outcome;
use spin_session::input::Verification;
use spin_session::replay::{replay, Replay, ReplaySpec};
use spin_session::spec::{self, fnv1a, LogChoices, Resolved};
use spin_session::{Params, SessionSpec};
use spin_sim::BackendKind;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;

/// How a log is read: the options of every command that reads one (`replay`, `export`,
/// `teleop --input log:FILE`).
#[derive(clap::Args, Clone, Debug)]
pub struct LogReading {
    /// The log's axes are raw device counts: divide by this (e.g. 350) and clip to [−1, 1].
    /// For a bag: the device's full scale its counts are divided by (default 350, as SPIN's
    /// own HID reading).
    #[arg(long, value_name = "COUNTS")]
    raw_scale: Option<f64>,
    /// A bag's input topic. Default: its one sensor_msgs/Joy topic, else its one
    /// geometry_msgs/Twist or TwistStamped topic.
    #[arg(long)]
    topic: Option<String>,
    /// The full_scale parameter spacenav_node ran with when the bag was recorded (its axes
    /// are spacenavd counts divided by it).
    #[arg(long, value_name = "COUNTS", default_value_t = spin_io::log::rosbag::SPACENAV_FULL_SCALE)]
    spacenav_full_scale: f64,
    /// Skip and count malformed lines (bag messages) instead of failing. A recorded state
    /// that starts late, comes back or changes shape is still an error.
    #[arg(long)]
    lenient: bool,
}

impl LogReading {
    /// Whether any option differs from its default.
    pub fn is_set(&self) -> bool {
        self.raw_scale.is_some()
            || self.topic.is_some()
            || self.spacenav_full_scale != spin_io::log::rosbag::SPACENAV_FULL_SCALE
            || self.lenient
    }

    /// What a reader in lenient mode skipped of the log at `path`, in a line; `None` when
    /// nothing was.
    pub fn skipped_note(path: &std::path::Path, skipped: &[log::Skipped]) -> Option<String> {
        let first = skipped.first()?;
        Some(format!(
            "{}: skipped {} malformed line(s) (--lenient), the first: line {}: {}",
            path.display(),
            skipped.len(),
            first.line,
            first.reason
        ))
    }

    /// As spin-io's read options.
    pub fn options(&self) -> ReadOptions {
        ReadOptions {
            lenient: self.lenient,
            raw_scale: self.raw_scale,
            topic: self.topic.clone(),
            spacenav_full_scale: Some(self.spacenav_full_scale),
        }
    }
}

#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("dataset").multiple(true)))]
pub struct Args {
    /// Logs to replay: SPIN's (.csv, .jsonl, .mcap), other tools' CSV, or ROS 2 bags (a
    /// bag directory with its metadata.yaml, or a bare .mcap or .db3 file, of
    /// sensor_msgs/Joy or geometry_msgs/Twist[Stamped] from spacenav_node); or folders of
    /// them (replayed in parallel).
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// Scene: a bundled scene's name or a scene file. Default: the scene the log names.
    #[arg(long)]
    scene: Option<String>,
    /// Method(s) to replay through (comma-separated), or "all". Default: the recorded one.
    /// Another method than the recorded one is an open-loop counterfactual: the person
    /// reacted to the original run, not to this one.
    #[arg(long, value_delimiter = ',', value_parser = choice::or::<Method>("all"))]
    method: Vec<Option<Method>>,
    /// Likelihood of the inferring methods. Default: recorded, else the parameter file's.
    #[arg(long, value_parser = choice::one::<Likelihood>())]
    likelihood: Option<Likelihood>,
    /// Action space. Default: recorded, else translation.
    #[arg(long, value_parser = choice::one::<ActionSpace>())]
    action_space: Option<ActionSpace>,
    /// Backend (rapier: success = the true target lifted). Default: recorded, else kinematic.
    #[arg(long, value_parser = choice::one::<BackendKind>())]
    backend: Option<BackendKind>,
    /// Device mapping preset (see crates/spin-io/presets.toml). Default: recorded, else spin.
    #[arg(long)]
    mapping: Option<String>,
    /// A presets file of your own to take --mapping and --log-convention from.
    #[arg(long, value_name = "FILE")]
    mapping_file: Option<PathBuf>,
    /// The convention the log's axis columns are in, as a preset name: a log written by
    /// another tool (pyspacemouse, robosuite) is converted back to device axes with it.
    /// Default: device axes (SPIN's own logs).
    #[arg(long, value_name = "PRESET")]
    log_convention: Option<String>,
    #[command(flatten)]
    reading: LogReading,
    /// A parameter file instead of the bundled params/spin.toml.
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// Output folder: results.csv (one row per log and method) and one figure per replay
    /// (belief over time, tool path, operator vs executed velocity; SVG and PNG). Without
    /// it a replay keeps no per-sample trace (a 10⁶-row log through every method runs in
    /// about 200 MB); with it, a trace per replay running at once (~0.5 KB a sample),
    /// thinned to a figure's 6000 points once it is done.
    #[arg(long)]
    out: Option<PathBuf>,
    /// With --out: also a Rerun recording (.rrd) per replay (build with --features rerun);
    /// the whole trace of every replay is kept for it until the end.
    #[arg(long, requires = "out")]
    rerun: bool,
    /// Also write the replays as a LeRobot dataset (v3.0) in this new folder: one episode
    /// per replay, frames at --fps; observation.state = q, q̇, tool pose; action = the joint
    /// position target (q at the next frame); the operator's twist, the raw device sample,
    /// the belief and the leaf weights as observation.* features. Every replay's whole
    /// trace is kept until the end.
    #[arg(long, value_name = "DIR", group = "dataset")]
    lerobot: Option<PathBuf>,
    /// Also write the replays as a robomimic dataset in this new HDF5 file: one demo per
    /// replay, frames at --fps; actions = the joint position target, states = [q, q̇],
    /// sparse rewards, obs/ and next_obs/ (joints, tool pose, the operator's twist, the raw
    /// device sample, belief, weights). Every replay's whole trace is kept until the end.
    #[arg(long, value_name = "FILE", group = "dataset")]
    robomimic: Option<PathBuf>,
    /// The datasets' frame rate (frames a second): the trace is sampled at it by zero-order
    /// hold.
    #[arg(long, default_value_t = 30.0, requires = "dataset")]
    fps: f64,
    /// The task text of every episode in a dataset. Default: "pick up the TARGET" (the
    /// scene's true target), or the scene's name.
    #[arg(long, requires = "dataset")]
    task: Option<String>,
}

impl Args {
    /// Whether a dataset is written (every replay's whole trace is kept for it).
    fn writes_dataset(&self) -> bool {
        self.lerobot.is_some() || self.robomimic.is_some()
    }
}

/// `spin-sa export`: the formats.
#[derive(clap::Subcommand)]
pub enum Export {
    /// A LeRobot dataset (v3.0): one episode per log, replayed under its recorded method,
    /// scene and backend (a SPIN session bit for bit). Features: observation.state (q, q̇,
    /// tool position and quaternion), action (the joint position target: q at the next
    /// frame), observation.operator (the mapped twist), observation.device and
    /// observation.buttons (the raw sample), observation.belief, observation.weights.
    ///
    /// Example: spin-sa export lerobot out/teleop/ --out datasets/shelf-l
    Lerobot(ExportArgs),
    /// A robomimic dataset (one HDF5 file, robomimic's layout): one demo per log, replayed as
    /// for lerobot. actions (the joint position target), states ([q, q̇]), rewards (sparse:
    /// 1 at the end of a success), dones, obs/ and next_obs/ (robot0_joint_pos,
    /// robot0_joint_vel, robot0_eef_pos, robot0_eef_quat, operator_twist, device, buttons,
    /// belief, weights), mask/train. Written by hdf5-pure (pure Rust): h5py and robomimic read
    /// it; env_args has no environment type, so train without rollouts.
    ///
    /// Example: spin-sa export robomimic out/teleop/ --out datasets/shelf-l.hdf5
    #[command(alias = "hdf5")]
    Robomimic(ExportArgs),
}

/// What `spin-sa export lerobot|robomimic` takes.
#[derive(clap::Args)]
pub struct ExportArgs {
    /// Logs (every format `replay` reads), or folders of them.
    #[arg(required = true)]
    logs: Vec<PathBuf>,
    /// The dataset (new): a folder for lerobot, a file (.hdf5) for robomimic.
    #[arg(long)]
    out: PathBuf,
    /// Frames a second: each replay's trace is sampled at this rate by zero-order hold.
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// The task text of every episode. Default: "pick up the TARGET" (the scene's true
    /// target), or the scene's name.
    #[arg(long)]
    task: Option<String>,
    /// Scene, for logs that name none (a bag's). Default: the scene each log names.
    #[arg(long)]
    scene: Option<String>,
    /// Method to replay through (another than the recorded one is an open-loop
    /// counterfactual; a bag records none). Default: the recorded one.
    #[arg(long, value_parser = choice::one::<Method>())]
    method: Option<Method>,
    #[command(flatten)]
    reading: LogReading,
    /// A parameter file instead of the bundled params/spin.toml.
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
}

/// `spin-sa export`: the replay of the logs, written as the dataset asked for.
pub fn export(export: Export) -> Result<(), String> {
    let (e, robomimic) = match export {
        Export::Lerobot(e) => (e, false),
        Export::Robomimic(e) => (e, true),
    };
    let out = Some(e.out);
    run(Args {
        logs: e.logs,
        scene: e.scene,
        method: e.method.map(Some).into_iter().collect(),
        likelihood: None,
        action_space: None,
        backend: None,
        mapping: None,
        mapping_file: None,
        log_convention: None,
        reading: e.reading,
        params: e.params,
        out: None,
        rerun: false,
        lerobot: out.clone().filter(|_| !robomimic),
        robomimic: out.filter(|_| robomimic),
        fps: e.fps,
        task: e.task,
    })
}

/// The logs named by `paths`: a bag directory is one log; other folders are expanded to
/// the logs in them (.csv, .jsonl, .ndjson, .mcap, .db3 files and bag directories), sorted.
fn expand(paths: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() && !spin_io::log::rosbag::is_bag_dir(p) {
            let mut found: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| format!("{}: {e}", p.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    spin_io::log::rosbag::is_bag_dir(f)
                        || f.is_file()
                            && f.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                                ["csv", "jsonl", "ndjson", "mcap", "db3"].contains(&e)
                            })
                })
                .collect();
            if found.is_empty() {
                return Err(format!(
                    "{}: no logs in this folder (.csv, .jsonl, .ndjson, .mcap, .db3, or rosbag2 \
                     bag directories)",
                    p.display()
                ));
            }
            found.sort();
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// One log, read and resolved.
struct Job {
    path: PathBuf,
    log: InputLog,
    skipped: usize,
    scene_path: PathBuf,
    scene: Scene,
    /// Its settings: the options given, else what it recorded.
    resolved: Resolved,
}

/// One replay's row.
struct Done {
    job: usize,
    method: Method,
    replay: Replay,
    counterfactual: bool,
    differences: Vec<String>,
    wall: f64,
}

pub fn run(args: Args) -> Result<(), String> {
    let files = expand(&args.logs)?;
    refuse_out_among_logs(&args, &files)?;
    for out in args.lerobot.iter().chain(&args.robomimic) {
        crate::dataset::refuse_existing(out)?;
    }
    let presets = spec::presets(args.mapping_file.as_deref())?;
    let _lock = match &args.out {
        Some(dir) => {
            spin_model::files::prepare_output_dir(dir)
                .map_err(|e| format!("{}: {e} (the output folder)", dir.display()))?;
            Some(
                spin_model::files::FolderLock::take(dir)
                    .map_err(|e| format!("{}: {e}", dir.display()))?,
            )
        }
        None => None,
    };
    let params = Params::load(args.params.as_deref())?;
    let (jobs, notes) = read_jobs(&args, files, &presets)?;
    let cells = replay_cells(&args, &jobs)?;
    let bar = ProgressBar::new(cells.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} replays")
            .map_err(|e| e.to_string())?
            .progress_chars("=> "),
    );
    let started = std::time::Instant::now();
    // One geodesic field per log's scene, built by the first replay that needs it and shared
    // by the others (it depends on the scene and the guidance parameters only).
    let fields: Vec<std::sync::OnceLock<Arc<GeodesicField>>> =
        jobs.iter().map(|_| std::sync::OnceLock::new()).collect();
    let context = Context {
        args: &args,
        jobs: &jobs,
        params: &params,
        presets: &presets,
        fields: &fields,
    };
    let done: Vec<Result<Done, String>> = cells
        .par_iter()
        .map(|&(j, method)| {
            let d = context.replay_one(j, method);
            bar.inc(1);
            d
        })
        .collect();
    bar.finish_and_clear();
    let done = done.into_iter().collect::<Result<Vec<_>, _>>()?;
    let wall = started.elapsed().as_secs_f64();
    report(&args, &jobs, &done, &notes, wall)?;
    if args.writes_dataset() {
        write_datasets(&args, &jobs, &done)?;
    }
    Ok(())
}

/// The replays `done` as the datasets asked for: LeRobot ([`crate::lerobot`]), robomimic
/// ([`crate::robomimic`]).
fn write_datasets(args: &Args, jobs: &[Job], done: &[Done]) -> Result<(), String> {
    let mut episodes = Vec::new();
    for d in done {
        let job = &jobs[d.job];
        let trace = d
            .replay
            .trace()
            .ok_or_else(|| format!("{}: the replay kept no trace", job.path.display()))?;
        let scene = &job.scene;
        let task = args
            .task
            .clone()
            .unwrap_or_else(|| match scene.true_target {
                Some(t) => format!("pick up the {}", scene.targets[t].name),
                None => scene.name.clone(),
            });
        episodes.push(crate::dataset::Episode {
            trace,
            task,
            success: matches!(d.replay.result.outcome, Outcome::Success { .. }),
            joints: scene
                .robot
                .robot
                .joints()
                .iter()
                .map(|j| j.name.clone())
                .collect(),
            targets: scene.targets.iter().map(|t| t.name.clone()).collect(),
            source: format!("{} ({})", job.path.display(), d.method.name()),
        });
    }
    let robot = jobs.first().map_or("", |j| j.scene.robot.robot.name());
    if let Some(dir) = &args.lerobot {
        crate::lerobot::write(dir, &episodes, args.fps, robot)?;
        emit(&format!(
            "LeRobot dataset: {} ({} episodes at {} fps)\n",
            dir.display(),
            episodes.len(),
            args.fps
        ))?;
    }
    if let Some(file) = &args.robomimic {
        let scene = jobs.first().map_or("", |j| j.scene.name.as_str());
        let run = crate::robomimic::Run { scene, robot };
        crate::robomimic::write(file, &episodes, args.fps, &run)?;
        emit(&format!(
            "robomimic dataset: {} ({} demos at {} fps)\n",
            file.display(),
            episodes.len(),
            args.fps
        ))?;
    }
    Ok(())
}

/// Results written beside the logs would be read as a log by the next replay of the
/// folder: `--out` among the logs' folders is refused.
fn refuse_out_among_logs(args: &Args, files: &[PathBuf]) -> Result<(), String> {
    let Some(out) = &args.out else {
        return Ok(());
    };
    let same = |a: &std::path::Path, b: &std::path::Path| {
        std::fs::canonicalize(a)
            .ok()
            .zip(std::fs::canonicalize(b).ok())
            .is_some_and(|(a, b)| a == b)
    };
    let folders = args.logs.iter().filter(|p| p.is_dir()).cloned().chain(
        files
            .iter()
            .filter_map(|f| f.parent().map(std::path::Path::to_path_buf)),
    );
    if let Some(f) = folders.into_iter().find(|d| same(d, out)) {
        return Err(format!(
            "--out {} is where the logs are: its results.csv would be read as a log by \
             the next replay of {}; choose another folder",
            out.display(),
            f.display()
        ));
    }
    Ok(())
}

/// Every log read (converted from `--log-convention`), its settings resolved and its scene
/// loaded; and the notes on lines skipped.
fn read_jobs(
    args: &Args,
    files: Vec<PathBuf>,
    presets: &BTreeMap<String, Mapping>,
) -> Result<(Vec<Job>, String), String> {
    let convention = args
        .log_convention
        .as_deref()
        .map(|c| spec::pick(presets, c))
        .transpose()?;
    let options = args.reading.options();
    let choices = LogChoices {
        scene: args.scene.clone(),
        method: None,
        likelihood: args.likelihood.map(|l| l.name().to_owned()),
        action_space: args.action_space.map(|a| a.name().to_owned()),
        backend: args.backend.map(|b| b.name()),
        mapping: args.mapping.clone(),
    };
    let mut jobs = Vec::new();
    let mut notes = String::new();
    for path in files {
        let (mut log, skipped) = log::read(&path, options.clone()).map_err(|e| e.to_string())?;
        spin_session::episode::check_duration(
            &format!("{}: the log's time span", path.display()),
            log.duration().max(1e-3),
        )?;
        if let Some(note) = LogReading::skipped_note(&path, &skipped) {
            let _ = writeln!(notes, "{note}");
        }
        if let Some(c) = convention {
            for s in &mut log.samples {
                s.axes = c.unpermute(&s.axes);
            }
        }
        // The scene hash in the metadata tells whether a recorded name is the same scene.
        let resolved = choices.resolve(&log, &path)?;
        let scene_path = scene_path(&resolved.scene);
        let scene = Scene::load(&scene_path).map_err(|e| e.to_string())?;
        let (scene, note) = resolved
            .with_target(scene)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        if let Some(note) = note {
            let _ = writeln!(notes, "{}: {note}", path.display());
        }
        spec::for_world(spec::pick(presets, &resolved.mapping)?, &scene)?;
        jobs.push(Job {
            path,
            log,
            skipped: skipped.len(),
            scene_path,
            scene,
            resolved,
        });
    }
    Ok((jobs, notes))
}

/// The (log, method) pairs to replay: `--method` (or all), else the recorded method.
fn replay_cells(args: &Args, jobs: &[Job]) -> Result<Vec<(usize, Method)>, String> {
    let mut cells = Vec::new();
    for (j, job) in jobs.iter().enumerate() {
        let recorded = job.log.metadata.get("method");
        let methods: Vec<Method> = if !args.method.is_empty() {
            choice::expand(&args.method, Method::ALL)
        } else {
            vec![Method::parse(recorded.ok_or_else(|| {
                format!(
                    "{}: the log records no method: give --method (or all)",
                    job.path.display()
                )
            })?)
            .map_err(|e| e.to_string())?]
        };
        for m in methods {
            cells.push((j, m));
        }
    }
    Ok(cells)
}

/// What every replay shares.
struct Context<'a> {
    args: &'a Args,
    jobs: &'a [Job],
    params: &'a Params,
    presets: &'a BTreeMap<String, Mapping>,
    fields: &'a [std::sync::OnceLock<Arc<GeodesicField>>],
}

impl Context<'_> {
    /// Replays log `j` through `method`: its session built from the log's settings, the
    /// replay verified against the recording, its trace thinned to what the outputs draw.
    fn replay_one(&self, j: usize, method: Method) -> Result<Done, String> {
        let (args, params, job) = (self.args, self.params, &self.jobs[j]);
        let r = &job.resolved;
        let mapping = spec::for_world(spec::pick(self.presets, &r.mapping)?, &job.scene)?;
        let session = SessionSpec {
            likelihood: r.likelihood.unwrap_or(params.assist.likelihood),
            action_space: r.action_space,
            mapping: &mapping,
            ..SessionSpec::new(&job.scene_path, &job.scene, method, params, r.backend)
        };
        let assist = session.assist();
        let needs_field = assist.likelihood == Likelihood::Geodesic
            || assist.guidance.attractor == Attractor::Geodesic;
        let field = needs_field.then(|| {
            self.fields[j]
                .get_or_init(|| {
                    Arc::new(Controller::geodesic_field(
                        &job.scene,
                        &job.scene.start_tool_pose().trans,
                        &assist,
                    ))
                })
                .clone()
        });
        let t0 = std::time::Instant::now();
        let mut replay = replay(&ReplaySpec {
            session,
            log: &job.log,
            field,
            keep_trace: args.out.is_some() || args.writes_dataset(),
        });
        let wall = t0.elapsed().as_secs_f64();
        let differences = session.differences(&job.log)?;
        let counterfactual = job
            .log
            .metadata
            .get("method")
            .is_some_and(|m| Method::parse(m).ok() != Some(method));
        // Of the trace, keep what the outputs draw: all of it for a Rerun recording, a
        // figure's worth for the figures (none is kept without --out), so memory holds the
        // replays running at once, not all of them.
        if !args.rerun && !args.writes_dataset() {
            replay.result.trace = replay
                .result
                .trace
                .take()
                .map(|t| t.thinned(spin_eval::figures::TRACE_POINTS));
        }
        Ok(Done {
            job: j,
            method,
            differences,
            counterfactual,
            replay,
            wall,
        })
    }
}

fn report(args: &Args, jobs: &[Job], done: &[Done], notes: &str, wall: f64) -> Result<(), String> {
    let mut o = String::from(notes);
    let mut records: Vec<Vec<String>> = vec!["log,method,outcome,tct_s,ts,sparc,al_linear,al_angular,oe_s,min_clearance_m,duration_s,counterfactual,verification,cause"
        .split(',')
        .map(String::from)
        .collect()];
    let mut any_counterfactual = false;
    let mut differing = 0;
    for d in done {
        let job = &jobs[d.job];
        let (verification, differs) = verification(d);
        differing += usize::from(differs);
        any_counterfactual |= d.counterfactual;
        o.push_str(&replay_line(job, d, &verification));
        records.push(record(job, d, verification));
    }
    if any_counterfactual {
        o.push_str("note: a replay through another method than the recorded one is an open-loop counterfactual — the person reacted to the original run, not to this one; its metrics say what the method does with that input, not what the person would have achieved with it.\n");
    }
    let skipped: usize = jobs.iter().map(|j| j.skipped).sum();
    let _ = writeln!(
        o,
        "{} replay(s) of {} log(s) in {wall:.1} s on {} threads{}",
        done.len(),
        jobs.len(),
        rayon::current_num_threads(),
        if skipped > 0 {
            format!("; {skipped} malformed line(s) skipped")
        } else {
            String::new()
        }
    );
    if let Some(dir) = &args.out {
        let path = dir.join("results.csv");
        spin_model::files::write_atomic(&path, spin_eval::report::csv_text(&records).as_bytes())
            .map_err(|e| format!("{}: {e}", path.display()))?;
        let figures = write_figures(args, dir, jobs, done)?;
        let _ = writeln!(
            o,
            "wrote {} and {figures} figure files (SVG and PNG{}) in {}",
            path.display(),
            if args.rerun { ", Rerun .rrd" } else { "" },
            dir.display()
        );
    }
    emit(&o)?;
    // A replay that should reproduce its recording and does not is a failure of the run.
    if differing > 0 {
        return Err(format!(
            "{differing} replay(s) differ from their recording (above)"
        ));
    }
    Ok(())
}

/// What the replay's verification found, in words, and whether it is a replay that should
/// have reproduced its recording and did not.
fn verification(d: &Done) -> (String, bool) {
    let mut differs = false;
    let verification = match (&d.replay.verification, d.differences.is_empty()) {
        (Verification::NoState, _) => "no recorded state".to_string(),
        (_, false) => format!("not comparable ({})", d.differences.join("; ")),
        (Verification::Identical { states }, true) => {
            format!("reproduced: {states} recorded states identical bit for bit")
        }
        (
            Verification::Differs {
                index,
                t,
                what,
                max_q_difference,
                compared,
            },
            true,
        ) => {
            differs = true;
            let at = match *what {
                "end" => "the replay ended first".to_string(),
                "q" => format!("q, max |Δq| {max_q_difference:.3e}"),
                field => format!("{field}; q equal"),
            };
            format!(
                "DIFFERS from the recording at sample {index} (t = {t:.3} s, {at}) after {compared} identical states"
            )
        }
    };
    (verification, differs)
}

/// The replay's line of the report.
fn replay_line(job: &Job, d: &Done, verification: &str) -> String {
    let (r, mut o) = (&d.replay.result, String::new());
    let m = &r.metrics;
    let _ = writeln!(
        o,
        "{} · {}{}: {}  {}  ({:.1} s of log in {:.2} s, {:.0}× real time)\n    {verification}{}",
        job.path.display(),
        d.method,
        if d.counterfactual {
            " (counterfactual)"
        } else {
            ""
        },
        match &r.outcome {
            Outcome::Success { time } => format!("success at {time:.2} s"),
            other => other.cause(),
        },
        m.line(),
        job.log.duration(),
        d.wall,
        r.duration / d.wall.max(1e-9),
        if d.replay.watchdog_trips > 0 {
            format!("\n    the input watchdog zeroed the input {} time(s) (no sample for 0.1 s: a gap, or the end of the log)", d.replay.watchdog_trips)
        } else {
            String::new()
        }
    );
    o
}

/// The replay's row of `results.csv`.
fn record(job: &Job, d: &Done, verification: String) -> Vec<String> {
    let r = &d.replay.result;
    let m = &r.metrics;
    let opt = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.4}"));
    vec![
        job.path.display().to_string(),
        d.method.to_string(),
        r.outcome.label().to_string(),
        opt(m.tct),
        format!("{:.4}", m.ts),
        format!("{:.4}", m.sparc),
        opt(m.alignment_linear),
        opt(m.alignment_angular),
        format!("{:.3}", m.effort),
        format!("{:.5}", m.min_clearance),
        format!("{:.3}", r.duration),
        d.counterfactual.to_string(),
        verification,
        r.outcome.cause(),
    ]
}

/// Each replay's figure (and, with `--rerun`, its recording) in `dir`; returns how many
/// files were written.
fn write_figures(
    args: &Args,
    dir: &std::path::Path,
    jobs: &[Job],
    done: &[Done],
) -> Result<usize, String> {
    let mut figures = 0;
    for d in done {
        let job = &jobs[d.job];
        let stem_name = job
            .path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("log");
        let stem = dir.join(format!(
            "{stem_name}-{}-{}",
            d.method.to_string().to_lowercase(),
            fnv1a(&job.path.display().to_string())
                .get(..6)
                .unwrap_or("")
        ));
        let hypotheses: Vec<String> = d
            .method
            .models_user()
            .then(|| "user".to_string())
            .into_iter()
            .chain(job.scene.targets.iter().map(|t| t.name.clone()))
            .collect();
        let title = format!(
            "{} through {}{} on {}",
            job.path.display(),
            d.method,
            if d.counterfactual {
                " (counterfactual)"
            } else {
                ""
            },
            job.scene.name
        );
        let trace = d
            .replay
            .trace()
            .ok_or("a replay with --out keeps its trace")?;
        figures += spin_eval::figures::write_replay(trace, &title, &hypotheses, &stem)
            .map_err(|e| e.to_string())?
            .len();
        if args.rerun {
            crate::write_recording(
                &spin_eval::figures::with_suffix(&stem, ".rrd"),
                &job.scene,
                trace,
                d.method.models_user(),
            )?;
            figures += 1;
        }
    }
    Ok(figures)
}
