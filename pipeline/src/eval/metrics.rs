//! Localization error metrics: per-point 3D, horizontal and vertical errors, summary statistics,
//! the empirical CDF, and the calibration of predicted uncertainty.
//!
//! Positions are in the local frame of the layout (x = East, y = North, z = Up), in metres;
//! summary statistics are reported in centimetres, the unit of the paper's table.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Errors of the metric functions.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricsError {
    /// Two inputs that must hold one entry per point differ in length.
    #[error("{what}: {found} entries, expected {expected} (one per point)")]
    LengthMismatch {
        /// Which input is off.
        what: &'static str,
        /// The number of points (the length of the first input).
        expected: usize,
        /// The length found.
        found: usize,
    },
    /// There are no points to summarise.
    #[error("no points to evaluate")]
    Empty,
    /// A coordinate or error is NaN or infinite.
    #[error("{what}: point {index} is not finite")]
    NonFinite {
        /// Which input holds the value.
        what: &'static str,
        /// Index of the point.
        index: usize,
    },
}

/// The error of one estimate, in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PointError {
    /// Euclidean 3D distance between estimate and truth (m).
    pub total_m: f64,
    /// Distance in the East/North plane (m).
    pub horizontal_m: f64,
    /// Absolute Up difference (m).
    pub vertical_m: f64,
}

/// Per-point errors of `predicted` against `truth`, both `[N][3]` positions in metres (East, North,
/// Up). Errors if the lengths differ or a coordinate is not finite; `N = 0` gives an empty vector.
pub fn point_errors(predicted: &[[f64; 3]], truth: &[[f64; 3]]) -> Result<Vec<PointError>, MetricsError> {
    check_len("predicted", truth.len(), predicted.len())?;
    check_finite("truth", truth)?;
    check_finite("predicted", predicted)?;
    Ok(predicted
        .iter()
        .zip(truth)
        .map(|(p, t)| {
            let (dx, dy, dz) = (p[0] - t[0], p[1] - t[1], p[2] - t[2]);
            let horizontal_m = dx.hypot(dy);
            PointError { total_m: horizontal_m.hypot(dz), horizontal_m, vertical_m: dz.abs() }
        })
        .collect())
}

/// Summary of a set of localization errors, in centimetres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Number of points summarised.
    pub count: usize,
    /// Mean 3D error (cm).
    pub mean_cm: f64,
    /// Median 3D error (cm), [`percentile`] at 0.5.
    pub median_cm: f64,
    /// 90th-percentile 3D error (cm), [`percentile`] at 0.9.
    pub p90_cm: f64,
    /// Mean horizontal (East/North) error (cm).
    pub horizontal_mean_cm: f64,
    /// Mean vertical (Up) error (cm).
    pub vertical_mean_cm: f64,
}

impl ErrorStats {
    /// Statistics of `predicted` against `truth` (`[N][3]`, metres). Errors on a length mismatch,
    /// a non-finite coordinate, or `N = 0` ([`MetricsError::Empty`]).
    pub fn from_positions(predicted: &[[f64; 3]], truth: &[[f64; 3]]) -> Result<Self, MetricsError> {
        Self::from_errors(&point_errors(predicted, truth)?)
    }

    /// Statistics of per-point errors (metres, as [`point_errors`] gives them). Errors if `errors`
    /// is empty or holds a non-finite value.
    pub fn from_errors(errors: &[PointError]) -> Result<Self, MetricsError> {
        if errors.is_empty() {
            return Err(MetricsError::Empty);
        }
        if let Some(index) =
            errors.iter().position(|e| ![e.total_m, e.horizontal_m, e.vertical_m].iter().all(|v| v.is_finite()))
        {
            return Err(MetricsError::NonFinite { what: "errors", index });
        }
        let n = errors.len() as f64;
        let mean_cm = |f: fn(&PointError) -> f64| 100.0 * errors.iter().map(f).sum::<f64>() / n;
        let mut total: Vec<f64> = errors.iter().map(|e| e.total_m).collect();
        total.sort_by(f64::total_cmp);
        let at = |q| 100.0 * percentile(&total, q).expect("non-empty, so every percentile exists");
        Ok(Self {
            count: errors.len(),
            mean_cm: mean_cm(|e| e.total_m),
            median_cm: at(0.5),
            p90_cm: at(0.9),
            horizontal_mean_cm: mean_cm(|e| e.horizontal_m),
            vertical_mean_cm: mean_cm(|e| e.vertical_m),
        })
    }
}

/// The `q`-quantile (`0 <= q <= 1`) of ascending `sorted` values, by linear interpolation between
/// order statistics, numpy's default (`method="linear"`): with `h = (n - 1) q`, the result is
/// `x[floor h] + (h - floor h) (x[floor h + 1] - x[floor h])` (0-based). `None` if `sorted` is empty
/// or `q` is outside `[0, 1]` (or NaN). The caller guarantees the order.
pub fn percentile(sorted: &[f64], q: f64) -> Option<f64> {
    if sorted.is_empty() || !(0.0..=1.0).contains(&q) {
        return None;
    }
    let h = (sorted.len() - 1) as f64 * q;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    Some(sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]))
}

/// The empirical CDF of `values`: `(x_i, (i + 1) / n)` for the values sorted ascending (by
/// [`f64::total_cmp`], so NaN sorts last), one pair per value, ties kept. Empty input gives an
/// empty vector. The unit of `x` is that of `values`.
pub fn empirical_cdf(values: &[f64]) -> Vec<(f64, f64)> {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len() as f64;
    sorted.into_iter().enumerate().map(|(i, x)| (x, (i + 1) as f64 / n)).collect()
}

/// How well predicted Gaussian uncertainty covers the truth: the share of points whose Mahalanobis
/// distance `sqrt((t - mu)^T S^-1 (t - mu))` is at most 1 and at most 2, against the shares a
/// calibrated 3D Gaussian gives (the chi-square CDF with 3 degrees of freedom at 1 and 4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Number of points evaluated.
    pub count: usize,
    /// Share of points (0..1) inside the predicted 1-sigma ellipsoid.
    pub within_1_sigma: f64,
    /// Share of points (0..1) inside the predicted 2-sigma ellipsoid.
    pub within_2_sigma: f64,
    /// Share expected for calibrated 3D Gaussian predictions, chi2_3 CDF at 1 (about 0.1987).
    pub expected_1_sigma: f64,
    /// Share expected for calibrated 3D Gaussian predictions, chi2_3 CDF at 4 (about 0.7385).
    pub expected_2_sigma: f64,
    /// Points whose covariance was not usable (not symmetric positive definite after
    /// symmetrisation, or not finite); they count as outside both ellipsoids.
    pub unusable_covariances: usize,
    /// Mean negative log-likelihood of the truth under the predicted Gaussians, nats, over the
    /// usable points (`None` if none): `(d^2 + ln det(2 pi S)) / 2`.
    #[serde(default)]
    pub mean_nll: Option<f64>,
    /// Mean squared Mahalanobis distance over 3, over the usable points (`None` if none): 1 for
    /// calibrated predictions, the factor by which the covariances are too small above 1. A
    /// diagnostic on the points scored, not a fitted correction.
    #[serde(default)]
    pub variance_ratio: Option<f64>,
    /// Mean continuous ranked probability score of the predicted Gaussians' marginals, metres,
    /// averaged over the three axes and the usable points (`None` if none): the mean absolute
    /// error of a draw minus half the mean distance between two draws, per axis, which rewards
    /// a sharp prediction only where it is right.
    #[serde(default)]
    pub mean_crps_m: Option<f64>,
    /// The factor the predicted covariances were multiplied by before scoring, fitted on
    /// held-out training flights (`None`: scored raw). Set by the run, not by [`calibration`].
    #[serde(default)]
    pub variance_scale: Option<f64>,
}

/// Calibration of per-point predictions: `mean` `[N][3]` (m), `covariance` `[N][3][3]` (m^2),
/// against `truth` `[N][3]` (m). Each covariance is symmetrised (`(S + S^T) / 2`) and factored by
/// Cholesky; a singular, indefinite or non-finite covariance counts as outside both ellipsoids
/// (an unusable uncertainty earns no credit) and is counted in
/// [`Calibration::unusable_covariances`]. Errors on length mismatch, non-finite positions, or
/// `N = 0`.
pub fn calibration(
    truth: &[[f64; 3]],
    mean: &[[f64; 3]],
    covariance: &[[[f64; 3]; 3]],
) -> Result<Calibration, MetricsError> {
    check_posterior(truth, mean, covariance)?;
    let (mut within_1, mut within_2, mut unusable) = (0usize, 0usize, 0usize);
    let (mut nll, mut d2_sum, mut crps) = (0.0, 0.0, 0.0);
    for ((t, m), c) in truth.iter().zip(mean).zip(covariance) {
        match mahalanobis_squared(t, m, c) {
            Some((d2, log_det)) => {
                within_1 += usize::from(d2 <= 1.0);
                within_2 += usize::from(d2 <= 4.0);
                nll += 0.5 * (d2 + log_det + 3.0 * (2.0 * std::f64::consts::PI).ln());
                d2_sum += d2;
                crps += (0..3).map(|a| gaussian_crps(t[a] - m[a], c[a][a].sqrt())).sum::<f64>() / 3.0;
            }
            None => unusable += 1,
        }
    }
    let n = truth.len() as f64;
    let usable = (truth.len() - unusable) as f64;
    Ok(Calibration {
        count: truth.len(),
        within_1_sigma: within_1 as f64 / n,
        within_2_sigma: within_2 as f64 / n,
        expected_1_sigma: chi_square_cdf(3, 1.0),
        expected_2_sigma: chi_square_cdf(3, 4.0),
        unusable_covariances: unusable,
        mean_nll: (usable > 0.0).then(|| nll / usable),
        variance_ratio: (usable > 0.0).then(|| d2_sum / (3.0 * usable)),
        mean_crps_m: (usable > 0.0).then(|| crps / usable),
        variance_scale: None,
    })
}

/// The factor to multiply the covariances `covariance` `[N][3][3]` (m^2) by so that the median
/// squared Mahalanobis distance of `truth` from `mean` `[N][3]` (m) is that of calibrated 3D
/// Gaussians (the chi2_3 median, about 2.366): a variance scale that the few far misses of a
/// heavy-tailed error do not inflate, as they inflate the mean's ([`Calibration::variance_ratio`]),
/// which leaves most points deep inside their ellipsoids. Unusable covariances are skipped;
/// `None` if none is usable. Errors as [`calibration`].
pub fn median_variance_scale(
    truth: &[[f64; 3]],
    mean: &[[f64; 3]],
    covariance: &[[[f64; 3]; 3]],
) -> Result<Option<f64>, MetricsError> {
    check_posterior(truth, mean, covariance)?;
    let mut d2: Vec<f64> = truth
        .iter()
        .zip(mean)
        .zip(covariance)
        .filter_map(|((t, m), c)| mahalanobis_squared(t, m, c))
        .map(|(d2, _)| d2)
        .collect();
    d2.sort_by(f64::total_cmp);
    Ok(percentile(&d2, 0.5).map(|median| median / chi_square_median_3()))
}

/// The median of the chi-square distribution with 3 degrees of freedom, by bisection on its CDF.
fn chi_square_median_3() -> f64 {
    let (mut lo, mut hi) = (0.0, 10.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if chi_square_cdf(3, mid) < 0.5 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The CRPS (same unit as `error`) of a Gaussian N(0, sigma^2) at the error `error` = truth -
/// mean, in closed form: `sigma (z (2 Phi(z) - 1) + 2 phi(z) - 1 / sqrt(pi))` with
/// `z = error / sigma` (Gneiting and Raftery 2007); `|error|` for sigma = 0.
fn gaussian_crps(error: f64, sigma: f64) -> f64 {
    if sigma <= 0.0 {
        return error.abs();
    }
    let z = error / sigma;
    let pdf = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let cdf_term = libm::erf(z / std::f64::consts::SQRT_2); // 2 Phi(z) - 1
    sigma * (z * cdf_term + 2.0 * pdf - 1.0 / std::f64::consts::PI.sqrt())
}

/// `(t - m)^T S^-1 (t - m)` and `ln det S` for the symmetrised `S`, or `None` if it is not
/// positive definite.
fn mahalanobis_squared(t: &[f64; 3], m: &[f64; 3], c: &[[f64; 3]; 3]) -> Option<(f64, f64)> {
    let s = Matrix3::from_fn(|i, j| 0.5 * (c[i][j] + c[j][i]));
    if !s.iter().all(|v| v.is_finite()) {
        return None;
    }
    let r = Vector3::new(t[0] - m[0], t[1] - m[1], t[2] - m[2]);
    // Cholesky succeeds only for positive definite S; solving with L keeps it well conditioned.
    let l = s.cholesky()?.unpack();
    let y = l.solve_lower_triangular(&r)?;
    let d2 = y.norm_squared();
    let log_det = 2.0 * l.diagonal().iter().map(|v| v.ln()).sum::<f64>();
    (d2.is_finite() && log_det.is_finite()).then_some((d2, log_det))
}

/// The chi-square CDF with `dof` degrees of freedom at `x >= 0`: the regularised lower incomplete
/// gamma `P(dof / 2, x / 2)`, by its power series `P(a, z) = z^a e^-z / Gamma(a + 1) *
/// sum_n z^n / ((a + 1) ... (a + n))`, which converges fast for the small `x` used here.
fn chi_square_cdf(dof: u32, x: f64) -> f64 {
    let (a, z) = (f64::from(dof) / 2.0, x / 2.0);
    // Gamma(a + 1) for half-integer or integer a, by Gamma(b + 1) = b Gamma(b) from Gamma(1/2) or Gamma(1).
    let (mut b, mut gamma) = if dof % 2 == 1 { (0.5, std::f64::consts::PI.sqrt()) } else { (1.0, 1.0) };
    while b < a + 1.0 - 1e-9 {
        gamma *= b;
        b += 1.0;
    }
    let (mut term, mut sum, mut k) = (1.0, 1.0, 1.0);
    while term > 1e-17 * sum {
        term *= z / (a + k);
        sum += term;
        k += 1.0;
    }
    z.powf(a) * (-z).exp() / gamma * sum
}

/// The checks of a posterior against the truth: equal lengths, `N > 0`, finite positions.
fn check_posterior(truth: &[[f64; 3]], mean: &[[f64; 3]], covariance: &[[[f64; 3]; 3]]) -> Result<(), MetricsError> {
    check_len("mean", truth.len(), mean.len())?;
    check_len("covariance", truth.len(), covariance.len())?;
    if truth.is_empty() {
        return Err(MetricsError::Empty);
    }
    check_finite("truth", truth)?;
    check_finite("mean", mean)?;
    Ok(())
}

fn check_len(what: &'static str, expected: usize, found: usize) -> Result<(), MetricsError> {
    if expected == found {
        Ok(())
    } else {
        Err(MetricsError::LengthMismatch { what, expected, found })
    }
}

fn check_finite(what: &'static str, points: &[[f64; 3]]) -> Result<(), MetricsError> {
    match points.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
        Some(index) => Err(MetricsError::NonFinite { what, index }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn stats_of_one_to_ten_cm_match_hand_values() {
        // Errors 1..=10 cm along East: mean 5.5, median (h = 4.5) 5.5, p90 (h = 8.1) 9 + 0.1 = 9.1.
        let truth = vec![[0.0; 3]; 10];
        let predicted: Vec<[f64; 3]> = (1..=10).rev().map(|k| [k as f64 / 100.0, 0.0, 0.0]).collect();
        let s = ErrorStats::from_positions(&predicted, &truth).unwrap();
        assert_eq!(s.count, 10);
        assert!(close(s.mean_cm, 5.5, 1e-12), "{s:?}");
        assert!(close(s.median_cm, 5.5, 1e-12), "{s:?}");
        assert!(close(s.p90_cm, 9.1, 1e-12), "{s:?}");
        assert!(close(s.horizontal_mean_cm, 5.5, 1e-12) && s.vertical_mean_cm == 0.0, "{s:?}");
    }

    #[test]
    fn horizontal_and_vertical_split_a_3_4_12_error() {
        // (3, 4, 12) cm: horizontal 5, vertical 12, total 13 (a Pythagorean quadruple).
        let e = point_errors(&[[1.03, 2.04, 3.12]], &[[1.0, 2.0, 3.0]]).unwrap()[0];
        assert!(close(e.horizontal_m, 0.05, 1e-12) && close(e.vertical_m, 0.12, 1e-12));
        assert!(close(e.total_m, 0.13, 1e-12));
        let s = ErrorStats::from_errors(&[e, PointError { total_m: 0.0, horizontal_m: 0.0, vertical_m: 0.0 }]).unwrap();
        assert!(close(s.horizontal_mean_cm, 2.5, 1e-9) && close(s.vertical_mean_cm, 6.0, 1e-9));
        assert!(close(s.mean_cm, 6.5, 1e-9) && close(s.median_cm, 6.5, 1e-9), "{s:?}");
    }

    #[test]
    fn bad_inputs_are_errors_not_panics() {
        assert_eq!(ErrorStats::from_positions(&[], &[]), Err(MetricsError::Empty));
        assert_eq!(point_errors(&[], &[]), Ok(vec![]));
        assert_eq!(
            point_errors(&[[0.0; 3]], &[]),
            Err(MetricsError::LengthMismatch { what: "predicted", expected: 0, found: 1 })
        );
        assert_eq!(
            ErrorStats::from_positions(&[[0.0, f64::NAN, 0.0]], &[[0.0; 3]]),
            Err(MetricsError::NonFinite { what: "predicted", index: 0 })
        );
        assert_eq!(calibration(&[], &[], &[]), Err(MetricsError::Empty));
        assert_eq!(percentile(&[], 0.5), None);
        assert_eq!(percentile(&[1.0], 1.5), None);
        assert!(empirical_cdf(&[]).is_empty());
    }

    #[test]
    fn percentile_ends_and_cdf_steps() {
        let x = [1.0, 2.0, 4.0];
        assert_eq!((percentile(&x, 0.0), percentile(&x, 1.0), percentile(&x, 0.75)), (Some(1.0), Some(4.0), Some(3.0)));
        assert_eq!(empirical_cdf(&[3.0, 1.0, 2.0, 2.0]), vec![(1.0, 0.25), (2.0, 0.5), (2.0, 0.75), (3.0, 1.0)]);
    }

    #[test]
    fn chi_square_3_cdf_matches_quadrature_of_its_density() {
        // Independent route: Simpson's rule on the density sqrt(x / (2 pi)) e^(-x/2).
        let pdf = |x: f64| (x / (2.0 * std::f64::consts::PI)).sqrt() * (-x / 2.0).exp();
        for upper in [1.0, 4.0, 9.0] {
            let n = 20_000;
            let h = upper / n as f64;
            let simpson: f64 = (0..=n)
                .map(|i| {
                    pdf(i as f64 * h)
                        * if i == 0 || i == n {
                            1.0
                        } else if i % 2 == 1 {
                            4.0
                        } else {
                            2.0
                        }
                })
                .sum::<f64>()
                * h
                / 3.0;
            assert!(
                close(chi_square_cdf(3, upper), simpson, 1e-6),
                "{upper}: {} vs {simpson}",
                chi_square_cdf(3, upper)
            );
        }
        assert!(close(chi_square_cdf(3, 1.0), 0.1987, 1e-4) && close(chi_square_cdf(3, 4.0), 0.7385, 1e-4));
        assert!(close(chi_square_cdf(2, 2.0), 1.0 - (-1.0f64).exp(), 1e-12));
    }

    /// `n` draws from N(mean, L L^T), with the standard normals from a seeded Box-Muller.
    fn gaussian_draws(n: usize, mean: [f64; 3], l: Matrix3<f64>, seed: u64) -> Vec<[f64; 3]> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut normal = move || {
            let (u, v): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        (0..n)
            .map(|_| {
                let x = Vector3::new(mean[0], mean[1], mean[2]) + l * Vector3::new(normal(), normal(), normal());
                [x[0], x[1], x[2]]
            })
            .collect()
    }

    #[test]
    fn calibrated_gaussian_hits_chi_square_shares_and_overconfidence_does_not() {
        let l = Matrix3::new(0.30, 0.0, 0.0, 0.10, 0.20, 0.0, -0.05, 0.08, 0.15);
        let cov = l * l.transpose();
        let cov_rows: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| cov[(i, j)]));
        let mu = [10.0, -4.0, 30.0];
        let truth = gaussian_draws(4000, mu, l, 7);
        let mean = vec![mu; truth.len()];
        let c = calibration(&truth, &mean, &vec![cov_rows; truth.len()]).unwrap();
        assert!(close(c.within_1_sigma, 0.1987, 0.03) && close(c.within_2_sigma, 0.7385, 0.03), "{c:?}");
        assert!(close(c.expected_1_sigma, 0.19875, 1e-4) && close(c.expected_2_sigma, 0.73854, 1e-4));
        assert_eq!((c.count, c.unusable_covariances), (4000, 0));
        // The expected NLL is the Gaussian's entropy, (3 + ln det(2 pi S)) / 2, det S = prod(L_ii)^2.
        let entropy = 0.5 * (3.0 + 3.0 * (2.0 * std::f64::consts::PI).ln() + 2.0 * (0.30f64 * 0.20 * 0.15).ln());
        assert!(close(c.mean_nll.unwrap(), entropy, 0.05) && close(c.variance_ratio.unwrap(), 1.0, 0.05), "{c:?}");

        // With the truth drawn from the prediction, E[CRPS] = E|X - y| - E|X - X'| / 2 = sigma / sqrt(pi).
        let expected_crps = (0..3).map(|a| cov[(a, a)].sqrt()).sum::<f64>() / (3.0 * std::f64::consts::PI.sqrt());
        assert!(close(c.mean_crps_m.unwrap(), expected_crps, 0.03 * expected_crps), "{c:?} vs {expected_crps}");

        // Claiming a tenth of the true spread (a hundredth of the covariance) covers almost nothing.
        let tight = cov_rows.map(|r| r.map(|v| v / 100.0));
        let c = calibration(&truth, &mean, &vec![tight; truth.len()]).unwrap();
        assert!(c.within_1_sigma < 0.01 && c.within_2_sigma < 0.05, "{c:?}");
        assert!(close(c.variance_ratio.unwrap(), 100.0, 5.0) && c.mean_nll.unwrap() > entropy + 40.0, "{c:?}");
        // A prediction N(m, s^2) of truth from N(m, sigma^2): E|X - y| = sqrt(2 / pi) sqrt(s^2 + sigma^2),
        // E|X - X'| = 2 s / sqrt(pi); here s = sigma / 10, 1.32x the calibrated score.
        let sigma_mean = (0..3).map(|a| cov[(a, a)].sqrt()).sum::<f64>() / 3.0;
        let pi = std::f64::consts::PI;
        let expected_tight = sigma_mean * ((2.0 / pi).sqrt() * 1.01f64.sqrt() - 0.1 / pi.sqrt());
        assert!(close(c.mean_crps_m.unwrap(), expected_tight, 0.03 * expected_tight), "{c:?} vs {expected_tight}");
    }

    #[test]
    fn the_median_scale_recovers_a_spread_too_narrow_and_ignores_far_misses() {
        let l = Matrix3::new(0.30, 0.0, 0.0, 0.10, 0.20, 0.0, -0.05, 0.08, 0.15);
        let cov = l * l.transpose();
        let claimed: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| cov[(i, j)] / 9.0));
        let mu = [10.0, -4.0, 30.0];
        // The truth spreads 3x wider than claimed: the scale is 9.
        let mut truth = gaussian_draws(4000, mu, l, 11);
        let mean = vec![mu; truth.len()];
        let covariance = vec![claimed; truth.len()];
        assert!(
            close(chi_square_cdf(3, chi_square_median_3()), 0.5, 1e-12) && close(chi_square_median_3(), 2.366, 1e-3)
        );
        let scale = median_variance_scale(&truth, &mean, &covariance).unwrap().unwrap();
        assert!(close(scale, 9.0, 0.6), "{scale}");
        // A tenth of the points 100 m off: the mean ratio explodes, the median scale moves only by
        // the shift of the median to the 5/9 quantile of the rest (chi2_3: 1.13x the median).
        for t in truth.iter_mut().step_by(10) {
            t[2] += 100.0;
        }
        let robust = median_variance_scale(&truth, &mean, &covariance).unwrap().unwrap();
        let mean_ratio = calibration(&truth, &mean, &covariance).unwrap().variance_ratio.unwrap();
        assert!(close(robust / scale, 1.13, 0.06) && mean_ratio > 1e4, "{robust} {scale} {mean_ratio}");
        let unusable = vec![[[f64::NAN; 3]; 3]; truth.len()];
        assert_eq!(median_variance_scale(&truth, &mean, &unusable), Ok(None));
        assert_eq!(median_variance_scale(&[], &[], &[]), Err(MetricsError::Empty));
    }

    #[test]
    fn gaussian_crps_matches_the_integral_of_the_squared_cdf_gap() {
        // CRPS(F, y) = int (F(x) - 1{x >= y})^2 dx, with F by Simpson's rule on the density.
        let (sigma, steps, half_width) = (1.7, 40_000, 12.0 * 1.7);
        let pdf = |x: f64| (-0.5 * (x / sigma).powi(2)).exp() / (sigma * (2.0 * std::f64::consts::PI).sqrt());
        for error in [-3.0, -0.4, 0.0, 0.9, 5.0] {
            let h = 2.0 * half_width / steps as f64;
            let (mut cdf, mut integral) = (0.0, 0.0);
            for k in 0..steps {
                let x = -half_width + k as f64 * h;
                cdf += h / 6.0 * (pdf(x) + 4.0 * pdf(x + h / 2.0) + pdf(x + h));
                let step = if x + h / 2.0 >= error { 1.0 } else { 0.0 };
                integral += h * (cdf - step).powi(2);
            }
            let crps = gaussian_crps(error, sigma);
            assert!(close(crps, integral, 2e-3), "error {error}: {crps} vs {integral}");
        }
        assert_eq!(gaussian_crps(-2.5, 0.0), 2.5);
    }

    #[test]
    fn singular_covariance_counts_as_outside() {
        let singular = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]];
        let nan = [[f64::NAN; 3]; 3];
        let c = calibration(
            &[[0.0; 3]; 3],
            &[[0.0; 3]; 3],
            &[singular, nan, [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]],
        )
        .unwrap();
        assert_eq!(c.unusable_covariances, 2);
        assert!(close(c.within_1_sigma, 1.0 / 3.0, 1e-12) && close(c.within_2_sigma, 1.0 / 3.0, 1e-12));
    }
}
