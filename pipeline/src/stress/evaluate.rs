//! One setting's scores: every method's fused estimates over the receivers that take part, on
//! the test corpus' unlabelled snapshots. SkySense is scored once per configured fusion
//! (`skysense-mean`, `skysense-median`, `skysense-inverse-spread`), the other learned methods
//! with their own fusion (the mean over stations), the classical localizer with the surveyed
//! receiver positions.

use serde::Serialize;
use skysense_learn::{Fusion, Sampling, Views};

use super::StressError;
use crate::eval::point_errors;
use crate::run::classical::classical_prediction_with;
use crate::run::corpus::rows;
use crate::run::method::{Method, Trained};
use crate::run::predict::to_points;
use crate::run::report::steps_of;
use crate::run::{RunConfig, RunData};

/// The error of one method in one setting.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodError {
    /// Method (SkySense with its fusion).
    pub method: String,
    /// Root-mean-square 3D error (m), comparable with the bound.
    pub rmse_m: f64,
    /// Mean 3D error (m).
    pub mean_m: f64,
    /// Median 3D error (m).
    pub median_m: f64,
}

impl MethodError {
    /// The errors of `predicted` against `truth` (m).
    pub fn new(method: String, predicted: &[[f64; 3]], truth: &[[f64; 3]]) -> Result<Self, StressError> {
        let mut e: Vec<f64> =
            point_errors(predicted, truth).map_err(crate::run::RunError::from)?.iter().map(|p| p.total_m).collect();
        let n = e.len().max(1) as f64;
        let rmse_m = (e.iter().map(|v| v * v).sum::<f64>() / n).sqrt();
        let mean_m = e.iter().sum::<f64>() / n;
        e.sort_by(f64::total_cmp);
        let median_m = crate::eval::percentile(&e, 0.5).unwrap_or(f64::NAN);
        Ok(Self { method, rmse_m, mean_m, median_m })
    }
}

/// The report name of a SkySense fusion.
pub fn fusion_name(fusion: Fusion) -> &'static str {
    match fusion {
        Fusion::Mean => "mean",
        Fusion::Median => "median",
        Fusion::InverseSpread { .. } => "inverse-spread",
        Fusion::Product { .. } => "product",
    }
}

/// Each method's report name and its estimates (m), one per scored snapshot.
pub type Estimates = Vec<(String, Vec<[f64; 3]>)>;

/// Every method's estimates (m), named as in the report, on the snapshots `test` of the target
/// with the receivers `taking_part` (indices into the target's receivers).
pub fn predict_methods(
    run: &RunConfig,
    fusions: &[Fusion],
    data: &RunData,
    models: &mut [Trained],
    test: &[usize],
    taking_part: &[usize],
) -> Result<Estimates, StressError> {
    let per_bs: Vec<Option<tch::Tensor>> =
        data.target.features.iter().enumerate().map(|(m, h)| taking_part.contains(&m).then(|| rows(h, test))).collect();
    let mut out = Vec::new();
    for trained in models.iter_mut() {
        let method = trained.method();
        let steps = steps_of(method, run)[0].unwrap_or(1);
        match trained {
            Trained::Skysense(model) => {
                let views = Views::new(&per_bs)?;
                for &fusion in fusions {
                    let estimate = to_points(&model.predict_with(&views, Sampling { steps, fusion })?);
                    out.push((format!("skysense-{}", fusion_name(fusion)), estimate));
                }
            }
            Trained::Other(_, model) => {
                let estimate = to_points(&model.predict(&per_bs, steps)?);
                out.push((method.name().into(), estimate));
            }
        }
    }
    if run.methods.contains(&Method::Classical) {
        let (prediction, unresolved) = classical_prediction_with(&run.classical, data, test, taking_part)?;
        eprintln!("[stress] classical: {unresolved} of {} test snapshots without a fix (placed at the mean labelled position)", test.len());
        out.push((Method::Classical.name().into(), prediction.positions));
    }
    Ok(out)
}
