//! Fresnel reflection coefficients of a half-space of complex relative permittivity `eta`
//! seen from vacuum, for the angle of incidence theta measured from the surface normal:
//!
//! - perpendicular (TE, s): `r_s = (cos t - sqrt(eta - sin^2 t)) / (cos t + sqrt(eta - sin^2 t))`
//! - parallel (TM, p):      `r_p = (eta cos t - sqrt(eta - sin^2 t)) / (eta cos t + sqrt(eta - sin^2 t))`
//!
//! With these conventions both tend to -1 at grazing incidence, `r_p = -r_s` at normal incidence,
//! and `r_p = 0` at the Brewster angle `atan(sqrt(eps_r))` of a lossless dielectric.

use num_complex::Complex64;

use crate::math::Vec3;

/// Reflection coefficients for both polarizations (dimensionless, complex).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fresnel {
    /// Perpendicular (TE, s) polarization coefficient.
    pub perpendicular: Complex64,
    /// Parallel (TM, p) polarization coefficient.
    pub parallel: Complex64,
}

/// Fresnel coefficients for incidence with `cos_theta` = cosine of the angle from the normal
/// (in [0, 1]) on a surface of complex relative permittivity `eta`.
pub fn fresnel(cos_theta: f64, eta: Complex64) -> Fresnel {
    let cos_t = cos_theta.clamp(0.0, 1.0);
    let sin2 = 1.0 - cos_t * cos_t;
    let root = (eta - sin2).sqrt();
    Fresnel { perpendicular: (cos_t - root) / (cos_t + root), parallel: (eta * cos_t - root) / (eta * cos_t + root) }
}

/// Antenna polarization used by the scalar reflection model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Polarization {
    /// Electric field vertical (along z): TM over the ground, TE off vertical walls.
    Vertical,
    /// Electric field horizontal: TE over the ground, TM off vertical walls.
    Horizontal,
}

/// Scalar reflection coefficient of one bounce: the TE and TM coefficients weighted by the share
/// `w` of the antenna polarization that lies perpendicular to the plane of incidence,
/// `Gamma = w r_s + (1 - w) r_p`, where for vertical polarization `w = (z . s)^2` with
/// `s = (d x n) / |d x n|` (d: incoming unit direction, n: unit surface normal), and
/// `1 - (z . s)^2` for horizontal. At normal incidence (s undefined) `Gamma = r_s`.
pub fn reflection_coefficient(incoming: Vec3, normal: Vec3, eta: Complex64, polarization: Polarization) -> Complex64 {
    let cos_theta = incoming.dot(normal).abs();
    let f = fresnel(cos_theta, eta);
    let cross = incoming.cross(normal);
    let norm = cross.length();
    if norm < 1e-12 {
        return f.perpendicular;
    }
    let z_share = (cross.z / norm).powi(2);
    let w = match polarization {
        Polarization::Vertical => z_share,
        Polarization::Horizontal => 1.0 - z_share,
    };
    f.perpendicular * w + f.parallel * (1.0 - w)
}
