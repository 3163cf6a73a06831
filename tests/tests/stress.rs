//! skysense stress: fusion under controlled ambiguity, robust fusion and the ambiguity score.
//!
//! Every test sweeps `mirror-ambiguity` at an echo SNR where localization is possible (the shipped
//! 25 dB is relative to the whole CFR, whose static paths dwarf the UAV's echo), with tiny
//! corpora and models.

use std::path::{Path, PathBuf};

use clap::Parser;
use serde_json::Value;
use skysense_pipeline::cli::{run, Cli};

use crate::util::{record, seed, tempdir, torch_threads};

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path)
}

/// Writes the mirror-ambiguity scene at `snr_db` and the shipped stress file with the
/// `(from, to)` text replacements into `dir`; returns (scene, config). The corpus, run and model
/// seeds are offset by the test process's seed offset, and the run uses its libtorch threads.
fn inputs(dir: &Path, snr_db: f64, edits: &[(&str, &str)]) -> (PathBuf, PathBuf) {
    let scene = std::fs::read_to_string(repo("scenes/mirror-ambiguity.toml"))
        .unwrap()
        .replace("snr_db = 25.0", &format!("snr_db = {snr_db:.1}"));
    let mut config = std::fs::read_to_string(repo("configs/stress.toml")).unwrap();
    for (from, to) in edits {
        assert!(config.contains(from), "{from}");
        config = config.replace(from, to);
    }
    let mut doc: toml::Table = toml::from_str(&config).unwrap();
    let offset = |v: &mut toml::Value| *v = toml::Value::Integer(seed(v.as_integer().unwrap() as u64) as i64);
    offset(&mut doc["corpus"]["seed"]);
    offset(&mut doc["run"]["seed"]);
    offset(&mut doc["run"]["model"]["seed"]);
    doc["run"].as_table_mut().unwrap().insert("torch_threads".into(), toml::Value::Integer(torch_threads() as i64));
    let config = toml::to_string(&doc).unwrap();
    let (s, c) = (dir.join("scene.toml"), dir.join("stress.toml"));
    std::fs::write(&s, scene).unwrap();
    std::fs::write(&c, config).unwrap();
    (s, c)
}

/// `skysense stress` over `knob` = `values` into `out`, in this process; the error as text.
fn run_stress(scene: &Path, config: &Path, knob: &str, values: &str, out: &Path) -> Result<(), String> {
    let paths = [scene, config, out].map(|p| p.to_str().unwrap());
    let args = ["skysense", "stress", "--scene", paths[0], "--knob", knob, "--values", values, "--config", paths[1]];
    run(Cli::try_parse_from(args.into_iter().chain(["--out", paths[2]])).unwrap()).map_err(|e| format!("{e:#}"))
}

/// [`run_stress`], then its `table.json`.
fn stress(scene: &Path, config: &Path, knob: &str, values: &str, out: &Path) -> Value {
    run_stress(scene, config, knob, values, out).unwrap();
    serde_json::from_str(&std::fs::read_to_string(out.join("table.json")).unwrap()).unwrap()
}

fn rmse(row: &Value, method: &str) -> f64 {
    row["methods"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["method"] == method)
        .unwrap_or_else(|| panic!("{method} in {row}"))["rmse_m"]
        .as_f64()
        .unwrap()
}

fn is_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
}

#[test]
fn cli_sweep_writes_table_and_curves_and_the_bound_falls_with_snr() {
    let dir = tempdir();
    let (scene, config) = inputs(
        dir.path(),
        25.0,
        &[("train_flights = 8", "train_flights = 4"), ("test_flights = 3", "test_flights = 2")],
    );
    let out = dir.path().join("sweep");
    let table = stress(&scene, &config, "snr", "40,60", &out);
    let rows = table["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for row in rows {
        for m in row["methods"].as_array().unwrap() {
            assert!(m["rmse_m"].as_f64().unwrap().is_finite() && m["mean_m"].as_f64().unwrap().is_finite(), "{m}");
        }
        for method in ["skysense-mean", "skysense-median", "skysense-inverse-spread", "discriminative", "classical"] {
            assert!(rmse(row, method) > 0.0);
        }
    }
    let bound = |i: usize| rows[i]["bound"]["rmse_m"].as_f64().unwrap();
    assert!(
        bound(0).is_finite() && bound(1) < 0.5 * bound(0),
        "20 dB more SNR: the bound falls by about 10x, {} -> {}",
        bound(0),
        bound(1)
    );
    let md = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(md.contains("| snr | bound RMSE (m) |") && md.contains("| 60 |"), "{md}");
    is_png(&out.join("errors.png"));
    is_png(&out.join("00-snr-40/ambiguity.png"));
    // The output folder is never silently overwritten.
    let err = run_stress(&scene, &config, "snr", "40", &out).unwrap_err();
    assert!(err.contains("not empty"), "{err}");
}

#[test]
fn robust_fusion_beats_the_mean_with_a_displaced_receiver() {
    let dir = tempdir();
    // The test corpus re-flies the training flights, so that the displaced receiver is the only
    // thing the models have not seen.
    let same_flights = format!("test_seed = {}", seed(11));
    let (scene, config) = inputs(dir.path(), 70.0, &[("# test_seed = 11", &same_flights)]);
    let out = dir.path().join("outlier");
    let table = stress(&scene, &config, "outlier", "0,20", &out);
    let rows = table["rows"].as_array().unwrap();
    for row in rows {
        eprintln!(
            "outlier {}: {:?}",
            row["value"],
            ["skysense-mean", "skysense-median", "skysense-inverse-spread", "discriminative", "classical"]
                .map(|m| rmse(row, m))
        );
    }
    let (clean, displaced) = (&rows[0], &rows[1]);
    record(
        "stress-outlier",
        &[
            ("mean_hurt_m", rmse(displaced, "skysense-mean") - rmse(clean, "skysense-mean")),
            ("median_over_mean", rmse(displaced, "skysense-median") / rmse(displaced, "skysense-mean")),
        ],
    );
    assert!(
        rmse(displaced, "skysense-mean") > rmse(clean, "skysense-mean") + 1.0,
        "a 20 m position error hurts the mean fusion"
    );
    assert!(
        rmse(displaced, "skysense-median") < rmse(displaced, "skysense-mean"),
        "median {:.2} m vs mean {:.2} m",
        rmse(displaced, "skysense-median"),
        rmse(displaced, "skysense-mean")
    );
}

/// `dropout` 0 is the full layout and `dropout` 1 (the outlier receiver RX0 missing from every
/// test snapshot) is the subset without it, method by method; at 0.5 the snapshots without RX0
/// (two ranges for three coordinates) are the unbounded ones.
#[test]
fn a_receiver_dropped_from_every_test_snapshot_is_the_subset_without_it() {
    let dir = tempdir();
    let (scene, config) = inputs(
        dir.path(),
        60.0,
        &[("train_flights = 8", "train_flights = 4"), ("test_flights = 3", "test_flights = 2")],
    );
    let dropout = stress(&scene, &config, "dropout", "0,0.5,1", &dir.path().join("dropout"));
    let subsets = stress(&scene, &config, "receivers", "RX0+RX1+RX2,RX1+RX2", &dir.path().join("subsets"));
    let (d, s) = (dropout["rows"].as_array().unwrap(), subsets["rows"].as_array().unwrap());
    for (a, b) in [(&d[0], &s[0]), (&d[2], &s[1])] {
        assert_eq!(rmse(a, "discriminative"), rmse(b, "discriminative"), "{a} against {b}");
        assert_eq!(rmse(a, "classical"), rmse(b, "classical"), "{a} against {b}");
        assert_eq!(a["bound"], b["bound"]);
    }
    let unbounded = |row: &Value| row["bound"]["unbounded"].as_u64().unwrap();
    let positions = d[1]["bound"]["positions"].as_u64().unwrap();
    assert_eq!((unbounded(&d[0]), unbounded(&d[2])), (0, positions));
    assert!(unbounded(&d[1]) > 0 && unbounded(&d[1]) < positions, "{} of {positions}", unbounded(&d[1]));
}
