//! Sim-to-real runs (paper section IV): stage I on unlabelled training frames of the simulated
//! and target corpora, stage II on the simulated corpora with all labels, fine-tuning on the
//! target with only `label_fraction` of its training snapshots labelled, and evaluation on the
//! target's test split (first and last 10% of each flight), which no stage ever sees.
//!
//! A run folder holds `run.toml` (the resolved config), `versions.json`, `labels.json`,
//! `features/` (one features file per corpus), `checkpoints/ssl` and `checkpoints/skysense`, and
//! what evaluation writes.

pub mod batches;
pub mod config;
pub mod corpus;
pub mod labels;
pub mod predict;
pub mod stages;

use std::path::{Path, PathBuf};

pub use config::RunConfig;
pub use corpus::Corpus;

use crate::atomic::AtomicPath;

/// What can stop a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The run file is bad.
    #[error(transparent)]
    Config(#[from] config::RunConfigError),
    /// A corpus is bad or does not fit the run.
    #[error(transparent)]
    Corpus(#[from] corpus::CorpusError),
    /// The learner failed.
    #[error(transparent)]
    Learn(#[from] skysense_learn::LearnError),
    /// Training diverged; nothing was saved for this stage.
    #[error("{stage}: the loss became {loss} at step {step}; no checkpoint was written")]
    NonFinite {
        /// The stage.
        stage: &'static str,
        /// The step (1-based).
        step: u64,
        /// The loss value.
        loss: f64,
    },
    /// Writing the run folder failed.
    #[error("{path}: {message}")]
    Output {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// Writes `text` to `path` atomically (replacing an earlier run's file of the same name).
pub fn write_text(path: &Path, text: &str) -> Result<(), RunError> {
    let fail = |message: String| RunError::Output { path: path.into(), message };
    let out = AtomicPath::new(path, true).map_err(|e| fail(e.to_string()))?;
    std::fs::write(out.temp_path(), text).map_err(|e| fail(e.to_string()))?;
    out.commit().map_err(|e| fail(e.to_string()))?;
    Ok(())
}

/// The data of a run, loaded and checked before any training.
#[derive(Debug)]
pub struct RunData {
    /// Simulated corpora (empty with `--no-sim`).
    pub sources: Vec<Corpus>,
    /// The target corpus.
    pub target: Corpus,
    /// Labelled snapshots of the target (indices, ascending).
    pub labels: Vec<usize>,
}

impl RunData {
    /// Computes features for every corpus into `out/features`, checks that they share receivers
    /// and feature length, and draws the target's labels.
    pub fn load(config: &RunConfig, out: &Path, use_sources: bool) -> Result<Self, RunError> {
        let features_dir = out.join("features");
        let file = |kind: &str, i: usize| features_dir.join(format!("{kind}-{i}.h5"));
        if config.target.len() != 1 {
            return Err(RunError::Output {
                path: out.into(),
                message: format!("one target corpus is supported, the run names {}", config.target.len()),
            });
        }
        eprintln!("[run] front end over the target corpus {}", config.target[0].display());
        let target = Corpus::load(&config.target[0], &file("target", 0), &config.frontend, &config.receivers)?;
        let mut sources = Vec::new();
        if use_sources {
            for (i, dir) in config.source.iter().enumerate() {
                eprintln!("[run] front end over the source corpus {}", dir.display());
                sources.push(Corpus::load(dir, &file("source", i), &config.frontend, &target.receivers)?);
            }
        }
        let all: Vec<&Corpus> = sources.iter().chain(std::iter::once(&target)).collect();
        corpus::check_compatible(&all)?;
        let labels = labels::select_labels(&target.flights, &target.train, config.label_fraction, config.seed);
        Ok(Self { sources, target, labels })
    }
}
