//! Readers for triangle meshes in PLY (ASCII, binary little-endian and binary big-endian, as
//! Blender and Sionna RT write them) and Wavefront OBJ. Polygons with more than three vertices
//! (quads) are fan-triangulated: `[a, b, c, d]` gives `[a, b, c]` and `[a, c, d]`. Coordinates
//! are metres in the mesh's own frame (before a building's `scale` and `offset`, or a Mitsuba
//! shape's `to_world`). Errors name the file and the line (text) or byte offset (binary).

use std::path::Path;

use super::error::MeshError;
use crate::math::Vec3;

/// Vertices (m) and triangles (indices into the vertices) of one mesh.
#[derive(Clone, Debug, Default)]
pub struct MeshData {
    /// Vertex positions (m).
    pub vertices: Vec<Vec3>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

/// Reads a `.ply` (ASCII or binary) or `.obj` file.
pub fn read_mesh(file: &Path) -> Result<MeshData, MeshError> {
    let ext = file.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if !matches!(ext.as_deref(), Some("obj" | "ply")) {
        return Err(MeshError::Format { file: file.to_path_buf() });
    }
    let bytes = std::fs::read(file).map_err(|source| MeshError::Io { file: file.to_path_buf(), source })?;
    let malformed = |line: usize, message: String| MeshError::Malformed { file: file.to_path_buf(), line, message };
    if ext.as_deref() == Some("ply") {
        return parse_ply(&bytes, file);
    }
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        let line = bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count() + 1;
        malformed(line, "not UTF-8 text".into())
    })?;
    let mesh = parse_obj(text).map_err(|(l, m)| malformed(l, m))?;
    if mesh.triangles.is_empty() {
        return Err(malformed(text.lines().count().max(1), "no faces".into()));
    }
    Ok(mesh)
}

type ParseResult<T> = Result<T, (usize, String)>;

fn parse_floats(line_no: usize, fields: &[&str]) -> ParseResult<Vec3> {
    let mut xyz = [0.0; 3];
    for (slot, field) in xyz.iter_mut().zip(fields) {
        *slot = field
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| (line_no, format!("expected a finite coordinate, found `{field}`")))?;
    }
    if fields.len() < 3 {
        return Err((line_no, format!("expected 3 coordinates, found {}", fields.len())));
    }
    Ok(Vec3::new(xyz[0], xyz[1], xyz[2]))
}

fn push_polygon(mesh: &mut MeshData, line_no: usize, indices: &[u32], num_vertices: usize) -> ParseResult<()> {
    if indices.len() < 3 {
        return Err((line_no, format!("a face needs 3 vertices, found {}", indices.len())));
    }
    if let Some(&bad) = indices.iter().find(|&&i| i as usize >= num_vertices) {
        return Err((line_no, format!("vertex index {bad} out of range ({num_vertices} vertices)")));
    }
    for w in 1..indices.len() - 1 {
        mesh.triangles.push([indices[0], indices[w], indices[w + 1]]);
    }
    Ok(())
}

/// Parses OBJ `v` and `f` records (1-based or negative indices, `v/vt/vn` forms); other
/// records are ignored.
fn parse_obj(text: &str) -> ParseResult<MeshData> {
    let mut mesh = MeshData::default();
    let mut faces = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line_no = i + 1;
        let mut fields = line.split_whitespace();
        match fields.next() {
            Some("v") => {
                let f: Vec<&str> = fields.collect();
                mesh.vertices.push(parse_floats(line_no, &f)?);
            }
            Some("f") => faces.push((line_no, fields.map(str::to_owned).collect::<Vec<_>>())),
            _ => {}
        }
    }
    let n = mesh.vertices.len();
    for (line_no, fields) in faces {
        let mut indices = Vec::with_capacity(fields.len());
        for field in &fields {
            let head = field.split('/').next().unwrap_or("");
            let raw: i64 = head.parse().map_err(|_| (line_no, format!("expected a vertex index, found `{field}`")))?;
            let index = if raw < 0 { n as i64 + raw } else { raw - 1 };
            if index < 0 {
                return Err((line_no, format!("vertex index {raw} out of range ({n} vertices)")));
            }
            indices.push(index as u32);
        }
        push_polygon(&mut mesh, line_no, &indices, n)?;
    }
    Ok(mesh)
}

/// Parses a PLY file (ASCII, binary little-endian or binary big-endian): a `vertex` element
/// with scalar `x`, `y`, `z` properties and a `face` element with a `vertex_indices` (or
/// `vertex_index`) list. Other properties and elements are read and skipped.
fn parse_ply(bytes: &[u8], file: &Path) -> Result<MeshData, MeshError> {
    let at_line = |line: usize, message: String| MeshError::Malformed { file: file.to_path_buf(), line, message };
    let header = PlyHeader::parse(bytes).map_err(|(l, m)| at_line(l, m))?;
    let body = &bytes[header.body_start..];
    let mut values = match header.encoding {
        Encoding::Ascii => Body::Ascii(AsciiBody::new(body, header.body_line)),
        Encoding::BinaryLittleEndian => Body::Binary(BinaryBody::new(body, header.body_start, false)),
        Encoding::BinaryBigEndian => Body::Binary(BinaryBody::new(body, header.body_start, true)),
    };
    let body_error = |values: &Body, message: String| values.location().error(file, message);
    let mut mesh = MeshData::default();
    let mut faces: Vec<(Location, Vec<u32>)> = Vec::new();
    let mut has_faces = false;
    for element in &header.elements {
        let role = element.role().map_err(|m| at_line(element.line, m))?;
        if matches!(role, Role::Faces(_)) {
            has_faces = true;
            if element.count == 0 {
                return Err(at_line(element.line, "no faces".into()));
            }
        }
        for item in 0..element.count {
            values.start_item(&element.name, item).map_err(|m| body_error(&values, m))?;
            let location = values.location();
            let mut xyz = [0.0; 3];
            for (p, property) in element.properties.iter().enumerate() {
                let read = |values: &mut Body, ty| {
                    values.scalar(ty).map_err(|m| {
                        let m = format!("{} {item}, property `{}`: {m}", element.name, property.name);
                        body_error(values, m)
                    })
                };
                match property.ty {
                    PropertyType::Scalar(ty) => {
                        let v = read(&mut values, ty)?;
                        if let Role::Vertices(slots) = &role {
                            if let Some(axis) = slots.iter().position(|&s| s == p) {
                                if !v.is_finite() {
                                    let m = format!("vertex {item}: coordinate `{}` is {v}", property.name);
                                    return Err(body_error(&values, m));
                                }
                                xyz[axis] = v;
                            }
                        }
                    }
                    PropertyType::List { count, item: item_ty } => {
                        let n = read(&mut values, count)?;
                        let n = as_index(n).ok_or_else(|| {
                            body_error(&values, format!("{} {item}: bad list length {n}", element.name))
                        })?;
                        // Grown as values are read: a corrupt count must not reserve gigabytes.
                        let mut list = Vec::new();
                        for _ in 0..n {
                            let v = read(&mut values, item_ty)?;
                            list.push(
                                as_index(v)
                                    .ok_or_else(|| body_error(&values, format!("face {item}: bad vertex index {v}")))?,
                            );
                        }
                        if matches!(role, Role::Faces(f) if f == p) {
                            faces.push((location, list));
                        }
                    }
                }
            }
            values.end_item(&element.name, item).map_err(|m| body_error(&values, m))?;
            if matches!(role, Role::Vertices(_)) {
                mesh.vertices.push(Vec3::new(xyz[0], xyz[1], xyz[2]));
            }
        }
    }
    if !has_faces {
        return Err(at_line(1, "header lacks a `face` element".into()));
    }
    if !header.elements.iter().any(|e| e.name == "vertex") {
        return Err(at_line(1, "header lacks a `vertex` element".into()));
    }
    let nv = mesh.vertices.len();
    for (location, indices) in faces {
        push_polygon(&mut mesh, 0, &indices, nv).map_err(|(_, m)| location.error(file, m))?;
    }
    Ok(mesh)
}

/// Where a PLY body value is: a line (ASCII) or a byte offset (binary).
#[derive(Clone, Copy, Debug)]
enum Location {
    Line(usize),
    Byte(usize),
}

impl Location {
    fn error(self, file: &Path, message: String) -> MeshError {
        let file = file.to_path_buf();
        match self {
            Location::Line(line) => MeshError::Malformed { file, line, message },
            Location::Byte(offset) => MeshError::MalformedBinary { file, offset, message },
        }
    }
}

/// A list length or vertex index: a non-negative integer that fits in u32.
fn as_index(v: f64) -> Option<u32> {
    (v >= 0.0 && v.fract() == 0.0 && v <= u32::MAX as f64).then_some(v as u32)
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Encoding {
    Ascii,
    BinaryLittleEndian,
    BinaryBigEndian,
}

/// A PLY scalar type and its size in bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
}

#[derive(Clone, Copy, Debug)]
enum PropertyType {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug)]
struct Property {
    name: String,
    ty: PropertyType,
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    properties: Vec<Property>,
    /// 1-based header line of the `element` record.
    line: usize,
}

/// What an element contributes: vertices (positions of the x, y, z properties), faces (position
/// of the index list) or nothing.
enum Role {
    Vertices([usize; 3]),
    Faces(usize),
    Skipped,
}

impl Element {
    fn role(&self) -> Result<Role, String> {
        let find = |names: &[&str]| self.properties.iter().position(|p| names.contains(&p.name.as_str()));
        match self.name.as_str() {
            "vertex" => {
                let mut slots = [0; 3];
                for (slot, axis) in slots.iter_mut().zip(["x", "y", "z"]) {
                    *slot = find(&[axis]).ok_or_else(|| format!("element `vertex` lacks property `{axis}`"))?;
                    if matches!(self.properties[*slot].ty, PropertyType::List { .. }) {
                        return Err(format!("vertex property `{axis}` is a list"));
                    }
                }
                Ok(Role::Vertices(slots))
            }
            "face" => {
                let p =
                    find(&["vertex_indices", "vertex_index"]).ok_or("element `face` lacks a `vertex_indices` list")?;
                match self.properties[p].ty {
                    PropertyType::List { .. } => Ok(Role::Faces(p)),
                    PropertyType::Scalar(_) => Err("face property `vertex_indices` is not a list".into()),
                }
            }
            _ => Ok(Role::Skipped),
        }
    }
}

struct PlyHeader {
    encoding: Encoding,
    elements: Vec<Element>,
    /// Byte offset of the first byte after `end_header` and its line break.
    body_start: usize,
    /// 1-based line number of the first body line (ASCII).
    body_line: usize,
}

impl PlyHeader {
    fn parse(bytes: &[u8]) -> Result<PlyHeader, (usize, String)> {
        let mut encoding = None;
        let mut elements: Vec<Element> = Vec::new();
        let mut start = 0;
        let mut line_no = 0;
        loop {
            line_no += 1;
            if start >= bytes.len() {
                return Err((line_no, "file ends before `end_header`".into()));
            }
            let end = bytes[start..].iter().position(|&b| b == b'\n').map_or(bytes.len(), |i| start + i);
            let line = std::str::from_utf8(&bytes[start..end])
                .map_err(|_| (line_no, "header line is not text".to_string()))?
                .trim();
            start = end + 1;
            let fields: Vec<&str> = line.split_whitespace().collect();
            if line_no == 1 {
                if line != "ply" {
                    return Err((1, format!("expected `ply`, found `{line}`")));
                }
                continue;
            }
            match fields.as_slice() {
                ["format", format, _version] => {
                    encoding = Some(match *format {
                        "ascii" => Encoding::Ascii,
                        "binary_little_endian" => Encoding::BinaryLittleEndian,
                        "binary_big_endian" => Encoding::BinaryBigEndian,
                        other => return Err((line_no, format!("unknown PLY format `{other}`"))),
                    })
                }
                ["comment", ..] | ["obj_info", ..] | [] => {}
                ["element", name, count] => {
                    let count = count.parse().map_err(|_| (line_no, format!("bad element count `{count}`")))?;
                    elements.push(Element { name: name.to_string(), count, properties: Vec::new(), line: line_no });
                }
                ["property", rest @ ..] => {
                    let element =
                        elements.last_mut().ok_or((line_no, "`property` before any `element`".to_string()))?;
                    let scalar =
                        |name: &str| Scalar::parse(name).ok_or((line_no, format!("unknown property type `{name}`")));
                    let (ty, name) = match rest {
                        ["list", count, item, name] => {
                            (PropertyType::List { count: scalar(count)?, item: scalar(item)? }, name)
                        }
                        [ty, name] => (PropertyType::Scalar(scalar(ty)?), name),
                        _ => return Err((line_no, format!("malformed property `{line}`"))),
                    };
                    element.properties.push(Property { name: name.to_string(), ty });
                }
                ["end_header"] => break,
                _ => return Err((line_no, format!("unexpected header line `{line}`"))),
            }
        }
        let encoding = encoding.ok_or((1, "header lacks a `format` line".to_string()))?;
        Ok(PlyHeader { encoding, elements, body_start: start.min(bytes.len()), body_line: line_no + 1 })
    }
}

/// The values of a PLY body, read in order.
enum Body<'a> {
    Ascii(AsciiBody<'a>),
    Binary(BinaryBody<'a>),
}

impl Body<'_> {
    /// Where the next value is (or, in ASCII, the current line).
    fn location(&self) -> Location {
        match self {
            Body::Ascii(a) => Location::Line(a.line),
            Body::Binary(b) => Location::Byte(b.offset()),
        }
    }

    /// Begins element instance `item` (in ASCII, its line).
    fn start_item(&mut self, element: &str, item: usize) -> Result<(), String> {
        match self {
            Body::Ascii(a) => a.next_line(element, item),
            Body::Binary(_) => Ok(()),
        }
    }

    /// Ends element instance `item`: an ASCII line must hold no further values.
    fn end_item(&mut self, element: &str, item: usize) -> Result<(), String> {
        if let Body::Ascii(a) = self {
            if a.fields.next().is_some() {
                return Err(format!("{element} {item}: more values on the line than its properties declare"));
            }
        }
        Ok(())
    }

    fn scalar(&mut self, ty: Scalar) -> Result<f64, String> {
        match self {
            Body::Ascii(a) => a.scalar(ty),
            Body::Binary(b) => b.scalar(ty),
        }
    }
}

/// One element instance per non-empty line, values separated by whitespace.
struct AsciiBody<'a> {
    lines: std::str::Lines<'a>,
    /// 1-based line of the current instance.
    line: usize,
    fields: std::str::SplitWhitespace<'a>,
    /// Set when the body is not UTF-8.
    text_ok: bool,
}

impl<'a> AsciiBody<'a> {
    fn new(body: &'a [u8], first_line: usize) -> Self {
        let (text, text_ok) = match std::str::from_utf8(body) {
            Ok(t) => (t, true),
            Err(_) => ("", false),
        };
        AsciiBody { lines: text.lines(), line: first_line - 1, fields: "".split_whitespace(), text_ok }
    }

    fn next_line(&mut self, element: &str, item: usize) -> Result<(), String> {
        if !self.text_ok {
            return Err("ASCII PLY body is not text".into());
        }
        loop {
            let Some(line) = self.lines.next() else {
                return Err(format!("file ends inside the {element} list (at {element} {item})"));
            };
            self.line += 1;
            if !line.trim().is_empty() {
                self.fields = line.split_whitespace();
                return Ok(());
            }
        }
    }

    fn scalar(&mut self, ty: Scalar) -> Result<f64, String> {
        let field = self.fields.next().ok_or("line ends early")?;
        let value = match ty {
            Scalar::F32 | Scalar::F64 => field.parse::<f64>().ok(),
            _ => field.parse::<i64>().ok().map(|v| v as f64),
        };
        value.ok_or_else(|| format!("expected a {ty:?} value, found `{field}`"))
    }
}

/// Fixed-size values in little- or big-endian byte order.
struct BinaryBody<'a> {
    bytes: &'a [u8],
    position: usize,
    /// File offset of `bytes[0]`.
    base: usize,
    big_endian: bool,
}

impl<'a> BinaryBody<'a> {
    fn new(bytes: &'a [u8], base: usize, big_endian: bool) -> Self {
        BinaryBody { bytes, position: 0, base, big_endian }
    }

    /// File offset (bytes) of the next value.
    fn offset(&self) -> usize {
        self.base + self.position
    }

    fn scalar(&mut self, ty: Scalar) -> Result<f64, String> {
        let size = ty.size();
        let raw = self
            .bytes
            .get(self.position..self.position + size)
            .ok_or_else(|| format!("file ends inside a {size}-byte value"))?;
        let mut buf = [0u8; 8];
        buf[..size].copy_from_slice(raw);
        if self.big_endian {
            buf[..size].reverse();
        }
        self.position += size;
        let b = buf;
        Ok(match ty {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
            Scalar::I32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
            Scalar::F64 => f64::from_le_bytes(b),
        })
    }
}
