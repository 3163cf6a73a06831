//! Paths in a form close to Sionna RT's `Paths`, for `skysense paths --json`, so that a script
//! can line the two tools up path by path.
//!
//! The JSON object ([`SionnaPaths`]):
//!
//! ```json
//! {
//!   "format": "skysense-paths-sionna/1",
//!   "scene": "sionna-example", "frequency_hz": 3.75e9,
//!   "transmitter": {"name": "Tx", "position": [x, y, z]},
//!   "target": {"position": [x, y, z], "velocity": [vx, vy, vz]},
//!   "max_depth": D,
//!   "receivers": [
//!     {"name": "RX0", "position": [x, y, z],
//!      "kind": ["los", "ground", "reflection-2", "target", ...],  // (P,)
//!      "a": [[re, im], ...],                                       // (P, 2)
//!      "tau": [...], "doppler": [...],                             // (P,) s, Hz
//!      "theta_t": [...], "phi_t": [...], "theta_r": [...], "phi_r": [...],  // (P,) rad
//!      "interactions": [["los", "specular", ...], ...],            // (D, P)
//!      "vertices": [[[x, y, z], ...], ...]}                        // (D, P, 3) m
//!   ]
//! }
//! ```
//!
//! Per receiver, the arrays are Sionna's indexed at `[rx, tx]` of a synthetic-array solve (one
//! transmitter, one time step): `a` is the complex path gain (dimensionless; carrier phase
//! `exp(-j 2 pi d / lambda)`, element gains and reflection coefficients included, array
//! factors not), `tau` the delay (s), `doppler` the Doppler shift (Hz, from the UAV's
//! velocity; static paths 0). Angles follow Sionna: `theta` is the zenith angle from +z in
//! [0, pi], `phi` the azimuth from +x (East) towards +y (North) in (-pi, pi]; `_t` is the
//! direction of departure from the transmitter, `_r` the direction of arrival at the receiver,
//! pointing from the receiver towards where the wave comes from (towards the last
//! interaction, or the transmitter). `interactions[i][p]` is what happens at path p's i-th
//! interaction point `vertices[i][p]`: `"specular"` (a reflection, ground included),
//! `"diffuse"` (scattering off a facet point), `"target"` (the UAV), or `"none"` past the
//! path's last one, with vertices `[0, 0, 0]` there, as Sionna pads. Sionna marks a line of
//! sight with `NONE` at every depth; we write `"los"` at depth 0 so that it is explicit
//! (compare `interactions != "none"` with Sionna's `!= NONE` at depths >= 1, or use `kind`).
//! `D = max_depth` is the largest interaction count over all receivers' paths, at least 1.
//! `kind` is our path kind, the first column of the text listing.

use serde::Serialize;

use super::target::TargetState;
use super::{InteractionKind, Path, PathKind};
use crate::math::Vec3;
use crate::simulator::Simulator;

/// The whole `--json` object; see the module docs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SionnaPaths {
    /// `"skysense-paths-sionna/1"`.
    pub format: &'static str,
    /// Scene name.
    pub scene: String,
    /// Carrier frequency (Hz).
    pub frequency_hz: f64,
    /// The transmitter.
    pub transmitter: Device,
    /// The UAV state the paths are for.
    pub target: Target,
    /// D: the depth of `interactions` and `vertices`.
    pub max_depth: usize,
    /// One entry per receiver, in scene order.
    pub receivers: Vec<ReceiverPaths>,
}

/// A station's name and array phase centre (m).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Device {
    /// Name.
    pub name: String,
    /// Position (m).
    pub position: [f64; 3],
}

/// The UAV's position (m) and velocity (m/s).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Target {
    /// Position (m).
    pub position: [f64; 3],
    /// Velocity (m/s).
    pub velocity: [f64; 3],
}

/// What happens at one interaction point (or `none` past a path's last one).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InteractionType {
    /// No interaction at this depth (Sionna's `NONE`).
    None,
    /// Depth 0 of a line-of-sight path.
    Los,
    /// Specular reflection (Sionna's `SPECULAR`).
    Specular,
    /// Diffuse scattering (Sionna's `DIFFUSE`).
    Diffuse,
    /// Scattering by the UAV.
    Target,
}

/// The paths of one receiver as arrays over paths (P of them).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReceiverPaths {
    /// Receiver name.
    pub name: String,
    /// Receiver position (m).
    pub position: [f64; 3],
    /// Our path kind (`los`, `ground`, `reflection-N`, `diffuse`, `target`, `bounce+target`,
    /// `target+bounce`), shape (P,).
    pub kind: Vec<String>,
    /// Complex gain as `[re, im]`, shape (P, 2).
    pub a: Vec<[f64; 2]>,
    /// Delay (s), shape (P,).
    pub tau: Vec<f64>,
    /// Doppler shift (Hz), shape (P,).
    pub doppler: Vec<f64>,
    /// Zenith angle of departure (rad, [0, pi]), shape (P,).
    pub theta_t: Vec<f64>,
    /// Azimuth of departure (rad, (-pi, pi]), shape (P,).
    pub phi_t: Vec<f64>,
    /// Zenith angle of arrival (rad, [0, pi]), shape (P,).
    pub theta_r: Vec<f64>,
    /// Azimuth of arrival (rad, (-pi, pi]), shape (P,).
    pub phi_r: Vec<f64>,
    /// Interaction types, shape (D, P).
    pub interactions: Vec<Vec<InteractionType>>,
    /// Interaction points (m), zeros where `none`, shape (D, P, 3).
    pub vertices: Vec<Vec<[f64; 3]>>,
}

/// Sionna's `(theta, phi)` of the unit vector `dir`: zenith angle from +z and azimuth from +x
/// (rad).
pub fn zenith_azimuth(dir: Vec3) -> (f64, f64) {
    (dir.z.clamp(-1.0, 1.0).acos(), dir.y.atan2(dir.x))
}

impl ReceiverPaths {
    /// Arrays of `paths` (receiver `name` at `position`), padded to depth `max_depth`.
    pub fn new(name: &str, position: Vec3, paths: &[Path], max_depth: usize) -> ReceiverPaths {
        let angles =
            |f: fn(&Path) -> Vec3| -> (Vec<f64>, Vec<f64>) { paths.iter().map(|p| zenith_azimuth(f(p))).unzip() };
        let (theta_t, phi_t) = angles(|p| p.departure);
        let (theta_r, phi_r) = angles(|p| p.arrival);
        let depth = |i: usize| -> (Vec<InteractionType>, Vec<[f64; 3]>) {
            paths
                .iter()
                .map(|p| match p.interactions.get(i) {
                    Some(x) => {
                        let ty = match x.kind {
                            InteractionKind::GroundReflection | InteractionKind::Reflection { .. } => {
                                InteractionType::Specular
                            }
                            InteractionKind::Scattering => InteractionType::Diffuse,
                            InteractionKind::Target => InteractionType::Target,
                        };
                        (ty, x.point.to_array())
                    }
                    None if i == 0 && p.kind == PathKind::LineOfSight => (InteractionType::Los, [0.0; 3]),
                    None => (InteractionType::None, [0.0; 3]),
                })
                .unzip()
        };
        let (interactions, vertices) = (0..max_depth).map(depth).unzip();
        ReceiverPaths {
            name: name.to_string(),
            position: position.to_array(),
            kind: paths.iter().map(|p| p.kind.to_string()).collect(),
            a: paths.iter().map(|p| [p.gain.re, p.gain.im]).collect(),
            tau: paths.iter().map(|p| p.delay_s).collect(),
            doppler: paths.iter().map(|p| p.doppler_hz).collect(),
            theta_t,
            phi_t,
            theta_r,
            phi_r,
            interactions,
            vertices,
        }
    }
}

impl SionnaPaths {
    /// Every receiver's paths ([`Simulator::paths`]: static, then target) for the UAV `state`.
    pub fn new(sim: &Simulator, state: &TargetState) -> SionnaPaths {
        let per_rx: Vec<Vec<Path>> = (0..sim.receivers().len()).map(|rx| sim.paths(rx, state)).collect();
        let max_depth = per_rx.iter().flatten().map(|p| p.interactions.len()).max().unwrap_or(0).max(1);
        let receivers = sim
            .receivers()
            .iter()
            .zip(&per_rx)
            .map(|(station, paths)| ReceiverPaths::new(&station.name, station.position, paths, max_depth))
            .collect();
        let tx = sim.transmitter();
        SionnaPaths {
            format: "skysense-paths-sionna/1",
            scene: sim.scene().name.clone(),
            frequency_hz: sim.radio().carrier_hz,
            transmitter: Device { name: tx.name.clone(), position: tx.position.to_array() },
            target: Target { position: state.position.to_array(), velocity: state.velocity.to_array() },
            max_depth,
            receivers,
        }
    }
}
