//! SSLUL (semi-supervised, reconstruction-based): an autoencoder pretrained by MSE
//! reconstruction on all unlabelled CSI, then a regression head on its encoder trained on the
//! labelled subset, the encoder fine-tuned at the lower rate `train.lr_encoder`.

use std::path::Path;
use tch::Tensor;

use super::{Autoencoder, AutoencoderConfig, Discriminative, Localizer};
use crate::atomic::write_folder;
use crate::config::{DeviceChoice, SkySenseConfig};
use crate::error::Result;
use crate::normalizer::CoordNormalizer;

/// The reconstruction stage ([`Autoencoder`], `autoencoder/` in checkpoints) and the regressor
/// built on its encoder ([`Discriminative`], `regressor/`). Pretrain first, then train: the
/// pretrained encoder is copied into the regressor at the end of [`Sslul::pretrain`].
#[derive(Debug)]
pub struct Sslul {
    autoencoder: Autoencoder,
    regressor: Discriminative,
}

impl Sslul {
    /// A fresh model; `cfg.train.encoder` should be `fine_tune` (the method's setting).
    pub fn new(cfg: &SkySenseConfig, ae: &AutoencoderConfig, normalizer: CoordNormalizer) -> Result<Self> {
        Ok(Self { autoencoder: Autoencoder::new(cfg, ae)?, regressor: Discriminative::new(cfg, normalizer)? })
    }

    /// Rebuilds the model saved by [`Localizer::save`] in `dir` on `device`.
    pub fn load(dir: &Path, device: DeviceChoice) -> Result<Self> {
        Ok(Self {
            autoencoder: Autoencoder::load(&dir.join("autoencoder"), device)?,
            regressor: Discriminative::load(&dir.join("regressor"), device)?,
        })
    }

    /// The unlabelled stage: at most `steps` reconstruction steps over feature batches
    /// ([B, d] each, all stations' unlabelled snapshots), then the encoder is copied into the
    /// regressor; returns the last reconstruction loss (feature units^2).
    pub fn pretrain<I: IntoIterator<Item = Tensor>>(&mut self, batches: I, steps: u64) -> Result<Option<f64>> {
        let loss = self.autoencoder.pretrain(batches, steps)?;
        self.regressor.copy_encoder_from(self.autoencoder.var_store())?;
        Ok(loss)
    }

    /// The reconstruction stage.
    pub fn autoencoder(&self) -> &Autoencoder {
        &self.autoencoder
    }

    /// The regressor.
    pub fn regressor(&self) -> &Discriminative {
        &self.regressor
    }
}

impl Localizer for Sslul {
    fn name(&self) -> String {
        format!("sslul-{}", self.regressor.config().backbone.kind.name())
    }

    fn train_step(&mut self, h: &Tensor, x0: &Tensor) -> Result<f64> {
        self.regressor.train_step(h, x0)
    }

    fn predict(&mut self, per_bs: &[Option<Tensor>], steps: usize) -> Result<Tensor> {
        self.regressor.predict(per_bs, steps)
    }

    fn save(&self, dir: &Path) -> Result<()> {
        write_folder(dir, |dir| {
            self.autoencoder.save(&dir.join("autoencoder"))?;
            self.regressor.save(&dir.join("regressor"))
        })
    }
}
