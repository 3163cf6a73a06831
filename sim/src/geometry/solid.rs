//! Closed solids as lists of planar faces, each face a list of triangles (vertices in m).

use crate::math::Vec3;
use crate::scene::mesh_file::MeshData;

/// A closed solid: planar faces of triangles.
#[derive(Clone, Debug)]
pub struct Solid {
    /// Planar faces; each face's triangles share one plane, right-hand winding outward.
    pub faces: Vec<Vec<[Vec3; 3]>>,
}

impl Solid {
    /// All triangles of all faces.
    pub fn triangles(&self) -> impl Iterator<Item = [Vec3; 3]> + '_ {
        self.faces.iter().flatten().copied()
    }

    /// Axis-aligned box between `min` and `max` (m); requires `min < max` componentwise.
    pub fn cuboid(min: Vec3, max: Vec3) -> Solid {
        let corner = |i: usize| {
            Vec3::new(
                if i & 1 == 0 { min.x } else { max.x },
                if i & 2 == 0 { min.y } else { max.y },
                if i & 4 == 0 { min.z } else { max.z },
            )
        };
        // Corner indices of each face, counter-clockwise seen from outside.
        const QUADS: [[usize; 4]; 6] = [
            [0, 2, 3, 1], // z = min
            [4, 5, 7, 6], // z = max
            [0, 1, 5, 4], // y = min
            [2, 6, 7, 3], // y = max
            [0, 4, 6, 2], // x = min
            [1, 3, 7, 5], // x = max
        ];
        let faces = QUADS
            .iter()
            .map(|q| {
                let [a, b, c, d] = q.map(corner);
                vec![[a, b, c], [a, c, d]]
            })
            .collect();
        Solid { faces }
    }

    /// A simple polygon `footprint` (x, y in m, either winding) extruded from `base` to
    /// `base + height` (m). Errors describe why the footprint cannot be triangulated.
    pub fn extruded(footprint: &[[f64; 2]], base: f64, height: f64) -> Result<Solid, String> {
        let mut ring: Vec<[f64; 2]> = footprint.to_vec();
        if ring.len() > 1 && ring.first() == ring.last() {
            ring.pop();
        }
        if ring.len() < 3 {
            return Err(format!("footprint needs at least 3 vertices, found {}", ring.len()));
        }
        if signed_area(&ring) < 0.0 {
            ring.reverse();
        }
        if signed_area(&ring) < 1e-9 {
            return Err("footprint has zero area".into());
        }
        let roof_triangles = ear_clip(&ring).ok_or("footprint is not a simple polygon")?;
        let top = base + height;
        let at = |p: [f64; 2], z: f64| Vec3::new(p[0], p[1], z);
        let mut faces = Vec::with_capacity(ring.len() + 2);
        faces.push(roof_triangles.iter().map(|t| t.map(|i| at(ring[i], top))).collect());
        faces.push(roof_triangles.iter().map(|&[a, b, c]| [c, b, a].map(|i| at(ring[i], base))).collect());
        for i in 0..ring.len() {
            let (p, q) = (ring[i], ring[(i + 1) % ring.len()]);
            let (a, b, c, d) = (at(p, base), at(q, base), at(q, top), at(p, top));
            faces.push(vec![[a, b, c], [a, c, d]]);
        }
        Ok(Solid { faces })
    }

    /// A mesh scaled by `scale` then shifted by `offset` (m); coplanar triangles are grouped
    /// into one face. Degenerate triangles are dropped.
    pub fn from_mesh(mesh: &MeshData, scale: f64, offset: Vec3) -> Solid {
        let mut faces: Vec<(Vec3, f64, Vec<[Vec3; 3]>)> = Vec::new();
        for t in &mesh.triangles {
            let tri = t.map(|i| mesh.vertices[i as usize] * scale + offset);
            let Some(n) = (tri[1] - tri[0]).cross(tri[2] - tri[0]).try_normalize() else {
                continue;
            };
            let c = n.dot(tri[0]);
            let tol = 1e-6 * (1.0 + c.abs());
            match faces.iter_mut().find(|(m, d, _)| m.dot(n) > 1.0 - 1e-9 && (d - c).abs() < tol) {
                Some((_, _, tris)) => tris.push(tri),
                None => faces.push((n, c, vec![tri])),
            }
        }
        Solid { faces: faces.into_iter().map(|(_, _, tris)| tris).collect() }
    }
}

/// The signed area (m^2) of a polygon, positive when counter-clockwise.
fn signed_area(ring: &[[f64; 2]]) -> f64 {
    let n = ring.len();
    0.5 * (0..n)
        .map(|i| {
            let (p, q) = (ring[i], ring[(i + 1) % n]);
            p[0] * q[1] - q[0] * p[1]
        })
        .sum::<f64>()
}

/// Ear-clipping triangulation of a counter-clockwise simple polygon; `None` when no ear can
/// be found (self-intersecting input).
fn ear_clip(ring: &[[f64; 2]]) -> Option<Vec<[usize; 3]>> {
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut left: Vec<usize> = (0..ring.len()).collect();
    let mut out = Vec::with_capacity(ring.len() - 2);
    while left.len() > 3 {
        let n = left.len();
        let ear = (0..n).find(|&i| {
            let (a, b, c) = (left[(i + n - 1) % n], left[i], left[(i + 1) % n]);
            let (pa, pb, pc) = (ring[a], ring[b], ring[c]);
            cross(pa, pb, pc) > 1e-12
                && left.iter().all(|&j| {
                    j == a
                        || j == b
                        || j == c
                        || cross(pa, pb, ring[j]) < 0.0
                        || cross(pb, pc, ring[j]) < 0.0
                        || cross(pc, pa, ring[j]) < 0.0
                })
        })?;
        out.push([left[(ear + n - 1) % n], left[ear], left[(ear + 1) % n]]);
        left.remove(ear);
    }
    if cross(ring[left[0]], ring[left[1]], ring[left[2]]) <= 0.0 {
        return None;
    }
    out.push([left[0], left[1], left[2]]);
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn area(tris: &[[Vec3; 3]]) -> f64 {
        tris.iter().map(|&[a, b, c]| 0.5 * (b - a).cross(c - a).length()).sum()
    }

    #[test]
    fn concave_footprint_extrudes_to_a_closed_solid_of_the_right_size() {
        // An L of area 10*4 + 4*6 = 64 m^2, given clockwise.
        let l = [[0.0, 0.0], [0.0, 10.0], [4.0, 10.0], [4.0, 4.0], [10.0, 4.0], [10.0, 0.0]];
        let solid = Solid::extruded(&l, 1.0, 5.0).unwrap();
        assert_eq!(solid.faces.len(), 6 + 2);
        assert!((area(&solid.faces[0]) - 64.0).abs() < 1e-9);
        assert!((area(&solid.faces[1]) - 64.0).abs() < 1e-9);
        let walls: f64 = solid.faces[2..].iter().map(|f| area(f)).sum();
        assert!((walls - 40.0 * 5.0).abs() < 1e-9);
        // Every roof triangle faces up, every floor triangle down.
        for [a, b, c] in solid.faces[0].iter().copied() {
            assert!((b - a).cross(c - a).z > 0.0 && a.z == 6.0);
        }
        for [a, b, c] in solid.faces[1].iter().copied() {
            assert!((b - a).cross(c - a).z < 0.0 && a.z == 1.0);
        }
    }

    #[test]
    fn degenerate_footprints_are_errors() {
        assert!(Solid::extruded(&[[0.0, 0.0], [1.0, 1.0]], 0.0, 1.0).is_err());
        assert!(Solid::extruded(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]], 0.0, 1.0).is_err());
    }

    #[test]
    fn mesh_faces_group_coplanar_triangles() {
        let cube = Solid::cuboid(Vec3::ZERO, Vec3::ONE);
        let mesh = MeshData {
            vertices: cube.triangles().flatten().collect(),
            triangles: (0..12).map(|t| [3 * t, 3 * t + 1, 3 * t + 2]).collect(),
        };
        let solid = Solid::from_mesh(&mesh, 2.0, Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(solid.faces.len(), 6);
        assert!(solid.faces.iter().all(|f| f.len() == 2 && (area(f) - 4.0).abs() < 1e-12));
    }
}
