//! Stage II: the conditional consistency function F_phi(x_sigma, t, z) on normalized 3-D
//! coordinates (section III-B), its three backbones and its training objectives.
//!
//! F uses the skip/out parameterization of Song et al. (2023) with the input scaling of Karras
//! et al. (2022):
//!
//! F(x, sigma, z) = c_skip(sigma) x + c_out(sigma) net([c_in(sigma) x, emb(t), z]),
//! c_skip = s_d^2 / ((sigma - sigma_min)^2 + s_d^2),
//! c_out = s_d (sigma - sigma_min) / sqrt(s_d^2 + sigma^2),
//! c_in = 1 / sqrt(sigma^2 + s_d^2),
//!
//! with s_d the data scale `sigma_data` and t = ln(sigma/sigma_max) / ln(sigma_min/sigma_max), so
//! that c_skip(sigma_min) = 1 and c_out(sigma_min) = 0: F(x, sigma_min, z) = x exactly.

mod blocks;
pub mod cnn;
pub mod mlp;
pub mod objective;
pub mod unet;

use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

pub use cnn::{Cnn, CnnConfig};
pub use mlp::{Mlp, MlpConfig};
pub use objective::{IctConfig, Objective};
pub use unet::{Unet, UnetConfig};

use crate::error::{LearnError, Result};
use crate::schedule::Karras;

/// Which network computes net(...) inside F.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BackboneKind {
    /// Residual MLP ([`Mlp`]).
    Mlp,
    /// 1-D convolutions over the lifted conditioning vector ([`Cnn`]).
    Cnn,
    /// 1-D encoder-decoder with skips ([`Unet`]).
    Unet,
}

impl BackboneKind {
    /// The three kinds, in the order of the paper's table.
    pub const ALL: [BackboneKind; 3] = [BackboneKind::Mlp, BackboneKind::Cnn, BackboneKind::Unet];

    /// The lowercase name used in configs and method names (`mlp`, `cnn`, `unet`).
    pub fn name(self) -> &'static str {
        match self {
            BackboneKind::Mlp => "mlp",
            BackboneKind::Cnn => "cnn",
            BackboneKind::Unet => "unet",
        }
    }
}

/// The backbone's kind and the sizes of every kind (only `kind`'s are used).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BackboneConfig {
    /// The backbone used.
    pub kind: BackboneKind,
    /// Dimension of the sinusoidal embedding of t (even).
    pub time_embedding_dim: i64,
    /// Sizes of the MLP backbone.
    pub mlp: MlpConfig,
    /// Sizes of the CNN backbone.
    pub cnn: CnnConfig,
    /// Sizes of the U-Net backbone.
    pub unet: UnetConfig,
}

impl Default for BackboneConfig {
    fn default() -> Self {
        Self {
            kind: BackboneKind::Mlp,
            time_embedding_dim: 64,
            mlp: MlpConfig::default(),
            cnn: CnnConfig::default(),
            unet: UnetConfig::default(),
        }
    }
}

impl BackboneConfig {
    /// Backbones of a few ten thousand parameters, for toy problems and tests on a CPU.
    pub fn small(kind: BackboneKind) -> Self {
        Self {
            kind,
            time_embedding_dim: 32,
            mlp: MlpConfig { width: 128, blocks: 2 },
            cnn: CnnConfig { channels: 16, length: 8, blocks: 2, head_width: 128 },
            unet: UnetConfig { channels: 16, length: 8, levels: 2, head_width: 128 },
        }
    }

    /// Checks sizes (positive, even embedding, U-Net length divisible by 2^levels).
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, value: i64, expected: &'static str| {
            Err(LearnError::Config { field, value: value.to_string(), expected })
        };
        if self.time_embedding_dim < 2 || self.time_embedding_dim % 2 != 0 {
            return bad("backbone.time_embedding_dim", self.time_embedding_dim, "even, >= 2");
        }
        let u = &self.unet;
        if u.length % (1 << u.levels) != 0 {
            return bad("backbone.unet.length", u.length, "divisible by 2^levels");
        }
        for (field, v) in [
            ("backbone.mlp.width", self.mlp.width),
            ("backbone.cnn.channels", self.cnn.channels),
            ("backbone.cnn.length", self.cnn.length),
            ("backbone.cnn.head_width", self.cnn.head_width),
            ("backbone.unet.channels", u.channels),
            ("backbone.unet.length", u.length),
            ("backbone.unet.head_width", u.head_width),
        ] {
            if v < 1 {
                return bad(field, v, ">= 1");
            }
        }
        Ok(())
    }
}

/// Noise range, data scale and training objective of the consistency function.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConsistencyConfig {
    /// Smallest noise level, in normalized coordinate units (std 1 per axis).
    pub sigma_min: f64,
    /// Largest noise level, in normalized units. Sampling starts from N(0, sigma_max^2 I), so
    /// it must dwarf the labels' spread (1 per axis after normalization): at 20 the start is
    /// the data seen from far away, where every mode is equally reachable.
    pub sigma_max: f64,
    /// Data scale s_d of the skip/out parameterization, normalized units: the labels' standard
    /// deviation per axis, which the coordinate normalizer makes 1.
    pub sigma_data: f64,
    /// Curvature rho of the Karras schedule.
    pub rho: f64,
    /// The training objective.
    pub objective: Objective,
}

impl Default for ConsistencyConfig {
    fn default() -> Self {
        Self {
            sigma_min: 0.002,
            sigma_max: 20.0,
            sigma_data: 1.0,
            rho: 7.0,
            objective: Objective::ImprovedCt(IctConfig::default()),
        }
    }
}

impl ConsistencyConfig {
    /// The Karras schedule of this range.
    pub fn schedule(&self) -> Karras {
        Karras { sigma_min: self.sigma_min, sigma_max: self.sigma_max, rho: self.rho }
    }

    /// Checks 0 < sigma_min < sigma_max, sigma_data > 0, rho > 0.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, value: f64, expected: &'static str| {
            Err(LearnError::Config { field, value: value.to_string(), expected })
        };
        if !(self.sigma_min > 0.0) {
            return bad("consistency.sigma_min", self.sigma_min, "> 0");
        }
        if !(self.sigma_max > self.sigma_min) {
            return bad("consistency.sigma_max", self.sigma_max, "> sigma_min");
        }
        if !(self.sigma_data > 0.0) {
            return bad("consistency.sigma_data", self.sigma_data, "> 0");
        }
        if !(self.rho > 0.0) {
            return bad("consistency.rho", self.rho, "> 0");
        }
        Ok(())
    }
}

/// One of the three backbones, [B, in_dim] -> [B, 3]; shared by the consistency function and
/// the baselines (discriminative head, DDPM noise predictor).
#[derive(Debug)]
pub(crate) enum Backbone {
    Mlp(Mlp),
    Cnn(Cnn),
    Unet(Box<Unet>),
}

impl Backbone {
    /// Builds `cfg.kind` under `p` for inputs of `in_dim` features (`cfg` assumed validated).
    pub(crate) fn new(p: &nn::Path, cfg: &BackboneConfig, in_dim: i64) -> Self {
        match cfg.kind {
            BackboneKind::Mlp => Backbone::Mlp(Mlp::new(p, in_dim, &cfg.mlp)),
            BackboneKind::Cnn => Backbone::Cnn(Cnn::new(p, in_dim, &cfg.cnn)),
            BackboneKind::Unet => Backbone::Unet(Box::new(Unet::new(p, in_dim, &cfg.unet))),
        }
    }
}

/// Sinusoidal embedding of a normalized time t in [0, 1]: [B, 1] -> [B, dim], angular
/// frequencies 1000 * 10000^(-k/half), k < half = dim / 2, sines then cosines.
#[derive(Debug)]
pub(crate) struct TimeEmbedding {
    /// Angular frequencies, [dim / 2].
    freqs: Tensor,
}

impl TimeEmbedding {
    /// An embedding of `dim` (even) features on `device`.
    pub(crate) fn new(dim: i64, device: tch::Device) -> Self {
        let half = dim / 2;
        Self { freqs: (Tensor::arange(half, (Kind::Float, device)) * (-(10_000f64.ln()) / half as f64)).exp() }
    }

    /// `t` [B, 1] in [0, 1] -> [B, dim].
    pub(crate) fn embed(&self, t: &Tensor) -> Tensor {
        let arg = (t * 1000.0) * self.freqs.unsqueeze(0);
        Tensor::cat(&[arg.sin(), arg.cos()], 1)
    }
}

impl Module for Backbone {
    fn forward(&self, x: &Tensor) -> Tensor {
        match self {
            Backbone::Mlp(m) => m.forward(x),
            Backbone::Cnn(m) => m.forward(x),
            Backbone::Unet(m) => m.forward(x),
        }
    }
}

/// The consistency function F_phi on normalized coordinates. Parameters live under
/// `<path>.net.*` (the backbone).
#[derive(Debug)]
pub struct ConsistencyNet {
    net: Backbone,
    time: TimeEmbedding,
    schedule: Karras,
    sigma_data: f64,
}

impl ConsistencyNet {
    /// Builds F under `path` for conditions z of `latent_dim` features (configs assumed
    /// validated).
    pub fn new(path: &nn::Path, backbone: &BackboneConfig, cfg: &ConsistencyConfig, latent_dim: i64) -> Self {
        let in_dim = 3 + backbone.time_embedding_dim + latent_dim;
        let net = Backbone::new(&(path / "net"), backbone, in_dim);
        let time = TimeEmbedding::new(backbone.time_embedding_dim, path.device());
        Self { net, time, schedule: cfg.schedule(), sigma_data: cfg.sigma_data }
    }

    /// The noise schedule F was built for.
    pub fn schedule(&self) -> &Karras {
        &self.schedule
    }

    /// Embedding of t = t(sigma) = ln(sigma/sigma_max) / ln(sigma_min/sigma_max): [B, 1] ->
    /// [B, time_embedding_dim].
    fn embed_time(&self, sigma: &Tensor) -> Tensor {
        let log_ratio = (self.schedule.sigma_min / self.schedule.sigma_max).ln();
        self.time.embed(&((sigma / self.schedule.sigma_max).log() / log_ratio))
    }

    /// F(x, sigma, z): `x` [B, 3] noisy normalized positions, `sigma` [B, 1] their noise levels
    /// (normalized units, in [sigma_min, sigma_max]), `z` [B, latent_dim] conditions ->
    /// [B, 3] clean normalized positions.
    pub fn forward(&self, x: &Tensor, sigma: &Tensor, z: &Tensor) -> Tensor {
        let (sd, smin) = (self.sigma_data, self.schedule.sigma_min);
        let sd2 = sd * sd;
        let shifted = sigma - smin;
        // c_skip = s_d^2 / (shifted^2 + s_d^2), written as 1 - shifted^2 / (shifted^2 + s_d^2) so that
        // it is exactly 1 in floating point at sigma_min.
        let shifted2 = shifted.square();
        let c_skip = 1.0 - &shifted2 / (&shifted2 + sd2);
        let scale = (sigma.square() + sd2).rsqrt();
        let c_out = &shifted * &scale * sd;
        let input = Tensor::cat(&[x * &scale, self.embed_time(sigma), z.shallow_clone()], 1);
        c_skip * x + c_out * self.net.forward(&input)
    }
}
