//! Explicit target selection, E-SPIN's: the operator *says* which target, and what they say
//! enters the belief as evidence, not as a mode switch. (Walker et al. 2024, "Fast
//! Explicit-Input Assistance for Teleoperation in Clutter", found operators prefer explicit
//! selection where goals are many; here it is one more likelihood, so the operator can say
//! "that one" and still override it by moving away.)
//!
//! **Which target.** A press of `confirm` selects the target the operator points at
//! ([`pointed_target`]): the one whose grasp point is nearest in angle to the pointing ray from
//! the tool — along the operator's commanded linear velocity while they push (the target they
//! are heading to), else along the tool's approach axis (the target it points at). The
//! teleop status line shows that target before the press, as a cursor. A press of `cycle`
//! selects the target after the selected one (or the first, without a selection) in the order
//! of the goal belief taken at the first press of a run of cycle presses (a run lasts while
//! each press comes within [`CYCLE_RUN`] decay times of the one before), so repeated presses
//! visit every target once: "not that one, the next most likely".
//!
//! **The evidence.** A selection of target `k` at time `t_c` adds the cost rate
//! `γ(t) = (S/T) e^{−(t − t_c)/T}` to every goal hypothesis but `k`, and gives the `user`
//! hypothesis the goals' mean likelihood under the belief, `Σ_g b_g ℓ_g / Σ_g b_g`, so that
//! `P(user)` is unchanged: the press says which target, not who should drive (that stays the
//! tracking deficit's evidence); the mass it takes from the other goals goes to `k` alone. Over an update interval `[t₀, t₁]` the likelihood is the
//! exact integral, `log ℓ_z = −S (e^{−(t₀ − t_c)/T} − e^{−(t₁ − t_c)/T})` for `z ≠ k`, so the
//! log-odds of `k` over each other goal rise by `S` in all, at any update rate: 63 % of it
//! after `T`, 95 % after `3T` (`S` = `strength`, `T` = `decay` of `[confirmation]`). It is an
//! exact Bayes step ([`Belief::condition`](crate::belief::Belief::condition)) outside the KL
//! bound: that bound limits how fast the filter trusts its *model* of the operator, and a press
//! is the operator's word. A later selection replaces an earlier one. Moving away overrides it
//! as it overrides any belief: the goal costs of the motion, and `user` gaining on the tracking
//! deficit, at the KL bound's pace.

use nalgebra::Vector3;

/// A commanded linear velocity slower than this (m/s) does not point: below it the ray is the
/// tool's approach axis. (Half the speed of the default mapping's deadband edge, 0.05 of
/// 0.15 m/s.)
pub const POINTING_SPEED: f64 = 0.005;

/// A cycle press continues a run of cycle presses while it comes within this many decay
/// times of the previous one (the previous selection's evidence is then 95 % given).
pub const CYCLE_RUN: f64 = 3.0;

/// The `[confirmation]` parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConfirmationParams {
    /// `S`: the log-odds (nats) a selection gives its target over each other goal, in all.
    pub strength: f64,
    /// `T`: the time constant (s) over which that evidence is given.
    pub decay: f64,
}

/// An explicit selection by the operator: a button or key press, at one control step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Selection {
    /// The target pointed at ([`pointed_target`]).
    Confirm,
    /// The next target in the belief's order.
    Cycle,
}

/// The target the operator points at from a tool at `tool` with approach axis `axis`: the one
/// of `grasp_points` nearest in angle to the ray along `velocity` (the operator's commanded
/// linear velocity, base frame) when it is at least [`POINTING_SPEED`], else along `axis`; a grasp
/// point at the tool is nearest; ties go to the lower index. `None` without targets.
pub fn pointed_target(
    tool: &Vector3<f64>,
    axis: &Vector3<f64>,
    velocity: &Vector3<f64>,
    grasp_points: &[Vector3<f64>],
) -> Option<usize> {
    let ray = if velocity.norm() >= POINTING_SPEED {
        velocity.normalize()
    } else {
        axis.normalize()
    };
    let cosine = |g: &Vector3<f64>| {
        let d = g - tool;
        let n = d.norm();
        if n < 1e-9 {
            1.0
        } else {
            ray.dot(&d) / n
        }
    };
    (0..grasp_points.len()).fold(None, |best: Option<usize>, i| match best {
        Some(b) if cosine(&grasp_points[b]) >= cosine(&grasp_points[i]) => Some(b),
        _ => Some(i),
    })
}

/// The selection in force and the cycle run, allocation-free after [`Confirmations::new`].
#[derive(Clone, Debug, PartialEq)]
pub struct Confirmations {
    /// The selected target and when it was selected.
    selected: Option<(usize, f64)>,
    /// Until when the selection's evidence has been given (s).
    given_until: f64,
    /// The targets in the belief's order at the first press of the current cycle run.
    ring: Vec<usize>,
    /// When the last cycle press came (s).
    last_cycle: Option<f64>,
}

impl Confirmations {
    /// None yet, for `targets` targets.
    pub fn new(targets: usize) -> Confirmations {
        Confirmations {
            selected: None,
            given_until: 0.0,
            ring: Vec::with_capacity(targets),
            last_cycle: None,
        }
    }

    /// Forgets every selection (a new episode).
    pub fn reset(&mut self) {
        self.selected = None;
        self.ring.clear();
        self.last_cycle = None;
    }

    /// The selected target and when it was selected.
    pub fn selected(&self) -> Option<(usize, f64)> {
        self.selected
    }

    /// Selects by `selection` at time `t`: `pointed` is the target pointed at now, `goals` the
    /// goal belief (one entry per target) for the order of a cycle, `decay` the evidence's `T`.
    pub fn press(
        &mut self,
        selection: Selection,
        t: f64,
        pointed: Option<usize>,
        goals: &[f64],
        decay: f64,
    ) {
        let target = match selection {
            Selection::Confirm => pointed,
            Selection::Cycle => {
                let continues = self
                    .last_cycle
                    .is_some_and(|at| t - at <= CYCLE_RUN * decay)
                    && !self.ring.is_empty();
                self.last_cycle = Some(t);
                if !continues {
                    self.ring.clear();
                    self.ring.extend(0..goals.len());
                    // Most likely first, ties in index order (an unstable sort allocates
                    // nothing; the index breaks the ties).
                    self.ring
                        .sort_unstable_by(|&a, &b| goals[b].total_cmp(&goals[a]).then(a.cmp(&b)));
                }
                let current = self
                    .selected
                    .and_then(|(k, _)| self.ring.iter().position(|&r| r == k));
                match current {
                    Some(p) => self.ring.get((p + 1) % self.ring.len()).copied(),
                    None => self.ring.first().copied(),
                }
            }
        };
        if let Some(k) = target {
            self.selected = Some((k, t));
            self.given_until = t;
        }
    }

    /// The selection's evidence from where it was last given to `t`: the selected target and
    /// the log-likelihood `−S (e^{−(t₀ − t_c)/T} − e^{−(t − t_c)/T})` of every other goal
    /// (module docs), and marks it given. `None` without a selection.
    pub fn evidence(&mut self, t: f64, p: &ConfirmationParams) -> Option<(usize, f64)> {
        let (k, at) = self.selected?;
        let t0 = self.given_until.max(at);
        let t1 = t.max(t0);
        self.given_until = t1;
        let left = |s: f64| (-(s - at) / p.decay).exp();
        Some((k, -p.strength * (left(t0) - left(t1))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points() -> Vec<Vector3<f64>> {
        vec![
            Vector3::new(0.5, 0.2, 0.0),
            Vector3::new(0.5, 0.0, 0.0),
            Vector3::new(0.5, -0.2, 0.0),
        ]
    }

    #[test]
    fn the_pointed_target_is_along_the_push_else_along_the_approach_axis() {
        let tool = Vector3::new(0.5, 0.0, 0.3);
        let down = Vector3::new(0.0, 0.0, -1.0);
        let still = Vector3::zeros();
        assert_eq!(pointed_target(&tool, &down, &still, &points()), Some(1));
        let left = Vector3::new(0.0, 0.1, -0.1);
        assert_eq!(pointed_target(&tool, &down, &left, &points()), Some(0));
        let right = Vector3::new(0.0, -0.1, -0.1);
        assert_eq!(pointed_target(&tool, &down, &right, &points()), Some(2));
        // Below the speed the push is no direction.
        assert_eq!(
            pointed_target(&tool, &down, &(left * 0.03), &points()),
            Some(1)
        );
        assert_eq!(pointed_target(&tool, &down, &left, &[]), None);
        // At a grasp point, that target.
        let at = points()[2];
        assert_eq!(pointed_target(&at, &down, &left, &points()), Some(2));
    }

    #[test]
    fn the_evidence_integrates_to_the_strength_at_any_update_rate() {
        let p = ConfirmationParams {
            strength: 5.0,
            decay: 0.3,
        };
        for dt in [0.001, 0.01, 0.07] {
            let mut c = Confirmations::new(3);
            assert_eq!(c.evidence(0.0, &p), None);
            c.press(Selection::Confirm, 1.0, Some(2), &[0.3, 0.3, 0.4], p.decay);
            let mut total = 0.0;
            let mut t = 1.0;
            while t < 1.0 + 20.0 * p.decay {
                t += dt;
                let (k, log_l) = c.evidence(t, &p).unwrap();
                assert_eq!(k, 2);
                total += log_l;
            }
            // The sum telescopes to −S (1 − e^{−(t − 1)/T}) up to rounding (n ≤ 6000 terms
            // of magnitude ≤ S, each exact to a few ulps: 6000 · 4 · 1e-16 · 5 ≈ 1e-11).
            let expected = -5.0 * (1.0 - (-(t - 1.0) / p.decay).exp());
            assert!(
                (total - expected).abs() < 1e-11,
                "dt {dt}: {total} vs {expected}"
            );
            assert!(
                expected < -5.0 * (1.0 - 1e-8),
                "nearly all of S given: {expected}"
            );
            // After one decay time, 1 − e^{−1} of it.
            let mut c = Confirmations::new(3);
            c.press(Selection::Confirm, 0.0, Some(0), &[0.3, 0.3, 0.4], p.decay);
            let (_, first) = c.evidence(0.3, &p).unwrap();
            assert!((first + 5.0 * (1.0 - (-1.0f64).exp())).abs() < 1e-14);
        }
    }

    #[test]
    fn cycle_presses_visit_every_target_most_likely_first() {
        let goals = [0.2, 0.5, 0.3];
        let mut c = Confirmations::new(3);
        let mut seen = Vec::new();
        for k in 0..4 {
            c.press(Selection::Cycle, 0.5 * k as f64, None, &goals, 0.3);
            seen.push(c.selected().unwrap().0);
        }
        assert_eq!(
            seen,
            vec![1, 2, 0, 1],
            "in the belief's order, then round again"
        );
        // A press after the run has lapsed (> 3 T) takes the belief's order anew, and goes
        // on from the selection in it: 1 in (0, 1, 2).
        c.press(Selection::Cycle, 10.0, None, &[0.6, 0.2, 0.2], 0.3);
        assert_eq!(c.selected().unwrap().0, 2);
        // Confirm with nothing pointed at keeps the selection.
        c.press(Selection::Confirm, 11.0, None, &goals, 0.3);
        assert_eq!(c.selected(), Some((2, 10.0)));
        c.reset();
        assert_eq!(c.selected(), None);
    }
}
