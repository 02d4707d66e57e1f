//! Input logs and devices from Python: `read_log` (an input log as numpy arrays),
//! `parse_hid_report` (one SpaceMouse HID report) and `replay` (a log through a method, as
//! `spin-sa replay`, returning its metrics and trace), with the helpers that fill their dicts.

use crate::convert::{parse_method, rows, vec_rows};
use crate::errors::{log_error, scene_error, session_error};
use numpy::PyArray1;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use spin_io::log::{InputLog, Sample, StepState};
use spin_session::replay::Replay;

/// Sets `t` (n): the samples' times.
fn set_times(d: &Bound<'_, PyDict>, samples: &[Sample]) -> PyResult<()> {
    let t: Vec<f64> = samples.iter().map(|s| s.t).collect();
    d.set_item("t", PyArray1::from_vec(d.py(), t))
}

/// Sets `q` and `belief` (n × dof, n × hypotheses) and, when recorded, `operator_twist`
/// (n × 6: the twist the mapping made of each sample) and `weights` (n × leaves: the
/// operator's, then one per goal): the recorded states.
fn set_states(d: &Bound<'_, PyDict>, states: &[StepState]) -> PyResult<()> {
    let column = |f: fn(&StepState) -> &[f64]| -> Vec<&[f64]> { states.iter().map(f).collect() };
    d.set_item("q", vec_rows(d.py(), &column(|s| &s.q)))?;
    d.set_item("belief", vec_rows(d.py(), &column(|s| &s.belief)))?;
    if states.first().is_some_and(|s| !s.twist.is_empty()) {
        d.set_item("operator_twist", vec_rows(d.py(), &column(|s| &s.twist)))?;
    }
    if states.first().is_some_and(|s| !s.weights.is_empty()) {
        d.set_item("weights", vec_rows(d.py(), &column(|s| &s.weights)))?;
    }
    Ok(())
}

/// Reads an input log — every format `spin-sa replay` reads: .csv, .jsonl, .mcap (a SPIN
/// session, or ROS 2 messages), a rosbag2 bag directory or .db3 — and returns a dict with
/// `metadata` (dict of str), `t` (n), `axes` (n × 6, device axes in [−1, 1]), `buttons` (n,
/// int) and, when the log records state, `q` and `belief` (n × dof, n × hypotheses), and
/// (SPIN's logs since they record them) `operator_twist` (n × 6, the twist the mapping made of
/// each sample) and `weights` (n × leaves): these have a row per sample up to where the
/// recorded state stopped (a teleop session's first method switch), so `len(q) <= len(t)`.
/// `lenient` skips malformed lines or messages (their count is `skipped`); `raw_scale`
/// divides raw counts (for a bag: the device's full scale, default 350); `topic` picks a
/// bag's input topic and `spacenav_full_scale` is spacenav_node's (default 512). Raises
/// spin_sa.LogError (file:line or file: message N) or FileNotFoundError.
#[pyfunction]
#[pyo3(signature = (path, lenient=false, raw_scale=None, topic=None, spacenav_full_scale=None))]
pub(crate) fn read_log<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    lenient: bool,
    raw_scale: Option<f64>,
    topic: Option<String>,
    spacenav_full_scale: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let options = spin_io::log::ReadOptions {
        lenient,
        raw_scale,
        topic,
        spacenav_full_scale,
    };
    let (log, skipped) = spin_io::log::read(&path, options).map_err(log_error)?;
    let d = PyDict::new(py);
    d.set_item("metadata", log.metadata.clone())?;
    set_times(&d, &log.samples)?;
    let axes: Vec<[f64; 6]> = log.samples.iter().map(|s| s.axes).collect();
    d.set_item("axes", rows(py, &axes))?;
    let buttons: Vec<u32> = log.samples.iter().map(|s| s.buttons).collect();
    d.set_item("buttons", PyArray1::from_vec(py, buttons))?;
    if !log.states.is_empty() {
        set_states(&d, &log.states)?;
    }
    d.set_item("skipped", skipped.len())?;
    Ok(d)
}

/// Parses one SpaceMouse HID input report (bytes, report id first): returns a dict with
/// `kind` ("translation", "rotation", "motion" or "buttons") and `counts` (3 or 6 ints) or
/// `buttons` (bit field). Raises ValueError for an empty, short or non-motion report.
#[pyfunction]
pub(crate) fn parse_hid_report<'py>(
    py: Python<'py>,
    report: &[u8],
) -> PyResult<Bound<'py, PyDict>> {
    use spin_io::hid::Report;
    let r = spin_io::hid::parse_report(report).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let d = PyDict::new(py);
    match r {
        Report::Translation(c) => {
            d.set_item("kind", "translation")?;
            d.set_item("counts", c.to_vec())?;
        }
        Report::Rotation(c) => {
            d.set_item("kind", "rotation")?;
            d.set_item("counts", c.to_vec())?;
        }
        Report::Motion(c) => {
            d.set_item("kind", "motion")?;
            d.set_item("counts", c.to_vec())?;
        }
        Report::Buttons(b) => {
            d.set_item("kind", "buttons")?;
            d.set_item("buttons", b)?;
        }
    }
    Ok(d)
}

/// The log at `path`, read strictly, whose time span is a valid episode duration.
fn replay_log(path: &std::path::Path) -> PyResult<InputLog> {
    let (input, _) =
        spin_io::log::read(path, spin_io::log::ReadOptions::default()).map_err(log_error)?;
    spin_session::episode::check_duration(
        &format!("{}: the log's time span", path.display()),
        input.duration().max(1e-3),
    )
    .map_err(PyValueError::new_err)?;
    Ok(input)
}

/// The method to replay in: `method`, else the one the log recorded, else B-SPIN.
fn replay_method(method: Option<String>, input: &InputLog) -> PyResult<spin_assist::Method> {
    let method = method
        .or_else(|| input.metadata.get("method").cloned())
        .unwrap_or_else(|| "B-SPIN".to_string());
    parse_method(&method)
}

/// How the replay compared with the log's recorded states, in words.
fn verification_label(v: &spin_session::input::Verification) -> String {
    match v {
        spin_session::input::Verification::NoState => "no recorded state".to_string(),
        spin_session::input::Verification::Identical { states } => {
            format!("identical ({states} states)")
        }
        spin_session::input::Verification::Differs { index, .. } => {
            format!("differs from sample {index}")
        }
    }
}

/// The replay's `metrics` dict: outcome, cause, the episode metrics, duration, verification.
fn replay_metrics<'py>(py: Python<'py>, r: &Replay) -> PyResult<Bound<'py, PyDict>> {
    let metrics = PyDict::new(py);
    set_episode_metrics(&metrics, &r.result)?;
    metrics.set_item("verification", verification_label(&r.verification))?;
    Ok(metrics)
}

/// Sets an episode's `outcome`, `cause`, metrics (`tct` None unless it succeeded, `ts`,
/// `sparc`, `al_linear`, `al_angular`, `oe`, `min_clearance`) and `duration` in `d`.
pub(crate) fn set_episode_metrics(
    d: &Bound<'_, PyDict>,
    r: &spin_session::episode::EpisodeResult,
) -> PyResult<()> {
    let m = &r.metrics;
    d.set_item("outcome", r.outcome.label())?;
    d.set_item("cause", r.outcome.cause())?;
    d.set_item("tct", m.tct)?;
    d.set_item("ts", m.ts)?;
    d.set_item("sparc", m.sparc)?;
    d.set_item("al_linear", m.alignment_linear)?;
    d.set_item("al_angular", m.alignment_angular)?;
    d.set_item("oe", m.effort)?;
    d.set_item("min_clearance", m.min_clearance)?;
    d.set_item("duration", r.duration)
}

/// The replay's `trace` dict of numpy arrays at every input sample.
fn replay_trace<'py>(py: Python<'py>, r: &Replay) -> PyResult<Bound<'py, PyDict>> {
    let tr = r
        .trace()
        .ok_or_else(|| PyRuntimeError::new_err("the replay kept no trace"))?;
    let trace = PyDict::new(py);
    set_times(&trace, &tr.samples)?;
    set_states(&trace, &tr.states)?;
    let qd: Vec<&[f64]> = tr.qd.iter().map(Vec::as_slice).collect();
    trace.set_item("qd", vec_rows(py, &qd))?;
    trace.set_item("tool", rows(py, &tr.tool))?;
    trace.set_item("tool_orientation", rows(py, &tr.tool_orientation))?;
    trace.set_item("executed_twist", rows(py, &tr.executed_twist))?;
    Ok(trace)
}

/// Replays an input log through a method at the log's own timing (as `spin-sa replay`).
///
/// The session is built as `spin-sa replay` builds it. `scene` is a scene file (default:
/// the file the log names); `method`, `backend` ("kinematic", "dynamic" or "rapier"),
/// `action_space` and `mapping` (a preset name) default to what the log recorded, else
/// B-SPIN's defaults; `params` is a parameter file (default: the bundled one). Returns `(metrics, trace)`: `metrics` a dict
/// (outcome, cause, tct, ts, sparc, al_linear, al_angular, oe, min_clearance, duration,
/// verification), `trace` a dict of numpy arrays at every input sample: `t` (n), `q` (n × dof),
/// `belief`, `weights` (n × leaves: operator, then one per goal), `qd`, `tool` (n × 3),
/// `tool_orientation` (n × 4, x y z w), `operator_twist` and `executed_twist` (n × 6).
#[pyfunction]
#[pyo3(signature = (log, scene=None, method=None, backend=None, action_space=None, mapping=None, params=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn replay<'py>(
    py: Python<'py>,
    log: std::path::PathBuf,
    scene: Option<std::path::PathBuf>,
    method: Option<String>,
    backend: Option<String>,
    action_space: Option<String>,
    mapping: Option<String>,
    params: Option<std::path::PathBuf>,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let input = replay_log(&log)?;
    let choices = spin_session::spec::LogChoices {
        scene: scene.map(|p| p.display().to_string()),
        method: None,
        likelihood: None,
        action_space,
        backend,
        mapping,
    };
    let resolved = choices.resolve(&input, &log).map_err(session_error)?;
    let scene_path = std::path::PathBuf::from(&resolved.scene);
    let scene = spin_scene::Scene::load(&scene_path).map_err(scene_error)?;
    // A scene given without the log's target keeps its own (the CLI says so in a note).
    let (scene, _) = resolved.with_target(scene).map_err(session_error)?;
    let method = replay_method(method, &input)?;
    let mapping =
        spin_io::mapping::preset(&resolved.mapping).map_err(|e| PyValueError::new_err(e.0))?;
    let mapping = spin_session::spec::for_world(&mapping, &scene).map_err(session_error)?;
    let params = spin_session::Params::load(params.as_deref()).map_err(session_error)?;
    let session = spin_session::SessionSpec {
        likelihood: resolved.likelihood.unwrap_or(params.assist.likelihood),
        action_space: resolved.action_space,
        mapping: &mapping,
        ..spin_session::SessionSpec::new(&scene_path, &scene, method, &params, resolved.backend)
    };
    let r = py.detach(|| {
        spin_session::replay::replay(&spin_session::replay::ReplaySpec {
            session,
            log: &input,
            field: None,
            keep_trace: true,
        })
    });
    Ok((replay_metrics(py, &r)?, replay_trace(py, &r)?))
}
