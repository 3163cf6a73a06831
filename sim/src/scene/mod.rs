//! Scenes: the TOML schema, its validation, and the validated [`Scene`].
//!
//! # Schema
//!
//! A scene file is TOML. Every table rejects unknown keys; numbers are SI unless the key's
//! suffix says otherwise (`_deg`, `_db`, `_dbm`). Errors name the file, the field (as a dotted
//! path such as `receivers[1].position`) and its line. The reference below is
//! `scenes/example.toml`, which the tests load.
//!
//! ```toml
#![doc = include_str!("../../../scenes/example.toml")]
//! ```
//!
//! Validation rejects NaN or infinite numbers, non-positive sizes, unknown materials, duplicate
//! names, buildings whose interiors overlap (see [`crate::geometry::World::first_overlap`]), a
//! transmitter or receiver inside a building or below the ground, a flight region with no free
//! point, sizes beyond what the simulator allocates ([`MAX_SUBCARRIERS`],
//! [`MAX_ARRAY_ELEMENTS`], [`MAX_SCATTER_POINTS`]), and missing or malformed mesh files (with
//! the mesh file's line, or byte offset in a binary PLY).
//!
//! # Sionna RT scenes
//!
//! A top-level `scene = "path/to/scene.xml"` names a Mitsuba 3 scene XML as Sionna RT (and
//! Blender's Mitsuba exporter) writes it; its `ply`/`obj` shapes, with their `to_world`
//! transforms and ITU radio materials, are added as buildings after any `[[buildings]]`, so
//! the TOML supplies only the radio settings, stations, target, noise and flight region (and,
//! optionally, `[materials.<bsdf id without mat->]` entries that override or define the XML's
//! materials). Sionna scenes carry their ground as a mesh, so such a TOML usually has no
//! `[ground]`. The supported XML subset is listed in [`mitsuba`]; `scenes/sionna-example/`
//! is a small commented example.

pub mod error;
pub mod mesh_file;
pub mod mitsuba;
pub mod schema;
mod validate;

use std::collections::BTreeMap;
use std::path::Path;

pub use error::{MeshError, Problem, SceneError, XmlProblem};
pub use validate::{MAX_ARRAY_ELEMENTS, MAX_SCATTER_POINTS, MAX_SUBCARRIERS};

use crate::antenna::Array;
use crate::geometry::{Solid, World};
use crate::material::fresnel::{Polarization, Reflector};
use crate::material::{Material, SurfaceMaterial};
use crate::math::{Vec3, SPEED_OF_LIGHT};
use crate::noise::NoiseModel;

/// OFDM numerology and propagation settings.
#[derive(Clone, Debug, PartialEq)]
pub struct RadioSettings {
    /// Carrier frequency (Hz).
    pub carrier_hz: f64,
    /// Subcarrier spacing (Hz).
    pub subcarrier_spacing_hz: f64,
    /// Number of used subcarriers K.
    pub num_subcarriers: usize,
    /// Time between snapshots (s).
    pub snapshot_interval_s: f64,
    /// Antenna polarization used for reflection coefficients.
    pub polarization: Polarization,
    /// Highest specular reflection order of static paths.
    pub reflection_order: usize,
}

impl RadioSettings {
    /// Carrier wavelength (m).
    pub fn wavelength_m(&self) -> f64 {
        SPEED_OF_LIGHT / self.carrier_hz
    }

    /// Occupied bandwidth K * spacing (Hz).
    pub fn bandwidth_hz(&self) -> f64 {
        self.num_subcarriers as f64 * self.subcarrier_spacing_hz
    }
}

/// The ground plane.
#[derive(Clone, Debug, PartialEq)]
pub struct Ground {
    /// Height of the plane (m).
    pub height_m: f64,
    /// Index into [`Scene::materials`].
    pub material: usize,
    /// Half side of the square ground patch around the origin (m).
    pub half_extent_m: f64,
}

/// A building: a closed solid of one material.
#[derive(Clone, Debug)]
pub struct Building {
    /// Unique name.
    pub name: String,
    /// Index into [`Scene::materials`].
    pub material: usize,
    /// Geometry (m).
    pub solid: Solid,
}

impl Building {
    /// The height of its highest point (m).
    pub fn top_m(&self) -> f64 {
        self.solid.triangles().flatten().map(|v| v.z).fold(f64::NEG_INFINITY, f64::max)
    }
}

/// The transmitter or one receiver.
#[derive(Clone, Debug)]
pub struct Station {
    /// Name (`"VGH0"`).
    pub name: String,
    /// Array phase centre (m).
    pub position: Vec3,
    /// Transmit power (W), when given.
    pub power_w: Option<f64>,
    /// Antenna array.
    pub array: Array,
}

/// The UAV as a radar target.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetSettings {
    /// Radar cross section sigma (m^2).
    pub rcs_m2: f64,
    /// The most specular bounces traced over the UAV's two legs together (0: the bare echo).
    pub max_bounces: usize,
    /// Share of the scattered power that leaves in the orthogonal polarization, in [0, 1]
    /// (0: the co-polar RCS model; [`crate::paths::target::Scatterer`]).
    pub depolarization: f64,
}

/// The box UAVs fly in.
#[derive(Clone, Debug, PartialEq)]
pub struct FlightRegion {
    /// Lower corner (m).
    pub min: Vec3,
    /// Upper corner (m).
    pub max: Vec3,
    /// Nominal flight altitudes (m).
    pub altitudes_m: Vec<f64>,
    /// Nominal maximum speeds (m/s).
    pub max_speeds_mps: Vec<f64>,
}

impl FlightRegion {
    /// Whether `p` lies inside the box (boundary included).
    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// The `n^3` points of a regular grid spanning the box, corners included (`n >= 2`).
    pub fn sample_grid(&self, n: usize) -> impl Iterator<Item = Vec3> + '_ {
        let n = n.max(2);
        let t = move |i: usize| i as f64 / (n - 1) as f64;
        (0..n * n * n).map(move |i| {
            let f = Vec3::new(t(i % n), t(i / n % n), t(i / (n * n)));
            self.min + (self.max - self.min) * f
        })
    }
}

/// Diffuse scattering settings.
#[derive(Clone, Debug, PartialEq)]
pub struct DiffuseSettings {
    /// Scattering coefficient S in [0, 1].
    pub scattering_coefficient: f64,
    /// Scattering points per m^2 of facet.
    pub density_per_m2: f64,
    /// Seed of the point sampler.
    pub seed: u64,
    /// Horizontal bounds `[x0, y0, x1, y1]` (m) of the ground patch that is sampled: every
    /// station and the flight region, widened by `diffuse.ground_margin_m`; `None` without a
    /// ground.
    pub ground_window: Option<[f64; 4]>,
}

/// A validated scene with its geometry built.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Scene name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// Radio settings.
    pub radio: RadioSettings,
    /// Materials by name; buildings and ground refer to them by index.
    pub materials: Vec<(String, SurfaceMaterial)>,
    /// The ground plane, if any.
    pub ground: Option<Ground>,
    /// Buildings in file order.
    pub buildings: Vec<Building>,
    /// The transmitter.
    pub transmitter: Station,
    /// The M receivers in file order.
    pub receivers: Vec<Station>,
    /// Target settings.
    pub target: TargetSettings,
    /// Noise model.
    pub noise: NoiseModel,
    /// Flight region.
    pub flight: FlightRegion,
    /// Diffuse scattering, if enabled.
    pub diffuse: Option<DiffuseSettings>,
    /// Geometry for ray casting, built from the buildings and ground.
    pub world: World,
}

impl Scene {
    /// Reads and validates a scene file (TOML, possibly naming a Mitsuba XML with `scene`);
    /// mesh and XML paths are relative to its folder. A Mitsuba XML given directly is an
    /// error that says to write the TOML beside it.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
        Scene::from_file_with_tops(path, &BTreeMap::new())
    }

    /// Parses and validates scene `text`; `file` names it in errors and anchors mesh paths.
    pub fn from_toml_str(text: &str, file: impl AsRef<Path>) -> Result<Scene, SceneError> {
        Scene::from_toml_str_with_tops(text, file, &BTreeMap::new())
    }

    /// [`Scene::from_file`] with the tops of the buildings named in `tops` moved to the heights
    /// given (m, in the scene's z): a box's upper corner, an extruded footprint's `base_m +
    /// height_m`. A survey's heights are what a digital twin gets wrong most easily, and the
    /// bounces off the receivers' roof set the fringes of a UAV's echo
    /// (`pipeline::run::scene_fit` fits them to labelled snapshots). A name that is no
    /// building, or a mesh building (whose top is its file's), is an error naming the field.
    pub fn from_file_with_tops(path: impl AsRef<Path>, tops: &BTreeMap<String, f64>) -> Result<Scene, SceneError> {
        let path = path.as_ref();
        if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("xml")) {
            return Err(SceneError::Parse {
                file: path.to_path_buf(),
                line: 1,
                column: 1,
                message: "a Mitsuba scene XML holds only geometry and materials: write a scene TOML \
                          beside it with `scene = \"<this file>\"` and the radio settings, stations, \
                          target, noise and flight region (see scenes/sionna-example/)"
                    .into(),
            });
        }
        let text =
            std::fs::read_to_string(path).map_err(|source| SceneError::Io { file: path.to_path_buf(), source })?;
        Scene::from_toml_str_with_tops(&text, path, tops)
    }

    /// [`Scene::from_toml_str`] with the building tops `tops` ([`Scene::from_file_with_tops`]).
    pub fn from_toml_str_with_tops(
        text: &str,
        file: impl AsRef<Path>,
        tops: &BTreeMap<String, f64>,
    ) -> Result<Scene, SceneError> {
        let file = file.as_ref();
        let mut raw: schema::SceneFile = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map_or((1, 1), |s| error::line_column(text, s.start));
            SceneError::Parse { file: file.to_path_buf(), line, column, message: e.message().to_string() }
        })?;
        for (name, &top) in tops {
            let invalid = |problem| SceneError::Invalid {
                file: file.to_path_buf(),
                line: None,
                field: format!("buildings.{name}"),
                problem,
            };
            let building = raw.buildings.iter_mut().find(|b| b.name() == name);
            match building {
                Some(schema::BuildingFile::Box { max, .. }) => max[2] = top,
                Some(schema::BuildingFile::Extruded { base_m, height_m, .. }) => *height_m = top - *base_m,
                Some(schema::BuildingFile::Mesh { .. }) => return Err(invalid(Problem::MeshTop)),
                None => return Err(invalid(Problem::UnknownBuilding { name: name.clone() })),
            }
        }
        validate::validate(raw, text, file)
    }

    /// The material of a facet or building by index.
    pub fn material(&self, index: usize) -> &Material {
        &self.materials[index].1.material
    }

    /// The reflecting surface of material `index` at `frequency_hz` (a slab where the material
    /// has a thickness).
    pub fn surface(&self, index: usize, frequency_hz: f64) -> Reflector {
        self.materials[index].1.surface(frequency_hz)
    }
}
