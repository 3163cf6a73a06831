//! Resumable stage II: every `train.checkpoint_every` steps a method's model is saved, with the
//! stage II step it reached, into `checkpoints/<method>-resume` (atomically, like every
//! checkpoint); a re-run of the same run into the same folder continues from there. Batches are
//! drawn per (seed, step) ([`skysense_learn::data::step_rng`]) and the model's checkpoint holds its
//! optimizer state and noise-stream position, so the resumed run ends with the same weights as an
//! uninterrupted one (on the CPU, with the same thread count).
//!
//! The folder holds the method's checkpoint files and `resume.json`: the method, the step and
//! what identifies the run (the resolved run file, the number of source corpora, whether stage I
//! weights were used, the target's labels). A state of another run is ignored, with a message.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use skysense_learn::atomic::write_folder;
use skysense_learn::{DeviceChoice, LearnError, Method, Trained};

use super::RunError;

const STATE: &str = "resume.json";

/// The contents of `resume.json`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ResumeState {
    method: Method,
    step: u64,
    run: serde_json::Value,
}

/// Where and for which run a method's resume state is kept.
#[derive(Debug)]
pub struct Resume {
    dir: PathBuf,
    method: Method,
    run: serde_json::Value,
}

/// The resume folder of the stage II checkpoint folder `checkpoint`: `<checkpoint>-resume`.
pub fn resume_path(checkpoint: &Path) -> PathBuf {
    let name = checkpoint.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    checkpoint.with_file_name(format!("{name}-resume"))
}

impl Resume {
    /// The resume state of `method` beside its checkpoint folder `checkpoint`, for the run
    /// identified by `run` (any JSON that differs between runs that must not share a state).
    pub fn new(checkpoint: &Path, method: Method, run: serde_json::Value) -> Self {
        Self { dir: resume_path(checkpoint), method, run }
    }

    /// The saved model and the stage II steps it has taken, if this run left a state; `None`
    /// when there is none or it belongs to another run (then it is ignored, with a message).
    pub fn load(&self, device: DeviceChoice) -> Result<Option<(Trained, u64)>, RunError> {
        let path = self.dir.join(STATE);
        let text = match std::fs::read_to_string(&path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(RunError::Io { path, source }),
        };
        let state: ResumeState =
            serde_json::from_str(&text).map_err(|source| RunError::Json { path: path.clone(), source })?;
        if state.method != self.method || state.run != self.run {
            eprintln!("[run] {}: ignoring {}: it was saved by another run", self.method.name(), self.dir.display());
            return Ok(None);
        }
        let model = Trained::load(self.method, &self.dir, device)?;
        Ok(Some((model, state.step)))
    }

    /// Saves `model`, which has taken `step` stage II steps, as the resume state (replacing the
    /// previous one atomically).
    pub fn save(&self, model: &mut Trained, step: u64) -> Result<(), RunError> {
        let state = ResumeState { method: self.method, step, run: self.run.clone() };
        let json = serde_json::to_string_pretty(&state).expect("resume state serializes");
        write_folder(&self.dir, |dir| {
            model.save(dir)?;
            let path = dir.join(STATE);
            std::fs::write(&path, &json).map_err(|source| LearnError::Io { path, source })
        })?;
        Ok(())
    }

    /// Removes the resume state (once the final checkpoint is written).
    pub fn clear(&self) -> Result<(), RunError> {
        remove_folder(&self.dir)
    }
}

/// Removes the folder `dir` if it exists.
pub fn remove_folder(dir: &Path) -> Result<(), RunError> {
    match std::fs::remove_dir_all(dir) {
        Err(source) if source.kind() != std::io::ErrorKind::NotFound => Err(RunError::Io { path: dir.into(), source }),
        _ => Ok(()),
    }
}
