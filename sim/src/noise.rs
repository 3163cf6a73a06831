//! Receiver noise: circularly-symmetric complex Gaussian samples added to each CFR entry.

use num_complex::Complex32;
use rand::Rng;
use rand_distr::StandardNormal;

use crate::math::BOLTZMANN;

/// How the noise variance per CFR entry is set.
#[derive(Clone, Debug, PartialEq)]
pub enum NoiseModel {
    /// Noiseless.
    None,
    /// Thermal noise `k T F * spacing` against the transmit power per subcarrier
    /// `P_tx / K`: variance = `k T F spacing K / P_tx` in the CFR's (dimensionless) units.
    Thermal {
        /// Noise figure F (linear).
        noise_figure: f64,
        /// Noise temperature T (K).
        temperature_k: f64,
        /// Total transmit power P_tx (W).
        tx_power_w: f64,
    },
    /// Fixed SNR (linear): variance = mean |H|^2 of the noiseless CFR / snr.
    Snr {
        /// Signal-to-noise ratio (linear).
        snr: f64,
    },
}

impl NoiseModel {
    /// Noise variance per complex CFR entry for a noiseless CFR `clean`, with subcarrier
    /// spacing `spacing_hz` (Hz) and K = `num_subcarriers`.
    pub fn variance(&self, clean: &[Complex32], spacing_hz: f64, num_subcarriers: usize) -> f64 {
        match *self {
            NoiseModel::None => 0.0,
            NoiseModel::Thermal { noise_figure, temperature_k, tx_power_w } => {
                BOLTZMANN * temperature_k * noise_figure * spacing_hz * num_subcarriers as f64 / tx_power_w
            }
            NoiseModel::Snr { snr } => {
                let power: f64 = clean.iter().map(|h| h.norm_sqr() as f64).sum();
                power / clean.len().max(1) as f64 / snr
            }
        }
    }
}

/// Adds complex Gaussian noise of `variance` per entry (variance / 2 per real component) to
/// `data`, drawing 2 standard normals per entry from `rng` in entry order.
pub fn add_complex_gaussian(data: &mut [Complex32], variance: f64, rng: &mut impl Rng) {
    if variance <= 0.0 {
        return;
    }
    let sigma = (variance / 2.0).sqrt() as f32;
    for h in data {
        let re: f32 = rng.sample(StandardNormal);
        let im: f32 = rng.sample(StandardNormal);
        *h += Complex32::new(re * sigma, im * sigma);
    }
}
