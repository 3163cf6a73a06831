//! Hardware impairments of one receiver, applied to its CFRs snapshot by snapshot.
//!
//! For kept snapshot j at time `t_j` the noiseless CFR `H[t][r][k]` becomes
//!
//! `H'[k] = R[k] * g_j * exp(j (c_j + 2 pi e t_j + w_j)) * exp(-j 2 pi f_k (d_0 + d_1 t_j)) * H[k]`
//!
//! then receiver noise is added, then the result is quantized. The terms:
//! - `R[k]`: a smooth frequency ripple (the antenna/RF response left after calibration), the
//!   sum of three sinusoids over the band with at most `ripple_db` of amplitude and
//!   `ripple_rad` of phase excursion; fixed per receiver for the whole corpus;
//! - `g_j = 10^(G_j / 20)` with `G_j` a Wiener process (gain drift, dB);
//! - `c_j ~ N(0, common_phase_std_rad^2)`: the common phase offset, independent per snapshot;
//! - `e ~ N(0, cfo_std_hz^2)`: residual carrier frequency offset, per flight and receiver;
//! - `w_j`: Wiener phase noise, `phase_noise_rad_per_sqrt_s` per square root of a second;
//! - `d_0 ~ N(0, timing_offset_std_s^2)`, `d_1 ~ N(0, timing_drift_std_s_per_s^2)`: timing
//!   offset and its drift, a phase ramp over the subcarriers `f_k = (k - K/2) * spacing`;
//! - `a = 10^(A / 20)`, `A ~ N(0, gain_offset_std_db^2)`: the receiver chain's fixed gain
//!   against the scene's units (cables, amplifiers, the ADC's scale), fixed per receiver for the
//!   whole corpus like the ripple; it scales the noise with the signal (after the noise is
//!   added), so the SNR stays the scene's;
//! - quantization of real and imaginary parts to `quantization_bits` (sign included) against
//!   the snapshot's largest component (an ideal AGC); 0 disables it.
//!
//! Slowly varying terms are drawn once per flight and receiver, sequentially over the kept
//! snapshots, from their own seed; the per-snapshot term draws one normal from the snapshot's
//! generator. Every default is 0 (ideal hardware), except `ripple_cycles` = 3.

use std::f64::consts::PI;

use num_complex::{Complex32, Complex64};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::ofdm::Cfr;

/// Impairment settings of every receiver; all standard deviations, 0 disables a term.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImpairmentConfig {
    /// Common phase offset per snapshot, standard deviation (rad). Default 0.
    pub common_phase_std_rad: f64,
    /// Timing offset per flight and receiver, standard deviation (s). Default 0.
    pub timing_offset_std_s: f64,
    /// Timing drift per flight and receiver, standard deviation (s/s). Default 0.
    pub timing_drift_std_s_per_s: f64,
    /// Residual carrier frequency offset per flight and receiver, standard deviation (Hz).
    /// Default 0.
    pub cfo_std_hz: f64,
    /// Phase noise, Wiener increment standard deviation per sqrt(s) (rad/sqrt(s)). Default 0.
    pub phase_noise_rad_per_sqrt_s: f64,
    /// Gain drift, Wiener increment standard deviation per sqrt(s) (dB/sqrt(s)). Default 0.
    pub gain_drift_db_per_sqrt_s: f64,
    /// Largest amplitude excursion of the frequency ripple (dB). Default 0.
    pub ripple_db: f64,
    /// Largest phase excursion of the frequency ripple (rad). Default 0.
    pub ripple_rad: f64,
    /// Typical number of ripple periods across the band. Default 3.
    pub ripple_cycles: f64,
    /// The receiver's fixed gain against the scene's units, standard deviation (dB), fixed per
    /// receiver for the whole corpus. Default 0.
    pub gain_offset_std_db: f64,
    /// Bits per real component, sign included; 0 = no quantization. Default 0.
    pub quantization_bits: u32,
}

impl Default for ImpairmentConfig {
    fn default() -> Self {
        ImpairmentConfig {
            common_phase_std_rad: 0.0,
            timing_offset_std_s: 0.0,
            timing_drift_std_s_per_s: 0.0,
            cfo_std_hz: 0.0,
            phase_noise_rad_per_sqrt_s: 0.0,
            gain_drift_db_per_sqrt_s: 0.0,
            ripple_db: 0.0,
            ripple_rad: 0.0,
            ripple_cycles: 3.0,
            gain_offset_std_db: 0.0,
            quantization_bits: 0,
        }
    }
}

impl ImpairmentConfig {
    /// The first setting that is negative or not finite, as (field, value).
    pub fn invalid_field(&self) -> Option<(&'static str, f64)> {
        [
            ("common_phase_std_rad", self.common_phase_std_rad),
            ("timing_offset_std_s", self.timing_offset_std_s),
            ("timing_drift_std_s_per_s", self.timing_drift_std_s_per_s),
            ("cfo_std_hz", self.cfo_std_hz),
            ("phase_noise_rad_per_sqrt_s", self.phase_noise_rad_per_sqrt_s),
            ("gain_drift_db_per_sqrt_s", self.gain_drift_db_per_sqrt_s),
            ("ripple_db", self.ripple_db),
            ("ripple_rad", self.ripple_rad),
            ("ripple_cycles", self.ripple_cycles),
            ("gain_offset_std_db", self.gain_offset_std_db),
        ]
        .into_iter()
        .find(|(_, v)| !(v.is_finite() && *v >= 0.0))
    }
}

/// A standard normal from `rng`.
fn normal(rng: &mut impl Rng) -> f64 {
    rng.sample(StandardNormal)
}

/// A smooth curve over `k` in 0..K with peak magnitude `amplitude`: three sinusoids of random
/// phase and about `cycles` periods across the band, normalized by their weights.
fn ripple_curve(rng: &mut impl Rng, num_subcarriers: usize, amplitude: f64, cycles: f64) -> Vec<f64> {
    let terms: Vec<(f64, f64, f64)> = (0..3)
        .map(|i| {
            let weight = 1.0 / (i + 1) as f64;
            let periods = cycles * rng.random_range(0.5..1.5) * (i + 1) as f64;
            (weight, periods, rng.random_range(0.0..2.0 * PI))
        })
        .collect();
    let total: f64 = terms.iter().map(|t| t.0).sum();
    (0..num_subcarriers)
        .map(|k| {
            let x = k as f64 / num_subcarriers as f64;
            amplitude * terms.iter().map(|(w, p, ph)| w * (2.0 * PI * p * x + ph).sin()).sum::<f64>() / total
        })
        .collect()
}

/// The impairments of one receiver over one flight's kept snapshots.
#[derive(Clone, Debug, PartialEq)]
pub struct ReceiverImpairments {
    config: ImpairmentConfig,
    /// `R[k]`, length K, or empty when there is no ripple.
    ripple: Vec<Complex32>,
    /// `d_0` (s) and `d_1` (s/s).
    timing: (f64, f64),
    /// `e` (Hz).
    cfo_hz: f64,
    /// `w_j` (rad) per kept snapshot.
    phase_noise: Vec<f64>,
    /// `G_j` (dB) per kept snapshot.
    gain_db: Vec<f64>,
    /// `a`, the receiver's fixed gain (1 without an offset).
    scale: f32,
    interval_s: f64,
    spacing_hz: f64,
}

impl ReceiverImpairments {
    /// Draws the slowly varying terms for `snapshots` kept snapshots `interval_s` (s) apart,
    /// K = `num_subcarriers` at `spacing_hz`; `ripple_seed` fixes the receiver's ripple,
    /// and its fixed gain (on a stream of its own), `flight_seed` its per-flight terms.
    pub fn new(
        config: &ImpairmentConfig,
        num_subcarriers: usize,
        spacing_hz: f64,
        snapshots: usize,
        interval_s: f64,
        ripple_seed: u64,
        flight_seed: u64,
    ) -> ReceiverImpairments {
        let ripple = if config.ripple_db > 0.0 || config.ripple_rad > 0.0 {
            let mut rng = ChaCha8Rng::seed_from_u64(ripple_seed);
            let db = ripple_curve(&mut rng, num_subcarriers, config.ripple_db, config.ripple_cycles);
            let rad = ripple_curve(&mut rng, num_subcarriers, config.ripple_rad, config.ripple_cycles);
            db.iter()
                .zip(&rad)
                .map(|(g, p)| {
                    let c = Complex64::from_polar(10f64.powf(g / 20.0), *p);
                    Complex32::new(c.re as f32, c.im as f32)
                })
                .collect()
        } else {
            Vec::new()
        };
        let scale = if config.gain_offset_std_db > 0.0 {
            let mut rng = ChaCha8Rng::seed_from_u64(ripple_seed);
            rng.set_stream(1);
            10f64.powf(config.gain_offset_std_db * normal(&mut rng) / 20.0) as f32
        } else {
            1.0
        };
        let mut rng = ChaCha8Rng::seed_from_u64(flight_seed);
        let timing =
            (config.timing_offset_std_s * normal(&mut rng), config.timing_drift_std_s_per_s * normal(&mut rng));
        let cfo_hz = config.cfo_std_hz * normal(&mut rng);
        let mut walk = |std_per_sqrt_s: f64| -> Vec<f64> {
            let step = std_per_sqrt_s * interval_s.sqrt();
            let mut value = 0.0;
            (0..snapshots)
                .map(|_| {
                    let now = value;
                    value += step * normal(&mut rng);
                    now
                })
                .collect()
        };
        let phase_noise = walk(config.phase_noise_rad_per_sqrt_s);
        let gain_db = walk(config.gain_drift_db_per_sqrt_s);
        ReceiverImpairments {
            config: *config,
            ripple,
            timing,
            cfo_hz,
            phase_noise,
            gain_db,
            scale,
            interval_s,
            spacing_hz,
        }
    }

    /// Scales a noisy `cfr` by the receiver's fixed gain `a` (signal and noise alike).
    pub fn apply_scale(&self, cfr: &mut Cfr) {
        if self.scale != 1.0 {
            cfr.data.iter_mut().for_each(|h| *h *= self.scale);
        }
    }

    /// Applies ripple, gain, common phase and timing ramp of kept snapshot `j` to a noiseless
    /// `cfr`, drawing the common phase offset (one standard normal, always drawn) from `rng`.
    pub fn apply_channel(&self, j: usize, cfr: &mut Cfr, rng: &mut impl Rng) {
        let cpo = self.config.common_phase_std_rad * normal(rng);
        let t = j as f64 * self.interval_s;
        let phase = cpo + 2.0 * PI * self.cfo_hz * t + self.phase_noise[j];
        let common = Complex64::from_polar(10f64.powf(self.gain_db[j] / 20.0), phase);
        let delay = self.timing.0 + self.timing.1 * t;
        let k_total = cfr.num_subcarriers;
        let omega = -2.0 * PI * self.spacing_hz * delay;
        let step = Complex64::from_polar(1.0, omega);
        let start = common * Complex64::from_polar(1.0, -omega * (k_total / 2) as f64);
        for port in cfr.data.chunks_exact_mut(k_total) {
            let mut factor = start;
            for (k, h) in port.iter_mut().enumerate() {
                let f = Complex32::new(factor.re as f32, factor.im as f32);
                *h *= self.ripple.get(k).map_or(f, |r| r * f);
                factor *= step;
            }
        }
    }

    /// Quantizes every real and imaginary part of `cfr` to `quantization_bits` against its
    /// largest component (no-op when 0 or when the CFR is all zero).
    pub fn quantize(&self, cfr: &mut Cfr) {
        let bits = self.config.quantization_bits;
        if bits == 0 {
            return;
        }
        let full = cfr.data.iter().map(|h| h.re.abs().max(h.im.abs())).fold(0.0f32, f32::max);
        let levels = ((1u64 << (bits.clamp(2, 31) - 1)) - 1) as f32;
        if full == 0.0 {
            return;
        }
        let step = full / levels;
        for h in &mut cfr.data {
            *h = Complex32::new((h.re / step).round() * step, (h.im / step).round() * step);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn cfr_of(values: Vec<Complex32>) -> Cfr {
        Cfr { num_tx: 1, num_rx: 1, num_subcarriers: values.len(), data: values }
    }

    #[test]
    fn ideal_hardware_changes_nothing() {
        let imp = ReceiverImpairments::new(&ImpairmentConfig::default(), 64, 62.5e3, 10, 1e-3, 1, 2);
        let data: Vec<Complex32> = (0..64).map(|k| Complex32::new(k as f32, 1.0)).collect();
        let mut cfr = cfr_of(data.clone());
        imp.apply_channel(3, &mut cfr, &mut ChaCha8Rng::seed_from_u64(0));
        imp.quantize(&mut cfr);
        assert_eq!(cfr.data, data);
    }

    #[test]
    fn timing_offset_moves_the_cir_peak_and_cfo_rotates_the_phase() {
        // Only a timing offset of exactly 3 taps: H = 1 becomes exp(-j 2 pi f_k d), whose IFFT
        // peaks at tap 3 (an independent route: the DFT by hand).
        let k_total = 128;
        let spacing = 62.5e3;
        let tap = 1.0 / (k_total as f64 * spacing);
        let mut imp = ReceiverImpairments::new(&ImpairmentConfig::default(), k_total, spacing, 4, 1e-3, 1, 2);
        imp.timing = (3.0 * tap, 0.0);
        imp.cfo_hz = 50.0;
        let mut cfr = cfr_of(vec![Complex32::new(1.0, 0.0); k_total]);
        imp.apply_channel(2, &mut cfr, &mut ChaCha8Rng::seed_from_u64(0));
        let power = |n: usize| {
            let s: Complex64 = (0..k_total)
                .map(|k| {
                    let h = cfr.data[k];
                    Complex64::new(h.re as f64, h.im as f64)
                        * Complex64::from_polar(1.0, 2.0 * PI * (k * n) as f64 / k_total as f64)
                })
                .sum();
            s.norm()
        };
        let peak = (0..k_total).max_by(|a, b| power(*a).total_cmp(&power(*b))).unwrap();
        assert_eq!(peak, 3);
        // Phase at the band centre (f = 0) is the CFO rotation 2 pi e t only.
        let expected = (2.0 * PI * 50.0 * 2e-3 + PI).rem_euclid(2.0 * PI) - PI;
        assert!((cfr.data[k_total / 2].arg() as f64 - expected).abs() < 1e-5);
    }

    #[test]
    fn quantization_and_ripple_stay_within_their_bounds() {
        let config = ImpairmentConfig { ripple_db: 1.0, ripple_rad: 0.1, quantization_bits: 8, ..Default::default() };
        let imp = ReceiverImpairments::new(&config, 256, 62.5e3, 2, 1e-3, 5, 6);
        let mut cfr = cfr_of(vec![Complex32::new(1.0, 0.0); 256]);
        imp.apply_channel(0, &mut cfr, &mut ChaCha8Rng::seed_from_u64(0));
        for h in &cfr.data {
            let db = 20.0 * h.norm().log10();
            assert!(db.abs() <= 1.0 + 1e-4 && h.arg().abs() <= 0.1 + 1e-5, "{db} dB, {} rad", h.arg());
        }
        // The ripple is smooth: neighbouring subcarriers differ little.
        assert!(cfr.data.windows(2).all(|w| (w[1] - w[0]).norm() < 0.05));
        let before = cfr.clone();
        imp.quantize(&mut cfr);
        let full = before.data.iter().map(|h| h.re.abs().max(h.im.abs())).fold(0.0, f32::max);
        let step = full / 127.0;
        for (a, b) in before.data.iter().zip(&cfr.data) {
            assert!((a.re - b.re).abs() <= 0.5 * step * 1.0001 && (a.im - b.im).abs() <= 0.5 * step * 1.0001);
            assert!(((b.re / step).round() - b.re / step).abs() < 1e-3);
        }
    }

    /// The fixed gain is the receiver's, not the flight's: the same for every flight seed,
    /// another receiver's otherwise, log-normal with the configured spread, and it leaves the
    /// ripple as it was.
    #[test]
    fn the_fixed_gain_is_the_receivers_and_spreads_as_configured() {
        let config = ImpairmentConfig { gain_offset_std_db: 20.0, ripple_db: 1.0, ..Default::default() };
        let of =
            |ripple_seed, flight_seed| ReceiverImpairments::new(&config, 64, 62.5e3, 2, 1e-3, ripple_seed, flight_seed);
        assert_eq!(of(3, 1).scale, of(3, 9).scale);
        assert_ne!(of(3, 1).scale, of(4, 1).scale);
        let without = ImpairmentConfig { gain_offset_std_db: 0.0, ..config };
        let plain = ReceiverImpairments::new(&without, 64, 62.5e3, 2, 1e-3, 3, 1);
        assert_eq!((plain.scale, &plain.ripple), (1.0, &of(3, 1).ripple));
        let db: Vec<f64> = (0..400).map(|seed| 20.0 * f64::from(of(seed, 0).scale).log10()).collect();
        let mean = db.iter().sum::<f64>() / db.len() as f64;
        let std = (db.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (db.len() - 1) as f64).sqrt();
        // 400 draws: the mean's standard error is 1 dB, the spread's 0.7 dB.
        assert!(mean.abs() < 3.5 && (std - 20.0).abs() < 2.5, "mean {mean:.2} dB, spread {std:.2} dB");
        let mut cfr = cfr_of(vec![Complex32::new(1.0, -2.0); 64]);
        let imp = of(7, 0);
        imp.apply_scale(&mut cfr);
        assert!(cfr.data.iter().all(|h| *h == Complex32::new(1.0, -2.0) * imp.scale));
    }
}
