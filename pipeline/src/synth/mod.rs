//! `skysense synth`: synthetic corpora in the real dataset's layout.
//!
//! [`synthesize`] plans the whole corpus from the scene and the seed
//! ([`skysense_sim::flight::plan_corpus`]), keeps the flights of its [`Shard`], and writes per
//! flight and receiver `<scenario>_<RX>_channel.h5` and `<scenario>_<RX>_target.h5`
//! (`docs/isac-uav-format.md`; extras in [`writer`]), flight after flight, each flight's
//! snapshots in parallel chunks. `TargetParameters` hold the direct bistatic echo's delay and
//! Doppler.
//!
//! Resume: the manifest ([`manifest`]) is written before the first flight and rewritten after
//! each finished one. A rerun with the same settings keeps every flight the manifest lists
//! whose files still match their checksums and redoes the others; files are written under
//! temporary names and renamed when complete, and temporaries left by a killed run are
//! removed. A rerun with other settings into the same folder is refused, naming the setting.
//!
//! Determinism: flight i's seed derives from the corpus seed and i, every random stream and
//! every snapshot from that (see `skysense_sim::seeds`), so the CFR bytes are the same for any
//! `--threads` and any `--shard`; [`merge`] joins shard manifests into the one a single run
//! writes.

pub mod manifest;
mod merge;
mod shard;
pub mod writer;

use std::path::{Path, PathBuf};

use indicatif::ProgressBar;
use skysense_sim::flight::{plan_corpus, Flight, FlightLimits, PlannedFlight};
use skysense_sim::{FlightError, Realism, Scene, SceneError, Simulator};

pub use manifest::{CorpusSpec, FileEntry, FlightEntry, Manifest, SceneRef, Versions};
pub use merge::merge;
pub use shard::Shard;

use crate::dataset::{layout, DatasetError};
use skysense_learn::atomic::AtomicError;

/// Why synthesis or merging failed.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// The scene file is invalid.
    #[error(transparent)]
    Scene(Box<SceneError>),
    /// A flight is invalid or impossible.
    #[error(transparent)]
    Flight(Box<FlightError>),
    /// Writing a file of the layout failed.
    #[error(transparent)]
    Dataset(Box<DatasetError>),
    /// Atomic output failed.
    #[error(transparent)]
    Atomic(#[from] AtomicError),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A manifest is malformed.
    #[error("{path}: {problem}")]
    Manifest {
        /// The manifest file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// The output folder holds another corpus.
    #[error(
        "{path}: describes another corpus: `{field}` is {found} there, {expected} now (write it into another folder)"
    )]
    OtherCorpus {
        /// The manifest file found.
        path: PathBuf,
        /// The first differing setting.
        field: String,
        /// The value asked for now (JSON).
        expected: String,
        /// The value in the manifest (JSON).
        found: String,
    },
    /// A setting is out of range.
    #[error("`{field}` {problem}")]
    Setting {
        /// The setting (a field of [`SynthSettings`]).
        field: String,
        /// What is wrong.
        problem: String,
    },
    /// Shard manifests do not join into one corpus.
    #[error("merge: {0}")]
    Merge(String),
}

macro_rules! boxed_from {
    ($($variant:ident($error:ty)),*) => {$(
        impl From<$error> for SynthError {
            fn from(error: $error) -> Self {
                SynthError::$variant(Box::new(error))
            }
        }
    )*};
}

// Boxed, so that every `Result<_, SynthError>` stays small.
boxed_from!(Scene(SceneError), Flight(FlightError), Dataset(DatasetError));

/// What to synthesize; [`SynthSettings::new`] gives the defaults of `skysense synth`.
#[derive(Debug, Clone)]
pub struct SynthSettings {
    /// Scene file.
    pub scene: PathBuf,
    /// Number of flights of the whole corpus.
    pub flights: usize,
    /// Corpus seed.
    pub seed: u64,
    /// Output folder.
    pub out: PathBuf,
    /// Realism knobs.
    pub realism: Realism,
    /// UAV acceleration and jerk limits.
    pub limits: FlightLimits,
    /// Keep every n-th snapshot (>= 1).
    pub decimate: usize,
    /// Cap on kept snapshots per flight.
    pub max_snapshots: Option<usize>,
    /// Worker threads (rayon); `None` uses rayon's default.
    pub threads: Option<usize>,
    /// Which part of the corpus to write.
    pub shard: Shard,
}

impl SynthSettings {
    /// 24 flights, seed 7, measured-like realism, default limits, every snapshot, no cap, all
    /// threads, the whole corpus.
    pub fn new(scene: impl Into<PathBuf>, out: impl Into<PathBuf>) -> SynthSettings {
        SynthSettings {
            scene: scene.into(),
            flights: 24,
            seed: 7,
            out: out.into(),
            realism: Realism::measured_like(),
            limits: FlightLimits::default(),
            decimate: 1,
            max_snapshots: None,
            threads: None,
            shard: Shard::default(),
        }
    }
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthSummary {
    /// The manifest written.
    pub manifest: PathBuf,
    /// Flights of this shard.
    pub flights: usize,
    /// Flights kept from an earlier run.
    pub resumed: usize,
    /// Kept snapshots written in this run (per receiver).
    pub snapshots_written: u64,
    /// Receivers per flight.
    pub receivers: usize,
}

fn setting(field: &str, problem: &str) -> SynthError {
    SynthError::Setting { field: field.into(), problem: problem.into() }
}

/// The corpus's definition, its planned flights (all shards) and the simulator.
fn prepare(settings: &SynthSettings) -> Result<(CorpusSpec, Vec<PlannedFlight>, Simulator), SynthError> {
    if settings.decimate == 0 {
        return Err(setting("decimate", "must be at least 1"));
    }
    if settings.max_snapshots == Some(0) {
        return Err(setting("max_snapshots", "must be at least 1"));
    }
    if settings.flights == 0 {
        return Err(setting("flights", "must be at least 1"));
    }
    let scene = Scene::from_file(&settings.scene)?;
    let (sha256, _) = manifest::file_digest(&settings.scene)?;
    let planned = plan_corpus(&scene, settings.flights, settings.seed, &settings.limits)?;
    let spec = CorpusSpec {
        scene: SceneRef { name: scene.name.clone(), file: settings.scene.display().to_string(), sha256 },
        seed: settings.seed,
        flights: settings.flights,
        realism: settings.realism.clone(),
        limits: settings.limits,
        decimate: settings.decimate,
        max_snapshots: settings.max_snapshots,
        snapshot_interval_s: scene.radio.snapshot_interval_s,
    };
    Ok((spec, planned, Simulator::new(&scene)))
}

/// Kept snapshots of `planned` under `spec`'s sampling.
fn kept_snapshots(planned: &PlannedFlight, sim: &Simulator, spec: &CorpusSpec) -> Result<usize, SynthError> {
    let flight = Flight::new(planned, sim.scene(), &spec.limits)?;
    Ok(spec.sampling().count(flight.duration_s()))
}

/// The finished flights of an earlier run in `path` that still match their files, or none.
/// Fails when the manifest describes another corpus or shard.
fn resumable(path: &Path, spec: &CorpusSpec, shard: Shard, dir: &Path) -> Result<Vec<FlightEntry>, SynthError> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let old = Manifest::read(path)?;
    let mismatch = |field: &str, expected: String, found: String| SynthError::OtherCorpus {
        path: path.to_path_buf(),
        field: field.into(),
        expected,
        found,
    };
    if let Some((field, expected, found)) = manifest::first_difference(spec, &old.corpus) {
        return Err(mismatch(&field, expected, found));
    }
    if old.shard != shard {
        return Err(mismatch("shard", shard.to_string(), old.shard.to_string()));
    }
    Ok(old.flights.into_iter().filter(|f| f.files.iter().all(|file| file.matches_in(dir))).collect())
}

/// Writes (or resumes) the corpus of `settings`; `progress` counts kept snapshots of this run
/// (its length is set here).
pub fn synthesize(settings: &SynthSettings, progress: &ProgressBar) -> Result<SynthSummary, SynthError> {
    match settings.threads {
        Some(0) => Err(setting("threads", "must be at least 1")),
        Some(threads) => rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| setting("threads", &e.to_string()))?
            .install(|| run(settings, progress)),
        None => run(settings, progress),
    }
}

fn run(settings: &SynthSettings, progress: &ProgressBar) -> Result<SynthSummary, SynthError> {
    let (spec, planned, sim) = prepare(settings)?;
    let dir = &settings.out;
    std::fs::create_dir_all(dir).map_err(|source| SynthError::Io { path: dir.clone(), source })?;
    let manifest_path = dir.join(settings.shard.manifest_name());
    let mine: Vec<&PlannedFlight> = planned.iter().filter(|f| settings.shard.owns(f.index)).collect();
    let kept = resumable(&manifest_path, &spec, settings.shard, dir)?;
    let mut manifest = Manifest {
        format: manifest::FORMAT.into(),
        corpus: spec.clone(),
        versions: Versions::current(),
        shard: settings.shard,
        flights: kept,
    };
    manifest.write(&manifest_path)?;
    let resumed = manifest.flights.len();
    let todo: Vec<&PlannedFlight> =
        mine.iter().copied().filter(|f| !manifest.flights.iter().any(|e| e.index == f.index)).collect();
    let names: Vec<String> = todo
        .iter()
        .flat_map(|f| {
            sim.receivers().iter().flat_map(move |r| {
                [layout::FileKind::Channel, layout::FileKind::Target].map(|k| layout::file_name(&f.name, &r.name, k))
            })
        })
        .collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    skysense_learn::atomic::remove_leftovers(dir, &names)?;
    let total: usize = todo.iter().map(|f| kept_snapshots(f, &sim, &spec)).sum::<Result<usize, _>>()?;
    progress.set_length(total as u64);
    // Flight k's files are checksummed (and it enters the manifest) while flight k + 1 is
    // simulated and written.
    let mut written: Option<writer::WrittenFlight> = None;
    for flight in todo.into_iter().map(Some).chain([None]) {
        let (entry, next) = rayon::join(
            || written.take().map(writer::WrittenFlight::digest).transpose(),
            || {
                flight
                    .map(|f| {
                        progress.set_message(f.name.clone());
                        writer::write_flight(&sim, &spec, f, dir, progress)
                    })
                    .transpose()
            },
        );
        if let Some(entry) = entry? {
            manifest.flights.push(entry);
            manifest.flights.sort_by_key(|f| f.index);
            manifest.write(&manifest_path)?;
        }
        written = next?;
    }
    progress.finish_with_message("done");
    Ok(SynthSummary {
        manifest: manifest_path,
        flights: mine.len(),
        resumed,
        snapshots_written: total as u64,
        receivers: sim.receivers().len(),
    })
}
