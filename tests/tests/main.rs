//! End-to-end tests across the crates, compiled into one test binary.

mod util;

mod dataset_bad_files;
mod dataset_h5py;
mod features_file;
mod from_python;
mod frontend_numpy;
mod run_config;
mod sim2real;
mod synth;
