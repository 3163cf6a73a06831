//! Atomic output, for every writer of the workspace (features, corpora, reports, checkpoints):
//! data goes to a temporary beside its final path, `.partial-<pid>-<name>` (the name last, so
//! that the extension by which libtorch and image encoders pick a format is kept), and is renamed
//! into place only when complete. No reader ever sees a half-written file or folder under its
//! final name, and an existing one is replaced only when the caller asked for it.
//!
//! A folder that replaces an older one is swapped by two renames through `.old-<pid>-<name>`;
//! a process killed between the two leaves no folder under the final name (and the old one under
//! its temporary name, removed by the next write).

use std::fs;
use std::io;
use std::path::{Path, PathBuf};

/// Why atomic output failed.
#[derive(Debug, thiserror::Error)]
pub enum AtomicError {
    /// The final path exists and replacing it was not asked for.
    #[error("{path}: already exists, and replacing it was not asked for")]
    Exists {
        /// The path that exists.
        path: PathBuf,
    },
    /// A folder or file could not be created, removed or renamed.
    #[error("{path}: {source}")]
    Io {
        /// The path that failed.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
}

fn io_error(path: &Path) -> impl FnOnce(io::Error) -> AtomicError + '_ {
    move |source| AtomicError::Io { path: path.to_path_buf(), source }
}

/// The temporary of `path` written by this process: `.<prefix>-<pid>-<name>` beside it.
fn temporary(path: &Path, prefix: &str) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{prefix}-{}-{name}", std::process::id()))
}

/// Whether `file_name` is a temporary (of any process) of an output named `name`.
pub fn is_temporary_of(file_name: &str, name: &str) -> bool {
    ["partial", "old"].iter().any(|prefix| {
        file_name
            .strip_prefix(&format!(".{prefix}-"))
            .and_then(|rest| rest.strip_suffix(name))
            .and_then(|pid| pid.strip_suffix('-'))
            .is_some_and(|pid| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
    })
}

/// Removes the temporaries that killed writers left in `dir` for outputs named `names`.
pub fn remove_leftovers(dir: &Path, names: &[&str]) -> Result<(), AtomicError> {
    let entries = match fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(()),
        Err(source) => return Err(AtomicError::Io { path: dir.into(), source }),
    };
    for entry in entries {
        let entry = entry.map_err(io_error(dir))?;
        let file = entry.file_name().to_string_lossy().into_owned();
        if names.iter().any(|n| is_temporary_of(&file, n)) {
            remove_any(&entry.path())?;
        }
    }
    Ok(())
}

/// Removes the file or folder `path` if it exists.
pub fn remove_any(path: &Path) -> Result<(), AtomicError> {
    let removed = if path.is_dir() { fs::remove_dir_all(path) } else { fs::remove_file(path) };
    match removed {
        Err(e) if e.kind() != io::ErrorKind::NotFound => Err(AtomicError::Io { path: path.into(), source: e }),
        _ => Ok(()),
    }
}

/// A file being written: write to [`AtomicPath::temp_path`], then [`AtomicPath::commit`] renames
/// it to the final path. Dropped without `commit`, the temporary is removed.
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
        fs::create_dir_all(parent).map_err(io_error(parent))?;
        let temp_path = temporary(final_path, "partial");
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
        fs::rename(&self.temp_path, &self.final_path).map_err(io_error(&self.final_path))?;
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

/// Writes `bytes` to `path` atomically, replacing a file there.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), AtomicError> {
    let out = AtomicPath::new(path, true)?;
    fs::write(out.temp_path(), bytes).map_err(io_error(path))?;
    out.commit()?;
    Ok(())
}

/// Writes the file `path` atomically (replacing one there): `write` writes the path it is given,
/// which is then renamed to `path`; on an error it is removed and `path` left as it was.
pub fn write_file<E: From<AtomicError>>(path: &Path, write: impl FnOnce(&Path) -> Result<(), E>) -> Result<(), E> {
    let out = AtomicPath::new(path, true)?;
    write(out.temp_path())?;
    out.commit()?;
    Ok(())
}

/// Writes the folder `dir` atomically (replacing one there): `write` fills a fresh folder (the
/// path it is given, which it creates), which then takes `dir`'s place. Leftovers of killed
/// earlier writes are removed first; on an error the partial folder is removed and `dir` is left
/// as it was. One writer per `dir` at a time.
pub fn write_folder<E: From<AtomicError>>(dir: &Path, write: impl FnOnce(&Path) -> Result<(), E>) -> Result<(), E> {
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let parent = dir.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    remove_leftovers(parent, &[&name])?;
    let (partial, old) = (temporary(dir, "partial"), temporary(dir, "old"));
    if let Err(e) = write(&partial) {
        let _ = fs::remove_dir_all(&partial);
        return Err(e);
    }
    if dir.exists() {
        fs::rename(dir, &old).map_err(io_error(dir))?;
    }
    fs::rename(&partial, dir).map_err(io_error(dir))?;
    remove_any(&old)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn uncommitted_file_leaves_nothing_and_existing_file_is_kept() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("a.h5");
        {
            let out = AtomicPath::new(&target, false).unwrap();
            fs::write(out.temp_path(), b"half").unwrap();
            assert!(out.temp_path().to_string_lossy().ends_with(".h5"), "the extension is kept");
        }
        assert!(names(dir.path()).is_empty());

        let out = AtomicPath::new(&target, false).unwrap();
        fs::write(out.temp_path(), b"whole").unwrap();
        out.commit().unwrap();
        assert!(matches!(AtomicPath::new(&target, false), Err(AtomicError::Exists { .. })));
        assert_eq!(fs::read(&target).unwrap(), b"whole");
        assert!(AtomicPath::new(&target, true).is_ok());
    }

    #[test]
    fn a_failed_folder_write_keeps_the_old_folder_and_leftovers_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let ckpt = dir.path().join("ckpt");
        write_folder(&ckpt, |d| {
            fs::create_dir_all(d).unwrap();
            fs::write(d.join("w"), b"one").map_err(io_error(d))
        })
        .unwrap();
        let failed: Result<(), AtomicError> = write_folder(&ckpt, |d| {
            fs::create_dir_all(d).unwrap();
            fs::write(d.join("w"), b"two").unwrap();
            Err(AtomicError::Exists { path: d.into() })
        });
        assert!(failed.is_err());
        assert_eq!(fs::read(ckpt.join("w")).unwrap(), b"one");
        assert_eq!(names(dir.path()), ["ckpt"]);
        // A killed writer's leftovers (another pid) go with the next write.
        fs::create_dir_all(dir.path().join(".partial-12-ckpt")).unwrap();
        fs::create_dir_all(dir.path().join(".old-12-ckpt")).unwrap();
        fs::write(dir.path().join(".partial-12-ckpt2"), b"other output").unwrap();
        write_folder(&ckpt, |d| fs::create_dir_all(d).map_err(io_error(d))).unwrap();
        assert_eq!(names(dir.path()), [".partial-12-ckpt2", "ckpt"]);
    }

    #[test]
    fn temporaries_are_recognized_by_name() {
        assert!(is_temporary_of(".partial-123-a.h5", "a.h5"));
        assert!(is_temporary_of(".old-9-ckpt", "ckpt"));
        assert!(!is_temporary_of(".partial--a.h5", "a.h5"));
        assert!(!is_temporary_of(".partial-12-xa.h5", "a.h5"));
        assert!(!is_temporary_of("a.h5", "a.h5"));
    }
}
