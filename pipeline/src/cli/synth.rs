//! `skysense synth`: a synthetic corpus in the real dataset's layout, or `--merge` of shards.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};
use skysense_sim::Realism;

use crate::synth::{merge, synthesize, Shard, SynthSettings};

/// Arguments of `skysense synth`.
#[derive(Debug, clap::Args)]
pub struct SynthArgs {
    /// Scene file (TOML) or the name of a shipped scene (`ilmenau-twin`); required unless --merge.
    #[arg(long, required_unless_present = "merge")]
    pub scene: Option<PathBuf>,
    /// Flights of the whole corpus (all shards).
    #[arg(long, default_value_t = 24)]
    pub flights: usize,
    /// Corpus seed.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Output folder (resumed if it holds an unfinished run of the same corpus).
    #[arg(long)]
    pub out: PathBuf,
    /// Realism: a preset (`ideal`, `measured-like`: impairments, moving clutter and label
    /// noise), or a JSON file holding every knob, as a corpus' `manifest.json` stores it
    /// (`corpus.realism`; e.g. `measured-like` with no movers in its `clutter`).
    #[arg(long, default_value = "measured-like")]
    pub realism: String,
    /// Keep every N-th snapshot.
    #[arg(long, default_value_t = 1)]
    pub decimate: usize,
    /// Cap on kept snapshots per flight.
    #[arg(long)]
    pub max_snapshots: Option<usize>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Write only shard i of n (0-based, flights with index = i mod n).
    #[arg(long, default_value = "0/1")]
    pub shard: Shard,
    /// Join the shard manifests in --out (and in SOURCES, whose files are copied) into manifest.json.
    #[arg(long)]
    pub merge: bool,
    /// Folders of shards to merge into --out.
    #[arg(requires = "merge")]
    pub sources: Vec<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl SynthArgs {
    /// The library settings these flags ask for (with `scene` present).
    pub fn settings(&self, scene: PathBuf) -> anyhow::Result<SynthSettings> {
        let realism = match Realism::preset(&self.realism) {
            Some(preset) => preset,
            None => realism_file(&self.realism)?,
        };
        Ok(SynthSettings {
            flights: self.flights,
            seed: self.seed,
            realism,
            decimate: self.decimate,
            max_snapshots: self.max_snapshots,
            threads: self.threads,
            shard: self.shard,
            ..SynthSettings::new(scene, self.out.clone())
        })
    }
}

/// The realism in the JSON file `path` (`--realism FILE`), checked like a preset's knobs.
fn realism_file(path: &str) -> anyhow::Result<Realism> {
    let text = std::fs::read_to_string(path).with_context(|| {
        format!("--realism `{path}`: neither a preset ({}) nor a readable file", Realism::PRESETS.join(", "))
    })?;
    let realism: Realism = serde_json::from_str(&text)
        .with_context(|| format!("{path}: not a realism (every knob, as manifest.json stores it)"))?;
    if let Some((field, value)) = realism.invalid_field() {
        anyhow::bail!("{path}: realism `{field}` = {value} is out of range");
    }
    Ok(realism)
}

/// A progress bar of kept snapshots with rate and time left on stderr, or a hidden one.
pub(super) fn progress_bar(quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr_with_hz(4));
    let style = ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {bar:30} {pos}/{len} snapshots, {rate}, {eta} left  {msg}",
    )
    .expect("a valid template")
    .with_key("rate", |state: &ProgressState, w: &mut dyn std::fmt::Write| {
        let _ = write!(w, "{:.0} snapshots/s", state.per_sec());
    });
    bar.set_style(style);
    bar.enable_steady_tick(Duration::from_millis(250));
    bar
}

/// Runs `skysense synth`.
pub fn run(args: &SynthArgs) -> anyhow::Result<()> {
    if args.merge {
        let merged = merge(&args.out, &args.sources)?;
        println!("merged {} flights into {}", merged.flights.len(), args.out.join("manifest.json").display());
        return Ok(());
    }
    let scene = args.scene.clone().context("--scene is required")?;
    let settings = args.settings(crate::shipped::resolve(crate::shipped::Kind::Scene, &scene)?)?;
    let bar = progress_bar(args.quiet);
    let summary = synthesize(&settings, &bar)?;
    println!(
        "wrote {} flights x {} receivers ({} kept from an earlier run, {} snapshots now) to {}; manifest {}",
        summary.flights,
        summary.receivers,
        summary.resumed,
        summary.snapshots_written,
        settings.out.display(),
        summary.manifest.display()
    );
    Ok(())
}
