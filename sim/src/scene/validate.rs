//! Turns a parsed [`SceneFile`] into a validated [`Scene`], checking every value once.

use std::path::Path;

use super::error::{locate, Problem, SceneError, XmlProblem};
use super::mesh_file::read_mesh;
use super::mitsuba::{read_mitsuba, resolve_material};
use super::schema::{ArrayFile, BounceSetting, BuildingFile, NoiseFile, SceneFile, StationFile};
use super::{Building, DiffuseSettings, FlightRegion, Ground, RadioSettings, Scene, Station, TargetSettings};
use crate::antenna::{Array, ArrayLayout};
use crate::geometry::{Solid, World};
use crate::material::{ItuMaterial, Material, SurfaceMaterial};
use crate::math::{db_to_linear, Vec3};
use crate::noise::NoiseModel;
use crate::paths::diffuse::point_count;
use crate::paths::specular::MAX_ORDER;

/// Carries the file and its text so that errors can name both the field and its line.
struct Checker<'a> {
    file: &'a Path,
    source: &'a str,
}

type Checked<T> = Result<T, SceneError>;

/// Most subcarriers a scene may use (5G NR's largest FFT is 4096; the dataset uses 1280).
pub const MAX_SUBCARRIERS: usize = 1 << 16;
/// Most elements of one antenna array.
pub const MAX_ARRAY_ELEMENTS: usize = 1024;
/// Most diffuse scattering points over all facets (each is traced once per receiver).
pub const MAX_SCATTER_POINTS: usize = 1_000_000;

impl Checker<'_> {
    fn invalid(&self, field: &str, problem: Problem) -> SceneError {
        SceneError::Invalid {
            file: self.file.to_path_buf(),
            line: locate(self.source, field),
            field: field.to_string(),
            problem,
        }
    }

    fn finite(&self, field: &str, value: f64) -> Checked<f64> {
        if value.is_finite() {
            Ok(value)
        } else {
            Err(self.invalid(field, Problem::NotFinite { value }))
        }
    }

    fn positive(&self, field: &str, value: f64) -> Checked<f64> {
        if self.finite(field, value)? > 0.0 {
            Ok(value)
        } else {
            Err(self.invalid(field, Problem::NotPositive { value }))
        }
    }

    fn count(&self, field: &str, value: usize) -> Checked<usize> {
        if value > 0 {
            Ok(value)
        } else {
            Err(self.invalid(field, Problem::NotPositive { value: 0.0 }))
        }
    }

    /// `count` (possibly huge, so a float) is at most `max`.
    fn at_most(&self, field: &str, what: &str, count: f64, max: usize) -> Checked<()> {
        if count <= max as f64 {
            Ok(())
        } else {
            Err(self.invalid(field, Problem::TooMany { what: what.into(), count, max }))
        }
    }

    fn in_range(&self, field: &str, value: f64, min: f64, max: f64) -> Checked<f64> {
        if (min..=max).contains(&self.finite(field, value)?) {
            Ok(value)
        } else {
            Err(self.invalid(field, Problem::OutOfRange { value, min, max }))
        }
    }

    fn point(&self, field: &str, v: [f64; 3]) -> Checked<Vec3> {
        for x in v {
            self.finite(field, x)?;
        }
        Ok(Vec3::new(v[0], v[1], v[2]))
    }

    /// `min` and `max` corners with `max - min` positive on every axis.
    fn corners(&self, field: &str, min: [f64; 3], max: [f64; 3]) -> Checked<(Vec3, Vec3)> {
        let lo = self.point(&format!("{field}.min"), min)?;
        let hi = self.point(&format!("{field}.max"), max)?;
        for extent in (hi - lo).to_array() {
            self.positive(&format!("{field}.max"), extent)?;
        }
        Ok((lo, hi))
    }
}

fn material_index(
    c: &Checker,
    field: &str,
    name: &str,
    materials: &mut Vec<(String, SurfaceMaterial)>,
) -> Checked<usize> {
    if let Some(i) = materials.iter().position(|(n, _)| n == name) {
        return Ok(i);
    }
    let itu = ItuMaterial::from_name(name)
        .ok_or_else(|| c.invalid(field, Problem::UnknownMaterial { name: name.to_string() }))?;
    materials.push((name.to_string(), SurfaceMaterial::half_space(Material::Itu(itu))));
    Ok(materials.len() - 1)
}

fn array(c: &Checker, field: &str, a: &ArrayFile, wavelength: f64) -> Checked<Array> {
    let need = |key: &str, v: Option<usize>| {
        let f = format!("{field}.{key}");
        let v = v.ok_or_else(|| c.invalid(field, Problem::Missing { what: format!("`{key}` for this layout") }))?;
        c.count(&f, v)
    };
    let (rows, columns) = match a.layout {
        ArrayLayout::Single => (1, 1),
        ArrayLayout::Ula => (1, need("elements", a.elements)?),
        ArrayLayout::Upa => (need("rows", a.rows)?, need("columns", a.columns)?),
    };
    c.at_most(field, "antenna elements", rows as f64 * columns as f64, MAX_ARRAY_ELEMENTS)?;
    let spacing = c.positive(&format!("{field}.spacing_wavelengths"), a.spacing_wavelengths)?;
    let az = c.finite(&format!("{field}.azimuth_deg"), a.azimuth_deg)?;
    let el = c.in_range(&format!("{field}.elevation_deg"), a.elevation_deg, -90.0, 90.0)?;
    Ok(Array::new(rows, columns, spacing * wavelength, a.pattern, az.to_radians(), el.to_radians()))
}

fn station(c: &Checker, field: &str, s: &StationFile, wavelength: f64) -> Checked<Station> {
    let power_w = match s.power_dbm {
        Some(dbm) => Some(db_to_linear(c.finite(&format!("{field}.power_dbm"), dbm)? - 30.0)),
        None => None,
    };
    Ok(Station {
        name: s.name.clone(),
        position: c.point(&format!("{field}.position"), s.position)?,
        power_w,
        array: array(c, &format!("{field}.array"), &s.array, wavelength)?,
    })
}

fn building(
    c: &Checker,
    index: usize,
    b: &BuildingFile,
    materials: &mut Vec<(String, SurfaceMaterial)>,
) -> Checked<Building> {
    let field = format!("buildings[{index}]");
    let sub = |key: &str| format!("{field}.{key}");
    let (name, material, solid) = match b {
        BuildingFile::Box { name, material, min, max } => {
            let (lo, hi) = c.corners(&field, *min, *max)?;
            (name, material, Solid::cuboid(lo, hi))
        }
        BuildingFile::Extruded { name, material, footprint, base_m, height_m } => {
            for p in footprint {
                c.finite(&sub("footprint"), p[0])?;
                c.finite(&sub("footprint"), p[1])?;
            }
            let base = c.finite(&sub("base_m"), *base_m)?;
            let height = c.positive(&sub("height_m"), *height_m)?;
            let solid = Solid::extruded(footprint, base, height)
                .map_err(|what| c.invalid(&sub("footprint"), Problem::Degenerate { what }))?;
            (name, material, solid)
        }
        BuildingFile::Mesh { name, material, file, offset, scale } => {
            let path = c.file.parent().unwrap_or(Path::new(".")).join(file);
            let mesh = read_mesh(&path).map_err(|problem| SceneError::Mesh {
                file: c.file.to_path_buf(),
                building: name.clone(),
                problem,
            })?;
            let offset = c.point(&sub("offset"), *offset)?;
            let scale = c.positive(&sub("scale"), *scale)?;
            (name, material, Solid::from_mesh(&mesh, scale, offset))
        }
    };
    Ok(Building { name: name.clone(), material: material_index(c, &sub("material"), material, materials)?, solid })
}

/// Validates `raw`, read from `file` whose text is `source`.
pub(super) fn validate(raw: SceneFile, source: &str, file: &Path) -> Checked<Scene> {
    let c = Checker { file, source };
    let r = &raw.radio;
    let radio = RadioSettings {
        carrier_hz: c.positive("radio.carrier_hz", r.carrier_hz)?,
        subcarrier_spacing_hz: c.positive("radio.subcarrier_spacing_hz", r.subcarrier_spacing_hz)?,
        num_subcarriers: {
            let k = c.count("radio.num_subcarriers", r.num_subcarriers)?;
            c.at_most("radio.num_subcarriers", "subcarriers", k as f64, MAX_SUBCARRIERS)?;
            k
        },
        snapshot_interval_s: c.positive("radio.snapshot_interval_s", r.snapshot_interval_s)?,
        polarization: r.polarization,
        reflection_order: c.in_range("radio.reflection_order", r.reflection_order as f64, 0.0, MAX_ORDER as f64)?
            as usize,
    };
    let wavelength = radio.wavelength_m();

    let mut materials = Vec::new();
    for (name, m) in &raw.materials {
        let field = format!("materials.{name}");
        let material =
            match (&m.itu, m.relative_permittivity, m.conductivity_s_per_m) {
                (Some(itu), None, None) => Material::Itu(ItuMaterial::from_name(itu).ok_or_else(|| {
                    c.invalid(&format!("{field}.itu"), Problem::UnknownMaterial { name: itu.clone() })
                })?),
                (None, Some(eps), Some(sigma)) => Material::Custom {
                    relative_permittivity: c.in_range(&format!("{field}.relative_permittivity"), eps, 1.0, f64::MAX)?,
                    conductivity_s_per_m: c.in_range(&format!("{field}.conductivity_s_per_m"), sigma, 0.0, f64::MAX)?,
                },
                _ => return Err(c.invalid(&field, Problem::AmbiguousMaterial)),
            };
        let thickness_m = match m.thickness_m {
            Some(d) => Some(c.in_range(&format!("{field}.thickness_m"), d, f64::MIN_POSITIVE, f64::MAX)?),
            None => None,
        };
        materials.push((name.clone(), SurfaceMaterial { material, thickness_m }));
    }

    let ground = match &raw.ground {
        Some(g) => Some(Ground {
            height_m: c.finite("ground.height_m", g.height_m)?,
            material: material_index(&c, "ground.material", &g.material, &mut materials)?,
            half_extent_m: c.positive("ground.half_extent_m", g.half_extent_m)?,
        }),
        None => None,
    };
    let mut buildings = raw
        .buildings
        .iter()
        .enumerate()
        .map(|(i, b)| building(&c, i, b, &mut materials))
        .collect::<Checked<Vec<_>>>()?;
    if let Some(xml) = &raw.scene {
        let xml = file.parent().unwrap_or(Path::new(".")).join(xml);
        for shape in read_mitsuba(&xml)? {
            let material = resolve_material(&xml, &shape.bsdf, &mut materials)?;
            if buildings.iter().any(|b| b.name == shape.name) {
                return Err(SceneError::Xml {
                    file: xml,
                    line: shape.line,
                    element: shape.element,
                    problem: Box::new(XmlProblem::Duplicate { id: shape.name }),
                });
            }
            let solid = Solid::from_mesh(&shape.mesh, 1.0, Vec3::ZERO);
            buildings.push(Building { name: shape.name, material, solid });
        }
    }
    for (i, b) in buildings.iter().enumerate() {
        if buildings[..i].iter().any(|o| o.name == b.name) {
            let field = format!("buildings[{i}].name");
            return Err(c.invalid(&field, Problem::Duplicate { name: b.name.clone() }));
        }
    }
    let world = World::new(&buildings, ground.as_ref());
    for f in world.facets() {
        let (name, surface) = &materials[f.material];
        if let Material::Itu(itu) = surface.material {
            let ((min_ghz, max_ghz), carrier_ghz) = (itu.valid_ghz(), radio.carrier_hz / 1e9);
            if !(min_ghz..=max_ghz).contains(&carrier_ghz) {
                let problem = Problem::OutsideItuRange { material: name.clone(), itu, carrier_ghz };
                return Err(c.invalid("radio.carrier_hz", problem));
            }
        }
    }
    if let Some((other, later)) = world.first_overlap() {
        let index = buildings.iter().position(|b| b.name == later).expect("solids are buildings");
        return Err(c.invalid(
            &format!("buildings[{index}]"),
            Problem::Overlap { building: later.to_string(), other: other.to_string() },
        ));
    }

    let transmitter = station(&c, "transmitter", &raw.transmitter, wavelength)?;
    if raw.receivers.is_empty() {
        return Err(c.invalid("receivers", Problem::Missing { what: "at least one receiver".into() }));
    }
    let receivers = raw
        .receivers
        .iter()
        .enumerate()
        .map(|(i, s)| station(&c, &format!("receivers[{i}]"), s, wavelength))
        .collect::<Checked<Vec<_>>>()?;
    for (i, s) in receivers.iter().enumerate() {
        if receivers[..i].iter().any(|o| o.name == s.name) {
            let field = format!("receivers[{i}].name");
            return Err(c.invalid(&field, Problem::Duplicate { name: s.name.clone() }));
        }
    }
    let fields =
        std::iter::once("transmitter".to_string()).chain((0..receivers.len()).map(|i| format!("receivers[{i}]")));
    for (field, s) in fields.zip(std::iter::once(&transmitter).chain(&receivers)) {
        if let Some(solid) = world.solid_containing(s.position) {
            return Err(c.invalid(
                &format!("{field}.position"),
                Problem::InsideSolid { station: s.name.clone(), solid: solid.to_string() },
            ));
        }
    }

    let max_bounces = match raw.target.bounces {
        BounceSetting::Flag(true) => radio.reflection_order,
        BounceSetting::Flag(false) => 0,
        BounceSetting::Count(n) => c.in_range("target.bounces", n as f64, 0.0, MAX_ORDER as f64)? as usize,
    };
    let target = TargetSettings {
        rcs_m2: c.positive("target.rcs_m2", raw.target.rcs_m2)?,
        max_bounces,
        depolarization: c.in_range("target.depolarization", raw.target.depolarization, 0.0, 1.0)?,
    };
    let noise = match raw.noise {
        NoiseFile::None {} => NoiseModel::None,
        NoiseFile::Thermal { noise_figure_db, temperature_k } => NoiseModel::Thermal {
            noise_figure: db_to_linear(c.in_range("noise.noise_figure_db", noise_figure_db, 0.0, 100.0)?),
            temperature_k: c.positive("noise.temperature_k", temperature_k)?,
            tx_power_w: transmitter.power_w.ok_or_else(|| {
                c.invalid("transmitter", Problem::Missing { what: "`power_dbm` (thermal noise needs it)".into() })
            })?,
        },
        NoiseFile::Snr { snr_db } => NoiseModel::Snr { snr: db_to_linear(c.finite("noise.snr_db", snr_db)?) },
    };

    let f = &raw.flight;
    let (min, max) = c.corners("flight", f.min, f.max)?;
    for (i, &h) in f.altitudes_m.iter().enumerate() {
        c.in_range(&format!("flight.altitudes_m[{i}]"), h, min.z, max.z)?;
    }
    for (i, &v) in f.max_speeds_mps.iter().enumerate() {
        c.positive(&format!("flight.max_speeds_mps[{i}]"), v)?;
    }
    let flight =
        FlightRegion { min, max, altitudes_m: f.altitudes_m.clone(), max_speeds_mps: f.max_speeds_mps.clone() };
    if flight.sample_grid(5).all(|p| world.solid_containing(p).is_some()) {
        return Err(c.invalid("flight", Problem::FlightRegionInsideSolid));
    }

    let diffuse = match &raw.diffuse {
        Some(d) => {
            let margin = c.in_range("diffuse.ground_margin_m", d.ground_margin_m, 0.0, f64::MAX)?;
            let corners = [flight.min, flight.max].into_iter();
            let points: Vec<Vec3> = corners.chain(receivers.iter().chain([&transmitter]).map(|s| s.position)).collect();
            let low = points.iter().fold(Vec3::INFINITY, |a, p| a.min(*p)) - margin;
            let high = points.iter().fold(Vec3::NEG_INFINITY, |a, p| a.max(*p)) + margin;
            let settings = DiffuseSettings {
                scattering_coefficient: c.in_range(
                    "diffuse.scattering_coefficient",
                    d.scattering_coefficient,
                    0.0,
                    1.0,
                )?,
                density_per_m2: c.positive("diffuse.density_per_m2", d.density_per_m2)?,
                seed: d.seed,
                ground_window: ground.is_some().then_some([low.x, low.y, high.x, high.y]),
            };
            let points: usize = world.facets().iter().map(|f| point_count(f, &settings)).sum();
            c.at_most("diffuse.density_per_m2", "diffuse scattering points", points as f64, MAX_SCATTER_POINTS)?;
            Some(settings)
        }
        None => None,
    };

    Ok(Scene {
        name: raw.name,
        description: raw.description,
        radio,
        materials,
        ground,
        buildings,
        transmitter,
        receivers,
        target,
        noise,
        flight,
        diffuse,
        world,
    })
}
