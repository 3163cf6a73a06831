//! OFDM numerology and channel frequency responses.
//!
//! Subcarrier k in 0..K sits at the baseband offset `f_k = (k - K/2) * spacing` (Hz) from the
//! carrier, in ascending frequency. A [`Cfr`] holds `H[tx_port][rx_port][k]`, and
//! [`cfr::add_paths`] synthesizes `H(f_k) = sum_p a_p a_rx(AoA_p) a_tx(AoD_p)^T exp(-j 2 pi f_k tau_p)`.

pub mod cfr;

use num_complex::{Complex32, Complex64};
use rustfft::Fft;

/// Baseband offsets `f_k = (k - K/2) * spacing_hz` (Hz) of `num_subcarriers` subcarriers.
pub fn subcarrier_frequencies(spacing_hz: f64, num_subcarriers: usize) -> Vec<f64> {
    let half = (num_subcarriers / 2) as f64;
    (0..num_subcarriers).map(|k| (k as f64 - half) * spacing_hz).collect()
}

/// The delay-domain power of `cfr` (port pairs of `k` subcarriers each, in ascending
/// frequency), summed over port pairs: bin n of the `fft` (an inverse FFT of at least `k`
/// points, zero-padded) is `sum_pairs |sum_k H_k exp(j 2 pi f_k tau_n)|^2` at the delay
/// `tau_n = n / (fft.len() spacing)`.
pub fn delay_power(fft: &dyn Fft<f64>, k: usize, cfr: &[Complex64]) -> Vec<f64> {
    let n = fft.len();
    let mut power = vec![0.0; n];
    let mut buffer = vec![Complex64::new(0.0, 0.0); n];
    for pair in cfr.chunks(k) {
        buffer.iter_mut().for_each(|b| *b = Complex64::new(0.0, 0.0));
        buffer[..k].copy_from_slice(pair);
        fft.process(&mut buffer);
        power.iter_mut().zip(&buffer).for_each(|(p, b)| *p += b.norm_sqr());
    }
    power
}

/// One channel frequency response: `H[tx_port][rx_port][k]` flattened in that order.
#[derive(Clone, Debug, PartialEq)]
pub struct Cfr {
    /// Transmit ports N_tx.
    pub num_tx: usize,
    /// Receive ports N_rx.
    pub num_rx: usize,
    /// Subcarriers K.
    pub num_subcarriers: usize,
    /// Samples, length N_tx * N_rx * K, index `(t * N_rx + r) * K + k`.
    pub data: Vec<Complex32>,
}

impl Cfr {
    /// An all-zero response of the given shape.
    pub fn zeros(num_tx: usize, num_rx: usize, num_subcarriers: usize) -> Cfr {
        Cfr { num_tx, num_rx, num_subcarriers, data: vec![Complex32::new(0.0, 0.0); num_tx * num_rx * num_subcarriers] }
    }

    /// The K samples of port pair (tx port `t`, rx port `r`).
    pub fn port(&self, t: usize, r: usize) -> &[Complex32] {
        let k = self.num_subcarriers;
        let start = (t * self.num_rx + r) * k;
        &self.data[start..start + k]
    }
}
