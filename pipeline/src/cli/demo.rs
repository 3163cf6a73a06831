//! `skysense demo`, the README's main job: synthesizes a small corpus on `ilmenau-twin` with
//! `skysense synth` (4 flights, decimated so that the UAV moves, ideal hardware so the check
//! below reads plainly), inspects it, and runs the front end over it, checking that the echo's
//! CIR peak after clutter suppression sits at the tap its stored bistatic delay predicts.

use std::path::PathBuf;

use anyhow::Context;

use super::inspect::describe;
use super::synth::progress_bar;
use crate::dataset::{scan_scenarios, ChannelFile};
use crate::features::{write_features, Features};
use crate::frontend::{ClutterKind, FrontEndConfig};
use crate::synth::{synthesize, SynthSettings};
use skysense_sim::Realism;

/// Arguments of `skysense demo`.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Output folder (its `corpus` and features file are replaced).
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Scene file.
    #[arg(long, default_value = "scenes/ilmenau-twin.toml")]
    pub scene: PathBuf,
    /// Flights.
    #[arg(long, default_value_t = 4)]
    pub flights: usize,
    /// Kept snapshots per flight.
    #[arg(long, default_value_t = 2000)]
    pub snapshots: usize,
    /// Keep every N-th radio snapshot.
    #[arg(long, default_value_t = 16)]
    pub decimate: usize,
}

/// Runs `skysense demo`.
pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    let corpus = args.out.join("corpus");
    if corpus.exists() {
        std::fs::remove_dir_all(&corpus)?;
    }
    let settings = SynthSettings {
        flights: args.flights,
        realism: Realism::ideal(),
        decimate: args.decimate,
        max_snapshots: Some(args.snapshots),
        ..SynthSettings::new(&args.scene, &corpus)
    };
    println!(
        "[demo] skysense synth --scene {} --flights {} --realism ideal --decimate {} --max-snapshots {} --out {}",
        args.scene.display(),
        args.flights,
        args.decimate,
        args.snapshots,
        corpus.display()
    );
    let summary = synthesize(&settings, &progress_bar(false))?;
    println!("[demo] wrote {} flights x {} receivers; manifest {}", summary.flights, summary.receivers, summary.manifest.display());
    println!("[demo] inspect:");
    print!("{}", describe(&corpus)?);
    let config = FrontEndConfig { taps: 128, clutter: ClutterKind::Mean, window: 64, ..Default::default() };
    let features_path = args.out.join("features.h5");
    let features_summary = write_features(&corpus, &features_path, &config, true)?;
    let d = features_summary.feature_len;
    println!(
        "[demo] features: {} ({} receivers, {} snapshots, d = {d})",
        features_summary.path.display(),
        features_summary.receivers.len(),
        features_summary.snapshots
    );
    let features = Features::read(&features_path)?;
    let first = scan_scenarios(&corpus)?.into_iter().next().context("the corpus has no scenario")?;
    let radio = skysense_sim::Scene::from_file(&args.scene)?.radio;
    let tap_s = 1.0 / (radio.num_subcarriers as f64 * radio.subcarrier_spacing_hz);
    for (r, files) in first.receivers.iter().enumerate() {
        let channel = ChannelFile::open(&files.channel)?;
        let i = channel.shape().snapshots / 2;
        let row = &features.data[(r * features.snapshots() + i) * d..][..config.taps];
        let peak = (0..config.taps).max_by(|&a, &b| row[a].total_cmp(&row[b])).unwrap_or(0);
        let expected = channel.delays()?[i] / tap_s;
        println!(
            "[demo] {} {}: echo CIR peak at tap {peak}, bistatic delay predicts tap {expected:.2}",
            first.name, files.receiver
        );
    }
    println!("[demo] done; outputs in {}", args.out.display());
    Ok(())
}
