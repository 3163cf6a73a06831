//! One parry3d world: a BVH-backed `TriMesh` of every triangle (buildings and ground) for
//! occlusion, one `TriMesh` per building for inside tests, and the reflecting facets.

use parry3d_f64::query::{Ray, RayCast};
use parry3d_f64::shape::TriMesh;

use super::facet::{Facet, Reflects, Surface};
use crate::math::Vec3;
use crate::scene::{Building, Ground};

/// Distance (m) by which occlusion rays stay clear of their end points, so that a leg that
/// starts or ends on a facet does not hit that facet.
pub const SURFACE_EPSILON: f64 = 1e-6;

/// The scene's geometry, built once.
#[derive(Clone)]
pub struct World {
    occluders: Option<TriMesh>,
    solids: Vec<(String, TriMesh)>,
    facets: Vec<Facet>,
    ground_height: Option<f64>,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("facets", &self.facets.len())
            .field("solids", &self.solids.len())
            .field("ground_height", &self.ground_height)
            .finish()
    }
}

fn trimesh(triangles: impl Iterator<Item = [Vec3; 3]>) -> Option<TriMesh> {
    let mut vertices = Vec::new();
    let mut indices = Vec::new();
    for tri in triangles {
        let base = vertices.len() as u32;
        vertices.extend(tri);
        indices.push([base, base + 1, base + 2]);
    }
    TriMesh::new(vertices, indices).ok()
}

impl World {
    /// Builds the world from validated buildings and an optional ground plane.
    pub fn new(buildings: &[Building], ground: Option<&Ground>) -> World {
        let mut facets = Vec::new();
        if let Some(g) = ground {
            let (h, e) = (g.height_m, g.half_extent_m);
            let c = |x: f64, y: f64| Vec3::new(x, y, h);
            let tris = vec![[c(-e, -e), c(e, -e), c(e, e)], [c(-e, -e), c(e, e), c(-e, e)]];
            facets.extend(Facet::new(tris, g.material, Surface::Ground));
        }
        for (index, b) in buildings.iter().enumerate() {
            for face in &b.solid.faces {
                facets.extend(Facet::new(face.clone(), b.material, Surface::Building(index)));
            }
        }
        let occluders = trimesh(facets.iter().flat_map(|f| f.triangles.iter().copied()));
        let solids: Vec<(String, TriMesh)> =
            buildings.iter().filter_map(|b| Some((b.name.clone(), trimesh(b.solid.triangles())?))).collect();
        for facet in &mut facets {
            facet.reflects = match facet.surface {
                // The ground's normal points up; below it is soil.
                Surface::Ground => Reflects::NormalSide,
                Surface::Building(index) => solids
                    .iter()
                    .find(|(name, _)| *name == buildings[index].name)
                    .map_or(Reflects::BothSides, |(_, mesh)| reflecting_side(facet, mesh)),
            };
        }
        World { occluders, solids, facets, ground_height: ground.map(|g| g.height_m) }
    }

    /// The reflecting facets (ground first when present, then buildings' faces in order).
    pub fn facets(&self) -> &[Facet] {
        &self.facets
    }

    /// Whether the straight segment from `a` to `b` (m) is free of geometry, ignoring
    /// [`SURFACE_EPSILON`] at both ends.
    pub fn visible(&self, a: Vec3, b: Vec3) -> bool {
        let Some(mesh) = &self.occluders else { return true };
        let d = b - a;
        let len = d.length();
        if len <= 2.0 * SURFACE_EPSILON {
            return true;
        }
        let dir = d / len;
        let ray = Ray::new(a + dir * SURFACE_EPSILON, dir);
        mesh.cast_local_ray(&ray, len - 2.0 * SURFACE_EPSILON, false).is_none()
    }

    /// The name of the building containing `p`, or `"ground"` when `p` is below the ground
    /// plane; `None` when `p` is in free space. Buildings are tested by ray parity, so meshes
    /// must be closed.
    pub fn solid_containing(&self, p: Vec3) -> Option<&str> {
        if self.ground_height.is_some_and(|h| p.z < h) {
            return Some("ground");
        }
        self.solids.iter().find(|(_, mesh)| inside(mesh, p)).map(|(name, _)| name.as_str())
    }

    /// The first pair of buildings (earlier, later) whose interiors share volume, by name.
    /// Buildings that only touch (a shared wall, a box on a roof) do not overlap. Each pair whose
    /// bounding boxes share more than [`OVERLAP_TOLERANCE_M`] on every axis is probed on an
    /// [`OVERLAP_GRID`]^3 grid of cell centres of the common box, a point counting when it is
    /// inside both (ray parity); so two boxes are always caught, and other shapes whenever the
    /// shared volume holds a probe.
    pub fn first_overlap(&self) -> Option<(&str, &str)> {
        let boxes: Vec<_> = self.solids.iter().map(|(_, mesh)| mesh.local_aabb()).collect();
        for later in 0..self.solids.len() {
            for earlier in 0..later {
                let lo = boxes[earlier].mins.max(boxes[later].mins);
                let hi = boxes[earlier].maxs.min(boxes[later].maxs);
                if (hi - lo).min_element() <= OVERLAP_TOLERANCE_M {
                    continue;
                }
                let n = OVERLAP_GRID;
                // Cell centres, nudged by an irrational-looking fraction so that probes do not
                // sit on walls shared along the grid's planes.
                let t = |i: usize| (i as f64 + 0.5 + 0.012_345_6) / n as f64;
                let hit = (0..n * n * n).any(|i| {
                    let p = lo + (hi - lo) * Vec3::new(t(i % n), t(i / n % n), t(i / (n * n)));
                    inside(&self.solids[earlier].1, p) && inside(&self.solids[later].1, p)
                });
                if hit {
                    return Some((&self.solids[earlier].0, &self.solids[later].0));
                }
            }
        }
        None
    }
}

/// Distance (m) off a facet's plane at which [`reflecting_side`] probes its solid.
const SIDE_PROBE_M: f64 = 1e-4;

/// The side of `facet` that its closed solid `mesh` does not fill: probes just off the
/// centroid of its first triangle on both sides; [`Reflects::BothSides`] unless exactly one
/// probe is inside.
fn reflecting_side(facet: &Facet, mesh: &TriMesh) -> Reflects {
    let [a, b, c] = facet.triangles[0];
    let centroid = (a + b + c) / 3.0;
    let ahead = inside(mesh, centroid + facet.normal * SIDE_PROBE_M);
    let behind = inside(mesh, centroid - facet.normal * SIDE_PROBE_M);
    match (ahead, behind) {
        (false, true) => Reflects::NormalSide,
        (true, false) => Reflects::BackSide,
        _ => Reflects::BothSides,
    }
}

/// Probes per axis of [`World::first_overlap`].
pub const OVERLAP_GRID: usize = 8;

/// Overlaps of bounding boxes no thicker than this (m) on some axis count as touching.
pub const OVERLAP_TOLERANCE_M: f64 = 1e-3;

/// Whether `p` is inside the closed `mesh`, by the parity of a ray's crossings.
fn inside(mesh: &TriMesh, p: Vec3) -> bool {
    // An irrational-looking direction avoids grazing edges of axis-aligned geometry.
    let dir = Vec3::new(0.123_456_7, 0.345_678_9, 0.930_417_1).normalize();
    let mut origin = p;
    let mut crossings = 0usize;
    // A ray crosses each triangle at most once; far from the origin a step of SURFACE_EPSILON
    // can vanish in rounding, so the walk also stops when it no longer moves.
    while let Some(t) = mesh.cast_local_ray(&Ray::new(origin, dir), f64::MAX, false) {
        let next = origin + dir * (t + SURFACE_EPSILON);
        if next == origin || crossings > mesh.indices().len() {
            break;
        }
        crossings += 1;
        origin = next;
    }
    crossings % 2 == 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Solid;

    fn boxes(corners: &[([f64; 3], [f64; 3])]) -> World {
        let buildings: Vec<Building> = corners
            .iter()
            .enumerate()
            .map(|(i, &(lo, hi))| Building {
                name: format!("b{i}"),
                material: 0,
                solid: Solid::cuboid(Vec3::from_array(lo), Vec3::from_array(hi)),
            })
            .collect();
        World::new(&buildings, None)
    }

    #[test]
    fn touching_buildings_do_not_overlap_but_sharing_volume_does() {
        // A shared wall, a box on a roof and a corner contact only touch.
        let touching = boxes(&[
            ([0.0, 0.0, 0.0], [10.0, 10.0, 10.0]),
            ([10.0, 0.0, 0.0], [20.0, 10.0, 5.0]),
            ([2.0, 2.0, 10.0], [4.0, 4.0, 12.0]),
            ([20.0, 10.0, 0.0], [25.0, 15.0, 3.0]),
        ]);
        assert_eq!(touching.first_overlap(), None);
        // A plus sign: no corner of either box is inside the other.
        let crossed = boxes(&[([0.0, 4.0, 0.0], [10.0, 6.0, 5.0]), ([4.0, 0.0, 0.0], [6.0, 10.0, 8.0])]);
        assert_eq!(crossed.first_overlap(), Some(("b0", "b1")));
        // Containment, and an overlap of 1 cm.
        let inner = boxes(&[([0.0; 3], [10.0; 3]), ([30.0; 3], [31.0; 3]), ([2.0; 3], [3.0; 3])]);
        assert_eq!(inner.first_overlap(), Some(("b0", "b2")));
        let thin = boxes(&[([0.0; 3], [10.0; 3]), ([9.99, 0.0, 0.0], [20.0, 10.0, 10.0])]);
        assert_eq!(thin.first_overlap(), Some(("b0", "b1")));
    }

    #[test]
    fn inside_tests_end_far_from_the_origin_where_small_steps_vanish() {
        // At 1e17 m a step of SURFACE_EPSILON is lost in rounding; building the world probes
        // every facet's sides and must still return.
        let far = boxes(&[([1e17, 1e17, 0.0], [1e17 + 4e3, 1e17 + 4e3, 10.0])]);
        assert_eq!(far.facets().len(), 6);
        let near = boxes(&[([0.0, 0.0, 0.0], [10.0, 10.0, 10.0])]);
        assert!(near.facets().iter().all(|f| f.reflects == Reflects::NormalSide), "outward normals of a box");
        assert_eq!(near.solid_containing(Vec3::splat(5.0)), Some("b0"));
    }
}
