//! The stages of a run: stage I (SSL on unlabelled training frames of every corpus), stage II of
//! each method on the simulated corpora with all labels, then fine-tuning on the target's few
//! labels.

use std::path::Path;

use skysense_learn::{EncoderTraining, Inputs, LabelledPool, Method, SkySenseConfig, SslModel, SslSampler, Trained};

use super::config::RunConfig;
use super::corpus::Corpus;
use super::resume::{remove_folder, Resume};
use super::RunError;
use crate::eval::ErrorStats;

/// The learner's config for this run: input width from the data; the encoder trains from scratch
/// when stage I is skipped (a near-frozen random encoder would be meaningless); the curriculum
/// spans both stage II phases.
pub fn model_config(run: &RunConfig, feature_len: usize, with_source: bool, with_ssl: bool) -> SkySenseConfig {
    let mut cfg = run.model.clone();
    cfg.encoder.input_dim = feature_len as i64;
    cfg.train.batch_size = run.train.batch_size;
    cfg.train.steps = run.train.target_steps + if with_source { run.train.source_steps } else { 0 };
    if !with_ssl {
        cfg.train.encoder = EncoderTraining::Scratch;
    }
    cfg
}

/// Stage I over the training frames of `corpora`; saves the weights to `path`. `None` when the run
/// asks for no pre-training or no flight is long enough for one segment.
pub fn pretrain(
    run: &RunConfig,
    cfg: &SkySenseConfig,
    corpora: Vec<&Corpus>,
    path: &Path,
) -> Result<Option<SslModel>, RunError> {
    if run.pretrain.steps == 0 {
        return Ok(None);
    }
    let frames = corpora.iter().map(|c| &c.frames).collect();
    let Some(sampler) = SslSampler::new(frames, run.pretrain.segments, run.pretrain.segment_len, run.seed ^ 0x551)
    else {
        eprintln!("[run] stage I skipped: no flight has {} consecutive training frames", run.pretrain.segment_len);
        return Ok(None);
    };
    let mut ssl = SslModel::new(cfg)?;
    if let Some(loss) = ssl.pretrain(sampler, run.pretrain.steps)? {
        eprintln!("[run] stage I: {} steps, final SSL loss {loss:.4}", ssl.step());
    }
    ssl.save(path)?;
    Ok(Some(ssl))
}

/// Unlabelled batches (all receivers' training frames of `corpora`; their positions unused), for
/// SSLUL's reconstruction stage.
fn unlabelled_batches(corpora: &[&Corpus], batch_size: usize, seed: u64) -> LabelledPool {
    let parts: Vec<(&Corpus, Vec<usize>)> =
        corpora.iter().map(|c| (*c, (0..c.snapshots()).filter(|&i| c.frames.train[i]).collect())).collect();
    let borrowed: Vec<(&skysense_learn::Frames, &[usize])> =
        parts.iter().map(|(c, l)| (&c.frames, l.as_slice())).collect();
    LabelledPool::new(&borrowed, batch_size, seed)
}

/// Stage II of `method`: on the source corpora with all their labels (if any), then on
/// the target's `target_labels` (mixed with the sources' by `train.target_mix`); the coordinate
/// normalizer is fitted on every labelled position. Every `train.validate_every` steps the fused
/// error at the first source corpus' `held_out` snapshots is printed. Saves the model to `dir`
/// (an earlier checkpoint there is removed first, so a failed run leaves none). Every
/// `train.checkpoint_every` steps the model is saved for resumption ([`super::resume`]); a state
/// left by a killed run of the same run is resumed.
#[allow(clippy::too_many_arguments)]
pub fn train(
    method: Method,
    run: &RunConfig,
    cfg: &SkySenseConfig,
    ssl: Option<&SslModel>,
    sources: &[Corpus],
    target: &Corpus,
    target_labels: &[usize],
    held_out: &[usize],
    dir: &Path,
) -> Result<Trained, RunError> {
    let source_labels: Vec<Vec<usize>> =
        sources.iter().map(|s| (0..s.snapshots()).filter(|&i| s.frames.train[i]).collect()).collect();
    let source_parts: Vec<(&skysense_learn::Frames, &[usize])> =
        sources.iter().zip(&source_labels).map(|(c, l)| (&c.frames, l.as_slice())).collect();
    let target_part = [(&target.frames, target_labels)];
    let mut everything = source_parts.clone();
    everything.push((&target.frames, target_labels));
    let normalizer = LabelledPool::new(&everything, 1, 0).normalizer()?;
    let source_steps = if sources.is_empty() { 0 } else { run.train.source_steps };
    let identity =
        serde_json::json!({ "run": run, "sources": sources.len(), "ssl": ssl.is_some(), "labels": target_labels });
    let resume = Resume::new(dir, method, identity);
    remove_folder(dir)?;
    let (mut model, done) = match resume.load(run.model.device)? {
        Some((model, done)) => {
            eprintln!("[run] {}: resuming stage II after step {done}", method.name());
            (model, done)
        }
        None => {
            let corpora: Vec<&Corpus> = sources.iter().chain(std::iter::once(target)).collect();
            let mut unlabelled = unlabelled_batches(&corpora, run.train.batch_size, run.seed ^ 0xae);
            (Trained::new(method, cfg, &run.baselines, normalizer, ssl, &mut unlabelled, run.pretrain.steps)?, 0)
        }
    };
    let validation = match sources.first() {
        Some(source) if run.train.validate_every > 0 && !held_out.is_empty() => {
            Some(Validation::new(source, held_out, run.train.validate_every))
        }
        _ => None,
    };
    let steps = StageTwo {
        method,
        resume: &resume,
        done,
        every: run.train.checkpoint_every,
        total: source_steps + run.train.target_steps,
        validation,
    };
    let source_pool = |seed: u64| LabelledPool::new(&source_parts, run.train.batch_size, seed);
    if source_steps > 0 {
        let pool = source_pool(run.seed ^ 0x5c).augmented(run.train.augmentation());
        steps.run(&mut model, &pool, "simulated corpora", 0, source_steps)?;
    }
    let mut pool = LabelledPool::new(&target_part, run.train.batch_size, run.seed ^ 0x7a);
    if run.train.target_mix > 0.0 && source_steps > 0 {
        pool = pool.mixed_with(source_pool(0), run.train.target_mix);
    }
    let pool = pool.augmented(run.train.augmentation());
    steps.run(&mut model, &pool, "the target's labels", source_steps, run.train.target_steps)?;
    model.finish_training(&LabelledPool::new(&target_part, 1, 0))?;
    model.save(dir)?;
    resume.clear()?;
    Ok(model)
}

/// The step bookkeeping of one method's stage II: `total` steps over both phases, the first
/// `done` already taken (a resumed run), a resume state every `every` steps (0: never), the
/// held-out error printed every `validation.every` steps.
struct StageTwo<'a> {
    method: Method,
    resume: &'a Resume,
    done: u64,
    every: u64,
    total: u64,
    validation: Option<Validation<'a>>,
}

/// Snapshots held out of training (at most [`Validation::MAX_SNAPSHOTS`] of them, evenly spread)
/// on which a model's fused one-step error is measured during stage II.
struct Validation<'a> {
    source: &'a Corpus,
    snapshots: Vec<usize>,
    every: u64,
}

impl<'a> Validation<'a> {
    /// Enough snapshots for a curve (the error's standard error is a few percent) at a cost of
    /// a fraction of a second per check.
    const MAX_SNAPSHOTS: usize = 512;

    fn new(source: &'a Corpus, held_out: &[usize], every: u64) -> Self {
        let stride = held_out.len().div_ceil(Self::MAX_SNAPSHOTS);
        Self { source, snapshots: held_out.iter().copied().step_by(stride).collect(), every }
    }

    /// The model's mean fused 3D error (m) at the held-out snapshots, one sampling step.
    fn error(&self, model: &mut Trained) -> Result<f64, RunError> {
        let all: Vec<usize> = (0..self.source.receivers.len()).collect();
        let inputs = Inputs::new(&self.source.frames, &self.snapshots, &all);
        let truth: Vec<[f64; 3]> = self.snapshots.iter().map(|&i| self.source.positions_m[i]).collect();
        Ok(ErrorStats::from_positions(&model.predict(&inputs, 1)?, &truth)?.mean_cm / 100.0)
    }
}

impl StageTwo<'_> {
    /// The phase of `steps` steps on `pool` (named `on` in messages) that follows `offset` steps
    /// of earlier phases; batch i of the phase is `pool.batch(i)`. Stops at a non-finite loss
    /// before anything is saved for that state.
    fn run(
        &self,
        model: &mut Trained,
        pool: &LabelledPool,
        on: &'static str,
        offset: u64,
        steps: u64,
    ) -> Result<(), RunError> {
        let log_every = (steps / 5).max(1);
        let first = self.done.saturating_sub(offset) + 1;
        let started = std::time::Instant::now();
        for batch in first..=steps {
            let step = offset + batch;
            let loss = model.train_step(&pool.batch(batch))?;
            if !loss.is_finite() {
                return Err(RunError::NonFinite { stage: self.method.name(), on, batch, step, loss });
            }
            // Before the resume state: the check draws from the model's noise stream, which the
            // state must hold as an uninterrupted run has it after this step.
            if let Some(validation) = self.validation.as_ref().filter(|v| step.is_multiple_of(v.every)) {
                let error = validation.error(model)?;
                eprintln!("[run] {}: step {step}, error on the held-out flights {error:.2} m", self.method.name());
            }
            if step.checked_rem(self.every) == Some(0) && step < self.total {
                self.resume.save(model, step)?;
            }
            if batch % log_every == 0 || batch == steps {
                let rate = (batch + 1 - first) as f64 / started.elapsed().as_secs_f64();
                eprintln!(
                    "[run] {} on {on}: step {batch}/{steps}, loss {loss:.4}, {rate:.1} steps/s",
                    self.method.name()
                );
            }
        }
        Ok(())
    }
}
