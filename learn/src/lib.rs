//! SkySense learning (section III of the paper): a self-supervised temporal encoder, a
//! conditional consistency generative backbone, few-step inference and multi-BS fusion, on
//! libtorch through `tch`. The models take tensors: features h [N, d] per base station and
//! positions [N, 3] in metres (local East-North-Up frame); the rest of the workspace hands its
//! data over as plain arrays ([`data::Frames`], [`Trained`], [`neighbours`]) and never touches a
//! tensor. It knows nothing of HDF5 or scenes; [`atomic`] is the workspace's one way of writing a
//! file or folder into place.
//!
//! # Main types
//! - [`SkySenseConfig`]: every setting (encoder, SSL, backbone kind and sizes, noise range and
//!   objective, learning rates, steps, device, seed), serde + `Default`, validated once.
//! - [`SslModel`]: stage I, encoder E_theta and projector trained by [`ssl_loss`] (equations
//!   5-7) over [`SslBatch`]es of temporally contiguous segments.
//! - [`ConsistencyModel`]: stage II, E_theta and F_phi trained by Algorithm 1
//!   ([`consistency::Objective::Paper`]) or by improved consistency training
//!   ([`consistency::Objective::ImprovedCt`]); [`ConsistencyModel::predict`] runs the S-step
//!   sampler with fusion over the participating stations, [`ConsistencyModel::sample_hypotheses`]
//!   gives n hypotheses and their covariance; [`ConsistencyModel::save`] / [`ConsistencyModel::load`]
//!   checkpoint everything (weights, Adam state, normalizer, step, noise stream).
//! - [`schedule::NoiseSchedule`] ([`schedule::Karras`], and [`schedule::DdpmSchedule`] for the
//!   DDPM baseline): noise levels and the sigma <-> t map, shared by training and sampling,
//!   apart from the network.
//!
//! # Example
//! ```no_run
//! use skysense_learn::{ConsistencyModel, CoordNormalizer, SkySenseConfig, SslBatch, SslModel};
//! use tch::{Device, Kind, Tensor};
//!
//! # fn main() -> Result<(), skysense_learn::LearnError> {
//! let mut cfg = SkySenseConfig::default();
//! cfg.encoder.input_dim = 64; // d = 2 N_rx N_tx L
//! let opts = (Kind::Float, Device::Cpu);
//!
//! // Stage I on unlabeled frames: features, segment id and snapshot index per frame.
//! let mut ssl = SslModel::new(&cfg)?;
//! let batches = (0..100).map(|_| SslBatch {
//!     features: Tensor::randn([256, 64], opts),
//!     segment: Tensor::arange(256, (Kind::Int64, Device::Cpu)).divide_scalar_mode(64, "floor"),
//!     time: Tensor::arange(256, (Kind::Int64, Device::Cpu)).remainder(64),
//! });
//! ssl.pretrain(batches, 100)?;
//!
//! // Stage II on the few labelled frames (positions in metres).
//! let (h, x0) = (Tensor::randn([512, 64], opts), Tensor::randn([512, 3], opts) * 50.0);
//! let mut model = ConsistencyModel::new(&cfg, CoordNormalizer::fit(&x0)?)?;
//! model.load_encoder(&ssl)?;
//! for _ in 0..1000 {
//!     model.train_step(&h, &x0)?;
//! }
//! model.save(std::path::Path::new("ckpt"))?;
//!
//! // Inference: three stations, the second missing; 2 steps; positions [N, 3] in metres.
//! let mut model = ConsistencyModel::load(std::path::Path::new("ckpt"), Default::default())?;
//! let views = [Some(h.narrow(0, 0, 10)), None, Some(h.narrow(0, 10, 10))];
//! let xyz = model.predict(&views, 2)?;
//! let hyp = model.sample_hypotheses(&views, 100, 2)?; // hyp.covariance: [10, 3, 3] m^2
//! # let _ = (xyz, hyp);
//! # Ok(())
//! # }
//! ```
//!
//! # Baselines
//! [`baselines`] holds the paper's comparison methods (section IV) behind one trait,
//! [`baselines::Localizer`], which [`ConsistencyModel`] implements too:
//! `train_step(h [B, d], x0 [B, 3] m) -> loss`, `finish_training(h, x0)` (FC-AE-GPR's GP fit),
//! `predict(per_bs, steps) -> [N, 3] m` (one station's estimate or the method's fusion),
//! `save(dir)` and `name()`. [`baselines::Discriminative`] (encoder + MLP/CNN/U-Net head, MSE;
//! SSL encoder via `load_encoder`), [`baselines::Ddpm`] (epsilon prediction, T = 1000,
//! [`schedule::DdpmSchedule`], ancestral or DDIM sampling, per-step fusion of noise predictions),
//! [`baselines::FcAeGpr`] (autoencoder on labelled CSI + exact GP per coordinate; our reading of
//! a paper we could not obtain) and [`baselines::Sslul`] (reconstruction pretraining via
//! `pretrain`, then regression with a fine-tuned encoder) reuse the encoder, backbones,
//! normalizer, optimizer and checkpoint layout of SkySense.
//!
//! ```no_run
//! use skysense_learn::baselines::{Ddpm, DdpmConfig, Discriminative, Localizer};
//! use skysense_learn::{ConsistencyModel, CoordNormalizer, SkySenseConfig};
//! use tch::{Device, Kind, Tensor};
//! # fn main() -> Result<(), skysense_learn::LearnError> {
//! let cfg = SkySenseConfig::default();
//! let (h, x0) = (Tensor::randn([256, 64], (Kind::Float, Device::Cpu)), Tensor::randn([256, 3], (Kind::Float, Device::Cpu)));
//! let norm = CoordNormalizer::fit(&x0)?;
//! let mut methods: Vec<Box<dyn Localizer>> = vec![
//!     Box::new(ConsistencyModel::new(&cfg, norm)?),
//!     Box::new(Discriminative::new(&cfg, norm)?),
//!     Box::new(Ddpm::new(&cfg, &DdpmConfig::default(), norm)?),
//! ];
//! for m in methods.iter_mut() {
//!     m.train_step(&h, &x0)?;
//!     m.finish_training(&h, &x0)?;
//!     let xyz = m.predict(&[Some(h.shallow_clone()), None], 2)?; // [256, 3] m
//! #   let _ = xyz;
//! }
//! # Ok(())
//! # }
//! ```
//!
//! # Mean collapse
//! Algorithm 1's loss ([`consistency::Objective::Paper`]) is minimized at every sigma by the
//! mean of the MMSE denoiser E[x0 | x_sigma, z] and of F at the other, independently noised copy,
//! which knows x_sigma only through x0: F is shrunk past the posterior mean towards a regression
//! on z, not a consistency function. On the two-mode toy (one condition, positions 20 m apart,
//! `examples/mean_collapse_study.rs`) one step from sigma_max returns the midpoint, and
//! re-perturbation with S <= 4 Karras steps did not separate the modes for sigma_max = 80, 2 or 1
//! (normalized units, modes at +-1). Improved consistency training along the probability-flow
//! ODE ([`consistency::Objective::ImprovedCt`], Song & Dhariwal 2023, 40 Karras levels from a
//! log-normal proposal, pseudo-Huber c = 0.03), the default, with sigma_max = 20 puts about half
//! of the hypotheses on each mode at S = 1 and 2 (asserted in `tests/learn/mean_collapse.rs`).

//! # Reproducibility
//! On the CPU, the same config and seed give the same weights and predictions: initialization
//! runs under [`rng::with_seed`], and all training and sampling noise comes from the model's own
//! [`rng::NoiseRng`], whose position is checkpointed.

#![warn(missing_docs)]

pub mod atomic;
pub mod baselines;
pub mod checkpoint;
pub mod config;
pub mod consistency;
pub mod data;
pub mod encoder;
pub mod ensemble;
pub mod error;
pub mod fusion;
pub mod inference;
pub mod method;
pub mod model;
pub mod neighbours;
pub mod normalizer;
mod optim;
mod product;
mod progress;
pub mod rng;
pub mod schedule;
pub mod ssl;
pub mod threads;

pub use config::{DeviceChoice, SkySenseConfig, SslConfig, TrainConfig};
pub use consistency::{BackboneConfig, BackboneKind, ConsistencyConfig, ConsistencyNet};
pub use data::{Augmentation, Frames, LabelledBatch, LabelledPool, ReceiverFeatures, SslSampler};
pub use encoder::{Encoder, EncoderConfig, EncoderTraining, Projector};
pub use ensemble::Ensemble;
pub use error::{LearnError, Result};
pub use fusion::{Fusion, Views};
pub use inference::{Hypotheses, Sampling};
pub use method::{BaselineConfig, Inputs, Method, Spread, Trained};
pub use model::{CheckpointMeta, ConsistencyModel, ParameterCount};
pub use normalizer::CoordNormalizer;
pub use ssl::{ssl_loss, SslBatch, SslModel};
