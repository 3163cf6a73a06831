//! Few-step sampling with multi-BS fusion (section III-C) and position hypotheses.

use tch::{Kind, Tensor};

use crate::consistency::ConsistencyNet;
use crate::fusion::{Combine, Fusion};
use crate::rng::NoiseRng;
use crate::schedule::NoiseSchedule;

/// Options of one inference call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sampling {
    /// Number of steps S >= 1 (the paper uses 1 or 2).
    pub steps: usize,
    /// How station proposals are combined.
    pub fusion: Fusion,
}

impl Sampling {
    /// S steps with the paper's mean fusion.
    pub fn steps(steps: usize) -> Self {
        Self { steps, fusion: Fusion::Mean }
    }
}

/// n position hypotheses per snapshot and their statistics, metres.
#[derive(Debug)]
pub struct Hypotheses {
    /// Hypotheses, [N, n, 3], m.
    pub samples: Tensor,
    /// Their mean, [N, 3], m.
    pub mean: Tensor,
    /// Their covariance (unbiased), [N, 3, 3], m^2.
    pub covariance: Tensor,
}

impl Hypotheses {
    /// Statistics of `samples` [N, n, 3] (n >= 2).
    pub(crate) fn from_samples(samples: Tensor) -> Self {
        let n = samples.size()[1];
        let mean = samples.mean_dim(1, false, Kind::Float);
        let c = &samples - mean.unsqueeze(1);
        let covariance = c.transpose(1, 2).bmm(&c) / (n - 1).max(1) as f64;
        Self { samples, mean, covariance }
    }
}

/// The S-step sampler on normalized coordinates: x_1 ~ N(0, sigma_max^2 I) shared by all
/// stations; at step i every station m proposes F(x_i, sigma_i, z_m), the proposals are fused
/// by `combine` (a weighted mean or the median over the stations present); if i < S the fused state is re-perturbed, x_{i+1} = fused +
/// sigma_{i+1} eps. `zs` holds M conditions [N, latent_dim]. Returns the last fused state
/// [N, 3].
pub(crate) fn sample(
    net: &ConsistencyNet,
    zs: &[Tensor],
    combine: &Combine,
    steps: usize,
    rng: &mut NoiseRng,
) -> Tensor {
    let m = zs.len() as i64;
    let n = zs[0].size()[0];
    let dev = zs[0].device();
    let sigmas = net.schedule().sampling_sigmas(steps.max(1));
    let z_all = Tensor::cat(zs, 0);
    let mut x = rng.normal(&[n, 3], dev) * sigmas[0];
    let mut fused = x.shallow_clone();
    for (i, &s) in sigmas.iter().enumerate() {
        let sigma = Tensor::full([m * n, 1], s, (Kind::Float, dev));
        let proposals = net.forward(&x.repeat([m, 1]), &sigma, &z_all).view([m, n, 3]);
        fused = combine.apply(&proposals);
        if let Some(&next) = sigmas.get(i + 1) {
            x = &fused + rng.normal(&[n, 3], dev) * next;
        }
    }
    fused
}
