//! `skysense demo`, the README's main job: the whole sim-to-real protocol on the shipped scenes
//! and run file ([`crate::shipped`]), from any folder, in a few minutes on 2 CPU cores. It
//! synthesizes a small `ideal` corpus from
//! `scenes/ilmenau-twin.toml` (the source) and a small `measured-like` corpus from
//! `scenes/ilmenau-twin-perturbed.toml` (a stand-in for the measured target), inspects the
//! target, runs `sim2real` with `configs/demo.toml` (SkySense, the discriminative baseline, the
//! DDPM and `physics-guided`, the physics tracker with SkySense's posterior as its prior; a
//! label-fraction curve for SkySense), runs SkySense again with `--no-sim`, and writes
//! `report.md` beside the run folders.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::run::{run_stage, RunArgs, Stage};
use super::synth::progress_bar;
use skysense_learn::atomic::write_bytes;
use skysense_learn::Method;
use skysense_sim::Realism;

use crate::localize::TrackedRuns;
use crate::run::{tracked_estimates_file, Condition, RunConfig};
use crate::synth::{synthesize, SynthSettings};

/// Arguments of `skysense demo`.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Output folder (what an earlier demo left there is replaced).
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Folder holding `ilmenau-twin.toml` and `ilmenau-twin-perturbed.toml` (default: the
    /// shipped scenes, written into `OUT/scenes/` so that the outputs keep what made them).
    #[arg(long)]
    pub scenes: Option<PathBuf>,
    /// Flights of the simulated source corpus. Simulation is cheap (128 flights take about
    /// 20 s) and the learned methods mostly learn their training flights by heart: on an
    /// `ideal` target SkySense gave 10.4 m with 16 flights and 9.4 m with 64 (mean of three
    /// seeds), and on the `measured-like` one 128 flights with 4,000 steps gave 9% less than 64
    /// with 2,000 (two seeds; BENCHMARKS.md).
    #[arg(long, default_value_t = 128)]
    pub flights: usize,
    /// Flights of the `measured-like` target corpus (1% of their training snapshots labelled).
    #[arg(long, default_value_t = 8)]
    pub target_flights: usize,
    /// Kept snapshots per flight.
    #[arg(long, default_value_t = 1000)]
    pub snapshots: usize,
    /// Keep every N-th radio snapshot, so that the UAV moves between kept snapshots.
    #[arg(long, default_value_t = 64)]
    pub decimate: usize,
    /// Added to the seeds of both corpora (source 7, target 1007), for a demo on other flights.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Conditions the learned methods on the physics tracker's estimates (`condition = ["csi",
    /// "physics"]` in the run file), the tracker following every flight whole (`[physics] runs =
    /// "flights"`): it first runs over every snapshot of both corpora, 30-60 ms each on 2
    /// cores, so fewer source flights keep it short. With `--flights 16` SkySense gave 4.0 and
    /// 5.7 m at seeds 0 and 1 against 10.3 m for the default demo (BENCHMARKS.md, issue 18,
    /// twelfth part).
    #[arg(long)]
    pub physics_condition: bool,
    /// Label fractions of the label curve.
    #[arg(long, value_delimiter = ',', default_value = "0.002,0.005,0.01,0.02")]
    pub label_curve: Vec<f64>,
}

fn synth(
    args: &DemoArgs,
    scene: &Path,
    out: &Path,
    flights: usize,
    seed: u64,
    realism: Realism,
    name: &str,
) -> anyhow::Result<()> {
    println!(
        "[demo] skysense synth --scene {} --flights {flights} --seed {seed} --realism {name} --decimate {} --max-snapshots {} --out {}",
        scene.display(),
        args.decimate,
        args.snapshots,
        out.display()
    );
    if out.exists() {
        std::fs::remove_dir_all(out)?;
    }
    let settings = SynthSettings {
        flights,
        seed,
        realism,
        decimate: args.decimate,
        max_snapshots: Some(args.snapshots),
        ..SynthSettings::new(scene, out)
    };
    let summary = synthesize(&settings, &progress_bar(false))?;
    println!("[demo]   {} flights x {} receivers", summary.flights, summary.receivers);
    Ok(())
}

/// Runs `skysense demo`.
pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    let started = std::time::Instant::now();
    std::fs::create_dir_all(&args.out)?;
    let scenes = match &args.scenes {
        Some(folder) => folder.clone(),
        None => crate::shipped::extract_into(&args.out)?.join("scenes"),
    };
    let corpora = args.out.join("corpora");
    synth(
        args,
        &scenes.join("ilmenau-twin.toml"),
        &corpora.join("sim"),
        args.flights,
        7 + args.seed,
        Realism::ideal(),
        "ideal",
    )?;
    synth(
        args,
        &scenes.join("ilmenau-twin-perturbed.toml"),
        &corpora.join("target"),
        args.target_flights,
        1007 + args.seed,
        Realism::measured_like(),
        "measured-like",
    )?;
    println!("[demo] skysense inspect {}:", corpora.join("target").display());
    print!("{}", super::inspect::describe(&corpora.join("target"))?);

    let run_file = args.out.join("run.toml");
    let demo_run = crate::shipped::text(crate::shipped::Kind::Config, "demo").expect("configs/demo.toml is shipped");
    let demo_run = physics_scene_in(demo_run, &scenes)?;
    write_bytes(&run_file, demo_run.as_bytes())?;
    let mut config = RunConfig::from_file(&run_file)?;
    if args.physics_condition {
        config.condition = vec![Condition::Csi, Condition::Physics];
        config.physics.runs = TrackedRuns::Flights;
        write_bytes(&run_file, toml::to_string(&config)?.as_bytes())?;
    }
    let with_sim = args.out.join("run");
    println!(
        "[demo] skysense sim2real --config {} --out {} --label-curve {:?}",
        run_file.display(),
        with_sim.display(),
        args.label_curve
    );
    let stage = |config: &Path, out: &Path, no_sim: bool, label_curve: Vec<f64>| {
        let args =
            RunArgs { config: Some(config.into()), out: out.into(), no_sim, label_curve, table: false, latency: false };
        run_stage(&args, Stage::Sim2Real)?.ok_or_else(|| anyhow::anyhow!("sim2real evaluates"))
    };
    let main = stage(&run_file, &with_sim, false, args.label_curve.clone())?;

    let only_skysense = RunConfig { methods: vec![Method::Skysense], ..config.clone() };
    let no_sim_file = args.out.join("run-no-sim.toml");
    write_bytes(&no_sim_file, toml::to_string(&only_skysense)?.as_bytes())?;
    let without_sim = args.out.join("run-no-sim");
    // The target's tracked estimates are the same in both runs.
    let (tracked, copy) =
        (tracked_estimates_file(&with_sim, "target", 0), tracked_estimates_file(&without_sim, "target", 0));
    if tracked.is_file() {
        std::fs::create_dir_all(copy.parent().expect("a file in the run's features folder"))?;
        std::fs::copy(&tracked, &copy)?;
    }
    println!("[demo] skysense sim2real --config {} --out {} --no-sim", no_sim_file.display(), without_sim.display());
    let target_only = stage(&no_sim_file, &without_sim, true, Vec::new())?;

    let mut report = String::from("# SkySense demo\n\n");
    let guided = main
        .results
        .iter()
        .find(|r| r.method == Method::PhysicsGuided)
        .map(|r| {
            format!(
                " The physics tracker with SkySense's posterior as its prior (`physics-guided`): {:.1} cm.",
                r.stats.mean_cm
            )
        })
        .unwrap_or_default();
    let _ = writeln!(report, "Source: `ideal` corpus from `ilmenau-twin`; target: `measured-like` corpus from `ilmenau-twin-perturbed`; {} of the target's training snapshots labelled.\n", config.label_fraction);
    report.push_str(&std::fs::read_to_string(with_sim.join("report/table.md"))?);
    let (with, reference) = (main.headline(), &main.mean_predictor);
    let with_parts = |s: &crate::eval::ErrorStats| {
        format!("{:.1} cm (horizontal {:.1}, vertical {:.1})", s.mean_cm, s.horizontal_mean_cm, s.vertical_mean_cm)
    };
    let _ = writeln!(
        report,
        "\nSkySense fusion, mean 3D error: {} with simulated pre-training, {:.1} cm without (`--no-sim`); \
         every test point at the mean labelled position: {}.{guided}\n",
        with_parts(with),
        target_only.headline_mean_cm(),
        with_parts(reference)
    );
    report.push_str("Plots: `run/report/error_cdf.png`, `run/report/label_curve.png`, `run/report/steps.png`, `run/report/top_view.png`.\n");
    write_bytes(&args.out.join("report.md"), report.as_bytes())?;
    println!("{}", main.summary);
    println!(
        "[demo] SkySense fusion: {} with simulated pre-training, {:.1} cm without; the mean labelled position: {}",
        with_parts(with),
        target_only.headline_mean_cm(),
        with_parts(reference)
    );
    println!(
        "[demo] done in {:.0} s; report: {}",
        started.elapsed().as_secs_f64(),
        args.out.join("report.md").display()
    );
    Ok(())
}

/// The line of the shipped demo run file that names the physics localizer's scene, relative to
/// the demo's output folder (where the shipped scenes are extracted).
const SHIPPED_PHYSICS_SCENE: &str = "scene = \"scenes/ilmenau-twin.toml\"";

/// The demo run file `text` with its physics scene (the shipped file's, relative to the output
/// folder) replaced by the absolute path of the one in `scenes`, so that `--scenes` holds.
fn physics_scene_in(text: &str, scenes: &Path) -> anyhow::Result<String> {
    if !text.contains(SHIPPED_PHYSICS_SCENE) {
        anyhow::bail!("the demo run file lacks its line `{SHIPPED_PHYSICS_SCENE}`");
    }
    let scene = std::path::absolute(scenes.join("ilmenau-twin.toml"))?;
    Ok(text.replace(SHIPPED_PHYSICS_SCENE, &format!("scene = {:?}", scene.display().to_string())))
}
