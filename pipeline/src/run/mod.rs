//! Sim-to-real runs (paper section IV): stage I on unlabelled training frames of the simulated
//! and target corpora, stage II on the simulated corpora with all labels, fine-tuning on the
//! target with only `label_fraction` of its training snapshots labelled, and evaluation on the
//! target's test split (first and last 10% of each flight), which no stage ever sees.
//!
//! A run folder holds `run.toml` (the resolved config), `versions.json`, `labels.json`,
//! `features/` (one features file per corpus, and with the physics condition the tracker's
//! estimates beside it, `<kind>-<i>.physics.json`), `checkpoints/` (stage I and one folder per
//! method, plus `<method>-resume` while a method's stage II is unfinished; with `[train] members`
//! above 1, also each further member's `ssl.member-<k>.safetensors` and `<method>.member-<k>`),
//! `scene_fit.json` where `[physics.scene_fit]` fits building tops to the target's labels
//! (`scene_fit`), and what evaluation writes (`report/`).
//!
//! [`Run`] is the one public face: open a run folder (which computes the features), pretrain,
//! train, evaluate, time, sweep the label fraction, and estimate over receiver subsets; the
//! submodules are private.
//!
//! ```no_run
//! use skysense_pipeline::run::{Run, RunConfig};
//! let config = RunConfig::from_file("run.toml".as_ref())?;
//! let mut run = Run::open(config, "out/run".as_ref(), true)?;
//! run.pretrain()?;
//! run.train()?;
//! println!("{}", run.evaluate()?.summary);
//! # Ok::<(), skysense_pipeline::run::RunError>(())
//! ```

mod classical;
mod condition;
mod config;
mod corpus;
mod error;
mod evaluate;
mod labels;
mod physics;
mod plots;
mod predict;
mod report;
mod resume;
mod scene_fit;
mod stages;
mod table;

use std::path::{Path, PathBuf};

use crate::localize::{PhysicsConfig, TimingConfig};
use skysense_learn::{Ensemble, Fusion, Method, SkySenseConfig, SslModel, Trained};

pub use classical::ClassicalRunConfig;
pub use condition::Condition;
pub use config::{EvalConfig, PretrainConfig, RunConfig, RunConfigError, StageTwoConfig};
pub use corpus::{Corpus, CorpusError, Stations};
pub use error::RunError;
pub use evaluate::Estimates;
pub use report::Evaluation;

/// Writes `text` to `path` atomically (replacing an earlier run's file of the same name).
fn write_text(path: &Path, text: &str) -> Result<(), RunError> {
    Ok(skysense_learn::atomic::write_bytes(path, text.as_bytes())?)
}

/// The file of run folder `out` that keeps the physics tracker's estimates of its `kind`
/// (`"source"` or `"target"`) corpus number `i` (`condition = ["csi", "physics"]`).
pub fn tracked_estimates_file(out: &Path, kind: &str, i: usize) -> PathBuf {
    out.join("features").join(format!("{kind}-{i}.physics.json"))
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
    /// Snapshots of the first source corpus held out of training to fit the uncertainty's
    /// scale (`eval.calibration_flights`; indices, ascending; empty: none).
    pub calibration: Vec<usize>,
    /// The physics settings of the target: the run's `[physics]` with the building tops its
    /// scene fit found (`scene_fit`; the run's own where it asks for none).
    pub target_physics: PhysicsConfig,
}

impl RunData {
    /// Computes features for every corpus into `out/features`, checks that they share receivers
    /// and feature length, and draws the target's labels.
    fn load(config: &RunConfig, out: &Path, use_sources: bool) -> Result<Self, RunError> {
        let features_dir = out.join("features");
        let file = |kind: &str, i: usize| features_dir.join(format!("{kind}-{i}.h5"));
        if config.target.len() != 1 {
            return Err(RunError::TargetCount { run: out.into(), count: config.target.len() });
        }
        eprintln!("[run] front end over the target corpus {}", config.target[0].display());
        let (identity, stations) = (config.receiver_identity, config.stations);
        let mut target = Corpus::load(
            &config.target[0],
            &file("target", 0),
            &config.frontend,
            &config.receivers,
            identity,
            stations,
        )?;
        let labels =
            labels::select_labels(&target.frames.flights, &target.frames.train, config.label_fraction, config.seed);
        let (timed, _) = scene_fit::fit_clock_offsets(&config.physics, &target, &labels)?;
        let (calibrated, _) = scene_fit::fit_gain_scales(&timed, &target, &labels)?;
        let (target_physics, tops) = scene_fit::fit_tops(&calibrated, &target, &labels)?;
        if !tops.is_empty() {
            let text = serde_json::to_vec_pretty(&tops).expect("plain numbers and strings");
            skysense_learn::atomic::write_bytes(&out.join("scene_fit.json"), &text)?;
        }
        let physics = config.conditions_on_physics();
        if physics {
            let cache = tracked_estimates_file(out, "target", 0);
            target = condition::with_physics_condition(&target_physics, target, &labels, &cache)?;
        }
        // The sources are the simulator's own scene: their tracker believes the survey, and the
        // target's receiver offsets and scales (its cables, or what its labels found) are not
        // theirs.
        let timing = TimingConfig { offsets_s: Default::default(), calibrate: false, ..config.physics.timing.clone() };
        let source_physics = PhysicsConfig {
            scene_fit: Default::default(),
            timing,
            gains: Default::default(),
            ..config.physics.clone()
        };
        let mut sources = Vec::new();
        if use_sources {
            for (i, dir) in config.source.iter().enumerate() {
                eprintln!("[run] front end over the source corpus {}", dir.display());
                let mut source =
                    Corpus::load(dir, &file("source", i), &config.frontend, &target.receivers, identity, stations)?;
                // A source corpus is never evaluated, so it has no test split: every snapshot
                // serves stage I and stage II (its labels are all kept).
                source.frames.train.fill(true);
                if physics {
                    // Anchored runs start from as many labels as the target has: drawn as the
                    // target's are, so that the condition is alike in both.
                    let frames = &source.frames;
                    let anchors =
                        labels::select_labels(&frames.flights, &frames.train, config.label_fraction, config.seed);
                    let cache = tracked_estimates_file(out, "source", i);
                    source = condition::with_physics_condition(&source_physics, source, &anchors, &cache)?;
                }
                sources.push(source);
            }
        }
        if config.train.domain_token {
            target = target.with_domain_code(1.0);
            sources = sources.into_iter().map(|s| s.with_domain_code(0.0)).collect();
        }
        let calibration = match sources.first_mut() {
            Some(source) if config.eval.calibration_flights > 0 => {
                hold_out_flights(source, config.eval.calibration_flights)?
            }
            _ => Vec::new(),
        };
        let all: Vec<&Corpus> = sources.iter().chain(std::iter::once(&target)).collect();
        corpus::check_compatible(&all)?;
        Ok(Self { sources, target, labels, calibration, target_physics })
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
fn checkpoint_path(out: &Path, name: &str) -> PathBuf {
    out.join("checkpoints").join(name)
}

/// The checkpoint folder of member `k` of `method` (`train.members`): `checkpoints/<method>`
/// for member 0, `checkpoints/<method>.member-<k>` for the others.
fn member_checkpoint(out: &Path, method: Method, k: usize) -> PathBuf {
    match k {
        0 => checkpoint_path(out, method.name()),
        k => checkpoint_path(out, &format!("{}.member-{k}", method.name())),
    }
}

/// The stage I weights of member `k`: `checkpoints/ssl.safetensors` for member 0,
/// `checkpoints/ssl.member-<k>.safetensors` for the others.
fn member_ssl(out: &Path, k: usize) -> PathBuf {
    match k {
        0 => checkpoint_path(out, "ssl.safetensors"),
        k => checkpoint_path(out, &format!("ssl.member-{k}.safetensors")),
    }
}

/// The learner's config of member `k`: `cfg` with the model seed `cfg.seed + k`.
fn member_config(cfg: &SkySenseConfig, k: usize) -> SkySenseConfig {
    SkySenseConfig { seed: cfg.seed.wrapping_add(k as u64), ..cfg.clone() }
}

/// A sim-to-real run in its folder: its config, its loaded data, and the models it has trained
/// or loaded so far.
#[derive(Debug)]
pub struct Run {
    config: RunConfig,
    out: PathBuf,
    data: RunData,
    /// Stage I of each member (empty: none yet, or no pre-training).
    ssl: Vec<SslModel>,
    models: Vec<Ensemble>,
}

impl Run {
    /// Opens the run of `config` in the folder `out` (created; earlier outputs of the same names
    /// are replaced): sets libtorch's thread count, writes the resolved config (`run.toml`) and
    /// `versions.json`, computes the features of every corpus into `out/features` and draws the
    /// target's labels. `use_sources = false` leaves the simulated corpora out (`--no-sim`).
    pub fn open(config: RunConfig, out: &Path, use_sources: bool) -> Result<Self, RunError> {
        skysense_learn::threads::set_torch_threads(config.torch_threads)?;
        write_run_header(&config, out, use_sources)?;
        let data = RunData::load(&config, out, use_sources)?;
        eprintln!(
            "[run] target: {} snapshots, {} receivers ({}), {} labelled; {} source corpora",
            data.target.snapshots(),
            data.target.receivers.len(),
            data.target.receivers.join(", "),
            data.labels.len(),
            data.sources.len()
        );
        Ok(Self { config, out: out.into(), data, ssl: Vec::new(), models: Vec::new() })
    }

    /// The run's config.
    pub fn config(&self) -> &RunConfig {
        &self.config
    }

    /// The run's data.
    pub fn data(&self) -> &RunData {
        &self.data
    }

    /// Stage I on the unlabelled training frames of every corpus, once per member of
    /// `train.members` from its model seed; the SSL checkpoints go to [`member_ssl`] (nothing
    /// happens when the run asks for no pre-training).
    pub fn pretrain(&mut self) -> Result<(), RunError> {
        let data = &self.data;
        let cfg = stages::model_config(
            &self.config,
            data.target.feature_len(),
            !data.sources.is_empty(),
            self.config.pretrain.steps > 0,
        );
        let corpora: Vec<&Corpus> = data.sources.iter().chain(std::iter::once(&data.target)).collect();
        let dir = self.out.join("checkpoints");
        std::fs::create_dir_all(&dir).map_err(RunError::io(dir))?;
        self.ssl.clear();
        for k in 0..self.config.train.members {
            let path = member_ssl(&self.out, k);
            if let Some(ssl) = stages::pretrain(&self.config, &member_config(&cfg, k), corpora.clone(), &path)? {
                self.ssl.push(ssl);
            }
        }
        Ok(())
    }

    /// Stage II of every learned method of the run, after stage I (this run's, or the folder's
    /// SSL checkpoints if there are some); writes the members' checkpoints and `labels.json`.
    pub fn train(&mut self) -> Result<(), RunError> {
        self.models = train_methods(&self.config, &self.data, &self.ssl, &self.out)?;
        Ok(())
    }

    /// Loads the folder's checkpoints of every learned method of the run (each of its
    /// `train.members`).
    pub fn load_trained(&mut self) -> Result<(), RunError> {
        let (out, device) = (&self.out, self.config.model.device);
        self.models = self
            .config
            .methods
            .iter()
            .filter(|m| m.is_learned())
            .map(|&m| {
                let members = (0..self.config.train.members)
                    .map(|k| Ok(Trained::load(m, &member_checkpoint(out, m, k), device)?))
                    .collect::<Result<_, RunError>>()?;
                Ok(Ensemble::new(members)?)
            })
            .collect::<Result<_, RunError>>()?;
        Ok(())
    }

    /// Evaluates every trained method (and the classical one, if the run has it) on the target's
    /// test split and writes the report into `report/`.
    pub fn evaluate(&mut self) -> Result<Evaluation, RunError> {
        evaluate_methods(&self.config, &self.data, &mut self.models, &self.out)
    }

    /// Times inference per sample of every trained method (batch 1 and 1,024, every step count,
    /// alone and fused) into `report/latency.json`; returns a Markdown table.
    pub fn latency(&mut self) -> Result<String, RunError> {
        report::write_latency(&self.config, &self.data, &mut self.models, &self.out)
    }

    /// Trains and evaluates the run's first method again at each label fraction of `fractions`
    /// (other than the run's own, whose headline error `evaluated` gives) into `labels-<fraction>/`,
    /// sharing this run's stage I; writes `report/label_curve.json` and `report/label_curve.png`.
    pub fn label_curve(&mut self, fractions: &[f64], evaluated: &Evaluation) -> Result<(), RunError> {
        let config = &self.config;
        if config.conditions_on_labels() {
            return Err(RunError::AnchoredLabelCurve);
        }
        let mut points = vec![(config.label_fraction, evaluated.headline_mean_cm())];
        let own_labels = std::mem::take(&mut self.data.labels);
        for &fraction in fractions.iter().filter(|f| **f != config.label_fraction) {
            let sub = self.out.join(format!("labels-{fraction}"));
            let swept = RunConfig { label_fraction: fraction, methods: vec![config.methods[0]], ..config.clone() };
            let target = &self.data.target.frames;
            self.data.labels = labels::select_labels(&target.flights, &target.train, fraction, config.seed);
            eprintln!("[run] label curve: {fraction} ({} labels) into {}", self.data.labels.len(), sub.display());
            let mut models = train_methods(&swept, &self.data, &self.ssl, &sub)?;
            points.push((fraction, evaluate_methods(&swept, &self.data, &mut models, &sub)?.headline_mean_cm()));
        }
        self.data.labels = own_labels;
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        report::write_label_curve(&self.out, config.methods[0].name(), &points)
    }

    /// Every method's fused estimates (m) at the target snapshots `snapshots` (ascending) with
    /// the receivers `taking_part` (indices into the target's receivers), the classical one
    /// believing the receivers at `rx_positions` (m): see [`Estimates`].
    pub fn estimates(
        &mut self,
        fusions: &[Fusion],
        snapshots: &[usize],
        taking_part: &[usize],
        rx_positions: &[[f64; 3]],
    ) -> Result<Estimates, RunError> {
        evaluate::estimates(&self.config, &self.data, &mut self.models, fusions, snapshots, taking_part, rx_positions)
    }

    /// The ambiguity score (m) of every receiver at the target snapshots `snapshots` against
    /// every frame of the first source corpus, over the amplitude part of the features with `k`
    /// neighbours ([`skysense_learn::neighbours`]); one list per receiver.
    pub fn ambiguity(&self, snapshots: &[usize], k: usize) -> Vec<Vec<f64>> {
        let (target, source) = (&self.data.target, &self.data.sources[0]);
        let amplitudes = self.config.frontend.amplitude_len(target.frames.front_end_len());
        (0..target.receivers.len())
            .map(|m| {
                skysense_learn::neighbours::ambiguity_scores(
                    &target.frames,
                    snapshots,
                    &source.frames,
                    m,
                    amplitudes,
                    k,
                )
            })
            .collect()
    }

    /// Reads the headline results of every `PARENT/<run>/report/metrics.json` (runs in name
    /// order) and writes the paper's table, `PARENT/table.md` and `PARENT/table.json`; returns
    /// the Markdown.
    pub fn merge_tables(parent: &Path) -> Result<String, RunError> {
        table::merge_tables(parent)
    }
}

/// Takes the last `count` flights of `source` (in its order) out of training and returns their
/// snapshots; at least one flight must stay for training.
fn hold_out_flights(source: &mut Corpus, count: usize) -> Result<Vec<usize>, RunError> {
    let mut flights = source.frames.flights.clone();
    flights.dedup();
    if count >= flights.len() {
        return Err(RunError::CalibrationFlights { corpus: source.dir.clone(), asked: count, flights: flights.len() });
    }
    let held = &flights[flights.len() - count..];
    let indices: Vec<usize> = (0..source.snapshots()).filter(|&i| held.contains(&source.frames.flights[i])).collect();
    for &i in &indices {
        source.frames.train[i] = false;
    }
    Ok(indices)
}

/// Writes the resolved config and the versions into the run folder.
fn write_run_header(config: &RunConfig, out: &Path, use_sources: bool) -> Result<(), RunError> {
    std::fs::create_dir_all(out).map_err(RunError::io(out))?;
    let mut resolved = config.clone();
    if !use_sources {
        resolved.source.clear();
    }
    let path = out.join("run.toml");
    let text = toml::to_string(&resolved).map_err(|source| RunError::Toml { path: path.clone(), source })?;
    write_text(&path, &text)?;
    let versions = serde_json::json!({
        "skysense": env!("CARGO_PKG_VERSION"),
        "torch_threads": skysense_learn::threads::torch_threads(),
        "seed": config.seed,
        "model_seed": config.model.seed,
        "sim_pretraining": use_sources,
    });
    write_text(&out.join("versions.json"), &serde_json::to_string_pretty(&versions).expect("versions serialize"))
}

/// Stage II of every method of `config` on `data`, each of its `train.members` from its own
/// model seed and stage I; uses `ssl` (one per member, or where empty the folder's SSL
/// checkpoints, if there are some) and writes the members' checkpoints ([`member_checkpoint`])
/// and `labels.json` into `out`.
fn train_methods(config: &RunConfig, data: &RunData, ssl: &[SslModel], out: &Path) -> Result<Vec<Ensemble>, RunError> {
    let n = config.train.members;
    let with_ssl = !ssl.is_empty() || member_ssl(out, 0).exists();
    let cfg = stages::model_config(config, data.target.feature_len(), !data.sources.is_empty(), with_ssl);
    let loaded: Vec<SslModel> = if ssl.is_empty() && with_ssl {
        (0..n).map(|k| SslModel::load(&member_ssl(out, k), &member_config(&cfg, k))).collect::<Result<_, _>>()?
    } else {
        Vec::new()
    };
    let ssl = if ssl.is_empty() { &loaded } else { ssl };
    let labels =
        serde_json::json!({ "fraction": config.label_fraction, "count": data.labels.len(), "indices": data.labels });
    write_text(&out.join("labels.json"), &labels.to_string())?;
    config
        .methods
        .iter()
        .filter(|m| m.is_learned())
        .map(|&m| {
            let members = (0..n)
                .map(|k| {
                    let member = member_config(&cfg, k);
                    if n > 1 {
                        eprintln!("[run] {}: member {} of {n} (model seed {})", m.name(), k + 1, member.seed);
                    }
                    let dir = member_checkpoint(out, m, k);
                    let (sources, target, ssl) = (&data.sources, &data.target, ssl.get(k));
                    stages::train(m, config, &member, ssl, sources, target, &data.labels, &data.calibration, &dir)
                })
                .collect::<Result<_, RunError>>()?;
            Ok(Ensemble::new(members)?)
        })
        .collect()
}

/// Evaluates every trained method of `models` (and the classical and physics ones, if `config`
/// has them) and
/// writes the report into `out/report`.
fn evaluate_methods(
    config: &RunConfig,
    data: &RunData,
    models: &mut [Ensemble],
    out: &Path,
) -> Result<Evaluation, RunError> {
    let mut evaluated = Vec::new();
    for trained in models.iter_mut() {
        evaluated.extend(evaluate::evaluate_method(config, data, trained)?);
    }
    if config.methods.contains(&Method::Classical) {
        evaluated.push(evaluate::evaluate_classical(config, data)?);
    }
    let physics = evaluate::evaluate_physics(config, data, &evaluated)?;
    evaluated.extend(physics);
    report::write_report(config, data, &evaluated, out)
}
