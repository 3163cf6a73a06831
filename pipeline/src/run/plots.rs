//! The PNG plots of a run's report: the error CDF of every method's fusion (and SkySense's single
//! receivers) at its headline step count, error versus sampling steps of the generative methods,
//! and a top view of true and fused estimated trajectories with the receivers.

use std::path::Path;

use skysense_learn::Method;

use super::evaluate::{is_headline, Evaluated};
use super::{RunConfig, RunData, RunError};
use crate::eval::{error_cdf_png, point_errors, steps_curve_png, top_view_png, PlotOptions, FUSION_VIEW};

/// Writes `error_cdf.png`, `steps.png` (if a method has steps) and `top_view.png` into `dir`.
pub fn write_plots(
    dir: &Path,
    config: &RunConfig,
    data: &RunData,
    truth: &[[f64; 3]],
    evaluated: &[Evaluated],
) -> Result<(), RunError> {
    let options = PlotOptions { overwrite: true, ..Default::default() };
    let output = |name: &str| RunError::plot(dir.join(name));
    let single = data.target.receivers.len() == 1;
    let shown = |e: &Evaluated| e.result.view == FUSION_VIEW || single;
    let mut cdf: Vec<(String, Vec<f64>)> = Vec::new();
    let mut steps: Vec<(String, Vec<(usize, f64)>)> = Vec::new();
    for e in evaluated {
        let label = format!("{} {}", e.result.method.name(), e.result.view);
        if is_headline(e, config) && (shown(e) || e.result.method == Method::Skysense) {
            let errors_cm = point_errors(&e.prediction.positions, truth)?.iter().map(|p| p.total_m * 100.0).collect();
            cdf.push((label.clone(), errors_cm));
        }
        if let (Some(s), true) = (e.result.steps, shown(e)) {
            match steps.iter_mut().find(|(l, _)| *l == label) {
                Some((_, series)) => series.push((s, e.result.stats.mean_cm)),
                None => steps.push((label, vec![(s, e.result.stats.mean_cm)])),
            }
        }
    }
    let curves: Vec<(&str, &[f64])> = cdf.iter().map(|(l, e)| (l.as_str(), e.as_slice())).collect();
    error_cdf_png(&dir.join("error_cdf.png"), &curves, &options).map_err(output("error_cdf.png"))?;
    for (_, series) in steps.iter_mut() {
        series.sort_by_key(|(s, _)| *s);
    }
    if !steps.is_empty() {
        let series: Vec<(&str, Vec<(usize, f64)>)> = steps.iter().map(|(l, s)| (l.as_str(), s.clone())).collect();
        steps_curve_png(&dir.join("steps.png"), &series, &options).map_err(output("steps.png"))?;
    }
    let estimates: Vec<(String, &[[f64; 3]])> = evaluated
        .iter()
        .filter(|e| {
            is_headline(e, config)
                && shown(e)
                && matches!(
                    e.result.method,
                    Method::Skysense | Method::Discriminative | Method::PhysicsTrack | Method::PhysicsGuided
                )
        })
        .map(|e| (format!("{} {}", e.result.method.name(), e.result.view), e.prediction.positions.as_slice()))
        .collect();
    let estimates: Vec<(&str, &[[f64; 3]])> = estimates.iter().map(|(l, p)| (l.as_str(), *p)).collect();
    let stations: Vec<(&str, [f64; 3])> =
        data.target.receivers.iter().map(String::as_str).zip(data.target.rx_positions.iter().copied()).collect();
    top_view_png(&dir.join("top_view.png"), truth, &estimates, &stations, data.target.tx_position, &options)
        .map_err(output("top_view.png"))?;
    Ok(())
}
