//! Stage I network: the encoder E_theta (features h -> representation z) and the projector
//! (z -> z'), section III-A of the paper.

use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::Tensor;

use crate::error::{LearnError, Result};

/// How the encoder is treated during stage II (Algorithm 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EncoderTraining {
    /// The (pre-trained) encoder is fine-tuned with the small learning rate `lr_encoder`.
    #[default]
    FineTune,
    /// The encoder is not updated.
    Frozen,
    /// The encoder starts from random weights and trains with the backbone's rate `lr`
    /// (ablation without stage I).
    Scratch,
}

/// Sizes of the encoder and its projector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderConfig {
    /// Feature dimension d of h (d = 2 N_rx N_tx L for the CIR front end).
    pub input_dim: i64,
    /// Width of every hidden layer.
    pub width: i64,
    /// Number of hidden layers (Linear -> LayerNorm -> GELU), at least 1.
    pub depth: usize,
    /// Dimension of the representation z.
    pub latent_dim: i64,
    /// Hidden width of the projector.
    pub projector_width: i64,
    /// Dimension of the projection z'.
    pub projection_dim: i64,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        Self { input_dim: 64, width: 256, depth: 2, latent_dim: 64, projector_width: 256, projection_dim: 64 }
    }
}

impl EncoderConfig {
    /// Checks that every size is positive.
    pub fn validate(&self) -> Result<()> {
        for (field, v) in [
            ("encoder.input_dim", self.input_dim),
            ("encoder.width", self.width),
            ("encoder.depth", self.depth as i64),
            ("encoder.latent_dim", self.latent_dim),
            ("encoder.projector_width", self.projector_width),
            ("encoder.projection_dim", self.projection_dim),
        ] {
            if v < 1 {
                return Err(LearnError::Config { field, value: v.to_string(), expected: ">= 1" });
            }
        }
        Ok(())
    }
}

/// One hidden layer: Linear -> LayerNorm -> GELU.
#[derive(Debug)]
struct Hidden {
    linear: nn::Linear,
    norm: nn::LayerNorm,
}

impl Module for Hidden {
    fn forward(&self, x: &Tensor) -> Tensor {
        self.norm.forward(&self.linear.forward(x)).gelu("none")
    }
}

/// The encoder E_theta: an MLP of `depth` hidden layers (Linear, LayerNorm, GELU) and a linear
/// output layer. Parameters live under `<path>.layers.<i>.{linear,norm}` and `<path>.out`.
#[derive(Debug)]
pub struct Encoder {
    layers: Vec<Hidden>,
    out: nn::Linear,
}

impl Encoder {
    /// Builds the encoder under `path` (`cfg` is assumed validated).
    pub fn new(path: &nn::Path, cfg: &EncoderConfig) -> Self {
        let layers_path = path / "layers";
        let layers = (0..cfg.depth)
            .map(|i| {
                let p = &layers_path / i;
                let fan_in = if i == 0 { cfg.input_dim } else { cfg.width };
                Hidden {
                    linear: nn::linear(&p / "linear", fan_in, cfg.width, Default::default()),
                    norm: nn::layer_norm(&p / "norm", vec![cfg.width], Default::default()),
                }
            })
            .collect();
        let out = nn::linear(path / "out", cfg.width, cfg.latent_dim, Default::default());
        Self { layers, out }
    }
}

impl Encoder {
    /// z = E(h) as stage II trains it: without gradient when the encoder is `Frozen`.
    pub(crate) fn condition(&self, h: &Tensor, mode: EncoderTraining) -> Tensor {
        match mode {
            EncoderTraining::Frozen => tch::no_grad(|| self.forward(h)),
            EncoderTraining::FineTune | EncoderTraining::Scratch => self.forward(h),
        }
    }
}

/// Copies every `encoder.*` variable of `src` into the same-named variable of `dst` (both built
/// from the same encoder config).
pub(crate) fn copy_encoder(src: &nn::VarStore, dst: &nn::VarStore) -> Result<()> {
    let src = src.variables();
    tch::no_grad(|| {
        for (name, mut d) in dst.variables().into_iter().filter(|(n, _)| n.starts_with("encoder.")) {
            let s = src.get(&name).ok_or(LearnError::Batch("pre-trained model lacks an encoder variable"))?;
            d.f_copy_(s)?;
        }
        Ok(())
    })
}

impl Module for Encoder {
    /// `h` [B, input_dim] -> `z` [B, latent_dim].
    fn forward(&self, h: &Tensor) -> Tensor {
        let x = self.layers.iter().fold(h.shallow_clone(), |x, l| l.forward(&x));
        self.out.forward(&x)
    }
}

/// The projector z -> z' used only by the SSL loss: Linear -> GELU -> Linear, parameters under
/// `<path>.hidden` and `<path>.out`.
#[derive(Debug)]
pub struct Projector {
    hidden: nn::Linear,
    out: nn::Linear,
}

impl Projector {
    /// Builds the projector under `path`.
    pub fn new(path: &nn::Path, cfg: &EncoderConfig) -> Self {
        Self {
            hidden: nn::linear(path / "hidden", cfg.latent_dim, cfg.projector_width, Default::default()),
            out: nn::linear(path / "out", cfg.projector_width, cfg.projection_dim, Default::default()),
        }
    }
}

impl Module for Projector {
    /// `z` [B, latent_dim] -> `z'` [B, projection_dim].
    fn forward(&self, z: &Tensor) -> Tensor {
        self.out.forward(&self.hidden.forward(z).gelu("none"))
    }
}
