//! The checks that a step stayed physical: no deep penetration, no body faster than the
//! scene can drive it, no energy gained that no work explains.

use super::*;

impl RapierSim {
    /// Kinetic plus gravitational energy of every dynamic body, plus the drives' rotors'
    /// `Σ ½ armature_j q̇_j²` (J): the joint torques' work feeds those too.
    pub(super) fn mechanical_energy(&self) -> f64 {
        let g = self.world.gravity;
        let dt = self.dt;
        let rotors: f64 = self
            .model
            .joints()
            .iter()
            .zip(&self.state.qd)
            .map(|(j, v)| 0.5 * j.armature * v * v)
            .sum();
        self.world
            .rigid_bodies()
            .filter(|(_, b)| b.is_dynamic())
            .map(|(_, b)| b.kinetic_energy() + b.gravitational_potential_energy(dt, g))
            .sum::<f64>()
            + rotors
    }

    /// [`Fault::Physics`] when two colliders interpenetrate by more than
    /// [`MAX_PENETRATION`] (the solver keeps resting contacts within about 1 mm) or an object
    /// moves faster than [`MAX_OBJECT_SPEED`] (nothing in a table-top scene throws things at
    /// that speed: a step that does has exploded).
    pub(super) fn check_physics(&self) -> Result<(), Fault> {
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
    pub(super) fn body_name(&self, b: RigidBodyHandle) -> String {
        if let Some(j) = self.bodies.iter().position(|(h, _, _)| *h == b) {
            return format!("link of joint '{}'", self.model.joints()[j].name);
        }
        self.objects
            .iter()
            .find(|o| o.body == b)
            .map_or("a body".to_string(), |o| format!("object '{}'", o.name))
    }

    /// Whether two of the hand's bodies (its finger joints' links, and the links the hand
    /// hangs from, one of which carries a claw's fixed jaw) touch `object` from opposite
    /// sides: two contacts, each with a point at or inside the surface (the solver also keeps
    /// points up to [`SPECULATIVE_GAP`] apart, which push nothing), whose normals from the
    /// object towards each body are more than 120° apart ([`OPPOSED_COS`]). That is a pinch
    /// whatever the hand's mechanism: the two fingers of a parallel hand, a linkage's two
    /// fingers (its knuckles touch nothing), a claw's jaw and its fixed jaw; a finger on a
    /// side and the palm on top are not one.
    pub(super) fn pinches(&self, object: RigidBodyHandle) -> bool {
        let normals = || self.hand_contact_normals(object);
        normals().enumerate().any(|(k, (a, na))| {
            normals()
                .skip(k + 1)
                .any(|(b, nb)| a != b && na.dot(nb) < OPPOSED_COS)
        })
    }

    /// Per touching contact of the hand's bodies (`hand_bodies`) with `object`: the body, and
    /// the contact normal pointing from the object towards it.
    pub(super) fn hand_contact_normals(
        &self,
        object: RigidBodyHandle,
    ) -> impl Iterator<Item = (RigidBodyHandle, Vector)> + '_ {
        self.hand_bodies.iter().flat_map(move |&b| {
            self.world.bodies[b].colliders().iter().flat_map(move |&c| {
                self.world.contact_pairs_with(c).flat_map(move |pair| {
                    let other = if pair.collider1 == c {
                        pair.collider2
                    } else {
                        pair.collider1
                    };
                    let on_object =
                        self.world.colliders.get(other).and_then(|o| o.parent()) == Some(object);
                    let manifolds = if on_object {
                        pair.solver_manifolds()
                    } else {
                        &[]
                    };
                    manifolds
                        .iter()
                        .filter(|m| m.data.solver_contacts.iter().any(|p| p.dist <= 0.0))
                        // A manifold's normal points from its first body to its second.
                        .map(move |m| {
                            let sign = if m.data.rigid_body1 == Some(b) {
                                -1.0
                            } else {
                                1.0
                            };
                            (b, m.data.normal * sign)
                        })
                })
            })
        })
    }

    /// [`Fault::Physics`] when the bodies' energy grew by more than the work done on them
    /// allows ([`MAX_ENERGY_GAIN`]); keeps the new energy.
    pub(super) fn check_energy(&mut self) -> Result<(), Fault> {
        let mut work = 0.0;
        for j in 0..self.state.q.len() {
            let dq = self.state.q[j] - self.q_before[j];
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
