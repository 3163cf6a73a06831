//! The run file: one TOML describing a sim-to-real run (corpora, receivers, front end, label
//! fraction, model, steps, seeds, device). Paths are relative to the run file's folder. Unknown
//! keys and impossible values fail before any data is read or any model is built.
//!
//! ```toml
//! source = ["corpora/sim"]          # simulated corpora: SSL frames and all their labels
//! target = ["corpora/real"]         # real (or real-layout) corpora: SSL frames, few labels
//! receivers = ["VGH0", "VGH1", "VGH2"]  # optional; default: the target's receivers
//! label_fraction = 0.01             # share of the target's training snapshots with labels
//! seed = 7
//! receiver_identity = true          # features end with the receiver's one-hot code
//! stations = "distributed"          # or "centralized": one view of all receivers at once
//! condition = ["csi"]               # or ["csi", "physics"]: the [physics] tracker's estimate too
//!
//! [frontend]                        # skysense features flags
//! taps = 64
//! clutter = "centred"
//! window = 64
//! phase = "raw"
//!
//! [pretrain]                        # stage I
//! steps = 500
//! segments = 8
//! segment_len = 32
//!
//! [train]                           # stage II
//! source_steps = 500                # on the simulated corpora, all labels
//! target_steps = 500                # fine-tuning on the target's labels
//! batch_size = 256
//! checkpoint_every = 500            # resumable checkpoint every this many steps (0: only the end)
//! feature_noise = 0.0               # std of the noise added to the normalized features
//! receiver_dropout = 0.0            # centralized: chance that a receiver is left out of a row
//! target_mix = 0.0                  # share of each fine-tuning batch from the simulated labels
//! domain_token = false              # features end with 0 (simulated) or 1 (target)
//! validate_every = 0                # print the error on the held-out flights every this many steps
//! members = 1                       # models per learned method, from seeds model.seed + 0, 1, ..
//!
//! [eval]
//! steps = [1, 2]                    # inference steps; the first is the headline
//! hypotheses = 32                   # noise draws per test point for the uncertainty
//! calibration_flights = 2           # source flights held out of training to scale the uncertainty
//! fusion = "mean"                   # SkySense's: "mean", "median", { inverse_spread = .. }, { product = .. }
//!
//! methods = ["skysense", "discriminative", "ddpm", "fc-ae-gpr", "sslul", "classical", "physics", "physics-track", "physics-guided"]
//!
//! [physics]                         # the physics methods: the scene they believe, clutter window
//! scene = "../scenes/ilmenau-twin.toml"
//! clutter_window = 64
//! runs = "split"                    # the tracker's runs: "split" (test ends apart), "flights" (whole) or "anchored" (outward from the labels)
//!
//! [model]                           # skysense_learn::SkySenseConfig (backbone, sizes, device, ...)
//! backbone.kind = "mlp"
//!
//! [baselines]                       # DDPM schedule, autoencoder and GP settings
//! ddpm.timesteps = 1000
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use skysense_learn::SkySenseConfig;

use skysense_dsp::frontend::FrontEndConfig;
use skysense_learn::{Augmentation, BaselineConfig, Fusion, Method};

use super::condition::Condition;
use super::corpus::Stations;
use crate::localize::TrackedRuns;

/// What is wrong with a run file.
#[derive(Debug, thiserror::Error)]
pub enum RunConfigError {
    /// The file cannot be read.
    #[error("{path}: {source}")]
    Io {
        /// The run file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The TOML does not parse or has unknown keys.
    #[error("{path}: {message}")]
    Parse {
        /// The run file.
        path: PathBuf,
        /// The parser's message (line and key).
        message: String,
    },
    /// A value is out of its range.
    #[error("{path}: `{field}` = {value}: {expected}")]
    Value {
        /// The run file.
        path: PathBuf,
        /// The key.
        field: &'static str,
        /// The value given.
        value: String,
        /// What is allowed.
        expected: &'static str,
    },
    /// A corpus folder does not exist.
    #[error("{path}: corpus `{corpus}` ({resolved}) does not exist")]
    MissingCorpus {
        /// The run file.
        path: PathBuf,
        /// The corpus as written.
        corpus: String,
        /// The resolved folder.
        resolved: PathBuf,
    },
}

/// Stage I settings of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PretrainConfig {
    /// SSL optimizer steps (0 skips stage I: the encoder starts from random weights).
    pub steps: u64,
    /// Temporally contiguous segments per batch (from several flights and receivers).
    pub segments: usize,
    /// Frames per segment.
    pub segment_len: usize,
}

impl Default for PretrainConfig {
    fn default() -> Self {
        Self { steps: 500, segments: 8, segment_len: 32 }
    }
}

/// Stage II settings of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StageTwoConfig {
    /// Steps on the simulated corpora with all their labels (skipped with `--no-sim`).
    pub source_steps: u64,
    /// Fine-tuning steps on the target's labelled snapshots.
    pub target_steps: u64,
    /// Mini-batch size.
    pub batch_size: usize,
    /// Every this many steps of stage II (counted over both phases) the model is saved into
    /// `checkpoints/<method>-resume`, from which a killed `train` or `sim2real` re-run into the
    /// same run folder resumes; 0: only the final checkpoint.
    pub checkpoint_every: u64,
    /// Standard deviation of the Gaussian noise added to each normalized feature of a batch
    /// ([`Augmentation::feature_noise`]).
    pub feature_noise: f64,
    /// With `stations = "centralized"`, the chance that each receiver is removed from a batch
    /// row ([`Augmentation::receiver_dropout`]).
    pub receiver_dropout: f64,
    /// Share of each fine-tuning batch drawn from the simulated corpora's labels instead of the
    /// target's, in [0, 1) ([`skysense_learn::LabelledPool::mixed_with`]): the target's few
    /// labels are not learned by heart while the simulated ones keep what stage II's first
    /// phase taught. 0: the target's labels alone (the paper's fine-tuning).
    pub target_mix: f64,
    /// Whether every feature row ends with its corpus' domain code, 0 simulated and 1 target
    /// ([`skysense_learn::Frames::with_domain_code`]), so that a model trained on both can tell
    /// them apart.
    pub domain_token: bool,
    /// Every this many stage II steps the model's fused error on the held-out flights of
    /// `eval.calibration_flights` is printed (0: never), a training curve on flights no stage
    /// sees.
    pub validate_every: u64,
    /// Models trained per learned method, member k with its own stage I and stage II from the
    /// model seed `model.seed + k` (the batches are the same), used as one
    /// ([`skysense_learn::Ensemble`]): the estimate is the members' mean and SkySense's posterior
    /// the mixture of theirs. Member 0 is kept where one model is, member k >= 1 in
    /// `checkpoints/<method>.member-<k>` and `checkpoints/ssl.member-<k>.safetensors`. Every
    /// training of the run (the label curve's too) takes `members` times as long. 1: one model.
    pub members: usize,
}

impl Default for StageTwoConfig {
    fn default() -> Self {
        Self {
            source_steps: 500,
            target_steps: 500,
            batch_size: 256,
            checkpoint_every: 500,
            feature_noise: 0.0,
            receiver_dropout: 0.0,
            target_mix: 0.0,
            domain_token: false,
            validate_every: 0,
            members: 1,
        }
    }
}

impl StageTwoConfig {
    /// The augmentation of stage II's batches.
    pub fn augmentation(&self) -> Augmentation {
        Augmentation { feature_noise: self.feature_noise, receiver_dropout: self.receiver_dropout }
    }
}

/// Evaluation settings of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalConfig {
    /// Inference step counts S of SkySense to evaluate; the first is the headline result.
    pub steps: Vec<usize>,
    /// Sampling step counts of the DDPM (strided DDIM below T); the first is the headline.
    pub ddpm_steps: Vec<usize>,
    /// Noise draws per test point for the uncertainty (0: no calibration).
    pub hypotheses: usize,
    /// How SkySense combines the receivers in every view it reports (estimates and
    /// hypotheses). The paper's per-step mean by default: the product of the stations'
    /// posteriors (`{ product = { probes = 32 } }`) needs posteriors that are wide where the
    /// station is unsure, and those of the paper's objective are collapsed, so the product
    /// picks one station's point (measured in BENCHMARKS.md, "Receivers with identity").
    pub fusion: Fusion,
    /// Flights of the first source corpus held out of both stages (the last ones in its order)
    /// on which SkySense's hypotheses are scored after training: each view's covariances on the
    /// target are then multiplied by the variance ratio found there (mean squared Mahalanobis
    /// distance / 3), a post-hoc scale fitted without a test frame. 0: no scale (and nothing
    /// held out); without source corpora (`--no-sim`) there is none either.
    pub calibration_flights: usize,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            steps: vec![1, 2],
            ddpm_steps: vec![1000, 100, 10, 2, 1],
            hypotheses: 32,
            fusion: Fusion::Mean,
            calibration_flights: 0,
        }
    }
}

/// A whole run, as written in the run file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Simulated corpora (folders of the ISAC UAV layout).
    #[serde(default)]
    pub source: Vec<PathBuf>,
    /// Target corpora.
    pub target: Vec<PathBuf>,
    /// Receivers to use, in order; empty: the target's, in its order.
    #[serde(default)]
    pub receivers: Vec<String>,
    /// Share of the target's training snapshots that keep their labels, in (0, 1].
    #[serde(default = "default_label_fraction")]
    pub label_fraction: f64,
    /// Seed of label selection and batch sampling (the model has its own in `model.seed`).
    #[serde(default)]
    pub seed: u64,
    /// libtorch's intra-op threads on the CPU. 1 by default: the models are small, and on a
    /// 2-core machine more threads spin against each other (measured: a demo run took 66 s with
    /// 1 thread and 146 s with libtorch's default while other work shared the cores).
    #[serde(default = "default_torch_threads")]
    pub torch_threads: usize,
    /// Whether each receiver's features end with its one-hot identity code (its place in
    /// `receivers`), so that the learned methods, which share their weights over receivers,
    /// know which receiver's ellipsoid a tap means ([`skysense_learn::Frames::with_receiver_codes`]).
    #[serde(default = "default_receiver_identity")]
    pub receiver_identity: bool,
    /// Distributed or centralized learned methods. Centralized needs no identity codes (a
    /// block's place is its receiver) and ignores `receiver_identity`.
    #[serde(default)]
    pub stations: Stations,
    /// What the learned methods see of a snapshot: `["csi"]` (the default), or
    /// `["csi", "physics"]` to add the physics tracker's estimate (`[physics]`, its scene set)
    /// to every receiver's features ([`super::condition`]).
    #[serde(default = "default_condition")]
    pub condition: Vec<Condition>,
    /// Front-end settings.
    #[serde(default)]
    pub frontend: FrontEndConfig,
    /// Stage I.
    #[serde(default)]
    pub pretrain: PretrainConfig,
    /// Stage II.
    #[serde(default)]
    pub train: StageTwoConfig,
    /// Evaluation.
    #[serde(default)]
    pub eval: EvalConfig,
    /// Methods to train and compare, each on the same data (default: SkySense alone).
    #[serde(default = "default_methods")]
    pub methods: Vec<Method>,
    /// The learner (encoder, backbone, noise range, rates, device), shared by every method.
    #[serde(default)]
    pub model: SkySenseConfig,
    /// Settings of the baselines.
    #[serde(default)]
    pub baselines: BaselineConfig,
    /// Settings of the classical localizer (method `classical`).
    #[serde(default)]
    pub classical: super::classical::ClassicalRunConfig,
    /// Settings of the physics methods (`physics`, `physics-track`, `physics-guided`).
    #[serde(default)]
    pub physics: crate::localize::PhysicsConfig,
}

fn default_methods() -> Vec<Method> {
    vec![Method::Skysense]
}

fn default_condition() -> Vec<Condition> {
    vec![Condition::Csi]
}

fn default_torch_threads() -> usize {
    1
}

fn default_receiver_identity() -> bool {
    true
}

fn default_label_fraction() -> f64 {
    0.01
}

impl RunConfig {
    /// Reads and checks the run file; corpus paths come back resolved against its folder.
    pub fn from_file(path: &Path) -> Result<Self, RunConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| RunConfigError::Io { path: path.into(), source })?;
        Self::from_toml(&text, path)
    }

    /// Parses and checks run-file text; `path` names the file in errors and anchors relative paths.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, RunConfigError> {
        let mut config: RunConfig =
            toml::from_str(text).map_err(|e| RunConfigError::Parse { path: path.into(), message: e.to_string() })?;
        let base = path.parent().unwrap_or(Path::new("."));
        for corpus in config.source.iter_mut().chain(config.target.iter_mut()) {
            let joined = base.join(&*corpus);
            // Absolute, so that a resolved config written into a run folder reads back the same.
            let resolved = std::path::absolute(&joined).unwrap_or(joined);
            if !resolved.is_dir() {
                return Err(RunConfigError::MissingCorpus {
                    path: path.into(),
                    corpus: corpus.display().to_string(),
                    resolved,
                });
            }
            *corpus = resolved;
        }
        if let Some(scene) = config.physics.scene.as_mut() {
            let joined = base.join(&*scene);
            let resolved = std::path::absolute(&joined).unwrap_or(joined);
            if !resolved.is_file() {
                return Err(RunConfigError::Value {
                    path: path.into(),
                    field: "physics.scene",
                    value: scene.display().to_string(),
                    expected: "an existing scene file (relative to the run file's folder)",
                });
            }
            *scene = resolved;
        }
        config.validate(path)?;
        Ok(config)
    }

    /// Whether the learned methods see the physics tracker's estimate (`condition`).
    pub fn conditions_on_physics(&self) -> bool {
        self.condition.contains(&Condition::Physics)
    }

    /// Whether that estimate starts from the run's labels (`[physics] runs = "anchored"`), so
    /// that the learned methods' inputs depend on which snapshots are labelled.
    pub fn conditions_on_labels(&self) -> bool {
        self.conditions_on_physics() && self.physics.runs == TrackedRuns::Anchored
    }

    fn validate(&self, path: &Path) -> Result<(), RunConfigError> {
        let value =
            |field, value: String, expected| Err(RunConfigError::Value { path: path.into(), field, value, expected });
        if self.target.is_empty() {
            return value("target", "[]".into(), "at least one target corpus");
        }
        if !(self.label_fraction > 0.0 && self.label_fraction <= 1.0) {
            return value("label_fraction", self.label_fraction.to_string(), "must lie in (0, 1]");
        }
        if self.torch_threads == 0 {
            return value("torch_threads", "0".into(), "must be at least 1");
        }
        if self.frontend.taps == 0 {
            return value("frontend.taps", "0".into(), "must be at least 1");
        }
        if self.pretrain.steps > 0 && (self.pretrain.segments == 0 || self.pretrain.segment_len < 2) {
            return value(
                "pretrain.segment_len",
                self.pretrain.segment_len.to_string(),
                "segments >= 1 of at least 2 frames",
            );
        }
        if self.train.batch_size == 0 {
            return value("train.batch_size", "0".into(), "must be at least 1");
        }
        if self.train.members == 0 {
            return value("train.members", "0".into(), "must be at least 1");
        }
        if !(0.0..1.0).contains(&self.train.target_mix) {
            return value("train.target_mix", self.train.target_mix.to_string(), "must lie in [0, 1)");
        }
        if let Err(e) = self.train.augmentation().validate() {
            return Err(RunConfigError::Parse { path: path.into(), message: e.to_string() });
        }
        if let Some(s) = self.eval.ddpm_steps.iter().find(|s| **s > self.baselines.ddpm.timesteps) {
            return value("eval.ddpm_steps", s.to_string(), "at most baselines.ddpm.timesteps");
        }
        if self.methods.is_empty() {
            return value("methods", "[]".into(), "at least one method");
        }
        for (field, steps) in [("eval.steps", &self.eval.steps), ("eval.ddpm_steps", &self.eval.ddpm_steps)] {
            if steps.is_empty() || steps.contains(&0) {
                return value(field, format!("{steps:?}"), "a non-empty list of step counts >= 1");
            }
        }
        if !matches!(self.condition[..], [Condition::Csi] | [Condition::Csi, Condition::Physics]) {
            return value("condition", format!("{:?}", self.condition), "[\"csi\"] or [\"csi\", \"physics\"]");
        }
        let physics = self.methods.iter().any(|m| m.is_physics()) || self.conditions_on_physics();
        if physics && self.physics.scene.is_none() {
            return value(
                "physics.scene",
                "none".into(),
                "the scene file the physics methods (and the physics condition) believe",
            );
        }
        if self.methods.contains(&Method::PhysicsGuided) && !self.methods.contains(&Method::Skysense) {
            return value("methods", format!("{:?}", self.methods), "`skysense` beside `physics-guided` (its prior)");
        }
        if self.methods.contains(&Method::PhysicsGuided) && self.eval.hypotheses < 2 {
            return value(
                "eval.hypotheses",
                self.eval.hypotheses.to_string(),
                "at least 2 for `physics-guided`'s prior",
            );
        }
        if let Some((name, offset)) = self.physics.timing.offsets_s.iter().find(|(_, o)| !(o.abs() < 1e-6)) {
            return value(
                "physics.timing.offsets_s",
                format!("{name} = {offset}"),
                "finite delays under 1 microsecond (s)",
            );
        }
        if let Some((name, scale)) = self.physics.gains.scales.iter().find(|(_, s)| !(s.is_finite() && **s > 0.0)) {
            return value("physics.gains.scales", format!("{name} = {scale}"), "finite positive ratios");
        }
        if let Err(e) = self.model.validate() {
            return Err(RunConfigError::Parse { path: path.into(), message: format!("[model]: {e}") });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_run_files_parse() {
        let dir = tempfile::tempdir().unwrap();
        for corpus in ["corpora/sim", "corpora/target"] {
            std::fs::create_dir_all(dir.path().join(corpus)).unwrap();
        }
        // The demo's physics scene, where `skysense demo` extracts the shipped scenes.
        std::fs::create_dir_all(dir.path().join("scenes")).unwrap();
        std::fs::write(dir.path().join("scenes/ilmenau-twin.toml"), "").unwrap();
        for (name, text) in [
            ("demo.toml", include_str!("../../../configs/demo.toml")),
            ("benchmark.toml", include_str!("../../../configs/benchmark.toml")),
        ] {
            let config = RunConfig::from_toml(text, &dir.path().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(config.target, [std::path::absolute(dir.path().join("corpora/target")).unwrap()], "{name}");
            assert!(!config.methods.is_empty());
        }
    }
}
