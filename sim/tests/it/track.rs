//! The tracker (`skysense_sim::track`) over simulated flights of known truth.

use nalgebra::Matrix3;
use num_complex::Complex64;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use skysense_sim::{
    DirectLocalizer, DpeConfig, DpeError, PositionPrior, Simulator, TargetState, Tracker, TrackerConfig, Vec3,
};

use skysense_sim::clutter::{draw_movers, ClutterConfig, Mover};

use crate::util::shipped;

/// The static-free echoes of every receiver for the UAV at `state`, thermal noise drawn with `seed`.
fn echoes(sim: &Simulator, localizer: &DirectLocalizer, state: &TargetState, seed: u64) -> Vec<Vec<Complex64>> {
    (0..sim.receivers().len())
        .map(|rx| localizer.without_static(rx, &sim.cfr(rx, state, seed * 8 + rx as u64).data))
        .collect()
}

/// The mean distance (m) of `tracker`'s smoothed estimates from `truths` (one per frame taken)
/// after the first 10 frames; every one of those frames must have an estimate.
fn smoothed_mean_error(tracker: &Tracker, truths: &[Vec3]) -> f64 {
    let errors: Vec<f64> = tracker
        .smoothed()
        .iter()
        .zip(truths)
        .skip(10)
        .map(|(p, x)| (p.as_ref().expect("a track").position - *x).length())
        .collect();
    errors.iter().sum::<f64>() / errors.len() as f64
}

#[test]
fn the_tracker_follows_a_straight_flight_better_than_snapshot_fixes() {
    // An 11 m/s leg at 30 m through ilmenau-twin, a frame every 10 ms with the scene's thermal
    // noise. Frames 10..40: the snapshot fix's best hypothesis errs by several metres (it picks
    // another place on the ring now and then), the tracker stays within decimetres.
    let sim = Simulator::new(&shipped("ilmenau-twin"));
    let localizer = DirectLocalizer::new(&sim, DpeConfig::default());
    let (start, v, dt) = (Vec3::new(5.0, 50.0, 30.0), Vec3::new(8.0, 7.5, 0.0), 0.01);
    for noise in [1_u64, 2] {
        let mut tracker = Tracker::new(&localizer, TrackerConfig::default());
        let (mut snapshot, mut causal, mut truths) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..40 {
            let state = TargetState { position: start + v * (i as f64 * dt), velocity: v };
            let frame = echoes(&sim, &localizer, &state, 1000 * noise + i as u64);
            let point = tracker.update(dt, &frame).expect("a fix");
            assert!(point.position.is_finite() && point.velocity.is_finite() && point.explained.is_finite());
            if i >= 10 {
                let best = localizer.locate(&frame).expect("hypotheses")[0].position;
                snapshot.push((best - state.position).length());
                causal.push((point.position - state.position).length());
            }
            truths.push(state.position);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let (snapshot, causal, smoothed) = (mean(&snapshot), mean(&causal), smoothed_mean_error(&tracker, &truths));
        eprintln!("noise {noise}: snapshot {snapshot:.2} m, tracker {causal:.2} m, smoother {smoothed:.2} m");
        assert!(causal < snapshot && smoothed < snapshot, "noise {noise}: {snapshot} {causal} {smoothed}");
    }
}

#[test]
fn silent_frames_and_receivers_give_no_fix_or_finite_fixes() {
    // A hovering UAV whose echo the slow-time clutter filter removed sends all-zero CFRs: an
    // explicit NoFix, the tracks coast (the smoother gives their predictions) and before any
    // track there is no estimate at all. With one
    // receiver silent the others still place the UAV.
    let sim = Simulator::new(&shipped("ilmenau-twin"));
    let localizer = DirectLocalizer::new(&sim, DpeConfig::default());
    let state = TargetState { position: Vec3::new(30.0, 60.0, 30.0), velocity: Vec3::ZERO };
    let silent: Vec<Vec<Complex64>> =
        (0..sim.receivers().len()).map(|rx| vec![Complex64::new(0.0, 0.0); localizer.entries(rx)]).collect();
    assert!(matches!(localizer.locate(&silent), Err(DpeError::NoFix(_))));
    let mut tracker = Tracker::new(&localizer, TrackerConfig::default());
    assert!(matches!(tracker.update(0.01, &silent), Err(DpeError::NoFix(_))), "no track yet");
    let mut one_missing = echoes(&sim, &localizer, &state, 5);
    one_missing[1].iter_mut().for_each(|v| *v = Complex64::new(0.0, 0.0));
    let hypotheses = localizer.locate(&one_missing).expect("two receivers still see the UAV");
    assert!(!hypotheses.is_empty() && hypotheses.iter().all(|h| h.position.is_finite() && h.explained.is_finite()));
    let point = tracker.update(0.01, &one_missing).expect("a fix");
    assert!(point.position.is_finite());
    assert!(matches!(tracker.update(0.01, &silent), Err(DpeError::NoFix(_))), "a silent frame");
    assert!(tracker.update(0.01, &one_missing).is_ok());
    let smoothed = tracker.smoothed();
    assert_eq!(smoothed.len(), 4);
    assert!(smoothed[0].is_none() && smoothed[1..].iter().all(Option::is_some));
    assert!(smoothed.iter().flatten().all(|p| p.position.is_finite()));
}

#[test]
fn a_prior_brings_the_tracker_to_the_place_the_fits_alone_miss() {
    // Legs of 30 frames at 10 ms through ilmenau-twin, low enough that the echo holds 2-20 % of
    // the energy against the scene's thermal noise: the tracker alone often settles 5-50 m off,
    // on another place of the ring or another fringe. A prior 2.3 m off the truth with a 4 m
    // spread per axis (a learned posterior's size) brings it to within a few metres: the fit
    // started at the prior's mean lands on a fringe near it. Where the tracker alone was right
    // the prior may pull it to such a fringe, never further than the prior's own offset. Over
    // noise seeds 7000..17000 in steps of 2000 (6 seeds x 3 legs) the prior's sum of errors was
    // 0.06-0.51 of the tracker's alone (0.06-0.33 with the alpha-beta tracks before the Kalman
    // ones), and its worst leg 6.5 m; the seeds of 0.13 and of 0.51 run here.
    let sim = Simulator::new(&shipped("ilmenau-twin"));
    let localizer = DirectLocalizer::new(&sim, DpeConfig::default());
    let (v, dt) = (Vec3::new(6.0, -4.0, 1.0), 0.01);
    let offset = Vec3::new(1.5, -1.0, 1.5);
    let starts = [Vec3::new(40.0, 70.0, 25.0), Vec3::new(10.0, 30.0, 10.0), Vec3::new(0.0, 60.0, 20.0)];
    for noise in [7000_u64, 17000] {
        let (mut plain_sum, mut guided_sum) = (0.0, 0.0);
        for (leg, start) in starts.into_iter().enumerate() {
            let mut plain = Tracker::new(&localizer, TrackerConfig::default());
            let mut guided = Tracker::new(&localizer, TrackerConfig::default());
            let mut truths = Vec::new();
            for i in 0..30 {
                let state = TargetState { position: start + v * (i as f64 * dt), velocity: v };
                let frame = echoes(&sim, &localizer, &state, noise + 100 * leg as u64 + i as u64);
                let prior = PositionPrior::new(state.position + offset, Matrix3::identity() * 16.0).expect("SPD");
                plain.update(dt, &frame).expect("a fix");
                guided.update_with(dt, &frame, Some(&prior)).expect("a fix");
                truths.push(state.position);
            }
            let mean_error = |t: &Tracker| smoothed_mean_error(t, &truths);
            let (plain, guided) = (mean_error(&plain), mean_error(&guided));
            eprintln!("noise {noise}, leg {leg}: tracker alone {plain:.2} m, with the prior {guided:.2} m");
            assert!(guided <= plain.max(offset.length()) + 0.5, "noise {noise}, leg {leg}: {plain} {guided}");
            plain_sum += plain;
            guided_sum += guided;
        }
        assert!(guided_sum < 0.7 * plain_sum, "noise {noise}: {plain_sum} {guided_sum}");
    }
}

#[test]
fn a_prior_needs_a_positive_definite_covariance() {
    let mean = Vec3::new(1.0, 2.0, 3.0);
    assert!(PositionPrior::new(mean, Matrix3::zeros()).is_none());
    assert!(PositionPrior::new(mean, Matrix3::from_diagonal_element(f64::NAN)).is_none());
    assert!(PositionPrior::new(Vec3::new(f64::NAN, 0.0, 0.0), Matrix3::identity()).is_none());
    let prior = PositionPrior::new(mean, Matrix3::from_diagonal(&nalgebra::Vector3::new(4.0, 1.0, 9.0))).expect("SPD");
    // (2, 1, 3) m off along the axes of standard deviations (2, 1, 3) m: one sigma each.
    assert!((prior.distance_squared(Vec3::new(3.0, 3.0, 6.0)) - 3.0).abs() < 1e-12);
    assert_eq!(prior.mean(), mean);
}

/// [`echoes`] with `movers` at `t_s` (s) in the scene: their paths (point scatterers seen
/// directly) synthesized with the UAV's and the same noise drawn, as the corpora's moving clutter.
fn echoes_with_movers(
    sim: &Simulator,
    localizer: &DirectLocalizer,
    state: &TargetState,
    seed: u64,
    movers: &[Mover],
    t_s: f64,
) -> Vec<Vec<Complex64>> {
    (0..sim.receivers().len())
        .map(|rx| {
            let mut paths = sim.target_paths(rx, state);
            paths.extend(movers.iter().flat_map(|m| sim.scatterer_paths(rx, &m.state_at(t_s), m.scatterer(), 0)));
            let mut cfr = sim.cfr_with_target_paths(rx, &paths);
            sim.add_noise(&mut cfr, &mut ChaCha8Rng::seed_from_u64(seed * 8 + rx as u64));
            localizer.without_static(rx, &cfr.data)
        })
        .collect()
}

#[test]
fn a_gain_limit_keeps_a_track_started_at_a_label_off_a_cars_echo() {
    // The leg of the first test, its first frame labelled (a 0.1 m prior at the truth, as an
    // anchored run starts), and a 10 m^2 car of the corpora's moving clutter in view of the
    // receivers: its echo carries 5-23 times the UAV's energy. Where a fit onto the car's
    // echo outscores the UAV's (car 17), the track goes 48 m off without a limit and stays
    // within 6-9 m with `gain_limit` = 2; where the car's echo overlaps the UAV's in delay
    // (cars 10 and 31) the limit can cost up to 10 m instead. Over the six visible cars of
    // draws 0..40 and noise seeds 3000, 9000, 15000 the summed error with the limit was
    // 0.51, 0.59 and 0.37 of that without; two of those seeds run here.
    let scene = shipped("ilmenau-twin");
    let sim = Simulator::new(&scene);
    let localizer = DirectLocalizer::new(&sim, DpeConfig::default());
    let (start, v, dt) = (Vec3::new(5.0, 50.0, 30.0), Vec3::new(8.0, 7.5, 0.0), 0.01);
    let car = ClutterConfig { cars: 1, ..ClutterConfig::default() };
    for noise in [3000_u64, 15000] {
        let mut sums = [0.0; 2];
        for draw in [7_u64, 10, 17, 20, 28, 31] {
            let movers = draw_movers(&car, &scene, 1.0, draw);
            for (sum, gain_limit) in sums.iter_mut().zip([0.0, 2.0]) {
                let mut tracker = Tracker::new(&localizer, TrackerConfig { gain_limit, ..TrackerConfig::default() });
                let mut truths = Vec::new();
                for i in 0..40 {
                    let t = i as f64 * dt;
                    let state = TargetState { position: start + v * t, velocity: v };
                    let frame = echoes_with_movers(&sim, &localizer, &state, noise + i as u64, &movers, t);
                    let label = PositionPrior::new(state.position, Matrix3::identity() * 0.01).expect("SPD");
                    tracker.update_with(dt, &frame, (i == 0).then_some(&label)).expect("a fix");
                    truths.push(state.position);
                }
                *sum += smoothed_mean_error(&tracker, &truths);
            }
        }
        eprintln!("noise {noise}: summed error {:.2} m without a gain limit, {:.2} m with", sums[0], sums[1]);
        assert!(sums[1] < 0.75 * sums[0], "noise {noise}: {sums:?}");
    }
}
