//! What the learned methods are conditioned on (`condition` in the run file): the receivers'
//! CSI always, and optionally the physics localizer's estimate of each snapshot
//! ([`Condition::Physics`]), so that a model can learn what the physics leaves open (the height,
//! which the nearly collinear stations leave ambiguous) on top of what it fixes (the
//! horizontal place). Every learned method of the run (SkySense and the learned baselines) gets
//! the same condition.
//!
//! With the physics, a snapshot's horizontal place is learned from the tracker's estimate as its
//! origin ([`skysense_learn::Frames::with_origins`]; the flight region's centre where no track
//! was alive): the learned methods predict the estimate's horizontal error, and one that has
//! learned nothing is the tracker there. The height's origin is the flight region's mid height
//! whatever the tracker says: its heights err by modes metres apart (the bounces leave a few
//! candidate heights, and a run can hold the wrong one throughout), and a model learns a height
//! worse as a correction of such an estimate than from the CSI and the estimate as inputs
//! (BENCHMARKS.md: 4.57 m with the whole estimate as origin against 3.42 m on an `ideal`
//! target). The tracker's height still enters as an input column. The physics condition of a
//! snapshot is also [`PHYSICS_CONDITION_LEN`] columns of order one, appended to every
//! receiver's row ([`skysense_learn::Frames::with_snapshot_condition`]):
//!
//! | columns | content |
//! | --- | --- |
//! | 0..3 | the tracker's smoothed position, `(p - c) / h`, with c and h the centre and half-size of the flight region of the scene it believes |
//! | 3..6 | its velocity / `SPEED_SCALE_MPS` |
//! | 6..9 | `log10` of its fit's standard deviation along x, y, z (m) / 3 (0 where the fit gave no covariance) |
//! | 9 | 1 where a track was alive, 0 where none was (the other columns are then 0) |
//!
//! The tracker runs as `physics-track` does, over runs of consecutive snapshots of one flight
//! and split with every receiver: a source corpus' flights whole, a target flight's training
//! middle and its two test ends each alone, so that no test snapshot's estimate draws on a
//! training snapshot's echoes or the other way round (with `[physics] runs = "flights"`, every
//! flight whole). No label is used, except with `runs = "anchored"`: each flight is then
//! tracked outward from its labelled snapshots, the target's the run's labels, a source's as
//! many drawn the same way (its every snapshot is labelled, but the condition must look alike
//! in both). The estimate is made
//! with every receiver, so a view of one receiver alone (the report's per-receiver rows, a
//! receiver subset's estimates) still carries what the others measured. What the tracker gave a
//! corpus is kept beside its features file (`<kind>-<i>.physics.json`), so that a run opened
//! again tracks nothing.

use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use skysense_sim::{TrackPoint, Vec3};

use super::physics::{localize_snapshots, physics_scene};
use super::{Corpus, CorpusError, RunError};
use crate::localize::{PhysicsConfig, TrackedRuns};

/// What a learned method sees of a snapshot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Condition {
    /// The receivers' CSI through the front end (always there).
    Csi,
    /// The physics localizer's estimate of the snapshot (see the module docs).
    Physics,
}

/// Columns of the physics condition per snapshot.
pub const PHYSICS_CONDITION_LEN: usize = 10;

/// The speed (m/s) that scales the track's velocity to order one.
const SPEED_SCALE_MPS: f64 = 10.0;

/// The tracker's estimate of one snapshot, as the condition uses it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Estimate {
    /// Position (m).
    position_m: [f64; 3],
    /// Velocity (m/s).
    velocity_mps: [f64; 3],
    /// The diagonal of its fit's covariance (m^2), where the fit gave one.
    variance_m2: Option<[f64; 3]>,
}

/// What the tracker's estimates of a corpus were made from: the settings, the corpus, its split
/// (the runs) and its features' training means (its content).
#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct MadeFrom {
    physics: PhysicsConfig,
    corpus: PathBuf,
    train: Vec<bool>,
    feature_mean: Vec<f32>,
    /// The labelled snapshots anchored runs start from (empty for the other runs, and in
    /// files written before anchors existed).
    #[serde(default)]
    anchors: Vec<usize>,
}

/// What the tracker gave a corpus, kept beside its features file (`cache` of
/// [`with_physics_condition`]).
#[derive(Debug, Serialize, Deserialize)]
struct Tracked {
    made_from: MadeFrom,
    /// One per snapshot, `None` where no track was alive.
    estimates: Vec<Option<Estimate>>,
}

/// `corpus` with the physics condition of every snapshot in its frames (the origins and the
/// columns of the module docs), the tracker run with `config` (its scene must be set) over the
/// runs of the module docs, anchored runs from the labelled snapshots `anchors` (ascending).
/// Its estimates are kept in the file `cache` and read from there instead where they were
/// made from the same settings, corpus, split, features and anchors.
pub fn with_physics_condition(
    config: &PhysicsConfig,
    mut corpus: Corpus,
    anchors: &[usize],
    cache: &Path,
) -> Result<Corpus, RunError> {
    let (_, scene) = physics_scene(config)?;
    let region = &scene.flight;
    let centre = (region.min + region.max) * 0.5;
    let half = ((region.max - region.min) * 0.5).max(Vec3::splat(1.0));
    let made_from = MadeFrom {
        physics: config.clone(),
        corpus: corpus.dir.clone(),
        train: corpus.frames.train.clone(),
        feature_mean: corpus.feature_mean.clone(),
        anchors: if config.runs == TrackedRuns::Anchored { anchors.to_vec() } else { Vec::new() },
    };
    let kept = std::fs::read(cache)
        .ok()
        .and_then(|bytes| serde_json::from_slice::<Tracked>(&bytes).ok())
        .filter(|kept| kept.made_from == made_from);
    let estimates = match kept {
        Some(kept) => {
            eprintln!("[run] physics condition: the tracker's estimates kept in {}", cache.display());
            kept.estimates
        }
        None => {
            eprintln!("[run] physics condition: tracking the corpus {}", corpus.dir.display());
            let tracked = Tracked { estimates: track(config, &corpus, &made_from.anchors)?, made_from };
            let text = serde_json::to_vec(&tracked).expect("plain numbers and strings");
            skysense_learn::atomic::write_bytes(cache, &text)?;
            tracked.estimates
        }
    };
    let columns: Vec<f32> = estimates
        .iter()
        .flat_map(|e| e.as_ref().map_or([0.0; PHYSICS_CONDITION_LEN], |e| condition_row(e, centre, half)))
        .collect();
    let origins: Vec<[f64; 3]> = estimates.iter().map(|e| origin(e.as_ref(), centre)).collect();
    corpus.frames = corpus
        .frames
        .with_snapshot_condition(&columns, PHYSICS_CONDITION_LEN)
        .and_then(|frames| frames.with_origins(&origins))
        .map_err(|source| CorpusError::Frames { corpus: corpus.dir.clone(), source })?;
    Ok(corpus)
}

/// The tracker's estimate of every snapshot of `corpus` (`None` where no track was alive), over
/// the runs of the module docs (anchored runs from the labelled snapshots `anchors`).
fn track(config: &PhysicsConfig, corpus: &Corpus, anchors: &[usize]) -> Result<Vec<Option<Estimate>>, RunError> {
    let n = corpus.snapshots();
    let (train, test): (Vec<usize>, Vec<usize>) = (0..n).partition(|&i| corpus.frames.train[i]);
    let everyone: Vec<usize> = (0..corpus.receivers.len()).collect();
    let bar = ProgressBar::new(n as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} snapshots tracked ({eta} left)")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let mut estimates = vec![None; n];
    let parts = match config.runs {
        TrackedRuns::Split => vec![train, test],
        TrackedRuns::Flights | TrackedRuns::Anchored => vec![(0..n).collect()],
    };
    for part in &parts {
        let found = localize_snapshots(config, corpus, part, &everyone, (false, true), (None, anchors), &bar)?;
        for (&i, point) in part.iter().zip(found.track) {
            estimates[i] = point.map(|p: TrackPoint| Estimate {
                position_m: p.position.to_array(),
                velocity_mps: p.velocity.to_array(),
                variance_m2: p.covariance_m2.map(|c| [c[(0, 0)], c[(1, 1)], c[(2, 2)]]),
            });
        }
    }
    bar.finish_and_clear();
    Ok(estimates)
}

/// The origin of a snapshot's position (m) for the tracker's `estimate` in a flight region of
/// centre `centre` (m): the estimate's horizontal place at the region's mid height (the module
/// docs), the centre where no track was alive.
fn origin(estimate: Option<&Estimate>, centre: Vec3) -> [f64; 3] {
    estimate.map_or(centre.to_array(), |e| [e.position_m[0], e.position_m[1], centre.z])
}

/// The physics condition of a snapshot the tracker placed at `estimate`, in a flight region of
/// centre `centre` and half-size `half` (m): the columns of the module docs.
fn condition_row(estimate: &Estimate, centre: Vec3, half: Vec3) -> [f32; PHYSICS_CONDITION_LEN] {
    let place = (Vec3::from_array(estimate.position_m) - centre) / half;
    let speed = Vec3::from_array(estimate.velocity_mps) / SPEED_SCALE_MPS;
    let mut row = [0f32; PHYSICS_CONDITION_LEN];
    for a in 0..3 {
        row[a] = place[a] as f32;
        row[3 + a] = speed[a] as f32;
        row[6 + a] = estimate.variance_m2.map_or(0.0, |v| log_deviation(v[a]));
    }
    row[9] = 1.0;
    row
}

/// `log10` of the standard deviation (m) of a variance `variance_m2` (m^2), over 3, within
/// +-2 (a variance that is not positive and finite gives 0).
fn log_deviation(variance_m2: f64) -> f32 {
    if !(variance_m2 > 0.0 && variance_m2.is_finite()) {
        return 0.0;
    }
    ((0.5 * variance_m2.log10()) / 3.0).clamp(-2.0, 2.0) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_estimate_becomes_its_scaled_place_speed_and_spread() {
        let (centre, half) = (Vec3::new(10.0, -20.0, 40.0), Vec3::new(50.0, 25.0, 20.0));
        let estimate = Estimate {
            position_m: [60.0, -20.0, 30.0],
            velocity_mps: [10.0, -5.0, 0.0],
            // Standard deviations 10 m, 0.1 m, and a zero variance (no spread to read).
            variance_m2: Some([100.0, 1e-2, 0.0]),
        };
        let row = condition_row(&estimate, centre, half);
        let expected = [1.0, 0.0, -0.5, 1.0, -0.5, 0.0, 1.0 / 3.0, -1.0 / 3.0, 0.0, 1.0];
        for (c, (got, want)) in row.iter().zip(expected).enumerate() {
            assert!((got - want).abs() < 1e-6, "column {c}: {got} against {want}");
        }
        let singular = Estimate { variance_m2: None, ..estimate };
        assert_eq!(condition_row(&singular, centre, half)[6..9], [0.0; 3], "no covariance: no spread");
        assert_eq!(log_deviation(1e-30), -2.0, "clamped");
        assert_eq!(log_deviation(f64::NAN), 0.0);
    }

    #[test]
    fn the_origin_takes_the_estimates_horizontal_place_at_the_regions_mid_height() {
        let centre = Vec3::new(10.0, -20.0, 40.0);
        let estimate = Estimate { position_m: [60.0, -21.5, 12.0], velocity_mps: [0.0; 3], variance_m2: None };
        assert_eq!(origin(Some(&estimate), centre), [60.0, -21.5, 40.0]);
        assert_eq!(origin(None, centre), [10.0, -20.0, 40.0], "no track: the centre");
    }
}
