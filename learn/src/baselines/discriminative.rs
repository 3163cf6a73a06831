//! Discriminative regression: position = head(E_theta(h)), trained with MSE on the labelled
//! snapshots; fusion averages the per-station estimates.

use serde::{Deserialize, Serialize};
use std::path::Path;
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

use super::{fuse_estimates, Localizer};
use crate::checkpoint::{read_meta, read_weights, write_checkpoint};
use crate::config::{DeviceChoice, SkySenseConfig};
use crate::consistency::Backbone;
use crate::encoder::{copy_encoder, Encoder};
use crate::error::{check_shape, Result};
use crate::fusion::Views;
use crate::normalizer::CoordNormalizer;
use crate::optim::Adam;
use crate::rng::with_seed;
use crate::ssl::SslModel;

/// `meta.json` of a discriminative checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DiscriminativeMeta {
    config: SkySenseConfig,
    normalizer: CoordNormalizer,
    step: u64,
}

/// Encoder E_theta and a regression head (the backbone `cfg.backbone.kind`, input z, output
/// the normalized position) with their Adam state. Parameters: `encoder.*`, `head.*`. The head
/// trains at `train.lr`; the encoder as `train.encoder` says (fine-tuned at `train.lr_encoder`
/// after [`Discriminative::load_encoder`] for the semi-supervised column, `scratch` for the
/// fully supervised one).
#[derive(Debug)]
pub struct Discriminative {
    cfg: SkySenseConfig,
    vs: nn::VarStore,
    encoder: Encoder,
    head: Backbone,
    normalizer: CoordNormalizer,
    opt: Adam,
    step: u64,
}

impl Discriminative {
    /// A freshly initialized regressor (seeded by `cfg.seed`) on positions normalized by
    /// `normalizer`.
    pub fn new(cfg: &SkySenseConfig, normalizer: CoordNormalizer) -> Result<Self> {
        cfg.validate()?;
        let vs = nn::VarStore::new(cfg.device.device());
        let (encoder, head) = with_seed(cfg.seed, || {
            let root = vs.root();
            (
                Encoder::new(&(&root / "encoder"), &cfg.encoder),
                Backbone::new(&(&root / "head"), &cfg.backbone, cfg.encoder.latent_dim),
            )
        });
        let opt = Adam::stage_two(&vs, "head.", &cfg.train);
        Ok(Self { cfg: cfg.clone(), vs, encoder, head, normalizer, opt, step: 0 })
    }

    /// Rebuilds the regressor saved in `dir` on `device`.
    pub fn load(dir: &Path, device: DeviceChoice) -> Result<Self> {
        let mut meta: DiscriminativeMeta = read_meta(dir)?;
        meta.config.device = device;
        let mut model = Self::new(&meta.config, meta.normalizer)?;
        read_weights(dir, &mut model.vs, &mut model.opt)?;
        model.step = meta.step;
        Ok(model)
    }

    /// Copies the SSL-pretrained encoder of `ssl` (same `encoder` config): the semi-supervised
    /// variant.
    pub fn load_encoder(&mut self, ssl: &SslModel) -> Result<()> {
        copy_encoder(ssl.var_store(), &self.vs)
    }

    /// Copies the `encoder.*` variables of another model's store (an [`super::Autoencoder`]'s,
    /// for SSLUL).
    pub(crate) fn copy_encoder_from(&mut self, src: &nn::VarStore) -> Result<()> {
        copy_encoder(src, &self.vs)
    }

    /// The configuration it was built from.
    pub fn config(&self) -> &SkySenseConfig {
        &self.cfg
    }

    /// Optimizer steps taken so far.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// Number of scalar parameters of the head.
    pub fn head_parameters(&self) -> i64 {
        self.vs.variables().iter().filter(|(n, _)| n.starts_with("head.")).map(|(_, t)| t.numel() as i64).sum()
    }

    fn features(&self, h: &Tensor) -> Result<Tensor> {
        check_shape("features", h, &[-1, self.cfg.encoder.input_dim])?;
        Ok(h.to_device(self.vs.device()).to_kind(Kind::Float))
    }

    /// One station's estimate: `h` [N, d] -> positions [N, 3] (m), without gradient.
    pub fn estimate(&self, h: &Tensor) -> Result<Tensor> {
        let h = self.features(h)?;
        let x = tch::no_grad(|| self.head.forward(&self.encoder.forward(&h)));
        Ok(self.normalizer.denormalize(&x))
    }
}

impl Localizer for Discriminative {
    fn name(&self) -> String {
        format!("discriminative-{}", self.cfg.backbone.kind.name())
    }

    /// Loss: mean over the batch of the squared distance |head(E(h)) - x0|^2 in normalized
    /// units.
    fn train_step(&mut self, h: &Tensor, x0: &Tensor) -> Result<f64> {
        let h = self.features(h)?;
        check_shape("positions", x0, &[h.size()[0], 3])?;
        let x0 = self.normalizer.normalize(&x0.to_device(self.vs.device()));
        let pred = self.head.forward(&self.encoder.condition(&h, self.cfg.train.encoder));
        let loss = (pred - x0).square().sum_dim_intlist(1, false, None).mean(None);
        let value = self.opt.minimize(&loss);
        self.step += 1;
        Ok(value)
    }

    fn predict(&mut self, per_bs: &[Option<Tensor>], _steps: usize) -> Result<Tensor> {
        fuse_estimates(&Views::new(per_bs)?, |h| self.estimate(h))
    }

    fn save(&self, dir: &Path) -> Result<()> {
        let meta = DiscriminativeMeta { config: self.cfg.clone(), normalizer: self.normalizer, step: self.step };
        write_checkpoint(dir, &self.vs, &self.opt, &meta)
    }
}
