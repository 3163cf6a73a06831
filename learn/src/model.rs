//! The public face of stage II: encoder plus consistency function, their optimizer and noise
//! stream, trained by Algorithm 1 (or iCT) and sampled with multi-BS fusion.

use std::path::Path;

use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

use crate::checkpoint::{read_meta, read_weights, write_checkpoint};

use crate::config::{DeviceChoice, SkySenseConfig};
use crate::consistency::ConsistencyNet;
use crate::encoder::{copy_encoder, Encoder};
use crate::error::{check_shape, Result};
use crate::fusion::{Combine, Fusion, Views};
use crate::inference::{sample, Hypotheses, Sampling};
use crate::normalizer::CoordNormalizer;
use crate::optim::Adam;
use crate::product;
use crate::progress::Progress;
use crate::rng::{with_seed, NoiseRng, NoiseRngState};
use crate::ssl::SslModel;

/// The contents of `meta.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointMeta {
    /// The model's configuration.
    pub config: SkySenseConfig,
    /// Coordinate normalization statistics, metres.
    pub normalizer: CoordNormalizer,
    /// Optimizer steps taken.
    pub step: u64,
    /// Position of the model's noise stream.
    pub rng: NoiseRngState,
}

/// Numbers of scalar parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParameterCount {
    /// Of the encoder E_theta.
    pub encoder: i64,
    /// Of the backbone inside F_phi.
    pub backbone: i64,
}

/// Encoder E_theta and consistency function F_phi with their Adam state, noise stream,
/// coordinate normalizer and step counter. Parameters: `encoder.*`, `consistency.net.*`.
#[derive(Debug)]
pub struct ConsistencyModel {
    pub(crate) cfg: SkySenseConfig,
    pub(crate) vs: nn::VarStore,
    encoder: Encoder,
    net: ConsistencyNet,
    pub(crate) normalizer: CoordNormalizer,
    pub(crate) opt: Adam,
    pub(crate) rng: NoiseRng,
    pub(crate) step: u64,
}

impl ConsistencyModel {
    /// A freshly initialized model (seeded by `cfg.seed`) on `cfg.device`, working on positions
    /// normalized by `normalizer` (fit it on the labelled positions).
    pub fn new(cfg: &SkySenseConfig, normalizer: CoordNormalizer) -> Result<Self> {
        cfg.validate()?;
        let vs = nn::VarStore::new(cfg.device.device());
        let (encoder, net) = with_seed(cfg.seed, || {
            let root = vs.root();
            let encoder = Encoder::new(&(&root / "encoder"), &cfg.encoder);
            let net =
                ConsistencyNet::new(&(&root / "consistency"), &cfg.backbone, &cfg.consistency, cfg.encoder.latent_dim);
            (encoder, net)
        });
        let opt = Adam::stage_two(&vs, "consistency.", &cfg.train);
        Ok(Self { cfg: cfg.clone(), vs, encoder, net, normalizer, opt, rng: NoiseRng::new(cfg.seed), step: 0 })
    }

    /// Copies the pre-trained encoder of `ssl` (same `encoder` config) into this model.
    pub fn load_encoder(&mut self, ssl: &SslModel) -> Result<()> {
        copy_encoder(ssl.var_store(), &self.vs)
    }

    /// The configuration the model was built from.
    pub fn config(&self) -> &SkySenseConfig {
        &self.cfg
    }

    /// The coordinate normalizer.
    pub fn normalizer(&self) -> &CoordNormalizer {
        &self.normalizer
    }

    /// Optimizer steps taken so far (restored by [`ConsistencyModel::load`]).
    pub fn step(&self) -> u64 {
        self.step
    }

    /// The consistency function F_phi (normalized coordinates).
    pub fn net(&self) -> &ConsistencyNet {
        &self.net
    }

    /// Parameter counts of encoder and backbone.
    pub fn parameter_count(&self) -> ParameterCount {
        let count = |prefix: &str| {
            self.vs.variables().iter().filter(|(n, _)| n.starts_with(prefix)).map(|(_, t)| t.numel() as i64).sum()
        };
        ParameterCount { encoder: count("encoder."), backbone: count("consistency.") }
    }

    fn features(&self, h: &Tensor) -> Result<Tensor> {
        check_shape("features", h, &[-1, self.cfg.encoder.input_dim])?;
        Ok(h.to_device(self.vs.device()).to_kind(Kind::Float))
    }

    /// Conditions z = E(h): `h` [N, d] -> [N, latent_dim], without gradient.
    pub fn encode(&self, h: &Tensor) -> Result<Tensor> {
        let h = self.features(h)?;
        Ok(tch::no_grad(|| self.encoder.forward(&h)))
    }

    /// One optimizer step of the configured objective on features `h` [B, d] and labelled
    /// positions `x0` [B, 3] (metres); returns the loss before the step (normalized units^2).
    pub fn train_step(&mut self, h: &Tensor, x0: &Tensor) -> Result<f64> {
        let h = self.features(h)?;
        check_shape("positions", x0, &[h.size()[0], 3])?;
        let x0 = self.normalizer.normalize(&x0.to_device(self.vs.device()));
        let z = self.encoder.condition(&h, self.cfg.train.encoder);
        let loss =
            self.cfg.consistency.objective.loss(&self.net, &x0, &z, &mut self.rng, self.step, self.cfg.train.steps);
        let value = self.opt.minimize(&loss);
        self.step += 1;
        Ok(value)
    }

    /// Trains until `train.steps` steps in total have been taken (so a resumed model only runs
    /// the rest), drawing `(h [B, d], x0 [B, 3] m)` batches from `batches` and printing progress
    /// every `train.log_every` steps; returns the last loss (`None` if no step ran).
    pub fn fit<I: IntoIterator<Item = (Tensor, Tensor)>>(&mut self, batches: I) -> Result<Option<f64>> {
        let total = self.cfg.train.steps;
        let mut progress = Progress::new("consistency", self.cfg.train.log_every, self.step, total);
        let remaining = total.saturating_sub(self.step) as usize;
        progress.run(batches.into_iter().take(remaining), |(h, x0)| {
            let loss = self.train_step(&h, &x0)?;
            Ok((self.step, loss))
        })
    }

    /// Position estimates [N, 3] (metres) from S = `steps` steps with mean fusion; `per_bs`
    /// holds each station's features [N, d], `None` for a station that did not take part.
    pub fn predict(&mut self, per_bs: &[Option<Tensor>], steps: usize) -> Result<Tensor> {
        self.predict_with(&Views::new(per_bs)?, Sampling::steps(steps))
    }

    /// Position estimates [N, 3] (metres) for `views` with the given sampling options.
    pub fn predict_with(&mut self, views: &Views, sampling: Sampling) -> Result<Tensor> {
        let zs = views.features.iter().map(|h| self.encode(h)).collect::<Result<Vec<_>>>()?;
        let present = views.present.to_device(self.vs.device());
        let combine = match sampling.fusion {
            Fusion::Product { probes } => {
                let (pool, weights) = self.product_pool(views, probes, sampling.steps)?;
                return Ok((pool * weights.unsqueeze(-1)).sum_dim_intlist(1, false, None));
            }
            Fusion::Mean => Combine::Weighted(present),
            Fusion::Median => Combine::Median(present),
            Fusion::InverseSpread { probes } => {
                let spreads = (0..views.stations())
                    .map(|m| {
                        let h = self.sample_hypotheses_with(
                            &views.station(m),
                            probes.max(2),
                            Sampling::steps(sampling.steps),
                        )?;
                        let var: Tensor = h.covariance.diagonal(0, 1, 2).sum_dim_intlist(1, false, None);
                        Ok(var)
                    })
                    .collect::<Result<Vec<_>>>()?;
                Combine::Weighted(
                    present * (Tensor::stack(&spreads, 0).to_device(self.vs.device()) + 1e-6).reciprocal(),
                )
            }
        };
        let x = tch::no_grad(|| sample(&self.net, &zs, &combine, sampling.steps, &mut self.rng));
        Ok(self.normalizer.denormalize(&x))
    }

    /// `n` hypotheses per snapshot (independent noise draws, mean fusion) and their covariance,
    /// metres.
    pub fn sample_hypotheses(&mut self, per_bs: &[Option<Tensor>], n: usize, steps: usize) -> Result<Hypotheses> {
        self.sample_hypotheses_with(&Views::new(per_bs)?, n, Sampling::steps(steps))
    }

    /// `n` hypotheses per snapshot of `views` with the given sampling options.
    pub fn sample_hypotheses_with(&mut self, views: &Views, n: usize, sampling: Sampling) -> Result<Hypotheses> {
        let snapshots = views.snapshots();
        if let Fusion::Product { probes } = sampling.fusion {
            let (pool, weights) = self.product_pool(views, probes, sampling.steps)?;
            let u = self.rng.uniform(&[snapshots, n as i64], 0.0, 1.0, pool.device());
            return Ok(Hypotheses::from_samples(product::resample(&pool, &weights, &u)));
        }
        let parts = snapshot_chunks(snapshots, n)
            .map(|(start, len)| {
                let x = self.predict_with(&views.narrow(start, len).repeat(n as i64), sampling)?;
                Ok(x.view([len, n as i64, 3]))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Hypotheses::from_samples(Tensor::cat(&parts, 0)))
    }

    /// The pooled single-station hypotheses [N, M' probes, 3] (metres) of `views` and their
    /// product-of-experts weights [N, M' probes] ([`Fusion::Product`]).
    fn product_pool(&mut self, views: &Views, probes: usize, steps: usize) -> Result<(Tensor, Tensor)> {
        let probes = probes.max(2);
        let (mut pools, mut weights) = (Vec::new(), Vec::new());
        for (start, len) in snapshot_chunks(views.snapshots(), probes * views.stations()) {
            let part = views.narrow(start, len);
            let per_station = (0..part.stations())
                .map(|m| Ok(self.sample_hypotheses_with(&part.station(m), probes, Sampling::steps(steps))?.samples))
                .collect::<Result<Vec<_>>>()?;
            weights.push(product::product_weights(&per_station, &part.present.to_device(per_station[0].device())));
            pools.push(Tensor::cat(&per_station, 1));
        }
        Ok((Tensor::cat(&pools, 0), Tensor::cat(&weights, 0)))
    }
}

/// Rows (snapshots x draws) one sampler call takes at most: the repeated features and the
/// backbone's activations of a call grow with them (8,192 rows of the default MLP's 552-wide
/// layers: 18 MB each).
const MAX_ROWS: usize = 8192;

/// `(start, len)` of consecutive chunks of `snapshots` snapshots, each with at most
/// [`MAX_ROWS`] / `draws` snapshots (at least one).
fn snapshot_chunks(snapshots: i64, draws: usize) -> impl Iterator<Item = (i64, i64)> {
    let chunk = (MAX_ROWS / draws.max(1)).max(1) as i64;
    (0..snapshots).step_by(chunk as usize).map(move |start| (start, chunk.min(snapshots - start)))
}

/// Checkpoints: see [`crate::checkpoint`].
impl ConsistencyModel {
    /// Writes the checkpoint folder `dir` atomically (a previous checkpoint there is replaced).
    pub fn save(&self, dir: &Path) -> Result<()> {
        let meta = CheckpointMeta {
            config: self.cfg.clone(),
            normalizer: self.normalizer,
            step: self.step,
            rng: self.rng.state(),
        };
        write_checkpoint(dir, &self.vs, &self.opt, &meta)
    }

    /// Rebuilds the model saved in `dir` on `device` (overriding the saved device).
    pub fn load(dir: &Path, device: DeviceChoice) -> Result<Self> {
        let mut meta: CheckpointMeta = read_meta(dir)?;
        meta.config.device = device;
        let mut model = ConsistencyModel::new(&meta.config, meta.normalizer)?;
        read_weights(dir, &mut model.vs, &mut model.opt)?;
        model.rng = NoiseRng::from_state(&meta.rng);
        model.step = meta.step;
        Ok(model)
    }
}
