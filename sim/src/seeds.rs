//! Seed derivation: every random stream of a corpus (flight plans, label noise, impairments,
//! clutter, per-snapshot noise) gets its own seed from the corpus seed, so that no generator
//! is shared between rayon tasks and the bytes do not depend on thread count or sharding.

use crate::simulator::snapshot_seed;

/// The independent random streams of a corpus; the value tags the stream in [`derive_seed`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// Flight `index`'s seed, from the corpus seed.
    Flight = 1,
    /// Flight planning draws (waypoints, centres), from the flight seed.
    Plan = 2,
    /// RTK-like label noise, from the flight seed.
    Labels = 3,
    /// Slowly varying impairments of receiver `index` (offsets, drifts), from the flight seed.
    Impairments = 4,
    /// Frequency ripple of receiver `index`, from the corpus seed (a property of the hardware).
    Ripple = 5,
    /// Moving clutter of a flight, from the flight seed.
    Clutter = 6,
}

/// The seed of `stream` number `index` below `seed` (SplitMix64 mixing, as
/// [`snapshot_seed`]); per-snapshot seeds use [`snapshot_seed`] on the flight seed.
pub fn derive_seed(seed: u64, stream: Stream, index: u64) -> u64 {
    snapshot_seed(seed ^ (stream as u64).wrapping_mul(0xD6E8_FEB8_6659_FD93), index, u64::MAX - stream as u64)
}
