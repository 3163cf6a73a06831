//! One flight through a scene with a realism setting: per kept snapshot and receiver the
//! impaired noisy CFR, the UAV's paths, the SNR, and the direct echo's delay and Doppler.
//!
//! For kept snapshot j and receiver rx: the UAV's target paths at its true state, plus the
//! moving clutter's echoes, are added to the cached static CFR; the impairments of
//! [`crate::impairments`] are applied; complex Gaussian noise of the scene's variance
//! (computed from the noiseless, unimpaired CFR) is added; the receiver's fixed gain scales
//! signal and noise alike; the result is quantized. The
//! generator of (j, rx) is ChaCha8 seeded with [`snapshot_seed`]`(flight seed, j, rx)`, first
//! drawing the common phase offset, then the noise, so the bytes do not depend on scheduling.

use std::ops::Range;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::clutter::{draw_movers, Mover};
use crate::flight::{Flight, FlightError, Kinematics, Sampling};
use crate::impairments::ReceiverImpairments;
use crate::math::{Vec3, SPEED_OF_LIGHT};
use crate::noise::add_complex_gaussian;
use crate::ofdm::Cfr;
use crate::paths::target::TargetState;
use crate::paths::Path;
use crate::realism::Realism;
use crate::seeds::{derive_seed, Stream};
use crate::simulator::{snapshot_seed, Simulator};

/// Delay (s) and Doppler (Hz) of the direct bistatic echo Tx -> UAV -> Rx, defined whether or
/// not it is occluded: `(|p - tx| + |p - rx|) / c` and `-(1/lambda) v . (u_tx + u_rx)` with
/// `u_tx`, `u_rx` the unit vectors from the Tx and the Rx to the UAV.
pub fn bistatic_echo(tx: Vec3, rx: Vec3, state: &TargetState, wavelength_m: f64) -> (f64, f64) {
    let (a, b) = (state.position - tx, state.position - rx);
    let delay = (a.length() + b.length()) / SPEED_OF_LIGHT;
    let doppler = -state.velocity.dot(a.normalize_or_zero() + b.normalize_or_zero()) / wavelength_m;
    (delay, doppler)
}

/// What one (snapshot, receiver) produces.
#[derive(Clone, Debug, PartialEq)]
pub struct SnapshotOutput {
    /// The impaired noisy CFR, shape (N_tx, N_rx, K).
    pub cfr: Cfr,
    /// The UAV's paths (bistatic echo and bounces; clutter excluded).
    pub uav_paths: Vec<Path>,
    /// Mean |H|^2 of the noiseless, unimpaired CFR over the noise variance (dB; +inf without
    /// noise).
    pub snr_db: f64,
    /// Direct echo delay (s) and Doppler (Hz), see [`bistatic_echo`].
    pub echo: (f64, f64),
}

/// A flight prepared for synthesis: sampled states, clutter movers and receiver impairments.
#[derive(Clone, Debug)]
pub struct FlightSynthesis<'a> {
    sim: &'a Simulator,
    realism: &'a Realism,
    sampling: Sampling,
    flight_seed: u64,
    states: Vec<Kinematics>,
    movers: Vec<Mover>,
    receivers: Vec<ReceiverImpairments>,
}

impl<'a> FlightSynthesis<'a> {
    /// Checks `flight` against the scene ([`Flight::check`]) and draws its movers and
    /// impairments: per-flight terms from `flight_seed`, receiver ripples from `corpus_seed`.
    pub fn new(
        sim: &'a Simulator,
        flight: &Flight,
        realism: &'a Realism,
        sampling: Sampling,
        corpus_seed: u64,
        flight_seed: u64,
    ) -> Result<FlightSynthesis<'a>, FlightError> {
        if let Some((field, value)) = realism.invalid_field() {
            return Err(FlightError::BadPlan {
                flight: flight.name.clone(),
                field: format!("realism.{field}"),
                problem: format!("must be finite and non-negative (correlation time positive), found {value}"),
            });
        }
        flight.check(sim.scene(), &sampling)?;
        let states = flight.sample(&sampling);
        let duration = sampling.time_s(states.len() - 1);
        let movers = draw_movers(&realism.clutter, sim.scene(), duration, derive_seed(flight_seed, Stream::Clutter, 0));
        let radio = sim.radio();
        let receivers = (0..sim.receivers().len() as u64)
            .map(|rx| {
                ReceiverImpairments::new(
                    &realism.impairments,
                    radio.num_subcarriers,
                    radio.subcarrier_spacing_hz,
                    states.len(),
                    sampling.kept_interval_s(),
                    derive_seed(corpus_seed, Stream::Ripple, rx),
                    derive_seed(flight_seed, Stream::Impairments, rx),
                )
            })
            .collect();
        Ok(FlightSynthesis { sim, realism, sampling, flight_seed, states, movers, receivers })
    }

    /// The true kinematics per kept snapshot.
    pub fn states(&self) -> &[Kinematics] {
        &self.states
    }

    /// The moving clutter of this flight.
    pub fn movers(&self) -> &[Mover] {
        &self.movers
    }

    /// The position labels per kept snapshot (m): the truth plus the realism's label noise.
    pub fn labelled_positions(&self) -> Vec<Vec3> {
        let truth: Vec<Vec3> = self.states.iter().map(|s| s.position).collect();
        let seed = derive_seed(self.flight_seed, Stream::Labels, 0);
        self.realism.labels.apply(&truth, self.sampling.kept_interval_s(), seed)
    }

    /// Synthesizes kept snapshot `j` at receiver `rx`.
    pub fn snapshot(&self, j: usize, rx: usize) -> SnapshotOutput {
        self.snapshot_with(j, rx, self.sim.target_paths(rx, &self.states[j].target_state()))
    }

    /// Kept snapshot `j` at receiver `rx` with the UAV's paths `uav_paths` already traced.
    fn snapshot_with(&self, j: usize, rx: usize, uav_paths: Vec<Path>) -> SnapshotOutput {
        let sim = self.sim;
        let state = self.states[j].target_state();
        let t = self.sampling.time_s(j);
        let mut dynamic = uav_paths.clone();
        for mover in &self.movers {
            dynamic.extend(sim.scatterer_paths(rx, &mover.state_at(t), mover.scatterer(), 0));
        }
        let mut cfr = sim.cfr_with_target_paths(rx, &dynamic);
        let radio = sim.radio();
        let variance = sim.scene().noise.variance(&cfr.data, radio.subcarrier_spacing_hz, radio.num_subcarriers);
        let power = cfr.data.iter().map(|h| h.norm_sqr() as f64).sum::<f64>() / cfr.data.len().max(1) as f64;
        let mut rng = ChaCha8Rng::seed_from_u64(snapshot_seed(self.flight_seed, j as u64, rx as u64));
        let impairments = &self.receivers[rx];
        impairments.apply_channel(j, &mut cfr, &mut rng);
        add_complex_gaussian(&mut cfr.data, variance, &mut rng);
        impairments.apply_scale(&mut cfr);
        impairments.quantize(&mut cfr);
        let echo =
            bistatic_echo(sim.transmitter().position, sim.receivers()[rx].position, &state, radio.wavelength_m());
        SnapshotOutput { cfr, uav_paths, snr_db: 10.0 * (power / variance).log10(), echo }
    }

    /// Kept snapshots `range` at every receiver, in parallel over snapshots (the Tx's legs to
    /// the UAV traced once per snapshot); index `(j - range.start) * M + rx`.
    pub fn batch(&self, range: Range<usize>) -> Vec<SnapshotOutput> {
        range
            .into_par_iter()
            .flat_map_iter(|j| {
                let all = self.sim.target_paths_of_all(&self.states[j].target_state());
                all.into_iter().enumerate().map(move |(rx, paths)| self.snapshot_with(j, rx, paths))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clutter::ClutterConfig;
    use crate::flight::{plan_corpus, FlightLimits};
    use crate::scene::Scene;

    #[test]
    fn clutter_adds_exactly_the_movers_echoes_and_echo_truth_is_bistatic() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/ilmenau-twin.toml");
        let scene = Scene::from_file(path).unwrap();
        let sim = Simulator::new(&scene);
        let limits = FlightLimits::default();
        let planned = plan_corpus(&scene, 1, 4, &limits).unwrap();
        let flight = Flight::new(&planned[0], &scene, &limits).unwrap();
        let sampling = Sampling { interval_s: scene.radio.snapshot_interval_s, decimate: 100, max_snapshots: Some(20) };
        let ideal = Realism::ideal();
        let busy = Realism {
            clutter: ClutterConfig { pedestrians: 2, cars: 2, ..ClutterConfig::default() },
            ..Realism::ideal()
        };
        let quiet = FlightSynthesis::new(&sim, &flight, &ideal, sampling, 4, planned[0].seed).unwrap();
        let crowded = FlightSynthesis::new(&sim, &flight, &busy, sampling, 4, planned[0].seed).unwrap();
        assert!(quiet.movers().is_empty());
        assert_eq!(crowded.movers().len(), 4);
        for mover in crowded.movers() {
            assert!(scene.world.solid_containing(mover.start).is_none());
            assert!((mover.start.z - 1.0).abs() < 1e-12);
            let speed = mover.velocity.length();
            assert!((speed - 1.4).abs() < 1e-12 || (speed - 8.0).abs() < 1e-12, "{speed}");
        }
        let (j, rx) = (7, 2);
        let (a, b) = (quiet.snapshot(j, rx), crowded.snapshot(j, rx));
        // Same seeds: the difference is the movers' echoes alone, synthesized by another route.
        let t = sampling.time_s(j);
        let echoes: Vec<Path> =
            crowded.movers().iter().flat_map(|m| sim.scatterer_paths(rx, &m.state_at(t), m.scatterer(), 0)).collect();
        assert!(!echoes.is_empty());
        let expected = sim.cfr_of_paths(rx, &echoes);
        let scale = expected.data.iter().map(|h| h.norm()).fold(0.0, f32::max);
        for ((x, y), e) in b.cfr.data.iter().zip(&a.cfr.data).zip(&expected.data) {
            assert!((*x - *y - *e).norm() <= 1e-3 * scale, "{} vs {}", (*x - *y), e);
        }
        assert_eq!(a.uav_paths, b.uav_paths);
        let p = quiet.states()[j].position;
        let (tx, r) = (sim.transmitter().position, sim.receivers()[rx].position);
        assert!((a.echo.0 - ((p - tx).length() + (p - r).length()) / SPEED_OF_LIGHT).abs() < 1e-15);
    }
}
