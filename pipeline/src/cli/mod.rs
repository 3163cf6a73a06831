//! The `skysense` command line: flags are parsed into typed values here, resolved into validated
//! settings, and handed to the library.

mod bound;
mod demo;
mod features;
mod inspect;
mod paths;
pub mod run;
pub mod stress;
mod synth;
mod targets;

use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Parser, Subcommand};
use skysense_dsp::Named;

pub use inspect::describe;

/// SkySense: simulation-in-the-loop UAV localization for multi-static ISAC networks.
#[derive(Debug, Parser)]
#[command(name = "skysense", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print what a channel/target file or a scenario directory holds.
    Inspect(inspect::InspectArgs),
    /// Run the front end over a corpus directory and write one features file.
    Features(features::FeaturesArgs),
    /// Print every path the simulator finds, per receiver, for a UAV at one point or at each
    /// state of a file.
    Paths(paths::PathsArgs),
    /// Map the position bound over a scene's flight region: from the direct echoes alone, with
    /// the UAV's bounces, and with the scene's gains and phases known.
    Bound(bound::BoundArgs),
    /// Stage I of a run: self-supervised pre-training on unlabelled frames.
    Pretrain(run::RunArgs),
    /// Stage II of a run: consistency training with labels (after `pretrain`, if it ran).
    Train(run::RunArgs),
    /// Evaluate a run's model on the target's test split and write the report.
    Eval(run::RunArgs),
    /// The whole sim-to-real protocol: pretrain, train on simulated corpora, fine-tune on the
    /// target's few labels, evaluate.
    Sim2real(run::RunArgs),
    /// Synthesize a corpus (flights x receivers) in the real dataset's layout, or merge shards.
    Synth(synth::SynthArgs),
    /// The main job: make a small corpus, inspect it and compute its features.
    Demo(demo::DemoArgs),
    /// Sweep one knob of a scene (SNR, bandwidth, geometry, an outlier receiver, receiver
    /// subsets) and compare the methods' errors with the bound.
    Stress(stress::StressArgs),
}

/// The flag parser of a [`Named`] enum: accepts its names and lists them in `--help`.
fn named<T: Named + Clone + Send + Sync>() -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(T::names()).map(|name| T::parse(&name).expect("a name the parser accepted"))
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Inspect(args) => inspect::run(&args),
        Command::Features(args) => features::run(&args),
        Command::Paths(args) => paths::run(&args),
        Command::Bound(args) => bound::run(&args),
        Command::Pretrain(args) => run::run(&args, run::Stage::Pretrain),
        Command::Train(args) => run::run(&args, run::Stage::Train),
        Command::Eval(args) => run::run(&args, run::Stage::Eval),
        Command::Sim2real(args) => run::run(&args, run::Stage::Sim2Real),
        Command::Synth(args) => synth::run(&args),
        Command::Demo(args) => demo::run(&args),
        Command::Stress(args) => stress::run(&args),
    }
}
