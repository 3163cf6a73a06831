//! One setting's scores: the error of every method's fused estimates ([`crate::run::Run::estimates`])
//! over the receivers that take part, on the test corpus' unlabelled snapshots. SkySense is
//! scored once per configured fusion (`skysense-mean`, `skysense-median`,
//! `skysense-inverse-spread`), the other learned methods with their own fusion (the mean over
//! stations), the classical localizer with the surveyed receiver positions.

use serde::Serialize;

use super::StressError;
use crate::eval::point_errors;

/// The error of one method in one setting.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodError {
    /// Method (SkySense with its fusion).
    pub method: String,
    /// Root-mean-square 3D error (m), comparable with the bound.
    pub rmse_m: f64,
    /// Mean 3D error (m).
    pub mean_m: f64,
    /// Median 3D error (m); `None` without scored snapshots.
    pub median_m: Option<f64>,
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
        let median_m = crate::eval::percentile(&e, 0.5);
        Ok(Self { method, rmse_m, mean_m, median_m })
    }
}
