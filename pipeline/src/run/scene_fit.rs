//! The scene model fitted to the target's labelled snapshots (`[physics.scene_fit]`): a digital
//! twin's survey is never exact, and the height of the roof the receivers stand on sets the
//! fringes of the UAV's echo (its bounce off that roof interferes with the direct echo), so a
//! top 0.6 m off moves the tracker's heights by metres (BENCHMARKS.md). At a labelled snapshot
//! the UAV's place is known, so the echo there tells the tops apart with nothing else unknown.
//!
//! Each named building's top is searched in turn: on a grid of `step_m` within `span_m` of its
//! surveyed top, then on a grid of `fine_step_m` within one step of the best. A candidate scores
//! the concentrated log-likelihood of the labelled snapshots' echoes under the scene with that
//! top, each echo fitted at its labelled position (one complex amplitude per receiver, the noise
//! variance per snapshot from the residual): `sum_j -n_j ln(1 - e_j)`, with `e_j` the share of
//! snapshot j's echo energy the model explains there and `n_j` its CFR entries. The best top is
//! kept where the even and the odd flights' labels, each alone, agree on it ([`fit_tops`]);
//! the target's physics (the tracker, the learned methods' physics condition, the physics
//! methods) then believes it. Only the labels the learned methods fine-tune on are used.
//!
//! With `[physics.timing] calibrate` each receiver's echo delay is fitted first
//! ([`fit_clock_offsets`]): what is left of it at the labelled snapshots, once the clock delay
//! is removed, becomes the receiver's fixed offset, so that the tops are then scored on echoes
//! whose ranges are right. With `[physics.gains] calibrate` each receiver's scale is fitted
//! next ([`fit_gain_scales`]): the amplitude of the UAV's echo at the labelled snapshots over
//! the scene's model of it, so that the gain limits compare echoes on the scene's scale.

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::Serialize;
use skysense_sim::scene::Problem;
use skysense_sim::{CancelConfig, DirectLocalizer, DpeConfig, MoverCanceller, Scene, SceneError, Simulator, Vec3};

use super::physics::physics_scene;
use super::{Corpus, RunError};
use crate::dataset::scan_scenarios;
use crate::localize::{
    echo_gains, echo_offsets, receiver_slots, scene_frames, Frame, GainConfig, PhysicsConfig, TimingConfig,
};

/// The localizer's settings for scoring a position: its coarse grid is never searched here, so
/// it is one cell.
const SCORING: DpeConfig =
    DpeConfig { grid_step_m: 1e6, padding: 1, candidates: 1, hypotheses: 1, separation_m: 0.5, iterations: 0 };

/// Per labelled snapshot, the echo CFR of every scene receiver (the tracker's frame), and the
/// labelled positions (m).
type LabelledEchoes = (Vec<Frame>, Vec<Vec3>);

/// What the fit found for one building.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopFit {
    /// The building's name.
    pub building: String,
    /// Its top in the survey (m).
    pub surveyed_m: f64,
    /// The top of the highest log-likelihood over all the labelled snapshots (m).
    pub best_m: f64,
    /// The best tops of the labelled snapshots of the even and of the odd flights alone (m;
    /// NaN where a half has none).
    pub halves_m: [f64; 2],
    /// Whether the fit was kept: both halves' best within `step_m` of `best_m`. Otherwise the
    /// survey's top stays.
    pub kept: bool,
    /// Every top tried (m) with its log-likelihood less the surveyed top's (nats), ascending
    /// in the top; tops whose scene is not valid (a station inside the building) are left out.
    pub log_likelihood: Vec<(f64, f64)>,
}

/// `config` with the tops of `config.scene_fit.buildings` fitted to the labelled snapshots
/// `labels` (indices into `corpus`, the target) and no fit left to do, and what was found per
/// building. `config` itself where it asks for no fit.
///
/// A fit is kept only where the labels of the even flights and those of the odd flights, each
/// alone, find the same top (within the first search's step): the echo carries the roof only
/// where the UAV flies above the receivers (flights level at their height have no bounce off
/// their roof), and a fit that one flight decides is not kept.
pub fn fit_tops(
    config: &PhysicsConfig,
    corpus: &Corpus,
    labels: &[usize],
) -> Result<(PhysicsConfig, Vec<TopFit>), RunError> {
    let fit = &config.scene_fit;
    let mut fitted = PhysicsConfig { scene_fit: Default::default(), ..config.clone() };
    if fit.buildings.is_empty() {
        return Ok((fitted, Vec::new()));
    }
    if labels.is_empty() {
        return Err(RunError::SceneFitWithoutLabels);
    }
    let (echoes, places) = labelled_echoes(config, corpus, labels)?;
    let odd: Vec<bool> = labels.iter().map(|&i| corpus.frames.flights[i] % 2 == 1).collect();
    let mut found = Vec::new();
    for building in &fit.buildings {
        let (_, scene) = physics_scene(&fitted)?;
        let surveyed = scene
            .buildings
            .iter()
            .find(|b| &b.name == building)
            .map(|b| b.top_m())
            .ok_or_else(|| RunError::SceneFitBuilding { building: building.clone() })?;
        // A mesh building's top cannot move: asking for its own top names it.
        moved_scene(&fitted, building, surveyed)?;
        let grid = |centre: f64, span: f64, step: f64| {
            let n = (span / step).round().max(0.0) as i64;
            (-n..=n).map(move |k| centre + k as f64 * step)
        };
        // The grid holds the surveyed top, whose scene is valid, so something is always tried.
        let mut tried = score_tops(&fitted, building, grid(surveyed, fit.span_m, fit.step_m), &echoes, &places)?;
        let coarse = best_top(&tried, |_| true);
        tried.extend(score_tops(&fitted, building, grid(coarse, fit.step_m, fit.fine_step_m), &echoes, &places)?);
        tried.sort_by(|a, b| a.0.total_cmp(&b.0));
        tried.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-9);
        let best = best_top(&tried, |_| true);
        let halves_m = [best_top(&tried, |j| !odd[j]), best_top(&tried, |j| odd[j])];
        let kept = halves_m.iter().all(|h| (h - best).abs() <= fit.step_m + 1e-9);
        // Each top's log-likelihood over all the labels, less the surveyed top's.
        let totals: Vec<(f64, f64)> = tried.iter().map(|(top, scores)| (*top, scores.iter().sum())).collect();
        let at_survey = totals.iter().min_by(|a, b| (a.0 - surveyed).abs().total_cmp(&(b.0 - surveyed).abs()));
        let reference = at_survey.map_or(0.0, |t| t.1);
        let log_likelihood: Vec<(f64, f64)> = totals.iter().map(|&(top, total)| (top, total - reference)).collect();
        let gain = log_likelihood.iter().map(|t| t.1).fold(f64::NEG_INFINITY, f64::max);
        let verdict = match kept {
            true => "kept",
            false => "not kept: the even and the odd flights do not find the same top",
        };
        eprintln!(
            "[run] scene fit: the top of {building} at {best:.2} m (surveyed {surveyed:.2} m), {gain:.1} nats over {} labelled snapshots; the even flights' {:.2} m, the odd flights' {:.2} m: {verdict}",
            labels.len(),
            halves_m[0],
            halves_m[1],
        );
        if kept {
            fitted.tops.insert(building.clone(), best);
        }
        found.push(TopFit {
            building: building.clone(),
            surveyed_m: surveyed,
            best_m: best,
            halves_m,
            kept,
            log_likelihood,
        });
    }
    Ok((fitted, found))
}

/// `config` with each receiver's fixed delay (`timing.offsets_s`) fitted to the labelled
/// snapshots `labels` (indices into `corpus`, the target) where it asks for it
/// (`timing.calibrate`), and no calibration left to do; the fitted offsets (s) by receiver. The
/// offset found is added to what the configuration already removes, so that a second
/// calibration finds nothing left. `config` itself where it asks for none.
pub fn fit_clock_offsets(
    config: &PhysicsConfig,
    corpus: &Corpus,
    labels: &[usize],
) -> Result<(PhysicsConfig, BTreeMap<String, f64>), RunError> {
    let timing = TimingConfig { calibrate: false, ..config.timing.clone() };
    let mut fitted = PhysicsConfig { timing, ..config.clone() };
    if !config.timing.calibrate {
        return Ok((fitted, BTreeMap::new()));
    }
    let mut found = BTreeMap::new();
    for (receiver, offset) in per_receiver_fit(&fitted, corpus, labels, "timing", echo_offsets)? {
        let total = fitted.timing.offsets_s.get(&receiver).copied().unwrap_or(0.0) + offset;
        eprintln!(
            "[run] clock calibration: {receiver} echoes {:.2} ns late over {} labelled snapshots; its offset is now {:.2} ns",
            offset * 1e9,
            labels.len(),
            total * 1e9
        );
        fitted.timing.offsets_s.insert(receiver.clone(), total);
        found.insert(receiver, total);
    }
    Ok((fitted, found))
}

/// `config` with each receiver's scale (`gains.scales`) fitted to the labelled snapshots
/// `labels` (indices into `corpus`, the target) where it asks for it (`gains.calibrate`), and no
/// calibration left to do; the fitted scales by receiver. The echoes are fitted without the
/// mover cancellation, whose gain limit is on the scale being found; the scale found multiplies
/// the configured one, so that a second calibration finds 1. `config` itself where it asks for
/// none.
pub fn fit_gain_scales(
    config: &PhysicsConfig,
    corpus: &Corpus,
    labels: &[usize],
) -> Result<(PhysicsConfig, BTreeMap<String, f64>), RunError> {
    let gains = GainConfig { calibrate: false, ..config.gains.clone() };
    let mut fitted = PhysicsConfig { gains, ..config.clone() };
    if !config.gains.calibrate {
        return Ok((fitted, BTreeMap::new()));
    }
    let uncancelled = PhysicsConfig { movers: CancelConfig { gain_limit: 0.0, ..fitted.movers }, ..fitted.clone() };
    let mut found = BTreeMap::new();
    for (receiver, scale) in per_receiver_fit(&uncancelled, corpus, labels, "gains", echo_gains)? {
        let total = fitted.gains.scales.get(&receiver).copied().unwrap_or(1.0) * scale;
        eprintln!(
            "[run] gain calibration: {receiver} echoes {:.2} dB over the scene's model over {} labelled snapshots; its scale is now {:.2} dB",
            20.0 * scale.log10(),
            labels.len(),
            20.0 * total.log10()
        );
        fitted.gains.scales.insert(receiver.clone(), total);
        found.insert(receiver, total);
    }
    Ok((fitted, found))
}

/// What a calibration measures per receiver of the localizer's scene in the frames of labelled
/// snapshots at their labelled places (m): [`echo_offsets`] (s), [`echo_gains`] (a ratio).
type PerReceiverMeasure = fn(&DirectLocalizer, &[Frame], &[Vec3]) -> Vec<Option<f64>>;

/// What `measure` ([`echo_offsets`], [`echo_gains`]) finds per receiver of `config`'s scene in
/// the echoes of the labelled snapshots `labels` (indices into `corpus`), by receiver name, the
/// receivers it finds nothing for left out; [`RunError::CalibrationWithoutLabels`] (naming the
/// `[physics.{setting}]` table) where there are no labels.
fn per_receiver_fit(
    config: &PhysicsConfig,
    corpus: &Corpus,
    labels: &[usize],
    setting: &'static str,
    measure: PerReceiverMeasure,
) -> Result<Vec<(String, f64)>, RunError> {
    if labels.is_empty() {
        return Err(RunError::CalibrationWithoutLabels { setting });
    }
    let (echoes, places) = labelled_echoes(config, corpus, labels)?;
    let (_, scene) = physics_scene(config)?;
    let sim = Simulator::new(&scene);
    let localizer = DirectLocalizer::new(&sim, SCORING);
    let found = measure(&localizer, &echoes, &places);
    Ok(sim
        .receivers()
        .iter()
        .zip(found)
        .filter_map(|(receiver, value)| Some((receiver.name.clone(), value?)))
        .collect())
}

/// The top of the highest log-likelihood, summed over the labelled snapshots j with `counted(j)`,
/// among `tried` (top m, per snapshot log-likelihood nats); NaN where none is counted.
fn best_top(tried: &[(f64, Vec<f64>)], counted: impl Fn(usize) -> bool) -> f64 {
    let labels = tried.first().map_or(0, |t| t.1.len());
    if !(0..labels).any(&counted) {
        return f64::NAN;
    }
    let sum = |scores: &[f64]| (0..scores.len()).filter(|&j| counted(j)).map(|j| scores[j]).sum::<f64>();
    tried.iter().map(|(top, scores)| (*top, sum(scores))).max_by(|a, b| a.1.total_cmp(&b.1)).map_or(f64::NAN, |t| t.0)
}

/// `config`'s scene with `building`'s top at `top` (m); `None` where that top puts a station
/// inside the building (or the flight region wholly inside solids), the one way a moved top
/// makes a scene invalid. A mesh or unknown building is [`RunError::SceneFitBuilding`]; any
/// other error is returned as it is.
fn moved_scene(config: &PhysicsConfig, building: &str, top: f64) -> Result<Option<Scene>, RunError> {
    let mut moved = config.clone();
    moved.tops.insert(building.to_string(), top);
    match physics_scene(&moved) {
        Ok((_, scene)) => Ok(Some(scene)),
        Err(RunError::PhysicsScene { scene, source }) => match *source {
            SceneError::Invalid { problem: Problem::InsideSolid { .. } | Problem::FlightRegionInsideSolid, .. } => {
                Ok(None)
            }
            SceneError::Invalid { problem: Problem::MeshTop | Problem::UnknownBuilding { .. }, .. } => {
                Err(RunError::SceneFitBuilding { building: building.into() })
            }
            other => Err(RunError::PhysicsScene { scene, source: Box::new(other) }),
        },
        Err(e) => Err(e),
    }
}

/// Per top of `tops` (m) whose scene is valid ([`moved_scene`]), the log-likelihood (nats) of
/// each echo frame of `echoes` at its place of `places` (m) under `config`'s scene with
/// `building`'s top there (module docs).
fn score_tops(
    config: &PhysicsConfig,
    building: &str,
    tops: impl Iterator<Item = f64>,
    echoes: &[Frame],
    places: &[Vec3],
) -> Result<Vec<(f64, Vec<f64>)>, RunError> {
    let tops: Vec<f64> = tops.collect();
    let scored: Vec<Option<(f64, Vec<f64>)>> = tops
        .par_iter()
        .map(|&top| {
            let Some(scene) = moved_scene(config, building, top)? else { return Ok(None) };
            let sim = Simulator::new(&scene);
            let localizer = DirectLocalizer::new(&sim, SCORING);
            let scores = echoes
                .iter()
                .zip(places)
                .map(|(frame, &place)| {
                    let entries = frame.iter().map(Vec::len).sum::<usize>() as f64;
                    let explained = localizer.refine_from(frame, place, 0).explained.clamp(0.0, 1.0 - 1e-12);
                    -entries * (1.0 - explained).ln()
                })
                .collect();
            Ok(Some((top, scores)))
        })
        .collect::<Result<_, RunError>>()?;
    Ok(scored.into_iter().flatten().collect())
}

/// The echo frame of every labelled snapshot `labels` of `corpus` (clutter removed as the
/// tracker's, [`scene_frames`]) and its labelled position (m), in the order of `labels`.
fn labelled_echoes(config: &PhysicsConfig, corpus: &Corpus, labels: &[usize]) -> Result<LabelledEchoes, RunError> {
    let (scene_path, scene) = physics_scene(config)?;
    let sim = Simulator::new(&scene);
    let slots = receiver_slots(&sim, &corpus.receivers)
        .map_err(|missing| RunError::PhysicsReceiver { scene: scene_path.to_path_buf(), receiver: missing.0 })?;
    let localizer = DirectLocalizer::new(&sim, SCORING);
    let canceller = config.movers.enabled().then(|| MoverCanceller::new(&sim, config.movers));
    let everyone: Vec<usize> = (0..corpus.receivers.len()).collect();
    let (mut echoes, mut offset) = (Vec::with_capacity(labels.len()), 0);
    for scenario in scan_scenarios(&corpus.dir)? {
        let channels = corpus.channels(&scenario)?;
        let count = channels[0].shape().snapshots;
        for &i in labels.iter().filter(|&&i| (offset..offset + count).contains(&i)) {
            let t = i - offset;
            echoes.extend(scene_frames(
                &localizer,
                canceller.as_ref(),
                &slots,
                &channels,
                &everyone,
                config,
                t..t + 1,
            )?);
        }
        offset += count;
    }
    let places = labels.iter().map(|&i| Vec3::from_array(corpus.positions_m[i])).collect();
    Ok((echoes, places))
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use indicatif::ProgressBar;
    use skysense_dsp::frontend::FrontEndConfig;
    use skysense_sim::Realism;

    use super::*;
    use crate::run::Stations;
    use crate::synth::{synthesize, SynthSettings};

    /// A corpus of 8 flights x 240 snapshots (about 5 s each) of the twin with its main roof's
    /// top at `top` (m), seed `seed`, on ideal hardware, and the physics settings that fit that
    /// top believing the twin's survey (13.5 m).
    fn corpus_with_main_top(dir: &Path, top: f64, seed: u64) -> (Corpus, PhysicsConfig) {
        corpus_of(dir, top, seed, Realism::ideal())
    }

    /// [`corpus_with_main_top`] with the hardware of `realism`.
    fn corpus_of(dir: &Path, top: f64, seed: u64, realism: Realism) -> (Corpus, PhysicsConfig) {
        let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes");
        let twin = scenes.join("ilmenau-twin.toml");
        let text = std::fs::read_to_string(&twin).unwrap();
        assert!(text.contains("height_m = 13.5\n"), "the twin's main roof is 13.5 m high");
        let moved = text.replace("height_m = 13.5\n", &format!("height_m = {top}\n"));
        std::fs::create_dir_all(dir.join("meshes")).unwrap();
        std::fs::copy(scenes.join("meshes/tower.obj"), dir.join("meshes/tower.obj")).unwrap();
        std::fs::write(dir.join("site.toml"), moved).unwrap();
        let synth = SynthSettings {
            flights: 8,
            seed,
            realism,
            decimate: 64,
            max_snapshots: Some(240),
            ..SynthSettings::new(dir.join("site.toml"), dir.join("corpus"))
        };
        synthesize(&synth, &ProgressBar::hidden()).unwrap();
        let frontend = FrontEndConfig::default();
        let corpus =
            Corpus::load(&synth.out, &dir.join("features.h5"), &frontend, &[], false, Stations::Distributed).unwrap();
        let config = PhysicsConfig {
            scene: Some(twin),
            scene_fit: crate::localize::SceneFitConfig { buildings: vec!["main".into()], ..Default::default() },
            ..PhysicsConfig::default()
        };
        (corpus, config)
    }

    /// Every 12th snapshot of each flight's middle (the clutter filter's window is 64
    /// snapshots: a flight much shorter than that leaves little of its echo), of the flights
    /// `flights` (of 240 snapshots each).
    fn labels(flights: std::ops::Range<usize>) -> Vec<usize> {
        flights.flat_map(|f| (24..216).step_by(12).map(move |s| f * 240 + s)).collect()
    }

    #[test]
    fn the_clock_calibration_undoes_a_wrong_offset_and_leaves_the_others() {
        // The twin's own flights on ideal hardware, with a 2 ns offset for VGH1 that is wrong:
        // the labelled echoes must take it back (a total near 0), and find nothing at the others.
        let dir = tempfile::tempdir().unwrap();
        let (corpus, config) = corpus_with_main_top(dir.path(), 13.5, 3);
        let timing = TimingConfig {
            offsets_s: [("VGH1".to_string(), 2e-9)].into_iter().collect(),
            calibrate: true,
            ..TimingConfig::default()
        };
        let config = PhysicsConfig { timing, scene_fit: Default::default(), ..config };
        let (fitted, found) = fit_clock_offsets(&config, &corpus, &labels(0..8)).unwrap();
        assert!(!fitted.timing.calibrate, "nothing is left to calibrate");
        assert_eq!(found.keys().collect::<Vec<_>>(), ["VGH0", "VGH1", "VGH2"]);
        for (receiver, total) in &found {
            assert!(total.abs() < 0.3e-9, "{receiver}: {total:e} s left");
            assert_eq!(fitted.timing.offsets_s[receiver], *total);
        }
        let asked = PhysicsConfig { timing: TimingConfig { calibrate: false, ..config.timing.clone() }, ..config };
        let (same, none) = fit_clock_offsets(&asked, &corpus, &labels(0..8)).unwrap();
        assert_eq!((&same, none.len()), (&asked, 0), "no calibration asked, none made");
        let unlabelled = PhysicsConfig { timing: TimingConfig { calibrate: true, ..TimingConfig::default() }, ..asked };
        let err = fit_clock_offsets(&unlabelled, &corpus, &[]).unwrap_err();
        assert!(matches!(err, RunError::CalibrationWithoutLabels { setting: "timing" }), "{err}");
        let offsets_s = [("VGH9".to_string(), 1e-9)].into_iter().collect();
        let typo = PhysicsConfig { timing: TimingConfig { offsets_s, ..TimingConfig::default() }, ..unlabelled };
        let err = physics_scene(&typo).unwrap_err();
        assert!(matches!(&err, RunError::UnknownReceiver { receiver, .. } if receiver == "VGH9"), "{err}");
    }

    #[test]
    fn the_gain_calibration_finds_each_receivers_fixed_gain() {
        // The same flights (seed 3) with and without receivers' fixed gains of 20 dB spread: the
        // raw CFRs' ratio is each receiver's gain, and the scales found must differ by it; on
        // the twin's own flights without it they must be near 1, the echo as the scene models it.
        let dir = tempfile::tempdir().unwrap();
        let (plain, config) = corpus_with_main_top(&dir.path().join("plain"), 13.5, 3);
        let mut realism = Realism::ideal();
        realism.impairments.gain_offset_std_db = 20.0;
        let (scaled, _) = corpus_of(&dir.path().join("scaled"), 13.5, 3, realism);
        let config = PhysicsConfig {
            gains: GainConfig { calibrate: true, ..GainConfig::default() },
            scene_fit: Default::default(),
            ..config
        };
        let (_, found_plain) = fit_gain_scales(&config, &plain, &labels(0..8)).unwrap();
        let (fitted, found) = fit_gain_scales(&config, &scaled, &labels(0..8)).unwrap();
        assert!(!fitted.gains.calibrate, "nothing is left to calibrate");
        assert_eq!(found.keys().collect::<Vec<_>>(), ["VGH0", "VGH1", "VGH2"]);
        let first = |corpus: &Corpus| -> Vec<f64> {
            let channels = corpus.channels(&scan_scenarios(&corpus.dir).unwrap()[0]).unwrap();
            channels.iter().map(|c| c.read_cfr(0..1).unwrap().iter().map(|v| f64::from(v.norm_sqr())).sum()).collect()
        };
        let gains: Vec<f64> = first(&scaled).iter().zip(first(&plain)).map(|(a, b)| (a / b).sqrt()).collect();
        for ((receiver, scale), gain) in found.iter().zip(&gains) {
            let unscaled = found_plain[receiver];
            assert!((20.0 * unscaled.log10()).abs() < 1.5, "{receiver}: the twin's own echo {unscaled} of the model's");
            let ratio = scale / unscaled;
            assert!((ratio / gain - 1.0).abs() < 1e-3, "{receiver}: found {ratio}, the receiver's gain {gain}");
        }
        assert!(gains.iter().any(|g| (20.0 * g.log10()).abs() > 3.0), "the draw has a gain to find: {gains:?}");
        let unlabelled = fit_gain_scales(&config, &scaled, &[]).unwrap_err();
        assert!(matches!(unlabelled, RunError::CalibrationWithoutLabels { setting: "gains" }), "{unlabelled}");
        let scales = [("VGH7".to_string(), 2.0)].into_iter().collect();
        let typo = PhysicsConfig { gains: GainConfig { scales, calibrate: false }, ..config };
        let err = physics_scene(&typo).unwrap_err();
        assert!(matches!(&err, RunError::UnknownReceiver { setting: "gains.scales", .. }), "{err}");
    }

    #[test]
    fn the_fit_finds_the_roof_a_corpus_was_made_with() {
        let dir = tempfile::tempdir().unwrap();
        for (i, (top, seed)) in [(14.1, 41), (13.5, 42), (12.87, 43)].into_iter().enumerate() {
            let (corpus, config) = corpus_with_main_top(&dir.path().join(i.to_string()), top, seed);
            let (fitted, found) = fit_tops(&config, &corpus, &labels(0..8)).unwrap();
            assert_eq!(fitted.scene_fit.buildings, Vec::<String>::new(), "nothing is left to fit");
            let found = &found[0];
            assert!((found.surveyed_m - 13.5).abs() < 1e-9);
            assert!((found.best_m - top).abs() <= 0.025, "made with {top} m, fitted {} m", found.best_m);
            // What the target's physics believes: the fit where kept, else the survey.
            let believed = fitted.tops.get("main").copied().unwrap_or(found.surveyed_m);
            assert!((believed - top).abs() <= 0.025, "made with {top} m, believed {believed} m ({found:?})");
            assert_eq!(fitted.tops.contains_key("main"), found.kept);
            if i == 0 {
                // The labels of one flight alone leave the odd flights' half empty: the survey stays.
                let (fitted, found) = fit_tops(&config, &corpus, &labels(0..1)).unwrap();
                assert!(!found[0].kept && found[0].halves_m[1].is_nan(), "{:?}", found[0]);
                assert!(fitted.tops.is_empty());
                // A mesh building's top does not move, and an unknown name is no building.
                for name in ["tower", "annex"] {
                    let mut asked = config.clone();
                    asked.scene_fit.buildings = vec![name.into()];
                    let err = fit_tops(&asked, &corpus, &labels(0..8)).unwrap_err();
                    assert!(matches!(err, RunError::SceneFitBuilding { ref building } if building == name), "{err}");
                }
            }
        }
    }
}
