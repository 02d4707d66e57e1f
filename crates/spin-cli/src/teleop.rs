//! `spin-sa teleop`: the live loop. Simulation and controller at 1 kHz in real time, input at the
//! device's rate behind the watchdog, a status line, the method switchable while running; the
//! session log is written when the session ends (quit, Ctrl-C, success, failure, device lost).

use crate::{emit, scene_path};
use spin_assist::{Controller, Method};
use spin_io::device::Update;
use spin_io::hid::FULL_SCALE_COUNTS;
use spin_io::keyboard::{KeyCommand, KeyboardState, Terminal};
use spin_io::log::{self, InputLog, LogWriter, ReadOptions, Sample};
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
    let played = read_played(&args.input)?;
    let mut input = open_input(&args, played.as_ref())?;
    let raw_mode = matches!(
        &input,
        SessionInput::Live(w) if matches!(w.inner.device, Device::Keyboard { .. })
    );
    // Ctrl-C (outside raw mode), SIGTERM and SIGHUP end the session like a quit: the log is
    // written whole (a SIGTERM left only the .partial).
    ctrlc::set_handler(|| INTERRUPTED.store(true, Ordering::SeqCst))
        .map_err(|e| format!("cannot catch Ctrl-C and termination signals: {e}"))?;
    let nl = if raw_mode { "\r\n" } else { "\n" };
    print_header(&args, &session, raw_mode, nl);
    let report = run_segments(&args, &session, &mut input, nl)?;
    drop(input); // leaves raw mode before the summary
    emit(&report)
}

/// The log `--input log:FILE` plays, read and its time span checked; `None` for live input.
fn read_played(input: &str) -> Result<Option<InputLog>, String> {
    match input.strip_prefix("log:") {
        Some(file) => {
            let played = log::read(std::path::Path::new(file), ReadOptions::default())
                .map_err(|e| e.to_string())?
                .0;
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
            lost: None,
            commands: Vec::new(),
        }))),
    })
}

/// The first lines: what runs, and the keys (raw mode) or how to end the session.
fn print_header(args: &Args, session: &SessionSpec, raw_mode: bool, nl: &str) {
    let mut out = std::io::stdout();
    let _ = write!(
        out,
        "teleop: scene '{}', method {}, input {}, mapping '{}', {} backend, {} action space{nl}{}{nl}",
        session.scene.name,
        session.method,
        args.input,
        session.mapping.name,
        args.backend,
        session.action_space.name(),
        if raw_mode { KEYS } else { "Ctrl-C ends the session" }
    );
    let _ = out.flush();
}

/// The segments of the session, one after another until one ends other than by a reset;
/// returns their summaries.
fn run_segments(
    args: &Args,
    session: &SessionSpec,
    input: &mut SessionInput,
    nl: &str,
) -> Result<String, String> {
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
            End::Episode(_) | End::Quit(_) => break,
        }
    }
    Ok(report)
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

/// A controller running `m` for `session`, reset to `q`.
fn controller_for(session: &SessionSpec, m: Method, q: &[f64]) -> Controller {
    let mut c = SessionSpec {
        method: m,
        ..*session
    }
    .controller(None);
    c.reset(q);
    c
}

/// A running segment: its episode, controller and backend, the log being written, and the
/// live loop's state.
struct Segment<'s> {
    session: &'s SessionSpec<'s>,
    dt: f64,
    backend: Box<dyn Backend + Send + Sync>,
    controller: Controller,
    episode: Episode<'s>,
    writer: LogWriter,
    #[cfg(feature = "rerun")]
    viewer: Option<crate::recording::Recorder>,
    #[cfg(feature = "rerun")]
    last_frame: f64,
    /// Samples written to the log so far.
    written: usize,
    /// The method chosen, and whether assistance is on (off: pure teleoperation).
    method: Method,
    assisted: bool,
    last_buttons: u32,
    /// Success is lifting the true target (the backend simulates its object).
    lifts: bool,
    /// The method switches, as `TIME s:METHOD`.
    switches: Vec<String>,
    worst_step: Duration,
    overruns: usize,
    start: Instant,
    /// Ticks done.
    k: u64,
    last_status: f64,
}

impl<'s> Segment<'s> {
    /// Opens the segment: the backend at the scene's start, the controller, the episode, the
    /// session log, and the viewer if `--rerun` finds one running; the clock starts last.
    fn open(
        args: &Args,
        session: &'s SessionSpec<'s>,
        log_path: &std::path::Path,
    ) -> Result<Segment<'s>, String> {
        let (scene, mapping) = (session.scene, session.mapping);
        let metadata = session.metadata(Input::Described(&args.input))?;
        let cfg = EpisodeConfig {
            record_trace: true,
            ..session.episode_config()
        };
        let backend = session.backend(cfg.dt);
        let mut controller = controller_for(session, session.method, backend.q());
        let episode = Episode::new(scene, &mut controller, backend.as_ref(), cfg);
        let state = Some((scene.robot.robot.dof(), controller.belief().len()));
        let writer = LogWriter::create(log_path, &metadata, state).map_err(|e| e.to_string())?;
        #[cfg(feature = "rerun")]
        let viewer = open_viewer(args, session)?;
        let lifts = backend.has_object(scene.true_target.unwrap_or(0));
        if mapping.button_bit(ButtonAction::Grasp) == 0 {
            eprintln!(
                "warning: mapping '{}' has no grasp button: the hand cannot close this session",
                mapping.name
            );
        }
        let start = Instant::now();
        Ok(Segment {
            session,
            dt: cfg.dt,
            backend,
            controller,
            episode,
            writer,
            #[cfg(feature = "rerun")]
            viewer,
            #[cfg(feature = "rerun")]
            last_frame: f64::NEG_INFINITY,
            written: 0,
            method: session.method,
            assisted: true,
            last_buttons: 0,
            lifts,
            switches: Vec::new(),
            worst_step: Duration::ZERO,
            overruns: 0,
            start,
            k: 0,
            last_status: f64::NEG_INFINITY,
        })
    }

    /// One control tick: the episode's step, its new samples logged and their buttons acted
    /// on, the viewer's frame, the operator's commands, the status line, then the wait for the
    /// next tick; `Some` when the segment ends (the tick then neither counts nor waits).
    fn tick(
        &mut self,
        input: &mut SessionInput,
        out: &mut std::io::Stdout,
    ) -> Result<Option<End>, String> {
        if INTERRUPTED.load(Ordering::SeqCst) {
            return Ok(Some(End::Quit(
                "interrupted (Ctrl-C or a termination signal)".into(),
            )));
        }
        let tick = Instant::now();
        let t = self.k as f64 * self.dt;
        let outcome = self
            .episode
            .step(
                &mut self.controller,
                input,
                self.session.mapping,
                self.backend.as_mut(),
            )
            .cloned();
        let mut commands = Vec::new();
        self.log_new_samples(&mut commands)?;
        #[cfg(feature = "rerun")]
        self.show_frame(t)?;
        if let Some(o) = outcome {
            return Ok(Some(End::Episode(self.outcome_text(o))));
        }
        if let Some(end) = live_commands(input, t, &mut commands) {
            return Ok(Some(end));
        }
        if let Some(end) = self.act_on(commands, t) {
            return Ok(Some(end));
        }
        if t - self.last_status >= 0.1 {
            self.last_status = t;
            self.status_line(out, t);
        }
        self.pace(tick);
        Ok(None)
    }

    /// New samples: into the log with their state; the commands of the buttons newly pressed
    /// appended to `commands`.
    fn log_new_samples(&mut self, commands: &mut Vec<KeyCommand>) -> Result<(), String> {
        let Some(trace) = self.episode.trace() else {
            return Ok(());
        };
        let mapping = self.session.mapping;
        while self.written < trace.samples.len() {
            let s = trace.samples[self.written];
            self.writer
                .push(&s, Some(&trace.states[self.written]))
                .map_err(|e| e.to_string())?;
            self.written += 1;
            let pressed = s.buttons & !self.last_buttons;
            self.last_buttons = s.buttons;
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
        Ok(())
    }

    /// The viewer's frame of the latest sample, at most 30 per second of simulated time.
    #[cfg(feature = "rerun")]
    fn show_frame(&mut self, t: f64) -> Result<(), String> {
        if let (Some(v), Some(tr)) = (&mut self.viewer, self.episode.trace()) {
            if t - self.last_frame >= 1.0 / 30.0 && !tr.samples.is_empty() {
                self.last_frame = t;
                let k = tr.samples.len() - 1;
                v.frame(self.session.scene, tr, k)?;
            }
        }
        Ok(())
    }

    /// Why the episode ended, as the report says it.
    fn outcome_text(&self, o: Outcome) -> String {
        match o {
            Outcome::Success { time } if self.lifts => {
                format!("success: the true target lifted at {time:.2} s")
            }
            Outcome::Success { time } => {
                format!("success: the true target reached and held from {time:.2} s")
            }
            other => other.cause(),
        }
    }

    /// Acts on the operator's commands: quit, reset, assistance on/off, the next method (a new
    /// controller starts from the state now); `Some` when the segment ends.
    fn act_on(&mut self, commands: Vec<KeyCommand>, t: f64) -> Option<End> {
        let mut quit = None;
        for c in commands {
            let before = (self.method, self.assisted);
            match c {
                KeyCommand::Quit => quit = Some(End::Quit("quit".into())),
                KeyCommand::Reset => quit = Some(End::Reset),
                KeyCommand::Assist => self.assisted = !self.assisted,
                KeyCommand::NextMethod => {
                    let i = Method::ALL
                        .iter()
                        .position(|m| *m == self.method)
                        .unwrap_or(0);
                    self.method = Method::ALL[(i + 1) % Method::ALL.len()];
                }
                _ => {}
            }
            if (self.method, self.assisted) != before {
                // Assistance off is pure teleoperation; a new controller starts from here.
                let running = if self.assisted {
                    self.method
                } else {
                    Method::Pt
                };
                self.switches.push(format!("{t:.3}s:{running}"));
                self.controller = controller_for(self.session, running, self.backend.q());
            }
        }
        quit
    }

    /// The status line (redrawn in place): time, method, w_c, belief, the leading target,
    /// clearance, hand, and the loop's timing.
    fn status_line(&self, out: &mut std::io::Stdout, t: f64) {
        let scene = self.session.scene;
        let (controller, overruns) = (&self.controller, self.overruns);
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
            if self.assisted { "" } else { " (assistance off)" },
            if running.models_user() { format!("{:.2}", b[0]) } else { "-".into() },
            beliefs.join(" "),
            {
                let c = controller.policy_data().report.min_clearance;
                if c.is_finite() { format!("{:.0} mm", c * 1e3) } else { "–".into() }
            },
            if self.episode.grasp() { "closed" } else { "open" },
            self.worst_step.as_secs_f64() * 1e6,
        );
        let _ = out.flush();
    }

    /// Counts the tick (begun at `tick`) and sleeps until the next one is due; a tick already
    /// late counts as an overrun.
    fn pace(&mut self, tick: Instant) {
        self.k += 1;
        self.worst_step = self.worst_step.max(tick.elapsed());
        let due = self.start + Duration::from_secs_f64(self.k as f64 * self.dt);
        match due.checked_duration_since(Instant::now()) {
            Some(wait) => std::thread::sleep(wait),
            None => self.overruns += 1,
        }
    }

    /// The end of the segment: the viewer flushed, the Rerun recording written (`--rerun`),
    /// the summary appended to `report`, and the session log finished (unless no input came).
    fn finish(
        self,
        args: &Args,
        log_path: &std::path::Path,
        end: End,
        report: &mut String,
    ) -> Result<End, String> {
        use std::fmt::Write as _;
        let scene = self.session.scene;
        #[cfg(feature = "rerun")]
        if let Some(v) = self.viewer {
            v.finish()?;
        }
        let result = self.episode.finish();
        let recorded = match &result.trace {
            Some(trace) if args.rerun => {
                write_rrd(log_path, scene, trace, self.session.method.models_user())?
            }
            _ => String::new(),
        };
        let why = match &end {
            End::Episode(w) | End::Quit(w) => w.clone(),
            End::Reset => "reset".into(),
        };
        let _ = writeln!(report, "session ended: {why}");
        let _ = writeln!(
            report,
            "metrics: {}; loop: worst step {:.0} µs, {} late ticks of {}",
            result.metrics.line(),
            self.worst_step.as_secs_f64() * 1e6,
            self.overruns,
            self.k
        );
        if self.written == 0 {
            let _ = writeln!(report, "no input arrived: no session log written");
        } else {
            finish_log(self.writer, why, &self.switches, self.written, report)?;
        }
        report.push_str(&recorded);
        Ok(end)
    }
}

/// Live input: its keyboard commands appended to `commands`; `Some` once the device has been
/// lost for over a second.
fn live_commands(input: &mut SessionInput, t: f64, commands: &mut Vec<KeyCommand>) -> Option<End> {
    if let SessionInput::Live(w) = input {
        commands.append(&mut w.inner.commands);
        if let Some((at, why)) = &w.inner.lost {
            if t - at > 1.0 {
                return Some(End::Quit(format!(
                    "input lost at t = {at:.2} s ({why}); the watchdog stopped the arm"
                )));
            }
        }
    }
    None
}

/// A viewer to stream to when `--rerun` is given and one listens on port 9876.
#[cfg(feature = "rerun")]
fn open_viewer(
    args: &Args,
    session: &SessionSpec,
) -> Result<Option<crate::recording::Recorder>, String> {
    let scene = session.scene;
    if args.rerun
        && std::net::TcpStream::connect_timeout(
            &([127, 0, 0, 1], 9876).into(),
            Duration::from_millis(200),
        )
        .is_ok()
    {
        let hypotheses = session
            .method
            .models_user()
            .then(|| "user".to_string())
            .into_iter()
            .chain(scene.targets.iter().map(|t| t.name.clone()))
            .collect();
        Ok(Some(crate::recording::Recorder::to_viewer(
            scene, hypotheses,
        )?))
    } else {
        Ok(None)
    }
}

/// Writes the segment's Rerun recording next to its log (LOG.rrd); returns the report's line
/// about it.
fn write_rrd(
    log_path: &std::path::Path,
    scene: &Scene,
    trace: &Trace,
    models_user: bool,
) -> Result<String, String> {
    let rrd = log_path.with_extension("rrd");
    crate::write_recording(&rrd, scene, trace, models_user)?;
    Ok(format!(
        "Rerun recording: {} (open it: rerun {})\n",
        rrd.display(),
        rrd.display()
    ))
}

/// Finishes the session log with why the segment ended and its method switches, and appends
/// the report's line about it.
fn finish_log(
    writer: LogWriter,
    why: String,
    switches: &[String],
    written: usize,
    report: &mut String,
) -> Result<(), String> {
    use std::fmt::Write as _;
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
    Ok(())
}
