//! Diffuse scattering: the specular paths keep `1 - S^2` of their power, and the ground is
//! sampled over the patch under the stations and the flight region.

use skysense_sim::{PathKind, Simulator, TargetState, Vec3};

use crate::util::{minimal, parse, rel};

const BUILDING: &str = r#"
[[buildings]]
shape = "box"
name = "hall"
material = "concrete"
min = [10.0, 20.0, 0.0]
max = [40.0, 40.0, 15.0]
"#;

fn diffuse(s: f64, margin: f64) -> String {
    format!("[diffuse]\nscattering_coefficient = {s}\ndensity_per_m2 = 0.01\nground_margin_m = {margin}\n")
}

#[test]
fn specular_paths_keep_the_unscattered_share_of_their_field() {
    let plain = Simulator::new(&parse(&minimal(BUILDING)).unwrap());
    let rough = Simulator::new(&parse(&minimal(&format!("{BUILDING}{}", diffuse(0.6, 0.0)))).unwrap());
    // sqrt(1 - 0.6^2) = 0.8 per bounce.
    let specular = |sim: &Simulator| -> Vec<_> {
        sim.static_paths(0).iter().filter(|p| p.kind != PathKind::Diffuse).cloned().collect()
    };
    let (a, b) = (specular(&plain), specular(&rough));
    assert_eq!(a.len(), b.len());
    assert!(a.iter().any(|p| p.interactions.len() == 2), "no second-order path to check");
    for (p, q) in a.iter().zip(&b) {
        assert_eq!(p.interactions, q.interactions);
        let want = 0.8f64.powi(p.interactions.len() as i32);
        assert!(rel(q.gain.norm() / p.gain.norm(), want) < 1e-12, "{}: {}", p.kind, q.gain.norm() / p.gain.norm());
    }
    let state = TargetState { position: Vec3::new(20.0, 10.0, 12.0), velocity: Vec3::ZERO };
    let (a, b) = (plain.target_paths(0, &state), rough.target_paths(0, &state));
    assert!(a.iter().any(|p| p.interactions.len() == 3), "no two-bounce UAV path to check");
    for (p, q) in a.iter().zip(&b) {
        let want = 0.8f64.powi(p.interactions.len() as i32 - 1);
        assert!(rel(q.gain.norm() / p.gain.norm(), want) < 1e-12, "{}", p.kind);
    }
}

#[test]
fn the_ground_is_sampled_under_the_stations_and_the_flight_region() {
    // Flight region (-50..50)^2, Tx at the origin, RX0 at (50, 0): with a 10 m margin the patch
    // is (-60..60)^2 = 14,400 m^2, 144 points at 0.01 per m^2; in the open every one is seen
    // by both stations.
    let scene = parse(&minimal(&diffuse(0.5, 10.0))).unwrap();
    let sim = Simulator::new(&scene);
    let ground: Vec<_> = sim.static_paths(0).iter().filter(|p| p.kind == PathKind::Diffuse).collect();
    assert_eq!(ground.len(), 144);
    for path in &ground {
        let p = path.interactions[0].point;
        assert!(p.z == 0.0 && p.x.abs() <= 60.0 && p.y.abs() <= 60.0, "{p}");
    }
    // The points cover the patch: each quadrant holds about a quarter.
    let quadrant = ground.iter().filter(|p| p.interactions[0].point.x > 0.0 && p.interactions[0].point.y > 0.0).count();
    assert!((20..=52).contains(&quadrant), "{quadrant} of 144 in one quadrant");
}
