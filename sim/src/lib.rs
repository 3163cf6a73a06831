//! # skysense-sim: a geometric multipath simulator for multi-static ISAC UAV sensing
//!
//! A [`Scene`] (TOML, schema in [`scene`]) describes radio settings, materials, buildings,
//! ground, one transmitter, M receivers with antenna arrays, the UAV's RCS, noise and the flight
//! region. A [`Simulator`] built from it holds one parry3d ray-casting world and, per receiver,
//! the static paths (LoS, ground, specular reflections up to order N by the image method,
//! optional diffuse scattering) and their noiseless CFR. Per UAV state ([`TargetState`]) it
//! traces the target paths (the bistatic echo and its variants with up to `target.bounces`
//! specular bounces split over its two legs) and synthesizes the CFR
//! `H[tx_port][rx_port][k]` ([`Cfr`]) on subcarriers `f_k = (k - K/2) * spacing`, adding
//! complex Gaussian noise from seeded generators.
//!
//! With the simulator as the model, [`bound`] bounds the UAV's position (from the direct echoes
//! alone or from its whole echo, [`bound::multipath`]), [`dpe`] fits it to observed CFRs,
//! [`cancel`] removes from them the echoes of moving clutter too strong to be the UAV's, and
//! [`track`] follows it over a flight.
//!
//! Units are SI (m, s, Hz, rad); the frame is local ENU (x East, y North, z Up).
//!
//! ```no_run
//! use skysense_sim::{Scene, Simulator, TargetState, Vec3};
//!
//! let scene = Scene::from_file("scenes/ilmenau-twin.toml")?;
//! let sim = Simulator::new(&scene);
//! let uav = TargetState { position: Vec3::new(-20.0, 60.0, 30.0), velocity: Vec3::new(5.0, 0.0, 0.0) };
//! for (rx, station) in sim.receivers().iter().enumerate() {
//!     let cfr = sim.cfr(rx, &uav, 42); // noisy CFR, shape (N_tx, N_rx, K)
//!     println!("{}: {} samples, {} paths", station.name, cfr.data.len(), sim.paths(rx, &uav).len());
//! }
//! // A whole flight in parallel, deterministic for any thread count: index snapshot * M + rx.
//! let cfrs = sim.flight_cfrs(&[uav; 4], 7);
//! assert_eq!(cfrs.len(), 4 * sim.receivers().len());
//! // What `skysense paths` prints:
//! println!("{}", sim.report(&uav));
//! # Ok::<(), skysense_sim::SceneError>(())
//! ```
//!
//! The calls a pipeline needs:
//!
//! - [`Scene::from_file`]`(path) -> Result<Scene, SceneError>` (or [`Scene::from_toml_str`]);
//! - [`Simulator::new`]`(&scene)`: world, static paths and static CFRs, once;
//! - [`Simulator::receivers`] (name, `position` in m, array), [`Simulator::transmitter`],
//!   [`Simulator::radio`] (`carrier_hz`, `subcarrier_spacing_hz`, `num_subcarriers`,
//!   `snapshot_interval_s`), [`Simulator::flight_region`] (`min`, `max`, `altitudes_m`,
//!   `max_speeds_mps`);
//! - [`Simulator::paths`]`(rx, &state) -> Vec<Path>` (static then target paths), or
//!   [`Simulator::static_paths`] / [`Simulator::target_paths`] apart;
//! - [`Simulator::cfr`]`(rx, &state, seed) -> Cfr`, [`Simulator::cfr_with_rng`],
//!   [`Simulator::clean_cfr`] (noiseless), [`Simulator::flight_cfrs`]`(&states, seed)` (rayon,
//!   index `snapshot * M + rx`, seeds from [`snapshot_seed`]);
//! - [`Simulator::report`]`(&state) -> PathReport`: `Display` is the `skysense paths` text;
//!   [`SionnaPaths::new`]`(&sim, &state)` is its `--json` form, arrays per receiver close to
//!   Sionna RT's `Paths` (`a`, `tau`, `doppler`, `theta_t`, `phi_t`, `theta_r`, `phi_r`,
//!   `interactions`, `vertices`; see [`paths::sionna`]).
//!
//! Scenes built for Sionna RT load too: a scene TOML with `scene = "file.xml"` takes its
//! buildings from a Mitsuba 3 scene XML and its PLY/OBJ meshes ([`scene::mitsuba`]).
//!
//! Modules by domain: [`scene`] (schema, validation, mesh files), [`material`] (ITU-R P.2040,
//! Fresnel), [`geometry`] (solids, facets, the ray-casting world), [`antenna`] (arrays and
//! element patterns), [`paths`] (image method, static, target and diffuse paths, report),
//! [`ofdm`] (subcarriers, CFR synthesis), [`noise`], and [`simulator`].
//!
//! Synthetic corpora add: [`flight`] (waypoint, random-waypoint, hover and figure-eight
//! trajectories with exact derivatives, checks against region and geometry, the corpus
//! planner, RTK-like label noise), [`impairments`] (per-receiver hardware impairments),
//! [`clutter`] (moving point scatterers), [`realism`] (the `ideal` / `measured-like` presets),
//! [`seeds`] (one seed per random stream) and [`synthesis`] ([`FlightSynthesis`]: a flight's
//! impaired noisy CFRs, UAV paths, SNR and echo truth per snapshot and receiver).
//!
//! [`bound`] gives the multistatic Cramer-Rao bound on the UAV's position from the bistatic echo
//! delays ([`position_crb`], [`simulator_crb`]), with per-axis terms, GDOP and an explicit
//! unbounded outcome.

#![warn(missing_docs)]

pub mod antenna;
pub mod bound;
pub mod cancel;
pub mod clutter;
pub mod dpe;
pub mod flight;
pub mod geometry;
pub mod impairments;
pub mod material;
pub mod math;
pub mod noise;
pub mod ofdm;
pub mod paths;
pub mod realism;
pub mod scene;
pub mod seeds;
pub mod simulator;
pub mod synthesis;
pub mod track;

pub use antenna::{Array, ElementPattern};
pub use bound::{
    echo_crb, position_crb, simulator_crb, window_crb, Axes, BoundError, BoundReceiver, CrbOutcome, EchoTerms, Motion,
    PositionBound, Window,
};
pub use cancel::{CancelConfig, MoverCanceller};
pub use dpe::{DirectLocalizer, DpeConfig, DpeError, Hypothesis, PhaseTurn};
pub use flight::{Flight, FlightError, FlightPlan, Kinematics, PlannedFlight, Sampling};
pub use material::Material;
pub use math::Vec3;
pub use noise::NoiseModel;
pub use ofdm::{subcarrier_frequencies, Cfr};
pub use paths::report::PathReport;
pub use paths::sionna::SionnaPaths;
pub use paths::target::TargetState;
pub use paths::{Angles, Interaction, InteractionKind, Path, PathKind};
pub use realism::Realism;
pub use scene::{FlightRegion, RadioSettings, Scene, SceneError, Station};
pub use simulator::{snapshot_seed, Simulator};
pub use synthesis::{bistatic_echo, FlightSynthesis, SnapshotOutput};
pub use track::{log_likelihood_ratio, PositionPrior, TrackPoint, Tracker, TrackerConfig};
