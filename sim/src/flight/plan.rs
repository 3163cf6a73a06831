//! Flight plans and the corpus planner.
//!
//! The ten dataset waypoints (0..9) sit on a 5 x 2 grid over the flight region's footprint,
//! 10 % in from its edges: waypoint `i` is column `i % 5` (West to East) of row `i / 5`
//! (South, then North). A waypoint flight `<a>to<b>_H<h>_V<v>` flies straight from waypoint
//! `a` to waypoint `b` at height `h` (m) with speed limit `v` (m/s), like the dataset's
//! scenarios.
//!
//! [`plan_corpus`] cycles through the kinds by flight index: `i % 4` = 0 or 2 gives a
//! waypoint flight, 1 a random waypoint flight, 3 a figure-eight (even `i / 4`) or a hover
//! (odd `i / 4`). Heights and speed limits are drawn from the scene's `flight.altitudes_m`
//! and `flight.max_speeds_mps`. Every draw of flight `i` comes from its own seed, and a drawn
//! flight that would leave the region or touch geometry is redrawn.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{Flight, FlightError, FlightLimits, Motion, Sampling};
use crate::math::Vec3;
use crate::scene::{FlightRegion, Scene};
use crate::seeds::{derive_seed, Stream};

/// Number of dataset waypoints.
pub const WAYPOINTS: u32 = 10;

/// Draws of one flight before the planner gives up.
const MAX_DRAWS: usize = 200;

/// What a flight flies. Positions in m, speeds in m/s, times in s, angles in rad.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum FlightPlan {
    /// From dataset waypoint `from` to `to` (0..9) at `height_m`, speed limit `max_speed_mps`.
    Waypoints {
        /// Start waypoint.
        from: u32,
        /// End waypoint.
        to: u32,
        /// Flight height (m).
        height_m: f64,
        /// Speed limit (m/s).
        max_speed_mps: f64,
    },
    /// Through `points` in order, stopping at each.
    RandomWaypoints {
        /// Waypoints (m), at least two.
        points: Vec<[f64; 3]>,
        /// Speed limit (m/s).
        max_speed_mps: f64,
    },
    /// Hovering with drift `center + amplitude sin(2 pi t / period + phase)` per axis.
    Hover {
        /// Mean position (m).
        center: [f64; 3],
        /// Drift amplitude per axis (m).
        amplitude_m: [f64; 3],
        /// Drift period per axis (s).
        period_s: [f64; 3],
        /// Drift phase per axis (rad).
        phase_rad: [f64; 3],
        /// Duration (s).
        duration_s: f64,
    },
    /// One horizontal figure-eight loop of half length `radius_m` around `center`.
    FigureEight {
        /// Centre (m).
        center: [f64; 3],
        /// Half length along x (m).
        radius_m: f64,
        /// Speed limit (m/s).
        max_speed_mps: f64,
    },
}

/// One flight of a corpus: its index, scenario name, seed and plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannedFlight {
    /// Index in the corpus, 0..flights.
    pub index: usize,
    /// Scenario name (unique in the corpus), the `<scenario>` of the file names.
    pub name: String,
    /// Seed of every random stream of this flight.
    pub seed: u64,
    /// What it flies.
    pub plan: FlightPlan,
}

/// The (x, y) of the ten dataset waypoints over `region` (z is the flight's height).
pub fn dataset_waypoints(region: &FlightRegion) -> [Vec3; WAYPOINTS as usize] {
    let (lo, span) = (region.min, region.max - region.min);
    std::array::from_fn(|i| {
        let column = (i % 5) as f64 / 4.0;
        let row = (i / 5) as f64;
        Vec3::new(lo.x + span.x * (0.1 + 0.8 * column), lo.y + span.y * (0.1 + 0.8 * row), 0.0)
    })
}

fn v3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

fn bad(flight: &str, field: &str, problem: &str) -> FlightError {
    FlightError::BadPlan { flight: flight.into(), field: field.into(), problem: problem.into() }
}

fn positive(flight: &str, field: &str, values: &[f64]) -> Result<(), FlightError> {
    match values.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
        Some(v) => Err(bad(flight, field, &format!("must be finite and positive, found {v}"))),
        None => Ok(()),
    }
}

fn finite(flight: &str, field: &str, values: &[f64]) -> Result<(), FlightError> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(v) => Err(bad(flight, field, &format!("must be finite, found {v}"))),
        None => Ok(()),
    }
}

impl FlightPlan {
    /// The trajectory of this plan in `scene` and its speed limit (m/s); `flight` names it in
    /// errors.
    pub fn motion(&self, flight: &str, scene: &Scene, limits: &FlightLimits) -> Result<(Motion, f64), FlightError> {
        positive(flight, "limits", &[limits.max_accel_mps2, limits.max_jerk_mps3])?;
        match self {
            FlightPlan::Waypoints { from, to, height_m, max_speed_mps } => {
                if *from >= WAYPOINTS || *to >= WAYPOINTS {
                    return Err(bad(flight, "waypoints", &format!("must lie in 0..=9, found {from} and {to}")));
                }
                positive(flight, "max_speed_mps", &[*max_speed_mps])?;
                finite(flight, "height_m", &[*height_m])?;
                let w = dataset_waypoints(&scene.flight);
                let at = |i: u32| Vec3::new(w[i as usize].x, w[i as usize].y, *height_m);
                Ok((Motion::through(&[at(*from), at(*to)], *max_speed_mps, limits), *max_speed_mps))
            }
            FlightPlan::RandomWaypoints { points, max_speed_mps } => {
                if points.len() < 2 {
                    return Err(bad(flight, "points", &format!("needs at least 2 points, found {}", points.len())));
                }
                positive(flight, "max_speed_mps", &[*max_speed_mps])?;
                finite(flight, "points", &points.concat())?;
                let points: Vec<Vec3> = points.iter().map(|p| v3(*p)).collect();
                Ok((Motion::through(&points, *max_speed_mps, limits), *max_speed_mps))
            }
            FlightPlan::Hover { center, amplitude_m, period_s, phase_rad, duration_s } => {
                finite(flight, "center", center)?;
                finite(flight, "amplitude_m", amplitude_m)?;
                finite(flight, "phase_rad", phase_rad)?;
                positive(flight, "period_s", period_s)?;
                positive(flight, "duration_s", &[*duration_s])?;
                let motion = Motion::Hover {
                    center: v3(*center),
                    amplitude_m: v3(*amplitude_m),
                    period_s: v3(*period_s),
                    phase_rad: v3(*phase_rad),
                    duration_s: *duration_s,
                };
                let bound = motion.speed_bound_mps();
                Ok((motion, bound))
            }
            FlightPlan::FigureEight { center, radius_m, max_speed_mps } => {
                finite(flight, "center", center)?;
                positive(flight, "radius_m", &[*radius_m])?;
                positive(flight, "max_speed_mps", &[*max_speed_mps])?;
                Ok((Motion::figure_eight(v3(*center), *radius_m, *max_speed_mps, limits), *max_speed_mps))
            }
        }
    }
}

fn pick<'a>(rng: &mut ChaCha8Rng, values: &'a [f64]) -> &'a f64 {
    &values[rng.random_range(0..values.len())]
}

fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    if hi > lo {
        rng.random_range(lo..hi)
    } else {
        0.5 * (lo + hi)
    }
}

/// A uniformly drawn point of `region` shrunk by `margin` (m) per side.
fn inside(rng: &mut ChaCha8Rng, region: &FlightRegion, margin: Vec3) -> Vec3 {
    let (lo, hi) = (region.min + margin, region.max - margin);
    Vec3::new(uniform(rng, lo.x, hi.x), uniform(rng, lo.y, hi.y), uniform(rng, lo.z, hi.z))
}

fn draw(index: usize, rng: &mut ChaCha8Rng, scene: &Scene, taken: &[PlannedFlight]) -> (String, FlightPlan) {
    let region = &scene.flight;
    let (heights, speeds) = (&region.altitudes_m, &region.max_speeds_mps);
    let a = |v: Vec3| [v.x, v.y, v.z];
    match (index % 4, (index / 4) % 2) {
        (0 | 2, _) => {
            let from = rng.random_range(0..WAYPOINTS);
            let to = (from + rng.random_range(1..WAYPOINTS)) % WAYPOINTS;
            let (height_m, max_speed_mps) = (*pick(rng, heights), *pick(rng, speeds));
            let mut name = format!("{from}to{to}_H{height_m}_V{max_speed_mps}");
            if taken.iter().any(|f| f.name == name) {
                name = format!("{name}_n{index:02}");
            }
            (name, FlightPlan::Waypoints { from, to, height_m, max_speed_mps })
        }
        (1, _) => {
            let count = rng.random_range(3..=5);
            let points = (0..count).map(|_| a(inside(rng, region, Vec3::splat(1.0)))).collect();
            let max_speed_mps = *pick(rng, speeds);
            (format!("rw{index:02}_V{max_speed_mps}"), FlightPlan::RandomWaypoints { points, max_speed_mps })
        }
        (_, 0) => {
            let span = region.max - region.min;
            let radius_m = uniform(rng, 0.5, 0.9) * (0.5 * span.x).min(span.y) * 0.95;
            let margin = Vec3::new(radius_m, 0.5 * radius_m, 0.0) + Vec3::splat(0.5);
            let mut center = inside(rng, region, margin);
            center.z = *pick(rng, heights);
            let max_speed_mps = *pick(rng, speeds);
            let name = format!("eight{index:02}_H{}_V{max_speed_mps}", center.z);
            (name, FlightPlan::FigureEight { center: a(center), radius_m, max_speed_mps })
        }
        _ => {
            let amplitude = Vec3::new(0.5, 0.5, 0.2);
            let mut center = inside(rng, region, amplitude + Vec3::splat(0.5));
            center.z = *pick(rng, heights);
            let period = Vec3::new(uniform(rng, 6.0, 12.0), uniform(rng, 6.0, 12.0), uniform(rng, 6.0, 12.0));
            let tau = std::f64::consts::TAU;
            let phase = Vec3::new(uniform(rng, 0.0, tau), uniform(rng, 0.0, tau), uniform(rng, 0.0, tau));
            let plan = FlightPlan::Hover {
                center: a(center),
                amplitude_m: a(amplitude),
                period_s: a(period),
                phase_rad: a(phase),
                duration_s: uniform(rng, 8.0, 15.0),
            };
            (format!("hover{index:02}_H{}", center.z), plan)
        }
    }
}

/// Plans `count` flights of a corpus in `scene` from `seed` (see the module docs for the mix).
/// Each flight is valid: checked by [`Flight::check`] at a 10 ms step; a failing draw is
/// redrawn, and after many failures the planner reports the scene as impossible.
pub fn plan_corpus(
    scene: &Scene,
    count: usize,
    seed: u64,
    limits: &FlightLimits,
) -> Result<Vec<PlannedFlight>, FlightError> {
    let region = &scene.flight;
    for (field, values) in
        [("flight.altitudes_m", &region.altitudes_m), ("flight.max_speeds_mps", &region.max_speeds_mps)]
    {
        if values.is_empty() {
            return Err(FlightError::Scene {
                scene: scene.name.clone(),
                field: field.into(),
                problem: "is empty; the corpus planner draws heights and speed limits from it".into(),
            });
        }
    }
    let coarse = Sampling { interval_s: 0.01, decimate: 1, max_snapshots: None };
    let mut planned: Vec<PlannedFlight> = Vec::with_capacity(count);
    for index in 0..count {
        let flight_seed = derive_seed(seed, Stream::Flight, index as u64);
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(flight_seed, Stream::Plan, 0));
        let mut last_error = None;
        for _ in 0..MAX_DRAWS {
            let (name, plan) = draw(index, &mut rng, scene, &planned);
            let candidate = PlannedFlight { index, name, seed: flight_seed, plan };
            match Flight::new(&candidate, scene, limits).and_then(|f| f.check(scene, &coarse)) {
                Ok(()) => {
                    planned.push(candidate);
                    last_error = None;
                    break;
                }
                Err(e) => last_error = Some(e),
            }
        }
        if let Some(e) = last_error {
            return Err(FlightError::Impossible {
                flight: format!("#{index}"),
                problem: format!("no valid draw in {MAX_DRAWS} tries; the last failed with: {e}"),
            });
        }
    }
    Ok(planned)
}
