//! The sweep's report: `table.md` and `table.json` (one row per setting: the bound and every
//! method's RMSE) and `errors.png` (RMSE versus the knob's value, one line per method and the
//! bound, log y).

use skysense_dsp::Named;
use std::fmt::Write as _;
use std::path::Path;

use plotters::prelude::*;
use serde::Serialize;

use super::bound::BoundSummary;
use super::knob::Knob;
use super::score::MethodError;
use super::StressError;
use crate::eval::plots::{chart, check_values, draw_curves, legend, render};
use crate::eval::{PlotError, PlotOptions};
use skysense_learn::atomic::write_bytes;

/// One setting's row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// The knob's value as given.
    pub value: String,
    /// Its position on the curve's x axis.
    pub x: f64,
    /// Test snapshots scored.
    pub test_snapshots: usize,
    /// The CRB over the test positions.
    pub bound: BoundSummary,
    /// Every method's errors.
    pub methods: Vec<MethodError>,
    /// Mean ambiguity score per receiver (m), `(name, score)`.
    pub ambiguity_m: Vec<(String, f64)>,
}

/// The Markdown table of `rows`.
pub fn markdown(knob: Knob, rows: &[Row]) -> String {
    let methods: Vec<&str> =
        rows.first().map(|r| r.methods.iter().map(|m| m.method.as_str()).collect()).unwrap_or_default();
    let mut text = format!("| {} | bound RMSE (m) |", knob.name());
    for m in &methods {
        let _ = write!(text, " {m} RMSE (m) |");
    }
    text.push_str("\n|---|---:|");
    text.push_str(&"---:|".repeat(methods.len()));
    for r in rows {
        let bound = match r.bound.rmse_m {
            Some(b) if r.bound.unbounded == 0 => format!("{b:.3}"),
            Some(b) => format!("{b:.3} ({} of {} unbounded)", r.bound.unbounded, r.bound.positions),
            None => "unbounded".into(),
        };
        let _ = write!(text, "\n| {} | {bound} |", r.value);
        for m in &r.methods {
            let _ = write!(text, " {:.2} |", m.rmse_m);
        }
    }
    text.push('\n');
    text
}

/// Writes `table.md`, `table.json` and `errors.png` into `out`.
pub fn write_report(out: &Path, knob: Knob, scene: &Path, rows: &[Row]) -> Result<String, StressError> {
    let table = markdown(knob, rows);
    write_bytes(&out.join("table.md"), table.as_bytes())?;
    let json = serde_json::json!({ "knob": knob.name(), "scene": scene.display().to_string(), "rows": rows });
    write_bytes(&out.join("table.json"), serde_json::to_string_pretty(&json).expect("a table serializes").as_bytes())?;
    let mut series: Vec<(String, Vec<(f64, f64)>)> =
        vec![("bound (CRB)".into(), rows.iter().filter_map(|r| r.bound.rmse_m.map(|b| (r.x, b))).collect())];
    for (i, m) in rows.first().map(|r| r.methods.as_slice()).unwrap_or_default().iter().enumerate() {
        series.push((m.method.clone(), rows.iter().map(|r| (r.x, r.methods[i].rmse_m)).collect()));
    }
    let path = out.join("errors.png");
    curve_png(&path, knob, &series, &PlotOptions::default()).map_err(|source| StressError::Plot { path, source })?;
    Ok(table)
}

/// RMSE (m, log scale) versus the knob's value, one line per series.
fn curve_png(
    path: &Path,
    knob: Knob,
    series: &[(String, Vec<(f64, f64)>)],
    options: &PlotOptions,
) -> Result<std::path::PathBuf, PlotError> {
    for (label, points) in series {
        check_values(label, points.iter().copied(), |_| true, "")?;
        check_values(label, points.iter().map(|&(_, y)| (y, y)), |y| y > 0.0, "an RMSE must be > 0 on a log axis")?;
    }
    let points = || series.iter().flat_map(|(_, p)| p.iter().copied());
    if points().next().is_none() {
        return Err(PlotError::NoData);
    }
    let (x_lo, x_hi) = points().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (x, _)| (lo.min(x), hi.max(x)));
    let (y_lo, y_hi) = points().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, y)| (lo.min(y), hi.max(y)));
    let pad = ((x_hi - x_lo) * 0.05).max(0.5);
    render(path, options, |root| {
        let title = format!("RMSE versus {}", knob.name());
        let mut c = chart(root, &title, (knob.axis(), "3D RMSE (m)"), |_| {
            (x_lo - pad..x_hi + pad, (y_lo / 2.0..y_hi * 2.0).log_scale())
        })?;
        draw_curves(&mut c, series)?;
        legend(&mut c, SeriesLabelPosition::UpperRight)
    })
}
