//! Predictions of a trained method on the target's test snapshots: each receiver alone and all
//! receivers fused, for every step count; for SkySense also hypotheses for the uncertainty.

use skysense_learn::{Ensemble, Fusion, Inputs, Sampling, Spread};

use super::corpus::Corpus;
use super::RunError;
use crate::eval::{calibration, median_variance_scale, Calibration, FUSION_VIEW};

/// The estimates of one view (a receiver or the fusion) at one step count.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewPrediction {
    /// A receiver name, or `fusion`.
    pub view: String,
    /// Sampling steps (generative methods), `None` for the regressions.
    pub steps: Option<usize>,
    /// Estimated positions, metres, one per test snapshot.
    pub positions: Vec<[f64; 3]>,
    /// Per-snapshot hypothesis mean and covariance (m, m^2), when hypotheses were drawn.
    pub uncertainty: Option<Vec<Spread>>,
    /// The factor the covariances were multiplied by, fitted on held-out flights
    /// ([`calibrate_uncertainty`]); `None`: raw.
    pub variance_scale: Option<f64>,
}

/// The inputs of every view at the snapshots `test`: each receiver alone, then (with several
/// receivers) all fused.
fn views(target: &Corpus, test: &[usize]) -> Vec<(String, Inputs)> {
    let m = target.receivers.len();
    let mut views: Vec<(String, Inputs)> =
        (0..m).map(|r| (target.receivers[r].clone(), Inputs::new(&target.frames, test, &[r]))).collect();
    if m > 1 {
        let all: Vec<usize> = (0..m).collect();
        views.push((FUSION_VIEW.into(), Inputs::new(&target.frames, test, &all)));
    }
    views
}

/// Every view at every step count of `steps` (`[None]` for methods without steps); SkySense
/// fuses with `fusion`, the other methods with their own.
pub fn predict_views(
    model: &mut Ensemble,
    target: &Corpus,
    test: &[usize],
    steps: &[Option<usize>],
    fusion: Fusion,
) -> Result<Vec<ViewPrediction>, RunError> {
    let mut out = Vec::new();
    for (view, inputs) in views(target, test) {
        for &s in steps {
            let positions = model.predict_with(&inputs, Sampling { steps: s.unwrap_or(1), fusion })?;
            out.push(ViewPrediction {
                view: view.clone(),
                steps: s,
                positions,
                uncertainty: None,
                variance_scale: None,
            });
        }
    }
    Ok(out)
}

/// Adds SkySense's uncertainty (`hypotheses` draws per test snapshot with `sampling`) to the
/// predictions at its step count; other methods draw none.
pub fn add_uncertainty(
    model: &mut Ensemble,
    target: &Corpus,
    test: &[usize],
    sampling: Sampling,
    hypotheses: usize,
    predictions: &mut [ViewPrediction],
) -> Result<(), RunError> {
    for (view, inputs) in views(target, test) {
        let Some(uncertainty) = model.hypotheses(&inputs, hypotheses, sampling)? else { return Ok(()) };
        if let Some(p) = predictions.iter_mut().find(|p| p.view == view && p.steps == Some(sampling.steps)) {
            p.uncertainty = Some(uncertainty);
        }
    }
    Ok(())
}

/// SkySense's fused posterior at the snapshots `test` of `target` with the receivers
/// `taking_part` (indices into its receivers): per snapshot the mean and covariance (m, m^2) of
/// `hypotheses` draws with `sampling`, the covariances scaled as [`calibrate_uncertainty`]
/// scales them, on the snapshots `held_out` of `source` with the same receivers, where given.
/// `None` for a method that draws no hypotheses.
pub fn fused_posterior(
    model: &mut Ensemble,
    target: &Corpus,
    test: &[usize],
    taking_part: &[usize],
    sampling: Sampling,
    hypotheses: usize,
    held_out: Option<(&Corpus, &[usize])>,
) -> Result<Option<Vec<Spread>>, RunError> {
    let inputs = Inputs::new(&target.frames, test, taking_part);
    let Some(mut spread) = model.hypotheses(&inputs, hypotheses, sampling)? else { return Ok(None) };
    if let Some((source, held_out)) = held_out.filter(|(_, h)| !h.is_empty()) {
        let inputs = Inputs::new(&source.frames, held_out, taking_part);
        if let Some(scale) = held_out_scale(model, source, held_out, &inputs, sampling, hypotheses)? {
            scale_covariances(&mut spread, scale);
        }
    }
    Ok(Some(spread))
}

/// The variance scale of SkySense's hypotheses from `inputs` (at the snapshots `held_out` of
/// `corpus`) against the truth there ([`median_variance_scale`]); `None` where no covariance was
/// usable or the method draws no hypotheses.
fn held_out_scale(
    model: &mut Ensemble,
    corpus: &Corpus,
    held_out: &[usize],
    inputs: &Inputs,
    sampling: Sampling,
    hypotheses: usize,
) -> Result<Option<f64>, RunError> {
    let Some(spread) = model.hypotheses(inputs, hypotheses, sampling)? else { return Ok(None) };
    let truth: Vec<[f64; 3]> = held_out.iter().map(|&i| corpus.positions_m[i]).collect();
    let (mean, cov): (Vec<[f64; 3]>, Vec<[[f64; 3]; 3]>) = spread.into_iter().unzip();
    Ok(median_variance_scale(&truth, &mean, &cov)?)
}

/// Multiplies every covariance of `spread` by `scale`.
fn scale_covariances(spread: &mut [Spread], scale: f64) {
    for (_, c) in spread.iter_mut() {
        *c = c.map(|row| row.map(|v| v * scale));
    }
}

/// The calibration of per-snapshot hypothesis means and covariances `spread` against `truth`
/// (m), one each per snapshot.
pub fn score_spread(truth: &[[f64; 3]], spread: &[Spread]) -> Result<Calibration, RunError> {
    let (mean, cov): (Vec<[f64; 3]>, Vec<[[f64; 3]; 3]>) = spread.iter().copied().unzip();
    Ok(calibration(truth, &mean, &cov)?)
}

/// Fits each view's variance scale on the snapshots `held_out` of `corpus` (flights that no stage
/// trained on), with SkySense's `hypotheses` draws and `sampling`: the scale that puts the
/// median squared Mahalanobis distance of the truth there at the chi2_3 median
/// ([`median_variance_scale`]). Multiplies the covariances of the matching `predictions`
/// (same view, same steps) by it and records it; returns (view, scale) per view. A view whose
/// covariances were all unusable keeps its raw ones.
pub fn calibrate_uncertainty(
    model: &mut Ensemble,
    corpus: &Corpus,
    held_out: &[usize],
    sampling: Sampling,
    hypotheses: usize,
    predictions: &mut [ViewPrediction],
) -> Result<Vec<(String, f64)>, RunError> {
    let mut scales = Vec::new();
    for (view, inputs) in views(corpus, held_out) {
        let Some(scale) = held_out_scale(model, corpus, held_out, &inputs, sampling, hypotheses)? else { continue };
        for p in predictions.iter_mut().filter(|p| p.view == view && p.steps == Some(sampling.steps)) {
            if let Some(u) = p.uncertainty.as_mut() {
                scale_covariances(u, scale);
                p.variance_scale = Some(scale);
            }
        }
        scales.push((view, scale));
    }
    Ok(scales)
}
