//! Argument checks and conversions shared by the classes and functions: numpy inputs as
//! checked Rust vectors (joint-space vectors, fixed-length vectors, finite numbers), names
//! as the crates' enums (method, action space), the common range checks (time step,
//! target index), and nalgebra matrices and row lists as new numpy arrays.

use numpy::{AllowTypeChange, IntoPyArray, PyArray2, PyArrayLike1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use spin_model as model;

pub(crate) type Vector<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;

/// A column-major nalgebra matrix as a new numpy array.
pub(crate) fn matrix<
    'py,
    R: nalgebra::Dim,
    C: nalgebra::Dim,
    S: nalgebra::RawStorage<f64, R, C>,
>(
    py: Python<'py>,
    m: &nalgebra::Matrix<f64, R, C, S>,
) -> Bound<'py, PyArray2<f64>> {
    numpy::ndarray::Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)])
        .into_pyarray(py)
}

/// Rows of equal-length arrays as a 2-D numpy array.
pub(crate) fn rows<'py, const N: usize>(
    py: Python<'py>,
    r: &[[f64; N]],
) -> Bound<'py, PyArray2<f64>> {
    numpy::ndarray::Array2::from_shape_fn((r.len(), N), |(i, j)| r[i][j]).into_pyarray(py)
}

/// Vectors of one length as a 2-D numpy array (0 columns when empty).
pub(crate) fn vec_rows<'py>(py: Python<'py>, r: &[&[f64]]) -> Bound<'py, PyArray2<f64>> {
    let n = r.first().map_or(0, |v| v.len());
    numpy::ndarray::Array2::from_shape_fn((r.len(), n), |(i, j)| r[i][j]).into_pyarray(py)
}

pub(crate) fn finite(name: &str, v: &[f64]) -> PyResult<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(PyValueError::new_err(format!(
            "{name}[{i}] is {}, not a finite number",
            v[i]
        ))),
        None => Ok(()),
    }
}

/// A joint-space vector for `robot`: length dof, all finite.
pub(crate) fn joint_vector(name: &str, v: &Vector<'_>, robot: &model::Robot) -> PyResult<Vec<f64>> {
    let arr = v.as_array();
    if arr.len() != robot.dof() {
        return Err(PyValueError::new_err(format!(
            "{name} has length {} but robot '{}' has {} degrees of freedom",
            arr.len(),
            robot.name(),
            robot.dof()
        )));
    }
    let out: Vec<f64> = arr.iter().copied().collect();
    finite(name, &out)?;
    Ok(out)
}

/// A vector of exactly `len` finite entries; a wrong length is reported as "`name` has
/// length n, expected `len``layout`" (`layout` e.g. " (x, y, z)", or empty).
pub(crate) fn fixed_vector(
    name: &str,
    v: &Vector<'_>,
    len: usize,
    layout: &str,
) -> PyResult<Vec<f64>> {
    let arr = v.as_array();
    if arr.len() != len {
        return Err(PyValueError::new_err(format!(
            "{name} has length {}, expected {len}{layout}",
            arr.len()
        )));
    }
    let out: Vec<f64> = arr.iter().copied().collect();
    finite(name, &out)?;
    Ok(out)
}

/// An operator twist `[v; ω]` (6 finite entries), or None for no input.
pub(crate) fn twist_vector(
    v: Option<Vector<'_>>,
    layout: &str,
) -> PyResult<Option<nalgebra::Vector6<f64>>> {
    v.map(|v| {
        fixed_vector("twist", &v, 6, layout).map(|a| nalgebra::Vector6::from_column_slice(&a))
    })
    .transpose()
}

/// A method by name (B-SPIN, A-SPIN, SC-SPIN, O-SA, PT, PA, ORACLE, E-SPIN), else ValueError.
pub(crate) fn parse_method(name: &str) -> PyResult<spin_assist::Method> {
    spin_assist::Method::parse(name).map_err(crate::errors::name_error)
}

/// An action space by name ("se3" or "translation"), else ValueError.
pub(crate) fn parse_action_space(name: &str) -> PyResult<spin_rmp::ActionSpace> {
    spin_rmp::ActionSpace::parse(name).map_err(crate::errors::name_error)
}

/// A time step: finite and > 0.
pub(crate) fn positive_dt(dt: f64) -> PyResult<()> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(PyValueError::new_err(format!("dt must be > 0, got {dt}")));
    }
    Ok(())
}

/// An optional target index (argument `name`) below the scene's `n` targets.
pub(crate) fn target_in_range(name: &str, target: Option<usize>, n: usize) -> PyResult<()> {
    if target.is_some_and(|t| t >= n) {
        return Err(PyValueError::new_err(format!(
            "{name} {target:?} out of range ({n} targets)"
        )));
    }
    Ok(())
}
