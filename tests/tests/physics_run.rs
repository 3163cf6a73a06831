//! The physics methods (`physics`, `physics-track`) as a run's methods on a small synthesized
//! corpus: no labels are used, no model is trained, and with the scene the corpus was made
//! from as their model they place the UAV far better than the mean labelled position.

use std::path::Path;

use skysense_learn::Method;
use skysense_pipeline::cli::run::{run_stage, RunArgs, Stage};
use skysense_pipeline::eval::MethodResult;
use skysense_pipeline::synth::{synthesize, SynthSettings};
use skysense_sim::Realism;

use crate::util::{record, seed, tempdir};

#[test]
fn the_physics_methods_localize_with_the_scene_model() {
    let dir = tempdir();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/ilmenau-twin.toml");
    let settings = SynthSettings {
        flights: 2,
        seed: seed(21),
        realism: Realism::ideal(),
        decimate: 32,
        max_snapshots: Some(500),
        ..SynthSettings::new(&scene, dir.path().join("target"))
    };
    synthesize(&settings, &indicatif::ProgressBar::hidden()).unwrap();
    let run = format!(
        "target = [\"target\"]\nlabel_fraction = 0.05\nseed = {}\nmethods = [\"physics\", \"physics-track\"]\n\
         [pretrain]\nsteps = 0\n[physics]\nscene = {:?}\n",
        seed(3),
        scene.display().to_string()
    );
    std::fs::write(dir.path().join("run.toml"), run).unwrap();
    let out = dir.path().join("run");
    let args = RunArgs {
        config: Some(dir.path().join("run.toml")),
        out: out.clone(),
        no_sim: true,
        label_curve: vec![],
        table: false,
        latency: false,
    };
    let evaluation = run_stage(&args, Stage::Sim2Real).unwrap().expect("sim2real evaluates");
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
    // physics-track 0.13-0.73 (2.9-15.9 m; where the tracker keeps a wrong place on the ring
    // it is worse than the snapshot fits).
    assert!(track < 0.9 * reference, "physics-track {track} cm against the mean position's {reference} cm");
    assert!(snapshot < 0.75 * reference, "physics {snapshot} cm against the mean position's {reference} cm");
}
