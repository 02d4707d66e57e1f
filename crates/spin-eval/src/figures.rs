//! Figures of an evaluation in the style of the paper's Fig. 1–2, as SVG and PNG: the task
//! success rate per method and scene, violin plots (kernel density with the quartile box
//! inside) of TCT, TS, AL and OE per method and scene,
//! and the belief over time of one episode per method. Text uses the DejaVu Sans font
//! bundled by the `dejavu` crate (plotters' `ab_glyph` backend): no system font libraries.

use crate::eval::Row;
use plotters::coord::Shift;
use plotters::data::Quartiles;
use plotters::prelude::*;
use spin_session::episode::{Outcome, Trace};
use std::path::{Path, PathBuf};

const FONT: &str = "sans-serif";

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TTF shipped by the crate; a failure would only drop text.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

type Panel = (String, Vec<(String, Vec<f64>)>);

/// The most steps of a trace a replay figure draws (a longer trace is
/// [thinned](crate::episode::Trace::thinned) to it): a few per pixel of its 1500-pixel width.
pub const TRACE_POINTS: usize = 6000;

/// The stems of every figure [`write_all`] may write (each as `.svg` and `.png`): what an
/// evaluation owns in its output folder.
pub const FIGURE_STEMS: [&str; 6] = ["tsr", "tct", "ts", "al", "oe", "belief"];

/// An episode's label and its `(t, belief)` trace.
type BeliefTrace = (String, Vec<(f64, Vec<f64>)>);

fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// Draws the figure file `path` whole or not at all: `draw` renders into a temporary file
/// beside it (created exclusively), renamed into place ([`spin_model::files::write_atomic_with`]).
/// Errors name `path`.
fn atomically(path: &Path, draw: impl FnOnce(&Path) -> Result<(), String>) -> Result<(), String> {
    spin_model::files::write_atomic_with(path, |tmp| draw(tmp).map_err(std::io::Error::other))
        .map_err(|e| format!("{}: {e}", path.display()))
}

/// A panel with one category (method) per integer x position, labelled under the axis.
fn category_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    labels: &[String],
    y: std::ops::Range<f32>,
) -> Result<
    ChartContext<
        'a,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf32>,
    >,
    String,
> {
    let n = labels.len();
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 18))
        .margin(8)
        .x_label_area_size(70)
        .y_label_area_size(50)
        .build_cartesian_2d(-0.5f64..n as f64 - 0.5, y)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&|x| labels.get(x.round() as usize).cloned().unwrap_or_default())
        .x_label_style((FONT, 10))
        .label_style((FONT, 12))
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// The outline of a violin at category `x`: a Gaussian kernel density estimate of `values`
/// (Silverman's rule, `h = 0.9 min(σ, IQR/1.34) n^{-1/5}`), evaluated on 64 points between the
/// smallest and largest value (no tails past the data, as seaborn's `cut = 0`), scaled to a
/// half-width of at most `half_width` category units. `None` for fewer than two distinct
/// values (the inner box shows those).
fn violin(x: f64, values: &[f64], half_width: f64) -> Option<Vec<(f64, f32)>> {
    let n = values.len() as f64;
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if hi <= lo {
        return None;
    }
    let mean = values.iter().sum::<f64>() / n;
    let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let q = Quartiles::new(values).values();
    let iqr = (q[3] - q[1]) as f64;
    let spread = if iqr > 0.0 { sd.min(iqr / 1.34) } else { sd };
    let h = (0.9 * spread * n.powf(-0.2)).max(1e-3 * (hi - lo));
    let ys: Vec<f64> = (0..64).map(|k| lo + (hi - lo) * k as f64 / 63.0).collect();
    let density: Vec<f64> = ys
        .iter()
        .map(|y| {
            values
                .iter()
                .map(|v| (-0.5 * ((y - v) / h).powi(2)).exp())
                .sum()
        })
        .collect();
    let peak = density.iter().cloned().fold(0.0, f64::max);
    let right = ys
        .iter()
        .zip(&density)
        .map(|(y, d)| (x + half_width * d / peak, *y as f32));
    let left = ys
        .iter()
        .zip(&density)
        .rev()
        .map(|(y, d)| (x - half_width * d / peak, *y as f32));
    Some(right.chain(left).collect())
}

/// One row of panels (one per scene); in each, one violin (with its quartile box inside) per
/// method over `values`.
fn boxes<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    panels: &[Panel],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, (FONT, 24)).map_err(err)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for ((scene, series), area) in panels.iter().zip(areas) {
        let all: Vec<f64> = series
            .iter()
            .flat_map(|(_, v)| v.iter().copied())
            .filter(|v| v.is_finite())
            .collect();
        let (lo, hi) = all
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let (lo, hi) = if lo.is_finite() {
            (
                lo - 0.05 * (hi - lo).max(1e-3),
                hi + 0.05 * (hi - lo).max(1e-3),
            )
        } else {
            (0.0, 1.0)
        };
        let labels: Vec<String> = series.iter().map(|(l, _)| l.clone()).collect();
        let mut chart = category_chart(&area, scene, &labels, lo as f32..hi as f32)?;
        for (i, (_, values)) in series.iter().enumerate() {
            let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
            if finite.is_empty() {
                continue;
            }
            let colour = Palette99::pick(i).to_rgba();
            if let Some(outline) = violin(i as f64, &finite, 0.4) {
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        outline.clone(),
                        colour.mix(0.3).filled(),
                    )))
                    .map_err(err)?;
                chart
                    .draw_series(std::iter::once(PathElement::new(outline, colour)))
                    .map_err(err)?;
            }
            chart
                .draw_series(std::iter::once(
                    Boxplot::new_vertical(i as f64, &Quartiles::new(&finite))
                        .width(6)
                        .whisker_width(0.0)
                        .style(colour),
                ))
                .map_err(err)?;
        }
    }
    root.present().map_err(err)
}

/// Task success rate per method, one panel per scene.
fn success<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[(String, Vec<(String, f64)>)],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(err)?;
    let root = root
        .titled(
            "Task success rate (TSR); ·m myopic, ·g geodesic, ·j Javdani likelihood",
            (FONT, 24),
        )
        .map_err(err)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for ((scene, bars), area) in panels.iter().zip(areas) {
        let labels: Vec<String> = bars.iter().map(|(l, _)| l.clone()).collect();
        let mut chart = category_chart(&area, scene, &labels, 0.0f32..1.05)?;
        chart
            .draw_series(bars.iter().enumerate().map(|(i, (_, v))| {
                Rectangle::new(
                    [(i as f64 - 0.35, 0.0f32), (i as f64 + 0.35, *v as f32)],
                    Palette99::pick(i).filled(),
                )
            }))
            .map_err(err)?;
    }
    root.present().map_err(err)
}

/// The belief over time of one episode per method (hypothesis names in the legend).
fn belief<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    episodes: &[BeliefTrace],
    names: &[Vec<String>],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, (FONT, 22)).map_err(err)?;
    let areas = root.split_evenly((1, episodes.len().max(1)));
    for (((method, trace), area), hyp) in episodes.iter().zip(areas).zip(names) {
        let t_end = trace.last().map_or(1.0, |(t, _)| t.max(1e-3));
        let mut chart = ChartBuilder::on(&area)
            .caption(method, (FONT, 16))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(0.0..t_end, 0.0..1.0)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .label_style((FONT, 11))
            .draw()
            .map_err(err)?;
        let k = trace.first().map_or(0, |(_, b)| b.len());
        for h in 0..k {
            let colour = Palette99::pick(h).to_rgba();
            chart
                .draw_series(LineSeries::new(
                    trace.iter().map(|(t, b)| (*t, b[h])),
                    colour.stroke_width(2),
                ))
                .map_err(err)?
                .label(hyp.get(h).cloned().unwrap_or_default())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .label_font((FONT, 11))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)
}

/// Writes every figure of `rows` into `dir`; returns the files written.
pub fn write_all(
    rows: &[Row],
    scene_hypotheses: &dyn Fn(&str, bool) -> Vec<String>,
    dir: &Path,
) -> Result<Vec<PathBuf>, String> {
    register_font();
    let mut scenes: Vec<&str> = rows.iter().map(|r| r.scene.as_str()).collect();
    scenes.dedup();
    let several = crate::eval::compares_likelihoods(rows);
    // Short labels under the boxes: "B-SPIN·m" (myopic), "B-SPIN·g" (geodesic).
    let label = |r: &Row| {
        r.label(several)
            .replace(" (myopic)", "·m")
            .replace(" (geodesic)", "·g")
            .replace(" (javdani)", "·j")
    };
    // The paper's order of methods, myopic before geodesic.
    let mut ordered: Vec<&Row> = rows.iter().collect();
    ordered.sort_by_key(|r| {
        (
            spin_assist::Method::ALL.iter().position(|m| *m == r.method),
            spin_assist::Likelihood::ALL
                .iter()
                .position(|l| *l == r.likelihood),
        )
    });
    let mut variants: Vec<String> = Vec::new();
    for r in ordered {
        let l = label(r);
        if !variants.contains(&l) {
            variants.push(l);
        }
    }
    let mut written = Vec::new();
    let size = ((60 * variants.len() * scenes.len()) as u32 + 120, 560);
    let tsr: Vec<(String, Vec<(String, f64)>)> = scenes
        .iter()
        .map(|s| {
            let bars = variants
                .iter()
                .filter_map(|v| {
                    let sel: Vec<&Row> = rows
                        .iter()
                        .filter(|r| r.scene == *s && &label(r) == v)
                        .collect();
                    (!sel.is_empty()).then(|| {
                        (
                            v.clone(),
                            sel.iter()
                                .filter(|r| matches!(r.result.outcome, Outcome::Success { .. }))
                                .count() as f64
                                / sel.len() as f64,
                        )
                    })
                })
                .collect();
            (s.to_string(), bars)
        })
        .collect();
    let svg = dir.join("tsr.svg");
    atomically(&svg, |tmp| {
        success(&SVGBackend::new(tmp, size).into_drawing_area(), &tsr)
    })?;
    let png = dir.join("tsr.png");
    atomically(&png, |tmp| {
        success(&BitMapBackend::new(tmp, size).into_drawing_area(), &tsr)
    })?;
    written.extend([svg, png]);
    type Metric = (&'static str, &'static str, fn(&Row) -> Option<f64>);
    let metrics: [Metric; 4] = [
        ("tct", "Task completion time (s), successes", |r| {
            r.result.metrics.tct
        }),
        (
            "ts",
            "Trajectory smoothness (−LDLJ, higher = less smooth)",
            |r| Some(r.result.metrics.ts),
        ),
        ("al", "Alignment with the operator (mean cosine)", |r| {
            r.result.metrics.alignment_linear
        }),
        ("oe", "Operator effort (s)", |r| {
            Some(r.result.metrics.effort)
        }),
    ];
    for (stem, title, get) in metrics {
        let panels: Vec<Panel> = scenes
            .iter()
            .map(|s| {
                let series = variants.iter().filter_map(|v| {
                    let vals: Vec<f64> = rows
                        .iter()
                        .filter(|r| r.scene == *s && &label(r) == v)
                        .filter_map(get)
                        .collect();
                    rows.iter()
                        .any(|r| r.scene == *s && &label(r) == v)
                        .then(|| (v.clone(), vals))
                });
                (s.to_string(), series.collect())
            })
            .collect();
        let svg = dir.join(format!("{stem}.svg"));
        atomically(&svg, |tmp| {
            boxes(
                &SVGBackend::new(tmp, size).into_drawing_area(),
                title,
                &panels,
            )
        })?;
        let png = dir.join(format!("{stem}.png"));
        atomically(&png, |tmp| {
            boxes(
                &BitMapBackend::new(tmp, size).into_drawing_area(),
                title,
                &panels,
            )
        })?;
        written.extend([svg, png]);
    }
    // Belief over time: the first episode of each inferring method in the first scene.
    if let Some(scene) = scenes.first() {
        let picks: Vec<&Row> = variants
            .iter()
            .filter_map(|v| {
                rows.iter()
                    .find(|r| r.scene == *scene && &label(r) == v && !r.result.belief.is_empty())
            })
            .collect();
        if !picks.is_empty() {
            let episodes: Vec<BeliefTrace> = picks
                .iter()
                .map(|r| (label(r), r.result.belief.clone()))
                .collect();
            let names: Vec<Vec<String>> = picks
                .iter()
                .map(|r| scene_hypotheses(scene, r.method.models_user()))
                .collect();
            let title = format!(
                "Belief over time, {scene} (operator {}, seed {})",
                picks[0].operator, picks[0].seed
            );
            let bsize = ((300 * picks.len()) as u32 + 60, 360);
            let svg = dir.join("belief.svg");
            atomically(&svg, |tmp| {
                belief(
                    &SVGBackend::new(tmp, bsize).into_drawing_area(),
                    &title,
                    &episodes,
                    &names,
                )
            })?;
            let png = dir.join("belief.png");
            atomically(&png, |tmp| {
                belief(
                    &BitMapBackend::new(tmp, bsize).into_drawing_area(),
                    &title,
                    &episodes,
                    &names,
                )
            })?;
            written.extend([svg, png]);
        }
    }
    Ok(written)
}

/// One replay's figure: the belief over time, the tool path seen from above, and the
/// operator's against the executed linear velocity over time.
fn replay_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    trace: &Trace,
    hypotheses: &[String],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(err)?;
    let titled = root.titled(title, (FONT, 20)).map_err(err)?;
    let areas = titled.split_evenly((1, 3));
    let t: Vec<f64> = trace.samples.iter().map(|s| s.t).collect();
    let belief_trace: Vec<(f64, Vec<f64>)> = t
        .iter()
        .zip(&trace.states)
        .map(|(t, s)| (*t, s.belief.clone()))
        .collect();
    belief(
        &areas[0],
        "",
        &[("belief".to_string(), belief_trace)],
        &[hypotheses.to_vec()],
    )?;
    // Tool path, top view.
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in &trace.tool {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let pad = 0.05 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(0.02);
    let mut path = ChartBuilder::on(&areas[1])
        .caption("tool path (top view)", (FONT, 16))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(45)
        .build_cartesian_2d(lo[0] - pad..hi[0] + pad, lo[1] - pad..hi[1] + pad)
        .map_err(err)?;
    path.configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style((FONT, 11))
        .draw()
        .map_err(err)?;
    path.draw_series(LineSeries::new(
        trace.tool.iter().map(|p| (p[0], p[1])),
        BLUE.stroke_width(2),
    ))
    .map_err(err)?;
    if let (Some(a), Some(b)) = (trace.tool.first(), trace.tool.last()) {
        path.draw_series([
            Circle::new((a[0], a[1]), 4, GREEN.filled()),
            Circle::new((b[0], b[1]), 4, RED.filled()),
        ])
        .map_err(err)?;
    }
    // Operator vs executed linear velocity.
    let vmax = trace
        .operator_twist
        .iter()
        .chain(&trace.executed_twist)
        .flat_map(|w| w[..3].iter().map(|x| x.abs()))
        .fold(0.01, f64::max);
    let t_end = t.last().copied().unwrap_or(1.0).max(1e-3);
    let mut vel = ChartBuilder::on(&areas[2])
        .caption("operator (dashed) vs executed velocity", (FONT, 16))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(45)
        .build_cartesian_2d(0.0..t_end, -1.1 * vmax..1.1 * vmax)
        .map_err(err)?;
    vel.configure_mesh()
        .x_desc("t (s)")
        .y_desc("m/s")
        .label_style((FONT, 11))
        .draw()
        .map_err(err)?;
    for (k, name) in ["vx", "vy", "vz"].iter().enumerate() {
        let colour = Palette99::pick(k).to_rgba();
        vel.draw_series(LineSeries::new(
            t.iter().zip(&trace.executed_twist).map(|(t, w)| (*t, w[k])),
            colour.stroke_width(2),
        ))
        .map_err(err)?
        .label(*name)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2)));
        vel.draw_series(DashedLineSeries::new(
            t.iter().zip(&trace.operator_twist).map(|(t, w)| (*t, w[k])),
            4,
            3,
            colour.stroke_width(1),
        ))
        .map_err(err)?;
    }
    vel.configure_series_labels()
        .label_font((FONT, 11))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    titled.present().map_err(err)
}

/// `stem` with `suffix` appended (not `with_extension`, which replaces what follows a dot in
/// the stem: `run.1-…` and `run.2-…` both became `run.svg`).
pub fn with_suffix(stem: &Path, suffix: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

/// Writes the figure of one replay as `<stem>.svg` and `<stem>.png`; returns the files.
pub fn write_replay(
    trace: &Trace,
    title: &str,
    hypotheses: &[String],
    stem: &Path,
) -> Result<Vec<PathBuf>, String> {
    register_font();
    let size = (1500, 420);
    let svg = with_suffix(stem, ".svg");
    atomically(&svg, |tmp| {
        replay_panels(
            &SVGBackend::new(tmp, size).into_drawing_area(),
            title,
            trace,
            hypotheses,
        )
    })?;
    let png = with_suffix(stem, ".png");
    atomically(&png, |tmp| {
        replay_panels(
            &BitMapBackend::new(tmp, size).into_drawing_area(),
            title,
            trace,
            hypotheses,
        )
    })?;
    Ok(vec![svg, png])
}
