//! RTK-like label noise: the positions written as labels carry a slowly varying error of
//! centimetre level, while the simulation uses the true trajectory.
//!
//! Per axis the error is a first-order Gauss-Markov process sampled at the snapshot interval
//! `dt`: `e[0] ~ N(0, s^2)`, `e[j+1] = r e[j] + sqrt(1 - r^2) s w[j]` with `r = exp(-dt / tau)`
//! and `w[j] ~ N(0, 1)`, so its standard deviation is `s` at every snapshot and its
//! correlation time `tau`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::math::Vec3;

/// Label-noise settings; the default is noiseless labels.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LabelNoise {
    /// Standard deviation of the East and North errors (m). Default 0.
    pub horizontal_std_m: f64,
    /// Standard deviation of the Up error (m). Default 0.
    pub vertical_std_m: f64,
    /// Correlation time tau (s), > 0. Default 1 s.
    pub correlation_s: f64,
}

impl Default for LabelNoise {
    fn default() -> Self {
        LabelNoise { horizontal_std_m: 0.0, vertical_std_m: 0.0, correlation_s: 1.0 }
    }
}

impl LabelNoise {
    /// Whether labels are left exact.
    pub fn is_off(&self) -> bool {
        self.horizontal_std_m == 0.0 && self.vertical_std_m == 0.0
    }

    /// `truth` (m, one position per kept snapshot, `interval_s` apart) plus the error process
    /// drawn from `seed`.
    pub fn apply(&self, truth: &[Vec3], interval_s: f64, seed: u64) -> Vec<Vec3> {
        if self.is_off() {
            return truth.to_vec();
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let std = Vec3::new(self.horizontal_std_m, self.horizontal_std_m, self.vertical_std_m);
        let r = (-interval_s / self.correlation_s).exp();
        let mut normal =
            || Vec3::new(rng.sample(StandardNormal), rng.sample(StandardNormal), rng.sample(StandardNormal));
        let mut error = normal() * std;
        truth
            .iter()
            .map(|p| {
                let labelled = *p + error;
                error = error * r + normal() * std * (1.0 - r * r).sqrt();
                labelled
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_has_the_configured_spread_and_correlation() {
        let noise = LabelNoise { horizontal_std_m: 0.01, vertical_std_m: 0.02, correlation_s: 0.05 };
        let truth = vec![Vec3::new(1.0, 2.0, 3.0); 200_000];
        let labels = noise.apply(&truth, 1e-3, 9);
        let err: Vec<Vec3> = labels.iter().zip(&truth).map(|(l, t)| *l - *t).collect();
        let n = err.len() as f64;
        let rms = |f: &dyn Fn(&Vec3) -> f64| (err.iter().map(|e| f(e).powi(2)).sum::<f64>() / n).sqrt();
        assert!((rms(&|e| e.x) - 0.01).abs() < 1e-3);
        assert!((rms(&|e| e.z) - 0.02).abs() < 2e-3);
        // Lag-50 correlation (50 ms = tau) should be exp(-1).
        let lag = 50;
        let c: f64 = err.windows(lag + 1).map(|w| w[0].x * w[lag].x).sum::<f64>() / (n - lag as f64);
        assert!((c / 1e-4 - (-1f64).exp()).abs() < 0.08, "{}", c / 1e-4);
        assert_eq!(LabelNoise::default().apply(&truth[..3], 1e-3, 9), truth[..3]);
    }
}
