//! The PNG plots of a run's report: error CDF per view at the headline step count, error versus
//! inference steps, and a top view of true and fused estimated trajectories with the receivers.

use std::path::Path;

use super::predict::ViewPrediction;
use super::{RunData, RunError};
use crate::eval::point_errors;
use crate::eval::{FUSION_VIEW, error_cdf_png, steps_curve_png, top_view_png, PlotError, PlotOptions};

/// Writes `error_cdf.png`, `steps.png` and `top_view.png` into `dir` (replacing earlier ones).
pub fn write_plots(dir: &Path, data: &RunData, truth: &[[f64; 3]], predictions: &[ViewPrediction]) -> Result<(), RunError> {
    let options = PlotOptions { overwrite: true, ..Default::default() };
    let headline = predictions.first().map(|p| p.steps).unwrap_or(1);
    let mut cdf: Vec<(String, Vec<f64>)> = Vec::new();
    let mut steps: Vec<(String, Vec<(usize, f64)>)> = Vec::new();
    for p in predictions {
        let errors_cm: Vec<f64> = point_errors(&p.positions, truth)?.iter().map(|e| e.total_m * 100.0).collect();
        let mean = errors_cm.iter().sum::<f64>() / errors_cm.len().max(1) as f64;
        let label = format!("SkySense {}", p.view);
        match steps.iter_mut().find(|(v, _)| *v == label) {
            Some((_, series)) => series.push((p.steps, mean)),
            None => steps.push((label.clone(), vec![(p.steps, mean)])),
        }
        if p.steps == headline {
            cdf.push((label, errors_cm));
        }
    }
    let output = |name: &'static str| move |e: PlotError| RunError::Output { path: dir.join(name), message: e.to_string() };
    let curves: Vec<(&str, &[f64])> = cdf.iter().map(|(l, e)| (l.as_str(), e.as_slice())).collect();
    error_cdf_png(&dir.join("error_cdf.png"), &curves, &options).map_err(output("error_cdf.png"))?;
    let series: Vec<(&str, Vec<(usize, f64)>)> = steps.iter().map(|(l, s)| (l.as_str(), s.clone())).collect();
    steps_curve_png(&dir.join("steps.png"), &series, &options).map_err(output("steps.png"))?;
    let shown = if predictions.iter().any(|p| p.view == FUSION_VIEW) { FUSION_VIEW } else { data.target.receivers[0].as_str() };
    let estimate = predictions.iter().find(|p| p.steps == headline && p.view == shown).map(|p| p.positions.as_slice()).unwrap_or(&[]);
    let label = format!("SkySense {shown}");
    let stations: Vec<(&str, [f64; 3])> = data.target.receivers.iter().map(String::as_str).zip(data.target.rx_positions.iter().copied()).collect();
    top_view_png(&dir.join("top_view.png"), truth, &[(label.as_str(), estimate)], &stations, data.target.tx_position, &options)
        .map_err(output("top_view.png"))?;
    Ok(())
}
