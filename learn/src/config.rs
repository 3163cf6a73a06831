//! The configuration of a whole SkySense learner, validated once before any model is built.

use serde::{Deserialize, Serialize};

use crate::consistency::{BackboneConfig, ConsistencyConfig};
use crate::encoder::EncoderConfig;
use crate::error::{LearnError, Result};
use crate::ssl::SslConfig;

/// Where tensors live.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeviceChoice {
    /// The CPU (default; the only device on which runs are bit-reproducible).
    #[default]
    Cpu,
    /// CUDA device with this ordinal.
    Cuda(usize),
}

impl DeviceChoice {
    /// The tch device.
    pub fn device(self) -> tch::Device {
        match self {
            DeviceChoice::Cpu => tch::Device::Cpu,
            DeviceChoice::Cuda(i) => tch::Device::Cuda(i),
        }
    }
}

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

/// Stage II optimization settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrainConfig {
    /// Adam learning rate eta of the backbone phi.
    pub lr: f64,
    /// Adam learning rate eta_enc of the encoder when fine-tuning (eta_enc << eta).
    pub lr_encoder: f64,
    /// Encoder treatment.
    pub encoder: EncoderTraining,
    /// Planned number of optimizer steps (sets the iCT curriculum; `fit` runs this many).
    pub steps: u64,
    /// Mini-batch size B (a hint for batch builders; the step takes whatever it is given).
    pub batch_size: usize,
    /// Print a progress line to stderr every this many steps (0: never).
    pub log_every: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self { lr: 1e-3, lr_encoder: 1e-5, encoder: EncoderTraining::FineTune, steps: 10_000, batch_size: 256, log_every: 500 }
    }
}

/// Everything a [`crate::ConsistencyModel`] and an [`crate::SslModel`] are built from; stored
/// in checkpoints.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct SkySenseConfig {
    /// Encoder and projector sizes.
    pub encoder: EncoderConfig,
    /// Stage I loss and optimizer.
    pub ssl: SslConfig,
    /// Backbone kind and sizes.
    pub backbone: BackboneConfig,
    /// Noise range and objective of the consistency function.
    pub consistency: ConsistencyConfig,
    /// Stage II optimizer.
    pub train: TrainConfig,
    /// Device.
    pub device: DeviceChoice,
    /// Seed of parameter initialization and of the model's noise stream.
    pub seed: u64,
}

impl SkySenseConfig {
    /// Checks every part.
    pub fn validate(&self) -> Result<()> {
        self.encoder.validate()?;
        self.ssl.validate()?;
        self.backbone.validate()?;
        self.consistency.validate()?;
        for (field, v) in [("train.lr", self.train.lr), ("train.lr_encoder", self.train.lr_encoder)] {
            if !(v >= 0.0) {
                return Err(LearnError::Config { field, value: v.to_string(), expected: ">= 0" });
            }
        }
        Ok(())
    }
}
