//! The one place where SPIN's nalgebra types meet the others: glamx's (parry3d-f64, and
//! rapier3d-f64, which shares parry's math types), and quaternions for viewers (Rerun).
//!
//! Rotation matrices are converted in closed form (Shepperd's method), not by nalgebra's
//! `UnitQuaternion::from_matrix`, an iterative fit to a tolerance (the one of nalgebra 0.30,
//! which k used, turned the half turn of every tool-down grasp into the identity: issue 11).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use parry3d_f64::math::Vector;

/// nalgebra → parry.
#[inline]
pub fn to_parry(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

/// parry → nalgebra.
#[inline]
pub fn from_parry(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// A rotation matrix as a unit quaternion, exactly (nalgebra's `from_rotation_matrix`:
/// Shepperd's method on the largest of the trace and the diagonal).
pub fn quaternion(r: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r))
}

/// SPIN rotation matrix → parry (and rapier) rotation, exactly (glam's `from_mat3`, the
/// same method as [`quaternion`]).
pub fn rotation_to_parry(r: &Matrix3<f64>) -> parry3d_f64::math::Rot3 {
    use parry3d_f64::math::{Mat3, Rot3};
    let m = Mat3::from_cols(
        Vector::new(r[(0, 0)], r[(1, 0)], r[(2, 0)]),
        Vector::new(r[(0, 1)], r[(1, 1)], r[(2, 1)]),
        Vector::new(r[(0, 2)], r[(1, 2)], r[(2, 2)]),
    );
    Rot3::from_mat3(&m)
}

/// SPIN transform → parry (and rapier) pose.
pub fn pose_to_parry(x: &spin_model::spatial::Se3) -> parry3d_f64::math::Pose {
    parry3d_f64::math::Pose::from_parts(to_parry(&x.trans), rotation_to_parry(&x.rot))
}

#[cfg(test)]
mod tests {
    use super::*;
    use spin_model::lie::so3_exp;
    use std::f64::consts::PI;

    /// Every rotation, half turns about each axis and about diagonals included, maps vectors
    /// as its matrix does (to rounding: a quaternion's entries are square roots of sums of
    /// matrix entries, a few ulp each, and the probe is of norm < 1).
    #[test]
    fn rotations_convert_exactly_half_turns_included() {
        let axes = [
            Vector3::x(),
            Vector3::y(),
            Vector3::z(),
            Vector3::new(1.0, 1.0, 0.0).normalize(),
            Vector3::new(1.0, -2.0, 3.0).normalize(),
        ];
        let probe = Vector3::new(0.3, -0.7, 0.5);
        for axis in axes {
            for angle in [0.0, 0.4, PI / 2.0, 3.0, PI - 1e-9, PI] {
                let r = so3_exp(&(axis * angle));
                let by_quaternion = quaternion(&r) * probe;
                let by_parry = from_parry(rotation_to_parry(&r) * to_parry(&probe));
                let want = r * probe;
                assert!((by_quaternion - want).norm() < 1e-14, "{axis} {angle}");
                assert!((by_parry - want).norm() < 1e-14, "{axis} {angle}");
            }
        }
        // Tool-down grasps (a half turn about x, then a yaw) at the yaws issue 14 lists.
        for yaw in [-PI / 2.0, 1.0, 2.0, 3.10] {
            let r = so3_exp(&(Vector3::z() * yaw)) * so3_exp(&(Vector3::x() * PI));
            assert!(
                (quaternion(&r) * probe - r * probe).norm() < 1e-14,
                "yaw {yaw}"
            );
            let p = from_parry(rotation_to_parry(&r) * to_parry(&probe));
            assert!((p - r * probe).norm() < 1e-14, "yaw {yaw}");
        }
    }
}
