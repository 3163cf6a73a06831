//! Element radiation patterns as linear power gains over the element's local directions.

use serde::Deserialize;

use crate::math::Vec3;

/// An element pattern.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ElementPattern {
    /// Gain 1 in every direction.
    Isotropic,
    /// 3GPP TR 38.901 Table 7.3-1: 65 deg half-power beamwidths, 30 dB front-back and
    /// side-lobe limits, 8 dBi maximum gain.
    Tr38901,
}

impl ElementPattern {
    /// Linear power gain towards `local`, a unit direction in the element frame (x = boresight,
    /// z = up).
    ///
    /// For TR 38.901, with zenith theta = acos(z) and azimuth phi = atan2(y, x) in degrees:
    /// `A_V = -min(12 ((theta - 90)/65)^2, 30)`, `A_H = -min(12 (phi/65)^2, 30)`,
    /// `A = -min(-(A_V + A_H), 30)`, and the gain is `10^((8 + A)/10)`.
    pub fn gain(self, local: Vec3) -> f64 {
        match self {
            ElementPattern::Isotropic => 1.0,
            ElementPattern::Tr38901 => {
                let theta = local.z.clamp(-1.0, 1.0).acos().to_degrees();
                let phi = local.y.atan2(local.x).to_degrees();
                let a_v = -(12.0 * ((theta - 90.0) / 65.0).powi(2)).min(30.0);
                let a_h = -(12.0 * (phi / 65.0).powi(2)).min(30.0);
                let a = -(-(a_v + a_h)).min(30.0);
                crate::math::db_to_linear(8.0 + a)
            }
        }
    }
}
