//! The report of an evaluation: `results.csv` (one row per episode, RFC 4180 through the
//! `csv` crate) and `summary.md` (per scene and method: TSR, and mean ± std with a 95 %
//! confidence interval of TCT, TS, SPARC, AL, OE; with PT in the grid, each method against PT
//! over paired episodes; with a sweep, the settings ranked).

use crate::eval::{compares_likelihoods, Row};
use spin_assist::{Likelihood, Method};
use spin_session::episode::Outcome;
use std::fmt::Write as _;

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or(String::new(), |x| format!("{x:.digits$}"))
}

/// The columns of `results.csv`, in order.
pub const CSV_COLUMNS: [&str; 18] = [
    "setting",
    "scene",
    "method",
    "likelihood",
    "operator",
    "action_space",
    "seed",
    "outcome",
    "duration_s",
    "tct_s",
    "ts",
    "sparc",
    "al_linear",
    "al_angular",
    "oe_s",
    "min_clearance_m",
    "cause",
    "params_hash",
];

/// One row's fields of `results.csv` (see [`CSV_COLUMNS`]).
fn csv_record(r: &Row) -> [String; 18] {
    let m = &r.result.metrics;
    [
        r.setting.clone(),
        r.scene.clone(),
        r.method.to_string(),
        if r.method.updates_belief() {
            r.likelihood.name()
        } else {
            "-"
        }
        .to_string(),
        r.operator.to_string(),
        r.action_space.name().to_string(),
        r.seed.to_string(),
        r.result.outcome.label().to_string(),
        format!("{:.3}", r.result.duration),
        opt(m.tct, 3),
        format!("{:.4}", m.ts),
        format!("{:.4}", m.sparc),
        opt(m.alignment_linear, 4),
        opt(m.alignment_angular, 4),
        format!("{:.3}", m.effort),
        format!("{:.5}", m.min_clearance),
        r.result.outcome.cause(),
        r.params_hash.clone(),
    ]
}

/// Each scene's name and targets: what the belief figure labels a scene's hypotheses by.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct SceneTargets(pub Vec<(String, Vec<String>)>);

impl SceneTargets {
    /// The scenes' targets.
    pub fn of(scenes: &[spin_scene::Scene]) -> SceneTargets {
        SceneTargets(
            scenes
                .iter()
                .map(|s| {
                    let targets = s.targets.iter().map(|t| t.name.clone()).collect();
                    (s.name.clone(), targets)
                })
                .collect(),
        )
    }

    /// The belief hypotheses of `scene`: its targets, after `user` when `with_user` (the
    /// methods that model the operator's wish for control).
    pub fn hypotheses(&self, scene: &str, with_user: bool) -> Vec<String> {
        let targets = self
            .0
            .iter()
            .find(|(n, _)| n == scene)
            .map(|(_, t)| t.clone());
        with_user
            .then(|| "user".to_string())
            .into_iter()
            .chain(targets.unwrap_or_default())
            .collect()
    }
}

/// The files an evaluation writes into its output folder (the figures' SVG and PNG too).
pub fn output_names() -> Vec<String> {
    ["results.csv".to_string(), "summary.md".to_string()]
        .into_iter()
        .chain(
            crate::figures::FIGURE_STEMS
                .iter()
                .flat_map(|s| [format!("{s}.svg"), format!("{s}.png")]),
        )
        .collect()
}

/// The output folder `out` made, probed, locked (against another run writing into it) and
/// cleared of the outputs an earlier run left ([`output_names`], and `also`), so none is
/// left beside this run's as if it were its.
pub fn prepare_output(
    out: &std::path::Path,
    also: &[&str],
) -> Result<spin_model::files::FolderLock, String> {
    spin_model::files::prepare_output_dir(out)
        .map_err(|e| format!("{}: {e} (the output folder)", out.display()))?;
    let lock =
        spin_model::files::FolderLock::take(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let names = output_names()
        .into_iter()
        .chain(also.iter().map(|s| s.to_string()));
    for name in names {
        let old = out.join(name);
        spin_model::files::remove_if_present(&old)
            .map_err(|e| format!("{}: {e}", old.display()))?;
    }
    Ok(lock)
}

/// Writes an evaluation's outputs into `dir`: `results.csv`, `summary.md` (after `preface`,
/// e.g. a note that the run stopped early) and the figures, each file whole or not at all.
/// `rows` are in the order every output lists them: setting by setting, each sorted by
/// [`crate::eval::sort_rows`]; `scenes` name the belief figure's hypotheses. Returns the summary and the figures written.
pub fn write_outputs(
    dir: &std::path::Path,
    rows: &[Row],
    preface: &str,
    scenes: &SceneTargets,
) -> Result<(String, Vec<std::path::PathBuf>), String> {
    let summary = format!("{preface}{}", summary(rows));
    for (name, text) in [("results.csv", csv(rows)), ("summary.md", summary.clone())] {
        let path = dir.join(name);
        spin_model::files::write_atomic(&path, text.as_bytes())
            .map_err(|e| format!("{}: {e}", path.display()))?;
    }
    let figures = crate::figures::write_all(rows, &|scene, u| scenes.hypotheses(scene, u), dir)
        .map_err(|e| e.to_string())?;
    Ok((summary, figures))
}

/// The CSV of the rows.
pub fn csv(rows: &[Row]) -> String {
    csv_text(std::iter::once(CSV_COLUMNS.map(String::from)).chain(rows.iter().map(csv_record)))
}

/// `records` as CSV text (RFC 4180, written by the `csv` crate: a field with a comma, quote or
/// line break is quoted, a quote doubled) — every table the project writes goes through it.
pub fn csv_text<R, F>(records: impl IntoIterator<Item = R>) -> String
where
    R: IntoIterator<Item = F>,
    F: AsRef<[u8]>,
{
    let mut w = csv::Writer::from_writer(Vec::new());
    for record in records {
        // Into memory: the only failure would be a record of another length, which the
        // callers' fixed columns rule out (the `csv` crate checks it).
        w.write_record(record)
            .expect("a CSV record into memory, of the header's length");
    }
    let bytes = w.into_inner().expect("an in-memory writer flushes");
    String::from_utf8(bytes).expect("the fields are UTF-8 text")
}

/// Mean, standard deviation and 95 % CI half-width (normal approximation, `1.96 s/√n`).
fn stats(v: &[f64]) -> Option<(f64, f64, f64)> {
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = if v.len() > 1 {
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    Some((mean, sd, 1.96 * sd / n.sqrt()))
}

fn cell(v: &[f64]) -> String {
    stats(v).map_or("–".into(), |(m, sd, ci)| {
        format!("{m:.2} ± {sd:.2} (±{ci:.2})")
    })
}

/// The Markdown summary: per scene and method, over all operators, action spaces and seeds.
pub fn summary(rows: &[Row]) -> String {
    let mut s = String::from("# Evaluation summary\n\nEach cell: mean ± std (±95 % CI half-width) over the episodes; TCT over successes only. Reported, not asserted.\n");
    let mut settings: Vec<&str> = rows.iter().map(|r| r.setting.as_str()).collect();
    settings.dedup();
    for setting in settings {
        let rows: Vec<Row> = rows
            .iter()
            .filter(|r| r.setting == setting)
            .cloned()
            .collect();
        let hash = rows.first().map_or("", |r| r.params_hash.as_str());
        if setting.is_empty() {
            let _ = writeln!(s, "\nParameters: hash `{hash}`.");
        } else {
            let _ = writeln!(s, "\n# Setting `{setting}` (parameters hash `{hash}`)");
        }
        summary_tables(&mut s, &rows);
        against_pt(&mut s, &rows);
    }
    if rows.iter().any(|r| !r.setting.is_empty()) {
        settings_ranked(&mut s, rows);
    }
    s
}

/// Per method (pooled over the likelihoods compared), the sweep's settings ranked by TSR over
/// all their episodes, then by mean TCT over the successes: the table a calibration picks from.
fn settings_ranked(s: &mut String, rows: &[Row]) {
    let _ = write!(s, "\n# Settings ranked\n\nPer method, pooled over the likelihoods compared: TSR over every episode of the setting (all scenes, operators, seeds), ties broken by the mean TCT of its successes.\n");
    for &method in Method::ALL {
        let of_method: Vec<&Row> = rows.iter().filter(|r| r.method == method).collect();
        if of_method.is_empty() {
            continue;
        }
        let _ = write!(s, "\n## {method}\n\n| rank | setting | episodes | TSR | mean TCT (s) |\n|---|---|---|---|---|\n");
        let mut settings: Vec<&str> = Vec::new();
        for r in &of_method {
            if !settings.contains(&r.setting.as_str()) {
                settings.push(&r.setting);
            }
        }
        let mut ranked: Vec<(&str, usize, f64, f64)> = settings
            .iter()
            .map(|&setting| {
                let sel: Vec<&&Row> = of_method.iter().filter(|r| r.setting == setting).collect();
                let tct: Vec<f64> = sel.iter().filter_map(|r| r.result.metrics.tct).collect();
                let tsr = tct.len() as f64 / sel.len() as f64;
                let mean = stats(&tct).map_or(f64::INFINITY, |(m, _, _)| m);
                (setting, sel.len(), tsr, mean)
            })
            .collect();
        ranked.sort_by(|a, b| b.2.total_cmp(&a.2).then(a.3.total_cmp(&b.3)));
        for (k, (setting, n, tsr, tct)) in ranked.iter().enumerate() {
            let _ = writeln!(
                s,
                "| {} | `{setting}` | {n} | {:.1} % | {tct:.2} |",
                k + 1,
                100.0 * tsr
            );
        }
    }
}

/// Each method against PT, per scene family (a scene and its `~k` variants) and pooled: the
/// TSR of both over the same episodes, and over the **pairs** — the same scene, operator,
/// action space and seed, both successful — the ratios `Σ TCT / Σ TCT_PT` and
/// `Σ OE / Σ OE_PT` (the method's mean over PT's mean on the same pairs). Nothing is shown
/// without PT in the grid.
fn against_pt(s: &mut String, rows: &[Row]) {
    let family = |r: &Row| r.scene.split('~').next().unwrap_or_default().to_string();
    let episode = |r: &Row| (r.scene.clone(), r.operator, r.action_space.name(), r.seed);
    let pt: std::collections::HashMap<_, &Row> = rows
        .iter()
        .filter(|r| r.method == Method::Pt)
        .map(|r| (episode(r), r))
        .collect();
    if pt.is_empty() {
        return;
    }
    let mut families: Vec<String> = rows.iter().map(family).collect();
    families.sort();
    families.dedup();
    let several = compares_likelihoods(rows);
    let _ = write!(s, "\n## Against PT\n\nPer scene family (a scene with its random variants) and pooled: TSR over the same episodes, then over the pairs of episodes (same scene, operator, action space, seed) that both succeed, the method's total TCT and OE over PT's.\n\n| scene | method | episodes | TSR | TSR of PT | pairs | TCT / PT | OE / PT |\n|---|---|---|---|---|---|---|---|\n");
    let pooled = "pooled".to_string();
    for f in families.iter().chain(std::iter::once(&pooled)) {
        let in_family = |r: &Row| f == &pooled || &family(r) == f;
        for method in Method::ALL.iter().copied().filter(|&m| m != Method::Pt) {
            for &likelihood in Likelihood::ALL {
                let sel: Vec<&Row> = rows
                    .iter()
                    .filter(|r| r.method == method && r.likelihood == likelihood && in_family(r))
                    .collect();
                if sel.is_empty() {
                    continue;
                }
                let success = |r: &Row| r.result.metrics.tct.is_some();
                let (mut n_pt, mut ok_pt, mut pairs) = (0, 0, 0);
                let (mut tct, mut tct_pt, mut oe, mut oe_pt) = (0.0, 0.0, 0.0, 0.0);
                for r in &sel {
                    let Some(p) = pt.get(&episode(r)) else {
                        continue;
                    };
                    n_pt += 1;
                    ok_pt += usize::from(success(p));
                    if let (Some(a), Some(b)) = (r.result.metrics.tct, p.result.metrics.tct) {
                        pairs += 1;
                        tct += a;
                        tct_pt += b;
                        oe += r.result.metrics.effort;
                        oe_pt += p.result.metrics.effort;
                    }
                }
                let ok = sel.iter().filter(|r| success(r)).count();
                let ratio = |a: f64, b: f64| {
                    if pairs > 0 && b > 0.0 {
                        format!("{:.2}", a / b)
                    } else {
                        "–".into()
                    }
                };
                let pt_tsr = if n_pt > 0 {
                    format!("{:.0} %", 100.0 * ok_pt as f64 / n_pt as f64)
                } else {
                    "–".into()
                };
                let _ = writeln!(
                    s,
                    "| {f} | {} | {} | {:.0} % | {pt_tsr} | {pairs} | {} | {} |",
                    sel[0].label(several),
                    sel.len(),
                    100.0 * ok as f64 / sel.len() as f64,
                    ratio(tct, tct_pt),
                    ratio(oe, oe_pt),
                );
            }
        }
    }
}

fn summary_tables(s: &mut String, rows: &[Row]) {
    let mut scenes: Vec<&str> = rows.iter().map(|r| r.scene.as_str()).collect();
    scenes.dedup();
    for scene in scenes {
        let _ = write!(s, "\n## {scene}\n\n| method | episodes | TSR | TCT (s) | TS (−LDLJ) | SPARC | AL linear | AL angular | OE (s) | failures |\n|---|---|---|---|---|---|---|---|---|---|\n");
        let variants: Vec<(Method, Likelihood)> = Method::ALL
            .iter()
            .flat_map(|&m| Likelihood::ALL.iter().map(move |&l| (m, l)))
            .collect();
        let several = compares_likelihoods(rows);
        for (method, likelihood) in variants {
            let sel: Vec<&Row> = rows
                .iter()
                .filter(|r| r.scene == scene && r.method == method && r.likelihood == likelihood)
                .collect();
            if sel.is_empty() {
                continue;
            }
            let label = sel[0].label(several);
            let n = sel.len();
            let ok = sel
                .iter()
                .filter(|r| matches!(r.result.outcome, Outcome::Success { .. }))
                .count();
            let get = |f: &dyn Fn(&Row) -> Option<f64>| {
                sel.iter().filter_map(|r| f(r)).collect::<Vec<f64>>()
            };
            let mut failures = std::collections::BTreeMap::new();
            for r in &sel {
                if !matches!(r.result.outcome, Outcome::Success { .. }) {
                    *failures.entry(r.result.outcome.label()).or_insert(0) += 1;
                }
            }
            let failures: Vec<String> = failures.iter().map(|(k, v)| format!("{v} {k}")).collect();
            let _ = writeln!(
                s,
                "| {label} | {n} | {:.0} % | {} | {} | {} | {} | {} | {} | {} |",
                100.0 * ok as f64 / n as f64,
                cell(&get(&|r| r.result.metrics.tct)),
                cell(&get(&|r| Some(r.result.metrics.ts))),
                cell(&get(&|r| Some(r.result.metrics.sparc))),
                cell(&get(&|r| r.result.metrics.alignment_linear)),
                cell(&get(&|r| r.result.metrics.alignment_angular)),
                cell(&get(&|r| Some(r.result.metrics.effort))),
                if failures.is_empty() {
                    "–".into()
                } else {
                    failures.join(", ")
                }
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_and_stats() {
        use spin_session::spec::fnv1a;
        assert_eq!(fnv1a(""), "cbf29ce484222325");
        assert_eq!(fnv1a("a"), "af63dc4c8601ec8c");
        let (m, sd, ci) = stats(&[1.0, 2.0, 3.0]).unwrap();
        assert!(
            (m - 2.0).abs() < 1e-15
                && (sd - 1.0).abs() < 1e-15
                && (ci - 1.96 / 3f64.sqrt()).abs() < 1e-15
        );
        assert!(stats(&[]).is_none());
    }
}
