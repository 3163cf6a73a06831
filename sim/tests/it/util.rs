//! Shared helpers: scene paths, an inline minimal scene, relative comparison, temporary folders.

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

/// A fresh folder under the system's temporary folder, removed when dropped.
pub struct TempDir(PathBuf);

impl TempDir {
    /// `<tmp>/skysense-sim-<name>-<pid>`, emptied first.
    pub fn new(name: &str) -> TempDir {
        let path = std::env::temp_dir().join(format!("skysense-sim-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(&path).unwrap();
        TempDir(path)
    }

    /// The folder.
    pub fn path(&self) -> &std::path::Path {
        &self.0
    }

    /// Writes `bytes` to `name` (sub-folders created) and returns the file's path.
    pub fn write(&self, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
        let path = self.0.join(name);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, bytes).unwrap();
        path
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
