//! `spin-sa eval`: the paper-style comparison of the arbitration methods, on one machine or
//! as shards of one grid (`--shard I/N`, then `spin-sa eval merge`).

use crate::{choice, emit};
use indicatif::{ProgressBar, ProgressStyle};
use spin_assist::{Likelihood, Method};
use spin_eval::eval;
use spin_eval::journal::Journal;
use spin_eval::plan::{Options, Plan};
use spin_eval::report;
use spin_eval::shard::{self, Shard};
use spin_rmp::ActionSpace;
use spin_session::operators::{profile, PROFILES};
use spin_session::spec::fnv1a_bytes;
use spin_sim::BackendKind;
use std::collections::HashSet;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set by Ctrl-C, SIGTERM or SIGHUP: no more episodes are started.
static STOP: AtomicBool = AtomicBool::new(false);

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    command: Option<EvalCommand>,
    /// Scenes: names of bundled scenes or paths to scene files, comma-separated.
    #[arg(long, default_value = spin_eval::plan::DEFAULT_SCENES, value_delimiter = ',')]
    scenes: Vec<String>,
    /// Methods (comma-separated, case-insensitive), or all.
    #[arg(long, default_value = "all", value_delimiter = ',', value_parser = choice::or::<Method>("all"))]
    methods: Vec<Option<Method>>,
    /// Operator profiles (comma-separated), or "all".
    #[arg(long, default_value = "all", value_delimiter = ',')]
    operators: Vec<String>,
    /// Action spaces: translation, se3, or native (comma-separated). native is each scene's
    /// own task as the paper pairs them: se3 where the tool can turn (the arm, the SE(2)
    /// body), translation where it cannot (the R² point robot).
    #[arg(long, default_value = "translation", value_delimiter = ',', value_parser = choice::or::<ActionSpace>("native"))]
    action_spaces: Vec<Option<ActionSpace>>,
    /// Likelihoods to compare (comma-separated); methods that do not infer a goal run once.
    #[arg(long, default_value = spin_eval::plan::DEFAULT_LIKELIHOODS, value_delimiter = ',', value_parser = choice::one::<Likelihood>())]
    likelihoods: Vec<Likelihood>,
    /// Seeds per cell (0..N).
    #[arg(long, default_value_t = 2)]
    seeds: u64,
    /// Backend: kinematic, dynamic (5 % heavier plant with joint friction), or rapier (physics:
    /// contacts, the targets' objects as bodies; success is lifting the true target 5 cm,
    /// lifting another is a wrong-object failure).
    #[arg(long, default_value = "kinematic", value_parser = choice::one::<BackendKind>())]
    backend: BackendKind,
    /// Episode timeout (s).
    #[arg(long, default_value_t = 30.0)]
    timeout: f64,
    /// The device mapping the synthetic operators move (crates/spin-io/presets.toml): e.g.
    /// spin-smooth, the default's twist through a critically damped filter of τ = 0.05 s.
    #[arg(long, default_value = spin_io::mapping::DEFAULT_PRESET)]
    mapping: String,
    /// Add N random variants of every scene (obstacles and targets moved by up to 3 cm,
    /// start joints by up to 0.1 rad; invalid draws are redrawn).
    /// At most 1000.
    #[arg(long, default_value_t = 0, value_name = "N", value_parser = clap::value_parser!(u64).range(0..=1000))]
    randomize: u64,
    /// A parameter file to use instead of the bundled params/spin.toml.
    #[arg(long, value_name = "FILE")]
    params: Option<PathBuf>,
    /// A sensitivity sweep: run the whole grid once per value of one parameter, named by its
    /// dotted path in the parameter file, e.g. belief.user_threshold=0.3,0.6,0.9 or
    /// arbitration.kappa=0,0.1,0.3 or rmp.operator.metric_linear=5000,20000,80000. Repeat it
    /// to sweep several parameters jointly (every combination); summary.md then ranks the
    /// settings per method (TSR over all episodes, then mean TCT) — the calibration table.
    #[arg(long, value_name = "KEY=V1,V2,...")]
    sweep: Vec<String>,
    /// Output folder: results.csv, summary.md and the figures (tsr, tct, ts, al, oe, belief;
    /// SVG and PNG). While the evaluation runs, each finished episode's row is appended to
    /// its journal there (episodes.journal), removed once the outputs are written.
    #[arg(long, default_value = "out/eval")]
    out: PathBuf,
    /// Go on with the evaluation a stopped run (killed, crashed, Ctrl-C) left in --out: the
    /// episodes in its journal are not run again, the rest are, and the outputs are the same,
    /// byte for byte, as an uninterrupted run's. The journal must be of the same grid,
    /// parameter file and build (it says so otherwise). Without --resume, a journal in --out
    /// is an error rather than thrown away.
    #[arg(long)]
    resume: bool,
    /// Run one shard of the grid: I/N runs every N-th episode of its global order (settings,
    /// then scene, method, likelihood, operator, action space, seed), from the I-th, with
    /// the same keys and seeds as the whole run. The folder keeps the shard's rows
    /// (shard.journal) and manifest (shard.json) beside its partial outputs; `spin-sa eval
    /// merge` of all N folders writes the whole grid's outputs, byte-identical to one run's.
    /// On a SLURM job array: --shard $((SLURM_ARRAY_TASK_ID+1))/$SLURM_ARRAY_TASK_COUNT.
    #[arg(long, value_name = "I/N")]
    shard: Option<Shard>,
}

#[derive(clap::Subcommand)]
enum EvalCommand {
    /// Merge the folders of `spin-sa eval --shard I/N` runs (all N shards of one grid, the
    /// same options and build) into one results.csv, summary.md and figures, byte-identical
    /// to the grid run on one machine. Example: spin-sa eval merge out/shard-*/ --out out/eval
    Merge(MergeArgs),
}

#[derive(clap::Args)]
struct MergeArgs {
    /// The shards' output folders (each with shard.json and shard.journal).
    #[arg(required = true, value_name = "DIR")]
    shards: Vec<PathBuf>,
    /// Output folder for the merged results.csv, summary.md and figures.
    #[arg(long, default_value = "out/eval")]
    out: PathBuf,
}

/// The journal's name in the output folder.
const JOURNAL: &str = "episodes.journal";

/// A hash of this build (the executable's bytes): a journal or shard of another build is
/// refused, since its rows may differ. On Linux the bytes are read through `/proc/self/exe`,
/// the running program's own file even after its path was replaced (a `cargo build` beside
/// a long evaluation: reading the path then failed with "… (deleted)").
fn build_hash() -> Result<String, String> {
    let own = std::path::Path::new("/proc/self/exe");
    let exe = if own.exists() {
        own.to_path_buf()
    } else {
        std::env::current_exe().map_err(|e| format!("this program's file: {e}"))?
    };
    let bytes = spin_model::files::read_bounded(&exe, 1 << 31, "this program")
        .map_err(|e| format!("{}: {e}", exe.display()))?;
    Ok(fnv1a_bytes(&bytes))
}

/// What the settings' runs gave: every row (the journal's included), and the first error
/// writing the journal.
struct Ran {
    rows: Vec<eval::Row>,
    journal_error: Option<String>,
}

pub fn run(args: Args) -> Result<(), String> {
    if let Some(EvalCommand::Merge(merge)) = args.command {
        return run_merge(merge);
    }
    let plan = Plan::new(options(&args)?)?;
    // The output folder first: not found unwritable after the simulation, not shared with
    // another run, and without what an earlier run left that this one would not overwrite.
    let _lock = prepare_output(&args.out)?;
    // Ctrl-C (or SIGTERM) starts no more episodes; what finished is written as usual, marked.
    ctrlc::set_handler(|| STOP.store(true, Ordering::SeqCst))
        .map_err(|e| format!("cannot catch Ctrl-C: {e}"))?;
    let identity = plan.fingerprint(&build_hash()?);
    // A shard's journal is of its shard only: resuming with another --shard is refused.
    let journal_identity = match args.shard {
        Some(s) => shard::journal_identity(&identity, s),
        None => identity.clone(),
    };
    let episodes = plan.episodes()?;
    // This run's episodes: the whole grid, or every n-th of its global order.
    let mine: HashSet<eval::RowKey> = episodes
        .into_iter()
        .enumerate()
        .filter(|(p, _)| args.shard.is_none_or(|s| s.takes(*p)))
        .map(|(_, (_, key, _))| key)
        .collect();
    let total = mine.len() as u64;
    let (journal, earlier) = open_journal(&args, &journal_identity, total)?;
    let done: HashSet<eval::RowKey> = earlier.iter().map(|r| r.key()).collect();
    let started = std::time::Instant::now();
    let ran = run_settings(&plan, &journal, earlier, &done, &mine, total)?;
    let stopped = STOP.load(Ordering::SeqCst);
    let preface = if stopped {
        format!(
            "> **Stopped early** ({}): {} of {total} episodes ran; every figure below is \
             over those only. `spin-sa eval --resume` with the same options runs the rest.\n\n",
            if ran.journal_error.is_some() {
                "the journal could not be written"
            } else {
                "Ctrl-C or a termination signal"
            },
            ran.rows.len(),
        )
    } else if let Some(s) = args.shard {
        format!(
            "> **Shard {s}**: {total} of the grid's {} episodes; every figure below is over \
             those only. `spin-sa eval merge` of the {} shards' folders writes the whole \
             grid's outputs.\n\n",
            plan.total, s.count
        )
    } else {
        String::new()
    };
    let scenes = report::SceneTargets::of(&plan.scenes);
    let (summary, figures) = report::write_outputs(&args.out, &ran.rows, &preface, &scenes)?;
    emit(&account(
        &summary, &ran.rows, &figures, &args.out, &done, started,
    ))?;
    if stopped {
        return Err(format!(
            "stopped early{}: {} of {total} episodes ran; their results are written, marked as \
             such, and --resume with the same options runs the rest (from {})",
            ran.journal_error
                .as_ref()
                .map_or(String::new(), |e| format!(" ({e})")),
            ran.rows.len(),
            journal.path().display()
        ));
    }
    let journal_path = journal.path().to_path_buf();
    drop(journal);
    match args.shard {
        // A shard's journal is its deliverable: kept as its rows, beside its manifest.
        Some(s) => {
            // The manifest first: a crash between the two leaves the journal for --resume,
            // never rows without their manifest.
            shard::Manifest::new(s, &identity, total, &plan).write(&args.out)?;
            let rows = args.out.join(shard::ROWS);
            std::fs::rename(&journal_path, &rows)
                .map_err(|e| format!("{}: {e}", rows.display()))?;
            eprintln!(
                "shard {s} done: its rows are in {}; `spin-sa eval merge` the {} shards' folders",
                rows.display(),
                s.count
            );
            Ok(())
        }
        // Everything is written: the journal has served.
        None => spin_model::files::remove_if_present(&journal_path)
            .map_err(|e| format!("{}: {e}", journal_path.display())),
    }
}

/// `spin-sa eval merge`: the shards' rows checked and merged, the outputs written.
fn run_merge(args: MergeArgs) -> Result<(), String> {
    let started = std::time::Instant::now();
    let merged = shard::merge(&args.shards)?;
    // The output folder is cleared of shard files: never one of the shards'.
    if let Ok(out) = std::fs::canonicalize(&args.out) {
        if let Some(d) = args
            .shards
            .iter()
            .find(|d| std::fs::canonicalize(d).is_ok_and(|d| d == out))
        {
            return Err(format!(
                "--out {}: is the shard folder {}; merge into another folder",
                args.out.display(),
                d.display()
            ));
        }
    }
    let _lock = prepare_output(&args.out)?;
    let (summary, figures) =
        report::write_outputs(&args.out, &merged.rows, "", &merged.manifest.scenes)?;
    emit(&format!(
        "{summary}\n{} episodes merged from {} shards in {:.1} s\nwrote results.csv, summary.md and {} figures (SVG and PNG) in {}\n",
        merged.rows.len(),
        args.shards.len(),
        started.elapsed().as_secs_f64(),
        figures.len(),
        args.out.display()
    ))
}

/// The options of `args`: names resolved (`all` expanded, profiles looked up).
fn options(args: &Args) -> Result<Options, String> {
    let operators = if args.operators.iter().any(|o| o == "all") {
        PROFILES.to_vec()
    } else {
        args.operators
            .iter()
            .map(|o| profile(o))
            .collect::<Result<_, _>>()?
    };
    Ok(Options {
        scenes: args.scenes.clone(),
        methods: choice::expand(&args.methods, Method::ALL),
        operators,
        action_spaces: args.action_spaces.clone(),
        likelihoods: args.likelihoods.clone(),
        seeds: args.seeds,
        backend: args.backend,
        timeout: args.timeout,
        mapping: args.mapping.clone(),
        randomize: args.randomize,
        params: args.params.clone(),
        sweep: args.sweep.clone(),
    })
}

/// The output folder made, probed, locked, and cleared of the results, figures and shard
/// files an earlier run left (the journal stays: it is for `--resume`).
fn prepare_output(out: &std::path::Path) -> Result<spin_model::files::FolderLock, String> {
    report::prepare_output(out, &[shard::MANIFEST, shard::ROWS])
}

/// The journal to append to, and the rows an earlier run of this grid left in it
/// (`--resume`); a journal without `--resume` is an error, not thrown away.
fn open_journal(
    args: &Args,
    identity: &str,
    total: u64,
) -> Result<(Journal, Vec<eval::Row>), String> {
    let path = args.out.join(JOURNAL);
    if std::fs::symlink_metadata(&path).is_err() {
        if args.resume {
            eprintln!(
                "--resume: no journal in {}: nothing to resume, starting",
                args.out.display()
            );
        }
        return Ok((Journal::create(&path, identity)?, Vec::new()));
    }
    if !args.resume {
        return Err(format!(
            "{}: an earlier evaluation stopped here without finishing; --resume goes on with \
             it (the same options), or remove the file to start again",
            path.display()
        ));
    }
    let (journal, earlier) = Journal::resume(&path, identity)?;
    if !earlier.is_empty() {
        eprintln!(
            "--resume: {} of {total} episodes are in {}; running the other {}",
            earlier.len(),
            path.display(),
            total.saturating_sub(earlier.len() as u64)
        );
    }
    Ok((journal, earlier))
}

/// Runs every setting's grid's episodes in `mine` but those in `done`, each row appended to
/// the journal as it finishes (the first failure to append stops the run), merged with the
/// journal's rows and put in the outputs' order.
fn run_settings(
    plan: &Plan,
    journal: &Journal,
    earlier: Vec<eval::Row>,
    done: &HashSet<eval::RowKey>,
    mine: &HashSet<eval::RowKey>,
    total: u64,
) -> Result<Ran, String> {
    let journal_error = std::sync::Mutex::new(None::<String>);
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} episodes ({eta} left)",
        )
        .map_err(|e| e.to_string())?
        .progress_chars("=> "),
    );
    bar.set_position(done.len() as u64);
    let mut rows = earlier;
    for index in 0..plan.settings.len() {
        let params = plan.params(index)?;
        let grid = plan.grid(index, &params);
        let on_row = |row: &eval::Row| {
            bar.inc(1);
            if let Err(e) = journal.append(row) {
                journal_error
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .get_or_insert(e.to_string());
                STOP.store(true, Ordering::SeqCst);
            }
        };
        let hooks = eval::Hooks {
            skip: &|k| done.contains(k) || !mine.contains(k),
            on_row: &on_row,
            stop: &STOP,
        };
        rows.extend(eval::run_with(&grid, &hooks));
    }
    bar.finish_and_clear();
    let labels: Vec<String> = plan.settings.iter().map(|s| s.label.clone()).collect();
    Ok(Ran {
        rows: shard::in_output_order(rows, &labels),
        journal_error: journal_error
            .into_inner()
            .unwrap_or_else(|p| p.into_inner()),
    })
}

/// What a run prints: the summary and its account (episodes, simulated time, rate, files).
fn account(
    summary: &str,
    rows: &[eval::Row],
    figures: &[PathBuf],
    out: &std::path::Path,
    done: &HashSet<eval::RowKey>,
    started: std::time::Instant,
) -> String {
    // The rate is of the episodes this run simulated, not of those it read from its journal.
    let simulated: f64 = rows
        .iter()
        .filter(|r| !done.contains(&r.key()))
        .map(|r| r.result.duration)
        .sum();
    let wall = started.elapsed().as_secs_f64();
    let threads = rayon::current_num_threads();
    format!(
        "{summary}\n{} episodes{}, {simulated:.0} s simulated in {wall:.1} s on {threads} threads ({:.0}× real time per thread)\nwrote {}, {} and {} figures (SVG and PNG) in {}\n",
        rows.len(),
        if done.is_empty() {
            String::new()
        } else {
            format!(" ({} of them from the journal)", done.len())
        },
        simulated / wall / threads as f64,
        out.join("results.csv").display(),
        out.join("summary.md").display(),
        figures.len(),
        out.display()
    )
}
