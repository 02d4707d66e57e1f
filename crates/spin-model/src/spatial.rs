//! Spatial algebra (Featherstone, *Rigid Body Dynamics Algorithms*, 2008, ch. 2).
//!
//! Conventions, used throughout the crate:
//! - [`Se3`] `{rot: R, trans: p}` maps coordinates of a child frame to its parent:
//!   `x_parent = R x_child + p`.
//! - [`Motion`] is a spatial velocity or acceleration `(ω, v)`: angular part and the linear
//!   velocity of the point at the frame origin, both in that frame's axes.
//! - [`Force`] is a spatial force `(n, f)`: moment about the frame origin and force.
//! - [`Inertia`] stores the linear ("dynamic parameter") form `(m, h = m c, I_O)` with `I_O`
//!   the rotational inertia about the frame origin, so sums of inertias are plain sums.

use nalgebra::{Matrix3, Matrix4, Vector3};

/// Skew-symmetric matrix `[a]×` with `[a]× b = a × b`.
#[inline]
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// A rigid transform in SE(3): rotation matrix and translation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Se3 {
    /// Rotation `R` (child axes expressed in the parent).
    pub rot: Matrix3<f64>,
    /// Translation `p` (child origin in parent coordinates).
    pub trans: Vector3<f64>,
}

impl Default for Se3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl Se3 {
    /// The identity transform.
    #[inline]
    pub fn identity() -> Self {
        Self {
            rot: Matrix3::identity(),
            trans: Vector3::zeros(),
        }
    }

    /// Builds a transform from a rotation and a translation.
    #[inline]
    pub fn new(rot: Matrix3<f64>, trans: Vector3<f64>) -> Self {
        Self { rot, trans }
    }

    /// URDF `<origin xyz rpy>`: `R = Rz(yaw) Ry(pitch) Rx(roll)` (fixed-axis X-Y-Z, as in
    /// the URDF specification and `urdf_dom`).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Self {
            rot: rotation_from_rpy(rpy),
            trans: Vector3::from(xyz),
        }
    }

    /// Composition `self * other` (apply `other` first).
    #[inline]
    pub fn compose(&self, other: &Se3) -> Se3 {
        Se3 {
            rot: self.rot * other.rot,
            trans: self.rot * other.trans + self.trans,
        }
    }

    /// Inverse transform.
    #[inline]
    pub fn inverse(&self) -> Se3 {
        let rt = self.rot.transpose();
        Se3 {
            rot: rt,
            trans: -(rt * self.trans),
        }
    }

    /// Maps a point from child to parent coordinates.
    #[inline]
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rot * p + self.trans
    }

    /// Motion in child coordinates → the same motion in parent coordinates.
    #[inline]
    pub fn act_motion(&self, m: &Motion) -> Motion {
        let ang = self.rot * m.ang;
        Motion {
            ang,
            lin: self.rot * m.lin + self.trans.cross(&ang),
        }
    }

    /// Motion in parent coordinates → the same motion in child coordinates.
    #[inline]
    pub fn inv_act_motion(&self, m: &Motion) -> Motion {
        Motion {
            ang: self.rot.tr_mul(&m.ang),
            lin: self.rot.tr_mul(&(m.lin - self.trans.cross(&m.ang))),
        }
    }

    /// Force in child coordinates → the same force in parent coordinates (`Xᵀ f`).
    #[inline]
    pub fn act_force(&self, f: &Force) -> Force {
        let lin = self.rot * f.lin;
        Force {
            ang: self.rot * f.ang + self.trans.cross(&lin),
            lin,
        }
    }

    /// The homogeneous 4×4 matrix `[R p; 0 1]`.
    pub fn to_homogeneous(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rot);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.trans);
        m
    }
}

/// `R = Rz(y) Ry(p) Rx(r)` for URDF roll-pitch-yaw angles.
pub fn rotation_from_rpy(rpy: [f64; 3]) -> Matrix3<f64> {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// URDF roll-pitch-yaw of a rotation, the inverse of [`rotation_from_rpy`]: pitch in
/// [−π/2, π/2]; at gimbal lock (|pitch| = π/2) roll is set to 0 and yaw absorbs it.
pub fn rpy_from_rotation(r: &Matrix3<f64>) -> [f64; 3] {
    let pitch = (-r[(2, 0)]).atan2((r[(0, 0)].powi(2) + r[(1, 0)].powi(2)).sqrt());
    if (r[(0, 0)].abs() + r[(1, 0)].abs()) < 1e-12 {
        // cos(pitch) = 0: only yaw − roll (or yaw + roll) is defined.
        return [0.0, pitch, (-r[(0, 1)]).atan2(r[(1, 1)])];
    }
    [
        r[(2, 1)].atan2(r[(2, 2)]),
        pitch,
        r[(1, 0)].atan2(r[(0, 0)]),
    ]
}

/// Rotation by angle `θ` about the unit axis `a` (Rodrigues):
/// `R = I + sin θ [a]× + (1 − cos θ) [a]×²`.
#[inline]
pub fn axis_angle_rotation(a: &Vector3<f64>, sin: f64, cos: f64) -> Matrix3<f64> {
    let k = 1.0 - cos;
    let (x, y, z) = (a.x, a.y, a.z);
    Matrix3::new(
        cos + k * x * x,
        k * x * y - sin * z,
        k * x * z + sin * y,
        k * x * y + sin * z,
        cos + k * y * y,
        k * y * z - sin * x,
        k * x * z - sin * y,
        k * y * z + sin * x,
        cos + k * z * z,
    )
}

/// Spatial motion vector `(ω, v)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// Angular velocity ω.
    pub ang: Vector3<f64>,
    /// Linear velocity of the point at the frame origin.
    pub lin: Vector3<f64>,
}

impl Motion {
    /// The zero motion.
    #[inline]
    pub fn zero() -> Self {
        Self::default()
    }

    /// Builds a motion from angular and linear parts.
    #[inline]
    pub fn new(ang: Vector3<f64>, lin: Vector3<f64>) -> Self {
        Self { ang, lin }
    }

    /// `self * s` for a scalar `s`.
    #[inline]
    pub fn scale(&self, s: f64) -> Motion {
        Motion {
            ang: self.ang * s,
            lin: self.lin * s,
        }
    }

    /// `self + o`.
    #[inline]
    pub fn add(&self, o: &Motion) -> Motion {
        Motion {
            ang: self.ang + o.ang,
            lin: self.lin + o.lin,
        }
    }

    /// Spatial cross product for motions, `self ×ᵐ m = (ω×ω', ω×v' + v×ω')`.
    #[inline]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            ang: self.ang.cross(&m.ang),
            lin: self.ang.cross(&m.lin) + self.lin.cross(&m.ang),
        }
    }

    /// Spatial cross product with a force, `self ×* f = (ω×n + v×f, ω×f)`.
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            ang: self.ang.cross(&f.ang) + self.lin.cross(&f.lin),
            lin: self.ang.cross(&f.lin),
        }
    }

    /// The power pairing `m · f = ω·n + v·f`.
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.ang.dot(&f.ang) + self.lin.dot(&f.lin)
    }
}

/// Spatial force vector `(n, f)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Force {
    /// Moment about the frame origin.
    pub ang: Vector3<f64>,
    /// Force.
    pub lin: Vector3<f64>,
}

impl Force {
    /// The zero force.
    #[inline]
    pub fn zero() -> Self {
        Self::default()
    }

    /// `self + o`.
    #[inline]
    pub fn add(&self, o: &Force) -> Force {
        Force {
            ang: self.ang + o.ang,
            lin: self.lin + o.lin,
        }
    }

    /// `self * s` for a scalar `s`.
    #[inline]
    pub fn scale(&self, s: f64) -> Force {
        Force {
            ang: self.ang * s,
            lin: self.lin * s,
        }
    }
}

/// Spatial inertia of a rigid body in linear form: mass `m`, first moment `h = m c`
/// (`c` the centre of mass) and rotational inertia `I_O` about the frame origin.
///
/// As a 6×6 matrix (angular rows first): `[[I_O, [h]×], [[h]×ᵀ, m·1]]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// Mass m (kg).
    pub mass: f64,
    /// First moment h = m c (kg·m).
    pub first_moment: Vector3<f64>,
    /// Rotational inertia about the frame origin (kg·m²).
    pub rot_origin: Matrix3<f64>,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::zero()
    }
}

impl Inertia {
    /// A massless body.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            first_moment: Vector3::zeros(),
            rot_origin: Matrix3::zeros(),
        }
    }

    /// From mass, centre of mass `c` and the rotational inertia `I_c` about the centre of
    /// mass (all in this frame's axes): `I_O = I_c + m (|c|² 1 − c cᵀ)` (parallel axis).
    pub fn from_com(mass: f64, com: Vector3<f64>, rot_com: Matrix3<f64>) -> Self {
        let i_o =
            rot_com + (Matrix3::identity() * com.norm_squared() - com * com.transpose()) * mass;
        Self {
            mass,
            first_moment: com * mass,
            rot_origin: i_o,
        }
    }

    /// `I v`: `n = I_O ω + h × v`, `f = m v + ω × h` (`f` is the linear momentum m·v_c).
    #[inline]
    pub fn mul_motion(&self, v: &Motion) -> Force {
        Force {
            ang: self.rot_origin * v.ang + self.first_moment.cross(&v.lin),
            lin: v.lin * self.mass + v.ang.cross(&self.first_moment),
        }
    }

    /// `self + o` (inertias of rigidly joined bodies in the same frame add).
    #[inline]
    pub fn add(&self, o: &Inertia) -> Inertia {
        Inertia {
            mass: self.mass + o.mass,
            first_moment: self.first_moment + o.first_moment,
            rot_origin: self.rot_origin + o.rot_origin,
        }
    }

    /// The inertia expressed in the parent frame of `x` (`Xᵀ I X` for the motion transform X
    /// parent→child): `h' = R h + m p`, `I_O' = R I_O Rᵀ + (m|p|² + 2 h_r·p) 1 − (m p pᵀ + h_r pᵀ
    /// + p h_rᵀ)` with `h_r = R h`.
    #[inline]
    pub fn transformed_by(&self, x: &Se3) -> Inertia {
        let h_r = x.rot * self.first_moment;
        let p = &x.trans;
        let outer = p * (p * self.mass + h_r).transpose() + h_r * p.transpose();
        let diag = self.mass * p.norm_squared() + 2.0 * h_r.dot(p);
        Inertia {
            mass: self.mass,
            first_moment: h_r + p * self.mass,
            rot_origin: x.rot * self.rot_origin * x.rot.transpose() + Matrix3::identity() * diag
                - outer,
        }
    }

    /// The 6×6 form used by the articulated-body algorithm.
    #[inline]
    pub fn to_articulated(&self) -> ArticulatedInertia {
        ArticulatedInertia {
            aa: self.rot_origin,
            al: skew(&self.first_moment),
            ll: Matrix3::identity() * self.mass,
        }
    }
}

/// A general symmetric 6×6 spatial inertia `[[A, B], [Bᵀ, C]]` (articulated-body inertia),
/// stored as its three 3×3 blocks: `aa` = A (angular–angular), `al` = B, `ll` = C.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArticulatedInertia {
    /// Angular–angular block A.
    pub aa: Matrix3<f64>,
    /// Angular–linear block B.
    pub al: Matrix3<f64>,
    /// Linear–linear block C.
    pub ll: Matrix3<f64>,
}

impl Default for ArticulatedInertia {
    fn default() -> Self {
        Self {
            aa: Matrix3::zeros(),
            al: Matrix3::zeros(),
            ll: Matrix3::zeros(),
        }
    }
}

impl ArticulatedInertia {
    /// `I m = (A ω + B v, Bᵀ ω + C v)`.
    #[inline]
    pub fn mul_motion(&self, m: &Motion) -> Force {
        Force {
            ang: self.aa * m.ang + self.al * m.lin,
            lin: self.al.tr_mul(&m.ang) + self.ll * m.lin,
        }
    }

    /// `self += o`.
    #[inline]
    pub fn add_assign(&mut self, o: &ArticulatedInertia) {
        self.aa += o.aa;
        self.al += o.al;
        self.ll += o.ll;
    }

    /// `self − U Uᵀ / d` for a force-like column `U` (the ABA projection).
    #[inline]
    pub fn sub_outer(&self, u: &Force, inv_d: f64) -> ArticulatedInertia {
        let ua = u.ang * inv_d;
        let ul = u.lin * inv_d;
        ArticulatedInertia {
            aa: self.aa - ua * u.ang.transpose(),
            al: self.al - ua * u.lin.transpose(),
            ll: self.ll - ul * u.lin.transpose(),
        }
    }

    /// Expresses the inertia in the parent frame of `x` (`Xᵀ I X`): rotate the blocks, then
    /// shift the origin by `p` with `P = [p]×`:
    /// `B' = B + P C`, `A' = A + P Bᵀ − B' P`, `C' = C`.
    #[inline]
    pub fn transformed_by(&self, x: &Se3) -> ArticulatedInertia {
        let r = &x.rot;
        let a = r * self.aa * r.transpose();
        let b = r * self.al * r.transpose();
        let c = r * self.ll * r.transpose();
        let p = skew(&x.trans);
        let b2 = b + p * c;
        ArticulatedInertia {
            aa: a + p * b.transpose() - b2 * p,
            al: b2,
            ll: c,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpy_round_trips() {
        for rpy in [
            [0.3, -0.2, 0.7],
            [-2.9, 1.2, 3.0],
            [0.0, 0.0, 0.0],
            [1.0, -1.5, -2.0],
        ] {
            let back = rpy_from_rotation(&rotation_from_rpy(rpy));
            for k in 0..3 {
                assert!((back[k] - rpy[k]).abs() < 1e-12, "{rpy:?} -> {back:?}");
            }
        }
        // Gimbal lock: the angles differ but the rotation is the same.
        let r = rotation_from_rpy([0.4, std::f64::consts::FRAC_PI_2, 0.1]);
        assert!((rotation_from_rpy(rpy_from_rotation(&r)) - r).amax() < 1e-12);
    }

    #[test]
    fn inertia_transform_matches_the_6x6_congruence() {
        // Xᵀ I X computed through the articulated (6×6 block) form and the compact form agree.
        let i = Inertia::from_com(
            1.3,
            Vector3::new(0.1, -0.2, 0.05),
            Matrix3::new(
                0.02, 0.001, -0.002, 0.001, 0.03, 0.003, -0.002, 0.003, 0.025,
            ),
        );
        let x = Se3::from_xyz_rpy([0.3, -0.1, 0.2], [0.5, -0.4, 1.2]);
        let a = i.transformed_by(&x).to_articulated();
        let b = i.to_articulated().transformed_by(&x);
        assert!(
            (a.aa - b.aa).amax() < 1e-15
                && (a.al - b.al).amax() < 1e-15
                && (a.ll - b.ll).amax() < 1e-15
        );
        // And a spatial force computed in the child then moved equals one computed in the parent.
        let v = Motion::new(Vector3::new(0.3, -1.0, 0.2), Vector3::new(-0.5, 0.1, 0.9));
        let f_child = x.act_force(&i.mul_motion(&v));
        let f_parent = i.transformed_by(&x).mul_motion(&x.act_motion(&v));
        assert!(
            (f_child.ang - f_parent.ang).amax() < 1e-15
                && (f_child.lin - f_parent.lin).amax() < 1e-15
        );
    }
}
