//! Fresnel coefficients and P.2040 parameters against textbook values.

use num_complex::Complex64;
use skysense_sim::material::fresnel::fresnel;
use skysense_sim::material::{ItuMaterial, Material};

use crate::util::rel;

#[test]
fn normal_incidence_on_glass_like_dielectric() {
    // eps_r = 4: n = 2, r = (1 - n) / (1 + n) = -1/3 for TE, +1/3 for TM in this convention.
    let f = fresnel(1.0, Complex64::new(4.0, 0.0));
    assert!((f.perpendicular - Complex64::new(-1.0 / 3.0, 0.0)).norm() < 1e-15);
    assert!((f.parallel - Complex64::new(1.0 / 3.0, 0.0)).norm() < 1e-15);
}

#[test]
fn brewster_angle_cancels_parallel_polarization() {
    let eps: f64 = 6.25;
    let theta_b = eps.sqrt().atan();
    let f = fresnel(theta_b.cos(), Complex64::new(eps, 0.0));
    assert!(f.parallel.norm() < 1e-12);
    assert!(f.perpendicular.norm() > 0.3);
    // Either side of Brewster the TM coefficient changes sign.
    let below = fresnel((theta_b - 0.1).cos(), Complex64::new(eps, 0.0)).parallel.re;
    let above = fresnel((theta_b + 0.1).cos(), Complex64::new(eps, 0.0)).parallel.re;
    assert!(below > 0.0 && above < 0.0);
}

#[test]
fn grazing_incidence_gives_minus_one() {
    let concrete = Material::Itu(ItuMaterial::Concrete).complex_permittivity(3.75e9);
    for eta in [Complex64::new(4.0, 0.0), concrete] {
        let f = fresnel(0.0, eta);
        assert!((f.perpendicular + 1.0).norm() < 1e-15);
        assert!((f.parallel + 1.0).norm() < 1e-15);
        let near = fresnel(1e-6, eta);
        assert!((near.perpendicular + 1.0).norm() < 1e-5);
    }
}

#[test]
fn p2040_parameters_and_metal() {
    // Concrete: eps = 5.24, sigma = 0.0462 f^0.7822; at 10 GHz sigma = 0.0462 * 10^0.7822.
    let (eps, sigma) = Material::Itu(ItuMaterial::Concrete).parameters(10e9);
    assert_eq!(eps, 5.24);
    assert!(rel(sigma, 0.0462 * 10f64.powf(0.7822)) < 1e-12);
    let (eps, sigma) = Material::Itu(ItuMaterial::WetGround).parameters(1e9);
    assert_eq!((eps, sigma), (30.0, 0.15));
    // A near-perfect conductor reflects TE with -1 at any angle.
    let metal = Material::Itu(ItuMaterial::Metal).complex_permittivity(3.75e9);
    for cos in [1.0, 0.5, 0.1] {
        assert!((fresnel(cos, metal).perpendicular + 1.0).norm() < 1e-3);
    }
}

#[test]
fn slabs_follow_the_closed_forms_of_a_single_layer() {
    use skysense_sim::material::fresnel::Reflector;
    let lambda = 0.08;
    let eps: f64 = 6.25; // n = 2.5
    let eta = Complex64::new(eps, 0.0);
    let r = fresnel(1.0, eta).perpendicular;
    let slab = |d: f64, cos: f64, eta: Complex64| Reflector { eta, thickness_m: Some(d) }.coefficients(cos, lambda);
    // A vanishing layer reflects nothing; a lossless half-wave layer (q = pi) is transparent.
    assert!(slab(1e-12, 1.0, eta).perpendicular.norm() < 1e-9);
    let half_wave = lambda / (2.0 * eps.sqrt());
    let f = slab(half_wave, 1.0, eta);
    assert!(f.perpendicular.norm() < 1e-12 && f.parallel.norm() < 1e-12, "{f:?}");
    // A quarter-wave layer (q = pi / 2) reflects 2 r / (1 + r^2), the most a layer can.
    let f = slab(half_wave / 2.0, 1.0, eta);
    assert!((f.perpendicular - 2.0 * r / (1.0 + r * r)).norm() < 1e-12, "{f:?}");
    // At oblique incidence the phase thickness is q = (2 pi d / lambda) sqrt(eps - sin^2 t).
    let cos = 0.6f64;
    let q_half = lambda / (2.0 * (eps - (1.0 - cos * cos)).sqrt());
    assert!(slab(q_half, cos, eta).parallel.norm() < 1e-12);
    // A thick lossy layer reflects as the half-space.
    let lossy = Complex64::new(5.0, -2.0);
    let (thick, half) = (slab(5.0, cos, lossy), fresnel(cos, lossy));
    assert!((thick.perpendicular - half.perpendicular).norm() < 1e-12);
    assert!((thick.parallel - half.parallel).norm() < 1e-12);
}
