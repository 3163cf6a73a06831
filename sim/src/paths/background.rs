//! Static (background) paths Tx -> Rx: line of sight and specular reflections up to the scene's
//! order (the ground bounce is the order-1 reflection on the ground facet), plus diffuse
//! scattering when enabled. Computed once per receiver.

use std::f64::consts::PI;

use num_complex::Complex64;

use super::diffuse::{self, ScatterPoint};
use super::{specular, Path, PathKind, Tracer};
use crate::geometry::Surface;

/// Every static path for the tracer's Tx and Rx: LoS if visible, then reflections of order
/// 1..=`max_order` over every facet sequence with no facet twice in a row, then diffuse
/// paths via `scatter_points`. Static paths have zero Doppler.
pub fn static_paths(tracer: &Tracer, max_order: usize, scatter_points: &[ScatterPoint]) -> Vec<Path> {
    let (tx, rx) = (tracer.tx.position, tracer.rx.position);
    let lambda = tracer.wavelength_m;
    let free_space = |length: f64| lambda / (4.0 * PI * length);
    let mut paths = Vec::new();
    if tracer.world.visible(tx, rx) {
        let d = (rx - tx).length();
        let amplitude = Complex64::new(free_space(d), 0.0);
        paths.push(tracer.assemble(PathKind::LineOfSight, Vec::new(), amplitude, 0.0));
    }
    let num_facets = tracer.world.facets().len();
    let mut sequence = Vec::with_capacity(max_order);
    let mut visit = |sequence: &[usize]| {
        if let Some(chain) = specular::trace(tracer, sequence, tx, rx) {
            let facets = tracer.world.facets();
            let kind = match sequence {
                [f] if facets[*f].surface == Surface::Ground => PathKind::Ground,
                _ => PathKind::Reflection { order: sequence.len() },
            };
            let amplitude = chain.coefficient * free_space(chain.length_m);
            paths.push(tracer.assemble(kind, chain.interactions, amplitude, 0.0));
        }
    };
    enumerate(num_facets, max_order, &mut sequence, &mut visit);
    paths.extend(diffuse::paths(tracer, scatter_points));
    paths
}

/// Calls `visit` on every sequence of 1..=`max_order` facet indices below `num_facets` with
/// no index repeated consecutively, depth first.
fn enumerate(num_facets: usize, max_order: usize, sequence: &mut Vec<usize>, visit: &mut impl FnMut(&[usize])) {
    if sequence.len() == max_order {
        return;
    }
    for f in 0..num_facets {
        if sequence.last() == Some(&f) {
            continue;
        }
        sequence.push(f);
        visit(sequence);
        enumerate(num_facets, max_order, sequence, visit);
        sequence.pop();
    }
}
