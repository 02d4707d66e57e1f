//! The belief over "the operator wants control" and the grasp goals, updated by entropic
//! mirror descent (the paper's eq. 3; DESIGN §6).
//!
//! Hypotheses are `user` (index 0, when modelled) and one per goal. At each update, with the
//! time `Δt` since the previous one:
//!
//! 1. **prediction** `b̂ = (1 − λΔt) b + λΔt u` (a sticky Markov chain, `u` uniform);
//! 2. **likelihood** `ℓ_z = exp(−β Δt J_z)` from per-hypothesis costs `J_z`;
//! 3. **update** `b_η ∝ b^{1−η} b̂^η ℓ^η`, then a floor `b_z ≥ f` (projection onto the floored
//!    simplex). `η` is fixed, or the largest `η ∈ (0, 1]` with `KL(b_η ‖ b) ≤ ε Δt`, found by
//!    bisection (`KL` is non-decreasing in `η`: its derivative is `η·Var_{b_η}[log(b̂ℓ/b)] ≥ 0`);
//!    the floor is applied inside the bisection, so the bound holds for the belief used.
//!
//! `β`, `λ` and `ε` are per second, so the filter agrees at any update rate.

/// How the step size η is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepSize {
    /// A fixed η ∈ (0, 1].
    Fixed(f64),
    /// The largest η with `KL(b_η ‖ b_{t−1}) ≤ ε Δt`, ε per second.
    KlBound(f64),
}

/// Filter parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeliefParams {
    /// Likelihood temperature β (1/s).
    pub beta: f64,
    /// Switching rate λ of the sticky prediction (1/s).
    pub switch_rate: f64,
    /// Step-size rule.
    pub step: StepSize,
    /// Floor on every hypothesis' probability (against runaway confidence).
    pub floor: f64,
}

/// A belief over `n` hypotheses, on the probability simplex with every entry ≥ the floor.
#[derive(Clone, Debug, PartialEq)]
pub struct Belief {
    probs: Vec<f64>,
    /// Scratch for the bisection (no allocation per update).
    trial: Vec<f64>,
    log_target: Vec<f64>,
    /// The η used by the last update.
    pub last_eta: f64,
}

/// `KL(p ‖ q) = Σ p log(p/q)`.
pub fn kl(p: &[f64], q: &[f64]) -> f64 {
    p.iter()
        .zip(q)
        .filter(|(a, _)| **a > 0.0)
        .map(|(a, b)| a * (a / b).ln())
        .sum()
}

/// Projects `p` (on the simplex) onto `{p ≥ floor}`: entries below the floor are raised to it
/// and the others scaled down together until none falls below; idempotent on feasible input.
pub fn apply_floor(p: &mut [f64], floor: f64) {
    let n = p.len() as f64;
    let floor = floor.min(1.0 / n);
    loop {
        let (low, mass_high): (usize, f64) =
            p.iter().fold(
                (0, 0.0),
                |(k, m), &x| if x <= floor { (k + 1, m) } else { (k, m + x) },
            );
        if low == 0 {
            return;
        }
        let free = 1.0 - low as f64 * floor;
        let scale = if mass_high > 0.0 {
            free / mass_high
        } else {
            0.0
        };
        let mut changed = false;
        for x in p.iter_mut() {
            if *x <= floor {
                *x = floor;
            } else {
                *x *= scale;
                changed |= *x < floor;
            }
        }
        if !changed {
            return;
        }
    }
}

impl Belief {
    /// The uniform belief over `n ≥ 1` hypotheses.
    pub fn uniform(n: usize) -> Self {
        assert!(n >= 1, "a belief needs a hypothesis");
        Belief {
            probs: vec![1.0 / n as f64; n],
            trial: vec![0.0; n],
            log_target: vec![0.0; n],
            last_eta: 0.0,
        }
    }

    /// The probabilities.
    pub fn probs(&self) -> &[f64] {
        &self.probs
    }

    /// Resets to uniform.
    pub fn reset(&mut self) {
        let n = self.probs.len() as f64;
        self.probs.iter_mut().for_each(|p| *p = 1.0 / n);
        self.last_eta = 0.0;
    }

    /// Prediction only (no evidence: input under the deadband, or none): `b ← floor(b̂)`.
    pub fn predict(&mut self, params: &BeliefParams, dt: f64) {
        let stay = (1.0 - params.switch_rate * dt).clamp(0.0, 1.0);
        let n = self.probs.len() as f64;
        for p in self.probs.iter_mut() {
            *p = stay * *p + (1.0 - stay) / n;
        }
        apply_floor(&mut self.probs, params.floor);
        self.last_eta = 0.0;
    }

    /// One mirror-descent update with per-hypothesis costs `cost[z]` (`ℓ_z = e^{−βΔt J_z}`).
    pub fn update(&mut self, params: &BeliefParams, dt: f64, cost: &[f64]) {
        assert_eq!(cost.len(), self.probs.len(), "one cost per hypothesis");
        let stay = (1.0 - params.switch_rate * dt).clamp(0.0, 1.0);
        let n = self.probs.len() as f64;
        for ((t, p), c) in self.log_target.iter_mut().zip(&self.probs).zip(cost) {
            let predicted = stay * p + (1.0 - stay) / n;
            *t = predicted.ln() - params.beta * dt * c;
        }
        let eta = match params.step {
            StepSize::Fixed(eta) => eta,
            StepSize::KlBound(eps) => {
                let bound = eps * dt;
                if self.trial_kl(1.0, params.floor) <= bound {
                    1.0
                } else {
                    let (mut lo, mut hi) = (0.0, 1.0);
                    for _ in 0..50 {
                        let mid = 0.5 * (lo + hi);
                        if self.trial_kl(mid, params.floor) <= bound {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    lo
                }
            }
        };
        self.trial_kl(eta, params.floor);
        self.probs.copy_from_slice(&self.trial);
        self.last_eta = eta;
    }

    /// An exact Bayes step with the log-likelihoods `log_likelihood`: `b ∝ b ℓ`, then the
    /// floor — for evidence the filter does not infer but is told (an explicit selection,
    /// [`crate::confirmation`]), so neither tempered by η nor held to the KL bound.
    pub fn condition(&mut self, log_likelihood: &[f64], floor: f64) {
        assert_eq!(
            log_likelihood.len(),
            self.probs.len(),
            "one value per hypothesis"
        );
        for ((t, p), l) in self
            .log_target
            .iter_mut()
            .zip(&self.probs)
            .zip(log_likelihood)
        {
            *t = p.ln() + l;
        }
        self.trial_kl(1.0, floor);
        self.probs.copy_from_slice(&self.trial);
    }

    /// Writes the floored `b_η` into `trial` and returns `KL(trial ‖ b)`.
    fn trial_kl(&mut self, eta: f64, floor: f64) -> f64 {
        let mut max = f64::NEG_INFINITY;
        for ((t, p), target) in self.trial.iter_mut().zip(&self.probs).zip(&self.log_target) {
            *t = (1.0 - eta) * p.ln() + eta * target;
            max = max.max(*t);
        }
        let mut sum = 0.0;
        for t in self.trial.iter_mut() {
            *t = (*t - max).exp();
            sum += *t;
        }
        self.trial.iter_mut().for_each(|t| *t /= sum);
        apply_floor(&mut self.trial, floor);
        kl(&self.trial, &self.probs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn params(step: StepSize) -> BeliefParams {
        BeliefParams {
            beta: 5.0,
            switch_rate: 0.1,
            step,
            floor: 1e-3,
        }
    }

    proptest! {
        /// Belief on the simplex, floor kept, KL bound kept at every constrained update.
        #[test]
        fn simplex_floor_and_kl_bound(costs in prop::collection::vec(prop::collection::vec(0.0..3.0f64, 5), 1..60), dt in 0.001..0.1f64, eps in 0.01..2.0f64) {
            let p = params(StepSize::KlBound(eps));
            let mut b = Belief::uniform(5);
            for c in &costs {
                let before = b.probs().to_vec();
                b.update(&p, dt, c);
                let s: f64 = b.probs().iter().sum();
                prop_assert!((s - 1.0).abs() < 1e-12, "sum {s}");
                prop_assert!(b.probs().iter().all(|&x| x >= p.floor - 1e-15 && x.is_finite()));
                prop_assert!(kl(b.probs(), &before) <= eps * dt * (1.0 + 1e-9) + 1e-15, "KL {} > {}", kl(b.probs(), &before), eps * dt);
            }
        }
    }

    proptest! {
        /// An exact step keeps the simplex and the floor, and where the floor does not bind
        /// moves every log-odds by exactly the difference of the log-likelihoods.
        #[test]
        fn conditioning_is_bayes_rule_on_the_floored_simplex(start in prop::collection::vec(0.0..3.0f64, 4), log_l in prop::collection::vec(-8.0..0.0f64, 4)) {
            let mut b = Belief::uniform(4);
            b.update(&params(StepSize::Fixed(1.0)), 0.1, &start);
            let before = b.probs().to_vec();
            b.condition(&log_l, 1e-3);
            let after = b.probs();
            prop_assert!((after.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            prop_assert!(after.iter().all(|&x| x >= 1e-3 - 1e-15));
            if after.iter().all(|&x| x > 1e-3) {
                for i in 1..4 {
                    let moved = (after[i] / after[0]).ln() - (before[i] / before[0]).ln();
                    // A few roundings of logs and exponentials of magnitude ≤ 14.
                    prop_assert!((moved - (log_l[i] - log_l[0])).abs() < 1e-12, "{moved}");
                }
            }
        }
    }

    #[test]
    fn no_evidence_only_diffuses_towards_uniform() {
        let p = params(StepSize::KlBound(1.0));
        let mut b = Belief::uniform(4);
        b.update(&p, 0.1, &[3.0, 0.0, 3.0, 3.0]);
        let peaked = b.probs().to_vec();
        for _ in 0..100 {
            let before = b.probs().to_vec();
            b.predict(&p, 0.01);
            // Entropy never decreases under the uniform-mixing prediction.
            let h = |q: &[f64]| -q.iter().map(|x| x * x.ln()).sum::<f64>();
            assert!(h(b.probs()) >= h(&before) - 1e-12);
        }
        assert!(b.probs()[1] < peaked[1]);
    }

    #[test]
    fn consistent_evidence_concentrates_the_belief() {
        let p = params(StepSize::KlBound(2.0));
        let mut b = Belief::uniform(5);
        for _ in 0..100 {
            b.update(&p, 0.01, &[1.0, 1.5, 0.0, 1.8, 2.0]);
        }
        assert!(b.probs()[2] > 0.6, "{:?}", b.probs());
    }

    #[test]
    fn floor_projection_is_idempotent_and_on_the_simplex() {
        let mut p = vec![0.97, 0.0, 0.03, 0.0];
        apply_floor(&mut p, 0.05);
        assert!(
            (p.iter().sum::<f64>() - 1.0).abs() < 1e-12 && p.iter().all(|&x| x >= 0.05 - 1e-15)
        );
        let q = p.clone();
        apply_floor(&mut p, 0.05);
        assert_eq!(p, q);
    }
}
