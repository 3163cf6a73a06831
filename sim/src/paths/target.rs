//! Target paths for one UAV state: the bistatic echo Tx -> UAV -> Rx and, when enabled, every
//! variant with specular bounces on its two legs, Tx -> facets -> UAV -> facets -> Rx, up to a
//! total number of bounces.
//!
//! Amplitude: the bistatic radar equation `sqrt(sigma) lambda / ((4 pi)^(3/2) R1 R2)` with
//! R1 the unfolded length Tx -> UAV and R2 the unfolded length UAV -> Rx (through the facets
//! where there are any), times the legs' reflection factors through the UAV's scattering
//! matrix ([`Scatterer`]; by default the UAV scatters the co-polar part of the field that
//! reaches it back with the antennas' polarization; element gains are applied by
//! [`Tracer::assemble`]). Doppler: `f_D = -(1/lambda) v . (u_in + u_out)`
//! with `u_in`, `u_out` the unit vectors to the UAV from its neighbouring path points (by
//! Fermat's principle the moving reflection points add nothing to first order).
//!
//! Cost: the facet sequences a leg can follow are planned once per station ([`LegPlan`]),
//! keeping only those whose facets face each other and the station; per snapshot only the
//! sequences whose last facet faces the UAV are traced.

use std::f64::consts::PI;

use super::specular::{self, Chain, MAX_ORDER};
use super::{Interaction, InteractionKind, Path, PathKind, Tracer};
use crate::geometry::world::SURFACE_EPSILON;
use crate::geometry::World;
use crate::math::Vec3;

/// A point scatterer's radar response: its RCS and how much of the field it scatters into the
/// orthogonal polarization.
///
/// In the bases of the antennas' polarization p and the orthogonal q along each leg's
/// direction at the scatterer ([`crate::material::fresnel::field_direction`]), its scattering
/// matrix is `sqrt(sigma) [[sqrt(1 - x), sqrt(x)], [sqrt(x), 0]]` with x the depolarization:
/// x = 0 is the co-polar RCS model (the p part of the field that arrives leaves with p); for
/// x > 0 a share x of the power scattered from p leaves as q and a q part that arrives (after
/// bounces) leaves as p, reciprocally. Only legs with bounces carry q, so the direct echo is
/// `sqrt(1 - x)` of the co-polar one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scatterer {
    /// Radar cross section sigma (m^2).
    pub rcs_m2: f64,
    /// Depolarization x in [0, 1] (dimensionless power share).
    pub depolarization: f64,
}

/// Position (m) and velocity (m/s) of the UAV at one snapshot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetState {
    /// Position (m).
    pub position: Vec3,
    /// Velocity (m/s).
    pub velocity: Vec3,
}

/// The gradient of a target path's length by the UAV's position `uav` (dimensionless): the sum
/// of the unit vectors to the UAV from its neighbouring path points `previous` and `next` (by
/// Fermat's principle the moving reflection points add nothing to first order). The Doppler
/// shift is `-v . gradient / lambda`, the delay's gradient `gradient / c`.
pub fn length_gradient(previous: Vec3, uav: Vec3, next: Vec3) -> Vec3 {
    (uav - previous).normalize() + (uav - next).normalize()
}

/// Vertices of a facet closer than this (m) to another facet's plane count as on it.
const PLANE_TOLERANCE_M: f64 = 1e-6;

/// The facet sequences of 1..=`max_bounces` facets that a leg between one station and the UAV
/// can bounce along, in the order the wave meets them on its way from the Tx to the UAV (a
/// transmitter's plan) or from the UAV to the Rx (a receiver's plan). A sequence is kept when
/// no facet repeats consecutively, the station lies on a side its neighbouring facet reflects
/// from, and each pair of consecutive facets has parts on the sides the other reflects from.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LegPlan {
    /// The kept sequences, shortest first (facet indices into [`World::facets`]).
    sequences: Vec<Box<[usize]>>,
    /// Whether the station is the wave's source (the Tx) rather than its destination.
    station_first: bool,
}

impl LegPlan {
    /// The plan of the leg between the UAV and the station at `station` (m): the Tx's when
    /// `station_first`, a receiver's otherwise.
    ///
    /// # Panics
    /// When `max_bounces` exceeds [`MAX_ORDER`] (scene validation bounds it).
    pub fn new(world: &World, station: Vec3, max_bounces: usize, station_first: bool) -> LegPlan {
        assert!(max_bounces <= MAX_ORDER, "{max_bounces} bounces exceed the image method's {MAX_ORDER}");
        let facets = world.facets();
        // Grown outwards from the station: `outward[0]` is the facet next to it.
        let mut frontier: Vec<Vec<usize>> = (0..facets.len())
            .filter(|&f| facets[f].faces(facets[f].signed_distance(station)))
            .map(|f| vec![f])
            .collect();
        let mut sequences = Vec::new();
        for order in 1..=max_bounces {
            let mut next = Vec::new();
            for outward in &frontier {
                let last = *outward.last().expect("sequences are not empty");
                if order < max_bounces {
                    for f in 0..facets.len() {
                        let (a, b) = (&facets[last], &facets[f]);
                        if f != last && a.faces_part_of(b, PLANE_TOLERANCE_M) && b.faces_part_of(a, PLANE_TOLERANCE_M) {
                            let mut longer = outward.clone();
                            longer.push(f);
                            next.push(longer);
                        }
                    }
                }
            }
            for outward in frontier {
                let mut sequence = outward.into_boxed_slice();
                if !station_first {
                    sequence.reverse();
                }
                sequences.push(sequence);
            }
            frontier = next;
        }
        LegPlan { sequences, station_first }
    }

    /// Number of planned sequences.
    pub fn len(&self) -> usize {
        self.sequences.len()
    }

    /// Whether no sequence is planned.
    pub fn is_empty(&self) -> bool {
        self.sequences.is_empty()
    }

    /// The unoccluded chains of this leg between `station` and the UAV at `uav` (m) with at
    /// most `max_bounces` facets, appended to `out`.
    fn chains(&self, tracer: &Tracer, station: Vec3, uav: Vec3, max_bounces: usize, out: &mut Vec<Chain>) {
        let facets = tracer.world.facets();
        for sequence in self.sequences.iter().take_while(|s| s.len() <= max_bounces) {
            let near_uav = if self.station_first { sequence[sequence.len() - 1] } else { sequence[0] };
            if !facets[near_uav].faces(facets[near_uav].signed_distance(uav)) {
                continue;
            }
            let chain = if self.station_first {
                specular::trace(tracer, sequence, station, uav)
            } else {
                specular::trace(tracer, sequence, uav, station)
            };
            out.extend(chain);
        }
    }
}

/// The unoccluded legs from the Tx to the UAV at `uav` (m) with at most `max_bounces`
/// bounces: the direct leg first when it is free, then the chains along `plan` (the Tx's).
/// They are the same for every receiver; [`target_paths`] pairs them with each receiver's legs.
pub fn transmitter_legs(tracer: &Tracer, plan: &LegPlan, uav: Vec3, max_bounces: usize) -> Vec<Chain> {
    let mut legs = Vec::new();
    leg_chains(tracer, plan, tracer.tx.position, uav, max_bounces, &mut legs);
    legs
}

/// The direct leg between `station` and `uav` when it is free (traced in the wave's
/// direction), then `plan`'s chains.
fn leg_chains(tracer: &Tracer, plan: &LegPlan, station: Vec3, uav: Vec3, max_bounces: usize, out: &mut Vec<Chain>) {
    let free = if plan.station_first { tracer.world.visible(station, uav) } else { tracer.world.visible(uav, station) };
    if free {
        out.push(Chain::direct((uav - station).length()));
    }
    if max_bounces > 0 {
        plan.chains(tracer, station, uav, max_bounces, out);
    }
}

/// Appends every unoccluded target path for `state` to `out`: the echo and every pair of a
/// Tx leg from `transmitter_legs` ([`transmitter_legs`] for the same state) and a leg to the
/// tracer's Rx along `receiver_plan`, with at most `max_bounces` bounces together. `scatterer`
/// is the UAV's (or a mover's) RCS and depolarization. A UAV within [`SURFACE_EPSILON`] of the
/// Tx or the Rx has no target path (the radar equation is singular there).
pub fn target_paths(
    tracer: &Tracer,
    transmitter_legs: &[Chain],
    receiver_plan: &LegPlan,
    state: &TargetState,
    scatterer: Scatterer,
    max_bounces: usize,
    out: &mut Vec<Path>,
) {
    let (tx, rx, p) = (tracer.tx.position, tracer.rx.position, state.position);
    if (p - tx).length().min((rx - p).length()) <= SURFACE_EPSILON {
        return;
    }
    let mut receiver_legs = Vec::new();
    leg_chains(tracer, receiver_plan, rx, p, max_bounces, &mut receiver_legs);
    let radar = scatterer.rcs_m2.sqrt() * tracer.wavelength_m / (4.0 * PI).powf(1.5);
    let (co, cross) = ((1.0 - scatterer.depolarization).sqrt(), scatterer.depolarization.sqrt());
    let uav = Interaction { kind: InteractionKind::Target, point: p };
    for a in transmitter_legs {
        for b in receiver_legs.iter().filter(|b| a.interactions.len() + b.interactions.len() <= max_bounces) {
            let previous = a.interactions.last().map_or(tx, |i| i.point);
            let next = b.interactions.first().map_or(rx, |i| i.point);
            let doppler_hz = -state.velocity.dot(length_gradient(previous, p, next)) / tracer.wavelength_m;
            let mut interactions = Vec::with_capacity(a.interactions.len() + 1 + b.interactions.len());
            interactions.extend_from_slice(&a.interactions);
            interactions.push(uav);
            interactions.extend_from_slice(&b.interactions);
            // t^T S r with S = [[sqrt(1 - x), sqrt(x)], [sqrt(x), 0]] over (co, cross) at the UAV.
            let scattering =
                co * a.coefficient * b.coefficient + cross * (a.coefficient * b.cross.1 + a.cross.0 * b.coefficient);
            let amplitude = scattering * (radar / (a.length_m * b.length_m));
            let kind = match (a.interactions.len(), b.interactions.len()) {
                (0, 0) => PathKind::Target,
                (before, after) => PathKind::TargetBounces { before, after },
            };
            out.push(tracer.assemble(kind, interactions, amplitude, doppler_hz));
        }
    }
}
