//! The physics localizer as methods of a run: no labels and no learning, the scene's model in
//! the loop ([`crate::localize`]). `physics` fits every test snapshot alone (the global fit's
//! best hypothesis); `physics-track` runs the multiple-hypothesis tracker over each run of
//! consecutive test snapshots of a flight and keeps its smoothed estimates (offline: a run's
//! early snapshots profit from its later ones).
//!
//! The scene model is `[physics] scene`, the scene file the localizer believes (never the
//! corpus' true scene: a user has only a survey). A snapshot without a fix is placed at the
//! mean labelled position, so that every method is scored on the same points; the count is
//! reported.

use skysense_sim::{DirectLocalizer, Scene, Simulator};

use super::predict::ViewPrediction;
use super::{RunData, RunError};
use crate::dataset::scan_scenarios;
use crate::eval::FUSION_VIEW;
use crate::localize::{localize, receiver_slots, scene_frames, PhysicsConfig};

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
    config: &PhysicsConfig,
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
    let slots = receiver_slots(&sim, &target.receivers)
        .map_err(|missing| RunError::PhysicsReceiver { scene: scene_path.clone(), receiver: missing.0 })?;
    let localizer = DirectLocalizer::new(&sim, config.localizer);
    let fallback = data.labelled_mean();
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
            let frames = scene_frames(&localizer, &slots, &channels, taking_part, config, start..end)?;
            let tracker = track.then_some(config.tracker);
            let found = localize(&localizer, tracker, interval_s, &frames)
                .map_err(|source| RunError::Physics { corpus: target.dir.clone(), source })?;
            let place = |p: skysense_sim::Vec3| [p.x, p.y, p.z];
            for fix in &found.fixes {
                snapshot.push(fix.as_ref().map_or(fallback, |h| place(h.position)));
                unresolved.0 += usize::from(fix.is_none());
            }
            if track {
                for point in &found.track {
                    tracked.push(point.as_ref().map_or(fallback, |p| place(p.position)));
                    unresolved.1 += usize::from(point.is_none());
                }
            } else {
                tracked.extend_from_slice(&snapshot[snapshot.len() - (end - start)..]);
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
    let view = |positions| ViewPrediction {
        view: FUSION_VIEW.into(),
        steps: None,
        positions,
        uncertainty: None,
        variance_scale: None,
    };
    Ok(PhysicsPrediction { snapshot: view(snapshot), track: view(tracked), unresolved })
}
