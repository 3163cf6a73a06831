//! Run files and run data: bad run files fail before any training with a message naming the
//! problem; the split keeps every test snapshot out of every training stage.

use std::path::Path;

use skysense_learn::SslSampler;
use skysense_pipeline::run::{Run, RunConfig};

use crate::util::{tempdir, torch_threads, write_fixtures};

fn corpus(dir: &Path, receivers: &[&str]) {
    std::fs::create_dir_all(dir).unwrap();
    write_fixtures(dir, "canonical", 300, 64, receivers);
}

fn config_error(dir: &Path, text: &str) -> String {
    let path = dir.join("run.toml");
    std::fs::write(&path, text).unwrap();
    RunConfig::from_file(&path).unwrap_err().to_string()
}

#[test]
fn bad_run_files_name_their_problem() {
    let dir = tempdir();
    corpus(&dir.path().join("real"), &["VGH0", "VGH1"]);
    let err = config_error(dir.path(), "target = [\"real\"]\nlabel_fractoin = 0.01\n");
    assert!(err.contains("run.toml") && err.contains("label_fractoin"), "{err}");
    let err = config_error(dir.path(), "target = [\"real\"]\n[model.encoder]\nwidht = 3\n");
    assert!(err.contains("widht"), "{err}");
    let err = config_error(dir.path(), "target = [\"nowhere\"]\n");
    assert!(err.contains("corpus `nowhere`") && err.contains("does not exist"), "{err}");
    for bad in ["0", "1.5", "-0.1"] {
        let err = config_error(dir.path(), &format!("target = [\"real\"]\nlabel_fraction = {bad}\n"));
        assert!(err.contains("label_fraction") && err.contains("(0, 1]"), "{bad}: {err}");
    }
    let err = config_error(dir.path(), "target = [\"real\"]\n[eval]\nsteps = []\n");
    assert!(err.contains("eval.steps"), "{err}");
    let err = config_error(dir.path(), "target = [\"real\"]\n[train]\ntarget_mix = 1.0\n");
    assert!(err.contains("train.target_mix") && err.contains("[0, 1)"), "{err}");
    let err = config_error(dir.path(), "target = [\"real\"]\n[physics.timing]\noffsets_s = { VGH0 = 1.0 }\n");
    assert!(err.contains("physics.timing.offsets_s") && err.contains("VGH0 = 1"), "{err}");
    for bad in ["0.0", "-2.0", "nan"] {
        let err =
            config_error(dir.path(), &format!("target = [\"real\"]\n[physics.gains]\nscales = {{ VGH1 = {bad} }}\n"));
        assert!(err.contains("physics.gains.scales") && err.contains("VGH1 = "), "{bad}: {err}");
    }
    let err = config_error(dir.path(), "target = [\"real\"]\n[physics.timing]\nreference = \"sundial\"\n");
    assert!(err.contains("sundial"), "{err}");
    let err = config_error(dir.path(), "target = [\"real\"]\n[train]\nmembers = 0\n");
    assert!(err.contains("train.members") && err.contains("at least 1"), "{err}");
    let err = config_error(dir.path(), "target = [\"real\"]\n[frontend]\nalign = \"sideways\"\n");
    assert!(err.contains("sideways"), "{err}");
    // `physics-guided` needs a scene, SkySense beside it and hypotheses for its prior.
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/ilmenau-twin.toml");
    let guided = |methods: &str, hypotheses: usize| {
        format!(
            "target = [\"real\"]\nmethods = {methods}\n[eval]\nhypotheses = {hypotheses}\n[physics]\nscene = {:?}\n",
            scene.display().to_string()
        )
    };
    let err = config_error(dir.path(), &guided(r#"["physics-guided"]"#, 16));
    assert!(err.contains("methods") && err.contains("`skysense` beside `physics-guided`"), "{err}");
    let err = config_error(dir.path(), &guided(r#"["skysense", "physics-guided"]"#, 0));
    assert!(err.contains("eval.hypotheses"), "{err}");
    let err = config_error(dir.path(), "target = [\"real\"]\nmethods = [\"skysense\", \"physics-guided\"]\n");
    assert!(err.contains("physics.scene"), "{err}");
    let path = dir.path().join("run.toml");
    std::fs::write(&path, guided(r#"["skysense", "physics-guided"]"#, 16)).unwrap();
    assert!(RunConfig::from_file(&path).is_ok());
    // The physics condition needs a scene too, and the CSI comes first and always.
    let err = config_error(dir.path(), "target = [\"real\"]\ncondition = [\"csi\", \"physics\"]\n");
    assert!(err.contains("physics.scene") && err.contains("physics condition"), "{err}");
    for bad in [r#"["physics"]"#, r#"["physics", "csi"]"#, r#"["csi", "csi"]"#, "[]"] {
        let err = config_error(dir.path(), &format!("target = [\"real\"]\ncondition = {bad}\n"));
        assert!(err.contains("condition") && err.contains(r#"["csi", "physics"]"#), "{bad}: {err}");
    }
    let err = config_error(dir.path(), "target = [\"real\"]\ncondition = [\"doppler\"]\n");
    assert!(err.contains("doppler"), "{err}");
}

#[test]
fn receivers_that_disagree_across_corpora_fail_before_training() {
    torch_threads();
    let dir = tempdir();
    corpus(&dir.path().join("sim"), &["VGH0", "VGH2"]);
    corpus(&dir.path().join("real"), &["VGH0", "VGH1"]);
    let path = dir.path().join("run.toml");
    std::fs::write(&path, "source = [\"sim\"]\ntarget = [\"real\"]\n[frontend]\ntaps = 8\n").unwrap();
    let config = RunConfig::from_file(&path).unwrap();
    let err = Run::open(config, &dir.path().join("out"), true).unwrap_err().to_string();
    assert!(err.contains("sim") && err.contains("VGH1") && err.contains("the run needs"), "{err}");
    assert!(!dir.path().join("out/checkpoints").exists(), "nothing was trained");
}

#[test]
fn no_test_snapshot_reaches_a_training_stage() {
    torch_threads();
    let dir = tempdir();
    corpus(&dir.path().join("real"), &["VGH0", "VGH1"]);
    let path = dir.path().join("run.toml");
    std::fs::write(&path, "target = [\"real\"]\nlabel_fraction = 0.05\nseed = 3\n[frontend]\ntaps = 8\n").unwrap();
    let config = RunConfig::from_file(&path).unwrap();
    let run = Run::open(config, &dir.path().join("out"), true).unwrap();
    let data = run.data();
    let target = &data.target;
    // 300 snapshots in one flight: snapshots 30..270 train; 5% of 240 = 12 labels.
    assert_eq!(target.test_indices(), (0..30).chain(270..300).collect::<Vec<_>>());
    assert_eq!(data.labels.len(), 12);
    assert!(data.labels.iter().all(|&i| (30..270).contains(&i)), "{:?}", data.labels);
    let sampler = SslSampler::new(vec![&target.frames], 4, 16, 9).unwrap();
    for step in 1..=200 {
        for seg in sampler.segments(step) {
            assert!(seg.start >= 30 && seg.start + seg.len <= 270, "{seg:?} reaches test frames");
        }
    }
}

#[test]
fn calibration_flights_are_held_out_of_training_one_flight_always_trains_and_domains_are_coded() {
    torch_threads();
    let dir = tempdir();
    corpus(&dir.path().join("real"), &["VGH0", "VGH1"]);
    // Two flights: the fixture's scenario, and a copy of it under another scenario name.
    let sim = dir.path().join("sim");
    corpus(&sim, &["VGH0", "VGH1"]);
    for entry in std::fs::read_dir(&sim).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        if let Some(rest) = name.strip_prefix("1to2_H15_V11_").filter(|r| r.ends_with(".h5")) {
            std::fs::copy(sim.join(&name), sim.join(format!("3to4_H15_V11_{rest}"))).unwrap();
        }
    }
    let text = |flights: usize| {
        format!(
            "source = [\"sim\"]\ntarget = [\"real\"]\nlabel_fraction = 0.05\n[frontend]\ntaps = 8\n[eval]\ncalibration_flights = {flights}\n"
        )
    };
    let path = dir.path().join("run.toml");
    std::fs::write(&path, text(1)).unwrap();
    let run = Run::open(RunConfig::from_file(&path).unwrap(), &dir.path().join("out"), true).unwrap();
    let data = run.data();
    let frames = &data.sources[0].frames;
    let last = *frames.flights.last().unwrap();
    let held: Vec<usize> = (0..frames.snapshots()).filter(|&i| frames.flights[i] == last).collect();
    assert_eq!((data.calibration.clone(), held.len()), (held.clone(), 300), "the last flight is held out");
    assert!(
        (0..frames.snapshots()).all(|i| frames.train[i] != held.contains(&i)),
        "held out of training, the rest trains"
    );
    let plain = (data.sources[0].frames.feature_len(), data.target.frames.feature_len());
    std::fs::write(&path, text(1) + "[train]\ndomain_token = true\n").unwrap();
    let tokened = Run::open(RunConfig::from_file(&path).unwrap(), &dir.path().join("out-token"), true).unwrap();
    let tokened = tokened.data();
    assert_eq!(
        (tokened.sources[0].frames.feature_len(), tokened.target.frames.feature_len()),
        (plain.0 + 1, plain.1 + 1),
        "every corpus' rows gain the domain code"
    );
    assert_eq!(tokened.target.frames.front_end_len(), data.target.frames.front_end_len());
    std::fs::write(&path, text(2)).unwrap();
    let err = Run::open(RunConfig::from_file(&path).unwrap(), &dir.path().join("out2"), true).unwrap_err().to_string();
    assert!(err.contains("calibration_flights = 2") && err.contains("sim"), "{err}");
}
