//! `skysense bound`: the position bound over a scene's flight region, per altitude and per set
//! of echo terms, as `bound.json` and `bound.png` in the output folder.

use std::path::PathBuf;

use anyhow::Context;
use skysense_sim::{EchoTerms, Scene, Simulator};

use super::named;
use crate::bound_map::BoundMap;

/// Arguments of `skysense bound`.
#[derive(Debug, clap::Args)]
pub struct BoundArgs {
    /// Scene file (TOML), or the name of a shipped scene (`ilmenau-twin`).
    #[arg(long)]
    pub scene: PathBuf,
    /// Altitudes (m), comma-separated; default: the flight region's nominal altitudes, else its
    /// middle.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub altitudes: Vec<f64>,
    /// Which knowledge of the UAV's echo: `direct` (the direct echo, its amplitude unknown),
    /// `bounces` (every UAV path, amplitudes unknown), `scene` (the scene's relative gains and
    /// phases known), comma-separated.
    #[arg(long, value_delimiter = ',', value_parser = named::<EchoTerms>(), default_value = "direct,bounces,scene")]
    pub terms: Vec<EchoTerms>,
    /// Cells per horizontal axis of the flight region.
    #[arg(long, default_value_t = 24)]
    pub grid: usize,
    /// Snapshots integrated per fix.
    #[arg(long, default_value_t = 1)]
    pub snapshots: usize,
    /// Output folder (created; `bound.json` and `bound.png` in it are replaced).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `skysense bound`.
pub fn run(args: &BoundArgs) -> anyhow::Result<()> {
    let scene = Scene::from_file(crate::shipped::resolve(crate::shipped::Kind::Scene, &args.scene)?)?;
    let region = &scene.flight;
    let altitudes = match (&args.altitudes[..], &region.altitudes_m[..]) {
        ([], []) => vec![0.5 * (region.min.z + region.max.z)],
        ([], nominal) => nominal.to_vec(),
        (given, _) => given.to_vec(),
    };
    let sim = Simulator::new(&scene);
    std::fs::create_dir_all(&args.out).with_context(|| format!("{}: cannot create", args.out.display()))?;
    let map = BoundMap::compute(&sim, &altitudes, &args.terms, args.grid, args.snapshots, |done, total| {
        eprintln!("[bound] {done}/{total} planes");
    })?;
    map.write_json(&args.out.join("bound.json"))?;
    let png = map.write_png(&args.out.join("bound.png"))?;
    for plane in &map.planes {
        let (median, bounded) = BoundMap::summary(plane);
        let median = median.map_or("unbounded".to_string(), |m| format!("median {m:.3} m"));
        println!(
            "z = {} m, {:<8} {median}, bounded in {:.0} % of the cells",
            plane.altitude_m,
            plane.terms,
            100.0 * bounded
        );
    }
    println!("wrote {} and {}", args.out.join("bound.json").display(), png.display());
    Ok(())
}
