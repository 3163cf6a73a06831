//! The simulator: geometry, static paths and static CFRs built once per scene; target paths,
//! CFRs and noise per UAV state.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::material::fresnel::Reflector;
use crate::math::Vec3;
use crate::noise::add_complex_gaussian;
use crate::ofdm::{cfr::add_paths, Cfr};
use crate::paths::diffuse::{self, ScatterPoint};
use crate::paths::report::PathReport;
use crate::paths::target::{target_paths, transmitter_legs, LegPlan, Scatterer, TargetState};
use crate::paths::{background::static_paths, Path, Tracer};
use crate::scene::{FlightRegion, RadioSettings, Scene, Station};

/// A scene prepared for simulation. Build once with [`Simulator::new`]; every query takes
/// `&self` and may run from many threads.
///
/// Receiver indices `rx` follow the scene's receiver order; methods taking one panic when
/// `rx >= self.receivers().len()`, like slice indexing.
#[derive(Clone, Debug)]
pub struct Simulator {
    scene: Scene,
    facet_surfaces: Vec<Reflector>,
    static_paths: Vec<Vec<Path>>,
    static_cfrs: Vec<Cfr>,
    tx_leg: LegPlan,
    rx_legs: Vec<LegPlan>,
}

/// The seed of snapshot `snapshot` at receiver `rx` derived from a flight's `seed`
/// (SplitMix64 finalizer over the three), so that every CFR's noise is independent of thread
/// scheduling.
pub fn snapshot_seed(seed: u64, snapshot: u64, rx: u64) -> u64 {
    let mut z =
        seed ^ snapshot.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ rx.wrapping_mul(0xC2B2_AE3D_27D4_EB4F).rotate_left(31);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Simulator {
    /// Prepares `scene`: facet permittivities at the carrier, diffuse scattering points, the
    /// static paths and noiseless static CFR of every receiver, and the facet sequences the
    /// UAV's legs can bounce along.
    pub fn new(scene: &Scene) -> Simulator {
        let scene = scene.clone();
        let carrier = scene.radio.carrier_hz;
        let facet_surfaces: Vec<Reflector> =
            scene.world.facets().iter().map(|f| scene.surface(f.material, carrier)).collect();
        let scatter: Vec<ScatterPoint> =
            scene.diffuse.as_ref().map_or_else(Vec::new, |d| diffuse::sample(&scene.world, d));
        let static_paths: Vec<Vec<Path>> = (0..scene.receivers.len())
            .map(|rx| {
                let tracer = Tracer::new(&scene, &facet_surfaces, rx);
                static_paths(&tracer, scene.radio.reflection_order, &scatter)
            })
            .collect();
        let depth = scene.target.max_bounces;
        let tx_leg = LegPlan::new(&scene.world, scene.transmitter.position, depth, true);
        let rx_legs: Vec<LegPlan> =
            scene.receivers.iter().map(|r| LegPlan::new(&scene.world, r.position, depth, false)).collect();
        let mut sim = Simulator { scene, facet_surfaces, static_paths, static_cfrs: Vec::new(), tx_leg, rx_legs };
        sim.static_cfrs = (0..sim.scene.receivers.len())
            .map(|rx| sim.synthesize(rx, &sim.static_paths[rx], sim.empty_cfr(rx)))
            .collect();
        sim
    }

    /// The scene.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Radio settings (carrier, spacing, K, snapshot interval).
    pub fn radio(&self) -> &RadioSettings {
        &self.scene.radio
    }

    /// The transmitter (name, position in m, array).
    pub fn transmitter(&self) -> &Station {
        &self.scene.transmitter
    }

    /// The M receivers in scene order (name, position in m, array).
    pub fn receivers(&self) -> &[Station] {
        &self.scene.receivers
    }

    /// The flight region.
    pub fn flight_region(&self) -> &FlightRegion {
        &self.scene.flight
    }

    /// The centres of a grid of cells about `step_m` (m) wide over the flight region, those
    /// outside the buildings, x fastest, then y, then z.
    pub fn flight_cells(&self, step_m: f64) -> Vec<Vec3> {
        let region = self.flight_region();
        let axis = |lo: f64, hi: f64| {
            let n = ((hi - lo) / step_m).ceil().max(1.0) as usize;
            (0..n).map(move |i| lo + (hi - lo) * (i as f64 + 0.5) / n as f64)
        };
        let mut cells = Vec::new();
        for z in axis(region.min.z, region.max.z) {
            for y in axis(region.min.y, region.max.y) {
                for x in axis(region.min.x, region.max.x) {
                    let p = Vec3::new(x, y, z);
                    if self.scene.world.solid_containing(p).is_none() {
                        cells.push(p);
                    }
                }
            }
        }
        cells
    }

    /// The facet sequences the UAV's legs can bounce along: the Tx's, and each receiver's in
    /// scene order (planned once, [`LegPlan`]).
    pub fn leg_plans(&self) -> (&LegPlan, &[LegPlan]) {
        (&self.tx_leg, &self.rx_legs)
    }

    /// Static paths of receiver `rx` (computed once).
    pub fn static_paths(&self, rx: usize) -> &[Path] {
        &self.static_paths[rx]
    }

    /// Target paths of receiver `rx` for the UAV `state`.
    pub fn target_paths(&self, rx: usize, state: &TargetState) -> Vec<Path> {
        let target = &self.scene.target;
        self.scatterer_paths(rx, state, self.uav(), target.max_bounces)
    }

    /// The UAV as a scatterer (the scene's RCS and depolarization).
    pub fn uav(&self) -> Scatterer {
        let target = &self.scene.target;
        Scatterer { rcs_m2: target.rcs_m2, depolarization: target.depolarization }
    }

    /// Target paths of every receiver (scene order) for the UAV `state`; the legs from the Tx
    /// to the UAV are traced once for all of them.
    pub fn target_paths_of_all(&self, state: &TargetState) -> Vec<Vec<Path>> {
        let target = &self.scene.target;
        if self.receivers().is_empty() {
            return Vec::new();
        }
        let tracer = Tracer::new(&self.scene, &self.facet_surfaces, 0);
        let from_tx = transmitter_legs(&tracer, &self.tx_leg, state.position, target.max_bounces);
        (0..self.receivers().len())
            .map(|rx| {
                let tracer = Tracer::new(&self.scene, &self.facet_surfaces, rx);
                let mut out = Vec::new();
                target_paths(&tracer, &from_tx, &self.rx_legs[rx], state, self.uav(), target.max_bounces, &mut out);
                out
            })
            .collect()
    }

    /// Paths of receiver `rx` through any point `scatterer` at `state` (moving clutter as well
    /// as the UAV), with at most `max_bounces` specular bounces over its two legs (no more than
    /// the scene's `target.max_bounces`, for which the legs are planned).
    pub fn scatterer_paths(
        &self,
        rx: usize,
        state: &TargetState,
        scatterer: Scatterer,
        max_bounces: usize,
    ) -> Vec<Path> {
        let mut out = Vec::new();
        let tracer = Tracer::new(&self.scene, &self.facet_surfaces, rx);
        let from_tx = transmitter_legs(&tracer, &self.tx_leg, state.position, max_bounces);
        target_paths(&tracer, &from_tx, &self.rx_legs[rx], state, scatterer, max_bounces, &mut out);
        out
    }

    /// Every path of receiver `rx` for the UAV `state`: static paths, then target paths.
    pub fn paths(&self, rx: usize, state: &TargetState) -> Vec<Path> {
        let mut all = self.static_paths[rx].clone();
        all.extend(self.target_paths(rx, state));
        all
    }

    /// The per-receiver path listing for `skysense paths`; print it with `Display`.
    pub fn report(&self, state: &TargetState) -> PathReport {
        let receivers =
            (0..self.receivers().len()).map(|rx| (self.receivers()[rx].name.clone(), self.paths(rx, state))).collect();
        PathReport::new(&self.scene.name, state, receivers)
    }

    fn empty_cfr(&self, rx: usize) -> Cfr {
        let k = self.scene.radio.num_subcarriers;
        Cfr::zeros(self.scene.transmitter.array.len(), self.scene.receivers[rx].array.len(), k)
    }

    fn synthesize(&self, rx: usize, paths: &[Path], mut cfr: Cfr) -> Cfr {
        let radio = &self.scene.radio;
        let (tx_array, rx_array) = (&self.scene.transmitter.array, &self.scene.receivers[rx].array);
        let (lambda, spacing) = (radio.wavelength_m(), radio.subcarrier_spacing_hz);
        add_paths(&mut cfr, paths, tx_array, rx_array, lambda, spacing);
        cfr
    }

    /// Noiseless CFR of receiver `rx` with the UAV at `state`: the cached static CFR plus the
    /// target paths. Shape (N_tx, N_rx, K).
    pub fn clean_cfr(&self, rx: usize, state: &TargetState) -> Cfr {
        self.cfr_with_target_paths(rx, &self.target_paths(rx, state))
    }

    /// Noiseless CFR of receiver `rx`: the cached static CFR plus `target_paths` (as returned
    /// by [`Simulator::target_paths`]).
    pub fn cfr_with_target_paths(&self, rx: usize, target_paths: &[Path]) -> Cfr {
        self.synthesize(rx, target_paths, self.static_cfrs[rx].clone())
    }

    /// Noiseless CFR of receiver `rx` from explicit `paths` (nothing cached is added).
    pub fn cfr_of_paths(&self, rx: usize, paths: &[Path]) -> Cfr {
        self.synthesize(rx, paths, self.empty_cfr(rx))
    }

    /// Adds the scene's noise to `cfr`, drawing from `rng`.
    pub fn add_noise(&self, cfr: &mut Cfr, rng: &mut impl Rng) {
        let radio = &self.scene.radio;
        let variance = self.scene.noise.variance(&cfr.data, radio.subcarrier_spacing_hz, radio.num_subcarriers);
        add_complex_gaussian(&mut cfr.data, variance, rng);
    }

    /// Noisy CFR of receiver `rx` for `state`, noise drawn from `rng`.
    pub fn cfr_with_rng(&self, rx: usize, state: &TargetState, rng: &mut impl Rng) -> Cfr {
        let mut cfr = self.clean_cfr(rx, state);
        self.add_noise(&mut cfr, rng);
        cfr
    }

    /// Noisy CFR of receiver `rx` from its `target_paths`, noise from ChaCha8 seeded with `seed`.
    fn noisy_cfr(&self, rx: usize, target_paths: &[Path], seed: u64) -> Cfr {
        let mut cfr = self.cfr_with_target_paths(rx, target_paths);
        self.add_noise(&mut cfr, &mut ChaCha8Rng::seed_from_u64(seed));
        cfr
    }

    /// Noisy CFR of receiver `rx` for `state`, noise from a ChaCha8 generator seeded with `seed`.
    pub fn cfr(&self, rx: usize, state: &TargetState, seed: u64) -> Cfr {
        self.noisy_cfr(rx, &self.target_paths(rx, state), seed)
    }

    /// Noisy CFRs of a whole flight, index `snapshot * M + rx`, computed in parallel with rayon
    /// (per snapshot, so that the Tx's legs to the UAV are traced once). CFR (s, rx) uses seed
    /// [`snapshot_seed`]`(seed, s, rx)`, so the bytes do not depend on the number of threads.
    pub fn flight_cfrs(&self, states: &[TargetState], seed: u64) -> Vec<Cfr> {
        states
            .par_iter()
            .enumerate()
            .flat_map_iter(|(s, state)| {
                self.target_paths_of_all(state)
                    .into_iter()
                    .enumerate()
                    .map(move |(rx, paths)| self.noisy_cfr(rx, &paths, snapshot_seed(seed, s as u64, rx as u64)))
            })
            .collect()
    }
}
