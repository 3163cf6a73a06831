//! The stress file: how each setting's corpora are synthesized, which fusions SkySense is scored
//! with, the outlier and ambiguity settings, and a `[run]` table (a run file without `source` and
//! `target`, which the sweep supplies per setting). Unknown keys fail before anything is written.
//! `configs/stress.toml` is the documented example.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use skysense_learn::Fusion;
use skysense_sim::Realism;

use crate::run::RunConfig;
use crate::run::RunConfigError;

/// What is wrong with a stress file.
#[derive(Debug, thiserror::Error)]
pub enum StressConfigError {
    /// The file cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The stress file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The TOML does not parse, has unknown keys, or a value is out of range.
    #[error("{path}: {message}")]
    Invalid {
        /// The stress file.
        path: PathBuf,
        /// What is wrong (key and value).
        message: String,
    },
    /// The `[run]` table is not a valid run file.
    #[error("{path}: [run]: {source}")]
    Run {
        /// The stress file.
        path: PathBuf,
        /// The run file's error.
        #[source]
        source: Box<RunConfigError>,
    },
}

/// How each setting's two corpora are synthesized (`skysense synth` settings).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CorpusSettings {
    /// Flights of the training corpus (every snapshot labelled).
    pub train_flights: usize,
    /// Flights of the test corpus.
    pub test_flights: usize,
    /// Seed of the training corpus.
    pub seed: u64,
    /// Seed of the test corpus (default `seed + 1`: other flights). `test_seed = seed` re-flies
    /// the training flights through the test scene: small models do not generalize to new
    /// flights, and this isolates what the knob changes (e.g. one displaced receiver).
    pub test_seed: Option<u64>,
    /// Keep every n-th snapshot.
    pub decimate: usize,
    /// Cap on kept snapshots per flight.
    pub max_snapshots: Option<usize>,
    /// Realism preset (`ideal` or `measured-like`).
    pub realism: String,
}

impl Default for CorpusSettings {
    fn default() -> Self {
        Self {
            train_flights: 8,
            test_flights: 3,
            seed: 11,
            test_seed: None,
            decimate: 128,
            max_snapshots: Some(64),
            realism: "ideal".into(),
        }
    }
}

/// The receiver that the `outlier` knob displaces.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutlierSettings {
    /// Its name (default: the scene's first receiver).
    pub receiver: Option<String>,
    /// Direction of its true displacement from the surveyed position (normalized here).
    pub direction: [f64; 3],
}

impl Default for OutlierSettings {
    fn default() -> Self {
        Self { receiver: None, direction: [1.0, 0.0, 0.0] }
    }
}

/// The ambiguity score.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AmbiguitySettings {
    /// Nearest training frames k in feature space.
    pub neighbours: usize,
}

impl Default for AmbiguitySettings {
    fn default() -> Self {
        Self { neighbours: 8 }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StressFile {
    #[serde(default)]
    corpus: CorpusSettings,
    #[serde(default = "default_fusions")]
    fusions: Vec<Fusion>,
    #[serde(default)]
    outlier: OutlierSettings,
    #[serde(default)]
    ambiguity: AmbiguitySettings,
    #[serde(default)]
    run: toml::Table,
}

fn default_fusions() -> Vec<Fusion> {
    vec![Fusion::Mean, Fusion::Median, Fusion::InverseSpread { probes: 8 }, Fusion::Product { probes: 32 }]
}

/// A checked stress file.
#[derive(Debug, Clone)]
pub struct StressConfig {
    /// The file it came from (errors name it).
    pub path: PathBuf,
    /// Corpus synthesis.
    pub corpus: CorpusSettings,
    /// The realism preset resolved.
    pub realism: Realism,
    /// SkySense's fusions, one column each.
    pub fusions: Vec<Fusion>,
    /// The outlier knob's receiver.
    pub outlier: OutlierSettings,
    /// The ambiguity score.
    pub ambiguity: AmbiguitySettings,
    run: toml::Table,
}

impl StressConfig {
    /// Reads and checks a stress file; the `[run]` table is checked as a run file too.
    pub fn from_file(path: &Path) -> Result<Self, StressConfigError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| StressConfigError::Io { path: path.into(), source })?;
        Self::from_toml(&text, path)
    }

    /// Parses and checks stress-file text; `path` names the file in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, StressConfigError> {
        let invalid = |message: String| StressConfigError::Invalid { path: path.into(), message };
        let file: StressFile = toml::from_str(text).map_err(|e| invalid(e.to_string()))?;
        let c = &file.corpus;
        if c.train_flights == 0 || c.test_flights == 0 {
            return Err(invalid("`corpus.train_flights` and `corpus.test_flights` must be at least 1".into()));
        }
        if c.decimate == 0 || c.max_snapshots == Some(0) {
            return Err(invalid("`corpus.decimate` and `corpus.max_snapshots` must be at least 1".into()));
        }
        let realism = Realism::preset(&c.realism)
            .ok_or_else(|| invalid(format!("`corpus.realism` = {:?}: one of {:?}", c.realism, Realism::PRESETS)))?;
        if file.fusions.is_empty() {
            return Err(invalid("`fusions` must name at least one fusion".into()));
        }
        for fusion in &file.fusions {
            if let Fusion::InverseSpread { probes } | Fusion::Product { probes } = *fusion {
                if probes < 2 {
                    let name = fusion.name();
                    return Err(invalid(format!("`fusions`: {name} needs probes >= 2, found {probes}")));
                }
            }
        }
        let d = file.outlier.direction;
        if !d.iter().all(|v| v.is_finite()) || d.iter().map(|v| v * v).sum::<f64>() < 1e-12 {
            return Err(invalid(format!("`outlier.direction` = {d:?}: a finite non-zero vector")));
        }
        if file.ambiguity.neighbours == 0 {
            return Err(invalid("`ambiguity.neighbours` must be at least 1".into()));
        }
        for key in ["source", "target"] {
            if file.run.contains_key(key) {
                return Err(invalid(format!(
                    "[run]: `{key}` is set by the sweep (each setting's synthesized corpora)"
                )));
            }
        }
        let config = Self {
            path: path.into(),
            corpus: file.corpus,
            realism,
            fusions: file.fusions,
            outlier: file.outlier,
            ambiguity: file.ambiguity,
            run: file.run,
        };
        // Checks the run table now, against a folder that exists, so a typo fails before synthesis.
        let here = std::path::absolute(path)
            .ok()
            .and_then(|p| p.parent().map(Path::to_path_buf))
            .unwrap_or_else(|| PathBuf::from("."));
        config.run_config(&here, &here)?;
        Ok(config)
    }

    /// The run of one setting: the `[run]` table with `source = [train]` and `target = [test]`.
    pub fn run_config(&self, train: &Path, test: &Path) -> Result<RunConfig, StressConfigError> {
        let mut table = self.run.clone();
        let dir = |p: &Path| toml::Value::Array(vec![toml::Value::String(p.display().to_string())]);
        table.insert("source".into(), dir(train));
        table.insert("target".into(), dir(test));
        let text = toml::to_string(&table)
            .map_err(|e| StressConfigError::Invalid { path: self.path.clone(), message: e.to_string() })?;
        RunConfig::from_toml(&text, &self.path)
            .map_err(|e| StressConfigError::Run { path: self.path.clone(), source: Box::new(e) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_stress_file_parses_and_typos_fail() {
        let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/stress.toml"));
        let text = std::fs::read_to_string(path).unwrap();
        let config = StressConfig::from_toml(&text, path).unwrap();
        assert!(config.fusions.contains(&Fusion::Median));
        for bad in [
            format!("{text}\nunknown = 1"),
            text.replace("[run]", "[run]\nlabel_fractoin = 0.1"),
            format!("{text}\n[run.train]\nbatch_size = 0"),
        ] {
            assert!(StressConfig::from_toml(&bad, path).is_err(), "{bad}");
        }
    }
}
