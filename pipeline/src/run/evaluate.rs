//! Evaluation of a run's methods on target snapshots: each method's views (every receiver alone
//! and fused) at each of its step counts, scored against the truth ([`Evaluated`]), and the fused
//! estimates of every method over a subset of receivers ([`estimates`], for the stress study).

use skysense_learn::{Ensemble, Fusion, Inputs, Method, Sampling, Spread};

use super::classical::classical_prediction;
use super::physics::physics_prediction;
use super::predict::{
    add_uncertainty, calibrate_uncertainty, fused_posterior, predict_views, score_spread, ViewPrediction,
};
use super::{RunConfig, RunData, RunError};
use crate::eval::{Calibration, ErrorStats, MethodResult, Supervision, FUSION_VIEW};

/// One evaluated prediction: its record and the estimates behind it.
#[derive(Debug, Clone)]
pub struct Evaluated {
    /// The record (method, view, steps, statistics, calibration).
    pub result: MethodResult,
    /// The estimates.
    pub prediction: ViewPrediction,
}

/// The step counts a method is evaluated at; the first is its headline.
pub fn steps_of(method: Method, config: &RunConfig) -> Vec<Option<usize>> {
    match method {
        Method::Skysense => config.eval.steps.iter().map(|&s| Some(s)).collect(),
        Method::Ddpm => config.eval.ddpm_steps.iter().map(|&s| Some(s)).collect(),
        _ => vec![None],
    }
}

/// Whether `e` is at its method's headline step count.
pub fn is_headline(e: &Evaluated, config: &RunConfig) -> bool {
    steps_of(e.result.method, config)[0] == e.result.steps
}

/// The record of `prediction` of `method` against `truth`.
fn record(
    config: &RunConfig,
    method: Method,
    prediction: ViewPrediction,
    truth: &[[f64; 3]],
) -> Result<Evaluated, RunError> {
    let calibration = match &prediction.uncertainty {
        Some(u) => Some(Calibration { variance_scale: prediction.variance_scale, ..score_spread(truth, u)? }),
        None => None,
    };
    let backbone = match method {
        Method::FcAeGpr | Method::Classical | Method::Physics | Method::PhysicsTrack => "-".into(),
        // The prior is SkySense's, on the run's backbone.
        _ => config.model.backbone.kind.name().into(),
    };
    // physics-guided's prior is SkySense's, so it was pre-trained where SkySense was.
    let pretrained = config.pretrain.steps > 0 && (method.is_learned() || method == Method::PhysicsGuided);
    let result = MethodResult {
        method,
        backbone,
        supervision: Supervision::of(method, pretrained),
        view: prediction.view.clone(),
        stats: ErrorStats::from_positions(&prediction.positions, truth)?,
        calibration,
        label_fraction: config.label_fraction,
        steps: prediction.steps,
    };
    Ok(Evaluated { result, prediction })
}

/// Evaluates one trained method on the target's test snapshots (views x step counts), with
/// SkySense's uncertainty at its headline step count.
pub fn evaluate_method(config: &RunConfig, data: &RunData, trained: &mut Ensemble) -> Result<Vec<Evaluated>, RunError> {
    let method = trained.method();
    let (test, truth) = data.test_truth();
    let steps = steps_of(method, config);
    eprintln!("[run] evaluating {} on {} test snapshots, steps {:?}", method.name(), test.len(), steps);
    let fusion = config.eval.fusion;
    let mut predictions = predict_views(trained, &data.target, &test, &steps, fusion)?;
    if let (Some(headline), true) = (steps[0], config.eval.hypotheses > 0) {
        let sampling = Sampling { steps: headline, fusion };
        add_uncertainty(trained, &data.target, &test, sampling, config.eval.hypotheses, &mut predictions)?;
        if let (Some(source), false) = (data.sources.first(), data.calibration.is_empty()) {
            let n = config.eval.hypotheses;
            let scales = calibrate_uncertainty(trained, source, &data.calibration, sampling, n, &mut predictions)?;
            for (view, scale) in scales {
                eprintln!(
                    "[run] {} {view}: covariances x {scale:.1}, fitted on {} held-out source snapshots",
                    method.name(),
                    data.calibration.len()
                );
            }
        }
    }
    predictions.into_iter().map(|prediction| record(config, method, prediction, &truth)).collect()
}

/// Evaluates the classical localizer (fused view only) on the target's test snapshots.
pub fn evaluate_classical(config: &RunConfig, data: &RunData) -> Result<Evaluated, RunError> {
    let (test, truth) = data.test_truth();
    eprintln!("[run] evaluating classical on {} test snapshots", test.len());
    let all: Vec<usize> = (0..data.target.receivers.len()).collect();
    let (prediction, unresolved) =
        classical_prediction(&config.classical, data, &test, &all, &data.target.rx_positions)?;
    eprintln!(
        "[run] classical: {unresolved} of {} test snapshots had no fix (placed at the mean labelled position)",
        test.len()
    );
    record(config, Method::Classical, prediction, &truth)
}

/// The physics methods of the run (`physics`, `physics-track`, `physics-guided`, those it has)
/// at the target snapshots `test` with the receivers `taking_part`: each method with its
/// estimates. `prior` is SkySense's fused posterior at `test` (mean and covariance per
/// snapshot), which `physics-guided` needs.
fn physics_estimates(
    config: &RunConfig,
    data: &RunData,
    test: &[usize],
    taking_part: &[usize],
    prior: Option<&[Spread]>,
) -> Result<Vec<(Method, ViewPrediction)>, RunError> {
    let has = |m: Method| config.methods.contains(&m);
    let mut out = Vec::new();
    if has(Method::Physics) || has(Method::PhysicsTrack) {
        let wanted = (has(Method::Physics), has(Method::PhysicsTrack));
        let found = physics_prediction(&data.target_physics, data, test, taking_part, wanted, None)?;
        report_unresolved("physics", found.unresolved, test.len());
        out.extend(found.snapshot.map(|p| (Method::Physics, p)));
        out.extend(found.track.map(|p| (Method::PhysicsTrack, p)));
    }
    if has(Method::PhysicsGuided) {
        let prior = prior.ok_or(RunError::NoPrior)?;
        let guided = physics_prediction(&data.target_physics, data, test, taking_part, (false, true), Some(prior))?;
        report_unresolved("physics-guided", guided.unresolved, test.len());
        out.extend(guided.track.map(|p| (Method::PhysicsGuided, p)));
    }
    Ok(out)
}

/// Prints how many of `total` snapshots the physics localizer left without a fix.
fn report_unresolved(what: &str, (snapshot, track): (usize, usize), total: usize) {
    eprintln!(
        "[run] {what}: {snapshot} (snapshot) and {track} (track) of {total} snapshots without a fix (placed at the mean labelled position)"
    );
}

/// Evaluates the physics methods of the run (fused view only) on the target's test snapshots;
/// `physics-guided` takes its prior from SkySense's fused headline record among `learned`.
pub fn evaluate_physics(config: &RunConfig, data: &RunData, learned: &[Evaluated]) -> Result<Vec<Evaluated>, RunError> {
    let (test, truth) = data.test_truth();
    eprintln!("[run] evaluating the physics localizer on {} test snapshots", test.len());
    let all: Vec<usize> = (0..data.target.receivers.len()).collect();
    let prior = learned
        .iter()
        .find(|e| e.result.method == Method::Skysense && e.result.view == FUSION_VIEW && is_headline(e, config))
        .and_then(|e| e.prediction.uncertainty.as_deref());
    physics_estimates(config, data, &test, &all, prior)?
        .into_iter()
        .map(|(method, prediction)| record(config, method, prediction, &truth))
        .collect()
}

/// Each method's report name and its estimates (m), one per scored snapshot.
pub type Estimates = Vec<(String, Vec<[f64; 3]>)>;

/// Every method's fused estimates (m) at the target snapshots `test` with the receivers
/// `taking_part` (indices into the target's receivers), at each method's headline step count:
/// SkySense once per fusion of `fusions` (`skysense-<fusion>`), the other learned methods with
/// their own fusion, the classical localizer (if the run has it) with the receivers at
/// `rx_positions` (m, the positions it believes), the physics methods (if the run has them) with
/// the receivers of their scene (`physics-guided` with SkySense's fused posterior over the same
/// receivers as its prior).
pub fn estimates(
    config: &RunConfig,
    data: &RunData,
    models: &mut [Ensemble],
    fusions: &[Fusion],
    test: &[usize],
    taking_part: &[usize],
    rx_positions: &[[f64; 3]],
) -> Result<Estimates, RunError> {
    let inputs = Inputs::new(&data.target.frames, test, taking_part);
    let mut out = Vec::new();
    let mut prior = None;
    for trained in models.iter_mut() {
        let method = trained.method();
        let steps = steps_of(method, config)[0].unwrap_or(1);
        if method == Method::Skysense {
            for &fusion in fusions {
                let estimate = trained.predict_with(&inputs, Sampling { steps, fusion })?;
                out.push((format!("skysense-{}", fusion.name()), estimate));
            }
            if config.methods.contains(&Method::PhysicsGuided) {
                let sampling = Sampling { steps, fusion: config.eval.fusion };
                let held_out = data.sources.first().map(|s| (s, data.calibration.as_slice()));
                let n = config.eval.hypotheses;
                prior = fused_posterior(trained, &data.target, test, taking_part, sampling, n, held_out)?;
            }
        } else {
            out.push((method.name().into(), trained.predict(&inputs, steps)?));
        }
    }
    if config.methods.contains(&Method::Classical) {
        let (prediction, unresolved) = classical_prediction(&config.classical, data, test, taking_part, rx_positions)?;
        eprintln!(
            "[run] classical: {unresolved} of {} snapshots without a fix (placed at the mean labelled position)",
            test.len()
        );
        out.push((Method::Classical.name().into(), prediction.positions));
    }
    for (method, prediction) in physics_estimates(config, data, test, taking_part, prior.as_deref())? {
        out.push((method.name().into(), prediction.positions));
    }
    Ok(out)
}
