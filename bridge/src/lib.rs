//! `spin_sa`: the Python API of SPIN (PyO3 + numpy).
//!
//! ```python
//! import numpy as np, spin_sa
//! robot = spin_sa.Robot.from_urdf("robots/panda.urdf")
//! q = np.zeros(robot.dof)
//! T = robot.link_pose(q, "panda_tcp")          # 4×4 homogeneous transform
//! J = robot.jacobian(q, "panda_tcp")           # 6×n, rows [linear; angular], world frame
//! M = robot.mass_matrix(q)
//! ```
//!
//! Every array argument accepts anything `numpy.asarray(x, dtype=float)` accepts. Wrong
//! lengths, NaN or infinite entries and unknown link names raise `ValueError` with the
//! reason; URDF problems raise `spin_sa.UrdfError` (a `ValueError`) naming file, element and
//! line; scene problems raise `spin_sa.SceneError` (a `ValueError`, file:line:column).

use nalgebra::{Matrix6xX, Vector3};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike1};
use pyo3::create_exception;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use spin_model as model;

create_exception!(
    spin_sa,
    UrdfError,
    PyValueError,
    "A URDF file that cannot be loaded: the message names the file, element and reason."
);
create_exception!(
    spin_sa,
    SceneError,
    PyValueError,
    "A scene or robot file that cannot be loaded: file:line:column and the reason."
);

type Vector<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;

/// (link, obstacle, signed distance, unit normal, witness point) of one sphere–part pair.
type SpherePair = (String, String, f64, [f64; 3], [f64; 3]);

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
#[pyclass(module = "spin_sa")]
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
    /// Loads a URDF file. Raises FileNotFoundError, or spin_sa.UrdfError naming the element.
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
            "<spin_sa.Robot '{}': {} dof, {} links>",
            self.robot.name(),
            self.robot.dof(),
            self.robot.links().len()
        )
    }
}

fn scene_error(e: spin_scene::SceneError) -> PyErr {
    if e.message.starts_with("cannot read the file") {
        PyFileNotFoundError::new_err(e.to_string())
    } else {
        SceneError::new_err(e.to_string())
    }
}

/// A validated scene: robot, obstacles, grasp targets and start, in the robot base frame.
#[pyclass(module = "spin_sa")]
struct Scene {
    scene: spin_scene::Scene,
}

#[pymethods]
impl Scene {
    /// Loads and validates a scene file. Raises FileNotFoundError or spin_sa.SceneError
    /// (file:line:column and the reason).
    #[staticmethod]
    fn load(path: std::path::PathBuf) -> PyResult<Self> {
        spin_scene::Scene::load(&path)
            .map(|scene| Scene { scene })
            .map_err(scene_error)
    }

    /// Scene name.
    #[getter]
    fn name(&self) -> &str {
        &self.scene.name
    }

    /// The scene's robot as a spin_sa.Robot (its own copy, with its own workspace).
    #[getter]
    fn robot(&self) -> Robot {
        Robot::wrap(self.scene.robot.robot.clone())
    }

    /// The tool link's name.
    #[getter]
    fn tcp(&self) -> String {
        self.scene.robot.robot.links()[self.scene.robot.tcp]
            .name
            .clone()
    }

    /// Start configuration.
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.scene.start)
    }

    /// Grasp target names, in order.
    #[getter]
    fn targets(&self) -> Vec<String> {
        self.scene.targets.iter().map(|t| t.name.clone()).collect()
    }

    /// Obstacle names.
    #[getter]
    fn obstacles(&self) -> Vec<String> {
        self.scene
            .obstacles
            .iter()
            .map(|o| o.name.clone())
            .collect()
    }

    /// Index of the true target (evaluation only), or None.
    #[getter]
    fn true_target(&self) -> Option<usize> {
        self.scene.true_target
    }

    /// The grasp pose (4×4, base frame) of target `i`.
    fn target_pose<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let t = self.scene.targets.get(i).ok_or_else(|| {
            PyValueError::new_err(format!(
                "target index {i} out of range ({} targets)",
                self.scene.targets.len()
            ))
        })?;
        Ok(matrix(py, &t.pose.to_homogeneous()))
    }

    /// The nearest link-sphere ↔ obstacle (or self-collision) pair at q, as
    /// (signed distance in m, link, obstacle), or None with nothing to collide with.
    fn nearest_contact(&self, q: Vector<'_>) -> PyResult<Option<(f64, String, String)>> {
        let q = joint_vector("q", &q, &self.scene.robot.robot)?;
        Ok(self
            .scene
            .nearest_contact(&q)
            .map(|c| (c.distance, c.link_name, c.obstacle_name)))
    }

    /// Every (link sphere, obstacle part) pair within `cutoff` metres at q, as a list of
    /// (link, obstacle, signed distance, unit normal, witness point) — the quantities the
    /// collision leaves use. Spheres on links fixed to the base are left out.
    #[pyo3(signature = (q, cutoff=f64::INFINITY))]
    fn sphere_distances(&self, q: Vector<'_>, cutoff: f64) -> PyResult<Vec<SpherePair>> {
        let rm = &self.scene.robot;
        let q = joint_vector("q", &q, &rm.robot)?;
        let mut data = model::RobotData::new(&rm.robot);
        model::forward_kinematics(&rm.robot, &mut data, &q);
        let mut out = Vec::new();
        for (name, part) in self.scene.all_parts() {
            for s in rm
                .spheres
                .iter()
                .filter(|s| rm.robot.links()[s.link].joint.is_some())
            {
                let c = model::link_pose(&rm.robot, &data, s.link).transform_point(&s.center);
                if let Some(p) = part
                    .sphere_proximity(&c, s.radius, cutoff)
                    .filter(|p| p.distance <= cutoff)
                {
                    out.push((
                        rm.robot.links()[s.link].name.clone(),
                        name.clone(),
                        p.distance,
                        p.normal.into(),
                        p.witness.into(),
                    ));
                }
            }
        }
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!(
            "<spin_sa.Scene '{}': {} obstacles, {} targets>",
            self.scene.name,
            self.scene.obstacles.len(),
            self.scene.targets.len()
        )
    }
}

/// A joint-space vector for `robot`: length dof, all finite.
fn joint_vector(name: &str, v: &Vector<'_>, robot: &model::Robot) -> PyResult<Vec<f64>> {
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

/// The motion policy of a scene (RMPflow leaves resolved into one q̈).
#[pyclass(module = "spin_sa")]
struct Policy {
    policy: spin_rmp::Policy,
    data: spin_rmp::PolicyData,
}

#[pymethods]
impl Policy {
    /// The policy for `scene`, with the parameters of `params` (a TOML file like
    /// params/spin.toml; default: the bundled one).
    #[new]
    #[pyo3(signature = (scene, params=None))]
    fn new(scene: &Scene, params: Option<std::path::PathBuf>) -> PyResult<Self> {
        let p = match params {
            Some(path) => {
                let text = spin_model::files::read_text(
                    &path,
                    spin_model::files::TEXT_LIMIT,
                    "parameter file",
                )
                .map_err(|e| PyFileNotFoundError::new_err(format!("{}: {e}", path.display())))?;
                spin_rmp::params::parse(&text)
                    .map_err(|e| PyValueError::new_err(format!("{}: {e}", path.display())))?
                    .rmp
            }
            None => spin_rmp::RmpParams::default(),
        };
        let policy = spin_rmp::Policy::new(&scene.scene, p);
        let data = spin_rmp::PolicyData::new(&policy);
        Ok(Policy { policy, data })
    }

    /// One step: q̈ for (q, qd) with the operator twist [v; ω] (base frame, None = no input),
    /// the operator leaf weight, one weight per goal (default all 0), the action space
    /// ("se3" or "translation"), the target whose object the gripper may approach, the
    /// time since the last step, and the grasp command (the hand closing).
    #[pyo3(signature = (q, qd, twist=None, operator_weight=1.0, goal_weights=None, action_space="se3", active_target=None, dt=1e-3, grasp=false))]
    #[allow(clippy::too_many_arguments)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        q: Vector<'py>,
        qd: Vector<'py>,
        twist: Option<Vector<'py>>,
        operator_weight: f64,
        goal_weights: Option<Vector<'py>>,
        action_space: &str,
        active_target: Option<usize>,
        dt: f64,
        grasp: bool,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let robot = self.policy.robot();
        let q = joint_vector("q", &q, robot)?;
        let qd = joint_vector("qd", &qd, robot)?;
        let n_goals = self.policy.goal_count();
        let twist = match twist {
            Some(t) => {
                let a = t.as_array();
                if a.len() != 6 {
                    return Err(PyValueError::new_err(format!(
                        "twist has length {}, expected 6 ([vx, vy, vz, wx, wy, wz])",
                        a.len()
                    )));
                }
                let v: Vec<f64> = a.iter().copied().collect();
                finite("twist", &v)?;
                Some(nalgebra::Vector6::from_column_slice(&v))
            }
            None => None,
        };
        let goals = match goal_weights {
            Some(g) => {
                let v: Vec<f64> = g.as_array().iter().copied().collect();
                if v.len() != n_goals {
                    return Err(PyValueError::new_err(format!(
                        "goal_weights has length {} but the scene has {n_goals} targets",
                        v.len()
                    )));
                }
                finite("goal_weights", &v)?;
                v
            }
            None => vec![0.0; n_goals],
        };
        let space = match action_space {
            "se3" => spin_rmp::ActionSpace::Se3,
            "translation" => spin_rmp::ActionSpace::Translation,
            other => {
                return Err(PyValueError::new_err(format!(
                    "action_space '{other}': expected 'se3' or 'translation'"
                )))
            }
        };
        if active_target.is_some_and(|t| t >= n_goals) {
            return Err(PyValueError::new_err(format!(
                "active_target {active_target:?} out of range ({n_goals} targets)"
            )));
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(PyValueError::new_err(format!("dt must be > 0, got {dt}")));
        }
        if !(operator_weight.is_finite() && operator_weight >= 0.0) {
            return Err(PyValueError::new_err(format!(
                "operator_weight must be ≥ 0, got {operator_weight}"
            )));
        }
        let weights = spin_rmp::LeafWeights {
            operator: operator_weight,
            goals,
        };
        let input = spin_rmp::StepInput {
            dt,
            operator_twist: twist,
            action_space: space,
            weights: &weights,
            active_target,
            grasp,
            goal_points: None,
        };
        Ok(PyArray1::from_slice(
            py,
            self.policy.step(&mut self.data, &q, &qd, &input).as_slice(),
        ))
    }

    /// Forgets the operator reference pose and the held orientation (a new episode).
    fn reset(&mut self) {
        self.policy.reset(&mut self.data);
    }

    /// What the last step found: regulariser, clipping, clearances, active pairs.
    #[getter]
    fn report(&self) -> std::collections::HashMap<&'static str, f64> {
        let r = &self.data.report;
        [
            ("regularization", r.resolve.regularization),
            ("regularization_grew", f64::from(u8::from(r.resolve.grew))),
            ("clipped", f64::from(u8::from(r.resolve.clipped))),
            ("min_clearance", r.min_clearance),
            ("min_self_clearance", r.min_self_clearance),
            ("active_pairs", r.active_pairs as f64),
        ]
        .into_iter()
        .collect()
    }

    /// The tool pose (4×4, base frame) at the last step.
    #[getter]
    fn tcp_pose<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        matrix(py, &self.data.tcp_pose().to_homogeneous())
    }
}

/// A simulation backend for a scene's robot, the one `spin-sa` builds for the same name:
/// "kinematic" (integrates q̈), "dynamic" (computed torque from the model on a plant 5 %
/// heavier than it, with viscous 0.05 N·m·s/rad and Coulomb 0.02 N·m joint friction — as
/// `spin-sa replay --backend dynamic`) or "rapier" (computed torque on the arm as a rapier3d
/// multibody among the scene's colliders). `inertia_scale`, `viscous` and `coulomb` replace
/// the dynamic plant's mismatch (1.0, 0.0, 0.0: a perfect plant); they are an error with
/// another backend.
#[pyclass(module = "spin_sa")]
struct Sim {
    backend: Box<dyn spin_sim::Backend + Send + Sync>,
    dynamic: bool,
    robot: model::Robot,
    /// Number of the scene's targets.
    targets: usize,
}

#[pymethods]
impl Sim {
    #[new]
    #[pyo3(signature = (scene, backend="dynamic", dt=1e-3, inertia_scale=None, viscous=None, coulomb=None))]
    fn new(
        scene: &Scene,
        backend: &str,
        dt: f64,
        inertia_scale: Option<f64>,
        viscous: Option<f64>,
        coulomb: Option<f64>,
    ) -> PyResult<Self> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(PyValueError::new_err(format!("dt must be > 0, got {dt}")));
        }
        let s = &scene.scene;
        let kind = spin_sim::BackendKind::parse(backend).map_err(PyValueError::new_err)?;
        let kind = match (kind, inertia_scale.or(viscous).or(coulomb)) {
            (spin_sim::BackendKind::Dynamic(m), Some(_)) => {
                spin_sim::BackendKind::Dynamic(spin_sim::Mismatch {
                    inertia_scale: inertia_scale.unwrap_or(m.inertia_scale),
                    viscous: viscous.unwrap_or(m.viscous),
                    coulomb: coulomb.unwrap_or(m.coulomb),
                })
            }
            (_, Some(_)) => {
                return Err(PyValueError::new_err(format!(
                    "inertia_scale, viscous and coulomb set the dynamic plant; backend '{backend}' has none"
                )))
            }
            (k, None) => k,
        };
        let b = kind.build(s, dt);
        let dynamic = kind != spin_sim::BackendKind::Kinematic;
        Ok(Sim {
            backend: b,
            dynamic,
            robot: s.robot.robot.clone(),
            targets: s.targets.len(),
        })
    }

    /// Joint positions.
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.backend.q())
    }

    /// Joint velocities.
    #[getter]
    fn qd<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.backend.qd())
    }

    /// Simulated time (s).
    #[getter]
    fn t(&self) -> f64 {
        self.backend.t()
    }

    /// Whether this backend is torque-driven (dynamic or rapier).
    #[getter]
    fn dynamic(&self) -> bool {
        self.dynamic
    }

    /// One step with the commanded q̈. Raises ValueError when the simulation fails.
    fn step(&mut self, qdd: Vector<'_>) -> PyResult<()> {
        let qdd = joint_vector("qdd", &qdd, &self.robot)?;
        self.backend
            .step(&qdd)
            .map_err(|f| PyValueError::new_err(f.to_string()))
    }

    /// The simulated objects (the targets' objects; only the rapier backend simulates them):
    /// a dict name → (position (3,), rotation (3, 3)), base frame.
    fn object_poses<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let d = pyo3::types::PyDict::new(py);
        for (name, p) in self.backend.object_poses() {
            d.set_item(
                name,
                (
                    PyArray1::from_slice(py, p.trans.as_slice()),
                    matrix(py, &p.rot),
                ),
            )?;
        }
        Ok(d)
    }

    /// The grasp command: close the hand (True) or open it. The rapier backend drives its
    /// finger motors; the others leave the fingers to the commanded q̈.
    fn set_grasp(&mut self, closed: bool) {
        self.backend.set_grasp(closed);
    }

    /// The indices of the targets whose objects are held between the fingers and lifted 5 cm
    /// (rapier backend; empty otherwise).
    fn lifted(&self) -> Vec<usize> {
        (0..self.targets)
            .filter(|&i| self.backend.lifted(i))
            .collect()
    }

    /// The contact points now, an (n, 3) array, base frame (empty without physics).
    fn contact_points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let points = self.backend.contact_points();
        let rows: Vec<Vec<f64>> = points.iter().map(|p| p.to_vec()).collect();
        if rows.is_empty() {
            return Ok(PyArray2::zeros(py, [0, 3], false));
        }
        PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
    }
}

/// The shared-autonomy controller of a scene: belief, arbitration and resolve in one step.
#[pyclass(module = "spin_sa")]
struct Controller {
    controller: spin_assist::Controller,
    robot: model::Robot,
}

#[pymethods]
impl Controller {
    /// `method`: B-SPIN, A-SPIN, SC-SPIN, O-SA, PT, PA, ORACLE; `action_space`: "translation"
    /// or "se3"; `true_target` is given to ORACLE only; `likelihood`: "myopic" or "geodesic"
    /// (default: the parameter file's).
    #[new]
    #[pyo3(signature = (scene, method="B-SPIN", action_space="translation", true_target=None, likelihood=None))]
    fn new(
        scene: &Scene,
        method: &str,
        action_space: &str,
        true_target: Option<usize>,
        likelihood: Option<&str>,
    ) -> PyResult<Self> {
        let m = spin_assist::Method::parse(method).map_err(PyValueError::new_err)?;
        let space = match action_space {
            "se3" => spin_rmp::ActionSpace::Se3,
            "translation" => spin_rmp::ActionSpace::Translation,
            other => {
                return Err(PyValueError::new_err(format!(
                    "action_space '{other}': expected 'se3' or 'translation'"
                )))
            }
        };
        let n = scene.scene.targets.len();
        if true_target.is_some_and(|t| t >= n) {
            return Err(PyValueError::new_err(format!(
                "true_target {true_target:?} out of range ({n} targets)"
            )));
        }
        let mut assist = spin_assist::AssistParams::default();
        if let Some(l) = likelihood {
            assist.likelihood = spin_assist::Likelihood::parse(l).map_err(PyValueError::new_err)?;
        }
        Ok(Controller {
            controller: spin_assist::Controller::new(
                &scene.scene,
                m,
                space,
                spin_rmp::RmpParams::default(),
                assist,
            )
            .with_oracle_target(true_target),
            robot: scene.scene.robot.robot.clone(),
        })
    }

    /// Starts an episode at q.
    fn reset(&mut self, q: Vector<'_>) -> PyResult<()> {
        let q = joint_vector("q", &q, &self.robot)?;
        self.controller.reset(&q);
        Ok(())
    }

    /// One control step at time t: q̈ for (q, qd) with the operator's twist [v; ω] (None =
    /// no input), its normalised deflection in [0, 1] and the grasp command (the hand closed).
    #[pyo3(signature = (t, q, qd, twist=None, deflection=0.0, grasp=false))]
    #[allow(clippy::too_many_arguments)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        t: f64,
        q: Vector<'py>,
        qd: Vector<'py>,
        twist: Option<Vector<'py>>,
        deflection: f64,
        grasp: bool,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = joint_vector("q", &q, &self.robot)?;
        let qd = joint_vector("qd", &qd, &self.robot)?;
        finite("t", &[t])?;
        finite("deflection", &[deflection])?;
        let twist = match twist {
            Some(v) => {
                let a: Vec<f64> = v.as_array().iter().copied().collect();
                if a.len() != 6 {
                    return Err(PyValueError::new_err(format!(
                        "twist has length {}, expected 6",
                        a.len()
                    )));
                }
                finite("twist", &a)?;
                Some(nalgebra::Vector6::from_column_slice(&a))
            }
            None => None,
        };
        let obs = spin_assist::Observation {
            t,
            q: &q,
            qd: &qd,
            operator_twist: twist,
            deflection,
            grasp,
        };
        Ok(PyArray1::from_slice(
            py,
            self.controller.step(&obs).as_slice(),
        ))
    }

    /// The belief: (user, goals…) for B-SPIN and A-SPIN, (goals…) for SC-SPIN and O-SA.
    #[getter]
    fn belief<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.controller.belief())
    }

    /// The leaf weights of the last step: (operator weight, goal weights).
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> (f64, Bound<'py, PyArray1<f64>>) {
        let w = self.controller.weights();
        (w.operator, PyArray1::from_slice(py, &w.goals))
    }
}

create_exception!(
    spin_sa,
    LogError,
    PyValueError,
    "An input log that cannot be read: file:line and the reason."
);

/// A session error as Python's exception of its kind: FileNotFoundError for a missing file,
/// OSError for another I/O failure, ValueError for an invalid setting.
fn session_error(e: spin_session::SessionError) -> PyErr {
    match &e {
        spin_session::SessionError::Io { source, .. }
            if source.kind() == std::io::ErrorKind::NotFound =>
        {
            PyFileNotFoundError::new_err(e.to_string())
        }
        spin_session::SessionError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn log_error(e: spin_io::log::LogError) -> PyErr {
    // Told by the file system, not by the message's words.
    if e.line.is_none() && std::fs::symlink_metadata(&e.path).is_err() {
        PyFileNotFoundError::new_err(e.to_string())
    } else {
        LogError::new_err(e.to_string())
    }
}

/// Rows of equal-length arrays as a 2-D numpy array.
fn rows<'py, const N: usize>(py: Python<'py>, r: &[[f64; N]]) -> Bound<'py, PyArray2<f64>> {
    numpy::ndarray::Array2::from_shape_fn((r.len(), N), |(i, j)| r[i][j]).into_pyarray(py)
}

/// Vectors of one length as a 2-D numpy array (0 columns when empty).
fn vec_rows<'py>(py: Python<'py>, r: &[&[f64]]) -> Bound<'py, PyArray2<f64>> {
    let n = r.first().map_or(0, |v| v.len());
    numpy::ndarray::Array2::from_shape_fn((r.len(), n), |(i, j)| r[i][j]).into_pyarray(py)
}

/// Reads an input log (.csv or .jsonl): returns a dict with `metadata` (dict of str), `t`
/// (n), `axes` (n × 6, device axes in [−1, 1]), `buttons` (n, int) and, when the log records
/// state, `q` and `belief` (n × dof, n × hypotheses). `lenient` skips malformed lines (their
/// count is `skipped`); `raw_scale` divides raw counts. Raises spin_sa.LogError (file:line) or
/// FileNotFoundError.
#[pyfunction]
#[pyo3(signature = (path, lenient=false, raw_scale=None))]
fn read_log<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
    lenient: bool,
    raw_scale: Option<f64>,
) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    let (log, skipped) =
        spin_io::log::read(&path, spin_io::log::ReadOptions { lenient, raw_scale })
            .map_err(log_error)?;
    let d = pyo3::types::PyDict::new(py);
    d.set_item("metadata", log.metadata.clone())?;
    let t: Vec<f64> = log.samples.iter().map(|s| s.t).collect();
    d.set_item("t", PyArray1::from_vec(py, t))?;
    let axes: Vec<[f64; 6]> = log.samples.iter().map(|s| s.axes).collect();
    d.set_item("axes", rows(py, &axes))?;
    let buttons: Vec<u32> = log.samples.iter().map(|s| s.buttons).collect();
    d.set_item("buttons", PyArray1::from_vec(py, buttons))?;
    if !log.states.is_empty() {
        let q: Vec<&[f64]> = log.states.iter().map(|s| s.q.as_slice()).collect();
        let b: Vec<&[f64]> = log.states.iter().map(|s| s.belief.as_slice()).collect();
        d.set_item("q", vec_rows(py, &q))?;
        d.set_item("belief", vec_rows(py, &b))?;
    }
    d.set_item("skipped", skipped.len())?;
    Ok(d)
}

/// Parses one SpaceMouse HID input report (bytes, report id first): returns a dict with
/// `kind` ("translation", "rotation", "motion" or "buttons") and `counts` (3 or 6 ints) or
/// `buttons` (bit field). Raises ValueError for an empty, short or non-motion report.
#[pyfunction]
fn parse_hid_report<'py>(
    py: Python<'py>,
    report: &[u8],
) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    use spin_io::hid::Report;
    let r = spin_io::hid::parse_report(report).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let d = pyo3::types::PyDict::new(py);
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

/// Replays an input log through a method at the log's own timing (as `spin-sa replay`).
///
/// The session is built as `spin-sa replay` builds it. `scene` is a scene file (default:
/// the file the log names); `method`, `backend` ("kinematic", "dynamic" or "rapier"),
/// `action_space` and `mapping` (a preset name) default to what the log recorded, else
/// B-SPIN's defaults; `params` is a parameter file (default: the bundled one). Returns `(metrics, trace)`: `metrics` a dict
/// (outcome, cause, tct, ts, sparc, al_linear, al_angular, oe, min_clearance, duration,
/// verification), `trace` a dict of numpy arrays at every input sample: `t` (n), `q` (n × dof),
/// `belief`, `tool` (n × 3), `operator_twist` and `executed_twist` (n × 6).
#[pyfunction]
#[pyo3(signature = (log, scene=None, method=None, backend=None, action_space=None, mapping=None, params=None))]
#[allow(clippy::too_many_arguments)]
fn replay<'py>(
    py: Python<'py>,
    log: std::path::PathBuf,
    scene: Option<std::path::PathBuf>,
    method: Option<String>,
    backend: Option<String>,
    action_space: Option<String>,
    mapping: Option<String>,
    params: Option<std::path::PathBuf>,
) -> PyResult<(
    Bound<'py, pyo3::types::PyDict>,
    Bound<'py, pyo3::types::PyDict>,
)> {
    let (input, _) =
        spin_io::log::read(&log, spin_io::log::ReadOptions::default()).map_err(log_error)?;
    spin_session::episode::check_duration(
        &format!("{}: the log's time span", log.display()),
        input.duration().max(1e-3),
    )
    .map_err(PyValueError::new_err)?;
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
    let method = method
        .or_else(|| input.metadata.get("method").cloned())
        .unwrap_or_else(|| "B-SPIN".to_string());
    let method = spin_assist::Method::parse(&method).map_err(PyValueError::new_err)?;
    let mapping =
        spin_io::mapping::preset(&resolved.mapping).map_err(|e| PyValueError::new_err(e.0))?;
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
    let m = &r.result.metrics;
    let metrics = pyo3::types::PyDict::new(py);
    metrics.set_item("outcome", r.result.outcome.label())?;
    metrics.set_item("cause", r.result.outcome.cause())?;
    metrics.set_item("tct", m.tct)?;
    metrics.set_item("ts", m.ts)?;
    metrics.set_item("sparc", m.sparc)?;
    metrics.set_item("al_linear", m.alignment_linear)?;
    metrics.set_item("al_angular", m.alignment_angular)?;
    metrics.set_item("oe", m.effort)?;
    metrics.set_item("min_clearance", m.min_clearance)?;
    metrics.set_item("duration", r.result.duration)?;
    metrics.set_item(
        "verification",
        match &r.verification {
            spin_session::input::Verification::NoState => "no recorded state".to_string(),
            spin_session::input::Verification::Identical { states } => {
                format!("identical ({states} states)")
            }
            spin_session::input::Verification::Differs { index, .. } => {
                format!("differs from sample {index}")
            }
        },
    )?;
    let tr = r
        .trace()
        .ok_or_else(|| PyRuntimeError::new_err("the replay kept no trace"))?;
    let trace = pyo3::types::PyDict::new(py);
    let t: Vec<f64> = tr.samples.iter().map(|s| s.t).collect();
    trace.set_item("t", PyArray1::from_vec(py, t))?;
    let q: Vec<&[f64]> = tr.states.iter().map(|s| s.q.as_slice()).collect();
    let b: Vec<&[f64]> = tr.states.iter().map(|s| s.belief.as_slice()).collect();
    trace.set_item("q", vec_rows(py, &q))?;
    trace.set_item("belief", vec_rows(py, &b))?;
    trace.set_item("tool", rows(py, &tr.tool))?;
    trace.set_item("operator_twist", rows(py, &tr.operator_twist))?;
    trace.set_item("executed_twist", rows(py, &tr.executed_twist))?;
    Ok((metrics, trace))
}

/// SPIN's Python API.
#[pymodule]
fn spin_sa(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Robot>()?;
    m.add_class::<Scene>()?;
    m.add_class::<Policy>()?;
    m.add_class::<Sim>()?;
    m.add_class::<Controller>()?;
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add("UrdfError", m.py().get_type::<UrdfError>())?;
    m.add("LogError", m.py().get_type::<LogError>())?;
    m.add_function(wrap_pyfunction!(read_log, m)?)?;
    m.add_function(wrap_pyfunction!(parse_hid_report, m)?)?;
    m.add_function(wrap_pyfunction!(replay, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
