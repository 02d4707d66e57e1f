//! `spin-sa study`: plan a within-subjects user study, walk a participant through it (live
//! teleoperation, or a synthetic participant for pilots and tests), analyse it.

use crate::emit;
use spin_eval::study::{self, Study, Sus, Tlx, TrialRecord};
use spin_scene::Scene;
use spin_session::episode::EpisodeConfig;
use spin_session::route::RouteMap;
use spin_session::{Input, Params, SessionSpec, Synthetic};
use std::io::{BufRead, Write as _};
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(clap::Subcommand)]
pub enum Command {
    /// Plan a study: a balanced (Williams) Latin-square order of the conditions per
    /// participant, the scene/target pairs of each condition in rotating order, practice
    /// trials first, a seed per trial. Example: spin-sa study plan --participants 12
    /// --methods PT,B-SPIN,E-SPIN --scenes clutter,shelf-l --trials 4 --out study/study.toml
    Plan(PlanArgs),
    /// Walk one participant through their sequence: each trial a teleoperation session
    /// (started with Enter; the status line says condition and trial), its session log and
    /// record written beside the study; the NASA-TLX and SUS asked in the terminal after each
    /// condition. Resumes where it stopped (a crash, Ctrl-C): finished trials and
    /// questionnaires are kept. With --operator, a synthetic participant runs the trials
    /// (a pilot, a test) and --answers scripts the questionnaires.
    Run(RunArgs),
    /// Analyse the participants who finished: per condition TSR, TCT, OE, AL, NASA-TLX and
    /// SUS; Friedman tests with Wilcoxon signed-rank post-hocs (Holm-corrected) and effect
    /// sizes; writes summary.md and study.svg/png.
    Analyze(AnalyzeArgs),
}

#[derive(clap::Args)]
pub struct PlanArgs {
    /// Participants.
    #[arg(long)]
    participants: usize,
    /// The conditions: methods, comma-separated (case-insensitive).
    #[arg(long, value_delimiter = ',', default_value = "PT,B-SPIN,E-SPIN", value_parser = crate::choice::one::<spin_assist::Method>())]
    methods: Vec<spin_assist::Method>,
    /// Scenes (bundled names or files), comma-separated; every target of each is a trial's.
    #[arg(long, value_delimiter = ',', default_value = "clutter,shelf-l")]
    scenes: Vec<String>,
    /// Measured trials per condition.
    #[arg(long, default_value_t = 4)]
    trials: usize,
    /// Practice trials per condition, before the measured ones.
    #[arg(long, default_value_t = 1)]
    practice: usize,
    /// The seed of every trial's seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Backend: kinematic, dynamic or rapier.
    #[arg(long, default_value = "dynamic", value_parser = crate::choice::one::<spin_sim::BackendKind>())]
    backend: spin_sim::BackendKind,
    /// Action space: se3 or translation.
    #[arg(long, default_value = "se3", value_parser = crate::choice::one::<spin_rmp::ActionSpace>())]
    action_space: spin_rmp::ActionSpace,
    /// A trial's time limit (s).
    #[arg(long, default_value_t = 60.0)]
    timeout: f64,
    /// Device mapping preset.
    #[arg(long, default_value = spin_io::mapping::DEFAULT_PRESET)]
    mapping: String,
    /// Ask the NASA-TLX's 15 pairwise comparisons too (the weighted TLX).
    #[arg(long)]
    tlx_weights: bool,
    /// Tell participants each condition's method (on the status line); by default they are
    /// blinded to it (the status line says "condition 2 of 3").
    #[arg(long)]
    show_method: bool,
    /// The study file to write (refused if it exists).
    #[arg(long, default_value = "study/study.toml")]
    out: PathBuf,
}

#[derive(clap::Args)]
pub struct RunArgs {
    /// The study file.
    study: PathBuf,
    /// The participant (P01, …).
    #[arg(long)]
    participant: String,
    /// Where the participants' data goes (default: beside the study file, a folder named as
    /// it without .toml).
    #[arg(long)]
    data: Option<PathBuf>,
    /// A synthetic participant: this operator profile drives every trial (seeded by the
    /// trial's seed), no device or key needed.
    #[arg(long, value_name = "PROFILE")]
    operator: Option<String>,
    /// Scripted questionnaire answers (TOML): per method a table with `tlx` (six 0–100),
    /// `tlx_choices` (15, each one of its pair's subscales, when the study weights the TLX)
    /// and `sus` (ten 1–5). Without it the terminal asks.
    #[arg(long, value_name = "FILE")]
    answers: Option<PathBuf>,
    /// Input of a live participant: keyboard, spacemouse, spacenavd (see teleop --help).
    #[arg(long, default_value = "keyboard")]
    input: String,
}

#[derive(clap::Args)]
pub struct AnalyzeArgs {
    /// The study file.
    study: PathBuf,
    /// The participants' data (default: as `study run`'s).
    #[arg(long)]
    data: Option<PathBuf>,
    /// Output folder for summary.md and the figure (default: DATA/analysis).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(command: Command) -> Result<(), String> {
    match command {
        Command::Plan(a) => plan(a),
        Command::Run(a) => run_participant(a),
        Command::Analyze(a) => analyze(a),
    }
}

fn plan(a: PlanArgs) -> Result<(), String> {
    spin_session::episode::check_duration("--timeout", a.timeout)?;
    let scenes = a
        .scenes
        .iter()
        .map(|n| {
            let s = Scene::load(&crate::scene_path(n)).map_err(|e| e.to_string())?;
            Ok((
                n.clone(),
                s.targets.iter().map(|t| t.name.clone()).collect(),
            ))
        })
        .collect::<Result<Vec<(String, Vec<String>)>, String>>()?;
    let design = study::Design {
        methods: a.methods.iter().map(|m| m.to_string()).collect(),
        trials: a.trials,
        practice: a.practice,
        seed: a.seed,
        backend: a.backend.name(),
        action_space: a.action_space.name().into(),
        timeout: a.timeout,
        mapping: a.mapping,
        tlx_weights: a.tlx_weights,
        show_method: a.show_method,
    };
    let study = study::plan(a.participants, &scenes, &design)?;
    if std::fs::symlink_metadata(&a.out).is_ok() {
        return Err(format!(
            "{}: exists; a study file is not overwritten",
            a.out.display()
        ));
    }
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        spin_model::files::prepare_output_dir(dir)
            .map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    spin_model::files::write_atomic(&a.out, study.to_toml().as_bytes())
        .map_err(|e| format!("{}: {e}", a.out.display()))?;
    let rows = study::williams(study.design.methods.len()).len();
    let balance = if a.participants.is_multiple_of(rows) {
        format!(
            "balanced: {} participants fill the {rows} orders",
            a.participants
        )
    } else {
        format!("not balanced: the design has {rows} orders; use a multiple of {rows} participants")
    };
    emit(&format!(
        "wrote {}: {} participants × {} conditions × ({} practice + {} measured) trials; {balance}\nrun one: spin-sa study run {} --participant P01\n",
        a.out.display(),
        a.participants,
        study.design.methods.len(),
        study.design.practice,
        study.design.trials,
        a.out.display()
    ))
}

/// The data folder of a study: `--data`, else beside the study file, named as its stem.
fn data_dir(study: &Path, data: Option<PathBuf>) -> PathBuf {
    data.unwrap_or_else(|| {
        let stem = study
            .file_stem()
            .map_or("study".into(), |s| s.to_string_lossy().into_owned());
        study.with_file_name(stem)
    })
}

fn run_participant(a: RunArgs) -> Result<(), String> {
    let study = Study::load(&a.study)?;
    let participant = study.participant(&a.participant)?.clone();
    let data = data_dir(&a.study, a.data.clone());
    let operator = a
        .operator
        .as_deref()
        .map(spin_session::operators::profile)
        .transpose()?;
    let answers = a
        .answers
        .as_deref()
        .map(|path| study::ScriptedAnswers::load(path, &study.design))
        .transpose()?;
    // Ctrl-C between trials ends the run (every file is written whole); during a live trial
    // it ends the trial, unrecorded, and then the run.
    crate::teleop::catch_interrupts()?;
    let person = data.join(&participant.id);
    spin_model::files::prepare_output_dir(&person)
        .map_err(|e| format!("{}: {e}", person.display()))?;
    let _lock = spin_model::files::FolderLock::take(&person)
        .map_err(|e| format!("{}: {e}", person.display()))?;
    let params = Params::load(None)?;
    let backend = spin_sim::BackendKind::parse(&study.design.backend).map_err(|e| e.to_string())?;
    let action_space =
        spin_rmp::ActionSpace::parse(&study.design.action_space).map_err(|e| e.to_string())?;
    let presets = spin_session::spec::presets(None)?;
    let mut ran = 0;
    let mut kept = 0;
    let k = participant.conditions.len();
    for (ci, condition) in participant.conditions.iter().enumerate() {
        let dir = study::condition_dir(&data, &participant.id, ci, &condition.method);
        spin_model::files::prepare_output_dir(&dir)
            .map_err(|e| format!("{}: {e}", dir.display()))?;
        let method = spin_assist::Method::parse(&condition.method).map_err(|e| e.to_string())?;
        for (ti, trial) in condition.trials.iter().enumerate() {
            let stem = study::trial_stem(&study, ti);
            let record_path = dir.join(format!("{stem}.json"));
            if record_path.exists() {
                kept += 1;
                continue;
            }
            let label = format!(
                "condition {} of {k}, {} {} of {}",
                ci + 1,
                if trial.practice { "practice" } else { "trial" },
                if trial.practice {
                    ti + 1
                } else {
                    ti + 1 - study.design.practice
                },
                if trial.practice {
                    study.design.practice
                } else {
                    study.design.trials
                }
            );
            let scene_path = crate::scene_path(&trial.scene);
            let scene = Scene::load(&scene_path)
                .map_err(|e| e.to_string())?
                .with_true_target(&trial.target)?;
            let mapping = spin_session::spec::for_world(
                spin_session::spec::pick(&presets, &study.design.mapping)?,
                &scene,
            )?;
            let session = SessionSpec {
                action_space,
                timeout: study.design.timeout,
                mapping: &mapping,
                ..SessionSpec::new(&scene_path, &scene, method, &params, backend)
            };
            let log = dir.join(format!("{stem}.csv"));
            // What an attempt stopped before left: the log and its reset segments' (STEM-N).
            for n in 1.. {
                let old = if n == 1 {
                    log.clone()
                } else {
                    dir.join(format!("{stem}-{n}.csv"))
                };
                if n > 1 && !old.exists() {
                    break;
                }
                spin_model::files::remove_if_present(&old)
                    .map_err(|e| format!("{}: {e}", old.display()))?;
            }
            let (result, log) = match operator {
                Some(profile) => {
                    let op = Synthetic {
                        profile,
                        seed: trial.seed,
                    };
                    let cfg = EpisodeConfig {
                        record_trace: true,
                        ..session.episode_config()
                    };
                    let result =
                        session.run_synthetic(op, &cfg, Arc::new(RouteMap::new(&scene)), None);
                    let trace = result.trace.as_ref().ok_or("the trial recorded no trace")?;
                    spin_session::spec::write_log(
                        &log,
                        &session.metadata(Input::Operator(op))?,
                        trace,
                    )?;
                    (result, log)
                }
                None => live_trial(&a, &study, &session, trial, &label, &log)?,
            };
            let m = &result.metrics;
            study::write_json(
                &record_path,
                &TrialRecord {
                    participant: participant.id.clone(),
                    condition: ci + 1,
                    method: condition.method.clone(),
                    trial: stem.clone(),
                    practice: trial.practice,
                    scene: trial.scene.clone(),
                    target: trial.target.clone(),
                    seed: trial.seed,
                    outcome: result.outcome.label().into(),
                    cause: result.outcome.cause(),
                    tct: m.tct,
                    oe: m.effort,
                    al: m.alignment_linear,
                    ts: m.ts,
                    duration: result.duration,
                    log: log
                        .file_name()
                        .map_or(String::new(), |n| n.to_string_lossy().into_owned()),
                },
            )?;
            ran += 1;
            eprintln!(
                "{}: {label}: {} ({})",
                participant.id,
                result.outcome.label(),
                trial.scene
            );
        }
        questionnaires(&study, &dir, &condition.method, answers.as_ref(), ci + 1, k)?;
    }
    emit(&format!(
        "participant {}: {k} conditions done ({ran} trials run now, {kept} kept from before); data in {}\n",
        participant.id,
        person.display()
    ))
}

/// One live trial: the participant presses Enter, `teleop` runs the session (its status
/// line labelled), and the trial's result is its log replayed (the metrics `spin-sa replay`
/// gives; the last segment's if the participant reset). A quit, a lost device or a signal
/// is an error: the trial is not recorded, and the next `study run` starts it again.
fn live_trial(
    a: &RunArgs,
    study: &Study,
    session: &SessionSpec,
    trial: &study::Trial,
    label: &str,
    log: &Path,
) -> Result<(spin_session::episode::EpisodeResult, PathBuf), String> {
    ask_line(&format!(
        "\n{label}: grasp '{}' in scene '{}'. Press Enter to start.",
        trial.target, trial.scene
    ))?;
    #[derive(clap::Parser)]
    struct Teleop {
        #[command(flatten)]
        args: crate::teleop::Args,
    }
    let argv: Vec<String> = [
        "teleop".to_string(),
        "--scene".into(),
        session.scene_path.display().to_string(),
        "--target".into(),
        trial.target.clone(),
        "--method".into(),
        session.method.to_string(),
        "--input".into(),
        a.input.clone(),
        "--mapping".into(),
        study.design.mapping.clone(),
        "--backend".into(),
        study.design.backend.clone(),
        "--action-space".into(),
        study.design.action_space.clone(),
        "--duration".into(),
        study.design.timeout.to_string(),
        "--log".into(),
        log.display().to_string(),
        "--status-label".into(),
        label.into(),
        "--fixed-method".into(),
    ]
    .into_iter()
    .chain((!study.design.show_method).then(|| "--hide-method".to_string()))
    .collect::<Vec<String>>();
    let teleop = <Teleop as clap::Parser>::try_parse_from(argv).map_err(|e| e.to_string())?;
    let ended = crate::teleop::session(teleop.args)?;
    if let Some(why) = ended.quit {
        return Err(format!(
            "{label}: stopped ({why}); the trial is not done (its log {} is kept): the same \
             `spin-sa study run` command goes on from it",
            ended.log.display()
        ));
    }
    // The trial is the last segment: after a reset the participant started again.
    let (recorded, _) = spin_io::log::read(&ended.log, spin_io::log::ReadOptions::default())
        .map_err(|e| e.to_string())?;
    let replayed = spin_session::replay::replay(&spin_session::replay::ReplaySpec {
        session: *session,
        log: &recorded,
        field: None,
        keep_trace: false,
    });
    Ok((replayed.result, ended.log))
}

/// Prints `prompt` to stderr and reads a line of stdin; the end of input is an error.
fn ask_line(prompt: &str) -> Result<String, String> {
    eprintln!("{prompt}");
    let _ = std::io::stderr().flush();
    let mut line = String::new();
    let n = std::io::stdin()
        .lock()
        .read_line(&mut line)
        .map_err(|e| format!("stdin: {e}"))?;
    if n == 0 {
        return Err("the questionnaire's input ended (stdin closed) before its answers".into());
    }
    Ok(line.trim().to_string())
}

/// Asks until the answer parses as an integer in `range` (at most 5 tries).
fn ask_number(prompt: &str, range: std::ops::RangeInclusive<u32>) -> Result<u32, String> {
    for _ in 0..5 {
        let text = ask_line(prompt)?;
        match text.parse::<u32>() {
            Ok(v) if range.contains(&v) => return Ok(v),
            _ => eprintln!(
                "  '{text}': a whole number from {} to {}, please",
                range.start(),
                range.end()
            ),
        }
    }
    Err(format!("no valid answer to '{prompt}' in 5 tries"))
}

/// The NASA-TLX and SUS of a condition, unless already answered: scripted by `answers`
/// (keyed by method), else asked in the terminal.
fn questionnaires(
    study: &Study,
    dir: &Path,
    method: &str,
    answers: Option<&std::collections::BTreeMap<String, study::ScriptedAnswers>>,
    condition: usize,
    k: usize,
) -> Result<(), String> {
    let scripted = match answers {
        Some(all) => Some(
            all.get(method)
                .ok_or_else(|| format!("the answers file has no [\"{method}\"] table"))?,
        ),
        None => None,
    };
    let tlx_path = dir.join(study::TLX_FILE);
    if !tlx_path.exists() {
        let tlx = match scripted {
            Some(s) => Tlx::new(s.tlx.clone(), s.tlx_choices.clone())?,
            None => {
                eprintln!("\nCondition {condition} of {k} done. NASA-TLX: rate each from 0 (very low) to 100 (very high).");
                let ratings = study::TLX_SCALES
                    .iter()
                    .map(|q| ask_number(&format!("  {q} [0–100]"), 0..=100))
                    .collect::<Result<Vec<_>, _>>()?;
                let choices = if study.design.tlx_weights {
                    eprintln!("Which of the two contributed more to the workload of the task?");
                    let names: Vec<&str> = study::TLX_SCALES
                        .iter()
                        .map(|q| q.split(':').next().unwrap_or(q))
                        .collect();
                    Some(
                        study::tlx_pairs()
                            .into_iter()
                            .map(|(i, j)| {
                                let pick = ask_number(
                                    &format!("  1 {} or 2 {}? [1/2]", names[i], names[j]),
                                    1..=2,
                                )?;
                                Ok(if pick == 1 { i } else { j })
                            })
                            .collect::<Result<Vec<_>, String>>()?,
                    )
                } else {
                    None
                };
                Tlx::new(ratings, choices)?
            }
        };
        study::write_json(&tlx_path, &tlx)?;
    }
    let sus_path = dir.join(study::SUS_FILE);
    if !sus_path.exists() {
        let sus = match scripted {
            Some(s) => Sus::new(s.sus.clone())?,
            None => {
                eprintln!("SUS: 1 strongly disagree … 5 strongly agree.");
                Sus::new(
                    study::SUS_ITEMS
                        .iter()
                        .map(|q| ask_number(&format!("  {q} [1–5]"), 1..=5))
                        .collect::<Result<Vec<_>, _>>()?,
                )?
            }
        };
        study::write_json(&sus_path, &sus)?;
    }
    Ok(())
}

fn analyze(a: AnalyzeArgs) -> Result<(), String> {
    let study = Study::load(&a.study)?;
    let data = data_dir(&a.study, a.data);
    let out = a.out.unwrap_or_else(|| data.join("analysis"));
    let analysis = study::analyze(&study, &data)?;
    spin_model::files::prepare_output_dir(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let summary = out.join("summary.md");
    spin_model::files::write_atomic(&summary, analysis.summary.as_bytes())
        .map_err(|e| format!("{}: {e}", summary.display()))?;
    let figures = spin_eval::figures::write_boxes(
        &out,
        "study",
        "Per condition, one value per participant",
        &analysis.panels,
    )
    .map_err(|e| e.to_string())?;
    emit(&format!(
        "{}\nwrote {}, {} and {}\n",
        analysis.summary,
        summary.display(),
        figures[0].display(),
        figures[1].display()
    ))
}
