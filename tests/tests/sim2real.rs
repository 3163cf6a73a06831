//! `skysense sim2real` end to end on tiny synthesized corpora: every report file exists and
//! parses, and the errors are finite and below those of predicting the mean labelled position.
//! The target is a second synthesis of the source's flights (same scene and seed), so a model
//! that learned the source can place the target's test frames: this checks the pipeline's
//! plumbing (features, labels, split, training, fusion, report), not sim-to-real transfer.

use std::path::Path;

use skysense_learn::Method;
use skysense_pipeline::cli::run::{run_stage, RunArgs, Stage};
use skysense_pipeline::eval::MethodResult;
use skysense_pipeline::synth::{synthesize, SynthSettings};
use skysense_sim::Realism;

use crate::util::{record, seed, tempdir, torch_threads};

fn corpus(out: &Path, flights: usize, seed: u64) {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/ilmenau-twin.toml");
    let settings =
        SynthSettings { flights, seed, realism: Realism::ideal(), decimate: 128, ..SynthSettings::new(scene, out) };
    synthesize(&settings, &indicatif::ProgressBar::hidden()).unwrap();
}

const RUN: &str = r#"
source = ["sim"]
target = ["target"]
label_fraction = 0.05
seed = 3
methods = ["skysense", "discriminative", "classical"]
[frontend]
taps = 64
clutter = "mean"
window = 32
[pretrain]
steps = 40
segments = 4
segment_len = 16
[train]
source_steps = 1500
target_steps = 60
batch_size = 64
[eval]
steps = [1, 2]
hypotheses = 4
[model.train]
lr_encoder = 1e-3
"#;

/// The run file of these tests: `RUN` with a tiny model, the test process's seed offset and
/// libtorch threads.
fn run_file() -> String {
    let run = RUN.replace("seed = 3\n", &format!("seed = {}\ntorch_threads = {}\n", seed(3), torch_threads()));
    format!("{run}{}", crate::util::tiny_model_toml(64))
}

#[test]
fn sim2real_writes_a_report_that_beats_the_mean_position() {
    let dir = tempdir();
    corpus(&dir.path().join("sim"), 6, seed(11));
    corpus(&dir.path().join("target"), 6, seed(11));
    std::fs::write(dir.path().join("run.toml"), run_file()).unwrap();
    let out = dir.path().join("run");
    let args = RunArgs {
        config: Some(dir.path().join("run.toml")),
        out: out.clone(),
        no_sim: false,
        label_curve: vec![0.1],
        table: false,
        latency: false,
    };
    let evaluation = run_stage(&args, Stage::Sim2Real).unwrap().expect("sim2real evaluates");
    eprintln!("{}", evaluation.summary);

    let report = out.join("report");
    let metrics: Vec<MethodResult> =
        serde_json::from_str(&std::fs::read_to_string(report.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(
        metrics.len(),
        4 * 2 + 4 + 1,
        "skysense: 4 views x 2 step counts; discriminative: 4 views; classical: fusion"
    );
    let table: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("table.json")).unwrap()).unwrap();
    assert_eq!(table["rows"].as_array().unwrap().len(), 3);
    let classical = metrics.iter().find(|r| r.method == Method::Classical).unwrap();
    assert_eq!((classical.view.as_str(), classical.backbone.as_str()), ("fusion", "-"));
    assert!(std::fs::read_to_string(report.join("table.md")).unwrap().contains("| mlp | skysense |"));
    for png in ["error_cdf.png", "steps.png", "top_view.png", "label_curve.png"] {
        let bytes = std::fs::read(report.join(png)).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{png}");
    }
    for file in [
        "run.toml",
        "versions.json",
        "labels.json",
        "checkpoints/ssl.safetensors",
        "checkpoints/skysense/meta.json",
        "checkpoints/discriminative/meta.json",
    ] {
        assert!(out.join(file).exists(), "{file} is missing");
    }
    let reference = evaluation.mean_predictor.mean_cm;
    for r in &metrics {
        assert!(r.stats.mean_cm.is_finite() && r.stats.p90_cm.is_finite(), "{r:?}");
    }
    let fused_cm =
        |method: Method| metrics.iter().find(|r| r.method == method && r.view == "fusion").unwrap().stats.mean_cm;
    record(
        "sim2real-plumbing",
        &[
            ("skysense_over_mean", fused_cm(Method::Skysense) / reference),
            ("discriminative_over_mean", fused_cm(Method::Discriminative) / reference),
        ],
    );
    // Measured over 5 seeds at 1 and 3 at 2 threads: SkySense 0.34-0.47 of the mean position's error,
    // discriminative 0.30-0.41 (BENCHMARKS.md); a model that learned nothing scores about 1.
    for method in [Method::Skysense, Method::Discriminative] {
        let fused = metrics.iter().find(|r| r.method == method && r.view == "fusion").unwrap();
        assert!(
            fused.stats.mean_cm < 0.7 * reference,
            "{} fusion {:.1} cm is not below 0.7 x the mean position's {reference:.1} cm",
            method.name(),
            fused.stats.mean_cm
        );
    }
    let calibrated =
        metrics.iter().find(|r| r.calibration.is_some()).expect("SkySense's headline carries a calibration");
    assert_eq!(calibrated.steps, Some(1));

    // `eval --latency` reloads the learned methods' checkpoints alone and gives the same errors.
    std::fs::write(dir.path().join("eval.toml"), run_file().replace(r#", "classical"]"#, "]")).unwrap();
    let eval = RunArgs { config: Some(dir.path().join("eval.toml")), latency: true, label_curve: vec![], ..args };
    let again = run_stage(&eval, Stage::Eval).unwrap().expect("eval evaluates");
    let discriminative = |results: &[MethodResult]| {
        results.iter().find(|r| r.method == Method::Discriminative && r.view == "fusion").unwrap().stats.mean_cm
    };
    assert_eq!(
        discriminative(&again.results),
        discriminative(&metrics),
        "a regression's estimates do not depend on sampling noise"
    );
    let latency: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(report.join("latency.json")).unwrap()).unwrap();
    assert_eq!(latency.len(), 2 * 2 * (2 + 1), "batches x views x (skysense steps + discriminative)");
    assert!(latency.iter().all(|r| r["latency_us_per_sample"].as_f64().unwrap() > 0.0));

    // `eval --table` gathers the run folders below a parent into one table.
    let table = RunArgs {
        config: None,
        out: dir.path().to_path_buf(),
        no_sim: false,
        label_curve: vec![],
        table: true,
        latency: false,
    };
    assert!(run_stage(&table, Stage::Eval).unwrap().is_none());
    let merged = std::fs::read_to_string(dir.path().join("table.md")).unwrap();
    // The eval above rewrote the run's report without the classical method.
    assert_eq!(merged, std::fs::read_to_string(report.join("table.md")).unwrap());
    assert!(merged.contains("| mlp | skysense |") && merged.contains("| mlp | discriminative |"), "{merged}");
}
