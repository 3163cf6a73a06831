//! Readers of the two files of one scenario and receiver, accepting every stored form that
//! `docs/isac-uav-format.md` lists: unit axes present or squeezed, complex compounds named `r`/`i` or
//! `real`/`imag` with float32 or float64 members, positions as float arrays or as a compound of
//! three floats. The CFR is read in chunks of snapshots so large files stream in bounded memory.

use std::ops::Range;
use std::path::{Path, PathBuf};

use hdf5::types::{CompoundType, TypeDescriptor};
use hdf5::{Dataset, H5Type};
use ndarray::IxDyn;
use num_complex::Complex32;

use super::error::{DatasetError, InFile};
use super::layout;

/// The dimensions of a stored CFR.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CfrShape {
    /// Number of snapshots N.
    pub snapshots: usize,
    /// Transmit antenna ports N_tx.
    pub tx_ports: usize,
    /// Receive antenna ports N_rx.
    pub rx_ports: usize,
    /// Subcarriers K.
    pub subcarriers: usize,
}

impl CfrShape {
    /// Complex values per snapshot: N_tx * N_rx * K.
    pub fn per_snapshot(&self) -> usize {
        self.tx_ports * self.rx_ports * self.subcarriers
    }
}

/// Which field names a stored complex compound uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ComplexForm {
    /// Fields `r`, `i` (h5py's and our writer's form).
    RI,
    /// Fields `real`, `imag`.
    RealImag,
}

/// In-memory type for compounds named `real`/`imag`; HDF5 converts float64 members.
#[derive(H5Type, Clone, Copy, Debug)]
#[repr(C)]
struct RealImag {
    real: f32,
    imag: f32,
}

/// Checks that `path` is a non-empty HDF5 file and opens it read-only.
pub(crate) fn open_hdf5(path: &Path) -> Result<hdf5::File, DatasetError> {
    let io = |source| DatasetError::Io { path: path.to_path_buf(), source };
    let meta = std::fs::metadata(path).map_err(io)?;
    if meta.len() == 0 {
        return Err(DatasetError::Empty { file: path.to_path_buf() });
    }
    let Some(base) = hdf5_signature_offset(path, meta.len()).map_err(io)? else {
        return Err(DatasetError::NotHdf5 { file: path.to_path_buf() });
    };
    if let Some(expected) = truncated_to(path, base, meta.len()).map_err(io)? {
        return Err(DatasetError::Truncated { file: path.to_path_buf(), bytes: meta.len(), expected });
    }
    hdf5::File::open(path).in_file(path)
}

/// Where HDF5's signature sits: offset 0, 512, 1024, 2048, ... (after a user block).
fn hdf5_signature_offset(path: &Path, len: u64) -> std::io::Result<Option<u64>> {
    use std::io::{Read, Seek, SeekFrom};
    const SIGNATURE: &[u8; 8] = b"\x89HDF\r\n\x1a\n";
    let mut file = std::fs::File::open(path)?;
    let mut offset = 0u64;
    while offset + 8 <= len {
        let mut buf = [0u8; 8];
        file.seek(SeekFrom::Start(offset))?;
        file.read_exact(&mut buf)?;
        if &buf == SIGNATURE {
            return Ok(Some(offset));
        }
        offset = if offset == 0 { 512 } else { offset * 2 };
    }
    Ok(None)
}

/// The size a file of `len` bytes whose superblock starts at `base` says it has, when that is
/// more than it has (or when it cannot even hold its superblock): a cut-off file, told apart
/// before libhdf5 reports it in its own terms ("ring type mismatch" for a cut superblock).
fn truncated_to(path: &Path, base: u64, len: u64) -> std::io::Result<Option<u64>> {
    use std::io::{Read, Seek, SeekFrom};
    let mut head = Vec::with_capacity(128);
    let mut file = std::fs::File::open(path)?;
    file.seek(SeekFrom::Start(base))?;
    file.take(128).read_to_end(&mut head)?;
    // Superblock versions 0/1: sizes of offsets at byte 13, EOF address after the base and
    // free-space addresses from byte 24 (28 in v1); versions 2/3: sizes at byte 9, EOF address
    // after the base and extension addresses from byte 12.
    let (offsets_at, addresses_at, tail) = match head.get(8) {
        Some(0) => (13, 24, 2),
        Some(1) => (13, 28, 2),
        Some(2 | 3) => (9, 12, 2),
        _ => return Ok(None), // an unknown version: leave it to libhdf5
    };
    let Some(&width) = head.get(offsets_at) else { return Ok(Some(base + 64)) };
    if !matches!(width, 2 | 4 | 8) {
        return Ok(None);
    }
    let width = width as usize;
    let eof_at = addresses_at + tail * width;
    let Some(bytes) = head.get(eof_at..eof_at + width) else { return Ok(Some(base + (eof_at + 2 * width) as u64)) };
    let mut le = [0u8; 8];
    le[..width].copy_from_slice(bytes);
    let stored_eof = base.saturating_add(u64::from_le_bytes(le));
    Ok((stored_eof > len).then_some(stored_eof))
}

/// Opens dataset `name` or reports it missing.
fn dataset(file: &hdf5::File, path: &Path, name: &str) -> Result<Dataset, DatasetError> {
    if !file.link_exists(name) {
        return Err(DatasetError::MissingDataset { file: path.to_path_buf(), dataset: name.into() });
    }
    file.dataset(name).in_file(path)
}

/// A dataset may declare at most this many times its file's size (plus [`DECLARED_SLACK`]) in
/// memory: far above what deflate reaches (about 1000:1 on constant data), far below what a
/// corrupt dimension asks for (a flipped bit in a dataspace asked for 54 PB, an abort in the
/// allocator, found by the HDF5 fuzz target).
pub const MAX_EXPANSION: u64 = 4096;
/// Bytes any dataset may declare regardless of its file's size.
pub const DECLARED_SLACK: u64 = 1 << 20;

/// Checks that `ds` (named `name` in `path`), at `element_bytes` per element in memory or its
/// stored element size if larger (libhdf5 sizes its conversion buffers by it), declares no more
/// than [`MAX_EXPANSION`] times the file's size plus [`DECLARED_SLACK`].
fn check_declared_size(ds: &Dataset, path: &Path, name: &str, element_bytes: u64) -> Result<(), DatasetError> {
    let file_bytes =
        std::fs::metadata(path).map_err(|source| DatasetError::Io { path: path.to_path_buf(), source })?.len();
    let stored = ds.dtype().in_file(path)?.size() as u64;
    let element_bytes = element_bytes.max(stored);
    let shape = ds.shape();
    let bytes = shape.iter().try_fold(element_bytes, |acc, &d| acc.checked_mul(d as u64)).unwrap_or(u64::MAX);
    let limit = file_bytes.saturating_mul(MAX_EXPANSION).saturating_add(DECLARED_SLACK);
    if bytes > limit {
        return Err(DatasetError::TooLarge {
            file: path.to_path_buf(),
            dataset: name.into(),
            shape,
            bytes,
            limit,
            file_bytes,
        });
    }
    Ok(())
}

fn descriptor(ds: &Dataset, path: &Path) -> Result<TypeDescriptor, DatasetError> {
    ds.dtype().and_then(|t| t.to_descriptor()).in_file(path)
}

/// Whether every field of `compound` is a float lying inside the compound without overlapping
/// another. libhdf5 1.10 trusts a stored compound's member offsets when converting it: a corrupt
/// offset past the compound's size made `H5T__conv_struct_opt` copy out of bounds (a segfault
/// the HDF5 fuzz target found), so such types are rejected before any read.
fn floats_in_bounds(compound: &CompoundType) -> bool {
    // Packed or padded to alignment, a compound of floats is at most twice its members' size; a
    // corrupt size made libhdf5 calloc and clear gigabytes per read (a stall the fuzzer found).
    let members: usize = compound.fields.iter().map(|f| f.ty.size()).sum();
    if compound.size > 2 * members {
        return false;
    }
    let mut spans: Vec<(usize, usize)> = Vec::with_capacity(compound.fields.len());
    for f in &compound.fields {
        let TypeDescriptor::Float(size) = f.ty else { return false };
        let end = f.offset.checked_add(size as usize);
        if end.is_none_or(|end| end > compound.size) {
            return false;
        }
        spans.push((f.offset, size as usize));
    }
    spans.sort_unstable();
    spans.windows(2).all(|w| w[0].0 + w[0].1 <= w[1].0)
}

fn complex_form(desc: &TypeDescriptor) -> Option<ComplexForm> {
    let TypeDescriptor::Compound(compound) = desc else { return None };
    let fields = &compound.fields;
    if fields.len() != 2 || !floats_in_bounds(compound) {
        return None;
    }
    let mut names: Vec<&str> = fields.iter().map(|f| f.name.as_str()).collect();
    names.sort_unstable();
    match names.as_slice() {
        ["i", "r"] => Some(ComplexForm::RI),
        ["imag", "real"] => Some(ComplexForm::RealImag),
        _ => None,
    }
}

/// The first axis is the snapshot axis; every other axis must be a unit axis except the last,
/// whose length must be `last` (if given). Returns (N, last axis length).
fn snapshot_shape(
    shape: &[usize],
    last: Option<usize>,
    path: &Path,
    name: &str,
    expected: &str,
) -> Result<(usize, usize), DatasetError> {
    let wrong = || DatasetError::WrongShape {
        file: path.to_path_buf(),
        dataset: name.into(),
        expected: expected.into(),
        found: shape.to_vec(),
    };
    let (&n, rest) = shape.split_first().ok_or_else(wrong)?;
    let width = match (rest.split_last(), last) {
        (None, _) => 1,
        (Some((&w, middle)), _) if middle.iter().all(|&d| d == 1) => w,
        _ => return Err(wrong()),
    };
    match last {
        Some(l) if l != width => Err(wrong()),
        _ => Ok((n, width)),
    }
}

fn first_non_finite(values: &[f64], per_snapshot: usize) -> Option<(usize, usize)> {
    let count = values.iter().filter(|v| !v.is_finite()).count();
    (count > 0).then(|| (count, values.iter().position(|v| !v.is_finite()).unwrap() / per_snapshot.max(1)))
}

/// Reads a float dataset of per-snapshot scalars, (N,) or (N, 1), as f64.
fn read_scalars(file: &hdf5::File, path: &Path, name: &str) -> Result<Vec<f64>, DatasetError> {
    let ds = dataset(file, path, name)?;
    let desc = descriptor(&ds, path)?;
    if !matches!(desc, TypeDescriptor::Float(_)) {
        return Err(DatasetError::WrongDtype {
            file: path.to_path_buf(),
            dataset: name.into(),
            expected: "float32 or float64".into(),
            found: desc.to_string(),
        });
    }
    snapshot_shape(&ds.shape(), Some(1), path, name, "(N,) or (N, 1)")?;
    check_declared_size(&ds, path, name, 8)?;
    ds.read_raw::<f64>().in_file(path)
}

/// Reads xyz triplets, (N, 3) or (N, 1, 3) floats or (N,)/(N, 1) compounds of three floats; NaN or
/// infinite values are rejected.
fn read_triplets(file: &hdf5::File, path: &Path, name: &str) -> Result<Vec<[f64; 3]>, DatasetError> {
    let ds = dataset(file, path, name)?;
    let desc = descriptor(&ds, path)?;
    let shape = ds.shape();
    let width = if let TypeDescriptor::Compound(c) = &desc { c.fields.len() as u64 } else { 1 };
    check_declared_size(&ds, path, name, 8 * width)?;
    let flat: Vec<f64> = match &desc {
        TypeDescriptor::Float(_) => {
            snapshot_shape(&shape, Some(3), path, name, "(N, 3) or (N, 1, 3)")?;
            ds.read_raw::<f64>().in_file(path)?
        }
        TypeDescriptor::Compound(c) if c.fields.len() == 3 && floats_in_bounds(c) => {
            if !(shape.len() == 1
                || (shape.len() == 2 && shape[1] == 1)
                || (shape.len() == 3 && shape[1] == 1 && shape[2] == 1))
            {
                return Err(DatasetError::WrongShape {
                    file: path.to_path_buf(),
                    dataset: name.into(),
                    expected: "(N,) or (N, 1) of a three-float compound".into(),
                    found: shape,
                });
            }
            read_float_compound(&ds, c).in_file(path)?
        }
        other => {
            return Err(DatasetError::WrongDtype {
                file: path.to_path_buf(),
                dataset: name.into(),
                expected: "float64 (N, 3) or a compound of three float64 fields".into(),
                found: other.to_string(),
            })
        }
    };
    if let Some((count, first_snapshot)) = first_non_finite(&flat, 3) {
        return Err(DatasetError::NonFinite { file: path.to_path_buf(), dataset: name.into(), count, first_snapshot });
    }
    Ok(flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// Reads a compound of float fields (any names) into f64s, fields in stored order. The memory type
/// is built from the stored field names, so HDF5 converts each member by name.
fn read_float_compound(ds: &Dataset, compound: &CompoundType) -> hdf5::Result<Vec<f64>> {
    let mut fields = compound.fields.clone();
    fields.sort_by_key(|f| f.index);
    let width = fields.len();
    let memory = TypeDescriptor::Compound(CompoundType {
        fields: fields
            .into_iter()
            .enumerate()
            .map(|(i, f)| hdf5::types::CompoundField {
                name: f.name,
                ty: TypeDescriptor::Float(hdf5::types::FloatSize::U8),
                offset: 8 * i,
                index: i,
            })
            .collect(),
        size: 8 * width,
    });
    let memory = hdf5::Datatype::from_descriptor(&memory)?;
    let mut out = vec![0f64; ds.size() * width];
    let status = hdf5::sync::sync(|| unsafe {
        hdf5_sys::h5d::H5Dread(
            ds.id(),
            memory.id(),
            hdf5_sys::h5s::H5S_ALL,
            hdf5_sys::h5s::H5S_ALL,
            hdf5_sys::h5p::H5P_DEFAULT,
            out.as_mut_ptr().cast(),
        )
    });
    if status < 0 {
        return Err(hdf5::Error::from("H5Dread of a float compound failed"));
    }
    Ok(out)
}

fn finite(c: &Complex32) -> bool {
    c.re.is_finite() && c.im.is_finite()
}

/// Selects snapshots `range` (axis 0) and everything along the other `rank - 1` axes.
pub(crate) fn snapshot_rows(range: Range<usize>, rank: usize) -> hdf5::Hyperslab {
    let mut axes = vec![hdf5::SliceOrIndex::from(range)];
    axes.extend((1..rank).map(|_| hdf5::SliceOrIndex::from(..)));
    hdf5::Hyperslab::from(axes)
}

/// A `<scenario>_<RX>_channel.h5` file, opened and checked: CFR shape and element type known.
#[derive(Debug)]
pub struct ChannelFile {
    path: PathBuf,
    file: hdf5::File,
    cfr: Dataset,
    form: ComplexForm,
    shape: CfrShape,
}

impl ChannelFile {
    /// Opens and validates the channel file at `path` (CFR present, complex, of an allowed shape).
    pub fn open(path: &Path) -> Result<Self, DatasetError> {
        let file = open_hdf5(path)?;
        let cfr = dataset(&file, path, layout::CFR)?;
        let desc = descriptor(&cfr, path)?;
        let form = complex_form(&desc).ok_or_else(|| DatasetError::WrongDtype {
            file: path.to_path_buf(),
            dataset: layout::CFR.into(),
            expected: "a complex compound with fields r/i or real/imag".into(),
            found: desc.to_string(),
        })?;
        let dims = cfr.shape();
        let wrong = || DatasetError::WrongShape {
            file: path.to_path_buf(),
            dataset: layout::CFR.into(),
            expected: "(N, N_tx, N_rx, K) or (N, K) with optional unit axes".into(),
            found: dims.clone(),
        };
        let shape = match dims.as_slice() {
            [n, tx, rx, k] => CfrShape { snapshots: *n, tx_ports: *tx, rx_ports: *rx, subcarriers: *k },
            [n, middle @ .., k] if middle.iter().all(|&d| d == 1) => {
                CfrShape { snapshots: *n, tx_ports: 1, rx_ports: 1, subcarriers: *k }
            }
            _ => return Err(wrong()),
        };
        if shape.per_snapshot() == 0 {
            return Err(wrong());
        }
        check_declared_size(&cfr, path, layout::CFR, std::mem::size_of::<Complex32>() as u64)?;
        Ok(Self { path: path.to_path_buf(), file, cfr, form, shape })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The CFR's dimensions.
    pub fn shape(&self) -> CfrShape {
        self.shape
    }

    /// Reads snapshots `range` of the CFR, flat in `[snapshot][tx][rx][subcarrier]` order
    /// (length `range.len() * shape().per_snapshot()`); rejects NaN or infinite values with
    /// [`DatasetError::NonFiniteCfr`], which counts the bad snapshots of the whole file.
    pub fn read_cfr(&self, range: Range<usize>) -> Result<Vec<Complex32>, DatasetError> {
        let values = self.read_cfr_values(range)?;
        if values.iter().any(|c| !finite(c)) {
            return Err(self.count_non_finite()?);
        }
        Ok(values)
    }

    /// The error naming every snapshot of the file whose CFR holds a NaN or infinite value.
    fn count_non_finite(&self) -> Result<DatasetError, DatasetError> {
        const CHUNK: usize = 1024;
        let (n, per) = (self.shape.snapshots, self.shape.per_snapshot());
        let (mut bad, mut first) = (0, None);
        for start in (0..n).step_by(CHUNK) {
            let values = self.read_cfr_values(start..(start + CHUNK).min(n))?;
            for (i, snapshot) in values.chunks_exact(per).enumerate() {
                if snapshot.iter().any(|c| !finite(c)) {
                    bad += 1;
                    first.get_or_insert(start + i);
                }
            }
        }
        Ok(DatasetError::NonFiniteCfr {
            file: self.path.clone(),
            dataset: layout::CFR.into(),
            bad,
            total: n,
            first_snapshot: first.unwrap_or(0),
        })
    }

    /// Reads snapshots `range` of the CFR as stored, NaN included.
    fn read_cfr_values(&self, range: Range<usize>) -> Result<Vec<Complex32>, DatasetError> {
        if range.end > self.shape.snapshots || range.start > range.end {
            return Err(DatasetError::WrongShape {
                file: self.path.clone(),
                dataset: layout::CFR.into(),
                expected: format!("at least {} snapshots", range.end),
                found: self.cfr.shape(),
            });
        }
        let rows = snapshot_rows(range, self.cfr.ndim());
        Ok(match self.form {
            ComplexForm::RI => {
                self.cfr.read_slice::<Complex32, _, IxDyn>(rows).in_file(&self.path)?.into_raw_vec_and_offset().0
            }
            ComplexForm::RealImag => self
                .cfr
                .read_slice::<RealImag, _, IxDyn>(rows)
                .in_file(&self.path)?
                .iter()
                .map(|c| Complex32::new(c.real, c.imag))
                .collect(),
        })
    }

    /// The UAV echo's bistatic delay per snapshot, seconds.
    pub fn delays(&self) -> Result<Vec<f64>, DatasetError> {
        self.per_snapshot_scalars(layout::DELAY)
    }

    /// The UAV echo's Doppler shift per snapshot, Hz.
    pub fn dopplers(&self) -> Result<Vec<f64>, DatasetError> {
        self.per_snapshot_scalars(layout::DOPPLER)
    }

    fn per_snapshot_scalars(&self, name: &str) -> Result<Vec<f64>, DatasetError> {
        let values = read_scalars(&self.file, &self.path, name)?;
        if values.len() != self.shape.snapshots {
            return Err(DatasetError::SnapshotMismatch {
                what: self.path.display().to_string(),
                details: format!("{} has {}, {} has {}", layout::CFR, self.shape.snapshots, name, values.len()),
            });
        }
        Ok(values)
    }

    /// The transmit antenna position, metres.
    pub fn tx_position(&self) -> Result<[f64; 3], DatasetError> {
        self.antenna_position(layout::POSITION_TX)
    }

    /// This receiver's antenna position, metres.
    pub fn rx_position(&self) -> Result<[f64; 3], DatasetError> {
        self.antenna_position(layout::POSITION_RX)
    }

    fn antenna_position(&self, name: &str) -> Result<[f64; 3], DatasetError> {
        let positions = read_triplets(&self.file, &self.path, name)?;
        match positions.as_slice() {
            [p] => Ok(*p),
            _ => Err(DatasetError::WrongShape {
                file: self.path.clone(),
                dataset: name.into(),
                expected: "one position (1, 3)".into(),
                found: vec![positions.len(), 3],
            }),
        }
    }

    /// Snapshot interval in seconds: our simulator's attribute if present, else the testbed's 320 us.
    pub fn snapshot_interval_s(&self) -> f64 {
        snapshot_interval(&self.file)
    }
}

fn snapshot_interval(file: &hdf5::File) -> f64 {
    file.attr(layout::SNAPSHOT_INTERVAL_ATTR)
        .and_then(|a| a.read_scalar::<f64>())
        .ok()
        .filter(|v| v.is_finite() && *v > 0.0)
        .unwrap_or(layout::DEFAULT_SNAPSHOT_INTERVAL_S)
}

/// The UAV's trajectory from a `<scenario>_<RX>_target.h5` file, metres and seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Positions, (N, 3), metres.
    pub positions: Vec<[f64; 3]>,
    /// Velocities, (N, 3), m/s.
    pub velocities: Vec<[f64; 3]>,
    /// Accelerations, (N, 3), m/s^2.
    pub accelerations: Vec<[f64; 3]>,
    /// Snapshot interval, seconds.
    pub snapshot_interval_s: f64,
}

/// Reads and checks a target file: three triplet datasets of one length, all finite.
pub fn read_trajectory(path: &Path) -> Result<Trajectory, DatasetError> {
    let file = open_hdf5(path)?;
    let positions = read_triplets(&file, path, layout::POSITIONS)?;
    let velocities = read_triplets(&file, path, layout::VELOCITIES)?;
    let accelerations = read_triplets(&file, path, layout::ACCELERATIONS)?;
    if velocities.len() != positions.len() || accelerations.len() != positions.len() {
        return Err(DatasetError::SnapshotMismatch {
            what: path.display().to_string(),
            details: format!(
                "{} has {}, {} has {}, {} has {}",
                layout::POSITIONS,
                positions.len(),
                layout::VELOCITIES,
                velocities.len(),
                layout::ACCELERATIONS,
                accelerations.len()
            ),
        });
    }
    Ok(Trajectory { positions, velocities, accelerations, snapshot_interval_s: snapshot_interval(&file) })
}
