//! Predictions of a trained model on the target's test snapshots: each receiver alone and all
//! receivers fused, for every inference step count, plus hypotheses for the uncertainty.

use skysense_learn::ConsistencyModel;
use tch::{Kind, Tensor};

use super::corpus::{rows, Corpus};
use crate::eval::FUSION_VIEW;
use super::RunError;

/// The estimates of one view (a receiver or the fusion) at one step count.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewPrediction {
    /// A receiver name, or `fusion`.
    pub view: String,
    /// Inference steps S.
    pub steps: usize,
    /// Estimated positions, metres, one per test snapshot.
    pub positions: Vec<[f64; 3]>,
    /// Per-snapshot hypothesis mean and covariance (m, m^2), when hypotheses were drawn.
    pub uncertainty: Option<Vec<([f64; 3], [[f64; 3]; 3])>>,
}

fn to_points(t: &Tensor) -> Vec<[f64; 3]> {
    let flat: Vec<f64> = Vec::try_from(t.to_kind(Kind::Double).flatten(0, -1)).expect("a float tensor");
    flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

fn to_uncertainty(mean: &Tensor, covariance: &Tensor) -> Vec<([f64; 3], [[f64; 3]; 3])> {
    let means = to_points(mean);
    let cov: Vec<f64> = Vec::try_from(covariance.to_kind(Kind::Double).flatten(0, -1)).expect("a float tensor");
    means
        .into_iter()
        .zip(cov.chunks_exact(9))
        .map(|(m, c)| (m, [[c[0], c[1], c[2]], [c[3], c[4], c[5]], [c[6], c[7], c[8]]]))
        .collect()
}

/// Every view at every step count of `steps`; hypotheses (`hypotheses` draws, at the first step
/// count) where `hypotheses > 0`.
pub fn predict_views(
    model: &mut ConsistencyModel,
    target: &Corpus,
    test: &[usize],
    steps: &[usize],
    hypotheses: usize,
) -> Result<Vec<ViewPrediction>, RunError> {
    let per_receiver: Vec<Tensor> = target.features.iter().map(|h| rows(h, test)).collect();
    let m = per_receiver.len();
    let mut views: Vec<(String, Vec<Option<Tensor>>)> = (0..m)
        .map(|r| {
            let only: Vec<Option<Tensor>> = (0..m).map(|j| (j == r).then(|| per_receiver[j].shallow_clone())).collect();
            (target.receivers[r].clone(), only)
        })
        .collect();
    if m > 1 {
        views.push((FUSION_VIEW.into(), per_receiver.iter().map(|h| Some(h.shallow_clone())).collect()));
    }
    let mut out = Vec::new();
    for (name, inputs) in &views {
        for (i, &s) in steps.iter().enumerate() {
            let positions = to_points(&model.predict(inputs, s)?);
            let uncertainty = if i == 0 && hypotheses > 0 {
                let h = model.sample_hypotheses(inputs, hypotheses, s)?;
                Some(to_uncertainty(&h.mean, &h.covariance))
            } else {
                None
            };
            out.push(ViewPrediction { view: name.clone(), steps: s, positions, uncertainty });
        }
    }
    Ok(out)
}
