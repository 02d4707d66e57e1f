//! `spin`: the Python API of SPIN (PyO3 + numpy).
//!
//! ```python
//! import numpy as np, spin
//! robot = spin.Robot.from_urdf("robots/panda.urdf")
//! q = np.zeros(robot.dof)
//! T = robot.link_pose(q, "panda_tcp")          # 4×4 homogeneous transform
//! J = robot.jacobian(q, "panda_tcp")           # 6×n, rows [linear; angular], world frame
//! M = robot.mass_matrix(q)
//! ```
//!
//! Every array argument accepts anything `numpy.asarray(x, dtype=float)` accepts. Wrong
//! lengths, NaN or infinite entries and unknown link names raise `ValueError` with the
//! reason; URDF problems raise `spin.UrdfError` (a `ValueError`) naming file, element and
//! line.

use nalgebra::{Matrix6xX, Vector3};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike1};
use pyo3::create_exception;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;
use spin_model as model;

create_exception!(
    spin,
    UrdfError,
    PyValueError,
    "A URDF file that cannot be loaded: the message names the file, element and reason."
);

type Vector<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;

fn model_error(e: model::ModelError) -> PyErr {
    match &e {
        model::ModelError::Io { source, .. } if source.kind() == std::io::ErrorKind::NotFound => {
            PyFileNotFoundError::new_err(e.to_string())
        }
        model::ModelError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => UrdfError::new_err(e.to_string()),
    }
}

/// A robot loaded from URDF with its own workspace (`spin_model::Robot` + `RobotData`).
#[pyclass(module = "spin")]
struct Robot {
    robot: model::Robot,
    data: model::RobotData,
    jac: Matrix6xX<f64>,
}

impl Robot {
    fn wrap(robot: model::Robot) -> Self {
        let data = model::RobotData::new(&robot);
        let jac = Matrix6xX::zeros(robot.dof());
        Robot { robot, data, jac }
    }

    /// A joint-space vector of length `dof`, all finite.
    fn vector(&self, name: &str, v: &Vector<'_>) -> PyResult<Vec<f64>> {
        let arr = v.as_array();
        let n = self.robot.dof();
        if arr.len() != n {
            return Err(PyValueError::new_err(format!(
                "{name} has length {} but robot '{}' has {n} degrees of freedom",
                arr.len(),
                self.robot.name()
            )));
        }
        let out: Vec<f64> = arr.iter().copied().collect();
        finite(name, &out)?;
        Ok(out)
    }

    fn link(&self, link: &str) -> PyResult<usize> {
        self.robot.link_index(link).ok_or_else(|| {
            let names: Vec<&str> = self.robot.links().iter().map(|l| l.name.as_str()).collect();
            PyValueError::new_err(format!(
                "unknown link '{link}'; robot '{}' has links: {}",
                self.robot.name(),
                names.join(", ")
            ))
        })
    }

    fn point(&self, point: Option<Vector<'_>>) -> PyResult<Vector3<f64>> {
        let Some(p) = point else {
            return Ok(Vector3::zeros());
        };
        let arr = p.as_array();
        if arr.len() != 3 {
            return Err(PyValueError::new_err(format!(
                "point has length {}, expected 3 (x, y, z in link coordinates)",
                arr.len()
            )));
        }
        let v = Vector3::new(arr[0], arr[1], arr[2]);
        finite("point", v.as_slice())?;
        Ok(v)
    }
}

/// A column-major nalgebra matrix as a new numpy array.
fn matrix<'py, R: nalgebra::Dim, C: nalgebra::Dim, S: nalgebra::RawStorage<f64, R, C>>(
    py: Python<'py>,
    m: &nalgebra::Matrix<f64, R, C, S>,
) -> Bound<'py, PyArray2<f64>> {
    numpy::ndarray::Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)])
        .into_pyarray(py)
}

fn finite(name: &str, v: &[f64]) -> PyResult<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(PyValueError::new_err(format!(
            "{name}[{i}] is {}, not a finite number",
            v[i]
        ))),
        None => Ok(()),
    }
}

#[pymethods]
impl Robot {
    /// Loads a URDF file. Raises FileNotFoundError, or spin.UrdfError naming the element.
    #[staticmethod]
    fn from_urdf(path: std::path::PathBuf) -> PyResult<Self> {
        model::Robot::from_urdf_file(&path)
            .map(Robot::wrap)
            .map_err(model_error)
    }

    /// Builds a robot from URDF text.
    #[staticmethod]
    fn from_urdf_string(text: &str) -> PyResult<Self> {
        model::Robot::from_urdf_str(text)
            .map(Robot::wrap)
            .map_err(model_error)
    }

    /// The URDF robot name.
    #[getter]
    fn name(&self) -> &str {
        self.robot.name()
    }

    /// Number of degrees of freedom (movable joints, mimic joints included).
    #[getter]
    fn dof(&self) -> usize {
        self.robot.dof()
    }

    /// Movable joint names in dof order (q[i] belongs to joint_names[i]).
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.robot.joints().iter().map(|j| j.name.clone()).collect()
    }

    /// All link names, the base first.
    #[getter]
    fn link_names(&self) -> Vec<String> {
        self.robot.links().iter().map(|l| l.name.clone()).collect()
    }

    /// (lower, upper) position limits, ±inf for continuous joints.
    #[getter]
    fn position_limits<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let (lo, hi) = self.robot.position_limits();
        (PyArray1::from_slice(py, &lo), PyArray1::from_slice(py, &hi))
    }

    /// Mimic relations as {joint: (leader, multiplier, offset)}.
    #[getter]
    fn mimic(&self) -> std::collections::HashMap<String, (String, f64, f64)> {
        let joints = self.robot.joints();
        joints
            .iter()
            .filter_map(|j| {
                j.mimic.map(|m| {
                    (
                        j.name.clone(),
                        (joints[m.leader].name.clone(), m.multiplier, m.offset),
                    )
                })
            })
            .collect()
    }

    /// Gravity vector in the base frame (m/s²), default (0, 0, -9.81).
    #[getter]
    fn get_gravity_vector<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.robot.gravity.as_slice())
    }

    /// Pose of `link` in the base frame at q, as a 4×4 homogeneous matrix.
    fn link_pose<'py>(
        &mut self,
        py: Python<'py>,
        q: Vector<'py>,
        link: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.vector("q", &q)?;
        let l = self.link(link)?;
        model::forward_kinematics(&self.robot, &mut self.data, &q);
        Ok(matrix(
            py,
            &model::link_pose(&self.robot, &self.data, l).to_homogeneous(),
        ))
    }

    /// Geometric Jacobian (6×n) of a point on `link` (point in link coordinates, default the
    /// link origin): rows [linear; angular] in the base frame at that point.
    #[pyo3(signature = (q, link, point=None))]
    fn jacobian<'py>(
        &mut self,
        py: Python<'py>,
        q: Vector<'py>,
        link: &str,
        point: Option<Vector<'py>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.vector("q", &q)?;
        let l = self.link(link)?;
        let p = self.point(point)?;
        model::forward_kinematics(&self.robot, &mut self.data, &q);
        model::point_jacobian(&self.robot, &self.data, l, &p, &mut self.jac);
        Ok(matrix(py, &self.jac))
    }

    /// J̇q̇ (6) of a point on `link`: its classical acceleration [linear; angular] at q̈ = 0.
    #[pyo3(signature = (q, qd, link, point=None))]
    fn jacobian_dot_qdot<'py>(
        &mut self,
        py: Python<'py>,
        q: Vector<'py>,
        qd: Vector<'py>,
        link: &str,
        point: Option<Vector<'py>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.vector("q", &q)?;
        let qd = self.vector("qd", &qd)?;
        let l = self.link(link)?;
        let p = self.point(point)?;
        model::forward_kinematics_with_velocity(&self.robot, &mut self.data, &q, &qd);
        Ok(PyArray1::from_slice(
            py,
            model::jacobian_dot_qdot(&self.robot, &self.data, l, &p).as_slice(),
        ))
    }

    /// Joint-space inertia matrix M(q) (n×n, CRBA).
    fn mass_matrix<'py>(
        &mut self,
        py: Python<'py>,
        q: Vector<'py>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.vector("q", &q)?;
        Ok(matrix(py, model::crba(&self.robot, &mut self.data, &q)))
    }

    /// Bias forces h(q, q̇) = C(q, q̇) q̇ + g(q) (MuJoCo's qfrc_bias).
    fn bias_forces<'py>(
        &mut self,
        py: Python<'py>,
        q: Vector<'py>,
        qd: Vector<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.vector("q", &q)?;
        let qd = self.vector("qd", &qd)?;
        Ok(PyArray1::from_slice(
            py,
            model::bias_forces(&self.robot, &mut self.data, &q, &qd).as_slice(),
        ))
    }

    /// Generalised gravity g(q).
    fn gravity<'py>(
        &mut self,
        py: Python<'py>,
        q: Vector<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.vector("q", &q)?;
        Ok(PyArray1::from_slice(
            py,
            model::gravity(&self.robot, &mut self.data, &q).as_slice(),
        ))
    }

    /// Inverse dynamics τ = M(q) q̈ + C(q, q̇) q̇ + g(q) (RNEA).
    fn inverse_dynamics<'py>(
        &mut self,
        py: Python<'py>,
        q: Vector<'py>,
        qd: Vector<'py>,
        qdd: Vector<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.vector("q", &q)?;
        let qd = self.vector("qd", &qd)?;
        let qdd = self.vector("qdd", &qdd)?;
        Ok(PyArray1::from_slice(
            py,
            model::rnea(&self.robot, &mut self.data, &q, &qd, &qdd).as_slice(),
        ))
    }

    /// Forward dynamics q̈ = M(q)⁻¹ (τ − h(q, q̇)) (ABA). Raises ValueError if M(q) is singular.
    fn forward_dynamics<'py>(
        &mut self,
        py: Python<'py>,
        q: Vector<'py>,
        qd: Vector<'py>,
        tau: Vector<'py>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.vector("q", &q)?;
        let qd = self.vector("qd", &qd)?;
        let tau = self.vector("tau", &tau)?;
        let qdd = model::aba(&self.robot, &mut self.data, &q, &qd, &tau)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(PyArray1::from_slice(py, qdd.as_slice()))
    }

    fn __repr__(&self) -> String {
        format!(
            "<spin.Robot '{}': {} dof, {} links>",
            self.robot.name(),
            self.robot.dof(),
            self.robot.links().len()
        )
    }
}

/// SPIN's Python API.
#[pymodule]
fn spin(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Robot>()?;
    m.add("UrdfError", m.py().get_type::<UrdfError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
