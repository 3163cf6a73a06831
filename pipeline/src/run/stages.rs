//! The stages of a run: stage I (SSL on unlabelled training frames of every corpus), stage II on
//! the simulated corpora with all labels, then fine-tuning on the target's few labels.

use std::path::Path;

use skysense_learn::{ConsistencyModel, CoordNormalizer, EncoderTraining, SkySenseConfig, SslModel};

use super::batches::{LabelledPool, SslSampler};
use super::config::RunConfig;
use super::corpus::Corpus;
use super::RunError;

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
pub fn pretrain(run: &RunConfig, cfg: &SkySenseConfig, corpora: Vec<&Corpus>, path: &Path) -> Result<Option<SslModel>, RunError> {
    if run.pretrain.steps == 0 {
        return Ok(None);
    }
    let Some(sampler) = SslSampler::new(corpora, run.pretrain.segments, run.pretrain.segment_len, run.seed ^ 0x551) else {
        eprintln!("[run] stage I skipped: no flight has {} consecutive training frames", run.pretrain.segment_len);
        return Ok(None);
    };
    let mut ssl = SslModel::new(cfg)?;
    let loss = ssl.pretrain(sampler, run.pretrain.steps)?;
    eprintln!("[run] stage I: {} steps, final SSL loss {loss:.4}", ssl.step());
    ssl.save(path)?;
    Ok(Some(ssl))
}

/// Stage II: on the source corpora with all their training labels (if any), then on the target's
/// `target_labels`; the coordinate normalizer is fitted on every labelled position. Saves the
/// model to `dir`.
pub fn train(
    run: &RunConfig,
    cfg: &SkySenseConfig,
    ssl: Option<&SslModel>,
    sources: &[Corpus],
    target: &Corpus,
    target_labels: &[usize],
    dir: &Path,
) -> Result<ConsistencyModel, RunError> {
    let source_labels: Vec<Vec<usize>> = sources.iter().map(|s| (0..s.snapshots()).filter(|&i| s.train[i]).collect()).collect();
    let source_parts: Vec<(&Corpus, &[usize])> = sources.iter().zip(&source_labels).map(|(c, l)| (c, l.as_slice())).collect();
    let target_part = [(target, target_labels)];
    let mut everything = source_parts.clone();
    everything.push((target, target_labels));
    let normalizer = CoordNormalizer::fit(LabelledPool::new(&everything, 1, 0).positions())?;
    let mut model = ConsistencyModel::new(cfg, normalizer)?;
    if let Some(ssl) = ssl {
        model.load_encoder(ssl)?;
    }
    if !sources.is_empty() && run.train.source_steps > 0 {
        let mut pool = LabelledPool::new(&source_parts, run.train.batch_size, run.seed ^ 0x5c);
        run_steps(&mut model, &mut pool, run.train.source_steps, "stage II on simulated corpora")?;
    }
    let mut pool = LabelledPool::new(&target_part, run.train.batch_size, run.seed ^ 0x7a);
    run_steps(&mut model, &mut pool, run.train.target_steps, "stage II on the target's labels")?;
    model.save(dir)?;
    Ok(model)
}

fn run_steps(model: &mut ConsistencyModel, pool: &mut LabelledPool, steps: u64, what: &'static str) -> Result<(), RunError> {
    let every = (steps / 5).max(1);
    let started = std::time::Instant::now();
    for i in 1..=steps {
        let (h, x0) = pool.batch();
        let loss = model.train_step(&h, &x0)?;
        if !loss.is_finite() {
            return Err(RunError::NonFinite { stage: what, step: i, loss });
        }
        if i % every == 0 || i == steps {
            eprintln!("[run] {what}: step {i}/{steps}, loss {loss:.4}, {:.1} steps/s", i as f64 / started.elapsed().as_secs_f64());
        }
    }
    Ok(())
}
