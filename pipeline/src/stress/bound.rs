//! The bound column of a setting: the delay-only multistatic CRB (`skysense_sim::bound`) at each
//! test position for the receivers that take part, with each receiver's single-snapshot echo SNR
//! from the test scene's simulator (true geometry), summarized as the RMS over the test positions
//! of the per-position RMSE bound, `sqrt(mean_i rmse_i^2)` (m), over the positions where it is
//! finite; the others are counted as unbounded.

use serde::Serialize;
use skysense_sim::bound::echo_snr;
use skysense_sim::{simulator_crb, Axes, Simulator, TargetState, Vec3};

use super::StressError;

/// The bound over a setting's test positions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BoundSummary {
    /// RMS of the per-position RMSE bound over the bounded positions (m); `None` if none is.
    pub rmse_m: Option<f64>,
    /// Test positions where the Fisher information is singular.
    pub unbounded: usize,
    /// Test positions.
    pub positions: usize,
}

/// The bound of `receivers` (scene indices) over `positions` (m) in `sim`'s scene; with
/// `dropout = Some((m, missing))`, receiver m takes no part at the positions i with `missing[i]`.
pub fn bound_over(
    sim: &Simulator,
    receivers: &[usize],
    positions: &[[f64; 3]],
    dropout: Option<(usize, &[bool])>,
) -> Result<BoundSummary, StressError> {
    let (mut sum, mut bounded, mut unbounded) = (0.0, 0usize, 0usize);
    let without: Vec<usize> = receivers.iter().copied().filter(|&r| Some(r) != dropout.map(|d| d.0)).collect();
    for (i, p) in positions.iter().enumerate() {
        let receivers = if dropout.is_some_and(|(_, missing)| missing[i]) { &without } else { receivers };
        let state = TargetState { position: Vec3::new(p[0], p[1], p[2]), velocity: Vec3::ZERO };
        let snr = receivers.iter().map(|&m| echo_snr(sim, m, &state, 1)).collect::<Result<Vec<_>, _>>()?;
        match simulator_crb(sim, state.position, receivers, &snr, Axes::Full3d)?.rmse_m() {
            Some(r) => {
                sum += r * r;
                bounded += 1;
            }
            None => unbounded += 1,
        }
    }
    let rmse_m = (bounded > 0).then(|| (sum / bounded as f64).sqrt());
    Ok(BoundSummary { rmse_m, unbounded, positions: positions.len() })
}
