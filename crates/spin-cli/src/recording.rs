//! Recordings for the Rerun viewer (cargo feature `rerun`): the scene, the robot links from
//! the URDF geometry with their poses over time, the grasp targets coloured and sized by
//! belief, the tool's trace, the operator's and the executed twist as arrows, and time series
//! of the belief, `w_c` and the leaf weights — written to an `.rrd` file, or streamed to a
//! running viewer.
//!
//! Entities: `world/obstacles/<name>`, `world/targets/<name>` (and `…/object`, which moves
//! with the object's body where the backend simulates it), `world/contacts` (the contact
//! points, rapier backend),
//! `world/robot/<link>` (a transform per frame, the link's geometry beneath), `world/tool/trace`,
//! `world/tool/operator_twist`, `world/tool/executed_twist`, `plots/belief/<hypothesis>`,
//! `plots/w_c`, `plots/weights/<leaf>`. Timeline `sim_time` (s). Collision meshes are
//! shown as meshes (`…/geometry/<k>`, a `Mesh3D`).
//!
//! [`write_spheres`] records a robot at home with its collision spheres over its geometry
//! (`world/robot/<link>/spheres`), for `spin-sa robot spheres --rerun`.

use rerun::external::glam::{Quat, Vec3};
use rerun::RecordingStream;
use spin_model::spatial::Se3;
use spin_model::{forward_kinematics, link_pose, Collision, Geometry, Robot, RobotData};
use spin_scene::geometry::{Part, Shape};
use spin_scene::spheres::MeshPaths;
use spin_scene::{RobotModel, Scene};
use spin_session::episode::Trace;
use std::path::Path;

const TIMELINE: &str = "sim_time";

fn vec3(v: &nalgebra::Vector3<f64>) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

fn quat(p: &Se3) -> Quat {
    let q = spin_scene::convert::quaternion(&p.rot);
    Quat::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32)
}

fn err(e: impl std::fmt::Display) -> String {
    format!("rerun: {e}")
}

/// One convex scene part as the matching rerun primitive, in the base frame.
fn log_part(
    rec: &RecordingStream,
    path: &str,
    part: &Part,
    colour: rerun::Color,
) -> Result<(), String> {
    let c = vec3(&part.pose.trans);
    let r = quat(&part.pose);
    match &part.shape {
        Shape::Ball(b) => rec.log_static(
            path,
            &rerun::Ellipsoids3D::from_centers_and_radii([c], [b.radius as f32])
                .with_colors([colour])
                .with_fill_mode(rerun::FillMode::Solid),
        ),
        Shape::Cuboid(b) => rec.log_static(
            path,
            &rerun::Boxes3D::from_centers_and_half_sizes(
                [c],
                [Vec3::new(
                    b.half_extents.x as f32,
                    b.half_extents.y as f32,
                    b.half_extents.z as f32,
                )],
            )
            .with_quaternions([r])
            .with_colors([colour])
            .with_fill_mode(rerun::FillMode::Solid),
        ),
        Shape::Capsule {
            half_length,
            radius,
        } => log_capsule_part(rec, path, part, (*half_length, *radius), colour),
        Shape::Cylinder(cyl) => {
            log_cylinder_part(rec, path, part, (cyl.half_height, cyl.radius), colour)
        }
        Shape::HalfSpace(_) => log_half_space_part(rec, path, part),
        Shape::Convex(hull) => log_convex_part(
            rec,
            path,
            part,
            hull.points().iter().map(|p| [p.x, p.y, p.z]),
            colour,
        ),
    }
    .map_err(err)
}

/// A capsule part (`(half_length, radius)`): rerun's capsule runs from its origin along +z,
/// so it starts at the lower cap centre.
fn log_capsule_part(
    rec: &RecordingStream,
    path: &str,
    part: &Part,
    (half_length, radius): (f64, f64),
    colour: rerun::Color,
) -> rerun::RecordingStreamResult<()> {
    let start = part.pose.trans - part.pose.rot.column(2) * half_length;
    rec.log_static(
        path,
        &rerun::Capsules3D::from_lengths_and_radii([2.0 * half_length as f32], [radius as f32])
            .with_translations([vec3(&start)])
            .with_quaternions([quat(&part.pose)])
            .with_colors([colour]),
    )
}

/// A cylinder part (`(half_height, radius)`): its pose is parry's (axis along its y);
/// rerun's cylinders run along z.
fn log_cylinder_part(
    rec: &RecordingStream,
    path: &str,
    part: &Part,
    (half_height, radius): (f64, f64),
    colour: rerun::Color,
) -> rerun::RecordingStreamResult<()> {
    let along_z = part.pose.compose(&Se3::from_xyz_rpy(
        [0.0; 3],
        [-std::f64::consts::FRAC_PI_2, 0.0, 0.0],
    ));
    rec.log_static(
        path,
        &rerun::Cylinders3D::from_lengths_and_radii([2.0 * half_height as f32], [radius as f32])
            .with_centers([vec3(&part.pose.trans)])
            .with_quaternions([quat(&along_z)])
            .with_colors([colour]),
    )
}

/// A half-space part: a 2 m × 2 m slab 1 mm thick under the plane, translucent grey.
fn log_half_space_part(
    rec: &RecordingStream,
    path: &str,
    part: &Part,
) -> rerun::RecordingStreamResult<()> {
    let n = part.pose.rot * nalgebra::Vector3::z();
    let centre = part.pose.trans - n * 0.0005;
    rec.log_static(
        path,
        &rerun::Boxes3D::from_centers_and_half_sizes(
            [vec3(&centre)],
            [Vec3::new(1.0, 1.0, 0.0005)],
        )
        .with_quaternions([quat(&part.pose)])
        .with_colors([rerun::Color::from_unmultiplied_rgba(200, 200, 200, 120)])
        .with_fill_mode(rerun::FillMode::Solid),
    )
}

/// A convex part: its hull's points (in the part's frame), shown in the base frame.
fn log_convex_part(
    rec: &RecordingStream,
    path: &str,
    part: &Part,
    hull: impl Iterator<Item = [f64; 3]>,
    colour: rerun::Color,
) -> rerun::RecordingStreamResult<()> {
    let points: Vec<Vec3> = hull
        .map(|[x, y, z]| vec3(&part.pose.transform_point(&nalgebra::Vector3::new(x, y, z))))
        .collect();
    rec.log_static(
        path,
        &rerun::Points3D::new(points)
            .with_radii([0.003])
            .with_colors([colour]),
    )
}

/// One collision geometry of a robot link, in the link's frame, at `geometry`; a mesh read
/// through `paths` (a text saying why, if it cannot be read).
fn log_link_geometry(
    rec: &RecordingStream,
    geometry: String,
    c: &Collision,
    paths: &MeshPaths,
) -> Result<(), String> {
    let (p, r) = (vec3(&c.origin.trans), quat(&c.origin));
    let grey = rerun::Color::from_unmultiplied_rgba(210, 210, 215, 255);
    let logged = match &c.geometry {
        Geometry::Box { size } => rec.log_static(
            geometry,
            &rerun::Boxes3D::from_centers_and_half_sizes([p], [vec3(&(size * 0.5))])
                .with_quaternions([r])
                .with_colors([grey])
                .with_fill_mode(rerun::FillMode::Solid),
        ),
        Geometry::Cylinder { radius, length } => rec.log_static(
            geometry,
            &rerun::Cylinders3D::from_lengths_and_radii([*length as f32], [*radius as f32])
                .with_centers([p])
                .with_quaternions([r])
                .with_colors([grey]),
        ),
        Geometry::Capsule { radius, length } => {
            let start = c.origin.trans - c.origin.rot.column(2) * (length / 2.0);
            rec.log_static(
                geometry,
                &rerun::Capsules3D::from_lengths_and_radii([*length as f32], [*radius as f32])
                    .with_translations([vec3(&start)])
                    .with_quaternions([r])
                    .with_colors([grey]),
            )
        }
        Geometry::Sphere { radius } => rec.log_static(
            geometry,
            &rerun::Ellipsoids3D::from_centers_and_radii([p], [*radius as f32])
                .with_colors([grey])
                .with_fill_mode(rerun::FillMode::Solid),
        ),
        Geometry::Mesh { filename, scale } => {
            match spin_scene::spheres::read_mesh(filename, scale, paths) {
                Ok(mesh) => rec.log_static(
                    geometry,
                    &rerun::Mesh3D::new(
                        mesh.points
                            .iter()
                            .map(|p| vec3(&c.origin.transform_point(p))),
                    )
                    .with_triangle_indices(mesh.triangles)
                    .with_albedo_factor(grey.0),
                ),
                Err(why) => rec.log_static(
                    geometry,
                    &rerun::TextDocument::new(format!("mesh {filename} (not loaded: {why})")),
                ),
            }
        }
    };
    logged.map_err(err)
}

/// The obstacles' parts, static.
fn log_obstacles(rec: &RecordingStream, scene: &Scene) -> Result<(), String> {
    for o in &scene.obstacles {
        for (k, part) in o.parts.iter().enumerate() {
            let colour = rerun::Color::from_unmultiplied_rgba(150, 110, 80, 200);
            log_part(
                rec,
                &format!("world/obstacles/{}/{k}", o.name),
                part,
                colour,
            )?;
        }
    }
    Ok(())
}

/// Each object's parts in the frame of its first part (the body the physics moves), under a
/// transform that starts at that frame.
fn log_objects(rec: &RecordingStream, scene: &Scene) -> Result<(), String> {
    for t in &scene.targets {
        let Some(frame) = t.object.first().map(|p| p.pose) else {
            continue;
        };
        // At t = 0 on the timeline, not static: static data would hide the poses the
        // frames log later.
        let entity = format!("world/targets/{}/object", t.name);
        rec.set_duration_secs(TIMELINE, 0.0);
        rec.log(
            entity.as_str(),
            &rerun::Transform3D::from_translation_rotation(vec3(&frame.trans), quat(&frame)),
        )
        .map_err(err)?;
        for (k, part) in t.object.iter().enumerate() {
            let colour = rerun::Color::from_unmultiplied_rgba(90, 140, 220, 160);
            let local = Part {
                pose: frame.inverse().compose(&part.pose),
                ..part.clone()
            };
            log_part(rec, &format!("{entity}/{k}"), &local, colour)?;
        }
    }
    Ok(())
}

/// The robot's links that have collision geometry or spheres, their geometry static beneath
/// `world/robot/<link>`; returns each as (link index, entity path).
fn log_robot(rec: &RecordingStream, model: &RobotModel) -> Result<Vec<(usize, String)>, String> {
    let mut links = Vec::new();
    for (i, link) in model.robot.links().iter().enumerate() {
        if link.collisions.is_empty() && !model.spheres.iter().any(|s| s.link == i) {
            continue;
        }
        let path = format!("world/robot/{}", link.name);
        for (k, c) in link.collisions.iter().enumerate() {
            log_link_geometry(rec, format!("{path}/geometry/{k}"), c, &model.mesh_paths)?;
        }
        links.push((i, path));
    }
    Ok(links)
}

/// The links' poses (`links`: index and entity path) at configuration `q`.
fn log_link_poses(
    rec: &RecordingStream,
    robot: &Robot,
    data: &mut RobotData,
    links: &[(usize, String)],
    q: &[f64],
) -> Result<(), String> {
    forward_kinematics(robot, data, q);
    for (i, path) in links {
        let p = link_pose(robot, data, *i);
        rec.log(
            path.as_str(),
            &rerun::Transform3D::from_translation_rotation(vec3(&p.trans), quat(&p)),
        )
        .map_err(err)?;
    }
    Ok(())
}

/// A recording of `model` at home: its collision geometry (meshes as meshes) and its
/// collision spheres over it, translucent red, at `world/robot/<link>/spheres`.
pub fn write_spheres(path: &Path, model: &RobotModel) -> Result<(), String> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let rec = rerun::RecordingStreamBuilder::new("spin-sa")
        .save(path)
        .map_err(err)?;
    rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())
        .map_err(err)?;
    let links = log_robot(&rec, model)?;
    let mut data = RobotData::new(&model.robot);
    log_link_poses(&rec, &model.robot, &mut data, &links, &model.home)?;
    let red = rerun::Color::from_unmultiplied_rgba(230, 60, 50, 90);
    for (i, path) in &links {
        let own: Vec<_> = model.spheres.iter().filter(|s| s.link == *i).collect();
        if own.is_empty() {
            continue;
        }
        rec.log_static(
            format!("{path}/spheres"),
            &rerun::Ellipsoids3D::from_centers_and_radii(
                own.iter().map(|s| vec3(&s.center)),
                own.iter().map(|s| s.radius as f32),
            )
            .with_colors([red])
            .with_fill_mode(rerun::FillMode::Solid),
        )
        .map_err(err)?;
    }
    rec.flush_blocking().map_err(err)
}

/// A recording of one scene.
pub struct Recorder {
    rec: RecordingStream,
    data: RobotData,
    /// The tool Jacobian's buffer, for the singularity plots.
    jacobian: nalgebra::Matrix6xX<f64>,
    links: Vec<(usize, String)>,
    hypotheses: Vec<String>,
    trace: Vec<Vec3>,
    last_trace: f64,
}

impl Recorder {
    /// A recording written to `path` (.rrd).
    pub fn to_file(
        path: &Path,
        scene: &Scene,
        hypotheses: Vec<String>,
    ) -> Result<Recorder, String> {
        let rec = rerun::RecordingStreamBuilder::new("spin-sa")
            .save(path)
            .map_err(err)?;
        Recorder::new(rec, scene, hypotheses)
    }

    /// A recording streamed to a running viewer (gRPC on the default address).
    pub fn to_viewer(scene: &Scene, hypotheses: Vec<String>) -> Result<Recorder, String> {
        let rec = rerun::RecordingStreamBuilder::new("spin-sa")
            .connect_grpc()
            .map_err(err)?;
        Recorder::new(rec, scene, hypotheses)
    }

    /// The recording's static part: the coordinates, the obstacles, the objects at their
    /// start, the robot's geometry.
    fn new(
        rec: RecordingStream,
        scene: &Scene,
        hypotheses: Vec<String>,
    ) -> Result<Recorder, String> {
        rec.log_static("world", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())
            .map_err(err)?;
        log_obstacles(&rec, scene)?;
        log_objects(&rec, scene)?;
        let robot = &scene.robot.robot;
        let links = log_robot(&rec, &scene.robot)?;
        Ok(Recorder {
            rec,
            data: RobotData::new(robot),
            jacobian: nalgebra::Matrix6xX::zeros(robot.dof()),
            links,
            hypotheses,
            trace: Vec::new(),
            last_trace: f64::NEG_INFINITY,
        })
    }

    /// One frame at sample `k` of `trace` (time `t`): the robot, the objects that move and
    /// the contact points, the belief, the leaf weights (operator first, then one per goal),
    /// the tool and the two twists, the arm's manipulability and condition number, and the
    /// target pointed at and E-SPIN's confirmed one (in the targets' labels).
    pub fn frame(&mut self, scene: &Scene, trace: &Trace, k: usize) -> Result<(), String> {
        let t = trace.samples[k].t;
        let belief = &trace.states[k].belief;
        self.rec.set_duration_secs(TIMELINE, t);
        self.log_moving(trace, k)?;
        self.log_links(scene, &trace.states[k].q)?;
        self.log_singularity(scene)?;
        // Targets sized and coloured by their belief (the "user" hypothesis, if any, first).
        let offset = belief.len().saturating_sub(scene.targets.len());
        let selections = trace.selections.get(k).copied().unwrap_or_default();
        self.log_targets(scene, belief, offset, selections)?;
        self.log_tool(trace, k, t)?;
        self.log_plots(scene, belief, offset, &trace.states[k].weights)
    }

    /// The objects that move at sample `k` and, when any does, the contact points.
    fn log_moving(&self, trace: &Trace, k: usize) -> Result<(), String> {
        let rec = &self.rec;
        for (name, pose) in trace.objects.get(k).into_iter().flatten() {
            rec.log(
                format!("world/targets/{name}/object"),
                &rerun::Transform3D::from_translation_rotation(vec3(&pose.trans), quat(pose)),
            )
            .map_err(err)?;
        }
        let moving = trace.objects.get(k).is_some_and(|o| !o.is_empty());
        if let Some(points) = trace.contacts.get(k).filter(|_| moving) {
            rec.log(
                "world/contacts",
                &rerun::Points3D::new(
                    points
                        .iter()
                        .map(|p| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32)),
                )
                .with_radii([0.004])
                .with_colors([rerun::Color::from_rgb(220, 30, 30)]),
            )
            .map_err(err)?;
        }
        Ok(())
    }

    /// The links' poses at configuration `q`.
    fn log_links(&mut self, scene: &Scene, q: &[f64]) -> Result<(), String> {
        let robot = &scene.robot.robot;
        log_link_poses(&self.rec, robot, &mut self.data, &self.links, q)
    }

    /// The manipulability and condition number of the tool Jacobian at the links' last
    /// poses ([`spin_model::singularity`]).
    fn log_singularity(&mut self, scene: &Scene) -> Result<(), String> {
        let robot = &scene.robot.robot;
        let origin = nalgebra::Vector3::zeros();
        spin_model::point_jacobian(
            robot,
            &self.data,
            scene.robot.tcp,
            &origin,
            &mut self.jacobian,
        );
        let s = spin_model::singularity(&self.jacobian);
        self.rec
            .log(
                "plots/manipulability",
                &rerun::Scalars::single(s.manipulability),
            )
            .map_err(err)?;
        self.rec
            .log(
                "plots/condition",
                &rerun::Scalars::single(s.condition.min(1e6)),
            )
            .map_err(err)
    }

    /// The targets sized and coloured by their belief (`belief[k + offset]` for target k),
    /// labelled "pointed at" and "confirmed" as `selections` (pointed, confirmed) says.
    fn log_targets(
        &self,
        scene: &Scene,
        belief: &[f64],
        offset: usize,
        (pointed, confirmed): (Option<usize>, Option<(usize, f64)>),
    ) -> Result<(), String> {
        for (k, target) in scene.targets.iter().enumerate() {
            let b = belief.get(k + offset).copied().unwrap_or(0.0) as f32;
            let shade = (255.0 * b) as u8;
            self.rec
                .log(
                    format!("world/targets/{}", target.name),
                    &rerun::Points3D::new([vec3(&target.pose.trans)])
                        .with_radii([0.01 + 0.04 * b])
                        .with_colors([rerun::Color::from_rgb(255 - shade, 160 + shade / 3, 60)])
                        .with_labels([format!(
                            "{} {b:.2}{}{}",
                            target.name,
                            if pointed == Some(k) {
                                " · pointed at"
                            } else {
                                ""
                            },
                            if confirmed.is_some_and(|c| c.0 == k) {
                                " · confirmed"
                            } else {
                                ""
                            }
                        )]),
                )
                .map_err(err)?;
        }
        Ok(())
    }

    /// The tool's trace (redrawn every 0.1 s) and the operator's and executed twists as
    /// arrows from the tool.
    fn log_tool(&mut self, trace: &Trace, k: usize, t: f64) -> Result<(), String> {
        let (tool, operator_twist, executed_twist) = (
            &trace.tool[k],
            &trace.states[k].twist[..],
            &trace.executed_twist[k][..],
        );
        let rec = &self.rec;
        let at = Vec3::new(tool[0] as f32, tool[1] as f32, tool[2] as f32);
        self.trace.push(at);
        if t - self.last_trace >= 0.1 {
            self.last_trace = t;
            rec.log(
                "world/tool/trace",
                &rerun::LineStrips3D::new([self.trace.clone()])
                    .with_colors([rerun::Color::from_rgb(40, 90, 220)]),
            )
            .map_err(err)?;
        }
        for (path, w, colour) in [
            (
                "world/tool/operator_twist",
                operator_twist,
                rerun::Color::from_rgb(230, 120, 20),
            ),
            (
                "world/tool/executed_twist",
                executed_twist,
                rerun::Color::from_rgb(30, 160, 60),
            ),
        ] {
            // Linear velocity as an arrow of the distance covered in 1 s.
            rec.log(
                path,
                &rerun::Arrows3D::from_vectors([Vec3::new(w[0] as f32, w[1] as f32, w[2] as f32)])
                    .with_origins([at])
                    .with_colors([colour]),
            )
            .map_err(err)?;
        }
        Ok(())
    }

    /// The time series: the belief per hypothesis, `w_c` (when the user is modelled, at
    /// `offset` > 0), and the leaf weights (operator first, then one per goal).
    fn log_plots(
        &self,
        scene: &Scene,
        belief: &[f64],
        offset: usize,
        weights: &[f64],
    ) -> Result<(), String> {
        let rec = &self.rec;
        for (name, b) in self.hypotheses.iter().zip(belief) {
            rec.log(format!("plots/belief/{name}"), &rerun::Scalars::single(*b))
                .map_err(err)?;
        }
        if let (Some(first), true) = (belief.first(), offset > 0) {
            rec.log("plots/w_c", &rerun::Scalars::single(*first))
                .map_err(err)?;
        }
        if let Some((op, goals)) = weights.split_first() {
            rec.log("plots/weights/operator", &rerun::Scalars::single(*op))
                .map_err(err)?;
            for (target, w) in scene.targets.iter().zip(goals) {
                rec.log(
                    format!("plots/weights/{}", target.name),
                    &rerun::Scalars::single(*w),
                )
                .map_err(err)?;
            }
        }
        Ok(())
    }

    /// Flushes everything to the sink.
    pub fn finish(self) -> Result<(), String> {
        self.rec.flush_blocking().map_err(err)
    }
}

/// Writes the recording of an episode's `trace` in `scene` to `path`.
pub fn write_trace(
    path: &Path,
    scene: &Scene,
    trace: &Trace,
    hypotheses: Vec<String>,
) -> Result<(), String> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    let mut r = Recorder::to_file(path, scene, hypotheses)?;
    for k in 0..trace.samples.len() {
        r.frame(scene, trace, k)?;
    }
    r.finish()
}
