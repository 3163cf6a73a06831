//! Inference latency per sample of every baseline beside SkySense (S = 1 and 2) on the CPU, at
//! batch 1 and 1,024, with the default (~1.9 M parameter) MLP backbone and untrained weights
//! (latency does not depend on the weights). FC-AE-GPR conditions its GP on `GP_POINTS` codes.
//! DDPM's all-T ancestral sampler is timed at batch 1 only: at batch 1,024 it would take
//! minutes on a CPU; its per-step cost is what the DDIM rows show.
//!
//! `cargo run --release -p skysense-learn --example bench_baselines -- THREADS`

use skysense_learn::baselines::{
    AutoencoderConfig, Ddpm, DdpmConfig, Discriminative, FcAeGpr, GpConfig, Localizer, Sslul,
};
use skysense_learn::{ConsistencyModel, CoordNormalizer, SkySenseConfig};
use std::time::Instant;
use tch::{Device, Kind, Tensor};

const GP_POINTS: i64 = 1000;

fn time(model: &mut dyn Localizer, batch: i64, steps: usize, reps: u32) -> Result<f64, skysense_learn::LearnError> {
    let views = [Some(Tensor::randn([batch, 64], (Kind::Float, Device::Cpu)))];
    let _ = model.predict(&views, steps)?;
    let t = Instant::now();
    for _ in 0..reps {
        let _ = model.predict(&views, steps)?;
    }
    Ok(t.elapsed().as_secs_f64() * 1e6 / (reps as f64 * batch as f64))
}

fn main() -> Result<(), skysense_learn::LearnError> {
    let threads: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(2);
    skysense_learn::threads::set_torch_threads(threads).expect("first thread count of the process");
    let mut cfg = SkySenseConfig::default();
    cfg.train.log_every = 0;
    let norm = CoordNormalizer::IDENTITY;
    let ae = AutoencoderConfig { log_every: 0, ..AutoencoderConfig::default() };
    let mut gpr = FcAeGpr::new(&cfg, &ae, &GpConfig { steps: 0, ..GpConfig::default() }, norm)?;
    let opts = (Kind::Float, Device::Cpu);
    gpr.finish_training(&Tensor::randn([GP_POINTS, 64], opts), &Tensor::randn([GP_POINTS, 3], opts))?;
    let mut rows: Vec<(&str, Box<dyn Localizer>, Vec<usize>)> = vec![
        ("skysense", Box::new(ConsistencyModel::new(&cfg, norm)?), vec![1, 2]),
        ("discriminative", Box::new(Discriminative::new(&cfg, norm)?), vec![1]),
        ("sslul", Box::new(Sslul::new(&cfg, &ae, norm)?), vec![1]),
        ("fc-ae-gpr", Box::new(gpr), vec![1]),
        ("ddpm", Box::new(Ddpm::new(&cfg, &DdpmConfig::default(), norm)?), vec![1, 2, 10, 1000]),
    ];
    for (name, model, steps) in rows.iter_mut() {
        for &s in steps.iter() {
            let b1 = time(model.as_mut(), 1, s, if s >= 100 { 2 } else { 50 })?;
            let b1024 = if s >= 100 { None } else { Some(time(model.as_mut(), 1024, s, 3)?) };
            let big = b1024.map_or("not run".to_string(), |v| format!("{v:.3}"));
            println!("bench {name} steps {s} b1_us_per_sample {b1:.3} b1024_us_per_sample {big}");
        }
    }
    Ok(())
}
