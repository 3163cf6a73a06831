//! DDPM on the SkySense backbones (Ho et al. 2020): a noise predictor eps_phi(x_t, t, z) on
//! normalized 3-D positions, trained by the simple epsilon loss, sampled ancestrally with all T
//! steps or by DDIM (Song et al. 2021) over a strided subset of timesteps; at every step the
//! per-station noise predictions are averaged (multi-BS fusion).

use serde::{Deserialize, Serialize};
use std::path::Path;
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

use super::Localizer;
use crate::checkpoint::{read_meta, read_weights, write_checkpoint};
use crate::config::{DeviceChoice, SkySenseConfig};
use crate::consistency::{Backbone, TimeEmbedding};
use crate::encoder::{copy_encoder, Encoder};
use crate::error::{check_shape, LearnError, Result};
use crate::fusion::{fuse, Views};
use crate::normalizer::CoordNormalizer;
use crate::optim::Adam;
use crate::rng::{with_seed, NoiseRng, NoiseRngState};
use crate::schedule::{BetaSchedule, DdpmSchedule};
use crate::ssl::SslModel;

/// Diffusion settings of the DDPM baseline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DdpmConfig {
    /// Number of diffusion steps T.
    pub timesteps: usize,
    /// The beta schedule (linear 1e-4 .. 0.02 by default).
    pub betas: BetaSchedule,
    /// DDIM's eta for strided sampling with fewer than T steps (0: deterministic DDIM, 1: the
    /// DDPM posterior variance). With all T steps the sampler is always ancestral (eta = 1).
    pub ddim_eta: f64,
    /// Every step's x0 estimate is clipped to [-x0_clip, x0_clip] per axis (normalized units,
    /// labels have std 1) and the noise recomputed from it, as in Ho et al.'s sampler; 0: no
    /// clipping. Early steps divide by sqrt(alpha_bar_T) (about 0.006), so without it a
    /// few-step sample lands hundreds of metres away.
    pub x0_clip: f64,
}

impl Default for DdpmConfig {
    fn default() -> Self {
        Self { timesteps: 1000, betas: BetaSchedule::default(), ddim_eta: 0.0, x0_clip: 3.0 }
    }
}

impl DdpmConfig {
    /// Checks T >= 1, betas in (0, 1) with start <= end, eta in [0, 1], clip >= 0.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, value: String, expected: &'static str| {
            Err(LearnError::Config { field, value, expected })
        };
        if self.timesteps < 1 {
            return bad("ddpm.timesteps", self.timesteps.to_string(), ">= 1");
        }
        if let BetaSchedule::Linear { beta_start, beta_end } = self.betas {
            if !(beta_start > 0.0 && beta_start <= beta_end && beta_end < 1.0) {
                return bad("ddpm.betas", format!("{beta_start}..{beta_end}"), "0 < beta_start <= beta_end < 1");
            }
        }
        if !(0.0..=1.0).contains(&self.ddim_eta) {
            return bad("ddpm.ddim_eta", self.ddim_eta.to_string(), "in [0, 1]");
        }
        if !(self.x0_clip >= 0.0) {
            return bad("ddpm.x0_clip", self.x0_clip.to_string(), ">= 0 (0: no clipping)");
        }
        Ok(())
    }
}

/// `meta.json` of a DDPM checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DdpmMeta {
    config: SkySenseConfig,
    ddpm: DdpmConfig,
    normalizer: CoordNormalizer,
    step: u64,
    rng: NoiseRngState,
}

/// Encoder E_theta and noise predictor eps_phi([x_t, emb(t / T), z]) (the backbone
/// `cfg.backbone.kind`), with Adam state and noise stream. Parameters: `encoder.*`,
/// `ddpm.net.*`. Learning rates and encoder treatment as for SkySense (`cfg.train`).
#[derive(Debug)]
pub struct Ddpm {
    cfg: SkySenseConfig,
    ddpm: DdpmConfig,
    vs: nn::VarStore,
    encoder: Encoder,
    net: Backbone,
    time: TimeEmbedding,
    schedule: DdpmSchedule,
    /// alpha_bar_t for t = 1..T, [T], on the model's device.
    alpha_bar: Tensor,
    normalizer: CoordNormalizer,
    opt: Adam,
    rng: NoiseRng,
    step: u64,
}

impl Ddpm {
    /// A freshly initialized DDPM (seeded by `cfg.seed`) on positions normalized by
    /// `normalizer`.
    pub fn new(cfg: &SkySenseConfig, ddpm: &DdpmConfig, normalizer: CoordNormalizer) -> Result<Self> {
        cfg.validate()?;
        ddpm.validate()?;
        let dev = cfg.device.device();
        let vs = nn::VarStore::new(dev);
        let in_dim = 3 + cfg.backbone.time_embedding_dim + cfg.encoder.latent_dim;
        let (encoder, net) = with_seed(cfg.seed, || {
            let root = vs.root();
            (
                Encoder::new(&(&root / "encoder"), &cfg.encoder),
                Backbone::new(&(&root / "ddpm" / "net"), &cfg.backbone, in_dim),
            )
        });
        let schedule = DdpmSchedule::new(ddpm.betas, ddpm.timesteps);
        let alpha_bar = Tensor::from_slice(schedule.alpha_bars()).to_kind(Kind::Float).to_device(dev);
        let opt = Adam::stage_two(&vs, "ddpm.", &cfg.train);
        let time = TimeEmbedding::new(cfg.backbone.time_embedding_dim, dev);
        Ok(Self {
            cfg: cfg.clone(),
            ddpm: ddpm.clone(),
            vs,
            encoder,
            net,
            time,
            schedule,
            alpha_bar,
            normalizer,
            opt,
            rng: NoiseRng::new(cfg.seed),
            step: 0,
        })
    }

    /// Rebuilds the DDPM saved in `dir` on `device`.
    pub fn load(dir: &Path, device: DeviceChoice) -> Result<Self> {
        let mut meta: DdpmMeta = read_meta(dir)?;
        meta.config.device = device;
        let mut model = Self::new(&meta.config, &meta.ddpm, meta.normalizer)?;
        read_weights(dir, &mut model.vs, &mut model.opt)?;
        model.rng = NoiseRng::from_state(&meta.rng);
        model.step = meta.step;
        Ok(model)
    }

    /// Copies the SSL-pretrained encoder of `ssl` (the semi-supervised column).
    pub fn load_encoder(&mut self, ssl: &SslModel) -> Result<()> {
        copy_encoder(ssl.var_store(), &self.vs)
    }

    /// The diffusion schedule.
    pub fn schedule(&self) -> &DdpmSchedule {
        &self.schedule
    }

    /// Optimizer steps taken so far.
    pub fn step(&self) -> u64 {
        self.step
    }

    fn features(&self, h: &Tensor) -> Result<Tensor> {
        check_shape("features", h, &[-1, self.cfg.encoder.input_dim])?;
        Ok(h.to_device(self.vs.device()).to_kind(Kind::Float))
    }

    /// eps_phi: `x` [B, 3] noisy normalized positions, `t` [B, 1] their timesteps (1..=T, as
    /// floats), `z` [B, latent_dim] -> predicted noise [B, 3].
    fn eps(&self, x: &Tensor, t: &Tensor, z: &Tensor) -> Tensor {
        let emb = self.time.embed(&(t / self.schedule.len() as f64));
        self.net.forward(&Tensor::cat(&[x.shallow_clone(), emb, z.shallow_clone()], 1))
    }

    /// The sampler on normalized coordinates for the conditions `zs` (M x [N, latent_dim]) and
    /// fusion weights [M, N]: x_T ~ N(0, I); at each visited timestep t (next t') the fused
    /// noise eps = weighted mean of the stations' predictions gives x0 = (x_t - sqrt(1 - a_t)
    /// eps) / sqrt(a_t) (clipped to +-x0_clip, eps then recomputed from it) and
    /// x_t' = sqrt(a_t') x0 + sqrt(1 - a_t' - s^2) eps + s noise, with
    /// s = eta sqrt((1 - a_t') / (1 - a_t)) sqrt(1 - a_t / a_t') (a = alpha_bar, a_0 = 1).
    fn sample(&mut self, zs: &[Tensor], weights: &Tensor, steps: usize) -> Tensor {
        let (m, n) = (zs.len() as i64, zs[0].size()[0]);
        let dev = zs[0].device();
        let ts = self.schedule.timesteps(steps);
        let eta = if ts.len() == self.schedule.len() { 1.0 } else { self.ddpm.ddim_eta };
        let z_all = Tensor::cat(zs, 0);
        let mut x = self.rng.normal(&[n, 3], dev);
        for (i, &t) in ts.iter().enumerate() {
            let t_next = ts.get(i + 1).copied().unwrap_or(0);
            let tt = Tensor::full([m * n, 1], t as f64, (Kind::Float, dev));
            let mut eps = fuse(&self.eps(&x.repeat([m, 1]), &tt, &z_all).view([m, n, 3]), weights);
            let (a, a_next) = (self.schedule.alpha_bar(t), self.schedule.alpha_bar(t_next));
            let mut x0 = (&x - &eps * (1.0 - a).sqrt()) / a.sqrt();
            if self.ddpm.x0_clip > 0.0 {
                x0 = x0.clamp(-self.ddpm.x0_clip, self.ddpm.x0_clip);
                eps = (&x - &x0 * a.sqrt()) / (1.0 - a).sqrt();
            }
            let s = eta * ((1.0 - a_next) / (1.0 - a)).sqrt() * (1.0 - a / a_next).max(0.0).sqrt();
            x = x0 * a_next.sqrt() + eps * (1.0 - a_next - s * s).max(0.0).sqrt();
            if s > 0.0 {
                x += self.rng.normal(&[n, 3], dev) * s;
            }
        }
        x
    }
}

impl Localizer for Ddpm {
    fn name(&self) -> String {
        format!("ddpm-{}", self.cfg.backbone.kind.name())
    }

    /// Loss: t ~ U{1..T}, eps ~ N(0, I), mean over the batch of |eps_phi(sqrt(a_t) x0 +
    /// sqrt(1 - a_t) eps, t, z) - eps|^2 (normalized units).
    fn train_step(&mut self, h: &Tensor, x0: &Tensor) -> Result<f64> {
        let h = self.features(h)?;
        let b = h.size()[0];
        check_shape("positions", x0, &[b, 3])?;
        let dev = self.vs.device();
        let x0 = self.normalizer.normalize(&x0.to_device(dev));
        let z = self.encoder.condition(&h, self.cfg.train.encoder);
        let t_max = self.schedule.len() as i64;
        let idx = self.rng.uniform(&[b], 0.0, t_max as f64, dev).floor().to_kind(Kind::Int64).clamp(0, t_max - 1);
        let a = self.alpha_bar.index_select(0, &idx).unsqueeze(1);
        let noise = self.rng.normal(&[b, 3], dev);
        let xt = a.sqrt() * &x0 + (a.neg() + 1.0).sqrt() * &noise;
        let t = (idx + 1).to_kind(Kind::Float).unsqueeze(1);
        let loss = (self.eps(&xt, &t, &z) - noise).square().sum_dim_intlist(1, false, None).mean(None);
        let value = self.opt.minimize(&loss);
        self.step += 1;
        Ok(value)
    }

    /// `steps >= T`: ancestral sampling over all T timesteps; fewer: DDIM over
    /// [`DdpmSchedule::timesteps`]`(steps)` with `ddim_eta`.
    fn predict(&mut self, per_bs: &[Option<Tensor>], steps: usize) -> Result<Tensor> {
        let views = Views::new(per_bs)?;
        let zs = views
            .features
            .iter()
            .map(|h| {
                let h = self.features(h)?;
                Ok(tch::no_grad(|| self.encoder.forward(&h)))
            })
            .collect::<Result<Vec<_>>>()?;
        let weights = views.present.to_device(self.vs.device());
        let x = tch::no_grad(|| self.sample(&zs, &weights, steps));
        Ok(self.normalizer.denormalize(&x))
    }

    fn save(&self, dir: &Path) -> Result<()> {
        let meta = DdpmMeta {
            config: self.cfg.clone(),
            ddpm: self.ddpm.clone(),
            normalizer: self.normalizer,
            step: self.step,
            rng: self.rng.state(),
        };
        write_checkpoint(dir, &self.vs, &self.opt, &meta)
    }
}
