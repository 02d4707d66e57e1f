//! The statistics of a within-subjects study, as the field reports them: the Friedman test
//! over the conditions, Wilcoxon signed-rank post-hoc tests between pairs of conditions with
//! Holm's correction, and their effect sizes (Kendall's W; the matched-pairs rank-biserial
//! correlation). Each follows SciPy's definition (`scipy.stats.friedmanchisquare`,
//! `scipy.stats.wilcoxon` with its defaults), and the tests hold them to SciPy 1.17's values,
//! written in as numbers. The χ² distribution is `statrs`', the normal tail musl's `erfc` (`libm`).

use statrs::distribution::{ChiSquared, ContinuousCDF};

/// Mid-ranks (from 1) of `v`, ties given the mean of the ranks they span, and Σ(t³ − t) over
/// the tie groups (the tie corrections' term).
fn ranks(v: &[f64]) -> (Vec<f64>, f64) {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut ties = 0.0;
    let mut i = 0;
    while i < order.len() {
        let mut j = i + 1;
        while j < order.len() && v[order[j]] == v[order[i]] {
            j += 1;
        }
        let mid = (i + j + 1) as f64 / 2.0; // the mean of ranks i+1 ..= j
        for &k in &order[i..j] {
            r[k] = mid;
        }
        let t = (j - i) as f64;
        ties += t * t * t - t;
        i = j;
    }
    (r, ties)
}

/// A Friedman test's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Friedman {
    /// χ²_F, tie-corrected.
    pub statistic: f64,
    /// Its p-value (χ² with k − 1 degrees of freedom).
    pub p: f64,
    /// Kendall's W = χ²_F / (n (k − 1)), from 0 (no agreement) to 1.
    pub kendall_w: f64,
}

/// The Friedman test of `blocks` (n participants, each a row of the k conditions' values):
/// ranks within each row, χ²_F = [12/(n k (k+1)) Σ_j R_j² − 3 n (k+1)] / C with the tie
/// correction C = 1 − Σ(t³ − t) / (n k (k² − 1)). `None` with fewer than 2 rows or 3
/// conditions, rows of unequal length, a non-finite value, or every row all ties.
pub fn friedman(blocks: &[Vec<f64>]) -> Option<Friedman> {
    let n = blocks.len();
    let k = blocks.first()?.len();
    if n < 2
        || k < 3
        || blocks
            .iter()
            .any(|b| b.len() != k || b.iter().any(|x| !x.is_finite()))
    {
        return None;
    }
    let mut rank_sums = vec![0.0; k];
    let mut ties = 0.0;
    for b in blocks {
        let (r, t) = ranks(b);
        for (s, x) in rank_sums.iter_mut().zip(r) {
            *s += x;
        }
        ties += t;
    }
    let (nf, kf) = (n as f64, k as f64);
    let c = 1.0 - ties / (nf * kf * (kf * kf - 1.0));
    if c <= 0.0 {
        return None;
    }
    let ssr: f64 = rank_sums.iter().map(|r| r * r).sum();
    let statistic = (12.0 / (nf * kf * (kf + 1.0)) * ssr - 3.0 * nf * (kf + 1.0)) / c;
    let chi2 = ChiSquared::new(kf - 1.0).ok()?;
    Some(Friedman {
        statistic,
        p: chi2.sf(statistic),
        kendall_w: statistic / (nf * (kf - 1.0)),
    })
}

/// How a Wilcoxon p-value was found (SciPy's `method="auto"` choice).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PMethod {
    /// The exact null distribution of W⁺ over integer ranks (no ties, no zeros, n ≤ 50).
    Exact,
    /// Every sign assignment of the actual (mid-)ranks enumerated: with ties or zeros, for
    /// up to 13 pairs.
    Permutation,
    /// The normal approximation with the tie correction, no continuity correction.
    Asymptotic,
}

/// A Wilcoxon signed-rank test's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wilcoxon {
    /// min(W⁺, W⁻): the smaller of the signed rank sums (SciPy's two-sided statistic).
    pub statistic: f64,
    /// Its two-sided p-value.
    pub p: f64,
    /// The matched-pairs rank-biserial correlation (W⁺ − W⁻)/(W⁺ + W⁻), in [−1, 1]:
    /// positive when `x` tends to exceed `y`.
    pub rank_biserial: f64,
    /// Pairs with a non-zero difference (those ranked).
    pub n: usize,
    /// How `p` was found.
    pub method: PMethod,
}

/// The two-sided Wilcoxon signed-rank test of the pairs (x_i, y_i), as `scipy.stats.wilcoxon`
/// with its defaults (`zero_method="wilcox"`: zero differences dropped; no continuity
/// correction; `method="auto"`): with no ties and no zeros and n ≤ 50 pairs, the exact
/// distribution of W⁺; else with at most 13 pairs (zeros included), every sign assignment
/// of the mid-ranks (p = 2 min(P(T ≤ W⁺), P(T ≥ W⁺)), counted with SciPy's relative
/// tolerance 100 ε); else z = (W⁺ − n(n+1)/4) / σ, σ² = n(n+1)(2n+1)/24 − Σ(t³ − t)/48.
/// `None` for unequal lengths, non-finite values, or no non-zero difference.
pub fn wilcoxon(x: &[f64], y: &[f64]) -> Option<Wilcoxon> {
    if x.len() != y.len() || x.iter().chain(y).any(|v| !v.is_finite()) {
        return None;
    }
    let all: Vec<f64> = x.iter().zip(y).map(|(a, b)| a - b).collect();
    let d: Vec<f64> = all.iter().copied().filter(|d| *d != 0.0).collect();
    let n = d.len();
    if n == 0 {
        return None;
    }
    let (r, ties) = ranks(&d.iter().map(|v| v.abs()).collect::<Vec<_>>());
    let w_plus: f64 = r
        .iter()
        .zip(&d)
        .filter(|(_, d)| **d > 0.0)
        .map(|(r, _)| r)
        .sum();
    let total = (n * (n + 1)) as f64 / 2.0;
    let w_minus = total - w_plus;
    let method = if ties == 0.0 && n == all.len() && n <= 50 {
        PMethod::Exact
    } else if all.len() <= 13 {
        PMethod::Permutation
    } else {
        PMethod::Asymptotic
    };
    let p = match method {
        PMethod::Exact => {
            // counts[s]: the subsets of {1..n} whose sum is s, i.e. the sign assignments
            // with W⁺ = s.
            let max = n * (n + 1) / 2;
            let mut counts = vec![0.0f64; max + 1];
            counts[0] = 1.0;
            for rank in 1..=n {
                for s in (rank..=max).rev() {
                    counts[s] += counts[s - rank];
                }
            }
            let below: f64 = counts[..=w_plus.min(w_minus) as usize].iter().sum();
            2.0 * below / 2f64.powi(n as i32)
        }
        PMethod::Permutation => {
            let gamma = 100.0 * f64::EPSILON * w_plus.abs();
            let (mut le, mut ge) = (0u32, 0u32);
            for signs in 0u32..(1 << n) {
                let t: f64 = (0..n).filter(|i| signs >> i & 1 == 1).map(|i| r[i]).sum();
                le += u32::from(t <= w_plus + gamma);
                ge += u32::from(t >= w_plus - gamma);
            }
            2.0 * f64::from(le.min(ge)) / f64::from(1u32 << n)
        }
        PMethod::Asymptotic => {
            let nf = n as f64;
            let var = nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - ties / 48.0;
            let z = (w_plus.min(w_minus) - nf * (nf + 1.0) / 4.0) / var.sqrt();
            // 2 Φ(z) for z ≤ 0, as erfc(−z/√2): musl's erfc (the `libm` crate), within an
            // ulp or two; statrs' normal CDF is 4e-11 off here, which SciPy's is not.
            libm::erfc(-z / std::f64::consts::SQRT_2)
        }
    };
    Some(Wilcoxon {
        statistic: w_plus.min(w_minus),
        p: p.min(1.0),
        rank_biserial: (w_plus - w_minus) / total,
        n,
        method,
    })
}

/// Holm's step-down correction of the p-values (as `statsmodels`'
/// `multipletests(method="holm")`): sorted ascending, the i-th (from 0) of m becomes
/// max over j ≤ i of min(1, (m − j) p_(j)). Returned in the given order.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut adjusted = vec![0.0; m];
    let mut running: f64 = 0.0;
    for (i, &k) in order.iter().enumerate() {
        running = running.max(((m - i) as f64 * p[k]).min(1.0));
        adjusted[k] = running;
    }
    adjusted
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative agreement: SciPy's values are printed to 17 significant digits; ours differ
    /// by the order of summation (a few ulp) and the χ² tail's series (statrs' regularised
    /// gamma, ~1e-14 relative); the normal tail is musl's erfc, as SciPy's. 1e-12 bounds
    /// that arithmetic with room.
    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1e-300)
    }

    #[test]
    fn friedman_matches_scipy() {
        // scipy.stats.friedmanchisquare(*zip(*blocks)).
        let blocks = vec![
            vec![10.0, 12.0, 9.0],
            vec![11.0, 14.0, 10.5],
            vec![9.5, 13.0, 9.0],
            vec![12.0, 12.5, 11.0],
            vec![8.0, 11.0, 8.5],
            vec![10.0, 10.0, 9.0],
        ];
        let f = friedman(&blocks).unwrap();
        assert!(close(f.statistic, SCIPY_FRIEDMAN_1.0), "{f:?}");
        assert!(close(f.p, SCIPY_FRIEDMAN_1.1), "{f:?}");
        assert!(close(f.kendall_w, SCIPY_FRIEDMAN_1.0 / (6.0 * 2.0)));
        // Four conditions, no ties.
        let blocks = vec![
            vec![1.0, 2.0, 3.0, 4.0],
            vec![2.0, 1.0, 4.0, 3.0],
            vec![1.0, 3.0, 2.0, 4.0],
            vec![1.5, 2.5, 4.5, 3.5],
            vec![4.0, 1.0, 2.0, 3.0],
        ];
        let f = friedman(&blocks).unwrap();
        assert!(close(f.statistic, SCIPY_FRIEDMAN_2.0), "{f:?}");
        assert!(close(f.p, SCIPY_FRIEDMAN_2.1), "{f:?}");
        assert!(friedman(&blocks[..1]).is_none());
        assert!(friedman(&[vec![1.0, 1.0, 1.0], vec![2.0, 2.0, 2.0]]).is_none());
    }

    #[test]
    fn wilcoxon_matches_scipy_exact_and_asymptotic() {
        // scipy.stats.wilcoxon(x, y): exact (n ≤ 50, no ties, no zeros).
        let x = [1.83, 0.50, 1.62, 2.48, 1.68, 1.88, 1.55, 3.06, 1.30];
        let y = [0.878, 0.647, 0.598, 2.05, 1.06, 1.29, 1.06, 3.15, 1.29];
        let w = wilcoxon(&x, &y).unwrap();
        assert_eq!(w.method, PMethod::Exact);
        assert_eq!(w.statistic, SCIPY_WILCOXON_EXACT.0);
        assert!(close(w.p, SCIPY_WILCOXON_EXACT.1), "{w:?}");
        // (W⁺ − W⁻)/(W⁺ + W⁻) with W⁻ = 5 of 45.
        assert!(close(w.rank_biserial, (40.0 - 5.0) / 45.0));
        // Ties and a zero in 8 pairs: the zero dropped, every sign assignment enumerated.
        let x = [3.0, 5.0, 2.0, 4.0, 6.0, 4.0, 7.0, 5.0];
        let y = [2.0, 3.0, 2.0, 2.0, 3.0, 5.0, 4.0, 3.0];
        let w = wilcoxon(&x, &y).unwrap();
        assert_eq!((w.method, w.n), (PMethod::Permutation, 7));
        assert_eq!(w.statistic, SCIPY_WILCOXON_TIES.0);
        assert!(close(w.p, SCIPY_WILCOXON_TIES.1), "{w:?}");
        // 16 pairs with ties: the normal approximation with the tie term.
        let x: Vec<f64> = (0..16).map(|i| f64::from(i % 5) + 1.0).collect();
        let y: Vec<f64> = (0..16)
            .map(|i| f64::from(i % 3) * 0.5 + f64::from(i % 2))
            .collect();
        let w = wilcoxon(&x, &y).unwrap();
        assert_eq!(w.method, PMethod::Asymptotic);
        assert_eq!(w.statistic, SCIPY_WILCOXON_ASYMPTOTIC.0);
        assert!(close(w.p, SCIPY_WILCOXON_ASYMPTOTIC.1), "{w:?}");
        assert!(wilcoxon(&[1.0], &[1.0]).is_none());
    }

    #[test]
    fn holm_matches_statsmodels() {
        // statsmodels.stats.multitest.multipletests(p, method="holm")[1].
        let p = [0.01, 0.04, 0.03, 0.005];
        let want = [0.03, 0.06, 0.06, 0.02];
        for (a, b) in holm(&p).iter().zip(want) {
            assert!((a - b).abs() < 1e-15, "{a} vs {b}");
        }
        assert_eq!(holm(&[0.6, 0.9]), vec![1.0, 1.0]);
    }

    // SciPy 1.17.1's values (statistic, p), printed with repr().
    const SCIPY_FRIEDMAN_1: (f64, f64) = (9.652173913043478, 0.008017834095185418);
    const SCIPY_FRIEDMAN_2: (f64, f64) = (6.11999999999999, 0.10591570391413119);
    const SCIPY_WILCOXON_EXACT: (f64, f64) = (5.0, 0.0390625);
    const SCIPY_WILCOXON_TIES: (f64, f64) = (1.5, 0.046875);
    const SCIPY_WILCOXON_ASYMPTOTIC: (f64, f64) = (3.5, 0.002055272871422492);
}
