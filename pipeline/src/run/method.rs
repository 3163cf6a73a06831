//! The methods a run trains and compares through one interface ([`Localizer`]): SkySense and the
//! paper's baselines. SkySense is kept as its concrete type, since only it draws hypotheses for
//! the uncertainty.

use std::path::Path;

use serde::{Deserialize, Serialize};
use skysense_learn::baselines::{
    AutoencoderConfig, Ddpm, DdpmConfig, Discriminative, FcAeGpr, GpConfig, Localizer, Sslul,
};
use skysense_learn::{ConsistencyModel, CoordNormalizer, DeviceChoice, SkySenseConfig, SslModel};

use crate::eval::Supervision;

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
    /// Per-receiver bistatic delay from the CIR and multilateration: no labels, no learning
    /// (fused view only).
    Classical,
}

impl Method {
    /// Every method, in the order of reports.
    pub const ALL: [Method; 6] =
        [Method::Skysense, Method::Discriminative, Method::Ddpm, Method::FcAeGpr, Method::Sslul, Method::Classical];

    /// The name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Method::Skysense => "skysense",
            Method::Discriminative => "discriminative",
            Method::Ddpm => "ddpm",
            Method::FcAeGpr => "fc-ae-gpr",
            Method::Sslul => "sslul",
            Method::Classical => "classical",
        }
    }

    /// Whether the method is learned (trained and checkpointed; the classical one is not).
    pub fn is_learned(self) -> bool {
        self != Method::Classical
    }

    /// The table column of this method in a run with or without unlabelled pre-training.
    pub fn supervision(self, pretrained: bool) -> Supervision {
        match self {
            Method::FcAeGpr | Method::Classical => Supervision::Full,
            _ if pretrained => Supervision::Semi,
            _ => Supervision::Full,
        }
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
    /// SSLUL runs `unlabelled_steps` reconstruction steps over `unlabelled` feature batches
    /// (when `ssl` is given, i.e. in a semi-supervised run); FC-AE-GPR uses neither.
    pub fn new(
        method: Method,
        cfg: &SkySenseConfig,
        baselines: &BaselineConfig,
        normalizer: CoordNormalizer,
        ssl: Option<&SslModel>,
        unlabelled: &mut dyn Iterator<Item = tch::Tensor>,
        unlabelled_steps: u64,
    ) -> skysense_learn::Result<Self> {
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
            Method::Classical => return Err(skysense_learn::LearnError::Batch("the classical method is not learned")),
            Method::Sslul => {
                let mut model = Sslul::new(cfg, &baselines.autoencoder, normalizer)?;
                if ssl.is_some() {
                    model.pretrain(unlabelled, unlabelled_steps)?;
                }
                Trained::Other(method, Box::new(model))
            }
        })
    }

    /// Loads `method`'s checkpoint folder `dir`.
    pub fn load(method: Method, dir: &Path, device: DeviceChoice) -> skysense_learn::Result<Self> {
        Ok(match method {
            Method::Skysense => Trained::Skysense(Box::new(ConsistencyModel::load(dir, device)?)),
            Method::Discriminative => Trained::Other(method, Box::new(Discriminative::load(dir, device)?)),
            Method::Ddpm => Trained::Other(method, Box::new(Ddpm::load(dir, device)?)),
            Method::FcAeGpr => Trained::Other(method, Box::new(FcAeGpr::load(dir, device)?)),
            Method::Sslul => Trained::Other(method, Box::new(Sslul::load(dir, device)?)),
            Method::Classical => {
                return Err(skysense_learn::LearnError::Batch("the classical method has no checkpoint"))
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
    pub fn localizer(&mut self) -> &mut dyn Localizer {
        match self {
            Trained::Skysense(model) => model.as_mut(),
            Trained::Other(_, model) => model.as_mut(),
        }
    }
}
