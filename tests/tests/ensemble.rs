//! `[train] members`: member k of an ensemble (its stage I and stage II) is what a one-member run
//! trains with the model seed `model.seed + k`, and the ensemble's estimate is the members' mean,
//! checked against runs of one member each.

use std::path::Path;

use clap::Parser;
use skysense_learn::{Fusion, Method};
use skysense_pipeline::cli::{self, Cli};
use skysense_pipeline::run::{Run, RunConfig};

use crate::crash::{assert_same_checkpoint, tensors, tiny_corpus, tiny_run};
use crate::util::tempdir;

/// Trains the run file `text` (written to `<out>.toml`) into `out` with `skysense pretrain`
/// and `skysense train`.
fn train(text: &str, out: &Path) {
    let config = out.with_extension("toml");
    std::fs::write(&config, text).unwrap();
    for stage in ["pretrain", "train"] {
        let args = ["skysense", stage, "--config", config.to_str().unwrap(), "--out", out.to_str().unwrap()];
        cli::run(Cli::parse_from(args)).unwrap();
    }
}

/// Every learned method's fused estimates (m) at the target's test snapshots, from the
/// checkpoints of the run file `text` in `out`.
fn estimates(text: &str, out: &Path) -> Vec<(String, Vec<[f64; 3]>)> {
    let config = out.with_extension("toml");
    std::fs::write(&config, text).unwrap();
    let mut run = Run::open(RunConfig::from_file(&config).unwrap(), out, true).unwrap();
    run.load_trained().unwrap();
    let (test, _) = run.data().test_truth();
    let all: Vec<usize> = (0..run.data().target.receivers.len()).collect();
    let rx = run.data().target.rx_positions.clone();
    run.estimates(&[Fusion::Mean], &test, &all, &rx).unwrap()
}

#[test]
fn an_ensembles_members_are_the_runs_of_their_seeds_and_it_estimates_their_mean() {
    let dir = tempdir();
    tiny_corpus(&dir.path().join("corpus"));
    // With a short stage I, so that each member's own stage I is checked too.
    let with_seed = |members: usize, seed: u64| {
        tiny_run("corpus", &format!("members = {members}\n[model]\nseed = {seed}"))
            .replace("[pretrain]\nsteps = 0", "[pretrain]\nsteps = 20\nsegments = 2\nsegment_len = 8")
    };
    let (pair, second) = (dir.path().join("pair"), dir.path().join("second"));
    train(&with_seed(2, 40), &pair);
    train(&with_seed(1, 41), &second);
    let ssl = |out: &Path, name: &str| tensors(&out.join("checkpoints").join(name));
    let (member, alone) = (ssl(&pair, "ssl.member-1.safetensors"), ssl(&second, "ssl.safetensors"));
    assert_eq!(member.len(), alone.len());
    for ((name, x), (other, y)) in member.iter().zip(&alone) {
        assert!(name == other && x.equal(y), "stage I of member 1: {name} differs from the seed's own run");
    }
    for method in [Method::Skysense, Method::Discriminative] {
        let checkpoint = |out: &Path, name: String| out.join("checkpoints").join(name);
        let name = method.name();
        assert_same_checkpoint(&checkpoint(&pair, format!("{name}.member-1")), &checkpoint(&second, name.into()));
    }

    let both = estimates(&with_seed(2, 40), &pair);
    // Read with one member, the pair's folder gives its member 0 alone.
    let first = estimates(&with_seed(1, 40), &pair);
    let other = estimates(&with_seed(1, 41), &second);
    assert_eq!(both.len(), 2, "skysense and discriminative");
    for (((name, mean), (_, a)), (_, b)) in both.iter().zip(&first).zip(&other) {
        assert!(a.iter().zip(b).any(|(p, q)| p != q), "{name}: the members of seeds 40 and 41 are the same model");
        for (i, ((m, p), q)) in mean.iter().zip(a).zip(b).enumerate() {
            for c in 0..3 {
                let want = (p[c] + q[c]) / 2.0;
                assert!((m[c] - want).abs() < 1e-9, "{name}, snapshot {i}, axis {c}: {} against {want}", m[c]);
            }
        }
    }
}
