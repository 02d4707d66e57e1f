//! `spin-sa teleop`: the live loop. Simulation and controller at 1 kHz in real time, input at the
//! device's rate behind the watchdog, a status line, the method switchable while running; the
//! session log is written when the session ends (quit, Ctrl-C, success, failure, device lost).

mod input;
mod segment;

use crate::{emit, scene_path};
use input::{live_commands, open_device, Device, Live, SessionInput};
use segment::Segment;
use spin_assist::{Controller, Method};
use spin_io::device::Update;
use spin_io::drift::{DriftParams, DriftRejector};
use spin_io::hid::FULL_SCALE_COUNTS;
use spin_io::keyboard::{KeyCommand, KeyboardState, Terminal};
use spin_io::log::{self, InputLog, LogWriter, Sample, StateShape};
use spin_io::mapping::{self, ButtonAction, Mapping};
use spin_model::spatial::Se3;
use spin_rmp::ActionSpace;
use spin_scene::Scene;
use spin_session::episode::{Episode, EpisodeConfig, InputSource, Outcome, Trace};
use spin_session::input::{LogInput, Watchdog};
use spin_session::replay::GRACE;
use spin_session::spec;
use spin_session::{Input, Params, SessionSpec};
use spin_sim::{Backend, BackendKind};
use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[derive(clap::Args)]
pub struct Args {
    /// Scene: a bundled scene's name or a scene file.
    #[arg(long, default_value = "shelf-l")]
    scene: String,
    /// The target to grasp, by name (default: the scene's true_target); the success rule's
    /// target, recorded in the log (true_target) so a replay judges it the same.
    #[arg(long, value_name = "NAME")]
    target: Option<String>,
    /// A parameter file instead of the bundled params/spin.toml (its hash goes into the log).
    #[arg(long, value_name = "FILE")]
    params: Option<std::path::PathBuf>,
    /// Method to start with (m cycles through them while running).
    #[arg(long, default_value = "B-SPIN", value_parser = crate::choice::one::<Method>())]
    method: Method,
    /// Input: keyboard (the key map is above), spacemouse (hidraw; build with --features
    /// hid), spacenavd (the daemon's socket), or log:FILE (a log played in real time).
    #[arg(long, default_value = "keyboard")]
    input: String,
    /// Device mapping preset (crates/spin-io/presets.toml), or one from --mapping-file:
    /// spin (the base frame, the operator behind the robot), tool-frame, spin-view (the
    /// operator's view: the scene's [view] frame, x away from them, y left, z up),
    /// spin-clutch (the right button is a clutch: the cap moves the arm only while it is
    /// held; one axis at a time), spin-smooth (the twist through a critically damped filter
    /// of τ = 0.05 s), and the conventions of pyspacemouse, robosuite and ros-spacenav. The
    /// spin presets' right button confirms the target pointed at (E-SPIN; key c), button 2
    /// cycles the targets (key n), button 3 toggles assistance (key t). A presets file may set
    /// `frame = "view"`, `dominant_axis = true`, `smoothing = τ` and the buttons `"clutch"`,
    /// `"confirm"`, `"cycle"`.
    #[arg(long, default_value = mapping::DEFAULT_PRESET)]
    mapping: String,
    /// A presets file of your own.
    #[arg(long, value_name = "FILE")]
    mapping_file: Option<PathBuf>,
    /// Action space: translation or se3.
    #[arg(long, default_value = "se3", value_parser = crate::choice::one::<ActionSpace>())]
    action_space: ActionSpace,
    /// Backend: kinematic, dynamic or rapier (contacts; the grasp button closes the hand and
    /// lifting the true target 5 cm is success).
    #[arg(long, default_value = "dynamic", value_parser = crate::choice::one::<BackendKind>())]
    backend: BackendKind,
    /// End the session after this long (s); default: when it ends by itself or on quit.
    #[arg(long)]
    duration: Option<f64>,
    /// The session log (.csv, .jsonl, or .mcap for Foxglove); the state after each sample
    /// is recorded up to the first method switch, so `spin-sa replay` can verify it.
    #[arg(long, default_value = "out/teleop/session.csv")]
    log: PathBuf,
    /// Rerun: stream to a viewer running on this machine (port 9876) while the session runs,
    /// and write the session's recording next to the log (LOG.rrd). Build with
    /// --features rerun.
    #[arg(long)]
    rerun: bool,
    /// spacenavd's socket.
    #[arg(long, default_value = spin_io::spacenavd::SOCKET)]
    spacenavd_socket: PathBuf,
    /// Drift rejection of a live SpaceMouse (spacemouse, spacenavd): a deflection of at most
    /// 35 counts on every axis (a tenth of full scale) that stays within one count for this
    /// long (s) is the device's zero, and is subtracted until the device rests at another
    /// (a hand's tremor never holds the counts that still). 0 turns it off. The log records
    /// the input after it.
    #[arg(long, value_name = "SECONDS", default_value_t = 1.0)]
    rezero_after: f64,
    /// A label shown first on the status line (`spin-sa study run`: the condition and trial).
    #[arg(long, hide = true, default_value = "")]
    pub(crate) status_label: String,
    /// The method cannot be changed: m, t and an assist button do nothing (a study's trial).
    #[arg(long, hide = true)]
    pub(crate) fixed_method: bool,
    /// The method's name is not shown, on the status line or after the session (a blinded
    /// study's trial: the status label names the condition).
    #[arg(long, hide = true)]
    pub(crate) hide_method: bool,
    /// How --input log:FILE is read (every format `replay` reads, ROS 2 bags included).
    #[command(flatten)]
    reading: crate::replay::LogReading,
}

/// Set by Ctrl-C (outside raw mode; in raw mode Ctrl-C arrives as a key), SIGTERM or SIGHUP
/// during a session.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Whether a session is running (then a signal ends it like a quit).
static IN_SESSION: AtomicBool = AtomicBool::new(false);

/// Installs, once per process, the handler of Ctrl-C, SIGTERM and SIGHUP: during a session
/// it ends the session like a quit (the log is written whole; a SIGTERM once left only the
/// .partial); between sessions (`study run`'s prompts and questionnaires, whose files are
/// all written whole) it ends the program, exit code 130.
pub(crate) fn catch_interrupts() -> Result<(), String> {
    let handler = || {
        if IN_SESSION.load(Ordering::SeqCst) {
            INTERRUPTED.store(true, Ordering::SeqCst);
        } else {
            eprintln!("\ninterrupted");
            std::process::exit(130);
        }
    };
    match ctrlc::set_handler(handler) {
        Ok(()) | Err(ctrlc::Error::MultipleHandlers) => Ok(()),
        Err(e) => Err(format!("cannot catch Ctrl-C and termination signals: {e}")),
    }
}

/// A running session, for the interrupt handler: from its start (an earlier session's
/// interrupt forgotten) to its drop.
struct InSession;

impl InSession {
    fn start() -> InSession {
        INTERRUPTED.store(false, Ordering::SeqCst);
        IN_SESSION.store(true, Ordering::SeqCst);
        InSession
    }
}

impl Drop for InSession {
    fn drop(&mut self) {
        IN_SESSION.store(false, Ordering::SeqCst);
    }
}

const KEYS: &str = "keys: w/s a/d r/f move x/y/z, u/o i/k j/l roll/pitch/yaw, +/- speed, space grasp, c confirm target, n next target, t assistance, m method, backspace reset, q quit";

/// The keys of a study's trial, whose method is fixed.
const STUDY_KEYS: &str = "keys: w/s a/d r/f move x/y/z, u/o i/k j/l roll/pitch/yaw, +/- speed, space grasp, c confirm target, n next target, backspace reset, q quit";

/// How a session segment ended.
enum End {
    /// The episode ended by itself (success, failure, the input ended), or time ran out.
    Episode(String),
    /// Quit, Ctrl-C, or the device lost.
    Quit(String),
    /// Reset requested: another segment follows.
    Reset,
}

pub fn run(args: Args) -> Result<(), String> {
    session(args).map(|_| ())
}

/// How a teleoperation session ended, for a caller that runs several (`study run`).
pub(crate) struct Ended {
    /// Why, if the operator quit, the device was lost or a signal came, rather than the
    /// episode ending by itself or its time running out.
    pub(crate) quit: Option<String>,
    /// The log of the last segment (the one after the last reset).
    pub(crate) log: PathBuf,
}

/// Runs a teleoperation session (its segments, one per reset) and says how it ended.
pub(crate) fn session(args: Args) -> Result<Ended, String> {
    let path = scene_path(&args.scene);
    let scene = Scene::load(&path).map_err(|e| e.to_string())?;
    if scene.targets.is_empty() {
        return Err(format!("{}: the scene has no targets", path.display()));
    }
    let scene = match &args.target {
        Some(name) => scene.with_true_target(name)?,
        None => scene,
    };
    let first_method = args.method;
    #[cfg(not(feature = "rerun"))]
    if args.rerun {
        return Err(crate::NO_RERUN.into());
    }
    let presets = spec::presets(args.mapping_file.as_deref())?;
    let mapping = spec::for_world(spec::pick(&presets, &args.mapping)?, &scene)?;
    let params = Params::load(args.params.as_deref())?;
    if let Some(d) = args.duration {
        spin_session::episode::check_duration("--duration", d)?;
    }
    let session = SessionSpec {
        action_space: args.action_space,
        mapping: &mapping,
        timeout: args.duration.unwrap_or(3600.0),
        ..SessionSpec::new(&path, &scene, first_method, &params, args.backend)
    };
    if played_file(&args.input).is_none() && args.reading.is_set() {
        return Err(format!(
            "--topic, --raw-scale, --spacenav-full-scale and --lenient say how --input log:FILE is read; the input is '{}'",
            args.input
        ));
    }
    let played = read_played(&args.input, &args.reading)?;
    let mut input = open_input(&args, played.as_ref())?;
    let raw_mode = matches!(
        &input,
        SessionInput::Live(w) if matches!(w.inner.device, Device::Keyboard { .. })
    );
    catch_interrupts()?;
    let _live = InSession::start();
    let nl = if raw_mode { "\r\n" } else { "\n" };
    print_header(&args, &session, raw_mode, nl);
    let (report, ended) = run_segments(&args, &session, &mut input, nl)?;
    drop(input); // leaves raw mode before the summary
    if !args.hide_method {
        emit(&report)?;
    }
    Ok(ended)
}

/// The FILE of `--input log:FILE`.
fn played_file(input: &str) -> Option<&str> {
    input.strip_prefix("log:")
}

/// The log `--input log:FILE` plays, read as `reading` says and its time span checked
/// (lines skipped with --lenient are counted on stderr); `None` for live input.
fn read_played(
    input: &str,
    reading: &crate::replay::LogReading,
) -> Result<Option<InputLog>, String> {
    match played_file(input) {
        Some(file) => {
            let path = std::path::Path::new(file);
            let (played, skipped) =
                log::read(path, reading.options()).map_err(|e| e.to_string())?;
            if let Some(note) = crate::replay::LogReading::skipped_note(path, &skipped) {
                eprintln!("{note}");
            }
            spin_session::episode::check_duration(
                &format!("{file}: the log's time span"),
                played.duration().max(1e-3),
            )?;
            Ok(Some(played))
        }
        None => Ok(None),
    }
}

/// The session's input behind the watchdog: the played log in real time, or the live device
/// opened.
fn open_input<'a>(args: &Args, played: Option<&'a InputLog>) -> Result<SessionInput<'a>, String> {
    Ok(match played {
        Some(l) => SessionInput::Log(Watchdog::new(LogInput::new(l, GRACE))),
        None => SessionInput::Live(Box::new(Watchdog::new(Live {
            device: open_device(args)?,
            drift: drift_rejector(args.rezero_after)?,
            lost: None,
            commands: Vec::new(),
        }))),
    })
}

/// The drift rejector of `--rezero-after SECONDS` (none at 0).
fn drift_rejector(seconds: f64) -> Result<Option<DriftRejector>, String> {
    if !(seconds.is_finite() && seconds >= 0.0) {
        return Err(format!(
            "--rezero-after {seconds}: must be a number of seconds ≥ 0 (0: off)"
        ));
    }
    Ok((seconds > 0.0).then(|| {
        DriftRejector::new(DriftParams {
            settle: seconds,
            ..DriftParams::default()
        })
    }))
}

/// The first lines: what runs, and the keys (raw mode) or how to end the session.
fn print_header(args: &Args, session: &SessionSpec, raw_mode: bool, nl: &str) {
    let mut out = std::io::stdout();
    let _ = write!(
        out,
        "teleop: scene '{}', method {}, input {}, mapping '{}', {} backend, {} action space{nl}success: {}{nl}{}{nl}",
        session.scene.name,
        if args.hide_method {
            "(not shown)".to_string()
        } else {
            session.method.to_string()
        },
        args.input,
        session.mapping.name,
        args.backend.name(),
        session.action_space.name(),
        session.success_rule(),
        match (raw_mode, args.fixed_method) {
            (true, false) => KEYS,
            (true, true) => STUDY_KEYS,
            (false, _) => "Ctrl-C ends the session",
        }
    );
    let _ = out.flush();
}

/// The segments of the session, one after another until one ends other than by a reset;
/// returns their summaries and how the last ended.
fn run_segments(
    args: &Args,
    session: &SessionSpec,
    input: &mut SessionInput,
    nl: &str,
) -> Result<(String, Ended), String> {
    let mut out = std::io::stdout();
    let mut report = String::new();
    let mut segment = 1;
    loop {
        let log_path = segment_log(&args.log, segment);
        let end = run_segment(args, session, input, &log_path, nl, &mut report)?;
        match end {
            End::Reset => {
                segment += 1;
                let _ = write!(out, "{nl}reset: a new episode from the start{nl}");
            }
            End::Episode(_) => {
                return Ok((
                    report,
                    Ended {
                        quit: None,
                        log: log_path,
                    },
                ))
            }
            End::Quit(why) => {
                return Ok((
                    report,
                    Ended {
                        quit: Some(why),
                        log: log_path,
                    },
                ))
            }
        }
    }
}

/// The log of segment `segment`: `log` itself for the first, `STEM-N.EXT` next to it after.
fn segment_log(log: &std::path::Path, segment: usize) -> PathBuf {
    if segment == 1 {
        log.to_path_buf()
    } else {
        let stem = log
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("session");
        let ext = log.extension().and_then(|s| s.to_str()).unwrap_or("csv");
        log.with_file_name(format!("{stem}-{segment}.{ext}"))
    }
}

/// One episode of `session` (started with its method; the operator may switch), from the
/// scene's start to its end; appends its summary to `report`.
fn run_segment(
    args: &Args,
    session: &SessionSpec,
    input: &mut SessionInput,
    log_path: &std::path::Path,
    nl: &str,
    report: &mut String,
) -> Result<End, String> {
    let mut segment = Segment::open(args, session, log_path)?;
    let mut out = std::io::stdout();
    let end = loop {
        if let Some(end) = segment.tick(input, &mut out)? {
            break end;
        }
    };
    let _ = write!(out, "{nl}");
    segment.finish(args, log_path, end, report)
}
