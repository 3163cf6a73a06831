//! The multistatic Cramer-Rao bound (CRB) on the position of a point target from its bistatic
//! echo delays.
//!
//! For a target at `p`, receiver m's bistatic delay is
//! `tau_m(p) = (|p - tx| + |p - rx_m|) / c` (s), with gradient
//! `grad tau_m = (u_tx + u_m) / c` (s/m), `u_tx` and `u_m` the unit vectors from the transmitter
//! and from receiver m towards `p` ([`delay_gradient`]). An OFDM echo's delay estimate has
//! variance at least
//!
//! `var(tau_m) >= 1 / (8 pi^2 beta^2 SNR_m)` (s^2, [`delay_variance_s2`]),
//!
//! with `beta^2` the mean-square bandwidth of the used subcarriers (Hz^2,
//! [`mean_square_bandwidth_hz2`]: the mean of `f_k^2` minus the square of the mean of `f_k`, i.e.
//! the second central moment of the offsets about their centroid, so that a shift of the whole
//! band, which only moves the carrier phase, does not count) and `SNR_m` the linear echo SNR
//! summed over subcarriers, port pairs and integrated snapshots (the caller's value, or
//! [`echo_snr`] from the simulator). Receivers' delay errors are independent, so the position
//! Fisher information is
//!
//! `J = sum_m grad tau_m grad tau_m^T / var(tau_m)` (1/m^2, a [`Matrix3`]),
//!
//! and [`position_crb`] reports `sqrt(trace(J^-1))` (m), the per-axis terms `sqrt(diag(J^-1))` and
//! the geometric dilution of precision (GDOP, see [`PositionBound::gdop`]). Where `J` is singular
//! or too ill-conditioned to invert (fewer than 3 informative receivers in 3D, collinear receivers
//! with the target on their axis, ...) the outcome is [`CrbOutcome::Unbounded`], never a NaN or an
//! infinite number. Bad input (non-finite positions or SNRs, a target on a station, a
//! non-positive bandwidth) is a [`BoundError`].
//!
//! [`Axes::KnownAltitude`] restricts the bound to the horizontal position (x, y) when z is known
//! (e.g. from a barometer): the Fisher information of (x, y) is then the upper-left 2x2 block of J.
//!
//! Left out here: the Doppler terms (velocity information), the angle-of-arrival information of
//! multi-element arrays, and multipath (the bound assumes the direct echo is resolved from the
//! static paths); [`multipath`] bounds the position from the UAV's whole echo instead, and
//! [`motion`] over a window of snapshots of a flying UAV (a motion model, the Doppler). The
//! bound is a lower bound on the error of any unbiased estimator; at high SNR a
//! maximum-likelihood (or least-squares) multilateration reaches it.

pub mod motion;
pub mod multipath;

pub use motion::{window_crb, window_fisher, Motion, Window};
pub use multipath::{echo_crb, echo_fisher, echo_model, path_delay_gradient, EchoModel, EchoTerms};

use nalgebra::{Matrix2, Matrix3, SymmetricEigen, Vector3};

use crate::math::{Vec3, SPEED_OF_LIGHT};
use crate::ofdm::subcarrier_frequencies;
use crate::paths::target::TargetState;
use crate::paths::PathKind;
use crate::scene::RadioSettings;
use crate::simulator::Simulator;

/// Smallest accepted ratio `lambda_min / lambda_max` of the (restricted) Fisher information: below
/// it `J` counts as singular and the outcome is [`CrbOutcome::Unbounded`] (dimensionless). Round-off
/// in an exactly singular J gives ratios near 1e-16; real but poor geometries stay far above 1e-10.
pub const MIN_RECIPROCAL_CONDITION: f64 = 1e-10;

/// Bad input to the bound: no number is returned for it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BoundError {
    /// A position, SNR or bandwidth is NaN or infinite.
    #[error("non-finite {what}")]
    NonFinite {
        /// Which input (`"target position"`, `"receiver 2 position"`, `"SNR of receiver 1"`, ...).
        what: String,
    },
    /// The target coincides with a station (within 1 nm): the delay gradient is undefined there.
    #[error("target on the {station}: the delay gradient is undefined")]
    TargetOnStation {
        /// `"transmitter"` or `"receiver <m>"`.
        station: String,
    },
    /// A negative SNR.
    #[error("negative SNR {snr} of receiver {receiver}")]
    NegativeSnr {
        /// Index in the given receiver list.
        receiver: usize,
        /// The value (linear).
        snr: f64,
    },
    /// The mean-square bandwidth is not positive (fewer than 2 distinct subcarriers).
    #[error("mean-square bandwidth {0} Hz^2 is not positive")]
    NoBandwidth(f64),
    /// A receiver index beyond the scene's receivers, or lists of different lengths.
    #[error("receiver index {index} out of range (scene has {count})")]
    NoSuchReceiver {
        /// The index given.
        index: usize,
        /// Receivers in the scene (or SNR values given).
        count: usize,
    },
    /// The scene has no noise ([`crate::NoiseModel::None`]): the echo SNR is infinite.
    #[error("the scene is noiseless: echo SNR is infinite")]
    Noiseless,
    /// Zero snapshots integrated.
    #[error("zero snapshots integrated")]
    NoSnapshots,
    /// A window of fewer than 2 snapshots or without a positive, finite interval.
    #[error("a window of {snapshots} snapshot(s) {interval_s} s apart: at least 2, a positive interval")]
    Window {
        /// Snapshots given.
        snapshots: usize,
        /// Interval given (s).
        interval_s: f64,
    },
}

/// Which coordinates are unknown.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Axes {
    /// x, y and z unknown: the full 3x3 Fisher information.
    #[default]
    Full3d,
    /// z known exactly, (x, y) unknown: the upper-left 2x2 block of J. The z terms of the result
    /// are 0.
    KnownAltitude,
}

/// One receiver as the bound sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundReceiver {
    /// Array phase centre (m, ENU).
    pub position: Vec3,
    /// Echo SNR summed over the used subcarriers, port pairs and integrated snapshots (linear,
    /// >= 0; 0 means the receiver adds no information, e.g. an occluded echo).
    pub snr: f64,
}

/// A finite bound.
#[derive(Clone, Debug, PartialEq)]
pub struct PositionBound {
    /// Bound on the 3D RMSE, `sqrt(trace(J^-1))` (m); horizontal only under
    /// [`Axes::KnownAltitude`].
    pub rmse_m: f64,
    /// Per-axis standard deviations `sqrt(diag(J^-1))` (m), [x, y, z] (z = 0 under
    /// [`Axes::KnownAltitude`]).
    pub axis_std_m: [f64; 3],
    /// Horizontal term `sqrt(J^-1_xx + J^-1_yy)` (m).
    pub horizontal_m: f64,
    /// Per-receiver range standard deviation the GDOP is measured in (m): `c * sqrt(v)` with
    /// `1 / v` the mean over the given receivers of `1 / var(tau_m)` (for equal SNRs simply
    /// `c * sqrt(var(tau_m))`, the bistatic range-sum standard deviation of one receiver).
    pub range_std_m: f64,
    /// Geometric dilution of precision `rmse_m / range_std_m` (dimensionless): the bound for unit
    /// range-sum error; it depends on the geometry only when all SNRs are equal.
    pub gdop: f64,
    /// Position Fisher information J (1/m^2); the z row and column are 0 under
    /// [`Axes::KnownAltitude`].
    pub fisher: Matrix3<f64>,
    /// Its inverse, the covariance bound J^-1 (m^2); z row and column 0 under
    /// [`Axes::KnownAltitude`].
    pub covariance_m2: Matrix3<f64>,
}

/// Why there is no finite bound.
#[derive(Clone, Debug, PartialEq)]
pub struct Unbounded {
    /// `lambda_min / lambda_max` of the (restricted) Fisher information (dimensionless, in
    /// [0, [`MIN_RECIPROCAL_CONDITION`]); 0 when J is zero).
    pub reciprocal_condition: f64,
    /// Unit vector along which the position is unobservable (the eigenvector of the smallest
    /// eigenvalue of J; z = 0 under [`Axes::KnownAltitude`]).
    pub weakest_direction: [f64; 3],
    /// Informative receivers (positive SNR) that were given.
    pub informative_receivers: usize,
}

/// Outcome of [`position_crb`].
#[derive(Clone, Debug, PartialEq)]
pub enum CrbOutcome {
    /// J is invertible: a finite bound.
    Bounded(PositionBound),
    /// J is singular or ill-conditioned: the position cannot be estimated from these delays.
    Unbounded(Unbounded),
}

impl CrbOutcome {
    /// The bound, if finite.
    pub fn bounded(&self) -> Option<&PositionBound> {
        match self {
            CrbOutcome::Bounded(b) => Some(b),
            CrbOutcome::Unbounded(_) => None,
        }
    }

    /// True for [`CrbOutcome::Unbounded`].
    pub fn is_unbounded(&self) -> bool {
        matches!(self, CrbOutcome::Unbounded(_))
    }

    /// The RMSE bound (m), or `None` where unbounded.
    pub fn rmse_m(&self) -> Option<f64> {
        self.bounded().map(|b| b.rmse_m)
    }
}

/// Mean-square bandwidth `beta^2` of the subcarrier offsets `offsets_hz` (Hz): the mean of
/// `f_k^2` minus the square of the mean of `f_k` (Hz^2). Errors on an empty list, a non-finite
/// offset, or a non-positive result.
pub fn mean_square_bandwidth_hz2(offsets_hz: &[f64]) -> Result<f64, BoundError> {
    if offsets_hz.iter().any(|f| !f.is_finite()) {
        return Err(BoundError::NonFinite { what: "subcarrier offset".into() });
    }
    if offsets_hz.is_empty() {
        return Err(BoundError::NoBandwidth(0.0));
    }
    let n = offsets_hz.len() as f64;
    let mean = offsets_hz.iter().sum::<f64>() / n;
    // Central form: numerically the same as mean(f^2) - mean(f)^2, without the cancellation.
    let beta2 = offsets_hz.iter().map(|f| (f - mean) * (f - mean)).sum::<f64>() / n;
    if beta2 > 0.0 && beta2.is_finite() {
        Ok(beta2)
    } else {
        Err(BoundError::NoBandwidth(beta2))
    }
}

/// Mean-square bandwidth (Hz^2) of all `num_subcarriers` subcarriers of `radio`, offsets
/// `f_k = (k - K/2) * spacing` ([`subcarrier_frequencies`]); about `(K spacing)^2 / 12` for large K.
pub fn radio_mean_square_bandwidth_hz2(radio: &RadioSettings) -> Result<f64, BoundError> {
    mean_square_bandwidth_hz2(&subcarrier_frequencies(radio.subcarrier_spacing_hz, radio.num_subcarriers))
}

/// Delay variance bound `1 / (8 pi^2 beta^2 snr)` (s^2) for mean-square bandwidth `beta2_hz2`
/// (Hz^2) and linear SNR `snr`; `f64::INFINITY` for `snr == 0` (no information). Callers of
/// [`position_crb`] never see the infinity: such receivers add zero information.
pub fn delay_variance_s2(beta2_hz2: f64, snr: f64) -> f64 {
    1.0 / (8.0 * std::f64::consts::PI.powi(2) * beta2_hz2 * snr)
}

/// Gradient of the bistatic delay `(|p - tx| + |p - rx|) / c` with respect to the target
/// position `p` (s/m): `(u_tx + u_rx) / c`, u the unit vectors from each station towards p.
pub fn delay_gradient(target: Vec3, tx: Vec3, rx: Vec3) -> Result<Vec3, BoundError> {
    check_finite(target, "target position")?;
    check_finite(tx, "transmitter position")?;
    check_finite(rx, "receiver position")?;
    let unit = |from: Vec3, station: &str| {
        let d = target - from;
        let len = d.length();
        if len < 1e-9 {
            Err(BoundError::TargetOnStation { station: station.into() })
        } else {
            Ok(d / len)
        }
    };
    Ok((unit(tx, "transmitter")? + unit(rx, "receiver")?) / SPEED_OF_LIGHT)
}

/// The delay-only multistatic CRB for a target at `target` (m) seen by transmitter `tx` (m) and
/// `receivers` (any subset, in any order), with mean-square bandwidth `beta2_hz2` (Hz^2, see
/// [`mean_square_bandwidth_hz2`]) over the unknown coordinates `axes`.
///
/// Returns [`CrbOutcome::Unbounded`] where J is singular (`lambda_min / lambda_max` below
/// [`MIN_RECIPROCAL_CONDITION`], including no informative receiver), and a [`BoundError`] on
/// non-finite input, a negative SNR, a non-positive bandwidth or a target on a station.
pub fn position_crb(
    target: Vec3,
    tx: Vec3,
    receivers: &[BoundReceiver],
    beta2_hz2: f64,
    axes: Axes,
) -> Result<CrbOutcome, BoundError> {
    check_finite(target, "target position")?;
    check_finite(tx, "transmitter position")?;
    if !beta2_hz2.is_finite() {
        return Err(BoundError::NonFinite { what: "mean-square bandwidth".into() });
    }
    if beta2_hz2 <= 0.0 {
        return Err(BoundError::NoBandwidth(beta2_hz2));
    }
    let mut fisher = Matrix3::<f64>::zeros();
    let mut info_sum = 0.0; // sum of 1 / var(tau_m) (1/s^2)
    let mut informative = 0;
    for (m, r) in receivers.iter().enumerate() {
        check_finite(r.position, &format!("receiver {m} position"))?;
        if !r.snr.is_finite() {
            return Err(BoundError::NonFinite { what: format!("SNR of receiver {m}") });
        }
        if r.snr < 0.0 {
            return Err(BoundError::NegativeSnr { receiver: m, snr: r.snr });
        }
        let g = delay_gradient(target, tx, r.position).map_err(|e| match e {
            BoundError::TargetOnStation { station } if station == "receiver" => {
                BoundError::TargetOnStation { station: format!("receiver {m}") }
            }
            other => other,
        })?;
        if r.snr == 0.0 {
            continue;
        }
        let info = 1.0 / delay_variance_s2(beta2_hz2, r.snr); // 1/s^2
        let g = Vector3::new(g.x, g.y, g.z);
        fisher += g * g.transpose() * info;
        info_sum += info;
        informative += 1;
    }
    let range_std_m = SPEED_OF_LIGHT * (informative as f64 / info_sum).sqrt();
    invert(fisher, axes, informative, range_std_m)
}

/// The conditioning of a symmetric Fisher matrix from its eigenvalues.
pub(super) struct Conditioning {
    /// Index of the smallest eigenvalue (the weakest direction).
    pub(super) weakest: usize,
    /// lambda_min / lambda_max (0 where lambda_max <= 0).
    pub(super) reciprocal: f64,
    /// Whether the matrix counts as singular: the reciprocal condition below
    /// [`MIN_RECIPROCAL_CONDITION`], lambda_min <= 0, or NaN.
    pub(super) singular: bool,
}

impl Conditioning {
    pub(super) fn of(eigenvalues: &[f64]) -> Self {
        let (weakest, lmin) =
            eigenvalues
                .iter()
                .copied()
                .enumerate()
                .fold((0, f64::INFINITY), |acc, (i, l)| if l < acc.1 { (i, l) } else { acc });
        let lmax = eigenvalues.iter().copied().fold(0.0_f64, f64::max);
        let reciprocal = if lmax > 0.0 { (lmin / lmax).max(0.0) } else { 0.0 };
        let singular = reciprocal.is_nan() || reciprocal < MIN_RECIPROCAL_CONDITION || lmin.is_nan() || lmin <= 0.0;
        Self { weakest, reciprocal, singular }
    }
}

/// The outcome of the position Fisher information `fisher` (1/m^2) of `informative` receivers:
/// [`CrbOutcome::Unbounded`] where it is singular or ill-conditioned (on the axes `axes`), else
/// the bound with its GDOP against `range_std_m` (m). Errors where `fisher` is not finite.
fn invert(
    mut fisher: Matrix3<f64>,
    axes: Axes,
    informative: usize,
    range_std_m: f64,
) -> Result<CrbOutcome, BoundError> {
    if !fisher.iter().all(|v| v.is_finite()) {
        return Err(BoundError::NonFinite { what: "Fisher information (SNR too large)".into() });
    }

    // Eigen-decomposition of the (restricted) J: conditioning check and inverse in one.
    let (eigenvalues, vectors): (Vec<f64>, Vec<[f64; 3]>) = match axes {
        Axes::Full3d => {
            let e = SymmetricEigen::new(fisher);
            let vs = (0..3).map(|i| [e.eigenvectors[(0, i)], e.eigenvectors[(1, i)], e.eigenvectors[(2, i)]]);
            (e.eigenvalues.iter().copied().collect(), vs.collect())
        }
        Axes::KnownAltitude => {
            let block = Matrix2::new(fisher[(0, 0)], fisher[(0, 1)], fisher[(1, 0)], fisher[(1, 1)]);
            let e = SymmetricEigen::new(block);
            let vs = (0..2).map(|i| [e.eigenvectors[(0, i)], e.eigenvectors[(1, i)], 0.0]);
            (e.eigenvalues.iter().copied().collect(), vs.collect())
        }
    };
    let check = Conditioning::of(&eigenvalues);
    let unbounded = || {
        CrbOutcome::Unbounded(Unbounded {
            reciprocal_condition: check.reciprocal.min(MIN_RECIPROCAL_CONDITION),
            weakest_direction: vectors[check.weakest],
            informative_receivers: informative,
        })
    };
    if check.singular {
        return Ok(unbounded());
    }

    let mut covariance = Matrix3::<f64>::zeros();
    for (l, v) in eigenvalues.iter().zip(&vectors) {
        let v = Vector3::new(v[0], v[1], v[2]);
        covariance += v * v.transpose() / *l;
    }
    if axes == Axes::KnownAltitude {
        for i in 0..3 {
            fisher[(2, i)] = 0.0;
            fisher[(i, 2)] = 0.0;
        }
    }
    let var = [covariance[(0, 0)].max(0.0), covariance[(1, 1)].max(0.0), covariance[(2, 2)].max(0.0)];
    let rmse_m = (var[0] + var[1] + var[2]).sqrt();
    let bound = PositionBound {
        rmse_m,
        axis_std_m: [var[0].sqrt(), var[1].sqrt(), var[2].sqrt()],
        horizontal_m: (var[0] + var[1]).sqrt(),
        range_std_m,
        gdop: rmse_m / range_std_m,
        fisher,
        covariance_m2: covariance,
    };
    let finite =
        bound.rmse_m.is_finite() && bound.gdop.is_finite() && bound.covariance_m2.iter().all(|v| v.is_finite());
    Ok(if finite { CrbOutcome::Bounded(bound) } else { unbounded() })
}

/// [`position_crb`] for the simulator's scene: its transmitter, the receivers `rx` (indices into
/// [`Simulator::receivers`], any subset) with linear SNRs `snr` (one per index, as in
/// [`BoundReceiver::snr`]) and the mean-square bandwidth of all the scene's subcarriers.
pub fn simulator_crb(
    sim: &Simulator,
    target: Vec3,
    rx: &[usize],
    snr: &[f64],
    axes: Axes,
) -> Result<CrbOutcome, BoundError> {
    if snr.len() != rx.len() {
        return Err(BoundError::NoSuchReceiver { index: snr.len(), count: rx.len() });
    }
    let stations = sim.receivers();
    let mut receivers = Vec::with_capacity(rx.len());
    for (&m, &s) in rx.iter().zip(snr) {
        let station = stations.get(m).ok_or(BoundError::NoSuchReceiver { index: m, count: stations.len() })?;
        receivers.push(BoundReceiver { position: station.position, snr: s });
    }
    let beta2 = radio_mean_square_bandwidth_hz2(sim.radio())?;
    position_crb(target, sim.transmitter().position, &receivers, beta2, axes)
}

/// Echo SNR (linear) of receiver `rx` for the UAV at `state`, summed over all subcarriers and port
/// pairs and over `snapshots` integrated snapshots (the echo assumed constant over them):
/// `snapshots * sum_{t,r,k} |H_echo[t][r][k]|^2 / sigma^2`, with `H_echo` the noiseless CFR of the
/// direct bistatic echo alone ([`PathKind::Target`], antenna patterns and occlusion included; 0
/// when the echo is occluded) and `sigma^2` the scene's noise variance per CFR entry, as
/// [`Simulator::add_noise`] sets it for the full noiseless CFR. Errors for a noiseless scene,
/// zero snapshots, a bad receiver index or a non-finite state.
pub fn echo_snr(sim: &Simulator, rx: usize, state: &TargetState, snapshots: usize) -> Result<f64, BoundError> {
    check_finite(state.position, "target position")?;
    check_finite(state.velocity, "target velocity")?;
    if rx >= sim.receivers().len() {
        return Err(BoundError::NoSuchReceiver { index: rx, count: sim.receivers().len() });
    }
    if snapshots == 0 {
        return Err(BoundError::NoSnapshots);
    }
    let target_paths = sim.target_paths(rx, state);
    let echo: Vec<_> = target_paths.iter().filter(|p| p.kind == PathKind::Target).cloned().collect();
    let energy: f64 = sim.cfr_of_paths(rx, &echo).data.iter().map(|h| h.norm_sqr() as f64).sum();
    let clean = sim.cfr_with_target_paths(rx, &target_paths);
    let radio = sim.radio();
    let variance = sim.scene().noise.variance(&clean.data, radio.subcarrier_spacing_hz, radio.num_subcarriers);
    if variance.is_nan() || variance <= 0.0 {
        return Err(BoundError::Noiseless);
    }
    let snr = snapshots as f64 * energy / variance;
    if snr.is_finite() {
        Ok(snr)
    } else {
        Err(BoundError::NonFinite { what: format!("echo SNR of receiver {rx}") })
    }
}

fn check_finite(v: Vec3, what: &str) -> Result<(), BoundError> {
    if v.x.is_finite() && v.y.is_finite() && v.z.is_finite() {
        Ok(())
    } else {
        Err(BoundError::NonFinite { what: what.into() })
    }
}
