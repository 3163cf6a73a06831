//! The position bound over a window of snapshots of a flying UAV: a constant-velocity motion
//! model, with or without the bistatic Doppler.
//!
//! Over a window of K snapshots `interval_s` apart ([`Window`]), centred on the instant at which
//! the position is bounded, the UAV flies `p_k = p + v t_k`, `t_k = (k - (K - 1) / 2) interval_s`.
//! The unknowns are `theta = (p, w)` with `w = v T` (m), `T = (K - 1) / 2 * interval_s` the
//! window's half length, so that both halves of theta are in metres and one conditioning check
//! fits both: `d p_k / d theta = A_k = [I, s_k I]`, `s_k = t_k / T` in [-1, 1]. Receiver m's
//! snapshot k is `y_mk = mu_m(p_k) + w_mk` (the models of [`super::multipath`]), its noise
//! independent between snapshots. Two models ([`Motion`]):
//!
//! - `Track`: the amplitudes (per path or per receiver, as the [`EchoTerms`] say) are new at
//!   every snapshot, so the progression of the carrier phase is a nuisance: `J = sum_k A_k^T J_k
//!   A_k` with `J_k` the snapshot's ([`echo_fisher`]). The motion model alone ties the snapshots'
//!   positions together: the bound of a track over the window, without a prior.
//! - `Doppler`: the amplitudes hold over the window (coherent), so the carrier phase's
//!   progression, each path's bistatic Doppler `-(f_c / c) (u_in + u_out) . v` times `t_k`,
//!   informs too: about the velocity, and about the position through the directions `u`. The
//!   snapshots' columns and derivatives (the carrier frequency now in every path's phase rate)
//!   are stacked, their rows whitened by each snapshot's noise, and `J = 2 Re(D^H P D)` as in
//!   [`super::multipath`]. A path keeps its amplitude from snapshot to snapshot where it is found
//!   again (same kind and interactions, nearest interaction points); one seen in some snapshots
//!   only gets a column of its own in each.
//!
//! The bound on p is the position block of `J^-1` (the velocity a nuisance), inverted and checked
//! as in [`super::position_crb`]: where J (on the unknown axes, [`Axes`]; with the altitude known,
//! the vertical velocity is known too) is singular, the outcome is [`CrbOutcome::Unbounded`] with
//! the position part of its weakest direction. The check runs on J scaled to a unit diagonal
//! (its correlations): the coherent window's carrier phase pins the displacement thousands of
//! times better than the delays pin the position, and that difference of scale alone is not a
//! singularity. Left out, as in [`super::multipath`]: the change
//! of the paths' amplitudes and array factors along the window, and the acceleration (a window
//! of a few tens of milliseconds).

use nalgebra::{DMatrix, Matrix3, Matrix6, SymmetricEigen};
use num_complex::Complex64;

use super::multipath::{echo_fisher, kept_paths, path_terms, project_coefficients, range_std_m, EchoTerms};
use super::{invert, Axes, BoundError, Conditioning, CrbOutcome, Unbounded, MIN_RECIPROCAL_CONDITION};
use crate::math::Vec3;
use crate::paths::target::TargetState;
use crate::paths::{InteractionKind, Path, PathKind};
use crate::simulator::Simulator;

/// How the snapshots of a window are tied together (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Motion {
    /// Constant velocity; every snapshot's amplitudes unknown anew.
    Track,
    /// Constant velocity and amplitudes: the Doppler informs.
    Doppler,
}

impl skysense_dsp::Named for Motion {
    const WHAT: &'static str = "motion model";
    const ALL: &'static [Self] = &[Motion::Track, Motion::Doppler];

    fn name(self) -> &'static str {
        match self {
            Motion::Track => "track",
            Motion::Doppler => "doppler",
        }
    }
}

/// A window of snapshots centred on the bounded instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Window {
    /// Snapshots K (>= 2).
    pub snapshots: usize,
    /// Time between two snapshots (s, > 0).
    pub interval_s: f64,
}

impl Window {
    /// The window's half length T (s).
    pub fn half_s(&self) -> f64 {
        0.5 * (self.snapshots as f64 - 1.0) * self.interval_s
    }

    /// `s_k = t_k / T` of every snapshot, in [-1, 1].
    fn fractions(&self) -> Vec<f64> {
        let centre = 0.5 * (self.snapshots as f64 - 1.0);
        (0..self.snapshots).map(|k| (k as f64 - centre) / centre).collect()
    }

    fn check(&self) -> Result<(), BoundError> {
        if self.snapshots < 2 || !(self.interval_s.is_finite() && self.interval_s > 0.0) {
            return Err(BoundError::Window { snapshots: self.snapshots, interval_s: self.interval_s });
        }
        Ok(())
    }
}

/// The Fisher information of `(p, w = v T)` (1/m^2, 6x6, position first) that receiver `rx`
/// contributes over `window` for the UAV at `state` (its position at the window's centre and its
/// velocity) under `terms` and `motion`. Zero where every snapshot's echo is occluded.
pub fn window_fisher(
    sim: &Simulator,
    rx: usize,
    state: &TargetState,
    window: Window,
    terms: EchoTerms,
    motion: Motion,
) -> Result<Matrix6<f64>, BoundError> {
    window.check()?;
    if rx >= sim.receivers().len() {
        return Err(BoundError::NoSuchReceiver { index: rx, count: sim.receivers().len() });
    }
    let half = window.half_s();
    let fractions = window.fractions();
    let states: Vec<TargetState> = fractions
        .iter()
        .map(|s| TargetState { position: state.position + state.velocity * (s * half), velocity: state.velocity })
        .collect();
    match motion {
        Motion::Track => {
            let mut fisher = Matrix6::zeros();
            for (s, state) in fractions.iter().zip(&states) {
                let j = echo_fisher(sim, rx, state, 1, terms)?;
                fisher += lift(&j, *s);
            }
            Ok(fisher)
        }
        Motion::Doppler => coherent_fisher(sim, rx, &states, &fractions, terms),
    }
}

/// `A^T j A` with `A = [I, s I]` (3x6).
fn lift(j: &Matrix3<f64>, s: f64) -> Matrix6<f64> {
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(j);
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(j * s));
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&(j * s));
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&(j * (s * s)));
    out
}

/// A path's identity across a window's snapshots: its kind, its interactions' kinds and their
/// latest points (m).
struct PathKey {
    kind: PathKind,
    interactions: Vec<InteractionKind>,
    points: Vec<Vec3>,
}

impl PathKey {
    fn of(path: &Path) -> PathKey {
        PathKey {
            kind: path.kind,
            interactions: path.interactions.iter().map(|i| i.kind).collect(),
            points: path.interactions.iter().map(|i| i.point).collect(),
        }
    }

    /// The summed distance of `path`'s interaction points from the key's, where it has the
    /// key's kind and interactions.
    fn distance(&self, path: &Path) -> Option<f64> {
        let same = path.kind == self.kind
            && path.interactions.len() == self.interactions.len()
            && path.interactions.iter().zip(&self.interactions).all(|(i, k)| i.kind == *k);
        same.then(|| path.interactions.iter().zip(&self.points).map(|(i, p)| (i.point - *p).length()).sum())
    }
}

/// One kept path of one snapshot: the index of its amplitude, its whitened CFR column [K] and
/// that column's derivative by theta = (p, w) [K, 6].
type WindowColumn = (usize, Vec<Complex64>, DMatrix<Complex64>);

/// The `Doppler` model's Fisher information of receiver `rx` (see the module docs) over the
/// snapshots `states` at the window fractions `fractions`.
fn coherent_fisher(
    sim: &Simulator,
    rx: usize,
    states: &[TargetState],
    fractions: &[f64],
    terms: EchoTerms,
) -> Result<Matrix6<f64>, BoundError> {
    let radio = sim.radio();
    let traced: Vec<Vec<Path>> = states.iter().map(|s| sim.target_paths(rx, s)).collect();
    // Per snapshot: (column index, whitened column, whitened derivative by theta) of each kept
    // path (for Scene, of their sum).
    let mut keys: Vec<PathKey> = Vec::new();
    let mut blocks: Vec<Vec<WindowColumn>> = Vec::with_capacity(states.len());
    let mut entries = 0;
    for ((state, all), s) in states.iter().zip(&traced).zip(fractions) {
        let clean = sim.cfr_with_target_paths(rx, all);
        let variance = sim.scene().noise.variance(&clean.data, radio.subcarrier_spacing_hz, radio.num_subcarriers);
        if variance.is_nan() || variance <= 0.0 {
            return Err(BoundError::Noiseless);
        }
        entries = clean.data.len();
        let scale = variance.sqrt().recip();
        let kept = kept_paths(all, terms);
        let per_path = path_terms(sim, rx, state, &kept, radio.carrier_hz);
        let by_theta = |d: &DMatrix<Complex64>| {
            DMatrix::from_fn(d.nrows(), 6, |e, a| d[(e, a % 3)] * if a < 3 { scale } else { scale * s })
        };
        let mut block = Vec::with_capacity(per_path.len());
        if terms == EchoTerms::Scene {
            if let Some(first) = per_path.first() {
                let column =
                    (0..first.column.len()).map(|e| per_path.iter().map(|p| p.column[e]).sum::<Complex64>() * scale);
                let derivative =
                    per_path.iter().fold(DMatrix::zeros(first.column.len(), 3), |acc, p| acc + &p.derivative);
                block.push((0, column.collect(), by_theta(&derivative)));
            }
        } else {
            let mut taken = vec![false; keys.len()];
            for term in &per_path {
                let nearest = keys
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| !taken[*i])
                    .filter_map(|(i, key)| key.distance(term.path).map(|d| (i, d)))
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                let index = match nearest {
                    Some((i, _)) => {
                        keys[i] = PathKey::of(term.path);
                        taken[i] = true;
                        i
                    }
                    None => {
                        keys.push(PathKey::of(term.path));
                        taken.push(true);
                        keys.len() - 1
                    }
                };
                let column = term.column.iter().map(|c| c * scale).collect();
                block.push((index, column, by_theta(&term.derivative)));
            }
        }
        blocks.push(block);
    }
    let amplitudes = if terms == EchoTerms::Scene { 1 } else { keys.len() };
    let rows = entries * states.len();
    if blocks.iter().all(Vec::is_empty) {
        return Ok(Matrix6::zeros());
    }
    let mut nuisance = DMatrix::<Complex64>::zeros(rows, amplitudes);
    let mut derivative = DMatrix::<Complex64>::zeros(rows, 6);
    for (k, block) in blocks.iter().enumerate() {
        for (index, column, by_theta) in block {
            for e in 0..entries {
                nuisance[(k * entries + e, *index)] += column[e];
            }
            let mut rows = derivative.rows_mut(k * entries, entries);
            rows += by_theta;
        }
    }
    let projected = &derivative - &nuisance * project_coefficients(&nuisance, &derivative);
    let information = derivative.adjoint() * projected;
    Ok(Matrix6::from_fn(|i, j| 2.0 * information[(i, j)].re))
}

/// The position bound over the receivers `rxs` for the UAV at `state` (position at the window's
/// centre, velocity) from `window`'s snapshots under `terms` and `motion`: [`window_fisher`]
/// summed over the receivers, the velocity a nuisance; the GDOP is measured against the direct
/// echoes' range standard deviation over the window's snapshots.
pub fn window_crb(
    sim: &Simulator,
    rxs: &[usize],
    state: &TargetState,
    window: Window,
    terms: EchoTerms,
    motion: Motion,
    axes: Axes,
) -> Result<CrbOutcome, BoundError> {
    let mut fisher = Matrix6::zeros();
    let mut informative = Vec::new();
    for &rx in rxs {
        let part = window_fisher(sim, rx, state, window, terms, motion)?;
        if part.iter().any(|v| *v != 0.0) {
            informative.push(rx);
        }
        fisher += part;
    }
    if !fisher.iter().all(|v| v.is_finite()) {
        return Err(BoundError::NonFinite { what: "Fisher information (SNR too large)".into() });
    }
    let range_std = range_std_m(sim, &informative, state, window.snapshots)?;
    // The unknown axes: position and velocity alike (x, y, z or x, y).
    let unknown: &[usize] = match axes {
        Axes::Full3d => &[0, 1, 2, 3, 4, 5],
        Axes::KnownAltitude => &[0, 1, 3, 4],
    };
    let n = unknown.len();
    // Jacobi scaling: the carrier phase pins the displacement far better than the delays pin
    // the position, and that difference of scale alone must not read as singular; the check
    // is on the correlations, S = D^-1/2 J D^-1/2 with D = diag(J).
    let scale: Vec<f64> = unknown.iter().map(|&i| fisher[(i, i)].max(0.0).sqrt()).collect();
    let unbounded = |rcond: f64, weakest: [f64; 3]| {
        Ok(CrbOutcome::Unbounded(Unbounded {
            reciprocal_condition: rcond.min(MIN_RECIPROCAL_CONDITION),
            weakest_direction: weakest,
            informative_receivers: informative.len(),
        }))
    };
    if scale.iter().any(|d| !(*d > 0.0) || !d.is_finite()) {
        return unbounded(0.0, [0.0; 3]);
    }
    let scaled = DMatrix::from_fn(n, n, |i, j| fisher[(unknown[i], unknown[j])] / (scale[i] * scale[j]));
    let eigen = SymmetricEigen::new(scaled);
    let check = Conditioning::of(eigen.eigenvalues.as_slice());
    if check.singular {
        // The weakest direction back in metres: D^-1/2 v.
        let v = eigen.eigenvectors.column(check.weakest);
        let position = Vec3::new(v[0] / scale[0], v[1] / scale[1], if n == 6 { v[2] / scale[2] } else { 0.0 });
        let length = position.length();
        return unbounded(check.reciprocal, if length > 0.0 { (position / length).to_array() } else { [0.0; 3] });
    }
    let covariance = DMatrix::from_fn(n, n, |i, j| {
        (0..n).map(|l| eigen.eigenvectors[(i, l)] * eigen.eigenvectors[(j, l)] / eigen.eigenvalues[l]).sum::<f64>()
            / (scale[i] * scale[j])
    });
    // The position's Fisher information with the velocity a nuisance: the inverse of the
    // covariance's position block (its Schur complement).
    let position = n / 2;
    let block = covariance.view((0, 0), (position, position)).clone_owned();
    let Some(information) = block.try_inverse() else {
        return unbounded(0.0, [0.0; 3]);
    };
    let marginal = Matrix3::from_fn(|i, j| if i < position && j < position { information[(i, j)] } else { 0.0 });
    invert(marginal, axes, informative.len(), range_std)
}
