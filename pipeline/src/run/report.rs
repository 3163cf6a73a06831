//! Evaluation of a run's methods on the target's test split and its report: `report/metrics.json`
//! (every method, view and step count), `report/table.md` / `report/table.json` (the paper's
//! layout at each method's headline step count), `report/estimates.json` (every test snapshot's
//! truth and each headline estimate, with its covariance where the method gives one),
//! `report/mean_predictor.json` (the error of predicting the mean labelled position, the
//! no-learning reference), PNG plots, and optionally latencies.

use std::fmt::Write as _;
use std::path::Path;

use skysense_learn::{Ensemble, Inputs};

use super::evaluate::{is_headline, steps_of, Evaluated};
use super::{write_text, RunConfig, RunData, RunError};
use crate::eval::{paper_table, ErrorStats, MethodResult, FUSION_VIEW};

/// A run's evaluation: every record and a short text summary.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// One record per method, view and step count.
    pub results: Vec<MethodResult>,
    /// The reference of no learning: every test point estimated at the mean labelled position.
    pub mean_predictor: ErrorStats,
    /// The table and one line per result, for the terminal.
    pub summary: String,
}

impl Evaluation {
    /// The headline error statistics of the first method: its fusion if evaluated, else its
    /// first receiver, at its first step count.
    pub fn headline(&self) -> &ErrorStats {
        let first = &self.results[0];
        &self
            .results
            .iter()
            .find(|r| r.method == first.method && r.view == FUSION_VIEW && r.steps == first.steps)
            .unwrap_or(first)
            .stats
    }

    /// The headline mean error (cm) ([`Evaluation::headline`]).
    pub fn headline_mean_cm(&self) -> f64 {
        self.headline().mean_cm
    }
}

/// Writes the report of `evaluated` (all methods) into `out/report`.
pub fn write_report(
    config: &RunConfig,
    data: &RunData,
    evaluated: &[Evaluated],
    out: &Path,
) -> Result<Evaluation, RunError> {
    let dir = out.join("report");
    let results: Vec<MethodResult> = evaluated.iter().map(|e| e.result.clone()).collect();
    write_text(&dir.join("metrics.json"), &serde_json::to_string_pretty(&results).expect("records serialize"))?;
    let headline: Vec<MethodResult> =
        evaluated.iter().filter(|e| is_headline(e, config)).map(|e| e.result.clone()).collect();
    let receivers: Vec<&str> = data.target.receivers.iter().map(String::as_str).collect();
    let (markdown, json) = paper_table(&headline, &receivers)?;
    write_text(&dir.join("table.md"), &markdown)?;
    write_text(&dir.join("table.json"), &serde_json::to_string_pretty(&json).expect("json"))?;
    let (test, truth) = data.test_truth();
    write_estimates(&dir.join("estimates.json"), evaluated, config, &test, &truth)?;
    super::plots::write_plots(&dir, config, data, &truth, evaluated)?;
    let mean_predictor = ErrorStats::from_positions(&vec![data.labelled_mean(); truth.len()], &truth)?;
    write_text(&dir.join("mean_predictor.json"), &serde_json::to_string_pretty(&mean_predictor).expect("json"))?;

    let mut summary = markdown;
    for r in &results {
        let steps = r.steps.map(|s| format!(" S={s}")).unwrap_or_default();
        let _ = write!(
            summary,
            "\n{:>15} {:>7}{steps}: mean {:.1} cm, median {:.1} cm, p90 {:.1} cm (horizontal {:.1}, vertical {:.1})",
            r.method.name(),
            r.view,
            r.stats.mean_cm,
            r.stats.median_cm,
            r.stats.p90_cm,
            r.stats.horizontal_mean_cm,
            r.stats.vertical_mean_cm
        );
        if let Some(c) = &r.calibration {
            let _ = write!(
                summary,
                "; inside 1/2-sigma {:.2}/{:.2} (calibrated {:.2}/{:.2})",
                c.within_1_sigma, c.within_2_sigma, c.expected_1_sigma, c.expected_2_sigma
            );
            if let (Some(nll), Some(ratio)) = (c.mean_nll, c.variance_ratio) {
                let _ = write!(summary, ", NLL {nll:.2} nats, variance ratio {ratio:.1}");
            }
            if let Some(crps) = c.mean_crps_m {
                let _ = write!(summary, ", CRPS {:.1} cm", 100.0 * crps);
            }
            if let Some(scale) = c.variance_scale {
                let _ = write!(summary, " after scaling the covariances by {scale:.1} (held-out flights)");
            }
        }
    }
    let _ = write!(
        summary,
        "\nreference, every test point at the mean labelled position: mean {:.1} cm",
        mean_predictor.mean_cm
    );
    let _ = write!(summary, "\nreport: {}", dir.display());
    Ok(Evaluation { results, mean_predictor, summary })
}

/// One headline prediction in `report/estimates.json`.
#[derive(serde::Serialize)]
struct EstimateRecord<'a> {
    method: &'a str,
    view: &'a str,
    steps: Option<usize>,
    /// Per test snapshot, the estimate (m).
    positions_m: &'a [[f64; 3]],
    /// Per test snapshot, the covariance (m^2) as scored, if the method gives one.
    covariances_m2: Option<Vec<[[f64; 3]; 3]>>,
}

/// Writes every headline prediction of `evaluated` with the test snapshots `test` (corpus
/// indices) and their `truth` (m) to `path`: `{"snapshots", "truth_m", "estimates": [...]}`.
fn write_estimates(
    path: &Path,
    evaluated: &[Evaluated],
    config: &RunConfig,
    test: &[usize],
    truth: &[[f64; 3]],
) -> Result<(), RunError> {
    let estimates: Vec<EstimateRecord> = evaluated
        .iter()
        .filter(|e| is_headline(e, config))
        .map(|e| EstimateRecord {
            method: e.result.method.name(),
            view: &e.prediction.view,
            steps: e.prediction.steps,
            positions_m: &e.prediction.positions,
            covariances_m2: e.prediction.uncertainty.as_ref().map(|u| u.iter().map(|(_, c)| *c).collect()),
        })
        .collect();
    let json = serde_json::json!({ "snapshots": test, "truth_m": truth, "estimates": estimates });
    write_text(path, &serde_json::to_string(&json).expect("estimates serialize"))
}

/// Writes `report/label_curve.png` and `report/label_curve.json` from `(fraction, mean_cm)`
/// points of one series.
pub fn write_label_curve(out: &Path, label: &str, points: &[(f64, f64)]) -> Result<(), RunError> {
    let dir = out.join("report");
    let json = serde_json::json!({ "series": label, "points": points.iter().map(|(f, e)| serde_json::json!({"label_fraction": f, "mean_cm": e})).collect::<Vec<_>>() });
    write_text(&dir.join("label_curve.json"), &serde_json::to_string_pretty(&json).expect("json"))?;
    let options = crate::eval::PlotOptions { overwrite: true, ..Default::default() };
    let png = dir.join("label_curve.png");
    crate::eval::label_curve_png(&png, &[(label, points.to_vec())], &options).map_err(RunError::plot(&png))?;
    Ok(())
}

/// Times inference per sample of every method on the target's test features at batch 1 and
/// 1,024, for each of its step counts, alone (first receiver) and fused; best of 3 after a
/// warm-up. Writes `report/latency.json` and returns a Markdown table.
pub fn write_latency(
    config: &RunConfig,
    data: &RunData,
    models: &mut [Ensemble],
    out: &Path,
) -> Result<String, RunError> {
    let test = data.target.test_indices();
    let m = data.target.receivers.len();
    let all: Vec<usize> = (0..m).collect();
    let mut rows = Vec::new();
    let mut text =
        String::from("| method | view | steps | batch | latency per sample (us) |\n|---|---|---:|---:|---:|");
    for batch in [1usize, 1024] {
        let indices: Vec<usize> = (0..batch).map(|i| test[i % test.len()]).collect();
        let alone = Inputs::new(&data.target.frames, &indices, &[0]);
        let fused = Inputs::new(&data.target.frames, &indices, &all);
        for trained in models.iter_mut() {
            let method = trained.method();
            for (view, inputs) in [(data.target.receivers[0].as_str(), &alone), (FUSION_VIEW, &fused)] {
                for steps in steps_of(method, config) {
                    let _warm_up = trained.predict(inputs, steps.unwrap_or(1))?;
                    let mut best = f64::INFINITY;
                    for _ in 0..3 {
                        let t = std::time::Instant::now();
                        let _estimate = trained.predict(inputs, steps.unwrap_or(1))?;
                        best = best.min(t.elapsed().as_secs_f64());
                    }
                    let us = best / batch as f64 * 1e6;
                    let shown = steps.map(|s| s.to_string()).unwrap_or_else(|| "-".into());
                    let _ = write!(text, "\n| {} | {view} | {shown} | {batch} | {us:.1} |", method.name());
                    rows.push(serde_json::json!({ "method": method.name(), "view": view, "steps": steps, "batch": batch, "latency_us_per_sample": us }));
                }
            }
        }
    }
    write_text(&out.join("report").join("latency.json"), &serde_json::to_string_pretty(&rows).expect("json"))?;
    Ok(text)
}
