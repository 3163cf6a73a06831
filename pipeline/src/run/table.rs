//! The paper's table over many runs: every run folder directly below a parent folder contributes
//! its headline results (`report/metrics.json`, each method's first step count), so that runs of each backbone,
//! method and supervision fill one backbone x method x {receivers, fusion} x {full, semi} table.

use std::path::{Path, PathBuf};

use skysense_learn::Method;

use super::{write_text, RunError};
use crate::eval::{paper_table, MethodResult, FUSION_VIEW};

/// Reads the headline results of every `PARENT/<run>/report/metrics.json` (runs in name order)
/// and writes `PARENT/table.md` and `PARENT/table.json`; returns the Markdown.
pub fn merge_tables(parent: &Path) -> Result<String, RunError> {
    let mut runs: Vec<PathBuf> = std::fs::read_dir(parent)
        .map_err(RunError::io(parent))?
        .filter_map(|e| e.ok().map(|e| e.path().join("report").join("metrics.json")))
        .filter(|p| p.is_file())
        .collect();
    runs.sort();
    if runs.is_empty() {
        return Err(RunError::NoRuns(parent.into()));
    }
    let mut results: Vec<MethodResult> = Vec::new();
    let mut receivers: Vec<String> = Vec::new();
    for path in &runs {
        let text = std::fs::read_to_string(path).map_err(RunError::io(path))?;
        let run: Vec<MethodResult> =
            serde_json::from_str(&text).map_err(|source| RunError::Json { path: path.clone(), source })?;
        // Each method's headline is its first step count (records are written in step order).
        let mut headline: Vec<(Method, Option<usize>)> = Vec::new();
        for r in &run {
            if !headline.iter().any(|(m, _)| *m == r.method) {
                headline.push((r.method, r.steps));
            }
        }
        for r in run.into_iter().filter(|r| headline.contains(&(r.method, r.steps))) {
            if r.view != FUSION_VIEW && !receivers.contains(&r.view) {
                receivers.push(r.view.clone());
            }
            results.push(r);
        }
    }
    let names: Vec<&str> = receivers.iter().map(String::as_str).collect();
    let (markdown, json) = paper_table(&results, &names)?;
    write_text(&parent.join("table.md"), &markdown)?;
    write_text(&parent.join("table.json"), &serde_json::to_string_pretty(&json).expect("a table serializes"))?;
    Ok(markdown)
}
