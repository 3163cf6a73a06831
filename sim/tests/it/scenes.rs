//! Every shipped scene loads and yields paths; scene-specific facts hold.

use skysense_sim::{PathKind, Scene, Simulator, TargetState, Vec3};

use crate::util::{rel, scenes_dir, shipped};

#[test]
fn every_shipped_scene_loads_and_traces() {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(scenes_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let scene = Scene::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
            let sim = Simulator::new(&scene);
            let centre = (scene.flight.min + scene.flight.max) * 0.5;
            let state = TargetState { position: centre, velocity: Vec3::new(3.0, 0.0, 0.0) };
            for rx in 0..sim.receivers().len() {
                assert!(!sim.paths(rx, &state).is_empty(), "{} rx {rx} has no path", scene.name);
            }
            names.push(scene.name);
        }
    }
    names.sort();
    assert_eq!(
        names,
        ["example", "ilmenau-twin", "ilmenau-twin-perturbed", "mirror-ambiguity", "open-field", "street-canyon"]
    );
}

#[test]
fn ilmenau_receivers_match_the_dataset_geometry() {
    let scene = shipped("ilmenau-twin");
    // Dataset positions relative to the SAPOS station, minus the local origin (-140, 1250).
    let documented = [("VGH0", -119.18, 1238.43), ("VGH1", -130.62, 1245.66), ("VGH2", -164.82, 1267.49)];
    for (station, (name, e, n)) in scene.receivers.iter().zip(documented) {
        assert_eq!(station.name, name);
        assert!((station.position.x - (e + 140.0)).abs() < 1e-9);
        assert!((station.position.y - (n - 1250.0)).abs() < 1e-9);
        assert_eq!(station.position.z, 15.0);
    }
    // Nearly collinear: VGH1 is within 0.5 m of the line VGH0-VGH2, which is about 54 m long.
    let (a, b, c) = (scene.receivers[0].position, scene.receivers[1].position, scene.receivers[2].position);
    let line = (c - a).normalize();
    let off = (b - a) - line * (b - a).dot(line);
    assert!(off.length() < 0.5, "VGH1 off the line by {}", off.length());
    assert!(rel((c - a).length(), 54.1) < 0.01);
    assert_eq!(scene.flight.altitudes_m, [15.0, 30.0]);
}

#[test]
fn mirror_scene_blinds_rx0_but_not_the_others() {
    let sim = Simulator::new(&shipped("mirror-ambiguity"));
    let a = TargetState { position: Vec3::new(10.0, 12.0, 15.0), velocity: Vec3::new(2.0, 3.0, 0.5) };
    let b = TargetState { position: Vec3::new(10.0, -12.0, 15.0), velocity: Vec3::new(2.0, -3.0, 0.5) };
    let signature = |rx: usize, s: &TargetState| {
        let mut v: Vec<(f64, f64, f64)> =
            sim.paths(rx, s).iter().map(|p| (p.delay_s, p.gain.norm(), p.doppler_hz)).collect();
        v.sort_by(|x, y| x.partial_cmp(y).unwrap());
        v
    };
    let (sa, sb) = (signature(0, &a), signature(0, &b));
    assert_eq!(sa.len(), sb.len());
    assert!(sa.iter().filter(|p| p.2 != 0.0).count() >= 2, "need target paths: {sa:?}");
    for (x, y) in sa.iter().zip(&sb) {
        assert!(rel(x.0, y.0) < 1e-12 && rel(x.1, y.1) < 1e-9 && (x.2 - y.2).abs() < 1e-9);
    }
    let (ca, cb) = (sim.clean_cfr(0, &a), sim.clean_cfr(0, &b));
    let diff: f32 = ca.data.iter().zip(&cb.data).map(|(x, y)| (x - y).norm()).sum();
    let norm: f32 = ca.data.iter().map(|x| x.norm()).sum();
    assert!(diff / norm < 1e-5, "RX0 CFRs differ by {}", diff / norm);
    for rx in [1, 2] {
        let targets = |s| signature(rx, s).into_iter().filter(|p| p.2 != 0.0).collect::<Vec<_>>();
        assert_ne!(targets(&a), targets(&b), "RX{rx} must break the tie");
    }
    assert!(sim.static_paths(0).iter().any(|p| matches!(p.kind, PathKind::Reflection { .. })));
}

#[test]
fn moved_tops_replace_the_files_and_unknown_or_mesh_buildings_are_named() {
    use skysense_sim::scene::{Problem, SceneError};
    use std::collections::BTreeMap;

    let twin = scenes_dir().join("ilmenau-twin.toml");
    let top = |scene: &Scene, name: &str| scene.buildings.iter().find(|b| b.name == name).unwrap().top_m();
    let surveyed = Scene::from_file(&twin).unwrap();
    // The file's own tops: the main block extruded 13.5 m, the east wing a box up to 16 m.
    assert!(rel(top(&surveyed, "main"), 13.5) < 1e-12 && rel(top(&surveyed, "east-wing"), 16.0) < 1e-12);
    let tops = BTreeMap::from([("main".to_string(), 14.1), ("east-wing".to_string(), 15.25)]);
    let moved = Scene::from_file_with_tops(&twin, &tops).unwrap();
    assert!(rel(top(&moved, "main"), 14.1) < 1e-12, "{}", top(&moved, "main"));
    assert!(rel(top(&moved, "east-wing"), 15.25) < 1e-12, "{}", top(&moved, "east-wing"));
    assert!(rel(top(&moved, "tower"), top(&surveyed, "tower")) < 1e-12, "an unnamed building keeps its top");
    // The same scene as the file written with that height.
    let text = std::fs::read_to_string(&twin).unwrap();
    let edited = text.replace("height_m = 13.5\n", "height_m = 14.1\n");
    assert_ne!(edited, text);
    let from_text = Scene::from_toml_str(&edited, &twin).unwrap();
    let state = TargetState { position: Vec3::new(-10.0, 60.0, 25.0), velocity: Vec3::ZERO };
    let one = Scene::from_file_with_tops(&twin, &BTreeMap::from([("main".to_string(), 14.1)])).unwrap();
    let (moved_sim, edited_sim) = (Simulator::new(&one), Simulator::new(&from_text));
    for rx in 0..3 {
        assert_eq!(moved_sim.clean_cfr(rx, &state).data, edited_sim.clean_cfr(rx, &state).data);
    }
    let problem = |name: &str| match Scene::from_file_with_tops(&twin, &BTreeMap::from([(name.to_string(), 20.0)])) {
        Err(SceneError::Invalid { field, problem, .. }) => (field, problem),
        other => panic!("{other:?}"),
    };
    assert_eq!(problem("annex"), ("buildings.annex".into(), Problem::UnknownBuilding { name: "annex".into() }));
    assert_eq!(problem("tower"), ("buildings.tower".into(), Problem::MeshTop));
}
