//! The `rapier` backend: the arm as a reduced-coordinate multibody of
//! `rapier3d-f64`, built from the one [`Robot`] model (no second URDF parse), driven by
//! computed torque from the controller's model exactly as [`crate::DynamicSim`] is, with the
//! scene's obstacles as static colliders so the arm can touch them.
//!
//! Joint torques: rapier has no generalised-force input for multibody joints; a pure couple
//! `±τ a` on the child and parent bodies of joint `i` (a force pair `±f a` at the joint origin
//! for a prismatic joint) projects to exactly `τ` on that degree of freedom and to zero on every
//! other (`Jᵀ` of a couple across one joint), so the torques are applied that way. Rapier's
//! default multibody joint damping (0.1) is set to zero, each joint's armature is the robot
//! file's (as in the model's `M`, [`spin_model::Joint::armature`]), link colliders carry no
//! mass (the inertias are the URDF's, set explicitly), and contacts between the arm's own links are off
//! (self-collision is the controller's business).
//!
//! The targets' objects are dynamic bodies (mass and friction from the scene file, defaults
//! [`spin_scene::DEFAULT_OBJECT_MASS`] and [`spin_scene::DEFAULT_OBJECT_FRICTION`]) that fall
//! onto what is under them and can be pushed.
//!
//! **The hand** (the robot file's `[hand]`) is not torque-driven: its finger joints are
//! rapier joint motors, the model of a hand's own servo (a Franka Hand's `grasp(speed,
//! force)`). The grasp command sets the finger's motor to close at the hand's speed (slowing
//! near its closed value) with at most its force; opening is a position motor back to the
//! open value. Computed torque cannot
//! grip: a 15 g finger's `M̂ q̈*` is a fraction of a newton at any stable gain, and a
//! constraint-level motor is solved implicitly with the contacts, so a 20 N grip is stable at
//! 1 kHz. The mimic finger is servoed to its leader (stiff, and stronger than the grip), so
//! the fingers move as one mechanism: a finger that meets the object first pushes it (the grip
//! exceeds its friction on the table) until the other meets it, as the coupled fingers of a
//! real parallel hand do (measured: 0.1 mm apart closed on a mug).
//!
//! **Where rapier 0.36 needed working round** (each measured, each noted where it is done):
//! its cylinder pushes on boxes that do not touch it, so cylinders are 12-sided prisms with
//! the cylinder's inertia; its half-space against a convex polyhedron reports centimetres of
//! penetration at rest, so a half-space is a 1 m slab; the speculative contacts of multibody
//! links (separation above 2 mm) pushed from a centimetre away, so a contact hook drops them
//! for the arm's colliders; contacts between moving bodies are stiffened to 300 Hz so that a
//! light finger does not sink into what it grips.
//!
//! **The grasp rule** is friction: the object is held by the fingers' contact forces alone
//! (no attachment). [`Backend::grip`] reports whether the closed hand pinches an object (two
//! of its bodies touch it from opposite sides) and how high the object is against its rest;
//! the session judges the pick from that (`spin_session::judge`: held, and 5 cm up).
//!
//! **Faults**: interpenetration beyond [`MAX_PENETRATION`], an object faster than
//! [`MAX_OBJECT_SPEED`], and an energy gain: the mechanical energy of all bodies (kinetic plus
//! gravitational) may grow in a step only by the work the joint torques and the hand's motors
//! did (`Σ τᵢ Δqᵢ + Σ F_f |Δq_f|`, `F_f` the most a finger's motor can push: an upper bound);
//! more than
//! [`MAX_ENERGY_GAIN`] beyond that is an exploding step.

mod build;
mod checks;
mod hand;
#[cfg(test)]
mod tests;

use crate::{Backend, Fault, Grip, JointState};
use rapier3d_f64::prelude::*;
use spin_model::spatial::Se3;
use spin_model::{JointKind, Robot, RobotData};
use spin_scene::geometry::{Part, Shape};
use spin_scene::Scene;

use spin_scene::convert::{pose_to_parry as pose, to_parry as v};

/// The rotation taking local X onto the unit `axis` (rapier's free joint axis is X).
fn axis_frame(axis: &nalgebra::Vector3<f64>) -> Rotation {
    Rotation::from_rotation_arc(Vector::X, v(axis))
}

/// Sides of the prism that stands in for a cylinder in rapier: with more, the contact manifold
/// between its base and the table (reduced to four points) is no longer symmetric and the
/// object creeps across the table by millimetres a second (measured with 16, 24 and 32 sides
/// on shelf-l); 12 rest still. Its flats are at `cos(π/12) = 0.966` of the radius.
const PRISM_SIDES: usize = 12;

/// The vertices of a [`PRISM_SIDES`]-sided prism round the local y axis: a cylinder of
/// `radius` (at the vertices) and half-height `half`.
fn prism(radius: f64, half: f64) -> Vec<Vector> {
    let sides = PRISM_SIDES;
    (0..2 * sides)
        .map(|k| {
            let a = (k % sides) as f64 * std::f64::consts::TAU / sides as f64;
            let y = if k < sides { -half } else { half };
            Vector::new(radius * a.cos(), y, radius * a.sin())
        })
        .collect()
}

/// A scene part's collider, posed at `at` (the part's pose in the frame of the body it is
/// attached to); `None` for a mesh whose hull rapier cannot build.
fn part_collider(part: &Part, at: Pose) -> Option<ColliderBuilder> {
    let builder = match &part.shape {
        Shape::Ball(b) => ColliderBuilder::ball(b.radius),
        Shape::Cuboid(c) => {
            ColliderBuilder::cuboid(c.half_extents.x, c.half_extents.y, c.half_extents.z)
        }
        Shape::Capsule {
            half_length,
            radius,
        } => ColliderBuilder::capsule_z(*half_length, *radius),
        // A scene part's cylinder pose is already parry's (axis along its y). Rapier's own
        // cylinder pushes on boxes that do not touch it (fingers 5–9 mm off a mug's side
        // stopped the hand and pressed the mug into the table), so it gets a prism.
        Shape::Cylinder(c) => ColliderBuilder::convex_hull(&prism(c.radius, c.half_height))?,
        // Rapier's half-space against a convex polyhedron reports centimetres of penetration
        // at rest; a slab 1 m thick and 10 m wide with its top on the plane behaves.
        Shape::HalfSpace(_) => {
            return Some(
                ColliderBuilder::cuboid(5.0, 5.0, 0.5)
                    .position(at * Pose::from_translation(Vector::new(0.0, 0.0, -0.5))),
            )
        }
        Shape::Convex(hull) => {
            let points: Vec<Vector> = hull
                .points()
                .iter()
                .map(|p| Vector::new(p.x, p.y, p.z))
                .collect();
            ColliderBuilder::convex_hull(&points)?
        }
    };
    Some(builder.position(at))
}

/// A target's object as a body.
struct Object {
    /// The target's index and name.
    target: usize,
    name: String,
    body: RigidBodyHandle,
    /// Height of its body frame at the start (m).
    rest_z: f64,
}

/// The arm in rapier, driven by computed torque, its hand by motors.
pub struct RapierSim {
    model: Robot,
    model_data: RobotData,
    world: PhysicsWorld,
    /// Per joint: its body, its parent's body (the base for root joints), its multibody joint.
    bodies: Vec<(RigidBodyHandle, RigidBodyHandle, MultibodyJointHandle)>,
    base: RigidBodyHandle,
    objects: Vec<Object>,
    /// The hand, and per joint whether it is one of its fingers.
    hand: Option<spin_scene::Hand>,
    finger: Vec<bool>,
    /// The bodies that may pinch an object (see `pinches`): each finger joint's, then each
    /// body the hand hangs from (a finger joint's parent that no finger carries).
    hand_bodies: Vec<RigidBodyHandle>,
    grasp: bool,
    /// Mechanical energy after the last step (J; none before the first: rapier sets the
    /// bodies' mass properties in it), and q before it.
    energy: Option<f64>,
    q_before: Vec<f64>,
    /// The commanded q̈ with the fingers' entries zeroed.
    qdd_arm: Vec<f64>,
    state: JointState,
    tau: Vec<f64>,
    dt: f64,
}

impl RapierSim {
    /// Puts the multibody at the state's `q` (velocities zero), zeroes its joint damping, sets
    /// its joints' armature and turns off contacts between its own links.
    fn set_state(&mut self) {
        let Some(&(_, _, root)) = self.bodies.first() else {
            return;
        };
        // Each joint's generalised coordinate sits at its link's assembly id.
        let slots: Vec<usize> = self
            .bodies
            .iter()
            .map(|&(_, _, h)| {
                let (mb, id) = self.world.multibody_joints.get(h).expect("inserted");
                mb.link(id).expect("its link").assembly_id()
            })
            .collect();
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut(root)
            .expect("the arm's multibody");
        mb.damping_mut().fill(0.0);
        // The drives' rotors, as the model's M has them (MuJoCo's `armature`, rapier's too).
        for (joint, &slot) in self.model.joints().iter().zip(&slots) {
            mb.armature_mut()[slot] = joint.armature;
        }
        mb.set_self_contacts_enabled(false);
        let mut disp = vec![0.0; mb.ndofs()];
        for (j, &slot) in slots.iter().enumerate() {
            disp[slot] = self.state.q[j];
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&self.world.bodies, false);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
    }

    /// Reads q and q̇ back from the multibody.
    fn read_state(&mut self) {
        for (j, &(_, _, h)) in self.bodies.iter().enumerate() {
            let (mb, id) = self.world.multibody_joints.get(h).expect("inserted");
            let link = mb.link(id).expect("its link");
            let coords = link.joint().coords();
            self.state.q[j] = match self.model.joints()[j].kind {
                JointKind::Revolute { .. } => coords[3],
                JointKind::Prismatic { .. } => coords[0],
            };
            self.state.qd[j] = mb.joint_velocity(link)[0];
        }
    }

    /// The last applied joint torques (after the effort limits).
    pub fn torque(&self) -> &[f64] {
        &self.tau
    }
}

/// The arm's colliders go through [`ArmContacts`].
const SPECULATIVE_CUT: ActiveHooks = ActiveHooks::MODIFY_SOLVER_CONTACTS;

/// Drops the speculative contacts (separation above [`SPECULATIVE_GAP`]) of the arm's links:
/// rapier 0.36 pushes through them for multibody links — fingers 1.1–1.3 cm from a mug's
/// side pressed it 45 N into the table and held the hand up (measured on shelf-l). At 1 kHz a
/// link at 2 m/s closes 2 mm in a step, so the contact is made when it is needed.
struct ArmContacts;

/// Largest separation (m) at which an arm link's contact is kept.
const SPECULATIVE_GAP: f64 = 2e-3;

impl PhysicsHooks for ArmContacts {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        if let Some(m) = context.rigid_mut() {
            m.solver_contacts.retain(|c| c.dist <= SPECULATIVE_GAP);
        }
    }
}

/// Gauss–Seidel passes over the constraints in each step (rapier's default is one). The
/// hand's motors are constraints inside the multibody, which rapier 0.36 does not warm-start,
/// and a finger's joint and the joint above it are strongly coupled in the mass matrix: with
/// one pass a linkage gripper's servo, two joints up from the pad, barely reaches it (the
/// xArm7's fingers slid off its objects as it lifted). Measured on the linkage test
/// (`spin-session/tests/rapier.rs`): its four joints disagree by 0.04 rad with 1 pass,
/// 0.06 with 4, 0.017 with 8, 0.006 with 16 (0.002 with 64), and the box slips 2 mm
/// against the lift with 4 passes, 0.2 mm with 16.
const SOLVER_PASSES: usize = 16;
/// Smallest angle between two contact normals on an object, from two of the hand's bodies,
/// for the hand to hold it (120°: a pinch from opposite sides, not a finger and the palm).
const OPPOSED_COS: f64 = -0.5;

/// Natural frequency of contacts between moving bodies (Hz; rapier's default is 30).
const CONTACT_FREQUENCY: f64 = 300.0;
/// Damping of the hand's motors (N·s/m): a 1 mm/s lag already pulls 10 N.
const HAND_DAMPING: f64 = 1e4;
/// The closing ramp (1/s): the velocity target is `clip(HAND_GAIN (closed − q), ±speed)`;
/// the grip stays whole down to `force / (HAND_DAMPING · HAND_GAIN)` = 0.1 mm from closed.
const HAND_GAIN: f64 = 20.0;
/// Stiffness of a mimic finger's coupling to its leader (N/m): 0.1 mm under a 20 N grip.
const MIMIC_STIFFNESS: f64 = 2e5;
/// The coupling's strength as a multiple of the grip.
const MIMIC_STRENGTH: f64 = 10.0;
/// Stiffness of the open hand's position motor (N/m).
const HAND_STIFFNESS: f64 = 2e4;
/// Largest unexplained energy gain in one step (J): the tests' steps (free motion, objects
/// settling, grasping and lifting) stay below 5·10⁻⁵ J, the integrators' own error; an
/// exploding step gains joules.
pub const MAX_ENERGY_GAIN: f64 = 0.5;

/// Deepest interpenetration tolerated before the step counts as failed (m).
pub const MAX_PENETRATION: f64 = 0.01;
/// Fastest an object may move before the step counts as exploded (m/s).
pub const MAX_OBJECT_SPEED: f64 = 5.0;

impl Backend for RapierSim {
    /// Each target object's name and pose (of its first part's frame, base frame) now.
    fn object_poses(&self) -> Vec<(String, Se3)> {
        self.objects
            .iter()
            .map(|o| {
                let p = self.world.bodies[o.body].position();
                let q = p.rotation;
                let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                    q.w, q.x, q.y, q.z,
                ));
                let t = p.translation;
                (
                    o.name.clone(),
                    Se3::new(
                        *r.to_rotation_matrix().matrix(),
                        nalgebra::Vector3::new(t.x, t.y, t.z),
                    ),
                )
            })
            .collect()
    }

    fn state(&self) -> &JointState {
        &self.state
    }

    /// `τ = clip(M̂(q) q̈* + ĥ(q, q̇), ±τ_max)` from the model, applied as joint couples; one
    /// rapier step.
    fn step(&mut self, qdd: &[f64]) -> Result<(), Fault> {
        // The fingers follow their motors, not the policy's q̈: the arm's torques must not
        // carry the reaction (M̂'s arm–finger coupling) to an acceleration they will not have.
        for (j, a) in qdd.iter().enumerate() {
            self.qdd_arm[j] = if self.finger[j] { 0.0 } else { *a };
        }
        crate::dynamic::computed_torque(
            &self.model,
            &mut self.model_data,
            &self.state.q,
            &self.state.qd,
            &self.qdd_arm,
            &mut self.tau,
        );
        for &(body, _, _) in &self.bodies {
            let rb = &mut self.world.bodies[body];
            rb.reset_forces(true);
            rb.reset_torques(true);
        }
        self.q_before.copy_from_slice(&self.state.q);
        for (i, joint) in self.model.joints().iter().enumerate() {
            if self.finger[i] {
                // The hand's motors drive it.
                self.tau[i] = 0.0;
                continue;
            }
            let (body, parent, _) = self.bodies[i];
            let rb = &self.world.bodies[body];
            let frame = *rb.position();
            match joint.kind {
                JointKind::Revolute { axis } => {
                    let a = frame.rotation * v(&axis) * self.tau[i];
                    self.world.bodies[body].add_torque(a, true);
                    if parent != self.base {
                        self.world.bodies[parent].add_torque(-a, true);
                    }
                }
                JointKind::Prismatic { axis } => {
                    let f = frame.rotation * v(&axis) * self.tau[i];
                    let at = frame.translation;
                    self.world.bodies[body].add_force_at_point(f, at, true);
                    if parent != self.base {
                        self.world.bodies[parent].add_force_at_point(-f, at, true);
                    }
                }
            }
        }
        self.drive_hand();
        self.world.step_with_events(&ArmContacts, &());
        self.read_state();
        self.state.t += self.dt;
        crate::finite_state(&self.state.q, &self.state.qd)?;
        self.check_physics()?;
        self.check_energy()
    }

    fn set_grasp(&mut self, closed: bool) {
        if closed != self.grasp {
            self.grasp = closed;
            self.drive_hand();
        }
    }

    /// A target's object is a body to lift when the robot has a hand to lift it with.
    fn has_object(&self, target: usize) -> bool {
        self.hand.is_some() && self.objects.iter().any(|o| o.target == target)
    }

    /// Whether the closed hand pinches `target`'s object (two of its bodies touch it from
    /// opposite sides); its height now and at rest.
    fn grip(&self, target: usize) -> Option<Grip> {
        let o = self.objects.iter().find(|o| o.target == target)?;
        let rb = &self.world.bodies[o.body];
        // Only a closed hand holds anything.
        let held = self.grasp && self.pinches(o.body);
        Some(Grip {
            held,
            height: rb.position().translation.z,
            rest: o.rest_z,
        })
    }

    /// The deepest point of every touching pair (on the first collider, base frame).
    fn contact_points(&self) -> Vec<[f64; 3]> {
        self.world
            .contact_pairs()
            .filter(|p| p.has_any_active_contact())
            .filter_map(|p| {
                let (_, c) = p.find_deepest_contact()?;
                let at = self.world.colliders.get(p.collider1)?.position() * c.local_p1;
                Some([at.x, at.y, at.z])
            })
            .collect()
    }
}
