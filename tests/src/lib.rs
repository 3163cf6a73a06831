//! Support of the end-to-end tests in `tests/tests/`: how the statistical tests take their seeds
//! and thread counts ([`experiment`]).

pub mod experiment;
