//! The `Sim` class: a simulation backend (kinematic, dynamic or rapier) for a scene's robot,
//! built by the same factory as the `spin-sa` command line, stepped with commanded q̈.

use crate::convert::{joint_vector, matrix, positive_dt, Vector};
use crate::scene::Scene;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use spin_model as model;

/// A simulation backend for a scene's robot, the one `spin-sa` builds for the same name:
/// "kinematic" (integrates q̈), "dynamic" (computed torque from the model on a plant 5 %
/// heavier than it, with viscous 0.05 N·m·s/rad and Coulomb 0.02 N·m joint friction — as
/// `spin-sa replay --backend dynamic`) or "rapier" (computed torque on the arm as a rapier3d
/// multibody among the scene's colliders). `inertia_scale`, `viscous` and `coulomb` replace
/// the dynamic plant's mismatch (1.0, 0.0, 0.0: a perfect plant); they are an error with
/// another backend.
#[pyclass(module = "spin_sa")]
pub(crate) struct Sim {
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
        positive_dt(dt)?;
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
