//! `skysense pretrain`, `train`, `eval` and `sim2real`: the stages of a run described by a run
//! file (see [`crate::run::config`]), into one run folder.

use std::path::PathBuf;

use crate::run::{self, labels::select_labels, report, RunConfig, RunData};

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
pub fn run_stage(args: &RunArgs, stage: Stage) -> anyhow::Result<Option<report::Evaluation>> {
    if (args.table || args.latency) && stage != Stage::Eval {
        anyhow::bail!("--table and --latency belong to `skysense eval`");
    }
    if args.table {
        println!("{}", run::table::merge_tables(&args.out)?);
        return Ok(None);
    }
    let config = args.config.as_deref().expect("clap requires --config without --table");
    let config = RunConfig::from_file(&crate::shipped::resolve(crate::shipped::Kind::Config, config)?)?;
    if let Some(bad) = args.label_curve.iter().find(|f| !(**f > 0.0 && **f <= 1.0)) {
        anyhow::bail!("--label-curve {bad}: label fractions must lie in (0, 1]");
    }
    skysense_learn::threads::set_torch_threads(config.torch_threads)?;
    let use_sources = !args.no_sim;
    run::write_run_header(&config, &args.out, use_sources)?;
    let mut data = RunData::load(&config, &args.out, use_sources)?;
    eprintln!(
        "[run] target: {} snapshots, {} receivers ({}), {} labelled; {} source corpora",
        data.target.snapshots(),
        data.target.receivers.len(),
        data.target.receivers.join(", "),
        data.labels.len(),
        data.sources.len()
    );
    let ssl = match stage {
        Stage::Pretrain | Stage::Sim2Real => run::run_pretrain(&config, &data, &args.out)?,
        Stage::Train | Stage::Eval => None,
    };
    let mut models = match stage {
        Stage::Pretrain => return Ok(None),
        Stage::Train => {
            run::run_train(&config, &data, ssl.as_ref(), &args.out)?;
            return Ok(None);
        }
        Stage::Sim2Real => run::run_train(&config, &data, ssl.as_ref(), &args.out)?,
        Stage::Eval => run::load_trained(&config, &args.out)?,
    };
    let evaluation = run::run_eval(&config, &data, &mut models, &args.out)?;
    if args.latency {
        println!("{}", report::write_latency(&config, &data, &mut models, &args.out)?);
    }
    if stage == Stage::Sim2Real && !args.label_curve.is_empty() {
        let mut points = vec![(config.label_fraction, evaluation.headline_mean_cm())];
        for &fraction in args.label_curve.iter().filter(|f| **f != config.label_fraction) {
            let sub = args.out.join(format!("labels-{fraction}"));
            let swept = RunConfig { label_fraction: fraction, methods: vec![config.methods[0]], ..config.clone() };
            data.labels = select_labels(&data.target.flights, &data.target.train, fraction, config.seed);
            eprintln!("[run] label curve: {fraction} ({} labels) into {}", data.labels.len(), sub.display());
            let mut models = run::run_train(&swept, &data, ssl.as_ref(), &sub)?;
            points.push((fraction, run::run_eval(&swept, &data, &mut models, &sub)?.headline_mean_cm()));
        }
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        report::write_label_curve(&args.out, config.methods[0].name(), &points)?;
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
