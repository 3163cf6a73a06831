//! Readers for triangle meshes in ASCII PLY and Wavefront OBJ. Polygons with more than three
//! vertices are fan-triangulated. Coordinates are metres in the scene frame (before the
//! building's `scale` and `offset`).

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

/// Reads a `.ply` (ASCII) or `.obj` file.
pub fn read_mesh(file: &Path) -> Result<MeshData, MeshError> {
    let text = std::fs::read_to_string(file)
        .map_err(|source| MeshError::Io { file: file.to_path_buf(), source })?;
    let malformed = |line: usize, message: String| MeshError::Malformed {
        file: file.to_path_buf(),
        line,
        message,
    };
    let ext = file.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let mesh = match ext.as_deref() {
        Some("obj") => parse_obj(&text).map_err(|(l, m)| malformed(l, m))?,
        Some("ply") => parse_ply(&text).map_err(|(l, m)| malformed(l, m))?,
        _ => return Err(MeshError::Format { file: file.to_path_buf() }),
    };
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

fn push_polygon(
    mesh: &mut MeshData,
    line_no: usize,
    indices: &[u32],
    num_vertices: usize,
) -> ParseResult<()> {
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
            let raw: i64 = head
                .parse()
                .map_err(|_| (line_no, format!("expected a vertex index, found `{field}`")))?;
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

/// Parses ASCII PLY with a `vertex` element whose first three properties are x, y, z and a
/// `face` element with a vertex index list.
fn parse_ply(text: &str) -> ParseResult<MeshData> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim()));
    match lines.next() {
        Some((_, "ply")) => {}
        Some((l, other)) => return Err((l, format!("expected `ply`, found `{other}`"))),
        None => return Err((1, "empty file".into())),
    }
    let (mut num_vertices, mut num_faces) = (None, None);
    for (line_no, line) in lines.by_ref() {
        let fields: Vec<&str> = line.split_whitespace().collect();
        match fields.as_slice() {
            ["format", "ascii", _] => {}
            ["format", other, ..] => {
                return Err((line_no, format!("only ASCII PLY is supported, found `{other}`")))
            }
            ["element", name, count] => {
                let count: usize = count
                    .parse()
                    .map_err(|_| (line_no, format!("bad element count `{count}`")))?;
                match *name {
                    "vertex" => num_vertices = Some(count),
                    "face" => num_faces = Some(count),
                    _ => {}
                }
            }
            ["end_header"] => break,
            _ => {}
        }
    }
    let (Some(nv), Some(nf)) = (num_vertices, num_faces) else {
        return Err((1, "header lacks a `vertex` or `face` element".into()));
    };
    let mut mesh = MeshData::default();
    let mut body = lines.filter(|(_, l)| !l.is_empty());
    for _ in 0..nv {
        let (line_no, line) =
            body.next().ok_or((text.lines().count(), "file ends inside vertex list".into()))?;
        let f: Vec<&str> = line.split_whitespace().collect();
        mesh.vertices.push(parse_floats(line_no, &f)?);
    }
    for _ in 0..nf {
        let (line_no, line) =
            body.next().ok_or((text.lines().count(), "file ends inside face list".into()))?;
        let values: Vec<u32> = line
            .split_whitespace()
            .map(|s| s.parse::<u32>())
            .collect::<Result<_, _>>()
            .map_err(|_| (line_no, format!("expected integer face indices, found `{line}`")))?;
        let (count, indices) = values
            .split_first()
            .ok_or((line_no, "empty face line".to_string()))?;
        if indices.len() != *count as usize {
            return Err((
                line_no,
                format!("face declares {count} vertices but lists {}", indices.len()),
            ));
        }
        push_polygon(&mut mesh, line_no, indices, nv)?;
    }
    Ok(mesh)
}
