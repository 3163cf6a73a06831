//! Element patterns and steering vectors against their definitions.

use std::f64::consts::PI;

use num_complex::Complex64;
use skysense_sim::{Array, ElementPattern, Vec3};

fn db(x: f64) -> f64 {
    10.0 * x.log10()
}

#[test]
fn tr38901_pattern_values() {
    let p = ElementPattern::Tr38901;
    let dir = |az: f64, el: f64| {
        let (az, el) = (az.to_radians(), el.to_radians());
        Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin())
    };
    assert!((db(p.gain(dir(0.0, 0.0))) - 8.0).abs() < 1e-12);
    // Half-power beamwidth 65 deg: -3 dB at 32.5 deg off boresight in either plane.
    assert!((db(p.gain(dir(32.5, 0.0))) - 5.0).abs() < 1e-12);
    assert!((db(p.gain(dir(0.0, 32.5))) - 5.0).abs() < 1e-12);
    // Front-to-back ratio 30 dB.
    assert!((db(p.gain(dir(180.0, 0.0))) + 22.0).abs() < 1e-12);
    assert_eq!(ElementPattern::Isotropic.gain(dir(123.0, -40.0)), 1.0);
}

#[test]
fn ula_steering_has_the_textbook_phase_progression() {
    let lambda = 0.08;
    // Boresight North: elements along local y = West (-x), spaced lambda / 2, centred.
    let ula = Array::new(1, 4, lambda / 2.0, ElementPattern::Isotropic, PI / 2.0, 0.0);
    assert_eq!(ula.len(), 4);
    assert!((ula.elements[0] - Vec3::new(0.75 * lambda, 0.0, 0.0)).length() < 1e-15);
    let theta: f64 = 0.4; // angle from broadside (North) towards West
    let dir = Vec3::new(-theta.sin(), theta.cos(), 0.0);
    let mut a = vec![Complex64::new(0.0, 0.0); 4];
    ula.steering(dir, lambda, &mut a);
    for n in 0..3 {
        let step = a[n + 1] / a[n];
        assert!((step - Complex64::from_polar(1.0, PI * theta.sin())).norm() < 1e-12);
    }
    // Broadside: all elements in phase.
    ula.steering(Vec3::Y, lambda, &mut a);
    assert!(a.iter().all(|x| (x - Complex64::new(1.0, 0.0)).norm() < 1e-12));
}

#[test]
fn upa_is_a_rows_by_columns_grid_in_the_boresight_plane() {
    let upa = Array::new(2, 3, 0.5, ElementPattern::Tr38901, 0.0, 0.0);
    assert_eq!(upa.len(), 6);
    assert!(upa.elements.iter().all(|e| e.x.abs() < 1e-15));
    let zs: Vec<f64> = upa.elements.iter().map(|e| e.z).collect();
    assert_eq!(zs, [-0.25, -0.25, -0.25, 0.25, 0.25, 0.25]);
    // Tilted up 10 deg, the pattern peaks 10 deg above the horizon.
    let tilted = Array::new(1, 1, 0.5, ElementPattern::Tr38901, 0.0, 10f64.to_radians());
    let up = Vec3::new(10f64.to_radians().cos(), 0.0, 10f64.to_radians().sin());
    assert!((db(tilted.gain(up)) - 8.0).abs() < 1e-9);
}
