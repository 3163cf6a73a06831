//! The classical radar answer, without learning or labels: per receiver, suppress static
//! clutter and estimate the UAV echo's bistatic delay from the CIR ([`delay`]), then solve for
//! the position that best explains the M bistatic ranges ([`multilateration`]).
//!
//! ```no_run
//! use skysense_dsp::classical::{ClassicalConfig, ClassicalLocalizer, Geometry};
//! use nalgebra::Vector3;
//! # let cfrs: Vec<Vec<num_complex::Complex32>> = vec![];
//! let geometry = Geometry {
//!     tx: Vector3::new(0.0, 0.0, 10.0),
//!     rxs: vec![Vector3::new(50.0, 0.0, 5.0), Vector3::new(0.0, 60.0, 8.0), Vector3::new(-40.0, -30.0, 6.0)],
//! };
//! let mut loc = ClassicalLocalizer::new(&ClassicalConfig::default(), geometry, 1, 1280, 62.5e3)?;
//! let views: Vec<Option<&[num_complex::Complex32]>> = cfrs.iter().map(|c| Some(c.as_slice())).collect();
//! match loc.locate(&views) {
//!     Ok(fix) => println!("{:?} m", fix.position),
//!     Err(e) => println!("{e}"), // e.g. degenerate geometry
//! }
//! # Ok::<(), skysense_dsp::frontend::FrontEndError>(())
//! ```

pub mod delay;
pub mod multilateration;

pub use delay::{DelayConfig, DelayEstimate, DelayEstimator};
pub use multilateration::{multilaterate, Degenerate, Fix, SolverConfig};

use nalgebra::Vector3;
use num_complex::Complex32;
use serde::{Deserialize, Serialize};

use crate::frontend::{ClutterKind, FrontEnd, FrontEndConfig, FrontEndError};

/// Settings of the classical localizer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClassicalConfig {
    /// Static-clutter filter along slow time (the front end's).
    pub clutter: ClutterKind,
    /// Window of the `mean` clutter filter, snapshots.
    pub window: usize,
    /// Delay search and tracker.
    pub delay: DelayConfig,
    /// Multilateration.
    pub solver: SolverConfig,
}

impl Default for ClassicalConfig {
    fn default() -> Self {
        Self { clutter: ClutterKind::Mean, window: 64, delay: DelayConfig::default(), solver: SolverConfig::default() }
    }
}

/// Transmitter and receiver positions (x East, y North, z Up), m.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    /// The transmitter.
    pub tx: Vector3<f64>,
    /// The M receivers, in the order of the CFRs.
    pub rxs: Vec<Vector3<f64>>,
}

/// Why a snapshot gave no position.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ClassicalError {
    /// The geometry of the detected ranges cannot resolve the position, or the solver failed.
    #[error(transparent)]
    Degenerate(#[from] Degenerate),
}

/// One [`DelayEstimator`] per receiver and the solver.
#[derive(Debug, Clone)]
pub struct ClassicalLocalizer {
    config: ClassicalConfig,
    geometry: Geometry,
    estimators: Vec<DelayEstimator>,
}

impl ClassicalLocalizer {
    /// A localizer for CFRs of `ports` port pairs on `subcarriers` subcarriers `spacing_hz`
    /// apart at the receivers of `geometry`.
    pub fn new(
        config: &ClassicalConfig,
        geometry: Geometry,
        ports: usize,
        subcarriers: usize,
        spacing_hz: f64,
    ) -> Result<Self, FrontEndError> {
        let fe_cfg = FrontEndConfig {
            taps: subcarriers,
            clutter: config.clutter,
            window: config.window,
            ..FrontEndConfig::default()
        };
        let front_end = FrontEnd::new(fe_cfg, ports, subcarriers)?;
        // An echo's bistatic range is never shorter than its receiver's baseline |Tx - Rx|.
        let estimators = geometry
            .rxs
            .iter()
            .map(|rx| {
                let mut delay = config.delay;
                delay.range_m[0] = delay.range_m[0].max((rx - geometry.tx).norm());
                DelayEstimator::new(front_end.clone(), ports, subcarriers, spacing_hz, delay)
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { config: *config, geometry, estimators })
    }

    /// Receiver `rx`'s delay estimator (e.g. to set its empty-scene background).
    pub fn estimator_mut(&mut self, rx: usize) -> &mut DelayEstimator {
        &mut self.estimators[rx]
    }

    /// The position of one snapshot from each receiver's CFR (`[port][subcarrier]`, `None` for a
    /// receiver that did not take part); receivers without a detection are left out of the
    /// solve. Feed snapshots in time order (the clutter filters and trackers keep state).
    pub fn locate(&mut self, cfrs: &[Option<&[Complex32]>]) -> Result<Fix, ClassicalError> {
        let (mut rxs, mut ranges) = (Vec::new(), Vec::new());
        for (m, cfr) in cfrs.iter().enumerate() {
            if let Some(est) = cfr.and_then(|c| self.estimators[m].estimate(c)) {
                rxs.push(self.geometry.rxs[m]);
                ranges.push(est.range_m);
            }
        }
        Ok(multilaterate(&self.geometry.tx, &rxs, &ranges, &self.config.solver)?)
    }
}
