//! `skysense bound`: the position bound over a scene's flight region, per altitude and per set
//! of terms, as `bound.json` and `bound.png` in the output folder.

use std::path::PathBuf;
use std::str::FromStr;

use anyhow::Context;
use skysense_sim::{Scene, Simulator, Vec3, Window};

use crate::bound_map::{BoundMap, MapSettings, MapTerms};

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
    /// phases known); each optionally over a window of snapshots of the flying UAV, `+track`
    /// (constant velocity, new amplitudes every snapshot) or `+doppler` (constant velocity and
    /// amplitudes: the Doppler informs); comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        value_parser = MapTerms::from_str,
        default_value = "direct,bounces,scene,direct+doppler,scene+doppler"
    )]
    pub terms: Vec<MapTerms>,
    /// Cells per horizontal axis of the flight region.
    #[arg(long, default_value_t = 24)]
    pub grid: usize,
    /// Snapshots integrated per fix by a hovering UAV (terms without a window).
    #[arg(long, default_value_t = 1)]
    pub snapshots: usize,
    /// Snapshots of the window of `+track` and `+doppler` terms.
    #[arg(long, default_value_t = 8)]
    pub window: usize,
    /// Their interval (s); default: the scene's snapshot interval.
    #[arg(long)]
    pub window_interval_s: Option<f64>,
    /// The UAV's velocity (m/s, East, North, Up) in every cell for `+track` and `+doppler`.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, default_value = "5,0,0")]
    pub velocity: Vec<f64>,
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
    let &[vx, vy, vz] = &args.velocity[..] else {
        anyhow::bail!("--velocity: 3 components (East, North, Up) in m/s, got {}", args.velocity.len());
    };
    let interval_s = args.window_interval_s.unwrap_or(scene.radio.snapshot_interval_s);
    let settings = MapSettings {
        grid: args.grid,
        snapshots: args.snapshots,
        window: Window { snapshots: args.window, interval_s },
        velocity_mps: Vec3::new(vx, vy, vz),
    };
    let sim = Simulator::new(&scene);
    std::fs::create_dir_all(&args.out).with_context(|| format!("{}: cannot create", args.out.display()))?;
    let map = BoundMap::compute(&sim, &altitudes, &args.terms, &settings, |done, total| {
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
