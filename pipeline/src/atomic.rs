//! Atomic file output: data is written under a temporary name beside the final path and renamed
//! into place only when complete, so no reader ever sees a half-written file under its final name,
//! and an existing file is never replaced unless the caller asked for it.

use std::fs;
use std::io;
use std::path::{Path, PathBuf};

/// Errors of atomic output.
#[derive(Debug, thiserror::Error)]
pub enum AtomicError {
    /// The final path exists and overwriting was not requested.
    #[error("{path}: already exists (pass --force to overwrite)")]
    Exists {
        /// The path that exists.
        path: PathBuf,
    },
    /// The output folder or file could not be created or renamed.
    #[error("{path}: {source}")]
    Io {
        /// The path that failed.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
}

/// A file being written: `temp_path()` is where to write; `commit()` renames it to the final path.
/// Dropped without `commit()`, the temporary file is removed.
#[derive(Debug)]
pub struct AtomicPath {
    final_path: PathBuf,
    temp_path: PathBuf,
    committed: bool,
}

impl AtomicPath {
    /// Prepares to write `final_path`. Fails if it exists and `overwrite` is false; creates the
    /// parent folder if needed.
    pub fn new(final_path: &Path, overwrite: bool) -> Result<Self, AtomicError> {
        if final_path.exists() && !overwrite {
            return Err(AtomicError::Exists { path: final_path.to_path_buf() });
        }
        let parent = final_path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        fs::create_dir_all(parent).map_err(|source| AtomicError::Io { path: parent.to_path_buf(), source })?;
        let name = final_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let temp_path = parent.join(format!(".{name}.partial-{}", std::process::id()));
        // A leftover from a killed run of this same process id is stale by construction.
        let _ = fs::remove_file(&temp_path);
        Ok(Self { final_path: final_path.to_path_buf(), temp_path, committed: false })
    }

    /// Where the data is to be written before `commit`.
    pub fn temp_path(&self) -> &Path {
        &self.temp_path
    }

    /// The path the file will have once committed.
    pub fn final_path(&self) -> &Path {
        &self.final_path
    }

    /// Moves the finished file to its final name (atomic on one filesystem).
    pub fn commit(mut self) -> Result<PathBuf, AtomicError> {
        fs::rename(&self.temp_path, &self.final_path)
            .map_err(|source| AtomicError::Io { path: self.final_path.clone(), source })?;
        self.committed = true;
        Ok(self.final_path.clone())
    }
}

impl Drop for AtomicPath {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_file(&self.temp_path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uncommitted_file_leaves_nothing_and_existing_file_is_kept() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("a.h5");
        {
            let out = AtomicPath::new(&target, false).unwrap();
            fs::write(out.temp_path(), b"half").unwrap();
        }
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);

        let out = AtomicPath::new(&target, false).unwrap();
        fs::write(out.temp_path(), b"whole").unwrap();
        out.commit().unwrap();
        assert!(matches!(AtomicPath::new(&target, false), Err(AtomicError::Exists { .. })));
        assert_eq!(fs::read(&target).unwrap(), b"whole");
        assert!(AtomicPath::new(&target, true).is_ok());
    }
}
