//! The `Sim` class: a simulation backend (kinematic, dynamic or rapier) for a scene's robot,
//! built by the same factory as the `spin-sa` command line, stepped with commanded q̈.

use crate::convert::{joint_vector, matrix, positive_dt, Vector};
use crate::scene::Scene;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyType};
use spin_model as model;
use spin_sim::{Backend, BackendKind, JointState};

/// A simulation backend for a scene's robot, the one `spin-sa` builds for the same name:
/// "kinematic" (integrates q̈), "dynamic" (computed torque from the model on a plant 5 %
/// heavier than it, with viscous joint friction at 0.2/s and Coulomb friction of 0.05 rad/s²,
/// each times the joint's inertia — as `spin-sa replay --backend dynamic`) or
/// "rapier" (computed torque on the arm as a rapier3d multibody among the scene's
/// colliders). `inertia_scale`, `viscous_rate` (1/s) and `coulomb_accel` (rad/s²) replace the
/// dynamic plant's mismatch (1.0, 0.0, 0.0: a perfect plant); they are an error with another
/// backend.
///
/// Pickling carries the construction arguments (the scene, pickled as a scene is, backend,
/// dt and mismatch), the grasp command and the state: a kinematic or dynamic sim's state is
/// q, q̇ and t, and the copy steps on exactly as the original does. A rapier sim's state is
/// more than that (its objects' bodies, the contacts, the hand's motors) and cannot be
/// carried: it pickles before its first step only, and raises TypeError after.
#[pyclass(module = "spin_sa")]
pub(crate) struct Sim {
    backend: Box<dyn Backend + Send + Sync>,
    dynamic: bool,
    robot: model::Robot,
    /// Number of the scene's targets.
    targets: usize,
    /// What it was built from (what pickling carries).
    config: Config,
    /// The last grasp command.
    grasp: bool,
}

/// A sim's construction arguments.
struct Config {
    scene: Py<Scene>,
    backend: String,
    dt: f64,
    inertia_scale: Option<f64>,
    viscous_rate: Option<f64>,
    coulomb_accel: Option<f64>,
    kind: BackendKind,
}

/// Two states equal bit for bit (NaN included).
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// Item `key` of a pickled sim's state, else TypeError.
fn state_item<'py>(state: &Bound<'py, PyDict>, key: &str) -> PyResult<Bound<'py, PyAny>> {
    state
        .get_item(key)?
        .ok_or_else(|| PyTypeError::new_err(format!("Sim state has no '{key}'")))
}

impl Sim {
    /// A new backend of the configuration, at the scene's start.
    fn build(config: &Config) -> Box<dyn Backend + Send + Sync> {
        config.kind.build(&config.scene.get().scene, config.dt)
    }

    /// The grasp command.
    fn command_grasp(&mut self, closed: bool) {
        self.grasp = closed;
        self.backend.set_grasp(closed);
    }
}

#[pymethods]
impl Sim {
    #[new]
    #[pyo3(signature = (scene, backend="dynamic", dt=1e-3, inertia_scale=None, viscous_rate=None, coulomb_accel=None))]
    fn new(
        scene: &Bound<'_, Scene>,
        backend: &str,
        dt: f64,
        inertia_scale: Option<f64>,
        viscous_rate: Option<f64>,
        coulomb_accel: Option<f64>,
    ) -> PyResult<Self> {
        positive_dt(dt)?;
        let s = &scene.get().scene;
        let kind = BackendKind::parse(backend).map_err(crate::errors::name_error)?;
        let kind = match (kind, inertia_scale.or(viscous_rate).or(coulomb_accel)) {
            (BackendKind::Dynamic(m), Some(_)) => BackendKind::Dynamic(spin_sim::Mismatch {
                inertia_scale: inertia_scale.unwrap_or(m.inertia_scale),
                viscous_rate: viscous_rate.unwrap_or(m.viscous_rate),
                coulomb_accel: coulomb_accel.unwrap_or(m.coulomb_accel),
            }),
            (_, Some(_)) => {
                return Err(PyValueError::new_err(format!(
                    "inertia_scale, viscous_rate and coulomb_accel set the dynamic plant; backend '{backend}' has none"
                )))
            }
            (k, None) => k,
        };
        let config = Config {
            scene: scene.clone().unbind(),
            backend: backend.to_owned(),
            dt,
            inertia_scale,
            viscous_rate,
            coulomb_accel,
            kind,
        };
        let kinematic = kind == BackendKind::Kinematic;
        Ok(Sim {
            backend: Sim::build(&config),
            dynamic: !kinematic,
            robot: s.robot.robot.clone(),
            targets: s.targets.len(),
            config,
            grasp: false,
        })
    }

    /// Pickles as `Sim(scene, backend, dt, inertia_scale, viscous_rate, coulomb_accel)` with a state
    /// dict: q, qd, t, grasp. A rapier sim that has stepped raises TypeError.
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        Bound<'py, PyType>,
        (Py<Scene>, &str, f64, Option<f64>, Option<f64>, Option<f64>),
        Bound<'py, PyDict>,
    )> {
        let c = &self.config;
        if c.kind == BackendKind::Rapier && self.backend.t() > 0.0 {
            return Err(PyTypeError::new_err(
                "a rapier Sim pickles before its first step only: its objects' bodies, \
                 contacts and the hand's motors are not carried",
            ));
        }
        let state = PyDict::new(py);
        state.set_item("q", PyArray1::from_slice(py, self.backend.q()))?;
        state.set_item("qd", PyArray1::from_slice(py, self.backend.qd()))?;
        state.set_item("t", self.backend.t())?;
        state.set_item("grasp", self.grasp)?;
        Ok((
            py.get_type::<Sim>(),
            (
                c.scene.clone_ref(py),
                c.backend.as_str(),
                c.dt,
                c.inertia_scale,
                c.viscous_rate,
                c.coulomb_accel,
            ),
            state,
        ))
    }

    /// Unpickling: a new backend of the configuration, put in the pickled state, with the
    /// pickled grasp command.
    fn __setstate__(&mut self, state: &Bound<'_, PyDict>) -> PyResult<()> {
        let q: Vec<f64> = state_item(state, "q")?.extract()?;
        let qd: Vec<f64> = state_item(state, "qd")?.extract()?;
        let t: f64 = state_item(state, "t")?.extract()?;
        let grasp: bool = state_item(state, "grasp")?.extract()?;
        self.backend = Sim::build(&self.config);
        let b = &self.backend;
        let at_start = same_bits(b.q(), &q) && same_bits(b.qd(), &qd) && b.t() == t;
        if !at_start {
            self.backend
                .restore(&JointState { q, qd, t })
                .map_err(|e| PyValueError::new_err(format!("Sim state: {e}")))?;
        }
        self.command_grasp(grasp);
        Ok(())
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
        self.command_grasp(closed);
    }

    /// The last grasp command (`set_grasp`); False at the start.
    #[getter]
    fn grasp(&self) -> bool {
        self.grasp
    }

    /// The indices of the targets whose objects are held between the fingers and lifted 5 cm
    /// (rapier backend; empty otherwise).
    fn lifted(&self) -> Vec<usize> {
        (0..self.targets)
            .filter(|&i| spin_session::judge::lifted(self.backend.as_ref(), i))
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
