//! The `rapier` backend: the arm as a reduced-coordinate multibody of
//! `rapier3d-f64`, built from the one [`Robot`] model (no second URDF parse), driven by
//! computed torque from the controller's model exactly as [`crate::DynamicSim`] is, with the
//! scene's obstacles as static colliders so the arm can touch them.
//!
//! Joint torques: rapier has no generalised-force input for multibody joints; a pure couple
//! `±τ a` on the child and parent bodies of joint `i` (a force pair `±f a` at the joint origin
//! for a prismatic joint) projects to exactly `τ` on that degree of freedom and to zero on every
//! other (`Jᵀ` of a couple across one joint), so the torques are applied that way. Rapier's
//! default multibody joint damping (0.1) is set to zero, link colliders carry no mass (the
//! inertias are the URDF's, set explicitly), and contacts between the arm's own links are off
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
//! (no attachment). [`Backend::lifted`] holds for a target once its object touches both fingers
//! and rests [`crate::LIFT_HEIGHT`] above where it started.
//!
//! **Faults**: interpenetration beyond [`MAX_PENETRATION`], an object faster than
//! [`MAX_OBJECT_SPEED`], and an energy gain: the mechanical energy of all bodies (kinetic plus
//! gravitational) may grow in a step only by the work the joint torques and the hand's motors
//! did (`Σ τᵢ Δqᵢ + Σ F_f |Δq_f|`, `F_f` the most a finger's motor can push: an upper bound);
//! more than
//! [`MAX_ENERGY_GAIN`] beyond that is an exploding step.

use crate::{Backend, Fault};
use rapier3d_f64::prelude::*;
use spin_model::spatial::Se3;
use spin_model::{JointKind, Robot, RobotData};
use spin_scene::geometry::{Part, Shape};
use spin_scene::Scene;

fn v(x: &nalgebra::Vector3<f64>) -> Vector {
    Vector::new(x.x, x.y, x.z)
}

fn rot(m: &nalgebra::Matrix3<f64>) -> Rotation {
    let q = nalgebra::UnitQuaternion::from_matrix(m);
    Rotation::from_xyzw(q.i, q.j, q.k, q.w)
}

fn pose(p: &Se3) -> Pose {
    Pose::from_parts(v(&p.trans), rot(&p.rot))
}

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
    grasp: bool,
    /// Mechanical energy after the last step (J; none before the first: rapier sets the
    /// bodies' mass properties in it), and q before it.
    energy: Option<f64>,
    q_before: Vec<f64>,
    /// The commanded q̈ with the fingers' entries zeroed.
    qdd_arm: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    tau: Vec<f64>,
    dt: f64,
    t: f64,
}

impl RapierSim {
    /// The robot of `scene` at rest at `q`, the scene's obstacles static, step `dt`.
    pub fn new(scene: &Scene, q: Vec<f64>, dt: f64) -> RapierSim {
        let model = scene.robot.robot.clone();
        let mut world = PhysicsWorld::new();
        world.gravity = v(&model.gravity);
        world.integration_parameters.dt = dt;
        world.integration_parameters.num_solver_iterations = 1;
        // Rapier softens contacts in proportion to the bodies' effective mass: at its default
        // 30 Hz a 15 g finger pressed by the hand's 20 N sinks 1.1 cm into what it grips; at
        // 300 Hz (ω Δt = 1.9 at 1 kHz, within the implicit formulation's range) 0.2 mm.
        world
            .integration_parameters
            .contact_softness
            .natural_frequency = CONTACT_FREQUENCY;
        let base = world.insert_body(RigidBodyBuilder::fixed());
        let mut bodies: Vec<(RigidBodyHandle, RigidBodyHandle, MultibodyJointHandle)> = Vec::new();
        for joint in model.joints() {
            let inertia = &joint.inertia;
            let mass = inertia.mass.max(1e-6);
            let com = inertia.first_moment / mass;
            // Inertia about the COM: I_c = I_o − m (|c|² 1 − c cᵀ).
            let ic = inertia.rot_origin
                - (nalgebra::Matrix3::identity() * com.norm_squared() - com * com.transpose())
                    * mass;
            let body = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .can_sleep(false)
                    .additional_mass_properties(MassProperties::with_inertia_matrix(
                        v(&com),
                        mass,
                        Matrix::from_cols(
                            Vector::new(ic[(0, 0)], ic[(1, 0)], ic[(2, 0)]),
                            Vector::new(ic[(0, 1)], ic[(1, 1)], ic[(2, 1)]),
                            Vector::new(ic[(0, 2)], ic[(1, 2)], ic[(2, 2)]),
                        ),
                    )),
            );
            // Collision geometry of every link rigidly attached to this joint.
            for link in model
                .links()
                .iter()
                .filter(|l| l.joint == Some(bodies.len()))
            {
                for c in &link.collisions {
                    let local = pose(&link.placement.compose(&c.origin));
                    let shape = match &c.geometry {
                        spin_model::Geometry::Box { size } => {
                            ColliderBuilder::cuboid(size.x / 2.0, size.y / 2.0, size.z / 2.0)
                        }
                        spin_model::Geometry::Sphere { radius } => ColliderBuilder::ball(*radius),
                        spin_model::Geometry::Capsule { radius, length } => {
                            ColliderBuilder::capsule_z(length / 2.0, *radius)
                        }
                        spin_model::Geometry::Cylinder { radius, length } => {
                            let to_z = Rotation::from_rotation_arc(Vector::Y, Vector::Z);
                            let Some(prism) =
                                ColliderBuilder::convex_hull(&prism(*radius, length / 2.0))
                            else {
                                continue;
                            };
                            world.insert_collider(
                                prism
                                    .density(0.0)
                                    .active_hooks(SPECULATIVE_CUT)
                                    .position(local * Pose::from_rotation(to_z)),
                                Some(body),
                            );
                            continue;
                        }
                        spin_model::Geometry::Mesh { .. } => continue,
                    };
                    world.insert_collider(
                        shape
                            .density(0.0)
                            .position(local)
                            .active_hooks(SPECULATIVE_CUT),
                        Some(body),
                    );
                }
            }
            let parent = joint.parent.map_or(base, |p| bodies[p].0);
            let (mask, axis) = match joint.kind {
                JointKind::Revolute { axis } => (JointAxesMask::LOCKED_REVOLUTE_AXES, axis),
                JointKind::Prismatic { axis } => (JointAxesMask::LOCKED_PRISMATIC_AXES, axis),
            };
            let r_ax = axis_frame(&axis);
            let free = match joint.kind {
                JointKind::Revolute { .. } => JointAxis::AngX,
                JointKind::Prismatic { .. } => JointAxis::LinX,
            };
            let mut data = GenericJointBuilder::new(mask)
                .local_frame1(pose(&joint.placement) * Pose::from_rotation(r_ax))
                .local_frame2(Pose::from_rotation(r_ax))
                .contacts_enabled(false);
            // The URDF limits are the mechanical stops.
            let lim = &joint.limits;
            if lim.lower.is_finite() && lim.upper.is_finite() {
                data = data.limits(free, [lim.lower, lim.upper]);
            }
            let handle = world
                .insert_multibody_joint(parent, body, data)
                .expect("a tree: every joint has one parent");
            bodies.push((body, parent, handle));
        }
        for o in &scene.obstacles {
            for part in &o.parts {
                if let Some(c) = part_collider(part, pose(&part.pose)) {
                    world.insert_collider(c, None);
                }
            }
        }
        // Each target's object: a dynamic body at its first part, the parts attached.
        let mut objects = Vec::new();
        for (i, t) in scene.targets.iter().enumerate() {
            let Some(first) = t.object.first() else {
                continue;
            };
            let frame = first.pose;
            let body = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(pose(&frame))
                    .can_sleep(false),
            );
            let share = t.object_mass / t.object.len() as f64;
            for part in &t.object {
                let local = frame.inverse().compose(&part.pose);
                if let Some(c) = part_collider(part, pose(&local)) {
                    // The prism standing in for a cylinder carries the cylinder's inertia
                    // (axial ½ m r², transverse m (3 r² + h²)/12, principal axes its own):
                    // parry 0.31 computes the prism's with the axial value about a
                    // horizontal axis (a spin about the upright axis came out 1.57 J instead
                    // of 0.68). Other shapes take theirs from rapier for their share.
                    let c = match &part.shape {
                        Shape::Cylinder(cyl) => {
                            let (r, h) = (cyl.radius, 2.0 * cyl.half_height);
                            let axial = 0.5 * share * r * r;
                            let transverse = share * (3.0 * r * r + h * h) / 12.0;
                            c.mass_properties(MassProperties::with_principal_inertia_frame(
                                Vector::ZERO,
                                share,
                                Vector::new(transverse, axial, transverse),
                                Rotation::IDENTITY,
                            ))
                        }
                        _ => c.mass(share),
                    };
                    world.insert_collider(c.friction(t.object_friction), Some(body));
                }
            }
            objects.push(Object {
                target: i,
                name: t.name.clone(),
                body,
                rest_z: frame.trans.z,
            });
        }
        let hand = scene.robot.hand.clone();
        let finger = (0..model.dof())
            .map(|j| hand.as_ref().is_some_and(|h| h.joints.contains(&j)))
            .collect();
        let mut sim = RapierSim {
            model_data: RobotData::new(&model),
            model,
            world,
            bodies,
            base,
            objects,
            hand,
            finger,
            grasp: false,
            energy: None,
            q_before: q.clone(),
            qdd_arm: vec![0.0; q.len()],
            qd: vec![0.0; q.len()],
            tau: vec![0.0; q.len()],
            q,
            dt,
            t: 0.0,
        };
        sim.set_state();
        sim.drive_hand();
        sim
    }

    /// Sets the finger motors from the grasp command: closing at the hand's speed with at most
    /// its force, or a position motor back to open (stiff enough to hold the fingers against
    /// the arm's motion, limited to the same force).
    ///
    /// A mimic finger is servoed to its leader's value and velocity instead (updated every
    /// step): the fingers move as one mechanism, so a finger that meets the object first
    /// pushes it (the grip beats its friction on the table) until the other meets it.
    fn drive_hand(&mut self) {
        let Some(hand) = &self.hand else {
            return;
        };
        for (k, &j) in hand.joints.iter().enumerate() {
            let (_, _, h) = self.bodies[j];
            let mimic = self.model.joints()[j].mimic;
            let axis = match self.model.joints()[j].kind {
                JointKind::Revolute { .. } => JointAxis::AngX,
                JointKind::Prismatic { .. } => JointAxis::LinX,
            };
            let (mb, id) = self.world.multibody_joints.get_mut(h).expect("inserted");
            let joint = &mut mb.link_mut(id).expect("its link").joint.data;
            joint.set_motor_model(axis, MotorModel::ForceBased);
            joint.set_motor_max_force(axis, hand.force);
            let (open, closed) = (hand.open[k], hand.closed[k]);
            if let Some(m) = mimic {
                // The coupling is the mechanism's, not a second grip: stiff, and strong
                // enough to hold against the leader's.
                let target = m.multiplier * self.q[m.leader] + m.offset;
                let v = m.multiplier * self.qd[m.leader];
                joint.set_motor_max_force(axis, MIMIC_STRENGTH * hand.force);
                joint.set_motor(axis, target, v, MIMIC_STIFFNESS, HAND_DAMPING);
            } else if self.grasp {
                // Towards closed at the hand's speed, slowing within speed/HAND_GAIN of it
                // (the policy's hand leaf ramps the same way); held off by what it grips.
                let v = (HAND_GAIN * (closed - self.q[j])).clamp(-hand.speed, hand.speed);
                joint.set_motor(axis, closed, v, 0.0, HAND_DAMPING);
            } else {
                joint.set_motor(axis, open, 0.0, HAND_STIFFNESS, HAND_DAMPING);
            }
        }
    }

    /// Kinetic plus gravitational energy of every dynamic body (J).
    fn mechanical_energy(&self) -> f64 {
        let g = self.world.gravity;
        let dt = self.dt;
        self.world
            .rigid_bodies()
            .filter(|(_, b)| b.is_dynamic())
            .map(|(_, b)| b.kinetic_energy() + b.gravitational_potential_energy(dt, g))
            .sum()
    }

    /// Puts the multibody at `self.q` (velocities zero), zeroes its joint damping and turns
    /// off contacts between its own links.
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
        mb.set_self_contacts_enabled(false);
        let mut disp = vec![0.0; mb.ndofs()];
        for (j, &slot) in slots.iter().enumerate() {
            disp[slot] = self.q[j];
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
            self.q[j] = match self.model.joints()[j].kind {
                JointKind::Revolute { .. } => coords[3],
                JointKind::Prismatic { .. } => coords[0],
            };
            self.qd[j] = mb.joint_velocity(link)[0];
        }
    }

    /// The last applied joint torques (after the effort limits).
    pub fn torque(&self) -> &[f64] {
        &self.tau
    }

    /// [`Fault::Physics`] when two colliders interpenetrate by more than
    /// [`MAX_PENETRATION`] (the solver keeps resting contacts within about 1 mm) or an object
    /// moves faster than [`MAX_OBJECT_SPEED`] (nothing in a table-top scene throws things at
    /// that speed: a step that does has exploded).
    fn check_physics(&self) -> Result<(), Fault> {
        for pair in self.world.contact_pairs() {
            if let Some((_, c)) = pair.find_deepest_contact() {
                if -c.dist > MAX_PENETRATION {
                    let name = |h: ColliderHandle| {
                        self.world
                            .colliders
                            .get(h)
                            .and_then(|c| c.parent())
                            .map_or("a static obstacle".to_string(), |b| self.body_name(b))
                    };
                    return Err(Fault::Physics(format!(
                        "{} and {} interpenetrate by {:.1} mm",
                        name(pair.collider1),
                        name(pair.collider2),
                        -c.dist * 1e3
                    )));
                }
            }
        }
        for o in &self.objects {
            let v = self.world.bodies[o.body].linvel().length();
            if v.is_nan() || v > MAX_OBJECT_SPEED {
                return Err(Fault::Physics(format!(
                    "object '{}' moves at {v:.1} m/s (an exploding step)",
                    o.name
                )));
            }
        }
        Ok(())
    }

    /// A body's name for messages: its joint's link, or its object.
    fn body_name(&self, b: RigidBodyHandle) -> String {
        if let Some(j) = self.bodies.iter().position(|(h, _, _)| *h == b) {
            return format!("link of joint '{}'", self.model.joints()[j].name);
        }
        self.objects
            .iter()
            .find(|o| o.body == b)
            .map_or("a body".to_string(), |o| format!("object '{}'", o.name))
    }

    /// Whether body `b` touches body `other` (an active contact between any of their
    /// colliders).
    fn touches(&self, b: RigidBodyHandle, other: RigidBodyHandle) -> bool {
        self.world.bodies[b].colliders().iter().any(|&c| {
            self.world.contact_pairs_with(c).any(|pair| {
                let o = if pair.collider1 == c {
                    pair.collider2
                } else {
                    pair.collider1
                };
                pair.has_any_active_contact()
                    && self.world.colliders.get(o).and_then(|c| c.parent()) == Some(other)
            })
        })
    }

    /// [`Fault::Physics`] when the bodies' energy grew by more than the work done on them
    /// allows ([`MAX_ENERGY_GAIN`]); keeps the new energy.
    fn check_energy(&mut self) -> Result<(), Fault> {
        let mut work = 0.0;
        for j in 0..self.q.len() {
            let dq = self.q[j] - self.q_before[j];
            work += if self.finger[j] {
                // A mimic finger's coupling may push harder than the grip.
                let strength = if self.model.joints()[j].mimic.is_some() {
                    MIMIC_STRENGTH
                } else {
                    1.0
                };
                self.hand.as_ref().map_or(0.0, |h| strength * h.force) * dq.abs()
            } else {
                self.tau[j] * dq
            };
        }
        let energy = self.mechanical_energy();
        let Some(before) = self.energy.replace(energy) else {
            return Ok(());
        };
        let gain = energy - before - work;
        if gain.is_nan() || gain > MAX_ENERGY_GAIN {
            return Err(Fault::Physics(format!(
                "the bodies gained {gain:.2} J in one step beyond the work done on them (an exploding step)"
            )));
        }
        Ok(())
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

    fn q(&self) -> &[f64] {
        &self.q
    }
    fn qd(&self) -> &[f64] {
        &self.qd
    }
    fn t(&self) -> f64 {
        self.t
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
            &self.q,
            &self.qd,
            &self.qdd_arm,
            &mut self.tau,
        );
        for &(body, _, _) in &self.bodies {
            let rb = &mut self.world.bodies[body];
            rb.reset_forces(true);
            rb.reset_torques(true);
        }
        self.q_before.copy_from_slice(&self.q);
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
        self.t += self.dt;
        crate::finite_state(&self.q, &self.qd)?;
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

    /// Whether `target`'s object touches both fingers of the closed hand and is
    /// [`crate::LIFT_HEIGHT`] above its start.
    fn lifted(&self, target: usize) -> bool {
        // Only a closed hand holds anything.
        let Some(hand) = self.hand.as_ref().filter(|_| self.grasp) else {
            return false;
        };
        self.objects.iter().filter(|o| o.target == target).any(|o| {
            let rb = &self.world.bodies[o.body];
            rb.position().translation.z >= o.rest_z + crate::LIFT_HEIGHT
                && hand
                    .joints
                    .iter()
                    .all(|&j| self.touches(self.bodies[j].0, o.body))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_energy_gain_no_work_explains_is_a_fault() {
        let scene = Scene::load(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/shelf-l.toml"),
        )
        .unwrap();
        let mut sim = RapierSim::new(&scene, scene.start.clone(), 1e-3);
        let hold = vec![0.0; scene.start.len()];
        for _ in 0..10 {
            sim.step(&hold).unwrap();
        }
        // The mug spun up to 100 rad/s about its axis between two steps, its centre still:
        // only the energy check sees it, and it reports the kinetic energy given, ½ ω I ω.
        let mug = sim.objects[0].body;
        let body = &mut sim.world.bodies[mug];
        body.set_angvel(Vector::new(0.0, 0.0, 100.0), true);
        let given = body.kinetic_energy();
        let err = sim.step(&hold).unwrap_err().to_string();
        let reported: f64 = err
            .split("gained ")
            .nth(1)
            .and_then(|r| r.split(' ').next())
            .and_then(|x| x.parse().ok())
            .expect("the gain in the message");
        // The step itself takes a little off (the mug's friction on the table).
        assert!(
            given > MAX_ENERGY_GAIN && (reported - given).abs() < 0.1 * given,
            "given {given} J: {err}"
        );
        assert!(err.contains("J in one step"), "{err}");
        eprintln!("spun-up mug: {given:.3} J given, {err}");
    }
}
