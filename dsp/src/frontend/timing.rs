//! The receiver clock's delay, measured on the static echo. A receiver's sampling clock is offset
//! from the transmitter's and drifts, which delays its whole CFR: `H'[k] = exp(-j 2 pi f_k d(t))
//! H[k]` with `f_k = (k - K/2) * spacing`. A delay of 1 ns moves every echo's bistatic range by
//! 0.3 m, and the UAV's height, which the nearly collinear receivers pin only through the ranges
//! and the fringes, by metres (BENCHMARKS.md). The static echo (the direct path, buildings,
//! ground) is delayed alike and is tens of dB above everything else, so the delay is measured on
//! it, against a reference CFR of the static echo alone: the scene model's, which makes the delay
//! absolute (the echoes' delays are then referred to the direct path, as a bistatic radar does).
//!
//! Per snapshot the delay maximizes the cross-correlation with the reference, tapered by a Hann
//! window over the band and summed in power over the ports: `sum_p |sum_k w_k H_p[k] conj(R_p[k])
//! exp(j 2 pi f_k d)|^2`, first on a zero-padded grid, then by Newton steps. Where the snapshot is
//! the reference delayed, the true delay is the maximum (Cauchy-Schwarz, the weights being
//! positive). A mover elsewhere in delay moves the peak only through its correlation's sidelobes,
//! which the taper keeps low; it pulls a phase-slope estimate (the mean delay of the whole CFR) by
//! its share of the energy, which is why the alignment on the static echo ([`super::AlignKind`])
//! fits no delay. The delays are then smoothed over slow time by a local
//! line ([`local_lines`]: a clock's drift is slow) and removed ([`advance`]).

use std::f64::consts::PI;
use std::sync::Arc;

use num_complex::{Complex32, Complex64};
use rustfft::{Fft, FftPlanner};

/// Zero padding of the coarse search's delay grid.
const PADDING: usize = 4;

/// Newton steps after the coarse search.
const NEWTON_STEPS: usize = 4;

/// Measures snapshots' delays against one reference CFR of the static echo.
pub struct ClockEstimator {
    /// `[port][subcarrier]`, conjugated and tapered by the Hann window over the subcarriers.
    reference: Vec<Complex64>,
    subcarriers: usize,
    spacing_hz: f64,
    fft: Arc<dyn Fft<f64>>,
}

impl ClockEstimator {
    /// An estimator against `reference` (`[port][subcarrier]`, `subcarriers` per port) on a grid
    /// of `spacing_hz` between subcarriers.
    pub fn new(reference: &[Complex32], subcarriers: usize, spacing_hz: f64) -> Self {
        let taper = |k: usize| (PI * (k as f64 + 0.5) / subcarriers as f64).sin().powi(2);
        let reference = reference
            .iter()
            .enumerate()
            .map(|(i, r)| Complex64::new(r.re.into(), (-r.im).into()) * taper(i % subcarriers))
            .collect();
        let fft = FftPlanner::new().plan_fft_inverse(subcarriers * PADDING);
        Self { reference, subcarriers, spacing_hz, fft }
    }

    /// The delay (s) of `snapshot` (`[port][subcarrier]`, as the reference) against the reference:
    /// `snapshot ~ a_p exp(-j 2 pi f_k d) R_p[k]` per port p. `None` where the two share no power
    /// (a snapshot or a reference of zeros) or the estimate is not finite.
    pub fn delay_s(&self, snapshot: &[Complex32]) -> Option<f64> {
        self.delay_within_s(snapshot, f64::INFINITY)
    }

    /// [`ClockEstimator::delay_s`] with the peak sought within `max_s` (s) of zero: where the
    /// reference is not what dominates the snapshot (a UAV's echo beside what is left of the
    /// static one), the global peak may be another component's.
    pub fn delay_within_s(&self, snapshot: &[Complex32], max_s: f64) -> Option<f64> {
        let k = self.subcarriers;
        let cross: Vec<Vec<Complex64>> = snapshot
            .chunks_exact(k)
            .zip(self.reference.chunks_exact(k))
            .map(|(h, r)| h.iter().zip(r).map(|(h, r)| Complex64::new(h.re.into(), h.im.into()) * r).collect())
            .collect();
        // The coarse search: phase per subcarrier 2 pi n / (K P), the padded IDFT's bin n.
        let size = k * PADDING;
        let mut power = vec![0.0; size];
        for c in &cross {
            let mut padded = vec![Complex64::new(0.0, 0.0); size];
            padded[..k].copy_from_slice(c);
            self.fft.process(&mut padded);
            power.iter_mut().zip(&padded).for_each(|(p, v)| *p += v.norm_sqr());
        }
        // Bin n holds the delay n / (K P spacing), n above K P / 2 the negative ones.
        let signed = |n: usize| if n > size / 2 { n as f64 - size as f64 } else { n as f64 };
        let bins_per_s = size as f64 * self.spacing_hz;
        let (bin, best) = power
            .iter()
            .enumerate()
            .map(|(n, &p)| (signed(n), p))
            .filter(|(bin, _)| bin.abs() <= max_s * bins_per_s + 1.0)
            .max_by(|a, b| a.1.total_cmp(&b.1))?;
        if !(best > 0.0) {
            return None;
        }
        let mut phase = 2.0 * PI * bin / size as f64;
        for _ in 0..NEWTON_STEPS {
            let (slope, curvature) = self.derivatives(&cross, phase);
            if !(curvature < 0.0) {
                break;
            }
            phase -= slope / curvature;
        }
        let delay = phase / (2.0 * PI * self.spacing_hz);
        delay.is_finite().then_some(delay)
    }

    /// The first and second derivatives in `phase` (rad per subcarrier) of the summed power
    /// `sum_p |A_p|^2`, `A_p = sum_k C_p[k] exp(j phase (k - K/2))`.
    fn derivatives(&self, cross: &[Vec<Complex64>], phase: f64) -> (f64, f64) {
        let centre = (self.subcarriers / 2) as f64;
        let step = Complex64::from_polar(1.0, phase);
        let (mut slope, mut curvature) = (0.0, 0.0);
        for c in cross {
            let mut turn = Complex64::from_polar(1.0, -phase * centre);
            let zero = Complex64::new(0.0, 0.0);
            let (mut a, mut a1, mut a2) = (zero, zero, zero);
            for (i, v) in c.iter().enumerate() {
                let x = i as f64 - centre;
                let term = v * turn;
                a += term;
                a1 += term * Complex64::new(0.0, x);
                a2 -= term * (x * x);
                turn *= step;
            }
            slope += 2.0 * (a1 * a.conj()).re;
            curvature += 2.0 * ((a2 * a.conj()).re + a1.norm_sqr());
        }
        (slope, curvature)
    }
}

/// Per index j, the least-squares line through the known `values` (a slow-time series) within
/// `window / 2` of j, read at j: the centred moving mean inside the series, a line fitted to
/// the shorter window at its ends (so that a steady drift is followed to the last snapshot).
/// Unknown values are left out of the fits; a window with one known value gives it, a window
/// with none gives 0 (no delay).
pub fn local_lines(values: &[Option<f64>], window: usize) -> Vec<f64> {
    let half = window / 2;
    let n = values.len();
    (0..n)
        .map(|j| {
            let known: Vec<(f64, f64)> = (j.saturating_sub(half)..(j + half + 1).min(n))
                .filter_map(|t| values[t].map(|v| (t as f64, v)))
                .collect();
            if known.is_empty() {
                return 0.0;
            }
            let count = known.len() as f64;
            let (t_mean, v_mean) = known.iter().fold((0.0, 0.0), |(a, b), (t, v)| (a + t / count, b + v / count));
            let spread: f64 = known.iter().map(|(t, _)| (t - t_mean).powi(2)).sum();
            let slope = match spread > 0.0 {
                true => known.iter().map(|(t, v)| (t - t_mean) * (v - v_mean)).sum::<f64>() / spread,
                false => 0.0,
            };
            v_mean + slope * (j as f64 - t_mean)
        })
        .collect()
}

/// Removes a delay `delay_s` (s) from `snapshot` (`[port][subcarrier]`, `subcarriers` per port,
/// `spacing_hz` apart): each subcarrier times `exp(+j 2 pi f_k d)`, `f_k = (k - K/2) * spacing`.
pub fn advance(snapshot: &mut [Complex32], subcarriers: usize, spacing_hz: f64, delay_s: f64) {
    let phase = 2.0 * PI * spacing_hz * delay_s;
    let step = Complex64::from_polar(1.0, phase);
    for port in snapshot.chunks_exact_mut(subcarriers) {
        let mut turn = Complex64::from_polar(1.0, -phase * (subcarriers / 2) as f64);
        for v in port.iter_mut() {
            let x = Complex64::new(v.re.into(), v.im.into()) * turn;
            *v = Complex32::new(x.re as f32, x.im as f32);
            turn *= step;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPACING_HZ: f64 = 62.5e3;

    /// A CFR of paths (delay s, complex gain) over `k` subcarriers, per port times that port's
    /// gain, everything delayed by `clock_s`.
    fn cfr(paths: &[(f64, Complex64)], k: usize, ports: &[Complex64], clock_s: f64) -> Vec<Complex32> {
        ports
            .iter()
            .flat_map(|a| {
                (0..k).map(move |n| {
                    let f = (n as f64 - (k / 2) as f64) * SPACING_HZ;
                    let h: Complex64 =
                        paths.iter().map(|(d, g)| g * Complex64::from_polar(1.0, -2.0 * PI * f * (d + clock_s))).sum();
                    let x = a * h;
                    Complex32::new(x.re as f32, x.im as f32)
                })
            })
            .collect()
    }

    fn statics() -> Vec<(f64, Complex64)> {
        vec![
            (180e-9, Complex64::new(1.0, 0.3)),
            (260e-9, Complex64::new(-0.3, 0.2)),
            (410e-9, Complex64::new(0.1, 0.1)),
        ]
    }

    #[test]
    fn a_clock_delay_is_measured_and_removed_with_a_mover_elsewhere() {
        let k = 256;
        let ports = [Complex64::new(1.0, 0.0), Complex64::from_polar(0.7, 2.0)];
        let reference = cfr(&statics(), k, &[Complex64::new(1.0, 0.0); 2], 0.0);
        let estimator = ClockEstimator::new(&reference, k, SPACING_HZ);
        // Within the coarse grid's bin and far outside it (a cable's delay), either sign.
        for clock in [0.37e-9, -2.1e-9, 23.4e-9, -61.0e-9] {
            // A mover 20 dB below the static echo, 150 ns from its nearest path.
            let mut paths = statics();
            paths.push((560e-9, Complex64::from_polar(0.1, 1.1)));
            let mut snapshot = cfr(&paths, k, &ports, clock);
            let found = estimator.delay_s(&snapshot).unwrap();
            assert!((found - clock).abs() < 5e-12, "clock {clock:e} s: found {found:e} s");
            advance(&mut snapshot, k, SPACING_HZ, found);
            let undelayed = cfr(&paths, k, &ports, 0.0);
            let worst = snapshot.iter().zip(&undelayed).map(|(x, r)| (x - r).norm()).fold(0.0f32, f32::max);
            assert!(worst < 1e-3, "clock {clock:e} s: residual {worst}");
        }
        assert_eq!(estimator.delay_s(&vec![Complex32::new(0.0, 0.0); 2 * k]), None, "a snapshot of zeros");
    }

    #[test]
    fn the_phase_slope_a_mover_pulls_leaves_the_peak_in_place() {
        // The mean delay of the cross-spectrum (its lag-one phase) moves with a mover's energy;
        // the correlation peak does not.
        let k = 256;
        let one = [Complex64::new(1.0, 0.0)];
        let reference = cfr(&statics(), k, &one, 0.0);
        let mut paths = statics();
        paths.push((700e-9, Complex64::from_polar(0.2, 0.4)));
        let snapshot = cfr(&paths, k, &one, 0.0);
        let peak = ClockEstimator::new(&reference, k, SPACING_HZ).delay_s(&snapshot).unwrap();
        let cross: Vec<Complex64> = snapshot
            .iter()
            .zip(&reference)
            .map(|(h, r)| Complex64::new(h.re.into(), h.im.into()) * Complex64::new(r.re.into(), (-r.im).into()))
            .collect();
        let lag: Complex64 = cross.windows(2).map(|w| w[1] * w[0].conj()).sum();
        let slope = -lag.arg() / (2.0 * PI * SPACING_HZ);
        assert!(peak.abs() < 20e-12, "peak {peak:e} s");
        assert!(slope.abs() > 10.0 * peak.abs().max(1e-12), "the phase slope: {slope:e} s");
    }

    #[test]
    fn a_search_near_zero_skips_a_stronger_component_elsewhere() {
        // The reference is weak in the snapshot, 3 ns late; a component ten times stronger
        // stands 300 ns after it (what is left of a static echo beside a UAV's), 24 resolution
        // cells at the twin's 80 MHz.
        let k = 1280;
        let one = [Complex64::new(1.0, 0.0)];
        let reference = cfr(&[(100e-9, Complex64::new(1.0, 0.0))], k, &one, 0.0);
        let snapshot = cfr(&[(103e-9, Complex64::new(0.1, 0.0)), (400e-9, Complex64::new(0.0, 1.0))], k, &one, 0.0);
        let estimator = ClockEstimator::new(&reference, k, SPACING_HZ);
        let global = estimator.delay_s(&snapshot).unwrap();
        let near = estimator.delay_within_s(&snapshot, 50e-9).unwrap();
        assert!((global - 300e-9).abs() < 1e-9, "the global peak is the strong component's: {global:e} s");
        assert!((near - 3e-9).abs() < 0.05e-9, "near zero, the reference's: {near:e} s");
    }

    #[test]
    fn local_lines_follow_a_drift_to_the_ends_and_skip_unknowns() {
        let drift: Vec<Option<f64>> = (0..40).map(|t| Some(2.0 + 0.5 * t as f64)).collect();
        for window in [1, 5, 16, 101] {
            let lines = local_lines(&drift, window);
            assert!(lines.iter().enumerate().all(|(t, v)| (v - (2.0 + 0.5 * t as f64)).abs() < 1e-9), "{window}");
        }
        let mut gappy = drift.clone();
        gappy[10] = None;
        let lines = local_lines(&gappy, 5);
        assert!((lines[10] - 7.0).abs() < 1e-9, "an unknown value is read off its neighbours' line");
        assert_eq!(local_lines(&gappy, 1)[10], 0.0, "a window with nothing known is 0");
        let noisy: Vec<Option<f64>> = (0..200).map(|t| Some(if t % 2 == 0 { 1.0 } else { -1.0 })).collect();
        assert!(local_lines(&noisy, 51)[100].abs() < 0.05, "the mean of a window");
    }
}
