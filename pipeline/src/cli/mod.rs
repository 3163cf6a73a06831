//! The `skysense` command line: flags are parsed into typed values here, resolved into validated
//! settings, and handed to the library.

mod demo;
mod features;
mod inspect;
mod paths;

use clap::{Parser, Subcommand};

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
    /// Print every path the simulator finds for a UAV at one point, per receiver.
    Paths(paths::PathsArgs),
    /// The main job: make a small corpus, inspect it and compute its features.
    Demo(demo::DemoArgs),
}

/// Runs the parsed command.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Inspect(args) => inspect::run(&args),
        Command::Features(args) => features::run(&args),
        Command::Paths(args) => paths::run(&args),
        Command::Demo(args) => demo::run(&args),
    }
}
