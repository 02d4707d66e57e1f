//! Evaluations from Python, for running a grid on any task scheduler (Ray, Dask, a process
//! pool): `eval_grid` lists a grid's episodes as plain dicts (picklable; the same options
//! and defaults as `spin-sa eval`), `run_episode` runs one and returns its row as a dict,
//! and `write_eval` writes the rows as `spin-sa eval` does — `results.csv`, `summary.md`
//! and the figures, byte-identical to `spin-sa eval` with the same options.
//!
//! ```python
//! import spin_sa
//! specs = spin_sa.eval_grid(scenes=["toy"], seeds=1, likelihoods=["myopic"])
//! rows = [spin_sa.run_episode(s) for s in specs]   # or as Ray tasks, in any order
//! spin_sa.write_eval(rows, "out/eval")
//! ```

use crate::errors::name_error;
use pyo3::exceptions::{PyKeyError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use spin_eval::eval::RowKey;
use spin_eval::plan::{self, EpisodeSpec, Options, Plan};
use std::path::PathBuf;

fn value_error(e: String) -> PyErr {
    PyValueError::new_err(e)
}

/// Names, or the keyword `all` for `every`.
fn names_or_all<T: Copy>(
    given: Option<Vec<String>>,
    every: &[T],
    parse: impl Fn(&str) -> PyResult<T>,
) -> PyResult<Vec<T>> {
    match given {
        None => Ok(every.to_vec()),
        Some(names) if names.iter().any(|n| n == "all") => Ok(every.to_vec()),
        Some(names) => names.iter().map(|n| parse(n)).collect(),
    }
}

/// The episodes of an evaluation grid, in its global order (settings, then scene, method,
/// likelihood, operator, action space, seed), each a dict of plain values: `setting`,
/// `scene`, `method`, `likelihood`, `operator`, `action_space`, `seed` (the episode's
/// identity), and what `run_episode` needs to run it alone (`setting_index`, `params_text`,
/// `scene_file`, `variant`, `backend`, `timeout`, `mapping`, `record_belief`, `hypotheses`).
/// Arguments and defaults are `spin-sa eval`'s (`None` is its default; `"all"` every method
/// or operator; `"native"` an action space); `params` a parameter file; `sweep` a list of
/// `KEY=V1,V2,...`. Raises ValueError for a bad option or scene, naming it.
#[pyfunction]
#[pyo3(signature = (scenes=None, methods=None, operators=None, action_spaces=None,
    likelihoods=None, seeds=None, backend=None, timeout=None, mapping=None, params=None,
    randomize=None, sweep=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn eval_grid<'py>(
    py: Python<'py>,
    scenes: Option<Vec<String>>,
    methods: Option<Vec<String>>,
    operators: Option<Vec<String>>,
    action_spaces: Option<Vec<String>>,
    likelihoods: Option<Vec<String>>,
    seeds: Option<u64>,
    backend: Option<String>,
    timeout: Option<f64>,
    mapping: Option<String>,
    params: Option<PathBuf>,
    randomize: Option<u64>,
    sweep: Option<Vec<String>>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let d = Options::default();
    let options = Options {
        scenes: scenes.unwrap_or(d.scenes),
        methods: names_or_all(
            methods,
            spin_assist::Method::ALL,
            crate::convert::parse_method,
        )?,
        operators: names_or_all(operators, &spin_session::operators::PROFILES, |n| {
            spin_session::operators::profile(n).map_err(value_error)
        })?,
        action_spaces: match action_spaces {
            None => d.action_spaces,
            Some(names) => names
                .iter()
                .map(|n| match n.as_str() {
                    "native" => Ok(None),
                    n => crate::convert::parse_action_space(n).map(Some),
                })
                .collect::<PyResult<_>>()?,
        },
        likelihoods: match likelihoods {
            None => d.likelihoods,
            Some(names) => names
                .iter()
                .map(|n| spin_assist::Likelihood::parse(n).map_err(name_error))
                .collect::<PyResult<_>>()?,
        },
        seeds: seeds.unwrap_or(d.seeds),
        backend: match backend {
            None => d.backend,
            Some(b) => spin_sim::BackendKind::parse(&b).map_err(name_error)?,
        },
        timeout: timeout.unwrap_or(d.timeout),
        mapping: mapping.unwrap_or(d.mapping),
        randomize: randomize.unwrap_or(d.randomize),
        params,
        sweep: sweep.unwrap_or_default(),
    };
    let specs = py
        .detach(|| Plan::new(options).and_then(|p| p.specs()))
        .map_err(value_error)?;
    specs.iter().map(|s| spec_dict(py, s)).collect()
}

fn spec_dict<'py>(py: Python<'py>, s: &EpisodeSpec) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    key_items(&d, &s.key)?;
    d.set_item("setting_index", s.setting_index)?;
    d.set_item("params_text", &s.params_text)?;
    d.set_item("scene_file", s.scene_file.to_string_lossy())?;
    d.set_item("variant", s.variant)?;
    d.set_item("backend", s.backend.name())?;
    d.set_item("timeout", s.timeout)?;
    d.set_item("mapping", &s.mapping)?;
    d.set_item("record_belief", s.record_belief)?;
    d.set_item("hypotheses", &s.hypotheses)?;
    d.set_item("grid", &s.grid)?;
    d.set_item("total", s.total)?;
    Ok(d)
}

fn key_items(d: &Bound<'_, PyDict>, k: &RowKey) -> PyResult<()> {
    d.set_item("setting", &k.setting)?;
    d.set_item("scene", &k.scene)?;
    d.set_item("method", k.method)?;
    d.set_item("likelihood", k.likelihood)?;
    d.set_item("operator", k.operator)?;
    d.set_item("action_space", k.action_space)?;
    d.set_item("seed", k.seed)
}

/// `d[name]` as a `T`, else KeyError (missing) or TypeError (another type).
fn item<'py, T>(d: &Bound<'py, PyDict>, name: &str) -> PyResult<T>
where
    T: for<'a> FromPyObject<'a, 'py>,
    for<'a> <T as FromPyObject<'a, 'py>>::Error: Into<PyErr>,
{
    d.get_item(name)?
        .ok_or_else(|| PyKeyError::new_err(format!("the dict has no '{name}'")))?
        .extract()
        .map_err(Into::into)
}

fn spec_of(d: &Bound<'_, PyDict>) -> PyResult<EpisodeSpec> {
    let method = crate::convert::parse_method(&item::<String>(d, "method")?)?;
    let likelihood =
        spin_assist::Likelihood::parse(&item::<String>(d, "likelihood")?).map_err(name_error)?;
    let operator =
        spin_session::operators::profile(&item::<String>(d, "operator")?).map_err(value_error)?;
    let action_space = crate::convert::parse_action_space(&item::<String>(d, "action_space")?)?;
    Ok(EpisodeSpec {
        key: RowKey {
            setting: item(d, "setting")?,
            scene: item(d, "scene")?,
            method: method.name(),
            likelihood: likelihood.name(),
            operator: operator.name,
            action_space: action_space.name(),
            seed: item(d, "seed")?,
        },
        setting_index: item(d, "setting_index")?,
        params_text: item(d, "params_text")?,
        scene_file: PathBuf::from(item::<String>(d, "scene_file")?),
        variant: item(d, "variant")?,
        backend: spin_sim::BackendKind::parse(&item::<String>(d, "backend")?)
            .map_err(name_error)?,
        timeout: item(d, "timeout")?,
        mapping: item(d, "mapping")?,
        record_belief: item(d, "record_belief")?,
        hypotheses: item(d, "hypotheses")?,
        grid: item(d, "grid")?,
        total: item(d, "total")?,
    })
}

/// Runs one episode of `eval_grid` (a spec dict) and returns its row: the spec's identity
/// (`setting` … `seed`, `setting_index`, `hypotheses`), `outcome` (success, collision,
/// timeout, …), `cause`, `duration`, `tct` (None unless it succeeded), `ts`, `sparc`,
/// `al_linear`, `al_angular`, `oe`, `min_clearance`, and `record` (the row as a journal line, which
/// `write_eval` reads: numbers bit-exact). The row is the one `spin-sa eval` gives the same
/// episode. Releases the GIL while it runs. Raises KeyError for a spec without a field,
/// ValueError for a bad one or a scene that does not load.
#[pyfunction]
pub(crate) fn run_episode<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyDict>> {
    let s = spec_of(spec)?;
    let row = py.detach(|| plan::run_episode(&s)).map_err(value_error)?;
    let d = PyDict::new(py);
    key_items(&d, &row.key())?;
    d.set_item("setting_index", s.setting_index)?;
    d.set_item("hypotheses", &s.hypotheses)?;
    d.set_item("grid", &s.grid)?;
    d.set_item("total", s.total)?;
    crate::logs::set_episode_metrics(&d, &row.result)?;
    d.set_item("record", spin_eval::journal::record_text(&row))?;
    Ok(d)
}

/// Writes rows of `run_episode` (any order, every episode of one grid once) into the folder
/// `out` as `spin-sa eval` does: `results.csv`, `summary.md` and the figures (SVG and PNG),
/// each file whole or not at all, after clearing what an earlier evaluation left there.
/// Returns the summary's text. Raises ValueError for a malformed or repeated row, rows of
/// two grids, or rows missing; OSError when the folder cannot be written.
#[pyfunction]
pub(crate) fn write_eval(
    py: Python<'_>,
    rows: Vec<Bound<'_, PyDict>>,
    out: PathBuf,
) -> PyResult<String> {
    let mut parsed = Vec::with_capacity(rows.len());
    let mut settings: Vec<(usize, String)> = Vec::new();
    let mut scenes = spin_eval::report::SceneTargets::default();
    let mut seen = std::collections::HashSet::new();
    let mut grid: Option<(String, u64)> = None;
    for (i, d) in rows.iter().enumerate() {
        let this: (String, u64) = (item(d, "grid")?, item(d, "total")?);
        match &grid {
            Some(g) if *g != this => {
                return Err(PyValueError::new_err(format!(
                    "row {i} is of another grid than row 0 (another eval_grid call's)"
                )))
            }
            Some(_) => {}
            None => grid = Some(this),
        }
        let row = spin_eval::journal::row_of_record(&item::<String>(d, "record")?)
            .map_err(|e| PyValueError::new_err(format!("row {i}: {e}")))?;
        if !seen.insert(row.key()) {
            return Err(PyValueError::new_err(format!(
                "row {i}: episode {:?} is given twice",
                row.key()
            )));
        }
        let index: usize = item(d, "setting_index")?;
        if !settings.iter().any(|(k, _)| *k == index) {
            settings.push((index, row.setting.clone()));
        }
        if !scenes.0.iter().any(|(n, _)| *n == row.scene) {
            scenes.0.push((row.scene.clone(), item(d, "hypotheses")?));
        }
        parsed.push(row);
    }
    let total = grid.map_or(0, |(_, t)| t);
    if parsed.len() as u64 != total {
        return Err(PyValueError::new_err(format!(
            "{} rows of the grid's {total} episodes: every episode's row is needed (a summary \
             of part of a grid would not say so)",
            parsed.len()
        )));
    }
    settings.sort();
    let labels: Vec<String> = settings.into_iter().map(|(_, l)| l).collect();
    py.detach(|| {
        let _lock = spin_eval::report::prepare_output(&out, &[])?;
        let rows = spin_eval::shard::in_output_order(parsed, &labels);
        spin_eval::report::write_outputs(&out, &rows, "", &scenes).map(|(s, _)| s)
    })
    .map_err(PyOSError::new_err)
}
