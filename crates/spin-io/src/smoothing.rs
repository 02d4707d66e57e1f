//! Command smoothing: a critically damped second-order filter on the operator's twist, so
//! that a step of the cap (a press, a release) becomes a motion of bounded jerk.
//!
//! Each component `u` of the twist drives `ÿ = ω² (u − y) − 2ω ẏ` with `ω = 1/τ`: the
//! output `y` never overshoots a step, reaches 99 % of it after `6.64 τ`, and its rate of
//! change `ẏ` (the commanded acceleration) starts at zero and peaks at `Δu/(e τ)`, its second
//! derivative (the commanded jerk) at `Δu/τ²` — where the twist itself jumps by `Δu` in one
//! sample. The state is integrated exactly over each control period (the closed-form
//! solution of the critically damped system for an input held over the period), so the
//! filter is the same at any control rate.
//!
//! ```
//! use spin_io::smoothing::TwistFilter;
//! use nalgebra::Vector6;
//! let mut f = TwistFilter::new(0.05);
//! let step = Vector6::new(0.15, 0.0, 0.0, 0.0, 0.0, 0.0);
//! let first = f.step(&step, 1e-3);
//! assert!(first[0] > 0.0 && first[0] < 1e-3); // no jump
//! for _ in 0..999 { f.step(&step, 1e-3); }
//! assert!((f.output()[0] - 0.15).abs() < 1e-6); // settled after 20 τ
//! ```

use nalgebra::Vector6;

/// The critically damped second-order filter of a twist (module docs); `τ = 0` passes the
/// twist through unchanged.
#[derive(Clone, Debug, PartialEq)]
pub struct TwistFilter {
    tau: f64,
    y: Vector6<f64>,
    rate: Vector6<f64>,
}

impl TwistFilter {
    /// A filter of time constant `tau` (s), at rest at zero.
    pub fn new(tau: f64) -> TwistFilter {
        TwistFilter {
            tau,
            y: Vector6::zeros(),
            rate: Vector6::zeros(),
        }
    }

    /// The filtered twist after `dt` seconds of input `u` (held over the period).
    pub fn step(&mut self, u: &Vector6<f64>, dt: f64) -> Vector6<f64> {
        if self.tau <= 0.0 {
            self.y = *u;
            self.rate = Vector6::zeros();
            return self.y;
        }
        // e = y − u, ė = ẏ: ë = −ω² e − 2ω ė, solved over dt:
        // e(t) = (e₀ + (ė₀ + ω e₀) t) e^{−ωt}, ė(t) = (ė₀ − ω (ė₀ + ω e₀) t) e^{−ωt}.
        let w = 1.0 / self.tau;
        let decay = (-w * dt).exp();
        let e0 = self.y - u;
        let c = self.rate + e0 * w;
        let e = (e0 + c * dt) * decay;
        self.rate = (self.rate - c * (w * dt)) * decay;
        self.y = u + e;
        self.y
    }

    /// The filtered twist now.
    pub fn output(&self) -> &Vector6<f64> {
        &self.y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A step of 0.15 m/s through τ = 0.05 s at 1 kHz: no overshoot, 99 % after 6.64 τ, the
    /// acceleration peaking at Δu/(e τ) at t = τ, the jerk (its finite difference) at most
    /// Δu/τ²; off (τ = 0), the twist passes unchanged.
    #[test]
    fn a_step_becomes_a_motion_of_bounded_acceleration_and_jerk_without_overshoot() {
        let (tau, dt, du) = (0.05, 1e-3, 0.15);
        let mut f = TwistFilter::new(tau);
        let u = Vector6::new(du, 0.0, 0.0, 0.0, 0.0, 0.0);
        let mut y = vec![0.0];
        for _ in 0..1000 {
            y.push(f.step(&u, dt)[0]);
        }
        assert!(y.iter().all(|&v| v <= du * (1.0 + 1e-12)), "no overshoot");
        let at = |t: f64| y[(t / dt).round() as usize];
        assert!(at(6.64 * tau) > 0.99 * du && at(6.5 * tau) < 0.99 * du);
        let accel: Vec<f64> = y.windows(2).map(|w| (w[1] - w[0]) / dt).collect();
        let (k_max, a_max) =
            accel
                .iter()
                .enumerate()
                .fold((0, 0.0f64), |b, (k, &a)| if a > b.1 { (k, a) } else { b });
        // The exact peak is Δu/(e τ) = 1.104 m/s² at τ; finite differences of 1 ms see it
        // to within a part in 10³.
        assert!(
            (a_max - du / (std::f64::consts::E * tau)).abs() < 1e-3 * a_max,
            "{a_max}"
        );
        assert!(
            ((k_max as f64 + 0.5) * dt - tau).abs() < 1.5 * dt,
            "{k_max}"
        );
        let jerk = accel
            .windows(2)
            .map(|w| ((w[1] - w[0]) / dt).abs())
            .fold(0.0f64, f64::max);
        assert!(jerk <= du / (tau * tau) * (1.0 + 1e-2), "{jerk}");
        // The same at another control rate (exact integration): 4 steps of 0.25 ms.
        let mut g = TwistFilter::new(tau);
        for _ in 0..400 {
            g.step(&u, dt / 4.0);
        }
        assert!((g.output()[0] - y[100]).abs() < 1e-12);
        let mut off = TwistFilter::new(0.0);
        assert_eq!(off.step(&u, dt), u);
    }
}
