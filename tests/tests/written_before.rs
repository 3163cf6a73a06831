//! Files written before the structural step (issue 15; `tests/fixtures/written-before-0.2/`,
//! made by the `skysense` of commit 670553f) read the same with today's code: the resolved run
//! file parses and writes back every old key with its value (the keys added since at their
//! defaults; the old file names its objective and sigma_max, so the new iCT default leaves it
//! as it was), the run's features of the old corpus are computed again to the same values, its
//! labels are drawn again, and its report records read and gather into the paper's table.

use std::path::{Path, PathBuf};

use skysense_learn::baselines::DdpmConfig;
use skysense_pipeline::eval::MethodResult;
use skysense_pipeline::features::Features;
use skysense_pipeline::localize::PhysicsConfig;
use skysense_pipeline::run::{EvalConfig, Run, RunConfig, StageTwoConfig};

use crate::util::{tempdir, torch_threads};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/written-before-0.2").join(name)
}

/// The old resolved run file with its corpus paths pointing at the fixture corpus.
fn run_file_text() -> String {
    let corpus = std::path::absolute(fixture("corpus")).unwrap();
    std::fs::read_to_string(fixture("run.toml")).unwrap().replace("@CORPUS@", corpus.to_str().unwrap())
}

#[test]
fn an_old_run_file_reads_and_writes_back_the_same() {
    let dir = tempdir();
    let text = run_file_text();
    let config = RunConfig::from_toml(&text, &dir.path().join("run.toml")).unwrap();
    let written = toml::to_string(&config).unwrap();
    let mut table: toml::Table = written.parse().unwrap();
    // The keys added since the fixture was written read at their defaults from a file without
    // them.
    let added = table.remove("physics").expect("[physics] is written back");
    assert_eq!(added, toml::Value::try_from(PhysicsConfig::default()).unwrap(), "[physics] at its defaults");
    assert_eq!(table.remove("receiver_identity"), Some(toml::Value::Boolean(true)));
    let eval = table.get_mut("eval").and_then(toml::Value::as_table_mut).expect("[eval] is written back");
    let fusion = eval.remove("fusion").expect("[eval] fusion is written back");
    assert_eq!(fusion, toml::Value::try_from(EvalConfig::default().fusion).unwrap(), "fusion at its default");
    let ddpm = table
        .get_mut("baselines")
        .and_then(|b| b.get_mut("ddpm"))
        .and_then(toml::Value::as_table_mut)
        .expect("[baselines.ddpm] is written back");
    assert_eq!(ddpm.remove("x0_clip"), Some(toml::Value::Float(DdpmConfig::default().x0_clip)));
    let eval = table.get_mut("eval").and_then(toml::Value::as_table_mut).expect("[eval] is written back");
    let flights = eval.remove("calibration_flights").expect("[eval] calibration_flights is written back");
    assert_eq!(flights, toml::Value::Integer(EvalConfig::default().calibration_flights as i64));
    assert_eq!(table.remove("stations"), Some(toml::Value::String("distributed".into())));
    let csi_only = toml::Value::Array(vec![toml::Value::String("csi".into())]);
    assert_eq!(table.remove("condition"), Some(csi_only), "the learned methods see the CSI alone");
    let train = table.get_mut("train").and_then(toml::Value::as_table_mut).expect("[train] is written back");
    let defaults = StageTwoConfig::default();
    for (key, default) in [
        ("feature_noise", defaults.feature_noise),
        ("receiver_dropout", defaults.receiver_dropout),
        ("target_mix", defaults.target_mix),
    ] {
        assert_eq!(train.remove(key), Some(toml::Value::Float(default)), "train.{key} at its default");
    }
    assert_eq!(train.remove("domain_token"), Some(toml::Value::Boolean(defaults.domain_token)));
    assert_eq!(train.remove("validate_every"), Some(toml::Value::Integer(defaults.validate_every as i64)));
    assert_eq!(train.remove("members"), Some(toml::Value::Integer(defaults.members as i64)), "one model");
    let frontend = table.get_mut("frontend").and_then(toml::Value::as_table_mut).expect("[frontend] is written back");
    assert_eq!(frontend.remove("align"), Some(toml::Value::String("none".into())), "frontend.align at its default");
    // Every old key keeps its value (and no other key appears).
    assert_eq!(table, text.parse::<toml::Table>().unwrap());
}

#[test]
fn an_old_corpus_gives_the_old_features_and_labels() {
    torch_threads();
    let dir = tempdir();
    let config = RunConfig::from_toml(&run_file_text(), &dir.path().join("run.toml")).unwrap();
    let run = Run::open(config, &dir.path().join("run"), true).unwrap();
    let old = Features::read(&fixture("features.h5")).unwrap();
    let new = Features::read(&dir.path().join("run/features/target-0.h5")).unwrap();
    assert_eq!(new, old, "the target's features file");
    let labels: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixture("labels.json")).unwrap()).unwrap();
    let old_labels: Vec<usize> = serde_json::from_value(labels["indices"].clone()).unwrap();
    assert_eq!(run.data().labels, old_labels);
}

#[test]
fn old_report_records_read_and_gather_into_the_table() {
    let text = std::fs::read_to_string(fixture("metrics.json")).unwrap();
    let records: Vec<MethodResult> = serde_json::from_str(&text).unwrap();
    assert_eq!(serde_json::to_string_pretty(&records).unwrap(), text.trim_end());
    let parent = tempdir();
    let report = parent.path().join("old-run/report");
    std::fs::create_dir_all(&report).unwrap();
    std::fs::copy(fixture("metrics.json"), report.join("metrics.json")).unwrap();
    let table = Run::merge_tables(parent.path()).unwrap();
    assert!(table.contains("| mlp | skysense |") && table.contains("| mlp | discriminative |"), "{table}");
}
