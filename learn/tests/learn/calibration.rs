//! A posterior worth its name, on a linear-Gaussian toy whose posterior is known: features h [4]
//! standard normal, position x = B h + N(0, s^2 I) with s = 0.4 (normalized units, fixed B), so
//! p(x | h) = N(B h, s^2 I). SkySense's hypotheses (iCT, the default objective) must cover the
//! truth as a calibrated 3-D Gaussian does: 19.9% inside the 1-sigma ellipsoid of their own mean
//! and covariance, 73.9% inside 2 sigma. Raw, the hypotheses come out somewhat too narrow (most
//! at S = 1); after the post-hoc variance scale a run fits on held-out flights (here: on a
//! held-out set of the toy, mean squared Mahalanobis distance / 3) the coverage must be within 5
//! points of nominal.

use skysense_learn::rng::NoiseRng;
use skysense_learn::{BackboneKind, ConsistencyModel, CoordNormalizer, EncoderTraining};
use tch::{Device, Kind, Tensor};

use crate::util::{record, seed, toy_config};

const NOISE: f64 = 0.4;

/// `n` pairs (h [n, 4], x [n, 3]) of the toy.
fn toy(n: i64, rng: &mut NoiseRng) -> (Tensor, Tensor) {
    let b = NoiseRng::new(31).normal(&[4, 3], Device::Cpu) * 0.5;
    let h = rng.normal(&[n, 4], Device::Cpu);
    let x = h.mm(&b) + rng.normal(&[n, 3], Device::Cpu) * NOISE;
    (h, x)
}

/// Squared Mahalanobis distances [N] of `truth` [N, 3] from `mean` [N, 3] under `cov` [N, 3, 3].
fn mahalanobis2(truth: &Tensor, mean: &Tensor, cov: &Tensor) -> Tensor {
    let r = (truth - mean).unsqueeze(-1);
    r.transpose(1, 2).bmm(&cov.inverse().bmm(&r)).view([-1])
}

/// Shares of squared distances `d2` at most 1 and at most 4.
fn coverage(d2: &Tensor) -> (f64, f64) {
    let share = |k: f64| d2.le(k).to_kind(Kind::Float).mean(Kind::Float).double_value(&[]);
    (share(1.0), share(4.0))
}

#[test]
fn hypotheses_cover_the_truth_like_the_posterior_on_a_linear_gaussian_toy() {
    let mut cfg = toy_config(BackboneKind::Mlp, 4);
    cfg.train.encoder = EncoderTraining::Scratch;
    cfg.train.steps = 3000;
    cfg.seed = seed(cfg.seed);
    let mut data = NoiseRng::new(seed(41));
    // The identity normalizer keeps the posterior's std at NOISE in the model's units.
    let mut model = ConsistencyModel::new(&cfg, CoordNormalizer::IDENTITY).unwrap();
    model.fit(std::iter::repeat_with(|| toy(256, &mut data))).unwrap();
    let (h, x) = toy(1000, &mut NoiseRng::new(seed(99)));
    let (h_held, x_held) = toy(1000, &mut NoiseRng::new(seed(98)));
    for steps in [1, 2] {
        let hyp = model.sample_hypotheses(&[Some(h.shallow_clone())], 64, steps).unwrap();
        let d2 = mahalanobis2(&x, &hyp.mean, &hyp.covariance);
        let (one, two) = coverage(&d2);
        let std = hyp.covariance.diagonal(0, 1, 2).mean(Kind::Float).sqrt().double_value(&[]);
        let held = model.sample_hypotheses(&[Some(h_held.shallow_clone())], 64, steps).unwrap();
        let scale = mahalanobis2(&x_held, &held.mean, &held.covariance).mean(Kind::Float).double_value(&[]) / 3.0;
        let (one_scaled, two_scaled) = coverage(&(d2 / scale));
        println!(
            "S = {steps}: inside 1 / 2 sigma {one:.3} / {two:.3}, after x {scale:.2}: {one_scaled:.3} / {two_scaled:.3} \
             (calibrated 0.199 / 0.739); std {std:.3} (true {NOISE})"
        );
        record(
            &format!("calibration-linear-gaussian-s{steps}"),
            &[("within_1", one), ("within_2", two), ("scaled_1", one_scaled), ("scaled_2", two_scaled), ("std", std)],
        );
        // Measured over seeds 0-4 at 1 thread: scaled 0.191-0.235 / 0.712-0.776 (at most 3.7 points
        // off), raw 0.094-0.190 / 0.485-0.714, std 0.32-0.41.
        assert!(
            (one_scaled - 0.199).abs() < 0.05 && (two_scaled - 0.739).abs() < 0.05,
            "S = {steps}: scaled coverage {one_scaled} / {two_scaled}"
        );
        assert!((0.7 * NOISE..1.2 * NOISE).contains(&std), "S = {steps}: hypotheses' std {std} against {NOISE}");
    }
}
