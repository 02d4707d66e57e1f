//! A within-subjects user study of the methods, as the field runs one: every participant
//! meets every condition (a method), in an order balanced across participants by a
//! Williams Latin square (each condition once in each position, and each condition directly
//! after each other equally often: first-order carry-over balanced), with practice trials
//! before each condition's measured ones, the scene/target pairs of a condition in a
//! rotating order, and a seed per trial. After each condition the participant answers the
//! NASA-TLX (six 0–100 scales; the 15 pairwise comparisons as an option, Hart & Staveland
//! 1988) and the SUS (ten 1–5 items, Brooke 1996).
//!
//! This module holds the study file ([`Study`], TOML), its plan ([`plan`]), the records a
//! run leaves ([`TrialRecord`], [`Tlx`], [`Sus`], one JSON file each, beside each trial's
//! session log) and the analysis ([`analyze`]): per condition TSR, TCT, OE, AL, TLX and SUS,
//! Friedman tests with Wilcoxon signed-rank post-hocs (Holm-corrected) and effect sizes
//! ([`crate::stats`]), a figure and `summary.md`. Running a participant is `spin-sa study
//! run` (the terminal, a device, the teleoperation loop).

use crate::stats;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The study file format's tag.
pub const FORMAT: &str = "spin-sa study 1";

/// A study: its design and every participant's sequence of conditions and trials.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Study {
    /// [`FORMAT`].
    pub format: String,
    /// The scenes trials are drawn from (bundled names or files).
    pub scenes: Vec<String>,
    /// The design.
    pub design: Design,
    /// The participants, in the order they were planned.
    pub participants: Vec<Participant>,
}

/// What a study's conditions and trials are.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Design {
    /// The conditions: one method each.
    pub methods: Vec<String>,
    /// Measured trials per condition.
    pub trials: usize,
    /// Practice trials per condition, before its measured ones (not analysed).
    pub practice: usize,
    /// The seed every trial's seed is drawn from.
    pub seed: u64,
    /// Backend: kinematic, dynamic or rapier.
    pub backend: String,
    /// Action space: se3 or translation.
    pub action_space: String,
    /// A trial's time limit (s).
    pub timeout: f64,
    /// The device mapping preset.
    pub mapping: String,
    /// Whether the NASA-TLX asks its 15 pairwise comparisons (the weighted TLX) after the
    /// ratings; without, the raw TLX (the ratings' mean).
    pub tlx_weights: bool,
    /// Whether a participant is told the condition's method; by default not (blinded: the
    /// status line names the condition by its number only). Either way the method is fixed
    /// for the trial: the teleoperation keys that switch it do nothing.
    #[serde(default)]
    pub show_method: bool,
}

/// One participant's sequence.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Participant {
    /// Their identifier (`P01`, …).
    pub id: String,
    /// The conditions in the order they meet them.
    pub conditions: Vec<Condition>,
}

/// One condition of a participant's sequence.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Condition {
    /// The method.
    pub method: String,
    /// Its trials, practice first.
    pub trials: Vec<Trial>,
}

/// One trial: grasp `target` in `scene`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trial {
    /// The scene.
    pub scene: String,
    /// The target to grasp.
    pub target: String,
    /// The trial's seed (a synthetic participant's noise; the record of a person's).
    pub seed: u64,
    /// A practice trial (not analysed).
    pub practice: bool,
}

/// The rows of a Williams design for `k` conditions (Williams 1949): row r is
/// (s_j + r) mod k with s = 0, 1, k−1, 2, k−2, …; for odd k the mirrored rows follow, so
/// 2k rows. Each condition is once in each row and each column, and each ordered pair of
/// conditions is adjacent (one directly after the other) equally often.
pub fn williams(k: usize) -> Vec<Vec<usize>> {
    let first: Vec<usize> = (0..k)
        .map(|j| {
            if j % 2 == 1 {
                j.div_ceil(2)
            } else {
                (k - j / 2) % k
            }
        })
        .collect();
    let mut rows: Vec<Vec<usize>> = (0..k)
        .map(|r| first.iter().map(|s| (s + r) % k).collect())
        .collect();
    if k % 2 == 1 {
        let mirrored: Vec<Vec<usize>> = rows
            .iter()
            .map(|r| r.iter().rev().copied().collect())
            .collect();
        rows.extend(mirrored);
    }
    rows
}

/// SplitMix64's output function: a trial's seed from the study's and its place.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The study of `o`: participant p's conditions in row p mod rows of [`williams`]; within
/// a condition, the (scene, target) pairs (every target of every scene) in rotating order —
/// the measured trials of condition c start at pair (p + c) · K mod m (K trials) and take
/// the next ones cyclically, the practice trials the pairs after those — so successive
/// participants' windows in a condition tile the cycle of pairs, and every pair comes
/// equally often in each condition once participants × K is a multiple of m. Seeds: [`mix`] of the study's
/// seed and the trial's place.
pub fn plan(
    participants: usize,
    scenes: &[(String, Vec<String>)],
    o: &Design,
) -> Result<Study, String> {
    if participants == 0 || o.methods.is_empty() || o.trials == 0 {
        return Err("a study needs participants, methods and at least one trial".into());
    }
    let pairs: Vec<(&str, &str)> = scenes
        .iter()
        .flat_map(|(s, targets)| targets.iter().map(move |t| (s.as_str(), t.as_str())))
        .collect();
    if pairs.is_empty() {
        return Err("the scenes have no targets".into());
    }
    let k = o.methods.len();
    let square = williams(k);
    let m = pairs.len();
    let participants = (0..participants)
        .map(|p| Participant {
            id: format!("P{:02}", p + 1),
            conditions: square[p % square.len()]
                .iter()
                .enumerate()
                .map(|(position, &c)| {
                    let start = (p + c) * o.trials;
                    let trial = |j: usize, practice: bool| {
                        let (scene, target) = pairs[(start + j) % m];
                        Trial {
                            scene: scene.into(),
                            target: target.into(),
                            seed: mix(o.seed
                                ^ mix(((p as u64) << 40) ^ ((position as u64) << 20) ^ j as u64)),
                            practice,
                        }
                    };
                    Condition {
                        method: o.methods[c].clone(),
                        trials: (0..o.practice)
                            .map(|j| trial(o.trials + j, true))
                            .chain((0..o.trials).map(|j| trial(j, false)))
                            .collect(),
                    }
                })
                .collect(),
        })
        .collect();
    let study = Study {
        format: FORMAT.into(),
        scenes: scenes.iter().map(|(s, _)| s.clone()).collect(),
        design: o.clone(),
        participants,
    };
    // What `Study::load` will ask of the file, asked of the plan before it is written.
    study.check()?;
    Ok(study)
}

impl Study {
    /// Reads a study file; errors name the file, line and column.
    pub fn load(path: &Path) -> Result<Study, String> {
        let text =
            spin_model::files::read_text(path, spin_model::files::TEXT_LIMIT, "a study file")
                .map_err(|e| format!("{}: {e}", path.display()))?;
        let study: Study = toml::from_str(&text).map_err(|e| toml_error(path, &text, &e))?;
        if study.format != FORMAT {
            return Err(format!(
                "{}: format '{}', this build reads '{FORMAT}'",
                path.display(),
                study.format
            ));
        }
        study
            .check()
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(study)
    }

    /// What a run and the analysis rely on: the design's names parse, participant ids are
    /// unique, each participant's conditions are the methods once each, and each condition
    /// has its practice trials first, then its measured ones.
    fn check(&self) -> Result<(), String> {
        let d = &self.design;
        for m in &d.methods {
            spin_assist::Method::parse(m).map_err(|e| format!("design.methods: {e}"))?;
            if d.methods.iter().filter(|x| *x == m).count() > 1 {
                return Err(format!("design.methods: '{m}' is given twice"));
            }
        }
        spin_sim::BackendKind::parse(&d.backend).map_err(|e| format!("design.backend: {e}"))?;
        spin_rmp::ActionSpace::parse(&d.action_space)
            .map_err(|e| format!("design.action_space: {e}"))?;
        let mut sorted_methods = d.methods.clone();
        sorted_methods.sort();
        for (i, p) in self.participants.iter().enumerate() {
            if self.participants[..i].iter().any(|q| q.id == p.id) {
                return Err(format!("participant '{}' is given twice", p.id));
            }
            let mut theirs: Vec<String> = p.conditions.iter().map(|c| c.method.clone()).collect();
            theirs.sort();
            if theirs != sorted_methods {
                return Err(format!(
                    "participant {}: the conditions are {theirs:?}, the design's methods {:?} once each",
                    p.id, d.methods
                ));
            }
            for c in &p.conditions {
                let practice = c.trials.iter().take_while(|t| t.practice).count();
                if c.trials.len() != d.practice + d.trials
                    || practice != d.practice
                    || c.trials[practice..].iter().any(|t| t.practice)
                {
                    return Err(format!(
                        "participant {}, condition {}: {} trials ({practice} practice first); the \
                         design has {} practice then {} measured",
                        p.id,
                        c.method,
                        c.trials.len(),
                        d.practice,
                        d.trials
                    ));
                }
            }
        }
        Ok(())
    }

    /// The study file's text.
    pub fn to_toml(&self) -> String {
        format!(
            "# A within-subjects study of the methods, planned by `spin-sa study plan`: each\n\
             # participant's conditions in a Williams Latin-square order, practice trials first\n\
             # in each condition. Run one: spin-sa study run FILE --participant P01\n{}",
            toml::to_string(self).expect("a study serialises")
        )
    }

    /// The participant `id`, or an error listing the participants.
    pub fn participant(&self, id: &str) -> Result<&Participant, String> {
        self.participants
            .iter()
            .find(|p| p.id == id)
            .ok_or_else(|| {
                let ids: Vec<&str> = self.participants.iter().map(|p| p.id.as_str()).collect();
                format!(
                    "no participant '{id}' in the study (its participants: {})",
                    ids.join(", ")
                )
            })
    }
}

/// Where a participant's condition `index` (from 0) keeps its trials and questionnaires:
/// `DATA/P01/c1-PT`.
pub fn condition_dir(data: &Path, participant: &str, index: usize, method: &str) -> PathBuf {
    data.join(participant)
        .join(format!("c{}-{method}", index + 1))
}

/// A trial's files' stem in its condition's folder, from trial 0: `trial-01`, or
/// `practice-01` for a practice trial.
pub fn trial_stem(study: &Study, index: usize) -> String {
    if index < study.design.practice {
        format!("practice-{:02}", index + 1)
    } else {
        format!("trial-{:02}", index - study.design.practice + 1)
    }
}

/// What a finished trial left, beside its session log (`STEM.json`); written last, so its
/// presence marks the trial done.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// The participant.
    pub participant: String,
    /// The condition's place in their sequence, from 1.
    pub condition: usize,
    /// Its method.
    pub method: String,
    /// The trial's stem (`trial-03`).
    pub trial: String,
    /// A practice trial.
    pub practice: bool,
    /// The scene.
    pub scene: String,
    /// The target.
    pub target: String,
    /// Its seed.
    pub seed: u64,
    /// The outcome's label (success, collision, timeout, …).
    pub outcome: String,
    /// Why it failed (empty on success).
    pub cause: String,
    /// Task completion time (s), on success.
    pub tct: Option<f64>,
    /// Operator effort (s).
    pub oe: f64,
    /// Alignment of the operator's command with the motion (linear part).
    pub al: Option<f64>,
    /// Trajectory smoothness (TS).
    pub ts: f64,
    /// How long the trial ran (s).
    pub duration: f64,
    /// Its session log's file name.
    pub log: String,
}

/// The NASA-TLX's subscales, in its order.
pub const TLX_SCALES: [&str; 6] = [
    "Mental demand: how mentally demanding was the task?",
    "Physical demand: how physically demanding was the task?",
    "Temporal demand: how hurried or rushed was the pace of the task?",
    "Performance: how unsuccessful were you in accomplishing what you were asked to do? (0 perfect, 100 failure)",
    "Effort: how hard did you have to work to accomplish your level of performance?",
    "Frustration: how insecure, discouraged, irritated, stressed or annoyed were you?",
];

/// The SUS's ten items (Brooke 1996), in its order; odd items are positive, even negative.
pub const SUS_ITEMS: [&str; 10] = [
    "I think that I would like to use this system frequently.",
    "I found the system unnecessarily complex.",
    "I thought the system was easy to use.",
    "I think that I would need the support of a technical person to be able to use this system.",
    "I found the various functions in this system were well integrated.",
    "I thought there was too much inconsistency in this system.",
    "I would imagine that most people would learn to use this system very quickly.",
    "I found the system very cumbersome to use.",
    "I felt very confident using the system.",
    "I needed to learn a lot of things before I could get going with this system.",
];

/// The 15 pairs of TLX subscales the weighting compares, in order.
pub fn tlx_pairs() -> Vec<(usize, usize)> {
    (0..6)
        .flat_map(|i| (i + 1..6).map(move |j| (i, j)))
        .collect()
}

/// A NASA-TLX: the six ratings (0–100), the pairwise choices if asked (for each of
/// [`tlx_pairs`], the subscale chosen as contributing more), and the scores.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tlx {
    /// The ratings, in [`TLX_SCALES`]' order.
    pub ratings: Vec<u32>,
    /// The subscale chosen in each pair, if the weighting was asked.
    pub choices: Option<Vec<usize>>,
    /// The raw TLX: the ratings' mean.
    pub raw: f64,
    /// The weighted TLX: Σ wᵢ rᵢ / 15, wᵢ the times subscale i was chosen.
    pub weighted: Option<f64>,
}

impl Tlx {
    /// Scores `ratings` (six, each ≤ 100) and `choices` (15, each one of its pair's two).
    pub fn new(ratings: Vec<u32>, choices: Option<Vec<usize>>) -> Result<Tlx, String> {
        if ratings.len() != 6 || ratings.iter().any(|r| *r > 100) {
            return Err(format!(
                "a NASA-TLX has six ratings of 0–100, got {ratings:?}"
            ));
        }
        let raw = f64::from(ratings.iter().sum::<u32>()) / 6.0;
        let weighted = match &choices {
            None => None,
            Some(c) => {
                let pairs = tlx_pairs();
                if c.len() != pairs.len()
                    || c.iter().zip(&pairs).any(|(x, (a, b))| x != a && x != b)
                {
                    return Err(format!(
                        "the TLX weighting has 15 choices, each one of its pair's subscales; got {c:?}"
                    ));
                }
                let mut w = [0u32; 6];
                for &x in c {
                    w[x] += 1;
                }
                Some(
                    w.iter()
                        .zip(&ratings)
                        .map(|(w, r)| f64::from(w * r))
                        .sum::<f64>()
                        / 15.0,
                )
            }
        };
        Ok(Tlx {
            ratings,
            choices,
            raw,
            weighted,
        })
    }

    /// The score analysed: the weighted TLX if asked, else the raw.
    pub fn score(&self) -> f64 {
        self.weighted.unwrap_or(self.raw)
    }
}

/// A SUS: the ten answers (1 strongly disagree … 5 strongly agree) and the score.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sus {
    /// The answers, in [`SUS_ITEMS`]' order.
    pub answers: Vec<u32>,
    /// 2.5 × (Σ_odd (a − 1) + Σ_even (5 − a)), from 0 to 100.
    pub score: f64,
}

impl Sus {
    /// Scores ten answers of 1–5.
    pub fn new(answers: Vec<u32>) -> Result<Sus, String> {
        if answers.len() != 10 || answers.iter().any(|a| !(1..=5).contains(a)) {
            return Err(format!("a SUS has ten answers of 1–5, got {answers:?}"));
        }
        let sum: u32 = answers
            .iter()
            .enumerate()
            .map(|(i, a)| if i % 2 == 0 { a - 1 } else { 5 - a })
            .sum();
        Ok(Sus {
            answers,
            score: 2.5 * f64::from(sum),
        })
    }
}

/// A synthetic participant's questionnaire answers for one condition (a pilot's, a test's):
/// the TLX ratings, its pairwise choices (when the study weights the TLX), the SUS answers.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptedAnswers {
    /// Six 0–100 ratings.
    pub tlx: Vec<u32>,
    /// Fifteen choices, each one of its pair's subscales ([`tlx_pairs`]).
    pub tlx_choices: Option<Vec<usize>>,
    /// Ten 1–5 answers.
    pub sus: Vec<u32>,
}

impl ScriptedAnswers {
    /// Reads an answers file (TOML: a table per method) and checks it against `design`
    /// before any trial runs: a table for each method, each answer in range, the TLX choices
    /// given exactly when the design weights the TLX. Errors name the file and the place.
    pub fn load(
        path: &Path,
        design: &Design,
    ) -> Result<std::collections::BTreeMap<String, ScriptedAnswers>, String> {
        let text = spin_model::files::read_text(path, 1 << 20, "an answers file")
            .map_err(|e| format!("{}: {e}", path.display()))?;
        let all: std::collections::BTreeMap<String, ScriptedAnswers> =
            toml::from_str(&text).map_err(|e| toml_error(path, &text, &e))?;
        for m in &design.methods {
            let a = all
                .get(m)
                .ok_or_else(|| format!("{}: no [\"{m}\"] table", path.display()))?;
            let needs = if design.tlx_weights {
                "the study weights the TLX: tlx_choices (15) is needed"
            } else {
                "the study does not weight the TLX: no tlx_choices"
            };
            if a.tlx_choices.is_some() != design.tlx_weights {
                return Err(format!("{}: [\"{m}\"]: {needs}", path.display()));
            }
            Tlx::new(a.tlx.clone(), a.tlx_choices.clone())
                .and_then(|_| Sus::new(a.sus.clone()))
                .map_err(|e| format!("{}: [\"{m}\"]: {e}", path.display()))?;
        }
        Ok(all)
    }
}

/// A TOML error as `file:line:column: message`.
fn toml_error(path: &Path, text: &str, e: &toml::de::Error) -> String {
    let at = e.span().map_or(String::new(), |s| {
        let line = text[..s.start].matches('\n').count() + 1;
        let column = s.start - text[..s.start].rfind('\n').map_or(0, |i| i + 1) + 1;
        format!(":{line}:{column}")
    });
    format!("{}{at}: {}", path.display(), e.message())
}

/// The file names of a condition's questionnaires.
pub const TLX_FILE: &str = "tlx.json";
/// See [`TLX_FILE`].
pub const SUS_FILE: &str = "sus.json";

/// Reads a JSON record; errors name the file and place.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, String> {
    let text = spin_model::files::read_text(path, 1 << 24, "a study record")
        .map_err(|e| format!("{}: {e}", path.display()))?;
    serde_json::from_str(&text)
        .map_err(|e| format!("{}:{}:{}: {e}", path.display(), e.line(), e.column()))
}

/// Writes a JSON record whole or not at all.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), String> {
    let text = serde_json::to_string_pretty(value).map_err(|e| e.to_string())? + "\n";
    spin_model::files::write_atomic(path, text.as_bytes())
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// A measure the analysis reports per participant and condition.
struct Measure {
    name: &'static str,
    /// Lower is better (the direction the post-hoc table names).
    lower_better: bool,
    value: fn(&Cell) -> Option<f64>,
}

/// One participant's condition: its measured trials and questionnaires.
struct Cell {
    trials: Vec<TrialRecord>,
    tlx: Tlx,
    sus: Sus,
}

fn mean(v: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

fn successes(c: &Cell) -> impl Iterator<Item = &TrialRecord> {
    c.trials.iter().filter(|t| t.outcome == "success")
}

const MEASURES: [Measure; 6] = [
    Measure {
        name: "TSR (%)",
        lower_better: false,
        value: |c| Some(100.0 * successes(c).count() as f64 / c.trials.len() as f64),
    },
    Measure {
        name: "TCT (s)",
        lower_better: true,
        value: |c| mean(successes(c).filter_map(|t| t.tct)),
    },
    Measure {
        name: "OE (s)",
        lower_better: true,
        value: |c| mean(successes(c).map(|t| t.oe)),
    },
    Measure {
        name: "AL",
        lower_better: false,
        value: |c| mean(c.trials.iter().filter_map(|t| t.al)),
    },
    Measure {
        name: "NASA-TLX",
        lower_better: true,
        value: |c| Some(c.tlx.score()),
    },
    Measure {
        name: "SUS",
        lower_better: false,
        value: |c| Some(c.sus.score),
    },
];

/// The analysis of a study's data: `summary.md`'s text and the figure's panels.
pub struct Analysis {
    /// The Markdown summary.
    pub summary: String,
    /// Per measure, each condition's per-participant values (the figure).
    pub panels: Vec<crate::figures::Panel>,
}

/// Reads a participant's finished conditions from `data`, in the study's method order;
/// `None` when any trial or questionnaire is missing (the participant is incomplete).
fn participant_cells(
    study: &Study,
    p: &Participant,
    data: &Path,
) -> Result<Option<Vec<Cell>>, String> {
    let mut cells: Vec<(usize, Cell)> = Vec::new();
    for (ci, c) in p.conditions.iter().enumerate() {
        let dir = condition_dir(data, &p.id, ci, &c.method);
        let mut trials = Vec::new();
        for (ti, t) in c.trials.iter().enumerate() {
            let path = dir.join(format!("{}.json", trial_stem(study, ti)));
            if !path.exists() {
                return Ok(None);
            }
            let r: TrialRecord = read_json(&path)?;
            if (
                r.scene.as_str(),
                r.target.as_str(),
                r.seed,
                r.method.as_str(),
            ) != (
                t.scene.as_str(),
                t.target.as_str(),
                t.seed,
                c.method.as_str(),
            ) {
                return Err(format!(
                    "{}: the record is not of this study's trial",
                    path.display()
                ));
            }
            if !t.practice {
                trials.push(r);
            }
        }
        let (tlx, sus) = (dir.join(TLX_FILE), dir.join(SUS_FILE));
        if !tlx.exists() || !sus.exists() {
            return Ok(None);
        }
        let method = study
            .design
            .methods
            .iter()
            .position(|m| *m == c.method)
            .ok_or_else(|| {
                format!(
                    "participant {}: condition {} is not one of the study's methods",
                    p.id, c.method
                )
            })?;
        cells.push((
            method,
            Cell {
                trials,
                tlx: read_json(&tlx)?,
                sus: read_json(&sus)?,
            },
        ));
    }
    cells.sort_by_key(|(m, _)| *m);
    Ok(Some(cells.into_iter().map(|(_, c)| c).collect()))
}

/// Analyses the participants whose data in `data` is complete: per condition mean ± sd over
/// participants of each measure (TSR, TCT and OE over successful trials, AL, TLX, SUS); per
/// measure the Friedman test over the conditions (with three or more) and Kendall's W, and
/// the Wilcoxon signed-rank test of every pair of conditions, Holm-corrected within the
/// measure, with the rank-biserial r. A participant without a value for a measure (no
/// success: no TCT) is left out of that measure's tests, and the table says how many remain.
pub fn analyze(study: &Study, data: &Path) -> Result<Analysis, String> {
    let mut complete = Vec::new();
    let mut incomplete = Vec::new();
    for p in &study.participants {
        match participant_cells(study, p, data)? {
            Some(cells) => complete.push((p.id.clone(), cells)),
            None => incomplete.push(p.id.clone()),
        }
    }
    let k = study.design.methods.len();
    let mut s = String::from("# Study summary\n\n");
    let _ = writeln!(
        s,
        "Within-subjects, {k} conditions ({}), {} measured trial(s) and {} practice trial(s) per condition, conditions in a Williams Latin-square order. Participants analysed: {} of {}{}.\n",
        study.design.methods.join(", "),
        study.design.trials,
        study.design.practice,
        complete.len(),
        study.participants.len(),
        if incomplete.is_empty() { String::new() } else { format!(" (incomplete, left out: {})", incomplete.join(", ")) }
    );
    let _ = writeln!(
        s,
        "Per condition: mean ± sd over participants (each participant's mean over their measured trials; TCT and OE over successful trials). NASA-TLX: {}. Reported, not asserted.\n",
        if study.design.tlx_weights { "weighted (pairwise comparisons)" } else { "raw (the ratings' mean)" }
    );
    let _ = write!(s, "| measure |");
    for m in &study.design.methods {
        let _ = write!(s, " {m} |");
    }
    let _ = write!(s, "\n|---|");
    for _ in &study.design.methods {
        let _ = write!(s, "---|");
    }
    s.push('\n');
    let mut panels = Vec::new();
    let mut tests = String::new();
    for measure in &MEASURES {
        // Per participant, the k conditions' values (None where the measure has none).
        let values: Vec<Vec<Option<f64>>> = complete
            .iter()
            .map(|(_, cells)| cells.iter().map(|c| (measure.value)(c)).collect())
            .collect();
        let _ = write!(s, "| {} |", measure.name);
        let mut panel = Vec::new();
        for (j, method) in study.design.methods.iter().enumerate() {
            let v: Vec<f64> = values.iter().filter_map(|row| row[j]).collect();
            let (mu, sd) = mean_sd(&v);
            let _ = write!(s, " {mu:.2} ± {sd:.2} (n {}) |", v.len());
            panel.push((method.clone(), v));
        }
        s.push('\n');
        panels.push((measure.name.to_string(), panel));
        // Listwise: the participants with every condition's value.
        let blocks: Vec<Vec<f64>> = values
            .iter()
            .filter(|row| row.iter().all(Option::is_some))
            .map(|row| row.iter().flatten().copied().collect())
            .collect();
        tests_of(&mut tests, measure, &study.design.methods, &blocks);
    }
    s.push_str("\n# Tests\n\nFriedman over the conditions (χ²_F tie-corrected, Kendall's W); Wilcoxon signed-rank between each pair (two-sided, zero differences dropped, exact or permutation p for small samples as SciPy's defaults), p Holm-corrected over the pairs of a measure; r the matched-pairs rank-biserial correlation (positive: the first condition higher).\n");
    s.push_str(&tests);
    Ok(Analysis { summary: s, panels })
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mu = mean(v.iter().copied()).unwrap_or(f64::NAN);
    let sd = if v.len() > 1 {
        (v.iter().map(|x| (x - mu).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        f64::NAN
    };
    (mu, sd)
}

/// The tests of one measure over `blocks` (participants × conditions, complete rows).
fn tests_of(s: &mut String, measure: &Measure, methods: &[String], blocks: &[Vec<f64>]) {
    let _ = writeln!(
        s,
        "\n## {} ({} better; n = {})\n",
        measure.name,
        if measure.lower_better {
            "lower"
        } else {
            "higher"
        },
        blocks.len()
    );
    if methods.len() >= 3 {
        match stats::friedman(blocks) {
            Some(f) => {
                let _ = writeln!(
                    s,
                    "Friedman χ²({}) = {:.4}, p = {:.4}, Kendall's W = {:.4}\n",
                    methods.len() - 1,
                    f.statistic,
                    f.p,
                    f.kendall_w
                );
            }
            None => {
                let _ = writeln!(s, "Friedman: not computable (fewer than 2 participants, or every participant's values tied)\n");
            }
        }
    }
    let mut pairs = Vec::new();
    for a in 0..methods.len() {
        for b in a + 1..methods.len() {
            let x: Vec<f64> = blocks.iter().map(|r| r[a]).collect();
            let y: Vec<f64> = blocks.iter().map(|r| r[b]).collect();
            pairs.push((a, b, stats::wilcoxon(&x, &y)));
        }
    }
    let ps: Vec<f64> = pairs
        .iter()
        .filter_map(|(_, _, w)| w.map(|w| w.p))
        .collect();
    let mut adjusted = stats::holm(&ps).into_iter();
    let _ = writeln!(
        s,
        "| pair | W | p | p (Holm) | r | n |\n|---|---|---|---|---|---|"
    );
    for (a, b, w) in pairs {
        let label = format!("{} – {}", methods[a], methods[b]);
        match w {
            Some(w) => {
                let _ = writeln!(
                    s,
                    "| {label} | {:.1} | {:.4} | {:.4} | {:+.3} | {} |",
                    w.statistic,
                    w.p,
                    adjusted.next().unwrap_or(f64::NAN),
                    w.rank_biserial,
                    w.n
                );
            }
            None => {
                let _ = writeln!(s, "| {label} | – | – | – | – | 0 (no difference) |");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn williams_squares_balance_positions_and_carry_over() {
        for k in 2..=7 {
            let rows = williams(k);
            assert_eq!(rows.len(), if k % 2 == 0 { k } else { 2 * k });
            let mut adjacent = vec![vec![0; k]; k];
            for r in &rows {
                let mut seen = r.clone();
                seen.sort();
                assert_eq!(seen, (0..k).collect::<Vec<_>>(), "k {k}: {r:?}");
                for w in r.windows(2) {
                    adjacent[w[0]][w[1]] += 1;
                }
            }
            for col in 0..k {
                let mut c: Vec<usize> = rows.iter().map(|r| r[col]).collect();
                c.sort();
                let per = rows.len() / k;
                assert!(
                    c.chunks(per)
                        .enumerate()
                        .all(|(i, ch)| ch.iter().all(|x| *x == i)),
                    "k {k} column {col}"
                );
            }
            let want = rows.len() * (k - 1) / (k * (k - 1));
            for (a, row) in adjacent.iter().enumerate() {
                for (b, n) in row.iter().enumerate() {
                    assert_eq!(*n, if a == b { 0 } else { want }, "k {k}: {a} → {b}");
                }
            }
        }
        assert_eq!(williams(4)[0], [0, 1, 3, 2]);
    }

    #[test]
    fn questionnaires_score_as_published() {
        // SUS: all positive items 5 and negative 1 is 100; all 3 is 50.
        assert_eq!(
            Sus::new(vec![5, 1, 5, 1, 5, 1, 5, 1, 5, 1]).unwrap().score,
            100.0
        );
        assert_eq!(Sus::new(vec![3; 10]).unwrap().score, 50.0);
        assert_eq!(
            Sus::new(vec![4, 2, 4, 1, 3, 2, 5, 2, 4, 3]).unwrap().score,
            75.0
        );
        assert!(Sus::new(vec![0; 10]).is_err() && Sus::new(vec![3; 9]).is_err());
        // TLX: raw is the mean; with weights, the choices' tallies (sum 15) weight the ratings.
        let ratings = vec![70, 20, 50, 30, 60, 40];
        let raw = Tlx::new(ratings.clone(), None).unwrap();
        assert_eq!(raw.raw, 45.0);
        // Mental chosen in all 5 of its pairs, then the first of each remaining pair.
        let choices: Vec<usize> = tlx_pairs().iter().map(|&(a, _)| a).collect();
        let w = Tlx::new(ratings, Some(choices)).unwrap();
        // Tallies 5, 4, 3, 2, 1, 0: (350 + 80 + 150 + 60 + 60 + 0) / 15.
        assert_eq!(w.weighted, Some(700.0 / 15.0));
        assert!(Tlx::new(vec![101, 0, 0, 0, 0, 0], None).is_err());
        assert!(Tlx::new(vec![0; 6], Some(vec![5; 15])).is_err());
    }

    #[test]
    fn a_plan_rotates_orders_and_pairs_and_has_practice_first() {
        let scenes = [
            ("a".to_string(), vec!["x".to_string(), "y".to_string()]),
            ("b".to_string(), vec!["z".to_string()]),
        ];
        let o = Design {
            methods: vec!["PT".into(), "B-SPIN".into(), "E-SPIN".into()],
            trials: 3,
            practice: 1,
            seed: 7,
            backend: "kinematic".into(),
            action_space: "se3".into(),
            timeout: 60.0,
            mapping: "spin".into(),
            tlx_weights: false,
            show_method: false,
        };
        let study = plan(6, &scenes, &o).unwrap();
        // Six participants fill the 2 × 3 rows of the odd-k Williams design once.
        let orders: std::collections::BTreeSet<Vec<String>> = study
            .participants
            .iter()
            .map(|p| p.conditions.iter().map(|c| c.method.clone()).collect())
            .collect();
        assert_eq!(orders.len(), 6);
        for p in &study.participants {
            for c in &p.conditions {
                assert_eq!(c.trials.len(), 4);
                assert!(c.trials[0].practice && c.trials[1..].iter().all(|t| !t.practice));
                // Three measured trials over three pairs: each pair once.
                let mut pairs: Vec<(String, String)> = c.trials[1..]
                    .iter()
                    .map(|t| (t.scene.clone(), t.target.clone()))
                    .collect();
                pairs.sort();
                assert_eq!(
                    pairs,
                    [("a", "x"), ("a", "y"), ("b", "z")]
                        .map(|(s, t)| (s.to_string(), t.to_string()))
                );
            }
        }
        let seeds: std::collections::BTreeSet<u64> = study
            .participants
            .iter()
            .flat_map(|p| {
                p.conditions
                    .iter()
                    .flat_map(|c| c.trials.iter().map(|t| t.seed))
            })
            .collect();
        assert_eq!(seeds.len(), 6 * 3 * 4, "a seed per trial");
        let text = study.to_toml();
        let dir = std::env::temp_dir().join(format!("spin-study-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("study.toml");
        std::fs::write(&path, &text).unwrap();
        assert_eq!(Study::load(&path).unwrap(), study);
        std::fs::write(&path, text.replace("trials = 3", "trials = \"three\"")).unwrap();
        let e = Study::load(&path).unwrap_err();
        assert!(
            e.contains("study.toml:") && e.contains("invalid type"),
            "{e}"
        );
        // A study file edited out of shape is refused before anyone runs it.
        let refused = |text: String, needle: &str| {
            std::fs::write(&path, text).unwrap();
            let e = Study::load(&path).unwrap_err();
            assert!(e.contains("study.toml: ") && e.contains(needle), "{e}");
        };
        for (from, to, needle) in [
            ("id = \"P02\"", "id = \"P01\"", "'P01' is given twice"),
            ("method = \"PT\"", "method = \"B-SPIN\"", "once each"),
            ("practice = true", "practice = false", "1 practice then 3"),
            ("\"E-SPIN\"]", "\"E-SPIM\"]", "design.methods"),
        ] {
            refused(text.replacen(from, to, 1), needle);
        }
        std::fs::remove_dir_all(&dir).unwrap();
        // Three conditions, one scene of three targets, one trial each: every condition meets
        // every target over the participants (a rotation stepping by the condition count
        // would tie each condition to one target).
        let one = [("s".to_string(), vec!["a".into(), "b".into(), "c".into()])];
        let design = Design {
            trials: 1,
            practice: 0,
            ..o.clone()
        };
        let small = plan(6, &one, &design).unwrap();
        let twice = Design {
            methods: vec!["PT".into(), "PT".into()],
            ..design.clone()
        };
        assert!(plan(2, &one, &twice)
            .unwrap_err()
            .contains("'PT' is given twice"));
        for m in &o.methods {
            let seen: std::collections::BTreeSet<&str> = small
                .participants
                .iter()
                .flat_map(|p| p.conditions.iter().filter(|c| c.method == *m))
                .map(|c| c.trials[0].target.as_str())
                .collect();
            assert_eq!(seen.len(), 3, "{m}: {seen:?}");
        }
    }
}
