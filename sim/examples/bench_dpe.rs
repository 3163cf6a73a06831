//! Direct position estimation on ilmenau-twin: error and speed of single-snapshot fixes.
//!
//! `cargo run --release -p skysense-sim --example bench_dpe [-- SNAPSHOTS [TRUTH_SCENE [MODEL_SCENE]]]`
//! (`NOISELESS=1` drops the noise, `SEED=N` draws other positions; `GRID`, `CANDIDATES`,
//! `HYPOTHESES`, `ITERATIONS` override the localizer's defaults)
//!
//! Draws UAV positions uniformly over the flight region (outside buildings, seeded), simulates
//! each receiver's noisy CFR with the scene's own noise, removes the static CFR of the scene
//! model (`SCENE_MODEL`, default the same scene; e.g. `ilmenau-twin-perturbed` truth with the
//! nominal model is a mismatch run), and fits the position with [`DirectLocalizer`]. Prints the
//! mean, median and 90th percentile of the 3D error of the best hypothesis and of the closest of
//! the hypotheses, the share of fixes within 1 m, and the fixes per second on all rayon threads.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use skysense_sim::{DirectLocalizer, DpeConfig, Scene, Simulator, TargetState, Vec3};

fn scene(name: &str) -> Scene {
    let path = format!("{}/../scenes/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Scene::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// `DpeConfig::default()` with the overrides `GRID` (m), `CANDIDATES`, `HYPOTHESES`, `ITERATIONS`.
fn config() -> DpeConfig {
    let var = |name: &str| std::env::var(name).ok();
    let mut config = DpeConfig::default();
    if let Some(v) = var("GRID").and_then(|v| v.parse().ok()) {
        config.grid_step_m = v;
    }
    if let Some(v) = var("CANDIDATES").and_then(|v| v.parse().ok()) {
        config.candidates = v;
    }
    if let Some(v) = var("HYPOTHESES").and_then(|v| v.parse().ok()) {
        config.hypotheses = v;
    }
    if let Some(v) = var("ITERATIONS").and_then(|v| v.parse().ok()) {
        config.iterations = v;
    }
    config
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(100);
    let truth_name = args.get(2).map_or("ilmenau-twin", String::as_str);
    let model_name = args.get(3).map_or("ilmenau-twin", String::as_str);
    let truth = Simulator::new(&scene(truth_name));
    let model = Simulator::new(&scene(model_name));
    let localizer = DirectLocalizer::new(&model, config());
    let region = truth.flight_region().clone();
    let seed = std::env::var("SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(7);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut states = Vec::new();
    while states.len() < n {
        let t = Vec3::new(rng.random(), rng.random(), rng.random());
        let p = region.min + (region.max - region.min) * t;
        if truth.scene().world.solid_containing(p).is_none() {
            states.push(TargetState { position: p, velocity: Vec3::ZERO });
        }
    }
    let noiseless = std::env::var_os("NOISELESS").is_some();
    let start = Instant::now();
    let results: Vec<(f64, f64, bool)> = states
        .par_iter()
        .enumerate()
        .map(|(i, s)| {
            let echoes: Vec<_> = (0..truth.receivers().len())
                .map(|rx| {
                    let cfr = if noiseless { truth.clean_cfr(rx, s) } else { truth.cfr(rx, s, 1000 + i as u64) };
                    localizer.without_static(rx, &cfr.data)
                })
                .collect();
            match localizer.locate(&echoes) {
                Ok(h) if !h.is_empty() => {
                    let best = (h[0].position - s.position).length();
                    let closest = h.iter().map(|x| (x.position - s.position).length()).fold(f64::INFINITY, f64::min);
                    (best, closest, true)
                }
                _ => (f64::NAN, f64::NAN, false),
            }
        })
        .collect();
    let seconds = start.elapsed().as_secs_f64();
    let fixed: Vec<&(f64, f64, bool)> = results.iter().filter(|r| r.2).collect();
    let mut best: Vec<f64> = fixed.iter().map(|r| r.0).collect();
    let mut closest: Vec<f64> = fixed.iter().map(|r| r.1).collect();
    best.sort_by(f64::total_cmp);
    closest.sort_by(f64::total_cmp);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    println!("truth {truth_name}, model {model_name}: {n} snapshots, {} fixed", fixed.len());
    for (label, v) in [("best hypothesis", &best), ("closest hypothesis", &closest)] {
        println!(
            "{label}: mean {:.2} m, median {:.2} m, p90 {:.2} m, within 1 m {:.0} %",
            mean(v),
            percentile(v, 0.5),
            percentile(v, 0.9),
            100.0 * v.iter().filter(|e| **e < 1.0).count() as f64 / v.len().max(1) as f64
        );
    }
    println!("{:.1} fixes/s on {} rayon threads", n as f64 / seconds, rayon::current_num_threads());
}
