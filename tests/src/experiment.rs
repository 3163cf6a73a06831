//! How the statistical tests run: their seeds and libtorch's thread count come from the
//! environment, and each prints its measured values on one line, so that `scripts/test_spread`
//! can run every experiment over several seeds and thread counts and report the spread that the
//! thresholds are set from (recorded in `BENCHMARKS.md`, "Spread of the statistical tests").
//!
//! - `SKYSENSE_TEST_SEED` (default 0) is added to every seed of a statistical experiment.
//! - `SKYSENSE_TEST_TORCH_THREADS` (default 1) is libtorch's intra-op thread count for the whole
//!   test process, set once through [`skysense_learn::threads::set_torch_threads`]; a test that
//!   needs another count runs it in a child process.
//!
//! Compiled into both test binaries (`skysense-tests`' `e2e` and `skysense-learn`'s `learn`).

use std::sync::OnceLock;

/// Reads a non-negative integer from the environment variable `name`, `default` when unset.
fn from_env(name: &str, default: u64) -> u64 {
    match std::env::var(name) {
        Ok(text) => text.trim().parse().unwrap_or_else(|_| panic!("{name}={text:?}: not a non-negative integer")),
        Err(_) => default,
    }
}

/// The seed offset of this test process (`SKYSENSE_TEST_SEED`).
pub fn seed_offset() -> u64 {
    static OFFSET: OnceLock<u64> = OnceLock::new();
    *OFFSET.get_or_init(|| from_env("SKYSENSE_TEST_SEED", 0))
}

/// The seed an experiment uses where its text says `base`: `base + SKYSENSE_TEST_SEED`.
pub fn seed(base: u64) -> u64 {
    base + seed_offset()
}

/// Sets libtorch's thread count of this test process (`SKYSENSE_TEST_TORCH_THREADS`, default 1)
/// the first time, checks that nothing changed it since, and returns it. Every test that runs
/// libtorch calls this first.
pub fn torch_threads() -> usize {
    static THREADS: OnceLock<usize> = OnceLock::new();
    let threads = *THREADS.get_or_init(|| from_env("SKYSENSE_TEST_TORCH_THREADS", 1) as usize);
    skysense_learn::threads::set_torch_threads(threads).unwrap_or_else(|e| panic!("{e}"));
    threads
}

/// Prints one experiment's measured values as `[experiment] NAME seed=S threads=T key=value ...`
/// on stderr (shown with `--nocapture`), the line `scripts/test_spread` gathers.
pub fn record(name: &str, values: &[(&str, f64)]) {
    let threads = skysense_learn::threads::torch_threads().map_or("-".to_string(), |t| t.to_string());
    let values: Vec<String> = values.iter().map(|(k, v)| format!("{k}={v:.6}")).collect();
    eprintln!("[experiment] {name} seed={} threads={threads} {}", seed_offset(), values.join(" "));
}
