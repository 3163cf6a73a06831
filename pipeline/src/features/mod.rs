//! The features file: the front end applied to a whole corpus directory, written as one HDF5 file
//! whose layout is a contract for users' own scripts:
//!
//! | dataset | type, shape | content |
//! | --- | --- | --- |
//! | `Features/Data` | float32 (M, N, d) | features per receiver and snapshot, not normalized |
//! | `Features/Receivers` | strings (M,) | receiver names, in the order of axis 0 |
//! | `Positions/Data` | float64 (N, 3) | UAV position, metres |
//! | `Flights/Data` | int32 (N,) | flight index into `Flights/Names` |
//! | `Flights/Names` | strings (F,) | scenario names |
//! | `Time/Data` | float64 (N,) | seconds since the flight's start |
//! | `Split/Train` | uint8 (N,) | 1 for the middle 80% of each flight, 0 for its first and last 10% |
//! | `Normalization/Mean`, `Normalization/Std` | float32 (M, d) | statistics of the training snapshots only; a constant feature's std is stored as 1 |
//! | `Physics/*` | (see [`physics`]) | optional: the physics localizer's fixes, track, delays and Doppler |
//!
//! The front-end settings are attributes of `Features` (`taps`, `align`, `clutter`, `window`, `phase`,
//! `subcarriers`, `tx_ports`, `rx_ports`, `order`). Snapshots of all flights are concatenated in
//! flight order; the feature order is that of [`skysense_dsp::frontend`].
//!
//! # Memory
//! The CFRs are streamed: [`write_features`] reads, filters and transforms `CHUNK_SNAPSHOTS` =
//! C = 2,048 snapshots of one receiver at a time, so its peak resident memory is bounded by
//! `base + 3 C P K 8 B + 256 B x N` (P = tx x rx ports, K subcarriers, N snapshots; base: the
//! process with its libraries, about 125 MB with libtorch), whatever the corpus size: for the
//! real layout (K = 1,280, P = 1) the chunk term is 63 MB. [`Features::read`] (used by the run
//! commands, e.g. `eval`) reads the features whole, M N d 4 B, and a run holds about six times
//! that (see BENCHMARKS.md, "Memory"; checked by `tests/tests/memory.rs`).

mod physics;

use skysense_dsp::Named;
use std::path::{Path, PathBuf};

use hdf5::types::VarLenUnicode;
use indicatif::{ProgressBar, ProgressStyle};
use ndarray::{s, Array2, ArrayView2};

use crate::dataset::{self, open_hdf5, write_text_attr, DatasetError, InFile};
use crate::localize::{MissingReceiver, PhysicsConfig};
use crate::split;

pub use physics::{PhysicsFeatures, PHYSICS_PATHS};
use skysense_dsp::frontend::{FrontEnd, FrontEndConfig, FrontEndError};
use skysense_learn::atomic::AtomicPath;

/// Snapshots read and processed at a time: bounds memory to a few tens of MB per receiver.
const CHUNK_SNAPSHOTS: usize = 2048;

/// What can go wrong making or reading a features file.
#[derive(Debug, thiserror::Error)]
pub enum FeaturesError {
    /// A corpus file is bad.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// The front-end settings do not fit the CFRs.
    #[error("front end: {0}")]
    FrontEnd(#[from] FrontEndError),
    /// Physics was asked for without a scene model.
    #[error("the physics measurements need the scene the localizer believes (--physics-scene FILE.toml)")]
    NoPhysicsScene,
    /// The physics scene file does not read.
    #[error("physics scene {scene}: {source}")]
    PhysicsScene {
        /// The scene file.
        scene: PathBuf,
        /// Why it does not read.
        source: Box<skysense_sim::SceneError>,
    },
    /// A corpus receiver is not in the physics scene.
    #[error("physics scene {scene}: {source} (the corpus' receivers are matched by name)")]
    PhysicsReceiver {
        /// The scene file.
        scene: PathBuf,
        /// The receiver.
        source: MissingReceiver,
    },
    /// The physics localizer does not fit the corpus' CFRs.
    #[error("physics scene {scene}: the localizer: {source}")]
    Physics {
        /// The scene file.
        scene: PathBuf,
        /// What does not fit.
        source: skysense_sim::DpeError,
    },
    /// The corpus is not one consistent set of receivers and CFR shapes.
    #[error("{path}: {problem}")]
    Inconsistent {
        /// The scenario, file or directory concerned.
        path: PathBuf,
        /// What disagrees.
        problem: String,
    },
}

/// What a finished features file holds.
#[derive(Debug, Clone, PartialEq)]
pub struct FeaturesSummary {
    /// The written file.
    pub path: PathBuf,
    /// Receiver names (axis 0 of `Features/Data`).
    pub receivers: Vec<String>,
    /// Flights (scenarios), in order.
    pub flights: Vec<String>,
    /// Total snapshots N.
    pub snapshots: usize,
    /// Feature length d.
    pub feature_len: usize,
}

/// Running sums of the training rows' features, per receiver, for mean and std.
struct Moments {
    count: Vec<u64>,
    sum: Vec<f64>,
    sum_sq: Vec<f64>,
    d: usize,
}

impl Moments {
    fn new(receivers: usize, d: usize) -> Self {
        Self { count: vec![0; receivers], sum: vec![0.0; receivers * d], sum_sq: vec![0.0; receivers * d], d }
    }

    fn add(&mut self, receiver: usize, rows: &[f32]) {
        let d = self.d;
        let (sum, sum_sq) =
            (&mut self.sum[receiver * d..(receiver + 1) * d], &mut self.sum_sq[receiver * d..(receiver + 1) * d]);
        for row in rows.chunks_exact(d) {
            for ((s, q), &x) in sum.iter_mut().zip(sum_sq.iter_mut()).zip(row) {
                *s += x as f64;
                *q += (x as f64) * (x as f64);
            }
        }
        self.count[receiver] += (rows.len() / d) as u64;
    }

    /// (mean, std) as (M, d) float32.
    fn finish(&self) -> (Vec<f32>, Vec<f32>) {
        let mut mean = vec![0f32; self.sum.len()];
        let mut std = vec![1f32; self.sum.len()];
        for (i, (s, q)) in self.sum.iter().zip(&self.sum_sq).enumerate() {
            let n = self.count[i / self.d].max(1) as f64;
            let m = s / n;
            let sd = (q / n - m * m).max(0.0).sqrt();
            mean[i] = m as f32;
            if sd > 1e-12 {
                std[i] = sd as f32;
            }
        }
        (mean, std)
    }
}

fn progress_bar(total: u64) -> ProgressBar {
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} snapshots x receivers ({per_sec}, {eta} left)",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar
}

fn string_list(items: &[String]) -> Result<Vec<VarLenUnicode>, hdf5::Error> {
    items.iter().map(|s| s.parse::<VarLenUnicode>().map_err(|e| hdf5::Error::from(format!("{e}")))).collect()
}

/// Runs the front end over every flight and receiver of the corpus `input` and writes the features
/// file `output` (atomically; an existing file is kept unless `overwrite`), with the `Physics`
/// group where `physics` is given (its scene required).
pub fn write_features(
    input: &Path,
    output: &Path,
    config: &FrontEndConfig,
    physics: Option<&PhysicsConfig>,
    overwrite: bool,
) -> Result<FeaturesSummary, FeaturesError> {
    let scenarios = dataset::scan_scenarios(input)?;
    let receivers = scenarios[0].receiver_names();
    let mut channels = Vec::with_capacity(scenarios.len());
    let mut trajectories = Vec::with_capacity(scenarios.len());
    for scenario in &scenarios {
        if scenario.receiver_names() != receivers {
            return Err(FeaturesError::Inconsistent {
                path: input.join(&scenario.name),
                problem: format!(
                    "receivers {:?} differ from {:?} of scenario {}",
                    scenario.receiver_names(),
                    receivers,
                    scenarios[0].name
                ),
            });
        }
        let files = scenario.open_channels()?;
        let trajectory = scenario.read_trajectory()?;
        if trajectory.positions.len() != files[0].shape().snapshots {
            return Err(DatasetError::SnapshotMismatch {
                what: format!("scenario {}", scenario.name),
                details: format!(
                    "channel files have {}, {} has {}",
                    files[0].shape().snapshots,
                    scenario.receivers[0].target.display(),
                    trajectory.positions.len()
                ),
            }
            .into());
        }
        channels.push(files);
        trajectories.push(trajectory);
    }
    let shape = channels[0][0].shape();
    for file in channels.iter().flatten() {
        let other = file.shape();
        if (other.tx_ports, other.rx_ports, other.subcarriers) != (shape.tx_ports, shape.rx_ports, shape.subcarriers) {
            return Err(FeaturesError::Inconsistent {
                path: file.path().to_path_buf(),
                problem: format!(
                    "CFR ports/subcarriers ({}, {}, {}) differ from ({}, {}, {}) of {}",
                    other.tx_ports,
                    other.rx_ports,
                    other.subcarriers,
                    shape.tx_ports,
                    shape.rx_ports,
                    shape.subcarriers,
                    channels[0][0].path().display()
                ),
            });
        }
    }
    let front_end = FrontEnd::new(*config, shape.tx_ports * shape.rx_ports, shape.subcarriers)?;
    let (m, d) = (receivers.len(), front_end.feature_len());
    let total: usize = trajectories.iter().map(|t| t.positions.len()).sum();

    let out = AtomicPath::new(output, overwrite).map_err(DatasetError::from)?;
    let at = output;
    let file = hdf5::File::create(out.temp_path()).in_file(at)?;
    let group = file.create_group("Features").in_file(at)?;
    let data = group
        .new_dataset::<f32>()
        .shape([m, total, d])
        .chunk([1, CHUNK_SNAPSHOTS.min(total.max(1)), d])
        .create("Data")
        .in_file(at)?;

    let bar = progress_bar((total * m) as u64);
    let mut moments = Moments::new(m, d);
    let mut offset = 0;
    for (files, trajectory) in channels.iter().zip(&trajectories) {
        let n = trajectory.positions.len();
        let train = split::train_range(n);
        for (r, channel) in files.iter().enumerate() {
            let mut aligner = front_end.aligner();
            let mut clutter = front_end.clutter_filter();
            // Filtered snapshots come out in order, all at once or (centred) half a window late.
            let mut written = 0;
            let mut write = |cfr: Vec<num_complex::Complex32>| -> Result<(), FeaturesError> {
                let features = front_end.features(&cfr);
                let (start, end) = (written, written + features.len() / d);
                let (lo, hi) = (train.start.clamp(start, end), train.end.clamp(start, end));
                moments.add(r, &features[(lo - start) * d..(hi - start) * d]);
                let view = ArrayView2::from_shape((end - start, d), &features).expect("front end output is (n, d)");
                data.write_slice(&view, s![r, offset + start..offset + end, ..]).in_file(at)?;
                bar.inc((end - start) as u64);
                written = end;
                Ok(())
            };
            for start in (0..n).step_by(CHUNK_SNAPSHOTS) {
                let end = (start + CHUNK_SNAPSHOTS).min(n);
                let mut cfr = channel.read_cfr(start..end)?;
                aligner.align(&mut cfr);
                write(clutter.push(cfr))?;
            }
            write(clutter.finish())?;
        }
        offset += n;
    }
    bar.finish_and_clear();

    let cfg = front_end.config();
    for (name, value) in [
        ("taps", cfg.taps as f64),
        ("window", cfg.window as f64),
        ("subcarriers", shape.subcarriers as f64),
        ("tx_ports", shape.tx_ports as f64),
        ("rx_ports", shape.rx_ports as f64),
    ] {
        group.new_attr::<f64>().create(name).and_then(|a| a.write_scalar(&value)).in_file(at)?;
    }
    write_text_attr(&group, "align", cfg.align.name()).in_file(at)?;
    write_text_attr(&group, "clutter", cfg.clutter.name()).in_file(at)?;
    write_text_attr(&group, "phase", cfg.phase.name()).in_file(at)?;
    write_text_attr(
        &group,
        "order",
        "per snapshot: [amplitude, phase] (raw) or [amplitude, cos phase, sin phase] (sincos), each indexed (tx * N_rx + rx) * L + tap",
    )
    .in_file(at)?;
    let names: Vec<String> = scenarios.iter().map(|s| s.name.clone()).collect();
    group.new_dataset_builder().with_data(&string_list(&receivers).in_file(at)?).create("Receivers").in_file(at)?;
    let flights = file.create_group("Flights").in_file(at)?;
    flights.new_dataset_builder().with_data(&string_list(&names).in_file(at)?).create("Names").in_file(at)?;

    let mut positions = Array2::<f64>::zeros((total, 3));
    let mut flight_ids = Vec::with_capacity(total);
    let mut times = Vec::with_capacity(total);
    let mut train_mask = Vec::with_capacity(total);
    let mut row = 0;
    for (f, trajectory) in trajectories.iter().enumerate() {
        let train = split::train_range(trajectory.positions.len());
        for (i, p) in trajectory.positions.iter().enumerate() {
            positions.row_mut(row).assign(&ndarray::aview1(p));
            flight_ids.push(f as i32);
            times.push(i as f64 * trajectory.snapshot_interval_s);
            train_mask.push(u8::from(train.contains(&i)));
            row += 1;
        }
    }
    flights.new_dataset_builder().with_data(&flight_ids).create("Data").in_file(at)?;
    file.new_dataset_builder().with_data(&positions).create("Positions/Data").in_file(at)?;
    file.new_dataset_builder().with_data(&times).create("Time/Data").in_file(at)?;
    file.new_dataset_builder().with_data(&train_mask).create("Split/Train").in_file(at)?;
    let (mean, std) = moments.finish();
    for (name, values) in [("Normalization/Mean", mean), ("Normalization/Std", std)] {
        let view = ArrayView2::from_shape((m, d), &values).expect("moments are (M, d)");
        file.new_dataset_builder().with_data(&view).create(name).in_file(at)?;
    }
    drop((data, group, flights));
    if let Some(physics) = physics {
        physics::write_physics(&file, at, physics, &receivers, &channels)?;
    }
    file.close().in_file(at)?;
    let path = out.commit().map_err(DatasetError::from)?;
    Ok(FeaturesSummary { path, receivers, flights: names, snapshots: total, feature_len: d })
}

/// A features file read whole into memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    /// Receiver names (M).
    pub receivers: Vec<String>,
    /// Features, flat (M, N, d).
    pub data: Vec<f32>,
    /// Feature length d.
    pub feature_len: usize,
    /// Positions (N, 3), metres.
    pub positions: Vec<[f64; 3]>,
    /// Flight index per snapshot (N).
    pub flights: Vec<i32>,
    /// Flight names (F).
    pub flight_names: Vec<String>,
    /// Seconds since each flight's start (N).
    pub times: Vec<f64>,
    /// Training-split mask (N).
    pub train: Vec<bool>,
    /// Per-receiver feature mean over training snapshots, flat (M, d).
    pub mean: Vec<f32>,
    /// Per-receiver feature std over training snapshots, flat (M, d).
    pub std: Vec<f32>,
    /// The physics localizer's measurements, where the file has them.
    pub physics: Option<PhysicsFeatures>,
}

impl Features {
    /// Number of snapshots N.
    pub fn snapshots(&self) -> usize {
        self.positions.len()
    }

    /// Reads the features file at `path`.
    pub fn read(path: &Path) -> Result<Self, FeaturesError> {
        let file = open_hdf5(path)?;
        let need = |name: &str| -> Result<hdf5::Dataset, FeaturesError> {
            if file.link_exists(name) {
                Ok(file.dataset(name).in_file(path)?)
            } else {
                Err(DatasetError::MissingDataset { file: path.to_path_buf(), dataset: name.into() }.into())
            }
        };
        let strings = |name: &str| -> Result<Vec<String>, FeaturesError> {
            Ok(need(name)?.read_raw::<VarLenUnicode>().in_file(path)?.iter().map(|s| s.to_string()).collect())
        };
        let data_ds = need("Features/Data")?;
        let dims = data_ds.shape();
        let receivers = strings("Features/Receivers")?;
        let positions: Vec<f64> = need("Positions/Data")?.read_raw().in_file(path)?;
        let n = positions.len() / 3;
        if dims.len() != 3 || dims[0] != receivers.len() || dims[1] != n {
            return Err(DatasetError::WrongShape {
                file: path.to_path_buf(),
                dataset: "Features/Data".into(),
                expected: format!("({}, {n}, d)", receivers.len()),
                found: dims,
            }
            .into());
        }
        let train: Vec<u8> = need("Split/Train")?.read_raw().in_file(path)?;
        let physics = PhysicsFeatures::read(&file, path, receivers.len(), n)?;
        Ok(Self {
            physics,
            data: data_ds.read_raw().in_file(path)?,
            feature_len: dims[2],
            positions: positions.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
            flights: need("Flights/Data")?.read_raw().in_file(path)?,
            flight_names: strings("Flights/Names")?,
            times: need("Time/Data")?.read_raw().in_file(path)?,
            train: train.into_iter().map(|t| t != 0).collect(),
            mean: need("Normalization/Mean")?.read_raw().in_file(path)?,
            std: need("Normalization/Std")?.read_raw().in_file(path)?,
            receivers,
        })
    }
}
