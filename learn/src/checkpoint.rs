//! Checkpoints of a [`ConsistencyModel`]: a folder with `weights.safetensors` (the VarStore),
//! `optimizer.safetensors` (Adam moments and step) and `meta.json` (config, normalizer, step and
//! noise-stream position). Loading needs nothing else, and a loaded model continues training
//! exactly as the saved one would have.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tch::Tensor;

use crate::config::{DeviceChoice, SkySenseConfig};
use crate::error::{LearnError, Result};
use crate::model::ConsistencyModel;
use crate::normalizer::CoordNormalizer;
use crate::rng::{NoiseRng, NoiseRngState};

const WEIGHTS: &str = "weights.safetensors";
const OPTIMIZER: &str = "optimizer.safetensors";
const META: &str = "meta.json";

/// The contents of `meta.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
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

impl ConsistencyModel {
    /// Writes the checkpoint folder `dir` (created if needed, files overwritten).
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(io(dir.to_path_buf()))?;
        self.vs.save(dir.join(WEIGHTS))?;
        Tensor::write_safetensors(&self.opt.state(), dir.join(OPTIMIZER))?;
        let meta = CheckpointMeta { config: self.cfg.clone(), normalizer: self.normalizer, step: self.step, rng: self.rng.state() };
        let path = dir.join(META);
        let json = serde_json::to_string_pretty(&meta).map_err(|source| LearnError::Meta { path: path.clone(), source })?;
        std::fs::write(&path, json).map_err(io(path))
    }

    /// Rebuilds the model saved in `dir` on `device` (overriding the saved device).
    pub fn load(dir: &Path, device: DeviceChoice) -> Result<Self> {
        let path = dir.join(META);
        let text = std::fs::read_to_string(&path).map_err(io(path.clone()))?;
        let mut meta: CheckpointMeta = serde_json::from_str(&text).map_err(|source| LearnError::Meta { path, source })?;
        meta.config.device = device;
        let mut model = ConsistencyModel::new(&meta.config, meta.normalizer)?;
        model.vs.load(dir.join(WEIGHTS))?;
        model.opt.load_state(&Tensor::read_safetensors(dir.join(OPTIMIZER))?);
        model.rng = NoiseRng::from_state(&meta.rng);
        model.step = meta.step;
        Ok(model)
    }
}
