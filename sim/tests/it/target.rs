//! Target echo delay, amplitude and Doppler against closed forms and finite differences.

use std::f64::consts::PI;

use skysense_sim::paths::specular::{self, Chain};
use skysense_sim::paths::Tracer;
use skysense_sim::{Interaction, InteractionKind, PathKind, Simulator, TargetState, Vec3};

use crate::util::{rel, shipped};

const C: f64 = 299_792_458.0;

#[test]
fn echo_and_ground_bounce_echo_match_geometry_and_finite_differences() {
    let scene = shipped("open-field");
    let sim = Simulator::new(&scene);
    let lambda = C / scene.radio.carrier_hz;
    let tx = scene.transmitter.position;
    let tx_image = Vec3::new(tx.x, tx.y, -tx.z);
    let p = Vec3::new(20.0, 15.0, 30.0);
    let v = Vec3::new(4.0, -3.0, 1.5);
    let dt = 1e-4;
    for (rx, station) in scene.receivers.iter().enumerate() {
        let r = station.position;
        let r_image = Vec3::new(r.x, r.y, -r.z);
        let paths = sim.target_paths(rx, &TargetState { position: p, velocity: v });
        let echo_len = |q: Vec3| (q - tx).length() + (q - r).length();
        let before_len = |q: Vec3| (q - tx_image).length() + (q - r).length();
        let after_len = |q: Vec3| (q - tx).length() + (q - r_image).length();
        let both_len = |q: Vec3| (q - tx_image).length() + (q - r_image).length();
        let cases: [(PathKind, &dyn Fn(Vec3) -> f64); 4] = [
            (PathKind::Target, &echo_len),
            (PathKind::BOUNCE_TARGET, &before_len),
            (PathKind::TARGET_BOUNCE, &after_len),
            (PathKind::TargetBounces { before: 1, after: 1 }, &both_len),
        ];
        for (kind, length) in cases {
            let path = paths.iter().find(|x| x.kind == kind).unwrap_or_else(|| panic!("{kind}"));
            assert!(rel(path.delay_s, length(p) / C) < 1e-12);
            let fd = -(length(p + v * dt) - length(p - v * dt)) / (2.0 * dt) / lambda;
            assert!(rel(path.doppler_hz, fd) < 1e-6, "{kind}: {} vs {fd}", path.doppler_hz);
        }
        let echo = paths.iter().find(|x| x.kind == PathKind::Target).unwrap();
        let (r1, r2) = ((p - tx).length(), (p - r).length());
        let expected = (scene.target.rcs_m2).sqrt() * lambda / ((4.0 * PI).powf(1.5) * r1 * r2);
        assert!(rel(echo.gain.norm(), expected) < 1e-9);
        assert!(echo.interactions[0].point == p);
        // Only the ground is there to bounce on, and never twice in a row: exactly one path of
        // each kind.
        assert_eq!(paths.len(), 4);
    }
}

#[test]
fn target_out_of_sight_has_no_echo() {
    // Behind the east hall of mirror-ambiguity nothing reaches the UAV.
    let sim = Simulator::new(&shipped("mirror-ambiguity"));
    let hidden = TargetState { position: Vec3::new(0.0, 60.0, 5.0), velocity: Vec3::ZERO };
    assert!(sim.target_paths(0, &hidden).iter().all(|p| p.kind != PathKind::Target));
    let visible = TargetState { position: Vec3::new(0.0, 20.0, 15.0), velocity: Vec3::ZERO };
    assert!(sim.target_paths(0, &visible).iter().any(|p| p.kind == PathKind::Target));
}

/// Every leg chain by brute force: the direct leg when free, then every facet sequence of
/// 1..=`max` facets (no facet twice in a row) traced by the image method, nothing pruned.
fn brute_force_legs(tracer: &Tracer, from: Vec3, to: Vec3, max: usize) -> Vec<Chain> {
    let mut legs = Vec::new();
    if tracer.world.visible(from, to) {
        legs.push(Chain::direct((to - from).length()));
    }
    let n = tracer.world.facets().len();
    let mut sequences: Vec<Vec<usize>> = (0..n).map(|f| vec![f]).collect();
    for _ in 0..max {
        legs.extend(sequences.iter().filter_map(|s| specular::trace(tracer, s, from, to)));
        sequences = sequences
            .iter()
            .flat_map(|s| (0..n).filter(|f| s.last() != Some(f)).map(|f| [s.as_slice(), &[f]].concat()))
            .collect();
    }
    legs
}

#[test]
fn leg_plans_lose_no_path_that_a_brute_force_search_finds() {
    // Scenes with facades, roofs and courtyards; UAV positions on a grid over the flight region,
    // some low between buildings. Every pair of brute-force leg chains with at most the scene's
    // bounces must be among the simulator's target paths, with the same gain, and no other.
    for name in ["ilmenau-twin", "street-canyon", "mirror-ambiguity", "open-field"] {
        let scene = shipped(name);
        let sim = Simulator::new(&scene);
        let surfaces: Vec<_> =
            scene.world.facets().iter().map(|f| scene.surface(f.material, scene.radio.carrier_hz)).collect();
        let max = scene.target.max_bounces;
        assert_eq!(max, scene.radio.reflection_order, "{name}: bounces = true follows the reflection order");
        let (lo, hi) = (scene.flight.min, scene.flight.max);
        let mut bounced = 0;
        for i in 0..27 {
            let t = Vec3::new((i % 3) as f64, (i / 3 % 3) as f64, (i / 9) as f64) * 0.4 + 0.1;
            let p = lo + (hi - lo) * t;
            if scene.world.solid_containing(p).is_some() {
                continue;
            }
            let state = TargetState { position: p, velocity: Vec3::new(3.0, -1.0, 0.5) };
            for rx in 0..scene.receivers.len() {
                let tracer = Tracer::new(&scene, &surfaces, rx);
                let before = brute_force_legs(&tracer, tracer.tx.position, p, max);
                let after = brute_force_legs(&tracer, p, tracer.rx.position, max);
                let radar = scene.target.rcs_m2.sqrt() * tracer.wavelength_m / (4.0 * PI).powf(1.5);
                let uav = Interaction { kind: InteractionKind::Target, point: p };
                let mut want = Vec::new();
                for a in &before {
                    for b in after.iter().filter(|b| a.interactions.len() + b.interactions.len() <= max) {
                        let amplitude = a.coefficient * b.coefficient * (radar / (a.length_m * b.length_m));
                        let interactions = [a.interactions.as_slice(), &[uav], &b.interactions].concat();
                        want.push(tracer.assemble(PathKind::Target, interactions, amplitude, 0.0));
                    }
                }
                let got = sim.target_paths(rx, &state);
                assert_eq!(got, sim.target_paths_of_all(&state)[rx], "{name}: shared Tx legs differ");
                assert_eq!(
                    got.len(),
                    want.len(),
                    "{name} rx {rx} at {p}: {} paths, brute force {}",
                    got.len(),
                    want.len()
                );
                for path in &got {
                    let twin = want.iter().find(|w| w.interactions == path.interactions);
                    let twin = twin.unwrap_or_else(|| panic!("{name} rx {rx} at {p}: {} not found", path.kind));
                    assert!(rel(path.length_m, twin.length_m) < 1e-12);
                    assert!((path.gain - twin.gain).norm() <= 1e-12 * twin.gain.norm(), "{name}: {}", path.kind);
                    bounced += usize::from(path.interactions.len() > 2);
                }
            }
        }
        if name != "open-field" {
            assert!(bounced > 0, "{name}: no two-bounce UAV path at all");
        }
    }
}

#[test]
fn a_depolarizing_uav_keeps_sqrt_one_minus_x_of_its_direct_echo() {
    let mut scene = shipped("ilmenau-twin");
    let co = Simulator::new(&scene);
    scene.target.depolarization = 0.36;
    let depolarizing = Simulator::new(&scene);
    let state = TargetState { position: Vec3::new(10.0, 50.0, 20.0), velocity: Vec3::ZERO };
    let (a, b) = (co.target_paths(0, &state), depolarizing.target_paths(0, &state));
    assert_eq!(a.len(), b.len());
    let echo = |paths: &[skysense_sim::Path]| paths.iter().find(|p| p.kind == PathKind::Target).unwrap().gain;
    assert!((echo(&b) / echo(&a) - 0.8).norm() < 1e-12);
    // Paths with bounces gain cross-polar terms: not all of them scale by 0.8.
    assert!(a.iter().zip(&b).any(|(p, q)| (q.gain / p.gain - 0.8).norm() > 1e-6));
}
