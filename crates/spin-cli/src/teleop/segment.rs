//! One segment of a session (from the scene's start to a reset or the end): the paced
//! 1 kHz loop, the status line, the viewer, and the log and recording written at its end.

use super::*;

/// A controller running `m` for `session`, reset to `q`.
pub(super) fn controller_for(session: &SessionSpec, m: Method, q: &[f64]) -> Controller {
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
pub(super) struct Segment<'s> {
    pub(super) session: &'s SessionSpec<'s>,
    pub(super) dt: f64,
    pub(super) backend: Box<dyn Backend + Send + Sync>,
    pub(super) controller: Controller,
    pub(super) episode: Episode<'s>,
    pub(super) writer: LogWriter,
    #[cfg(feature = "rerun")]
    pub(super) viewer: Option<crate::recording::Recorder>,
    #[cfg(feature = "rerun")]
    pub(super) last_frame: f64,
    /// Samples written to the log so far.
    pub(super) written: usize,
    /// The method chosen, and whether assistance is on (off: pure teleoperation).
    pub(super) method: Method,
    pub(super) assisted: bool,
    pub(super) last_buttons: u32,
    /// Success is lifting the true target (the backend simulates its object).
    pub(super) lifts: bool,
    /// The method switches, as `TIME s:METHOD`.
    pub(super) switches: Vec<String>,
    pub(super) worst_step: Duration,
    pub(super) overruns: usize,
    pub(super) start: Instant,
    /// Ticks done.
    pub(super) k: u64,
    pub(super) last_status: f64,
    /// The status line's first words (`--status-label`, followed by two spaces), or nothing.
    pub(super) label: String,
    /// `--fixed-method`: the method and assistance cannot be switched.
    pub(super) fixed_method: bool,
    /// `--hide-method`: the status line does not name the method.
    pub(super) hide_method: bool,
}

impl<'s> Segment<'s> {
    /// Opens the segment: the backend at the scene's start, the controller, the episode, the
    /// session log, and the viewer if `--rerun` finds one running; the clock starts last.
    pub(super) fn open(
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
        let state = StateShape {
            joints: scene.robot.robot.dof(),
            hypotheses: controller.belief().len(),
            twist: true,
            weights: 1 + controller.weights().goals.len(),
        };
        let writer =
            LogWriter::create(log_path, &metadata, Some(state)).map_err(|e| e.to_string())?;
        #[cfg(feature = "rerun")]
        let viewer = open_viewer(args, session)?;
        let lifts = backend.has_object(scene.true_target.unwrap_or(0));
        if mapping.button_bit(ButtonAction::Grasp) == 0 {
            eprintln!(
                "warning: mapping '{}' has no grasp button: the hand cannot close this session",
                mapping.name
            );
        }
        if session.method.confirms() && mapping.button_bit(ButtonAction::Confirm) == 0 {
            eprintln!(
                "warning: mapping '{}' has no confirm button: neither it nor the keys c and n \
                 select a target, and E-SPIN is B-SPIN this session",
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
            label: if args.status_label.is_empty() {
                String::new()
            } else {
                format!("{}  ", args.status_label)
            },
            fixed_method: args.fixed_method,
            hide_method: args.hide_method,
        })
    }

    /// One control tick: the episode's step, its new samples logged and their buttons acted
    /// on, the viewer's frame, the operator's commands, the status line, then the wait for the
    /// next tick; `Some` when the segment ends (the tick then neither counts nor waits).
    pub(super) fn tick(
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
    pub(super) fn log_new_samples(&mut self, commands: &mut Vec<KeyCommand>) -> Result<(), String> {
        let Some(trace) = self.episode.trace() else {
            return Ok(());
        };
        let mapping = self.session.mapping;
        while self.written < trace.samples.len() {
            let s = trace.samples[self.written];
            // The state is recorded until the first method switch (a replay runs one method,
            // and another method's belief may not even have the same entries); the samples
            // are recorded to the end.
            let state = Some(&trace.states[self.written]).filter(|_| self.switches.is_empty());
            self.writer.push(&s, state).map_err(|e| e.to_string())?;
            self.written += 1;
            let pressed = s.buttons & !self.last_buttons;
            self.last_buttons = s.buttons;
            for b in (0..32).filter(|b| pressed & (1 << b) != 0) {
                commands.extend(match mapping.button(b) {
                    // The episode toggles the hand, holds the twist while the clutch is
                    // released and hands confirm and cycle to the controller, on its own.
                    Some(
                        ButtonAction::Grasp
                        | ButtonAction::Clutch
                        | ButtonAction::Confirm
                        | ButtonAction::Cycle,
                    ) => None,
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
    pub(super) fn show_frame(&mut self, t: f64) -> Result<(), String> {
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
    pub(super) fn outcome_text(&self, o: Outcome) -> String {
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
    pub(super) fn act_on(&mut self, commands: Vec<KeyCommand>, t: f64) -> Option<End> {
        let mut quit = None;
        for c in commands {
            let before = (self.method, self.assisted);
            match c {
                KeyCommand::Quit => quit = Some(End::Quit("quit".into())),
                KeyCommand::Reset => quit = Some(End::Reset),
                KeyCommand::Assist | KeyCommand::NextMethod if self.fixed_method => {}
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
    /// the target pointed at (what a confirm press selects) and E-SPIN's confirmed one,
    /// clearance, the arm's manipulability and condition number, hand, the clutch (with a
    /// mapping that has one), and the loop's timing.
    pub(super) fn status_line(&self, out: &mut std::io::Stdout, t: f64) {
        let scene = self.session.scene;
        let (controller, overruns) = (&self.controller, self.overruns);
        let running = controller.method();
        let singularity = controller.policy_data().singularity();
        let b = controller.belief();
        let offset = usize::from(running.models_user());
        let goals = &b[offset.min(b.len())..];
        let lead = (0..goals.len().min(scene.targets.len()))
            .max_by(|&x, &y| goals[x].total_cmp(&goals[y]))
            .map_or("-", |i| scene.targets[i].name.as_str());
        let name = |i: usize| scene.targets.get(i).map_or("-", |t| t.name.as_str());
        let pointed = controller.pointed_target().map_or("-", name);
        let confirmed = match controller.selection() {
            Some((k, at)) => format!("{} {:.1} s ago", name(k), t - at),
            None if running.confirms() => "none".into(),
            None => "-".into(),
        };
        let beliefs: Vec<String> = scene
            .targets
            .iter()
            .zip(goals)
            .map(|(tg, p)| format!("{} {p:.2}", tg.name))
            .collect();
        // What tells the methods apart (the method, its arbitration and belief, the confirmed
        // target) is left out for a blinded participant.
        let assistance = if self.hide_method {
            String::new()
        } else {
            format!(
                "{running}  {}w_c {}  {}  lead {lead}  confirmed {confirmed}  ",
                if self.assisted {
                    ""
                } else {
                    "(assistance off)  "
                },
                if running.models_user() {
                    format!("{:.2}", b[0])
                } else {
                    "-".into()
                },
                beliefs.join(" "),
            )
        };
        let _ = write!(
            out,
            "\r\x1b[2K{}t {t:6.2} s  {assistance}pointing at {pointed}  clearance {}  manipulability {:.3} κ {:.0}  grasp {}{}  step ≤ {:.0} µs, {overruns} late",
            self.label,
            {
                let c = controller.policy_data().report.min_clearance;
                if c.is_finite() { format!("{:.0} mm", c * 1e3) } else { "–".into() }
            },
            singularity.manipulability,
            singularity.condition,
            if self.episode.grasp() { "closed" } else { "open" },
            clutch_state(self.session.mapping, self.last_buttons),
            self.worst_step.as_secs_f64() * 1e6,
        );
        let _ = out.flush();
    }

    /// Counts the tick (begun at `tick`) and sleeps until the next one is due; a tick already
    /// late counts as an overrun.
    pub(super) fn pace(&mut self, tick: Instant) {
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
    pub(super) fn finish(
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
            let stopped = self.writer.state_stopped_at();
            finish_log(self.writer, why, &self.switches, self.written, report)?;
            if let Some(n) = stopped {
                let _ = writeln!(
                    report,
                    "its state is recorded for the first {n} samples, up to the first method switch"
                );
            }
        }
        report.push_str(&recorded);
        Ok(end)
    }
}

/// A viewer to stream to when `--rerun` is given and one listens on port 9876.
#[cfg(feature = "rerun")]
pub(super) fn open_viewer(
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
pub(super) fn write_rrd(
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
pub(super) fn finish_log(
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

/// The clutch on the status line: nothing for a mapping without one, else whether it is held
/// (the device moves the arm only then).
fn clutch_state(mapping: &Mapping, buttons: u32) -> &'static str {
    match (
        mapping.button_bit(ButtonAction::Clutch),
        mapping.engaged(buttons),
    ) {
        (0, _) => "",
        (_, true) => "  clutch held",
        (_, false) => "  clutch released: input ignored",
    }
}
