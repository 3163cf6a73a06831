//! The `skysense` binary: parse, run, print the error chain, return an exit code.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = skysense_pipeline::cli::Cli::parse();
    match skysense_pipeline::cli::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error}");
            for cause in error.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            std::process::ExitCode::FAILURE
        }
    }
}
