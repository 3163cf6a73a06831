//! The classical localizer on simulator CFRs (`open-field`) and on hand-made geometries.

use nalgebra::Vector3;
use num_complex::Complex32;
use skysense_sim::{Scene, Simulator, TargetState, Vec3};

use skysense_dsp::classical::*;
use skysense_dsp::frontend::{ClutterKind, FrontEnd, FrontEndConfig};
use skysense_dsp::SPEED_OF_LIGHT;

fn v(p: Vec3) -> Vector3<f64> {
    Vector3::new(p.x, p.y, p.z)
}

fn open_field() -> Simulator {
    let scene = Scene::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/open-field.toml")).unwrap();
    Simulator::new(&scene)
}

/// A localizer for `sim`'s receivers `rxs`, background-subtracted with each receiver's
/// noiseless static CFR (no slow-time filter: one snapshot).
fn localizer(sim: &Simulator, rxs: &[usize], solver: SolverConfig) -> ClassicalLocalizer {
    let radio = sim.radio();
    let geometry = Geometry {
        tx: v(sim.transmitter().position),
        rxs: rxs.iter().map(|&m| v(sim.receivers()[m].position)).collect(),
    };
    let cfg = ClassicalConfig { clutter: ClutterKind::None, solver, ..ClassicalConfig::default() };
    let mut loc =
        ClassicalLocalizer::new(&cfg, geometry, 1, radio.num_subcarriers, radio.subcarrier_spacing_hz).unwrap();
    for (i, &m) in rxs.iter().enumerate() {
        loc.estimator_mut(i).set_background(sim.cfr_of_paths(m, sim.static_paths(m)).data);
    }
    loc
}

fn bistatic(tx: Vector3<f64>, rx: Vector3<f64>, p: Vector3<f64>) -> f64 {
    (p - tx).norm() + (p - rx).norm()
}

/// The 3-D error (m) of the fix of noise-free `open-field` CFRs of all three receivers with the
/// UAV at `p`.
fn open_field_error(sim: &Simulator, p: Vector3<f64>) -> f64 {
    {
        let state = TargetState { position: Vec3::new(p.x, p.y, p.z), velocity: Vec3::new(5.0, 0.0, 0.0) };
        let cfrs: Vec<Vec<Complex32>> = (0..3).map(|m| sim.clean_cfr(m, &state).data).collect();
        let mut loc = localizer(sim, &[0, 1, 2], SolverConfig::default());
        for (m, cfr) in cfrs.iter().enumerate() {
            let est = loc.estimator_mut(m).estimate(cfr).unwrap();
            let truth = bistatic(v(sim.transmitter().position), v(sim.receivers()[m].position), p);
            println!(
                "rx {m}: bistatic range {:.4} m, true {truth:.4} m, error {:.2e} m",
                est.range_m,
                est.range_m - truth
            );
        }
        let mut loc = localizer(sim, &[0, 1, 2], SolverConfig::default());
        let views: Vec<Option<&[Complex32]>> = cfrs.iter().map(|c| Some(c.as_slice())).collect();
        let fix = loc.locate(&views).unwrap();
        let err = (fix.position - p).norm();
        println!(
            "{p:?}: fix {:?}, error {:.2e} m, condition {:.1}, {} iterations",
            fix.position, err, fix.condition, fix.iterations
        );
        assert!(!fix.height_from_prior);
        err
    }
}

#[test]
fn noise_free_open_field_position_is_recovered_to_1_cm_with_3_receivers() {
    // Positions whose one-bounce echoes lie at least about one tap (3.75 m of bistatic range)
    // behind the direct echo at every receiver: RELAX separates them and the fix is exact to
    // micrometres.
    let sim = open_field();
    for p in [Vector3::new(12.0, -7.0, 30.0), Vector3::new(-10.0, 30.0, 50.0)] {
        let err = open_field_error(&sim, p);
        assert!(err < 0.01, "{p:?}: 3-D error {err} m >= 1 cm");
    }
    // Measured, not a target: a low UAV far from RX0 puts the Rx-side ground bounce 0.45 tap
    // behind the echo, below the resolution of 80 MHz, and the fix is off by about a metre
    // (1.3 m at (-35, 20, 15), 2.4 cm at (60, 55, 45)).
    let unresolved = open_field_error(&sim, Vector3::new(-35.0, 20.0, 15.0));
    assert!(unresolved < 3.0, "{unresolved} m");
}

#[test]
fn two_receivers_are_degenerate_not_a_wrong_answer() {
    let sim = open_field();
    let p = Vector3::new(12.0, -7.0, 30.0);
    let state = TargetState { position: Vec3::new(p.x, p.y, p.z), velocity: Vec3::new(0.0, 0.0, 0.0) };
    let cfrs: Vec<Vec<Complex32>> = (0..2).map(|m| sim.clean_cfr(m, &state).data).collect();
    let mut loc = localizer(&sim, &[0, 1], SolverConfig::default());
    let err = loc.locate(&[Some(&cfrs[0]), Some(&cfrs[1])]).unwrap_err();
    println!("{err}");
    assert!(matches!(err, ClassicalError::Degenerate(Degenerate::Unresolved { ranges: 2, .. })), "{err}");
}

#[test]
fn coplanar_geometry_cannot_resolve_height_unless_a_prior_gives_it() {
    // Transmitter, receivers and target at z = 10 m: every range's gradient is horizontal, so
    // the ranges say nothing about z.
    let tx = Vector3::new(0.0, 0.0, 10.0);
    let rxs = [Vector3::new(50.0, 0.0, 10.0), Vector3::new(0.0, 60.0, 10.0), Vector3::new(-40.0, -30.0, 10.0)];
    let p = Vector3::new(10.0, 20.0, 10.0);
    let ranges: Vec<f64> = rxs.iter().map(|rx| bistatic(tx, *rx, p)).collect();
    let err = multilaterate(&tx, &rxs, &ranges, &SolverConfig::default()).unwrap_err();
    println!("{err}");
    let Degenerate::Unresolved { direction, .. } = err else { panic!("{err}") };
    assert!(direction[2].abs() > 0.99, "unresolved direction {direction:?} is not vertical");
    let with_prior = SolverConfig { start_height_m: 10.0, height_prior_std_m: Some(1.0), ..SolverConfig::default() };
    let fix = multilaterate(&tx, &rxs, &ranges, &with_prior).unwrap();
    assert!(fix.height_from_prior && (fix.position - p).norm() < 1e-3, "{fix:?}");
}

#[test]
fn a_single_path_at_a_fractional_tap_is_located_to_a_micrometre() {
    // H_k = a exp(-j 2 pi f_k tau), f_k = (k - K/2) spacing: the sim's convention.
    let (k, spacing, tau) = (256usize, 1e6, 37.3e-9 + 0.41 / 256e6);
    let cfr: Vec<Complex32> = (0..k)
        .map(|i| {
            let f = (i as f64 - (k / 2) as f64) * spacing;
            let z = num_complex::Complex64::from_polar(0.3, -2.0 * std::f64::consts::PI * f * tau + 0.7);
            Complex32::new(z.re as f32, z.im as f32)
        })
        .collect();
    let fe = FrontEnd::new(FrontEndConfig { taps: k, ..FrontEndConfig::default() }, 1, k).unwrap();
    let mut est = DelayEstimator::new(fe, 1, k, spacing, DelayConfig::default()).unwrap();
    let centred = FrontEndConfig { taps: k, clutter: ClutterKind::Centred, ..FrontEndConfig::default() };
    let err = DelayEstimator::new(FrontEnd::new(centred, 1, k).unwrap(), 1, k, spacing, DelayConfig::default());
    assert!(err.unwrap_err().to_string().contains("`centred` clutter filter needs the snapshots after"));
    let d = est.estimate(&cfr).unwrap();
    // Tap of tau: tau K spacing = 9.96 -> coarse peak at tap 10.
    assert_eq!(d.tap, 10);
    let err_m = (d.delay_s - tau).abs() * SPEED_OF_LIGHT;
    println!("single path: range error {err_m:.2e} m");
    assert!(err_m < 1e-6, "{err_m} m");
}

#[test]
fn no_detection_at_all_is_degenerate_not_a_panic() {
    let tx = Vector3::new(0.0, 0.0, 10.0);
    let cfg = SolverConfig { height_prior_std_m: Some(10.0), ..SolverConfig::default() };
    assert!(matches!(multilaterate(&tx, &[], &[], &cfg), Err(Degenerate::Unresolved { ranges: 0, .. })));
}
