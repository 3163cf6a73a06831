//! Predictions of a trained method on the target's test snapshots: each receiver alone and all
//! receivers fused, for every step count; for SkySense also hypotheses for the uncertainty.

use skysense_learn::{Fusion, Inputs, Sampling, Spread, Trained};

use super::corpus::Corpus;
use super::RunError;
use crate::eval::FUSION_VIEW;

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
            out.push(ViewPrediction { view: view.clone(), steps: s, positions, uncertainty: None });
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
