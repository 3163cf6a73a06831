//! Noise schedules: the noise levels sigma (in normalized coordinate units) that training and
//! sampling share, and the bijection sigma <-> t of Algorithm 1. The network never sees this
//! module; the trainer and the sampler both take a schedule.

use serde::{Deserialize, Serialize};

/// A continuous range of noise levels [sigma_min, sigma_max] with a discretization.
pub trait NoiseSchedule {
    /// Smallest noise level (normalized units); F(x, sigma_min) = x.
    fn sigma_min(&self) -> f64;
    /// Largest noise level (normalized units); sampling starts from N(0, sigma_max^2 I).
    fn sigma_max(&self) -> f64;
    /// `n >= 2` noise levels descending from `sigma_max` (first) to `sigma_min` (last), both
    /// exactly; `n = 1` gives `[sigma_max]`.
    fn grid(&self, n: usize) -> Vec<f64>;

    /// The normalized time of Algorithm 1, t = ln(sigma / sigma_max) / ln(sigma_min / sigma_max):
    /// 0 at sigma_max, 1 at sigma_min.
    fn t_of_sigma(&self, sigma: f64) -> f64 {
        (sigma / self.sigma_max()).ln() / (self.sigma_min() / self.sigma_max()).ln()
    }

    /// Inverse of [`NoiseSchedule::t_of_sigma`]: sigma = sigma_max (sigma_min / sigma_max)^t.
    fn sigma_of_t(&self, t: f64) -> f64 {
        self.sigma_max() * (self.sigma_min() / self.sigma_max()).powf(t)
    }

    /// The `steps` noise levels at which an S-step sampler evaluates the model: the first
    /// `steps` points of `grid(steps + 1)`, so that every step denoises (the last grid point,
    /// sigma_min, would be the identity).
    fn sampling_sigmas(&self, steps: usize) -> Vec<f64> {
        let mut g = self.grid(steps + 1);
        g.truncate(steps);
        g
    }
}

/// The schedule of Karras et al. (2022):
/// sigma_i = (sigma_max^(1/rho) + i/(n-1) (sigma_min^(1/rho) - sigma_max^(1/rho)))^rho.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Karras {
    /// Smallest noise level (normalized units).
    pub sigma_min: f64,
    /// Largest noise level (normalized units).
    pub sigma_max: f64,
    /// Curvature rho of the grid (7 in Karras et al.).
    pub rho: f64,
}

impl NoiseSchedule for Karras {
    fn sigma_min(&self) -> f64 {
        self.sigma_min
    }

    fn sigma_max(&self) -> f64 {
        self.sigma_max
    }

    fn grid(&self, n: usize) -> Vec<f64> {
        if n <= 1 {
            return vec![self.sigma_max];
        }
        let (a, b) = (self.sigma_max.powf(1.0 / self.rho), self.sigma_min.powf(1.0 / self.rho));
        let mut g: Vec<f64> = (0..n).map(|i| (a + i as f64 / (n - 1) as f64 * (b - a)).powf(self.rho)).collect();
        // Pin the ends exactly, whatever the rounding of the powers.
        g[0] = self.sigma_max;
        g[n - 1] = self.sigma_min;
        g
    }
}

/// How the variances beta_t of a DDPM grow with t = 1..T.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum BetaSchedule {
    /// beta_t linear from `beta_start` (t = 1) to `beta_end` (t = T) (Ho et al. 2020: 1e-4, 0.02).
    Linear {
        /// beta_1.
        beta_start: f64,
        /// beta_T.
        beta_end: f64,
    },
    /// alpha_bar_t = f(t) / f(0), f(t) = cos^2(pi/2 (t/T + s) / (1 + s)), betas clipped at 0.999
    /// (Nichol & Dhariwal 2021).
    Cosine {
        /// Offset s (0.008 in Nichol & Dhariwal).
        s: f64,
    },
}

impl Default for BetaSchedule {
    fn default() -> Self {
        BetaSchedule::Linear { beta_start: 1e-4, beta_end: 0.02 }
    }
}

/// The discrete variance-preserving schedule of a DDPM: x_t = sqrt(alpha_bar_t) x_0 +
/// sqrt(1 - alpha_bar_t) eps for t = 1..T, alpha_bar_t = prod_{s <= t} (1 - beta_s).
///
/// As a [`NoiseSchedule`] it is read through the equivalent variance-exploding noise level
/// sigma_t = sqrt((1 - alpha_bar_t) / alpha_bar_t) of x_t / sqrt(alpha_bar_t) (normalized units):
/// sigma_min = sigma_1, sigma_max = sigma_T, and `grid(n)` gives the levels of the n strided
/// timesteps of [`DdpmSchedule::timesteps`].
#[derive(Debug, Clone, PartialEq)]
pub struct DdpmSchedule {
    /// beta_t for t = 1..T, index t - 1.
    betas: Vec<f64>,
    /// alpha_bar_t for t = 1..T, index t - 1.
    alpha_bar: Vec<f64>,
}

impl DdpmSchedule {
    /// The schedule of `timesteps` = T >= 1 steps.
    pub fn new(kind: BetaSchedule, timesteps: usize) -> Self {
        let t_max = timesteps.max(1);
        let betas: Vec<f64> = match kind {
            BetaSchedule::Linear { beta_start, beta_end } => (0..t_max)
                .map(|i| {
                    if t_max == 1 {
                        beta_start
                    } else {
                        beta_start + (beta_end - beta_start) * i as f64 / (t_max - 1) as f64
                    }
                })
                .collect(),
            BetaSchedule::Cosine { s } => {
                let f = |t: f64| ((t / t_max as f64 + s) / (1.0 + s) * std::f64::consts::FRAC_PI_2).cos().powi(2);
                (1..=t_max).map(|t| (1.0 - f(t as f64) / f(t as f64 - 1.0)).clamp(0.0, 0.999)).collect()
            }
        };
        let alpha_bar = betas
            .iter()
            .scan(1.0, |acc, b| {
                *acc *= 1.0 - b;
                Some(*acc)
            })
            .collect();
        Self { betas, alpha_bar }
    }

    /// Number of steps T.
    pub fn len(&self) -> usize {
        self.betas.len()
    }

    /// Always false (T >= 1); present for symmetry with `len`.
    pub fn is_empty(&self) -> bool {
        self.betas.is_empty()
    }

    /// beta_t, t in 1..=T.
    pub fn beta(&self, t: usize) -> f64 {
        self.betas[t - 1]
    }

    /// alpha_bar_t, t in 0..=T (alpha_bar_0 = 1).
    pub fn alpha_bar(&self, t: usize) -> f64 {
        if t == 0 {
            1.0
        } else {
            self.alpha_bar[t - 1]
        }
    }

    /// alpha_bar_t for t = 1..T, `[T]`.
    pub fn alpha_bars(&self) -> &[f64] {
        &self.alpha_bar
    }

    /// The timesteps a sampler of `steps` steps visits, descending: all of T..1 when
    /// `steps >= T`, otherwise `steps` distinct timesteps evenly spaced from T down to 1 (T only
    /// when `steps = 1`), the strided subsets of DDIM (Song et al. 2021).
    pub fn timesteps(&self, steps: usize) -> Vec<usize> {
        let t_max = self.len();
        let steps = steps.clamp(1, t_max);
        if steps == 1 {
            return vec![t_max];
        }
        let mut ts: Vec<usize> = (0..steps)
            .map(|i| (t_max as f64 - i as f64 * (t_max - 1) as f64 / (steps - 1) as f64).round() as usize)
            .collect();
        ts.dedup();
        ts
    }

    /// The equivalent variance-exploding noise level sigma_t = sqrt((1 - alpha_bar_t) / alpha_bar_t).
    pub fn sigma(&self, t: usize) -> f64 {
        let a = self.alpha_bar(t);
        ((1.0 - a) / a).sqrt()
    }
}

impl NoiseSchedule for DdpmSchedule {
    fn sigma_min(&self) -> f64 {
        self.sigma(1)
    }

    fn sigma_max(&self) -> f64 {
        self.sigma(self.len())
    }

    fn grid(&self, n: usize) -> Vec<f64> {
        self.timesteps(n).into_iter().map(|t| self.sigma(t)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn karras_grid_matches_closed_form_and_t_round_trips() {
        let k = Karras { sigma_min: 0.002, sigma_max: 80.0, rho: 7.0 };
        let g = k.grid(3);
        // Midpoint: ((80^(1/7) + 0.002^(1/7)) / 2)^7, evaluated by hand: 80^(1/7) = 1.870122,
        // 0.002^(1/7) = 0.411560, mean 1.140841, to the 7th power 2.51522.
        assert!((g[1] - 2.51522).abs() < 1e-4, "{g:?}");
        assert_eq!((g[0], g[2]), (80.0, 0.002));
        assert!((k.t_of_sigma(80.0)).abs() < 1e-12 && (k.t_of_sigma(0.002) - 1.0).abs() < 1e-12);
        assert!((k.sigma_of_t(k.t_of_sigma(1.7)) - 1.7).abs() < 1e-12);
        assert_eq!(k.sampling_sigmas(2), vec![80.0, g[1]]);
    }

    #[test]
    fn ddpm_linear_schedule_matches_closed_form_and_strides() {
        let d = DdpmSchedule::new(BetaSchedule::default(), 1000);
        assert_eq!(d.len(), 1000);
        assert!((d.beta(1) - 1e-4).abs() < 1e-15 && (d.beta(1000) - 0.02).abs() < 1e-15);
        // alpha_bar_2 = (1 - 1e-4)(1 - beta_2), beta_2 = 1e-4 + 0.0199 / 999.
        let b2 = 1e-4 + 0.0199 / 999.0;
        assert!((d.alpha_bar(2) - (1.0 - 1e-4) * (1.0 - b2)).abs() < 1e-15);
        // ln alpha_bar_T = sum ln(1 - beta) ~ -(sum beta + sum beta^2 / 2) = -(10.05 + 0.0670),
        // sum beta = 1000 (1e-4 + 0.02) / 2, sum beta^2 ~ 1000 (0.02^2 + 0.02 1e-4 + 1e-8) / 3.
        assert!((d.alpha_bar(1000).ln() + 10.117).abs() < 0.002, "{}", d.alpha_bar(1000));
        assert_eq!(d.timesteps(1), vec![1000]);
        assert_eq!(d.timesteps(2), vec![1000, 1]);
        assert_eq!(d.timesteps(5), vec![1000, 750, 501, 251, 1]);
        assert_eq!(d.timesteps(1000), (1..=1000).rev().collect::<Vec<_>>());
        for steps in [10, 50, 100, 500] {
            assert_eq!(d.timesteps(steps).len(), steps);
        }
        let g = d.grid(3);
        assert_eq!((g[0], g[2]), (d.sigma_max(), d.sigma_min()));
        assert!(d.sigma_min() < 0.011 && d.sigma_max() > 150.0);
        let c = DdpmSchedule::new(BetaSchedule::Cosine { s: 0.008 }, 1000);
        assert!(c.alpha_bars().windows(2).all(|w| w[1] < w[0]) && c.alpha_bar(1000) < 1e-6);
    }
}
