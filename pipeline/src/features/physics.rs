//! The features file's `Physics` group: what the physics localizer ([`crate::localize`]) measures
//! per snapshot and receiver, for a learned model to be conditioned on and for users' scripts.
//! Written where the features are made with a scene model (`skysense features --physics-scene`);
//! every flight is localized whole, its snapshots one run.
//!
//! | dataset | type, shape | content |
//! | --- | --- | --- |
//! | `Physics/Fix` | float64 (N, 3) | the global fit's position (m); NaN without a fix |
//! | `Physics/FixCovariance` | float64 (N, 3, 3) | its covariance (m^2); NaN where singular or without a fix |
//! | `Physics/FixExplained` | float64 (N,) | share of the echo energy the fit explains; NaN without a fix |
//! | `Physics/Track` | float64 (N, 3) | the tracker's smoothed position (m); NaN where no track was alive |
//! | `Physics/TrackVelocity` | float64 (N, 3) | its velocity (m/s) |
//! | `Physics/TrackCovariance` | float64 (N, 3, 3) | its covariance (m^2) |
//! | `Physics/Delays` | float64 (M, N, P) | the delays (s) of the first P UAV paths the scene predicts at the fix, ascending; NaN where fewer |
//! | `Physics/Doppler` | float64 (M, N) | the echo's Doppler (Hz) between the snapshot and the one before, wrapped into +-1/(2 dt); NaN at a flight's first snapshot and where there is no estimate to project on |
//!
//! The Doppler is measured, not predicted: with `g` the scene's CFR of the UAV's paths at the
//! snapshot's estimate (the track's, else the fix's) and `y_t` the receiver's clutter-removed
//! CFR, `arg(g^H y_t conj(g^H y_{t-1})) / (2 pi dt)`, the convention of the simulator's path
//! Doppler (`-(1/lambda) d(length)/dt`). At a decimated snapshot rate it aliases (a UAV's echo
//! reaches about 300 Hz at 3.75 GHz; 10 ms snapshots leave +-50 Hz).
//!
//! Attributes of `Physics`: `scene` (the scene file the localizer believed), `align`, `clutter_window`,
//! `timing` (text: the clock delay's reference, `none` where it was not removed), `timing_window`
//! (its smoothing window in snapshots, 0: the whole flight), `movers_gain_limit` (the mover cancellation's limit, 0 where none was cancelled),
//! `paths` (P).

use std::path::Path;

use ndarray::{Array2, Array3};
use num_complex::Complex64;
use skysense_dsp::Named;
use skysense_sim::{DirectLocalizer, MoverCanceller, Simulator, TargetState, Vec3};

use super::FeaturesError;
use crate::dataset::{write_text_attr, ChannelFile, DatasetError, InFile};
use crate::localize::{receiver_slots, scene_frames, Localization, PhysicsConfig, RunLocalizer};

/// Delays kept per receiver and snapshot (P).
pub const PHYSICS_PATHS: usize = 4;

/// Snapshots whose frames are held at a time.
const CHUNK: usize = 256;

/// The `Physics` group of a features file, read whole.
#[derive(Debug, Clone, PartialEq)]
pub struct PhysicsFeatures {
    /// The scene file the localizer believed.
    pub scene: String,
    /// Fix per snapshot (N, 3), m; NaN without one.
    pub fix: Vec<[f64; 3]>,
    /// Fix covariance per snapshot (N, 3, 3) flat, m^2.
    pub fix_covariance: Vec<f64>,
    /// Track per snapshot (N, 3), m.
    pub track: Vec<[f64; 3]>,
    /// Track covariance per snapshot (N, 3, 3) flat, m^2.
    pub track_covariance: Vec<f64>,
    /// Delays (M, N, P) flat, s.
    pub delays: Vec<f64>,
    /// Doppler (M, N) flat, Hz.
    pub doppler: Vec<f64>,
}

/// What one flight's localization gives, in the file's layout.
struct FlightPhysics {
    localization: Localization,
    /// (M, n, P) flat.
    delays: Vec<f64>,
    /// (M, n) flat.
    doppler: Vec<f64>,
}

/// Localizes every flight of `channels` (per flight, the corpus receivers' channel files) with
/// `config` and writes the `Physics` group into `file` (the file being made at `at`).
pub(super) fn write_physics(
    file: &hdf5::File,
    at: &Path,
    config: &PhysicsConfig,
    receivers: &[String],
    channels: &[Vec<ChannelFile>],
) -> Result<(), FeaturesError> {
    let (scene_path, scene) = config.scene_model().ok_or(FeaturesError::NoPhysicsScene)?;
    let scene = scene
        .map_err(|source| FeaturesError::PhysicsScene { scene: scene_path.to_path_buf(), source: Box::new(source) })?;
    let sim = Simulator::new(&scene);
    let slots = receiver_slots(&sim, receivers)
        .map_err(|source| FeaturesError::PhysicsReceiver { scene: scene_path.to_path_buf(), source })?;
    let localizer = DirectLocalizer::new(&sim, config.localizer);
    let canceller = config.movers.enabled().then(|| MoverCanceller::new(&sim, config.movers));
    let total: usize = channels.iter().map(|f| f[0].shape().snapshots).sum();
    let bar = super::progress_bar(total as u64);
    let mut flights = Vec::with_capacity(channels.len());
    for files in channels {
        flights.push(localize_flight((&localizer, canceller.as_ref()), &slots, files, config, scene_path, &bar)?);
    }
    bar.finish_and_clear();
    let m = receivers.len();
    let (mut fix, mut fix_cov) = (Array2::from_elem((total, 3), f64::NAN), Array3::from_elem((total, 3, 3), f64::NAN));
    let mut explained = vec![f64::NAN; total];
    let (mut track, mut velocity) = (Array2::from_elem((total, 3), f64::NAN), Array2::from_elem((total, 3), f64::NAN));
    let mut track_cov = Array3::from_elem((total, 3, 3), f64::NAN);
    let mut delays = Array3::from_elem((m, total, PHYSICS_PATHS), f64::NAN);
    let mut doppler = Array2::from_elem((m, total), f64::NAN);
    let mut row = 0;
    for flight in &flights {
        let n = flight.localization.fixes.len();
        for i in 0..n {
            if let Some(h) = &flight.localization.fixes[i] {
                fix.row_mut(row + i).assign(&ndarray::aview1(&h.position.to_array()));
                explained[row + i] = h.explained;
                if let Some(c) = h.covariance_m2 {
                    fix_cov
                        .slice_mut(ndarray::s![row + i, .., ..])
                        .assign(&ndarray::Array2::from_shape_fn((3, 3), |(a, b)| c[(a, b)]));
                }
            }
            if let Some(p) = flight.localization.track.get(i).and_then(Option::as_ref) {
                track.row_mut(row + i).assign(&ndarray::aview1(&p.position.to_array()));
                velocity.row_mut(row + i).assign(&ndarray::aview1(&p.velocity.to_array()));
                if let Some(c) = p.covariance_m2 {
                    track_cov
                        .slice_mut(ndarray::s![row + i, .., ..])
                        .assign(&ndarray::Array2::from_shape_fn((3, 3), |(a, b)| c[(a, b)]));
                }
            }
            for r in 0..m {
                doppler[(r, row + i)] = flight.doppler[r * n + i];
                for p in 0..PHYSICS_PATHS {
                    delays[(r, row + i, p)] = flight.delays[(r * n + i) * PHYSICS_PATHS + p];
                }
            }
        }
        row += n;
    }
    let group = file.create_group("Physics").in_file(at)?;
    write_text_attr(&group, "scene", &scene_path.display().to_string()).in_file(at)?;
    write_text_attr(&group, "align", config.align.name()).in_file(at)?;
    write_text_attr(&group, "timing", config.timing.reference.name()).in_file(at)?;
    let attributes = [
        ("clutter_window", config.clutter_window as f64),
        ("timing_window", config.timing.window as f64),
        ("movers_gain_limit", if config.movers.enabled() { config.movers.gain_limit } else { 0.0 }),
        ("paths", PHYSICS_PATHS as f64),
    ];
    for (name, value) in attributes {
        group.new_attr::<f64>().create(name).and_then(|a| a.write_scalar(&value)).in_file(at)?;
    }
    group.new_dataset_builder().with_data(&fix).create("Fix").in_file(at)?;
    group.new_dataset_builder().with_data(&fix_cov).create("FixCovariance").in_file(at)?;
    group.new_dataset_builder().with_data(&explained).create("FixExplained").in_file(at)?;
    group.new_dataset_builder().with_data(&track).create("Track").in_file(at)?;
    group.new_dataset_builder().with_data(&velocity).create("TrackVelocity").in_file(at)?;
    group.new_dataset_builder().with_data(&track_cov).create("TrackCovariance").in_file(at)?;
    group.new_dataset_builder().with_data(&delays).create("Delays").in_file(at)?;
    group.new_dataset_builder().with_data(&doppler).create("Doppler").in_file(at)?;
    Ok(())
}

/// One flight localized whole (its snapshots one run), with the delays at its fixes and the
/// Doppler measured on its echoes.
fn localize_flight(
    (localizer, canceller): (&DirectLocalizer, Option<&MoverCanceller>),
    slots: &[usize],
    files: &[ChannelFile],
    config: &PhysicsConfig,
    scene_path: &Path,
    bar: &indicatif::ProgressBar,
) -> Result<FlightPhysics, FeaturesError> {
    let sim = localizer.simulator();
    let fail = |source| FeaturesError::Physics { scene: scene_path.to_path_buf(), source };
    let (n, interval_s) = (files[0].shape().snapshots, files[0].snapshot_interval_s());
    let everyone: Vec<usize> = (0..files.len()).collect();
    let mut run = RunLocalizer::new(localizer, true, Some(config.tracker), interval_s);
    // First pass: the fits and the tracker.
    for start in (0..n).step_by(CHUNK) {
        let frames =
            scene_frames(localizer, canceller, slots, files, &everyone, config, start..(start + CHUNK).min(n))?;
        for frame in &frames {
            run.push(frame, None).map_err(fail)?;
            bar.inc(1);
        }
    }
    let localization = run.finish();
    let m = files.len();
    let mut delays = vec![f64::NAN; m * n * PHYSICS_PATHS];
    for (i, fix) in localization.fixes.iter().enumerate() {
        let Some(h) = fix else { continue };
        let paths = sim.target_paths_of_all(&TargetState { position: h.position, velocity: Vec3::ZERO });
        for (r, &slot) in slots.iter().enumerate() {
            let mut d: Vec<f64> = paths[slot].iter().map(|p| p.delay_s).collect();
            d.sort_by(f64::total_cmp);
            for (p, value) in d.into_iter().take(PHYSICS_PATHS).enumerate() {
                delays[(r * n + i) * PHYSICS_PATHS + p] = value;
            }
        }
    }
    // Second pass: the Doppler, projected on the scene's echo at each snapshot's estimate.
    let estimate = |i: usize| {
        localization
            .track
            .get(i)
            .and_then(Option::as_ref)
            .map(|p| (p.position, p.velocity))
            .or_else(|| localization.fixes[i].as_ref().map(|h| (h.position, Vec3::ZERO)))
    };
    let mut doppler = vec![f64::NAN; m * n];
    let mut previous: Option<Vec<Vec<Complex64>>> = None;
    for start in (0..n).step_by(CHUNK) {
        let frames =
            scene_frames(localizer, canceller, slots, files, &everyone, config, start..(start + CHUNK).min(n))?;
        for (offset, frame) in frames.into_iter().enumerate() {
            let i = start + offset;
            if let (Some(before), Some((position, velocity))) = (&previous, estimate(i)) {
                let paths = sim.target_paths_of_all(&TargetState { position, velocity });
                for (r, &slot) in slots.iter().enumerate() {
                    let g = sim.cfr_of_paths(slot, &paths[slot]).data;
                    let project = |y: &[Complex64]| -> Complex64 {
                        g.iter().zip(y).map(|(g, y)| Complex64::new(g.re.into(), -f64::from(g.im)) * y).sum()
                    };
                    let (now, then) = (project(&frame[slot]), project(&before[slot]));
                    let turn = now * then.conj();
                    if turn.norm() > 0.0 {
                        doppler[r * n + i] = turn.arg() / (2.0 * std::f64::consts::PI * interval_s);
                    }
                }
            }
            previous = Some(frame);
        }
    }
    Ok(FlightPhysics { localization, delays, doppler })
}

impl PhysicsFeatures {
    /// The `Physics` group of the features file `file` (at `path`) of `m` receivers and `n`
    /// snapshots, `None` where it has none.
    pub(super) fn read(file: &hdf5::File, path: &Path, m: usize, n: usize) -> Result<Option<Self>, FeaturesError> {
        if !file.link_exists("Physics") {
            return Ok(None);
        }
        let group = file.group("Physics").in_file(path)?;
        let need = |name: &str, shape: &[usize]| -> Result<Vec<f64>, FeaturesError> {
            let dataset = format!("Physics/{name}");
            if !group.link_exists(name) {
                return Err(DatasetError::MissingDataset { file: path.to_path_buf(), dataset }.into());
            }
            let data = group.dataset(name).in_file(path)?;
            if data.shape() != shape {
                let expected = format!("{shape:?}");
                return Err(DatasetError::WrongShape {
                    file: path.to_path_buf(),
                    dataset,
                    expected,
                    found: data.shape(),
                }
                .into());
            }
            Ok(data.read_raw().in_file(path)?)
        };
        let triples = |v: Vec<f64>| v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let scene = group
            .attr("scene")
            .and_then(|a| a.read_scalar::<hdf5::types::VarLenUnicode>())
            .map(|s| s.to_string())
            .unwrap_or_default();
        Ok(Some(PhysicsFeatures {
            scene,
            fix: triples(need("Fix", &[n, 3])?),
            fix_covariance: need("FixCovariance", &[n, 3, 3])?,
            track: triples(need("Track", &[n, 3])?),
            track_covariance: need("TrackCovariance", &[n, 3, 3])?,
            delays: need("Delays", &[m, n, PHYSICS_PATHS])?,
            doppler: need("Doppler", &[m, n])?,
        }))
    }
}
