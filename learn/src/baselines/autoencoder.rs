//! The fully connected autoencoder of FC-AE-GPR and SSLUL: the encoder E_theta (the same
//! network as SkySense's, sizes from [`crate::EncoderConfig`]) and a mirrored decoder, trained
//! by MSE reconstruction of the features.

use serde::{Deserialize, Serialize};
use std::path::Path;
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

use crate::checkpoint::{read_meta, read_weights, write_checkpoint};
use crate::config::{DeviceChoice, SkySenseConfig};
use crate::encoder::{Encoder, EncoderConfig};
use crate::error::{check_shape, LearnError, Result};
use crate::optim::named_trainables;
use crate::optim::Adam;
use crate::progress::Progress;
use crate::rng::with_seed;

/// Optimizer of the reconstruction stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutoencoderConfig {
    /// Adam learning rate of encoder and decoder.
    pub lr: f64,
    /// Progress line every this many steps of [`Autoencoder::pretrain`] (0: never).
    pub log_every: u64,
}

impl Default for AutoencoderConfig {
    fn default() -> Self {
        Self { lr: 1e-3, log_every: 500 }
    }
}

impl AutoencoderConfig {
    /// Checks lr >= 0.
    pub fn validate(&self) -> Result<()> {
        if !(self.lr >= 0.0) {
            return Err(LearnError::Config { field: "autoencoder.lr", value: self.lr.to_string(), expected: ">= 0" });
        }
        Ok(())
    }
}

/// `meta.json` of an autoencoder checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct AutoencoderMeta {
    config: SkySenseConfig,
    autoencoder: AutoencoderConfig,
    step: u64,
}

/// Encoder E_theta, h [B, d] -> z [B, latent_dim], and decoder z -> h-hat [B, d] (an MLP of
/// the encoder's width and depth). Parameters: `encoder.*` (loadable into the regressors like an
/// SSL encoder), `decoder.*`.
#[derive(Debug)]
pub struct Autoencoder {
    cfg: SkySenseConfig,
    ae: AutoencoderConfig,
    vs: nn::VarStore,
    encoder: Encoder,
    decoder: Encoder,
    opt: Adam,
    step: u64,
}

impl Autoencoder {
    /// A freshly initialized autoencoder (seeded by `cfg.seed`) on `cfg.device`.
    pub fn new(cfg: &SkySenseConfig, ae: &AutoencoderConfig) -> Result<Self> {
        cfg.validate()?;
        ae.validate()?;
        let vs = nn::VarStore::new(cfg.device.device());
        let e = &cfg.encoder;
        let mirrored = EncoderConfig { input_dim: e.latent_dim, latent_dim: e.input_dim, ..e.clone() };
        let (encoder, decoder) = with_seed(cfg.seed, || {
            let root = vs.root();
            (Encoder::new(&(&root / "encoder"), e), Encoder::new(&(&root / "decoder"), &mirrored))
        });
        let opt = Adam::new(vec![(ae.lr, named_trainables(&vs, ""))]);
        Ok(Self { cfg: cfg.clone(), ae: ae.clone(), vs, encoder, decoder, opt, step: 0 })
    }

    /// Rebuilds the autoencoder saved by [`Autoencoder::save`] in `dir` on `device`.
    pub fn load(dir: &Path, device: DeviceChoice) -> Result<Self> {
        let mut meta: AutoencoderMeta = read_meta(dir)?;
        meta.config.device = device;
        let mut model = Self::new(&meta.config, &meta.autoencoder)?;
        read_weights(dir, &mut model.vs, &mut model.opt)?;
        model.step = meta.step;
        Ok(model)
    }

    /// Writes the checkpoint folder `dir`.
    pub fn save(&self, dir: &Path) -> Result<()> {
        let meta = AutoencoderMeta { config: self.cfg.clone(), autoencoder: self.ae.clone(), step: self.step };
        write_checkpoint(dir, &self.vs, &self.opt, &meta)
    }

    fn features(&self, h: &Tensor) -> Result<Tensor> {
        check_shape("features", h, &[-1, self.cfg.encoder.input_dim])?;
        Ok(h.to_device(self.vs.device()).to_kind(Kind::Float))
    }

    /// The reconstruction loss of `h` [B, d]: mean over the batch of |h - D(E(h))|^2 / d
    /// (feature units^2), with gradient.
    pub fn reconstruction_loss(&self, h: &Tensor) -> Result<Tensor> {
        let h = self.features(h)?;
        Ok(self.decoder.forward(&self.encoder.forward(&h)).mse_loss(&h, tch::Reduction::Mean))
    }

    /// One Adam step of reconstruction on `h` [B, d]; returns the loss before the step.
    pub fn reconstruction_step(&mut self, h: &Tensor) -> Result<f64> {
        let loss = self.reconstruction_loss(h)?;
        let value = self.opt.minimize(&loss);
        self.step += 1;
        Ok(value)
    }

    /// At most `steps` reconstruction steps over the feature batches `batches` ([B, d] each),
    /// printing progress every `log_every` steps; returns the last loss (`None` if none ran).
    pub fn pretrain<I: IntoIterator<Item = Tensor>>(&mut self, batches: I, steps: u64) -> Result<Option<f64>> {
        let mut progress = Progress::new("autoencoder", self.ae.log_every, self.step, self.step + steps);
        progress.run(batches.into_iter().take(steps as usize), |h| {
            let loss = self.reconstruction_step(&h)?;
            Ok((self.step, loss))
        })
    }

    /// Codes z = E(h): `h` [N, d] -> [N, latent_dim], without gradient.
    pub fn encode(&self, h: &Tensor) -> Result<Tensor> {
        let h = self.features(h)?;
        Ok(tch::no_grad(|| self.encoder.forward(&h)))
    }

    /// The configuration it was built from.
    pub fn config(&self) -> &SkySenseConfig {
        &self.cfg
    }

    /// Reconstruction steps taken so far.
    pub fn step(&self) -> u64 {
        self.step
    }

    /// The variables (`encoder.*`, `decoder.*`).
    pub fn var_store(&self) -> &nn::VarStore {
        &self.vs
    }
}
