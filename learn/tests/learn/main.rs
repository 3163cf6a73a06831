//! Integration tests of skysense-learn, one binary; helpers in `util`.

mod backbones;
mod baselines;
mod calibration;
mod centralized;
mod checkpoint;
#[path = "../../../tests/src/experiment.rs"]
mod experiment;
mod mean_collapse;
mod receivers;
mod ssl;
mod toy;
mod util;
