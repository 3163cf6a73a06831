//! The position bound from the UAV's whole echo: the direct path and its bounces, as the
//! simulator models them, instead of the direct delay alone.
//!
//! Receiver m observes `y_m = mu_m(p) + w` over its port pairs and subcarriers, white complex
//! noise of variance sigma^2 per entry ([`crate::Simulator::add_noise`]'s). With `c_i` the CFR of
//! the UAV's path i alone (its gain, carrier phase, array factors and delay ramp
//! `exp(-j 2 pi f_k tau_i)`), three models ([`EchoTerms`]):
//!
//! - `Direct`: `mu = a c_echo / |..|` with `a` an unknown complex amplitude: the direct echo
//!   alone, the delay bound of [`super::position_crb`] (what ranges alone give);
//! - `Bounces`: `mu = sum_i a_i c_i / |..|` with every path's complex amplitude unknown: the
//!   bounces' delays inform, their amplitudes and phases must be estimated;
//! - `Scene`: `mu = a sum_i c_i` with one unknown complex amplitude per receiver: the relative
//!   gains and carrier phases of the paths come from the scene, so the interference of the
//!   bounces with the echo (it changes by a wavelength per about 1.5 degrees of elevation at
//!   the testbed) informs as well.
//!
//! The derivative of path i's contribution by the position is `c_i (-j 2 pi f) grad tau_i^T`
//! with `grad tau_i = (u_in + u_out) / c` (s/m; `u_in`, `u_out` the unit vectors to the UAV from
//! its neighbouring path points, by Fermat's principle the moving reflection points add nothing)
//! and `f` the subcarrier offset `f_k` where the phase at the carrier is a nuisance (`Direct`,
//! `Bounces`) or the absolute frequency `f_c + f_k` where it is known (`Scene`). The changes of
//! the paths' amplitudes and array factors with p are left out (per metre they are about
//! 1 / range, against the phase's 2 pi / lambda). With `D` the stacked derivatives (entries x 3)
//! and `S` the columns of the nuisance amplitudes, the Fisher information of p is
//! `J = (2 N / sigma^2) Re(D^H P D)`, `P = I - S (S^H S)^+ S^H` the projection off the
//! nuisances' span and N the integrated snapshots; receivers add. Paths closer than a delay
//! resolution make `S^H S` near-singular: their unknown amplitudes then take the information of
//! their delays, which is why unresolved bounces make `Bounces` worse than `Direct` can be.
//!
//! Left out here: Doppler (velocity information) and the motion over several snapshots, which
//! [`super::motion`] adds.

use nalgebra::{DMatrix, Matrix3};
use num_complex::Complex64;

use super::{delay_gradient, invert, Axes, BoundError, CrbOutcome};
use crate::math::{Vec3, SPEED_OF_LIGHT};
use crate::ofdm::subcarrier_frequencies;
use crate::paths::target::{length_gradient, TargetState};
use crate::paths::{InteractionKind, Path, PathKind};
use crate::simulator::Simulator;

/// What the bound knows of the UAV's echo (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EchoTerms {
    /// The direct echo alone, its amplitude unknown.
    Direct,
    /// Every UAV path, each amplitude unknown.
    Bounces,
    /// Every UAV path with the scene's relative gains and phases; one unknown amplitude per
    /// receiver.
    Scene,
}

impl skysense_dsp::Named for EchoTerms {
    const WHAT: &'static str = "echo terms";
    const ALL: &'static [Self] = &[EchoTerms::Direct, EchoTerms::Bounces, EchoTerms::Scene];

    fn name(self) -> &'static str {
        match self {
            EchoTerms::Direct => "direct",
            EchoTerms::Bounces => "bounces",
            EchoTerms::Scene => "scene",
        }
    }
}

/// Singular values of the nuisance columns below this fraction of the largest count as zero.
const NUISANCE_RCOND: f64 = 1e-9;

/// The gradient of a UAV path's delay by the UAV's position (s/m): [`length_gradient`] / c.
pub fn path_delay_gradient(path: &Path, tx: Vec3, rx: Vec3, uav: Vec3) -> Vec3 {
    let at = path.interactions.iter().position(|i| i.kind == InteractionKind::Target);
    let Some(at) = at else { return Vec3::ZERO };
    let previous = if at == 0 { tx } else { path.interactions[at - 1].point };
    let next = path.interactions.get(at + 1).map_or(rx, |i| i.point);
    length_gradient(previous, uav, next) / SPEED_OF_LIGHT
}

/// Receiver `rx`'s model of the UAV's echo at `state` under `terms` (see the module docs), over
/// its CFR entries (port pairs x subcarriers, the CFR's order): the nuisance columns `S`
/// (entries x amplitudes: the paths' CFRs, or for `Scene` their sum, the echo `mu(p)` itself)
/// and the derivative `D` of the echo by the position (entries x 3, per m), with the scene's
/// noise variance per entry.
#[derive(Clone, Debug, PartialEq)]
pub struct EchoModel {
    /// Nuisance columns S.
    pub columns: DMatrix<Complex64>,
    /// Derivative D (per m).
    pub derivative: DMatrix<Complex64>,
    /// Noise variance per CFR entry (the scene's, for this state).
    pub noise_variance: f64,
}

/// [`EchoModel`] of receiver `rx` at `state`; `None` where the echo (or, for `Bounces` and
/// `Scene`, every UAV path) is occluded.
pub fn echo_model(
    sim: &Simulator,
    rx: usize,
    state: &TargetState,
    terms: EchoTerms,
) -> Result<Option<EchoModel>, BoundError> {
    if rx >= sim.receivers().len() {
        return Err(BoundError::NoSuchReceiver { index: rx, count: sim.receivers().len() });
    }
    let all = sim.target_paths(rx, state);
    let clean = sim.cfr_with_target_paths(rx, &all);
    let radio = sim.radio();
    let noise_variance = sim.scene().noise.variance(&clean.data, radio.subcarrier_spacing_hz, radio.num_subcarriers);
    if noise_variance.is_nan() || noise_variance <= 0.0 {
        return Err(BoundError::Noiseless);
    }
    Ok(echo_columns(sim, rx, state, &all, terms).map(|(columns, derivative)| EchoModel {
        columns,
        derivative,
        noise_variance,
    }))
}

/// The nuisance columns `S` and the derivative `D` (per m) of [`EchoModel`] for receiver `rx`
/// with the UAV at `state`, from its UAV paths `all` ([`Simulator::target_paths`]); `None` where
/// `terms` keeps none of them.
pub fn echo_columns(
    sim: &Simulator,
    rx: usize,
    state: &TargetState,
    all: &[Path],
    terms: EchoTerms,
) -> Option<(DMatrix<Complex64>, DMatrix<Complex64>)> {
    let carrier = if terms == EchoTerms::Scene { sim.radio().carrier_hz } else { 0.0 };
    let per_path = path_terms(sim, rx, state, &kept_paths(all, terms), carrier);
    let first = per_path.first()?;
    let entries = first.column.len();
    let mut derivative = DMatrix::<Complex64>::zeros(entries, 3);
    for path in &per_path {
        derivative += &path.derivative;
    }
    let columns = match terms {
        EchoTerms::Scene => DMatrix::from_fn(entries, 1, |e, _| per_path.iter().map(|p| p.column[e]).sum()),
        EchoTerms::Direct | EchoTerms::Bounces => {
            DMatrix::from_fn(entries, per_path.len(), |e, i| per_path[i].column[e])
        }
    };
    Some((columns, derivative))
}

/// The UAV paths of `all` that `terms` keeps: the direct echo for `Direct`, every one otherwise.
pub(crate) fn kept_paths(all: &[Path], terms: EchoTerms) -> Vec<&Path> {
    match terms {
        EchoTerms::Direct => all.iter().filter(|p| p.kind == PathKind::Target).collect(),
        EchoTerms::Bounces | EchoTerms::Scene => all.iter().collect(),
    }
}

/// One UAV path's contribution to receiver `rx`'s CFR and its derivative by the UAV's position.
pub(crate) struct PathTerm<'a> {
    /// The path.
    pub path: &'a Path,
    /// Its CFR alone (port pairs x subcarriers, the CFR's order).
    pub column: Vec<Complex64>,
    /// `column (-j 2 pi (carrier + f_k)) grad tau^T` (entries x 3, per m).
    pub derivative: DMatrix<Complex64>,
}

/// [`PathTerm`]s of `paths` for receiver `rx` with the UAV at `state`, the phase's derivative
/// taken at `carrier_hz + f_k` (`carrier_hz` 0 where the carrier phase is a nuisance).
pub(crate) fn path_terms<'a>(
    sim: &Simulator,
    rx: usize,
    state: &TargetState,
    paths: &[&'a Path],
    carrier_hz: f64,
) -> Vec<PathTerm<'a>> {
    let radio = sim.radio();
    let (tx, receiver) = (sim.transmitter().position, sim.receivers()[rx].position);
    let offsets = subcarrier_frequencies(radio.subcarrier_spacing_hz, radio.num_subcarriers);
    let k = offsets.len();
    paths
        .iter()
        .map(|&path| {
            let cfr = sim.cfr_of_paths(rx, std::slice::from_ref(path));
            let column: Vec<Complex64> = cfr.data.iter().map(|h| Complex64::new(h.re.into(), h.im.into())).collect();
            let g = path_delay_gradient(path, tx, receiver, state.position);
            let derivative = DMatrix::from_fn(column.len(), 3, |e, axis| {
                let rate = Complex64::new(0.0, -2.0 * std::f64::consts::PI * (carrier_hz + offsets[e % k]));
                column[e] * rate * g.to_array()[axis]
            });
            PathTerm { path, column, derivative }
        })
        .collect()
}

/// The position Fisher information (1/m^2) that receiver `rx` contributes for the UAV at
/// `state` over `snapshots` integrated snapshots, under `terms`. Zero where the echo (or, for
/// `Bounces` and `Scene`, every UAV path) is occluded.
pub fn echo_fisher(
    sim: &Simulator,
    rx: usize,
    state: &TargetState,
    snapshots: usize,
    terms: EchoTerms,
) -> Result<Matrix3<f64>, BoundError> {
    if snapshots == 0 {
        return Err(BoundError::NoSnapshots);
    }
    let Some(model) = echo_model(sim, rx, state, terms)? else { return Ok(Matrix3::zeros()) };
    let projected = &model.derivative - &model.columns * project_coefficients(&model.columns, &model.derivative);
    let information = model.derivative.adjoint() * projected;
    let scale = 2.0 * snapshots as f64 / model.noise_variance;
    Ok(Matrix3::from_fn(|i, j| scale * information[(i, j)].re))
}

/// The least-squares coefficients `(S^H S)^+ S^H D` of `derivative` on the columns of
/// `nuisance` (entries x amplitudes), through a pseudo-inverse that drops directions below
/// [`NUISANCE_RCOND`] of the largest.
pub fn project_coefficients(nuisance: &DMatrix<Complex64>, derivative: &DMatrix<Complex64>) -> DMatrix<Complex64> {
    let gram = nuisance.adjoint() * nuisance;
    let largest = gram.iter().map(|v| v.norm()).fold(0.0, f64::max);
    let (rows, columns) = gram.shape();
    let inverse = gram.svd(true, true).pseudo_inverse(NUISANCE_RCOND * largest);
    inverse.unwrap_or_else(|_| DMatrix::zeros(columns, rows)) * (nuisance.adjoint() * derivative)
}

/// The position bound over the receivers `rxs` for the UAV at `state` under `terms`, with
/// `snapshots` integrated snapshots: [`echo_fisher`] summed over the receivers, inverted as in
/// [`super::position_crb`]; its GDOP is measured against [`range_std_m`] of the informative
/// receivers.
pub fn echo_crb(
    sim: &Simulator,
    rxs: &[usize],
    state: &TargetState,
    snapshots: usize,
    terms: EchoTerms,
    axes: Axes,
) -> Result<CrbOutcome, BoundError> {
    let mut fisher = Matrix3::zeros();
    let mut informative = Vec::new();
    for &rx in rxs {
        let part = echo_fisher(sim, rx, state, snapshots, terms)?;
        if part.iter().any(|v| *v != 0.0) {
            informative.push(rx);
        }
        fisher += part;
    }
    let range_std = range_std_m(sim, &informative, state, snapshots)?;
    invert(fisher, axes, informative.len(), range_std)
}

/// The direct echoes' bistatic range standard deviation over the receivers `rxs` (m):
/// `c / sqrt(mean of their delay information)` over `snapshots` snapshots, the scale the GDOP
/// is measured in; infinite where none informs.
pub(crate) fn range_std_m(
    sim: &Simulator,
    rxs: &[usize],
    state: &TargetState,
    snapshots: usize,
) -> Result<f64, BoundError> {
    let tx = sim.transmitter().position;
    let mut delay_information = 0.0;
    for &rx in rxs {
        // The direct bound's Fisher information is I_tau g g^T: I_tau = trace / |g|^2.
        let direct = echo_fisher(sim, rx, state, snapshots, EchoTerms::Direct)?;
        let g = delay_gradient(state.position, tx, sim.receivers()[rx].position)?;
        delay_information += direct.trace() / g.length_squared();
    }
    Ok(if delay_information > 0.0 {
        SPEED_OF_LIGHT * (rxs.len() as f64 / delay_information).sqrt()
    } else {
        f64::INFINITY
    })
}
