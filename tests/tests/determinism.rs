//! Determinism: the same seed gives the same corpus (every dataset and attribute of every file,
//! read by h5py) with 1 and 2 rayon threads (`RAYON_NUM_THREADS`, the default pool of `synth`),
//! and the same CPU training with 1 and 2 libtorch threads (`torch_threads`); every run is a
//! child process, since libtorch's thread count is global to a process.

use std::path::Path;
use std::process::Stdio;

use skysense_learn::Method;
use tch::Tensor;

use crate::crash::{assert_same_checkpoint, tiny_corpus, tiny_run};
use crate::synth::synth_args;
use crate::util::{cli_child, run_python, tempdir, torch_threads};

/// SHA-256 of every dataset's bytes and every attribute of every HDF5 file of a corpus, keyed by
/// file and object name (file creation times are not data and are left out).
const DIGEST: &str = r#"
import glob, hashlib, json, os, sys
import h5py, numpy as np
out = {}
for path in sorted(glob.glob(os.path.join(sys.argv[1], "*.h5"))):
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            key = os.path.basename(path) + ":" + name
            if isinstance(obj, h5py.Dataset):
                out[key] = hashlib.sha256(np.ascontiguousarray(obj[()]).tobytes()).hexdigest()
            for a, v in obj.attrs.items():
                out[key + "@" + a] = str(v)
        f.visititems(visit)
print(json.dumps(out, sort_keys=True))
"#;

#[test]
fn same_seed_gives_the_same_corpus_with_one_and_two_rayon_threads() {
    let dir = tempdir();
    let common = ["--flights", "4", "--seed", "21", "--decimate", "40", "--max-snapshots", "60"];
    let mut digests = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("threads-{threads}"));
        let status = cli_child(&synth_args(&out, &common))
            .env("RAYON_NUM_THREADS", threads)
            .stdout(Stdio::null())
            .status()
            .unwrap();
        assert!(status.success());
        let digest: serde_json::Value =
            serde_json::from_str(run_python(DIGEST, &[out.to_str().unwrap()]).trim()).unwrap();
        assert!(digest.as_object().unwrap().len() > 12 * 5, "too few datasets: {digest}");
        digests.push(digest);
    }
    assert_eq!(digests[0], digests[1], "1 and 2 rayon threads give different corpora");
}

/// Trains the tiny run with `threads` libtorch threads into `out`; returns its log.
fn train(config: &Path, out: &Path, threads: usize) -> String {
    let text = std::fs::read_to_string(config)
        .unwrap()
        .replace(&format!("torch_threads = {}", torch_threads()), &format!("torch_threads = {threads}"));
    let config = out.with_extension("toml");
    std::fs::write(&config, text).unwrap();
    let args =
        ["skysense", "train", "--config", config.to_str().unwrap(), "--out", out.to_str().unwrap()].map(String::from);
    let run = cli_child(&args).stdout(Stdio::null()).output().unwrap();
    let log = String::from_utf8_lossy(&run.stderr).into_owned();
    assert!(run.status.success(), "{log}");
    log
}

/// The logged losses (`loss x.xxxx` of the progress lines).
fn losses(log: &str) -> Vec<f64> {
    log.split("loss ").skip(1).filter_map(|r| r.split(',').next()?.parse().ok()).collect()
}

/// How far apart training with 1 and 2 libtorch threads may end. libtorch's CPU kernels are not
/// bit-identical across thread counts: with 2 threads some reductions (sums in matrix products
/// and losses) add their terms in another order, a last-bit difference that training carries on.
/// Measured on the tiny run (400 steps, widths 32): largest weight difference 2.4e-7 for SkySense
/// and 4.2e-7 for the discriminative regressor on one machine, 3.0e-7 and 1.8e-5 on another
/// (another CPU: its kernels split the reductions differently, and the regressor's training
/// carries the last-bit differences further), logged losses (4 decimals) equal on both; the
/// bound leaves a factor 5 over the worst seen while catching any real divergence (a change of
/// the batch order or initialization moves weights by far more). The same thread count twice
/// is bit-identical.
const THREAD_TOLERANCE: f64 = 1e-4;

/// The largest absolute difference between the same-named tensors of two checkpoint files.
fn max_difference(a: &Path, b: &Path) -> f64 {
    let (ta, tb) = (Tensor::read_safetensors(a).unwrap(), Tensor::read_safetensors(b).unwrap());
    assert_eq!(ta.len(), tb.len());
    ta.iter()
        .map(|(name, x)| {
            let y = &tb.iter().find(|(n, _)| n == name).unwrap_or_else(|| panic!("{name} missing")).1;
            (x - y).abs().max().double_value(&[])
        })
        .fold(0.0, f64::max)
}

#[test]
fn same_seed_gives_the_same_training_with_one_and_two_torch_threads() {
    let dir = tempdir();
    tiny_corpus(&dir.path().join("corpus"));
    let config = dir.path().join("run.toml");
    std::fs::write(&config, tiny_run("corpus", "checkpoint_every = 0")).unwrap();
    let logs: Vec<String> = [("one", 1), ("one-again", 1), ("two", 2)]
        .iter()
        .map(|(name, t)| train(&config, &dir.path().join(name), *t))
        .collect();
    assert_eq!(losses(&logs[0]).len(), 20, "{}", logs[0]);
    for m in [Method::Skysense, Method::Discriminative] {
        let folder = |name: &str| dir.path().join(name).join("checkpoints").join(m.name());
        assert_same_checkpoint(&folder("one"), &folder("one-again"));
        let weights = |name: &str| folder(name).join("weights.safetensors");
        let difference = max_difference(&weights("one"), &weights("two"));
        eprintln!("{}: largest weight difference, 1 vs 2 torch threads: {difference:e}", m.name());
        assert!(difference <= THREAD_TOLERANCE, "{}: 1 and 2 torch threads differ by {difference:e}", m.name());
    }
    let (one, two) = (losses(&logs[0]), losses(&logs[2]));
    assert_eq!(losses(&logs[1]), one, "the same run twice logged different losses");
    let curve = one.iter().zip(&two).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    eprintln!("largest logged-loss difference, 1 vs 2 torch threads: {curve:e}");
    assert!(curve <= 1e-3, "the logged training curves differ by {curve:e}:\n{one:?}\n{two:?}");
}
