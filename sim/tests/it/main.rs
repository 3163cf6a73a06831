//! Integration tests of skysense-sim, one binary; helpers live in `util`.

mod antenna;
mod bad_scenes;
mod bound;
mod cancel;
mod cfr;
mod determinism;
mod diffuse;
mod dpe;
mod echo_bound;
mod fresnel;
mod mitsuba;
mod ply;
mod reflection;
mod scenes;
mod sionna_paths;
mod target;
mod track;
mod two_ray;
mod util;
mod window_bound;
