//! Mitsuba 3 scene XML as Sionna RT writes it (and Blender's Mitsuba exporter), read into
//! triangle meshes with radio materials, so that a scene TOML's `scene = "file.xml"` can add
//! its shapes as buildings.
//!
//! # The supported subset
//!
//! - The root `<scene version="...">`. Rendering-only children (`integrator`, `sensor`,
//!   `emitter`, `film`, `sampler`, `rfilter`, `texture`, `medium`, `phase`, `default`) are
//!   ignored, top level or inside a shape; any other element is an error.
//! - `<bsdf id="...">` at top level or nested in a shape. Its radio material, in order:
//!   a `[materials.<id without mat->]` entry of the scene TOML; for `type="itu-radio-material"`,
//!   its `<string name="type" value="concrete"/>` (an ITU-R P.2040 name, `itu_` optional); for
//!   `type="radio-material"`, its `<float name="relative_permittivity">` (default 1) and
//!   `<float name="conductivity">` (S/m, default 0); for any other type (`diffuse`,
//!   `twosided`, `principled`, ...) the id as Sionna names ITU materials, `mat-itu_<name>` or
//!   `itu_<name>` (`mat-itu_medium_dry_ground`), `<name>` one of [`ItuMaterial::ALL`].
//! - `<shape type="ply">` or `<shape type="obj">` with `<string name="filename" value="..."/>`
//!   (relative to the XML's folder), one bsdf (`<ref id="..."/>` or a nested `<bsdf>`), and an
//!   optional `<transform name="to_world">`. Other properties (`face_normals`, ...) are
//!   ignored. The building's name is the shape's id without Sionna's `mesh-` prefix (or the
//!   mesh file's stem).
//! - In `to_world`, applied in file order (each one after the previous): `<matrix value="16
//!   numbers"/>` (row-major 4x4 affine, or 9 numbers for 3x3), `<translate x= y= z=/>` (or
//!   `value="x y z"`), `<scale value="s"/>` (or `value="x y z"`, or `x= y= z=`), and
//!   `<rotate x= y= z= angle="deg"/>` (or `value="x y z"`) about an axis through the origin,
//!   right-handed. Numbers may be separated by spaces or commas. `lookat` is not supported.
//!
//! Coordinates are taken as metres in the scene frame (Sionna's convention: z up).
//!
//! Every problem is a [`SceneError::Xml`] naming the XML file, the line and the element.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Matrix4, Unit, Vector3};
use roxmltree::{Document, Node};

use super::error::{SceneError, XmlProblem};
use super::mesh_file::{read_mesh, MeshData};
use crate::material::{ItuMaterial, Material, SurfaceMaterial};
use crate::math::Vec3;

/// One shape of the XML: its mesh in the scene frame and its radio material.
#[derive(Clone, Debug)]
pub struct MitsubaShape {
    /// Building name: the shape's id without `mesh-`, or the mesh file's stem.
    pub name: String,
    /// The shape's bsdf.
    pub bsdf: MitsubaBsdf,
    /// Vertices (m, `to_world` applied) and triangles.
    pub mesh: MeshData,
    /// 1-based line of the `<shape>` element.
    pub line: usize,
    /// The element, as errors name it.
    pub element: String,
}

/// A bsdf as far as the XML alone determines its radio material.
#[derive(Clone, Debug)]
pub struct MitsubaBsdf {
    /// The id without `mat-` (`itu_concrete`); `None` for an anonymous nested bsdf.
    pub name: Option<String>,
    /// The material the XML states, if any (see the module docs).
    pub material: Option<Material>,
    /// The radio material's `<float name="thickness">` (m): a slab; absent, a half-space.
    pub thickness_m: Option<f64>,
    /// What the material was looked up by (the `type` string or the id), for errors.
    pub lookup: String,
    /// 1-based line of the `<bsdf>` element.
    pub line: usize,
    /// The element, as errors name it.
    pub element: String,
}

/// Elements that only matter for rendering; skipped wherever they appear.
const RENDERING_ONLY: [&str; 10] =
    ["integrator", "sensor", "emitter", "film", "sampler", "rfilter", "texture", "medium", "phase", "default"];

/// Property elements of a shape other than `filename`; ignored.
const PROPERTIES: [&str; 8] = ["boolean", "integer", "float", "string", "rgb", "spectrum", "point", "vector"];

/// Reads `file` and returns its shapes in file order.
pub fn read_mitsuba(file: &Path) -> Result<Vec<MitsubaShape>, SceneError> {
    let text = std::fs::read_to_string(file).map_err(|source| SceneError::Io { file: file.to_path_buf(), source })?;
    let doc = Document::parse(&text).map_err(|e| SceneError::Xml {
        file: file.to_path_buf(),
        line: e.pos().row as usize,
        element: "document".into(),
        problem: Box::new(XmlProblem::Syntax { message: e.to_string() }),
    })?;
    Reader { file, doc: &doc }.shapes()
}

/// Resolves a shape's material against the scene's `materials` (the TOML's, then those added
/// so far), adding the XML's own material under the bsdf's name when it is new. Returns the
/// index into `materials`.
pub fn resolve_material(
    file: &Path,
    bsdf: &MitsubaBsdf,
    materials: &mut Vec<(String, SurfaceMaterial)>,
) -> Result<usize, SceneError> {
    if let Some(i) = bsdf.name.as_ref().and_then(|n| materials.iter().position(|(m, _)| m == n)) {
        return Ok(i);
    }
    let Some(material) = bsdf.material.clone() else {
        return Err(SceneError::Xml {
            file: file.to_path_buf(),
            line: bsdf.line,
            element: bsdf.element.clone(),
            problem: Box::new(XmlProblem::UnknownMaterial { name: bsdf.lookup.clone() }),
        });
    };
    let name = bsdf.name.clone().unwrap_or_else(|| format!("{}:{}", file.display(), bsdf.line));
    materials.push((name, SurfaceMaterial { material, thickness_m: bsdf.thickness_m }));
    Ok(materials.len() - 1)
}

/// The ITU entry a Sionna material id or `type` string names: `[mat-][itu_]<name>`.
fn itu_name(name: &str) -> Option<ItuMaterial> {
    let name = name.strip_prefix("mat-").unwrap_or(name);
    ItuMaterial::from_name(name.strip_prefix("itu_").unwrap_or(name))
}

struct Reader<'a, 'input> {
    file: &'a Path,
    doc: &'a Document<'input>,
}

type Read<T> = Result<T, SceneError>;

/// `tag type="..." id="..."`, as errors name an element.
fn describe(node: Node) -> String {
    let mut s = node.tag_name().name().to_string();
    for key in ["type", "name", "id"] {
        if let Some(v) = node.attribute(key) {
            s.push_str(&format!(" {key}=\"{v}\""));
        }
    }
    s
}

fn elements<'a, 'input>(node: Node<'a, 'input>) -> impl Iterator<Item = Node<'a, 'input>> {
    node.children().filter(Node::is_element)
}

impl Reader<'_, '_> {
    fn line(&self, node: Node) -> usize {
        self.doc.text_pos_at(node.range().start).row as usize
    }

    fn error(&self, node: Node, problem: XmlProblem) -> SceneError {
        SceneError::Xml {
            file: self.file.to_path_buf(),
            line: self.line(node),
            element: describe(node),
            problem: Box::new(problem),
        }
    }

    fn unsupported(&self, node: Node, what: impl Into<String>) -> SceneError {
        self.error(node, XmlProblem::Unsupported { what: what.into() })
    }

    fn shapes(&self) -> Read<Vec<MitsubaShape>> {
        let root = self.doc.root_element();
        if root.tag_name().name() != "scene" {
            return Err(self.unsupported(root, "the root element must be <scene>"));
        }
        let mut bsdfs: HashMap<&str, Node> = HashMap::new();
        for node in elements(root).filter(|n| n.tag_name().name() == "bsdf") {
            let id = node
                .attribute("id")
                .ok_or_else(|| self.error(node, XmlProblem::Missing { what: "`id` of a top-level bsdf".into() }))?;
            if bsdfs.insert(id, node).is_some() {
                return Err(self.error(node, XmlProblem::Duplicate { id: id.into() }));
            }
        }
        let mut shapes: Vec<MitsubaShape> = Vec::new();
        for node in elements(root) {
            match node.tag_name().name() {
                "bsdf" => {}
                "shape" => {
                    let shape = self.shape(node, &bsdfs)?;
                    if shapes.iter().any(|s| s.name == shape.name) {
                        return Err(self.error(node, XmlProblem::Duplicate { id: shape.name }));
                    }
                    shapes.push(shape);
                }
                tag if RENDERING_ONLY.contains(&tag) => {}
                tag => {
                    return Err(self.unsupported(
                        node,
                        format!("element <{tag}> (expected <bsdf>, <shape> or rendering-only elements)"),
                    ))
                }
            }
        }
        Ok(shapes)
    }

    fn shape(&self, node: Node, bsdfs: &HashMap<&str, Node>) -> Read<MitsubaShape> {
        let ty = node.attribute("type").unwrap_or("");
        if !matches!(ty, "ply" | "obj") {
            return Err(self.unsupported(node, format!("shape type `{ty}` (expected `ply` or `obj`)")));
        }
        let (mut filename, mut bsdf, mut to_world) = (None, None, Matrix4::identity());
        for child in elements(node) {
            match child.tag_name().name() {
                "string" if child.attribute("name") == Some("filename") => {
                    filename = Some(self.attribute(child, "value")?);
                }
                "ref" => {
                    let id = self.attribute(child, "id")?;
                    let target = bsdfs
                        .get(id)
                        .ok_or_else(|| self.error(child, XmlProblem::UnknownReference { id: id.into() }))?;
                    bsdf = Some(self.bsdf(*target)?);
                }
                "bsdf" => bsdf = Some(self.bsdf(child)?),
                "transform" if child.attribute("name") == Some("to_world") => {
                    to_world = self.transform(child)?;
                }
                "transform" => return Err(self.unsupported(child, "a transform other than `to_world`")),
                tag if PROPERTIES.contains(&tag) || RENDERING_ONLY.contains(&tag) => {}
                tag => return Err(self.unsupported(child, format!("element <{tag}> inside a shape"))),
            }
        }
        let filename = filename.ok_or_else(|| {
            self.error(node, XmlProblem::Missing { what: "<string name=\"filename\" value=\"...\"/>".into() })
        })?;
        let bsdf = bsdf.ok_or_else(|| {
            self.error(node, XmlProblem::Missing { what: "a bsdf (<ref id=\"...\"/> or a nested <bsdf>)".into() })
        })?;
        let path: PathBuf = self.file.parent().unwrap_or(Path::new(".")).join(filename);
        let mut mesh = read_mesh(&path).map_err(|e| self.error(node, XmlProblem::Mesh(e)))?;
        for v in &mut mesh.vertices {
            let p = to_world.transform_point(&nalgebra::Point3::new(v.x, v.y, v.z));
            *v = Vec3::new(p.x, p.y, p.z);
        }
        let name = match node.attribute("id") {
            Some(id) => id.strip_prefix("mesh-").unwrap_or(id).to_string(),
            None => path.file_stem().map_or_else(|| filename.to_string(), |s| s.to_string_lossy().into_owned()),
        };
        Ok(MitsubaShape { name, bsdf, mesh, line: self.line(node), element: describe(node) })
    }

    /// What the XML says about a bsdf's radio material (see the module docs).
    fn bsdf(&self, node: Node) -> Read<MitsubaBsdf> {
        let id = node.attribute("id");
        let name = id.map(|id| id.strip_prefix("mat-").unwrap_or(id).to_string());
        let property = |tag: &str, key: &str| {
            elements(node).find(|c| c.tag_name().name() == tag && c.attribute("name") == Some(key))
        };
        let (material, lookup) = match node.attribute("type") {
            Some("itu-radio-material") => match property("string", "type") {
                Some(t) => {
                    let value = self.attribute(t, "value")?;
                    (itu_name(value).map(Material::Itu), value.to_string())
                }
                None => (id.and_then(itu_name).map(Material::Itu), id.unwrap_or_default().to_string()),
            },
            Some("radio-material") => {
                let value = |key: &str, default: f64, min: f64| -> Read<f64> {
                    let Some(p) = property("float", key) else { return Ok(default) };
                    let text = self.attribute(p, "value")?;
                    text.trim().parse::<f64>().ok().filter(|v| v.is_finite() && *v >= min).ok_or_else(|| {
                        self.error(
                            p,
                            XmlProblem::BadValue {
                                attribute: "value".into(),
                                value: text.into(),
                                expected: format!("a finite number >= {min}"),
                            },
                        )
                    })
                };
                let material = Material::Custom {
                    relative_permittivity: value("relative_permittivity", 1.0, 1.0)?,
                    conductivity_s_per_m: value("conductivity", 0.0, 0.0)?,
                };
                (Some(material), id.unwrap_or_default().to_string())
            }
            _ => {
                let nested = elements(node).find(|c| c.tag_name().name() == "bsdf");
                match (id, nested) {
                    (None, Some(inner)) => return self.bsdf(inner),
                    _ => (id.and_then(itu_name).map(Material::Itu), id.unwrap_or("(no id)").to_string()),
                }
            }
        };
        let lookup = lookup.strip_prefix("mat-").unwrap_or(&lookup).to_string();
        let thickness_m = match property("float", "thickness") {
            Some(p) => {
                let text = self.attribute(p, "value")?;
                Some(text.trim().parse::<f64>().ok().filter(|v| v.is_finite() && *v > 0.0).ok_or_else(|| {
                    self.error(
                        p,
                        XmlProblem::BadValue {
                            attribute: "value".into(),
                            value: text.into(),
                            expected: "a finite thickness > 0 (m)".into(),
                        },
                    )
                })?)
            }
            None => None,
        };
        Ok(MitsubaBsdf { name, material, thickness_m, lookup, line: self.line(node), element: describe(node) })
    }

    fn attribute<'n>(&self, node: Node<'n, '_>, key: &str) -> Read<&'n str> {
        node.attribute(key).ok_or_else(|| self.error(node, XmlProblem::Missing { what: format!("attribute `{key}`") }))
    }

    /// Numbers separated by whitespace and/or commas.
    fn numbers(&self, node: Node, key: &str, text: &str, counts: &[usize]) -> Read<Vec<f64>> {
        let values: Option<Vec<f64>> = text
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .map(|s| s.parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect();
        match values {
            Some(v) if counts.contains(&v.len()) => Ok(v),
            _ => Err(self.error(
                node,
                XmlProblem::BadValue {
                    attribute: key.into(),
                    value: text.into(),
                    expected: format!(
                        "{} finite numbers",
                        counts.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(" or ")
                    ),
                },
            )),
        }
    }

    /// A vector from `value="x y z"` (or one number, repeated, where `scalar_ok`) or from
    /// `x`, `y`, `z` attributes, each defaulting to `default`.
    fn vector(&self, node: Node, default: f64, scalar_ok: bool) -> Read<Vector3<f64>> {
        if let Some(text) = node.attribute("value") {
            let counts: &[usize] = if scalar_ok { &[1, 3] } else { &[3] };
            let v = self.numbers(node, "value", text, counts)?;
            return Ok(if v.len() == 1 { Vector3::repeat(v[0]) } else { Vector3::new(v[0], v[1], v[2]) });
        }
        let mut out = Vector3::repeat(default);
        for (i, key) in ["x", "y", "z"].into_iter().enumerate() {
            if let Some(text) = node.attribute(key) {
                out[i] = self.numbers(node, key, text, &[1])?[0];
            }
        }
        Ok(out)
    }

    /// The `to_world` matrix: each child applied after the ones before it.
    fn transform(&self, node: Node) -> Read<Matrix4<f64>> {
        let mut m = Matrix4::identity();
        for child in elements(node) {
            let step = match child.tag_name().name() {
                "matrix" => {
                    let v = self.numbers(child, "value", self.attribute(child, "value")?, &[9, 16])?;
                    if v.len() == 9 {
                        Matrix3::from_row_slice(&v).to_homogeneous()
                    } else {
                        let full = Matrix4::from_row_slice(&v);
                        if full.row(3) != nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0) {
                            return Err(self.unsupported(child, "a projective matrix (the last row must be 0 0 0 1)"));
                        }
                        full
                    }
                }
                "translate" => Matrix4::new_translation(&self.vector(child, 0.0, false)?),
                "scale" => Matrix4::new_nonuniform_scaling(&self.vector(child, 1.0, true)?),
                "rotate" => {
                    let axis = self.vector(child, 0.0, false)?;
                    let angle = self.numbers(child, "angle", self.attribute(child, "angle")?, &[1])?[0];
                    let axis = Unit::try_new(axis, 1e-12).ok_or_else(|| {
                        self.error(
                            child,
                            XmlProblem::BadValue {
                                attribute: "x, y, z".into(),
                                value: format!("{} {} {}", axis.x, axis.y, axis.z),
                                expected: "a non-zero rotation axis".into(),
                            },
                        )
                    })?;
                    Matrix4::from_axis_angle(&axis, angle.to_radians())
                }
                tag => {
                    return Err(self.unsupported(
                        child,
                        format!("<{tag}> in a transform (expected matrix, translate, scale or rotate)"),
                    ))
                }
            };
            m = step * m;
        }
        Ok(m)
    }
}
