//! The classical localizer as a method of a run: no labels and no learning. Each target flight's
//! snapshots go in time order through each receiver's clutter filter and delay estimator, then
//! multilateration; the test snapshots' fixes are kept. A test snapshot without a fix (degenerate
//! geometry, or no detection at enough receivers) is placed at the mean labelled position, so
//! that every method is scored on the same points; the count of such snapshots is reported.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::predict::ViewPrediction;
use super::{RunData, RunError};
use crate::dataset::scan_scenarios;
use crate::eval::FUSION_VIEW;
use skysense_dsp::classical::{ClassicalConfig, ClassicalLocalizer, Geometry, SolverConfig};

/// Settings of the classical method in a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClassicalRunConfig {
    /// Subcarrier spacing of the target's CFRs, Hz (the layout does not store it).
    pub subcarrier_spacing_hz: f64,
    /// The localizer (clutter filter, delay search, solver). The run's default adds a weak
    /// height prior (10 m about 30 m), since the real testbed's nearly collinear receivers leave
    /// the height unresolved.
    pub localizer: ClassicalConfig,
}

impl Default for ClassicalRunConfig {
    fn default() -> Self {
        let solver = SolverConfig { height_prior_std_m: Some(10.0), ..SolverConfig::default() };
        Self { subcarrier_spacing_hz: 62.5e3, localizer: ClassicalConfig { solver, ..ClassicalConfig::default() } }
    }
}

/// The fused classical estimates of the target's snapshots `test` (ascending), with only the
/// receivers `taking_part` (indices into the target's receivers) observing and the receivers
/// believed at `rx_positions` (m, in the target's receiver order), and how many of them had no
/// fix.
pub fn classical_prediction(
    config: &ClassicalRunConfig,
    data: &RunData,
    test: &[usize],
    taking_part: &[usize],
    rx_positions: &[[f64; 3]],
) -> Result<(ViewPrediction, usize), RunError> {
    let target = &data.target;
    let fallback = data.labelled_mean();
    let geometry = Geometry {
        tx: Vector3::from(target.tx_position),
        rxs: rx_positions.iter().map(|p| Vector3::from(*p)).collect(),
    };
    let is_test: std::collections::HashSet<usize> = test.iter().copied().collect();
    let mut positions = Vec::with_capacity(test.len());
    let mut unresolved = 0;
    let mut offset = 0;
    for scenario in scan_scenarios(&target.dir)? {
        let channels = target.channels(&scenario)?;
        let shape = channels[0].shape();
        let mut localizer = ClassicalLocalizer::new(
            &config.localizer,
            geometry.clone(),
            shape.tx_ports * shape.rx_ports,
            shape.subcarriers,
            config.subcarrier_spacing_hz,
        )
        .map_err(|source| RunError::Classical { corpus: target.dir.clone(), source })?;
        let width = shape.per_snapshot();
        const CHUNK: usize = 1024;
        for start in (0..shape.snapshots).step_by(CHUNK) {
            let end = (start + CHUNK).min(shape.snapshots);
            let cfrs = channels
                .iter()
                .map(|c| c.read_cfr(start..end).map_err(RunError::from))
                .collect::<Result<Vec<_>, RunError>>()?;
            for s in 0..end - start {
                let views: Vec<Option<&[num_complex::Complex32]>> = cfrs
                    .iter()
                    .enumerate()
                    .map(|(m, c)| taking_part.contains(&m).then(|| &c[s * width..(s + 1) * width]))
                    .collect();
                let fix = localizer.locate(&views);
                if is_test.contains(&(offset + start + s)) {
                    match fix {
                        Ok(fix) => positions.push([fix.position.x, fix.position.y, fix.position.z]),
                        Err(_) => {
                            unresolved += 1;
                            positions.push(fallback);
                        }
                    }
                }
            }
        }
        offset += shape.snapshots;
    }
    if offset != target.snapshots() || positions.len() != test.len() {
        return Err(RunError::CorpusChanged {
            corpus: target.dir.clone(),
            found: offset,
            expected: target.snapshots(),
        });
    }
    Ok((
        ViewPrediction { view: FUSION_VIEW.into(), steps: None, positions, uncertainty: None, variance_scale: None },
        unresolved,
    ))
}
