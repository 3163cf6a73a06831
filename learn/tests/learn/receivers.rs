//! Receivers with identity: two receivers see the same places through different mappings
//! (receiver 1 sees the mirrored place -(u, v) through receiver 0's map), as the same delay
//! tap means a different ellipsoid at each real receiver. One regressor shared over receivers
//! learns both only when each receiver's features end with its code
//! ([`Frames::with_receiver_codes`]); without it, the shared model averages the two meanings.

use skysense_learn::rng::NoiseRng;
use skysense_learn::{Augmentation, Frames, Inputs, ReceiverFeatures, Trained};
use tch::{Device, Kind, Tensor};

use crate::util::{features, record, rmse, seed, spread, surface, torch_threads, trained_regressor};

/// `n` places (u, v) uniform in [-1, 1]^2 seen by two receivers (the second through the
/// mirror), optionally swapped, with or without codes; and the places' positions [n, 3] (m).
fn corpus(n: i64, data_seed: u64, identity: bool, swapped: bool) -> (Frames, Tensor) {
    let mut rng = NoiseRng::new(seed(data_seed));
    let uv = rng.uniform(&[n, 2], -1.0, 1.0, Device::Cpu);
    let positions = surface(&uv);
    let flat = |t: &Tensor| Vec::<f32>::try_from(t.to_kind(Kind::Float).flatten(0, -1)).unwrap();
    let mut views = [flat(&features(&uv, 0.0, &mut rng)), flat(&features(&(-&uv), 0.0, &mut rng))];
    if swapped {
        views.swap(0, 1);
    }
    let (mean, std) = ([0.0f32; 8], [1.0f32; 8]);
    let receivers: Vec<ReceiverFeatures> =
        views.iter().map(|raw| ReceiverFeatures { raw, mean: &mean, std: &std }).collect();
    let xyz: Vec<f64> = Vec::try_from(positions.to_kind(Kind::Double).flatten(0, -1)).unwrap();
    let at: Vec<[f64; 3]> = xyz.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let frames = Frames::new(&receivers, 8, &at, vec![0; n as usize], vec![true; n as usize]).unwrap();
    (if identity { frames.with_receiver_codes() } else { frames }, positions)
}

/// The discriminative regressor trained on 300 batches of 128 pairs pooled over both receivers.
fn trained(identity: bool) -> Trained {
    let (frames, positions) = corpus(4096, 1, identity, false);
    trained_regressor(&frames, &positions, Augmentation::default(), 300)
}

/// Receiver `m`'s estimates [n, 3] (m) of `frames`' snapshots.
fn estimates(model: &mut Trained, frames: &Frames, m: usize) -> Tensor {
    let all: Vec<usize> = (0..frames.snapshots()).collect();
    let points = model.predict(&Inputs::new(frames, &all, &[m]), 0).unwrap();
    Tensor::from_slice(&points.concat()).view([-1, 3]).to_kind(Kind::Float)
}

#[test]
fn a_shared_model_tells_receivers_apart_by_their_codes() {
    torch_threads(); // before this thread's first tensor: libtorch reads the count per thread
    let rmse_of = |identity: bool| {
        let mut model = trained(identity);
        let (test, truth) = corpus(512, 99, identity, false);
        let errors: Vec<f64> = (0..2).map(|m| rmse(&estimates(&mut model, &test, m), &truth)).collect();
        (model, errors, spread(&truth))
    };
    let (mut coded, with, s) = rmse_of(true);
    let (_, without, _) = rmse_of(false);
    println!("per-receiver RMSE with codes {with:.2?} m, without {without:.2?} m, predicting the mean {s:.2} m");
    record(
        "receiver-identity",
        &[("with_over_spread", with[0].max(with[1]) / s), ("without_over_spread", without[0].min(without[1]) / s)],
    );
    assert!(with.iter().all(|&e| e * 5.0 < s), "with codes: {with:?} m against the mean's {s} m");
    assert!(without.iter().all(|&e| e > 0.5 * s), "without codes the meanings average: {without:?} m against {s} m");
    // Swapping the two receivers' features (their codes stay with the slots) moves each
    // estimate to the other receiver's meaning.
    let (test, _) = corpus(512, 99, true, false);
    let (swapped, _) = corpus(512, 99, true, true);
    let moved = rmse(&estimates(&mut coded, &test, 0), &estimates(&mut coded, &swapped, 0));
    assert!(moved > s, "swapping the receivers moved the estimates by only {moved} m (spread {s} m)");
}
