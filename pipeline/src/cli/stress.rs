//! `skysense stress`: sweep one knob of a scene and compare the methods with the bound.

use std::path::PathBuf;

use super::named;
use crate::shipped::{self, Kind};
use crate::stress::{run_stress, Knob, StressConfig, StressSettings};

/// Arguments of `skysense stress`.
#[derive(Debug, clap::Args)]
pub struct StressArgs {
    /// Scene file (TOML) whose knob is swept, or the name of a shipped scene (`ilmenau-twin`).
    #[arg(long)]
    pub scene: PathBuf,
    /// The knob: snr (dB), bandwidth (used subcarriers), geometry (receiver spread t, 0
    /// collinear, 1 the scene's), outlier (one receiver's position error, m), receivers (test-time
    /// subsets such as RX0+RX2, or `all`).
    #[arg(long, value_parser = named::<Knob>())]
    pub knob: Knob,
    /// Comma-separated values of the knob, e.g. 0,10,20,30.
    #[arg(long, value_delimiter = ',', required = true, allow_hyphen_values = true)]
    pub values: Vec<String>,
    /// Stress file: corpus sizes, fusions, outlier and ambiguity settings, and the [run] table
    /// (see configs/stress.toml), or the name of a shipped one (`stress`).
    #[arg(long)]
    pub config: PathBuf,
    /// Output folder (must be new or empty).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `skysense stress`.
pub fn run(args: &StressArgs) -> anyhow::Result<()> {
    let config = StressConfig::from_file(&shipped::resolve(Kind::Config, &args.config)?)?;
    let scene = shipped::resolve(Kind::Scene, &args.scene)?;
    let settings =
        StressSettings { scene, knob: args.knob, values: args.values.clone(), config, out: args.out.clone() };
    let (_, table) = run_stress(&settings)?;
    print!("{table}");
    println!("report: {}", args.out.display());
    Ok(())
}
