//! Moving clutter cancelled from echo CFRs: a car or a walker echoes tens to a thousand times
//! the power of a small UAV, and what the slow-time clutter filter leaves of it (it moves) would
//! take the UAV's fits. Such an echo is told from the UAV's by its strength alone: at its delay
//! it is stronger than the scene's model lets the UAV's echo be anywhere in the flight region.
//!
//! The bound: per receiver and delay bin, the largest delay-spectrum amplitude of the scene's
//! model of the UAV's echo ([`crate::Simulator::target_paths_of_all`], the UAV's RCS included)
//! over a grid of positions in the flight region (outside the buildings), every path and its
//! mainlobe counted. A frame's echo is cancelled component by component, per receiver: its
//! strongest delay component (the zero-padded IFFT's power summed over port pairs), if its
//! amplitude exceeds `gain_limit` times the bound at its delay and stands `floor` above the
//! spectrum's median, is refined in delay (parabolic steps on the exact periodogram), fitted
//! per port pair (least squares, one complex amplitude) and removed; then the next, up to
//! `components`. The simulator's movers echo along one path per leg (no bounces), so one
//! component takes each.
//!
//! [`MoverCanceller::movers`] returns what it removed, so that a caller can remove it before
//! its own slow-time filter too (the filter is linear: filtering the estimate and subtracting it
//! takes the mover out of the neighbouring frames' means as well).

use num_complex::Complex64;
use rayon::prelude::*;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

use crate::math::Vec3;
use crate::ofdm::{delay_power, subcarrier_frequencies};
use crate::paths::target::TargetState;
use crate::simulator::Simulator;

/// Settings of the mover cancellation.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CancelConfig {
    /// How much stronger than the scene's strongest UAV echo at its delay a component must be
    /// to be cancelled (amplitude ratio; 0, the default: nothing is cancelled). Like the
    /// tracker's `gain_limit`, it takes CFRs on the scene's scale.
    pub gain_limit: f64,
    /// Components cancelled per receiver and frame at most.
    pub components: usize,
    /// Step of the grid of UAV positions whose model echoes make the bound (m).
    pub grid_step_m: f64,
    /// Least power of a cancelled component over its delay spectrum's median (a noise peak at a
    /// delay no UAV reaches is left alone).
    pub floor: f64,
}

impl Default for CancelConfig {
    fn default() -> Self {
        Self { gain_limit: 0.0, components: 8, grid_step_m: 2.0, floor: 30.0 }
    }
}

impl CancelConfig {
    /// Whether anything is cancelled.
    pub fn enabled(&self) -> bool {
        self.gain_limit > 0.0 && self.components > 0
    }
}

/// Zero-padding factor of the delay spectra.
const PADDING: usize = 4;

/// Parabolic refinements of a component's delay, each on a step a quarter of the last.
const REFINEMENTS: usize = 5;

/// The mover cancellation of one scene (the scene model it believes).
pub struct MoverCanceller {
    config: CancelConfig,
    /// Baseband subcarrier offsets (Hz).
    frequencies: Vec<f64>,
    /// Subcarrier spacing (Hz).
    spacing_hz: f64,
    fft: Arc<dyn Fft<f64>>,
    /// Per receiver and padded delay bin, the bound's power (summed over port pairs).
    bounds: Vec<Vec<f64>>,
}

impl MoverCanceller {
    /// The cancellation for `sim`'s scene with `config`; the bound is computed here (a grid of
    /// `grid_step_m` over the flight region, in parallel).
    pub fn new(sim: &Simulator, config: CancelConfig) -> Self {
        let radio = sim.radio();
        let k = radio.num_subcarriers;
        let fft = FftPlanner::new().plan_fft_inverse(k * PADDING);
        let positions = sim.flight_cells(config.grid_step_m.max(0.1));
        let receivers = sim.receivers().len();
        let empty = || vec![vec![0.0_f64; k * PADDING]; receivers];
        let bounds = positions
            .par_iter()
            .fold(empty, |mut bounds, &p| {
                let state = TargetState { position: p, velocity: Vec3::ZERO };
                for (rx, paths) in sim.target_paths_of_all(&state).iter().enumerate() {
                    if paths.is_empty() {
                        continue;
                    }
                    let g: Vec<Complex64> = sim
                        .cfr_of_paths(rx, paths)
                        .data
                        .iter()
                        .map(|v| Complex64::new(v.re.into(), v.im.into()))
                        .collect();
                    let power = delay_power(fft.as_ref(), k, &g);
                    bounds[rx].iter_mut().zip(&power).for_each(|(b, p): (&mut f64, &f64)| *b = b.max(*p));
                }
                bounds
            })
            .reduce(empty, |mut a, b| {
                for (a, b) in a.iter_mut().zip(&b) {
                    a.iter_mut().zip(b).for_each(|(a, b): (&mut f64, &f64)| *a = a.max(*b));
                }
                a
            });
        let frequencies = subcarrier_frequencies(radio.subcarrier_spacing_hz, k);
        MoverCanceller { config, frequencies, spacing_hz: radio.subcarrier_spacing_hz, fft, bounds }
    }

    /// The movers' echo CFRs estimated in `echoes` (one per receiver, scene order, each port
    /// pairs x subcarriers, clutter removed): per receiver, the sum of the components
    /// cancelled (zeros where none), to be subtracted from `echoes`.
    pub fn movers(&self, echoes: &[Vec<Complex64>]) -> Vec<Vec<Complex64>> {
        echoes.iter().enumerate().map(|(rx, y)| self.movers_at(rx, y)).collect()
    }

    /// [`MoverCanceller::movers`] of receiver `rx`'s echo `y`.
    fn movers_at(&self, rx: usize, y: &[Complex64]) -> Vec<Complex64> {
        let k = self.frequencies.len();
        let mut removed = vec![Complex64::new(0.0, 0.0); y.len()];
        let Some(bound) = self.bounds.get(rx).filter(|_| k > 0 && y.len().is_multiple_of(k)) else { return removed };
        let mut rest = y.to_vec();
        let limit = self.config.gain_limit * self.config.gain_limit;
        for _ in 0..self.config.components {
            let power = delay_power(self.fft.as_ref(), k, &rest);
            let Some((bin, &peak)) = power.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else { break };
            let mut sorted = power.clone();
            let middle = sorted.len() / 2;
            let median = *sorted.select_nth_unstable_by(middle, f64::total_cmp).1;
            if peak <= limit * bound[bin] || peak <= self.config.floor * median {
                break;
            }
            let delay = self.refined_delay(&rest, bin as f64 / (power.len() as f64 * self.spacing_hz));
            let column = self.column(delay);
            for (pair, out) in rest.chunks_mut(k).zip(removed.chunks_mut(k)) {
                let amplitude = matched(&column, pair) / k as f64;
                for ((y, out), c) in pair.iter_mut().zip(out.iter_mut()).zip(&column) {
                    *y -= amplitude * c;
                    *out += amplitude * c;
                }
            }
        }
        removed
    }

    /// The delay (s) near `start` that maximizes the periodogram of `y`, by parabolic steps.
    fn refined_delay(&self, y: &[Complex64], start: f64) -> f64 {
        let mut step = 1.0 / (PADDING as f64 * self.frequencies.len() as f64 * self.spacing_hz);
        let mut delay = start;
        for _ in 0..REFINEMENTS {
            let [before, here, after] = [delay - step, delay, delay + step].map(|d| self.periodogram(y, d));
            let curvature = before - 2.0 * here + after;
            if curvature < 0.0 {
                delay += (0.5 * step * (before - after) / curvature).clamp(-step, step);
            }
            step *= 0.25;
        }
        delay
    }

    /// `sum over port pairs |c^H y|^2` of `y`, c the [`MoverCanceller::column`] of `delay`.
    fn periodogram(&self, y: &[Complex64], delay: f64) -> f64 {
        let column = self.column(delay);
        y.chunks(column.len()).map(|pair| matched(&column, pair).norm_sqr()).sum()
    }

    /// One path's CFR over the subcarriers at `delay` (s), unit amplitude: `exp(-j 2 pi f_k delay)`.
    fn column(&self, delay: f64) -> Vec<Complex64> {
        self.frequencies.iter().map(|f| Complex64::cis(-std::f64::consts::TAU * f * delay)).collect()
    }
}

/// `c^H y` of two CFRs of equal length.
fn matched(c: &[Complex64], y: &[Complex64]) -> Complex64 {
    c.iter().zip(y).map(|(c, y)| c.conj() * y).sum()
}
