//! Evaluation of a run's model on the target's test split and its report: `report/metrics.json`
//! (every view and step count), `report/table.md` / `report/table.json` (the paper's layout at
//! the headline step count), and PNG plots.

use std::fmt::Write as _;
use std::path::Path;

use skysense_learn::{BackboneKind, ConsistencyModel};

use super::predict::{predict_views, ViewPrediction};
use super::{write_text, RunConfig, RunData, RunError};
use crate::eval::{calibration, ErrorStats};
use crate::eval::{paper_table, MethodResult, Supervision};

/// The backbone's name in reports.
pub fn backbone_name(kind: BackboneKind) -> &'static str {
    match kind {
        BackboneKind::Mlp => "mlp",
        BackboneKind::Cnn => "cnn",
        BackboneKind::Unet => "unet",
    }
}

/// The result record of one view's prediction.
fn result_of(prediction: &ViewPrediction, truth: &[[f64; 3]], config: &RunConfig) -> Result<MethodResult, RunError> {
    let calibration = match &prediction.uncertainty {
        Some(u) => {
            let (mean, cov): (Vec<[f64; 3]>, Vec<[[f64; 3]; 3]>) = u.iter().copied().unzip();
            Some(calibration(truth, &mean, &cov)?)
        }
        None => None,
    };
    Ok(MethodResult {
        method: "skysense".into(),
        backbone: backbone_name(config.model.backbone.kind).into(),
        supervision: if config.pretrain.steps > 0 { Supervision::Semi } else { Supervision::Full },
        view: prediction.view.clone(),
        stats: ErrorStats::from_positions(&prediction.positions, truth)?,
        calibration,
        label_fraction: config.label_fraction,
        steps: Some(prediction.steps),
    })
}

/// An evaluated run: every result record and a short text summary.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// One record per view and step count.
    pub results: Vec<MethodResult>,
    /// The table and one line per view, for the terminal.
    pub summary: String,
}

impl Evaluation {
    /// The headline mean error (cm): fusion if evaluated, else the first receiver, at the first
    /// step count.
    pub fn headline_mean_cm(&self) -> f64 {
        let first = &self.results[0];
        self.results
            .iter()
            .find(|r| r.view == crate::eval::FUSION_VIEW && r.steps == first.steps)
            .unwrap_or(first)
            .stats
            .mean_cm
    }
}

/// Evaluates `model` on the target's test snapshots and writes the report into `out/report`.
pub fn evaluate(config: &RunConfig, data: &RunData, model: &mut ConsistencyModel, out: &Path) -> Result<Evaluation, RunError> {
    let test = data.target.test_indices();
    let truth: Vec<[f64; 3]> = test.iter().map(|&i| data.target.positions_m[i]).collect();
    eprintln!("[run] evaluating {} test snapshots at steps {:?}", test.len(), config.eval.steps);
    let predictions = predict_views(model, &data.target, &test, &config.eval.steps, config.eval.hypotheses)?;
    let results = predictions.iter().map(|p| result_of(p, &truth, config)).collect::<Result<Vec<_>, _>>()?;
    let dir = out.join("report");
    write_text(&dir.join("metrics.json"), &serde_json::to_string_pretty(&results).expect("json"))?;
    let headline: Vec<MethodResult> = results.iter().filter(|r| r.steps == Some(config.eval.steps[0])).cloned().collect();
    let receivers: Vec<&str> = data.target.receivers.iter().map(String::as_str).collect();
    let (markdown, json) = paper_table(&headline, &receivers)?;
    write_text(&dir.join("table.md"), &markdown)?;
    write_text(&dir.join("table.json"), &serde_json::to_string_pretty(&json).expect("json"))?;
    super::plots::write_plots(&dir, data, &truth, &predictions)?;

    let mut summary = markdown;
    for r in &results {
        let _ = write!(
            summary,
            "\n{:>8} S={}: mean {:.1} cm, median {:.1} cm, p90 {:.1} cm (horizontal {:.1}, vertical {:.1})",
            r.view,
            r.steps.unwrap_or(0),
            r.stats.mean_cm,
            r.stats.median_cm,
            r.stats.p90_cm,
            r.stats.horizontal_mean_cm,
            r.stats.vertical_mean_cm
        );
        if let Some(c) = &r.calibration {
            let _ = write!(summary, "; inside 1/2-sigma {:.2}/{:.2} (calibrated {:.2}/{:.2})", c.within_1_sigma, c.within_2_sigma, c.expected_1_sigma, c.expected_2_sigma);
        }
    }
    let _ = write!(summary, "\nreport: {}", dir.display());
    Ok(Evaluation { results, summary })
}

/// Writes `report/label_curve.png` and `report/label_curve.json` from `(fraction, mean_cm)`
/// points of one series.
pub fn write_label_curve(out: &Path, label: &str, points: &[(f64, f64)]) -> Result<(), RunError> {
    let dir = out.join("report");
    let json = serde_json::json!({ "series": label, "points": points.iter().map(|(f, e)| serde_json::json!({"label_fraction": f, "mean_cm": e})).collect::<Vec<_>>() });
    write_text(&dir.join("label_curve.json"), &serde_json::to_string_pretty(&json).expect("json"))?;
    let options = crate::eval::PlotOptions { overwrite: true, ..Default::default() };
    crate::eval::label_curve_png(&dir.join("label_curve.png"), &[(label, points.to_vec())], &options)
        .map_err(|e| RunError::Output { path: dir.join("label_curve.png"), message: e.to_string() })?;
    Ok(())
}

/// Times inference per sample of `model` on the target's test features at batch 1 and 1,024,
/// for every step count, alone (first receiver) and fused; best of 3 after a warm-up. Writes
/// `report/latency.json` and returns a text table.
pub fn write_latency(config: &RunConfig, data: &RunData, model: &mut ConsistencyModel, out: &Path) -> Result<String, RunError> {
    let test = data.target.test_indices();
    let m = data.target.features.len();
    let mut rows = Vec::new();
    let mut text = String::from("| view | steps | batch | latency per sample (us) |\n|---|---:|---:|---:|");
    for batch in [1usize, 1024] {
        let indices: Vec<usize> = (0..batch).map(|i| test[i % test.len()]).collect();
        let per_bs: Vec<tch::Tensor> = data.target.features.iter().map(|h| super::corpus::rows(h, &indices)).collect();
        let alone: Vec<Option<tch::Tensor>> = (0..m).map(|j| (j == 0).then(|| per_bs[0].shallow_clone())).collect();
        let fused: Vec<Option<tch::Tensor>> = per_bs.iter().map(|h| Some(h.shallow_clone())).collect();
        for (view, inputs) in [(data.target.receivers[0].as_str(), &alone), (crate::eval::FUSION_VIEW, &fused)] {
            for &steps in &config.eval.steps {
                let _warm_up = model.predict(inputs, steps)?;
                let best = (0..3)
                    .map(|_| {
                        let t = std::time::Instant::now();
                        model.predict(inputs, steps).map(|_| t.elapsed().as_secs_f64())
                    })
                    .collect::<Result<Vec<f64>, _>>()?
                    .into_iter()
                    .fold(f64::INFINITY, f64::min);
                let us = best / batch as f64 * 1e6;
                let _ = write!(text, "\n| {view} | {steps} | {batch} | {us:.1} |");
                rows.push(serde_json::json!({ "method": "skysense", "view": view, "steps": steps, "batch": batch, "latency_us_per_sample": us }));
            }
        }
    }
    write_text(&out.join("report").join("latency.json"), &serde_json::to_string_pretty(&rows).expect("json"))?;
    Ok(text)
}
