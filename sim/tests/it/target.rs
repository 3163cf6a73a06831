//! Target echo delay, amplitude and Doppler against closed forms and finite differences.

use std::f64::consts::PI;

use skysense_sim::{PathKind, Simulator, TargetState, Vec3};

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
        let cases: [(PathKind, &dyn Fn(Vec3) -> f64); 3] = [
            (PathKind::Target, &echo_len),
            (PathKind::TargetBounceBefore, &before_len),
            (PathKind::TargetBounceAfter, &after_len),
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
        // Only the ground is there to bounce on: exactly one path of each kind.
        assert_eq!(paths.len(), 3);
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
