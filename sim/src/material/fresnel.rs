//! Fresnel reflection coefficients of a half-space of complex relative permittivity `eta`
//! seen from vacuum, for the angle of incidence theta measured from the surface normal:
//!
//! - perpendicular (TE, s): `r_s = (cos t - sqrt(eta - sin^2 t)) / (cos t + sqrt(eta - sin^2 t))`
//! - parallel (TM, p):      `r_p = (eta cos t - sqrt(eta - sin^2 t)) / (eta cos t + sqrt(eta - sin^2 t))`
//!
//! With these conventions both tend to -1 at grazing incidence, `r_p = -r_s` at normal incidence,
//! and `r_p = 0` at the Brewster angle `atan(sqrt(eps_r))` of a lossless dielectric.
//!
//! A slab of thickness d (ITU-R P.2040-3, section 3.4, a single layer in vacuum) reflects, for
//! each polarization, `R = r (1 - e^(-j 2 q)) / (1 - r^2 e^(-j 2 q))` with r the half-space
//! coefficient above and `q = (2 pi d / lambda) sqrt(eta - sin^2 t)`: no reflection as d -> 0, the
//! half-space's as a lossy slab grows thick ([`Reflector::coefficients`]).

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

/// A reflecting surface: its material's complex relative permittivity and, for a slab, its
/// thickness (`None`: a half-space).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reflector {
    /// Complex relative permittivity eta (dimensionless).
    pub eta: Complex64,
    /// Slab thickness (m), or `None` for a half-space.
    pub thickness_m: Option<f64>,
}

impl Reflector {
    /// A half-space of permittivity `eta`.
    pub fn half_space(eta: Complex64) -> Self {
        Self { eta, thickness_m: None }
    }

    /// The TE and TM reflection coefficients at `cos_theta` (the incidence angle's cosine from
    /// the normal) for the wavelength `wavelength_m` (m): the half-space's, or the slab's.
    pub fn coefficients(&self, cos_theta: f64, wavelength_m: f64) -> Fresnel {
        let half = fresnel(cos_theta, self.eta);
        let Some(d) = self.thickness_m else { return half };
        let cos_t = cos_theta.clamp(0.0, 1.0);
        let q = (self.eta - (1.0 - cos_t * cos_t)).sqrt() * (2.0 * std::f64::consts::PI * d / wavelength_m);
        let delay = (Complex64::new(0.0, -2.0) * q).exp();
        let slab = |r: Complex64| r * (1.0 - delay) / (1.0 - r * r * delay);
        Fresnel { perpendicular: slab(half.perpendicular), parallel: slab(half.parallel) }
    }
}

/// Antenna polarization (vertical or horizontal linear) of every antenna of a scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Polarization {
    /// Electric field vertical (along z): TM over the ground, TE off vertical walls.
    Vertical,
    /// Electric field horizontal: TE over the ground, TM off vertical walls.
    Horizontal,
}

impl Polarization {
    /// The other linear polarization.
    pub fn orthogonal(self) -> Self {
        match self {
            Self::Vertical => Self::Horizontal,
            Self::Horizontal => Self::Vertical,
        }
    }
}

/// A complex electric-field vector (re + j im, each a real 3-vector), transverse to its
/// direction of propagation: the Jones vector of a wave in the global frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Field {
    /// Real part.
    pub re: Vec3,
    /// Imaginary part.
    pub im: Vec3,
}

impl Field {
    /// A real field along `v`.
    pub fn real(v: Vec3) -> Self {
        Self { re: v, im: Vec3::ZERO }
    }

    /// The complex component along the real unit vector `u`.
    pub fn along(&self, u: Vec3) -> Complex64 {
        Complex64::new(self.re.dot(u), self.im.dot(u))
    }

    /// `a` times the field.
    pub fn times(self, a: Complex64) -> Self {
        Self { re: self.re * a.re - self.im * a.im, im: self.im * a.re + self.re * a.im }
    }

    fn plus(self, other: Self) -> Self {
        Self { re: self.re + other.re, im: self.im + other.im }
    }
}

/// The unit field vector an antenna of `polarization` radiates (and receives) along the unit
/// propagation direction `k`: for vertical polarization the zenith axis projected onto the
/// plane transverse to k, `(z - (z.k) k) / |..|` (the local -theta direction); for horizontal,
/// `(z x k) / |z x k|` (the local phi direction). Along the vertical itself, where both are
/// undefined, the East axis takes the place of z.
pub fn field_direction(polarization: Polarization, k: Vec3) -> Vec3 {
    let axis = if k.cross(Vec3::Z).length() < 1e-9 { Vec3::X } else { Vec3::Z };
    match polarization {
        Polarization::Vertical => (axis - k * axis.dot(k)).normalize(),
        Polarization::Horizontal => axis.cross(k).normalize(),
    }
}

/// The field after a specular reflection of `field`, travelling along the unit direction
/// `incoming`, off `surface` (unit normal `normal`) at the wavelength `wavelength_m` (m);
/// with it the outgoing direction `incoming - 2 (incoming . n) n`. The field is split into its
/// TE part along `s = (k_in x n) / |k_in x n|` and its TM part along `p_in = s x k_in`; they
/// leave as `r_s a_s s + r_p a_p p_out` with `p_out = s x k_out` (at normal incidence, where s is
/// undefined, the whole field is multiplied by `r_s`, which then equals the TM result).
pub fn reflect(field: Field, incoming: Vec3, normal: Vec3, surface: &Reflector, wavelength_m: f64) -> (Field, Vec3) {
    let outgoing = incoming - normal * (2.0 * incoming.dot(normal));
    let f = surface.coefficients(incoming.dot(normal).abs(), wavelength_m);
    let cross = incoming.cross(normal);
    let norm = cross.length();
    if norm < 1e-12 {
        return (field.times(f.perpendicular), outgoing);
    }
    let s = cross / norm;
    let (p_in, p_out) = (s.cross(incoming), s.cross(outgoing));
    let reflected = Field::real(s)
        .times(f.perpendicular * field.along(s))
        .plus(Field::real(p_out).times(f.parallel * field.along(p_in)));
    (reflected, outgoing)
}

/// The co-polar factor of a chain of specular bounces between two antennas of `polarization`:
/// the field launched along the first leg's direction `first` is reflected at each bounce
/// `(incoming direction, unit normal, surface)` of `bounces` in turn (at the wavelength
/// `wavelength_m`, m) and projected onto the
/// receiving field direction of the last leg (the direction after the last bounce). 1 for no
/// bounce; `r_p` for one bounce off a horizontal ground with vertical polarization.
pub fn chain_coefficient(
    polarization: Polarization,
    wavelength_m: f64,
    first: Vec3,
    bounces: impl IntoIterator<Item = (Vec3, Vec3, Reflector)>,
) -> Complex64 {
    let (field, direction) = chain_field(polarization, wavelength_m, first, bounces);
    field.along(field_direction(polarization, direction))
}

/// The field launched with polarization `launched` along `first` after the `bounces` of
/// [`chain_coefficient`], with the direction it then travels in: its projection onto a
/// receiving antenna's [`field_direction`] along that direction is the chain's response.
pub fn chain_field(
    launched: Polarization,
    wavelength_m: f64,
    first: Vec3,
    bounces: impl IntoIterator<Item = (Vec3, Vec3, Reflector)>,
) -> (Field, Vec3) {
    let mut field = Field::real(field_direction(launched, first));
    let mut direction = first;
    for (incoming, normal, surface) in bounces {
        (field, direction) = reflect(field, incoming, normal, &surface, wavelength_m);
    }
    (field, direction)
}

/// The co-polar reflection coefficient of one bounce ([`chain_coefficient`] of that bounce):
/// `(f_out . s)(f_in . s) r_s + (f_out . p_out)(f_in . p_in) r_p`, with `f_in`, `f_out` the
/// antenna's field directions ([`field_direction`]) along the incoming and outgoing directions.
pub fn reflection_coefficient(
    incoming: Vec3,
    normal: Vec3,
    surface: Reflector,
    wavelength_m: f64,
    polarization: Polarization,
) -> Complex64 {
    chain_coefficient(polarization, wavelength_m, incoming, [(incoming, normal, surface)])
}
