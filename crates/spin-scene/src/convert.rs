//! The one place where nalgebra (SPIN) and glamx (parry3d-f64) vectors meet.

use nalgebra::Vector3;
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

/// SPIN transform → parry pose.
pub fn pose_to_parry(x: &spin_model::spatial::Se3) -> parry3d_f64::math::Pose {
    use parry3d_f64::math::{Mat3, Pose, Rot3};
    let r = &x.rot;
    let m = Mat3::from_cols(
        Vector::new(r[(0, 0)], r[(1, 0)], r[(2, 0)]),
        Vector::new(r[(0, 1)], r[(1, 1)], r[(2, 1)]),
        Vector::new(r[(0, 2)], r[(1, 2)], r[(2, 2)]),
    );
    Pose::from_parts(to_parry(&x.trans), Rot3::from_mat3(&m))
}
