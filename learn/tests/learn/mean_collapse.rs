//! Mean collapse, the paper's core claim, on a toy: one condition, two equally likely positions
//! 20 m apart. MSE regression returns their midpoint; the paper's objective is an MMSE denoiser
//! and one step from sigma_max returns the midpoint too; consistency training along the
//! probability-flow ODE (iCT, the default) puts the hypotheses on both modes.

use skysense_learn::consistency::{ConsistencyConfig, Objective};
use skysense_learn::rng::{with_seed, NoiseRng};
use skysense_learn::{BackboneKind, ConsistencyModel, CoordNormalizer, EncoderTraining, SkySenseConfig};
use tch::nn::{self, Module, OptimizerConfig};
use tch::{Device, Kind, Tensor};

use crate::util::{record, seed, torch_threads, toy_config, CPU};

const MODES: [f32; 6] = [10.0, 0.0, 5.0, -10.0, 0.0, 5.0];
const MODE_DISTANCE: f64 = 20.0;

fn modes() -> Tensor {
    Tensor::from_slice(&MODES).view([2, 3])
}

/// Batches of `b` frames with the same features and a fair coin between the two modes.
fn batches(b: i64, seed: u64) -> impl Iterator<Item = (Tensor, Tensor)> {
    let mut coin = NoiseRng::new(seed);
    let (m, h) = (modes(), Tensor::ones([b, 4], CPU));
    std::iter::repeat_with(move || {
        let pick = coin.uniform(&[b], 0.0, 1.0, Device::Cpu).lt(0.5).to_kind(Kind::Int64);
        (h.shallow_clone(), m.index_select(0, &pick))
    })
}

fn train(consistency: ConsistencyConfig, steps: u64, batch: i64) -> ConsistencyModel {
    let mut cfg: SkySenseConfig = toy_config(BackboneKind::Mlp, 4);
    cfg.consistency = consistency;
    cfg.train.encoder = EncoderTraining::Frozen;
    cfg.train.steps = steps;
    cfg.seed = seed(cfg.seed);
    let mut model = ConsistencyModel::new(&cfg, CoordNormalizer::fit(&modes()).unwrap()).unwrap();
    model.fit(batches(batch, seed(5))).unwrap();
    model
}

/// Share of hypotheses closer to mode A, and share within 10% of the mode distance of a mode.
fn mode_shares(model: &mut ConsistencyModel, steps: usize) -> (f64, f64) {
    let hyp = model.sample_hypotheses(&[Some(Tensor::ones([1, 4], CPU))], 1000, steps).unwrap();
    let s = hyp.samples.view([1000, 3]);
    let m = modes();
    let da = (&s - m.get(0)).norm_scalaropt_dim(2, [1], false);
    let db = (&s - m.get(1)).norm_scalaropt_dim(2, [1], false);
    let share = |t: Tensor| t.to_kind(Kind::Float).mean(Kind::Float).double_value(&[]);
    (share(da.lt_tensor(&db)), share(da.minimum(&db).lt(0.1 * MODE_DISTANCE)))
}

#[test]
fn mse_regression_returns_the_midpoint() {
    torch_threads();
    let vs = nn::VarStore::new(Device::Cpu);
    let net = with_seed(seed(1), || {
        let p = vs.root();
        nn::seq().add(nn::linear(&p / "fc1", 4, 32, Default::default())).add_fn(|x| x.gelu("none")).add(nn::linear(
            &p / "fc2",
            32,
            3,
            Default::default(),
        ))
    });
    let mut opt = nn::Adam::default().build(&vs, 1e-2).unwrap();
    for (h, x0) in batches(256, seed(9)).take(400) {
        opt.backward_step(&(net.forward(&h) - x0).square().mean(Kind::Float));
    }
    let pred = net.forward(&Tensor::ones([1, 4], CPU));
    let midpoint = Tensor::from_slice(&[0.0f32, 0.0, 5.0]).view([1, 3]);
    let off = (pred - midpoint).norm().double_value(&[]);
    record("mean-collapse-mse", &[("midpoint_offset_m", off)]);
    assert!(off < 0.1 * MODE_DISTANCE, "regression is {off} m from the midpoint");
}

#[test]
fn paper_objective_one_step_from_sigma_max_is_the_posterior_mean() {
    let paper = ConsistencyConfig { objective: Objective::Paper, sigma_max: 80.0, ..Default::default() };
    let mut model = train(paper, 600, 128);
    let (_, near) = mode_shares(&mut model, 1);
    let mean = model.predict(&[Some(Tensor::ones([1000, 4], CPU))], 1).unwrap().mean_dim(0, false, Kind::Float);
    let off = (mean - Tensor::from_slice(&[0.0f32, 0.0, 5.0])).norm().double_value(&[]);
    record("mean-collapse-paper", &[("near_a_mode", near), ("midpoint_offset_m", off)]);
    assert!(near < 0.1 && off < 0.1 * MODE_DISTANCE, "near a mode {near}, mean {off} m from the midpoint");
}

#[test]
fn consistency_training_puts_hypotheses_on_both_modes_in_one_and_two_steps() {
    let mut model = train(ConsistencyConfig::default(), 4000, 128);
    let shares = [1, 2].map(|steps| (steps, mode_shares(&mut model, steps)));
    for (steps, (at_a, near)) in shares {
        println!("iCT, S = {steps}: mode A {at_a:.3}, within 10% of the mode distance {near:.3}");
        record(&format!("mean-collapse-ict-s{steps}"), &[("mode_a_share", at_a), ("near_a_mode", near)]);
    }
    for (steps, (at_a, near)) in shares {
        assert!((0.35..=0.65).contains(&at_a), "S = {steps}: mode A gets {at_a}");
        assert!(near >= 0.6, "S = {steps}: only {near} near a mode");
    }
}
