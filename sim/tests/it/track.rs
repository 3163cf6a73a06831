//! The tracker (`skysense_sim::track`) over simulated flights of known truth.

use num_complex::Complex64;
use skysense_sim::{DirectLocalizer, DpeConfig, DpeError, Simulator, TargetState, Tracker, TrackerConfig, Vec3};

use crate::util::shipped;

/// The static-free echoes of every receiver for the UAV at `state`, thermal noise drawn with `seed`.
fn echoes(sim: &Simulator, localizer: &DirectLocalizer, state: &TargetState, seed: u64) -> Vec<Vec<Complex64>> {
    (0..sim.receivers().len())
        .map(|rx| localizer.without_static(rx, &sim.cfr(rx, state, seed * 8 + rx as u64).data))
        .collect()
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
        let smoothed: Vec<f64> = tracker
            .smoothed()
            .iter()
            .zip(&truths)
            .skip(10)
            .map(|(p, truth)| (p.as_ref().expect("every frame has data").position - *truth).length())
            .collect();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let (snapshot, causal, smoothed) = (mean(&snapshot), mean(&causal), mean(&smoothed));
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
