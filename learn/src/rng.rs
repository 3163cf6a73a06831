//! Randomness: a serializable noise generator owned by each model, and seeded parameter
//! initialization.
//!
//! Training and sampling noise never comes from libtorch's global generator: each model owns a
//! [`NoiseRng`] (ChaCha8, seed plus stream position), stored in checkpoints, so a resumed run
//! draws exactly the noise the uninterrupted run would have drawn, whatever other threads do.
//! Parameter initialization does use libtorch's global generator; [`with_seed`] seeds it and holds
//! a process-wide lock while the closure runs, so that models built with the same seed are equal
//! even when several threads build models at once.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::sync::Mutex;
use tch::{Device, Tensor};

static INIT_LOCK: Mutex<()> = Mutex::new(());

/// Runs `f` with libtorch's global generator seeded by `seed` (`tch::manual_seed`), holding a
/// process-wide lock, so that parameter initialization inside `f` is reproducible on CPU.
pub fn with_seed<T>(seed: u64, f: impl FnOnce() -> T) -> T {
    let _guard = INIT_LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    tch::manual_seed(seed as i64);
    f()
}

/// Serializable state of a [`NoiseRng`]: its seed and its position in the ChaCha8 stream
/// (in 32-bit words).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseRngState {
    /// The seed the generator was created with.
    pub seed: u64,
    /// Words consumed so far; a decimal string, since JSON numbers cannot hold a `u128`.
    pub word_pos: String,
}

/// Gaussian and uniform noise generated on the host and moved to a device.
#[derive(Debug, Clone)]
pub struct NoiseRng {
    seed: u64,
    rng: ChaCha8Rng,
}

impl NoiseRng {
    /// A generator at the start of the stream of `seed`.
    pub fn new(seed: u64) -> Self {
        Self { seed, rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    /// The state to store in a checkpoint.
    pub fn state(&self) -> NoiseRngState {
        NoiseRngState { seed: self.seed, word_pos: self.rng.get_word_pos().to_string() }
    }

    /// Rebuilds a generator from [`NoiseRng::state`]; an unparsable position restarts the stream.
    pub fn from_state(state: &NoiseRngState) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(state.seed);
        rng.set_word_pos(state.word_pos.parse().unwrap_or(0));
        Self { seed: state.seed, rng }
    }

    /// A float tensor of `shape` with i.i.d. N(0, 1) entries, on `device`.
    pub fn normal(&mut self, shape: &[i64], device: Device) -> Tensor {
        let n: i64 = shape.iter().product();
        let v: Vec<f32> = (0..n).map(|_| self.rng.sample::<f32, _>(StandardNormal)).collect();
        Tensor::from_slice(&v).view(shape).to_device(device)
    }

    /// A float tensor of `shape` with i.i.d. U[lo, hi) entries, on `device`.
    pub fn uniform(&mut self, shape: &[i64], lo: f64, hi: f64, device: Device) -> Tensor {
        let n: i64 = shape.iter().product();
        let v: Vec<f32> = (0..n).map(|_| self.rng.random_range(lo..hi) as f32).collect();
        Tensor::from_slice(&v).view(shape).to_device(device)
    }

    /// `n` draws from the categorical distribution with (unnormalized) `weights`.
    pub fn categorical(&mut self, weights: &[f64], n: usize) -> Vec<usize> {
        let total: f64 = weights.iter().sum();
        let cdf: Vec<f64> = weights
            .iter()
            .scan(0.0, |acc, w| {
                *acc += w / total;
                Some(*acc)
            })
            .collect();
        (0..n)
            .map(|_| {
                let u: f64 = self.rng.random();
                cdf.iter().position(|c| u < *c).unwrap_or(weights.len() - 1)
            })
            .collect()
    }
}
