//! Helpers shared by the integration tests.

use skysense_learn::rng::NoiseRng;
use skysense_learn::{
    Augmentation, BackboneConfig, BackboneKind, BaselineConfig, CoordNormalizer, EncoderConfig, EncoderTraining,
    Frames, LabelledPool, Method, SkySenseConfig, Trained,
};
use tch::{Device, Kind, Tensor};

pub use crate::experiment::{record, seed, torch_threads};

/// A small CPU configuration for toy problems: features of `input_dim`, a small backbone. Sets
/// libtorch's thread count of the test process first ([`torch_threads`]), since every caller
/// runs libtorch next.
pub fn toy_config(kind: BackboneKind, input_dim: i64) -> SkySenseConfig {
    torch_threads();
    let encoder =
        EncoderConfig { input_dim, width: 64, depth: 1, latent_dim: 16, projector_width: 32, projection_dim: 16 };
    let mut cfg = SkySenseConfig { encoder, backbone: BackboneConfig::small(kind), ..Default::default() };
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

/// Positions (m) of a smooth 2-parameter surface: u, v in [-1, 1] ->
/// (40 u, 30 sin(2 v), 10 + 5 u v).
pub fn surface(uv: &Tensor) -> Tensor {
    let (u, v) = (uv.select(1, 0), uv.select(1, 1));
    Tensor::stack(&[&u * 40.0, (&v * 2.0).sin() * 30.0, &u * &v * 5.0 + 10.0], 1)
}

/// Features of a view of (u, v): a fixed random linear map of (u, v, u^2, v^2) plus
/// i.i.d. N(0, noise^2) per feature.
pub fn features(uv: &Tensor, noise: f64, rng: &mut NoiseRng) -> Tensor {
    let basis = Tensor::cat(&[uv.shallow_clone(), uv.square()], 1);
    let mix = NoiseRng::new(77).normal(&[4, 8], Device::Cpu);
    basis.mm(&mix) + rng.normal(&[uv.size()[0], 8], Device::Cpu) * noise
}

/// RMS distance of the positions [N, 3] from their mean, m (the error of predicting the mean).
pub fn spread(x: &Tensor) -> f64 {
    let c = x - x.mean_dim(0, true, Kind::Float);
    c.square().sum_dim_intlist(1, false, None).mean(Kind::Float).sqrt().double_value(&[])
}

/// RMS 3-D distance between two position sets [N, 3], m.
pub fn rmse(a: &Tensor, b: &Tensor) -> f64 {
    (a - b).square().sum_dim_intlist(1, false, None).mean(Kind::Float).sqrt().double_value(&[])
}

/// The discriminative regressor (small MLP, encoder from scratch) trained on `steps` batches of
/// 128 rows of every snapshot of `frames` (positions [N, 3], m), augmented by `augmentation`.
pub fn trained_regressor(frames: &Frames, positions: &Tensor, augmentation: Augmentation, steps: usize) -> Trained {
    let mut cfg = toy_config(BackboneKind::Mlp, frames.feature_len() as i64);
    cfg.train.encoder = EncoderTraining::Scratch;
    cfg.train.lr = 2e-3;
    cfg.seed = seed(cfg.seed);
    let normalizer = CoordNormalizer::fit(positions).unwrap();
    let mut model = Trained::new(
        Method::Discriminative,
        &cfg,
        &BaselineConfig::default(),
        normalizer,
        None,
        &mut std::iter::empty(),
        0,
    )
    .unwrap();
    let all: Vec<usize> = (0..frames.snapshots()).collect();
    for batch in LabelledPool::new(&[(frames, &all)], 128, seed(5)).augmented(augmentation).take(steps) {
        model.train_step(&batch).unwrap();
    }
    model
}
