//! Why a flight cannot be flown.

/// A flight plan that is invalid or impossible in its scene. Each variant names the flight
/// (its scenario name) and what was wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FlightError {
    /// A plan parameter is out of range (NaN, non-positive, unknown waypoint, ...).
    #[error("flight {flight}: `{field}` {problem}")]
    BadPlan {
        /// Scenario name of the flight.
        flight: String,
        /// The offending parameter.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The scene lacks something the planner needs.
    #[error("scene `{scene}`: `{field}` {problem}")]
    Scene {
        /// Scene name.
        scene: String,
        /// The scene field, e.g. `flight.altitudes_m`.
        field: String,
        /// What is missing or wrong.
        problem: String,
    },
    /// The trajectory leaves the scene's flight region.
    #[error(
        "flight {flight}: leaves the flight region at t = {time_s:.4} s, position {position:?} m \
         (region {min:?}..{max:?} m)"
    )]
    LeavesRegion {
        /// Scenario name of the flight.
        flight: String,
        /// First time outside (s).
        time_s: f64,
        /// Position there (m).
        position: [f64; 3],
        /// Region lower corner (m).
        min: [f64; 3],
        /// Region upper corner (m).
        max: [f64; 3],
    },
    /// The trajectory enters solid geometry.
    #[error("flight {flight}: enters `{solid}` at t = {time_s:.4} s, near position {position:?} m")]
    EntersSolid {
        /// Scenario name of the flight.
        flight: String,
        /// First time of the crossing (s).
        time_s: f64,
        /// Position there (m).
        position: [f64; 3],
        /// Building name, `ground`, or `geometry` when the crossing cannot be attributed.
        solid: String,
    },
    /// The planner found no free placement after many draws.
    #[error("flight {flight}: {problem}")]
    Impossible {
        /// Scenario name of the flight.
        flight: String,
        /// What could not be satisfied.
        problem: String,
    },
}
