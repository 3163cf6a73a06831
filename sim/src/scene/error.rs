//! Scene errors: every one names the file, and where it can the field and line.

use std::path::PathBuf;

use crate::material::ItuMaterial;
use toml::de::{DeTable, DeValue};

/// Why a scene could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The scene file could not be read.
    #[error("{}: cannot read scene file: {source}", file.display())]
    Io {
        /// The scene file.
        file: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// TOML syntax or schema error (unknown field, missing value, wrong type).
    #[error("{}:{line}:{column}: {message}", file.display())]
    Parse {
        /// The scene file.
        file: PathBuf,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The parser's message.
        message: String,
    },
    /// A value that parsed but does not make a valid scene.
    #[error("{}:{}: `{field}`: {problem}", file.display(), line.map_or("?".to_string(), |l| l.to_string()))]
    Invalid {
        /// The scene file.
        file: PathBuf,
        /// 1-based line of the field, when it could be located.
        line: Option<usize>,
        /// Dotted path of the field (`receivers[1].position`).
        field: String,
        /// What is wrong.
        problem: Problem,
    },
    /// A Mitsuba scene XML (the scene TOML's `scene` key) that cannot be used; names the XML
    /// file, the line and the element.
    #[error("{}:{line}: <{element}>: {problem}", file.display())]
    Xml {
        /// The XML file.
        file: PathBuf,
        /// 1-based line of the element.
        line: usize,
        /// The element's tag with its `type` and `id` (`shape type="ply" id="mesh-wall"`).
        element: String,
        /// What is wrong (boxed to keep `SceneError` small).
        problem: Box<XmlProblem>,
    },
    /// A mesh file referenced by a building is missing or malformed.
    #[error("{}: building `{building}`: {problem}", file.display())]
    Mesh {
        /// The scene file.
        file: PathBuf,
        /// The building that references the mesh.
        building: String,
        /// What is wrong with the mesh file.
        problem: MeshError,
    },
}

/// What is wrong with one element of a Mitsuba scene XML.
#[derive(Debug, thiserror::Error)]
pub enum XmlProblem {
    /// The text is not well-formed XML.
    #[error("not well-formed XML: {message}")]
    Syntax {
        /// The XML parser's message.
        message: String,
    },
    /// An element, shape type or transform the loader does not support.
    #[error("unsupported: {what}")]
    Unsupported {
        /// What is unsupported, and what is supported instead.
        what: String,
    },
    /// A bsdf that names no ITU radio material and no `[materials]` entry of the scene TOML.
    #[error("unknown radio material `{name}` (expected an ITU name such as `mat-itu_concrete`, an `itu-radio-material` or `radio-material` bsdf, or a `[materials.{name}]` entry in the scene TOML)")]
    UnknownMaterial {
        /// The bsdf's id without `mat-` (or its `type` string).
        name: String,
    },
    /// A `<ref id=...>` to an id no bsdf has.
    #[error("no bsdf has id `{id}`")]
    UnknownReference {
        /// The id referred to.
        id: String,
    },
    /// A required child or attribute is absent.
    #[error("missing {what}")]
    Missing {
        /// What is required.
        what: String,
    },
    /// An attribute value that does not parse or is out of range.
    #[error("`{attribute}` = `{value}`: expected {expected}")]
    BadValue {
        /// The attribute.
        attribute: String,
        /// Its text.
        value: String,
        /// What was expected.
        expected: String,
    },
    /// Two bsdfs or two shapes share an id.
    #[error("duplicate id `{id}`")]
    Duplicate {
        /// The repeated id.
        id: String,
    },
    /// The shape's mesh file is missing or malformed.
    #[error("{0}")]
    Mesh(MeshError),
}

/// A semantic problem with one field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Problem {
    /// NaN or infinite.
    #[error("value {value} is not finite")]
    NotFinite {
        /// The offending value.
        value: f64,
    },
    /// Zero or negative where a positive value is required.
    #[error("value {value} must be positive")]
    NotPositive {
        /// The offending value.
        value: f64,
    },
    /// Outside an allowed range.
    #[error("value {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// The offending value.
        value: f64,
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// A building name (of a moved top, [`super::Scene::from_file_with_tops`]) that the scene
    /// has no building of.
    #[error("the scene has no building `{name}`")]
    UnknownBuilding {
        /// The name used.
        name: String,
    },
    /// A moved top asked of a mesh building, whose top is its mesh file's.
    #[error("a mesh building's top is its file's and cannot be moved")]
    MeshTop,
    /// A material name that is neither defined nor an ITU-R P.2040 entry.
    #[error("unknown material `{name}`")]
    UnknownMaterial {
        /// The name used.
        name: String,
    },
    /// An ITU-R P.2040 material used at a carrier outside the range its table entry covers.
    #[error("the carrier {carrier_ghz} GHz is outside {}-{} GHz, where ITU-R P.2040 defines `{}` (material `{material}`); give its `relative_permittivity` and `conductivity_s_per_m` at this carrier instead", .itu.valid_ghz().0, .itu.valid_ghz().1, .itu.name())]
    OutsideItuRange {
        /// The scene's material name.
        material: String,
        /// The ITU entry ([`ItuMaterial::valid_ghz`] gives its range).
        itu: ItuMaterial,
        /// The carrier (GHz).
        carrier_ghz: f64,
    },
    /// A material entry that gives neither or both of the two forms.
    #[error("give either `itu` or both `relative_permittivity` and `conductivity_s_per_m`")]
    AmbiguousMaterial,
    /// A field required by another setting is absent.
    #[error("missing: {what}")]
    Missing {
        /// What is required and why.
        what: String,
    },
    /// A station sits inside solid geometry or below the ground.
    #[error("`{station}` is inside `{solid}`")]
    InsideSolid {
        /// Station name.
        station: String,
        /// The building name, or `ground`.
        solid: String,
    },
    /// The flight region has no free point: all of it is inside buildings or below ground.
    #[error("the flight region lies entirely inside solid geometry")]
    FlightRegionInsideSolid,
    /// A polygon or box that cannot be built.
    #[error("degenerate geometry: {what}")]
    Degenerate {
        /// What is degenerate.
        what: String,
    },
    /// Two buildings' interiors share volume (touching is allowed).
    #[error("building `{building}` overlaps building `{other}` (their interiors share volume)")]
    Overlap {
        /// The later building, in file order.
        building: String,
        /// The earlier building it overlaps.
        other: String,
    },
    /// A size that would make the simulator allocate more than it allows.
    #[error("{count} {what} exceed the limit of {max}")]
    TooMany {
        /// What is counted.
        what: String,
        /// How many the scene asks for.
        count: f64,
        /// The most allowed.
        max: usize,
    },
    /// Two entries share a name.
    #[error("duplicate name `{name}`")]
    Duplicate {
        /// The repeated name.
        name: String,
    },
}

/// A missing or malformed mesh file.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be read.
    #[error("{}: cannot read mesh: {source}", file.display())]
    Io {
        /// The mesh file.
        file: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file's contents do not parse.
    #[error("{}:{line}: {message}", file.display())]
    Malformed {
        /// The mesh file.
        file: PathBuf,
        /// 1-based line of the problem.
        line: usize,
        /// What was expected and found.
        message: String,
    },
    /// A binary PLY body that does not parse.
    #[error("{}: byte {offset}: {message}", file.display())]
    MalformedBinary {
        /// The mesh file.
        file: PathBuf,
        /// Offset (bytes from the start of the file) of the value being read.
        offset: usize,
        /// What was expected and found.
        message: String,
    },
    /// The extension is neither `.ply` nor `.obj`.
    #[error("{}: unsupported mesh format (expected .ply or .obj)", file.display())]
    Format {
        /// The mesh file.
        file: PathBuf,
    },
}

/// 1-based (line, column) of a byte offset in `source`.
pub(crate) fn line_column(source: &str, offset: usize) -> (usize, usize) {
    let before = &source[..offset.min(source.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
    (line, column)
}

/// The 1-based line of the dotted `field` (`receivers[1].position`) in `source`, if present.
pub(crate) fn locate(source: &str, field: &str) -> Option<usize> {
    let root = DeTable::parse(source).ok()?;
    let mut span = root.span();
    let mut table: Option<&DeTable> = Some(root.get_ref());
    let mut value: Option<&DeValue> = None;
    for part in field.split('.') {
        let (key, index) = match part.split_once('[') {
            Some((k, rest)) => (k, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (part, None),
        };
        let current = match value {
            Some(DeValue::Table(t)) => t,
            Some(_) => return None,
            None => table.take()?,
        };
        let entry = current.get(key)?;
        span = entry.span();
        value = Some(entry.get_ref());
        if let Some(i) = index {
            let DeValue::Array(items) = entry.get_ref() else { return None };
            let item = items.get(i)?;
            span = item.span();
            value = Some(item.get_ref());
        }
    }
    Some(line_column(source, span.start).0)
}
