//! Mean-collapse study: one condition, two equally likely positions 20 m apart. Trains the
//! consistency function with the paper's objective and with iCT for several sigma_max, and
//! prints, for S = 1..4 steps (STUDY_STEPS training steps, default 5000), the share of 1,000 hypotheses at mode A and the share within 10%
//! of the mode distance (2 m) of either mode.
//!
//! `cargo run --release -p skysense-learn --example mean_collapse_study`

use skysense_learn::consistency::{IctConfig, Objective};
use skysense_learn::{
    BackboneConfig, BackboneKind, ConsistencyModel, CoordNormalizer, EncoderTraining, SkySenseConfig,
};
use tch::{Device, Kind, Tensor};

fn main() -> Result<(), skysense_learn::LearnError> {
    skysense_learn::threads::set_torch_threads(1).expect("first thread count of the process");
    let modes = Tensor::from_slice(&[10.0f32, 0.0, 5.0, -10.0, 0.0, 5.0]).view([2, 3]);
    let h = Tensor::ones([256, 4], (Kind::Float, Device::Cpu));
    let norm = CoordNormalizer::fit(&modes)?;
    let steps: u64 = std::env::var("STUDY_STEPS").ok().and_then(|s| s.parse().ok()).unwrap_or(5000);
    let ict = Objective::ImprovedCt(IctConfig::default());
    let ict_image =
        Objective::ImprovedCt(IctConfig { s1: 1280, huber_c: 0.00054 * 3f64.sqrt(), ..IctConfig::default() });
    for (name, objective, sigma_max) in [
        ("paper", Objective::Paper, 80.0),
        ("paper", Objective::Paper, 2.0),
        ("paper", Objective::Paper, 1.0),
        ("ict-image", ict_image, 2.0),
        ("ict", ict.clone(), 80.0),
        ("ict", ict, 2.0),
    ] {
        let mut cfg = SkySenseConfig::default();
        cfg.encoder.input_dim = 4;
        cfg.encoder.width = 32;
        cfg.encoder.depth = 1;
        cfg.encoder.latent_dim = 8;
        cfg.backbone = BackboneConfig::small(BackboneKind::Mlp);
        cfg.consistency.sigma_max = sigma_max;
        cfg.consistency.objective = objective;
        cfg.train.encoder = EncoderTraining::Frozen;
        cfg.train.steps = steps;
        cfg.train.log_every = 0;
        let mut model = ConsistencyModel::new(&cfg, norm)?;
        let mut pick = skysense_learn::rng::NoiseRng::new(5);
        let t0 = std::time::Instant::now();
        model.fit((0..).map(|_| {
            let u = pick.uniform(&[256], 0.0, 1.0, Device::Cpu).lt(0.5).to_kind(Kind::Int64);
            (h.shallow_clone(), modes.index_select(0, &u))
        }))?;
        let train_s = t0.elapsed().as_secs_f64();
        let mut row = format!("{name:9} sigma_max {sigma_max:5}: ({train_s:.1} s)");
        for steps in 1..=4 {
            let hyp = model.sample_hypotheses(&[Some(h.narrow(0, 0, 1))], 1000, steps)?;
            let s = hyp.samples.view([1000, 3]);
            let da = (&s - modes.get(0)).norm_scalaropt_dim(2, [1], false);
            let db = (&s - modes.get(1)).norm_scalaropt_dim(2, [1], false);
            let at_a = da.lt_tensor(&db).to_kind(Kind::Float).mean(Kind::Float).double_value(&[]);
            let near = da.minimum(&db).lt(2.0).to_kind(Kind::Float).mean(Kind::Float).double_value(&[]);
            let mean_x = s.select(1, 0).abs().mean(Kind::Float).double_value(&[]);
            row += &format!(" | S={steps}: A {at_a:.2} near {near:.2} |x| {mean_x:.1}");
        }
        println!("{row}");
    }
    Ok(())
}
