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
