//! FC-AE-GPR (fully supervised): a fully connected autoencoder trained on the labelled CSI,
//! then exact Gaussian-process regression from its latent code to each coordinate.
//!
//! The original paper (reference 10636967 of ours) was not available to us; this is our
//! reading of its name and of how the SkySense paper describes it: the autoencoder sees only the
//! labelled features (reconstruction MSE), its encoder is then frozen, and one GP per normalized
//! coordinate (RBF plus white kernel, hyperparameters by maximum marginal likelihood) maps the
//! code z to the position. Fusion averages the per-station posterior means.

use serde::{Deserialize, Serialize};
use std::path::Path;
use tch::Tensor;

use super::{fuse_estimates, Autoencoder, AutoencoderConfig, GaussianProcess, GpConfig, Localizer};
use crate::atomic::write_folder;
use crate::checkpoint::{read_meta, torch_file, write_json_file};
use crate::config::{DeviceChoice, SkySenseConfig};
use crate::error::{check_shape, LearnError, Result};
use crate::fusion::Views;
use crate::normalizer::CoordNormalizer;

const GP_FILE: &str = "gp.safetensors";

/// `meta.json` of the top folder of an FC-AE-GPR checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FcAeGprMeta {
    gp: GpConfig,
    normalizer: CoordNormalizer,
    fitted: bool,
}

/// The autoencoder (`autoencoder/` in checkpoints) and, after
/// [`Localizer::finish_training`], the GP on its codes (`gp.safetensors`).
#[derive(Debug)]
pub struct FcAeGpr {
    autoencoder: Autoencoder,
    gp_cfg: GpConfig,
    gp: Option<GaussianProcess>,
    normalizer: CoordNormalizer,
}

impl FcAeGpr {
    /// A fresh model: encoder sizes from `cfg.encoder`, optimizer from `ae`, GP settings `gp`,
    /// GP targets normalized by `normalizer`.
    pub fn new(
        cfg: &SkySenseConfig,
        ae: &AutoencoderConfig,
        gp: &GpConfig,
        normalizer: CoordNormalizer,
    ) -> Result<Self> {
        Ok(Self { autoencoder: Autoencoder::new(cfg, ae)?, gp_cfg: gp.clone(), gp: None, normalizer })
    }

    /// Rebuilds the model saved by [`Localizer::save`] in `dir` on `device`.
    pub fn load(dir: &Path, device: DeviceChoice) -> Result<Self> {
        let meta: FcAeGprMeta = read_meta(dir)?;
        let autoencoder = Autoencoder::load(&dir.join("autoencoder"), device)?;
        let gp = if meta.fitted {
            Some(GaussianProcess::from_tensors(&Tensor::read_safetensors(dir.join(GP_FILE))?, device.device())?)
        } else {
            None
        };
        Ok(Self { autoencoder, gp_cfg: meta.gp, gp, normalizer: meta.normalizer })
    }

    /// The autoencoder.
    pub fn autoencoder(&self) -> &Autoencoder {
        &self.autoencoder
    }

    /// The GP, once fitted.
    pub fn gp(&self) -> Option<&GaussianProcess> {
        self.gp.as_ref()
    }

    /// One station's estimate: GP posterior mean at the code of `h` [N, d] -> [N, 3] (m).
    pub fn estimate(&self, h: &Tensor) -> Result<Tensor> {
        let gp = self.gp.as_ref().ok_or(LearnError::NotFitted("FC-AE-GPR's Gaussian process"))?;
        let (mean, _) = gp.predict(&self.autoencoder.encode(h)?)?;
        Ok(self.normalizer.denormalize(&mean.to_kind(tch::Kind::Float)))
    }
}

impl Localizer for FcAeGpr {
    fn name(&self) -> String {
        "fc-ae-gpr".into()
    }

    /// A reconstruction step on the labelled features (the positions only enter
    /// [`Localizer::finish_training`]); loss in feature units^2.
    fn train_step(&mut self, h: &Tensor, x0: &Tensor) -> Result<f64> {
        check_shape("positions", x0, &[h.size()[0], 3])?;
        self.autoencoder.reconstruction_step(h)
    }

    /// Fits the GP from the codes of `h` [N, d] to the normalized `x0` [N, 3].
    fn finish_training(&mut self, h: &Tensor, x0: &Tensor) -> Result<()> {
        check_shape("positions", x0, &[h.size()[0], 3])?;
        let z = self.autoencoder.encode(h)?;
        let y = self.normalizer.normalize(&x0.to_device(z.device()));
        self.gp = Some(GaussianProcess::fit(&z, &y, &self.gp_cfg)?);
        Ok(())
    }

    fn predict(&mut self, per_bs: &[Option<Tensor>], _steps: usize) -> Result<Tensor> {
        fuse_estimates(&Views::new(per_bs)?, |h| self.estimate(h))
    }

    fn save(&self, dir: &Path) -> Result<()> {
        write_folder(dir, |dir| {
            self.autoencoder.save(&dir.join("autoencoder"))?;
            if let Some(gp) = &self.gp {
                let path = dir.join(GP_FILE);
                Tensor::write_safetensors(&gp.tensors(), &path).map_err(torch_file(path))?;
            }
            let meta = FcAeGprMeta { gp: self.gp_cfg.clone(), normalizer: self.normalizer, fitted: self.gp.is_some() };
            write_json_file(dir, &meta)
        })
    }
}
