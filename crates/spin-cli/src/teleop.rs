//! `spin-sa teleop`: the live loop. Simulation and controller at 1 kHz in real time, input at the
//! device's rate behind the watchdog, a status line, the method switchable while running; the
//! session log is written when the session ends (quit, Ctrl-C, success, failure, device lost).

use crate::{emit, scene_path};
use spin_assist::Method;
use spin_io::device::Update;
use spin_io::hid::FULL_SCALE_COUNTS;
use spin_io::keyboard::{KeyCommand, KeyboardState, Terminal};
use spin_io::log::{self, InputLog, LogWriter, ReadOptions, Sample};
use spin_io::mapping::{self, ButtonAction, Mapping};
use spin_model::spatial::Se3;
use spin_rmp::ActionSpace;
use spin_scene::Scene;
use spin_session::episode::{Episode, EpisodeConfig, InputSource, Outcome};
use spin_session::input::{LogInput, Watchdog};
use spin_session::replay::GRACE;
use spin_session::spec;
use spin_session::{Input, Params, SessionSpec};
use spin_sim::BackendKind;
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
    /// A parameter file instead of the bundled params/spin.toml (its hash goes into the log).
    #[arg(long, value_name = "FILE")]
    params: Option<std::path::PathBuf>,
    /// Method to start with: B-SPIN, A-SPIN, SC-SPIN, O-SA, PT, PA, ORACLE (m cycles through
    /// them while running).
    #[arg(long, default_value = "B-SPIN")]
    method: String,
    /// Input: keyboard (the key map is above), spacemouse (hidraw; build with --features
    /// hid), spacenavd (the daemon's socket), or log:FILE (a log played in real time).
    #[arg(long, default_value = "keyboard")]
    input: String,
    /// Device mapping preset (crates/spin-io/presets.toml), or one from --mapping-file.
    #[arg(long, default_value = mapping::DEFAULT_PRESET)]
    mapping: String,
    /// A presets file of your own.
    #[arg(long, value_name = "FILE")]
    mapping_file: Option<PathBuf>,
    /// Action space: translation or se3.
    #[arg(long, default_value = "se3")]
    action_space: String,
    /// Backend: kinematic, dynamic or rapier (contacts; the grasp button closes the hand and
    /// lifting the true target 5 cm is success).
    #[arg(long, default_value = "dynamic")]
    backend: String,
    /// End the session after this long (s); default: when it ends by itself or on quit.
    #[arg(long)]
    duration: Option<f64>,
    /// The session log (.csv or .jsonl); the state after each sample is recorded, so
    /// `spin-sa replay` can verify it.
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
}

/// Set by Ctrl-C (outside raw mode; in raw mode Ctrl-C arrives as a key), SIGTERM or SIGHUP.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Where live samples come from.
enum Device {
    Keyboard {
        terminal: Terminal,
        keys: KeyboardState,
        next: f64,
    },
    #[cfg(feature = "hid")]
    Hid(spin_io::hid::HidDevice),
    Spacenavd(spin_io::spacenavd::Spacenavd),
}

/// The live input: polls the device every control step and makes a sample when it reported.
struct Live {
    device: Device,
    /// When the device was lost, and why.
    lost: Option<(f64, String)>,
    /// Keyboard commands not yet acted on.
    commands: Vec<KeyCommand>,
}

/// A device update as a sample at `t` (counts already clamped and zero when stale; the
/// axes normalised by full scale and clipped to ±1).
fn device_sample(t: f64, update: Update) -> Sample {
    Sample {
        t,
        axes: spin_io::hid::normalised(&update.counts, FULL_SCALE_COUNTS),
        buttons: update.buttons,
    }
}

impl InputSource for Live {
    fn poll(&mut self, t: f64, _: &Se3, _: &nalgebra::Vector6<f64>, m: &Mapping) -> Option<Sample> {
        if self.lost.is_some() {
            return None;
        }
        let got: Result<Option<Sample>, String> = match &mut self.device {
            Device::Keyboard {
                terminal,
                keys,
                next,
            } => {
                if t + 1e-9 < *next {
                    return None;
                }
                *next = t + 0.01;
                terminal
                    .poll(keys, t, Duration::ZERO)
                    .map(|cmds| {
                        // Grasp is a press of the mapping's grasp button in the sample, as on
                        // a device: the episode toggles the hand on it and the log keeps it.
                        let grasp = cmds.contains(&KeyCommand::Grasp);
                        self.commands
                            .extend(cmds.into_iter().filter(|c| *c != KeyCommand::Grasp));
                        // The keys give a deflection in twist order; the mapping's inverse
                        // makes device axes of it, so keyboard sessions log like devices.
                        let u = keys.deflection(t);
                        let twist = nalgebra::Vector6::from_fn(|k, _| {
                            u[k] * if k < 3 {
                                m.linear_scale
                            } else {
                                m.angular_scale
                            }
                        });
                        Some(Sample {
                            t,
                            axes: m.deflection_for(&twist, &nalgebra::Matrix3::identity()),
                            buttons: if grasp {
                                m.button_bit(ButtonAction::Grasp)
                            } else {
                                0
                            },
                        })
                    })
                    .map_err(|e| format!("terminal: {e}"))
            }
            #[cfg(feature = "hid")]
            Device::Hid(d) => d.poll(t, 0).map(|u| u.map(|u| device_sample(t, u))),
            Device::Spacenavd(d) => d
                .poll(t, Duration::ZERO)
                .map(|u| u.map(|u| device_sample(t, u))),
        };
        got.unwrap_or_else(|why| {
            // A lost device stops the arm at once: one zero sample, then nothing.
            self.lost = Some((t, why));
            Some(Sample {
                t,
                axes: [0.0; 6],
                buttons: 0,
            })
        })
    }
}

/// The input of a session: live, or a log in real time.
enum SessionInput<'a> {
    Live(Box<Watchdog<Live>>),
    Log(Watchdog<LogInput<'a>>),
}

impl InputSource for SessionInput<'_> {
    fn poll(
        &mut self,
        t: f64,
        tool: &Se3,
        twist: &nalgebra::Vector6<f64>,
        m: &Mapping,
    ) -> Option<Sample> {
        match self {
            SessionInput::Live(w) => w.poll(t, tool, twist, m),
            SessionInput::Log(w) => w.poll(t, tool, twist, m),
        }
    }

    fn ended(&self, t: f64) -> bool {
        match self {
            SessionInput::Live(w) => w.ended(t),
            SessionInput::Log(w) => w.ended(t),
        }
    }
}

fn open_device(args: &Args) -> Result<Device, String> {
    match args.input.as_str() {
        "keyboard" => {
            let terminal = Terminal::enter().map_err(|e| {
                format!("keyboard input needs a terminal ({e}); use --input log:FILE to play a log")
            })?;
            let release = terminal.release_events();
            Ok(Device::Keyboard {
                terminal,
                keys: KeyboardState::new(release),
                next: 0.0,
            })
        }
        "spacenavd" => Ok(Device::Spacenavd(spin_io::spacenavd::Spacenavd::connect(
            &args.spacenavd_socket,
        )?)),
        "spacemouse" => {
            #[cfg(feature = "hid")]
            {
                Ok(Device::Hid(spin_io::hid::open_first()?))
            }
            #[cfg(not(feature = "hid"))]
            {
                Err("this spin was built without the live SpaceMouse: rebuild with `cargo run --release -p spin-cli --features hid -- teleop --input spacemouse`, or use --input spacenavd if the daemon runs".into())
            }
        }
        other => Err(format!(
            "unknown input '{other}'; valid: keyboard, spacemouse, spacenavd, log:FILE"
        )),
    }
}

const KEYS: &str = "keys: w/s a/d r/f move x/y/z, u/o i/k j/l roll/pitch/yaw, +/- speed, space grasp, t assistance, m method, backspace reset, q quit";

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
    let path = scene_path(&args.scene);
    let scene = Scene::load(&path).map_err(|e| e.to_string())?;
    if scene.targets.is_empty() {
        return Err(format!("{}: the scene has no targets", path.display()));
    }
    let first_method = Method::parse(&args.method)?;
    #[cfg(not(feature = "rerun"))]
    if args.rerun {
        return Err(crate::NO_RERUN.into());
    }
    let presets = spec::presets(args.mapping_file.as_deref())?;
    let mapping = spec::pick(&presets, &args.mapping)?;
    let params = Params::load(args.params.as_deref())?;
    if let Some(d) = args.duration {
        spin_session::episode::check_duration("--duration", d)?;
    }
    let session = SessionSpec {
        action_space: ActionSpace::parse(&args.action_space)?,
        mapping,
        timeout: args.duration.unwrap_or(3600.0),
        ..SessionSpec::new(
            &path,
            &scene,
            first_method,
            &params,
            BackendKind::parse(&args.backend)?,
        )
    };
    let played: Option<InputLog> = match args.input.strip_prefix("log:") {
        Some(file) => {
            let played = log::read(std::path::Path::new(file), ReadOptions::default())
                .map_err(|e| e.to_string())?
                .0;
            spin_session::episode::check_duration(
                &format!("{file}: the log's time span"),
                played.duration().max(1e-3),
            )?;
            Some(played)
        }
        None => None,
    };
    let mut input = match &played {
        Some(l) => SessionInput::Log(Watchdog::new(LogInput::new(l, GRACE))),
        None => SessionInput::Live(Box::new(Watchdog::new(Live {
            device: open_device(&args)?,
            lost: None,
            commands: Vec::new(),
        }))),
    };
    let raw_mode = matches!(
        &input,
        SessionInput::Live(w) if matches!(w.inner.device, Device::Keyboard { .. })
    );
    // Ctrl-C (outside raw mode), SIGTERM and SIGHUP end the session like a quit: the log is
    // written whole (a SIGTERM left only the .partial).
    ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst))
        .map_err(|e| format!("cannot catch Ctrl-C and termination signals: {e}"))?;
    let nl = if raw_mode { "\r\n" } else { "\n" };
    let mut out = std::io::stdout();
    let _ = write!(
        out,
        "teleop: scene '{}', method {first_method}, input {}, mapping '{}', {} backend, {} action space{nl}{}{nl}",
        scene.name,
        args.input,
        mapping.name,
        args.backend,
        session.action_space.name(),
        if raw_mode { KEYS } else { "Ctrl-C ends the session" }
    );
    let _ = out.flush();
    let mut report = String::new();
    let mut segment = 1;
    loop {
        let log_path = if segment == 1 {
            args.log.clone()
        } else {
            let stem = args
                .log
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("session");
            let ext = args
                .log
                .extension()
                .and_then(|s| s.to_str())
                .unwrap_or("csv");
            args.log.with_file_name(format!("{stem}-{segment}.{ext}"))
        };
        let end = run_segment(&args, &session, &mut input, &log_path, nl, &mut report)?;
        match end {
            End::Reset => {
                segment += 1;
                let _ = write!(out, "{nl}reset: a new episode from the start{nl}");
            }
            End::Episode(_) | End::Quit(_) => break,
        }
    }
    drop(input); // leaves raw mode before the summary
    emit(&report)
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
    use std::fmt::Write as _;
    let (scene, mapping, first_method) = (session.scene, session.mapping, session.method);
    let mut method = first_method;
    let metadata = session.metadata(Input::Described(&args.input))?;
    let cfg = EpisodeConfig {
        record_trace: true,
        ..session.episode_config()
    };
    let new_controller = |m: Method, q: &[f64]| {
        let mut c = SessionSpec {
            method: m,
            ..*session
        }
        .controller(None);
        c.reset(q);
        c
    };
    let mut backend = session.backend(cfg.dt);
    let mut controller = new_controller(method, backend.q());
    let mut episode = Episode::new(scene, &mut controller, backend.as_ref(), cfg);
    let state = Some((scene.robot.robot.dof(), controller.belief().len()));
    let mut writer = LogWriter::create(log_path, &metadata, state).map_err(|e| e.to_string())?;
    #[cfg(feature = "rerun")]
    let mut viewer = if args.rerun
        && std::net::TcpStream::connect_timeout(
            &([127, 0, 0, 1], 9876).into(),
            Duration::from_millis(200),
        )
        .is_ok()
    {
        let hypotheses = first_method
            .models_user()
            .then(|| "user".to_string())
            .into_iter()
            .chain(scene.targets.iter().map(|t| t.name.clone()))
            .collect();
        Some(crate::recording::Recorder::to_viewer(scene, hypotheses)?)
    } else {
        None
    };
    #[cfg(feature = "rerun")]
    let mut last_frame = f64::NEG_INFINITY;
    let mut written = 0usize;
    let (mut assisted, mut last_buttons) = (true, 0u32);
    let lifts = backend.has_object(scene.true_target.unwrap_or(0));
    if mapping.button_bit(ButtonAction::Grasp) == 0 {
        eprintln!(
            "warning: mapping '{}' has no grasp button: the hand cannot close this session",
            mapping.name
        );
    }
    let mut switches: Vec<String> = Vec::new();
    let (mut worst_step, mut overruns) = (Duration::ZERO, 0usize);
    let mut out = std::io::stdout();
    let start = Instant::now();
    let mut k: u64 = 0;
    let mut last_status = f64::NEG_INFINITY;
    let end = loop {
        if INTERRUPTED.load(Ordering::SeqCst) {
            break End::Quit("interrupted (Ctrl-C or a termination signal)".into());
        }
        let tick = Instant::now();
        let t = k as f64 * cfg.dt;
        let outcome = episode
            .step(&mut controller, input, mapping, backend.as_mut())
            .cloned();
        // New samples: into the log with their state; their buttons acted on.
        let mut commands = Vec::new();
        if let Some(trace) = episode.trace() {
            while written < trace.samples.len() {
                let s = trace.samples[written];
                writer
                    .push(&s, Some(&trace.states[written]))
                    .map_err(|e| e.to_string())?;
                written += 1;
                let pressed = s.buttons & !last_buttons;
                last_buttons = s.buttons;
                for b in (0..32).filter(|b| pressed & (1 << b) != 0) {
                    commands.extend(match mapping.button(b) {
                        // The episode toggles the hand on its own.
                        Some(ButtonAction::Grasp) => None,
                        Some(ButtonAction::Assist) => Some(KeyCommand::Assist),
                        Some(ButtonAction::Reset) => Some(KeyCommand::Reset),
                        None => None,
                    });
                }
            }
        }
        #[cfg(feature = "rerun")]
        if let (Some(v), Some(tr)) = (&mut viewer, episode.trace()) {
            if t - last_frame >= 1.0 / 30.0 && !tr.samples.is_empty() {
                last_frame = t;
                let k = tr.samples.len() - 1;
                v.frame(scene, tr, k)?;
            }
        }
        if let Some(o) = outcome {
            break End::Episode(match o {
                Outcome::Success { time } if lifts => {
                    format!("success: the true target lifted at {time:.2} s")
                }
                Outcome::Success { time } => {
                    format!("success: the true target reached and held from {time:.2} s")
                }
                other => other.cause(),
            });
        }
        if let SessionInput::Live(w) = input {
            commands.append(&mut w.inner.commands);
            if let Some((at, why)) = &w.inner.lost {
                if t - at > 1.0 {
                    break End::Quit(format!(
                        "input lost at t = {at:.2} s ({why}); the watchdog stopped the arm"
                    ));
                }
            }
        }
        let mut quit = None;
        for c in commands {
            let before = (method, assisted);
            match c {
                KeyCommand::Quit => quit = Some(End::Quit("quit".into())),
                KeyCommand::Reset => quit = Some(End::Reset),
                KeyCommand::Assist => assisted = !assisted,
                KeyCommand::NextMethod => {
                    let i = Method::ALL.iter().position(|m| *m == method).unwrap_or(0);
                    method = Method::ALL[(i + 1) % Method::ALL.len()];
                }
                _ => {}
            }
            if (method, assisted) != before {
                // Assistance off is pure teleoperation; a new controller starts from here.
                let running = if assisted { method } else { Method::Pt };
                switches.push(format!("{t:.3}s:{running}"));
                controller = new_controller(running, backend.q());
            }
        }
        if let Some(q) = quit {
            break q;
        }
        if t - last_status >= 0.1 {
            last_status = t;
            let running = controller.method();
            let b = controller.belief();
            let offset = usize::from(running.models_user());
            let goals = &b[offset.min(b.len())..];
            let lead = (0..goals.len().min(scene.targets.len()))
                .max_by(|&x, &y| goals[x].total_cmp(&goals[y]))
                .map_or("-", |i| scene.targets[i].name.as_str());
            let beliefs: Vec<String> = scene
                .targets
                .iter()
                .zip(goals)
                .map(|(tg, p)| format!("{} {p:.2}", tg.name))
                .collect();
            let _ = write!(
                out,
                "\r\x1b[2Kt {t:6.2} s  {running}{}  w_c {}  {}  lead {lead}  clearance {}  grasp {}  step ≤ {:.0} µs, {overruns} late",
                if assisted { "" } else { " (assistance off)" },
                if running.models_user() { format!("{:.2}", b[0]) } else { "-".into() },
                beliefs.join(" "),
                {
                    let c = controller.policy_data().report.min_clearance;
                    if c.is_finite() { format!("{:.0} mm", c * 1e3) } else { "–".into() }
                },
                if episode.grasp() { "closed" } else { "open" },
                worst_step.as_secs_f64() * 1e6,
            );
            let _ = out.flush();
        }
        k += 1;
        worst_step = worst_step.max(tick.elapsed());
        let due = start + Duration::from_secs_f64(k as f64 * cfg.dt);
        match due.checked_duration_since(Instant::now()) {
            Some(wait) => std::thread::sleep(wait),
            None => overruns += 1,
        }
    };
    let _ = write!(out, "{nl}");
    #[cfg(feature = "rerun")]
    if let Some(v) = viewer {
        v.finish()?;
    }
    let result = episode.finish();
    let mut recorded = String::new();
    if args.rerun {
        if let Some(trace) = &result.trace {
            let rrd = log_path.with_extension("rrd");
            crate::write_recording(&rrd, scene, trace, first_method.models_user())?;
            recorded = format!(
                "Rerun recording: {} (open it: rerun {})\n",
                rrd.display(),
                rrd.display()
            );
        }
    }
    let why = match &end {
        End::Episode(w) | End::Quit(w) => w.clone(),
        End::Reset => "reset".into(),
    };
    let m = &result.metrics;
    let _ = writeln!(report, "session ended: {why}");
    let _ = writeln!(
        report,
        "metrics: {}; loop: worst step {:.0} µs, {overruns} late ticks of {k}",
        m.line(),
        worst_step.as_secs_f64() * 1e6
    );
    if written == 0 {
        let _ = writeln!(report, "no input arrived: no session log written");
        report.push_str(&recorded);
        return Ok(end);
    }
    let mut extra = BTreeMap::new();
    extra.insert("end".to_string(), why);
    if !switches.is_empty() {
        extra.insert("method_switches".to_string(), switches.join(" "));
    }
    let log_written = writer.finish_with(&extra).map_err(|e| e.to_string())?;
    let _ = writeln!(
        report,
        "session log: {} ({written} samples{}); replay it: spin-sa replay {}",
        log_written.display(),
        if switches.is_empty() {
            String::new()
        } else {
            format!(
                "; the method changed {} time(s), which a replay does not reproduce",
                switches.len()
            )
        },
        log_written.display()
    );
    report.push_str(&recorded);
    Ok(end)
}
