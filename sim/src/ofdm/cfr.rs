//! CFR synthesis by phasor recurrence: per path, the ramp `exp(-j 2 pi f_k tau)` is advanced by
//! complex multiplication instead of evaluating sin/cos per subcarrier.
//!
//! Eight f32 lanes hold the phasors of eight consecutive subcarriers and advance by the step
//! to the power 8; every [`ANCHOR`] subcarriers they are re-derived from an f64 master
//! phasor, which bounds the f32 rounding drift to about 1e-6 relative. Per path this costs two
//! sin/cos evaluations (start and step), whatever K.

use num_complex::{Complex32, Complex64};

use super::Cfr;
use crate::antenna::Array;
use crate::paths::Path;

const LANES: usize = 8;

/// Subcarriers between re-anchorings of the f32 lanes on the f64 master phasor.
pub const ANCHOR: usize = 64;

/// Adds `coefficients[pair] * exp(-j 2 pi f_k delay_s)` for every subcarrier k to each port
/// pair's samples of `cfr`, with `f_k = (k - K/2) * spacing_hz`. `coefficients` has one entry
/// per port pair in `H[t][r]` order (length N_tx * N_rx).
pub fn add_phase_ramp(cfr: &mut Cfr, coefficients: &[Complex64], delay_s: f64, spacing_hz: f64) {
    let k_total = cfr.num_subcarriers;
    let omega = -2.0 * std::f64::consts::PI * spacing_hz * delay_s;
    let step = Complex64::from_polar(1.0, omega);
    let start = Complex64::from_polar(1.0, -omega * (k_total / 2) as f64);
    let mut powers = [Complex64::new(1.0, 0.0); LANES];
    for j in 1..LANES {
        powers[j] = powers[j - 1] * step;
    }
    let step_lanes = powers[LANES - 1] * step;
    let step_anchor = (0..ANCHOR / LANES).fold(Complex64::new(1.0, 0.0), |acc, _| acc * step_lanes);
    let step32 = Complex32::new(step_lanes.re as f32, step_lanes.im as f32);
    let coefs: Vec<Complex32> = coefficients.iter().map(|c| Complex32::new(c.re as f32, c.im as f32)).collect();
    let mut master = start;
    let mut k0 = 0;
    while k0 < k_total {
        let mut re = [0f32; LANES];
        let mut im = [0f32; LANES];
        for j in 0..LANES {
            let p = master * powers[j];
            re[j] = p.re as f32;
            im[j] = p.im as f32;
        }
        let end = (k0 + ANCHOR).min(k_total);
        let mut k = k0;
        while k < end {
            let n = (end - k).min(LANES);
            for (pair, c) in coefs.iter().enumerate() {
                let out = &mut cfr.data[pair * k_total + k..pair * k_total + k + n];
                if let Ok(block) = <&mut [Complex32; LANES]>::try_from(&mut *out) {
                    accumulate(block, *c, &re, &im);
                } else {
                    for (j, h) in out.iter_mut().enumerate() {
                        h.re += c.re * re[j] - c.im * im[j];
                        h.im += c.re * im[j] + c.im * re[j];
                    }
                }
            }
            for j in 0..LANES {
                let (r, i) = (re[j], im[j]);
                re[j] = r * step32.re - i * step32.im;
                im[j] = r * step32.im + i * step32.re;
            }
            k += n;
        }
        master *= step_anchor;
        k0 = end;
    }
}

/// `block[j] += c * (re[j] + j im[j])` on a full block, in a shape the compiler vectorizes.
#[inline(always)]
fn accumulate(block: &mut [Complex32; LANES], c: Complex32, re: &[f32; LANES], im: &[f32; LANES]) {
    for j in 0..LANES {
        block[j].re += c.re * re[j] - c.im * im[j];
        block[j].im += c.re * im[j] + c.im * re[j];
    }
}

/// Adds every path to `cfr`: port pair (t, r) gets `a_p * a_rx[r](arrival) * a_tx[t](departure)`
/// times the path's phase ramp. `cfr` must have shape (`tx.len()`, `rx.len()`, K).
pub fn add_paths(cfr: &mut Cfr, paths: &[Path], tx: &Array, rx: &Array, wavelength_m: f64, spacing_hz: f64) {
    let mut a_tx = vec![Complex64::new(0.0, 0.0); tx.len()];
    let mut a_rx = vec![Complex64::new(0.0, 0.0); rx.len()];
    let mut coefficients = vec![Complex64::new(0.0, 0.0); tx.len() * rx.len()];
    for path in paths {
        tx.steering(path.departure, wavelength_m, &mut a_tx);
        rx.steering(path.arrival, wavelength_m, &mut a_rx);
        for (t, at) in a_tx.iter().enumerate() {
            for (r, ar) in a_rx.iter().enumerate() {
                coefficients[t * rx.len() + r] = path.gain * at * ar;
            }
        }
        add_phase_ramp(cfr, &coefficients, path.delay_s, spacing_hz);
    }
}
