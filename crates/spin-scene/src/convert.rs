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
