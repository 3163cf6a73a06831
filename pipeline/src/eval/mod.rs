//! Evaluation and reports: localization error metrics, the calibration of predicted uncertainty,
//! the paper's result table, and the report's PNG figures. Pure functions of predictions and
//! truth: no training, no files read.
//!
//! Positions are `[f64; 3]` in the layout's local frame (x = East, y = North, z = Up), metres;
//! reported errors are in centimetres.
//!
//! ```
//! use skysense_learn::Method;
//! use skysense_pipeline::eval::{paper_table, ErrorStats, MethodResult, Supervision};
//! let truth = [[0.0, 0.0, 10.0], [1.0, 0.0, 10.0]];
//! let predicted = [[0.03, 0.04, 10.0], [1.0, 0.0, 10.12]];
//! let stats = ErrorStats::from_positions(&predicted, &truth)?;
//! assert!((stats.mean_cm - 8.5).abs() < 1e-9); // (5 + 12) / 2
//! let result = MethodResult {
//!     method: Method::Skysense, backbone: "unet".into(), supervision: Supervision::Semi,
//!     view: "fusion".into(), stats, calibration: None, label_fraction: 0.01, steps: Some(2),
//! };
//! let (markdown, _json) = paper_table(&[result], &["VGH0", "VGH1", "VGH2"])?;
//! assert!(markdown.contains("| unet | skysense | - | - | - | - | - | - | - | 8.50 |"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod metrics;
pub mod plots;
pub mod table;

pub use metrics::{
    calibration, empirical_cdf, median_variance_scale, percentile, point_errors, Calibration, ErrorStats, MetricsError,
    PointError,
};
pub use plots::{
    bound_map_png, error_cdf_png, label_curve_png, steps_curve_png, top_view_png, MapPanel, PlotError, PlotOptions,
};
pub use table::{paper_table, MethodResult, Supervision, TableError, FUSION_VIEW};
