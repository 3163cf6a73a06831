//! The cost of removing the receivers' clock delay (`[physics.timing]`) against the frames made
//! without it, in one process on the same machine.
//!
//! `cargo run --release -p skysense-pipeline --example bench_clock [-- SNAPSHOTS]` (default
//! 1000 kept snapshots, every 64th radio snapshot, one `measured-like` flight of
//! `scenes/ilmenau-twin.toml`, 3 receivers, K = 1280). Times [`scene_frames`] over the whole
//! flight with `reference = "none"`, `"flight"` and `"scene"` (a line over the flight), each
//! three times, alternating; the fastest of each counts. Prints milliseconds per snapshot and
//! the ratios to `none`.

use std::time::Instant;

use indicatif::ProgressBar;
use skysense_dsp::frontend::AlignKind;
use skysense_pipeline::dataset::scan_scenarios;
use skysense_pipeline::localize::{receiver_slots, scene_frames, ClockReference, PhysicsConfig, TimingConfig};
use skysense_pipeline::synth::{synthesize, SynthSettings};
use skysense_sim::{DirectLocalizer, Realism, Scene, Simulator};

fn main() {
    let snapshots: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(1000);
    let scene_path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/ilmenau-twin.toml");
    let dir = tempfile::tempdir().unwrap();
    let synth = SynthSettings {
        flights: 1,
        seed: 7,
        realism: Realism::measured_like(),
        decimate: 64,
        max_snapshots: Some(snapshots),
        ..SynthSettings::new(scene_path, dir.path().join("corpus"))
    };
    synthesize(&synth, &ProgressBar::hidden()).unwrap_or_else(|e| panic!("{e}"));
    let scenario = scan_scenarios(&synth.out).unwrap().remove(0);
    let channels = scenario.open_channels().unwrap();
    let sim = Simulator::new(&Scene::from_file(scene_path).unwrap_or_else(|e| panic!("{e}")));
    let slots = receiver_slots(&sim, &scenario.receiver_names()).unwrap();
    let everyone: Vec<usize> = (0..channels.len()).collect();
    let n = channels[0].shape().snapshots;
    let base = PhysicsConfig { align: AlignKind::Static, ..PhysicsConfig::default() };
    let localizer = DirectLocalizer::new(&sim, base.localizer);
    let references = [ClockReference::None, ClockReference::Flight, ClockReference::Scene];
    let mut best = [f64::INFINITY; 3];
    for _ in 0..3 {
        for (reference, best) in references.iter().zip(&mut best) {
            let timing = TimingConfig { reference: *reference, ..TimingConfig::default() };
            let config = PhysicsConfig { timing, ..base.clone() };
            let t = Instant::now();
            let frames = scene_frames(&localizer, None, &slots, &channels, &everyone, &config, 0..n).unwrap();
            *best = best.min(t.elapsed().as_secs_f64());
            assert_eq!(frames.len(), n);
        }
    }
    println!("{n} snapshots x {} receivers", channels.len());
    for (reference, seconds) in references.iter().zip(best) {
        println!(
            "reference {:6}: {:7.3} ms per snapshot, {:.2}x none",
            format!("{reference:?}").to_lowercase(),
            seconds * 1e3 / n as f64,
            seconds / best[0]
        );
    }
}
