//! The tracker (`skysense_sim::track`) on synthetic hypotheses of known truth.

use nalgebra::Matrix3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skysense_sim::{hypothesis_weights, Hypothesis, Tracker, TrackerConfig, Vec3};

use crate::util::shipped;

fn hypothesis(position: Vec3, explained: f64) -> Hypothesis {
    Hypothesis { position, explained, covariance_m2: Some(Matrix3::identity() * 0.01) }
}

#[test]
fn the_tracker_keeps_the_true_side_where_snapshots_cannot_tell() {
    // A straight 11 m/s leg; every 50 ms the snapshot offers the truth (0.1 m of noise) and two
    // decoys elsewhere on a "ring" (random places 5-20 m away), all with the same fit, in random
    // order. The first hypothesis errs by 6.2-10.7 m on average, the tracker after 10 frames by
    // 0.09-0.42 m (seeds 0..10 measured; 5 checked here).
    let region = shipped("ilmenau-twin").flight;
    for seed in 0..5 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut tracker = Tracker::new(TrackerConfig { seed, ..TrackerConfig::default() }, region.clone());
        let (start, v, dt) = (Vec3::new(0.0, 40.0, 20.0), Vec3::new(11.0, 3.0, 0.0), 0.05);
        let (mut snapshot, mut track, mut scored) = (0.0, 0.0, 0);
        for i in 0..60 {
            let truth = start + v * (i as f64 * dt);
            let noise =
                Vec3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5) * 0.2;
            let mut hypotheses = vec![hypothesis(truth + noise, 0.9)];
            for _ in 0..2 {
                let direction =
                    Vec3::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5)
                        .normalize();
                hypotheses.push(hypothesis(truth + direction * rng.random_range(5.0..20.0), 0.9));
            }
            let first = rng.random_range(0..hypotheses.len());
            hypotheses.swap(0, first);
            let weights = hypothesis_weights(&hypotheses, 3840, 1.0);
            assert!(weights.iter().all(|w| (w - 1.0 / 3.0).abs() < 1e-12), "equal fits, equal weights");
            let estimate = tracker.update(dt, &hypotheses, &weights).expect("hypotheses given");
            assert!(estimate.position.is_finite() && estimate.position_std_m.is_finite());
            if i >= 10 {
                snapshot += (hypotheses[0].position - truth).length();
                track += (estimate.position - truth).length();
                scored += 1;
            }
        }
        let (snapshot, track) = (snapshot / scored as f64, track / scored as f64);
        assert!(snapshot > 3.0 && track < 1.0, "seed {seed}: snapshot {snapshot:.2} m, tracker {track:.2} m");
    }
}

#[test]
fn a_snapshot_without_hypotheses_only_predicts_and_the_first_needs_one() {
    let region = shipped("ilmenau-twin").flight;
    let mut tracker = Tracker::new(TrackerConfig::default(), region);
    assert!(tracker.update(0.05, &[], &[]).is_none());
    let p = Vec3::new(10.0, 50.0, 20.0);
    let first = tracker.update(0.05, &[hypothesis(p, 0.5)], &[1.0]).unwrap();
    assert!((first.position - p).length() < 0.2, "{first:?}");
    let coasted = tracker.update(0.05, &[], &[]).unwrap();
    assert!(coasted.position.is_finite() && coasted.position_std_m.length() >= first.position_std_m.length());
}
