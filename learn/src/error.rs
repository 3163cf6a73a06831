//! Errors of the learning crate.

use std::path::PathBuf;

/// Everything that can go wrong in `skysense-learn`.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// A libtorch call failed (shape mismatch, device, file format).
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    /// A configuration value is out of its valid range.
    #[error("invalid config: {field} = {value} ({expected})")]
    Config {
        /// Dotted name of the field, e.g. `consistency.sigma_min`.
        field: &'static str,
        /// The offending value, printed.
        value: String,
        /// What a valid value looks like.
        expected: &'static str,
    },
    /// A tensor handed to the crate has the wrong shape.
    #[error("{what}: expected shape {expected}, found {found:?}")]
    Shape {
        /// Which argument.
        what: &'static str,
        /// The expected shape, in words (`[B, 3]`).
        expected: String,
        /// The shape that was passed.
        found: Vec<i64>,
    },
    /// Inference was asked for a snapshot that no base station observed.
    #[error("snapshot {snapshot} has no participating base station")]
    NoView {
        /// Index of the first such snapshot.
        snapshot: usize,
    },
    /// A batch cannot give a loss (e.g. no frame has a partner in its own segment).
    #[error("batch: {0}")]
    Batch(&'static str),
    /// A method was asked to predict before the fit it needs (e.g. FC-AE-GPR before its GP).
    #[error("{0} is not fitted yet")]
    NotFitted(&'static str),
    /// Reading or writing a checkpoint file failed.
    #[error("checkpoint {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// libtorch could not write or read a checkpoint file (weights, optimizer state).
    #[error("checkpoint {path}: libtorch: {source}")]
    TorchFile {
        /// The file.
        path: PathBuf,
        /// libtorch's error.
        source: tch::TchError,
    },
    /// A checkpoint could not be written into place.
    #[error("checkpoint: {0}")]
    Atomic(#[from] crate::atomic::AtomicError),
    /// The checkpoint's metadata could not be parsed.
    #[error("checkpoint metadata {path}: {source}")]
    Meta {
        /// The `meta.json` file.
        path: PathBuf,
        /// The underlying error.
        source: serde_json::Error,
    },
}

/// Result alias of the crate.
pub type Result<T, E = LearnError> = std::result::Result<T, E>;

/// Checks that `t` has exactly `expected` dimensions, `-1` meaning "any".
pub(crate) fn check_shape(what: &'static str, t: &tch::Tensor, expected: &[i64]) -> Result<()> {
    let found = t.size();
    let ok = found.len() == expected.len() && found.iter().zip(expected).all(|(f, e)| *e < 0 || f == e);
    if ok {
        Ok(())
    } else {
        let dims: Vec<String> = expected.iter().map(|e| if *e < 0 { "_".into() } else { e.to_string() }).collect();
        Err(LearnError::Shape { what, expected: format!("[{}]", dims.join(", ")), found })
    }
}
