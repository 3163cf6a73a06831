//! Alignment of each snapshot to its flight's first on the static echo, before static-clutter
//! suppression. A receiver's oscillator wanders between snapshots: a residual carrier frequency
//! offset and phase noise turn the common phase, and the gain drifts. The static echo (the
//! direct path, buildings, ground) is tens of dB above the UAV's, so even a 0.1 rad turn over a
//! clutter window leaves a residual of the static echo far above the UAV's echo, and the clutter
//! filter no longer removes it (with a 0.2 Hz offset the learned models lost all transfer to such
//! corpora; BENCHMARKS.md). Against the first snapshot `R[k]` of the flight (per port), snapshot
//! `H[k]` is fitted as `a R[k]` by least squares, `a = sum_k H[k] conj(R[k]) / sum_k |R[k]|^2`,
//! and divided by `a`.
//!
//! The UAV's echo and the movers are a small part of `H` and barely move the fit (a mover 40 dB
//! below the static echo moves it by about a seventh of the mover's own amplitude); what they do
//! is common to the whole snapshot, like the impairment it removes. A drift of the sampling clock
//! (a phase ramp over the subcarriers) is not fitted: a ramp's slope estimated from the
//! cross-spectrum is pulled by every mover at a delay other than the static echo's, and the
//! error grows along the band.

use num_complex::{Complex32, Complex64};
use serde::{Deserialize, Serialize};

use crate::{Named, UnknownName};

/// Whether snapshots are aligned on the static echo before the clutter filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AlignKind {
    /// As recorded.
    #[default]
    None,
    /// Each snapshot's complex gain against the flight's first snapshot, fitted per port and
    /// divided out (see the module docs).
    Static,
}

impl Named for AlignKind {
    const WHAT: &'static str = "alignment";
    const ALL: &'static [Self] = &[AlignKind::None, AlignKind::Static];

    /// The lowercase name used on the command line and in file attributes.
    fn name(self) -> &'static str {
        match self {
            AlignKind::None => "none",
            AlignKind::Static => "static",
        }
    }
}

impl std::str::FromStr for AlignKind {
    type Err = UnknownName;

    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Self::parse(s)
    }
}

/// The alignment's state for one receiver's flight: push its snapshots in time order.
#[derive(Debug, Clone)]
pub struct Aligner {
    kind: AlignKind,
    subcarriers: usize,
    /// The flight's first snapshot, `[port][subcarrier]` (empty until it is seen).
    reference: Vec<Complex32>,
    /// `sum_k |R[k]|^2` per port.
    reference_power: Vec<f64>,
}

impl Aligner {
    /// An aligner for snapshots of `ports * subcarriers` values.
    pub fn new(kind: AlignKind, ports: usize, subcarriers: usize) -> Self {
        Self { kind, subcarriers, reference: Vec::new(), reference_power: vec![0.0; ports] }
    }

    /// An aligner whose reference is `reference` (one `[port][subcarrier]` snapshot, the
    /// flight's first), for a consumer that starts within the flight.
    pub fn with_reference(kind: AlignKind, ports: usize, subcarriers: usize, reference: &[Complex32]) -> Self {
        let mut aligner = Self::new(kind, ports, subcarriers);
        aligner.set_reference(reference);
        aligner
    }

    /// Makes `snapshot` the reference, with its power per port.
    fn set_reference(&mut self, snapshot: &[Complex32]) {
        let k = self.subcarriers;
        self.reference = snapshot.to_vec();
        for (power, r) in self.reference_power.iter_mut().zip(snapshot.chunks_exact(k)) {
            *power = r.iter().map(|x| f64::from(x.norm_sqr())).sum();
        }
    }

    /// Aligns `snapshots` (a whole number of `[port][subcarrier]` snapshots, in time order) in
    /// place; the first snapshot of the flight becomes the reference and stays as it is.
    pub fn align(&mut self, snapshots: &mut [Complex32]) {
        if self.kind == AlignKind::None {
            return;
        }
        let k = self.subcarriers;
        let width = self.reference_power.len() * k;
        for snapshot in snapshots.chunks_exact_mut(width) {
            if self.reference.is_empty() {
                self.set_reference(snapshot);
                continue;
            }
            for ((h, r), &power) in
                snapshot.chunks_exact_mut(k).zip(self.reference.chunks_exact(k)).zip(&self.reference_power)
            {
                if power > 0.0 {
                    align_port(h, r, power);
                }
            }
        }
    }
}

/// Fits `h ~ a r` by least squares and replaces `h` by `h / a` (`power` = `sum |r|^2` > 0); a
/// fit with `a = 0` leaves `h` as it is.
fn align_port(h: &mut [Complex32], r: &[Complex32], power: f64) {
    let gain = h.iter().zip(r).map(|(h, r)| c64(*h) * c64(*r).conj()).sum::<Complex64>() / power;
    if gain.norm() == 0.0 || !gain.is_finite() {
        return;
    }
    for x in h.iter_mut() {
        let aligned = c64(*x) / gain;
        *x = Complex32::new(aligned.re as f32, aligned.im as f32);
    }
}

fn c64(x: Complex32) -> Complex64 {
    Complex64::new(f64::from(x.re), f64::from(x.im))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// A CFR of paths (delay in taps, complex gain) over `k` subcarriers, times `a`.
    fn cfr(paths: &[(f64, Complex64)], k: usize, a: Complex64) -> Vec<Complex32> {
        (0..k)
            .map(|n| {
                let h: Complex64 = paths
                    .iter()
                    .map(|(d, g)| g * Complex64::from_polar(1.0, -2.0 * PI * n as f64 * d / k as f64))
                    .sum();
                let x = a * h;
                Complex32::new(x.re as f32, x.im as f32)
            })
            .collect()
    }

    #[test]
    fn gain_and_common_phase_of_the_static_echo_are_undone() {
        let k = 64;
        let statics = [(3.0, Complex64::new(1.0, 0.5)), (7.5, Complex64::new(-0.3, 0.2))];
        let reference = cfr(&statics, k, Complex64::new(1.0, 0.0));
        let mut aligner = Aligner::new(AlignKind::Static, 1, k);
        let mut first = reference.clone();
        aligner.align(&mut first);
        assert_eq!(first, reference, "the first snapshot is the reference");
        for a in [Complex64::from_polar(1.07, 2.4), Complex64::from_polar(0.9, -1.0)] {
            let mut later = cfr(&statics, k, a);
            aligner.align(&mut later);
            let worst = later.iter().zip(&reference).map(|(x, r)| (x - r).norm()).fold(0.0f32, f32::max);
            assert!(worst < 1e-5, "gain {a}: residual {worst}");
        }
        let mut later = cfr(&statics, k, Complex64::from_polar(0.5, 1.0));
        Aligner::with_reference(AlignKind::Static, 1, k, &reference).align(&mut later);
        assert!(later.iter().zip(&reference).all(|(x, r)| (x - r).norm() < 1e-5), "a given reference");
        let mut off = cfr(&statics, k, Complex64::from_polar(1.0, 0.8));
        Aligner::new(AlignKind::None, 1, k).align(&mut off);
        assert!((off[0] - reference[0]).norm() > 0.5, "`none` leaves the snapshot as recorded");
    }

    #[test]
    fn a_weak_moving_echo_survives_alignment_with_its_own_phase() {
        // Static echo 40 dB above a mover whose phase turns; the common phase turns too.
        let k = 64;
        let statics = [(2.0, Complex64::new(1.0, 0.0)), (5.0, Complex64::new(0.4, -0.3))];
        let mut aligner = Aligner::new(AlignKind::Static, 1, k);
        let mut errors = Vec::new();
        for t in 0..20 {
            let mover = (11.3, Complex64::from_polar(0.01, 0.7 * t as f64));
            let common = Complex64::from_polar(1.0, 0.3 * t as f64);
            let mut recorded = cfr(&[statics[0], statics[1], mover], k, common);
            let truth = cfr(&[statics[0], statics[1], mover], k, Complex64::new(1.0, 0.0));
            aligner.align(&mut recorded);
            let worst = recorded.iter().zip(&truth).map(|(x, r)| (x - r).norm()).fold(0.0f32, f32::max);
            errors.push(worst);
        }
        // What the mover does to the fit stays below a fifth of the mover itself (numpy: 0.14).
        assert!(errors.iter().all(|&e| e < 2e-3), "{errors:?}");
        assert!(errors.iter().any(|&e| e > 2e-4), "the mover does move the fit: {errors:?}");
    }
}
