//! `skysense paths`: every path the simulator finds, per receiver, for a UAV at one point or at
//! every state of a file; how users debug scenes and compare the simulator with other ray
//! tracers.

use std::path::PathBuf;

use anyhow::{bail, Context};
use rayon::prelude::*;
use skysense_sim::{Scene, Simulator, SionnaPaths, TargetState, Vec3};

use super::targets::read_targets;

/// Arguments of `skysense paths`.
#[derive(Debug, clap::Args)]
pub struct PathsArgs {
    /// Scene file (TOML; `scene = "file.xml"` in it loads a Sionna RT / Mitsuba 3 scene), or
    /// the name of a shipped scene (`open-field`).
    #[arg(long)]
    pub scene: PathBuf,
    /// UAV position X,Y,Z in metres (ENU).
    #[arg(long, allow_hyphen_values = true, required_unless_present = "targets", conflicts_with = "targets")]
    pub target: Option<String>,
    /// Many UAV states in one process: a CSV or NumPy `.npy` file of rows x,y,z (m) or
    /// x,y,z,vx,vy,vz (m, m/s). The answers come in the file's order: a JSON array with
    /// `--json`, one listing after another without.
    #[arg(long)]
    pub targets: Option<PathBuf>,
    /// UAV velocity VX,VY,VZ in m/s (for `--target`, and for rows of `--targets` without one).
    #[arg(long, allow_hyphen_values = true, default_value = "0,0,0")]
    pub velocity: String,
    /// Print JSON close to Sionna RT's `Paths` instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Parses `X,Y,Z` into a vector, naming the flag on error.
pub fn parse_xyz(flag: &str, text: &str) -> anyhow::Result<Vec3> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [x, y, z] = parts.as_slice() else { bail!("--{flag} {text:?}: expected three comma-separated numbers X,Y,Z") };
    let number = |s: &str| -> anyhow::Result<f64> {
        let v: f64 = s.parse().with_context(|| format!("--{flag} {text:?}: {s:?} is not a number"))?;
        if !v.is_finite() {
            bail!("--{flag} {text:?}: {s:?} is not finite");
        }
        Ok(v)
    };
    Ok(Vec3::new(number(x)?, number(y)?, number(z)?))
}

/// Runs `skysense paths`: the text listing of `Simulator::report`, or with `--json` one object
/// close to Sionna RT's `Paths` ([`SionnaPaths`], documented in `skysense_sim::paths::sionna`):
/// per receiver, arrays over paths of `a` (complex gain `[re, im]`), `tau` (s), `doppler`
/// (Hz), `theta_t`, `phi_t`, `theta_r`, `phi_r` (rad; zenith from +z, azimuth from +x towards
/// +y), `kind`, and `interactions` / `vertices` (m) of shape (max_depth, P) and
/// (max_depth, P, 3), with `"none"` and zeros past a path's last interaction.
pub fn run(args: &PathsArgs) -> anyhow::Result<()> {
    let velocity = parse_xyz("velocity", &args.velocity)?;
    let states = match (&args.target, &args.targets) {
        (Some(target), _) => vec![TargetState { position: parse_xyz("target", target)?, velocity }],
        (None, Some(file)) => read_targets(file, velocity)?,
        (None, None) => bail!("give --target X,Y,Z or --targets FILE"),
    };
    let scene = Scene::from_file(crate::shipped::resolve(crate::shipped::Kind::Scene, &args.scene)?)?;
    let sim = Simulator::new(&scene);
    let text = match (args.json, args.targets.is_some()) {
        (true, false) => serde_json::to_string_pretty(&SionnaPaths::new(&sim, &states[0]))? + "\n",
        (true, true) => {
            let all: Vec<SionnaPaths> = states.par_iter().map(|s| SionnaPaths::new(&sim, s)).collect();
            serde_json::to_string_pretty(&all)? + "\n"
        }
        (false, _) => {
            let reports: Vec<String> = states.par_iter().map(|s| sim.report(s).to_string()).collect();
            reports.join("\n")
        }
    };
    print!("{text}");
    Ok(())
}
