//! Direct position estimation with the simulator in the loop: the UAV's position is fitted to
//! the receivers' echo CFRs (clutter removed) by predicting, for a candidate position, every
//! UAV path the scene gives (direct echo and bounces, their delays, relative gains and carrier
//! phases) and matching the predicted CFR to the observed one, summed over receivers. No path
//! is associated with a measurement, and a bounce the data lack costs nothing but its fit.
//!
//! Model (scene-aware): `y_m = alpha_m g_m(p) + w` with `g_m(p)` the noiseless CFR of the UAV's
//! paths at receiver m ([`crate::Simulator::target_paths`]) and `alpha_m` one unknown complex
//! amplitude per receiver (the RCS, gains and phase offsets the scene does not know). With
//! `alpha_m` solved in closed form the fit maximizes `sum_m |g_m^H y_m|^2 / |g_m|^2`, the echo
//! energy the model explains.
//!
//! Stages ([`DirectLocalizer::locate`]):
//! 1. coarse: the delay spectrum of each receiver (zero-padded IFFT of its echo CFR, power summed
//!    over port pairs) is read at the bistatic delay of every cell of a grid over the flight
//!    region, normalized per receiver and summed: high along the ring the ranges leave;
//! 2. the best `candidates` cells are scored with the scene's model;
//! 3. the best of those, at least `separation_m` apart, are refined by Gauss-Newton on the
//!    model (variable projection over the amplitudes; the derivative of
//!    [`crate::bound::echo_model`]) and returned best first, each with the covariance
//!    `sigma^2 / 2 (Re J^H J)^-1` of its fit (sigma^2 from the residual).
//!
//! The interference of the bounces with the direct echo makes the fit periodic (fringes about
//! 1.6 m apart in height at the testbed): a coarse cell must land within half a fringe of the
//! truth, which is why several hypotheses are refined and kept. A fit held on a wrong fringe
//! finds the others along the ring through it ([`DirectLocalizer::along_rings`]): the model is
//! read densely along the curve that keeps the fit's bistatic ranges.

use std::collections::HashMap;
use std::sync::Arc;

use nalgebra::{Matrix2, Matrix3, Matrix3x2, Vector2, Vector3};
use num_complex::{Complex32, Complex64};
use rayon::prelude::*;
use rustfft::{Fft, FftPlanner};

use crate::bound::multipath::echo_columns;
use crate::bound::EchoTerms;
use crate::math::{Vec3, SPEED_OF_LIGHT};
use crate::ofdm::delay_power;
use crate::paths::target::{length_gradient, TargetState};
use crate::paths::Path;
use crate::simulator::Simulator;

/// Settings of the direct localizer.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DpeConfig {
    /// Coarse grid step over the flight region (m).
    pub grid_step_m: f64,
    /// Zero-padding factor of the delay spectrum (>= 1).
    pub padding: usize,
    /// Coarse cells scored with the scene's model.
    pub candidates: usize,
    /// Hypotheses refined and returned (at most).
    pub hypotheses: usize,
    /// Least distance between two hypotheses (m).
    pub separation_m: f64,
    /// Gauss-Newton iterations per hypothesis.
    pub iterations: usize,
}

impl Default for DpeConfig {
    fn default() -> Self {
        Self { grid_step_m: 0.5, padding: 8, candidates: 400, hypotheses: 20, separation_m: 0.5, iterations: 24 }
    }
}

/// One fitted position.
#[derive(Clone, Debug, PartialEq)]
pub struct Hypothesis {
    /// Position (m).
    pub position: Vec3,
    /// Share of the echo energy the model explains, `1 - |residual|^2 / |y|^2` summed over the
    /// receivers (dimensionless, at most 1).
    pub explained: f64,
    /// Covariance of the fit (m^2), `None` where its normal matrix is singular.
    pub covariance_m2: Option<Matrix3<f64>>,
    /// Per receiver (scene order), the echo gain `|alpha_m|` the fit needs: the data's echo
    /// against the scene's model of it, 1 where the echo is as strong as the model predicts
    /// (the UAV's RCS, the path gains); 0 where the receiver has no UAV path there.
    pub gains: Vec<f64>,
}

/// One receiver's echo phase turn between two frames `dt` apart, against the motion a track
/// believes ([`DirectLocalizer::phase_turns`]): the Doppler as a measurement of the velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhaseTurn {
    /// `arg((g(p)^H y_now) conj(g(p - v dt)^H y_before))` wrapped into (-pi, pi] (rad), with g the
    /// scene's echo CFR: 0 where the believed velocity v moves the echo's phase as the data do.
    pub phase_rad: f64,
    /// Its derivative with respect to v (rad per m/s).
    pub gradient: Vector3<f64>,
    /// Its variance from the noise (rad^2), the noise variance per entry estimated from each
    /// frame's residual.
    pub variance_rad2: f64,
}

/// Why no fix was made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DpeError {
    /// The number of CFRs differs from the receivers'.
    #[error("{given} echo CFRs for {receivers} receivers")]
    Receivers {
        /// CFRs given.
        given: usize,
        /// Receivers of the scene.
        receivers: usize,
    },
    /// A CFR of the wrong length.
    #[error("receiver {receiver}: {given} CFR entries, expected {expected}")]
    Length {
        /// Receiver index.
        receiver: usize,
        /// Entries given.
        given: usize,
        /// Port pairs x subcarriers.
        expected: usize,
    },
    /// A non-finite CFR entry.
    #[error("receiver {0}: a CFR entry is not finite")]
    NonFinite(usize),
    /// No echo energy at any receiver, or no candidate outside the buildings.
    #[error("no fix: {0}")]
    NoFix(&'static str),
}

/// The direct localizer of one scene (the scene model it believes).
pub struct DirectLocalizer<'a> {
    sim: &'a Simulator,
    config: DpeConfig,
    /// Cells of the coarse grid outside the buildings (m).
    cells: Vec<Vec3>,
    /// Per receiver, the fractional delay-spectrum bin of every cell.
    cell_bins: Vec<Vec<f32>>,
    fft: Arc<dyn Fft<f64>>,
    entries: usize,
    /// Per receiver, the scene's static CFR ([`DirectLocalizer::without_static`]).
    backgrounds: Vec<Vec<Complex32>>,
}

impl<'a> DirectLocalizer<'a> {
    /// A localizer over `sim`'s flight region, with `config`.
    pub fn new(sim: &'a Simulator, config: DpeConfig) -> Self {
        let cells = sim.flight_cells(config.grid_step_m);
        let radio = sim.radio();
        let k = radio.num_subcarriers;
        let bins_per_s = (k * config.padding.max(1)) as f64 * radio.subcarrier_spacing_hz;
        let tx = sim.transmitter().position;
        let cell_bins = sim
            .receivers()
            .iter()
            .map(|r| {
                cells
                    .iter()
                    .map(|&p| (bistatic_range(tx, p, r.position) / SPEED_OF_LIGHT * bins_per_s) as f32)
                    .collect()
            })
            .collect();
        let fft = FftPlanner::new().plan_fft_inverse(k * config.padding.max(1));
        let entries = sim.transmitter().array.len() * sim.receivers().first().map_or(0, |r| r.array.len()) * k;
        let backgrounds = (0..sim.receivers().len()).map(|rx| sim.cfr_with_target_paths(rx, &[]).data).collect();
        DirectLocalizer { sim, config, cells, cell_bins, fft, entries, backgrounds }
    }

    /// The echo CFR of receiver `rx` once the scene's static CFR (its model of the background)
    /// is removed from `cfr`.
    pub fn without_static(&self, rx: usize, cfr: &[Complex32]) -> Vec<Complex64> {
        cfr.iter()
            .zip(&self.backgrounds[rx])
            .map(|(h, b)| Complex64::new((h.re - b.re).into(), (h.im - b.im).into()))
            .collect()
    }

    /// The scene's static CFR of receiver `rx` (port pairs x subcarriers): its model of the
    /// background, the echo of everything that stands still.
    pub fn background(&self, rx: usize) -> &[Complex32] {
        &self.backgrounds[rx]
    }

    /// The simulator of the scene the localizer believes.
    pub fn simulator(&self) -> &'a Simulator {
        self.sim
    }

    /// CFR entries of receiver `rx` (port pairs x subcarriers).
    pub fn entries(&self, rx: usize) -> usize {
        self.sim.transmitter().array.len() * self.sim.receivers()[rx].array.len() * self.sim.radio().num_subcarriers
    }

    /// The total energy of the echo CFRs `echoes` once checked (one per receiver, each port
    /// pairs x subcarriers, finite, not all zero).
    pub fn check(&self, echoes: &[Vec<Complex64>]) -> Result<f64, DpeError> {
        let m = self.sim.receivers().len();
        if echoes.len() != m {
            return Err(DpeError::Receivers { given: echoes.len(), receivers: m });
        }
        for (rx, y) in echoes.iter().enumerate() {
            let expected = self.entries(rx);
            if y.len() != expected {
                return Err(DpeError::Length { receiver: rx, given: y.len(), expected });
            }
            if y.iter().any(|v| !(v.re.is_finite() && v.im.is_finite())) {
                return Err(DpeError::NonFinite(rx));
            }
        }
        let energy: f64 = echoes.iter().flatten().map(|v| v.norm_sqr()).sum();
        if energy <= 0.0 {
            return Err(DpeError::NoFix("no echo energy"));
        }
        Ok(energy)
    }

    /// Fits the UAV's position to the receivers' echo CFRs `echoes` (one per receiver, in scene
    /// order, each port pairs x subcarriers, clutter removed): the hypotheses best first.
    pub fn locate(&self, echoes: &[Vec<Complex64>]) -> Result<Vec<Hypothesis>, DpeError> {
        let energy = self.check(echoes)?;
        // 1. Coarse: the normalized delay spectra at every cell's delays.
        let spectra: Vec<Vec<f64>> = echoes.iter().map(|y| self.delay_spectrum(y)).collect();
        let mut scores: Vec<(f32, usize)> = (0..self.cells.len())
            .map(|c| {
                let s: f64 = spectra.iter().zip(&self.cell_bins).map(|(spectrum, bins)| read(spectrum, bins[c])).sum();
                (s as f32, c)
            })
            .collect();
        if scores.is_empty() {
            return Err(DpeError::NoFix("every grid cell lies inside a building"));
        }
        let keep = self.config.candidates.clamp(1, scores.len());
        scores.select_nth_unstable_by(keep - 1, |a, b| b.0.total_cmp(&a.0));
        // 2. The scene's model at the best cells.
        let mut scored: Vec<(f64, Vec3)> = scores[..keep]
            .par_iter()
            .map(|&(_, c)| (self.explained_at(echoes, energy, self.cells[c]), self.cells[c]))
            .collect();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        // 3. Refine the best distinct ones.
        let mut starts: Vec<Vec3> = Vec::new();
        for (_, start) in scored {
            if starts.len() >= self.config.hypotheses {
                break;
            }
            if starts.iter().all(|s| (*s - start).length() >= self.config.separation_m) {
                starts.push(start);
            }
        }
        let mut refined: Vec<Hypothesis> =
            starts.par_iter().map(|&start| self.refine(echoes, start, energy, self.config.iterations)).collect();
        refined.sort_by(|a, b| b.explained.total_cmp(&a.explained));
        let mut hypotheses: Vec<Hypothesis> = Vec::new();
        for h in refined {
            if hypotheses.iter().all(|k| (k.position - h.position).length() >= self.config.separation_m) {
                hypotheses.push(h);
            }
        }
        Ok(hypotheses)
    }

    /// Power of the zero-padded IFFT of `y`, summed over port pairs, normalized to a peak of 1.
    fn delay_spectrum(&self, y: &[Complex64]) -> Vec<f64> {
        let mut power = delay_power(self.fft.as_ref(), self.sim.radio().num_subcarriers, y);
        let peak = power.iter().copied().fold(0.0, f64::max);
        if peak > 0.0 {
            power.iter_mut().for_each(|p| *p /= peak);
        }
        power
    }

    /// `sum_m |g_m^H y_m|^2 / |g_m|^2` at `p` over the echoes' total `energy`.
    fn explained_at(&self, echoes: &[Vec<Complex64>], energy: f64, p: Vec3) -> f64 {
        let state = TargetState { position: p, velocity: Vec3::ZERO };
        let paths = self.sim.target_paths_of_all(&state);
        let mut explained = 0.0;
        for (rx, (paths, y)) in paths.iter().zip(echoes).enumerate() {
            let g = self.sim.cfr_of_paths(rx, paths);
            let (mut dot, mut norm) = (Complex64::new(0.0, 0.0), 0.0);
            for (gi, yi) in g.data.iter().zip(y) {
                let gi = Complex64::new(gi.re.into(), gi.im.into());
                dot += gi.conj() * yi;
                norm += gi.norm_sqr();
            }
            if norm > 0.0 {
                explained += dot.norm_sqr() / norm;
            }
        }
        explained / energy
    }

    /// Per receiver that sees the UAV at both frames, the echo's [`PhaseTurn`] between `before`
    /// and `now` (echo CFRs as for [`DirectLocalizer::locate`], `dt_s` apart) for a UAV at
    /// `position` (m, at `now`) moving with `velocity` (m/s). The amplitude of each receiver's
    /// echo is taken as the same at both frames (coherent over `dt_s`), so the turn measures
    /// how its paths' lengths changed: the velocity along the bistatic range's gradient, which
    /// one frame's position fit does not see. Unambiguous while the velocity's error moves the
    /// range by less than half a wavelength in `dt_s`.
    pub fn phase_turns(
        &self,
        before: &[Vec<Complex64>],
        now: &[Vec<Complex64>],
        position: Vec3,
        velocity: Vec3,
        dt_s: f64,
    ) -> Vec<PhaseTurn> {
        let at = |p: Vec3| {
            let state = TargetState { position: p, velocity: Vec3::ZERO };
            let paths = self.sim.target_paths_of_all(&state);
            (state, paths)
        };
        let (now_state, now_paths) = at(position);
        let (then_state, then_paths) = at(position - velocity * dt_s);
        let mut turns = Vec::new();
        for rx in 0..self.sim.receivers().len() {
            let columns =
                |state: &TargetState, paths: &[Path]| echo_columns(self.sim, rx, state, paths, EchoTerms::Scene);
            let (Some((g, _)), Some((g_then, derivative))) =
                (columns(&now_state, &now_paths[rx]), columns(&then_state, &then_paths[rx]))
            else {
                continue;
            };
            let (Some(a), Some(b)) = (projection(g.as_slice(), &now[rx]), projection(g_then.as_slice(), &before[rx]))
            else {
                continue;
            };
            // g(p - v' dt) = g(p - v dt) - dt D (v' - v) to first order, so the turn's phase
            // moves by dt Im(D^H y_before / b) per m/s of v'.
            let column = |axis: usize| &derivative.as_slice()[axis * g_then.len()..(axis + 1) * g_then.len()];
            let gradient = Vector3::from_fn(|axis, _| {
                let c: Complex64 = column(axis).iter().zip(&before[rx]).map(|(d, y)| d.conj() * y).sum();
                dt_s * (c / b.dot).im
            });
            turns.push(PhaseTurn {
                phase_rad: (a.dot * b.dot.conj()).arg(),
                gradient,
                variance_rad2: a.phase_variance() + b.phase_variance(),
            });
        }
        turns
    }

    /// Fits started along the rings through `starts` (m): the curve through each on which every
    /// receiver's bistatic range stays as at it, which the nearly collinear stations leave open
    /// and which runs mostly in height. The scene's model is read every `step_m` out to
    /// `span_m` either side (inside the flight region and outside the buildings; [`ring`]), and
    /// the `maxima` best of each ring's local maxima are refined as the global fit's
    /// hypotheses are: all rings' fits, best first. A fit held on a wrong fringe or place along
    /// the ring (a track that stays there) finds the others here, which the global fit's grid,
    /// scored at its cells' centres, seldom offers. Rings through starts on one ring share
    /// their readings: a point within half a step of one already read is not read again, and
    /// a maximum found twice is refined once ([`RingReadings`]).
    pub fn along_rings(
        &self,
        echoes: &[Vec<Complex64>],
        starts: &[Vec3],
        span_m: f64,
        step_m: f64,
        maxima: usize,
    ) -> Vec<Hypothesis> {
        let energy: f64 = echoes.iter().flatten().map(|v| v.norm_sqr()).sum();
        let tx = self.sim.transmitter().position;
        let stations: Vec<Vec3> = self.sim.receivers().iter().map(|r| r.position).collect();
        let rings: Vec<Vec<Vec3>> = starts.iter().map(|&s| ring(tx, &stations, s, span_m, step_m)).collect();
        let readings = RingReadings::new(&rings, 0.5 * step_m);
        let inside =
            |p: Vec3| self.sim.flight_region().contains(p) && self.sim.scene().world.solid_containing(p).is_none();
        let explained: Vec<f64> = readings
            .points
            .par_iter()
            .map(|&p| if inside(p) { self.explained_at(echoes, energy, p) } else { f64::NEG_INFINITY })
            .collect();
        let mut peaks: Vec<usize> = Vec::new();
        for ring in &readings.rings {
            let at = |i: Option<usize>| i.and_then(|i| ring.get(i)).map_or(f64::NEG_INFINITY, |&u| explained[u]);
            let mut found: Vec<usize> = (0..ring.len())
                .filter(|&i| {
                    let here = at(Some(i));
                    here.is_finite() && here >= at(i.checked_sub(1)) && here >= at(Some(i + 1))
                })
                .map(|i| ring[i])
                .collect();
            found.sort_by(|a, b| explained[*b].total_cmp(&explained[*a]));
            found.truncate(maxima);
            peaks.extend(found);
        }
        peaks.sort_unstable();
        peaks.dedup();
        let mut refined: Vec<Hypothesis> = peaks
            .par_iter()
            .map(|&u| self.refine(echoes, readings.points[u], energy, self.config.iterations))
            .collect();
        refined.sort_by(|a, b| b.explained.total_cmp(&a.explained));
        refined
    }

    /// [`DirectLocalizer::locate`]'s refinement alone, from `start` (m), with at most
    /// `iterations` Gauss-Newton steps (a tracker's local fit around its prediction).
    pub fn refine_from(&self, echoes: &[Vec<Complex64>], start: Vec3, iterations: usize) -> Hypothesis {
        let energy: f64 = echoes.iter().flatten().map(|v| v.norm_sqr()).sum();
        self.refine(echoes, start, energy, iterations)
    }

    /// Gauss-Newton from `start` on `sum_m |y_m - alpha_m g_m(p)|^2`, steps at most
    /// [`MAX_STEP_M`], halved until the fit improves.
    fn refine(&self, echoes: &[Vec<Complex64>], start: Vec3, energy: f64, iterations: usize) -> Hypothesis {
        let mut p = start;
        let mut fit = self.fit_at(echoes, energy, p);
        for _ in 0..iterations {
            let Some(step) = fit.normal.and_then(|(h, b)| h.try_inverse().map(|inv| inv * b)) else { break };
            let mut step = Vec3::new(step.x, step.y, step.z);
            if step.length() > MAX_STEP_M {
                step = step.normalize() * MAX_STEP_M;
            }
            let mut improved = false;
            for _ in 0..4 {
                let candidate = p + step;
                if self.sim.scene().world.solid_containing(candidate).is_none() {
                    let next = self.fit_at(echoes, energy, candidate);
                    if next.explained > fit.explained {
                        (p, fit, improved) = (candidate, next, true);
                        break;
                    }
                }
                step *= 0.5;
            }
            if !improved || step.length() < 1e-4 {
                break;
            }
        }
        let residual_variance = (1.0 - fit.explained).max(0.0) * energy / (self.entries * echoes.len()).max(1) as f64;
        let covariance_m2 = fit.normal.and_then(|(h, _)| h.try_inverse()).map(|inv| inv * (residual_variance / 2.0));
        Hypothesis { position: p, explained: fit.explained, covariance_m2, gains: fit.gains }
    }

    /// The scene's model fitted at `p`: the explained share of the echoes' `energy` and the
    /// normal equations `Re(J^H J)`, `Re(J^H r)` of the fit, J the variable-projection Jacobian
    /// `alpha (I - g g^H / |g|^2) D` and r the residual, summed over receivers (`None` where no
    /// receiver sees a UAV path).
    fn fit_at(&self, echoes: &[Vec<Complex64>], energy: f64, p: Vec3) -> Fit {
        let state = TargetState { position: p, velocity: Vec3::ZERO };
        let (mut h, mut b, mut explained) = (Matrix3::zeros(), Vector3::zeros(), 0.0);
        let mut gains = vec![0.0; echoes.len()];
        for (rx, (paths, y)) in self.sim.target_paths_of_all(&state).iter().zip(echoes).enumerate() {
            let Some((g, derivative)) = echo_columns(self.sim, rx, &state, paths, EchoTerms::Scene) else { continue };
            // One model column g: the projection's coefficients are (g^H D) / |g|^2, and the
            // normal equations are sums over the entries, taken in one pass without temporaries.
            let g = g.as_slice();
            let (dot, norm) = matched(g, y);
            if norm <= 0.0 {
                continue;
            }
            explained += dot.norm_sqr() / norm;
            let alpha = dot / norm;
            gains[rx] = alpha.norm();
            // The derivative D (entries x 3) is stored column by column.
            let d: [&[Complex64]; 3] = std::array::from_fn(|a| &derivative.as_slice()[a * g.len()..(a + 1) * g.len()]);
            let coefficient: [Complex64; 3] =
                std::array::from_fn(|a| g.iter().zip(d[a]).map(|(g, d)| g.conj() * d).sum::<Complex64>() / norm);
            for (e, (g, y)) in g.iter().zip(y).enumerate() {
                let jacobian: [Complex64; 3] = std::array::from_fn(|a| alpha * (d[a][e] - g * coefficient[a]));
                let residual = y - alpha * g;
                for i in 0..3 {
                    let conj = jacobian[i].conj();
                    b[i] += (conj * residual).re;
                    for j in 0..3 {
                        h[(i, j)] += (conj * jacobian[j]).re;
                    }
                }
            }
        }
        Fit { explained: explained / energy, normal: (h != Matrix3::zeros()).then_some((h, b)), gains }
    }
}

/// The scene's model fitted at one position ([`DirectLocalizer::fit_at`]).
struct Fit {
    /// Share of the echo energy explained.
    explained: f64,
    /// `Re(J^H J)` and `Re(J^H r)`.
    normal: Option<(Matrix3<f64>, Vector3<f64>)>,
    /// Per receiver, `|alpha_m|`.
    gains: Vec<f64>,
}

/// A CFR's projection on a model column ([`projection`]).
struct Projection {
    /// `g^H y`.
    dot: Complex64,
    /// `|g|^2`.
    norm: f64,
    /// The residual's variance per entry, `(|y|^2 - |g^H y|^2 / |g|^2) / entries`.
    noise: f64,
}

impl Projection {
    /// The variance of `arg(g^H y)` (rad^2): the noise `g^H w` has variance `noise |g|^2`, half
    /// of it across the phasor `g^H y`.
    fn phase_variance(&self) -> f64 {
        self.noise * self.norm / (2.0 * self.dot.norm_sqr())
    }
}

/// `g^H y` and `|g|^2` of the model column `g` and the CFR `y` (entries alike).
fn matched(g: &[Complex64], y: &[Complex64]) -> (Complex64, f64) {
    let norm: f64 = g.iter().map(Complex64::norm_sqr).sum();
    (g.iter().zip(y).map(|(g, y)| g.conj() * y).sum(), norm)
}

/// `y` projected on the model column `g` (entries alike), `None` where either is zero.
fn projection(g: &[Complex64], y: &[Complex64]) -> Option<Projection> {
    let (dot, norm) = matched(g, y);
    if norm <= 0.0 || dot.norm_sqr() <= 0.0 {
        return None;
    }
    let energy: f64 = y.iter().map(Complex64::norm_sqr).sum();
    Some(Projection { dot, norm, noise: (energy - dot.norm_sqr() / norm).max(0.0) / y.len() as f64 })
}

/// Points every `step_m` out to `span_m` either side of `start` (m) along the ring through it,
/// ordered along the ring: the curve on which the bistatic ranges from the transmitter at `tx`
/// to each receiver at `stations` change least. It leaves `start` along the direction that
/// changes them least (the smallest eigenvector of `G^T G`, G the ranges' gradients), and each
/// point is pulled back onto the ranges at `start` by Gauss-Newton across that direction.
fn ring(tx: Vec3, stations: &[Vec3], start: Vec3, span_m: f64, step_m: f64) -> Vec<Vec3> {
    // Each receiver's bistatic range (m) and its gradient at p.
    let ranges = |p: Vec3| -> Vec<(f64, Vector3<f64>)> {
        stations
            .iter()
            .map(|&r| {
                let g = length_gradient(tx, p, r);
                (bistatic_range(tx, p, r), Vector3::new(g.x, g.y, g.z))
            })
            .collect()
    };
    let at_start = ranges(start);
    let normal: Matrix3<f64> = at_start.iter().map(|(_, g)| g * g.transpose()).sum();
    let eigen = normal.symmetric_eigen();
    let order = {
        let mut order = [0, 1, 2];
        order.sort_by(|a, b| eigen.eigenvalues[*a].total_cmp(&eigen.eigenvalues[*b]));
        order
    };
    let along = eigen.eigenvectors.column(order[0]).into_owned();
    let across = Matrix3x2::from_columns(&[eigen.eigenvectors.column(order[1]), eigen.eigenvectors.column(order[2])]);
    let steps = if step_m > 0.0 { (span_m / step_m).floor().max(0.0) as i64 } else { 0 };
    (-steps..=steps)
        .map(|i| {
            let offset = along * (i as f64 * step_m);
            let mut p = start + Vec3::new(offset.x, offset.y, offset.z);
            for _ in 0..RING_PULLS {
                let now = ranges(p);
                let (mut h, mut b) = (Matrix2::zeros(), Vector2::zeros());
                for ((r, g), (r0, _)) in now.iter().zip(&at_start) {
                    let row = across.transpose() * g;
                    h += row * row.transpose();
                    b += row * (r0 - r);
                }
                let Some(c) = h.try_inverse().map(|inv| inv * b) else { break };
                let step = across * c;
                p += Vec3::new(step.x, step.y, step.z);
            }
            p
        })
        .collect()
}

/// The points of several [`ring`]s read once each: `points` the distinct places (m), and per
/// ring the index into `points` of each of its own. A point within `tolerance_m` of one already
/// kept shares that reading (a ring's own points lie a step, twice the tolerance, apart, so the
/// sharing is between rings). Kept points are binned in cubes of side `tolerance_m`: only the
/// 27 cubes about a point can hold one that near.
struct RingReadings {
    points: Vec<Vec3>,
    rings: Vec<Vec<usize>>,
}

impl RingReadings {
    fn new(rings: &[Vec<Vec3>], tolerance_m: f64) -> Self {
        let cube = |p: Vec3| {
            let c = (p / tolerance_m).floor();
            [c.x as i64, c.y as i64, c.z as i64]
        };
        let mut points: Vec<Vec3> = Vec::new();
        let mut kept: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
        let mut read = |p: Vec3| -> usize {
            let [x, y, z] = cube(p);
            let around =
                (-1..=1).flat_map(|dx| (-1..=1).flat_map(move |dy| (-1..=1).map(move |dz| [x + dx, y + dy, z + dz])));
            let near = around
                .filter_map(|c| kept.get(&c))
                .flatten()
                .copied()
                .find(|&u| (points[u] - p).length() <= tolerance_m);
            near.unwrap_or_else(|| {
                points.push(p);
                kept.entry([x, y, z]).or_default().push(points.len() - 1);
                points.len() - 1
            })
        };
        let rings = rings.iter().map(|ring| ring.iter().map(|&p| read(p)).collect()).collect();
        RingReadings { points, rings }
    }
}

/// The length (m) of the path from `tx` by way of `p` to the receiver at `rx`.
fn bistatic_range(tx: Vec3, p: Vec3, rx: Vec3) -> f64 {
    (p - tx).length() + (p - rx).length()
}

/// Gauss-Newton steps that pull a point of [`ring`] back onto the ranges.
const RING_PULLS: usize = 3;

/// The longest Gauss-Newton step (m): a fraction of the interference fringes' spacing, so that a
/// step does not jump to the next fringe.
const MAX_STEP_M: f64 = 0.1;

/// `spectrum` read at the fractional bin `bin` by linear interpolation (0 past its end).
fn read(spectrum: &[f64], bin: f32) -> f64 {
    let i = bin.floor() as usize;
    let t = f64::from(bin - bin.floor());
    match (spectrum.get(i), spectrum.get(i + 1)) {
        (Some(a), Some(b)) => a * (1.0 - t) + b * t,
        (Some(a), None) => *a,
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ring_of_collinear_stations_is_a_circle_about_their_line() {
        // Transmitter and receivers on the x axis: every bistatic range depends on x and the
        // distance from the axis only, so the ring through a point is the circle about the axis
        // through it, and its points lie a step of arc apart.
        let tx = Vec3::new(0.0, 0.0, 0.0);
        let stations = [Vec3::new(40.0, 0.0, 0.0), Vec3::new(90.0, 0.0, 0.0), Vec3::new(-30.0, 0.0, 0.0)];
        let start = Vec3::new(20.0, 50.0, 20.0);
        let radius = (start.y * start.y + start.z * start.z).sqrt();
        let points = ring(tx, &stations, start, 5.0, 0.25);
        assert_eq!(points.len(), 41);
        assert!((points[20] - start).length() < 1e-9);
        for p in &points {
            assert!((p.x - start.x).abs() < 1e-6, "{p}");
            assert!(((p.y * p.y + p.z * p.z).sqrt() - radius).abs() < 1e-6, "{p}");
        }
        for pair in points.windows(2) {
            assert!(((pair[1] - pair[0]).length() - 0.25).abs() < 0.01, "{pair:?}");
        }
        // Out to the span either side, to within the chord's shortfall.
        assert!(((points[40] - points[0]).length() - 10.0).abs() < 0.1);
    }

    #[test]
    fn rings_through_one_ring_share_their_readings_and_others_do_not() {
        // Collinear stations again: the ring through `b`, a point of the ring through `a`, is
        // the same circle, shifted by a whole number of steps, so all but the steps past the
        // first ring's end are shared; the ring through a point 3 m away shares none.
        let tx = Vec3::new(0.0, 0.0, 0.0);
        let stations = [Vec3::new(40.0, 0.0, 0.0), Vec3::new(90.0, 0.0, 0.0), Vec3::new(-30.0, 0.0, 0.0)];
        let a = Vec3::new(20.0, 50.0, 20.0);
        let through_a = ring(tx, &stations, a, 5.0, 0.25);
        let b = through_a[28];
        let c = a + Vec3::new(3.0, 0.0, 0.0);
        let rings: Vec<Vec<Vec3>> = [a, b, c].iter().map(|&s| ring(tx, &stations, s, 5.0, 0.25)).collect();
        let readings = RingReadings::new(&rings, 0.125);
        assert_eq!(readings.rings.iter().map(Vec::len).collect::<Vec<_>>(), vec![41, 41, 41]);
        // 8 steps of b's ring run past a's end; c's 41 points are its own.
        assert_eq!(readings.points.len(), 41 + 8 + 41);
        for (ring, indices) in rings.iter().zip(&readings.rings) {
            for (p, &u) in ring.iter().zip(indices) {
                assert!((readings.points[u] - *p).length() <= 0.125, "{p} read at {}", readings.points[u]);
            }
        }
        assert_eq!(readings.rings[1][20], readings.rings[0][28], "b itself is a's 28th reading");
    }
}
