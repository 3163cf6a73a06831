//! The position bound over a scene's flight region: per altitude and per set of terms
//! ([`MapTerms`]: what the bound knows of the echo, and whether it follows the UAV over a window
//! of snapshots), the CRB's RMSE on a grid of horizontal positions, so that a user sees where
//! the ring of the ranges is broken and by what (`skysense bound`).

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use rayon::prelude::*;
use serde::Serialize;
use skysense_learn::atomic::{write_bytes, AtomicError};

use crate::eval::{bound_map_png, MapPanel, PlotError, PlotOptions};
use skysense_dsp::{Named, UnknownName};
use skysense_sim::{echo_crb, window_crb, Axes, BoundError, EchoTerms, Motion, Simulator, TargetState, Vec3, Window};

/// One set of terms of a map: the echo's terms, and the motion model over a window of snapshots
/// (`None`: the snapshots integrated by a hovering UAV). Written `scene` or `scene+doppler`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MapTerms {
    /// What the bound knows of the UAV's echo.
    pub echo: EchoTerms,
    /// The window's motion model, if any.
    pub motion: Option<Motion>,
}

impl fmt::Display for MapTerms {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.motion {
            None => write!(f, "{}", self.echo.name()),
            Some(m) => write!(f, "{}+{}", self.echo.name(), m.name()),
        }
    }
}

impl FromStr for MapTerms {
    type Err = UnknownName;

    fn from_str(text: &str) -> Result<Self, UnknownName> {
        let (echo, motion) = match text.split_once('+') {
            Some((echo, motion)) => (echo, Some(Motion::parse(motion)?)),
            None => (text, None),
        };
        Ok(MapTerms { echo: EchoTerms::parse(echo)?, motion })
    }
}

/// How the map's cells are bounded, besides the terms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapSettings {
    /// Cells per horizontal axis (>= 2).
    pub grid: usize,
    /// Snapshots integrated by a hovering UAV, for terms without a motion model.
    pub snapshots: usize,
    /// The window of the terms with a motion model.
    pub window: Window,
    /// The UAV's velocity in every cell, for the terms with a motion model (m/s).
    pub velocity_mps: Vec3,
}

/// The bound on one altitude plane for one set of terms.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BoundPlane {
    /// Altitude (m).
    pub altitude_m: f64,
    /// The terms' name (`direct`, `scene+doppler`, ...: [`MapTerms`]).
    pub terms: String,
    /// RMSE bound (m) per cell, row-major over (y, x) as [`BoundMap::north_m`] x
    /// [`BoundMap::east_m`]; `None` where unbounded or inside a building.
    pub rmse_m: Vec<Option<f64>>,
}

/// The bound over the flight region (JSON as written by [`BoundMap::write_json`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BoundMap {
    /// Scene name.
    pub scene: String,
    /// Cell centres along East (m).
    pub east_m: Vec<f64>,
    /// Cell centres along North (m).
    pub north_m: Vec<f64>,
    /// Integrated snapshots per fix, for terms without a motion model.
    pub snapshots: usize,
    /// Snapshots of the window of terms with a motion model.
    pub window_snapshots: usize,
    /// Their interval (s).
    pub window_interval_s: f64,
    /// The UAV's velocity in every cell for them (m/s).
    pub velocity_mps: [f64; 3],
    /// Transmitter position (m).
    pub transmitter: [f64; 3],
    /// Receiver names and positions (m).
    pub receivers: Vec<(String, [f64; 3])>,
    /// One plane per (altitude, terms), altitudes outer.
    pub planes: Vec<BoundPlane>,
}

/// Why a map could not be made or written.
#[derive(Debug, thiserror::Error)]
pub enum BoundMapError {
    /// The bound refused its input (a noiseless scene, ...).
    #[error(transparent)]
    Bound(#[from] BoundError),
    /// An altitude outside the flight region.
    #[error("altitude {altitude_m} m is outside the flight region's {min_m}..{max_m} m")]
    Altitude {
        /// The altitude asked for (m).
        altitude_m: f64,
        /// The region's lowest altitude (m).
        min_m: f64,
        /// Its highest (m).
        max_m: f64,
    },
    /// Fewer than 2 cells per axis.
    #[error("a grid of {0} cells per axis: at least 2")]
    Grid(usize),
    /// Writing the JSON failed.
    #[error(transparent)]
    Write(#[from] AtomicError),
    /// Drawing the PNG failed.
    #[error(transparent)]
    Plot(#[from] PlotError),
    /// Serializing failed.
    #[error("{path}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The serializer's error.
        source: serde_json::Error,
    },
}

impl BoundMap {
    /// The bound of `sim`'s scene with every receiver, on `settings.grid` x `settings.grid` cell
    /// centres over the flight region's horizontal extent, at each of `altitudes` (m) and for
    /// each of `terms`. Cells run in parallel; `progress` is called with the number of planes
    /// done.
    pub fn compute(
        sim: &Simulator,
        altitudes: &[f64],
        terms: &[MapTerms],
        settings: &MapSettings,
        progress: impl Fn(usize, usize),
    ) -> Result<BoundMap, BoundMapError> {
        let grid = settings.grid;
        if grid < 2 {
            return Err(BoundMapError::Grid(grid));
        }
        let region = sim.flight_region();
        for &altitude_m in altitudes {
            if !(region.min.z..=region.max.z).contains(&altitude_m) {
                return Err(BoundMapError::Altitude { altitude_m, min_m: region.min.z, max_m: region.max.z });
            }
        }
        let centres = |lo: f64, hi: f64| (0..grid).map(|i| lo + (hi - lo) * (i as f64 + 0.5) / grid as f64).collect();
        let (east_m, north_m): (Vec<f64>, Vec<f64>) =
            (centres(region.min.x, region.max.x), centres(region.min.y, region.max.y));
        let receivers: Vec<usize> = (0..sim.receivers().len()).collect();
        let total = altitudes.len() * terms.len();
        let mut planes = Vec::with_capacity(total);
        for &altitude_m in altitudes {
            for t in terms {
                let cells: Vec<(f64, f64)> =
                    north_m.iter().flat_map(|&y| east_m.iter().map(move |&x| (x, y))).collect();
                let rmse_m = cells
                    .par_iter()
                    .map(|&(x, y)| {
                        let p = Vec3::new(x, y, altitude_m);
                        if sim.scene().world.solid_containing(p).is_some() {
                            return Ok(None);
                        }
                        let outcome = match t.motion {
                            None => {
                                let state = TargetState { position: p, velocity: Vec3::ZERO };
                                echo_crb(sim, &receivers, &state, settings.snapshots, t.echo, Axes::Full3d)?
                            }
                            Some(motion) => {
                                let state = TargetState { position: p, velocity: settings.velocity_mps };
                                window_crb(sim, &receivers, &state, settings.window, t.echo, motion, Axes::Full3d)?
                            }
                        };
                        Ok(outcome.rmse_m())
                    })
                    .collect::<Result<Vec<_>, BoundError>>()?;
                planes.push(BoundPlane { altitude_m, terms: t.to_string(), rmse_m });
                progress(planes.len(), total);
            }
        }
        Ok(BoundMap {
            scene: sim.scene().name.clone(),
            east_m,
            north_m,
            snapshots: settings.snapshots,
            window_snapshots: settings.window.snapshots,
            window_interval_s: settings.window.interval_s,
            velocity_mps: settings.velocity_mps.to_array(),
            transmitter: sim.transmitter().position.to_array(),
            receivers: sim.receivers().iter().map(|r| (r.name.clone(), r.position.to_array())).collect(),
            planes,
        })
    }

    /// The median bound (m) of a plane's bounded cells, and the share of its free cells that
    /// are bounded.
    pub fn summary(plane: &BoundPlane) -> (Option<f64>, f64) {
        let mut bounded: Vec<f64> = plane.rmse_m.iter().flatten().copied().collect();
        bounded.sort_by(f64::total_cmp);
        let median = (!bounded.is_empty()).then(|| bounded[bounded.len() / 2]);
        (median, bounded.len() as f64 / plane.rmse_m.len().max(1) as f64)
    }

    /// Writes the map as JSON to `path` atomically (replacing a file there).
    pub fn write_json(&self, path: &Path) -> Result<(), BoundMapError> {
        let text = serde_json::to_vec_pretty(self)
            .map_err(|source| BoundMapError::Json { path: path.to_path_buf(), source })?;
        Ok(write_bytes(path, &text)?)
    }

    /// Draws the map to `path` (PNG, replacing a file there): one row of panels per altitude,
    /// one column per set of terms, on one colour scale.
    pub fn write_png(&self, path: &Path) -> Result<PathBuf, BoundMapError> {
        let columns = self.planes.iter().filter(|p| p.altitude_m == self.planes[0].altitude_m).count();
        let panels: Vec<MapPanel> = self
            .planes
            .iter()
            .map(|p| MapPanel { title: format!("z = {} m, {}", p.altitude_m, p.terms), values: &p.rmse_m })
            .collect();
        let stations: Vec<(&str, [f64; 3])> =
            self.receivers.iter().map(|(n, p)| (n.as_str(), *p)).chain([("Tx", self.transmitter)]).collect();
        let rows = self.planes.len().div_ceil(columns.max(1)) as u32;
        let options = PlotOptions { width_px: 480 * columns as u32, height_px: 40 + 400 * rows, overwrite: true };
        let [vx, vy, vz] = self.velocity_mps;
        let title = format!(
            "{}: position bound (RMSE), {} snapshot(s); windows of {} x {} ms at ({vx}, {vy}, {vz}) m/s",
            self.scene,
            self.snapshots,
            self.window_snapshots,
            1e3 * self.window_interval_s
        );
        Ok(bound_map_png(path, &title, (&self.east_m, &self.north_m), &panels, columns, &stations, &options)?)
    }
}
