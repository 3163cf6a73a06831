//! Checkpoints of a [`ConsistencyModel`] (and, through the same helpers, of every baseline): a
//! folder with `weights.safetensors` (the VarStore),
//! `optimizer.safetensors` (Adam moments and step) and `meta.json` (config, normalizer, step and
//! noise-stream position). Loading needs nothing else, and a loaded model continues training
//! exactly as the saved one would have.
//!
//! Folders are written whole under a hidden temporary name beside `dir` and renamed into place
//! ([`write_folder_atomically`]), so a killed process never leaves a half-written checkpoint
//! under its final name: `dir` holds the previous checkpoint, the new one, or (killed between
//! the two renames of a replacement) nothing.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tch::{nn, Tensor};

use crate::config::{DeviceChoice, SkySenseConfig};
use crate::error::{LearnError, Result};
use crate::model::ConsistencyModel;
use crate::normalizer::CoordNormalizer;
use crate::optim::Adam;
use crate::rng::{NoiseRng, NoiseRngState};

const WEIGHTS: &str = "weights.safetensors";
const OPTIMIZER: &str = "optimizer.safetensors";
const META: &str = "meta.json";

/// The contents of `meta.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointMeta {
    /// The model's configuration.
    pub config: SkySenseConfig,
    /// Coordinate normalization statistics, metres.
    pub normalizer: CoordNormalizer,
    /// Optimizer steps taken.
    pub step: u64,
    /// Position of the model's noise stream.
    pub rng: NoiseRngState,
}

fn io(path: PathBuf) -> impl FnOnce(std::io::Error) -> LearnError {
    move |source| LearnError::Io { path, source }
}

/// Names the file of a libtorch error.
pub(crate) fn torch_file(path: PathBuf) -> impl FnOnce(tch::TchError) -> LearnError {
    move |source| LearnError::TorchFile { path, source }
}

/// A hidden sibling of `dir`: `.<name>.<suffix>`.
fn sibling(dir: &Path, suffix: &str) -> PathBuf {
    let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    dir.with_file_name(format!(".{name}.{suffix}"))
}

fn remove_stale(path: &Path) -> Result<()> {
    match std::fs::remove_dir_all(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(LearnError::Io { path: path.into(), source: e }),
        _ => Ok(()),
    }
}

/// Writes the folder `dir` atomically: `write` fills a fresh folder `.<name>.partial` beside it
/// (the path it is given; created by `write`), which then replaces `dir` by renames (an existing
/// `dir` is moved to `.<name>.old` first and removed after). Leftovers of a killed earlier write
/// are removed first; on an error the partial folder is removed and `dir` is left as it was.
/// One writer per `dir` at a time.
pub fn write_folder_atomically(dir: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let (partial, old) = (sibling(dir, "partial"), sibling(dir, "old"));
    remove_stale(&partial)?;
    remove_stale(&old)?;
    if let Err(e) = write(&partial) {
        let _ = std::fs::remove_dir_all(&partial);
        return Err(e);
    }
    if dir.exists() {
        std::fs::rename(dir, &old).map_err(io(dir.to_path_buf()))?;
    }
    std::fs::rename(&partial, dir).map_err(io(dir.to_path_buf()))?;
    remove_stale(&old)
}

/// Writes the file `path` atomically: `write` writes `.partial-<name>` beside it (the path it is
/// given; the extension is kept, since libtorch picks the format by it), which is then renamed to
/// `path`; on an error it is removed and `path` left as it was.
pub fn write_file_atomically(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let partial = path.with_file_name(format!(".partial-{name}"));
    if let Err(e) = write(&partial) {
        let _ = std::fs::remove_file(&partial);
        return Err(e);
    }
    std::fs::rename(&partial, path).map_err(io(path.to_path_buf()))
}

/// Writes the folder `dir` atomically ([`write_folder_atomically`]; a previous checkpoint there
/// is replaced): the weights of `vs`, the state of `opt` and `meta` as JSON. Every model of the
/// crate (SkySense and the baselines) is saved this way.
pub(crate) fn write_checkpoint<M: Serialize>(dir: &Path, vs: &nn::VarStore, opt: &Adam, meta: &M) -> Result<()> {
    write_folder_atomically(dir, |dir| {
        std::fs::create_dir_all(dir).map_err(io(dir.to_path_buf()))?;
        let (weights, optimizer) = (dir.join(WEIGHTS), dir.join(OPTIMIZER));
        vs.save(&weights).map_err(torch_file(weights))?;
        Tensor::write_safetensors(&opt.state(), &optimizer).map_err(torch_file(optimizer))?;
        write_json_file(dir, meta)
    })
}

/// Writes `meta` as `meta.json` into the folder `dir` (created if needed).
pub(crate) fn write_json_file<M: Serialize>(dir: &Path, meta: &M) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io(dir.to_path_buf()))?;
    let path = dir.join(META);
    let json = serde_json::to_string_pretty(meta).map_err(|source| LearnError::Meta { path: path.clone(), source })?;
    std::fs::write(&path, json).map_err(io(path))
}

/// Reads `meta.json` of the checkpoint folder `dir`.
pub(crate) fn read_meta<M: DeserializeOwned>(dir: &Path) -> Result<M> {
    let path = dir.join(META);
    let text = std::fs::read_to_string(&path).map_err(io(path.clone()))?;
    serde_json::from_str(&text).map_err(|source| LearnError::Meta { path, source })
}

/// Loads the weights and optimizer state of the checkpoint folder `dir` into a model built
/// from its metadata.
pub(crate) fn read_weights(dir: &Path, vs: &mut nn::VarStore, opt: &mut Adam) -> Result<()> {
    let (weights, optimizer) = (dir.join(WEIGHTS), dir.join(OPTIMIZER));
    vs.load(&weights).map_err(torch_file(weights))?;
    opt.load_state(&Tensor::read_safetensors(&optimizer).map_err(torch_file(optimizer))?);
    Ok(())
}

impl ConsistencyModel {
    /// Writes the checkpoint folder `dir` atomically (a previous checkpoint there is replaced).
    pub fn save(&self, dir: &Path) -> Result<()> {
        let meta = CheckpointMeta {
            config: self.cfg.clone(),
            normalizer: self.normalizer,
            step: self.step,
            rng: self.rng.state(),
        };
        write_checkpoint(dir, &self.vs, &self.opt, &meta)
    }

    /// Rebuilds the model saved in `dir` on `device` (overriding the saved device).
    pub fn load(dir: &Path, device: DeviceChoice) -> Result<Self> {
        let mut meta: CheckpointMeta = read_meta(dir)?;
        meta.config.device = device;
        let mut model = ConsistencyModel::new(&meta.config, meta.normalizer)?;
        read_weights(dir, &mut model.vs, &mut model.opt)?;
        model.rng = NoiseRng::from_state(&meta.rng);
        model.step = meta.step;
        Ok(model)
    }
}
