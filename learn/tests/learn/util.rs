//! Helpers shared by the integration tests.

use skysense_learn::{BackboneConfig, BackboneKind, EncoderConfig, SkySenseConfig};
use tch::{Device, Kind, Tensor};

/// A small CPU configuration for toy problems: features of `input_dim`, a small backbone.
pub fn toy_config(kind: BackboneKind, input_dim: i64) -> SkySenseConfig {
    let mut cfg = SkySenseConfig::default();
    cfg.encoder = EncoderConfig { input_dim, width: 64, depth: 1, latent_dim: 16, projector_width: 32, projection_dim: 16 };
    cfg.backbone = BackboneConfig::small(kind);
    cfg.train.log_every = 0;
    cfg.ssl.log_every = 0;
    cfg
}

/// A float tensor [rows, cols] from row-major values.
pub fn tensor(values: &[f32], rows: i64, cols: i64) -> Tensor {
    Tensor::from_slice(values).view([rows, cols])
}

/// Largest absolute entry of a - b.
pub fn max_abs_diff(a: &Tensor, b: &Tensor) -> f64 {
    (a - b).abs().max().double_value(&[])
}

/// CPU float options.
pub const CPU: (Kind, Device) = (Kind::Float, Device::Cpu);
