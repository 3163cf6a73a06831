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
        let mut g: Vec<f64> =
            (0..n).map(|i| (a + i as f64 / (n - 1) as f64 * (b - a)).powf(self.rho)).collect();
        // Pin the ends exactly, whatever the rounding of the powers.
        g[0] = self.sigma_max;
        g[n - 1] = self.sigma_min;
        g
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
}
