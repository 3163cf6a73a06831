//! Radio materials: ITU-R P.2040 parameters or explicit permittivity and conductivity, and the
//! Fresnel reflection coefficients they give ([`fresnel`]).
//!
//! ITU-R P.2040-3, Table 3: relative permittivity `eps_r = a * f_GHz^b` and conductivity
//! `sigma = c * f_GHz^d` (S/m). The complex relative permittivity at frequency f is
//! `eta = eps_r - j sigma / (2 pi f eps_0)`.

pub mod fresnel;

use num_complex::Complex64;
use serde::Deserialize;

use crate::math::VACUUM_PERMITTIVITY;

/// The materials of ITU-R P.2040-3 Table 3, by their snake-case names in scene files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ItuMaterial {
    /// Concrete (1-100 GHz).
    Concrete,
    /// Brick (1-40 GHz).
    Brick,
    /// Plasterboard (1-100 GHz).
    Plasterboard,
    /// Wood (0.001-100 GHz).
    Wood,
    /// Glass (0.1-100 GHz).
    Glass,
    /// Ceiling board (1-100 GHz).
    CeilingBoard,
    /// Chipboard (1-100 GHz).
    Chipboard,
    /// Plywood (1-40 GHz).
    Plywood,
    /// Marble (1-60 GHz).
    Marble,
    /// Floorboard (50-100 GHz).
    Floorboard,
    /// Metal (1-100 GHz).
    Metal,
    /// Very dry ground (1-10 GHz).
    VeryDryGround,
    /// Medium dry ground (1-10 GHz).
    MediumDryGround,
    /// Wet ground (1-10 GHz).
    WetGround,
}

impl ItuMaterial {
    /// Every table entry, in table order.
    pub const ALL: [ItuMaterial; 14] = [
        Self::Concrete,
        Self::Brick,
        Self::Plasterboard,
        Self::Wood,
        Self::Glass,
        Self::CeilingBoard,
        Self::Chipboard,
        Self::Plywood,
        Self::Marble,
        Self::Floorboard,
        Self::Metal,
        Self::VeryDryGround,
        Self::MediumDryGround,
        Self::WetGround,
    ];

    /// The scene-file name of this entry (`"medium_dry_ground"`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Self::Concrete => "concrete",
            Self::Brick => "brick",
            Self::Plasterboard => "plasterboard",
            Self::Wood => "wood",
            Self::Glass => "glass",
            Self::CeilingBoard => "ceiling_board",
            Self::Chipboard => "chipboard",
            Self::Plywood => "plywood",
            Self::Marble => "marble",
            Self::Floorboard => "floorboard",
            Self::Metal => "metal",
            Self::VeryDryGround => "very_dry_ground",
            Self::MediumDryGround => "medium_dry_ground",
            Self::WetGround => "wet_ground",
        }
    }

    /// Looks an entry up by its scene-file name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The frequency range (GHz, inclusive) in which ITU-R P.2040-3 Table 3 gives this
    /// entry; outside it the power laws are extrapolations, which scenes refuse.
    pub fn valid_ghz(self) -> (f64, f64) {
        match self {
            Self::Wood => (0.001, 100.0),
            Self::Glass => (0.1, 100.0),
            Self::Brick | Self::Plywood => (1.0, 40.0),
            Self::Marble => (1.0, 60.0),
            Self::Floorboard => (50.0, 100.0),
            Self::VeryDryGround | Self::MediumDryGround | Self::WetGround => (1.0, 10.0),
            Self::Concrete | Self::Plasterboard | Self::CeilingBoard | Self::Chipboard | Self::Metal => (1.0, 100.0),
        }
    }

    /// The table's `(a, b, c, d)`: `eps_r = a f_GHz^b`, `sigma = c f_GHz^d` (S/m).
    pub fn coefficients(self) -> [f64; 4] {
        match self {
            Self::Concrete => [5.24, 0.0, 0.0462, 0.7822],
            Self::Brick => [3.91, 0.0, 0.0238, 0.16],
            Self::Plasterboard => [2.73, 0.0, 0.0085, 0.9395],
            Self::Wood => [1.99, 0.0, 0.0047, 1.0718],
            Self::Glass => [6.31, 0.0, 0.0036, 1.3394],
            Self::CeilingBoard => [1.48, 0.0, 0.0011, 1.0750],
            Self::Chipboard => [2.58, 0.0, 0.0217, 0.7800],
            Self::Plywood => [2.71, 0.0, 0.33, 0.0],
            Self::Marble => [7.074, 0.0, 0.0055, 0.9262],
            Self::Floorboard => [3.66, 0.0, 0.0044, 1.3515],
            Self::Metal => [1.0, 0.0, 1e7, 0.0],
            Self::VeryDryGround => [3.0, 0.0, 0.00015, 2.52],
            Self::MediumDryGround => [15.0, -0.1, 0.035, 1.63],
            Self::WetGround => [30.0, -0.4, 0.15, 1.30],
        }
    }
}

/// Electromagnetic parameters of a surface.
#[derive(Clone, Debug, PartialEq)]
pub enum Material {
    /// An ITU-R P.2040 table entry (frequency-dependent).
    Itu(ItuMaterial),
    /// Frequency-independent relative permittivity (real part, >= 1) and conductivity (S/m, >= 0).
    Custom {
        /// Real relative permittivity eps_r (dimensionless).
        relative_permittivity: f64,
        /// Conductivity sigma (S/m).
        conductivity_s_per_m: f64,
    },
}

/// A scene's radio material: its electromagnetic parameters and, for a slab (ITU-R P.2040's
/// single layer, e.g. a wall), its thickness; `None` reflects as a half-space.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceMaterial {
    /// The permittivity and conductivity.
    pub material: Material,
    /// Slab thickness (m), or `None` for a half-space.
    pub thickness_m: Option<f64>,
}

impl SurfaceMaterial {
    /// A half-space of `material`.
    pub fn half_space(material: Material) -> Self {
        Self { material, thickness_m: None }
    }

    /// The reflecting surface at `frequency_hz`.
    pub fn surface(&self, frequency_hz: f64) -> fresnel::Reflector {
        fresnel::Reflector { eta: self.material.complex_permittivity(frequency_hz), thickness_m: self.thickness_m }
    }
}

impl Material {
    /// Real relative permittivity and conductivity (S/m) at `frequency_hz`.
    pub fn parameters(&self, frequency_hz: f64) -> (f64, f64) {
        match *self {
            Material::Itu(m) => {
                let [a, b, c, d] = m.coefficients();
                let f_ghz = frequency_hz / 1e9;
                (a * f_ghz.powf(b), c * f_ghz.powf(d))
            }
            Material::Custom { relative_permittivity, conductivity_s_per_m } => {
                (relative_permittivity, conductivity_s_per_m)
            }
        }
    }

    /// Complex relative permittivity `eta = eps_r - j sigma / (2 pi f eps_0)` at `frequency_hz`.
    pub fn complex_permittivity(&self, frequency_hz: f64) -> Complex64 {
        let (eps_r, sigma) = self.parameters(frequency_hz);
        let omega = 2.0 * std::f64::consts::PI * frequency_hz;
        Complex64::new(eps_r, -sigma / (omega * VACUUM_PERMITTIVITY))
    }
}
