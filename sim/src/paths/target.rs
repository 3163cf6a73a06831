//! Target paths for one UAV state: the bistatic echo Tx -> UAV -> Rx and, when enabled, the
//! one-bounce variants Tx -> facet -> UAV -> Rx and Tx -> UAV -> facet -> Rx.
//!
//! Amplitude: the bistatic radar equation `sqrt(sigma) lambda / ((4 pi)^(3/2) R1 R2)` with
//! R1 the length Tx -> UAV and R2 the length UAV -> Rx (through the facet where there is one),
//! times the facet's reflection coefficient (element gains are applied by
//! [`Tracer::assemble`]). Doppler: `f_D = -(1/lambda) v . (u_in + u_out)` with
//! `u_in`, `u_out` the unit vectors to the UAV from its neighbouring path points (by Fermat's
//! principle the moving reflection point adds nothing to first order).

use std::f64::consts::PI;

use num_complex::Complex64;

use super::specular::{self, Chain};
use super::{Interaction, InteractionKind, Path, PathKind, Tracer};
use crate::geometry::world::SURFACE_EPSILON;
use crate::math::Vec3;

/// Position (m) and velocity (m/s) of the UAV at one snapshot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetState {
    /// Position (m).
    pub position: Vec3,
    /// Velocity (m/s).
    pub velocity: Vec3,
}

/// Appends every unoccluded target path for `state` to `out`. `rcs_m2` is sigma (m^2);
/// `bounces` enables the one-bounce variants. A UAV within [`SURFACE_EPSILON`] of the Tx or
/// the Rx has no target path (the radar equation is singular there).
pub fn target_paths(tracer: &Tracer, state: &TargetState, rcs_m2: f64, bounces: bool, out: &mut Vec<Path>) {
    let (tx, rx, p) = (tracer.tx.position, tracer.rx.position, state.position);
    let radar = rcs_m2.sqrt() * tracer.wavelength_m / (4.0 * PI).powf(1.5);
    let uav = Interaction { kind: InteractionKind::Target, point: p };
    let doppler = |before: Vec3, after: Vec3| {
        let u = (p - before).normalize() + (p - after).normalize();
        -state.velocity.dot(u) / tracer.wavelength_m
    };
    let (r1, r2) = ((p - tx).length(), (rx - p).length());
    if r1.min(r2) <= SURFACE_EPSILON {
        return;
    }
    let tx_leg = tracer.world.visible(tx, p);
    let rx_leg = tracer.world.visible(p, rx);
    if tx_leg && rx_leg {
        let amplitude = Complex64::new(radar / (r1 * r2), 0.0);
        out.push(tracer.assemble(PathKind::Target, vec![uav], amplitude, doppler(tx, rx)));
    }
    if !bounces {
        return;
    }
    for f in 0..tracer.world.facets().len() {
        if rx_leg {
            if let Some(Chain { mut interactions, coefficient, length_m }) = specular::trace(tracer, &[f], tx, p) {
                let before = interactions[0].point;
                interactions.push(uav);
                let amplitude = coefficient * (radar / (length_m * r2));
                let kind = PathKind::TargetBounceBefore;
                out.push(tracer.assemble(kind, interactions, amplitude, doppler(before, rx)));
            }
        }
        if tx_leg {
            if let Some(chain) = specular::trace(tracer, &[f], p, rx) {
                let after = chain.interactions[0].point;
                let mut interactions = Vec::with_capacity(2);
                interactions.push(uav);
                interactions.extend(chain.interactions);
                let amplitude = chain.coefficient * (radar / (r1 * chain.length_m));
                let kind = PathKind::TargetBounceAfter;
                out.push(tracer.assemble(kind, interactions, amplitude, doppler(tx, after)));
            }
        }
    }
}
