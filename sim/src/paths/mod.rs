//! Propagation paths from the transmitter to one receiver.
//!
//! The solver's stages: the image method over facet sequences ([`specular`]); static
//! (background) paths, computed once per receiver ([`background`]) with optional diffuse
//! scattering ([`diffuse`]); target paths for one UAV state over leg plans made once per
//! station ([`target`]); a plain-text
//! listing ([`report`]); and Sionna RT's `Paths` arrays, for `skysense paths --json`
//! ([`sionna`]).

pub mod background;
pub mod diffuse;
pub mod report;
pub mod sionna;
pub mod specular;
pub mod target;

use num_complex::Complex64;
use serde::Serialize;

use crate::geometry::{Surface, World};
use crate::material::fresnel::{Polarization, Reflector};
use crate::math::{carrier_phasor, serialize_vec3, Vec3, SPEED_OF_LIGHT};
use crate::scene::{Scene, Station};

/// What kind of path this is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PathKind {
    /// Direct Tx -> Rx.
    LineOfSight,
    /// One specular bounce on the ground.
    Ground,
    /// Specular reflections of this order (any other sequence of facets).
    Reflection {
        /// Number of bounces.
        order: usize,
    },
    /// Tx -> scattering point on a facet -> Rx.
    Diffuse,
    /// Bistatic echo Tx -> UAV -> Rx.
    Target,
    /// The echo with specular bounces on its legs: Tx -> `before` facets -> UAV -> `after`
    /// facets -> Rx (not both zero).
    TargetBounces {
        /// Bounces between the Tx and the UAV.
        before: usize,
        /// Bounces between the UAV and the Rx.
        after: usize,
    },
}

impl PathKind {
    /// Tx -> facet -> UAV -> Rx.
    pub const BOUNCE_TARGET: PathKind = PathKind::TargetBounces { before: 1, after: 0 };
    /// Tx -> UAV -> facet -> Rx.
    pub const TARGET_BOUNCE: PathKind = PathKind::TargetBounces { before: 0, after: 1 };

    /// Whether the path goes through the UAV.
    pub fn involves_target(self) -> bool {
        matches!(self, Self::Target | Self::TargetBounces { .. })
    }
}

impl std::fmt::Display for PathKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::LineOfSight => write!(f, "los"),
            Self::Ground => write!(f, "ground"),
            Self::Reflection { order } => write!(f, "reflection-{order}"),
            Self::Diffuse => write!(f, "diffuse"),
            Self::Target => write!(f, "target"),
            Self::TargetBounces { before, after } => {
                write!(f, "{}target{}", "bounce+".repeat(*before), "+bounce".repeat(*after))
            }
        }
    }
}

/// What happens at an interaction point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InteractionKind {
    /// Specular reflection on the ground.
    GroundReflection,
    /// Specular reflection on a face of building `building` (scene index).
    Reflection {
        /// Building index.
        building: usize,
    },
    /// Diffuse scattering on a facet.
    Scattering,
    /// Scattering by the UAV.
    Target,
}

impl InteractionKind {
    fn reflection(surface: Surface) -> Self {
        match surface {
            Surface::Ground => Self::GroundReflection,
            Surface::Building(building) => Self::Reflection { building },
        }
    }
}

/// One interaction: where and what.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Interaction {
    /// What happens.
    pub kind: InteractionKind,
    /// Where (m).
    #[serde(serialize_with = "serialize_vec3")]
    pub point: Vec3,
}

/// Azimuth (counter-clockwise from East) and elevation (above the horizon) of a direction (rad).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Angles {
    /// Azimuth in (-pi, pi] (rad).
    pub azimuth_rad: f64,
    /// Elevation in [-pi/2, pi/2] (rad).
    pub elevation_rad: f64,
}

impl Angles {
    /// Angles of the unit vector `dir`.
    pub fn of(dir: Vec3) -> Angles {
        Angles { azimuth_rad: dir.y.atan2(dir.x), elevation_rad: dir.z.clamp(-1.0, 1.0).asin() }
    }
}

/// One propagation path Tx -> ... -> Rx.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Path {
    /// Kind of path.
    pub kind: PathKind,
    /// Interaction points in order from Tx to Rx.
    pub interactions: Vec<Interaction>,
    /// Total length d (m).
    pub length_m: f64,
    /// Delay d / c (s).
    pub delay_s: f64,
    /// Doppler shift -(1/lambda) d(d)/dt (Hz).
    pub doppler_hz: f64,
    /// Complex amplitude gain a (dimensionless), carrier phase exp(-j 2 pi d / lambda), element
    /// gains sqrt(G_t G_r) and reflection coefficients included.
    #[serde(serialize_with = "serialize_complex")]
    pub gain: Complex64,
    /// Unit direction of departure from the Tx (world frame).
    #[serde(serialize_with = "serialize_vec3")]
    pub departure: Vec3,
    /// Unit direction of arrival at the Rx, pointing from the Rx towards where the wave comes
    /// from (world frame).
    #[serde(serialize_with = "serialize_vec3")]
    pub arrival: Vec3,
}

fn serialize_complex<S: serde::Serializer>(z: &Complex64, s: S) -> Result<S::Ok, S::Error> {
    Serialize::serialize(&[z.re, z.im], s)
}

impl Path {
    /// Angle of departure.
    pub fn aod(&self) -> Angles {
        Angles::of(self.departure)
    }

    /// Angle of arrival.
    pub fn aoa(&self) -> Angles {
        Angles::of(self.arrival)
    }

    /// Power gain |a|^2 in dB.
    pub fn gain_db(&self) -> f64 {
        10.0 * self.gain.norm_sqr().log10()
    }
}

/// What every path stage needs: geometry, per-facet permittivities, the two stations and the
/// radio constants.
#[derive(Clone, Copy)]
pub struct Tracer<'a> {
    /// Scene geometry.
    pub world: &'a World,
    /// The reflecting surface of each facet at the carrier: permittivity and slab thickness
    /// (same order as [`World::facets`]).
    pub facet_surfaces: &'a [Reflector],
    /// Polarization for reflection coefficients.
    pub polarization: Polarization,
    /// Field factor of every specular bounce: `sqrt(1 - S^2)` with diffuse scattering of
    /// coefficient S on, else 1 ([`diffuse::specular_factor`]).
    pub specular_factor: f64,
    /// Carrier wavelength (m).
    pub wavelength_m: f64,
    /// The transmitter.
    pub tx: &'a Station,
    /// The receiver.
    pub rx: &'a Station,
}

impl<'a> Tracer<'a> {
    /// A tracer for `scene`'s transmitter and receiver number `rx`.
    pub fn new(scene: &'a Scene, facet_surfaces: &'a [Reflector], rx: usize) -> Tracer<'a> {
        Tracer {
            world: &scene.world,
            facet_surfaces,
            polarization: scene.radio.polarization,
            specular_factor: diffuse::specular_factor(scene.diffuse.as_ref()),
            wavelength_m: scene.radio.wavelength_m(),
            tx: &scene.transmitter,
            rx: &scene.receivers[rx],
        }
    }

    /// Builds a path through `interactions` from the Tx to the Rx. `amplitude` is the spreading
    /// loss times the interaction coefficients; the element gains and carrier phase are applied
    /// here.
    pub fn assemble(
        &self,
        kind: PathKind,
        interactions: Vec<Interaction>,
        amplitude: Complex64,
        doppler_hz: f64,
    ) -> Path {
        let (tx, rx) = (self.tx.position, self.rx.position);
        let first = interactions.first().map_or(rx, |i| i.point);
        let last = interactions.last().map_or(tx, |i| i.point);
        let mut length_m = 0.0;
        let mut prev = tx;
        for p in interactions.iter().map(|i| i.point).chain([rx]) {
            length_m += (p - prev).length();
            prev = p;
        }
        let departure = (first - tx).normalize();
        let arrival = (last - rx).normalize();
        let element = (self.tx.array.gain(departure) * self.rx.array.gain(arrival)).sqrt();
        Path {
            kind,
            interactions,
            length_m,
            delay_s: length_m / SPEED_OF_LIGHT,
            doppler_hz,
            gain: amplitude * element * carrier_phasor(length_m, self.wavelength_m),
            departure,
            arrival,
        }
    }
}
