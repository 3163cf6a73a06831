//! The tracker over straight flights on ilmenau-twin: its error against the single-snapshot fixes.
//!
//! `cargo run --release -p skysense-sim --example bench_track [-- FLIGHTS [FRAMES [DT_S]]]`
//! (`SEED=N` draws other flights, `TEMPER` scales the hypotheses' log-likelihood ratios (default
//! 0.02), `SPREAD` sets the tracker's hypothesis spread in m)
//!
//! Each flight is a straight 11 m/s leg at a random altitude and heading inside the flight
//! region, clear of the buildings; every `DT_S` (default 0.05 s) a frame: each receiver's CFR
//! with the scene's thermal noise, the static CFR of the scene subtracted, the direct
//! localizer's hypotheses, the tracker's update. Prints, over the frames after the first 10 of
//! every flight, the mean and median 3D error of the best single-snapshot hypothesis and of the
//! tracker, and the frames per second on all rayon threads (flights in parallel).

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use skysense_sim::{
    hypothesis_weights, DirectLocalizer, DpeConfig, Scene, Simulator, TargetState, Tracker, TrackerConfig, Vec3,
};

/// Frames at the start of a flight left out of the errors (the tracker's convergence).
const BURN_IN: usize = 10;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let flights: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(4);
    let frames: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(40);
    let dt: f64 = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(0.05);
    let seed: u64 = std::env::var("SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(1);
    let temper: f64 = std::env::var("TEMPER").ok().and_then(|v| v.parse().ok()).unwrap_or(0.02);
    let spread_m: f64 =
        std::env::var("SPREAD").ok().and_then(|v| v.parse().ok()).unwrap_or(TrackerConfig::default().spread_m);
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/ilmenau-twin.toml");
    let sim = Simulator::new(&Scene::from_file(path).unwrap_or_else(|e| panic!("{e}")));
    let localizer = DirectLocalizer::new(&sim, DpeConfig::default());
    let region = sim.flight_region().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let speed = 11.0;
    let mut legs = Vec::new();
    while legs.len() < flights {
        let start = region.min + (region.max - region.min) * Vec3::new(rng.random(), rng.random(), rng.random());
        let heading: f64 = rng.random::<f64>() * std::f64::consts::TAU;
        let v = Vec3::new(heading.cos(), heading.sin(), 0.0) * speed;
        let inside = |p: Vec3| p.cmpge(region.min).all() && p.cmple(region.max).all();
        let clear = (0..=frames).all(|i| {
            let p = start + v * (i as f64 * dt);
            inside(p) && sim.scene().world.solid_containing(p).is_none()
        });
        if clear {
            legs.push((start, v));
        }
    }
    let entries = sim.receivers().len() * sim.radio().num_subcarriers;
    let clock = Instant::now();
    let errors: Vec<Vec<(f64, f64)>> = legs
        .par_iter()
        .enumerate()
        .map(|(f, &(start, v))| {
            let config = TrackerConfig { seed: f as u64, spread_m, ..TrackerConfig::default() };
            let mut tracker = Tracker::new(config, region.clone());
            (0..frames)
                .filter_map(|i| {
                    let state = TargetState { position: start + v * (i as f64 * dt), velocity: v };
                    let echoes: Vec<_> = (0..sim.receivers().len())
                        .map(|rx| {
                            let seed = 1_000_000 * seed + 1000 * f as u64 + i as u64;
                            localizer.without_static(rx, &sim.cfr(rx, &state, seed * 8 + rx as u64).data)
                        })
                        .collect();
                    let hypotheses = localizer.locate(&echoes).unwrap_or_default();
                    let weights = hypothesis_weights(&hypotheses, entries, temper);
                    let track = tracker.update(dt, &hypotheses, &weights)?;
                    let snapshot = hypotheses.first().map_or(f64::NAN, |h| (h.position - state.position).length());
                    (i >= BURN_IN).then_some((snapshot, (track.position - state.position).length()))
                })
                .collect()
        })
        .collect();
    let seconds = clock.elapsed().as_secs_f64();
    let all: Vec<(f64, f64)> = errors.into_iter().flatten().filter(|(s, _)| s.is_finite()).collect();
    let summary = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v.iter().sum::<f64>() / v.len().max(1) as f64, v[v.len() / 2])
    };
    let (snapshot, track) = (summary(all.iter().map(|e| e.0).collect()), summary(all.iter().map(|e| e.1).collect()));
    println!("ilmenau-twin: {flights} straight flights x {frames} frames every {dt} s, {} frames scored", all.len());
    println!("snapshot fix (best hypothesis): mean {:.2} m, median {:.2} m", snapshot.0, snapshot.1);
    println!("tracker: mean {:.2} m, median {:.2} m", track.0, track.1);
    println!("{:.1} frames/s on {} rayon threads", (flights * frames) as f64 / seconds, rayon::current_num_threads());
}
