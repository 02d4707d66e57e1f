//! Synthetic operators standing in for the paper's participants. They live *outside* the
//! controller: each knows its true target (and may plan a route round the obstacles); the
//! controller sees only the device samples they produce.
//!
//! An operator turns an intended tool velocity into a device deflection `u ∈ [−1, 1]³`
//! (translation; `u = v / v_full`, saturated, with a deadband), then back into the twist the
//! device mapping would report (`v = v_full · u`). Profiles differ in how they get there:
//!
//! | profile | route | delay | noise (OU σ) | eases off | changes mind |
//! |---|---|---|---|---|---|
//! | `planner` | the scene's waypoints (a route round the obstacles) | 0.15 s | 0.05 | yes | no |
//! | `direct` | straight; detours by the waypoints once stalled for 0.5 s | 0.2 s | 0.05 | yes | no |
//! | `hesitant` | the waypoints, slow (60 %), wide deadband | 0.35 s | 0.03 | yes | no |
//! | `eager` | straight, then the waypoints once stalled; always full deflection | 0.15 s | 0.05 | never | no |
//! | `fickle` | heads for another target first, switches to the true one at 40 % of the way | 0.2 s | 0.05 | yes | yes |
//! | `novice` | straight, then the waypoints; noisy, overshooting (high gain, no slow-down) | 0.3 s | 0.2 | no | no |

use nalgebra::{Vector3, Vector6};
use spin_model::sample::SplitMix64;
use spin_scene::Scene;
use std::collections::VecDeque;

/// Full-scale tool speed of the device mapping (m/s at deflection 1).
pub const FULL_SCALE: f64 = 0.15;

/// What the device reports at one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeviceSample {
    /// Normalised deflection `u ∈ [−1, 1]⁶` (translation, rotation).
    pub deflection: [f64; 6],
    /// The twist the mapping makes of it, `[v; ω]`, base frame.
    pub twist: Vector6<f64>,
}

impl DeviceSample {
    /// `‖u‖` clipped to 1: the deflection magnitude the belief weighs evidence by.
    pub fn magnitude(&self) -> f64 {
        self.deflection
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt()
            .min(1.0)
    }
}

/// The behavioural parameters of a profile.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Profile {
    /// Name.
    pub name: &'static str,
    /// Follow the waypoints from the start (else head straight, detour once stalled).
    pub plans_route: bool,
    /// Reaction delay: the operator acts on what they saw this long ago (s).
    pub delay: f64,
    /// Ornstein–Uhlenbeck noise on the deflection: reversion rate θ (1/s) and σ (1/√s).
    pub noise_theta: f64,
    /// σ of the noise.
    pub noise_sigma: f64,
    /// Deflections below this are not produced (a person's own deadband).
    pub deadband: f64,
    /// Fraction of full deflection used when far from the goal.
    pub speed: f64,
    /// Proportional gain on the distance near the goal (1/s); higher overshoots.
    pub gain: f64,
    /// Ease off (scale the deflection down) when the robot already moves their way.
    pub eases_off: bool,
    /// Head for another target first, switching to the true one at this fraction of the way
    /// (distance travelled over start distance); `None` never.
    pub changes_mind_at: Option<f64>,
}

/// Every profile, by name.
pub const PROFILES: [Profile; 6] = [
    Profile {
        name: "planner",
        plans_route: true,
        delay: 0.15,
        noise_theta: 5.0,
        noise_sigma: 0.05,
        deadband: 0.02,
        speed: 1.0,
        gain: 3.0,
        eases_off: true,
        changes_mind_at: None,
    },
    Profile {
        name: "direct",
        plans_route: false,
        delay: 0.2,
        noise_theta: 5.0,
        noise_sigma: 0.05,
        deadband: 0.02,
        speed: 1.0,
        gain: 3.0,
        eases_off: true,
        changes_mind_at: None,
    },
    Profile {
        name: "hesitant",
        plans_route: true,
        delay: 0.35,
        noise_theta: 5.0,
        noise_sigma: 0.03,
        deadband: 0.1,
        speed: 0.6,
        gain: 2.0,
        eases_off: true,
        changes_mind_at: None,
    },
    Profile {
        name: "eager",
        plans_route: false,
        delay: 0.15,
        noise_theta: 5.0,
        noise_sigma: 0.05,
        deadband: 0.02,
        speed: 1.0,
        gain: 6.0,
        eases_off: false,
        changes_mind_at: None,
    },
    Profile {
        name: "fickle",
        plans_route: true,
        delay: 0.2,
        noise_theta: 5.0,
        noise_sigma: 0.05,
        deadband: 0.02,
        speed: 1.0,
        gain: 3.0,
        eases_off: true,
        changes_mind_at: Some(0.4),
    },
    Profile {
        name: "novice",
        plans_route: false,
        delay: 0.3,
        noise_theta: 2.0,
        noise_sigma: 0.2,
        deadband: 0.02,
        speed: 1.0,
        gain: 8.0,
        eases_off: false,
        changes_mind_at: None,
    },
];

/// The profile called `name`; the error lists the valid ones.
pub fn profile(name: &str) -> Result<Profile, String> {
    PROFILES
        .iter()
        .copied()
        .find(|p| p.name.eq_ignore_ascii_case(name))
        .ok_or_else(|| {
            format!(
                "unknown operator profile '{name}'; valid profiles: {}",
                PROFILES.map(|p| p.name).join(", ")
            )
        })
}

/// A synthetic operator in one episode.
#[derive(Clone, Debug)]
pub struct Operator {
    profile: Profile,
    rng: SplitMix64,
    noise: Vector3<f64>,
    /// (time, tool position) the operator has seen, for the delay.
    seen: VecDeque<(f64, Vector3<f64>)>,
    goal: Vector3<f64>,
    route: Vec<Vector3<f64>>,
    next: usize,
    detouring: bool,
    stalled_since: Option<f64>,
    decoy: Option<Vector3<f64>>,
    start_distance: f64,
    start: Option<Vector3<f64>>,
}

impl Operator {
    /// An operator of `profile` who wants `scene`'s true target (the first if none is named),
    /// with its own random seed.
    pub fn new(profile: Profile, scene: &Scene, seed: u64) -> Operator {
        let target = scene.true_target.unwrap_or(0);
        let goal = scene.targets[target].pose.trans;
        let route = scene.targets[target].waypoints.clone();
        let decoy = profile.changes_mind_at.and_then(|_| {
            (0..scene.targets.len())
                .find(|&i| i != target)
                .map(|i| scene.targets[i].pose.trans)
        });
        Operator {
            profile,
            rng: SplitMix64::new(seed),
            noise: Vector3::zeros(),
            seen: VecDeque::new(),
            goal,
            route,
            next: 0,
            detouring: profile.plans_route,
            stalled_since: None,
            decoy,
            start_distance: 0.0,
            start: None,
        }
    }

    /// The profile.
    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    /// A standard normal draw (Box–Muller).
    fn gaussian(&mut self) -> f64 {
        let u1 = self.rng.uniform(1e-12, 1.0);
        let u2 = self.rng.uniform(0.0, 1.0);
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// The device sample at time `t`, seeing the tool at `tool` (moving at `tool_velocity`),
    /// with sample period `dt`.
    pub fn act(
        &mut self,
        t: f64,
        tool: &Vector3<f64>,
        tool_velocity: &Vector3<f64>,
        dt: f64,
    ) -> DeviceSample {
        let p = self.profile;
        self.seen.push_back((t, *tool));
        while self.seen.len() > 1 && self.seen[1].0 <= t - p.delay {
            self.seen.pop_front();
        }
        let seen = self.seen.front().map_or(*tool, |s| s.1);
        let start = *self.start.get_or_insert(seen);
        if self.start_distance == 0.0 {
            self.start_distance = (self.goal - start).norm().max(1e-6);
        }
        // Mind change: the decoy until the switch point, then the true goal.
        let travelled = (seen - start).norm() / self.start_distance;
        let aim_goal = match (self.decoy, p.changes_mind_at) {
            (Some(d), Some(at)) if travelled < at => d,
            _ => self.goal,
        };
        // Stall detection (straight-line profiles): slow for 0.5 s while far → detour.
        let far = (aim_goal - seen).norm() > 0.05;
        if far && tool_velocity.norm() < 0.01 && t > 0.5 {
            let since = *self.stalled_since.get_or_insert(t);
            if t - since > 0.5 && !self.route.is_empty() {
                self.detouring = true;
            }
        } else {
            self.stalled_since = None;
        }
        let target = if self.detouring && aim_goal == self.goal && self.next < self.route.len() {
            while self.next < self.route.len() && (self.route[self.next] - seen).norm() < 0.03 {
                self.next += 1;
            }
            self.route.get(self.next).copied().unwrap_or(aim_goal)
        } else {
            aim_goal
        };
        let error = target - seen;
        let final_leg = target == aim_goal;
        let speed = if final_leg {
            (p.gain * error.norm() / FULL_SCALE).min(p.speed)
        } else {
            p.speed
        };
        let mut u = if error.norm() > 1e-9 {
            error / error.norm() * speed
        } else {
            Vector3::zeros()
        };
        if p.eases_off
            && tool_velocity.norm() > 0.05
            && tool_velocity.normalize().dot(&error.normalize()) > 0.9
        {
            u *= 0.5;
        }
        // Ornstein–Uhlenbeck noise: dn = −θ n dt + σ dW.
        let draws = Vector3::new(self.gaussian(), self.gaussian(), self.gaussian());
        self.noise += -self.noise * (p.noise_theta * dt) + draws * (p.noise_sigma * dt.sqrt());
        let u = u + self.noise;
        let mut deflection = [0.0; 6];
        for k in 0..3 {
            let v = u[k].clamp(-1.0, 1.0);
            deflection[k] = if v.abs() < p.deadband { 0.0 } else { v };
        }
        let twist = Vector6::new(
            deflection[0] * FULL_SCALE,
            deflection[1] * FULL_SCALE,
            deflection[2] * FULL_SCALE,
            0.0,
            0.0,
            0.0,
        );
        DeviceSample { deflection, twist }
    }
}
