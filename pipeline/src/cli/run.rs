//! `skysense pretrain`, `train`, `eval` and `sim2real`: the stages of a run described by a run
//! file (see [`crate::run::RunConfig`]), into one run folder ([`crate::run::Run`]).

use std::path::PathBuf;

use crate::run::{Evaluation, Run, RunConfig, RunError};

/// Arguments shared by the run commands.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The run file (TOML), or the name of a shipped one (`demo`, `benchmark`).
    #[arg(long, required_unless_present = "table")]
    pub config: Option<PathBuf>,
    /// The run folder (created; earlier outputs of the same names are replaced). With `--table`,
    /// the parent folder of several runs.
    #[arg(long)]
    pub out: PathBuf,
    /// Leave the simulated corpora out: the target-only result, to measure sim pre-training's gain.
    #[arg(long)]
    pub no_sim: bool,
    /// sim2real only: also train and evaluate the run's first method at these label fractions
    /// (stage I is shared, since it uses no labels) and plot its mean error against label fraction.
    #[arg(long, value_delimiter = ',')]
    pub label_curve: Vec<f64>,
    /// eval only: instead of evaluating, gather the runs in the folders below `--out` into the
    /// paper's table (`table.md`, `table.json` in `--out`).
    #[arg(long)]
    pub table: bool,
    /// eval only: also time inference per sample (batch 1 and 1,024, every step count) into
    /// `report/latency.json`.
    #[arg(long)]
    pub latency: bool,
}

/// Which part of a run to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Stage I only.
    Pretrain,
    /// Stage II (using the folder's stage I checkpoint if present).
    Train,
    /// Evaluation of the folder's stage II checkpoint.
    Eval,
    /// Everything.
    Sim2Real,
}

/// Runs `stage` of the run in `args`; returns the evaluation where one ran.
pub fn run_stage(args: &RunArgs, stage: Stage) -> anyhow::Result<Option<Evaluation>> {
    if (args.table || args.latency) && stage != Stage::Eval {
        anyhow::bail!("--table and --latency belong to `skysense eval`");
    }
    if args.table {
        println!("{}", Run::merge_tables(&args.out)?);
        return Ok(None);
    }
    let config = args.config.as_deref().expect("clap requires --config without --table");
    let config = RunConfig::from_file(&crate::shipped::resolve(crate::shipped::Kind::Config, config)?)?;
    if let Some(bad) = args.label_curve.iter().find(|f| !(**f > 0.0 && **f <= 1.0)) {
        anyhow::bail!("--label-curve {bad}: label fractions must lie in (0, 1]");
    }
    if !args.label_curve.is_empty() && config.conditions_on_labels() {
        return Err(RunError::AnchoredLabelCurve.into());
    }
    let mut run = Run::open(config, &args.out, !args.no_sim)?;
    match stage {
        Stage::Pretrain => {
            run.pretrain()?;
            return Ok(None);
        }
        Stage::Train => {
            run.train()?;
            return Ok(None);
        }
        Stage::Sim2Real => {
            run.pretrain()?;
            run.train()?;
        }
        Stage::Eval => run.load_trained()?,
    }
    let evaluation = run.evaluate()?;
    if args.latency {
        println!("{}", run.latency()?);
    }
    if stage == Stage::Sim2Real && !args.label_curve.is_empty() {
        run.label_curve(&args.label_curve, &evaluation)?;
    }
    Ok(Some(evaluation))
}

/// Runs `skysense pretrain|train|eval|sim2real`, printing the evaluation's summary.
pub fn run(args: &RunArgs, stage: Stage) -> anyhow::Result<()> {
    if let Some(evaluation) = run_stage(args, stage)? {
        println!("{}", evaluation.summary);
    }
    println!("run folder: {}", args.out.display());
    Ok(())
}
