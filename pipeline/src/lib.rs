//! SkySense pipeline: the ISAC UAV HDF5 layout (read and write), the features file, corpus
//! synthesis, sim-to-real runs ([`run::Run`]), evaluation and reports, the stress study, and the
//! `skysense` command line. It holds no tensors: `skysense-learn` takes its data as plain arrays.
//!
//! Data flows one way: scene -> `skysense-sim` (paths -> CFR) -> [`dataset`] (HDF5) ->
//! `skysense-dsp` (front end: IFFT, L taps, amplitude/phase) -> [`features`] (one HDF5 file per
//! corpus) -> `skysense-learn` -> [`eval`] (metrics, reports). See `docs/architecture.md`.
//!
//! ```no_run
//! use skysense_dsp::frontend;
//! use skysense_pipeline::dataset;
//! let channel = dataset::ChannelFile::open("1to2_H15_V11_VGH0_channel.h5".as_ref())?;
//! let shape = channel.shape();
//! let fe = frontend::FrontEnd::new(Default::default(), shape.tx_ports * shape.rx_ports, shape.subcarriers)?;
//! let features = fe.features(&channel.read_cfr(0..shape.snapshots.min(1024))?);
//! assert_eq!(features.len() % fe.feature_len(), 0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]

pub mod bound_map;
pub mod cli;
pub mod dataset;
pub mod eval;
pub mod features;
pub mod localize;
pub mod run;
pub mod shipped;
pub mod split;
pub mod stress;
pub mod synth;
