//! Episode metrics (DESIGN §7): smoothness of the tool's speed profile (SPARC, dimensionless
//! jerk, LDLJ), agreement between operator and executed motion, operator effort.
//!
//! Smoothness follows Balasubramanian, Melendez-Calderon, Roby-Brami, Burdet, "On the analysis
//! of movement smoothness", J. NeuroEng. Rehabil. 12:112 (2015), and its reference code
//! (`smoothness.py`): the same padding, cut-off and threshold conventions.

use rustfft::{num_complex::Complex, FftPlanner};

/// Linear resampling of `(t, value)` samples (strictly increasing times) at `rate` Hz from
/// the first time to the last: the fixed rate the jerk and spectral measures need.
pub fn resample(times: &[f64], values: &[f64], rate: f64) -> Vec<f64> {
    assert_eq!(times.len(), values.len(), "one value per time");
    if times.len() < 2 {
        return values.to_vec();
    }
    let (t0, t1) = (times[0], times[times.len() - 1]);
    let n = ((t1 - t0) * rate).floor() as usize + 1;
    let mut out = Vec::with_capacity(n);
    let mut k = 0;
    for i in 0..n {
        let t = t0 + i as f64 / rate;
        while k + 2 < times.len() && times[k + 1] < t {
            k += 1;
        }
        let (ta, tb) = (times[k], times[k + 1]);
        let s = if tb > ta {
            ((t - ta) / (tb - ta)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(values[k] + s * (values[k + 1] - values[k]));
    }
    out
}

/// Spectral arc length of a speed profile sampled at `fs` Hz (SPARC):
/// zero-pad to `2^(⌈log₂ N⌉ + padlevel)` points, take the magnitude spectrum normalised by its
/// peak, keep `f ≤ fc`, trim to the band where it is `≥ amp_th`, and return
/// `−Σ √((Δf/(f_c' − f_0'))² + ΔM²)`. More negative = less smooth.
pub fn sparc(speed: &[f64], fs: f64, padlevel: u32, fc: f64, amp_th: f64) -> f64 {
    let n = speed.len();
    if n < 2 {
        return 0.0;
    }
    let nfft = 1usize << ((n as f64).log2().ceil() as u32 + padlevel);
    let df = fs / nfft as f64;
    let bins = ((fc / df).floor() as usize + 1).min(nfft);
    // The spectrum by rustfft (a real signal, zero-padded, as complex input).
    let mut x: Vec<Complex<f64>> = (0..nfft)
        .map(|k| Complex::new(speed.get(k).copied().unwrap_or(0.0), 0.0))
        .collect();
    FftPlanner::new().plan_fft_forward(nfft).process(&mut x);
    let magnitude = |k: usize| x[k].re.hypot(x[k].im);
    let peak = (0..nfft).map(magnitude).fold(0.0, f64::max);
    if peak <= 0.0 {
        return 0.0;
    }
    let m: Vec<f64> = (0..bins).map(|k| magnitude(k) / peak).collect();
    let above: Vec<usize> = (0..bins).filter(|&k| m[k] >= amp_th).collect();
    let (lo, hi) = match (above.first(), above.last()) {
        (Some(&a), Some(&b)) if b > a => (a, b),
        _ => return 0.0,
    };
    let span = (hi - lo) as f64 * df;
    -(lo..hi)
        .map(|k| ((df / span).powi(2) + (m[k + 1] - m[k]).powi(2)).sqrt())
        .sum::<f64>()
}

/// Dimensionless jerk of a speed profile `v` sampled at `fs` Hz:
/// `−(T³/v_peak²) Σ (Δ²v/Δt²)² Δt` with `T = N Δt` (negative; more negative = less smooth).
pub fn dimensionless_jerk(speed: &[f64], fs: f64) -> f64 {
    let dt = 1.0 / fs;
    let peak = speed.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if speed.len() < 3 || peak == 0.0 {
        return 0.0;
    }
    let duration = speed.len() as f64 * dt;
    let jerk_sq: f64 = speed
        .windows(3)
        .map(|w| ((w[2] - 2.0 * w[1] + w[0]) / (dt * dt)).powi(2))
        .sum();
    -duration.powi(3) / (peak * peak) * jerk_sq * dt
}

/// Log dimensionless jerk, `−ln |DJ|` (the paper's TS is its negation, `ln |DJ|`: positive,
/// higher = less smooth).
pub fn log_dimensionless_jerk(speed: &[f64], fs: f64) -> f64 {
    -dimensionless_jerk(speed, fs).abs().ln()
}

/// Mean cosine between operator and executed velocities over the samples where the operator
/// is active (both norms above `min_norm`), accumulated sample by sample (an episode keeps
/// no history for it). Linear and angular parts are accumulated separately (never mix m/s
/// and rad/s).
#[derive(Clone, Copy, Debug)]
pub struct Alignment {
    min_norm: f64,
    sum: f64,
    count: usize,
}

impl Alignment {
    /// No samples yet; velocities of norm ≤ `min_norm` do not count.
    pub fn new(min_norm: f64) -> Alignment {
        // −0.0 is the empty sum of `Iterator::sum`, whose results these repeat bit for bit.
        Alignment {
            min_norm,
            sum: -0.0,
            count: 0,
        }
    }

    /// Adds one sample: the operator's velocity and the executed one.
    pub fn push(&mut self, operator: &[f64; 3], executed: &[f64; 3]) {
        let norm = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let (a, b) = (operator, executed);
        if norm(a) > self.min_norm && norm(b) > self.min_norm {
            self.sum += (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (norm(a) * norm(b));
            self.count += 1;
        }
    }

    /// The mean cosine; `None` if no sample counted.
    pub fn mean(&self) -> Option<f64> {
        (self.count > 0).then(|| self.sum / self.count as f64)
    }
}

/// Operator effort `∫ ‖u(t)‖ dt` of the normalised device deflection `u ∈ [−1, 1]⁶`
/// (trapezoidal rule over the samples' own times), accumulated sample by sample.
#[derive(Clone, Copy, Debug)]
pub struct Effort {
    last: Option<(f64, f64)>,
    total: f64,
}

impl Default for Effort {
    fn default() -> Effort {
        Effort {
            last: None,
            total: -0.0,
        }
    }
}

impl Effort {
    /// Adds the deflection `u` sampled at `t`.
    pub fn push(&mut self, t: f64, u: &[f64; 6]) {
        let norm = u.iter().map(|x| x * x).sum::<f64>().sqrt();
        if let Some((t0, n0)) = self.last {
            self.total += 0.5 * (t - t0) * (n0 + norm);
        }
        self.last = Some((t, norm));
    }

    /// The integral so far (s).
    pub fn total(&self) -> f64 {
        self.total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// exp(−5 t²) on [−1, 1) at 100 Hz: the reference code's example.
    fn bell() -> Vec<f64> {
        (0..200)
            .map(|i| (-5.0 * (-1.0 + i as f64 * 0.01f64).powi(2)).exp())
            .collect()
    }

    #[test]
    fn published_smoothness_values() {
        // Balasubramanian et al.'s smoothness.py prints these for the bell profile; they are
        // given to 5 decimals, so 5e-6 is the bar.
        let v = bell();
        assert!(
            (sparc(&v, 100.0, 4, 10.0, 0.05) - -1.41403).abs() < 5e-6,
            "{}",
            sparc(&v, 100.0, 4, 10.0, 0.05)
        );
        assert!(
            (dimensionless_jerk(&v, 100.0) - -335.74684).abs() < 5e-6,
            "{}",
            dimensionless_jerk(&v, 100.0)
        );
        assert!(
            (log_dimensionless_jerk(&v, 100.0) - -5.81636).abs() < 5e-6,
            "{}",
            log_dimensionless_jerk(&v, 100.0)
        );
    }

    #[test]
    fn a_jittery_profile_is_less_smooth() {
        let v = bell();
        // A 4.8 Hz ripple: inside SPARC's 10 Hz band (a faster one would be cut off).
        let jitter: Vec<f64> = v
            .iter()
            .enumerate()
            .map(|(i, x)| x * (1.0 + 0.1 * (i as f64 * 0.3).sin()))
            .collect();
        assert!(sparc(&jitter, 100.0, 4, 10.0, 0.05) < sparc(&v, 100.0, 4, 10.0, 0.05));
        assert!(log_dimensionless_jerk(&jitter, 100.0) < log_dimensionless_jerk(&v, 100.0));
    }

    #[test]
    fn resampling_alignment_and_effort() {
        let t = [0.0, 0.1, 0.25, 0.4];
        let x = [0.0, 1.0, 2.5, 4.0];
        let r = resample(&t, &x, 20.0);
        assert_eq!(r.len(), 9);
        assert!(r
            .iter()
            .enumerate()
            .all(|(i, v)| (v - i as f64 * 0.5).abs() < 1e-12));
        let mut al = Alignment::new(1e-6);
        al.push(&[1.0, 0.0, 0.0], &[0.0, 2.0, 0.0]);
        al.push(&[0.0, 0.0, 0.0], &[1.0, 0.0, 0.0]);
        assert_eq!(al.mean(), Some(0.0));
        let mut none = Alignment::new(1e-6);
        none.push(&[0.0; 3], &[1.0, 0.0, 0.0]);
        assert_eq!(none.mean(), None);
        let mut e = Effort::default();
        for t in [0.0, 1.0, 3.0] {
            e.push(t, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        }
        assert!((e.total() - 3.0).abs() < 1e-12);
    }
}
