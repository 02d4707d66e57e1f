//! Task maps of the leaves built on the kinematics of `spin-model`: value, Jacobian and
//! curvature `J̇ q̇` (the task acceleration at `q̈ = 0`). Each is checked against finite
//! differences along `q(t) = q + t q̇` in this crate's tests.

use nalgebra::{Matrix3, Matrix3xX, Vector3};
use spin_model::spatial::skew;
use spin_scene::geometry::Proximity;

/// Axis map `n = R e_k` of a frame with angular Jacobian `J_ω`, angular velocity `ω` and
/// angular drift `α` (the angular part of its `J̇ q̇`): returns `(n, ṅ, J̇q̇)` and writes
/// `J = −[n]× J_ω` to `jac`; `ṅ = ω × n`, `J̇q̇ = α × n + ω × (ω × n)`.
pub fn axis(
    rot: &Matrix3<f64>,
    k: usize,
    jac_ang: &Matrix3xX<f64>,
    omega: &Vector3<f64>,
    alpha: &Vector3<f64>,
    jac: &mut Matrix3xX<f64>,
) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let n: Vector3<f64> = rot.column(k).into();
    let n_dot = omega.cross(&n);
    jac.gemm(1.0, &skew(&(-n)), jac_ang, 0.0);
    (n, n_dot, alpha.cross(&n) + omega.cross(&n_dot))
}

/// Distance map of a sphere centre `c` to an obstacle part: `J = nᵀ J_c` (returned as the
/// per-column values through `row`), `ḋ = nᵀ ċ`, `J̇q̇ = nᵀ (J̇_c q̇) + ċᵀ H ċ` (the second
/// term is the normal's turning, `ṅ = H ċ`).
pub fn obstacle_distance(
    prox: &Proximity,
    c_dot: &Vector3<f64>,
    c_jdqd: &Vector3<f64>,
) -> (f64, f64) {
    (
        prox.normal.dot(c_dot),
        prox.normal.dot(c_jdqd) + c_dot.dot(&(prox.hessian * c_dot)),
    )
}

/// Distance map between two spheres, `d = ‖c_i − c_j‖ − r_i − r_j`, from `Δ = c_i − c_j` and
/// its rate `Δ̇` and drift `Δ̈₀`: returns `(n, ḋ, J̇q̇)` with `n = Δ/‖Δ‖`, `ḋ = nᵀ Δ̇`,
/// `J̇q̇ = nᵀ Δ̈₀ + (‖Δ̇‖² − (nᵀΔ̇)²)/‖Δ‖`; the Jacobian is `nᵀ (J_i − J_j)`.
pub fn sphere_distance(
    delta: &Vector3<f64>,
    delta_dot: &Vector3<f64>,
    delta_drift: &Vector3<f64>,
) -> (Vector3<f64>, f64, f64) {
    let rho = delta.norm();
    let n = delta / rho;
    let rate = n.dot(delta_dot);
    (
        n,
        rate,
        n.dot(delta_drift) + (delta_dot.norm_squared() - rate * rate) / rho,
    )
}
