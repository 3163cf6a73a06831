//! `manifest.json`: what a synthetic corpus is (scene, seeds, realism, sampling), which
//! versions wrote it, and every finished flight with its files' SHA-256 checksums. It is
//! rewritten atomically after each finished flight, so it always lists exactly the flights
//! whose files are complete.

use std::io::Read;
use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use skysense_sim::flight::{FlightLimits, FlightPlan, Sampling};
use skysense_sim::Realism;

use super::{Shard, SynthError};
use skysense_learn::atomic::AtomicPath;

/// The manifest format tag.
pub const FORMAT: &str = "skysense-synth-manifest/1";

/// The scene a corpus was simulated in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneRef {
    /// Scene name from the file.
    pub name: String,
    /// The scene file's path as given.
    pub file: String,
    /// SHA-256 of the scene file's bytes (hex).
    pub sha256: String,
}

/// Everything that determines a corpus's content; equal for every shard of one corpus.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CorpusSpec {
    /// The scene.
    pub scene: SceneRef,
    /// Corpus seed; flight i's seed derives from it.
    pub seed: u64,
    /// Number of flights of the whole corpus (all shards).
    pub flights: usize,
    /// Every realism knob, with its preset name.
    pub realism: Realism,
    /// UAV acceleration and jerk limits.
    pub limits: FlightLimits,
    /// Every n-th radio snapshot is kept.
    pub decimate: usize,
    /// Cap on kept snapshots per flight.
    pub max_snapshots: Option<usize>,
    /// The radio's snapshot interval (s), before decimation.
    pub snapshot_interval_s: f64,
}

impl CorpusSpec {
    /// Which radio snapshots of each flight are kept.
    pub fn sampling(&self) -> Sampling {
        Sampling { interval_s: self.snapshot_interval_s, decimate: self.decimate, max_snapshots: self.max_snapshots }
    }
}

/// Versions of what wrote the corpus.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Versions {
    /// `skysense` crate version.
    pub skysense: String,
    /// HDF5 library version.
    pub hdf5: String,
}

impl Versions {
    /// The running versions.
    pub fn current() -> Versions {
        let (a, b, c) = hdf5::library_version();
        Versions { skysense: env!("CARGO_PKG_VERSION").into(), hdf5: format!("{a}.{b}.{c}") }
    }
}

/// One written file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileEntry {
    /// File name inside the corpus folder.
    pub name: String,
    /// SHA-256 of its bytes (hex).
    pub sha256: String,
    /// Size in bytes.
    pub bytes: u64,
}

/// One finished flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightEntry {
    /// Flight index in the corpus.
    pub index: usize,
    /// Scenario name.
    pub scenario: String,
    /// The flight's seed.
    pub seed: u64,
    /// What it flew.
    pub plan: FlightPlan,
    /// Kept snapshots.
    pub snapshots: usize,
    /// Its channel and target files, receivers in scene order.
    pub files: Vec<FileEntry>,
}

/// The manifest of a corpus or of one shard of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// [`FORMAT`].
    pub format: String,
    /// What the corpus is.
    pub corpus: CorpusSpec,
    /// What wrote it.
    pub versions: Versions,
    /// Which part of the corpus this manifest covers.
    pub shard: Shard,
    /// Finished flights, by index.
    pub flights: Vec<FlightEntry>,
}

/// SHA-256 (hex) and size of the file at `path`.
pub fn file_digest(path: &Path) -> Result<(String, u64), SynthError> {
    let io = |source| SynthError::Io { path: path.to_path_buf(), source };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut bytes = 0u64;
    loop {
        let n = file.read(&mut buf).map_err(io)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
        bytes += n as u64;
    }
    let hex = hasher.finalize().iter().map(|b| format!("{b:02x}")).collect();
    Ok((hex, bytes))
}

impl FileEntry {
    /// The entry of the file at `path`.
    pub fn of(path: &Path) -> Result<FileEntry, SynthError> {
        let (sha256, bytes) = file_digest(path)?;
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        Ok(FileEntry { name, sha256, bytes })
    }

    /// Whether `dir/<name>` exists with this size and checksum.
    pub fn matches_in(&self, dir: &Path) -> bool {
        let path = dir.join(&self.name);
        path.metadata().is_ok_and(|m| m.len() == self.bytes)
            && file_digest(&path).is_ok_and(|(sha, _)| sha == self.sha256)
    }
}

impl Manifest {
    /// Reads and parses `path`.
    pub fn read(path: &Path) -> Result<Manifest, SynthError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| SynthError::Io { path: path.to_path_buf(), source })?;
        let manifest: Manifest = serde_json::from_str(&text)
            .map_err(|e| SynthError::Manifest { path: path.to_path_buf(), problem: e.to_string() })?;
        if manifest.format != FORMAT {
            return Err(SynthError::Manifest {
                path: path.to_path_buf(),
                problem: format!("format is `{}`, expected `{FORMAT}`", manifest.format),
            });
        }
        Ok(manifest)
    }

    /// Writes the manifest to `path` atomically (temporary file, then rename), replacing it.
    pub fn write(&self, path: &Path) -> Result<(), SynthError> {
        let out = AtomicPath::new(path, true)?;
        let text = serde_json::to_string_pretty(self).expect("a manifest serializes");
        std::fs::write(out.temp_path(), text + "\n")
            .map_err(|source| SynthError::Io { path: path.to_path_buf(), source })?;
        out.commit()?;
        Ok(())
    }
}

/// The first top-level field of [`CorpusSpec`] on which `a` and `b` differ, with both values
/// as JSON.
pub fn first_difference(a: &CorpusSpec, b: &CorpusSpec) -> Option<(String, String, String)> {
    let (serde_json::Value::Object(a), serde_json::Value::Object(b)) =
        (serde_json::to_value(a).expect("serializes"), serde_json::to_value(b).expect("serializes"))
    else {
        return None;
    };
    a.iter()
        .find(|(k, v)| b.get(*k) != Some(v))
        .map(|(k, v)| (k.clone(), v.to_string(), b.get(k).map_or("nothing".into(), |w| w.to_string())))
}
