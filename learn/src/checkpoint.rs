//! The checkpoint folder of every model of the crate (SkySense and the baselines): a folder with
//! `weights.safetensors` (the VarStore), `optimizer.safetensors` (Adam moments and step) and
//! `meta.json` (each model's own metadata: config, normalizer, step, noise-stream position).
//! Loading needs nothing else, and a loaded model continues training exactly as the saved one
//! would have.
//!
//! Folders are written whole under a temporary name beside `dir` and renamed into place
//! ([`atomic::write_folder`]), so a killed process never leaves a half-written checkpoint
//! under its final name: `dir` holds the previous checkpoint, the new one, or (killed between
//! the two renames of a replacement) nothing.

use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::{Path, PathBuf};
use tch::{nn, Tensor};

use crate::atomic;
use crate::error::{LearnError, Result};
use crate::optim::Adam;

const WEIGHTS: &str = "weights.safetensors";
const OPTIMIZER: &str = "optimizer.safetensors";
const META: &str = "meta.json";

fn io(path: PathBuf) -> impl FnOnce(std::io::Error) -> LearnError {
    move |source| LearnError::Io { path, source }
}

/// Names the file of a libtorch error.
pub(crate) fn torch_file(path: PathBuf) -> impl FnOnce(tch::TchError) -> LearnError {
    move |source| LearnError::TorchFile { path, source }
}

/// Writes the folder `dir` atomically ([`atomic::write_folder`]; a previous checkpoint there
/// is replaced): the weights of `vs`, the state of `opt` and `meta` as JSON. Every model of the
/// crate (SkySense and the baselines) is saved this way.
pub(crate) fn write_checkpoint<M: Serialize>(dir: &Path, vs: &nn::VarStore, opt: &Adam, meta: &M) -> Result<()> {
    atomic::write_folder(dir, |dir| {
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
