//! The baselines on the smooth toy mapping of `util::surface`: every loss falls and every
//! method beats predicting the mean position by at least 5x; DDPM's error grows as its steps
//! shrink; the GP agrees with a closed-form posterior computed here in plain f64; checkpoints
//! and fusion behave as documented.

use skysense_learn::baselines::{
    AutoencoderConfig, Ddpm, DdpmConfig, Discriminative, FcAeGpr, GaussianProcess, GpConfig, GpHyper, Localizer, Sslul,
};
use skysense_learn::rng::NoiseRng;
use skysense_learn::{
    BackboneConfig, BackboneKind, ConsistencyModel, CoordNormalizer, DeviceChoice, EncoderTraining, SkySenseConfig,
};
use tch::{Device, Tensor};

use crate::util::{features, max_abs_diff, record, rmse, seed, spread, surface, torch_threads, toy_config};

/// Labelled toy data: (features [n, 8], positions [n, 3] m) for n uniform (u, v).
fn toy(n: i64, noise: f64, rng: &mut NoiseRng) -> (Tensor, Tensor) {
    let uv = rng.uniform(&[n, 2], -1.0, 1.0, Device::Cpu);
    (features(&uv, noise, rng), surface(&uv))
}

fn config(kind: BackboneKind) -> SkySenseConfig {
    let mut cfg = toy_config(kind, 8);
    cfg.train.encoder = EncoderTraining::Scratch;
    cfg.train.lr = 2e-3;
    cfg.seed = seed(cfg.seed);
    cfg
}

fn normalizer() -> CoordNormalizer {
    CoordNormalizer::fit(&toy(4096, 0.0, &mut NoiseRng::new(1)).1).unwrap()
}

/// Trains `model` for `steps` batches of 128 and returns (mean loss of the first 20 steps, of
/// the last 20).
fn train(model: &mut dyn Localizer, steps: usize, seed: u64) -> (f64, f64) {
    let mut data = NoiseRng::new(crate::util::seed(seed));
    let losses: Vec<f64> = (0..steps)
        .map(|_| {
            let (h, x) = toy(128, 0.0, &mut data);
            model.train_step(&h, &x).unwrap()
        })
        .collect();
    let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    (mean(&losses[..20]), mean(&losses[steps - 20..]))
}

/// (RMSE, spread) of `model` on 256 fresh noise-free test snapshots, one station.
fn test_error(model: &mut dyn Localizer, steps: usize) -> (f64, f64) {
    let (h, x) = toy(256, 0.0, &mut NoiseRng::new(seed(99)));
    (rmse(&model.predict(&[Some(h)], steps).unwrap(), &x), spread(&x))
}

fn assert_beats_mean(name: &str, (first, last): (f64, f64), (err, s): (f64, f64)) {
    println!("{name}: loss {first:.4} -> {last:.4}, RMSE {err:.2} m, predicting the mean {s:.2} m");
    record(&format!("baseline-{name}"), &[("loss_last_over_first", last / first), ("rmse_over_spread", err / s)]);
    assert!(last < 0.5 * first, "{name}: loss did not fall ({first} -> {last})");
    assert!(err * 5.0 < s, "{name}: RMSE {err} m is not 5x below the mean predictor's {s} m");
}

#[test]
fn discriminative_regression_beats_the_mean_by_5x() {
    torch_threads();
    let mut model = Discriminative::new(&config(BackboneKind::Mlp), normalizer()).unwrap();
    let losses = train(&mut model, 200, 2);
    assert_beats_mean(&model.name(), losses, test_error(&mut model, 0));
}

#[test]
fn sslul_pretrains_by_reconstruction_then_beats_the_mean_by_5x() {
    torch_threads();
    let mut cfg = config(BackboneKind::Mlp);
    cfg.train.encoder = EncoderTraining::FineTune;
    cfg.train.lr_encoder = 2e-4;
    let ae = AutoencoderConfig { lr: 2e-3, log_every: 0 };
    let mut model = Sslul::new(&cfg, &ae, normalizer()).unwrap();
    let mut data = NoiseRng::new(seed(3));
    let unlabelled: Vec<Tensor> = (0..150).map(|_| toy(128, 0.0, &mut data).0).collect();
    let first = model.autoencoder().reconstruction_loss(&unlabelled[0]).unwrap().double_value(&[]);
    let last = model.pretrain(unlabelled, 150).unwrap().expect("150 steps ran");
    println!("sslul reconstruction loss {first:.4} -> {last:.4}");
    record("baseline-sslul-reconstruction", &[("loss_last_over_first", last / first)]);
    assert!(last < 0.2 * first, "reconstruction did not improve: {first} -> {last}");
    let losses = train(&mut model, 200, 4);
    assert_beats_mean(&model.name(), losses, test_error(&mut model, 0));
}

#[test]
fn fc_ae_gpr_beats_the_mean_by_5x() {
    torch_threads();
    let ae = AutoencoderConfig { lr: 2e-3, log_every: 0 };
    let gp = GpConfig { steps: 40, ..GpConfig::default() };
    let mut model = FcAeGpr::new(&config(BackboneKind::Mlp), &ae, &gp, normalizer()).unwrap();
    let (h, x) = toy(256, 0.0, &mut NoiseRng::new(seed(5)));
    let losses: Vec<f64> = (0..150).map(|_| model.train_step(&h, &x).unwrap()).collect();
    let err = model.predict(&[Some(h.shallow_clone())], 0).unwrap_err();
    assert!(err.to_string().contains("not fitted"), "{err}");
    model.finish_training(&h, &x).unwrap();
    let fitted = model.gp().unwrap().log_marginal_likelihood();
    println!("fc-ae-gpr hyperparameters {:?}, log marginal likelihood {fitted:?}", model.gp().unwrap().hyper());
    let first = losses[..20].iter().sum::<f64>() / 20.0;
    let last = losses[130..].iter().sum::<f64>() / 20.0;
    assert_beats_mean("fc-ae-gpr", (first, last), test_error(&mut model, 0));
}

#[test]
fn ddpm_reaches_low_error_with_t_steps_and_degrades_with_fewer() {
    torch_threads();
    let mut model = Ddpm::new(&config(BackboneKind::Mlp), &DdpmConfig::default(), normalizer()).unwrap();
    let losses = train(&mut model, 400, 6);
    let t = model.schedule().len();
    let full = test_error(&mut model, t);
    assert_beats_mean(&format!("{} (T = {t} ancestral steps)", model.name()), losses, full);
    let mut by_steps = vec![];
    for steps in [1, 2, 10, 50] {
        by_steps.push((steps, test_error(&mut model, steps).0));
    }
    println!("ddpm RMSE by DDIM steps: {by_steps:?}, T steps: {:.2} m", full.0);
    let one = by_steps[0].1;
    record("baseline-ddpm-steps", &[("one_step_over_t_steps", one / full.0)]);
    assert!(one > 2.0 * full.0, "1-step RMSE {one} m not above twice the T-step {} m", full.0);
    // The clipped x0 keeps even one step inside 3 label standard deviations of the mean; without
    // the clip the same step lands far outside.
    let (h, _) = toy(256, 0.0, &mut NoiseRng::new(seed(99)));
    let norm = normalizer();
    let farthest = |model: &mut Ddpm| {
        let z = norm.normalize(&model.predict(&[Some(h.shallow_clone())], 1).unwrap());
        z.abs().max().double_value(&[])
    };
    let clipped = farthest(&mut model);
    let mut unclipped =
        Ddpm::new(&config(BackboneKind::Mlp), &DdpmConfig { x0_clip: 0.0, ..DdpmConfig::default() }, norm).unwrap();
    train(&mut unclipped, 400, 6);
    let free = farthest(&mut unclipped);
    println!("ddpm one step, farthest normalized coordinate: clipped {clipped:.2}, unclipped {free:.2}");
    assert!(clipped <= 3.0 + 1e-4 && free > 3.0, "clipped {clipped}, unclipped {free}");
}

/// Closed-form GP posterior mean by plain f64 Cholesky, independent of the crate:
/// K = s_f^2 exp(-(a - b)^2 / (2 l^2)) + s_n^2 I, mean(x*) = k*^T K^-1 y.
fn reference_posterior(x: &[f64], y: &[f64], xs: &[f64], l: f64, sf: f64, sn: f64) -> (Vec<f64>, f64) {
    let n = x.len();
    let k = |a: f64, b: f64| sf * sf * (-(a - b) * (a - b) / (2.0 * l * l)).exp();
    let mut c = vec![vec![0.0; n]; n]; // lower Cholesky factor of K
    for i in 0..n {
        for j in 0..=i {
            let s = k(x[i], x[j]) + if i == j { sn * sn } else { 0.0 };
            let s = s - (0..j).map(|p| c[i][p] * c[j][p]).sum::<f64>();
            c[i][j] = if i == j { s.sqrt() } else { s / c[j][j] };
        }
    }
    // alpha = K^-1 y by forward then backward substitution.
    let mut w = vec![0.0; n];
    for i in 0..n {
        w[i] = (y[i] - (0..i).map(|p| c[i][p] * w[p]).sum::<f64>()) / c[i][i];
    }
    let mut alpha = vec![0.0; n];
    for i in (0..n).rev() {
        alpha[i] = (w[i] - (i + 1..n).map(|p| c[p][i] * alpha[p]).sum::<f64>()) / c[i][i];
    }
    let mean = xs.iter().map(|&q| (0..n).map(|i| k(q, x[i]) * alpha[i]).sum()).collect();
    let fit: f64 = y.iter().zip(&alpha).map(|(a, b)| a * b).sum();
    let logdet: f64 = (0..n).map(|i| c[i][i].ln()).sum();
    (mean, -0.5 * fit - logdet - 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln())
}

#[test]
fn gp_matches_closed_form_posterior_and_fit_raises_marginal_likelihood() {
    torch_threads();
    let x: Vec<f64> = (0..40).map(|i| -3.0 + 6.0 * i as f64 / 39.0).collect();
    let y: Vec<f64> = x.iter().map(|v| (1.3 * v).sin() + 0.05 * (7.0 * v).cos()).collect();
    let xs: Vec<f64> = (0..25).map(|i| -3.2 + 6.4 * i as f64 / 24.0).collect();
    let col = |v: &[f64]| Tensor::from_slice(v).view([-1, 1]);
    let (l, sf, sn) = (0.7, 1.2, 0.1);
    let hyper = GpHyper { lengthscale: vec![l], signal_std: vec![sf], noise_std: vec![sn] };
    let gp = GaussianProcess::new(&col(&x), &col(&y), hyper, 0.0).unwrap();
    let (mean, var) = gp.predict(&col(&xs)).unwrap();
    let (want, want_lml) = reference_posterior(&x, &y, &xs, l, sf, sn);
    let got = Vec::<f64>::try_from(mean.view([-1])).unwrap();
    let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    println!("GP posterior mean vs closed form: max |diff| = {worst:.2e}");
    assert!(worst < 1e-4, "posterior mean differs by {worst}");
    assert!((gp.log_marginal_likelihood()[0] - want_lml).abs() < 1e-4);
    assert!(var.min().double_value(&[]) >= -1e-9 && var.max().double_value(&[]) <= sf * sf + 1e-9);

    let initial = GaussianProcess::new(&col(&x), &col(&y), GpHyper::initial(&col(&x), &col(&y), 0.1), 1e-8).unwrap();
    let fitted = GaussianProcess::fit(&col(&x), &col(&y), &GpConfig { steps: 200, ..GpConfig::default() }).unwrap();
    let (before, after) = (initial.log_marginal_likelihood()[0], fitted.log_marginal_likelihood()[0]);
    println!("log marginal likelihood {before:.3} -> {after:.3}, fitted {:?}", fitted.hyper());
    assert!(after > before + 1.0, "fit did not raise the marginal likelihood: {before} -> {after}");
}

#[test]
fn fusion_averages_per_station_estimates_and_respects_absent_stations() {
    torch_threads();
    let mut model = Discriminative::new(&config(BackboneKind::Cnn), normalizer()).unwrap();
    train(&mut model, 20, 7);
    let mut rng = NoiseRng::new(8);
    let views: Vec<Option<Tensor>> = (0..3).map(|_| Some(toy(16, 0.0, &mut rng).0)).collect();
    let each: Vec<Tensor> = views.iter().map(|v| model.estimate(v.as_ref().unwrap()).unwrap()).collect();
    let fused = model.predict(&views, 0).unwrap();
    let by_hand = (&each[0] + &each[1] + &each[2]) / 3.0;
    assert!(max_abs_diff(&fused, &by_hand) < 1e-4);
    let two = model
        .predict(&[views[0].as_ref().map(Tensor::shallow_clone), None, views[2].as_ref().map(Tensor::shallow_clone)], 0)
        .unwrap();
    assert!(max_abs_diff(&two, &((&each[0] + &each[2]) / 2.0)) < 1e-4);
}

#[test]
fn every_method_round_trips_its_checkpoint_through_the_common_interface() {
    torch_threads();
    let cfg = config(BackboneKind::Unet);
    let norm = normalizer();
    let ae = AutoencoderConfig { lr: 1e-3, log_every: 0 };
    let mut methods: Vec<Box<dyn Localizer>> = vec![
        Box::new(ConsistencyModel::new(&cfg, norm).unwrap()),
        Box::new(Discriminative::new(&cfg, norm).unwrap()),
        Box::new(Ddpm::new(&cfg, &DdpmConfig { timesteps: 50, ..DdpmConfig::default() }, norm).unwrap()),
        Box::new(FcAeGpr::new(&cfg, &ae, &GpConfig { steps: 5, ..GpConfig::default() }, norm).unwrap()),
        Box::new(Sslul::new(&cfg, &ae, norm).unwrap()),
    ];
    let (h, x) = toy(64, 0.0, &mut NoiseRng::new(9));
    let probe = [Some(h.narrow(0, 0, 8)), Some(h.narrow(0, 8, 8))];
    let mut names = vec![];
    for m in methods.iter_mut() {
        let mut batches = std::iter::repeat_with(|| (h.shallow_clone(), x.shallow_clone()));
        let loss = m.fit(&mut batches, 5, 0).unwrap().expect("5 steps ran");
        assert!(loss.is_finite());
        m.finish_training(&h, &x).unwrap();
        let dir = tempfile::tempdir().unwrap();
        m.save(dir.path()).unwrap();
        let name = m.name();
        let mut loaded: Box<dyn Localizer> = match name.split('-').next().unwrap() {
            "skysense" => Box::new(ConsistencyModel::load(dir.path(), DeviceChoice::Cpu).unwrap()),
            "discriminative" => Box::new(Discriminative::load(dir.path(), DeviceChoice::Cpu).unwrap()),
            "ddpm" => Box::new(Ddpm::load(dir.path(), DeviceChoice::Cpu).unwrap()),
            "fc" => Box::new(FcAeGpr::load(dir.path(), DeviceChoice::Cpu).unwrap()),
            "sslul" => Box::new(Sslul::load(dir.path(), DeviceChoice::Cpu).unwrap()),
            other => panic!("unexpected method {other}"),
        };
        let a = m.predict(&probe, 3).unwrap();
        let b = loaded.predict(&probe, 3).unwrap();
        assert_eq!(a.size(), vec![8, 3]);
        assert_eq!(max_abs_diff(&a, &b), 0.0, "{name}: loaded model predicts differently");
        names.push(name);
    }
    assert_eq!(names, ["skysense-unet", "discriminative-unet", "ddpm-unet", "fc-ae-gpr", "sslul-unet"]);
}

#[test]
fn default_heads_have_about_1_9_m_parameters() {
    torch_threads();
    for kind in BackboneKind::ALL {
        let cfg =
            SkySenseConfig { backbone: BackboneConfig { kind, ..BackboneConfig::default() }, ..Default::default() };
        let n = Discriminative::new(&cfg, CoordNormalizer::IDENTITY).unwrap().head_parameters();
        println!("discriminative {kind:?} head: {n} parameters");
        assert!((1_650_000..=2_000_000).contains(&n), "{kind:?}: {n}");
    }
}
