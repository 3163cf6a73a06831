//! A plain-text listing of paths per receiver, as `skysense paths` prints it.

use std::fmt;

use super::target::TargetState;
use super::Path;

/// The paths of every receiver for one UAV state; `Display` prints one block per receiver
/// and one line per path: kind, length (m), delay (s), Doppler (Hz), gain (dB), phase (rad),
/// AoD and AoA (azimuth/elevation, deg) and the interaction points (m).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PathReport {
    /// Scene name.
    pub scene: String,
    /// UAV position (m).
    pub target_position: [f64; 3],
    /// UAV velocity (m/s).
    pub target_velocity: [f64; 3],
    /// Receiver names and their paths, in scene order.
    pub receivers: Vec<(String, Vec<Path>)>,
}

impl PathReport {
    /// A report for `state` from per-receiver paths.
    pub fn new(scene: &str, state: &TargetState, receivers: Vec<(String, Vec<Path>)>) -> Self {
        PathReport {
            scene: scene.to_string(),
            target_position: state.position.to_array(),
            target_velocity: state.velocity.to_array(),
            receivers,
        }
    }
}

impl fmt::Display for PathReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [x, y, z] = self.target_position;
        let [vx, vy, vz] = self.target_velocity;
        writeln!(
            f,
            "scene {}: target at ({x:.3}, {y:.3}, {z:.3}) m, velocity ({vx:.3}, {vy:.3}, {vz:.3}) m/s",
            self.scene
        )?;
        for (name, paths) in &self.receivers {
            writeln!(f, "\nreceiver {name}: {} paths", paths.len())?;
            writeln!(
                f,
                "  {:<14} {:>11} {:>14} {:>11} {:>9} {:>8} {:>15} {:>15}  interactions",
                "kind", "length_m", "delay_s", "doppler_hz", "gain_db", "phase", "aod_az/el_deg", "aoa_az/el_deg"
            )?;
            for p in paths {
                let (aod, aoa) = (p.aod(), p.aoa());
                let points: Vec<String> = p
                    .interactions
                    .iter()
                    .map(|i| format!("({:.2}, {:.2}, {:.2})", i.point.x, i.point.y, i.point.z))
                    .collect();
                writeln!(
                    f,
                    "  {:<14} {:>11.4} {:>14.6e} {:>11.3} {:>9.2} {:>8.4} {:>7.2}/{:<7.2} {:>7.2}/{:<7.2}  {}",
                    p.kind.to_string(),
                    p.length_m,
                    p.delay_s,
                    p.doppler_hz,
                    p.gain_db(),
                    p.gain.arg(),
                    aod.azimuth_rad.to_degrees(),
                    aod.elevation_rad.to_degrees(),
                    aoa.azimuth_rad.to_degrees(),
                    aoa.elevation_rad.to_degrees(),
                    points.join(" -> ")
                )?;
            }
        }
        Ok(())
    }
}
