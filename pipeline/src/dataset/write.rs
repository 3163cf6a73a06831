//! Writers of the ISAC UAV layout: the CFR as an HDF5 compound of `r`/`i` float32 (what h5py reads
//! as complex64), chunked by snapshots and optionally deflate-compressed, streamed chunk by chunk;
//! simulator-only metadata in a `Simulation` group. Files appear under their final name only when
//! complete, and an existing file is kept unless overwriting was asked for.

use std::path::{Path, PathBuf};

use hdf5::types::VarLenUnicode;
use hdf5::Dataset;
use ndarray::{ArrayView, IxDyn};
use num_complex::Complex32;

use super::error::{DatasetError, InFile};
use super::layout;
use super::read::{snapshot_rows, CfrShape, Trajectory};
use skysense_learn::atomic::AtomicPath;

/// How files are written.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WriteOptions {
    /// Snapshots per HDF5 chunk.
    pub chunk_snapshots: usize,
    /// Deflate level 1..=9, or no compression.
    pub deflate: Option<u8>,
    /// Replace an existing file of the same name.
    pub overwrite: bool,
}

impl Default for WriteOptions {
    fn default() -> Self {
        Self { chunk_snapshots: 256, deflate: None, overwrite: false }
    }
}

/// A value of simulator-only metadata, stored as an attribute of the `Simulation` group.
#[derive(Debug, Clone, PartialEq)]
pub enum ExtraValue {
    /// UTF-8 text (JSON for structured settings).
    Text(String),
    /// A number.
    Number(f64),
}

/// A float64 array of simulator-only data, stored as `Simulation/<name>`.
#[derive(Debug, Clone, PartialEq)]
pub struct ExtraDataset {
    /// Dataset path below `Simulation`, e.g. `Paths/Delay`.
    pub name: String,
    /// Array shape; the product equals `values.len()`.
    pub shape: Vec<usize>,
    /// Values in row-major order.
    pub values: Vec<f64>,
}

/// Simulator-only metadata, which readers of the real data ignore.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Extras {
    /// Attributes of the `Simulation` group.
    pub attributes: Vec<(String, ExtraValue)>,
    /// Datasets under the `Simulation` group.
    pub datasets: Vec<ExtraDataset>,
}

/// The UAV echo's ground truth per snapshot, as in `TargetParameters`.
#[derive(Debug, Clone, Copy)]
pub struct EchoTruth<'a> {
    /// Bistatic delay per snapshot, seconds.
    pub delays: &'a [f64],
    /// Doppler shift per snapshot, Hz.
    pub dopplers: &'a [f64],
}

/// A channel file being written: create, append CFR chunks in snapshot order, then finish.
#[derive(Debug)]
pub struct ChannelWriter {
    out: AtomicPath,
    file: hdf5::File,
    cfr: Dataset,
    shape: CfrShape,
    written: usize,
}

fn create_file(out: &AtomicPath, snapshot_interval_s: f64) -> Result<hdf5::File, DatasetError> {
    let path = out.temp_path();
    let file = hdf5::File::create(path).in_file(out.final_path())?;
    file.new_attr::<f64>()
        .create(layout::SNAPSHOT_INTERVAL_ATTR)
        .and_then(|a| a.write_scalar(&snapshot_interval_s))
        .in_file(out.final_path())?;
    Ok(file)
}

fn write_array<T: hdf5::H5Type>(
    file: &hdf5::File,
    name: &str,
    shape: &[usize],
    values: &[T],
    at: &Path,
) -> Result<(), DatasetError> {
    let view = ArrayView::from_shape(IxDyn(shape), values)
        .map_err(|e| DatasetError::Scenario { path: at.to_path_buf(), problem: format!("`{name}`: {e}") })?;
    file.new_dataset_builder().with_data(&view).create(name).in_file(at)?;
    Ok(())
}

fn flatten(triplets: &[[f64; 3]]) -> Vec<f64> {
    triplets.iter().flatten().copied().collect()
}

/// Writes `text` as a variable-length UTF-8 string attribute `name` of `location`.
pub(crate) fn write_text_attr(location: &hdf5::Location, name: &str, text: &str) -> hdf5::Result<()> {
    let value: VarLenUnicode = text.parse().map_err(|e| hdf5::Error::from(format!("{e}")))?;
    location.new_attr::<VarLenUnicode>().create(name)?.write_scalar(&value)
}

fn write_extras(file: &hdf5::File, extras: &Extras, at: &Path) -> Result<(), DatasetError> {
    if extras.attributes.is_empty() && extras.datasets.is_empty() {
        return Ok(());
    }
    let group = file.create_group(layout::SIMULATION).in_file(at)?;
    for (name, value) in &extras.attributes {
        match value {
            ExtraValue::Text(text) => write_text_attr(&group, name, text).in_file(at)?,
            ExtraValue::Number(x) => {
                group.new_attr::<f64>().create(name.as_str()).and_then(|a| a.write_scalar(x)).in_file(at)?
            }
        }
    }
    for ds in &extras.datasets {
        write_array(file, &format!("{}/{}", layout::SIMULATION, ds.name), &ds.shape, &ds.values, at)?;
    }
    Ok(())
}

impl ChannelWriter {
    /// Starts `path` for a CFR of `shape` (stored as (N, N_tx, N_rx, K)).
    pub fn create(
        path: &Path,
        shape: CfrShape,
        snapshot_interval_s: f64,
        options: &WriteOptions,
    ) -> Result<Self, DatasetError> {
        let out = AtomicPath::new(path, options.overwrite)?;
        let file = create_file(&out, snapshot_interval_s)?;
        let dims = [shape.snapshots, shape.tx_ports, shape.rx_ports, shape.subcarriers];
        let chunk = [
            options.chunk_snapshots.clamp(1, shape.snapshots.max(1)),
            shape.tx_ports,
            shape.rx_ports,
            shape.subcarriers,
        ];
        let mut builder = file.new_dataset::<Complex32>().shape(dims).chunk(chunk);
        if let Some(level) = options.deflate {
            builder = builder.deflate(level.clamp(1, 9));
        }
        let cfr = builder.create(layout::CFR).in_file(path)?;
        Ok(Self { out, file, cfr, shape, written: 0 })
    }

    /// Appends whole snapshots, flat `[snapshot][tx][rx][subcarrier]`.
    pub fn append(&mut self, cfr: &[Complex32]) -> Result<(), DatasetError> {
        let per = self.shape.per_snapshot();
        let count = cfr.len() / per;
        if !cfr.len().is_multiple_of(per) || self.written + count > self.shape.snapshots {
            return Err(DatasetError::WrongShape {
                file: self.out.final_path().to_path_buf(),
                dataset: layout::CFR.into(),
                expected: format!("whole snapshots of {per} values, at most {} snapshots", self.shape.snapshots),
                found: vec![self.written + count, cfr.len() % per],
            });
        }
        let s = self.shape;
        let view =
            ArrayView::from_shape((count, s.tx_ports, s.rx_ports, s.subcarriers), cfr).expect("length checked above");
        self.cfr
            .write_slice(&view, snapshot_rows(self.written..self.written + count, 4))
            .in_file(self.out.final_path())?;
        self.written += count;
        Ok(())
    }

    /// Writes the ground truth, antenna positions and extras, closes the file and moves it to its
    /// final name; fails (leaving nothing) if fewer snapshots were appended than announced.
    pub fn finish(
        self,
        truth: EchoTruth<'_>,
        tx_position: [f64; 3],
        rx_position: [f64; 3],
        extras: &Extras,
    ) -> Result<PathBuf, DatasetError> {
        let at = self.out.final_path().to_path_buf();
        let n = self.shape.snapshots;
        if self.written != n || truth.delays.len() != n || truth.dopplers.len() != n {
            return Err(DatasetError::SnapshotMismatch {
                what: at.display().to_string(),
                details: format!(
                    "announced {n}, CFR written {}, delays {}, Dopplers {}",
                    self.written,
                    truth.delays.len(),
                    truth.dopplers.len()
                ),
            });
        }
        write_array(&self.file, layout::DELAY, &[n, 1], truth.delays, &at)?;
        write_array(&self.file, layout::DOPPLER, &[n, 1], truth.dopplers, &at)?;
        write_array(&self.file, layout::POSITION_TX, &[1, 3], &tx_position, &at)?;
        write_array(&self.file, layout::POSITION_RX, &[1, 3], &rx_position, &at)?;
        write_extras(&self.file, extras, &at)?;
        drop(self.cfr);
        self.file.close().in_file(&at)?;
        Ok(self.out.commit()?)
    }
}

/// Writes a target file: positions, velocities and accelerations as float64 (N, 1, 3).
pub fn write_target_file(
    path: &Path,
    trajectory: &Trajectory,
    extras: &Extras,
    options: &WriteOptions,
) -> Result<PathBuf, DatasetError> {
    let n = trajectory.positions.len();
    if trajectory.velocities.len() != n || trajectory.accelerations.len() != n {
        return Err(DatasetError::SnapshotMismatch {
            what: path.display().to_string(),
            details: format!(
                "positions {n}, velocities {}, accelerations {}",
                trajectory.velocities.len(),
                trajectory.accelerations.len()
            ),
        });
    }
    let out = AtomicPath::new(path, options.overwrite)?;
    let file = create_file(&out, trajectory.snapshot_interval_s)?;
    for (name, values) in [
        (layout::POSITIONS, &trajectory.positions),
        (layout::VELOCITIES, &trajectory.velocities),
        (layout::ACCELERATIONS, &trajectory.accelerations),
    ] {
        write_array(&file, name, &[n, 1, 3], &flatten(values), path)?;
    }
    write_extras(&file, extras, path)?;
    file.close().in_file(path)?;
    Ok(out.commit()?)
}
