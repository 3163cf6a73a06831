//! The methods a run trains and compares ([`Method`]) and a trained one ([`Trained`]), through
//! one interface ([`Localizer`]): SkySense and the paper's baselines. SkySense is kept as its
//! concrete type, since only it draws hypotheses for the uncertainty and has several fusions.
//! Trained methods take their inputs as [`Inputs`] (features of the receivers taking part at
//! some snapshots of a [`Frames`]) and return positions as plain arrays, metres.

use std::path::Path;

use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor};

use crate::baselines::{AutoencoderConfig, Ddpm, DdpmConfig, Discriminative, FcAeGpr, GpConfig, Localizer, Sslul};
use crate::config::{DeviceChoice, SkySenseConfig};
use crate::data::{Frames, LabelledBatch, LabelledPool};
use crate::error::{LearnError, Result};
use crate::fusion::Views;
use crate::inference::Sampling;
use crate::model::ConsistencyModel;
use crate::normalizer::CoordNormalizer;
use crate::ssl::SslModel;

/// A localization method of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The conditional consistency model (paper section III).
    Skysense,
    /// The same encoder with a regression head, trained with MSE.
    Discriminative,
    /// A DDPM on the same backbone.
    Ddpm,
    /// Fully connected autoencoder + Gaussian process regression (fully supervised).
    FcAeGpr,
    /// Autoencoder pretrained by reconstruction on unlabelled CSI, then regression.
    Sslul,
    /// Per-receiver bistatic delay from the CIR and multilateration (`skysense-dsp`): no labels,
    /// no learning (fused view only); listed here so that runs and reports name every method alike.
    Classical,
    /// Direct position estimation on each snapshot's echo CFRs with the scene's model in the
    /// loop (`skysense_sim::DirectLocalizer`): no labels, no learning (fused view only).
    Physics,
    /// The multiple-hypothesis tracker over the direct fits, smoothed over each run of test
    /// snapshots (`skysense_sim::Tracker`): no labels, no learning (fused view only).
    PhysicsTrack,
    /// The same tracker with SkySense's fused posterior of each snapshot as its prior
    /// (`skysense_sim::PositionPrior`): the echoes' fits, with the learned model choosing
    /// among the places they cannot tell apart (fused view only; needs `skysense` in the run).
    PhysicsGuided,
}

impl Method {
    /// Every method, in the order of reports.
    pub const ALL: [Method; 9] = [
        Method::Skysense,
        Method::Discriminative,
        Method::Ddpm,
        Method::FcAeGpr,
        Method::Sslul,
        Method::Classical,
        Method::Physics,
        Method::PhysicsTrack,
        Method::PhysicsGuided,
    ];

    /// The name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Skysense => "skysense",
            Method::Discriminative => "discriminative",
            Method::Ddpm => "ddpm",
            Method::FcAeGpr => "fc-ae-gpr",
            Method::Sslul => "sslul",
            Method::Classical => "classical",
            Method::Physics => "physics",
            Method::PhysicsTrack => "physics-track",
            Method::PhysicsGuided => "physics-guided",
        }
    }

    /// Whether the method is learned (trained and checkpointed; the classical and physics ones
    /// are not).
    pub fn is_learned(self) -> bool {
        !matches!(self, Method::Classical) && !self.is_physics()
    }

    /// Whether the method is one of the physics localizer's (the scene's model in the loop).
    pub fn is_physics(self) -> bool {
        matches!(self, Method::Physics | Method::PhysicsTrack | Method::PhysicsGuided)
    }
}

/// Settings of the baselines (defaults follow each method's module).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BaselineConfig {
    /// DDPM schedule.
    pub ddpm: DdpmConfig,
    /// Autoencoder optimizer of FC-AE-GPR and SSLUL.
    pub autoencoder: AutoencoderConfig,
    /// Gaussian process of FC-AE-GPR.
    pub gp: GpConfig,
}

/// A trained (or loaded) method.
pub enum Trained {
    /// SkySense, concrete.
    Skysense(Box<ConsistencyModel>),
    /// Any other method.
    Other(Method, Box<dyn Localizer>),
}

impl std::fmt::Debug for Trained {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Trained({})", self.method().name())
    }
}

impl Trained {
    /// A fresh model of `method`, initialized from what the unlabelled frames teach it: `ssl`
    /// (stage I) gives the encoder of SkySense, the discriminative regressor and the DDPM;
    /// SSLUL runs `unlabelled_steps` reconstruction steps over the features of `unlabelled` batches
    /// (when `ssl` is given, i.e. in a semi-supervised run); FC-AE-GPR uses neither.
    pub fn new(
        method: Method,
        cfg: &SkySenseConfig,
        baselines: &BaselineConfig,
        normalizer: CoordNormalizer,
        ssl: Option<&SslModel>,
        unlabelled: &mut dyn Iterator<Item = LabelledBatch>,
        unlabelled_steps: u64,
    ) -> Result<Self> {
        Ok(match method {
            Method::Skysense => {
                let mut model = ConsistencyModel::new(cfg, normalizer)?;
                if let Some(ssl) = ssl {
                    model.load_encoder(ssl)?;
                }
                Trained::Skysense(Box::new(model))
            }
            Method::Discriminative => {
                let mut model = Discriminative::new(cfg, normalizer)?;
                if let Some(ssl) = ssl {
                    model.load_encoder(ssl)?;
                }
                Trained::Other(method, Box::new(model))
            }
            Method::Ddpm => {
                let mut model = Ddpm::new(cfg, &baselines.ddpm, normalizer)?;
                if let Some(ssl) = ssl {
                    model.load_encoder(ssl)?;
                }
                Trained::Other(method, Box::new(model))
            }
            Method::FcAeGpr => {
                Trained::Other(method, Box::new(FcAeGpr::new(cfg, &baselines.autoencoder, &baselines.gp, normalizer)?))
            }
            Method::Classical | Method::Physics | Method::PhysicsTrack | Method::PhysicsGuided => {
                return Err(LearnError::Batch("the classical and physics methods are not learned"))
            }
            Method::Sslul => {
                let mut model = Sslul::new(cfg, &baselines.autoencoder, normalizer)?;
                if ssl.is_some() {
                    model.pretrain(unlabelled.map(|batch| batch.features), unlabelled_steps)?;
                }
                Trained::Other(method, Box::new(model))
            }
        })
    }

    /// Loads `method`'s checkpoint folder `dir`.
    pub fn load(method: Method, dir: &Path, device: DeviceChoice) -> Result<Self> {
        Ok(match method {
            Method::Skysense => Trained::Skysense(Box::new(ConsistencyModel::load(dir, device)?)),
            Method::Discriminative => Trained::Other(method, Box::new(Discriminative::load(dir, device)?)),
            Method::Ddpm => Trained::Other(method, Box::new(Ddpm::load(dir, device)?)),
            Method::FcAeGpr => Trained::Other(method, Box::new(FcAeGpr::load(dir, device)?)),
            Method::Sslul => Trained::Other(method, Box::new(Sslul::load(dir, device)?)),
            Method::Classical | Method::Physics | Method::PhysicsTrack | Method::PhysicsGuided => {
                return Err(LearnError::Batch("the classical and physics methods have no checkpoint"))
            }
        })
    }

    /// Which method this is.
    pub fn method(&self) -> Method {
        match self {
            Trained::Skysense(_) => Method::Skysense,
            Trained::Other(method, _) => *method,
        }
    }

    /// The common interface.
    fn localizer(&mut self) -> &mut dyn Localizer {
        match self {
            Trained::Skysense(model) => model.as_mut(),
            Trained::Other(_, model) => model.as_mut(),
        }
    }

    /// One optimizer step on `batch`; returns the loss before the step.
    pub fn train_step(&mut self, batch: &LabelledBatch) -> Result<f64> {
        self.localizer().train_step(&batch.features, &batch.positions)
    }

    /// Called once after the last step with the whole labelled set of `pool` (FC-AE-GPR fits its
    /// GP here).
    pub fn finish_training(&mut self, pool: &LabelledPool) -> Result<()> {
        let all = pool.everything();
        self.localizer().finish_training(&all.features, &all.positions)
    }

    /// Writes the method's checkpoint folder `dir` atomically.
    pub fn save(&mut self, dir: &Path) -> Result<()> {
        self.localizer().save(dir)
    }

    /// Position estimates (m), one per snapshot of `inputs`: one receiver's estimate or the
    /// method's fusion, with `steps` sampling steps (generative methods; the others ignore it).
    pub fn predict(&mut self, inputs: &Inputs, steps: usize) -> Result<Vec<[f64; 3]>> {
        let learned = self.localizer().predict(&inputs.per_bs, steps)?;
        Ok(inputs.placed(&learned))
    }

    /// As [`Trained::predict`], SkySense sampling with `sampling` (its steps and fusion); the
    /// other methods use their own fusion and `sampling.steps`.
    pub fn predict_with(&mut self, inputs: &Inputs, sampling: Sampling) -> Result<Vec<[f64; 3]>> {
        match self {
            Trained::Skysense(model) => Ok(inputs.placed(&model.predict_with(&Views::new(&inputs.per_bs)?, sampling)?)),
            Trained::Other(..) => self.predict(inputs, sampling.steps),
        }
    }

    /// SkySense's `n` hypotheses per snapshot of `inputs` drawn with `sampling` (steps and
    /// fusion), as each snapshot's hypothesis mean and covariance; `None` for the other methods.
    pub fn hypotheses(&mut self, inputs: &Inputs, n: usize, sampling: Sampling) -> Result<Option<Vec<Spread>>> {
        let Trained::Skysense(model) = self else { return Ok(None) };
        let h = model.sample_hypotheses_with(&Views::new(&inputs.per_bs)?, n, sampling)?;
        let cov: Vec<f64> = Vec::try_from(h.covariance.to_kind(Kind::Double).flatten(0, -1))?;
        Ok(Some(
            inputs
                .placed(&h.mean)
                .into_iter()
                .zip(cov.chunks_exact(9))
                .map(|(m, c)| (m, [[c[0], c[1], c[2]], [c[3], c[4], c[5]], [c[6], c[7], c[8]]]))
                .collect(),
        ))
    }
}

/// One snapshot's hypothesis mean (m) and covariance (m^2).
pub type Spread = ([f64; 3], [[f64; 3]; 3]);

/// The inputs of a prediction: the features of the receivers taking part at some snapshots, and
/// the snapshots' origins ([`Frames::with_origins`]).
#[derive(Debug)]
pub struct Inputs {
    per_bs: Vec<Option<Tensor>>,
    /// [len, 3] float32, metres.
    origins: Tensor,
}

impl Inputs {
    /// The features of the receivers `taking_part` (indices) at the snapshots `indices` of
    /// `frames`; the other receivers are missing.
    pub fn new(frames: &Frames, indices: &[usize], taking_part: &[usize]) -> Self {
        Self { per_bs: frames.views_at(indices, |m| taking_part.contains(&m)), origins: frames.origins_at(indices) }
    }

    /// Positions [len, 3] a model learned from the origins, placed back as plain arrays, metres.
    fn placed(&self, learned: &Tensor) -> Vec<[f64; 3]> {
        to_points(&(learned.to_kind(Kind::Double) + self.origins.to_device(learned.device()).to_kind(Kind::Double)))
    }
}

/// Positions [N, 3] as plain arrays, metres.
fn to_points(t: &Tensor) -> Vec<[f64; 3]> {
    let flat: Vec<f64> = Vec::try_from(t.to_kind(Kind::Double).flatten(0, -1)).expect("a float tensor");
    flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ReceiverFeatures;

    #[test]
    fn predictions_are_placed_back_at_their_origins() {
        let (raw, mean, std) = ([0.0f32; 3], [0.0f32], [1.0f32]);
        let receiver = ReceiverFeatures { raw: &raw, mean: &mean, std: &std };
        let origins = [[0.0, 0.0, 0.0], [10.0, 20.0, 30.0], [-1.0, -2.0, -3.0]];
        let frames = Frames::new(&[receiver], 1, &[[0.0; 3]; 3], vec![0; 3], vec![true; 3])
            .unwrap()
            .with_origins(&origins)
            .unwrap();
        let inputs = Inputs::new(&frames, &[1, 2], &[0]);
        let learned = Tensor::from_slice(&[0.5f32, 0.0, 0.0, 0.0, 0.0, -1.0]).view([2, 3]);
        assert_eq!(inputs.placed(&learned), [[10.5, 20.0, 30.0], [-1.0, -2.0, -4.0]]);
    }
}
