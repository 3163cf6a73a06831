//! SkySense signal processing on plain arrays (no files, no tensors): the CSI front end shared by
//! synthetic and real CFRs ([`frontend`]: static-clutter suppression, IFFT, truncation to L taps,
//! amplitude/phase features) and the classical localizer ([`classical`]: per-receiver bistatic
//! delay from the CIR, then multilateration), with the physical constants every crate uses.
//!
//! ```
//! use skysense_dsp::frontend::{FrontEnd, FrontEndConfig, PhaseForm};
//! use num_complex::Complex32;
//! // One port, K = 64 subcarriers, L = 8 taps: d = 2 * 8 features per snapshot.
//! let fe = FrontEnd::new(FrontEndConfig { taps: 8, phase: PhaseForm::Raw, ..Default::default() }, 1, 64)?;
//! let features = fe.features(&vec![Complex32::new(1.0, 0.0); 64]);
//! assert_eq!(features.len(), fe.feature_len());
//! # Ok::<(), skysense_dsp::frontend::FrontEndError>(())
//! ```

#![warn(missing_docs)]

pub mod classical;
pub mod frontend;
mod named;

pub use named::{Named, UnknownName};

/// The speed of light in vacuum, m/s (exact, SI).
pub const SPEED_OF_LIGHT: f64 = 299_792_458.0;
