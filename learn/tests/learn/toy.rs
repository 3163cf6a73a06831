//! A smooth toy mapping z -> x: few-step accuracy, and fusion of three noisy views.

use skysense_learn::rng::NoiseRng;
use skysense_learn::{BackboneKind, ConsistencyModel, CoordNormalizer, EncoderTraining};
use tch::{Device, Kind, Tensor};

use crate::util::toy_config;

/// Positions (m) of a smooth 2-parameter surface: u, v in [-1, 1] ->
/// (40 u, 30 sin(2 v), 10 + 5 u v).
fn surface(uv: &Tensor) -> Tensor {
    let (u, v) = (uv.select(1, 0), uv.select(1, 1));
    Tensor::stack(&[&u * 40.0, (&v * 2.0).sin() * 30.0, &u * &v * 5.0 + 10.0], 1)
}

/// Features of a view of (u, v): a fixed random linear map of (u, v, u^2, v^2) plus
/// i.i.d. N(0, noise^2) per feature.
fn features(uv: &Tensor, noise: f64, rng: &mut NoiseRng) -> Tensor {
    let basis = Tensor::cat(&[uv.shallow_clone(), uv.square()], 1);
    let mix = NoiseRng::new(77).normal(&[4, 8], Device::Cpu);
    basis.mm(&mix) + rng.normal(&[uv.size()[0], 8], Device::Cpu) * noise
}

fn spread(x: &Tensor) -> f64 {
    // RMS distance of the positions from their mean, m.
    let c = x - x.mean_dim(0, true, Kind::Float);
    c.square().sum_dim_intlist(1, false, None).mean(Kind::Float).sqrt().double_value(&[])
}

fn rmse(a: &Tensor, b: &Tensor) -> f64 {
    (a - b).square().sum_dim_intlist(1, false, None).mean(Kind::Float).sqrt().double_value(&[])
}

fn trained(noise: f64, steps: u64) -> (ConsistencyModel, NoiseRng) {
    let mut cfg = toy_config(BackboneKind::Mlp, 8);
    cfg.train.encoder = EncoderTraining::Scratch;
    cfg.train.steps = steps;
    cfg.train.lr = 2e-3;
    let mut rng = NoiseRng::new(21);
    let all = rng.uniform(&[4096, 2], -1.0, 1.0, Device::Cpu);
    let mut model = ConsistencyModel::new(&cfg, CoordNormalizer::fit(&surface(&all)).unwrap()).unwrap();
    let mut data = NoiseRng::new(22);
    let batches = std::iter::repeat_with(|| {
        let uv = data.uniform(&[256, 2], -1.0, 1.0, Device::Cpu);
        (features(&uv, noise, &mut data), surface(&uv))
    });
    model.fit(batches).unwrap();
    (model, rng)
}

#[test]
fn one_and_two_steps_reach_five_percent_of_the_spread() {
    let (mut model, mut rng) = trained(0.0, 900);
    let uv = rng.uniform(&[512, 2], -1.0, 1.0, Device::Cpu);
    let (h, x) = (features(&uv, 0.0, &mut rng), surface(&uv));
    let s = spread(&x);
    for steps in [1, 2] {
        let err = rmse(&model.predict(&[Some(h.shallow_clone())], steps).unwrap(), &x);
        println!("smooth toy, S = {steps}: RMSE {err:.2} m, spread {s:.2} m");
        assert!(err < 0.05 * s, "S = {steps}: RMSE {err} m >= 5% of {s} m");
    }
}

#[test]
fn fusion_of_three_noisy_views_beats_each_view() {
    let (mut model, mut rng) = trained(0.3, 400);
    let uv = rng.uniform(&[512, 2], -1.0, 1.0, Device::Cpu);
    let x = surface(&uv);
    let views: Vec<Option<Tensor>> = (0..3).map(|_| Some(features(&uv, 0.3, &mut rng))).collect();
    let fused = rmse(&model.predict(&views, 2).unwrap(), &x);
    for (m, v) in views.iter().enumerate() {
        let single = rmse(&model.predict(std::slice::from_ref(v), 2).unwrap(), &x);
        println!("station {m}: RMSE {single:.2} m, fused {fused:.2} m");
        assert!(fused < single, "fused {fused} m >= station {m} {single} m");
    }
}
