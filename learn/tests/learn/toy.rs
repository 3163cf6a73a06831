//! A smooth toy mapping z -> x: few-step accuracy, and fusion of three noisy views, with the
//! paper's objective (Algorithm 1, sigma_max = 2): these check the sampler and the fusion, whose
//! accuracy on a one-to-one mapping the regression-like optimum of that objective shows best.

use skysense_learn::consistency::Objective;
use skysense_learn::rng::NoiseRng;
use skysense_learn::{BackboneKind, ConsistencyModel, CoordNormalizer, EncoderTraining};
use tch::{Device, Tensor};

use crate::util::{features, record, rmse, seed, spread, surface, toy_config};

fn trained(noise: f64, steps: u64) -> (ConsistencyModel, NoiseRng) {
    let mut cfg = toy_config(BackboneKind::Mlp, 8);
    cfg.train.encoder = EncoderTraining::Scratch;
    cfg.consistency.objective = Objective::Paper;
    cfg.consistency.sigma_max = 2.0;
    cfg.train.steps = steps;
    cfg.train.lr = 2e-3;
    cfg.seed = seed(cfg.seed);
    let mut rng = NoiseRng::new(seed(21));
    let all = rng.uniform(&[4096, 2], -1.0, 1.0, Device::Cpu);
    let mut model = ConsistencyModel::new(&cfg, CoordNormalizer::fit(&surface(&all)).unwrap()).unwrap();
    let mut data = NoiseRng::new(seed(22));
    let batches = std::iter::repeat_with(|| {
        let uv = data.uniform(&[256, 2], -1.0, 1.0, Device::Cpu);
        (features(&uv, noise, &mut data), surface(&uv))
    });
    model.fit(batches).unwrap();
    (model, rng)
}

#[test]
fn one_and_two_steps_reach_six_percent_of_the_spread() {
    let (mut model, mut rng) = trained(0.0, 900);
    let uv = rng.uniform(&[512, 2], -1.0, 1.0, Device::Cpu);
    let (h, x) = (features(&uv, 0.0, &mut rng), surface(&uv));
    let s = spread(&x);
    for steps in [1, 2] {
        let err = rmse(&model.predict(&[Some(h.shallow_clone())], steps).unwrap(), &x);
        println!("smooth toy, S = {steps}: RMSE {err:.2} m, spread {s:.2} m");
        record(&format!("smooth-toy-s{steps}"), &[("rmse_over_spread", err / s)]);
        // Measured over 5 seeds at 1 and 3 at 2 threads: 0.027-0.032 (S = 1), 0.029-0.044 (S = 2).
        assert!(err < 0.06 * s, "S = {steps}: RMSE {err} m >= 6% of {s} m");
    }
}

#[test]
fn fusion_of_three_noisy_views_beats_each_view() {
    let (mut model, mut rng) = trained(0.3, 400);
    let uv = rng.uniform(&[512, 2], -1.0, 1.0, Device::Cpu);
    let x = surface(&uv);
    let views: Vec<Option<Tensor>> = (0..3).map(|_| Some(features(&uv, 0.3, &mut rng))).collect();
    let fused = rmse(&model.predict(&views, 2).unwrap(), &x);
    let singles: Vec<f64> =
        views.iter().map(|v| rmse(&model.predict(std::slice::from_ref(v), 2).unwrap(), &x)).collect();
    let best = singles.iter().copied().fold(f64::INFINITY, f64::min);
    println!("stations: RMSE {singles:.2?} m, fused {fused:.2} m");
    record("smooth-toy-fusion", &[("fused_over_best_station", fused / best)]);
    // Spread over 5 seeds at 1 and 3 at 2 threads in BENCHMARKS.md; three independent views average
    // the noise, so fusion must beat the best station by a clear margin, not just by luck.
    assert!(fused < 0.9 * best, "fused {fused} m against the best station's {best} m (want 10% less)");
}
