//! Errors of reading and writing the ISAC UAV layout: each names the file, the dataset path, what
//! was expected and what was found.

use std::path::PathBuf;

use skysense_learn::atomic::AtomicError;

/// An error reading or writing a file of the ISAC UAV layout.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The file has no bytes.
    #[error("{file}: the file is empty")]
    Empty {
        /// The file.
        file: PathBuf,
    },
    /// The file does not start with the HDF5 signature.
    #[error("{file}: not an HDF5 file (no HDF5 signature)")]
    NotHdf5 {
        /// The file.
        file: PathBuf,
    },
    /// The file is shorter than its superblock says (cut off while copying or writing).
    #[error("{file}: the file is truncated: it has {bytes} bytes, its HDF5 superblock records {expected}")]
    Truncated {
        /// The file.
        file: PathBuf,
        /// Its size.
        bytes: u64,
        /// The size its superblock records (at least).
        expected: u64,
    },
    /// A required dataset is absent.
    #[error("{file}: dataset `{dataset}` is missing")]
    MissingDataset {
        /// The file.
        file: PathBuf,
        /// The dataset path inside the file.
        dataset: String,
    },
    /// A dataset has a shape the layout does not allow.
    #[error("{file}: dataset `{dataset}` has shape {found:?}, expected {expected}")]
    WrongShape {
        /// The file.
        file: PathBuf,
        /// The dataset path inside the file.
        dataset: String,
        /// The allowed shapes, in words.
        expected: String,
        /// The stored shape.
        found: Vec<usize>,
    },
    /// A dataset has an element type the layout does not allow.
    #[error("{file}: dataset `{dataset}` has type {found}, expected {expected}")]
    WrongDtype {
        /// The file.
        file: PathBuf,
        /// The dataset path inside the file.
        dataset: String,
        /// The allowed types, in words.
        expected: String,
        /// The stored type.
        found: String,
    },
    /// A dataset holds NaN or infinite values.
    #[error("{file}: dataset `{dataset}` holds {count} non-finite values (first at snapshot {first_snapshot})")]
    NonFinite {
        /// The file.
        file: PathBuf,
        /// The dataset path inside the file.
        dataset: String,
        /// How many values are NaN or infinite.
        count: usize,
        /// The first snapshot holding one.
        first_snapshot: usize,
    },
    /// A dataset declares far more data than its file could hold (a corrupt or truncated file);
    /// rejected before anything is allocated for it.
    #[error("{file}: dataset `{dataset}` declares shape {shape:?} ({bytes} bytes in memory), more than {limit} bytes for a file of {file_bytes} bytes")]
    TooLarge {
        /// The file.
        file: PathBuf,
        /// The dataset path inside the file.
        dataset: String,
        /// The declared shape.
        shape: Vec<usize>,
        /// What reading it whole would allocate (saturated at `u64::MAX`).
        bytes: u64,
        /// The most this file may declare.
        limit: u64,
        /// The file's size.
        file_bytes: u64,
    },
    /// Snapshots whose CFR holds NaN or infinite values. Such files are rejected, not masked:
    /// dropping snapshots would break the constant snapshot interval that the clutter filter and
    /// the temporal segments of self-supervised training rely on, and a NaN passed on would
    /// poison the clutter filter's running mean for a whole window.
    #[error("{file}: {bad} of {total} snapshots hold NaN/Inf CFR values in `{dataset}` (first at snapshot {first_snapshot}); such snapshots are rejected, not masked")]
    NonFiniteCfr {
        /// The file.
        file: PathBuf,
        /// The dataset path inside the file.
        dataset: String,
        /// Snapshots holding at least one NaN or infinite value.
        bad: usize,
        /// Snapshots in the file.
        total: usize,
        /// The first bad snapshot.
        first_snapshot: usize,
    },
    /// Two datasets or files that must agree in snapshot count do not.
    #[error("{what}: snapshot counts disagree: {details}")]
    SnapshotMismatch {
        /// The scenario or file pair.
        what: String,
        /// Each member with its count.
        details: String,
    },
    /// Two receivers' target files of one flight describe different trajectories.
    #[error(
        "{file}: `{}` disagrees with {reference} at snapshot {snapshot}: {found:?} against {expected:?} \
         (receivers of one flight share one trajectory, to 1e-9 relative)",
        super::layout::POSITIONS
    )]
    TrajectoryMismatch {
        /// The disagreeing target file.
        file: PathBuf,
        /// The first receiver's target file, which the others are compared with.
        reference: PathBuf,
        /// The first snapshot where they disagree.
        snapshot: usize,
        /// The value in `file`, m.
        found: [f64; 3],
        /// The value in `reference`, m.
        expected: [f64; 3],
    },
    /// A scenario directory holds no channel/target pair, or a file without its partner.
    #[error("{path}: {problem}")]
    Scenario {
        /// The directory or file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// The HDF5 library failed on this file.
    #[error("{file}: {source}")]
    Hdf5 {
        /// The file.
        file: PathBuf,
        /// The library's error.
        #[source]
        source: hdf5::Error,
    },
    /// Reading the file system failed.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Writing the output atomically failed.
    #[error(transparent)]
    Atomic(#[from] AtomicError),
}

/// Attaches the file name to an HDF5 result.
pub(crate) trait InFile<T> {
    /// Maps the library error into [`DatasetError::Hdf5`] naming `file`.
    fn in_file(self, file: &std::path::Path) -> Result<T, DatasetError>;
}

impl<T> InFile<T> for hdf5::Result<T> {
    fn in_file(self, file: &std::path::Path) -> Result<T, DatasetError> {
        self.map_err(|source| DatasetError::Hdf5 { file: file.to_path_buf(), source })
    }
}
