//! Crash safety: `synth` and `train` killed with SIGKILL at seeded random points resume to the
//! results of an uninterrupted run (synth: the same CFR bytes; train: the same weights and
//! optimizer state), and no file or checkpoint ever stands half-written under its final name;
//! a full disk and OS errors (a path under a regular file, a read-only location) are reported
//! with the path, not panicked; a diverging training stops naming the step and batch and writes
//! no checkpoint.

use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use clap::Parser;
use skysense_learn::DeviceChoice;
use skysense_learn::{Method, Trained};
use skysense_pipeline::cli::{self, Cli};
use skysense_pipeline::dataset::ChannelFile;
use skysense_pipeline::synth::Manifest;
use tch::Tensor;

use crate::synth::{cfr_bits, flights_of, synth, synth_args};
use crate::util::{cli_child, tempdir};

/// SplitMix64: the test's seeded choice of kill points.
fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Polls `ready` every millisecond until it holds, then SIGKILLs `child` after `delay`; panics
/// if the child ends first or nothing happens in two minutes.
fn kill_when(child: &mut Child, what: &str, delay: Duration, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(child.try_wait().unwrap().is_none(), "the child ended before {what}");
        assert!(start.elapsed() < Duration::from_secs(120), "no {what} in 2 minutes");
        std::thread::sleep(Duration::from_millis(1));
    }
    std::thread::sleep(delay);
    child.kill().unwrap();
    child.wait().unwrap();
}

fn finished_flights(manifest: &Path) -> usize {
    std::fs::read_to_string(manifest)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["flights"].as_array().map(Vec::len))
        .unwrap_or(0)
}

fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    names
}

#[test]
fn synth_killed_at_seeded_points_resumes_to_the_same_files() {
    let dir = tempdir();
    let common = ["--flights", "5", "--seed", "9", "--decimate", "10", "--max-snapshots", "700", "--threads", "1"];
    let whole = dir.path().join("whole");
    synth(&whole, &common);
    let reference = Manifest::read(&whole.join("manifest.json")).unwrap();
    let reference_bits = cfr_bits(&whole);

    for seed in [1u64, 2, 3] {
        let mut rng = seed;
        // Kill after 0 to 2 finished flights plus 0 to 250 ms: inside a flight's simulation, its
        // HDF5 writing or the manifest update.
        let (flights, delay) = (splitmix(&mut rng) % 3, Duration::from_millis(splitmix(&mut rng) % 250));
        let killed = dir.path().join(format!("killed-{seed}"));
        let manifest = killed.join("manifest.json");
        let mut child = cli_child(&synth_args(&killed, &common)).stdout(Stdio::null()).spawn().unwrap();
        kill_when(&mut child, "a flight finished", delay, || {
            flights == 0 || finished_flights(&manifest) >= flights as usize
        });
        let done = if manifest.exists() { Manifest::read(&manifest).unwrap().flights } else { Vec::new() };
        assert!(done.len() < 5, "seed {seed}: the run finished before it could be killed");
        // Every file under a final name is complete (readable); temporaries are hidden.
        if killed.exists() {
            for name in names_in(&killed).iter().filter(|n| !n.starts_with('.') && n.ends_with("_channel.h5")) {
                ChannelFile::open(&killed.join(name)).unwrap_or_else(|e| panic!("seed {seed}: {name}: {e}"));
            }
        }

        synth(&killed, &common);
        let resumed = Manifest::read(&manifest).unwrap();
        assert_eq!(flights_of(&resumed), flights_of(&reference), "seed {seed}");
        assert!(cfr_bits(&killed) == reference_bits, "seed {seed}: resumed CFRs differ from an uninterrupted run");
        assert_eq!(names_in(&killed), names_in(&whole), "seed {seed}: leftover or missing files");
        // Flights finished before the kill were kept, not redone: rewritten HDF5 files would carry
        // new creation times, hence new checksums.
        assert_eq!(resumed.flights[..done.len()], done[..], "seed {seed}");
    }

    // Another corpus into the same folder is refused, naming the setting.
    let other: Vec<&str> = common.iter().map(|a| if *a == "9" { "6" } else { a }).collect();
    let err = cli::run(Cli::parse_from(synth_args(&dir.path().join("killed-1"), &other))).unwrap_err().to_string();
    assert!(err.contains("`seed` is 9 there, 6 now"), "{err}");
}

/// A run file for a tiny, fast stage II of two methods on `corpus` (as source and target), with
/// the test process's libtorch threads.
pub(crate) fn tiny_run(corpus: &str, extra_train: &str) -> String {
    format!(
        r#"
source = ["{corpus}"]
target = ["{corpus}"]
label_fraction = 0.2
seed = 5
torch_threads = {threads}
methods = ["skysense", "discriminative"]
[frontend]
taps = 16
[pretrain]
steps = 0
[train]
source_steps = 200
target_steps = 200
batch_size = 32
{extra_train}
[eval]
steps = [1]
hypotheses = 0
{model}"#,
        model = crate::util::tiny_model_toml(32),
        threads = crate::util::torch_threads()
    )
}

/// The tiny corpus of the training tests (3 flights of ~100 snapshots x 3 receivers).
pub(crate) fn tiny_corpus(out: &Path) {
    synth(out, &["--flights", "3", "--seed", "4", "--decimate", "64", "--max-snapshots", "120", "--realism", "ideal"]);
}

fn run_args(command: &str, config: &Path, out: &Path) -> Vec<String> {
    ["skysense", command, "--config", config.to_str().unwrap(), "--out", out.to_str().unwrap()]
        .map(String::from)
        .to_vec()
}

/// A checkpoint file's tensors, sorted by name (the byte order of safetensors headers follows a
/// hash map's, so bytes are not compared).
pub(crate) fn tensors(path: &Path) -> Vec<(String, Tensor)> {
    let mut t = Tensor::read_safetensors(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    t.sort_by(|a, b| a.0.cmp(&b.0));
    t
}

/// Asserts that the checkpoint folders `a` and `b` hold exactly the same weights, optimizer
/// state and metadata.
pub(crate) fn assert_same_checkpoint(a: &Path, b: &Path) {
    for file in ["weights.safetensors", "optimizer.safetensors"] {
        let (ta, tb) = (tensors(&a.join(file)), tensors(&b.join(file)));
        assert_eq!(ta.iter().map(|t| &t.0).collect::<Vec<_>>(), tb.iter().map(|t| &t.0).collect::<Vec<_>>(), "{file}");
        for ((name, x), (_, y)) in ta.iter().zip(&tb) {
            assert!(x.equal(y), "{}: {file} {name} differs from {}", a.display(), b.display());
        }
    }
    let meta = |d: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("meta.json")).unwrap()).unwrap()
    };
    assert_eq!(meta(a), meta(b), "meta.json");
}

fn resume_step(dir: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(dir.join("resume.json")).ok()?;
    serde_json::from_str::<serde_json::Value>(&text).ok()?["step"].as_u64()
}

#[test]
fn train_killed_at_seeded_steps_resumes_to_the_same_checkpoint() {
    let dir = tempdir();
    tiny_corpus(&dir.path().join("corpus"));
    let config = dir.path().join("run.toml");
    std::fs::write(&config, tiny_run("corpus", "checkpoint_every = 25")).unwrap();
    let whole = dir.path().join("whole");
    cli::run(Cli::parse_from(run_args("train", &config, &whole))).unwrap();
    let checkpoints = |out: &Path, m: Method| out.join("checkpoints").join(m.name());
    let methods = [Method::Skysense, Method::Discriminative];
    for m in methods {
        assert!(
            !whole.join(format!("checkpoints/{}-resume", m.name())).exists(),
            "a finished run keeps no resume state"
        );
    }

    for seed in [1u64, 2, 3] {
        let mut rng = seed;
        let method = methods[(splitmix(&mut rng) % 2) as usize];
        // 25..=350 of the 400 steps (saved every 25), then 0 to 4 ms more: mid-step, mid-save.
        let at = 25 * (1 + splitmix(&mut rng) % 14);
        let delay = Duration::from_micros(splitmix(&mut rng) % 4000);
        let killed = dir.path().join(format!("killed-{seed}"));
        let resume = killed.join(format!("checkpoints/{}-resume", method.name()));
        let mut child = cli_child(&run_args("train", &config, &killed))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        kill_when(&mut child, "the resume checkpoint", delay, || resume_step(&resume).is_some_and(|s| s >= at));
        // Whatever stands under a final name is whole.
        for m in methods {
            for folder in [checkpoints(&killed, m), killed.join(format!("checkpoints/{}-resume", m.name()))] {
                if folder.exists() {
                    Trained::load(m, &folder, DeviceChoice::Cpu)
                        .unwrap_or_else(|e| panic!("seed {seed}: {}: {e}", folder.display()));
                }
            }
        }
        let saved = resume_step(&resume);
        eprintln!("seed {seed}: killed {} at step >= {at} (+{delay:?}); resume state at step {saved:?}", method.name());

        let out = cli_child(&run_args("train", &config, &killed)).stdout(Stdio::null()).output().unwrap();
        let log = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "seed {seed}: the resumed run failed:\n{log}");
        if let Some(step) = saved {
            assert!(
                log.contains(&format!("[run] {}: resuming stage II after step {step}", method.name())),
                "seed {seed}: {log}"
            );
        }
        for m in methods {
            assert_same_checkpoint(&checkpoints(&killed, m), &checkpoints(&whole, m));
            assert!(!killed.join(format!("checkpoints/{}-resume", m.name())).exists());
        }
    }
}

/// `skysense sim2real` (the whole protocol, as users run it) killed in stage II and re-run into
/// the same folder ends with the uninterrupted run's checkpoints and a report.
#[test]
fn sim2real_killed_in_stage_two_resumes_to_the_same_checkpoint() {
    let dir = tempdir();
    tiny_corpus(&dir.path().join("corpus"));
    let config = dir.path().join("run.toml");
    std::fs::write(&config, tiny_run("corpus", "checkpoint_every = 25")).unwrap();
    let whole = dir.path().join("whole");
    let out = cli_child(&run_args("sim2real", &config, &whole)).stdout(Stdio::null()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let killed = dir.path().join("killed");
    let resume = killed.join("checkpoints/skysense-resume");
    let mut child =
        cli_child(&run_args("sim2real", &config, &killed)).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    kill_when(&mut child, "the resume checkpoint", Duration::from_millis(1), || {
        resume_step(&resume).is_some_and(|s| s >= 150)
    });
    let saved = resume_step(&resume).expect("killed after a resume checkpoint");
    let out = cli_child(&run_args("sim2real", &config, &killed)).stdout(Stdio::null()).output().unwrap();
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "the resumed sim2real failed:\n{log}");
    assert!(log.contains(&format!("[run] skysense: resuming stage II after step {saved}")), "{log}");
    for m in [Method::Skysense, Method::Discriminative] {
        assert_same_checkpoint(&killed.join("checkpoints").join(m.name()), &whole.join("checkpoints").join(m.name()));
    }
    assert!(killed.join("report/metrics.json").is_file() && killed.join("report/table.md").is_file());
}

/// `skysense ARGS` in a child process that may write no file beyond `bytes` (`RLIMIT_FSIZE`,
/// with `SIGXFSZ` ignored, so that the write past the limit fails with `EFBIG` as on a full
/// disk, where it would fail with `ENOSPC`); needs no privilege. Returns its stderr; panics if it
/// succeeds.
fn error_with_file_limit(args: &[String], bytes: u64) -> String {
    use std::os::unix::process::CommandExt;
    let mut command = cli_child(args);
    // SAFETY: between fork and exec only async-signal-safe calls (signal, setrlimit).
    unsafe {
        command.pre_exec(move || {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            let limit = libc::rlimit { rlim_cur: bytes, rlim_max: bytes };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &limit) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let out = command.stdout(Stdio::null()).output().expect("cannot start skysense");
    assert!(!out.status.success(), "{args:?} succeeded under a {bytes}-byte file limit");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn error_of(args: &[String]) -> String {
    format!("{:#}", cli::run(Cli::parse_from(args)).expect_err("the command should fail"))
}

fn features_args(input: &Path, out: &Path) -> Vec<String> {
    ["skysense", "features", "--in", input.to_str().unwrap(), "--out", out.to_str().unwrap()].map(String::from).to_vec()
}

/// A write that the file system refuses half-way (as on a full disk) is reported with the path,
/// and nothing is left under the final name or as a temporary. The refusal comes from a file
/// size limit of the child process (no mount privilege needed): the features file outgrows it,
/// and in training (a model wide enough that its checkpoint outgrows the limit while the run's
/// features fit under it) the first checkpoint does.
#[test]
fn a_refused_write_is_reported_with_the_path_and_leaves_no_file() {
    let dir = tempdir();
    let corpus = dir.path().join("corpus");
    tiny_corpus(&corpus);
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let target = out.join("features.h5");
    let err = error_with_file_limit(&features_args(&corpus, &target), 16 << 10);
    assert!(err.contains(target.to_str().unwrap()) && err.contains("File too large"), "{err}");
    assert!(names_in(&out).is_empty(), "no file, whole or partial: {:?}", names_in(&out));

    let config = dir.path().join("run.toml");
    std::fs::write(&config, tiny_run("corpus", "checkpoint_every = 25").replace("width = 32", "width = 512")).unwrap();
    let run = dir.path().join("run");
    let err = error_with_file_limit(&run_args("train", &config, &run), 1 << 20);
    assert!(err.contains(&format!("{}/", run.join("checkpoints").display())) && err.contains("skysense"), "{err}");
    assert!(err.contains("File too large"), "{err}");
    let checkpoints = names_in(&run.join("checkpoints"));
    assert!(checkpoints.iter().all(|name| !name.starts_with('.')), "a temporary is left: {checkpoints:?}");
    for method in ["skysense", "discriminative"] {
        assert!(
            !run.join("checkpoints").join(method).join("weights.safetensors").exists(),
            "{method}: a checkpoint was written"
        );
    }
}

/// Permission errors: we run as root, so `chmod` would not stop a write; a path below a regular
/// file (ENOTDIR) and one below `/sys` (read-only or permission denied in containers) provoke
/// real OS errors instead.
#[test]
fn unwritable_paths_are_reported_with_the_path() {
    let dir = tempdir();
    let corpus = dir.path().join("corpus");
    tiny_corpus(&corpus);
    let file = dir.path().join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    for out in [file.join("sub/features.h5"), PathBuf::from("/sys/skysense-test/features.h5")] {
        let err = error_of(&features_args(&corpus, &out));
        assert!(err.contains(out.parent().unwrap().to_str().unwrap()), "{err}");
    }
    let config = dir.path().join("run.toml");
    std::fs::write(&config, tiny_run("corpus", "")).unwrap();
    let err = error_of(&run_args("train", &config, &file.join("run")));
    assert!(err.contains(file.join("run").to_str().unwrap()) && err.contains("Not a directory"), "{err}");
}

#[test]
fn diverging_training_stops_naming_step_and_batch_and_saves_nothing() {
    let dir = tempdir();
    tiny_corpus(&dir.path().join("corpus"));
    let config = dir.path().join("run.toml");
    let text = tiny_run("corpus", "checkpoint_every = 0")
        .replace("[model.encoder]", "[model.train]\nlr = 1e30\n[model.encoder]");
    std::fs::write(&config, text).unwrap();
    let out = dir.path().join("run");
    let err = error_of(&run_args("train", &config, &out));
    let re_step =
        err.split("at stage II step ").nth(1).and_then(|r| r.split(' ').next()).and_then(|s| s.parse::<u64>().ok());
    let re_batch = err.split("(batch ").nth(1).and_then(|r| r.split(' ').next()).and_then(|s| s.parse::<u64>().ok());
    assert!(err.starts_with("skysense: the loss became ") && err.contains(" of simulated corpora)"), "{err}");
    assert!(err.ends_with("no checkpoint was written for it"), "{err}");
    let (step, batch) = (re_step.expect("a step"), re_batch.expect("a batch"));
    assert!(step >= 2 && step == batch, "{err}: the first phase's batch is its step; step 1 is finite");
    assert!(
        !out.join("checkpoints/skysense").exists() && !out.join("checkpoints/skysense-resume").exists(),
        "a checkpoint was written"
    );
}
