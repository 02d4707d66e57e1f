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

mod replay;
pub use replay::write_replay;

const FONT: &str = "sans-serif";

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TTF shipped by the crate; a failure would only drop text.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular());
    });
}

/// A panel of box plots: its title, and each box's label and samples.
pub type Panel = (String, Vec<(String, Vec<f64>)>);

/// One scene's task success rate per method: `(scene, [(method label, rate)])`.
type SuccessPanel = (String, Vec<(String, f64)>);

/// The most steps of a trace a replay figure draws (a longer trace is
/// [thinned](spin_session::episode::Trace::thinned) to it): a few per pixel of its 1500-pixel width.
pub const TRACE_POINTS: usize = 6000;

/// The stems of every figure [`write_all`] may write (each as `.svg` and `.png`): what an
/// evaluation owns in its output folder.
pub const FIGURE_STEMS: [&str; 6] = ["tsr", "tct", "ts", "al", "oe", "belief"];

/// An episode's label and its `(t, belief)` trace.
type BeliefTrace = (String, Vec<(f64, Vec<f64>)>);

/// A figure file that could not be written: the file, and the I/O failure or the drawing
/// library's error (as an [`std::io::ErrorKind::Other`] error with its text).
#[derive(Debug, thiserror::Error)]
#[error("{}: {source}", path.display())]
pub struct FigureError {
    /// The figure file.
    pub path: PathBuf,
    /// What failed.
    #[source]
    pub source: std::io::Error,
}

/// The drawing library's errors are generic over its backends: kept as their text.
fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// Draws the figure file `path` whole or not at all: `draw` renders into a temporary file
/// beside it (created exclusively), renamed into place ([`spin_model::files::write_atomic_with`]).
fn atomically(
    path: &Path,
    draw: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), FigureError> {
    spin_model::files::write_atomic_with(path, |tmp| draw(tmp).map_err(std::io::Error::other))
        .map_err(|source| FigureError {
            path: path.to_path_buf(),
            source,
        })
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
    panels: &[SuccessPanel],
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

/// A figure drawable on any plotters backend, so that one drawing goes to both its SVG and
/// its PNG.
enum Figure<'a> {
    /// The task success rate bars ([`success`]).
    Success(&'a [SuccessPanel]),
    /// The violins of one metric ([`boxes`]).
    Boxes { title: &'a str, panels: &'a [Panel] },
    /// The belief over time of one episode per method ([`belief`]).
    Belief {
        title: &'a str,
        episodes: &'a [BeliefTrace],
        names: &'a [Vec<String>],
    },
    /// One replay ([`replay::replay_panels`]).
    Replay {
        title: &'a str,
        trace: &'a Trace,
        hypotheses: &'a [String],
    },
}

impl Figure<'_> {
    /// Draws the figure into `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        match *self {
            Figure::Success(panels) => success(root, panels),
            Figure::Boxes { title, panels } => boxes(root, title, panels),
            Figure::Belief {
                title,
                episodes,
                names,
            } => belief(root, title, episodes, names),
            Figure::Replay {
                title,
                trace,
                hypotheses,
            } => replay::replay_panels(root, title, trace, hypotheses),
        }
    }

    /// Draws the figure, `size` pixels, into the file `svg` and then into `png`, each
    /// [atomically]; returns both paths.
    fn write(
        &self,
        svg: PathBuf,
        png: PathBuf,
        size: (u32, u32),
    ) -> Result<[PathBuf; 2], FigureError> {
        atomically(&svg, |tmp| {
            self.draw(&SVGBackend::new(tmp, size).into_drawing_area())
        })?;
        atomically(&png, |tmp| {
            self.draw(&BitMapBackend::new(tmp, size).into_drawing_area())
        })?;
        Ok([svg, png])
    }
}

/// What the evaluation figures share: the rows, their scenes (in order of appearance) and the
/// short labels of the method variants (in the paper's order).
struct Grid<'a> {
    rows: &'a [Row],
    scenes: Vec<&'a str>,
    variants: Vec<String>,
    /// Whether several likelihoods are compared (then labels name them).
    several: bool,
}

impl<'a> Grid<'a> {
    /// The grid of `rows`.
    fn new(rows: &'a [Row]) -> Self {
        let mut scenes: Vec<&str> = rows.iter().map(|r| r.scene.as_str()).collect();
        scenes.dedup();
        let mut grid = Grid {
            rows,
            scenes,
            variants: Vec::new(),
            several: crate::eval::compares_likelihoods(rows),
        };
        grid.variants = grid.ordered_variants();
        grid
    }

    /// A row's short label under the boxes: "B-SPIN·m" (myopic), "B-SPIN·g" (geodesic),
    /// "·j" for Javdani's likelihood.
    fn label(&self, r: &Row) -> String {
        r.label(self.several)
            .replace(" (myopic)", "·m")
            .replace(" (geodesic)", "·g")
            .replace(" (javdani)", "·j")
    }

    /// The distinct labels of the rows in the paper's order of methods, myopic before
    /// geodesic.
    fn ordered_variants(&self) -> Vec<String> {
        let mut ordered: Vec<&Row> = self.rows.iter().collect();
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
            let l = self.label(r);
            if !variants.contains(&l) {
                variants.push(l);
            }
        }
        variants
    }

    /// The rows of `scene` whose label is `variant`, in order.
    fn cell<'s>(&'s self, scene: &'s str, variant: &'s str) -> impl Iterator<Item = &'a Row> + 's {
        self.rows
            .iter()
            .filter(move |r| r.scene == scene && self.label(r) == variant)
    }

    /// The pixel size of the TSR and metric figures: 60 pixels per variant and scene.
    fn size(&self) -> (u32, u32) {
        (
            (60 * self.variants.len() * self.scenes.len()) as u32 + 120,
            560,
        )
    }

    /// Per scene, the task success rate of each variant that has rows there.
    fn tsr_panels(&self) -> Vec<SuccessPanel> {
        self.scenes
            .iter()
            .map(|s| {
                let bars = self
                    .variants
                    .iter()
                    .filter_map(|v| {
                        let sel: Vec<&Row> = self.cell(s, v).collect();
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
            .collect()
    }

    /// Per scene, the values of `get` for each variant that has rows there (rows where `get`
    /// is `None` left out).
    fn metric_panels(&self, get: fn(&Row) -> Option<f64>) -> Vec<Panel> {
        self.scenes
            .iter()
            .map(|s| {
                let series = self.variants.iter().filter_map(|v| {
                    let vals: Vec<f64> = self.cell(s, v).filter_map(get).collect();
                    self.cell(s, v).next().is_some().then(|| (v.clone(), vals))
                });
                (s.to_string(), series.collect())
            })
            .collect()
    }
}

/// A box-plotted metric: file stem, figure title and its value in a row.
type Metric = (&'static str, &'static str, fn(&Row) -> Option<f64>);

/// The metrics drawn as violins, in the order they are written.
const METRICS: [Metric; 4] = [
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

/// Writes `tsr.svg` and `tsr.png`: the task success rate bars.
fn write_tsr(grid: &Grid, dir: &Path) -> Result<[PathBuf; 2], FigureError> {
    let tsr = grid.tsr_panels();
    Figure::Success(&tsr).write(dir.join("tsr.svg"), dir.join("tsr.png"), grid.size())
}

/// Writes `<stem>.svg` and `<stem>.png` of `metric`: its violins per method and scene.
fn write_metric(grid: &Grid, metric: &Metric, dir: &Path) -> Result<[PathBuf; 2], FigureError> {
    let (stem, title, get) = *metric;
    let panels = grid.metric_panels(get);
    Figure::Boxes {
        title,
        panels: &panels,
    }
    .write(
        dir.join(format!("{stem}.svg")),
        dir.join(format!("{stem}.png")),
        grid.size(),
    )
}

/// Writes `belief.svg` and `belief.png`: the belief over time of the first episode of each
/// inferring method in the first scene. Writes nothing (returns no file) if there is none.
fn write_belief(
    grid: &Grid,
    scene_hypotheses: &dyn Fn(&str, bool) -> Vec<String>,
    dir: &Path,
) -> Result<Vec<PathBuf>, FigureError> {
    let Some(scene) = grid.scenes.first() else {
        return Ok(Vec::new());
    };
    let picks: Vec<&Row> = grid
        .variants
        .iter()
        .filter_map(|v| grid.cell(scene, v).find(|r| !r.result.belief.is_empty()))
        .collect();
    if picks.is_empty() {
        return Ok(Vec::new());
    }
    let episodes: Vec<BeliefTrace> = picks
        .iter()
        .map(|r| (grid.label(r), r.result.belief.clone()))
        .collect();
    let names: Vec<Vec<String>> = picks
        .iter()
        .map(|r| scene_hypotheses(scene, r.method.models_user()))
        .collect();
    let title = format!(
        "Belief over time, {scene} (operator {}, seed {})",
        picks[0].operator, picks[0].seed
    );
    let size = ((300 * picks.len()) as u32 + 60, 360);
    let figure = Figure::Belief {
        title: &title,
        episodes: &episodes,
        names: &names,
    };
    let written = figure.write(dir.join("belief.svg"), dir.join("belief.png"), size)?;
    Ok(written.into())
}

/// Writes `stem.svg` and `stem.png` in `dir`: box-and-violin plots of each panel's labelled
/// samples (a panel per measure, a box per condition), as the evaluation draws its metrics.
pub fn write_boxes(
    dir: &Path,
    stem: &str,
    title: &str,
    panels: &[Panel],
) -> Result<[PathBuf; 2], FigureError> {
    register_font();
    let boxes = panels.iter().map(|(_, b)| b.len()).sum::<usize>();
    let size = ((70 * boxes) as u32 + 120, 560);
    Figure::Boxes { title, panels }.write(
        dir.join(format!("{stem}.svg")),
        dir.join(format!("{stem}.png")),
        size,
    )
}

/// Writes every figure of `rows` into `dir`; returns the files written.
pub fn write_all(
    rows: &[Row],
    scene_hypotheses: &dyn Fn(&str, bool) -> Vec<String>,
    dir: &Path,
) -> Result<Vec<PathBuf>, FigureError> {
    register_font();
    let grid = Grid::new(rows);
    let mut written = Vec::new();
    written.extend(write_tsr(&grid, dir)?);
    for metric in &METRICS {
        written.extend(write_metric(&grid, metric, dir)?);
    }
    written.extend(write_belief(&grid, scene_hypotheses, dir)?);
    Ok(written)
}

/// `stem` with `suffix` appended (not `with_extension`, which replaces what follows a dot in
/// the stem: `run.1-…` and `run.2-…` both became `run.svg`).
pub fn with_suffix(stem: &Path, suffix: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}
