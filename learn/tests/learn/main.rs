//! Integration tests of skysense-learn, one binary; helpers in `util`.

mod backbones;
mod baselines;
mod checkpoint;
mod mean_collapse;
mod ssl;
mod toy;
mod util;
