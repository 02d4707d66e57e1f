//! The `Robot` class: a URDF model with its own kinematics and dynamics workspace — poses,
//! Jacobians, mass matrix, bias forces, gravity and inverse/forward dynamics at a
//! configuration, each joint-space argument checked for length and finiteness.

use crate::convert::{fixed_vector, joint_vector, matrix, Vector};
use crate::errors::model_error;
use crate::scene::{absolute, Scene};
use nalgebra::{Matrix6xX, Vector3};
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyTuple, PyType};
use spin_model as model;
use std::path::PathBuf;

/// What a robot was made of: what pickling carries to rebuild it.
enum Source {
    /// A URDF file (absolute path).
    File(PathBuf),
    /// URDF text.
    Text(String),
    /// The robot of this scene (its gravity turned into the scene's base frame).
    Scene(Py<Scene>),
    /// This robot with these armatures (`Robot.with_armature`).
    Armature(Py<Robot>, Vec<f64>),
}

/// A robot loaded from URDF with its own workspace (`spin_model::Robot` + `RobotData`).
///
/// Pickling carries what the robot was made of and rebuilds it from that: a robot from
/// `Robot.from_urdf` its file's absolute path (unpickling reads the file again: it must be
/// there), one from `Robot.from_urdf_string` the URDF text itself, one from `Scene.robot` its
/// scene (pickled as a scene is), one from `with_armature` its base robot and the armature.
/// A robot has no state of its own beyond its model (the
/// workspace is scratch): the copy gives the same poses, Jacobians and dynamics.
#[pyclass(module = "spin_sa")]
pub(crate) struct Robot {
    robot: model::Robot,
    data: model::RobotData,
    jac: Matrix6xX<f64>,
    source: Source,
}

impl Robot {
    fn wrap(robot: model::Robot, source: Source) -> Self {
        let data = model::RobotData::new(&robot);
        let jac = Matrix6xX::zeros(robot.dof());
        Robot {
            robot,
            data,
            jac,
            source,
        }
    }

    /// A copy of `scene`'s robot, with its own workspace.
    pub(crate) fn of_scene(scene: &Bound<'_, Scene>) -> Self {
        Robot::wrap(
            scene.get().scene.robot.robot.clone(),
            Source::Scene(scene.clone().unbind()),
        )
    }

    /// A joint-space vector of length `dof`, all finite.
    fn vector(&self, name: &str, v: &Vector<'_>) -> PyResult<Vec<f64>> {
        joint_vector(name, v, &self.robot)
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
        let v = fixed_vector("point", &p, 3, " (x, y, z in link coordinates)")?;
        Ok(Vector3::from_column_slice(&v))
    }
}

#[pymethods]
impl Robot {
    // The constructors are class methods, not static ones: they then pickle as attributes of
    // the class, the callables `__reduce__` names.

    /// Loads a URDF file. Raises FileNotFoundError, or spin_sa.UrdfError naming the element.
    #[classmethod]
    fn from_urdf(_cls: &Bound<'_, PyType>, path: PathBuf) -> PyResult<Self> {
        model::Robot::from_urdf_file(&path)
            .map(|r| Robot::wrap(r, Source::File(absolute(&path))))
            .map_err(model_error)
    }

    /// Builds a robot from URDF text.
    #[classmethod]
    fn from_urdf_string(_cls: &Bound<'_, PyType>, text: &str) -> PyResult<Self> {
        model::Robot::from_urdf_str(text)
            .map(|r| Robot::wrap(r, Source::Text(text.to_owned())))
            .map_err(model_error)
    }

    /// Pickles as `Robot.from_urdf(absolute path)`, `Robot.from_urdf_string(text)`,
    /// `getattr(scene, "robot")` or `Robot.with_armature(base, armature)`, after what it was
    /// made of.
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let class = py.get_type::<Robot>();
        Ok(match &self.source {
            Source::File(path) => (class.getattr("from_urdf")?, (path,).into_pyobject(py)?),
            Source::Text(text) => (
                class.getattr("from_urdf_string")?,
                (text.as_str(),).into_pyobject(py)?,
            ),
            Source::Scene(scene) => (
                py.import("builtins")?.getattr("getattr")?,
                (scene.clone_ref(py), "robot").into_pyobject(py)?,
            ),
            Source::Armature(base, armature) => (
                class.getattr("with_armature")?,
                (base.clone_ref(py), armature.clone()).into_pyobject(py)?,
            ),
        })
    }

    /// A copy whose joints have these reflected rotor inertias (length dof, each ≥ 0; kg·m²,
    /// or kg for a prismatic joint): MuJoCo's `dof_armature`, a robot file's `armature`. It is
    /// added to the mass matrix's diagonal, so to inverse and forward dynamics. Raises
    /// ValueError for a wrong length, a non-finite or a negative value.
    fn with_armature(slf: &Bound<'_, Self>, armature: Vector<'_>) -> PyResult<Robot> {
        let this = slf.borrow();
        let a = this.vector("armature", &armature)?;
        if let Some((j, v)) = a.iter().enumerate().find(|(_, v)| **v < 0.0) {
            return Err(PyValueError::new_err(format!(
                "armature of joint '{}' is {v}: a rotor inertia is ≥ 0",
                this.robot.joints()[j].name
            )));
        }
        let robot = this.robot.with_armature(&a);
        Ok(Robot::wrap(
            robot,
            Source::Armature(slf.clone().unbind(), a),
        ))
    }

    /// Each joint's reflected rotor inertia (kg·m² or kg), in dof order; zeros unless set.
    #[getter]
    fn armature<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let a: Vec<f64> = self.robot.joints().iter().map(|j| j.armature).collect();
        PyArray1::from_vec(py, a)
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

    /// How far the arm is from a singularity at `q`, from the Jacobian of `link`'s origin:
    /// `(manipulability, condition)` — Yoshikawa's √det(J Jᵀ) and σ₁/σ_r over the
    /// r = min(6, n) largest singular values (spin_model::singularity).
    fn singularity(&mut self, q: Vector<'_>, link: &str) -> PyResult<(f64, f64)> {
        let q = self.vector("q", &q)?;
        let l = self.link(link)?;
        model::forward_kinematics(&self.robot, &mut self.data, &q);
        model::point_jacobian(&self.robot, &self.data, l, &Vector3::zeros(), &mut self.jac);
        let s = model::singularity(&self.jac);
        Ok((s.manipulability, s.condition))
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
            "<spin_sa.Robot '{}': {} dof, {} links>",
            self.robot.name(),
            self.robot.dof(),
            self.robot.links().len()
        )
    }
}
