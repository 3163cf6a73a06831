//! Scalar and vector types and physical constants, chosen once for the crate.
//!
//! Geometry is f64 throughout (positions in metres, ENU frame: x = East, y = North, z = Up);
//! CFR samples are stored as `Complex32`.

use num_complex::Complex64;

/// A 3D vector or point in the local ENU frame (m, or m/s for velocities). This is parry3d's
/// glam-style `DVec3`, re-exported so callers need no glam dependency.
pub use parry3d_f64::math::Vector as Vec3;

/// Speed of light in vacuum (m/s), defined in the lowest crate that needs it.
pub use skysense_dsp::SPEED_OF_LIGHT;

/// Vacuum permittivity epsilon_0 (F/m).
pub const VACUUM_PERMITTIVITY: f64 = 8.854_187_812_8e-12;

/// Boltzmann constant (J/K).
pub const BOLTZMANN: f64 = 1.380_649e-23;

/// Converts a power ratio in dB to linear.
pub fn db_to_linear(db: f64) -> f64 {
    10f64.powf(db / 10.0)
}

/// `exp(-j 2 pi length / wavelength)`: the carrier phase of a path of `length` metres.
pub fn carrier_phasor(length_m: f64, wavelength_m: f64) -> Complex64 {
    let phase = -2.0 * std::f64::consts::PI * (length_m / wavelength_m).fract();
    Complex64::from_polar(1.0, phase)
}

/// Serializes a [`Vec3`] as a `[x, y, z]` sequence (glam's serde feature is not enabled).
pub(crate) fn serialize_vec3<S: serde::Serializer>(v: &Vec3, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&[v.x, v.y, v.z], s)
}
