//! The `Policy` class: a scene's RMPflow motion policy, stepped from Python with explicit
//! operator twist, leaf weights and action space, and its per-step report.

use crate::convert::{
    finite, joint_vector, matrix, parse_action_space, positive_dt, target_in_range, twist_vector,
    Vector,
};
use crate::scene::{absolute, Scene};
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// One goal leaf weight per target (`n_goals`), all finite; all 0 when not given.
fn goal_weight_vector(weights: Option<Vector<'_>>, n_goals: usize) -> PyResult<Vec<f64>> {
    let Some(g) = weights else {
        return Ok(vec![0.0; n_goals]);
    };
    let v: Vec<f64> = g.as_array().iter().copied().collect();
    if v.len() != n_goals {
        return Err(PyValueError::new_err(format!(
            "goal_weights has length {} but the scene has {n_goals} targets",
            v.len()
        )));
    }
    finite("goal_weights", &v)?;
    Ok(v)
}

/// The operator leaf weight: finite and ≥ 0.
fn check_operator_weight(w: f64) -> PyResult<f64> {
    if !(w.is_finite() && w >= 0.0) {
        return Err(PyValueError::new_err(format!(
            "operator_weight must be ≥ 0, got {w}"
        )));
    }
    Ok(w)
}

/// The motion policy of a scene (RMPflow leaves resolved into one q̈).
///
/// Pickling carries its construction — the scene (pickled as a scene is) and the parameter
/// file's absolute path (read again on unpickling) — and not what steps since the last
/// `reset()` left: the operator's reference pose, the held tool orientation and the last
/// step's `report` and `tcp_pose`. The copy is the policy just after `reset()`: it gives the
/// same q̈ as the original does after `reset()` on the same inputs.
#[pyclass(module = "spin_sa")]
pub(crate) struct Policy {
    policy: spin_rmp::Policy,
    data: spin_rmp::PolicyData,
    /// What it was built from (what pickling carries): the scene and the parameter file,
    /// absolute.
    scene: Py<Scene>,
    params: Option<std::path::PathBuf>,
}

#[pymethods]
impl Policy {
    /// The policy for `scene`, with the parameters of `params` (a TOML file like
    /// params/spin.toml; default: the bundled one).
    #[new]
    #[pyo3(signature = (scene, params=None))]
    fn new(scene: &Bound<'_, Scene>, params: Option<std::path::PathBuf>) -> PyResult<Self> {
        // The one parameter-file loader (the CLI's): every section checked.
        let p = spin_session::Params::load(params.as_deref())
            .map_err(crate::errors::session_error)?
            .rmp;
        let policy = spin_rmp::Policy::new(&scene.get().scene, p);
        let data = spin_rmp::PolicyData::new(&policy);
        Ok(Policy {
            policy,
            data,
            scene: scene.clone().unbind(),
            params: params.as_deref().map(absolute),
        })
    }

    /// Pickles as `Policy(scene, params)`: the state of the episode is not carried.
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> (
        Bound<'py, pyo3::types::PyType>,
        (Py<Scene>, Option<&std::path::PathBuf>),
    ) {
        (
            py.get_type::<Policy>(),
            (self.scene.clone_ref(py), self.params.as_ref()),
        )
    }

    /// One step: q̈ for (q, qd) with the operator twist [v; ω] (base frame, None = no input),
    /// the operator leaf weight, one weight per goal (default all 0), the action space
    /// ("se3" or "translation"), the target whose object the gripper may approach, the
    /// time since the last step (also the period q̈ is held for, over which each arm joint's
    /// q̈ is clamped to keep it within its velocity limit: pass the simulator's), and the
    /// grasp command (the hand closing).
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
        let twist = twist_vector(twist, " ([vx, vy, vz, wx, wy, wz])")?;
        let goals = goal_weight_vector(goal_weights, n_goals)?;
        let space = parse_action_space(action_space)?;
        target_in_range("active_target", active_target, n_goals)?;
        positive_dt(dt)?;
        let weights = spin_rmp::LeafWeights {
            operator: check_operator_weight(operator_weight)?,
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

    /// What the last step found: regulariser, clipping to the acceleration bound, clamping to
    /// the joint speed limits (`speed_limited`), clearances, active pairs.
    #[getter]
    fn report(&self) -> std::collections::HashMap<&'static str, f64> {
        let r = &self.data.report;
        [
            ("regularization", r.resolve.regularization),
            ("regularization_grew", f64::from(u8::from(r.resolve.grew))),
            ("clipped", f64::from(u8::from(r.resolve.clipped))),
            (
                "speed_limited",
                f64::from(u8::from(r.resolve.speed_limited)),
            ),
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
