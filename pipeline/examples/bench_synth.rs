//! End-to-end `synth` throughput (simulation + HDF5 writing + checksums) against the same
//! flights simulated in memory, in one process on the same machine.
//!
//! `cargo run --release -p skysense-pipeline --example bench_synth [-- FLIGHTS SNAPSHOTS DECIMATE REALISM]`
//! (defaults 4 flights x 3000 kept snapshots, every 4th radio snapshot, `measured-like`), on
//! `scenes/ilmenau-twin.toml` (3 receivers, K = 1280). In memory: [`FlightSynthesis::batch`]
//! over the same 256-snapshot chunks `synth` uses, results dropped. End to end:
//! [`synthesize`] into a temporary folder. Each is run twice, alternating; the faster run of
//! each counts. Prints CFRs (snapshots x receivers) per second and the share of end-to-end time
//! not spent simulating.

use std::hint::black_box;
use std::time::Instant;

use indicatif::ProgressBar;
use skysense_pipeline::synth::{synthesize, SynthSettings};
use skysense_sim::flight::{plan_corpus, Flight, FlightLimits, Sampling};
use skysense_sim::{FlightSynthesis, Realism, Scene, Simulator};

fn arg<T: std::str::FromStr>(i: usize, default: T) -> T {
    std::env::args().nth(i).and_then(|a| a.parse().ok()).unwrap_or(default)
}

fn main() {
    let (flights, snapshots, decimate): (usize, usize, usize) = (arg(1, 4), arg(2, 3000), arg(3, 4));
    let realism_name: String = arg(4, "measured-like".to_string());
    let realism = Realism::preset(&realism_name).unwrap_or_else(|| panic!("unknown realism {realism_name}"));
    let scene_path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/ilmenau-twin.toml");
    let scene = Scene::from_file(scene_path).unwrap_or_else(|e| panic!("{e}"));
    let sim = Simulator::new(&scene);
    let limits = FlightLimits::default();
    let planned = plan_corpus(&scene, flights, 7, &limits).unwrap_or_else(|e| panic!("{e}"));
    let sampling = Sampling { interval_s: scene.radio.snapshot_interval_s, decimate, max_snapshots: Some(snapshots) };
    let m = sim.receivers().len();

    let in_memory = || {
        let t = Instant::now();
        let mut cfrs = 0usize;
        for p in &planned {
            let flight = Flight::new(p, &scene, &limits).unwrap();
            let synthesis = FlightSynthesis::new(&sim, &flight, &realism, sampling, 7, p.seed).unwrap();
            let n = synthesis.states().len();
            for start in (0..n).step_by(256) {
                cfrs += black_box(synthesis.batch(start..(start + 256).min(n))).len();
            }
        }
        (cfrs, t.elapsed().as_secs_f64())
    };
    let end_to_end = || {
        let dir = tempfile::tempdir().unwrap();
        let settings = SynthSettings {
            flights,
            realism: realism.clone(),
            decimate,
            max_snapshots: Some(snapshots),
            ..SynthSettings::new(scene_path, dir.path().join("corpus"))
        };
        let t = Instant::now();
        let summary = synthesize(&settings, &ProgressBar::hidden()).unwrap();
        let seconds = t.elapsed().as_secs_f64();
        (summary.snapshots_written as usize * m, seconds)
    };
    let (mut mem, mut e2e) = ((0, f64::MAX), (0, f64::MAX));
    for _ in 0..2 {
        let a = in_memory();
        let b = end_to_end();
        assert_eq!(a.0, b.0, "both routes must produce the same CFRs");
        if a.1 < mem.1 {
            mem = a;
        }
        if b.1 < e2e.1 {
            e2e = b;
        }
    }
    let bytes = e2e.0 as f64 * sim.radio().num_subcarriers as f64 * 8.0;
    println!("scene ilmenau-twin, {flights} flights x {snapshots} kept snapshots (decimate {decimate}) x {m} receivers = {} CFRs, realism {realism_name}, {} rayon threads", mem.0, rayon::current_num_threads());
    println!("in memory : {:.3} s = {:.0} CFRs/s", mem.1, mem.0 as f64 / mem.1);
    println!(
        "end to end: {:.3} s = {:.0} CFRs/s ({:.0} MB of CFR written, {:.0} MB/s)",
        e2e.1,
        e2e.0 as f64 / e2e.1,
        bytes / 1e6,
        bytes / 1e6 / e2e.1
    );
    println!("writing share of end-to-end time: {:.1} %", 100.0 * (e2e.1 - mem.1).max(0.0) / e2e.1);
}
