//! The physics localizer over recorded flights: the scene model it believes, slow-time clutter
//! removal, every snapshot's global fit ([`DirectLocalizer::locate`]) and the tracker's smoothed
//! estimates ([`Tracker`]) over runs of consecutive snapshots. The run methods `physics` and
//! `physics-track` ([`crate::run`]) and the features file's `Physics` group
//! ([`crate::features`]) are both made here.
//!
//! Clutter is removed on slow time, at the corpus' own snapshot rate: each receiver's CFR minus
//! its centred moving mean over `clutter_window` snapshots of the flight (fewer at the flight's
//! ends), so that whatever stands still (the buildings, the Tx's direct path) goes whatever the
//! model believes; a hovering UAV goes with it, and such snapshots come out without a fix.

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};

use num_complex::{Complex32, Complex64};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use skysense_dsp::frontend::{advance, local_lines, AlignKind, Aligner, ClockEstimator, ClutterFilter, ClutterKind};
use skysense_dsp::Named;
use skysense_sim::{
    CancelConfig, DirectLocalizer, DpeConfig, DpeError, Hypothesis, MoverCanceller, PositionPrior, Scene, SceneError,
    Simulator, TargetState, TrackPoint, Tracker, TrackerConfig, Vec3,
};

use crate::dataset::{ChannelFile, DatasetError};

/// Settings of the physics localizer over recorded flights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// The scene file the localizer believes (in a run file, resolved against its folder);
    /// nothing physical is computed without it.
    pub scene: Option<PathBuf>,
    /// Removal of each receiver's clock delay, measured on the static echo against the scene's
    /// model of it, before the alignment and the clutter removal ([`TimingConfig`]).
    pub timing: TimingConfig,
    /// Each receiver's echoes put on the scene's scale ([`GainConfig`]), which the gain limits
    /// of `movers` and `tracker` compare against.
    pub gains: GainConfig,
    /// Alignment of each CFR on the static echo, before the clutter removal (against the
    /// flight's first snapshot; [`AlignKind`]).
    pub align: AlignKind,
    /// Snapshots of the centred moving mean removed from each CFR (slow-time clutter removal).
    pub clutter_window: usize,
    /// Moving clutter cancelled from the echoes before any fit ([`MoverCanceller`]; off by
    /// default).
    pub movers: CancelConfig,
    /// The direct localizer.
    pub localizer: DpeConfig,
    /// The tracker.
    pub tracker: TrackerConfig,
    /// Which snapshots the tracker follows as one run ([`TrackedRuns`]).
    pub runs: TrackedRuns,
    /// Building tops (m) that replace the scene file's, by building name
    /// ([`Scene::from_file_with_tops`]): a survey's corrections, or what a run's scene fit
    /// found for its target.
    pub tops: BTreeMap<String, f64>,
    /// The tops a run fits to its target's labelled snapshots ([`SceneFitConfig`]).
    pub scene_fit: SceneFitConfig,
}

/// Which building tops a run fits to its target's labelled snapshots, and over what heights
/// (`crate::run::scene_fit`): each building's top is searched in turn, on a grid of `step_m`
/// within `span_m` of the survey's (the scene file's, or `tops`), then on a grid of
/// `fine_step_m` about the best.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneFitConfig {
    /// Buildings whose tops are fitted, by name, in order (empty: none, the default).
    pub buildings: Vec<String>,
    /// Largest change of a top searched (m).
    pub span_m: f64,
    /// Step of the first search (m).
    pub step_m: f64,
    /// Step of the second search, within one first step either side of the first's best (m).
    pub fine_step_m: f64,
}

impl Default for SceneFitConfig {
    fn default() -> Self {
        Self { buildings: Vec::new(), span_m: 1.5, step_m: 0.05, fine_step_m: 0.01 }
    }
}

/// How each receiver's clock delay is measured and removed (`[physics.timing]`): a delay of the
/// whole CFR ([`ClockEstimator`]: the receiver's sampling clock offset from the transmitter's,
/// and its drift) moves every echo's bistatic range, 0.3 m per ns, and the UAV's height by
/// metres. Each snapshot's delay is measured on its static echo against a reference
/// ([`ClockReference`]), smoothed over slow time by a line through the `window` snapshots about
/// it ([`local_lines`]), and removed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimingConfig {
    /// What the delay is measured against (`none`, the default: it is not removed).
    pub reference: ClockReference,
    /// Snapshots of slow time over which a delay's line is fitted, centred (fewer at the
    /// flight's ends; 1: each snapshot's own measurement; 0: one line over the whole flight,
    /// an offset and a drift).
    pub window: usize,
    /// A fixed delay (s) removed from each named receiver's CFRs beside its measured one: a
    /// survey's cable delay, or what a run's calibration found ([`echo_offsets`]). In a run they
    /// are the target's: its simulated sources keep none.
    pub offsets_s: BTreeMap<String, f64>,
    /// Whether a run first fits `offsets_s` to its target's labelled snapshots
    /// ([`echo_offsets`]: the echoes' delays left there against the scene's model of the UAV's
    /// echo at the labelled places), so that a reference the scene puts off (`scene` where the
    /// static echo's strongest paths are not where the model has them; `flight`, whose offset
    /// stays) is corrected by the labels.
    pub calibrate: bool,
}

impl Default for TimingConfig {
    fn default() -> Self {
        Self { reference: ClockReference::None, window: 0, offsets_s: BTreeMap::new(), calibrate: false }
    }
}

/// How each receiver's echoes are put on the scene's scale (`[physics.gains]`): a recording's
/// CFRs are in its own units (the receiver chain's gain, the ADC's scale), while the tracker's
/// and the mover cancellation's gain limits compare an echo with the scene's model of the UAV's.
/// Each named receiver's echoes are divided by its scale after the clutter removal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct GainConfig {
    /// Each named receiver's echo amplitude over the scene's model of the UAV's echo (a ratio;
    /// 1 for a receiver not named): a survey's gain, or what a run's calibration found
    /// ([`echo_gains`]). In a run they are the target's: its simulated sources keep none.
    pub scales: BTreeMap<String, f64>,
    /// Whether a run first fits `scales` to its target's labelled snapshots ([`echo_gains`]:
    /// the median over them of the amplitude of the scene's model of the UAV's echo fitted at the
    /// labelled place), after the clock and before any gain limit applies.
    pub calibrate: bool,
}

/// The static echo a receiver's clock delay is measured against ([`TimingConfig`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockReference {
    /// Not measured: the CFRs keep their delay.
    #[default]
    None,
    /// The flight's first snapshot: the drift since it is removed, its offset stays. Nothing of
    /// the scene model enters.
    Flight,
    /// The scene's static CFR: the delay is absolute, so the echoes' delays are referred to
    /// the modelled static paths, as a bistatic radar refers them to the direct path (a fixed
    /// delay of the receiver's cables and filters goes with it). The scene's strongest static
    /// paths must be where the model puts them: on the demo's perturbed target, whose east wing
    /// stands 1.5 m from the twin's, the twin puts them 10 ns off (BENCHMARKS.md).
    Scene,
}

impl Named for ClockReference {
    const WHAT: &'static str = "clock reference";
    const ALL: &'static [Self] = &[ClockReference::None, ClockReference::Flight, ClockReference::Scene];

    /// The lowercase name used in run files and file attributes.
    fn name(self) -> &'static str {
        match self {
            ClockReference::None => "none",
            ClockReference::Flight => "flight",
            ClockReference::Scene => "scene",
        }
    }
}

/// How a corpus' snapshots are cut into the tracker's runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackedRuns {
    /// Each run of consecutive snapshots asked for alone: a target flight's two test ends and
    /// its training middle are tracked apart, so that no estimate draws on the echoes of the
    /// other split (the default).
    #[default]
    Split,
    /// Every flight whole, as a tracker flying with the UAV would see it: the test ends'
    /// estimates draw on the training middle's echoes and the other way round (offline, the
    /// smoother's future too). No label is used; the learned methods' time-truncated split
    /// keeps its labels apart as before. Only the tracker's runs change: the `physics`
    /// snapshot fits still run over the asked snapshots alone.
    Flights,
    /// Every flight whole, tracked outward from its labelled snapshots ([`anchored_runs`]):
    /// each snapshot's estimate comes from a tracker started at the labelled snapshot of its
    /// flight nearest in time, the label's position its prior ([`ANCHOR_STD_M`]), and run away
    /// from it (backward in time before it) to halfway to the next label. A test end is then
    /// reached from the training middle's label next to it, instead of by a track that has
    /// held a wrong height since the flight began (the echoes of one snapshot leave heights
    /// metres apart alike; BENCHMARKS.md). A flight without labels is tracked whole. The run's
    /// labels are used; the snapshot fits still run over the asked snapshots alone.
    Anchored,
}

/// Standard deviation (m, per axis) of a labelled position as an anchor's prior
/// ([`TrackedRuns::Anchored`]): a survey-grade fix, so that the anchor, not the echoes, decides
/// where its tracker starts.
pub const ANCHOR_STD_M: f64 = 0.1;

/// One tracker run of [`TrackedRuns::Anchored`] over a flight (flight-local snapshots): started
/// at the labelled snapshot `anchor` and run away from it over `kept` and the anchor
/// ([`AnchoredRun::frames`]), it gives the estimates of `kept`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AnchoredRun {
    /// The labelled snapshot the tracker starts at.
    pub anchor: usize,
    /// The snapshots whose estimates it gives, beside the anchor (which they start at, or end
    /// just before): those nearer its anchor than any other label (ties go to the earlier one).
    pub kept: Range<usize>,
}

impl AnchoredRun {
    /// Whether the tracker runs backward in time (the kept snapshots precede the anchor).
    pub fn backward(&self) -> bool {
        self.anchor >= self.kept.end
    }

    /// The snapshots tracked, in time order: the kept ones and the anchor (the first or,
    /// backward, the last).
    pub fn frames(&self) -> Range<usize> {
        self.kept.start.min(self.anchor)..self.kept.end.max(self.anchor + 1)
    }
}

/// The runs of [`TrackedRuns::Anchored`] over a flight of `count` snapshots with the labelled
/// snapshots `labels` (flight-local, ascending, each `< count`): backward from the first label
/// to the flight's start, forward from the last to its end, and between two labels forward
/// from the earlier to halfway and backward from the later. Every snapshot is kept by exactly
/// one run; no labels give no runs.
pub fn anchored_runs(labels: &[usize], count: usize) -> Vec<AnchoredRun> {
    let mut runs = Vec::new();
    let Some(&first) = labels.first() else { return runs };
    if first > 0 {
        runs.push(AnchoredRun { anchor: first, kept: 0..first });
    }
    for (i, &label) in labels.iter().enumerate() {
        // Forward keeps label..=middle, backward from the next label keeps the rest before it.
        let middle = labels.get(i + 1).map_or(count, |&next| label + (next - label) / 2 + 1);
        runs.push(AnchoredRun { anchor: label, kept: label..middle });
        if let Some(&next) = labels.get(i + 1).filter(|&&next| middle < next) {
            runs.push(AnchoredRun { anchor: next, kept: middle..next });
        }
    }
    runs
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            scene: None,
            timing: TimingConfig::default(),
            gains: GainConfig::default(),
            align: AlignKind::None,
            clutter_window: 64,
            movers: CancelConfig::default(),
            localizer: DpeConfig::default(),
            tracker: TrackerConfig::default(),
            runs: TrackedRuns::default(),
            tops: BTreeMap::new(),
            scene_fit: SceneFitConfig::default(),
        }
    }
}

impl PhysicsConfig {
    /// The scene model it believes: its scene file with its `tops` ([`Scene::from_file_with_tops`]);
    /// `None` without a scene file.
    pub fn scene_model(&self) -> Option<(&Path, Result<Scene, SceneError>)> {
        let path = self.scene.as_deref()?;
        Some((path, Scene::from_file_with_tops(path, &self.tops)))
    }
}

/// A corpus receiver the scene model has no receiver of that name for.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("receiver {0} is not in the scene model")]
pub struct MissingReceiver(pub String);

/// The scene's receiver index of each of `names` (a corpus' receivers), matched by name.
pub fn receiver_slots(sim: &Simulator, names: &[String]) -> Result<Vec<usize>, MissingReceiver> {
    names
        .iter()
        .map(|name| sim.receivers().iter().position(|r| &r.name == name).ok_or_else(|| MissingReceiver(name.clone())))
        .collect()
}

/// What the physics localizer makes of a run of consecutive snapshots.
#[derive(Debug, Clone)]
pub struct Localization {
    /// Per snapshot, the global fit's best hypothesis (`None`: no fix); empty where the
    /// snapshot fits were not run.
    pub fixes: Vec<Option<Hypothesis>>,
    /// Per snapshot, the tracker's smoothed estimate (`None` where no track was alive); empty
    /// where the tracker was not run.
    pub track: Vec<Option<TrackPoint>>,
}

/// The physics localizer over one run of consecutive snapshots, fed frame by frame: per frame,
/// the echo CFR of every scene receiver in the scene's order (as for
/// [`DirectLocalizer::locate`]), `interval_s` after the previous one.
pub struct RunLocalizer<'a> {
    localizer: &'a DirectLocalizer<'a>,
    snapshot_fits: bool,
    tracker: Option<Tracker<'a>>,
    interval_s: f64,
    fixes: Vec<Option<Hypothesis>>,
}

impl<'a> RunLocalizer<'a> {
    /// A run fitted with `localizer`: every frame's global fit where `snapshot_fits` (the
    /// costly part: the tracker refits its tracks locally and runs the global fit only every
    /// `spawn_every` frames), tracked with `tracker` where given.
    pub fn new(
        localizer: &'a DirectLocalizer<'a>,
        snapshot_fits: bool,
        tracker: Option<TrackerConfig>,
        interval_s: f64,
    ) -> Self {
        let tracker = tracker.map(|config| Tracker::new(localizer, config));
        RunLocalizer { localizer, snapshot_fits, tracker, interval_s, fixes: Vec::new() }
    }

    /// Takes the next frame: its global fit, and the tracker's update with the frame's `prior`
    /// (if any, [`Tracker::update_with`]).
    pub fn push(&mut self, frame: &[Vec<Complex64>], prior: Option<&PositionPrior>) -> Result<(), DpeError> {
        if self.snapshot_fits {
            self.fixes.push(match self.localizer.locate(frame) {
                Ok(h) => h.into_iter().next(),
                Err(DpeError::NoFix(_)) => None,
                Err(e) => return Err(e),
            });
        }
        if let Some(tracker) = self.tracker.as_mut() {
            match tracker.update_with(self.interval_s, frame, prior) {
                Ok(_) | Err(DpeError::NoFix(_)) => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    /// The fits and the tracker's smoothed estimates of every frame taken.
    pub fn finish(self) -> Localization {
        let track = self.tracker.map(|t| t.smoothed()).unwrap_or_default();
        Localization { fixes: self.fixes, track }
    }
}

/// [`RunLocalizer`] over the frames `frames`, all at once, with one prior per frame from
/// `priors` where given (its length is that of `frames`).
pub fn localize(
    localizer: &DirectLocalizer,
    snapshot_fits: bool,
    tracker: Option<TrackerConfig>,
    interval_s: f64,
    frames: &[Frame],
    priors: Option<&[Option<PositionPrior>]>,
) -> Result<Localization, DpeError> {
    let mut run = RunLocalizer::new(localizer, snapshot_fits, tracker, interval_s);
    for (i, frame) in frames.iter().enumerate() {
        run.push(frame, priors.and_then(|p| p.get(i)).and_then(Option::as_ref))?;
    }
    Ok(run.finish())
}

/// One snapshot's echo CFRs, one per receiver (each port pairs x subcarriers).
pub type Frame = Vec<Vec<Complex64>>;

/// The frames of a [`RunLocalizer`] for the snapshots `range` (flight-local) of one flight's channel
/// files `channels` (the corpus' receiver order), each receiver's clock delay removed by
/// `config.timing`, aligned by `config.align` and clutter removed over `config.clutter_window`
/// snapshots: the corpus receiver i goes to the scene receiver
/// `slots[i]`; a corpus receiver not `taking_part` (indices into `channels`), and a scene
/// receiver the corpus lacks, send zeros (they add nothing to the fits). With a `canceller`
/// the movers it finds in each frame are removed as well, and taken out of the slow-time
/// filter's means: the filter is linear, so its output minus the filtered estimate is the
/// filtered echo without them (the estimates of half a window either side of `range` count,
/// so those frames are made too, with the windows they have in the whole flight).
pub fn scene_frames(
    localizer: &DirectLocalizer,
    canceller: Option<&MoverCanceller>,
    slots: &[usize],
    channels: &[ChannelFile],
    taking_part: &[usize],
    config: &PhysicsConfig,
    range: Range<usize>,
) -> Result<Vec<Frame>, DatasetError> {
    let margin = if canceller.is_some() { config.clutter_window.max(1) / 2 } else { 0 };
    let snapshots = channels[0].shape().snapshots;
    let read = range.start.saturating_sub(margin)..(range.end + margin).min(snapshots);
    let echoes = slow_time_echoes(localizer, slots, channels, taking_part, config, read.clone())?;
    let receivers = localizer.simulator().receivers().len();
    let mut frames: Vec<Frame> = echoes
        .into_iter()
        .map(|per_receiver| {
            let mut frame: Frame =
                (0..receivers).map(|rx| vec![Complex64::new(0.0, 0.0); localizer.entries(rx)]).collect();
            for (slot, y) in slots.iter().zip(per_receiver).filter(|(_, y)| !y.is_empty()) {
                frame[*slot] = y;
            }
            frame
        })
        .collect();
    if let Some(canceller) = canceller {
        let movers: Vec<Frame> = frames.par_iter().map(|frame| canceller.movers(frame)).collect();
        for rx in 0..receivers {
            let width = localizer.entries(rx);
            let mut filter = ClutterFilter::new(ClutterKind::Centred, config.clutter_window, width);
            let estimate: Vec<Complex32> = movers
                .iter()
                .flat_map(|frame| frame[rx].iter().map(|v| Complex32::new(v.re as f32, v.im as f32)))
                .collect();
            let mut filtered = filter.push(estimate);
            filtered.extend(filter.finish());
            for (frame, removed) in frames.iter_mut().zip(filtered.chunks(width)) {
                frame[rx].iter_mut().zip(removed).for_each(|(y, r)| *y -= Complex64::new(r.re.into(), r.im.into()));
            }
        }
    }
    Ok(frames.drain(range.start - read.start..range.end - read.start).collect())
}

/// Per snapshot of `range` (flight-local), the echo CFR of every receiver of `channels` taking
/// part (empty for the others): the CFR without its clock delay ([`TimingConfig`]; the scene's
/// static CFR is its scene receiver's, `slots[i]`), aligned on the flight's first ([`AlignKind`]),
/// minus its centred moving mean over `config.clutter_window` snapshots of the flight
/// ([`ClutterKind::Centred`], fewer at the flight's ends), over its scale ([`GainConfig`]).
fn slow_time_echoes(
    localizer: &DirectLocalizer,
    slots: &[usize],
    channels: &[ChannelFile],
    taking_part: &[usize],
    config: &PhysicsConfig,
    range: Range<usize>,
) -> Result<Vec<Frame>, DatasetError> {
    let snapshots = channels[0].shape().snapshots;
    let window = config.clutter_window;
    let half = window.max(1) / 2;
    // Reading half a window either side of `range` gives its snapshots the windows they have
    // in the whole flight.
    let (lo, hi) = (range.start.saturating_sub(half), (range.end + half).min(snapshots));
    let mut out = vec![vec![Vec::new(); channels.len()]; range.len()];
    for (m, channel) in channels.iter().enumerate() {
        if !taking_part.contains(&m) {
            continue;
        }
        let (shape, width) = (channel.shape(), channel.shape().per_snapshot());
        let (ports, subcarriers) = (shape.tx_ports * shape.rx_ports, shape.subcarriers);
        let spacing_hz = localizer.simulator().radio().subcarrier_spacing_hz;
        let estimator = match config.timing.reference {
            ClockReference::None => None,
            ClockReference::Flight => Some(channel.read_cfr(0..1)?),
            ClockReference::Scene => Some(localizer.background(slots[m]).to_vec()),
        }
        .map(|reference| ClockEstimator::new(&reference, subcarriers, spacing_hz));
        let name = &localizer.simulator().receivers()[slots[m]].name;
        let clock = Clock {
            estimator: estimator.as_ref(),
            window: config.timing.window,
            offset_s: config.timing.offsets_s.get(name).copied().unwrap_or(0.0),
            spacing_hz,
        };
        let read = |range: Range<usize>| match clock.estimator.is_some() || clock.offset_s != 0.0 {
            true => without_clock(channel, &clock, range),
            false => channel.read_cfr(range),
        };
        let mut aligner = match config.align {
            AlignKind::None => Aligner::new(AlignKind::None, ports, subcarriers),
            kind => Aligner::with_reference(kind, ports, subcarriers, &read(0..1)?),
        };
        let mut cfr = read(lo..hi)?;
        aligner.align(&mut cfr);
        let mut filter = ClutterFilter::new(ClutterKind::Centred, window, width);
        let mut echoes = filter.push(cfr);
        echoes.extend(filter.finish());
        let inverse = 1.0 / config.gains.scales.get(name).copied().unwrap_or(1.0);
        for (i, t) in range.clone().enumerate() {
            let row = &echoes[(t - lo) * width..(t - lo + 1) * width];
            out[i][m] = row.iter().map(|v| Complex64::new(v.re.into(), v.im.into()) * inverse).collect();
        }
    }
    Ok(out)
}

/// How one receiver's clock delay is removed ([`TimingConfig`]).
struct Clock<'a> {
    /// What measures each snapshot's delay (`None`: only `offset_s` is removed).
    estimator: Option<&'a ClockEstimator>,
    /// The smoothing window (snapshots; 0: the whole flight).
    window: usize,
    /// The fixed delay removed beside the measured one (s).
    offset_s: f64,
    /// Subcarrier spacing (Hz).
    spacing_hz: f64,
}

/// The CFRs `range` (flight-local) of `channel` with the receiver's clock delay removed: each
/// snapshot's delay measured by the clock's estimator ([`ClockEstimator::delay_s`]) and smoothed
/// by the line through the `window` snapshots about it ([`local_lines`]; those of the flight
/// half a window either side of `range` are read for it), plus the clock's fixed offset.
fn without_clock(channel: &ChannelFile, clock: &Clock, range: Range<usize>) -> Result<Vec<Complex32>, DatasetError> {
    let shape = channel.shape();
    let (width, subcarriers) = (shape.per_snapshot(), shape.subcarriers);
    let window = if clock.window == 0 { 2 * shape.snapshots + 1 } else { clock.window };
    let half = if clock.estimator.is_some() { window / 2 } else { 0 };
    let (lo, hi) = (range.start.saturating_sub(half), (range.end + half).min(shape.snapshots));
    let mut cfr = channel.read_cfr(lo..hi)?;
    let lines = match clock.estimator {
        Some(estimator) => {
            let delays: Vec<Option<f64>> = cfr.par_chunks_exact(width).map(|s| estimator.delay_s(s)).collect();
            local_lines(&delays, window)
        }
        None => vec![0.0; hi - lo],
    };
    let mut kept = cfr.split_off((range.start - lo) * width);
    kept.truncate(range.len() * width);
    for (snapshot, &delay) in kept.chunks_exact_mut(width).zip(&lines[range.start - lo..]) {
        advance(snapshot, subcarriers, clock.spacing_hz, delay + clock.offset_s);
    }
    Ok(kept)
}

/// The largest offset [`echo_offsets`] seeks (s): a clock or a static reference tens of
/// nanoseconds off, short of what is left of the static echo, hundreds of nanoseconds before
/// the UAV's.
const ECHO_OFFSET_MAX_S: f64 = 25e-9;

/// Per scene receiver, the delay (s) of the UAV's echo in the frames `frames` of labelled
/// snapshots against the scene's model of it at their labelled positions `places` (m): what is
/// left of the receiver's delay once the frames' clock delay is removed, the offset a
/// [`TimingConfig`] with `calibrate` adds. Each labelled snapshot's delay is measured alone
/// ([`ClockEstimator::delay_within_s`], within [`ECHO_OFFSET_MAX_S`]) and the median taken: at a
/// few snapshots what is left of the static echo outweighs the UAV's. `None` where no labelled
/// snapshot has an echo at the receiver, or its model none there.
pub fn echo_offsets(localizer: &DirectLocalizer, frames: &[Frame], places: &[Vec3]) -> Vec<Option<f64>> {
    let sim = localizer.simulator();
    let (subcarriers, spacing_hz) = (sim.radio().num_subcarriers, sim.radio().subcarrier_spacing_hz);
    let f32s = |v: &[Complex64]| v.iter().map(|v| Complex32::new(v.re as f32, v.im as f32)).collect::<Vec<_>>();
    (0..sim.receivers().len())
        .map(|rx| {
            let delays: Vec<f64> = frames
                .iter()
                .zip(places)
                .filter_map(|(frame, &p)| {
                    let echo = &frame[rx];
                    if echo.iter().all(|v| v.norm_sqr() == 0.0) {
                        return None;
                    }
                    let state = TargetState { position: p, velocity: Vec3::ZERO };
                    let model = sim.cfr_of_paths(rx, &sim.target_paths(rx, &state)).data;
                    if model.len() != echo.len() || model.iter().all(|v| v.norm_sqr() == 0.0) {
                        return None;
                    }
                    ClockEstimator::new(&model, subcarriers, spacing_hz).delay_within_s(&f32s(echo), ECHO_OFFSET_MAX_S)
                })
                .collect();
            median(delays)
        })
        .collect()
}

/// Per scene receiver, the amplitude of the UAV's echo in the frames `frames` of labelled
/// snapshots over the scene's model of it at their labelled positions `places` (m): the scale a
/// [`GainConfig`] with `calibrate` finds, the median over the labelled snapshots of the fitted
/// amplitude `|alpha_m|` ([`Hypothesis::gains`] at the label; at a few snapshots a mover or what
/// is left of the static echo inflates it). `None` where no labelled snapshot has an echo at the
/// receiver and its model one there.
pub fn echo_gains(localizer: &DirectLocalizer, frames: &[Frame], places: &[Vec3]) -> Vec<Option<f64>> {
    let fitted: Vec<Vec<f64>> =
        frames.par_iter().zip(places).map(|(frame, &p)| localizer.refine_from(frame, p, 0).gains).collect();
    (0..localizer.simulator().receivers().len())
        .map(|rx| median(fitted.iter().map(|g| g[rx]).filter(|&g| g > 0.0).collect()))
        .collect()
}

/// The upper median of `values` (the middle one of an odd count); `None` where there are none.
fn median(mut values: Vec<f64>) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    (!values.is_empty()).then(|| values[values.len() / 2])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every snapshot kept once, by the run of the label nearest to it (ties to the earlier),
    /// each run starting at its anchor and moving away from it.
    #[test]
    fn anchored_runs_keep_every_snapshot_once_from_its_nearest_label() {
        for (labels, count) in [(vec![10, 20], 30), (vec![0], 7), (vec![6], 7), (vec![3, 4, 9], 12), (vec![5], 11)] {
            let runs = anchored_runs(&labels, count);
            let mut owner = vec![None; count];
            for run in &runs {
                let frames = run.frames();
                assert!(run.kept.start >= frames.start && run.kept.end <= frames.end);
                let start = if run.backward() { frames.end - 1 } else { frames.start };
                assert_eq!(start, run.anchor, "{labels:?}: a run starts at its anchor");
                for s in run.kept.clone() {
                    assert!(owner[s].is_none(), "{labels:?}: snapshot {s} kept twice");
                    owner[s] = Some(run.anchor);
                }
            }
            for (s, anchor) in owner.iter().enumerate() {
                let nearest = *labels.iter().min_by_key(|&&l| (l.abs_diff(s), l)).unwrap();
                assert_eq!(*anchor, Some(nearest), "{labels:?}: snapshot {s}");
            }
        }
        let runs: Vec<_> =
            anchored_runs(&[10, 20], 30).into_iter().map(|r| (r.anchor, r.frames(), r.backward(), r.kept)).collect();
        assert_eq!(
            runs,
            vec![
                (10, 0..11, true, 0..10),
                (10, 10..16, false, 10..16),
                (20, 16..21, true, 16..20),
                (20, 20..30, false, 20..30)
            ]
        );
        assert!(anchored_runs(&[], 30).is_empty());
    }

    /// The summed energy of the entry-wise differences of two runs of frames.
    fn distance(a: &[Frame], b: &[Frame]) -> f64 {
        let entries = |f: &Frame| f.iter().flatten().copied().collect::<Vec<_>>();
        a.iter()
            .zip(b)
            .map(|(a, b)| entries(a).iter().zip(entries(b)).map(|(a, b)| (a - b).norm_sqr()).sum::<f64>())
            .sum()
    }

    #[test]
    fn a_receivers_clock_delay_is_removed_on_the_static_echo() {
        use crate::dataset::scan_scenarios;
        use crate::synth::{synthesize, SynthSettings};
        use indicatif::ProgressBar;
        use skysense_sim::impairments::ImpairmentConfig;
        use skysense_sim::{Realism, Vec3};

        // One flight synthesized on ideal hardware and with a clock offset and drift per
        // receiver, in the twin without receiver noise, so that nothing but the clock tells the
        // two apart (the delay would turn the noise too). At every snapshot the scene's echo is
        // fitted locally from the true position (Gauss-Newton). A clock delay moves the fit along
        // the echo's ranges; with it removed, the fit must come back to the ideal flight's:
        // against the scene's static CFR with an offset (3 ns std) and a drift (1 ns/s), against
        // the flight's first snapshot with the drift alone. Measured at seeds 3, 5, 6 (one line
        // over each flight): within 0.000 / 0.000 / 0.011 m and 0.000 / 0.000 / 0.024 m, against
        // 0.30-0.89 m and 0.43-0.88 m as recorded (the third seed's UAV echo pulls the far
        // receiver's measurement, whose static echo is weakest).
        let dir = tempfile::tempdir().unwrap();
        let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes");
        let twin = scenes.join("ilmenau-twin.toml");
        let quiet = dir.path().join("quiet-twin.toml");
        let text = std::fs::read_to_string(&twin).unwrap();
        let thermal = "model = \"thermal\"\nnoise_figure_db = 7.0";
        assert!(text.contains(thermal), "the twin's noise, which the test takes out");
        std::fs::write(&quiet, text.replace(thermal, "model = \"none\"")).unwrap();
        std::fs::create_dir(dir.path().join("meshes")).unwrap();
        std::fs::copy(scenes.join("meshes/tower.obj"), dir.path().join("meshes/tower.obj")).unwrap();
        let sim = Simulator::new(&Scene::from_file(&twin).unwrap());
        let off = PhysicsConfig { scene: Some(twin.clone()), ..PhysicsConfig::default() };
        let localizer = DirectLocalizer::new(&sim, off.localizer);
        for seed in [3, 5, 6] {
            let corpus = |name: &str, impairments: ImpairmentConfig| {
                let synth = SynthSettings {
                    flights: 1,
                    seed,
                    realism: Realism { impairments, ..Realism::ideal() },
                    decimate: 64,
                    max_snapshots: Some(160),
                    ..SynthSettings::new(&quiet, dir.path().join(format!("{name}{seed}")))
                };
                synthesize(&synth, &ProgressBar::hidden()).unwrap();
                scan_scenarios(&synth.out).unwrap().remove(0)
            };
            let ideal = corpus("ideal", ImpairmentConfig::default());
            let truth = ideal.read_trajectory().unwrap().positions;
            // Per snapshot, the local fit from the true position (None without an echo).
            let fits = |scenario: &crate::dataset::Scenario, reference: ClockReference| -> Vec<Option<Vec3>> {
                let config = PhysicsConfig { timing: TimingConfig { reference, ..off.timing.clone() }, ..off.clone() };
                let channels = scenario.open_channels().unwrap();
                let slots = receiver_slots(&sim, &scenario.receiver_names()).unwrap();
                let everyone: Vec<usize> = (0..channels.len()).collect();
                let n = channels[0].shape().snapshots;
                let frames = scene_frames(&localizer, None, &slots, &channels, &everyone, &config, 0..n).unwrap();
                frames
                    .iter()
                    .zip(&truth)
                    .map(|(frame, p)| {
                        let p = Vec3::new(p[0], p[1], p[2]);
                        localizer.check(frame).is_ok().then(|| localizer.refine_from(frame, p, 10).position)
                    })
                    .collect()
            };
            let reference = fits(&ideal, ClockReference::None);
            // The mean distance (m) of fits from the ideal flight's, snapshot by snapshot.
            let apart = |other: &[Option<Vec3>]| {
                let d: Vec<f64> = reference
                    .iter()
                    .zip(other)
                    .filter_map(|(a, b)| Some((a.as_ref()? - b.as_ref()?).length()))
                    .collect();
                d.iter().sum::<f64>() / d.len() as f64
            };
            let drift = ImpairmentConfig { timing_drift_std_s_per_s: 1e-9, ..ImpairmentConfig::default() };
            let clocks = ImpairmentConfig { timing_offset_std_s: 3e-9, ..drift };
            for (what, clock, impairments) in
                [("scene", ClockReference::Scene, clocks), ("flight", ClockReference::Flight, drift)]
            {
                let delayed = corpus(what, impairments);
                let (removed, recorded) = (apart(&fits(&delayed, clock)), apart(&fits(&delayed, ClockReference::None)));
                eprintln!("seed {seed}, against the {what}: fits {removed:.3} m from the ideal flight's with the clock delay removed, {recorded:.3} m as recorded");
                assert!(removed < 0.1, "seed {seed}, {what}: {removed} m with the clock delay removed");
                assert!(recorded > removed * 4.0, "seed {seed}, {what}: {recorded} m as recorded against {removed} m");
            }
        }
    }

    #[test]
    fn labelled_echoes_calibrate_a_static_reference_the_twin_puts_off() {
        use crate::dataset::scan_scenarios;
        use crate::synth::{synthesize, SynthSettings};
        use indicatif::ProgressBar;
        use skysense_sim::Realism;

        // Two flights of the demo's perturbed site with `measured-like` clocks, localized in the
        // twin: the twin's static echo is not the site's (its east wing stands 1.5 m off), so
        // the delays measured against it are off by a fixed amount per receiver, which the
        // site's own static CFR (an oracle no user has) shows. The echoes of every fourth
        // snapshot, labelled, must find most of that amount. Measured at seeds 4, 9, 11, 13: the
        // twin's references 9.5-10.8 ns off, the calibration's misses 0.06-1.56 ns, 0.4 ns
        // typically (the twin's model of the UAV's echo has the roof 0.6 m low as well). Pooled
        // over the labels instead of their median, one receiver's peak was what is left of the
        // static echo, 13 ns from the truth.
        let dir = tempfile::tempdir().unwrap();
        let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes");
        let (twin, site) = (scenes.join("ilmenau-twin.toml"), scenes.join("ilmenau-twin-perturbed.toml"));
        let (twin_sim, site_sim) =
            (Simulator::new(&Scene::from_file(&twin).unwrap()), Simulator::new(&Scene::from_file(&site).unwrap()));
        let config = PhysicsConfig {
            scene: Some(twin.clone()),
            timing: TimingConfig { reference: ClockReference::Scene, ..TimingConfig::default() },
            ..PhysicsConfig::default()
        };
        let localizer = DirectLocalizer::new(&twin_sim, config.localizer);
        let spacing_hz = twin_sim.radio().subcarrier_spacing_hz;
        for seed in [4, 9, 11, 13] {
            let synth = SynthSettings {
                flights: 2,
                seed,
                realism: Realism { impairments: Realism::measured_like().impairments, ..Realism::ideal() },
                decimate: 64,
                max_snapshots: Some(160),
                ..SynthSettings::new(&site, dir.path().join(format!("site{seed}")))
            };
            synthesize(&synth, &ProgressBar::hidden()).unwrap();
            let (mut frames, mut places, mut off_by) = (Vec::new(), Vec::new(), vec![Vec::new(); 3]);
            for scenario in scan_scenarios(&synth.out).unwrap() {
                let channels = scenario.open_channels().unwrap();
                let slots = receiver_slots(&twin_sim, &scenario.receiver_names()).unwrap();
                let everyone: Vec<usize> = (0..channels.len()).collect();
                let n = channels[0].shape().snapshots;
                let all = scene_frames(&localizer, None, &slots, &channels, &everyone, &config, 0..n).unwrap();
                let truth = scenario.read_trajectory().unwrap().positions;
                for t in (0..n).step_by(4) {
                    frames.push(all[t].clone());
                    places.push(Vec3::new(truth[t][0], truth[t][1], truth[t][2]));
                }
                // How far the twin's reference puts the first snapshot's delay from the site's.
                for (m, channel) in channels.iter().enumerate() {
                    let (first, k) = (channel.read_cfr(0..1).unwrap(), channel.shape().subcarriers);
                    let against = |sim: &Simulator| {
                        let background = sim.cfr_with_target_paths(slots[m], &[]).data;
                        ClockEstimator::new(&background, k, spacing_hz).delay_s(&first).unwrap()
                    };
                    off_by[slots[m]].push(against(&twin_sim) - against(&site_sim));
                }
            }
            for (rx, (offset, off_by)) in echo_offsets(&localizer, &frames, &places).iter().zip(&off_by).enumerate() {
                let offset = offset.expect("every receiver has echoes");
                eprintln!("seed {seed}, receiver {rx}: the twin's reference off by {off_by:?} s, the echoes {offset:e} s late");
                for d in off_by {
                    assert!(d.abs() > 5e-9, "seed {seed}, receiver {rx}: the twin's reference must be off: {d:e} s");
                    assert!(
                        (d + offset).abs() < 0.25 * d.abs(),
                        "seed {seed}, receiver {rx}: {offset:e} s against {d:e} s"
                    );
                }
            }
        }
    }

    #[test]
    fn cancelled_frames_of_a_flight_past_a_car_are_those_without_it() {
        use crate::dataset::{scan_scenarios, Scenario};
        use crate::synth::{synthesize, SynthSettings};
        use indicatif::ProgressBar;
        use skysense_sim::clutter::ClutterConfig;
        use skysense_sim::Realism;

        // One flight synthesized twice, with the corpora's car (10 m^2) and without: the same
        // trajectory and noise, the car's echo apart. Cancelled, the frames with the car must be
        // those without it. Corpus seeds whose car is in view for part of the flight: 2, 7, 8
        // (its echo 2.5, 1.6 and 22 times the UAV's energy); measured, 5.5e-3, 2.6e-3 and 7.0e-5
        // of the car's energy left, against 3.2e-3, 6.2e-3 and 2.4e-4 where each frame's
        // estimate is removed from it alone and not from the slow-time filter's means.
        let dir = tempfile::tempdir().unwrap();
        let twin = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/ilmenau-twin.toml");
        let config = PhysicsConfig {
            scene: Some(twin.clone()),
            movers: CancelConfig { gain_limit: 2.0, ..CancelConfig::default() },
            ..PhysicsConfig::default()
        };
        let sim = Simulator::new(&Scene::from_file(&twin).unwrap());
        let localizer = DirectLocalizer::new(&sim, config.localizer);
        let canceller = MoverCanceller::new(&sim, config.movers);
        let frames = |scenario: &Scenario, canceller: Option<&MoverCanceller>| {
            let channels = scenario.open_channels().unwrap();
            let slots = receiver_slots(&sim, &scenario.receiver_names()).unwrap();
            let everyone: Vec<usize> = (0..channels.len()).collect();
            let n = channels[0].shape().snapshots;
            scene_frames(&localizer, canceller, &slots, &channels, &everyone, &config, 0..n).unwrap()
        };
        let (mut shares, mut shares_alone) = (Vec::new(), Vec::new());
        for seed in [2, 7, 8] {
            let corpus = |name: String, cars: usize| {
                let realism =
                    Realism { clutter: ClutterConfig { cars, ..ClutterConfig::default() }, ..Realism::ideal() };
                let synth = SynthSettings {
                    flights: 1,
                    seed,
                    realism,
                    decimate: 64,
                    max_snapshots: Some(160),
                    ..SynthSettings::new(&twin, dir.path().join(name))
                };
                synthesize(&synth, &ProgressBar::hidden()).unwrap();
                scan_scenarios(&synth.out).unwrap().remove(0)
            };
            let (with, without) = (corpus(format!("car{seed}"), 1), corpus(format!("none{seed}"), 0));
            let clean = frames(&without, None);
            let (raw, cancelled) = (frames(&with, None), frames(&with, Some(&canceller)));
            // Each frame's movers removed from it alone, the filter's means left as they were.
            let alone: Vec<Frame> = raw
                .iter()
                .map(|f| {
                    let movers = canceller.movers(f);
                    f.iter().zip(movers).map(|(y, m)| y.iter().zip(m).map(|(y, m)| y - m).collect()).collect()
                })
                .collect();
            let echo: f64 = clean.iter().flatten().flatten().map(|v| v.norm_sqr()).sum();
            let car = distance(&raw, &clean);
            let (left, left_alone) = (distance(&cancelled, &clean) / car, distance(&alone, &clean) / car);
            eprintln!(
                "seed {seed}: car {:.1} times the UAV's echo energy; left {left:.2e} of it, {left_alone:.2e} frame by frame",
                car / echo
            );
            assert!(car > echo, "seed {seed}: the car must be in view, {car} against {echo}");
            assert!(left < 0.01, "seed {seed}: {left} of the car's energy left");
            shares.push(left);
            shares_alone.push(left_alone);
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        assert!(mean(&shares) < mean(&shares_alone), "{shares:?} against {shares_alone:?}");
    }
}
