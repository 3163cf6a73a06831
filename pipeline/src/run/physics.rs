//! The physics localizer as methods of a run: no labels and no learning, the scene's model in
//! the loop. `physics` fits every test snapshot alone ([`DirectLocalizer::locate`], its best
//! hypothesis); `physics-track` runs the multiple-hypothesis tracker ([`Tracker`]) over each run
//! of consecutive test snapshots of a flight and keeps its smoothed estimates (offline: a run's
//! early snapshots profit from its later ones).
//!
//! The scene model is `[physics] scene`, the scene file the localizer believes (never the
//! corpus' true scene: a user has only a survey). Clutter is removed on slow time, at the
//! corpus' own snapshot rate: each receiver's CFR minus its centred moving mean over
//! `clutter_window` snapshots of the flight, so that whatever stands still (the buildings, the
//! Tx's direct path) goes whatever the model believes; a hovering UAV goes with it, and such
//! snapshots come out without a fix. A snapshot without a fix is placed at the mean labelled
//! position, so that every method is scored on the same points; the count is reported.

use std::path::PathBuf;

use num_complex::{Complex32, Complex64};
use serde::{Deserialize, Serialize};
use skysense_sim::{DirectLocalizer, DpeConfig, Scene, Simulator, Tracker, TrackerConfig};

use super::predict::ViewPrediction;
use super::{RunData, RunError};
use crate::dataset::{scan_scenarios, ChannelFile};
use crate::eval::FUSION_VIEW;

/// Settings of the physics methods in a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsRunConfig {
    /// The scene file the localizer believes (resolved against the run file's folder); the
    /// physics methods need it.
    pub scene: Option<PathBuf>,
    /// Snapshots of the centred moving mean removed from each CFR (slow-time clutter removal).
    pub clutter_window: usize,
    /// The direct localizer.
    pub localizer: DpeConfig,
    /// The tracker (`physics-track`).
    pub tracker: TrackerConfig,
}

impl Default for PhysicsRunConfig {
    fn default() -> Self {
        Self { scene: None, clutter_window: 64, localizer: DpeConfig::default(), tracker: TrackerConfig::default() }
    }
}

/// The estimates of both physics methods at some snapshots.
#[derive(Debug, Clone)]
pub struct PhysicsPrediction {
    /// `physics`: every snapshot's global fit.
    pub snapshot: ViewPrediction,
    /// `physics-track`: the tracker's smoothed estimates.
    pub track: ViewPrediction,
    /// Snapshots without a fix, per method (snapshot, track).
    pub unresolved: (usize, usize),
}

/// The physics estimates of the target's snapshots `test` (ascending) with only the receivers
/// `taking_part` (indices into the target's receivers) observing; `track` runs the tracker too
/// (else its estimates repeat the snapshot fits).
pub fn physics_prediction(
    config: &PhysicsRunConfig,
    data: &RunData,
    test: &[usize],
    taking_part: &[usize],
    track: bool,
) -> Result<PhysicsPrediction, RunError> {
    let target = &data.target;
    let scene_path = config.scene.as_ref().ok_or(RunError::NoPhysicsScene)?;
    let scene = Scene::from_file(scene_path)
        .map_err(|source| RunError::PhysicsScene { scene: scene_path.clone(), source: Box::new(source) })?;
    let sim = Simulator::new(&scene);
    // The scene's receiver index of each of the target's receivers (matched by name).
    let slots = target
        .receivers
        .iter()
        .map(|name| {
            sim.receivers()
                .iter()
                .position(|r| &r.name == name)
                .ok_or_else(|| RunError::PhysicsReceiver { scene: scene_path.clone(), receiver: name.clone() })
        })
        .collect::<Result<Vec<_>, RunError>>()?;
    let localizer = DirectLocalizer::new(&sim, config.localizer);
    let fallback = data.labelled_mean();
    let fail = |source| RunError::Physics { corpus: target.dir.clone(), source };
    let (mut snapshot, mut tracked) = (Vec::with_capacity(test.len()), Vec::with_capacity(test.len()));
    let mut unresolved = (0, 0);
    let mut offset = 0;
    let mut next = 0;
    for scenario in scan_scenarios(&target.dir)? {
        let channels = target.channels(&scenario)?;
        let (snapshots, interval_s) = (channels[0].shape().snapshots, channels[0].snapshot_interval_s());
        // Runs of consecutive test snapshots in this flight (flight-local indices).
        let mut runs: Vec<(usize, usize)> = Vec::new();
        while next < test.len() && test[next] < offset + snapshots {
            let local = test[next] - offset;
            match runs.last_mut() {
                Some((_, end)) if *end == local => *end += 1,
                _ => runs.push((local, local + 1)),
            }
            next += 1;
        }
        for (start, end) in runs {
            let echoes = slow_time_echoes(&channels, taking_part, config.clutter_window, start..end)?;
            let mut tracker = track.then(|| Tracker::new(&localizer, config.tracker));
            for per_receiver in &echoes {
                // The scene's receiver order; a receiver not observing sends zeros (it adds
                // nothing to the fits).
                let mut frame: Vec<Vec<Complex64>> = (0..sim.receivers().len())
                    .map(|rx| vec![Complex64::new(0.0, 0.0); localizer.entries(rx)])
                    .collect();
                for (slot, y) in slots.iter().zip(per_receiver).filter(|(_, y)| !y.is_empty()) {
                    frame[*slot] = y.clone();
                }
                let fit = match localizer.locate(&frame) {
                    Ok(h) => h.first().map(|h| h.position),
                    Err(skysense_sim::DpeError::NoFix(_)) => None,
                    Err(e) => return Err(fail(e)),
                };
                snapshot.push(fit.map_or(fallback, |p| [p.x, p.y, p.z]));
                unresolved.0 += usize::from(fit.is_none());
                if let Some(tracker) = tracker.as_mut() {
                    match tracker.update(interval_s, &frame) {
                        Ok(_) | Err(skysense_sim::DpeError::NoFix(_)) => {}
                        Err(e) => return Err(fail(e)),
                    }
                }
            }
            match tracker {
                Some(tracker) => {
                    for point in tracker.smoothed() {
                        tracked.push(point.as_ref().map_or(fallback, |p| [p.position.x, p.position.y, p.position.z]));
                        unresolved.1 += usize::from(point.is_none());
                    }
                }
                None => tracked.extend_from_slice(&snapshot[snapshot.len() - (end - start)..]),
            }
        }
        offset += snapshots;
    }
    if offset != target.snapshots() || snapshot.len() != test.len() {
        return Err(RunError::CorpusChanged {
            corpus: target.dir.clone(),
            found: offset,
            expected: target.snapshots(),
        });
    }
    let view = |positions| ViewPrediction { view: FUSION_VIEW.into(), steps: None, positions, uncertainty: None };
    Ok(PhysicsPrediction { snapshot: view(snapshot), track: view(tracked), unresolved })
}

/// Per snapshot of `range` (flight-local), the echo CFR of every receiver of `channels` taking
/// part (empty for the others): the CFR minus its centred moving mean over `window` snapshots
/// of the flight (fewer at the flight's ends).
fn slow_time_echoes(
    channels: &[ChannelFile],
    taking_part: &[usize],
    window: usize,
    range: std::ops::Range<usize>,
) -> Result<Vec<Vec<Vec<Complex64>>>, RunError> {
    let snapshots = channels[0].shape().snapshots;
    let half = window.max(1) / 2;
    let (lo, hi) = (range.start.saturating_sub(half), (range.end + half).min(snapshots));
    let mut out = vec![vec![Vec::new(); channels.len()]; range.len()];
    for (m, channel) in channels.iter().enumerate() {
        if !taking_part.contains(&m) {
            continue;
        }
        let width = channel.shape().per_snapshot();
        let cfr: Vec<Complex32> = channel.read_cfr(lo..hi)?;
        // Prefix sums over slow time, per entry.
        let mut prefix = vec![Complex64::new(0.0, 0.0); (hi - lo + 1) * width];
        for s in 0..hi - lo {
            for e in 0..width {
                let v = cfr[s * width + e];
                prefix[(s + 1) * width + e] = prefix[s * width + e] + Complex64::new(v.re.into(), v.im.into());
            }
        }
        for (i, t) in range.clone().enumerate() {
            let (a, b) = (t.saturating_sub(half).max(lo) - lo, (t + half + 1).min(hi) - lo);
            let count = (b - a) as f64;
            let row = t - lo;
            out[i][m] = (0..width)
                .map(|e| {
                    let mean = (prefix[b * width + e] - prefix[a * width + e]) / count;
                    let v = cfr[row * width + e];
                    Complex64::new(v.re.into(), v.im.into()) - mean
                })
                .collect();
        }
    }
    Ok(out)
}
