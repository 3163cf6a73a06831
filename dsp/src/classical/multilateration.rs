//! The position that best explains M bistatic ranges: each range rho_m = |p - tx| + |p - rx_m|
//! puts p on an ellipsoid with foci Tx and Rx_m; Gauss-Newton least squares over p, with an
//! optional height prior, and a conditioning check that reports a coordinate the geometry
//! cannot resolve instead of returning a number for it.

use nalgebra::{DMatrix, DVector, Vector3};
use serde::{Deserialize, Serialize};

/// Settings of the solver.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverConfig {
    /// Height (z, m) of the starting point, and of the prior when it is used.
    pub start_height_m: f64,
    /// Standard deviation of the height prior, m, relative to a range error of 1 m (`None`: no
    /// prior; an ill-conditioned geometry is then reported as degenerate).
    pub height_prior_std_m: Option<f64>,
    /// Largest condition number sigma_max / sigma_min of the range Jacobian accepted as
    /// resolving all three coordinates.
    pub max_condition: f64,
    /// Gauss-Newton iterations at most.
    pub max_iterations: usize,
    /// Stop when the update is shorter than this, m.
    pub tolerance_m: f64,
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            start_height_m: 30.0,
            height_prior_std_m: None,
            max_condition: 1e4,
            max_iterations: 100,
            tolerance_m: 1e-9,
        }
    }
}

/// A solved position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fix {
    /// Position (x East, y North, z Up), m.
    pub position: Vector3<f64>,
    /// RMS of the range residuals at the solution, m.
    pub residual_rms_m: f64,
    /// Condition number of the range Jacobian at the solution (without the prior).
    pub condition: f64,
    /// Whether the height came from the prior because the ranges alone could not fix it.
    pub height_from_prior: bool,
    /// Gauss-Newton iterations taken.
    pub iterations: usize,
}

/// Why no position was returned.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Degenerate {
    /// The geometry cannot resolve the coordinate along `direction` (unit vector, the Jacobian's
    /// weakest singular direction): fewer than three usable ranges, or ellipsoids that are
    /// (nearly) tangent there.
    #[error("degenerate geometry: the ranges cannot resolve the position along {direction:?} (condition number {condition:.3e}, {ranges} ranges)")]
    Unresolved {
        /// The unresolved direction (x, y, z), unit length.
        direction: [f64; 3],
        /// sigma_max / sigma_min of the range Jacobian (infinite when rank deficient).
        condition: f64,
        /// Number of ranges used.
        ranges: usize,
    },
    /// Gauss-Newton did not settle.
    #[error("Gauss-Newton did not converge in {iterations} iterations (residual RMS {residual_rms_m:.3} m)")]
    NoConvergence {
        /// Iterations run.
        iterations: usize,
        /// Residual RMS at the last iterate, m.
        residual_rms_m: f64,
    },
}

/// Bistatic ranges of `p` and their Jacobian [M, 3] (rows: unit vectors Tx -> p plus Rx_m -> p).
fn ranges_and_jacobian(p: &Vector3<f64>, tx: &Vector3<f64>, rxs: &[Vector3<f64>]) -> (DVector<f64>, DMatrix<f64>) {
    let m = rxs.len();
    let mut r = DVector::zeros(m);
    let mut j = DMatrix::zeros(m, 3);
    let (dt, ut) = ((p - tx).norm(), (p - tx).normalize());
    for (i, rx) in rxs.iter().enumerate() {
        let dr = (p - rx).norm();
        r[i] = dt + dr;
        let row = ut + (p - rx) / dr;
        j.row_mut(i).copy_from(&row.transpose());
    }
    (r, j)
}

/// Condition number and weakest right-singular direction of `j` [M, 3] (padded with zero rows
/// when M < 3, so a rank-deficient Jacobian has an infinite condition number).
fn conditioning(j: &DMatrix<f64>) -> (f64, [f64; 3]) {
    let mut padded = DMatrix::zeros(j.nrows().max(3), 3);
    padded.view_mut((0, 0), (j.nrows(), 3)).copy_from(j);
    let svd = padded.svd(false, true);
    let smax = svd.singular_values.max();
    let (imin, smin) = svd.singular_values.argmin();
    let v =
        svd.v_t.as_ref().map(|vt| vt.row(imin).transpose()).unwrap_or_else(|| DVector::from_vec(vec![0.0, 0.0, 1.0]));
    let cond = if smin > 0.0 { smax / smin } else { f64::INFINITY };
    (cond, [v[0], v[1], v[2]])
}

/// Gauss-Newton on the stacked residuals (ranges, then the prior row when `prior` is set).
fn gauss_newton(
    tx: &Vector3<f64>,
    rxs: &[Vector3<f64>],
    ranges: &[f64],
    start: Vector3<f64>,
    prior: Option<(f64, f64)>,
    cfg: &SolverConfig,
) -> Result<(Vector3<f64>, usize), Degenerate> {
    let rho = DVector::from_column_slice(ranges);
    let cost = |p: &Vector3<f64>| {
        let (r, _) = ranges_and_jacobian(p, tx, rxs);
        let mut c = (r - &rho).norm_squared();
        if let Some((z0, s)) = prior {
            c += ((p.z - z0) / s).powi(2);
        }
        c
    };
    let mut p = start;
    for it in 1..=cfg.max_iterations {
        let (r, j) = ranges_and_jacobian(&p, tx, rxs);
        let mut res = &rho - r;
        let mut jac = j;
        if let Some((z0, s)) = prior {
            let (rows, len) = (jac.nrows(), res.len());
            jac = jac.insert_row(rows, 0.0);
            jac[(rows, 2)] = 1.0 / s;
            res = res.insert_row(len, (z0 - p.z) / s);
        }
        // The range residuals' RMS at this iterate (the prior row, if any, is the last).
        let residual_rms_m = (res.rows(0, ranges.len()).norm_squared() / ranges.len() as f64).sqrt();
        // Least-squares step by SVD (minimum norm where the Jacobian is rank deficient).
        let step = jac
            .svd(true, true)
            .solve(&res, 1e-12)
            .map_err(|_| Degenerate::NoConvergence { iterations: it, residual_rms_m })?;
        let mut delta = Vector3::new(step[0], step[1], step[2]);
        // Halve the step until the cost does not grow.
        let c0 = cost(&p);
        while cost(&(p + delta)) > c0 && delta.norm() > cfg.tolerance_m {
            delta *= 0.5;
        }
        p += delta;
        if delta.norm() <= cfg.tolerance_m {
            return Ok((p, it));
        }
    }
    let (r, _) = ranges_and_jacobian(&p, tx, rxs);
    Err(Degenerate::NoConvergence {
        iterations: cfg.max_iterations,
        residual_rms_m: ((r - rho).norm_squared() / ranges.len() as f64).sqrt(),
    })
}

/// Solves for the position explaining the bistatic `ranges` (m) between transmitter `tx` and
/// receivers `rxs` (one range per receiver, m). Starts above the receivers' centroid at
/// `start_height_m`. Without a height prior an ill-conditioned or rank-deficient Jacobian at the
/// solution is [`Degenerate::Unresolved`]; with one, the prior fixes the height there (and the
/// fix says so), and only a geometry that the prior cannot rescue is degenerate.
pub fn multilaterate(
    tx: &Vector3<f64>,
    rxs: &[Vector3<f64>],
    ranges: &[f64],
    cfg: &SolverConfig,
) -> Result<Fix, Degenerate> {
    assert_eq!(rxs.len(), ranges.len(), "one range per receiver");
    if ranges.is_empty() {
        // No receiver detected the echo: nothing is resolved (the direction is nominal).
        return Err(Degenerate::Unresolved { direction: [0.0, 0.0, 1.0], condition: f64::INFINITY, ranges: 0 });
    }
    let centroid = rxs.iter().fold(*tx, |a, b| a + b) / (rxs.len() + 1) as f64;
    let start = Vector3::new(centroid.x, centroid.y, cfg.start_height_m);
    let rms = |p: &Vector3<f64>| {
        let (r, _) = ranges_and_jacobian(p, tx, rxs);
        ((r - DVector::from_column_slice(ranges)).norm_squared() / ranges.len().max(1) as f64).sqrt()
    };
    let unresolved =
        |condition: f64, direction: [f64; 3]| Degenerate::Unresolved { direction, condition, ranges: ranges.len() };
    let (p, iterations) = gauss_newton(tx, rxs, ranges, start, None, cfg)?;
    let (condition, direction) = conditioning(&ranges_and_jacobian(&p, tx, rxs).1);
    if condition <= cfg.max_condition {
        return Ok(Fix { position: p, residual_rms_m: rms(&p), condition, height_from_prior: false, iterations });
    }
    let Some(s) = cfg.height_prior_std_m else {
        return Err(unresolved(condition, direction));
    };
    let (p, iterations) = gauss_newton(tx, rxs, ranges, start, Some((cfg.start_height_m, s)), cfg)?;
    let mut j = ranges_and_jacobian(&p, tx, rxs).1;
    let rows = j.nrows();
    j = j.insert_row(rows, 0.0);
    j[(rows, 2)] = 1.0 / s;
    let (with_prior, weakest) = conditioning(&j);
    if with_prior > cfg.max_condition {
        return Err(unresolved(with_prior, weakest));
    }
    Ok(Fix { position: p, residual_rms_m: rms(&p), condition, height_from_prior: true, iterations })
}
