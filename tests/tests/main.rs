//! End-to-end tests across the crates, compiled into one test binary.

mod util;

mod align;
mod bad_inputs;
mod bound;
mod classical;
mod cli;
mod crash;
mod dataset_bad_files;
mod dataset_h5py;
mod determinism;
mod ensemble;
mod features_file;
mod from_python;
mod frontend_numpy;
mod fuzz;
mod memory;
mod mirror;
mod physics_run;
mod polarization;
mod run_config;
mod sim2real;
mod stress;
mod synth;
mod written_before;
