//! open-field against the closed-form two-ray model.

use std::f64::consts::PI;

use num_complex::Complex64;
use skysense_sim::{PathKind, Simulator};

use crate::util::{rel, shipped};

const C: f64 = 299_792_458.0;

/// Textbook vertical-polarization ground reflection coefficient for grazing angle `psi`.
fn gamma_vertical(eta: Complex64, psi: f64) -> Complex64 {
    let root = (eta - psi.cos().powi(2)).sqrt();
    (eta * psi.sin() - root) / (eta * psi.sin() + root)
}

#[test]
fn los_and_ground_paths_match_the_two_ray_model() {
    let scene = shipped("open-field");
    let sim = Simulator::new(&scene);
    let f = 3.75e9;
    let lambda = C / f;
    // ITU-R P.2040 medium dry ground: eps = 15 f^-0.1, sigma = 0.035 f^1.63 (f in GHz).
    let eps = 15.0 * 3.75f64.powf(-0.1);
    let sigma = 0.035 * 3.75f64.powf(1.63);
    let eta = Complex64::new(eps, -sigma / (2.0 * PI * f * 8.854_187_812_8e-12));
    let tx = scene.transmitter.position;
    for (rx, station) in scene.receivers.iter().enumerate() {
        let r = station.position;
        let horizontal = ((r.x - tx.x).powi(2) + (r.y - tx.y).powi(2)).sqrt();
        let d1 = (horizontal.powi(2) + (tx.z - r.z).powi(2)).sqrt();
        let d2 = (horizontal.powi(2) + (tx.z + r.z).powi(2)).sqrt();
        let psi = ((tx.z + r.z) / horizontal).atan();
        let phase = |d: f64| Complex64::from_polar(1.0, -2.0 * PI * d / lambda);
        let expected_los = phase(d1) * (lambda / (4.0 * PI * d1));
        let expected_ground = gamma_vertical(eta, psi) * phase(d2) * (lambda / (4.0 * PI * d2));

        let paths = sim.static_paths(rx);
        assert_eq!(paths.len(), 2, "{paths:?}");
        let los = paths.iter().find(|p| p.kind == PathKind::LineOfSight).unwrap();
        let ground = paths.iter().find(|p| p.kind == PathKind::Ground).unwrap();
        assert!((los.delay_s - d1 / C).abs() < 1e-12);
        assert!((ground.delay_s - d2 / C).abs() < 1e-12);
        assert!((los.gain - expected_los).norm() / expected_los.norm() < 1e-6);
        assert!((ground.gain - expected_ground).norm() / expected_ground.norm() < 1e-6);
        assert_eq!((los.doppler_hz, ground.doppler_hz), (0.0, 0.0));
        // The specular point is where the straight line to the Rx's image meets the ground.
        let q = ground.interactions[0].point;
        assert!(q.z.abs() < 1e-12);
        assert!(rel(((q.x - tx.x).powi(2) + (q.y - tx.y).powi(2)).sqrt(), horizontal * tx.z / (tx.z + r.z)) < 1e-9);
        // Angles: LoS departs towards the Rx, ground path arrives from below the horizon.
        assert!((los.departure - (r - tx).normalize()).length() < 1e-12);
        assert!((ground.aoa().elevation_rad + psi).abs() < 1e-9);
    }
}

#[test]
fn report_lists_every_receiver_and_path_kind() {
    let sim = Simulator::new(&shipped("open-field"));
    let state = skysense_sim::TargetState {
        position: skysense_sim::Vec3::new(10.0, 10.0, 30.0),
        velocity: skysense_sim::Vec3::new(1.0, 0.0, 0.0),
    };
    let text = sim.report(&state).to_string();
    for needle in
        ["receiver RX0", "receiver RX1", "receiver RX2", "los", "ground", "target", "bounce+target", "target+bounce"]
    {
        assert!(text.contains(needle), "missing `{needle}` in\n{text}");
    }
}
