//! Predictions of a trained method on the target's test snapshots: each receiver alone and all
//! receivers fused, for every step count; for SkySense also hypotheses for the uncertainty.

use skysense_learn::baselines::Localizer;
use skysense_learn::ConsistencyModel;
use tch::{Kind, Tensor};

use super::corpus::{rows, Corpus};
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

pub(crate) fn to_points(t: &Tensor) -> Vec<[f64; 3]> {
    let flat: Vec<f64> = Vec::try_from(t.to_kind(Kind::Double).flatten(0, -1)).expect("a float tensor");
    flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

/// One snapshot's hypothesis mean (m) and covariance (m^2).
pub type Spread = ([f64; 3], [[f64; 3]; 3]);

fn to_uncertainty(mean: &Tensor, covariance: &Tensor) -> Vec<Spread> {
    let cov: Vec<f64> = Vec::try_from(covariance.to_kind(Kind::Double).flatten(0, -1)).expect("a float tensor");
    to_points(mean)
        .into_iter()
        .zip(cov.chunks_exact(9))
        .map(|(m, c)| (m, [[c[0], c[1], c[2]], [c[3], c[4], c[5]], [c[6], c[7], c[8]]]))
        .collect()
}

/// The inputs of every view: each receiver alone, then (with several receivers) all fused.
fn views(target: &Corpus, test: &[usize]) -> Vec<(String, Vec<Option<Tensor>>)> {
    let per_receiver: Vec<Tensor> = target.features.iter().map(|h| rows(h, test)).collect();
    let m = per_receiver.len();
    let mut views: Vec<(String, Vec<Option<Tensor>>)> = (0..m)
        .map(|r| {
            (target.receivers[r].clone(), (0..m).map(|j| (j == r).then(|| per_receiver[j].shallow_clone())).collect())
        })
        .collect();
    if m > 1 {
        views.push((FUSION_VIEW.into(), per_receiver.iter().map(|h| Some(h.shallow_clone())).collect()));
    }
    views
}

/// Every view at every step count of `steps` (`[None]` for methods without steps).
pub fn predict_views(
    model: &mut dyn Localizer,
    target: &Corpus,
    test: &[usize],
    steps: &[Option<usize>],
) -> Result<Vec<ViewPrediction>, RunError> {
    let mut out = Vec::new();
    for (view, inputs) in views(target, test) {
        for &s in steps {
            let positions = to_points(&model.predict(&inputs, s.unwrap_or(1))?);
            out.push(ViewPrediction { view: view.clone(), steps: s, positions, uncertainty: None });
        }
    }
    Ok(out)
}

/// Adds SkySense's uncertainty (`hypotheses` noise draws per test snapshot) to the predictions
/// at the headline step count `steps`.
pub fn add_uncertainty(
    model: &mut ConsistencyModel,
    target: &Corpus,
    test: &[usize],
    steps: usize,
    hypotheses: usize,
    predictions: &mut [ViewPrediction],
) -> Result<(), RunError> {
    for (view, inputs) in views(target, test) {
        let h = model.sample_hypotheses(&inputs, hypotheses, steps)?;
        let uncertainty = to_uncertainty(&h.mean, &h.covariance);
        if let Some(p) = predictions.iter_mut().find(|p| p.view == view && p.steps == Some(steps)) {
            p.uncertainty = Some(uncertainty);
        }
    }
    Ok(())
}
