//! The synthetic operators' profiles: how each stands in for a kind of participant (see the
//! table in [`crate::operators`]).

/// The behavioural parameters of a profile.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Profile {
    /// Name.
    pub name: &'static str,
    /// Plan a route from the start (else head straight and plan a detour once stalled).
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
    /// Ease off (halve the deflection) when the tool moves their way faster than they ask
    /// ([`EASE_OFF`](crate::operators::EASE_OFF)).
    pub eases_off: bool,
    /// Head for another target first, switching to the true one at this fraction of the way
    /// (distance travelled over start distance); `None` never.
    pub changes_mind_at: Option<f64>,
    /// Press the mapping's `confirm` button once the target pointed at is the one they head
    /// for ([`CONFIRM_DWELL`](crate::operators::CONFIRM_DWELL)); `false`: never (a person
    /// who does not use it).
    pub confirms: bool,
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
        confirms: true,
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
        confirms: true,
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
        confirms: true,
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
        confirms: true,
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
        confirms: true,
    },
    Profile {
        name: "novice",
        plans_route: false,
        delay: 0.3,
        noise_theta: 2.0,
        noise_sigma: 0.2,
        deadband: 0.02,
        speed: 1.0,
        gain: 4.5,
        eases_off: false,
        changes_mind_at: None,
        confirms: false,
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
