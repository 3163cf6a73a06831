//! The paper's result table (Table I of SkySense): rows backbone x method, columns
//! {each receiver, fusion} x {fully supervised, semi-supervised}, cells the mean 3D error in cm.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use skysense_learn::Method;

use super::metrics::{Calibration, ErrorStats};

/// The view name of results fused over all receivers.
pub const FUSION_VIEW: &str = "fusion";

/// How the model was trained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Supervision {
    /// Trained on the labeled snapshots only.
    Full,
    /// Also trained on the unlabeled snapshots (self-supervised pretraining).
    Semi,
}

impl Supervision {
    /// Both, in the table's column order.
    pub const ALL: [Supervision; 2] = [Supervision::Full, Supervision::Semi];

    /// The lowercase name used in JSON (`"full"`, `"semi"`).
    pub fn name(self) -> &'static str {
        match self {
            Supervision::Full => "full",
            Supervision::Semi => "semi",
        }
    }

    /// The table column of `method` in a run with or without unlabelled pre-training.
    pub fn of(method: Method, pretrained: bool) -> Supervision {
        match method {
            Method::FcAeGpr | Method::Classical | Method::Physics | Method::PhysicsTrack => Supervision::Full,
            // The prior is SkySense's, trained like it.
            _ if pretrained => Supervision::Semi,
            _ => Supervision::Full,
        }
    }
}

/// One evaluated configuration on the test split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodResult {
    /// The method (in JSON by its name: `"skysense"`, `"discriminative"`, `"ddpm"`,
    /// `"fc-ae-gpr"`, `"sslul"`, `"classical"`).
    pub method: Method,
    /// Backbone of the method's head: `"mlp"`, `"cnn"`, `"unet"`, or `"-"` where there is none.
    pub backbone: String,
    /// Whether unlabeled snapshots were used.
    pub supervision: Supervision,
    /// The receiver evaluated (e.g. `"VGH0"`), or [`FUSION_VIEW`].
    pub view: String,
    /// Error statistics on the test split.
    pub stats: ErrorStats,
    /// Calibration of the predicted uncertainty, for methods that predict one.
    pub calibration: Option<Calibration>,
    /// Fraction (0, 1] of the training snapshots that kept their labels.
    pub label_fraction: f64,
    /// Inference steps of generative methods; `None` for one-shot methods.
    pub steps: Option<usize>,
}

/// Errors of [`paper_table`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TableError {
    /// Two results fall in the same cell (filter to one label fraction and one step count first).
    #[error("two results for backbone {backbone}, method {method}, {supervision} supervision, view {view}")]
    DuplicateCell {
        /// Backbone of the cell.
        backbone: String,
        /// Method of the cell.
        method: String,
        /// `"full"` or `"semi"`.
        supervision: &'static str,
        /// View of the cell.
        view: String,
    },
    /// A result's view is neither a listed receiver nor [`FUSION_VIEW`].
    #[error("view {view} is not a listed receiver ({receivers:?}) nor {FUSION_VIEW:?}")]
    UnknownView {
        /// The view found.
        view: String,
        /// The receivers given.
        receivers: Vec<String>,
    },
}

/// The paper's table of mean 3D errors, as Markdown and as JSON.
///
/// Rows are the distinct (backbone, method) pairs, grouped by backbone in order of first
/// appearance in `results`, methods within a backbone likewise. Columns are `receivers` in the
/// given order then fusion, first fully supervised, then semi-supervised. A cell holds
/// `stats.mean_cm` with 2 decimals in Markdown (`-` where no result) and the unrounded value in
/// JSON (`null` where none). The JSON is
/// `{"metric": "mean_3d_error", "unit": "cm", "receivers": [..], "rows": [{"backbone", "method",
/// "full": {view: cm|null}, "semi": {view: cm|null}}]}`.
/// Empty `results` give a table with a header only. Errors if two results share a cell or a view
/// is unknown.
pub fn paper_table(results: &[MethodResult], receivers: &[&str]) -> Result<(String, Value), TableError> {
    let views: Vec<&str> = receivers.iter().copied().chain([FUSION_VIEW]).collect();
    let mut rows: Vec<(&str, &str)> = Vec::new();
    let mut cells: BTreeMap<(&str, &str, Supervision, &str), f64> = BTreeMap::new();
    for r in results {
        if !views.contains(&r.view.as_str()) {
            return Err(TableError::UnknownView {
                view: r.view.clone(),
                receivers: receivers.iter().map(|s| s.to_string()).collect(),
            });
        }
        let row = (r.backbone.as_str(), r.method.name());
        if !rows.contains(&row) {
            // Insert after the last row of the same backbone, so backbones stay grouped.
            let at = rows.iter().rposition(|(b, _)| *b == row.0).map_or(rows.len(), |i| i + 1);
            rows.insert(at, row);
        }
        let key = (row.0, row.1, r.supervision, r.view.as_str());
        if cells.insert(key, r.stats.mean_cm).is_some() {
            return Err(TableError::DuplicateCell {
                backbone: r.backbone.clone(),
                method: r.method.name().into(),
                supervision: r.supervision.name(),
                view: r.view.clone(),
            });
        }
    }

    let columns: Vec<(Supervision, &str)> =
        Supervision::ALL.iter().flat_map(|&s| views.iter().map(move |&v| (s, v))).collect();
    let mut md = String::from("Mean 3D test error (cm); `-`: not run.\n\n| Backbone | Method |");
    for (s, v) in &columns {
        let _ = write!(md, " {v} ({}) |", s.name());
    }
    md.push_str("\n|---|---|");
    md.push_str(&"---:|".repeat(columns.len()));
    md.push('\n');
    let mut json_rows = Vec::with_capacity(rows.len());
    for &(backbone, method) in &rows {
        let _ = write!(md, "| {backbone} | {method} |");
        let mut by_supervision = serde_json::Map::new();
        for s in Supervision::ALL {
            let mut by_view = serde_json::Map::new();
            for &v in &views {
                let cell = cells.get(&(backbone, method, s, v)).copied();
                by_view.insert(v.to_string(), json!(cell));
            }
            by_supervision.insert(s.name().to_string(), Value::Object(by_view));
        }
        for &(s, v) in &columns {
            let cell = cells.get(&(backbone, method, s, v)).map_or_else(|| "-".to_string(), |cm| format!("{cm:.2}"));
            let _ = write!(md, " {cell} |");
        }
        md.push('\n');
        let mut row = serde_json::Map::new();
        row.insert("backbone".into(), json!(backbone));
        row.insert("method".into(), json!(method));
        row.extend(by_supervision);
        json_rows.push(Value::Object(row));
    }
    let json = json!({ "metric": "mean_3d_error", "unit": "cm", "receivers": receivers, "rows": json_rows });
    Ok((md, json))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(backbone: &str, method: Method, supervision: Supervision, view: &str, mean_cm: f64) -> MethodResult {
        let stats = ErrorStats {
            count: 10,
            mean_cm,
            median_cm: mean_cm,
            p90_cm: mean_cm,
            horizontal_mean_cm: mean_cm,
            vertical_mean_cm: 0.0,
        };
        MethodResult {
            method,
            backbone: backbone.into(),
            supervision,
            view: view.into(),
            stats,
            calibration: None,
            label_fraction: 0.01,
            steps: None,
        }
    }

    #[test]
    fn markdown_and_json_of_a_small_set() {
        use Supervision::{Full, Semi};
        let results = [
            result("unet", Method::Skysense, Semi, "fusion", 9.774),
            result("mlp", Method::Discriminative, Full, "VGH0", 174.5),
            result("unet", Method::Skysense, Full, "VGH1", 46.2),
            result("unet", Method::Discriminative, Semi, "VGH0", 38.5),
        ];
        let (md, json) = paper_table(&results, &["VGH0", "VGH1"]).unwrap();
        let expected = "Mean 3D test error (cm); `-`: not run.\n\n\
| Backbone | Method | VGH0 (full) | VGH1 (full) | fusion (full) | VGH0 (semi) | VGH1 (semi) | fusion (semi) |\n\
|---|---|---:|---:|---:|---:|---:|---:|\n\
| unet | skysense | - | 46.20 | - | - | - | 9.77 |\n\
| unet | discriminative | - | - | - | 38.50 | - | - |\n\
| mlp | discriminative | 174.50 | - | - | - | - | - |\n";
        assert_eq!(md, expected);
        assert_eq!(json["receivers"], json!(["VGH0", "VGH1"]));
        assert_eq!(json["rows"][0]["semi"]["fusion"], json!(9.774));
        assert_eq!(json["rows"][0]["full"]["VGH0"], Value::Null);
        assert_eq!(json["rows"][2]["backbone"], json!("mlp"));
        // A result round-trips through serde with the lowercase supervision name.
        let text = serde_json::to_string(&results[0]).unwrap();
        assert!(text.contains(r#""supervision":"semi""#), "{text}");
        assert_eq!(serde_json::from_str::<MethodResult>(&text).unwrap(), results[0]);
    }

    #[test]
    fn empty_duplicate_and_unknown_view() {
        let (md, json) = paper_table(&[], &["VGH0"]).unwrap();
        assert!(md.ends_with("|---|---|---:|---:|---:|---:|\n"), "{md}");
        assert_eq!(json["rows"], json!([]));
        let r = result("-", Method::Classical, Supervision::Full, "VGH0", 1.0);
        assert!(matches!(paper_table(&[r.clone(), r.clone()], &["VGH0"]), Err(TableError::DuplicateCell { .. })));
        assert!(matches!(paper_table(&[r], &["VGH1"]), Err(TableError::UnknownView { .. })));
    }
}
