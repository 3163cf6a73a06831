//! The physics localizer as methods of a run: no labels and no learning, the scene's model in
//! the loop ([`crate::localize`]). `physics` fits every test snapshot alone (the global fit's
//! best hypothesis); `physics-track` runs the multiple-hypothesis tracker over each run of
//! consecutive test snapshots of a flight (or over each flight whole, `[physics] runs =
//! "flights"`) and keeps its smoothed estimates (offline: a run's early snapshots profit from
//! its later ones).
//!
//! The scene model is `[physics] scene`, the scene file the localizer believes (never the
//! corpus' true scene: a user has only a survey). A snapshot without a fix is placed at the
//! mean labelled position, so that every method is scored on the same points; the count is
//! reported. [`localize_snapshots`] runs the localizer over any snapshots of any corpus of the
//! run, for these methods and for the learned methods' physics condition
//! ([`super::condition`]).

use std::ops::Range;
use std::path::Path;

use indicatif::ProgressBar;
use nalgebra::Matrix3;
use skysense_learn::Spread;
use skysense_sim::{DirectLocalizer, Hypothesis, MoverCanceller, PositionPrior, Scene, Simulator, TrackPoint, Vec3};

use super::predict::ViewPrediction;
use super::{Corpus, RunData, RunError};
use crate::dataset::scan_scenarios;
use crate::eval::FUSION_VIEW;
use crate::localize::{
    anchored_runs, localize, receiver_slots, scene_frames, AnchoredRun, Localization, PhysicsConfig, TrackedRuns,
    ANCHOR_STD_M,
};

/// The covariance of a tracked snapshot whose fit gave none (or that no track reached): not
/// finite, so calibration counts it as unusable.
const UNUSABLE: [[f64; 3]; 3] = [[f64::NAN; 3]; 3];

/// The estimates of the physics methods at some snapshots.
#[derive(Debug, Clone)]
pub struct PhysicsPrediction {
    /// `physics`: every snapshot's global fit, where asked for.
    pub snapshot: Option<ViewPrediction>,
    /// The tracker's smoothed estimates, where asked for, with the covariance of each
    /// snapshot's fit (the bound at the fit, m^2) as its uncertainty.
    pub track: Option<ViewPrediction>,
    /// Snapshots without a fix, per output (snapshot, track).
    pub unresolved: (usize, usize),
}

/// The physics estimates of the target's snapshots `test` (ascending) with only the receivers
/// `taking_part` (indices into the target's receivers) observing: every snapshot's global fit
/// where `snapshot_fits`, the tracker's estimates where `track`, with `priors` (one per test
/// snapshot: a posterior's mean and covariance, m and m^2) as its priors where given.
pub fn physics_prediction(
    config: &PhysicsConfig,
    data: &RunData,
    test: &[usize],
    taking_part: &[usize],
    (snapshot_fits, track): (bool, bool),
    priors: Option<&[Spread]>,
) -> Result<PhysicsPrediction, RunError> {
    // A snapshot whose covariance is unusable is tracked without a prior.
    let priors: Option<Vec<Option<PositionPrior>>> = priors.map(|p| {
        p.iter()
            .map(|(m, c)| PositionPrior::new(Vec3::new(m[0], m[1], m[2]), Matrix3::from_fn(|i, j| c[i][j])))
            .collect()
    });
    let found = localize_snapshots(
        config,
        &data.target,
        test,
        taking_part,
        (snapshot_fits, track),
        (priors.as_deref(), &data.labels),
        &ProgressBar::hidden(),
    )?;
    let fallback = data.labelled_mean();
    let place = |p: Vec3| [p.x, p.y, p.z];
    let snapshot: Vec<[f64; 3]> =
        found.fixes.iter().map(|fix| fix.as_ref().map_or(fallback, |h| place(h.position))).collect();
    let tracked: Vec<([f64; 3], [[f64; 3]; 3])> = found
        .track
        .iter()
        .map(|point| {
            let position = point.as_ref().map_or(fallback, |p| place(p.position));
            let covariance = point
                .as_ref()
                .and_then(|p| p.covariance_m2)
                .map_or(UNUSABLE, |c| std::array::from_fn(|i| std::array::from_fn(|j| c[(i, j)])));
            (position, covariance)
        })
        .collect();
    let unresolved =
        (found.fixes.iter().filter(|f| f.is_none()).count(), found.track.iter().filter(|p| p.is_none()).count());
    let view = |positions, uncertainty| ViewPrediction {
        view: FUSION_VIEW.into(),
        steps: None,
        positions,
        uncertainty,
        variance_scale: None,
    };
    Ok(PhysicsPrediction {
        snapshot: snapshot_fits.then(|| view(snapshot, None)),
        track: track.then(|| view(tracked.iter().map(|(p, _)| *p).collect(), Some(tracked))),
        unresolved,
    })
}

/// The physics localizer ([`crate::localize`], the scene of `config`) over the snapshots
/// `snapshots` (ascending) of `corpus` with only the receivers `taking_part` (indices into its
/// receivers) observing: each run of consecutive snapshots of one flight is localized alone,
/// its global fits where `snapshot_fits` and its tracker where `track` (over the runs of
/// `config.runs`; `anchors`, ascending, are the labelled snapshots that
/// [`TrackedRuns::Anchored`] starts from), with `priors` (one per snapshot) where given. The
/// fixes and track points come back in the order of `snapshots` (empty where not asked for);
/// `progress` counts the snapshots done.
pub fn localize_snapshots(
    config: &PhysicsConfig,
    corpus: &Corpus,
    snapshots: &[usize],
    taking_part: &[usize],
    (snapshot_fits, track): (bool, bool),
    (priors, anchors): (Option<&[Option<PositionPrior>]>, &[usize]),
    progress: &ProgressBar,
) -> Result<Localization, RunError> {
    let (scene_path, scene) = physics_scene(config)?;
    let sim = Simulator::new(&scene);
    let slots = receiver_slots(&sim, &corpus.receivers)
        .map_err(|missing| RunError::PhysicsReceiver { scene: scene_path.to_path_buf(), receiver: missing.0 })?;
    let localizer = DirectLocalizer::new(&sim, config.localizer);
    let canceller = config.movers.enabled().then(|| MoverCanceller::new(&sim, config.movers));
    let mut all = Localization { fixes: Vec::new(), track: Vec::new() };
    let (mut offset, mut next) = (0, 0);
    for scenario in scan_scenarios(&corpus.dir)? {
        let channels = corpus.channels(&scenario)?;
        let (count, interval_s) = (channels[0].shape().snapshots, channels[0].snapshot_interval_s());
        // The snapshots asked for in this flight (flight-local indices, ascending); the first
        // one's place in `snapshots` is `first`.
        let first = next;
        while next < snapshots.len() && snapshots[next] < offset + count {
            next += 1;
        }
        let wanted: Vec<usize> = snapshots[first..next].iter().map(|&s| s - offset).collect();
        let labels: Vec<usize> =
            anchors.iter().filter(|&&s| (offset..offset + count).contains(&s)).map(|&s| s - offset).collect();
        // The snapshot fits always over the asked runs; with whole flights the tracker apart.
        let whole = track && config.runs != TrackedRuns::Split;
        let anchored = config.runs == TrackedRuns::Anchored && !labels.is_empty() && !wanted.is_empty();
        let asked_runs = unanchored(tracked_runs(&wanted, count, false));
        let passes = if whole {
            let tracker_runs = if anchored {
                anchored_runs(&labels, count).into_iter().map(|r| (r.frames(), Some(r))).collect()
            } else {
                unanchored(tracked_runs(&wanted, count, true))
            };
            vec![(asked_runs, snapshot_fits, false), (tracker_runs, false, true)]
        } else {
            vec![(asked_runs, snapshot_fits, track)]
        };
        // A flight's estimates in flight order, gathered from its runs (an anchored run keeps
        // only its own part, so the runs' snapshots can overlap at the anchors).
        let mut fixes: Vec<Option<Hypothesis>> = vec![None; count];
        let mut points: Vec<Option<TrackPoint>> = vec![None; count];
        let asked = |local: usize| wanted.binary_search(&local).ok();
        for (runs, fits, tracks) in passes.into_iter().filter(|&(_, fits, tracks)| fits || tracks) {
            for (run, anchor) in runs {
                let mut frames =
                    scene_frames(&localizer, canceller.as_ref(), &slots, &channels, taking_part, config, run.clone())?;
                // A snapshot the run holds but nobody asked for has no prior and is not returned.
                let mut order: Vec<usize> = run.clone().collect();
                let mut run_priors: Option<Vec<Option<PositionPrior>>> =
                    priors.map(|p| order.iter().map(|&local| asked(local).and_then(|j| p[first + j])).collect());
                let mut kept = run.clone();
                if let Some(anchor) = anchor {
                    if anchor.backward() {
                        frames.reverse();
                        order.reverse();
                        run_priors.iter_mut().for_each(|p| p.reverse());
                    }
                    let [x, y, z] = corpus.positions_m[offset + anchor.anchor];
                    let prior = PositionPrior::new(Vec3::new(x, y, z), Matrix3::identity() * ANCHOR_STD_M.powi(2));
                    run_priors.get_or_insert_with(|| vec![None; order.len()])[0] = prior;
                    kept = anchor.kept;
                }
                let tracker = tracks.then_some(config.tracker);
                let found = localize(&localizer, fits, tracker, interval_s, &frames, run_priors.as_deref())
                    .map_err(|source| RunError::Physics { corpus: corpus.dir.clone(), source })?;
                for (k, &local) in order.iter().enumerate().filter(|(_, &l)| kept.contains(&l)) {
                    if let Some(fix) = found.fixes.get(k) {
                        fixes[local] = fix.clone();
                    }
                    if let Some(point) = found.track.get(k) {
                        points[local] = point.clone();
                    }
                }
                if tracks || !track {
                    progress.inc(kept.filter(|&local| asked(local).is_some()).count() as u64);
                }
            }
        }
        if snapshot_fits {
            all.fixes.extend(wanted.iter().map(|&local| fixes[local].clone()));
        }
        if track {
            all.track.extend(wanted.iter().map(|&local| points[local].clone()));
        }
        offset += count;
    }
    if offset != corpus.snapshots() || next != snapshots.len() {
        return Err(RunError::CorpusChanged {
            corpus: corpus.dir.clone(),
            found: offset,
            expected: corpus.snapshots(),
        });
    }
    Ok(all)
}

/// `runs` with no anchor: tracked forward from their first snapshot.
fn unanchored(runs: Vec<Range<usize>>) -> Vec<(Range<usize>, Option<AnchoredRun>)> {
    runs.into_iter().map(|r| (r, None)).collect()
}

/// The tracker's runs (flight-local ranges, ascending) over a flight of `count` snapshots of
/// which `wanted` (ascending) are asked for: the whole flight where `whole` and any is asked
/// for ([`TrackedRuns::Flights`]), else each run of consecutive wanted snapshots.
fn tracked_runs(wanted: &[usize], count: usize, whole: bool) -> Vec<Range<usize>> {
    if whole {
        return std::iter::once(0..count).filter(|_| !wanted.is_empty()).collect();
    }
    let mut runs: Vec<Range<usize>> = Vec::new();
    for &local in wanted {
        match runs.last_mut() {
            Some(run) if run.end == local => run.end += 1,
            _ => runs.push(local..local + 1),
        }
    }
    runs
}

/// The scene file of `config` and the scene read from it: the model the physics localizer
/// believes.
pub fn physics_scene(config: &PhysicsConfig) -> Result<(&Path, Scene), RunError> {
    let (path, scene) = config.scene_model().ok_or(RunError::NoPhysicsScene)?;
    let scene =
        scene.map_err(|source| RunError::PhysicsScene { scene: path.to_path_buf(), source: Box::new(source) })?;
    let named = [("timing.offsets_s", config.timing.offsets_s.keys()), ("gains.scales", config.gains.scales.keys())];
    for (setting, mut names) in named {
        if let Some(receiver) = names.find(|name| !scene.receivers.iter().any(|r| &r.name == *name)) {
            return Err(RunError::UnknownReceiver { setting, scene: path.to_path_buf(), receiver: receiver.clone() });
        }
    }
    Ok((path, scene))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracked_runs_are_the_wanted_runs_or_the_whole_flight() {
        // A flight of 10 snapshots whose ends (0, 1 and 8, 9) are asked for.
        let ends = [0, 1, 8, 9];
        assert_eq!(tracked_runs(&ends, 10, false), vec![0..2, 8..10]);
        assert_eq!(tracked_runs(&ends, 10, true), vec![0..10]);
        assert_eq!(tracked_runs(&[3, 5, 6], 10, false), vec![3..4, 5..7]);
        assert!(tracked_runs(&[], 10, true).is_empty(), "a flight nobody asked for is not tracked");
    }

    #[test]
    fn whole_and_anchored_flights_give_the_asked_snapshots_their_runs_tracks() {
        use crate::run::Stations;
        use crate::synth::{synthesize, SynthSettings};
        use skysense_dsp::frontend::FrontEndConfig;
        use skysense_sim::Realism;

        let dir = tempfile::tempdir().unwrap();
        let twin = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/ilmenau-twin.toml");
        let (flights, count, end) = (2, 40, 8);
        let synth = SynthSettings {
            flights,
            seed: 41,
            realism: Realism::ideal(),
            decimate: 64,
            max_snapshots: Some(count),
            ..SynthSettings::new(&twin, dir.path().join("corpus"))
        };
        synthesize(&synth, &ProgressBar::hidden()).unwrap();
        let features = dir.path().join("features.h5");
        let frontend = FrontEndConfig::default();
        let corpus = Corpus::load(&synth.out, &features, &frontend, &[], false, Stations::Distributed).unwrap();
        assert_eq!(corpus.snapshots(), flights * count);
        // Each flight's two ends are asked for (the shape of the test split); every other one
        // has a prior near the truth.
        let local: Vec<usize> = (0..count).filter(|&s| s < end || s >= count - end).collect();
        let asked: Vec<usize> = (0..flights).flat_map(|f| local.iter().map(move |&s| f * count + s)).collect();
        let prior = |s: usize| {
            let [x, y, z] = corpus.positions_m[s];
            let prior = PositionPrior::new(Vec3::new(x + 1.0, y, z - 1.0), Matrix3::identity() * 4.0);
            prior.filter(|_| s.is_multiple_of(2))
        };
        let priors: Vec<Option<PositionPrior>> = asked.iter().map(|&s| prior(s)).collect();
        let everyone: Vec<usize> = (0..corpus.receivers.len()).collect();
        let config = PhysicsConfig { scene: Some(twin), runs: TrackedRuns::Flights, ..PhysicsConfig::default() };
        // Two labels in the first flight, none in the second (tracked whole when anchored).
        let anchors = [20, 25];
        let found = |runs| {
            let config = PhysicsConfig { runs, ..config.clone() };
            let bar = ProgressBar::hidden();
            localize_snapshots(&config, &corpus, &asked, &everyone, (true, true), (Some(&priors), &anchors), &bar)
                .unwrap()
        };
        let (whole, split) = (found(TrackedRuns::Flights), found(TrackedRuns::Split));
        let anchored = found(TrackedRuns::Anchored);

        // The other route: `localize` over each flight's frames, with the asked snapshots'
        // priors in their places, read at the asked snapshots.
        let (_, scene) = physics_scene(&config).unwrap();
        let sim = Simulator::new(&scene);
        let slots = receiver_slots(&sim, &corpus.receivers).unwrap();
        let localizer = DirectLocalizer::new(&sim, config.localizer);
        let mut expected = Localization { fixes: Vec::new(), track: Vec::new() };
        let mut from_anchors = Vec::new();
        for (f, scenario) in scan_scenarios(&corpus.dir).unwrap().iter().enumerate() {
            let channels = corpus.channels(scenario).unwrap();
            let frames = scene_frames(&localizer, None, &slots, &channels, &everyone, &config, 0..count).unwrap();
            let placed: Vec<Option<PositionPrior>> =
                (0..count).map(|s| if local.binary_search(&s).is_ok() { prior(f * count + s) } else { None }).collect();
            let interval_s = channels[0].snapshot_interval_s();
            let flight = localize(&localizer, false, Some(config.tracker), interval_s, &frames, Some(&placed)).unwrap();
            expected.fixes.extend(local.iter().map(|&s| localizer.locate(&frames[s]).unwrap().into_iter().next()));
            expected.track.extend(local.iter().map(|&s| flight.track[s].clone()));
            if f == 1 {
                from_anchors.extend(local.iter().map(|&s| flight.track[s].clone()));
                continue;
            }
            // The first flight's ends by hand: backward in time from the first label (its
            // position the prior of the run's first frame), forward from the second.
            let label = |s: usize| {
                let [x, y, z] = corpus.positions_m[s];
                PositionPrior::new(Vec3::new(x, y, z), Matrix3::identity() * ANCHOR_STD_M.powi(2))
            };
            let backward: Vec<usize> = (0..=anchors[0]).rev().collect();
            let mut before: Vec<Option<PositionPrior>> = backward.iter().map(|&s| placed[s]).collect();
            before[0] = label(anchors[0]);
            let reversed: Vec<_> = backward.iter().map(|&s| frames[s].clone()).collect();
            let early =
                localize(&localizer, false, Some(config.tracker), interval_s, &reversed, Some(&before)).unwrap();
            let mut after: Vec<Option<PositionPrior>> = placed[anchors[1]..].to_vec();
            after[0] = label(anchors[1]);
            let forward = &frames[anchors[1]..];
            let late = localize(&localizer, false, Some(config.tracker), interval_s, forward, Some(&after)).unwrap();
            for &s in &local {
                from_anchors.push(match s < anchors[0] {
                    true => early.track[anchors[0] - s].clone(),
                    false => late.track[s - anchors[1]].clone(),
                });
            }
        }
        assert_eq!(anchored.track, from_anchors, "the ends tracked outward from the nearest labels");
        assert_eq!(anchored.fixes, expected.fixes, "anchors do not touch the snapshot fits");
        assert_ne!(anchored.track, whole.track);
        assert_eq!(whole.track, expected.track, "the tracker followed each flight whole");
        assert_eq!(whole.fixes, expected.fixes, "a snapshot's fit does not depend on its run");
        assert_eq!(split.fixes, expected.fixes);
        assert_ne!(split.track, expected.track, "tracking the ends alone gives other estimates");
    }
}
