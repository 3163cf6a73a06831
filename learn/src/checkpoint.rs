//! Checkpoints of a [`ConsistencyModel`] (and, through the same helpers, of every baseline): a
//! folder with `weights.safetensors` (the VarStore),
//! `optimizer.safetensors` (Adam moments and step) and `meta.json` (config, normalizer, step and
//! noise-stream position). Loading needs nothing else, and a loaded model continues training
//! exactly as the saved one would have.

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

/// Writes the folder `dir` (created if needed, files overwritten): the weights of `vs`, the state
/// of `opt` and `meta` as JSON. Every model of the crate (SkySense and the baselines) is saved
/// this way.
pub(crate) fn write_checkpoint<M: Serialize>(dir: &Path, vs: &nn::VarStore, opt: &Adam, meta: &M) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io(dir.to_path_buf()))?;
    vs.save(dir.join(WEIGHTS))?;
    Tensor::write_safetensors(&opt.state(), dir.join(OPTIMIZER))?;
    write_json_file(dir, meta)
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
    vs.load(dir.join(WEIGHTS))?;
    opt.load_state(&Tensor::read_safetensors(dir.join(OPTIMIZER))?);
    Ok(())
}

impl ConsistencyModel {
    /// Writes the checkpoint folder `dir` (created if needed, files overwritten).
    pub fn save(&self, dir: &Path) -> Result<()> {
        let meta = CheckpointMeta { config: self.cfg.clone(), normalizer: self.normalizer, step: self.step, rng: self.rng.state() };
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
