//! Memory: `features` and `eval` on a 20,000-snapshot x 3-receiver corpus in the real layout
//! (K = 1,280 subcarriers, 1 x 1 ports: 614 MB of CFRs) stay under the documented bounds
//! (`skysense_pipeline::features`, BENCHMARKS.md "Memory"): the CFRs are streamed in chunks of
//! C = 2,048 snapshots; eval holds the features (not the CFRs) whole. Peak RSS of each child
//! process is measured by Python's `getrusage(RUSAGE_CHILDREN)` around it; `base` is the same
//! binary printing `--help` (its libraries, libtorch's included).

use std::path::Path;
use std::process::Command;

use crate::synth::synth_args;
use crate::util::{cli_child, run_python, tempdir};

const MEASURE: &str = r#"
import json, os, resource, subprocess, sys
spec = json.loads(sys.argv[1])
env = dict(os.environ, **spec["env"])
r = subprocess.run(spec["argv"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
assert r.returncode == 0, r.stderr.decode()[-3000:]
print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024)
"#;

/// Peak resident set size (bytes) of the `skysense` command line `args` run in a child.
fn peak_rss(args: &[&str]) -> u64 {
    let args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
    let command: Command = cli_child(&args);
    let argv: Vec<String> = std::iter::once(command.get_program())
        .chain(command.get_args())
        .map(|s| s.to_string_lossy().into_owned())
        .collect();
    let env: serde_json::Map<String, serde_json::Value> = command
        .get_envs()
        .filter_map(|(k, v)| Some((k.to_string_lossy().into_owned(), v?.to_string_lossy().into_owned().into())))
        .collect();
    let spec = serde_json::json!({ "argv": argv, "env": env }).to_string();
    run_python(MEASURE, &[&spec]).trim().parse().unwrap()
}

/// Snapshots per CFR chunk of the features writer.
const CHUNK: u64 = 2048;
/// Bytes of one CFR row: K = 1,280 subcarriers x 1 x 1 ports, complex64.
const CFR_ROW: u64 = 1280 * 8;
/// Receivers M.
const M: u64 = 3;
/// Feature length d (64 taps, raw amplitude and phase).
const D: u64 = 128;

/// The features bound: base + 3 chunks of CFRs (read, clutter filter, IFFT) + 256 B per
/// snapshot (positions, times, flight ids, split and the trajectory read).
fn features_bound(base: u64, n: u64) -> u64 {
    base + 3 * CHUNK * CFR_ROW + 256 * n
}

/// The eval bound: the features bound + 6 copies of the features (the file read whole, the
/// normalized tensors, their test rows and transients) + 1 KiB per snapshot (predictions of
/// every view and step count, hypotheses, metrics).
fn eval_bound(base: u64, n: u64) -> u64 {
    features_bound(base, n) + n * (6 * M * D * 4 + 1024)
}

const RUN: &str = r#"
target = ["corpus"]
label_fraction = 0.01
seed = 1
methods = ["skysense"]
[pretrain]
steps = 0
[train]
source_steps = 0
target_steps = 10
batch_size = 64
[eval]
steps = [1]
hypotheses = 4
"#;

fn mb(bytes: u64) -> f64 {
    bytes as f64 / 1e6
}

#[test]
fn features_and_eval_stay_under_the_documented_bounds() {
    let n = 20_000u64;
    let dir = tempdir();
    let corpus = dir.path().join("corpus");
    let synth: Vec<String> = synth_args(
        &corpus,
        &["--flights", "1", "--decimate", "1", "--max-snapshots", &n.to_string(), "--realism", "ideal"],
    );
    assert!(cli_child(&synth).stdout(std::process::Stdio::null()).status().unwrap().success());
    let path = |p: &Path| p.to_str().unwrap().to_string();

    let base = peak_rss(&["skysense", "--help"]);
    let features = peak_rss(&[
        "skysense",
        "features",
        "--in",
        &path(&corpus),
        "--out",
        &path(&dir.path().join("f.h5")),
        "--clutter",
        "mean",
    ]);
    let config = dir.path().join("run.toml");
    std::fs::write(&config, format!("{RUN}{}", crate::util::tiny_model_toml(32))).unwrap();
    let out = path(&dir.path().join("run"));
    peak_rss(&["skysense", "train", "--config", &path(&config), "--out", &out]);
    let eval = peak_rss(&["skysense", "eval", "--config", &path(&config), "--out", &out]);
    eprintln!(
        "peak RSS: base {:.0} MB; features {:.0} MB (bound {:.0}); eval {:.0} MB (bound {:.0}); all CFRs {:.0} MB",
        mb(base),
        mb(features),
        mb(features_bound(base, n)),
        mb(eval),
        mb(eval_bound(base, n)),
        mb(n * M * CFR_ROW)
    );
    // The bounds are far below holding the corpus' CFRs, so a non-streaming reader fails them.
    assert!(eval_bound(base, n) - base < n * M * CFR_ROW / 2);
    assert!(
        features <= features_bound(base, n),
        "features: {:.0} MB over its bound {:.0} MB",
        mb(features),
        mb(features_bound(base, n))
    );
    assert!(eval <= eval_bound(base, n), "eval: {:.0} MB over its bound {:.0} MB", mb(eval), mb(eval_bound(base, n)));
}
