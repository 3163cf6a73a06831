//! The raw scene file as serde reads it: every table rejects unknown fields. Values here are
//! unchecked; [`super::Scene::from_toml_str`] validates them into a [`super::Scene`]. Angles
//! and levels are in the units their names say (deg, dB, dBm); everything else is SI.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::antenna::{ArrayLayout, ElementPattern};
use crate::material::fresnel::Polarization;

/// The whole file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Scene name, shown in reports.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// A Mitsuba 3 scene XML as Sionna RT writes it, relative to this file's folder; its
    /// shapes are added as buildings after `[[buildings]]` (see [`crate::scene::mitsuba`]).
    pub scene: Option<String>,
    /// Radio settings.
    pub radio: RadioFile,
    /// Named materials, referenced by buildings and ground (ITU names need no entry).
    #[serde(default)]
    pub materials: BTreeMap<String, MaterialFile>,
    /// Ground plane; absent means free space below.
    pub ground: Option<GroundFile>,
    /// Buildings and other obstacles.
    #[serde(default)]
    pub buildings: Vec<BuildingFile>,
    /// The illuminator.
    pub transmitter: StationFile,
    /// The M receivers.
    pub receivers: Vec<StationFile>,
    /// The UAV as a radar target.
    pub target: TargetFile,
    /// Receiver noise.
    pub noise: NoiseFile,
    /// Where UAVs may fly.
    pub flight: FlightFile,
    /// Optional diffuse scattering.
    pub diffuse: Option<DiffuseFile>,
}

/// `[radio]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RadioFile {
    /// Carrier frequency (Hz).
    pub carrier_hz: f64,
    /// Subcarrier spacing (Hz).
    pub subcarrier_spacing_hz: f64,
    /// Number of used subcarriers K.
    pub num_subcarriers: usize,
    /// Time between CFR snapshots (s).
    pub snapshot_interval_s: f64,
    /// Antenna polarization for reflections (default vertical).
    #[serde(default = "default_polarization")]
    pub polarization: Polarization,
    /// Highest specular reflection order of static paths (default 2).
    #[serde(default = "default_order")]
    pub reflection_order: usize,
}

fn default_polarization() -> Polarization {
    Polarization::Vertical
}

fn default_order() -> usize {
    2
}

/// `[materials.<name>]`: either `itu = "<table name>"` or both `relative_permittivity` and
/// `conductivity_s_per_m`; optionally `thickness_m`, which makes it a slab.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialFile {
    /// An ITU-R P.2040 table entry name.
    pub itu: Option<String>,
    /// Real relative permittivity (>= 1).
    pub relative_permittivity: Option<f64>,
    /// Conductivity (S/m, >= 0).
    pub conductivity_s_per_m: Option<f64>,
    /// Thickness of a slab (m, > 0; ITU-R P.2040 single layer); absent: a half-space.
    pub thickness_m: Option<f64>,
}

/// `[ground]`: the plane z = `height_m`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GroundFile {
    /// Height of the ground plane (m).
    #[serde(default)]
    pub height_m: f64,
    /// Material name.
    pub material: String,
    /// Half side of the square ground patch around the origin (m, default 5000).
    #[serde(default = "default_ground_extent")]
    pub half_extent_m: f64,
}

fn default_ground_extent() -> f64 {
    5000.0
}

/// One `[[buildings]]` entry, tagged by `shape`.
#[derive(Debug, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum BuildingFile {
    /// Axis-aligned box between two corners (m).
    Box {
        /// Name shown in errors and reports.
        name: String,
        /// Material name.
        material: String,
        /// Lower corner (x, y, z) (m).
        min: [f64; 3],
        /// Upper corner (x, y, z) (m).
        max: [f64; 3],
    },
    /// A polygon footprint in the xy plane extruded from `base_m` to `base_m + height_m`.
    Extruded {
        /// Name shown in errors and reports.
        name: String,
        /// Material name.
        material: String,
        /// Footprint vertices (x, y) (m), a simple polygon in either winding.
        footprint: Vec<[f64; 2]>,
        /// Bottom height (m, default 0).
        #[serde(default)]
        base_m: f64,
        /// Extrusion height (m).
        height_m: f64,
    },
    /// A closed triangle mesh from an ASCII PLY or OBJ file.
    Mesh {
        /// Name shown in errors and reports.
        name: String,
        /// Material name.
        material: String,
        /// Mesh file, relative to the scene file's folder.
        file: String,
        /// Translation added to every vertex (m).
        #[serde(default)]
        offset: [f64; 3],
        /// Uniform scale applied before the offset (default 1).
        #[serde(default = "one")]
        scale: f64,
    },
}

impl BuildingFile {
    /// The building's name.
    pub fn name(&self) -> &str {
        match self {
            BuildingFile::Box { name, .. } | BuildingFile::Extruded { name, .. } | BuildingFile::Mesh { name, .. } => {
                name
            }
        }
    }
}

fn one() -> f64 {
    1.0
}

/// `[transmitter]` or one `[[receivers]]` entry.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StationFile {
    /// Station name (`"VGH0"`).
    pub name: String,
    /// Array phase centre (x, y, z) (m).
    pub position: [f64; 3],
    /// Transmit power (dBm); used by thermal noise, required on the transmitter then.
    pub power_dbm: Option<f64>,
    /// Antenna array (default: one isotropic element).
    #[serde(default)]
    pub array: ArrayFile,
}

/// An antenna array.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArrayFile {
    /// Element arrangement.
    #[serde(default = "default_layout")]
    pub layout: ArrayLayout,
    /// Number of elements of a ULA.
    pub elements: Option<usize>,
    /// Rows (along local z) of a UPA.
    pub rows: Option<usize>,
    /// Columns (along local y) of a UPA.
    pub columns: Option<usize>,
    /// Element spacing in wavelengths (default 0.5).
    #[serde(default = "half")]
    pub spacing_wavelengths: f64,
    /// Element pattern (default isotropic).
    #[serde(default = "default_pattern")]
    pub pattern: ElementPattern,
    /// Boresight azimuth, counter-clockwise from East (deg).
    #[serde(default)]
    pub azimuth_deg: f64,
    /// Boresight elevation above the horizon (deg).
    #[serde(default)]
    pub elevation_deg: f64,
}

impl Default for ArrayFile {
    fn default() -> Self {
        ArrayFile {
            layout: default_layout(),
            elements: None,
            rows: None,
            columns: None,
            spacing_wavelengths: half(),
            pattern: default_pattern(),
            azimuth_deg: 0.0,
            elevation_deg: 0.0,
        }
    }
}

fn default_layout() -> ArrayLayout {
    ArrayLayout::Single
}

fn default_pattern() -> ElementPattern {
    ElementPattern::Isotropic
}

fn half() -> f64 {
    0.5
}

/// `[target]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetFile {
    /// Radar cross section (m^2).
    pub rcs_m2: f64,
    /// The most specular bounces over the UAV's two legs (Tx -> facets -> UAV -> facets ->
    /// Rx): a number, `true` for the static paths' `radio.reflection_order` (default) or
    /// `false` for the bare echo.
    #[serde(default)]
    pub bounces: BounceSetting,
    /// Share of the scattered power the UAV sends into the orthogonal polarization (default 0:
    /// the co-polar RCS).
    #[serde(default)]
    pub depolarization: f64,
}

/// `target.bounces`: a count, or a flag.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(untagged)]
pub enum BounceSetting {
    /// `true`: as deep as the static paths; `false`: none.
    Flag(bool),
    /// At most this many bounces.
    Count(usize),
}

impl Default for BounceSetting {
    fn default() -> Self {
        Self::Flag(true)
    }
}

/// `[noise]`, tagged by `model`.
#[derive(Debug, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum NoiseFile {
    /// No noise (a struct variant, so that stray keys are rejected).
    None {},
    /// Thermal noise k T F per subcarrier bandwidth, against the transmitter's power per
    /// subcarrier.
    Thermal {
        /// Receiver noise figure (dB).
        noise_figure_db: f64,
        /// Noise temperature (K, default 290).
        #[serde(default = "room")]
        temperature_k: f64,
    },
    /// Noise variance set so that mean |H|^2 of the noiseless CFR over noise variance is this.
    Snr {
        /// Signal-to-noise ratio per subcarrier (dB).
        snr_db: f64,
    },
}

fn room() -> f64 {
    290.0
}

/// `[flight]`: the box UAVs fly in.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlightFile {
    /// Lower corner (m).
    pub min: [f64; 3],
    /// Upper corner (m).
    pub max: [f64; 3],
    /// Nominal flight altitudes (m), within [min z, max z].
    #[serde(default)]
    pub altitudes_m: Vec<f64>,
    /// Nominal maximum speeds (m/s).
    #[serde(default)]
    pub max_speeds_mps: Vec<f64>,
}

/// `[diffuse]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiffuseFile {
    /// Scattering coefficient S in [0, 1].
    pub scattering_coefficient: f64,
    /// Scattering points per square metre of facet.
    pub density_per_m2: f64,
    /// Seed of the point sampler.
    #[serde(default)]
    pub seed: u64,
    /// How far (m) the sampled ground patch reaches beyond the stations and the flight region
    /// (default 50).
    #[serde(default = "default_ground_margin")]
    pub ground_margin_m: f64,
}

fn default_ground_margin() -> f64 {
    50.0
}
