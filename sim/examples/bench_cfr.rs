//! CFR throughput on ilmenau-twin against the compute floor.
//!
//! `cargo run --release -p skysense-sim --example bench_cfr [-- SNAPSHOTS]`
//!
//! Flies one UAV across the flight region (11 m/s, alternating 15 m and 30 m legs), one
//! snapshot per 320 us, and synthesizes the noisy CFR of every receiver per snapshot. Prints:
//! throughput with rayon on all threads; single-thread time split into path finding, CFR
//! synthesis and noise; and the compute floor, timed as a bare loop of (paths x K) complex
//! multiply-adds plus K complex normals per CFR, with the ratio of measured to floor time.

use std::hint::black_box;
use std::time::Instant;

use num_complex::Complex32;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use skysense_sim::{snapshot_seed, Scene, Simulator, TargetState, Vec3};

fn flight(sim: &Simulator, snapshots: usize) -> Vec<TargetState> {
    let region = sim.flight_region();
    let dt = sim.radio().snapshot_interval_s;
    let speed = 11.0;
    let span = region.max.x - region.min.x;
    (0..snapshots)
        .map(|i| {
            let travelled = speed * dt * i as f64;
            let leg = (travelled / span) as usize;
            let along = travelled % span;
            let (x, vx) =
                if leg.is_multiple_of(2) { (region.min.x + along, speed) } else { (region.max.x - along, -speed) };
            let z = if leg % 4 < 2 { 15.0 } else { 30.0 };
            let y = 0.5 * (region.min.y + region.max.y);
            TargetState { position: Vec3::new(x, y, z), velocity: Vec3::new(vx, 0.0, 0.0) }
        })
        .collect()
}

fn main() {
    let snapshots: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(10_000);
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/ilmenau-twin.toml");
    let scene = Scene::from_file(path).unwrap_or_else(|e| panic!("{e}"));

    let t = Instant::now();
    let sim = Simulator::new(&scene);
    let setup_s = t.elapsed().as_secs_f64();
    let m = sim.receivers().len();
    let k = sim.radio().num_subcarriers;
    let states = flight(&sim, snapshots);
    let cfrs = (snapshots * m) as f64;
    let static_paths: usize = (0..m).map(|rx| sim.static_paths(rx).len()).sum();

    // Throughput on all rayon threads (warm-up first), in chunks to bound memory.
    const CHUNK: usize = 1000;
    black_box(sim.flight_cfrs(&states[..snapshots.min(CHUNK)], 0));
    let t = Instant::now();
    for (i, chunk) in states.chunks(CHUNK).enumerate() {
        black_box(sim.flight_cfrs(chunk, 1 + i as u64));
    }
    let parallel_s = t.elapsed().as_secs_f64();

    // Single thread, stage by stage.
    let (mut find_s, mut synth_s, mut noise_s) = (0.0, 0.0, 0.0);
    let mut target_paths = 0usize;
    for (s, state) in states.iter().enumerate() {
        let t0 = Instant::now();
        let all = sim.target_paths_of_all(state);
        find_s += t0.elapsed().as_secs_f64();
        for (rx, paths) in all.iter().enumerate() {
            let t1 = Instant::now();
            let mut cfr = sim.cfr_with_target_paths(rx, paths);
            let t2 = Instant::now();
            let mut rng = ChaCha8Rng::seed_from_u64(snapshot_seed(1, s as u64, rx as u64));
            sim.add_noise(&mut cfr, &mut rng);
            let t3 = Instant::now();
            black_box(&cfr);
            target_paths += paths.len();
            synth_s += (t2 - t1).as_secs_f64();
            noise_s += (t3 - t2).as_secs_f64();
        }
    }
    let serial_s = find_s + synth_s + noise_s;

    // The floor: per CFR, (all paths) x K complex multiply-adds and K complex normals.
    let paths_per_cfr = (static_paths as f64 * snapshots as f64 + target_paths as f64) / cfrs;
    let floor_paths = paths_per_cfr.round() as usize;
    let ramp: Vec<Complex32> = (0..k).map(|i| Complex32::from_polar(1.0, 0.01 * i as f32)).collect();
    let coefs: Vec<Complex32> = (0..floor_paths).map(|p| Complex32::new(1e-3, p as f32 * 1e-4)).collect();
    let mut acc = vec![Complex32::new(0.0, 0.0); k];
    let floor_cfrs = (cfrs as usize).min(20_000);
    let t = Instant::now();
    for i in 0..floor_cfrs {
        acc.iter_mut().for_each(|h| *h = Complex32::new(0.0, 0.0));
        for c in &coefs {
            for (h, r) in acc.iter_mut().zip(&ramp) {
                *h += c * r;
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(i as u64);
        for h in acc.iter_mut() {
            let (re, im): (f32, f32) = (rng.sample(StandardNormal), rng.sample(StandardNormal));
            *h += Complex32::new(re, im);
        }
        black_box(&acc);
    }
    let floor_per_cfr = t.elapsed().as_secs_f64() / floor_cfrs as f64;
    let serial_per_cfr = serial_s / cfrs;

    println!("scene ilmenau-twin: {m} receivers, K = {k}, {snapshots} snapshots = {cfrs} CFRs");
    println!("setup (world + order-{} static paths + static CFRs): {:.3} s", sim.radio().reflection_order, setup_s);
    println!(
        "paths per CFR: {:.2} static (cached as one CFR per receiver) + {:.2} target = {paths_per_cfr:.2}",
        static_paths as f64 / m as f64,
        target_paths as f64 / cfrs
    );
    let (tx_plan, rx_plans) = sim.leg_plans();
    let rx_sizes: Vec<usize> = rx_plans.iter().map(|p| p.len()).collect();
    let facets = sim.scene().world.facets().len();
    println!(
        "UAV leg plans: {} facet sequences from the Tx, {rx_sizes:?} to the receivers ({facets} facets)",
        tx_plan.len()
    );
    println!("throughput, {} rayon threads: {:.0} CFRs/s", rayon::current_num_threads(), cfrs / parallel_s);
    println!("single thread: {:.2} us/CFR ({:.0} CFRs/s)", serial_per_cfr * 1e6, 1.0 / serial_per_cfr);
    println!(
        "  path finding {:.1}%, CFR synthesis {:.1}%, noise {:.1}%",
        100.0 * find_s / serial_s,
        100.0 * synth_s / serial_s,
        100.0 * noise_s / serial_s
    );
    println!(
        "compute floor ({floor_paths} paths x {k} complex MACs + {k} complex normals): {:.2} us/CFR",
        floor_per_cfr * 1e6
    );
    println!("measured / floor (single thread): {:.2}", serial_per_cfr / floor_per_cfr);
}
