//! Antenna arrays: a single element, uniform linear (ULA) and uniform planar (UPA) arrays, with
//! an element pattern ([`pattern`]) and steering vectors.
//!
//! Each array has a boresight frame: local x is the boresight (azimuth counter-clockwise from
//! East, elevation above the horizon), local y is horizontal to its left and local z completes
//! the right-handed frame. ULA elements lie along local y; UPA elements on a grid in the local
//! y-z plane (columns along y, rows along z); both are centred on the array's position, which is
//! the phase reference.

pub mod pattern;

use num_complex::Complex64;
use serde::Deserialize;

pub use pattern::ElementPattern;

use crate::math::Vec3;

/// Element arrangement named in scene files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArrayLayout {
    /// One element.
    Single,
    /// `elements` along local y.
    Ula,
    /// `rows` x `columns` in the local y-z plane.
    Upa,
}

/// An antenna array with its orientation.
#[derive(Clone, Debug, PartialEq)]
pub struct Array {
    /// Element pattern shared by every element.
    pub pattern: ElementPattern,
    /// Boresight frame axes (unit vectors, world frame): [x (boresight), y, z].
    pub frame: [Vec3; 3],
    /// Element offsets from the phase centre (m, world frame); length N, element n = row * columns + column.
    pub elements: Vec<Vec3>,
}

impl Array {
    /// A `rows` x `columns` grid with `spacing_m` (m) between neighbours, boresight at
    /// `azimuth_rad` / `elevation_rad`. A ULA is `rows = 1`, a single element `1 x 1`.
    pub fn new(
        rows: usize,
        columns: usize,
        spacing_m: f64,
        pattern: ElementPattern,
        azimuth_rad: f64,
        elevation_rad: f64,
    ) -> Array {
        let (sa, ca) = azimuth_rad.sin_cos();
        let (se, ce) = elevation_rad.sin_cos();
        let x = Vec3::new(ce * ca, ce * sa, se);
        let y = Vec3::new(-sa, ca, 0.0);
        let z = x.cross(y);
        let centre = |n: usize, i: usize| (i as f64 - (n as f64 - 1.0) / 2.0) * spacing_m;
        let elements = (0..rows)
            .flat_map(|r| (0..columns).map(move |c| (r, c)))
            .map(|(r, c)| y * centre(columns, c) + z * centre(rows, r))
            .collect();
        Array { pattern, frame: [x, y, z], elements }
    }

    /// One isotropic element facing East.
    pub fn isotropic() -> Array {
        Array::new(1, 1, 0.0, ElementPattern::Isotropic, 0.0, 0.0)
    }

    /// Number of elements (ports) N.
    pub fn len(&self) -> usize {
        self.elements.len()
    }

    /// Whether the array has no element (never true for arrays built by [`Array::new`] with
    /// positive sizes).
    pub fn is_empty(&self) -> bool {
        self.elements.is_empty()
    }

    /// The element power gain (linear) towards the unit world direction `dir`.
    pub fn gain(&self, dir: Vec3) -> f64 {
        let [x, y, z] = self.frame;
        self.pattern.gain(Vec3::new(dir.dot(x), dir.dot(y), dir.dot(z)))
    }

    /// Steering vector towards the unit world direction `dir` (pointing away from the array,
    /// to where the wave departs or arrives from): `out[n] = exp(+j 2 pi (r_n . dir) / lambda)`.
    /// `out` has length [`Array::len`].
    pub fn steering(&self, dir: Vec3, wavelength_m: f64, out: &mut [Complex64]) {
        let k = 2.0 * std::f64::consts::PI / wavelength_m;
        for (o, r) in out.iter_mut().zip(&self.elements) {
            *o = Complex64::from_polar(1.0, k * r.dot(dir));
        }
    }
}
