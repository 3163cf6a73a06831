//! Optional diffuse scattering from points sampled on building facets and on the ground (over
//! the patch under the stations and the flight region, [`DiffuseSettings::ground_window`]).
//! Each point stands for a tile of area dA and scatters like a Lambertian tile with the
//! equivalent bistatic RCS `sigma = 4 S^2 |Gamma|^2 dA cos(theta_i) cos(theta_s)` (S:
//! scattering coefficient, Gamma: the facet's reflection coefficient at incidence). The
//! specular reflections lose what is scattered: every bounce's coefficient is multiplied by
//! `sqrt(1 - S^2)` ([`specular_factor`]), so that the energy is not counted twice.

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Interaction, InteractionKind, Path, PathKind, Tracer};
use crate::geometry::{Facet, Surface, World};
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

/// The field factor of a specular bounce with diffuse scattering `settings` (1 without):
/// `sqrt(1 - S^2)`, the share of the reflected field's power `1 - S^2` that stays specular.
pub fn specular_factor(settings: Option<&DiffuseSettings>) -> f64 {
    settings.map_or(1.0, |d| (1.0 - d.scattering_coefficient.powi(2)).sqrt())
}

/// The part of `facet` that is sampled: the whole facet, or for the ground its part inside
/// `settings.ground_window` (none without a window), as horizontal bounds `[x0, y0, x1, y1]`
/// (m) for the ground; and its area (m^2).
fn sampled_part(facet: &Facet, settings: &DiffuseSettings) -> (Option<[f64; 4]>, f64) {
    if facet.surface != Surface::Ground {
        return (None, facet.area());
    }
    let Some([x0, y0, x1, y1]) = settings.ground_window else { return (None, 0.0) };
    let vertices = || facet.triangles.iter().flatten();
    let low = |axis: fn(&Vec3) -> f64| vertices().map(axis).fold(f64::INFINITY, f64::min);
    let high = |axis: fn(&Vec3) -> f64| vertices().map(axis).fold(f64::NEG_INFINITY, f64::max);
    let clipped = [x0.max(low(|v| v.x)), y0.max(low(|v| v.y)), x1.min(high(|v| v.x)), y1.min(high(|v| v.y))];
    let area = (clipped[2] - clipped[0]).max(0.0) * (clipped[3] - clipped[1]).max(0.0);
    (Some(clipped), area)
}

/// Scattering points on `facet`: `round(area * density)` and at least one for a building
/// facet; for the ground as many over its sampled patch (none when the patch is empty).
pub fn point_count(facet: &Facet, settings: &DiffuseSettings) -> usize {
    let (window, area) = sampled_part(facet, settings);
    let count = (area * settings.density_per_m2).round() as usize;
    if window.is_some() || facet.surface == Surface::Ground {
        count
    } else {
        count.max(1)
    }
}

/// Samples [`point_count`] uniform points on each facet, deterministically from
/// `settings.seed`.
pub fn sample(world: &World, settings: &DiffuseSettings) -> Vec<ScatterPoint> {
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    let mut points = Vec::new();
    for (index, facet) in world.facets().iter().enumerate() {
        let count = point_count(facet, settings);
        let (window, area) = sampled_part(facet, settings);
        if let Some([x0, y0, x1, y1]) = window {
            let height = facet.triangles[0][0].z;
            for _ in 0..count {
                let (u, v): (f64, f64) = (rng.random(), rng.random());
                points.push(ScatterPoint {
                    point: Vec3::new(x0 + (x1 - x0) * u, y0 + (y1 - y0) * v, height),
                    facet: index,
                    area_m2: area / count as f64,
                    scattering_coefficient: settings.scattering_coefficient,
                });
            }
            continue;
        }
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
