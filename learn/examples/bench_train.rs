//! Training steps per second and inference latency per sample of the default (~1.9 M) backbones
//! on the CPU; `bench/bench_train.py` times the same model and step in PyTorch, and
//! `bench/run.sh` runs both and prints the ratio.
//!
//! `cargo run --release -p skysense-learn --example bench_train -- THREADS`

use skysense_learn::{BackboneKind, ConsistencyModel, CoordNormalizer, SkySenseConfig};
use std::time::Instant;
use tch::{Device, Kind, Tensor};

const BATCH: i64 = 256;
const TRAIN_STEPS: u32 = 15;

fn main() -> Result<(), skysense_learn::LearnError> {
    let threads: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(2);
    skysense_learn::threads::set_torch_threads(threads).expect("first thread count of the process");
    let opts = (Kind::Float, Device::Cpu);
    for kind in BackboneKind::ALL {
        let mut cfg = SkySenseConfig::default();
        cfg.backbone.kind = kind;
        cfg.train.log_every = 0;
        let mut model = ConsistencyModel::new(&cfg, CoordNormalizer::IDENTITY)?;
        let name = format!("{kind:?}").to_lowercase();
        println!("bench {name} params {}", model.parameter_count().backbone + model.parameter_count().encoder);
        let (h, x0) = (Tensor::randn([BATCH, 64], opts), Tensor::randn([BATCH, 3], opts));
        for _ in 0..3 {
            model.train_step(&h, &x0)?;
        }
        let t = Instant::now();
        for _ in 0..TRAIN_STEPS {
            model.train_step(&h, &x0)?;
        }
        println!("bench {name} train_steps_per_s {:.3}", TRAIN_STEPS as f64 / t.elapsed().as_secs_f64());
        for (batch, reps) in [(1i64, 50u32), (1024, 5)] {
            let views = [Some(Tensor::randn([batch, 64], opts))];
            for steps in [1usize, 2] {
                let _ = model.predict(&views, steps)?;
                let t = Instant::now();
                for _ in 0..reps {
                    let _ = model.predict(&views, steps)?;
                }
                let us = t.elapsed().as_secs_f64() * 1e6 / (reps as f64 * batch as f64);
                println!("bench {name} infer_b{batch}_s{steps}_us_per_sample {us:.3}");
            }
        }
    }
    Ok(())
}
