//! The `Scene` class: a validated scene file (robot, obstacles, grasp targets, start) and
//! the collision queries Python tests and tools use on it.

use crate::convert::{joint_vector, matrix, Vector};
use crate::errors::scene_error;
use crate::robot::Robot;
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyType;
use spin_model as model;
use std::path::{Path, PathBuf};

/// (link, obstacle, signed distance, unit normal, witness point) of one sphere–part pair.
type SpherePair = (String, String, f64, [f64; 3], [f64; 3]);

/// `path` made absolute against the working directory now (as is, if there is none), so
/// that a process started elsewhere reads the same file.
pub(crate) fn absolute(path: &Path) -> PathBuf {
    std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf())
}

/// A validated scene: robot, obstacles, grasp targets and start, in the robot base frame.
///
/// Pickling carries the scene file's absolute path: unpickling loads that file again
/// (`Scene.load(path)`), so the receiving process must see the same scene and robot files at
/// the same place. A scene is never changed after loading: nothing else is to carry.
#[pyclass(module = "spin_sa", frozen)]
pub(crate) struct Scene {
    pub(crate) scene: spin_scene::Scene,
    /// The file it was loaded from, absolute (what pickling carries).
    path: PathBuf,
}

#[pymethods]
impl Scene {
    /// Loads and validates a scene file. Raises FileNotFoundError or spin_sa.SceneError
    /// (file:line:column and the reason).
    // A class method, not a static one: `Scene.load` then pickles as an attribute of the
    // class, the callable `__reduce__` names.
    #[classmethod]
    fn load(_cls: &Bound<'_, PyType>, path: PathBuf) -> PyResult<Self> {
        spin_scene::Scene::load(&path)
            .map(|scene| Scene {
                scene,
                path: absolute(&path),
            })
            .map_err(scene_error)
    }

    /// Pickles as `Scene.load(absolute path)`.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (&PathBuf,))> {
        Ok((py.get_type::<Scene>().getattr("load")?, (&self.path,)))
    }

    /// Scene name.
    #[getter]
    fn name(&self) -> &str {
        &self.scene.name
    }

    /// The scene's robot as a spin_sa.Robot (its own copy, with its own workspace).
    #[getter]
    fn robot(slf: &Bound<'_, Self>) -> Robot {
        Robot::of_scene(slf)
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
