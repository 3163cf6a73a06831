//! Moving clutter without ground truth: pedestrians and cars as point scatterers, each on its
//! own straight constant-velocity path near the ground, echoing like the UAV (bistatic radar
//! equation with the mover's RCS, every leg checked for occlusion, no wall bounces).
//!
//! Movers start uniformly over the flight region's footprint widened by `margin_m`, at
//! `height_m` above the ground (or above z = 0 without ground), heading in a uniform random
//! direction; a draw whose path over the flight touches a building is redrawn (and dropped
//! after 100 draws).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::math::Vec3;
use crate::paths::target::{Scatterer, TargetState};
use crate::scene::Scene;

/// Moving-clutter settings; the default has no movers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClutterConfig {
    /// Number of pedestrians. Default 0.
    pub pedestrians: usize,
    /// Number of cars. Default 0.
    pub cars: usize,
    /// Pedestrian RCS (m^2). Default 0.5.
    pub pedestrian_rcs_m2: f64,
    /// Car RCS (m^2). Default 10.
    pub car_rcs_m2: f64,
    /// Pedestrian speed (m/s). Default 1.4.
    pub pedestrian_speed_mps: f64,
    /// Car speed (m/s). Default 8.
    pub car_speed_mps: f64,
    /// Height of the scattering centre above the ground (m). Default 1.
    pub height_m: f64,
    /// How far beyond the flight region's footprint movers may start (m). Default 30.
    pub margin_m: f64,
}

impl Default for ClutterConfig {
    fn default() -> Self {
        ClutterConfig {
            pedestrians: 0,
            cars: 0,
            pedestrian_rcs_m2: 0.5,
            car_rcs_m2: 10.0,
            pedestrian_speed_mps: 1.4,
            car_speed_mps: 8.0,
            height_m: 1.0,
            margin_m: 30.0,
        }
    }
}

/// One moving point scatterer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mover {
    /// Position at the flight's start (m).
    pub start: Vec3,
    /// Constant velocity (m/s).
    pub velocity: Vec3,
    /// Radar cross section (m^2).
    pub rcs_m2: f64,
}

impl Mover {
    /// Position and velocity at time `t` (s) from the flight's start.
    pub fn state_at(&self, t: f64) -> TargetState {
        TargetState { position: self.start + self.velocity * t, velocity: self.velocity }
    }

    /// The mover as a co-polar point scatterer of its RCS.
    pub fn scatterer(&self) -> Scatterer {
        Scatterer { rcs_m2: self.rcs_m2, depolarization: 0.0 }
    }
}

/// Draws the movers of one flight lasting `duration_s` (s) in `scene` from `seed`.
pub fn draw_movers(config: &ClutterConfig, scene: &Scene, duration_s: f64, seed: u64) -> Vec<Mover> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let z = scene.ground.as_ref().map_or(0.0, |g| g.height_m) + config.height_m;
    let (lo, hi) = (scene.flight.min - Vec3::splat(config.margin_m), scene.flight.max + Vec3::splat(config.margin_m));
    let kinds = std::iter::repeat_n((config.pedestrian_rcs_m2, config.pedestrian_speed_mps), config.pedestrians)
        .chain(std::iter::repeat_n((config.car_rcs_m2, config.car_speed_mps), config.cars));
    let mut movers = Vec::new();
    for (rcs_m2, speed) in kinds {
        for _ in 0..100 {
            let start = Vec3::new(rng.random_range(lo.x..=hi.x), rng.random_range(lo.y..=hi.y), z);
            let heading: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let velocity = Vec3::new(heading.cos(), heading.sin(), 0.0) * speed;
            let end = start + velocity * duration_s;
            let free = scene.world.solid_containing(start).is_none() && scene.world.visible(start, end);
            if free {
                movers.push(Mover { start, velocity, rcs_m2 });
                break;
            }
        }
    }
    movers
}
