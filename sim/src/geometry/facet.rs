//! Planar facets: the reflecting surfaces of the image method.

use crate::math::Vec3;

/// Which part of the scene a facet belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Surface {
    /// The ground plane.
    Ground,
    /// A face of building number `index` (scene order).
    Building(usize),
}

/// A planar reflecting surface: the union of coplanar triangles. Reflection is two-sided: a
/// specular point is valid when both neighbouring path points lie strictly on the same side.
#[derive(Clone, Debug)]
pub struct Facet {
    /// Unit normal (outward for boxes and extrusions; from the winding for meshes).
    pub normal: Vec3,
    /// Plane offset c (m): the plane is `normal . x = c`.
    pub offset: f64,
    /// The triangles (vertices in m) that make up the facet.
    pub triangles: Vec<[Vec3; 3]>,
    /// Index of the facet's material in the scene's material list.
    pub material: usize,
    /// What the facet belongs to.
    pub surface: Surface,
}

impl Facet {
    /// A facet from coplanar triangles; the normal is the first triangle's (right-hand winding).
    /// Returns `None` when the first triangle is degenerate.
    pub fn new(triangles: Vec<[Vec3; 3]>, material: usize, surface: Surface) -> Option<Facet> {
        let [a, b, c] = *triangles.first()?;
        let normal = (b - a).cross(c - a).try_normalize()?;
        Some(Facet { normal, offset: normal.dot(a), triangles, material, surface })
    }

    /// Signed distance of `p` from the plane (m), positive on the normal's side.
    pub fn signed_distance(&self, p: Vec3) -> f64 {
        self.normal.dot(p) - self.offset
    }

    /// Mirror image of `p` in the facet's plane.
    pub fn mirror(&self, p: Vec3) -> Vec3 {
        p - self.normal * (2.0 * self.signed_distance(p))
    }

    /// Whether `p`, assumed on the plane, lies within one of the facet's triangles (edges
    /// included, with a relative tolerance of 1e-9).
    pub fn contains(&self, p: Vec3) -> bool {
        self.triangles.iter().any(|&[a, b, c]| {
            let n = (b - a).cross(c - a);
            let area2 = n.length_squared();
            let tol = -1e-9 * area2;
            n.dot((b - a).cross(p - a)) >= tol
                && n.dot((c - b).cross(p - b)) >= tol
                && n.dot((a - c).cross(p - c)) >= tol
        })
    }

    /// The point where the segment from `from` to `to` crosses the plane, when the two lie
    /// strictly on opposite sides.
    pub fn crossing(&self, from: Vec3, to: Vec3) -> Option<Vec3> {
        let (da, db) = (self.signed_distance(from), self.signed_distance(to));
        if da * db >= 0.0 {
            return None;
        }
        Some(from + (to - from) * (da / (da - db)))
    }

    /// Total area (m^2).
    pub fn area(&self) -> f64 {
        self.triangles.iter().map(|&[a, b, c]| 0.5 * (b - a).cross(c - a).length()).sum()
    }
}
