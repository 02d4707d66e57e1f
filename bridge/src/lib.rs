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

mod controller;
mod convert;
mod errors;
mod eval;
mod logs;
mod policy;
mod robot;
mod scene;
mod sim;

use errors::{LogError, SceneError, UrdfError};
use pyo3::prelude::*;

/// SPIN's Python API.
#[pymodule]
fn spin_sa(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<robot::Robot>()?;
    m.add_class::<scene::Scene>()?;
    m.add_class::<policy::Policy>()?;
    m.add_class::<sim::Sim>()?;
    m.add_class::<controller::Controller>()?;
    m.add("SceneError", m.py().get_type::<SceneError>())?;
    m.add("UrdfError", m.py().get_type::<UrdfError>())?;
    m.add("LogError", m.py().get_type::<LogError>())?;
    m.add_function(wrap_pyfunction!(logs::read_log, m)?)?;
    m.add_function(wrap_pyfunction!(logs::parse_hid_report, m)?)?;
    m.add_function(wrap_pyfunction!(logs::replay, m)?)?;
    m.add_function(wrap_pyfunction!(eval::eval_grid, m)?)?;
    m.add_function(wrap_pyfunction!(eval::run_episode, m)?)?;
    m.add_function(wrap_pyfunction!(eval::write_eval, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
