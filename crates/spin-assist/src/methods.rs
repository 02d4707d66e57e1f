//! The seven arbitration methods of the paper, as maps from the belief to leaf weights
//! (DESIGN §6). Geometry leaves always weigh 1; only the operator and goal leaves are
//! arbitrated.
//!
//! With the hierarchical belief `b = (w^c₁, w^c₂ w^g₁, …, w^c₂ w^g_m)` (`w^c₁` = "the operator
//! wants control"):
//!
//! | method | operator weight | goal i weight | belief from operator |
//! |---|---|---|---|
//! | B-SPIN | `w^c₁ + κ (1 − c) w^c₂` | `w^c₂ w^g_i` | yes |
//! | A-SPIN | `w^c₁ + κ (1 − c) w^c₂` | `w^c₂` on `argmax w^g` (ties: lowest index) | yes |
//! | SC-SPIN | `α` | `(1 − α) w^g_i` | goals only |
//! | O-SA | 0 | `w^g_i` | goals only |
//! | PT | 1 | 0 | no |
//! | PA | 0 | 1 on the target nearest the tool at the start | no |
//! | ORACLE | 0 | 1 on the true target (told to it, not inferred) | no |
//!
//! `c = (max_i w^g_i − 1/m)/(1 − 1/m)` is the confidence of the goal belief (1 with a single
//! goal): under an undecided belief the operator keeps the floor `κ` of the assistance's
//! share, under a certain one none — autonomy may lead fully, and the operator takes control
//! back by asking for what it does not do (the tracking deficit raises `w^c₁`,
//! [`crate::likelihood`]).

use spin_rmp::LeafWeights;
use std::fmt;
use strum::{EnumString, IntoStaticStr, VariantArray, VariantNames};

/// An arbitration method, named as in the paper (`B-SPIN`; read case-insensitively, with or
/// without the hyphen, by [`spin_model::names::parse`]).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, EnumString, IntoStaticStr, VariantNames, VariantArray,
)]
#[strum(ascii_case_insensitive)]
pub enum Method {
    /// Belief-weighted blend of operator and every goal (the paper's main method).
    #[strum(serialize = "B-SPIN", serialize = "BSPIN")]
    BSpin,
    /// As B-SPIN, but assistance towards the most likely goal only.
    #[strum(serialize = "A-SPIN", serialize = "ASPIN")]
    ASpin,
    /// Static blend: a constant operator share α.
    #[strum(serialize = "SC-SPIN", serialize = "SCSPIN")]
    ScSpin,
    /// Operator as observation only: full autonomy towards the believed goals.
    #[strum(serialize = "O-SA", serialize = "OSA")]
    OSa,
    /// Pure teleoperation.
    #[strum(serialize = "PT")]
    Pt,
    /// Pure autonomy towards a fixed guess (the target nearest the tool at the start).
    #[strum(serialize = "PA")]
    Pa,
    /// Pure autonomy towards the true target.
    #[strum(serialize = "ORACLE")]
    Oracle,
    /// B-SPIN with explicit confirmation: a press of the mapping's `confirm` (or `cycle`)
    /// button enters the belief as strong, decaying evidence for the target pointed at
    /// ([`crate::confirmation`]). Not in the paper; after Walker et al. 2024.
    #[strum(serialize = "E-SPIN", serialize = "ESPIN")]
    ESpin,
}

impl spin_model::names::Named for Method {
    const WHAT: &'static str = "method";
}

impl Method {
    /// Every method, in the paper's order, then E-SPIN.
    pub const ALL: &'static [Method] = <Method as strum::VariantArray>::VARIANTS;

    /// The paper's name.
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// By name ([`spin_model::names::parse`]); the error lists the valid names.
    pub fn parse(name: &str) -> Result<Method, spin_model::names::UnknownName> {
        spin_model::names::parse(name)
    }

    /// Whether the operator's input updates a belief.
    pub fn updates_belief(self) -> bool {
        matches!(
            self,
            Method::BSpin | Method::ASpin | Method::ScSpin | Method::OSa | Method::ESpin
        )
    }

    /// Whether the belief includes the `user` hypothesis (otherwise: goals only).
    pub fn models_user(self) -> bool {
        matches!(self, Method::BSpin | Method::ASpin | Method::ESpin)
    }

    /// Whether the operator's explicit selections (confirm, cycle) are evidence.
    pub fn confirms(self) -> bool {
        self == Method::ESpin
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Parameters of the arbitration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArbitrationParams {
    /// κ: the operator's floor weight under assistance while the goal belief is undecided.
    pub kappa: f64,
    /// α: SC-SPIN's constant operator share.
    pub alpha: f64,
}

/// Fixed targets of the methods that do not infer one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FixedTargets {
    /// PA's guess: the target nearest the tool at the start.
    pub nearest_at_start: usize,
    /// ORACLE's target (told by the evaluation; the controller never infers it).
    pub true_target: Option<usize>,
}

/// Leaf weights for `method` from the belief probabilities `b` — `(w^c₁, goals…)` when the
/// method models the user, `(goals…)` otherwise — writing into `weights` (allocation-free).
pub fn leaf_weights(
    method: Method,
    b: &[f64],
    p: &ArbitrationParams,
    fixed: &FixedTargets,
    weights: &mut LeafWeights,
) {
    let m = weights.goals.len();
    let (user, goals) = if method.models_user() {
        (b[0], &b[1..])
    } else {
        (0.0, b)
    };
    let assist = 1.0 - user;
    // w^g_i = goal mass / total goal mass.
    let goal_mass: f64 = goals.iter().sum();
    let wg = |i: usize| {
        if goal_mass > 0.0 {
            goals[i] / goal_mass
        } else {
            1.0 / m as f64
        }
    };
    weights.goals.iter_mut().for_each(|w| *w = 0.0);
    let confidence = if m > 1 {
        let top = (0..m).map(wg).fold(0.0, f64::max);
        ((top - 1.0 / m as f64) / (1.0 - 1.0 / m as f64)).clamp(0.0, 1.0)
    } else {
        1.0
    };
    let floor = p.kappa * (1.0 - confidence);
    match method {
        Method::BSpin | Method::ESpin => {
            weights.operator = user + floor * assist;
            for i in 0..m {
                weights.goals[i] = assist * wg(i);
            }
        }
        Method::ASpin => {
            weights.operator = user + floor * assist;
            let best = (0..m).fold(0, |best, i| if wg(i) > wg(best) { i } else { best });
            weights.goals[best] = assist;
        }
        Method::ScSpin => {
            weights.operator = p.alpha;
            for i in 0..m {
                weights.goals[i] = (1.0 - p.alpha) * wg(i);
            }
        }
        Method::OSa => {
            weights.operator = 0.0;
            for i in 0..m {
                weights.goals[i] = wg(i);
            }
        }
        Method::Pt => weights.operator = 1.0,
        Method::Pa => {
            weights.operator = 0.0;
            weights.goals[fixed.nearest_at_start] = 1.0;
        }
        Method::Oracle => {
            weights.operator = 0.0;
            if let Some(t) = fixed.true_target {
                weights.goals[t] = 1.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn weights(method: Method, b: &[f64]) -> LeafWeights {
        let mut w = LeafWeights::operator_only(3);
        leaf_weights(
            method,
            b,
            &ArbitrationParams {
                kappa: 0.1,
                alpha: 0.5,
            },
            &FixedTargets {
                nearest_at_start: 2,
                true_target: Some(1),
            },
            &mut w,
        );
        w
    }

    #[test]
    fn the_table_of_design_section_6() {
        let b = [0.4, 0.3, 0.2, 0.1]; // user, g1, g2, g3
        assert_eq!(weights(Method::ESpin, &b), weights(Method::BSpin, &b));
        let w = weights(Method::BSpin, &b);
        // w^g = (0.5, 1/3, 1/6): confidence c = (0.5 − 1/3)/(2/3) = 0.25.
        assert!((w.operator - (0.4 + 0.1 * 0.75 * 0.6)).abs() < 1e-15);
        assert!((w.goals[0] - 0.3).abs() < 1e-15 && (w.goals[2] - 0.1).abs() < 1e-15);
        let w = weights(Method::ASpin, &b);
        assert_eq!(w.goals, vec![0.6, 0.0, 0.0]);
        let w = weights(Method::ASpin, &[0.4, 0.2, 0.2, 0.2]);
        assert_eq!(w.goals, vec![0.6, 0.0, 0.0], "ties go to the lowest index");
        assert!(
            (w.operator - (0.4 + 0.1 * 0.6)).abs() < 1e-15,
            "undecided: κ"
        );
        let w = weights(Method::BSpin, &[0.1, 0.9, 0.0, 0.0]);
        assert!((w.operator - 0.1).abs() < 1e-15, "certain: no floor");
        let g = [0.5, 0.3, 0.2]; // goals only
        let w = weights(Method::ScSpin, &g);
        assert_eq!((w.operator, w.goals.clone()), (0.5, vec![0.25, 0.15, 0.1]));
        let w = weights(Method::OSa, &g);
        assert_eq!((w.operator, w.goals.clone()), (0.0, vec![0.5, 0.3, 0.2]));
        assert_eq!(weights(Method::Pt, &g).goals, vec![0.0; 3]);
        assert_eq!(weights(Method::Pa, &g).goals, vec![0.0, 0.0, 1.0]);
        assert_eq!(weights(Method::Oracle, &g).goals, vec![0.0, 1.0, 0.0]);
    }

    #[test]
    fn names_parse_and_unknown_ones_list_the_valid() {
        assert_eq!(Method::parse("b-spin"), Ok(Method::BSpin));
        assert_eq!(Method::parse("OSA"), Ok(Method::OSa));
        let e = Method::parse("magic").unwrap_err().to_string();
        assert_eq!(
            e,
            "unknown method 'magic'; valid methods: B-SPIN, A-SPIN, SC-SPIN, O-SA, PT, PA, ORACLE, E-SPIN"
        );
        for m in Method::ALL {
            assert_eq!(Method::parse(m.name()), Ok(*m), "{m}");
        }
    }
}
