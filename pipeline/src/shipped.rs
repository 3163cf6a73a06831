//! The scenes and configs shipped with SkySense (`scenes/`, `configs/` of the repository),
//! embedded in the binary, so that an installed `skysense` (`cargo install --path pipeline`) run
//! from any folder finds them: `--scene ilmenau-twin` names a shipped scene, `--config stress` a
//! shipped config, and anything that exists on disk is taken as a path.
//!
//! Scenes name their meshes and Mitsuba XML by paths relative to themselves, so a shipped scene
//! is used from a copy on disk: [`resolve`] extracts the embedded folders once into a
//! content-addressed folder under the system's temporary directory (checked byte for byte on every
//! use), and [`extract_into`] writes them into a folder of the caller's (the demo's outputs keep
//! the scenes they were made from).

use std::path::{Path, PathBuf};

use include_dir::{include_dir, Dir};
use sha2::{Digest, Sha256};

static SCENES: Dir<'static> = include_dir!("$CARGO_MANIFEST_DIR/../scenes");
static CONFIGS: Dir<'static> = include_dir!("$CARGO_MANIFEST_DIR/../configs");

/// Which kind of shipped file a name refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A scene file (`scenes/NAME.toml`).
    Scene,
    /// A run or stress file (`configs/NAME.toml`).
    Config,
}

impl Kind {
    fn dir(self) -> &'static Dir<'static> {
        match self {
            Kind::Scene => &SCENES,
            Kind::Config => &CONFIGS,
        }
    }

    fn folder(self) -> &'static str {
        match self {
            Kind::Scene => "scenes",
            Kind::Config => "configs",
        }
    }
}

/// A shipped file could not be found or written.
#[derive(Debug, thiserror::Error)]
pub enum ShippedError {
    /// Neither a file on disk nor a shipped name.
    #[error("{arg}: no such file, and no shipped {kind} of that name (shipped: {known})")]
    Unknown {
        /// What was asked for.
        arg: String,
        /// `scene` or `config`.
        kind: &'static str,
        /// The shipped names, comma-separated.
        known: String,
    },
    /// Writing the shipped files to disk failed.
    #[error("{path}: cannot write the shipped scenes and configs: {source}")]
    Io {
        /// The folder or file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

/// The names of the shipped files of `kind` (`ilmenau-twin`, ...), sorted.
pub fn names(kind: Kind) -> Vec<String> {
    let mut names: Vec<String> = kind
        .dir()
        .files()
        .filter(|f| f.path().extension().is_some_and(|e| e == "toml"))
        .filter_map(|f| f.path().file_stem().map(|s| s.to_string_lossy().into_owned()))
        .collect();
    names.sort();
    names
}

/// The text of a shipped file, by name (`demo`) or file name (`demo.toml`).
pub fn text(kind: Kind, name: &str) -> Option<&'static str> {
    let file = if name.ends_with(".toml") { name.to_string() } else { format!("{name}.toml") };
    kind.dir().get_file(file).and_then(|f| f.contents_utf8())
}

/// The file `arg` names: `arg` itself where it is a file on disk, otherwise the shipped file of
/// that name (with or without `.toml`, with or without its `scenes/` or `configs/` folder), from
/// the extracted copy.
pub fn resolve(kind: Kind, arg: &Path) -> Result<PathBuf, ShippedError> {
    if arg.is_file() {
        return Ok(arg.to_path_buf());
    }
    let name = arg.strip_prefix(kind.folder()).unwrap_or(arg).to_string_lossy().into_owned();
    if text(kind, &name).is_none() {
        let kind_name = match kind {
            Kind::Scene => "scene",
            Kind::Config => "config",
        };
        return Err(ShippedError::Unknown {
            arg: arg.display().to_string(),
            kind: kind_name,
            known: names(kind).join(", "),
        });
    }
    let file = if name.ends_with(".toml") { name } else { format!("{name}.toml") };
    Ok(extracted()?.join(kind.folder()).join(file))
}

/// Writes the shipped `scenes/` and `configs/` folders into `dir` (created if needed; files of
/// the same names are replaced) and returns `dir`.
pub fn extract_into(dir: &Path) -> Result<PathBuf, ShippedError> {
    for kind in [Kind::Scene, Kind::Config] {
        let to = dir.join(kind.folder());
        std::fs::create_dir_all(&to).map_err(|source| ShippedError::Io { path: to.clone(), source })?;
        kind.dir().extract(&to).map_err(|source| ShippedError::Io { path: to.clone(), source })?;
    }
    Ok(dir.to_path_buf())
}

/// Every embedded file, as (path relative to the extraction folder, bytes).
fn files() -> Vec<(PathBuf, &'static [u8])> {
    fn walk(dir: &'static Dir<'static>, prefix: &Path, out: &mut Vec<(PathBuf, &'static [u8])>) {
        out.extend(dir.files().map(|f| (prefix.join(f.path()), f.contents())));
        for sub in dir.dirs() {
            walk(sub, prefix, out);
        }
    }
    let mut out = Vec::new();
    for kind in [Kind::Scene, Kind::Config] {
        walk(kind.dir(), Path::new(kind.folder()), &mut out);
    }
    out.sort();
    out
}

/// The extracted copy: `<tmp>/skysense-shipped-<sha256 prefix of the contents>`, written once
/// (into a fresh folder, then renamed into place, so that processes starting together agree)
/// and checked byte for byte on every use; where it was edited, a private copy is used.
fn extracted() -> Result<PathBuf, ShippedError> {
    let files = files();
    let mut hash = Sha256::new();
    for (path, bytes) in &files {
        hash.update(path.to_string_lossy().as_bytes());
        hash.update((bytes.len() as u64).to_le_bytes());
        hash.update(bytes);
    }
    let digest: String = hash.finalize().iter().take(8).map(|b| format!("{b:02x}")).collect();
    let tmp = std::env::temp_dir();
    let dir = tmp.join(format!("skysense-shipped-{digest}"));
    let intact =
        |dir: &Path| files.iter().all(|(path, bytes)| std::fs::read(dir.join(path)).is_ok_and(|b| b == *bytes));
    if intact(&dir) {
        return Ok(dir);
    }
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ShippedError::Io { path, source }
    };
    let fresh = tempfile::Builder::new().prefix(".skysense-shipped-").tempdir_in(&tmp).map_err(io(&tmp))?;
    extract_into(fresh.path())?;
    let fresh = fresh.keep();
    // A rename is atomic, so a folder under the shared name is always whole.
    match std::fs::rename(&fresh, &dir) {
        Ok(()) => Ok(dir),
        // Another process renamed its copy into place first; ours is not needed.
        Err(_) if intact(&dir) => {
            let _ = std::fs::remove_dir_all(&fresh);
            Ok(dir)
        }
        // The shared copy was edited since it was written: leave it, use our own.
        Err(_) if dir.exists() => Ok(fresh),
        Err(source) => Err(ShippedError::Io { path: dir, source }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every file of the repository's `scenes/` and `configs/` is embedded, byte for byte (a
    /// file added after the last build of this crate would be missing).
    #[test]
    fn every_shipped_file_is_embedded() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let embedded = files();
        let mut on_disk = Vec::new();
        for folder in ["scenes", "configs"] {
            let mut stack = vec![root.join(folder)];
            while let Some(dir) = stack.pop() {
                for entry in std::fs::read_dir(&dir).unwrap() {
                    let path = entry.unwrap().path();
                    if path.is_dir() {
                        stack.push(path);
                    } else {
                        on_disk.push((path.strip_prefix(&root).unwrap().to_path_buf(), std::fs::read(&path).unwrap()));
                    }
                }
            }
        }
        on_disk.sort();
        let embedded: Vec<(PathBuf, Vec<u8>)> = embedded.into_iter().map(|(p, b)| (p, b.to_vec())).collect();
        assert_eq!(embedded.iter().map(|f| &f.0).collect::<Vec<_>>(), on_disk.iter().map(|f| &f.0).collect::<Vec<_>>());
        assert!(embedded == on_disk, "an embedded file differs from the repository's: rebuild");
    }

    #[test]
    fn names_resolve_to_extracted_files_and_paths_stay_paths() {
        assert!(names(Kind::Scene).contains(&"ilmenau-twin".to_string()), "{:?}", names(Kind::Scene));
        assert_eq!(names(Kind::Config), ["benchmark", "demo", "stress"]);
        for arg in ["ilmenau-twin", "ilmenau-twin.toml", "scenes/ilmenau-twin.toml"] {
            let path = resolve(Kind::Scene, Path::new(arg)).unwrap();
            assert_eq!(std::fs::read_to_string(&path).unwrap(), text(Kind::Scene, "ilmenau-twin").unwrap(), "{arg}");
            // The mesh it names, relative to itself, is there too.
            assert!(path.parent().unwrap().join("meshes/tower.obj").is_file());
        }
        let own = tempfile::NamedTempFile::new().unwrap();
        assert_eq!(resolve(Kind::Scene, own.path()).unwrap(), own.path());
        let err = resolve(Kind::Config, Path::new("no-such-config")).unwrap_err().to_string();
        assert!(err.contains("no-such-config") && err.contains("benchmark, demo, stress"), "{err}");
    }
}
