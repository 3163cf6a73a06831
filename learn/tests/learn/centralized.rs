//! Centralized stations: three receivers each measure only their range to the UAV (features: a
//! fixed random map of the range and its square), as a bistatic delay gives one ellipsoid per
//! receiver. A distributed model estimates from each receiver alone, so each view is a sphere's
//! posterior mean and the fusion averages three of them; the centralized view
//! ([`Frames::centralized`]) intersects the spheres. Trained with receiver dropout, it still
//! localizes better than the mean when a receiver is missing (two spheres leave a circle).

use skysense_learn::rng::NoiseRng;
use skysense_learn::{Augmentation, Frames, Inputs, ReceiverFeatures, Trained};
use tch::{Device, Kind, Tensor};

use crate::util::{record, rmse, seed, spread, torch_threads, trained_regressor};

/// Receivers on the ground (m), not collinear; the UAV flies above them, so the three spheres
/// meet in one point.
const ANCHORS: [[f32; 3]; 3] = [[-30.0, 0.0, 0.0], [30.0, -10.0, 0.0], [0.0, 35.0, 0.0]];

/// `n` positions uniform in [-20, 20] x [-20, 20] x [10, 30] m, the three receivers' range
/// features of each, and the positions [n, 3] (m).
fn corpus(n: i64, data_seed: u64, centralized: bool) -> (Frames, Tensor) {
    let mut rng = NoiseRng::new(seed(data_seed));
    let unit = rng.uniform(&[n, 3], 0.0, 1.0, Device::Cpu);
    let positions = unit * Tensor::from_slice(&[40.0f32, 40.0, 20.0]) + Tensor::from_slice(&[-20.0f32, -20.0, 10.0]);
    let mix = NoiseRng::new(77).normal(&[2, 8], Device::Cpu);
    let flat = |t: &Tensor| Vec::<f32>::try_from(t.to_kind(Kind::Float).flatten(0, -1)).unwrap();
    let views: Vec<Vec<f32>> = ANCHORS
        .iter()
        .map(|a| {
            let r = (&positions - Tensor::from_slice(a)).norm_scalaropt_dim(2, [1], true) / 50.0;
            flat(&Tensor::cat(&[r.shallow_clone(), r.square()], 1).mm(&mix))
        })
        .collect();
    let (mean, std) = ([0.0f32; 8], [1.0f32; 8]);
    let receivers: Vec<ReceiverFeatures> =
        views.iter().map(|raw| ReceiverFeatures { raw, mean: &mean, std: &std }).collect();
    let xyz = flat(&positions);
    let at: Vec<[f64; 3]> = xyz.chunks_exact(3).map(|c| [c[0] as f64, c[1] as f64, c[2] as f64]).collect();
    let frames = Frames::new(&receivers, 8, &at, vec![0; n as usize], vec![true; n as usize]).unwrap();
    (if centralized { frames.centralized() } else { frames.with_receiver_codes() }, positions)
}

/// Estimates [n, 3] (m) of every snapshot of `frames` with the receivers `taking_part`.
fn estimates(model: &mut Trained, frames: &Frames, taking_part: &[usize]) -> Tensor {
    let all: Vec<usize> = (0..frames.snapshots()).collect();
    let points = model.predict(&Inputs::new(frames, &all, taking_part), 0).unwrap();
    Tensor::from_slice(&points.concat()).view([-1, 3]).to_kind(Kind::Float)
}

#[test]
fn a_centralized_model_intersects_the_receivers_and_survives_a_missing_one() {
    torch_threads(); // before this thread's first tensor: libtorch reads the count per thread
    let dropout = Augmentation { feature_noise: 0.0, receiver_dropout: 0.25 };
    let (train, positions) = corpus(4096, 1, true);
    let mut central = trained_regressor(&train, &positions, dropout, 600);
    let (train, positions) = corpus(4096, 1, false);
    let mut distributed = trained_regressor(&train, &positions, Augmentation::default(), 600);
    let (test, truth) = corpus(512, 99, true);
    let (test_distributed, _) = corpus(512, 99, false);
    let s = spread(&truth);
    let all = rmse(&estimates(&mut central, &test, &[0, 1, 2]), &truth);
    let fused = rmse(&estimates(&mut distributed, &test_distributed, &[0, 1, 2]), &truth);
    let missing: Vec<f64> = (0..3)
        .map(|gone| {
            let rest: Vec<usize> = (0..3).filter(|&m| m != gone).collect();
            rmse(&estimates(&mut central, &test, &rest), &truth)
        })
        .collect();
    println!(
        "centralized {all:.2} m, distributed fused {fused:.2} m, one receiver missing {missing:.2?} m, \
         predicting the mean {s:.2} m"
    );
    record(
        "centralized-stations",
        &[
            ("central_over_distributed", all / fused),
            ("worst_missing_over_spread", missing.iter().copied().fold(0.0, f64::max) / s),
        ],
    );
    assert!(all < 0.3 * fused, "centralized {all} m against the distributed fusion's {fused} m");
    assert!(missing.iter().all(|&e| e < 0.8 * s), "a receiver missing: {missing:?} m against the mean's {s} m");
}
