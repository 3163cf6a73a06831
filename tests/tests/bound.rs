//! The multistatic Cramer-Rao bound (`sim::bound`) against the empirical error of the real
//! classical localizer (RELAX delays + Gauss-Newton multilateration, `pipeline::classical`) on
//! simulated `open-field` CFRs at high SNR: an efficient estimator must come within 20% of it.

use std::path::Path;

use nalgebra::Vector3;
use num_complex::Complex32;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use skysense_dsp::classical::{ClassicalConfig, ClassicalLocalizer, Geometry};
use skysense_dsp::frontend::ClutterKind;
use skysense_sim::bound::echo_snr;
use skysense_sim::noise::NoiseModel;
use skysense_sim::{simulator_crb, Axes, Scene, Simulator, TargetState, Vec3};

use crate::util::record;

/// `open-field` with the UAV's bounced echoes switched off (the bound is that of the single
/// direct echo) and the noise set `snr_db` below the full CFR per subcarrier.
fn open_field(snr_db: f64) -> Simulator {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/open-field.toml");
    let mut scene = Scene::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    scene.target.max_bounces = 0;
    scene.noise = NoiseModel::Snr { snr: 10f64.powf(snr_db / 10.0) };
    Simulator::new(&scene)
}

fn vector(v: Vec3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// A fix this many bound RMSEs from the truth is a gross error (a wrong delay component), not
/// part of the estimator's local accuracy that the bound describes.
const GROSS: f64 = 10.0;

/// What the Monte Carlo of [`empirical_and_bound`] found, m.
struct Trials {
    /// RMSE over the trials without gross errors.
    rmse: f64,
    /// The bound's RMSE.
    bound: f64,
    /// Share of trials with a gross error (more than [`GROSS`] bound RMSEs off).
    gross: f64,
}

/// Monte Carlo over noise realizations of one hovering UAV: each receiver's CFR minus its
/// noiseless empty-scene CFR (background subtraction, no slow-time filter) goes through the
/// classical localizer. Like any threshold-region analysis, the rare gross errors (measured:
/// none to 1 in 200 draws at 60 dB, up to 1.3 m where the bound is 7 cm) are counted apart
/// from the RMSE of the rest, which one such error would otherwise double.
fn empirical_and_bound(sim: &Simulator, truth: Vec3, trials: usize, seed: u64) -> Trials {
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
    let mut errors = Vec::with_capacity(trials);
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
        errors.push((fix.position - vector(truth)).norm());
    }
    let snr: Vec<f64> = (0..receivers).map(|m| echo_snr(sim, m, &state, 1).unwrap()).collect();
    let bound = simulator_crb(sim, truth, &(0..receivers).collect::<Vec<_>>(), &snr, Axes::Full3d).unwrap();
    let bound = bound.rmse_m().expect("open-field bounds every point");
    let local: Vec<f64> = errors.iter().copied().filter(|e| *e <= GROSS * bound).collect();
    let rmse = (local.iter().map(|e| e * e).sum::<f64>() / local.len() as f64).sqrt();
    Trials { rmse, bound, gross: 1.0 - local.len() as f64 / trials as f64 }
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
        let Trials { rmse, bound, gross } = empirical_and_bound(&sim, truth, 200, 11 + i as u64);
        let ratio = rmse / bound;
        eprintln!(
            "{truth:?}: empirical RMSE {:.2} cm, bound {:.2} cm, ratio {ratio:.3}, gross {gross}",
            100.0 * rmse,
            100.0 * bound
        );
        record(&format!("bound-open-field-point{i}"), &[("empirical_over_bound", ratio), ("gross_share", gross)]);
        assert!((0.8..=1.2).contains(&ratio), "{truth:?}: empirical {rmse} m against bound {bound} m (ratio {ratio})");
        assert!(gross <= 0.02, "{truth:?}: {gross} of the fixes are gross errors");
    }
}

/// 10 dB less SNR scales both the bound and the localizer's error by sqrt(10) (both go as
/// 1/sqrt(SNR)).
#[test]
fn bound_and_classical_error_scale_with_snr_alike() {
    let truth = Vec3::new(10.0, 20.0, 30.0);
    let high = empirical_and_bound(&open_field(60.0), truth, 200, 5);
    let low = empirical_and_bound(&open_field(50.0), truth, 200, 6);
    let (e_high, b_high, e_low, b_low) = (high.rmse, high.bound, low.rmse, low.bound);
    let expected = 10f64.sqrt();
    assert!((b_low / b_high / expected - 1.0).abs() < 0.01, "bound ratio {}", b_low / b_high);
    let ratio = e_low / e_high / expected;
    record(
        "bound-snr-scaling",
        &[("error_ratio_over_sqrt10", ratio), ("gross_share_60db", high.gross), ("gross_share_50db", low.gross)],
    );
    assert!(high.gross.max(low.gross) <= 0.02, "gross errors: {} at 60 dB, {} at 50 dB", high.gross, low.gross);
    assert!((0.8..=1.25).contains(&ratio), "empirical error ratio {} for 10 dB (bound: {expected})", e_low / e_high);
}
