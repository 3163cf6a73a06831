//! One parry3d world: a BVH-backed `TriMesh` of every triangle (buildings and ground) for
//! occlusion, one `TriMesh` per building for inside tests, and the reflecting facets.

use parry3d_f64::query::{Ray, RayCast};
use parry3d_f64::shape::TriMesh;

use super::facet::{Facet, Surface};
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
        let solids = buildings
            .iter()
            .filter_map(|b| Some((b.name.clone(), trimesh(b.solid.triangles())?)))
            .collect();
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
        // An irrational-looking direction avoids grazing edges of axis-aligned geometry.
        let dir = Vec3::new(0.123_456_7, 0.345_678_9, 0.930_417_1).normalize();
        self.solids.iter().find(|(_, mesh)| {
            let mut origin = p;
            let mut crossings = 0usize;
            while let Some(t) = mesh.cast_local_ray(&Ray::new(origin, dir), f64::MAX, false) {
                crossings += 1;
                origin += dir * (t + SURFACE_EPSILON);
            }
            crossings % 2 == 1
        })
        .map(|(name, _)| name.as_str())
    }
}
