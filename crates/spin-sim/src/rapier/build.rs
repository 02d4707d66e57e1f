//! Building the rapier world of a scene: the arm's bodies, link colliders and multibody
//! joints (in the model's joint order), the obstacles as static colliders, the targets'
//! objects as dynamic bodies. The order of insertion is the world's order of solving: it
//! is kept as it was when the results were recorded.

use super::*;

/// Per joint: its body, its parent's body (the base for root joints), its multibody joint.
type ArmBodies = Vec<(RigidBodyHandle, RigidBodyHandle, MultibodyJointHandle)>;

impl RapierSim {
    /// The robot of `scene` at rest at `q`, the scene's obstacles static, step `dt`.
    pub fn new(scene: &Scene, q: Vec<f64>, dt: f64) -> RapierSim {
        let model = scene.robot.robot.clone();
        let mut world = empty_world(&model, dt);
        let base = world.insert_body(RigidBodyBuilder::fixed());
        let bodies = insert_arm(&mut world, &scene.robot, base);
        for o in &scene.obstacles {
            for part in &o.parts {
                if let Some(c) = part_collider(part, pose(&part.pose)) {
                    world.insert_collider(c, None);
                }
            }
        }
        let objects = insert_objects(&mut world, scene);
        let hand = scene.robot.hand.clone();
        let finger = (0..model.dof())
            .map(|j| hand.as_ref().is_some_and(|h| h.joints.contains(&j)))
            .collect();
        let hand_bodies = hand
            .as_ref()
            .map_or_else(Vec::new, |h| hand_bodies(&bodies, base, &h.joints));
        let mut sim = RapierSim {
            model_data: RobotData::new(&model),
            model,
            world,
            bodies,
            base,
            objects,
            hand,
            finger,
            hand_bodies,
            grasp: false,
            energy: None,
            q_before: q.clone(),
            qdd_arm: vec![0.0; q.len()],
            tau: vec![0.0; q.len()],
            state: JointState::at_rest(q),
            dt,
        };
        sim.set_state();
        sim.drive_hand();
        sim
    }
}

/// The bodies that may pinch an object: each finger joint's, then each body the hand hangs
/// from (a finger joint's parent that is neither a finger nor the fixed base), once.
fn hand_bodies(
    bodies: &ArmBodies,
    base: RigidBodyHandle,
    fingers: &[usize],
) -> Vec<RigidBodyHandle> {
    let mut out: Vec<RigidBodyHandle> = fingers.iter().map(|&j| bodies[j].0).collect();
    for &j in fingers {
        let parent = bodies[j].1;
        if parent != base && !out.contains(&parent) {
            out.push(parent);
        }
    }
    out
}

/// A world with the model's gravity, step `dt`, one substep of [`SOLVER_PASSES`] passes, and
/// contacts stiff enough to grip.
fn empty_world(model: &Robot, dt: f64) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = v(&model.gravity);
    world.integration_parameters.dt = dt;
    world.integration_parameters.num_solver_iterations = 1;
    world.integration_parameters.num_internal_pgs_iterations = SOLVER_PASSES;
    // Rapier softens contacts in proportion to the bodies' effective mass: at its default
    // 30 Hz a 15 g finger pressed by the hand's 20 N sinks 1.1 cm into what it grips; at
    // 300 Hz (ω Δt = 1.9 at 1 kHz, within the implicit formulation's range) 0.2 mm.
    world
        .integration_parameters
        .contact_softness
        .natural_frequency = CONTACT_FREQUENCY;
    world
}

/// The arm: per joint (in the model's order) its body with the joint's inertia, the
/// colliders of the links it carries, and the multibody joint to its parent.
fn insert_arm(
    world: &mut PhysicsWorld,
    robot: &spin_scene::RobotModel,
    base: RigidBodyHandle,
) -> ArmBodies {
    let model = &robot.robot;
    let mut bodies: ArmBodies = Vec::new();
    for joint in model.joints() {
        let body = world.insert_body(joint_body(joint));
        insert_link_colliders(world, robot, bodies.len(), body);
        let parent = joint.parent.map_or(base, |p| bodies[p].0);
        let handle = world
            .insert_multibody_joint(parent, body, multibody_joint(joint))
            .expect("a tree: every joint has one parent");
        bodies.push((body, parent, handle));
    }
    bodies
}

/// A dynamic body with the joint's inertia (the URDF's, about the body's COM).
fn joint_body(joint: &spin_model::Joint) -> RigidBodyBuilder {
    let inertia = &joint.inertia;
    let mass = inertia.mass.max(1e-6);
    let com = inertia.first_moment / mass;
    // Inertia about the COM: I_c = I_o − m (|c|² 1 − c cᵀ).
    let ic = inertia.rot_origin
        - (nalgebra::Matrix3::identity() * com.norm_squared() - com * com.transpose()) * mass;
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
        ))
}

/// The collision geometry of every link rigidly attached to joint `j`, massless, on `body`
/// (a cylinder as a prism, a mesh as its convex hull, [`spin_scene::spheres::CollisionHull`]).
fn insert_link_colliders(
    world: &mut PhysicsWorld,
    robot: &spin_scene::RobotModel,
    j: usize,
    body: RigidBodyHandle,
) {
    let model = &robot.robot;
    for hull in &robot.hulls {
        let link = &model.links()[hull.link];
        if link.joint != Some(j) {
            continue;
        }
        let points: Vec<Vector> = hull.points.iter().map(v).collect();
        if let Some(c) = ColliderBuilder::convex_hull(&points) {
            world.insert_collider(
                c.density(0.0)
                    .position(pose(&link.placement.compose(&hull.origin)))
                    .active_hooks(SPECULATIVE_CUT),
                Some(body),
            );
        }
    }
    for link in model.links().iter().filter(|l| l.joint == Some(j)) {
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
                    let Some(prism) = ColliderBuilder::convex_hull(&prism(*radius, length / 2.0))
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
                spin_model::Geometry::Mesh { .. } => continue, // its hull, above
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
}

/// The multibody joint of a model joint: one free axis (angular or linear), the URDF
/// limits as its stops, no contacts across it.
fn multibody_joint(joint: &spin_model::Joint) -> GenericJointBuilder {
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
    data
}

/// Each target's object: a dynamic body at its first part, the parts attached.
fn insert_objects(world: &mut PhysicsWorld, scene: &Scene) -> Vec<Object> {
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
                world.insert_collider(
                    with_mass(c, &part.shape, share).friction(t.object_friction),
                    Some(body),
                );
            }
        }
        objects.push(Object {
            target: i,
            name: t.name.clone(),
            body,
            rest_z: frame.trans.z,
        });
    }
    objects
}

/// An object part's collider with its `share` of the object's mass. The prism standing in
/// for a cylinder carries the cylinder's inertia (axial ½ m r², transverse m (3 r² + h²)/12,
/// principal axes its own): parry 0.31 computes the prism's with the axial value about a
/// horizontal axis (a spin about the upright axis came out 1.57 J instead of 0.68). Other
/// shapes take theirs from rapier for their share.
fn with_mass(c: ColliderBuilder, shape: &Shape, share: f64) -> ColliderBuilder {
    match shape {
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
    }
}
