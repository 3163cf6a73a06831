//! Realism presets: hardware impairments, moving clutter and label noise set together.
//!
//! | knob | `ideal` | `measured-like` |
//! | --- | --- | --- |
//! | common phase offset per snapshot | 0 | 0.005 rad |
//! | timing offset / drift | 0 / 0 | 1 ns / 1e-10 s/s |
//! | residual CFO | 0 | 0.2 Hz |
//! | phase noise (Wiener) | 0 | 0.01 rad/sqrt(s) |
//! | gain drift (Wiener) | 0 | 0.05 dB/sqrt(s) |
//! | frequency ripple | 0 | 0.5 dB, 0.05 rad, ~3 periods |
//! | receiver's fixed gain | 0 | 0 (a realism file sets it: a recording's units are its own) |
//! | quantization | off | 12 bits |
//! | moving clutter | none | 3 pedestrians (0.5 m^2, 1.4 m/s), 1 car (10 m^2, 8 m/s) |
//! | RTK label noise | 0 | 1 cm horizontal, 2 cm vertical, tau = 1 s |
//!
//! A [`Realism`] serializes to JSON with its preset name and every value, which is what synthetic
//! corpora store.

use serde::{Deserialize, Serialize};

use crate::clutter::ClutterConfig;
use crate::flight::LabelNoise;
use crate::impairments::ImpairmentConfig;

/// Every realism knob, with the preset it started from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Realism {
    /// Preset name (`ideal`, `measured-like`).
    pub preset: String,
    /// Hardware impairments of every receiver.
    pub impairments: ImpairmentConfig,
    /// Moving clutter.
    pub clutter: ClutterConfig,
    /// RTK-like noise on the written position labels.
    pub labels: LabelNoise,
}

impl Realism {
    /// The preset names, in the order of [`Realism::preset`].
    pub const PRESETS: [&'static str; 2] = ["ideal", "measured-like"];

    /// Ideal hardware, no clutter movers, exact labels (every knob at its default).
    pub fn ideal() -> Realism {
        Realism {
            preset: "ideal".into(),
            impairments: ImpairmentConfig::default(),
            clutter: ClutterConfig::default(),
            labels: LabelNoise::default(),
        }
    }

    /// Values of the order seen on a synchronized rooftop testbed like the ISAC UAV Dataset's
    /// (see the module table).
    pub fn measured_like() -> Realism {
        Realism {
            preset: "measured-like".into(),
            impairments: ImpairmentConfig {
                common_phase_std_rad: 0.005,
                timing_offset_std_s: 1e-9,
                timing_drift_std_s_per_s: 1e-10,
                cfo_std_hz: 0.2,
                phase_noise_rad_per_sqrt_s: 0.01,
                gain_drift_db_per_sqrt_s: 0.05,
                ripple_db: 0.5,
                ripple_rad: 0.05,
                ripple_cycles: 3.0,
                // A recording's units are its own; the preset keeps the scene's, so that its
                // figures stay comparable (a realism file sets a spread).
                gain_offset_std_db: 0.0,
                quantization_bits: 12,
            },
            clutter: ClutterConfig { pedestrians: 3, cars: 1, ..ClutterConfig::default() },
            labels: LabelNoise { horizontal_std_m: 0.01, vertical_std_m: 0.02, correlation_s: 1.0 },
        }
    }

    /// The preset called `name`, if any.
    pub fn preset(name: &str) -> Option<Realism> {
        match name {
            "ideal" => Some(Realism::ideal()),
            "measured-like" => Some(Realism::measured_like()),
            _ => None,
        }
    }
}

impl Realism {
    /// The first knob that is negative, not finite, or (for the label-noise correlation time)
    /// not positive, as (dotted field name, value).
    pub fn invalid_field(&self) -> Option<(String, f64)> {
        if let Some((field, v)) = self.impairments.invalid_field() {
            return Some((format!("impairments.{field}"), v));
        }
        let c = &self.clutter;
        let l = &self.labels;
        [
            ("clutter.pedestrian_rcs_m2", c.pedestrian_rcs_m2, false),
            ("clutter.car_rcs_m2", c.car_rcs_m2, false),
            ("clutter.pedestrian_speed_mps", c.pedestrian_speed_mps, false),
            ("clutter.car_speed_mps", c.car_speed_mps, false),
            ("clutter.height_m", c.height_m, false),
            ("clutter.margin_m", c.margin_m, false),
            ("labels.horizontal_std_m", l.horizontal_std_m, false),
            ("labels.vertical_std_m", l.vertical_std_m, false),
            ("labels.correlation_s", l.correlation_s, true),
        ]
        .into_iter()
        .find(|(_, v, strict)| !(v.is_finite() && (*v > 0.0 || (!strict && *v == 0.0))))
        .map(|(field, v, _)| (field.to_string(), v))
    }
}
