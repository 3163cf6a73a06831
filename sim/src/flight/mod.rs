//! UAV flights: closed-form smooth trajectories sampled at the snapshot interval.
//!
//! A [`FlightPlan`] (serializable, stored in corpus manifests) names what is flown:
//! dataset-like waypoint flights `<a>to<b>_H<h>_V<v>` between the ten waypoints of
//! [`dataset_waypoints`], random waypoint flights inside the flight region, hovering with
//! drift, and figure-eights. [`Flight::new`] turns a plan into a [`Motion`] whose position,
//! velocity and acceleration are exact derivatives of one expression, within the speed limit
//! of the plan and the acceleration and jerk limits of [`FlightLimits`].
//! [`Flight::check`] proves that the sampled trajectory stays inside the flight region and out
//! of solid geometry; [`plan_corpus`] draws a whole corpus of valid flights from one seed.
//! [`LabelNoise`] adds RTK-like errors to the written labels only.
//!
//! ```
//! use skysense_sim::flight::{plan_corpus, Flight, FlightLimits, Sampling};
//! use skysense_sim::Scene;
//! let scene = Scene::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/ilmenau-twin.toml"))?;
//! let limits = FlightLimits::default();
//! let planned = plan_corpus(&scene, 4, 7, &limits)?;
//! let flight = Flight::new(&planned[0], &scene, &limits)?;
//! let sampling = Sampling { interval_s: 320e-6, decimate: 10, max_snapshots: Some(500) };
//! flight.check(&scene, &sampling)?;
//! let states = flight.sample(&sampling); // Kinematics per kept snapshot
//! assert_eq!(states.len(), sampling.count(flight.duration_s()));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod error;
pub mod label_noise;
pub mod motion;
pub mod plan;
pub mod profile;

use serde::{Deserialize, Serialize};

pub use error::FlightError;
pub use label_noise::LabelNoise;
pub use motion::{Kinematics, Motion};
pub use plan::{dataset_waypoints, plan_corpus, FlightPlan, PlannedFlight};

use crate::math::Vec3;
use crate::paths::target::TargetState;
use crate::scene::Scene;

/// Dynamic limits of the UAV.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlightLimits {
    /// Largest acceleration magnitude (m/s^2). Default 3.
    pub max_accel_mps2: f64,
    /// Largest jerk magnitude (m/s^3). Default 5.
    pub max_jerk_mps3: f64,
}

impl Default for FlightLimits {
    fn default() -> Self {
        FlightLimits { max_accel_mps2: 3.0, max_jerk_mps3: 5.0 }
    }
}

/// Which snapshots of a flight are kept: snapshot j is at time `j * decimate * interval_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sampling {
    /// The radio's snapshot interval (s).
    pub interval_s: f64,
    /// Keep every n-th snapshot (>= 1).
    pub decimate: usize,
    /// Cap on kept snapshots per flight.
    pub max_snapshots: Option<usize>,
}

impl Sampling {
    /// Time between kept snapshots (s).
    pub fn kept_interval_s(&self) -> f64 {
        self.interval_s * self.decimate.max(1) as f64
    }

    /// Kept snapshots of a flight lasting `duration_s` (s): every kept time within the
    /// duration, at least one, at most `max_snapshots`.
    pub fn count(&self, duration_s: f64) -> usize {
        let n = (duration_s / self.kept_interval_s() + 1e-9).floor() as usize + 1;
        self.max_snapshots.map_or(n, |cap| n.min(cap.max(1)))
    }

    /// Time of kept snapshot `j` (s).
    pub fn time_s(&self, j: usize) -> f64 {
        j as f64 * self.kept_interval_s()
    }
}

/// A planned flight made concrete: its trajectory and limits.
#[derive(Clone, Debug, PartialEq)]
pub struct Flight {
    /// Scenario name, e.g. `1to2_H15_V11`.
    pub name: String,
    /// The plan it came from.
    pub plan: FlightPlan,
    /// The trajectory.
    pub motion: Motion,
    /// Speed limit of the plan (m/s); the trajectory's speed never exceeds it.
    pub max_speed_mps: f64,
}

fn arr(v: Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl Flight {
    /// Builds the trajectory of `planned` in `scene` within `limits`; fails on out-of-range
    /// plan parameters (the trajectory itself is checked by [`Flight::check`]).
    pub fn new(planned: &PlannedFlight, scene: &Scene, limits: &FlightLimits) -> Result<Flight, FlightError> {
        let (motion, max_speed_mps) = planned.plan.motion(&planned.name, scene, limits)?;
        Ok(Flight { name: planned.name.clone(), plan: planned.plan.clone(), motion, max_speed_mps })
    }

    /// Duration of the whole flight (s).
    pub fn duration_s(&self) -> f64 {
        self.motion.duration_s()
    }

    /// The kinematics at each kept snapshot of `sampling`.
    pub fn sample(&self, sampling: &Sampling) -> Vec<Kinematics> {
        (0..sampling.count(self.duration_s())).map(|j| self.motion.at(sampling.time_s(j))).collect()
    }

    /// Checks every snapshot at the radio's full rate up to the last kept one: inside the
    /// flight region, and no straight step between consecutive snapshots crossing geometry.
    pub fn check(&self, scene: &Scene, sampling: &Sampling) -> Result<(), FlightError> {
        let kept = sampling.count(self.duration_s());
        let last_s = sampling.time_s(kept - 1);
        let steps = (last_s / sampling.interval_s).round() as usize;
        let region = &scene.flight;
        let mut prev = self.motion.at(0.0).position;
        for i in 0..=steps {
            let t = i as f64 * sampling.interval_s;
            let p = self.motion.at(t).position;
            if !region.contains(p) {
                return Err(FlightError::LeavesRegion {
                    flight: self.name.clone(),
                    time_s: t,
                    position: arr(p),
                    min: arr(region.min),
                    max: arr(region.max),
                });
            }
            let solid = if i == 0 { scene.world.solid_containing(p) } else { None };
            let crosses = i > 0 && !scene.world.visible(prev, p);
            if solid.is_some() || crosses {
                let name = solid
                    .or_else(|| scene.world.solid_containing(p))
                    .or_else(|| scene.world.solid_containing(prev))
                    .unwrap_or("geometry");
                return Err(FlightError::EntersSolid {
                    flight: self.name.clone(),
                    time_s: t,
                    position: arr(p),
                    solid: name.to_string(),
                });
            }
            prev = p;
        }
        Ok(())
    }
}

impl Kinematics {
    /// The state the simulator needs: position and velocity.
    pub fn target_state(&self) -> TargetState {
        TargetState { position: self.position, velocity: self.velocity }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(extra: &str) -> Scene {
        let text = format!(
            r#"
name = "t"
[radio]
carrier_hz = 3.75e9
subcarrier_spacing_hz = 62.5e3
num_subcarriers = 64
snapshot_interval_s = 320e-6
[ground]
material = "medium_dry_ground"
[transmitter]
name = "Tx"
position = [0.0, -40.0, 15.0]
[[receivers]]
name = "R0"
position = [10.0, -40.0, 15.0]
[target]
rcs_m2 = 0.01
[noise]
model = "none"
[flight]
min = [-30.0, -20.0, 5.0]
max = [30.0, 20.0, 40.0]
altitudes_m = [15.0, 30.0]
max_speeds_mps = [5.0, 11.0]
{extra}
"#
        );
        Scene::from_toml_str(&text, "t.toml").unwrap()
    }

    fn planned(plan: FlightPlan) -> PlannedFlight {
        PlannedFlight { index: 0, name: "f".into(), seed: 1, plan }
    }

    #[test]
    fn every_kind_has_exact_derivatives_and_respects_its_limits() {
        let scene = scene("");
        let limits = FlightLimits::default();
        let corpus = plan_corpus(&scene, 8, 3, &limits).unwrap();
        let kinds: Vec<&str> =
            corpus.iter().map(|f| f.name.split(|c: char| c.is_ascii_digit()).next().unwrap()).collect();
        assert_eq!(kinds, ["", "rw", "", "eight", "", "rw", "", "hover"]);
        assert!(corpus[0].name.contains("to") && ScenarioLike::parses(&corpus[0].name));
        for f in &corpus {
            let flight = Flight::new(f, &scene, &limits).unwrap();
            let h = 1e-4;
            let n = 400;
            for i in 1..n {
                let t = flight.duration_s() * i as f64 / n as f64;
                let (a, b, c) = (flight.motion.at(t - h), flight.motion.at(t), flight.motion.at(t + h));
                let fd_v = (c.position - a.position) / (2.0 * h);
                let fd_a = (c.velocity - a.velocity) / (2.0 * h);
                assert!((fd_v - b.velocity).length() < 1e-5, "{} v at {t}", f.name);
                assert!((fd_a - b.acceleration).length() < 1e-3, "{} a at {t}", f.name);
                assert!(b.velocity.length() <= flight.max_speed_mps + 1e-9, "{} speed", f.name);
                assert!(b.acceleration.length() <= limits.max_accel_mps2 + 1e-6, "{} accel", f.name);
            }
        }
        // The same seed plans the same corpus.
        assert_eq!(plan_corpus(&scene, 8, 3, &limits).unwrap(), corpus);
    }

    /// The dataset's scenario form `<a>to<b>_H<h>_V<v>`.
    struct ScenarioLike;
    impl ScenarioLike {
        fn parses(name: &str) -> bool {
            let p: Vec<&str> = name.split('_').collect();
            p.len() == 3 && p[0].split_once("to").is_some() && p[1].starts_with('H') && p[2].starts_with('V')
        }
    }

    #[test]
    fn impossible_flights_are_reported_with_where_and_why() {
        let sampling = Sampling { interval_s: 320e-6, decimate: 1, max_snapshots: None };
        let limits = FlightLimits::default();
        let open = scene("");
        let big = planned(FlightPlan::FigureEight { center: [0.0, 0.0, 15.0], radius_m: 40.0, max_speed_mps: 5.0 });
        let err = Flight::new(&big, &open, &limits).unwrap().check(&open, &sampling).unwrap_err();
        assert!(matches!(err, FlightError::LeavesRegion { .. }), "{err}");
        assert!(err.to_string().contains("leaves the flight region"), "{err}");

        let walled = scene(
            "[[buildings]]\nshape = \"box\"\nname = \"kiosk\"\nmaterial = \"concrete\"\nmin = [-2.0, -20.0, 0.0]\nmax = [2.0, 20.0, 20.0]",
        );
        let across = planned(FlightPlan::RandomWaypoints {
            points: vec![[-20.0, 0.0, 15.0], [20.0, 0.0, 15.0]],
            max_speed_mps: 5.0,
        });
        let err = Flight::new(&across, &walled, &limits).unwrap().check(&walled, &sampling).unwrap_err();
        match &err {
            FlightError::EntersSolid { solid, position, .. } => {
                assert_eq!(solid, "kiosk");
                assert!((position[0] + 2.0).abs() < 0.01, "{err}");
            }
            other => panic!("{other}"),
        }
        // Over the kiosk is fine; the planner avoids it too.
        let over = planned(FlightPlan::RandomWaypoints {
            points: vec![[-20.0, 0.0, 25.0], [20.0, 0.0, 25.0]],
            max_speed_mps: 5.0,
        });
        Flight::new(&over, &walled, &limits).unwrap().check(&walled, &sampling).unwrap();
        for f in plan_corpus(&walled, 8, 5, &limits).unwrap() {
            Flight::new(&f, &walled, &limits).unwrap().check(&walled, &sampling).unwrap();
        }
        let bad = planned(FlightPlan::Waypoints { from: 3, to: 12, height_m: 15.0, max_speed_mps: 5.0 });
        assert!(Flight::new(&bad, &open, &limits).unwrap_err().to_string().contains("`waypoints` must lie in 0..=9"));
        let nan = planned(FlightPlan::Waypoints { from: 3, to: 2, height_m: f64::NAN, max_speed_mps: 5.0 });
        assert!(Flight::new(&nan, &open, &limits).unwrap_err().to_string().contains("`height_m` must be finite"));
    }

    #[test]
    fn sampling_keeps_every_nth_snapshot_up_to_the_cap() {
        let s = Sampling { interval_s: 0.5, decimate: 2, max_snapshots: None };
        assert_eq!(s.count(4.0), 5);
        assert_eq!(s.time_s(3), 3.0);
        assert_eq!(Sampling { max_snapshots: Some(2), ..s }.count(4.0), 2);
    }
}
