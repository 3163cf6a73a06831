//! The paper's baselines (section IV) behind one interface with SkySense, so that an evaluation
//! can train and query every method the same way and put them side by side in one table.
//!
//! - [`Discriminative`]: the encoder E_theta (SSL-pretrained for the semi-supervised column,
//!   random for the fully supervised one) with an MLP, CNN or U-Net regression head (the
//!   backbones of [`crate::consistency`], ~1.9 M parameters), trained with MSE; fusion averages
//!   the per-BS estimates.
//! - [`Ddpm`]: epsilon prediction on the same backbones, conditioned on z, T = 1000 steps of a
//!   [`crate::schedule::DdpmSchedule`]; ancestral sampling with all T steps or DDIM with a strided
//!   subset; fusion averages the per-BS noise predictions at every step.
//! - [`FcAeGpr`]: a fully connected [`Autoencoder`] trained on the labelled CSI, then exact
//!   [`GaussianProcess`] regression from its code to each coordinate.
//! - [`Sslul`]: an [`Autoencoder`] pretrained by reconstruction on all unlabelled CSI, then a
//!   [`Discriminative`] regressor on its encoder, fine-tuned on the labelled subset.
//!
//! Every method, [`crate::ConsistencyModel`] included, implements [`Localizer`]: labelled
//! batches in (features h [B, d], positions [B, 3] m), positions [N, 3] m out, per station or
//! fused. Unlabelled pretraining is explicit and method-specific:
//! [`Discriminative::load_encoder`] takes an [`crate::SslModel`], [`Sslul::pretrain`] runs the
//! reconstruction stage.
//!
//! Checkpoints are folders in the layout of [`crate::checkpoint`] (weights, optimizer state,
//! `meta.json`); each baseline has a `load(dir, device)`.

mod autoencoder;
mod ddpm;
mod discriminative;
mod fc_ae_gpr;
mod gp;
mod sslul;

pub use autoencoder::{Autoencoder, AutoencoderConfig};
pub use ddpm::{Ddpm, DdpmConfig};
pub use discriminative::Discriminative;
pub use fc_ae_gpr::FcAeGpr;
pub use gp::{GaussianProcess, GpConfig, GpHyper};
pub use sslul::Sslul;

use std::path::Path;
use tch::Tensor;

use crate::error::Result;
use crate::fusion::{fuse, Views};
use crate::model::ConsistencyModel;
use crate::progress::Progress;

/// A localization method: trained on labelled snapshots, queried per base station or fused.
///
/// Features are one station's h [N, d] (d = `encoder.input_dim`); positions are metres in the
/// local East-North-Up frame. The trait is object safe, so an evaluation can hold
/// `Vec<Box<dyn Localizer>>`.
pub trait Localizer {
    /// The method's name for tables, e.g. `skysense-unet`, `ddpm-mlp`, `fc-ae-gpr`.
    fn name(&self) -> String;

    /// One optimizer step on labelled features `h` [B, d] and positions `x0` [B, 3] (m);
    /// returns the training loss before the step (its units are the method's own: normalized
    /// units^2 for the regressions and the diffusion models, feature units^2 for FC-AE-GPR's
    /// reconstruction).
    fn train_step(&mut self, h: &Tensor, x0: &Tensor) -> Result<f64>;

    /// Called once after the last [`Localizer::train_step`] with the whole labelled set,
    /// `h` [N, d] and `x0` [N, 3] m: FC-AE-GPR fits and conditions its GP here; the other
    /// methods do nothing.
    fn finish_training(&mut self, h: &Tensor, x0: &Tensor) -> Result<()> {
        let _ = (h, x0);
        Ok(())
    }

    /// Position estimates [N, 3] (m). `per_bs` holds each station's features [N, d], `None` for
    /// a station that did not take part: one `Some` gives that station's estimate, several give
    /// the method's fusion. `steps` is the number of sampling steps of the generative methods
    /// (SkySense's S, DDPM's strided subset); the regressions ignore it.
    fn predict(&mut self, per_bs: &[Option<Tensor>], steps: usize) -> Result<Tensor>;

    /// Writes a checkpoint folder `dir` atomically (a previous one is replaced; see
    /// [`crate::atomic::write_folder`]) that the method's `load` reads back.
    fn save(&self, dir: &Path) -> Result<()>;

    /// Runs `steps` train steps over `batches` (`(h [B, d], x0 [B, 3] m)`, stopping early if it
    /// ends), printing a progress line every `log_every` steps (0: never); returns the last
    /// loss (`None` if no step ran).
    fn fit(
        &mut self,
        batches: &mut dyn Iterator<Item = (Tensor, Tensor)>,
        steps: u64,
        log_every: u64,
    ) -> Result<Option<f64>> {
        let mut progress = Progress::new(self.name(), log_every, 0, steps);
        let mut taken = 0;
        progress.run(batches.take(steps as usize), |(h, x0)| {
            let loss = self.train_step(&h, &x0)?;
            taken += 1;
            Ok((taken, loss))
        })
    }
}

impl Localizer for ConsistencyModel {
    fn name(&self) -> String {
        format!("skysense-{}", self.config().backbone.kind.name())
    }

    fn train_step(&mut self, h: &Tensor, x0: &Tensor) -> Result<f64> {
        ConsistencyModel::train_step(self, h, x0)
    }

    fn predict(&mut self, per_bs: &[Option<Tensor>], steps: usize) -> Result<Tensor> {
        ConsistencyModel::predict(self, per_bs, steps)
    }

    fn save(&self, dir: &Path) -> Result<()> {
        ConsistencyModel::save(self, dir)
    }
}

/// Fusion of a method that estimates per station: `estimate` maps one station's features
/// [N, d] to positions [N, 3]; the estimates are averaged over the stations that observed each
/// snapshot (the mask of `views`).
pub(crate) fn fuse_estimates(views: &Views, mut estimate: impl FnMut(&Tensor) -> Result<Tensor>) -> Result<Tensor> {
    let estimates = views.features.iter().map(&mut estimate).collect::<Result<Vec<_>>>()?;
    let weights = views.present.to_device(estimates[0].device());
    Ok(fuse(&Tensor::stack(&estimates, 0), &weights))
}
