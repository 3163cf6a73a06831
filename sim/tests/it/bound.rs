//! The multistatic Cramer-Rao bound (`skysense_sim::bound`): a hand-computed case, its scaling
//! with SNR and receivers, singular geometries, bad input, the ilmenau-twin geometry, and a
//! Monte Carlo least-squares multilateration that reaches it at high SNR.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use skysense_sim::bound::{
    delay_gradient, delay_variance_s2, echo_snr, mean_square_bandwidth_hz2, radio_mean_square_bandwidth_hz2,
};
use skysense_sim::math::SPEED_OF_LIGHT;
use skysense_sim::{
    position_crb, simulator_crb, subcarrier_frequencies, Axes, BoundError, BoundReceiver, CrbOutcome, Simulator,
    TargetState, Vec3,
};

use crate::util::shipped;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

fn rx(x: f64, y: f64, z: f64, snr: f64) -> BoundReceiver {
    BoundReceiver { position: Vec3::new(x, y, z), snr }
}

/// RMSE bound, +inf where unbounded (only for comparisons in tests).
fn rmse_or_inf(o: &CrbOutcome) -> f64 {
    o.rmse_m().unwrap_or(f64::INFINITY)
}

/// Two receivers and the Tx in the plane z = 20 around the target at (0, 0, 20):
/// Tx (-10, -10), RX1 (10, -10), RX2 (-10, 10). Unit vectors towards the target:
/// u_tx = (1, 1, 0)/sqrt2, u_1 = (-1, 1, 0)/sqrt2, u_2 = (1, -1, 0)/sqrt2, so
/// grad tau_1 = (0, sqrt2, 0)/c and grad tau_2 = (sqrt2, 0, 0)/c: J is diagonal,
/// J_xx = 2 / (c^2 var2), J_yy = 2 / (c^2 var1), J_zz = 0.
/// beta^2 = 1e14 Hz^2, SNR_1 = 1000, SNR_2 = 4000:
/// var1 = 1 / (8 pi^2 1e14 1e3) = 1.266515e-19 s^2, var2 = var1 / 4;
/// sigma_x = c sqrt(var2 / 2) = 0.0377208 m, sigma_y = c sqrt(var1 / 2) = 0.0754416 m,
/// RMSE = sqrt(sigma_x^2 + sigma_y^2) = 0.0843463 m;
/// range std = c sqrt(2 / (1/var1 + 1/var2)) = 0.0674770 m, GDOP = 1.25 exactly.
#[test]
fn hand_computed_two_receivers() {
    let target = Vec3::new(0.0, 0.0, 20.0);
    let tx = Vec3::new(-10.0, -10.0, 20.0);
    let receivers = [rx(10.0, -10.0, 20.0, 1000.0), rx(-10.0, 10.0, 20.0, 4000.0)];
    let beta2 = 1e14;

    // The pieces.
    let g1 = delay_gradient(target, tx, receivers[0].position).unwrap();
    assert!(g1.x.abs() < 1e-20 && g1.z.abs() < 1e-20);
    assert!(rel(g1.y, 2f64.sqrt() / SPEED_OF_LIGHT) < 1e-12);
    assert!(rel(delay_variance_s2(beta2, 1000.0), 1.266_515e-19) < 1e-5);

    // Horizontal bound with z known: the hand numbers.
    let out = position_crb(target, tx, &receivers, beta2, Axes::KnownAltitude).unwrap();
    let b = out.bounded().expect("bounded in the plane");
    assert!(rel(b.axis_std_m[0], 0.037_720_8) < 1e-5, "{:?}", b.axis_std_m);
    assert!(rel(b.axis_std_m[1], 0.075_441_6) < 1e-5, "{:?}", b.axis_std_m);
    assert_eq!(b.axis_std_m[2], 0.0);
    assert!(rel(b.rmse_m, 0.084_346_3) < 1e-5, "{}", b.rmse_m);
    assert!(rel(b.horizontal_m, b.rmse_m) < 1e-12);
    assert!(rel(b.range_std_m, 0.067_477_0) < 1e-5, "{}", b.range_std_m);
    assert!(rel(b.gdop, 1.25) < 1e-9, "{}", b.gdop);
    assert!(b.covariance_m2[(0, 1)].abs() < 1e-12);

    // The same with an independent f64 formula.
    let c = SPEED_OF_LIGHT;
    let v1 = 1.0 / (8.0 * std::f64::consts::PI.powi(2) * beta2 * 1000.0);
    let v2 = v1 / 4.0;
    assert!(rel(b.rmse_m, c * ((v1 + v2) / 2.0).sqrt()) < 1e-9);

    // In 3D the height is unobservable (every gradient is horizontal): unbounded along z.
    let out3 = position_crb(target, tx, &receivers, beta2, Axes::Full3d).unwrap();
    match out3 {
        CrbOutcome::Unbounded(u) => {
            assert!(u.weakest_direction[2].abs() > 0.999, "{:?}", u.weakest_direction);
            assert_eq!(u.informative_receivers, 2);
            assert!(u.reciprocal_condition.is_finite());
        }
        CrbOutcome::Bounded(b) => panic!("expected unbounded, got {b:?}"),
    }
}

#[test]
fn mean_square_bandwidth_of_the_subcarrier_grid() {
    // Uniform grid of K subcarriers: beta^2 = (K^2 - 1) / 12 * spacing^2, whatever the offset.
    let (spacing, k) = (62.5e3, 1280usize);
    let beta2 = mean_square_bandwidth_hz2(&subcarrier_frequencies(spacing, k)).unwrap();
    let expected = ((k * k) as f64 - 1.0) / 12.0 * spacing * spacing;
    assert!(rel(beta2, expected) < 1e-12, "{beta2} vs {expected}");
    let shifted: Vec<f64> = subcarrier_frequencies(spacing, k).iter().map(|f| f + 1e6).collect();
    assert!(rel(mean_square_bandwidth_hz2(&shifted).unwrap(), expected) < 1e-9);
    // Hand case: offsets {-1, +1} Hz -> 1 Hz^2; {0, 2} -> mean 1, mean square 2, beta^2 = 1.
    assert!(rel(mean_square_bandwidth_hz2(&[-1.0, 1.0]).unwrap(), 1.0) < 1e-15);
    assert!(rel(mean_square_bandwidth_hz2(&[0.0, 2.0]).unwrap(), 1.0) < 1e-15);
    // One subcarrier, none, NaN: errors.
    assert!(matches!(mean_square_bandwidth_hz2(&[5.0]), Err(BoundError::NoBandwidth(_))));
    assert!(matches!(mean_square_bandwidth_hz2(&[]), Err(BoundError::NoBandwidth(_))));
    assert!(matches!(mean_square_bandwidth_hz2(&[0.0, f64::NAN]), Err(BoundError::NonFinite { .. })));
}

#[test]
fn bound_scales_as_one_over_sqrt_snr() {
    let sim = Simulator::new(&shipped("open-field"));
    for p in [Vec3::new(10.0, 20.0, 30.0), Vec3::new(-50.0, 40.0, 15.0), Vec3::new(70.0, -60.0, 45.0)] {
        let lo = simulator_crb(&sim, p, &[0, 1, 2], &[1e3, 2e3, 5e2], Axes::Full3d).unwrap();
        let hi = simulator_crb(&sim, p, &[0, 1, 2], &[4e3, 8e3, 2e3], Axes::Full3d).unwrap();
        let (lo, hi) = (lo.bounded().unwrap(), hi.bounded().unwrap());
        assert!(rel(hi.rmse_m, lo.rmse_m / 2.0) < 1e-9, "{} vs {}", hi.rmse_m, lo.rmse_m);
        for a in 0..3 {
            assert!(rel(hi.axis_std_m[a], lo.axis_std_m[a] / 2.0) < 1e-9);
        }
        assert!(rel(hi.range_std_m, lo.range_std_m / 2.0) < 1e-9);
        assert!(rel(hi.gdop, lo.gdop) < 1e-9, "GDOP is geometry, not SNR");
    }
}

#[test]
fn adding_a_receiver_never_raises_the_bound() {
    let tx = Vec3::new(0.0, 0.0, 10.0);
    let pool = [
        rx(50.0, 0.0, 5.0, 1e3),
        rx(0.0, 60.0, 8.0, 3e2),
        rx(-40.0, -30.0, 6.0, 2e3),
        rx(30.0, 30.0, 25.0, 5e1),
        rx(-70.0, 20.0, 2.0, 1e4),
        rx(10.0, -80.0, 12.0, 0.0), // no information: changes nothing
    ];
    let beta2 = radio_mean_square_bandwidth_hz2(Simulator::new(&shipped("open-field")).radio()).unwrap();
    for target in [Vec3::new(10.0, 20.0, 30.0), Vec3::new(-60.0, 80.0, 50.0), Vec3::new(0.0, 0.0, 40.0)] {
        for axes in [Axes::Full3d, Axes::KnownAltitude] {
            let mut previous = f64::INFINITY;
            for m in 0..=pool.len() {
                let out = position_crb(target, tx, &pool[..m], beta2, axes).unwrap();
                let now = rmse_or_inf(&out);
                assert!(now <= previous * (1.0 + 1e-9), "{m} receivers: {now} > {previous}");
                if axes == Axes::Full3d && m < 3 {
                    assert!(out.is_unbounded(), "{m} receivers cannot bound 3D");
                }
                if m >= 3 {
                    assert!(!out.is_unbounded(), "{m} spread receivers bound the position");
                }
                previous = now;
            }
        }
    }
}

#[test]
fn collinear_receivers_with_the_target_on_their_axis_are_unbounded() {
    let tx = Vec3::new(5.0, 7.0, 3.0);
    let line = [rx(0.0, 0.0, 0.0, 1e3), rx(10.0, 0.0, 0.0, 1e3), rx(20.0, 0.0, 0.0, 1e3), rx(40.0, 0.0, 0.0, 1e3)];
    for target in [Vec3::new(80.0, 0.0, 0.0), Vec3::new(-30.0, 0.0, 0.0), Vec3::new(15.0, 0.0, 0.0)] {
        let out = position_crb(target, tx, &line, 1e14, Axes::Full3d).unwrap();
        assert!(out.is_unbounded(), "{target:?}: {out:?}");
    }
    // Off the axis the same receivers (with the Tx off the line) do bound it.
    let out = position_crb(Vec3::new(30.0, 40.0, 20.0), tx, &line, 1e14, Axes::Full3d).unwrap();
    assert!(!out.is_unbounded(), "{out:?}");
    // No receivers, or only silent ones: unbounded, not NaN.
    assert!(position_crb(Vec3::new(1.0, 2.0, 3.0), tx, &[], 1e14, Axes::Full3d).unwrap().is_unbounded());
    let silent = [rx(1.0, 0.0, 0.0, 0.0), rx(0.0, 1.0, 0.0, 0.0), rx(0.0, 0.0, 1.0, 0.0)];
    let out = position_crb(Vec3::new(9.0, 9.0, 9.0), tx, &silent, 1e14, Axes::Full3d).unwrap();
    match out {
        CrbOutcome::Unbounded(u) => {
            assert_eq!(u.informative_receivers, 0);
            assert_eq!(u.reciprocal_condition, 0.0);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn bad_input_is_an_error_value() {
    let tx = Vec3::new(0.0, 0.0, 10.0);
    let good = [rx(50.0, 0.0, 5.0, 1e3), rx(0.0, 60.0, 8.0, 1e3), rx(-40.0, -30.0, 6.0, 1e3)];
    let p = Vec3::new(10.0, 20.0, 30.0);
    let nan = Vec3::new(f64::NAN, 0.0, 0.0);
    let e = |r: Result<CrbOutcome, BoundError>| r.expect_err("must be an error");
    assert!(matches!(e(position_crb(nan, tx, &good, 1e14, Axes::Full3d)), BoundError::NonFinite { .. }));
    assert!(matches!(e(position_crb(p, nan, &good, 1e14, Axes::Full3d)), BoundError::NonFinite { .. }));
    let mut bad = good;
    bad[1].position = Vec3::new(0.0, f64::INFINITY, 0.0);
    assert!(matches!(e(position_crb(p, tx, &bad, 1e14, Axes::Full3d)), BoundError::NonFinite { .. }));
    let mut bad = good;
    bad[2].snr = f64::NAN;
    assert!(matches!(e(position_crb(p, tx, &bad, 1e14, Axes::Full3d)), BoundError::NonFinite { .. }));
    bad[2].snr = -1.0;
    assert!(matches!(e(position_crb(p, tx, &bad, 1e14, Axes::Full3d)), BoundError::NegativeSnr { receiver: 2, .. }));
    assert!(matches!(e(position_crb(p, tx, &good, 0.0, Axes::Full3d)), BoundError::NoBandwidth(_)));
    assert!(matches!(e(position_crb(p, tx, &good, f64::NAN, Axes::Full3d)), BoundError::NonFinite { .. }));
    assert!(matches!(
        e(position_crb(good[1].position, tx, &good, 1e14, Axes::Full3d)),
        BoundError::TargetOnStation { station } if station == "receiver 1"
    ));
    assert!(matches!(e(position_crb(tx, tx, &good, 1e14, Axes::Full3d)), BoundError::TargetOnStation { .. }));

    let sim = Simulator::new(&shipped("open-field"));
    assert!(matches!(e(simulator_crb(&sim, p, &[0, 7], &[1.0, 1.0], Axes::Full3d)), BoundError::NoSuchReceiver { .. }));
    assert!(matches!(e(simulator_crb(&sim, p, &[0, 1], &[1.0], Axes::Full3d)), BoundError::NoSuchReceiver { .. }));
    let state = TargetState { position: p, velocity: Vec3::ZERO };
    assert!(matches!(echo_snr(&sim, 0, &state, 0), Err(BoundError::NoSnapshots)));
    assert!(matches!(echo_snr(&sim, 9, &state, 1), Err(BoundError::NoSuchReceiver { .. })));
    let nan_state = TargetState { position: nan, velocity: Vec3::ZERO };
    assert!(matches!(echo_snr(&sim, 0, &nan_state, 1), Err(BoundError::NonFinite { .. })));
}

#[test]
fn echo_snr_from_the_simulator() {
    let sim = Simulator::new(&shipped("open-field"));
    let state = TargetState { position: Vec3::new(10.0, 20.0, 30.0), velocity: Vec3::ZERO };
    let one = echo_snr(&sim, 0, &state, 1).unwrap();
    let many = echo_snr(&sim, 0, &state, 100).unwrap();
    assert!(one > 0.0 && one.is_finite(), "{one}");
    assert!(rel(many, 100.0 * one) < 1e-12);
    let snr: Vec<f64> = (0..3).map(|m| echo_snr(&sim, m, &state, 1).unwrap()).collect();
    let out = simulator_crb(&sim, state.position, &[0, 1, 2], &snr, Axes::Full3d).unwrap();
    let b = out.bounded().expect("open-field bounds a point in its flight region");
    assert!(b.rmse_m.is_finite() && b.rmse_m > 0.0);
}

/// ilmenau-twin's receivers VGH0..2 lie nearly on one horizontal 54 m line at 15 m, the Tx close
/// to that line: the position is poorly observable along the circle around that line's axis,
/// which at a point of the flight region (north-east of the line, above it) is nearly vertical.
/// Property: at the centre of the flight region at 30 m (and at two other points), the vertical
/// standard deviation is much larger than the horizontal term (at least 3x; about 4x at the
/// centre, where the weak direction is tilted from vertical), with equal SNRs and with the
/// simulator's echo SNRs alike.
#[test]
fn ilmenau_twin_vertical_term_dominates() {
    let sim = Simulator::new(&shipped("ilmenau-twin"));
    let region = sim.flight_region();
    let centre = (region.min + region.max) / 2.0;
    for p in [Vec3::new(centre.x, centre.y, 30.0), Vec3::new(centre.x, centre.y, 15.0), Vec3::new(10.0, 80.0, 30.0)] {
        let state = TargetState { position: p, velocity: Vec3::ZERO };
        let echo: Vec<f64> = (0..3).map(|m| echo_snr(&sim, m, &state, 1).unwrap()).collect();
        for snr in [vec![1e3; 3], echo.clone()] {
            let out = simulator_crb(&sim, p, &[0, 1, 2], &snr, Axes::Full3d).unwrap();
            let b = out.bounded().unwrap_or_else(|| panic!("{p:?} {snr:?}: {out:?}"));
            assert!(b.axis_std_m[2] > 3.0 * b.horizontal_m, "{p:?} {snr:?}: {b:?}");
            // Knowing the altitude removes the bad direction.
            let h = simulator_crb(&sim, p, &[0, 1, 2], &snr, Axes::KnownAltitude).unwrap();
            assert!(h.rmse_m().unwrap() < b.axis_std_m[2]);
        }
    }
}

/// At high SNR, least-squares multilateration (Gauss-Newton on the bistatic range sums) of delays
/// perturbed by Gaussian noise of the bound's variance has an empirical RMSE within 20% of the
/// bound (the ML estimator is efficient there). open-field geometry.
#[test]
fn least_squares_multilateration_reaches_the_bound() {
    let sim = Simulator::new(&shipped("open-field"));
    let tx = sim.transmitter().position;
    let rxs: Vec<Vec3> = sim.receivers().iter().map(|s| s.position).collect();
    let snr = [1e4, 3e4, 2e4];
    let beta2 = radio_mean_square_bandwidth_hz2(sim.radio()).unwrap();
    let truth = Vec3::new(10.0, 20.0, 30.0);
    let bound = simulator_crb(&sim, truth, &[0, 1, 2], &snr, Axes::Full3d).unwrap().rmse_m().unwrap();
    let sigma: Vec<f64> = snr.iter().map(|&s| SPEED_OF_LIGHT * delay_variance_s2(beta2, s).sqrt()).collect();
    let range = |p: Vec3, r: Vec3| (p - tx).length() + (p - r).length();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let normal = Normal::new(0.0, 1.0).unwrap();
    let trials = 4000;
    let mut sq = 0.0;
    for _ in 0..trials {
        let meas: Vec<f64> = (0..3).map(|m| range(truth, rxs[m]) + sigma[m] * normal.sample(&mut rng)).collect();
        let mut p = truth + Vec3::new(0.3, -0.2, 0.4);
        for _ in 0..20 {
            // Weighted normal equations (G^T W G) dp = G^T W r.
            let mut a = nalgebra::Matrix3::<f64>::zeros();
            let mut b = nalgebra::Vector3::<f64>::zeros();
            for m in 0..3 {
                let g = (p - tx).normalize() + (p - rxs[m]).normalize();
                let g = nalgebra::Vector3::new(g.x, g.y, g.z);
                let w = 1.0 / (sigma[m] * sigma[m]);
                a += g * g.transpose() * w;
                b += g * (meas[m] - range(p, rxs[m])) * w;
            }
            let dp = a.lu().solve(&b).expect("invertible near the truth");
            p += Vec3::new(dp[0], dp[1], dp[2]);
        }
        sq += (p - truth).length_squared();
    }
    let empirical = (sq / trials as f64).sqrt();
    assert!(rel(empirical, bound) < 0.2, "empirical {empirical} m vs bound {bound} m");
}
