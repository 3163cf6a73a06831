//! Sim-to-real runs (paper section IV): stage I on unlabelled training frames of the simulated
//! and target corpora, stage II on the simulated corpora with all labels, fine-tuning on the
//! target with only `label_fraction` of its training snapshots labelled, and evaluation on the
//! target's test split (first and last 10% of each flight), which no stage ever sees.
//!
//! A run folder holds `run.toml` (the resolved config), `versions.json`, `labels.json`,
//! `features/` (one features file per corpus), `checkpoints/` (stage I and one folder per method,
//! plus `<method>-resume` while a method's stage II is unfinished), and what evaluation writes
//! (`report/`).

pub mod batches;
pub mod classical;
pub mod config;
pub mod corpus;
pub mod labels;
pub mod method;
mod plots;
pub mod predict;
pub mod report;
pub mod resume;
pub mod stages;
pub mod table;

use std::path::{Path, PathBuf};

pub use config::RunConfig;
pub use corpus::Corpus;

use skysense_learn::atomic::AtomicPath;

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
    /// Training diverged; nothing was saved for the diverged state.
    #[error("{stage}: the loss became {loss} at stage II step {step} (batch {batch} of {on}); no checkpoint was written for it")]
    NonFinite {
        /// The method.
        stage: &'static str,
        /// Which batches: `simulated corpora` or `the target's labels`.
        on: &'static str,
        /// The batch index within `on` (1-based; its rows come from the stream (seed, batch)).
        batch: u64,
        /// The stage II step, counted over both phases (1-based).
        step: u64,
        /// The loss value.
        loss: f64,
    },
    /// Metrics could not be computed (e.g. no test snapshots).
    #[error("metrics: {0}")]
    Metrics(#[from] crate::eval::MetricsError),
    /// The report table could not be built.
    #[error("report table: {0}")]
    Table(#[from] crate::eval::TableError),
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
                let mut source = Corpus::load(dir, &file("source", i), &config.frontend, &target.receivers)?;
                // A source corpus is never evaluated, so it has no test split: every snapshot
                // serves stage I and stage II (its labels are all kept).
                source.train.fill(true);
                sources.push(source);
            }
        }
        let all: Vec<&Corpus> = sources.iter().chain(std::iter::once(&target)).collect();
        corpus::check_compatible(&all)?;
        let labels = labels::select_labels(&target.flights, &target.train, config.label_fraction, config.seed);
        Ok(Self { sources, target, labels })
    }

    /// The target's test snapshots (indices) and their true positions, metres.
    pub fn test_truth(&self) -> (Vec<usize>, Vec<[f64; 3]>) {
        let test = self.target.test_indices();
        let truth = test.iter().map(|&i| self.target.positions_m[i]).collect();
        (test, truth)
    }

    /// The mean labelled position of the target, metres: the no-learning estimate.
    pub fn labelled_mean(&self) -> [f64; 3] {
        let n = self.labels.len().max(1) as f64;
        std::array::from_fn(|a| self.labels.iter().map(|&i| self.target.positions_m[i][a]).sum::<f64>() / n)
    }
}

/// Where a run keeps its checkpoints: `checkpoints/ssl.safetensors` (stage I weights) and one
/// folder per method, e.g. `checkpoints/skysense` (the whole stage II model).
pub fn checkpoint_path(out: &Path, name: &str) -> PathBuf {
    out.join("checkpoints").join(name)
}

/// Writes the resolved config and the versions into the run folder.
pub fn write_run_header(config: &RunConfig, out: &Path, use_sources: bool) -> Result<(), RunError> {
    let fail = |message: String| RunError::Output { path: out.into(), message };
    std::fs::create_dir_all(out).map_err(|e| fail(e.to_string()))?;
    let mut resolved = config.clone();
    if !use_sources {
        resolved.source.clear();
    }
    write_text(&out.join("run.toml"), &toml::to_string(&resolved).map_err(|e| fail(e.to_string()))?)?;
    let versions = serde_json::json!({
        "skysense": env!("CARGO_PKG_VERSION"),
        "torch_threads": tch::get_num_threads(),
        "seed": config.seed,
        "model_seed": config.model.seed,
        "sim_pretraining": use_sources,
    });
    write_text(&out.join("versions.json"), &serde_json::to_string_pretty(&versions).expect("json"))
}

/// Stage I of a run on its loaded data; the SSL checkpoint goes to `checkpoints/ssl`.
pub fn run_pretrain(
    config: &RunConfig,
    data: &RunData,
    out: &Path,
) -> Result<Option<skysense_learn::SslModel>, RunError> {
    let cfg =
        stages::model_config(config, data.target.feature_len(), !data.sources.is_empty(), config.pretrain.steps > 0);
    let corpora: Vec<&Corpus> = data.sources.iter().chain(std::iter::once(&data.target)).collect();
    let path = checkpoint_path(out, "ssl.safetensors");
    std::fs::create_dir_all(out.join("checkpoints"))
        .map_err(|e| RunError::Output { path: path.clone(), message: e.to_string() })?;
    stages::pretrain(config, &cfg, corpora, &path)
}

/// Stage II of every method of the run; uses `ssl` (or the run folder's SSL checkpoint, if
/// there is one) and writes `checkpoints/<method>` and `labels.json` into `out`.
pub fn run_train(
    config: &RunConfig,
    data: &RunData,
    ssl: Option<&skysense_learn::SslModel>,
    out: &Path,
) -> Result<Vec<method::Trained>, RunError> {
    let ssl_path = checkpoint_path(out, "ssl.safetensors");
    let with_ssl = ssl.is_some() || ssl_path.exists();
    let cfg = stages::model_config(config, data.target.feature_len(), !data.sources.is_empty(), with_ssl);
    let loaded = match ssl {
        None if with_ssl => Some(skysense_learn::SslModel::load(&ssl_path, &cfg)?),
        _ => None,
    };
    let ssl = ssl.or(loaded.as_ref());
    let labels =
        serde_json::json!({ "fraction": config.label_fraction, "count": data.labels.len(), "indices": data.labels });
    write_text(&out.join("labels.json"), &labels.to_string())?;
    config
        .methods
        .iter()
        .filter(|m| m.is_learned())
        .map(|&m| {
            let dir = checkpoint_path(out, m.name());
            stages::train(m, config, &cfg, ssl, &data.sources, &data.target, &data.labels, &dir)
        })
        .collect()
}

/// Loads the run folder's checkpoint of every method of the run.
pub fn load_trained(config: &RunConfig, out: &Path) -> Result<Vec<method::Trained>, RunError> {
    config
        .methods
        .iter()
        .filter(|m| m.is_learned())
        .map(|&m| Ok(method::Trained::load(m, &checkpoint_path(out, m.name()), config.model.device)?))
        .collect()
}

/// Evaluates every trained method and writes the report into `out/report`.
pub fn run_eval(
    config: &RunConfig,
    data: &RunData,
    models: &mut [method::Trained],
    out: &Path,
) -> Result<report::Evaluation, RunError> {
    let mut evaluated = Vec::new();
    for trained in models.iter_mut() {
        evaluated.extend(report::evaluate_method(config, data, trained)?);
    }
    if config.methods.contains(&method::Method::Classical) {
        evaluated.push(report::evaluate_classical(config, data)?);
    }
    report::write_report(config, data, &evaluated, out)
}
