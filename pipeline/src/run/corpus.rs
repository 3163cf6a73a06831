//! Corpora of a run, through the front end into the learner's frames ([`Frames`]): each corpus'
//! features are normalized with its own training-split statistics (per receiver), which also
//! absorbs the gain difference between simulated and measured CFRs.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use skysense_dsp::frontend::FrontEndConfig;
use skysense_learn::{Frames, ReceiverFeatures};

use super::RunError;
use crate::dataset::{ChannelFile, Scenario};
use crate::features::{write_features, Features, FeaturesError};

/// How the learned methods see the receivers of a snapshot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stations {
    /// One view per receiver, each with its own posterior, fused afterwards (the paper's).
    #[default]
    Distributed,
    /// One view of all receivers side by side with their presence flags
    /// ([`skysense_learn::Frames::centralized`]): the model intersects the receivers' ellipsoids
    /// itself. Reports still show each receiver alone (the others absent).
    Centralized,
}

/// One corpus, ready for learning.
#[derive(Debug)]
pub struct Corpus {
    /// The corpus folder.
    pub dir: PathBuf,
    /// Receiver names, in the run's order.
    pub receivers: Vec<String>,
    /// Normalized features per receiver (in the order of `receivers`), positions, flights, the
    /// index of each snapshot within its flight, and the training split (the middle 80% of each
    /// flight).
    pub frames: Frames,
    /// UAV positions, metres.
    pub positions_m: Vec<[f64; 3]>,
    /// Transmitter position, metres (from the first scenario's channel files).
    pub tx_position: [f64; 3],
    /// Receiver positions, metres, in the order of `receivers`.
    pub rx_positions: Vec<[f64; 3]>,
    /// The features' training-split means of those receivers, [M d] (the features file's
    /// `Normalization/Mean`): they change with the corpus' content, so they key what is kept of
    /// it between runs.
    pub feature_mean: Vec<f32>,
}

/// Problems of a run's corpora.
#[derive(Debug, thiserror::Error)]
pub enum CorpusError {
    /// Reading a corpus or computing its features failed.
    #[error(transparent)]
    Features(#[from] FeaturesError),
    /// A requested receiver is absent from a corpus.
    #[error("{corpus}: has receivers {found:?}, the run needs {wanted:?}")]
    Receivers {
        /// The corpus folder.
        corpus: PathBuf,
        /// Its receivers.
        found: Vec<String>,
        /// The run's receivers.
        wanted: Vec<String>,
    },
    /// The features do not fit together (a corrupt features file).
    #[error("{corpus}: {source}")]
    Frames {
        /// The corpus folder.
        corpus: PathBuf,
        /// What does not fit.
        source: skysense_learn::LearnError,
    },
    /// Corpora disagree on the feature length (e.g. different port counts).
    #[error("{corpus}: feature length {found} differs from {expected} of the first corpus")]
    FeatureLength {
        /// The corpus folder.
        corpus: PathBuf,
        /// Its feature length.
        found: usize,
        /// The first corpus' feature length.
        expected: usize,
    },
}

impl Corpus {
    /// Computes the features of `dir` into `features_file` (replaced if present), keeps the
    /// `receivers` (all, in the corpus' order, if empty) and normalizes them; with `identity`
    /// each receiver's features end with its one-hot code ([`Frames::with_receiver_codes`]),
    /// with centralized `stations` the receivers form one view ([`Frames::centralized`], no
    /// codes).
    pub fn load(
        dir: &Path,
        features_file: &Path,
        frontend: &FrontEndConfig,
        receivers: &[String],
        identity: bool,
        stations: Stations,
    ) -> Result<Self, CorpusError> {
        write_features(dir, features_file, frontend, None, true)?;
        let f = Features::read(features_file)?;
        let wanted: Vec<String> = if receivers.is_empty() { f.receivers.clone() } else { receivers.to_vec() };
        let (n, d) = (f.snapshots(), f.feature_len);
        let mut per_receiver = Vec::with_capacity(wanted.len());
        for name in &wanted {
            let Some(m) = f.receivers.iter().position(|r| r == name) else {
                return Err(CorpusError::Receivers { corpus: dir.into(), found: f.receivers.clone(), wanted });
            };
            per_receiver.push(ReceiverFeatures {
                raw: &f.data[m * n * d..(m + 1) * n * d],
                mean: &f.mean[m * d..(m + 1) * d],
                std: &f.std[m * d..(m + 1) * d],
            });
        }
        let frames = Frames::new(&per_receiver, d, &f.positions, f.flights.clone(), f.train.clone())
            .map_err(|source| CorpusError::Frames { corpus: dir.into(), source })?;
        let frames = match stations {
            Stations::Centralized => frames.centralized(),
            Stations::Distributed if identity => frames.with_receiver_codes(),
            Stations::Distributed => frames,
        };
        let scenario = &crate::dataset::scan_scenarios(dir).map_err(FeaturesError::from)?[0];
        let mut rx_positions = Vec::with_capacity(wanted.len());
        let mut tx_position = [0.0; 3];
        for name in &wanted {
            let files = scenario.receivers.iter().find(|r| &r.receiver == name).expect("receivers were matched above");
            let channel = crate::dataset::ChannelFile::open(&files.channel).map_err(FeaturesError::from)?;
            tx_position = channel.tx_position().map_err(FeaturesError::from)?;
            rx_positions.push(channel.rx_position().map_err(FeaturesError::from)?);
        }
        let feature_mean = per_receiver.iter().flat_map(|r| r.mean.iter().copied()).collect();
        Ok(Self {
            dir: dir.into(),
            receivers: wanted,
            frames,
            positions_m: f.positions,
            tx_position,
            rx_positions,
            feature_mean,
        })
    }

    /// The corpus with every feature row ending in its domain code `domain`
    /// ([`Frames::with_domain_code`]).
    pub fn with_domain_code(self, domain: f32) -> Self {
        Self { frames: self.frames.with_domain_code(domain), ..self }
    }

    /// Number of snapshots N.
    pub fn snapshots(&self) -> usize {
        self.frames.snapshots()
    }

    /// Feature length d of the model's input (the identity code included).
    pub fn feature_len(&self) -> usize {
        self.frames.feature_len()
    }

    /// The channel files of `scenario` (one of this corpus' flights), in the order of
    /// `receivers`.
    pub fn channels(&self, scenario: &Scenario) -> Result<Vec<ChannelFile>, RunError> {
        self.receivers
            .iter()
            .map(|name| {
                let files = scenario.receivers.iter().find(|r| &r.receiver == name).ok_or_else(|| {
                    RunError::MissingReceiver {
                        corpus: self.dir.clone(),
                        scenario: scenario.name.clone(),
                        receiver: name.clone(),
                    }
                })?;
                Ok(ChannelFile::open(&files.channel)?)
            })
            .collect()
    }

    /// Indices of the test snapshots (first and last 10% of each flight).
    pub fn test_indices(&self) -> Vec<usize> {
        self.frames.test_indices()
    }
}

/// Checks that all corpora share the receivers' feature length (receivers themselves were
/// matched by name when loading).
pub fn check_compatible(corpora: &[&Corpus]) -> Result<(), CorpusError> {
    let expected = corpora[0].feature_len();
    for c in corpora {
        if c.feature_len() != expected {
            return Err(CorpusError::FeatureLength { corpus: c.dir.clone(), found: c.feature_len(), expected });
        }
    }
    Ok(())
}
