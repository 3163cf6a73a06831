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

/// From which side of its plane a facet can reflect a wave that reaches it unoccluded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reflects {
    /// From both sides (a facet whose solid is not known to lie on one side).
    BothSides,
    /// Only from the side its normal points to (the solid lies behind it).
    NormalSide,
    /// Only from the side opposite its normal.
    BackSide,
}

/// A planar reflecting surface: the union of coplanar triangles. A specular point is valid when
/// both neighbouring path points lie strictly on the same side; [`Facet::reflects`] says which
/// sides a wave can come from at all (the solid's interior is on the other), which path
/// planners use to skip facet sequences that cannot occur.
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
    /// The sides it reflects from ([`Reflects::BothSides`] until the world knows better).
    pub reflects: Reflects,
    /// Per triangle, its three edges as half-planes `(m, c, tolerance)`: a point p of the plane
    /// is on the inner side of the edge when `m . p - c >= -tolerance` (precomputed for
    /// [`Facet::contains`]).
    edges: Vec<[(Vec3, f64, f64); 3]>,
    /// Axis-aligned bounds of the triangles (m), widened by more than the edges' tolerance: a
    /// point outside them is outside the facet.
    bounds: (Vec3, Vec3),
}

impl Facet {
    /// A facet from coplanar triangles; the normal is the first triangle's (right-hand winding).
    /// Returns `None` when the first triangle is degenerate.
    pub fn new(triangles: Vec<[Vec3; 3]>, material: usize, surface: Surface) -> Option<Facet> {
        let [a, b, c] = *triangles.first()?;
        let normal = (b - a).cross(c - a).try_normalize()?;
        // n . ((b - a) x (p - a)) = (n x (b - a)) . (p - a), with n the triangle's own normal.
        let edges = triangles
            .iter()
            .map(|&[a, b, c]| {
                let n = (b - a).cross(c - a);
                let tolerance = 1e-9 * n.length_squared();
                let edge = |from: Vec3, to: Vec3| {
                    let m = n.cross(to - from);
                    (m, m.dot(from), tolerance)
                };
                [edge(a, b), edge(b, c), edge(c, a)]
            })
            .collect();
        let vertices = || triangles.iter().flatten().copied();
        let (lo, hi) = (vertices().fold(Vec3::INFINITY, Vec3::min), vertices().fold(Vec3::NEG_INFINITY, Vec3::max));
        // The edge tolerance is about 1e-9 of an edge's length off the edge.
        let margin = Vec3::splat(1e-6 + 1e-8 * (hi - lo).length());
        let bounds = (lo - margin, hi + margin);
        Some(Facet {
            normal,
            offset: normal.dot(a),
            triangles,
            material,
            surface,
            reflects: Reflects::BothSides,
            edges,
            bounds,
        })
    }

    /// Whether a point at signed distance `d` (m, [`Facet::signed_distance`]) lies on a side
    /// this facet reflects from (strictly off the plane).
    pub fn faces(&self, d: f64) -> bool {
        match self.reflects {
            Reflects::BothSides => d != 0.0,
            Reflects::NormalSide => d > 0.0,
            Reflects::BackSide => d < 0.0,
        }
    }

    /// Whether some vertex of `other` lies on a side this facet reflects from, by more than
    /// `tolerance` (m): otherwise no wave can go from this facet to `other` or back.
    pub fn faces_part_of(&self, other: &Facet, tolerance: f64) -> bool {
        other.triangles.iter().flatten().any(|&v| {
            let d = self.signed_distance(v);
            match self.reflects {
                Reflects::BothSides => d.abs() > tolerance,
                Reflects::NormalSide => d > tolerance,
                Reflects::BackSide => d < -tolerance,
            }
        })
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
        let (lo, hi) = self.bounds;
        if p.cmplt(lo).any() || p.cmpgt(hi).any() {
            return false;
        }
        self.edges.iter().any(|edges| edges.iter().all(|&(m, c, tolerance)| m.dot(p) - c >= -tolerance))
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
