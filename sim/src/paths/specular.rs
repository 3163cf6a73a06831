//! The image method: specular reflection points for a sequence of facets between two points,
//! with the product of the reflection coefficients, every leg checked for occlusion.

use num_complex::Complex64;

use super::{Interaction, InteractionKind, Tracer};
use crate::material::fresnel::{chain_field, field_direction, Reflector};
use crate::math::Vec3;

/// The highest reflection order [`trace`] supports.
pub const MAX_ORDER: usize = 8;

/// Specular points of a facet sequence and their co-polar reflection coefficient.
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    /// Reflection points in order from `src` to `dst`, as interactions.
    pub interactions: Vec<Interaction>,
    /// The co-polar factor of the bounces (dimensionless, complex): the antenna polarization's
    /// field tracked as a Jones vector through every bounce and projected onto the same
    /// polarization at the end ([`chain_coefficient`]), times the tracer's specular factor per
    /// bounce.
    pub coefficient: Complex64,
    /// The cross-polar factors `(into, from)`: launched with the antennas' polarization and
    /// received with the orthogonal one at `dst`, and launched with the orthogonal one at `src`
    /// and received with the antennas' (both with the specular factor; 0 without a bounce).
    /// The UAV's depolarization ([`crate::paths::target`]) uses them.
    pub cross: (Complex64, Complex64),
    /// Length of the chain from `src` to `dst` (m).
    pub length_m: f64,
}

impl Chain {
    /// The direct leg of length `length_m` (m): no bounce, co-polar factor 1.
    pub fn direct(length_m: f64) -> Chain {
        let zero = Complex64::new(0.0, 0.0);
        Chain { interactions: Vec::new(), coefficient: Complex64::new(1.0, 0.0), cross: (zero, zero), length_m }
    }
}

/// The specular chain from `src` via `facets` (indices into the world's facets, no index twice
/// in a row) to `dst`: images of `src` are built facet by facet, then the reflection points are
/// found back from `dst`. `None` when a point falls outside its facet, a point's neighbours are
/// not on the same side of its plane, or any leg is occluded.
///
/// # Panics
/// When `facets` is longer than [`MAX_ORDER`] (scene validation bounds the order).
pub fn trace(tracer: &Tracer, facets: &[usize], src: Vec3, dst: Vec3) -> Option<Chain> {
    let all = tracer.world.facets();
    let mut images = [Vec3::ZERO; MAX_ORDER];
    let mut image = src;
    for (slot, &f) in images.iter_mut().zip(facets) {
        image = all[f].mirror(image);
        *slot = image;
    }
    let mut points = [dst; MAX_ORDER];
    let points = &mut points[..facets.len()];
    let mut next = dst;
    for (i, &f) in facets.iter().enumerate().rev() {
        let p = all[f].crossing(images[i], next)?;
        if !all[f].contains(p) {
            return None;
        }
        points[i] = p;
        next = p;
    }
    let mut bounces = [(Vec3::ZERO, Vec3::ZERO, Reflector::half_space(Complex64::new(1.0, 0.0))); MAX_ORDER];
    let mut length_m = 0.0;
    let mut prev = src;
    for (i, &f) in facets.iter().enumerate() {
        let facet = &all[f];
        let (p, after) = (points[i], points.get(i + 1).copied().unwrap_or(dst));
        let (before_side, after_side) = (facet.signed_distance(prev), facet.signed_distance(after));
        if before_side * after_side <= 0.0 || !tracer.world.visible(prev, p) {
            return None;
        }
        bounces[i] = ((p - prev).normalize(), facet.normal, tracer.facet_surfaces[f]);
        length_m += (p - prev).length();
        prev = p;
    }
    if !tracer.world.visible(prev, dst) {
        return None;
    }
    length_m += (dst - prev).length();
    let first = ((*points.first().unwrap_or(&dst)) - src).normalize();
    let (p, q) = (tracer.polarization, tracer.polarization.orthogonal());
    let factor = tracer.specular_factor.powi(facets.len() as i32);
    // Two passes through the bounces: the antennas' polarization launched (received co- and
    // cross-polar), then the orthogonal one (received co-polar).
    let launch = |polarization| {
        let bounces = bounces[..facets.len()].iter().copied();
        chain_field(polarization, tracer.wavelength_m, first, bounces)
    };
    let ((from_p, direction), (from_q, _)) = (launch(p), launch(q));
    let (along_p, along_q) = (field_direction(p, direction), field_direction(q, direction));
    let coefficient = from_p.along(along_p) * factor;
    let cross = (from_p.along(along_q) * factor, from_q.along(along_p) * factor);
    let interactions = facets
        .iter()
        .zip(points.iter().copied())
        .map(|(&f, point)| Interaction { kind: InteractionKind::reflection(all[f].surface), point })
        .collect();
    Some(Chain { interactions, coefficient, cross, length_m })
}
