//! Shared helpers: scene paths, an inline minimal scene, and relative comparison.

use std::path::PathBuf;

use skysense_sim::{Scene, SceneError};

/// The shipped `scenes/` folder.
pub fn scenes_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenes")
}

/// Loads a shipped scene by name.
pub fn shipped(name: &str) -> Scene {
    let path = scenes_dir().join(format!("{name}.toml"));
    Scene::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// A valid minimal scene: ground, one Tx, one Rx; `extra` is appended (more tables).
pub fn minimal(extra: &str) -> String {
    format!(
        r#"name = "minimal"
[radio]
carrier_hz = 3.75e9
subcarrier_spacing_hz = 62.5e3
num_subcarriers = 64
snapshot_interval_s = 320e-6
[ground]
material = "medium_dry_ground"
[transmitter]
name = "Tx"
position = [0.0, 0.0, 10.0]
[[receivers]]
name = "RX0"
position = [50.0, 0.0, 5.0]
[target]
rcs_m2 = 0.01
[noise]
model = "none"
[flight]
min = [-50.0, -50.0, 5.0]
max = [50.0, 50.0, 40.0]
{extra}"#
    )
}

/// Parses inline scene text (named `inline.toml` in the scenes folder, for mesh paths).
pub fn parse(text: &str) -> Result<Scene, SceneError> {
    Scene::from_toml_str(text, scenes_dir().join("inline.toml"))
}

/// Relative difference |a - b| / |b|.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}
