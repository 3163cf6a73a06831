//! Smooth trajectories evaluated in closed form: position, velocity and acceleration at any
//! time are exact derivatives of one expression.

use std::f64::consts::PI;

use super::profile::LegProfile;
use super::FlightLimits;
use crate::math::Vec3;

/// Position (m), velocity (m/s) and acceleration (m/s^2) at one instant, ENU frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics {
    /// Position (m).
    pub position: Vec3,
    /// Velocity (m/s), the exact time derivative of `position`.
    pub velocity: Vec3,
    /// Acceleration (m/s^2), the exact time derivative of `velocity`.
    pub acceleration: Vec3,
}

/// One straight leg flown rest to rest.
#[derive(Clone, Debug, PartialEq)]
pub struct Leg {
    /// Start point (m).
    pub start: Vec3,
    /// Unit direction from start to end.
    pub direction: Vec3,
    /// Speed profile along the leg.
    pub profile: LegProfile,
    /// Time the leg starts, from the flight's start (s).
    pub start_s: f64,
}

/// A closed-form trajectory.
#[derive(Clone, Debug, PartialEq)]
pub enum Motion {
    /// Straight legs through waypoints, stopping at each (continuous acceleration at the joins).
    Legs(Vec<Leg>),
    /// Hovering with drift: per axis `c + A sin(2 pi t / T + phi)`.
    Hover {
        /// Mean position (m).
        center: Vec3,
        /// Drift amplitude per axis (m).
        amplitude_m: Vec3,
        /// Drift period per axis (s).
        period_s: Vec3,
        /// Drift phase per axis (rad).
        phase_rad: Vec3,
        /// How long the hover lasts (s).
        duration_s: f64,
    },
    /// A horizontal figure-eight (lemniscate of Gerono):
    /// `c + (R sin(w t), (R / 2) sin(2 w t), 0)`, one loop of period `2 pi / w`.
    FigureEight {
        /// Centre (m).
        center: Vec3,
        /// Half length R along x (m).
        radius_m: f64,
        /// Angular rate w (rad/s).
        rate_rad_s: f64,
    },
}

impl Motion {
    /// Legs through `points` (m), each flown rest to rest within `max_speed` (m/s) and `limits`.
    pub fn through(points: &[Vec3], max_speed: f64, limits: &FlightLimits) -> Motion {
        let mut start_s = 0.0;
        let legs = points
            .windows(2)
            .map(|w| {
                let d = w[1] - w[0];
                let length = d.length();
                let direction = if length > 0.0 { d / length } else { Vec3::ZERO };
                let profile = LegProfile::new(length, max_speed, limits.max_accel_mps2, limits.max_jerk_mps3);
                let leg = Leg { start: w[0], direction, profile, start_s };
                start_s += profile.duration_s();
                leg
            })
            .collect();
        Motion::Legs(legs)
    }

    /// A figure-eight of half length `radius_m` (m) around `center`, with the fastest rate
    /// whose speed (`sqrt(2) R w`), acceleration (`<= sqrt(5) R w^2`) and jerk
    /// (`<= sqrt(17) R w^3`) stay within `max_speed` and `limits`.
    pub fn figure_eight(center: Vec3, radius_m: f64, max_speed: f64, limits: &FlightLimits) -> Motion {
        let r = radius_m;
        let rate_rad_s = (max_speed / (2f64.sqrt() * r))
            .min((limits.max_accel_mps2 / (5f64.sqrt() * r)).sqrt())
            .min((limits.max_jerk_mps3 / (17f64.sqrt() * r)).cbrt());
        Motion::FigureEight { center, radius_m, rate_rad_s }
    }

    /// Duration of the whole motion (s).
    pub fn duration_s(&self) -> f64 {
        match self {
            Motion::Legs(legs) => legs.last().map_or(0.0, |l| l.start_s + l.profile.duration_s()),
            Motion::Hover { duration_s, .. } => *duration_s,
            Motion::FigureEight { rate_rad_s, .. } => 2.0 * PI / rate_rad_s,
        }
    }

    /// An upper bound of the speed over the whole motion (m/s).
    pub fn speed_bound_mps(&self) -> f64 {
        match self {
            Motion::Legs(legs) => legs.iter().map(|l| l.profile.peak_speed_mps).fold(0.0, f64::max),
            Motion::Hover { amplitude_m, period_s, .. } => (*amplitude_m * 2.0 * PI / *period_s).length(),
            Motion::FigureEight { radius_m, rate_rad_s, .. } => 2f64.sqrt() * radius_m * rate_rad_s,
        }
    }

    /// The state at time `t` (s) from the start; legs hold their end point after the last leg.
    pub fn at(&self, t: f64) -> Kinematics {
        match self {
            Motion::Legs(legs) => {
                let Some(leg) = legs.iter().rev().find(|l| t >= l.start_s).or(legs.first()) else {
                    return Kinematics { position: Vec3::ZERO, velocity: Vec3::ZERO, acceleration: Vec3::ZERO };
                };
                let s = leg.profile.at(t - leg.start_s);
                Kinematics {
                    position: leg.start + leg.direction * s.distance_m,
                    velocity: leg.direction * s.speed_mps,
                    acceleration: leg.direction * s.accel_mps2,
                }
            }
            Motion::Hover { center, amplitude_m, period_s, phase_rad, .. } => {
                let w = Vec3::splat(2.0 * PI) / *period_s;
                let arg = w * t + *phase_rad;
                let (sin, cos) = (
                    Vec3::new(arg.x.sin(), arg.y.sin(), arg.z.sin()),
                    Vec3::new(arg.x.cos(), arg.y.cos(), arg.z.cos()),
                );
                Kinematics {
                    position: *center + *amplitude_m * sin,
                    velocity: *amplitude_m * w * cos,
                    acceleration: -(*amplitude_m * w * w * sin),
                }
            }
            Motion::FigureEight { center, radius_m: r, rate_rad_s: w } => {
                let (s1, c1) = (w * t).sin_cos();
                let (s2, c2) = (2.0 * w * t).sin_cos();
                Kinematics {
                    position: *center + Vec3::new(r * s1, 0.5 * r * s2, 0.0),
                    velocity: Vec3::new(r * w * c1, r * w * c2, 0.0),
                    acceleration: Vec3::new(-r * w * w * s1, -2.0 * r * w * w * s2, 0.0),
                }
            }
        }
    }
}
