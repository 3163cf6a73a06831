//! `skysense synth --merge`: joins the manifests of the n shards of one corpus into the
//! `manifest.json` a single run writes, after checking that they describe the same corpus,
//! that every shard 0..n is present once and finished, and that every file matches its
//! checksum. Shards written to other folders are copied into the output folder.

use std::path::{Path, PathBuf};

use super::manifest::{first_difference, Manifest, FORMAT};
use super::{Shard, SynthError};
use skysense_learn::atomic::AtomicPath;

fn shard_manifests(dir: &Path) -> Result<Vec<PathBuf>, SynthError> {
    let io = |source| SynthError::Io { path: dir.to_path_buf(), source };
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let path = entry.map_err(io)?.path();
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if name.starts_with("manifest-shard-") && name.ends_with(".json") {
            found.push(path);
        }
    }
    found.sort();
    Ok(found)
}

fn copy_verified(from: &Path, to: &Path, entry: &super::FileEntry) -> Result<(), SynthError> {
    if entry.matches_in(to.parent().unwrap_or(Path::new("."))) {
        return Ok(());
    }
    let out = AtomicPath::new(to, true)?;
    std::fs::copy(from, out.temp_path()).map_err(|source| SynthError::Io { path: from.to_path_buf(), source })?;
    out.commit()?;
    Ok(())
}

/// Merges the shard manifests found in `out` and in `sources` into `out/manifest.json`,
/// copying shard files from `sources` into `out`. Returns the merged manifest.
pub fn merge(out: &Path, sources: &[PathBuf]) -> Result<Manifest, SynthError> {
    std::fs::create_dir_all(out).map_err(|source| SynthError::Io { path: out.to_path_buf(), source })?;
    let mut dirs = vec![out.to_path_buf()];
    dirs.extend(sources.iter().filter(|s| s.as_path() != out).cloned());
    let mut shards: Vec<(PathBuf, PathBuf, Manifest)> = Vec::new();
    for dir in &dirs {
        for path in shard_manifests(dir)? {
            let manifest = Manifest::read(&path)?;
            shards.push((dir.clone(), path, manifest));
        }
    }
    let Some((_, first_path, first)) = shards.first() else {
        let listed: Vec<String> = dirs.iter().map(|d| d.display().to_string()).collect();
        return Err(SynthError::Merge(format!("no `manifest-shard-<i>-of-<n>.json` in {}", listed.join(", "))));
    };
    let count = first.shard.count;
    let mut seen = vec![None; count];
    for (_, path, m) in &shards {
        if let Some((field, a, b)) = first_difference(&first.corpus, &m.corpus) {
            return Err(SynthError::Merge(format!(
                "{} and {} describe different corpora: `{field}` is {a} and {b}",
                first_path.display(),
                path.display()
            )));
        }
        if m.shard.count != count {
            return Err(SynthError::Merge(format!(
                "{} is a shard of {}, expected of {count}",
                path.display(),
                m.shard.count
            )));
        }
        if let Some(other) = seen[m.shard.index].replace(path.clone()) {
            return Err(SynthError::Merge(format!(
                "shard {} appears twice: {} and {}",
                m.shard,
                other.display(),
                path.display()
            )));
        }
        let owned: Vec<usize> = (0..m.corpus.flights).filter(|i| m.shard.owns(*i)).collect();
        let missing: Vec<String> =
            owned.iter().filter(|i| !m.flights.iter().any(|f| f.index == **i)).map(|i| i.to_string()).collect();
        if !missing.is_empty() {
            return Err(SynthError::Merge(format!(
                "{}: shard {} is unfinished, flights {} missing (rerun it to resume)",
                path.display(),
                m.shard,
                missing.join(", ")
            )));
        }
    }
    if let Some(absent) = seen.iter().position(Option::is_none) {
        return Err(SynthError::Merge(format!("shard {absent}/{count} is missing")));
    }
    let mut flights = Vec::new();
    for (dir, path, m) in &shards {
        for flight in &m.flights {
            for file in &flight.files {
                if !file.matches_in(dir) {
                    return Err(SynthError::Merge(format!(
                        "{}: `{}` is missing or does not match its checksum in {}",
                        path.display(),
                        file.name,
                        dir.display()
                    )));
                }
                copy_verified(&dir.join(&file.name), &out.join(&file.name), file)?;
            }
            flights.push(flight.clone());
        }
    }
    flights.sort_by_key(|f| f.index);
    let merged = Manifest {
        format: FORMAT.into(),
        corpus: first.corpus.clone(),
        versions: first.versions.clone(),
        shard: Shard::default(),
        flights,
    };
    merged.write(&out.join(Shard::default().manifest_name()))?;
    Ok(merged)
}
