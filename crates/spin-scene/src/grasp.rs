//! The geometric grasp test every backend shares: the open hand in a pose from which closing
//! it grasps the object.
//!
//! With `X_l = T_tcp(home)⁻¹ T_l(home)` the pose of gripper link `l` relative to the tool at
//! the robot's home posture (hand open), and `G` a grasp pose of the target, the test holds at
//! a tool pose `T` when
//!
//! - **along the axis:** the tool's approach axis is within `angle` of the grasp's
//!   (`arccos(z_Tᵀ z_G) ≤ angle`; in `se3`, the whole rotation `‖log(R_G R_Tᵀ)‖ ≤ angle`, for
//!   either grasp of a symmetric target);
//! - **straddling:** with `e = R_Gᵀ(p_T − p_G)`, the lateral error `‖(e_x, e_y)‖ ≤ c` and the
//!   depth error `|e_z| ≤ depth`, where `c` is the **clearance of the open hand beside the
//!   object**: the smallest distance between the object's parts and the gripper links'
//!   collision geometry (URDF primitives, and the convex pieces of their meshes that the
//!   rapier backend collides), placed at `G · X_l`, of the parts that reach past the object's
//!   top along the approach axis (9 mm a side for the Panda's 7.8 cm opening round a 6 cm
//!   mug). A part wholly above the object (a palm) limits how deep the hand goes, not how
//!   far off the axis it may be: the FR3's hand body ends 3.8 mm above a mug's rim at the
//!   grasp, its fingers are 14.3 mm from its side. (With no part beside the object, every
//!   part counts.)
//! - **not through the object:** no gripper part at its actual pose overlaps the object.
//!
//! A target without an object, or a robot whose gripper links have no collision geometry,
//! has no clearance to measure: [`GraspTest::new`] then keeps the reach test (the tool within
//! `depth` of the grasp point). The test is geometry only, so it means the same on a kinematic
//! backend, where nothing stops the fingers passing through an object, as on a physical one.

use crate::geometry::{Part, Shape};
use crate::{GraspTarget, RobotModel};
use spin_model::lie::so3_log;
use spin_model::spatial::Se3;
use spin_model::{forward_kinematics, link_pose, RobotData};

/// What the test found at one tool pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspState {
    /// Distance from the grasp's approach axis (m).
    pub lateral: f64,
    /// Signed distance along the approach axis, positive past the grasp point (m).
    pub depth: f64,
    /// Angle to the nearest grasp (rad): of the approach axis, or in `se3` of the rotation.
    pub angle: f64,
    /// A gripper part (primitive or mesh piece) overlaps the object.
    pub touching: bool,
    /// Everything holds: the hand can close on the object.
    pub ready: bool,
}

/// The grasp test for one robot and one target.
#[derive(Clone, Debug)]
pub struct GraspTest {
    grasps: Vec<Se3>,
    object: Vec<Part>,
    /// Gripper links' collision primitives and mesh hulls, each in its link's frame.
    gripper: Vec<(usize, Part)>,
    /// The open hand's clearance `c` (m); `None`: the reach test.
    clearance: Option<f64>,
    depth: f64,
    angle: f64,
    full_rotation: bool,
}

impl GraspTest {
    /// The test of `target` for `robot`: `depth` is the depth tolerance (m), `angle` the
    /// orientation tolerance (rad), `full_rotation` whether the whole rotation counts (`se3`)
    /// or only the approach axis. An object that does not fit between the open fingers at the
    /// grasp pose is an error naming the target.
    pub fn new(
        robot: &RobotModel,
        target: &GraspTarget,
        depth: f64,
        angle: f64,
        full_rotation: bool,
    ) -> Result<GraspTest, String> {
        let model = &robot.robot;
        let identity = Se3::identity();
        let primitives = (0..model.links().len())
            .filter(|&l| robot.gripper[l])
            .flat_map(|l| {
                model.links()[l]
                    .collisions
                    .iter()
                    .filter_map(move |c| Some((l, Part::from_urdf(&identity, c)?)))
            });
        let hulls = robot
            .hulls
            .iter()
            .filter(|h| robot.gripper[h.link])
            .filter_map(|h| {
                let hull = Shape::Convex(Box::new(h.polyhedron()?));
                Some((h.link, Part::new(h.origin, hull)))
            });
        let gripper: Vec<(usize, Part)> = primitives.chain(hulls).collect();
        let grasps: Vec<Se3> = target.grasp_poses().collect();
        let mut test = GraspTest {
            grasps,
            object: target.object.clone(),
            gripper,
            clearance: None,
            depth,
            angle,
            full_rotation,
        };
        if test.object.is_empty() || test.gripper.is_empty() {
            return Ok(test);
        }
        let mut data = RobotData::new(model);
        forward_kinematics(model, &mut data, &robot.home);
        let tool_inv = link_pose(model, &data, robot.tcp).inverse();
        let relative: Vec<Se3> = test
            .gripper
            .iter()
            .map(|(l, _)| tool_inv.compose(&link_pose(model, &data, *l)))
            .collect();
        let at_grasp = test.grasps[0];
        let to_grasp = at_grasp.inverse();
        let clearance = test.object_distance(|k| at_grasp.compose(&relative[k]));
        if clearance <= 0.0 {
            return Err(format!(
                "target '{}': its object does not fit between the open fingers at the grasp \
                 pose (the gripper's collision geometry overlaps it at the robot's home \
                 opening)",
                target.name
            ));
        }
        // The object's top: its nearest point to the hand along the approach axis (the grasp
        // frame's z points into the object). The parts that reach past it are beside the
        // object; a part wholly above it (a palm) limits the depth, not the offset.
        let top = test
            .object
            .iter()
            .map(|o| o.aabb_at(&to_grasp.compose(&o.pose)).0.z)
            .fold(f64::INFINITY, f64::min);
        let beside: Vec<bool> = test
            .gripper
            .iter()
            .zip(&relative)
            .map(|((_, part), x)| part.aabb_at(&x.compose(&part.pose)).1.z > top)
            .collect();
        let lateral = test.object_distance_of(|k| beside[k], |k| at_grasp.compose(&relative[k]));
        test.clearance = Some(if lateral.is_finite() {
            lateral
        } else {
            clearance
        });
        Ok(test)
    }

    /// The open hand's clearance round the object (m), if the test measures one.
    pub fn clearance(&self) -> Option<f64> {
        self.clearance
    }

    /// Whether the test looks at the object (else it is the reach test).
    pub fn has_object(&self) -> bool {
        self.clearance.is_some()
    }

    /// Whether any gripper part (primitive or mesh piece), its link at `link_poses[l]` (base
    /// frame), overlaps the object. Always `false` for the reach test.
    pub fn touching(&self, link_poses: impl Fn(usize) -> Se3) -> bool {
        if !self.has_object() {
            return false;
        }
        self.object_distance(|k| link_poses(self.gripper[k].0)) <= 0.0
    }

    /// The test at tool pose `tool`, given whether the gripper touches the object
    /// ([`GraspTest::touching`]).
    pub fn check(&self, tool: &Se3, touching: bool) -> GraspState {
        let mut best: Option<GraspState> = None;
        for g in &self.grasps {
            let e = g.rot.transpose() * (tool.trans - g.trans);
            let angle = if self.full_rotation {
                so3_log(&(g.rot * tool.rot.transpose())).norm()
            } else {
                let cos = g.rot.column(2).dot(&tool.rot.column(2));
                cos.clamp(-1.0, 1.0).acos()
            };
            let lateral = e.x.hypot(e.y);
            let placed = match self.clearance {
                Some(c) => lateral <= c && e.z.abs() <= self.depth,
                None => e.norm() <= self.depth,
            };
            let state = GraspState {
                lateral,
                depth: e.z,
                angle,
                touching,
                ready: placed && angle <= self.angle && !touching,
            };
            if best.is_none_or(|b| (state.ready, -state.angle) > (b.ready, -b.angle)) {
                best = Some(state);
            }
        }
        best.expect("a target has at least one grasp pose")
    }

    /// Smallest distance between the object's parts and the gripper's parts, the `k`-th on
    /// its link at `link_pose(k)`.
    fn object_distance(&self, link_pose: impl Fn(usize) -> Se3) -> f64 {
        self.object_distance_of(|_| true, link_pose)
    }

    /// [`GraspTest::object_distance`] over the gripper parts `k` with `include(k)`
    /// (infinite if none).
    fn object_distance_of(
        &self,
        include: impl Fn(usize) -> bool,
        link_pose: impl Fn(usize) -> Se3,
    ) -> f64 {
        let mut nearest = f64::INFINITY;
        for (k, (_, part)) in self.gripper.iter().enumerate() {
            if !include(k) {
                continue;
            }
            let pose = link_pose(k).compose(&part.pose);
            for object in &self.object {
                if let Some(d) = part.distance_at(&pose, object) {
                    nearest = nearest.min(d);
                }
            }
        }
        nearest
    }
}
