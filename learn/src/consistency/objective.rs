//! Training objectives of the consistency function: the paper's Algorithm 1 and, as an option,
//! improved consistency training along the probability-flow ODE (Song & Dhariwal, 2023).

use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use super::ConsistencyNet;
use crate::rng::NoiseRng;
use crate::schedule::NoiseSchedule;

/// Hyper-parameters of improved consistency training (iCT, Song & Dhariwal 2023, section 3-4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IctConfig {
    /// Initial number of discretization intervals s0 of the curriculum.
    pub s0: usize,
    /// Final number of discretization intervals s1.
    pub s1: usize,
    /// Mean of the log-normal proposal over noise levels.
    pub p_mean: f64,
    /// Standard deviation of the log-normal proposal.
    pub p_std: f64,
    /// Pseudo-Huber constant c (normalized units), d(a, b) = sqrt(|a - b|^2 + c^2) - c.
    pub huber_c: f64,
}

impl Default for IctConfig {
    fn default() -> Self {
        // The paper's s1 = 1280 and c = 0.00054 sqrt(d) are tuned for images; on 3-D positions
        // (examples/mean_collapse_study.rs) 40 levels and c = 0.03 resolve two modes within a few
        // thousand CPU steps, where 1280 levels and c = 0.00094 leave a third of the samples
        // between the modes.
        Self { s0: 10, s1: 40, p_mean: -1.1, p_std: 2.0, huber_c: 0.03 }
    }
}

impl IctConfig {
    /// Number of noise levels N(k) = min(s0 2^floor(k / K'), s1) + 1 at step `k` of `total`,
    /// K' = floor(total / (log2(s1 / s0) + 1)).
    pub fn levels(&self, k: u64, total: u64) -> usize {
        let doublings = (self.s1 as f64 / self.s0 as f64).log2().floor() + 1.0;
        let k_prime = ((total as f64 / doublings).floor() as u64).max(1);
        let n = self.s0.saturating_mul(1usize << (k / k_prime).min(30));
        n.min(self.s1) + 1
    }
}

/// How F_phi is trained. Unknown keys inside `improved_ct` are rejected; serde ignores stray
/// keys beside `kind = "paper"` (a unit variant of an internally tagged enum accepts any map).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Objective {
    /// Algorithm 1 of the paper: sigma1, sigma2 ~ U[sigma_min, sigma_max], the same x0 noised
    /// twice with independent draws, loss |F1 - F2|^2 + |F1 - x0|^2 + |F2 - x0|^2. Setting the
    /// loss' variation in F(x, sigma) to zero gives F(x, sigma) = (E[x0 | x] + E[F2 | x]) / 2:
    /// the mean of the MMSE denoiser and of F at the other copy, which depends on x only
    /// through x0. The optimum is therefore shrunk past the posterior mean towards a function
    /// that ignores x_sigma, and one step returns about what a regression on z returns; the
    /// hypotheses' spread comes out far narrower than the posterior's.
    Paper,
    /// Improved consistency training: adjacent Karras levels sigma_i < sigma_{i+1} drawn from a
    /// log-normal proposal, one noise draw, loss (sigma_{i+1} - sigma_i)^-1
    /// d(F(x0 + sigma_{i+1} eps, sigma_{i+1}), stopgrad F(x0 + sigma_i eps, sigma_i)) with the
    /// pseudo-Huber metric d and a doubling curriculum of levels.
    ImprovedCt(IctConfig),
}

impl Objective {
    /// The scalar loss (averaged over the batch) for clean normalized positions `x0` [B, 3] and
    /// conditions `z` [B, latent_dim], at training step `step` of `total_steps` (the iCT
    /// curriculum). Noise comes from `rng`.
    pub fn loss(
        &self,
        net: &ConsistencyNet,
        x0: &Tensor,
        z: &Tensor,
        rng: &mut NoiseRng,
        step: u64,
        total_steps: u64,
    ) -> Tensor {
        match self {
            Objective::Paper => paper_loss(net, x0, z, rng),
            Objective::ImprovedCt(cfg) => ict_loss(net, x0, z, rng, cfg, step, total_steps),
        }
    }
}

/// Algorithm 1, both noisy copies in one batched forward pass.
fn paper_loss(net: &ConsistencyNet, x0: &Tensor, z: &Tensor, rng: &mut NoiseRng) -> Tensor {
    let b = x0.size()[0];
    let dev = x0.device();
    let s = net.schedule();
    let sigma = rng.uniform(&[2 * b, 1], s.sigma_min(), s.sigma_max(), dev);
    let x0x2 = Tensor::cat(&[x0, x0], 0);
    let noisy = &x0x2 + rng.normal(&[2 * b, 3], dev) * &sigma;
    let pred = net.forward(&noisy, &sigma, &Tensor::cat(&[z, z], 0));
    let (f1, f2) = (pred.narrow(0, 0, b), pred.narrow(0, b, b));
    let sq = |a: &Tensor, c: &Tensor| (a - c).square().sum_dim_intlist(1, false, None);
    (sq(&f1, &f2) + sq(&f1, x0) + sq(&f2, x0)).mean(None)
}

/// Improved consistency training with the teacher as the stop-gradient student (no EMA).
fn ict_loss(
    net: &ConsistencyNet,
    x0: &Tensor,
    z: &Tensor,
    rng: &mut NoiseRng,
    cfg: &IctConfig,
    step: u64,
    total: u64,
) -> Tensor {
    let b = x0.size()[0];
    let dev: Device = x0.device();
    let mut levels = net.schedule().grid(cfg.levels(step, total));
    levels.reverse(); // ascending: sigma_min .. sigma_max
    let erf = |s: f64| erf((s.ln() - cfg.p_mean) / (std::f64::consts::SQRT_2 * cfg.p_std));
    let weights: Vec<f64> = levels.windows(2).map(|w| (erf(w[1]) - erf(w[0])).max(1e-12)).collect();
    let idx = rng.categorical(&weights, b as usize);
    let lo: Vec<f32> = idx.iter().map(|&i| levels[i] as f32).collect();
    let hi: Vec<f32> = idx.iter().map(|&i| levels[i + 1] as f32).collect();
    let lo = Tensor::from_slice(&lo).view([b, 1]).to_device(dev);
    let hi = Tensor::from_slice(&hi).view([b, 1]).to_device(dev);
    let eps = rng.normal(&[b, 3], dev);
    let student = net.forward(&(x0 + &eps * &hi), &hi, z);
    let teacher = tch::no_grad(|| net.forward(&(x0 + &eps * &lo), &lo, &z.detach()));
    let c2 = cfg.huber_c * cfg.huber_c;
    let d = ((student - teacher).square().sum_dim_intlist(1, false, None) + c2).sqrt() - cfg.huber_c;
    (d / (hi - lo).squeeze_dim(1)).mean(None)
}

/// The error function, |error| < 1.2e-7 (Numerical Recipes' erfc by Chebyshev fit).
fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.5 * x.abs());
    let poly = -x * x - 1.26551223
        + t * (1.00002368
            + t * (0.37409196
                + t * (0.09678418
                    + t * (-0.18628806
                        + t * (0.27886807
                            + t * (-1.13520398 + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277))))))));
    let erfc = t * poly.exp();
    if x >= 0.0 {
        1.0 - erfc
    } else {
        erfc - 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_matches_tabulated_values() {
        // Abramowitz & Stegun table 7.1.
        for (x, e) in [(0.0, 0.0), (0.5, 0.5204998778), (1.0, 0.8427007929), (-2.0, -0.9953222650)] {
            assert!((erf(x) - e).abs() < 2e-7, "erf({x})");
        }
    }

    #[test]
    fn ict_curriculum_doubles_from_s0_to_s1() {
        let c = IctConfig { s0: 10, s1: 1280, ..IctConfig::default() }; // 8 stages, K' = total / 8
        assert_eq!(c.levels(0, 800), 11);
        assert_eq!(c.levels(100, 800), 21);
        assert_eq!(c.levels(799, 800), 1281);
        let d = IctConfig::default(); // 10 .. 40: 3 stages, K' = 300 / 3 = 100
        assert_eq!((d.levels(99, 300), d.levels(100, 300), d.levels(299, 300)), (11, 21, 41));
    }
}
