//! What can stop a run, each kind with the file or folder it concerns.

use std::path::PathBuf;

use skysense_dsp::frontend::FrontEndError;
use skysense_learn::atomic::AtomicError;

use super::config::RunConfigError;
use super::corpus::CorpusError;
use crate::dataset::DatasetError;
use crate::eval::{MetricsError, PlotError, TableError};

/// What can stop a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The run file is bad.
    #[error(transparent)]
    Config(#[from] RunConfigError),
    /// A corpus is bad or does not fit the run.
    #[error(transparent)]
    Corpus(#[from] CorpusError),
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
    Metrics(#[from] MetricsError),
    /// The report table could not be built.
    #[error("report table: {0}")]
    Table(#[from] TableError),
    /// The run names more than one target corpus.
    #[error("{run}: one target corpus is supported, the run names {count}")]
    TargetCount {
        /// The run folder.
        run: PathBuf,
        /// Target corpora named.
        count: usize,
    },
    /// A target file could not be read by the classical method.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// A scenario of the target lacks one of the run's receivers.
    #[error("{corpus}: scenario {scenario} lacks receiver {receiver}")]
    MissingReceiver {
        /// The corpus folder.
        corpus: PathBuf,
        /// The scenario.
        scenario: String,
        /// The receiver.
        receiver: String,
    },
    /// `eval.calibration_flights` would leave the first source corpus no flight to train on.
    #[error("{corpus}: eval.calibration_flights = {asked} holds out every one of its {flights} flights; at most {} can be", flights.saturating_sub(1))]
    CalibrationFlights {
        /// The first source corpus.
        corpus: PathBuf,
        /// Flights asked for.
        asked: usize,
        /// Flights the corpus has.
        flights: usize,
    },
    /// The classical localizer does not fit the target's CFRs.
    #[error("{corpus}: classical localizer: {source}")]
    Classical {
        /// The corpus folder.
        corpus: PathBuf,
        /// What does not fit.
        source: FrontEndError,
    },
    /// A physics method without `[physics] scene`.
    #[error("the physics methods need the scene they believe: set [physics] scene = \"FILE.toml\" in the run file")]
    NoPhysicsScene,
    /// `physics-guided` ran without SkySense's fused posterior to take as its prior.
    #[error(
        "`physics-guided` needs SkySense's fused posterior (its hypotheses) as its prior, and the run evaluated none"
    )]
    NoPrior,
    /// `[physics.scene_fit]` asks for a fit, and the target has no labelled snapshot.
    #[error("[physics.scene_fit] fits building tops to the target's labelled snapshots, and it has none: raise label_fraction or empty scene_fit.buildings")]
    SceneFitWithoutLabels,
    /// `[physics.timing]` or `[physics.gains]` `calibrate` asks for the receivers' offsets or
    /// scales, and the target has no labelled snapshot.
    #[error("[physics.{setting}] calibrate fits each receiver's echoes to the target's labelled snapshots, and it has none: raise label_fraction or set calibrate = false")]
    CalibrationWithoutLabels {
        /// The table asking: `timing` or `gains`.
        setting: &'static str,
    },
    /// A label curve asked of a run whose physics condition starts its tracker from the run's
    /// labels (`[physics] runs = "anchored"`): every fraction would see the run's own labels.
    #[error("the label curve retrains at other label fractions, and the physics condition of this run was anchored at its own labels ([physics] runs = \"anchored\"): run the curve with runs = \"flights\", or one run per label_fraction")]
    AnchoredLabelCurve,
    /// `[physics.scene_fit]` names a building the scene lacks or whose top cannot move.
    #[error("[physics.scene_fit] buildings: the scene has no building `{building}` with a top to fit (a box or an extruded footprint)")]
    SceneFitBuilding {
        /// The name given.
        building: String,
    },
    /// The physics methods' scene file does not read.
    #[error("[physics] scene {scene}: {source}")]
    PhysicsScene {
        /// The scene file.
        scene: PathBuf,
        /// Why it does not read.
        source: Box<skysense_sim::SceneError>,
    },
    /// A receiver of the target is not in the physics methods' scene.
    #[error("[physics] scene {scene} has no receiver {receiver} (the target's receivers are matched by name)")]
    PhysicsReceiver {
        /// The scene file.
        scene: PathBuf,
        /// The receiver's name.
        receiver: String,
    },
    /// `[physics.timing] offsets_s` or `[physics.gains] scales` names a receiver the physics
    /// scene lacks.
    #[error("[physics.{setting}] names {receiver}, and scene {scene} has no such receiver")]
    UnknownReceiver {
        /// The setting naming it: `timing.offsets_s` or `gains.scales`.
        setting: &'static str,
        /// The scene file.
        scene: PathBuf,
        /// The receiver's name.
        receiver: String,
    },
    /// The physics localizer does not fit the target's CFRs.
    #[error("{corpus}: physics localizer: {source}")]
    Physics {
        /// The corpus folder.
        corpus: PathBuf,
        /// What does not fit.
        source: skysense_sim::DpeError,
    },
    /// The corpus changed since its features were computed.
    #[error(
        "{corpus}: the corpus changed since its features were computed ({found} snapshots, {expected} in the features)"
    )]
    CorpusChanged {
        /// The corpus folder.
        corpus: PathBuf,
        /// Snapshots in the corpus now.
        found: usize,
        /// Snapshots in the features.
        expected: usize,
    },
    /// A folder holds no run to gather into a table.
    #[error("{0}: no run folder with report/metrics.json below it")]
    NoRuns(PathBuf),
    /// A file or folder could not be read, created or removed.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A JSON file could not be parsed.
    #[error("{path}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's error.
        source: serde_json::Error,
    },
    /// The resolved run file could not be written as TOML.
    #[error("{path}: {source}")]
    Toml {
        /// The file.
        path: PathBuf,
        /// The serializer's error.
        source: toml::ser::Error,
    },
    /// A figure could not be drawn.
    #[error("{path}: {source}")]
    Plot {
        /// The figure's file.
        path: PathBuf,
        /// What went wrong.
        source: PlotError,
    },
    /// A file could not be written into place.
    #[error(transparent)]
    Atomic(#[from] AtomicError),
    /// libtorch's thread count differs from the one this process set.
    #[error(transparent)]
    Threads(#[from] skysense_learn::threads::ThreadsError),
}

impl RunError {
    /// An I/O error of `path`.
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> RunError {
        let path = path.into();
        move |source| RunError::Io { path, source }
    }

    /// A figure error of `path`.
    pub(crate) fn plot(path: impl Into<PathBuf>) -> impl FnOnce(PlotError) -> RunError {
        let path = path.into();
        move |source| RunError::Plot { path, source }
    }
}
