//! Helpers shared by the end-to-end tests: the project's Python environment (h5py, numpy), raw
//! binary exchange with it, temporary folders, and the `skysense` binary in a child process.

use std::path::{Path, PathBuf};
use std::process::Command;

pub use skysense_tests::experiment::{record, seed, torch_threads};

/// The project's Python: `SKYSENSE_PYTHON` (set by `scripts/run`) or `<workspace>/.venv/bin/python`.
pub fn python() -> PathBuf {
    std::env::var_os("SKYSENSE_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python"))
}

/// Runs `script` with the project's Python, `args` as `sys.argv[1:]`; panics with its stderr on
/// failure and returns its stdout.
pub fn run_python(script: &str, args: &[&str]) -> String {
    let out = Command::new(python())
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot start {}: {e}", python().display()));
    assert!(
        out.status.success(),
        "python failed:\n{}\n--- stdout\n{}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8(out.stdout).expect("utf-8 output")
}

/// Writes, with h5py (`tests/fixtures/write_isac_fixtures.py`, an independent writer), one
/// scenario of `n` snapshots x `k` subcarriers in stored `form` into `dir`, for `receivers`
/// (the script's default, VGH0 and VGH1, when empty), plus the values numpy reads from it.
pub fn write_fixtures(dir: &Path, form: &str, n: usize, k: usize, receivers: &[&str]) {
    let (n, k) = (n.to_string(), k.to_string());
    let mut args = vec![dir.to_str().expect("utf-8 path"), form, &n, &k];
    args.extend_from_slice(receivers);
    run_python(include_str!("../../fixtures/write_isac_fixtures.py"), &args);
}

/// Reads a file of little-endian f32 values.
pub fn read_f32(path: &Path) -> Vec<f32> {
    std::fs::read(path).unwrap().chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect()
}

/// Reads a file of little-endian f64 values.
pub fn read_f64(path: &Path) -> Vec<f64> {
    std::fs::read(path).unwrap().chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().unwrap())).collect()
}

/// A fresh temporary folder, removed when dropped.
pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("temporary folder")
}

/// The `skysense` binary, built from `pipeline/src/main.rs` by this package
/// (`skysense-under-test`), so that it is always built from the current sources.
pub fn skysense() -> Command {
    Command::new(env!("CARGO_BIN_EXE_skysense-under-test"))
}

/// A command that runs the `skysense` command line `args` (starting with `skysense`) in a child
/// process of the real binary ([`skysense`]). Kill it with `Child::kill` (SIGKILL).
pub fn cli_child(args: &[String]) -> Command {
    let mut command = skysense();
    command.args(&args[1..]);
    command
}

/// The `[model.encoder]` and `[model.backbone]` tables of a tiny run (encoder and MLP backbone
/// `width` wide, latent and projection width / 4), appended to the run files of tests that
/// train for real but only need it to be fast.
pub fn tiny_model_toml(width: usize) -> String {
    let narrow = width / 4;
    format!(
        "[model.encoder]\nwidth = {width}\nlatent_dim = {narrow}\nprojector_width = {width}\nprojection_dim = {narrow}\n\
         [model.backbone]\nkind = \"mlp\"\nmlp = {{ width = {width}, blocks = 1 }}\n"
    )
}
