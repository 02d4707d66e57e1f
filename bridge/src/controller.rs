//! The `Controller` class: a scene's shared-autonomy controller (belief, arbitration and
//! resolve in one step) for any of the methods, stepped with the operator's input.

use crate::convert::{
    finite, joint_vector, parse_action_space, parse_method, target_in_range, twist_vector, Vector,
};
use crate::scene::Scene;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyType;
use spin_model as model;

/// The shared-autonomy controller of a scene: belief, arbitration and resolve in one step.
///
/// Pickling carries its configuration — the scene (pickled as a scene is), method, action
/// space, true target and likelihood — and the q of its last `reset(q)`: the copy is reset
/// there again, so it is the original as it was just after that reset (a controller never
/// reset is copied as new). What the steps since the reset changed is not carried: the belief,
/// the leaf weights, the operator's hold, the goal attractors, the filtered tracking deficit
/// and the grasp in progress. Call `reset(q)` on the copy to start an episode; from there it
/// gives the same q̈ as the original after the same `reset(q)` on the same inputs.
#[pyclass(module = "spin_sa")]
pub(crate) struct Controller {
    controller: spin_assist::Controller,
    robot: model::Robot,
    /// What it was built from (what pickling carries).
    config: Config,
    /// The q of the last reset, if any.
    reset_q: Option<Vec<f64>>,
}

/// A controller's construction arguments, by their names.
struct Config {
    scene: Py<Scene>,
    method: &'static str,
    action_space: &'static str,
    true_target: Option<usize>,
    likelihood: Option<&'static str>,
}

#[pymethods]
impl Controller {
    /// `method`: B-SPIN, A-SPIN, SC-SPIN, O-SA, PT, PA, ORACLE, E-SPIN; `action_space`: "translation"
    /// or "se3"; `true_target` is given to ORACLE only; `likelihood`: "myopic" or "geodesic"
    /// (default: the parameter file's).
    #[new]
    #[pyo3(signature = (scene, method="B-SPIN", action_space="translation", true_target=None, likelihood=None))]
    fn new(
        scene: &Bound<'_, Scene>,
        method: &str,
        action_space: &str,
        true_target: Option<usize>,
        likelihood: Option<&str>,
    ) -> PyResult<Self> {
        let s = &scene.get().scene;
        let m = parse_method(method)?;
        let space = parse_action_space(action_space)?;
        target_in_range("true_target", true_target, s.targets.len())?;
        let mut assist = spin_assist::AssistParams::default();
        let likelihood = likelihood
            .map(|l| spin_assist::Likelihood::parse(l).map_err(crate::errors::name_error))
            .transpose()?;
        if let Some(l) = likelihood {
            assist.likelihood = l;
        }
        Ok(Controller {
            controller: spin_assist::Controller::new(
                s,
                m,
                space,
                spin_rmp::RmpParams::default(),
                assist,
            )
            .with_oracle_target(true_target),
            robot: s.robot.robot.clone(),
            config: Config {
                scene: scene.clone().unbind(),
                method: m.name(),
                action_space: space.name(),
                true_target,
                likelihood: likelihood.map(spin_assist::Likelihood::name),
            },
            reset_q: None,
        })
    }

    /// Starts an episode at q.
    fn reset(&mut self, q: Vector<'_>) -> PyResult<()> {
        let q = joint_vector("q", &q, &self.robot)?;
        self.controller.reset(&q);
        self.reset_q = Some(q);
        Ok(())
    }

    /// Pickles as `Controller(scene, method, action_space, true_target, likelihood)` with the
    /// q of the last reset as its state (None, and no state, when never reset).
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> (
        Bound<'py, PyType>,
        (
            Py<Scene>,
            &'static str,
            &'static str,
            Option<usize>,
            Option<&'static str>,
        ),
        Option<Bound<'py, PyArray1<f64>>>,
    ) {
        let c = &self.config;
        (
            py.get_type::<Controller>(),
            (
                c.scene.clone_ref(py),
                c.method,
                c.action_space,
                c.true_target,
                c.likelihood,
            ),
            self.reset_q.as_deref().map(|q| PyArray1::from_slice(py, q)),
        )
    }

    /// Unpickling: resets at the pickled q of the last reset.
    fn __setstate__(&mut self, q: Vector<'_>) -> PyResult<()> {
        self.reset(q)
    }

    /// One control step at time t: q̈ for (q, qd) with the operator's twist [v; ω] (None =
    /// no input), its normalised deflection in [0, 1], the grasp command (the hand closed) and
    /// an explicit selection pressed at this step: "confirm" (the target pointed at) or
    /// "cycle" (the next in the belief's order) — E-SPIN's evidence, ignored by the others.
    #[pyo3(signature = (t, q, qd, twist=None, deflection=0.0, grasp=false, select=None))]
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
        select: Option<&str>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let select = match select {
            None => None,
            Some("confirm") => Some(spin_assist::Selection::Confirm),
            Some("cycle") => Some(spin_assist::Selection::Cycle),
            Some(other) => {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "select = '{other}': expected 'confirm', 'cycle' or None"
                )))
            }
        };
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
            select,
        };
        Ok(PyArray1::from_slice(
            py,
            self.controller.step(&obs).as_slice(),
        ))
    }

    /// The belief: (user, goals…) for B-SPIN, A-SPIN and E-SPIN, (goals…) for SC-SPIN and O-SA.
    #[getter]
    fn belief<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.controller.belief())
    }

    /// The target the operator points at after the last step (what "confirm" selects): the
    /// grasp point nearest in angle to the push, else to the tool's approach axis; None
    /// without targets.
    #[getter]
    fn pointed_target(&self) -> Option<usize> {
        self.controller.pointed_target()
    }

    /// E-SPIN's selection in force: (target, time selected), or None.
    #[getter]
    fn selection(&self) -> Option<(usize, f64)> {
        self.controller.selection()
    }

    /// The leaf weights of the last step: (operator weight, goal weights).
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> (f64, Bound<'py, PyArray1<f64>>) {
        let w = self.controller.weights();
        (w.operator, PyArray1::from_slice(py, &w.goals))
    }
}
