//! Optional diffuse scattering from points sampled on building facets (the ground is not
//! sampled). Each point stands for a tile of area dA and scatters like a Lambertian tile with
//! the equivalent bistatic RCS `sigma = 4 S^2 |Gamma|^2 dA cos(theta_i) cos(theta_s)`
//! (S: scattering coefficient, Gamma: the facet's reflection coefficient at incidence).

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Interaction, InteractionKind, Path, PathKind, Tracer};
use crate::geometry::{Surface, World};
use crate::material::fresnel::reflection_coefficient;
use crate::math::Vec3;
use crate::scene::DiffuseSettings;

/// One scattering point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScatterPoint {
    /// Position on the facet (m).
    pub point: Vec3,
    /// Index of the facet in [`World::facets`].
    pub facet: usize,
    /// Area of the tile it stands for (m^2).
    pub area_m2: f64,
    /// The scattering coefficient S.
    pub scattering_coefficient: f64,
}

/// Samples `round(area * density)` (at least one) uniform points on each building facet,
/// deterministically from `settings.seed`.
pub fn sample(world: &World, settings: &DiffuseSettings) -> Vec<ScatterPoint> {
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    let mut points = Vec::new();
    for (index, facet) in world.facets().iter().enumerate() {
        if facet.surface == Surface::Ground {
            continue;
        }
        let area = facet.area();
        let count = ((area * settings.density_per_m2).round() as usize).max(1);
        for _ in 0..count {
            // Pick a triangle by area, then a uniform point in it.
            let mut pick = rng.random::<f64>() * area;
            let tri = facet
                .triangles
                .iter()
                .find(|&&[a, b, c]| {
                    pick -= 0.5 * (b - a).cross(c - a).length();
                    pick <= 0.0
                })
                .unwrap_or(&facet.triangles[facet.triangles.len() - 1]);
            let (mut u, mut v): (f64, f64) = (rng.random(), rng.random());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            let [a, b, c] = *tri;
            points.push(ScatterPoint {
                point: a + (b - a) * u + (c - a) * v,
                facet: index,
                area_m2: area / count as f64,
                scattering_coefficient: settings.scattering_coefficient,
            });
        }
    }
    points
}

/// Diffuse paths Tx -> point -> Rx for every point that both stations see from the same side
/// of its facet with unoccluded legs.
pub fn paths(tracer: &Tracer, points: &[ScatterPoint]) -> Vec<Path> {
    let (tx, rx) = (tracer.tx.position, tracer.rx.position);
    let lambda = tracer.wavelength_m;
    let facets = tracer.world.facets();
    points
        .iter()
        .filter_map(|s| {
            let facet = &facets[s.facet];
            let (dt, dr) = (facet.signed_distance(tx), facet.signed_distance(rx));
            if dt * dr <= 0.0 || !tracer.world.visible(tx, s.point) || !tracer.world.visible(s.point, rx) {
                return None;
            }
            let (r1, r2) = ((s.point - tx).length(), (rx - s.point).length());
            let incoming = (s.point - tx) / r1;
            let gamma = reflection_coefficient(
                incoming,
                facet.normal,
                tracer.facet_surfaces[s.facet],
                lambda,
                tracer.polarization,
            );
            let cos_i = dt.abs() / r1;
            let cos_s = dr.abs() / r2;
            let sigma = 4.0 * (s.scattering_coefficient * gamma.norm()).powi(2) * s.area_m2 * cos_i * cos_s;
            let amplitude = sigma.sqrt() * lambda / ((4.0 * PI).powf(1.5) * r1 * r2);
            let hit = Interaction { kind: InteractionKind::Scattering, point: s.point };
            Some(tracer.assemble(PathKind::Diffuse, vec![hit], amplitude.into(), 0.0))
        })
        .collect()
}
