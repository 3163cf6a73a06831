//! The configuration of a whole SkySense learner, validated once before any model is built.

use serde::{Deserialize, Serialize};

use crate::consistency::{BackboneConfig, ConsistencyConfig};
use crate::encoder::{EncoderConfig, EncoderTraining};
use crate::error::{LearnError, Result};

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

/// Temperature, temporal width and learning rate of stage I.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SslConfig {
    /// Softmax temperature tau of Q (dimensionless).
    pub tau: f64,
    /// Width rho_t of the Gaussian temporal prior, in snapshots.
    pub rho_t: f64,
    /// Adam learning rate of encoder and projector.
    pub lr: f64,
    /// Progress line every this many steps (0: never).
    pub log_every: u64,
}

impl Default for SslConfig {
    fn default() -> Self {
        Self { tau: 0.1, rho_t: 2.0, lr: 1e-3, log_every: 500 }
    }
}

impl SslConfig {
    /// Checks tau > 0 and rho_t > 0.
    pub fn validate(&self) -> Result<()> {
        for (field, v) in [("ssl.tau", self.tau), ("ssl.rho_t", self.rho_t)] {
            if !(v > 0.0) {
                return Err(LearnError::Config { field, value: v.to_string(), expected: "> 0" });
            }
        }
        Ok(())
    }
}

/// Stage II optimization settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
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
        Self {
            lr: 1e-3,
            lr_encoder: 1e-5,
            encoder: EncoderTraining::FineTune,
            steps: 10_000,
            batch_size: 256,
            log_every: 500,
        }
    }
}

/// Everything a [`crate::ConsistencyModel`] and an [`crate::SslModel`] are built from; stored
/// in checkpoints.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::consistency::{IctConfig, Objective};
    use crate::fusion::Fusion;

    fn parse(json: &str) -> std::result::Result<SkySenseConfig, serde_json::Error> {
        serde_json::from_str(json)
    }

    #[test]
    fn unknown_keys_are_rejected_at_every_level() {
        for bad in [
            r#"{"sede": 3}"#,
            r#"{"encoder": {"latent_dims": 8}}"#,
            r#"{"ssl": {"temperature": 0.1}}"#,
            r#"{"backbone": {"mlp": {"widht": 8}}}"#,
            r#"{"backbone": {"cnn": {"chanels": 8}}}"#,
            r#"{"backbone": {"unet": {"level": 2}}}"#,
            r#"{"consistency": {"sigma_maximum": 2.0}}"#,
            r#"{"consistency": {"objective": {"kind": "improved_ct", "s_0": 10}}}"#,
            r#"{"train": {"learning_rate": 0.1}}"#,
        ] {
            let err = parse(bad).expect_err(bad).to_string();
            assert!(err.contains("unknown field"), "{bad}: {err}");
        }
        assert!(serde_json::from_str::<Fusion>(r#"{"inverse_spread": {"probes": 4, "x": 1}}"#).is_err());
    }

    #[test]
    fn tagged_and_defaulted_tables_still_parse() {
        let cfg = parse(r#"{"seed": 5, "consistency": {"objective": {"kind": "improved_ct", "s0": 20}}, "train": {"encoder": "frozen"}}"#).unwrap();
        assert_eq!(cfg.seed, 5);
        assert_eq!(cfg.train.encoder, EncoderTraining::Frozen);
        assert_eq!(cfg.consistency.objective, Objective::ImprovedCt(IctConfig { s0: 20, ..IctConfig::default() }));
        let paper = parse(r#"{"consistency": {"objective": {"kind": "paper"}}}"#).unwrap();
        assert_eq!(paper.consistency.objective, Objective::Paper);
        let fusion: Fusion = serde_json::from_str(r#"{"inverse_spread": {"probes": 4}}"#).unwrap();
        assert_eq!(fusion, Fusion::InverseSpread { probes: 4 });
        // A default config survives its own round trip.
        let text = serde_json::to_string(&SkySenseConfig::default()).unwrap();
        assert_eq!(parse(&text).unwrap(), SkySenseConfig::default());
    }
}
