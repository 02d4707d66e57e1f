//! The `Controller` class: a scene's shared-autonomy controller (belief, arbitration and
//! resolve in one step) for any of the methods, stepped with the operator's input.

use crate::convert::{
    finite, joint_vector, parse_action_space, parse_method, target_in_range, twist_vector, Vector,
};
use crate::scene::Scene;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use spin_model as model;

/// The shared-autonomy controller of a scene: belief, arbitration and resolve in one step.
#[pyclass(module = "spin_sa")]
pub(crate) struct Controller {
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
        let m = parse_method(method)?;
        let space = parse_action_space(action_space)?;
        target_in_range("true_target", true_target, scene.scene.targets.len())?;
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
        let twist = twist_vector(twist, "")?;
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
