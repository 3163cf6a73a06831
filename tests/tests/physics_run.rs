//! The physics methods (`physics`, `physics-track`) as a run's methods on a small synthesized
//! corpus: no labels are used, no model is trained, and with the scene the corpus was made
//! from as their model they place the UAV far better than the mean labelled position. And
//! `physics-guided`, the tracker with SkySense's fused posterior as its prior, in a run that
//! trains SkySense: its record, its estimates in `report/estimates.json`, its error. And the
//! learned methods conditioned on the tracker's estimates (`condition = ["csi", "physics"]`)
//! against the same run without.

use std::path::Path;

use skysense_learn::Method;
use skysense_pipeline::cli::run::{run_stage, RunArgs, Stage};
use skysense_pipeline::eval::MethodResult;
use skysense_pipeline::run::Evaluation;
use skysense_pipeline::synth::{synthesize, SynthSettings};
use skysense_sim::Realism;

use crate::util::{record, seed, tempdir, tiny_model_toml, torch_threads};

/// The shipped twin's scene file.
fn twin() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/ilmenau-twin.toml")
}

/// Synthesizes `flights` ideal flights of the twin with `seed` into `out`, every 32nd snapshot,
/// at most 500 per flight.
fn corpus(out: &Path, flights: usize, seed: u64) {
    corpus_every(out, flights, seed, 32, 500);
}

/// [`corpus`] with every `decimate`-th snapshot, at most `max_snapshots` per flight.
fn corpus_every(out: &Path, flights: usize, seed: u64, decimate: usize, max_snapshots: usize) {
    let settings = SynthSettings {
        flights,
        seed,
        realism: Realism::ideal(),
        decimate,
        max_snapshots: Some(max_snapshots),
        ..SynthSettings::new(twin(), out)
    };
    synthesize(&settings, &indicatif::ProgressBar::hidden()).unwrap();
}

/// Runs `sim2real` with the run file `run` (written to `dir/run.toml`) into `dir/run`: the
/// output folder and the evaluation. `no_sim` leaves the simulated corpora out.
fn sim2real(dir: &Path, run: &str, no_sim: bool) -> (std::path::PathBuf, Evaluation) {
    std::fs::write(dir.join("run.toml"), run).unwrap();
    let out = dir.join("run");
    let args = RunArgs {
        config: Some(dir.join("run.toml")),
        out: out.clone(),
        no_sim,
        label_curve: vec![],
        table: false,
        latency: false,
    };
    let evaluation = run_stage(&args, Stage::Sim2Real).unwrap().expect("sim2real evaluates");
    (out, evaluation)
}

#[test]
fn the_physics_methods_localize_with_the_scene_model() {
    let dir = tempdir();
    let scene = twin();
    corpus(&dir.path().join("target"), 2, seed(21));
    let run = format!(
        "target = [\"target\"]\nlabel_fraction = 0.05\nseed = {}\nmethods = [\"physics\", \"physics-track\"]\n\
         [pretrain]\nsteps = 0\n[physics]\nscene = {:?}\n",
        seed(3),
        scene.display().to_string()
    );
    let (out, evaluation) = sim2real(dir.path(), &run, true);
    eprintln!("{}", evaluation.summary);
    let metrics: Vec<MethodResult> =
        serde_json::from_str(&std::fs::read_to_string(out.join("report/metrics.json")).unwrap()).unwrap();
    assert_eq!(metrics.len(), 2, "physics and physics-track, fused view only");
    let reference = evaluation.mean_predictor.mean_cm;
    let mean_cm = |method: Method| {
        let r = metrics.iter().find(|r| r.method == method).unwrap();
        assert_eq!((r.view.as_str(), r.backbone.as_str()), ("fusion", "-"));
        assert!(r.stats.mean_cm.is_finite());
        r.stats.mean_cm
    };
    let (snapshot, track) = (mean_cm(Method::Physics), mean_cm(Method::PhysicsTrack));
    record("physics-run", &[("physics_cm", snapshot), ("physics_track_cm", track), ("mean_position_cm", reference)]);
    // Measured over SKYSENSE_TEST_SEED 0..4: physics 0.21-0.56 of the mean position's error,
    // physics-track 0.20-0.74 (4.3-16.2 m; where the tracker keeps a wrong place on the ring
    // it is worse than the snapshot fits).
    assert!(track < 0.9 * reference, "physics-track {track} cm against the mean position's {reference} cm");
    assert!(snapshot < 0.75 * reference, "physics {snapshot} cm against the mean position's {reference} cm");
}

#[test]
fn physics_guided_takes_skysense_posterior_as_its_prior() {
    // The target re-flies the source's flights (as in the sim2real test), so the tiny SkySense
    // learns a usable prior in a few hundred steps.
    let dir = tempdir();
    corpus(&dir.path().join("sim"), 4, seed(23));
    corpus(&dir.path().join("target"), 4, seed(23));
    let run = format!(
        "source = [\"sim\"]\ntarget = [\"target\"]\nlabel_fraction = 0.05\nseed = {}\ntorch_threads = {}\n\
         methods = [\"skysense\", \"physics-track\", \"physics-guided\"]\n\
         [frontend]\ntaps = 64\nclutter = \"centred\"\nwindow = 32\n[pretrain]\nsteps = 0\n\
         [train]\nsource_steps = 600\ntarget_steps = 60\nbatch_size = 64\n\
         [eval]\nsteps = [1]\nhypotheses = 8\ncalibration_flights = 1\n[physics]\nscene = {:?}\n{}",
        seed(3),
        torch_threads(),
        twin().display().to_string(),
        tiny_model_toml(64)
    );
    let (out, evaluation) = sim2real(dir.path(), &run, false);
    eprintln!("{}", evaluation.summary);
    let fused = |method: Method| {
        evaluation.results.iter().find(|r| r.method == method && r.view == "fusion").expect("a fused record").clone()
    };
    let (skysense, track, guided) =
        (fused(Method::Skysense), fused(Method::PhysicsTrack), fused(Method::PhysicsGuided));
    assert!(guided.calibration.is_some() && track.calibration.is_some(), "the fits' covariances are scored");

    // The estimates file: the test snapshots' truth, and each headline record's estimates.
    let estimates: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report/estimates.json")).unwrap()).unwrap();
    let count = guided.stats.count;
    assert_eq!(estimates["snapshots"].as_array().unwrap().len(), count);
    assert_eq!(estimates["truth_m"].as_array().unwrap().len(), count);
    let entry = estimates["estimates"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["method"] == "physics-guided")
        .expect("physics-guided's estimates");
    let positions: Vec<[f64; 3]> = serde_json::from_value(entry["positions_m"].clone()).unwrap();
    let truth: Vec<[f64; 3]> = serde_json::from_value(estimates["truth_m"].clone()).unwrap();
    let rescored = skysense_pipeline::eval::ErrorStats::from_positions(&positions, &truth).unwrap();
    assert!((rescored.mean_cm - guided.stats.mean_cm).abs() < 1e-6, "the file holds what was scored");

    let reference = evaluation.mean_predictor.mean_cm;
    let (s, t, g) = (skysense.stats.mean_cm, track.stats.mean_cm, guided.stats.mean_cm);
    record(
        "physics-guided-run",
        &[("skysense_cm", s), ("physics_track_cm", t), ("physics_guided_cm", g), ("mean_position_cm", reference)],
    );
    // Measured over SKYSENSE_TEST_SEED 0..4: SkySense 0.60-0.84 of the mean position's error,
    // physics-track 0.21-0.42, physics-guided 0.17-0.33 and 0.51-0.87 of physics-track's.
    assert!(g < 0.6 * reference, "physics-guided {g} cm against the mean position's {reference} cm");
    assert!(g < t, "physics-guided {g} cm against physics-track's {t} cm");
}

#[test]
fn conditioning_on_the_physics_lowers_the_learned_methods_error() {
    // Target flights the source never flew: without the physics the tiny models are a cloud.
    // Every 64th snapshot, 250 a flight (the stretch of `corpus`'s flights at half the count:
    // the tracker's cost is per snapshot).
    let dir = tempdir();
    corpus_every(&dir.path().join("sim"), 4, seed(25), 64, 250);
    corpus_every(&dir.path().join("target"), 3, seed(26), 64, 250);
    let run = |condition: &str| {
        format!(
            "source = [\"sim\"]\ntarget = [\"target\"]\nlabel_fraction = 0.05\nseed = {}\ntorch_threads = {}\n\
             condition = {condition}\nstations = \"centralized\"\n\
             methods = [\"skysense\", \"discriminative\", \"physics-track\"]\n\
             [frontend]\ntaps = 64\nclutter = \"centred\"\nwindow = 32\n[pretrain]\nsteps = 0\n\
             [train]\nsource_steps = 600\ntarget_steps = 60\nbatch_size = 64\n\
             [eval]\nsteps = [1]\nhypotheses = 8\n[physics]\nscene = {:?}\n{}",
            seed(3),
            torch_threads(),
            twin().display().to_string(),
            tiny_model_toml(64)
        )
    };
    let fused = |evaluation: &Evaluation, method: Method| {
        let r = evaluation.results.iter().find(|r| r.method == method && r.view == "fusion").expect("a fused record");
        r.stats.mean_cm
    };
    let errors_of =
        |e: &Evaluation| [Method::Skysense, Method::Discriminative, Method::PhysicsTrack].map(|m| fused(e, m));
    let mut errors = Vec::new();
    for (name, condition) in [("csi", "[\"csi\"]"), ("physics", "[\"csi\", \"physics\"]")] {
        let sub = dir.path().join(name);
        std::fs::create_dir_all(&sub).unwrap();
        for corpus in ["sim", "target"] {
            std::os::unix::fs::symlink(dir.path().join(corpus), sub.join(corpus)).unwrap();
        }
        let (out, evaluation) = sim2real(&sub, &run(condition), false);
        eprintln!("{name}:\n{}", evaluation.summary);
        errors.push(errors_of(&evaluation));
        if name == "physics" {
            // The run opened again (`eval`) reads the tracker's estimates it kept and scores the
            // same.
            let kept = ["target-0", "source-0"].map(|c| out.join(format!("features/{c}.physics.json")));
            let written = kept.clone().map(|f| std::fs::metadata(f).unwrap().modified().unwrap());
            let args = RunArgs {
                config: Some(sub.join("run.toml")),
                out: out.clone(),
                no_sim: false,
                label_curve: vec![],
                table: false,
                latency: false,
            };
            let again = run_stage(&args, Stage::Eval).unwrap().expect("eval evaluates");
            assert_eq!(errors_of(&again), errors_of(&evaluation), "the same estimates");
            for (file, time) in kept.iter().zip(written) {
                assert_eq!(std::fs::metadata(file).unwrap().modified().unwrap(), time, "{} made again", file.display());
            }
        }
    }
    let ([s0, d0, t0], [s1, d1, t1]) = (errors[0], errors[1]);
    assert_eq!(t0, t1, "physics-track does not depend on the condition");
    record(
        "physics-condition-run",
        &[
            ("skysense_cm", s0),
            ("skysense_physics_cm", s1),
            ("discriminative_cm", d0),
            ("discriminative_physics_cm", d1),
            ("physics_track_cm", t0),
        ],
    );
    // Measured over SKYSENSE_TEST_SEED 0..4 (the horizontal origins, the Kalman tracks): with
    // the physics SkySense 0.18-0.52 of its error without, the discriminative baseline
    // 0.14-0.34, SkySense 0.44-0.98 of physics-track's (3.5-11.1 m); with the alpha-beta tracks
    // before, 0.20-0.60, 0.17-0.37 and 0.47-1.31. Columns alone, without the origins, gave
    // 0.91-0.93 and 0.71-0.85 (seeds 0, 1).
    assert!(s1 < 0.7 * s0, "SkySense: {s1} cm with the physics against {s0} cm without");
    assert!(d1 < 0.6 * d0, "discriminative: {d1} cm with the physics against {d0} cm without");
    assert!(s1 < 1.3 * t1, "SkySense with the physics {s1} cm against physics-track's {t1} cm");
}
