//! The multistatic Cramer-Rao bound (`sim::bound`) against the empirical error of the real
//! classical localizer (RELAX delays + Gauss-Newton multilateration, `pipeline::classical`) on
//! simulated `open-field` CFRs at high SNR: an efficient estimator must come within 20% of it.

use std::path::Path;

use nalgebra::Vector3;
use num_complex::Complex32;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use skysense_pipeline::classical::{ClassicalConfig, ClassicalLocalizer, Geometry};
use skysense_pipeline::frontend::ClutterKind;
use skysense_sim::bound::echo_snr;
use skysense_sim::noise::NoiseModel;
use skysense_sim::{simulator_crb, Axes, Scene, Simulator, TargetState, Vec3};

use crate::util::record;

/// `open-field` with the UAV's one-bounce echoes switched off (the bound is that of the single
/// direct echo) and the noise set `snr_db` below the full CFR per subcarrier.
fn open_field(snr_db: f64) -> Simulator {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/open-field.toml");
    let mut scene = Scene::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    scene.target.bounces = false;
    scene.noise = NoiseModel::Snr { snr: 10f64.powf(snr_db / 10.0) };
    Simulator::new(&scene)
}

fn vector(v: Vec3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// Monte Carlo over noise realizations of one hovering UAV: each receiver's CFR minus its
/// noiseless empty-scene CFR (background subtraction, no slow-time filter) goes through the
/// classical localizer; returns (empirical RMSE, bound RMSE), m.
fn empirical_and_bound(sim: &Simulator, truth: Vec3, trials: usize, seed: u64) -> (f64, f64) {
    let state = TargetState { position: truth, velocity: Vec3::ZERO };
    let receivers = sim.receivers().len();
    let radio = sim.radio();
    let geometry = Geometry {
        tx: vector(sim.transmitter().position),
        rxs: sim.receivers().iter().map(|s| vector(s.position)).collect(),
    };
    let config = ClassicalConfig { clutter: ClutterKind::None, ..ClassicalConfig::default() };
    let mut localizer =
        ClassicalLocalizer::new(&config, geometry, 1, radio.num_subcarriers, radio.subcarrier_spacing_hz).unwrap();
    for m in 0..receivers {
        localizer.estimator_mut(m).set_background(sim.cfr_of_paths(m, sim.static_paths(m)).data);
    }
    let clean: Vec<_> = (0..receivers).map(|m| sim.clean_cfr(m, &state)).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(crate::util::seed(seed));
    let mut squared = 0.0;
    for _ in 0..trials {
        let noisy: Vec<Vec<Complex32>> = clean
            .iter()
            .map(|c| {
                let mut c = c.clone();
                sim.add_noise(&mut c, &mut rng);
                c.data
            })
            .collect();
        let views: Vec<Option<&[Complex32]>> = noisy.iter().map(|c| Some(c.as_slice())).collect();
        let fix = localizer.locate(&views).unwrap_or_else(|e| panic!("no fix at {truth:?}: {e}"));
        squared += (fix.position - vector(truth)).norm_squared();
    }
    let snr: Vec<f64> = (0..receivers).map(|m| echo_snr(sim, m, &state, 1).unwrap()).collect();
    let bound = simulator_crb(sim, truth, &(0..receivers).collect::<Vec<_>>(), &snr, Axes::Full3d).unwrap();
    ((squared / trials as f64).sqrt(), bound.rmse_m().expect("open-field bounds every point"))
}

/// At high SNR the real localizer is efficient: its RMSE lies within 20% of the bound at points
/// of the flight region (and never clearly below it, which would mean a wrong bound).
#[test]
fn classical_localizer_reaches_the_bound_on_open_field_at_high_snr() {
    let sim = open_field(60.0);
    for (i, truth) in [Vec3::new(10.0, 20.0, 30.0), Vec3::new(-30.0, 40.0, 45.0), Vec3::new(40.0, -30.0, 25.0)]
        .into_iter()
        .enumerate()
    {
        let (empirical, bound) = empirical_and_bound(&sim, truth, 200, 11 + i as u64);
        let ratio = empirical / bound;
        eprintln!(
            "{truth:?}: empirical RMSE {:.2} cm, bound {:.2} cm, ratio {ratio:.3}",
            100.0 * empirical,
            100.0 * bound
        );
        record(&format!("bound-open-field-point{i}"), &[("empirical_over_bound", ratio)]);
        assert!(
            (0.8..=1.2).contains(&ratio),
            "{truth:?}: empirical {empirical} m against bound {bound} m (ratio {ratio})"
        );
    }
}

/// 10 dB less SNR scales both the bound and the localizer's error by sqrt(10) (both go as
/// 1/sqrt(SNR)).
#[test]
fn bound_and_classical_error_scale_with_snr_alike() {
    let truth = Vec3::new(10.0, 20.0, 30.0);
    let (e_high, b_high) = empirical_and_bound(&open_field(60.0), truth, 200, 5);
    let (e_low, b_low) = empirical_and_bound(&open_field(50.0), truth, 200, 6);
    let expected = 10f64.sqrt();
    assert!((b_low / b_high / expected - 1.0).abs() < 0.01, "bound ratio {}", b_low / b_high);
    let ratio = e_low / e_high / expected;
    record("bound-snr-scaling", &[("error_ratio_over_sqrt10", ratio)]);
    assert!((0.8..=1.25).contains(&ratio), "empirical error ratio {} for 10 dB (bound: {expected})", e_low / e_high);
}
