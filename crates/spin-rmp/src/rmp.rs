//! RMP algebra in natural form: pullback of task-space RMPs to joint space and the resolve.
//!
//! For a leaf with task map `x = φ(q)`, Jacobian `J` and curvature term `J̇ q̇`, weight `w`:
//!
//! ```text
//! f_q += w Jᵀ (f − M J̇q̇)        M_q += w Jᵀ M J          (Cheng et al., RMPflow, eq. 8)
//! q̈ = (M_q + λ I)⁻¹ f_q          (Cholesky; λ grows ×10 if the factorisation fails)
//! ```
//!
//! A weight scales `f` and `M` together: it is the exponent of the leaf's Gibbs factor in the
//! product of experts, so `w = 0` removes the leaf and `w = 1` leaves it as it is.

use nalgebra::storage::Storage;
use nalgebra::{
    DMatrix, DVector, DimName, Dyn, Matrix, Matrix3, Matrix3xX, Matrix6, Matrix6xX, Vector3,
    Vector6, U1,
};

/// The joint-space RMP being accumulated, and the resolve's scratch.
#[derive(Clone, Debug)]
pub struct JointRmp {
    /// `f_q`.
    pub f: DVector<f64>,
    /// `M_q` (symmetric).
    pub m: DMatrix<f64>,
    /// Cholesky factor scratch.
    chol: DMatrix<f64>,
    /// `M J` scratch for 3-D pullbacks.
    mj: Matrix3xX<f64>,
    /// `M J` scratch for 6-D pullbacks.
    mj6: Matrix6xX<f64>,
}

/// What the last resolve did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ResolveReport {
    /// The regulariser λ used.
    pub regularization: f64,
    /// Whether λ had to grow beyond its starting value (a singular or indefinite metric).
    pub grew: bool,
    /// Whether q̈ was scaled down to the acceleration bound.
    pub clipped: bool,
    /// Whether q̈ was then clamped on some joint so that `q̇ + q̈ Δt` stays within the joint's
    /// velocity limit ([`crate::Policy::finish`]).
    pub speed_limited: bool,
}

impl JointRmp {
    /// Buffers for `n` joints.
    pub fn new(n: usize) -> Self {
        JointRmp {
            f: DVector::zeros(n),
            m: DMatrix::zeros(n, n),
            chol: DMatrix::zeros(n, n),
            mj: Matrix3xX::zeros(n),
            mj6: Matrix6xX::zeros(n),
        }
    }

    /// Clears the accumulated RMP.
    pub fn clear(&mut self) {
        self.f.fill(0.0);
        self.m.fill(0.0);
    }

    /// Adds a joint-space diagonal leaf on joint `i`: `f_i += w m a`, `M_ii += w m`.
    #[inline]
    pub fn add_joint(&mut self, i: usize, w: f64, a: f64, m: f64) {
        self.f[i] += w * m * a;
        self.m[(i, i)] += w * m;
    }

    /// Adds a 1-D leaf with Jacobian row `j` (as a slice of length n), curvature `jdqd`,
    /// acceleration `a`, metric `m`: `f += w jᵀ m (a − j̇q̇)`, `M += w m j jᵀ`.
    #[inline]
    pub fn add_scalar(&mut self, j: &[f64], jdqd: f64, w: f64, a: f64, m: f64) {
        let g = w * m * (a - jdqd);
        let wm = w * m;
        for c in 0..j.len() {
            if j[c] == 0.0 {
                continue;
            }
            self.f[c] += j[c] * g;
            let s = wm * j[c];
            for (r, jr) in j.iter().enumerate() {
                self.m[(r, c)] += s * jr;
            }
        }
    }

    /// Adds a 3-D leaf in natural form `(f, M)` with Jacobian `J` (3 × n) and curvature `J̇q̇`:
    /// `f_q += w Jᵀ (f − M J̇q̇)`, `M_q += w Jᵀ M J`.
    pub fn add_natural3(
        &mut self,
        j: &Matrix3xX<f64>,
        jdqd: &Vector3<f64>,
        w: f64,
        f: &Vector3<f64>,
        m: &Matrix3<f64>,
    ) {
        if w == 0.0 {
            return;
        }
        let g = (f - m * jdqd) * w;
        self.mj.gemm(w, m, j, 0.0);
        pull_back(&mut self.f, &mut self.m, j, &g, &self.mj);
    }

    /// Adds a 6-D RMP whose curvature term is already folded into its force, with Jacobian
    /// `J` (6 × n): `f_q += Jᵀ f`, `M_q += Jᵀ M J` (a link's spheres gathered at its origin).
    pub fn add_pulled6(&mut self, j: &Matrix6xX<f64>, f: &Vector6<f64>, m: &Matrix6<f64>) {
        // M J column by column (nalgebra's gemm hands 6 × 6 · 6 × n to matrixmultiply, whose
        // packing buffers allocate).
        for c in 0..j.ncols() {
            let col = m * j.fixed_view::<6, 1>(0, c);
            self.mj6.set_column(c, &col);
        }
        pull_back(&mut self.f, &mut self.m, j, f, &self.mj6);
    }

    /// Solves `(M_q + λ I) q̈ = f_q` into `qdd`, then bounds `|q̈_i| ≤ max_acc` by scaling the
    /// whole vector (keeping its direction). `lambda0` is relative to `max(1, max_i M_ii)`.
    pub fn resolve(&mut self, lambda0: f64, max_acc: f64, qdd: &mut DVector<f64>) -> ResolveReport {
        let n = self.f.len();
        let scale = (0..n).map(|i| self.m[(i, i)]).fold(1.0f64, f64::max);
        let mut lambda = lambda0 * scale;
        let mut report = ResolveReport::default();
        let mut solved = false;
        for _ in 0..9 {
            self.chol.copy_from(&self.m);
            for i in 0..n {
                self.chol[(i, i)] += lambda;
            }
            if cholesky_in_place(&mut self.chol) {
                solved = true;
                break;
            }
            lambda = if lambda > 0.0 {
                lambda * 10.0
            } else {
                1e-12 * scale
            };
            report.grew = true;
        }
        report.regularization = lambda;
        if !solved || self.f.iter().any(|v| !v.is_finite()) {
            qdd.fill(0.0);
            report.clipped = true;
            return report;
        }
        qdd.copy_from(&self.f);
        cholesky_solve(&self.chol, qdd);
        let peak = qdd.amax();
        if peak.is_nan() || peak > max_acc {
            if peak.is_finite() {
                *qdd *= max_acc / peak;
            } else {
                qdd.fill(0.0);
            }
            report.clipped = true;
        }
        report
    }
}

/// The pullback of a `D`-dimensional RMP whose force `g` already holds its weight and
/// curvature term and whose `M J` (`D × n`, weighted) is precomputed: `f_q += Jᵀ g` and
/// `M_q += Jᵀ (M J)`, the lower triangle computed and mirrored (`M_q` stays exactly
/// symmetric). Shared by [`JointRmp::add_natural3`] and [`JointRmp::add_pulled6`]; it writes
/// only into `f_q` and `M_q`, so it allocates nothing.
#[inline]
fn pull_back<D, SJ, SG, SM>(
    f_q: &mut DVector<f64>,
    m_q: &mut DMatrix<f64>,
    j: &Matrix<f64, D, Dyn, SJ>,
    g: &Matrix<f64, D, U1, SG>,
    mj: &Matrix<f64, D, Dyn, SM>,
) where
    D: DimName,
    SJ: Storage<f64, D, Dyn>,
    SG: Storage<f64, D, U1>,
    SM: Storage<f64, D, Dyn>,
{
    let n = j.ncols();
    for c in 0..n {
        let jc = j.column(c);
        f_q[c] += jc.dot(g);
        let mjc = mj.column(c);
        for r in c..n {
            let v = j.column(r).dot(&mjc);
            m_q[(r, c)] += v;
            if r != c {
                m_q[(c, r)] += v;
            }
        }
    }
}

/// In-place Cholesky `A = L Lᵀ` of a symmetric matrix (lower triangle written; the strict
/// upper triangle is left as is). Returns false at a non-positive pivot.
fn cholesky_in_place(a: &mut DMatrix<f64>) -> bool {
    let n = a.nrows();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let l = d.sqrt();
        a[(j, j)] = l;
        for i in j + 1..n {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = s / l;
        }
    }
    true
}

/// Solves `L Lᵀ x = b` in place (`b` becomes `x`).
fn cholesky_solve(l: &DMatrix<f64>, b: &mut DVector<f64>) {
    let n = b.len();
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[(i, k)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[(k, i)] * b[k];
        }
        b[i] = s / l[(i, i)];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolve_matches_a_dense_solve() {
        let n = 5;
        let mut rmp = JointRmp::new(n);
        let a = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) % 5) as f64 - 2.0);
        rmp.m = &a * a.transpose() + DMatrix::identity(n, n);
        rmp.f = DVector::from_fn(n, |i, _| i as f64 - 1.5);
        let mut qdd = DVector::zeros(n);
        let report = rmp.resolve(0.0, 1e9, &mut qdd);
        let expected = rmp.m.clone().lu().solve(&rmp.f).unwrap();
        assert!((qdd - expected).amax() < 1e-12);
        assert!(!report.grew && !report.clipped);
    }

    #[test]
    fn singular_metric_grows_the_regulariser_and_stays_finite() {
        let mut rmp = JointRmp::new(3);
        rmp.f = DVector::from_vec(vec![1.0, 2.0, 3.0]);
        let mut qdd = DVector::zeros(3);
        let report = rmp.resolve(0.0, 50.0, &mut qdd);
        // M = 0 fails the factorisation at λ = 0; the first growth is λ = 1e-12 · scale
        // (scale = max(1, max diag M) = 1), which factorises: q̈ = f / 1e-12, peak 3e12.
        assert!(report.grew && report.regularization == 1e-12, "{report:?}");
        // The bound scales that solve down to a peak of exactly 50, keeping its direction:
        // q̈ = f · 50/3 (the only rounding is the scale's, a few ulp: 1e-12 relative).
        assert!(report.clipped);
        let expected = DVector::from_vec(vec![50.0 / 3.0, 100.0 / 3.0, 50.0]);
        assert!((&qdd - &expected).amax() < 50.0 * 1e-12, "{qdd:?}");
    }

    /// The acceleration bound scales the solve only when its peak exceeds the bound: below
    /// (or at) it the solve is returned untouched and not reported clipped; above, it is the
    /// solve times `max_acc / peak`, same direction, peak = the bound.
    #[test]
    fn the_acceleration_bound_acts_only_above_it() {
        let mut rmp = JointRmp::new(3);
        // Square diagonal entries: the Cholesky factor (2, 4, 1) and both substitutions are
        // exact in binary, so M⁻¹ f = (0.5, −2, 1.5) exactly (peak 2) and `==` is fair.
        rmp.m = DMatrix::from_diagonal(&DVector::from_vec(vec![4.0, 16.0, 1.0]));
        rmp.f = DVector::from_vec(vec![2.0, -32.0, 1.5]);
        let free = DVector::from_vec(vec![0.5, -2.0, 1.5]);
        let mut qdd = DVector::zeros(3);
        for max_acc in [1e9, 3.0, 2.0] {
            let report = rmp.resolve(0.0, max_acc, &mut qdd);
            assert!(!report.clipped && !report.grew, "{max_acc}: {report:?}");
            assert_eq!(qdd, free, "bound {max_acc} not active: the solve itself");
        }
        let report = rmp.resolve(0.0, 1.0, &mut qdd);
        assert!(report.clipped && !report.grew);
        // Scaled by 1/2 (exact): (0.25, −1, 0.75).
        assert_eq!(qdd, DVector::from_vec(vec![0.25, -1.0, 0.75]));
        // A non-finite force is never a solve: zero, reported clipped.
        rmp.f[1] = f64::NAN;
        let report = rmp.resolve(0.0, 1.0, &mut qdd);
        assert!(report.clipped && qdd.iter().all(|v| *v == 0.0));
    }

    #[test]
    fn natural3_pullback_equals_the_formula() {
        let n = 4;
        let j = Matrix3xX::from_fn(n, |i, k| (i as f64 + 1.0) * 0.3 - k as f64 * 0.2);
        let m = Matrix3::new(2.0, 0.1, 0.0, 0.1, 3.0, 0.2, 0.0, 0.2, 1.0);
        let f = Vector3::new(1.0, -2.0, 0.5);
        let jd = Vector3::new(0.1, 0.2, -0.3);
        let mut rmp = JointRmp::new(n);
        rmp.add_natural3(&j, &jd, 0.7, &f, &m);
        let jt = j.transpose();
        assert!((&rmp.f - &jt * (f - m * jd) * 0.7).amax() < 1e-14);
        assert!((&rmp.m - &jt * m * &j * 0.7).amax() < 1e-14);
        let row: Vec<f64> = (0..n).map(|c| j[(0, c)]).collect();
        let mut s = JointRmp::new(n);
        s.add_scalar(&row, 0.1, 0.7, 2.0, 3.0);
        let jr = DVector::from_vec(row);
        assert!((&s.m - &jr * jr.transpose() * 2.1).amax() < 1e-14);
    }

    #[test]
    fn pulled6_pullback_equals_the_formula() {
        let n = 5;
        let j = Matrix6xX::from_fn(n, |i, k| (i as f64 + 1.0) * 0.25 - k as f64 * 0.15);
        let a = Matrix6::from_fn(|i, k| ((i * 5 + k * 3) % 7) as f64 * 0.1 - 0.3);
        let m = a * a.transpose() + Matrix6::identity();
        let f = Vector6::new(1.0, -2.0, 0.5, 0.3, -0.1, 0.8);
        let mut rmp = JointRmp::new(n);
        rmp.add_pulled6(&j, &f, &m);
        let jt = j.transpose();
        assert!((&rmp.f - &jt * f).amax() < 1e-13);
        assert!((&rmp.m - &jt * m * &j).amax() < 1e-13);
        assert_eq!(
            rmp.m,
            rmp.m.transpose(),
            "the pulled-back metric is exactly symmetric"
        );
    }
}
