//! Predictions of a trained method on the target's test snapshots: each receiver alone and all
//! receivers fused, for every step count; for SkySense also hypotheses for the uncertainty.

use skysense_learn::{Fusion, Inputs, Sampling, Spread, Trained};

use super::corpus::Corpus;
use super::RunError;
use crate::eval::{calibration, Calibration, FUSION_VIEW};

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
    model: &mut Trained,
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
    model: &mut Trained,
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

/// The calibration of per-snapshot hypothesis means and covariances `spread` against `truth`
/// (m), one each per snapshot.
pub fn score_spread(truth: &[[f64; 3]], spread: &[Spread]) -> Result<Calibration, RunError> {
    let (mean, cov): (Vec<[f64; 3]>, Vec<[[f64; 3]; 3]>) = spread.iter().copied().unzip();
    Ok(calibration(truth, &mean, &cov)?)
}

/// Fits each view's variance scale on the snapshots `held_out` of `corpus` (flights that no stage
/// trained on), with SkySense's `hypotheses` draws and `sampling`: the mean squared Mahalanobis
/// distance / 3 of the truth there. Multiplies the covariances of the matching `predictions`
/// (same view, same steps) by it and records it; returns (view, scale) per view. A view whose
/// covariances were all unusable keeps its raw ones.
pub fn calibrate_uncertainty(
    model: &mut Trained,
    corpus: &Corpus,
    held_out: &[usize],
    sampling: Sampling,
    hypotheses: usize,
    predictions: &mut [ViewPrediction],
) -> Result<Vec<(String, f64)>, RunError> {
    let truth: Vec<[f64; 3]> = held_out.iter().map(|&i| corpus.positions_m[i]).collect();
    let mut scales = Vec::new();
    for (view, inputs) in views(corpus, held_out) {
        let Some(spread) = model.hypotheses(&inputs, hypotheses, sampling)? else { return Ok(scales) };
        let Some(scale) = score_spread(&truth, &spread)?.variance_ratio else { continue };
        for p in predictions.iter_mut().filter(|p| p.view == view && p.steps == Some(sampling.steps)) {
            if let Some(u) = p.uncertainty.as_mut() {
                for (_, c) in u.iter_mut() {
                    *c = c.map(|row| row.map(|v| v * scale));
                }
                p.variance_scale = Some(scale);
            }
        }
        scales.push((view, scale));
    }
    Ok(scales)
}
