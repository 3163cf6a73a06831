//! A multiple-hypothesis tracker over a flight with the direct localizer in the loop: the places
//! on the ring and the interference fringes that one snapshot cannot tell apart are carried as
//! separate tracks until the fits over many frames decide.
//!
//! Each track is a constant-velocity Kalman filter over position and velocity (m, m/s), its process
//! noise a white acceleration of standard deviation `acceleration_mps2` along x and y and
//! `vertical_acceleration_mps2` along z (UAVs of the testbed fly level legs; the ring the ranges
//! leave runs mostly in height). At every frame it is predicted and refitted locally to the
//! frame's echoes ([`DirectLocalizer::refine_from`], a few Gauss-Newton steps from the
//! prediction); the fit's position, with the fit's covariance, is the filter's measurement. The fit
//! pins the UAV where the echoes do (the ranges, the fringes) and hardly at all along the ring, so
//! there the track keeps its course instead of drifting with each frame's noise. Where the frame
//! before had data, each receiver's phase turn of the echo since then (the Doppler,
//! [`DirectLocalizer::phase_turns`]) then measures the velocity along its bistatic range's
//! gradient, taken only where the track's prediction of it is within a third of pi (a turn is
//! known modulo 2 pi). Every `spawn_every` frames (and whenever no track is left) the global fit
//! ([`DirectLocalizer::locate`]) and the fits along the rings through the `ring_tracks` best
//! tracks ([`DirectLocalizer::along_rings`], out to `ring_span_m` either side: the other fringes
//! and places of their rings) add their hypotheses as new tracks, moving with the leading track's
//! velocity (vertically within `climb_mps` of it) and updated by the same place fitted to the frame
//! before: a new track at rest lags the UAV by a frame's flight, more than the width of a fringe,
//! and its fits then slide along the ring to keep the ranges. Tracks are ranked
//! by their fits: with `e` a track's explained share of the echo energy, `e*` the best of the
//! frame's and `n` the CFR entries, the frame's concentrated log-likelihood ratio is `n (e - e*) /
//! (1 - e*)` (the noise variance estimated from the best fit's residual). A track's score sums
//! these with the weight `exp(-age / memory_frames)`; a new track inherits the worst score of the
//! tracks it joins, so that it must outfit them to lead.
//!
//! A frame may come with a [`PositionPrior`], a Gaussian belief from outside the echoes (a
//! learned posterior). Then every global fit also gets the hypothesis refined from the prior's
//! mean, so that the place the prior points at is among the tracks even where places elsewhere
//! outscore it on the coarse grid, and each track's frame score adds `prior_weight` times its
//! log prior density relative to the frame's best track: the prior picks among places whose fits
//! are alike (the ring, the interference fringes in height) and hardly moves a track the echoes
//! pin down.
//!
//! Two outputs: causal ([`Tracker::update`]: the best-scored track at each frame) and offline
//! ([`Tracker::smoothed`]: at each frame the track whose fits, weighted `exp(-|age| /
//! memory_frames)` over the past and the future, are best; frames a track was not alive count at
//! the frame's worst ratio). With a `posterior_temperature` the smoothed point's covariance is
//! that of a posterior over the tracks alive at the frame, each weighted by its smoothed score:
//! it spreads over the heights the echoes leave open instead of the chosen fit's centimetres.
//!
//! Moving clutter (a car, walkers) echoes far more than a small UAV, and a fit onto its echo
//! explains more of a frame's energy than the UAV's own, so it would lead. With a `gain_limit`
//! a fit whose echo gain ([`Hypothesis::gains`], 1 where the echo is as strong as the scene's
//! model of the UAV's) exceeds the limit at any receiver is not the UAV: it is not offered as
//! a new track (a prior's own fit excepted), and a track whose refit needs it coasts through
//! the frame on its prediction.

use nalgebra::{Matrix3, Matrix3x6, Matrix6, Vector3, Vector6};
use num_complex::Complex64;
use rayon::prelude::*;

use crate::dpe::{DirectLocalizer, DpeError, Hypothesis, PhaseTurn};
use crate::math::Vec3;

/// Settings of the tracker.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    /// Tracks carried at most.
    pub tracks: usize,
    /// Gauss-Newton iterations of a track's local fit per frame.
    pub refits: usize,
    /// Frames between two global fits that add tracks (1: every frame).
    pub spawn_every: usize,
    /// Memory of a track's score (frames).
    pub memory_frames: f64,
    /// Standard deviation of the UAV's horizontal acceleration per axis, the filter's process
    /// noise along x and y (m/s^2).
    pub acceleration_mps2: f64,
    /// Standard deviation of its vertical acceleration, the process noise along z (m/s^2); small,
    /// as the flights are level legs, so that a track keeps its height where the fits slide
    /// along the ring (the default chosen on a source corpus, BENCHMARKS.md).
    pub vertical_acceleration_mps2: f64,
    /// Standard deviation of a new track's vertical speed about the leader's (m/s); its
    /// horizontal speed's is `max_speed_mps`.
    pub climb_mps: f64,
    /// Largest speed a track may take (m/s).
    pub max_speed_mps: f64,
    /// Two tracks closer than this merge into the better-scored one (m).
    pub separation_m: f64,
    /// Weight of a frame's [`PositionPrior`] log density in its tracks' scores (0: the prior
    /// only seeds a hypothesis).
    pub prior_weight: f64,
    /// Whether each track's velocity is also updated by the echoes' phase turns since the frame
    /// before ([`DirectLocalizer::phase_turns`], the Doppler), at every frame that follows one
    /// with data.
    pub doppler: bool,
    /// How far either side of each of the `ring_tracks` best tracks each global fit also
    /// searches along its ring ([`DirectLocalizer::along_rings`]; m, 0: not at all): a track on
    /// a wrong fringe or place of the ring stays there, and the global fit seldom offers the
    /// others (the default chosen on a source corpus, BENCHMARKS.md).
    pub ring_span_m: f64,
    /// Spacing of that search's readings of the scene's model (m).
    pub ring_step_m: f64,
    /// Local maxima along each ring refined and offered as new tracks.
    pub ring_starts: usize,
    /// Tracks, best first, through which a ring is searched at each global fit (8 by default,
    /// as many as `tracks`: the truth's ring is not always the leader's; the default chosen on
    /// a source corpus, BENCHMARKS.md).
    pub ring_tracks: usize,
    /// Temperature (nats) of the smoother's posterior over the tracks alive at a frame: each
    /// weighs `exp((score - best) / temperature)`, and the smoothed point's covariance is their
    /// mixture's about it (their fits' covariances and their offsets from it), so that it
    /// spreads over the places the echoes leave open. 0 (the default): the chosen track's fit
    /// covariance alone. Measured in BENCHMARKS.md: at 100 the NLL falls by orders of
    /// magnitude, and the CRPS can grow where far tracks keep a few percent of the weight.
    pub posterior_temperature: f64,
    /// Largest echo gain a fit may need at any receiver and still be the UAV's
    /// ([`Hypothesis::gains`]: 1 where the echo is as strong as the scene's model of it, the
    /// UAV's RCS included; 0, the default: no limit). A car or a walker echoes tens to a
    /// thousand times the power of a small UAV, and a fit onto its echo explains more energy
    /// than the UAV's own, so it would lead the tracks: with a limit such fits are not
    /// offered as new tracks, and a track whose refit needs more coasts through the frame on
    /// its prediction. It takes CFRs on the scene's scale (a synthetic corpus of the scene, or
    /// a calibrated recording); measured in BENCHMARKS.md.
    pub gain_limit: f64,
}

impl TrackerConfig {
    /// The process noise's standard deviation per axis (m/s^2).
    fn acceleration(&self) -> Vector3<f64> {
        Vector3::new(self.acceleration_mps2, self.acceleration_mps2, self.vertical_acceleration_mps2)
    }

    /// Whether a fit's echo gains ([`Hypothesis::gains`]) are within `gain_limit` at every
    /// receiver (always, without a limit).
    fn plausible(&self, gains: &[f64]) -> bool {
        self.gain_limit <= 0.0 || gains.iter().all(|&gain| gain <= self.gain_limit)
    }
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            tracks: 8,
            refits: 3,
            spawn_every: 10,
            memory_frames: 20.0,
            acceleration_mps2: 3.0,
            vertical_acceleration_mps2: 0.5,
            climb_mps: 1.0,
            max_speed_mps: 25.0,
            separation_m: 0.3,
            prior_weight: 1.0,
            doppler: true,
            ring_span_m: 25.0,
            ring_step_m: 0.1,
            ring_starts: 6,
            ring_tracks: 8,
            posterior_temperature: 0.0,
            gain_limit: 0.0,
        }
    }
}

/// A track's state at one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackPoint {
    /// Position (m).
    pub position: Vec3,
    /// Velocity (m/s).
    pub velocity: Vec3,
    /// Covariance of the frame's fit (m^2), `None` where its normal matrix is singular (the
    /// filter's own covariance, smoother and narrower, is kept inside the tracker).
    pub covariance_m2: Option<Matrix3<f64>>,
    /// Share of the frame's echo energy the fit explains.
    pub explained: f64,
}

/// Gauss-Newton steps of the fit started at a prior's mean.
const REFINE_FROM_PRIOR: usize = 24;

/// A Gaussian belief of the UAV's position at one frame from outside its echoes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionPrior {
    mean: Vec3,
    /// The inverse of the covariance (m^-2).
    precision: Matrix3<f64>,
}

impl PositionPrior {
    /// The belief with `mean` (m) and `covariance_m2` (m^2, symmetrised); `None` unless that is
    /// finite and positive definite.
    pub fn new(mean: Vec3, covariance_m2: Matrix3<f64>) -> Option<Self> {
        let symmetric = (covariance_m2 + covariance_m2.transpose()) * 0.5;
        let precision = symmetric.cholesky()?.inverse();
        (mean.is_finite() && precision.iter().all(|v| v.is_finite())).then_some(Self { mean, precision })
    }

    /// The mean (m).
    pub fn mean(&self) -> Vec3 {
        self.mean
    }

    /// The squared Mahalanobis distance of `p` (m) from the mean.
    pub fn distance_squared(&self, p: Vec3) -> f64 {
        let r = Vector3::new(p.x - self.mean.x, p.y - self.mean.y, p.z - self.mean.z);
        r.dot(&(self.precision * r))
    }
}

/// One carried track.
#[derive(Clone, Debug)]
struct Track {
    id: usize,
    point: TrackPoint,
    /// The filter's covariance of (position, velocity) (m^2, m^2/s, m^2/s^2).
    state: Matrix6<f64>,
    score: f64,
}

impl Track {
    /// The state (position, velocity) and its covariance `dt_s` seconds on, the process noise a
    /// white acceleration of standard deviation `acceleration_mps2` along x, y, z ([`predict`]).
    fn predicted(&self, dt_s: f64, acceleration_mps2: Vector3<f64>) -> (Vector6<f64>, Matrix6<f64>) {
        predict(state_vector(self.point.position, self.point.velocity), &self.state, dt_s, acceleration_mps2)
    }
}

/// The largest standard deviation of a phase turn's innovation that the tracker takes it with
/// (rad): three of them within pi, so that the turn's wrap is the right one.
const UNAMBIGUOUS_RAD: f64 = std::f64::consts::PI / 3.0;

/// Position variance of a track born from a fit without covariance (m^2).
const UNKNOWN_POSITION_M2: f64 = 1.0;

/// What the smoother keeps of a track: its first frame, then per frame its point and
/// log-likelihood ratio (a track lives over consecutive frames).
#[derive(Clone, Debug)]
struct Life {
    start: usize,
    points: Vec<(TrackPoint, f64)>,
}

/// The tracker of one flight.
pub struct Tracker<'a> {
    localizer: &'a DirectLocalizer<'a>,
    config: TrackerConfig,
    tracks: Vec<Track>,
    /// Per track id, its life.
    lives: Vec<Life>,
    /// Per frame, the worst log-likelihood ratio of its tracks (0 for a frame without data).
    worst: Vec<f64>,
    /// The echoes of the frame before, where it had data.
    before: Option<Vec<Vec<Complex64>>>,
}

impl<'a> Tracker<'a> {
    /// A tracker fitting with `localizer` (the scene it believes), with `config`.
    pub fn new(localizer: &'a DirectLocalizer<'a>, config: TrackerConfig) -> Self {
        Tracker { localizer, config, tracks: Vec::new(), lives: Vec::new(), worst: Vec::new(), before: None }
    }

    /// Takes the next frame's echo CFRs (as for [`DirectLocalizer::locate`]), `dt_s` seconds
    /// after the previous frame: the best-scored track's point. A frame without echo energy
    /// keeps the tracks' predictions and is answered with [`DpeError::NoFix`].
    pub fn update(&mut self, dt_s: f64, echoes: &[Vec<Complex64>]) -> Result<TrackPoint, DpeError> {
        self.update_with(dt_s, echoes, None)
    }

    /// [`Tracker::update`] with the frame's `prior`, if any (see the module docs).
    pub fn update_with(
        &mut self,
        dt_s: f64,
        echoes: &[Vec<Complex64>],
        prior: Option<&PositionPrior>,
    ) -> Result<TrackPoint, DpeError> {
        if let Err(error) = self.localizer.check(echoes) {
            self.coast(dt_s);
            return Err(error);
        }
        let config = self.config;
        let refitted: Vec<Track> = self.tracks.par_iter().map(|track| self.filtered(track, dt_s, echoes)).collect();
        let frame = self.worst.len();
        let mut born = Vec::new();
        if refitted.is_empty() || frame.is_multiple_of(config.spawn_every.max(1)) {
            let far = |h: &Hypothesis| {
                refitted.iter().all(|t| (t.point.position - h.position).length() >= config.separation_m)
            };
            let mut hypotheses = self.localizer.locate(echoes).unwrap_or_default();
            hypotheses.retain(|h| config.plausible(&h.gains));
            if let Some(prior) = prior {
                hypotheses.push(self.localizer.refine_from(echoes, prior.mean(), REFINE_FROM_PRIOR));
            }
            let ringed = if config.ring_span_m > 0.0 { config.ring_tracks } else { 0 };
            let starts: Vec<Vec3> = refitted.iter().take(ringed).map(|t| t.point.position).collect();
            hypotheses.extend(
                self.localizer
                    .along_rings(echoes, &starts, config.ring_span_m, config.ring_step_m, config.ring_starts)
                    .into_iter()
                    .filter(|h| config.plausible(&h.gains)),
            );
            let mut spawned: Vec<Hypothesis> = Vec::new();
            for hypothesis in hypotheses.into_iter().filter(far) {
                if spawned.iter().all(|h| (h.position - hypothesis.position).length() >= config.separation_m) {
                    spawned.push(hypothesis);
                }
            }
            // The leader's velocity (the tracks are kept best first): the best guess of the UAV's,
            // where a new track at rest would lag it and slide along the ring to keep the ranges.
            let leader = refitted.first().map_or(Vec3::ZERO, |t| t.point.velocity);
            for hypothesis in spawned {
                born.push(self.born(self.lives.len(), hypothesis, leader, dt_s, echoes));
                self.lives.push(Life { start: frame, points: Vec::new() });
            }
        }
        if refitted.is_empty() && born.is_empty() {
            self.coast(dt_s);
            return Err(DpeError::NoFix("no track and no hypothesis"));
        }
        let best = refitted.iter().chain(&born).map(|t| t.point.explained).fold(f64::NEG_INFINITY, f64::max);
        let entries = echoes.iter().map(Vec::len).sum::<usize>();
        // The prior's log density relative to the frame's best candidate, weighted.
        let density = |p: Vec3| prior.map_or(0.0, |q| -0.5 * q.distance_squared(p));
        let densest = refitted.iter().chain(&born).map(|t| density(t.point.position)).fold(f64::NEG_INFINITY, f64::max);
        let ratio = |point: &TrackPoint| {
            let llr = log_likelihood_ratio(point.explained, best, entries);
            llr + config.prior_weight * (density(point.position) - densest)
        };
        let decay = (-1.0 / config.memory_frames.max(1e-9)).exp();
        let inherited = refitted.iter().map(|t| t.score).fold(f64::INFINITY, f64::min);
        let inherited = if inherited.is_finite() { inherited } else { 0.0 };
        let mut tracks: Vec<Track> = refitted
            .into_iter()
            .map(|t| Track { score: decay * t.score, ..t })
            .chain(born.into_iter().map(|t| Track { score: decay * inherited, ..t }))
            .map(|t| Track { score: t.score + ratio(&t.point), ..t })
            .collect();
        tracks.sort_by(|a, b| b.score.total_cmp(&a.score));
        let mut kept: Vec<Track> = Vec::with_capacity(config.tracks);
        for track in tracks {
            if kept.len() < config.tracks.max(1)
                && kept.iter().all(|k| (k.point.position - track.point.position).length() >= config.separation_m)
            {
                kept.push(track);
            }
        }
        for track in &kept {
            self.lives[track.id].points.push((track.point.clone(), ratio(&track.point)));
        }
        self.worst.push(kept.iter().map(|t| ratio(&t.point)).fold(0.0, f64::min));
        self.tracks = kept;
        self.before = Some(echoes.to_vec());
        Ok(self.tracks[0].point.clone())
    }

    /// The tracks carried now, best-scored first.
    pub fn tracks(&self) -> impl Iterator<Item = &TrackPoint> {
        self.tracks.iter().map(|t| &t.point)
    }

    /// The tracks carried on, with no fit, over a frame without data.
    fn coast(&mut self, dt_s: f64) {
        for track in &mut self.tracks {
            let (x, state) = track.predicted(dt_s, self.config.acceleration());
            track.point.position = position_of(&x);
            track.state = state;
            self.lives[track.id].points.push((track.point.clone(), 0.0));
        }
        self.worst.push(0.0);
        self.before = None;
    }

    /// New track `id` at `fit` moving with `velocity` (m/s), its spread the largest speed
    /// horizontally and `climb_mps` vertically; then updated, where the frame before (`dt_s`
    /// ago) had data, by the same place fitted to that frame's echoes and by the phase turns
    /// since then of `echoes` ([`Tracker::turned`]).
    fn born(&self, id: usize, fit: Hypothesis, velocity: Vec3, dt_s: f64, echoes: &[Vec<Complex64>]) -> Track {
        let position = fit.covariance_m2.unwrap_or_else(|| Matrix3::identity() * UNKNOWN_POSITION_M2);
        let mut state = Matrix6::zeros();
        state.fixed_view_mut::<3, 3>(0, 0).copy_from(&position);
        let speed = Vector3::new(self.config.max_speed_mps, self.config.max_speed_mps, self.config.climb_mps);
        state.fixed_view_mut::<3, 3>(3, 3).copy_from(&Matrix3::from_diagonal(&speed.component_mul(&speed)));
        let (p, v) = (fit.position, self.bounded(velocity));
        let mut x = state_vector(p, v);
        if let Some(before) = self.before.as_ref() {
            // The same place fitted to the frame before: where the track was, so how it moves
            // (along the ranges, which the fits pin down).
            let then = self.localizer.refine_from(before, p - v * dt_s, self.config.refits);
            let earlier = then.covariance_m2.and_then(|r| update(&x, &state, &position_at(-dt_s), then.position, &r));
            if let Some(updated) = earlier {
                (x, state) = updated;
            }
        }
        let (x, state) = self.turned(x, state, dt_s, echoes);
        let point = self.point(&x, &fit);
        Track { id, point, state, score: 0.0 }
    }

    /// The state `x` (position m, velocity m/s) with covariance `state` updated, where the
    /// tracker takes the Doppler and the frame before had data, by each receiver's phase turn
    /// of the echoes since then, `dt_s` ago ([`DirectLocalizer::phase_turns`], [`update_turn`]).
    fn turned(
        &self,
        mut x: Vector6<f64>,
        mut state: Matrix6<f64>,
        dt_s: f64,
        echoes: &[Vec<Complex64>],
    ) -> (Vector6<f64>, Matrix6<f64>) {
        let Some(before) = self.before.as_ref().filter(|_| self.config.doppler) else { return (x, state) };
        let (p, v) = (position_of(&x), velocity_of(&x));
        for turn in self.localizer.phase_turns(before, echoes, p, v, dt_s) {
            if let Some((updated, covariance)) = update_turn(&x, &state, &turn) {
                (x, state) = (updated, covariance);
            }
        }
        (x, state)
    }

    /// The track point of the filtered state `x` after the frame's `fit` (its covariance and
    /// explained share), the velocity bounded by the largest speed.
    fn point(&self, x: &Vector6<f64>, fit: &Hypothesis) -> TrackPoint {
        TrackPoint {
            position: position_of(x),
            velocity: self.bounded(velocity_of(x)),
            covariance_m2: fit.covariance_m2,
            explained: fit.explained,
        }
    }

    /// `velocity` (m/s) scaled down to the largest speed where it is faster.
    fn bounded(&self, velocity: Vec3) -> Vec3 {
        let speed = velocity.length();
        if speed > self.config.max_speed_mps {
            velocity * (self.config.max_speed_mps / speed)
        } else {
            velocity
        }
    }

    /// `track` predicted `dt_s` on, refitted to `echoes` from the prediction and updated with the
    /// fit (where its covariance is regular; else the prediction stands) and with the phase
    /// turns since the frame before ([`Tracker::turned`]); the velocity bounded by the largest
    /// speed. A refit beyond the gain limit leaves the prediction alone, scored by the fit there.
    fn filtered(&self, track: &Track, dt_s: f64, echoes: &[Vec<Complex64>]) -> Track {
        let (mut x, mut state) = track.predicted(dt_s, self.config.acceleration());
        let fit = self.localizer.refine_from(echoes, position_of(&x), self.config.refits);
        if !self.config.plausible(&fit.gains) {
            // Another echo than the UAV's took the fit: the track coasts through the frame,
            // scored where it predicts the UAV.
            let at_prediction = self.localizer.refine_from(echoes, position_of(&x), 0);
            return Track { id: track.id, point: self.point(&x, &at_prediction), state, score: track.score };
        }
        if let Some((updated, covariance)) =
            fit.covariance_m2.and_then(|r| update(&x, &state, &position_at(0.0), fit.position, &r))
        {
            (x, state) = (updated, covariance);
        }
        (x, state) = self.turned(x, state, dt_s, echoes);
        let point = self.point(&x, &fit);
        Track { id: track.id, point, state, score: track.score }
    }

    /// The offline estimate of every frame so far (see the module docs); a frame without data
    /// has the tracks' predictions, and `None` where no track was alive yet.
    pub fn smoothed(&self) -> Vec<Option<TrackPoint>> {
        let n = self.worst.len();
        let decay = (-1.0 / self.config.memory_frames.max(1e-9)).exp();
        // Exponential sums of the worst ratios up to and from each frame: what the frames
        // outside a track's life add to its score.
        let (mut before, mut after) = (vec![0.0; n + 1], vec![0.0; n + 1]);
        for t in 0..n {
            before[t + 1] = decay * before[t] + self.worst[t];
        }
        for t in (0..n).rev() {
            after[t] = decay * after[t + 1] + self.worst[t];
        }
        let mut alive: Vec<Vec<(f64, &TrackPoint)>> = vec![Vec::new(); n];
        for life in &self.lives {
            let (start, len) = (life.start, life.points.len());
            let end = start + len;
            // Within the life: forward sums (past and now), then backward (future).
            let mut forward = Vec::with_capacity(len);
            let mut sum = before[start];
            for (_, ratio) in &life.points {
                sum = decay * sum + ratio;
                forward.push(sum);
            }
            let mut future = after[end];
            for i in (0..len).rev() {
                let score = forward[i] + decay * future;
                future = decay * future + life.points[i].1;
                alive[start + i].push((score, &life.points[i].0));
            }
        }
        alive.iter().map(|tracks| posterior(tracks, self.config.posterior_temperature)).collect()
    }
}

/// The smoothed point of a frame from the `tracks` alive there (smoothed score in nats, point):
/// the best-scored one. At a `temperature` above 0 (nats) its covariance is replaced by the
/// mixture's of all of them about it: each weighs `exp((score - best) / temperature)` and adds
/// its fit's covariance and its offset from the chosen point; a track without a fit covariance
/// is left out ([`TrackerConfig::posterior_temperature`]).
fn posterior(tracks: &[(f64, &TrackPoint)], temperature: f64) -> Option<TrackPoint> {
    let &(best, chosen) = tracks.iter().max_by(|a, b| a.0.total_cmp(&b.0))?;
    if temperature <= 0.0 {
        return Some(chosen.clone());
    }
    let (mut weights, mut covariance) = (0.0, Matrix3::zeros());
    for &(score, point) in tracks {
        let Some(fit) = point.covariance_m2 else { continue };
        let w = ((score - best) / temperature).exp();
        let d = point.position - chosen.position;
        let d = Vector3::new(d.x, d.y, d.z);
        covariance += (fit + d * d.transpose()) * w;
        weights += w;
    }
    let covariance_m2 = (weights > 0.0).then(|| covariance / weights);
    Some(TrackPoint { covariance_m2, ..chosen.clone() })
}

/// The filter's state of a track at `position` (m) moving with `velocity` (m/s).
fn state_vector(position: Vec3, velocity: Vec3) -> Vector6<f64> {
    Vector6::new(position.x, position.y, position.z, velocity.x, velocity.y, velocity.z)
}

/// The position (m) of the filter's state `x`.
fn position_of(x: &Vector6<f64>) -> Vec3 {
    Vec3::new(x[0], x[1], x[2])
}

/// The velocity (m/s) of the filter's state `x`.
fn velocity_of(x: &Vector6<f64>) -> Vec3 {
    Vec3::new(x[3], x[4], x[5])
}

/// The constant-velocity prediction `dt_s` seconds on of the state `x` (position m, velocity
/// m/s) with covariance `covariance`, the process noise a white acceleration of standard
/// deviation `acceleration_mps2[a]` along axis a: `F x` and `F P F^T + Q`, with `Q` per axis `q
/// dt^4/4`, `q dt^3/2` and `q dt^2` (position, cross, velocity; `q` that axis' acceleration's
/// variance).
fn predict(
    x: Vector6<f64>,
    covariance: &Matrix6<f64>,
    dt_s: f64,
    acceleration_mps2: Vector3<f64>,
) -> (Vector6<f64>, Matrix6<f64>) {
    let transition = Matrix6::identity() + Matrix6::from_fn(|i, j| if j == i + 3 { dt_s } else { 0.0 });
    let noise = Matrix6::from_fn(|i, j| {
        let q = acceleration_mps2[i % 3].powi(2);
        match (i % 3 == j % 3, i < 3, j < 3) {
            (false, ..) => 0.0,
            (true, true, true) => q * dt_s.powi(4) / 4.0,
            (true, false, false) => q * dt_s.powi(2),
            _ => q * dt_s.powi(3) / 2.0,
        }
    });
    (transition * x, transition * covariance * transition.transpose() + noise)
}

/// The Kalman update of the state `x` (position m, velocity m/s) with covariance `covariance` by
/// a measured position `measured` (m) of covariance `r` (m^2, symmetrised), the position being
/// `observation x` (`[I 0]`: now; `[I -dt I]`: `dt` seconds before): the state and covariance
/// after it, `None` where the innovation's covariance is singular.
fn update(
    x: &Vector6<f64>,
    covariance: &Matrix6<f64>,
    observation: &Matrix3x6<f64>,
    measured: Vec3,
    r: &Matrix3<f64>,
) -> Option<(Vector6<f64>, Matrix6<f64>)> {
    let spread = covariance * observation.transpose();
    let innovation_covariance = observation * spread + (r + r.transpose()) * 0.5;
    let gain = spread * innovation_covariance.try_inverse()?;
    let innovation = Vector3::new(measured.x, measured.y, measured.z) - observation * x;
    let updated = covariance - gain * spread.transpose();
    Some((x + gain * innovation, (updated + updated.transpose()) * 0.5))
}

/// The observation of the position `dt_s` seconds from now under constant velocity, `[I dt I]`.
fn position_at(dt_s: f64) -> Matrix3x6<f64> {
    Matrix3x6::from_fn(|i, j| {
        if j == i {
            1.0
        } else if j == i + 3 {
            dt_s
        } else {
            0.0
        }
    })
}

/// The Kalman update of the state `x` (position m, velocity m/s) with covariance `covariance` by
/// one receiver's phase turn `turn`, linear in the velocity: the measured turn is 0 (the data's
/// own), the predicted one `turn.phase_rad + turn.gradient . (v' - v)`. `None` where the
/// innovation's variance is not positive, or where its standard deviation exceeds
/// [`UNAMBIGUOUS_RAD`]: a turn is known only modulo 2 pi, and a state that uncertain could be
/// pulled to the wrong turn (with the receivers' gradients nearly parallel, all three can agree
/// on it).
fn update_turn(x: &Vector6<f64>, covariance: &Matrix6<f64>, turn: &PhaseTurn) -> Option<(Vector6<f64>, Matrix6<f64>)> {
    let h = Vector6::new(0.0, 0.0, 0.0, turn.gradient.x, turn.gradient.y, turn.gradient.z);
    let spread = covariance * h;
    let variance = h.dot(&spread) + turn.variance_rad2;
    if !(variance > 0.0 && variance <= UNAMBIGUOUS_RAD.powi(2)) {
        return None;
    }
    let gain = spread / variance;
    let updated = covariance - gain * spread.transpose();
    Some((x - gain * turn.phase_rad, (updated + updated.transpose()) * 0.5))
}

/// The concentrated log-likelihood ratio of a fit explaining `explained` of the echo energy
/// against the frame's best fit `best`, over `entries` CFR entries (see the module docs); 0
/// where the best fit leaves no residual to estimate the noise from.
pub fn log_likelihood_ratio(explained: f64, best: f64, entries: usize) -> f64 {
    let residual = 1.0 - best;
    if residual > 1e-12 {
        entries as f64 * (explained - best) / residual
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_posterior_over_the_tracks_is_their_weighted_mixture_about_the_best() {
        // Two tracks 3 m apart in height, the second's score lower by T ln 3: weights 3/4 and
        // 1/4, so the covariance about the first is (3 C1 + C2 + d d^T) / 4 in closed form.
        let point = |z: f64, variance: f64| TrackPoint {
            position: Vec3::new(1.0, 2.0, z),
            velocity: Vec3::new(5.0, 0.0, 0.0),
            covariance_m2: Some(Matrix3::identity() * variance),
            explained: 0.5,
        };
        let (first, second) = (point(20.0, 0.04), point(23.0, 0.01));
        let temperature = 10.0;
        let tracks = [(-4.0 - temperature * 3f64.ln(), &second), (-4.0, &first)];
        let mixed = posterior(&tracks, temperature).expect("a track is alive");
        assert_eq!((mixed.position, mixed.velocity), (first.position, first.velocity));
        let expected =
            (Matrix3::identity() * (3.0 * 0.04 + 0.01) + Matrix3::from_diagonal(&Vector3::new(0.0, 0.0, 9.0))) / 4.0;
        assert!((mixed.covariance_m2.expect("mixture") - expected).abs().max() < 1e-12, "{:?}", mixed.covariance_m2);
        // At no temperature the best track's own point, and nothing where no track is alive.
        assert_eq!(posterior(&tracks, 0.0), Some(first.clone()));
        assert_eq!(posterior(&[], temperature), None);
    }

    #[test]
    fn the_prediction_moves_the_state_and_grows_its_covariance_as_in_closed_form() {
        // Per axis, from P = diag(p, w) with p = 0.5 m^2 and w = 4 m^2/s^2 over dt = 0.1 s with
        // q = 9 m^2/s^4: p + dt^2 w + q dt^4/4, dt w + q dt^3/2 and w + q dt^2.
        let (dt, q, p, w): (f64, f64, f64, f64) = (0.1, 9.0, 0.5, 4.0);
        let mut covariance = Matrix6::zeros();
        for a in 0..3 {
            covariance[(a, a)] = p;
            covariance[(a + 3, a + 3)] = w;
        }
        let (x, predicted) =
            predict(Vector6::new(1.0, 2.0, 3.0, 10.0, -5.0, 0.5), &covariance, dt, Vector3::repeat(q.sqrt()));
        assert!((x - Vector6::new(2.0, 1.5, 3.05, 10.0, -5.0, 0.5)).norm() < 1e-12);
        for a in 0..3 {
            assert!((predicted[(a, a)] - (p + dt * dt * w + q * dt.powi(4) / 4.0)).abs() < 1e-12);
            assert!((predicted[(a, a + 3)] - (dt * w + q * dt.powi(3) / 2.0)).abs() < 1e-12);
            assert!((predicted[(a + 3, a)] - predicted[(a, a + 3)]).abs() < 1e-12);
            assert!((predicted[(a + 3, a + 3)] - (w + q * dt * dt)).abs() < 1e-12);
        }
        assert_eq!(predicted[(0, 1)], 0.0, "the axes stay apart");
        // Each axis with its own acceleration: z's velocity variance grows by its own q dt^2.
        let (_, anisotropic) = predict(Vector6::zeros(), &covariance, dt, Vector3::new(3.0, 3.0, 0.5));
        assert!((anisotropic[(5, 5)] - (w + 0.25 * dt * dt)).abs() < 1e-12);
        assert!((anisotropic[(3, 3)] - predicted[(3, 3)]).abs() < 1e-12);
    }

    #[test]
    fn the_update_weighs_the_measurement_as_the_scalar_kalman_filter_does() {
        // Axis x: position variance p = 3, cross covariance c = 1.5 with its velocity, measured
        // with variance r = 1 at 4 m from the prediction: the position moves by p / (p + r) of
        // the innovation, the velocity by c / (p + r), and the variances become p r / (p + r)
        // and w - c^2 / (p + r). Axis y is measured exactly where predicted; axis z's measurement
        // is so poor (r = 1e12) that it barely moves.
        let (p, c, w, r) = (3.0, 1.5, 2.0, 1.0);
        let mut covariance = Matrix6::identity();
        covariance[(0, 0)] = p;
        covariance[(0, 3)] = c;
        covariance[(3, 0)] = c;
        covariance[(3, 3)] = w;
        let x = Vector6::new(0.0, 1.0, 2.0, 5.0, 0.0, 0.0);
        let noise = Matrix3::from_diagonal(&Vector3::new(r, 1.0, 1e12));
        let (updated, after) =
            update(&x, &covariance, &position_at(0.0), Vec3::new(4.0, 1.0, 7.0), &noise).expect("regular");
        assert!((updated[0] - 4.0 * p / (p + r)).abs() < 1e-12);
        assert!((updated[3] - (5.0 + 4.0 * c / (p + r))).abs() < 1e-12);
        assert!((after[(0, 0)] - p * r / (p + r)).abs() < 1e-12);
        assert!((after[(3, 3)] - (w - c * c / (p + r))).abs() < 1e-12);
        assert!((updated[1] - 1.0).abs() < 1e-12 && (updated[2] - 2.0).abs() < 1e-9);
        assert!(update(&x, &Matrix6::zeros(), &position_at(0.0), Vec3::ZERO, &Matrix3::zeros()).is_none(), "singular");
    }

    #[test]
    fn an_earlier_position_measures_the_velocity_as_a_difference_quotient() {
        // At rest with a velocity spread w = 100 m^2/s^2 and a position known exactly, a position
        // 0.1 s before measured 1.2 m behind along x with variance r = 1e-4 m^2: the velocity
        // becomes 12 m/s times w dt^2 / (w dt^2 + r), its variance w r / (w dt^2 + r).
        let (w, dt, r) = (100.0, 0.1, 1e-4);
        let mut covariance = Matrix6::zeros();
        for a in 3..6 {
            covariance[(a, a)] = w;
        }
        let x = Vector6::new(5.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let noise = Matrix3::identity() * r;
        let (updated, after) =
            update(&x, &covariance, &position_at(-dt), Vec3::new(3.8, 0.0, 0.0), &noise).expect("regular");
        let share = w * dt * dt / (w * dt * dt + r);
        assert!((updated[3] - 12.0 * share).abs() < 1e-9, "{updated}");
        assert!((after[(3, 3)] - w * r / (w * dt * dt + r)).abs() < 1e-9);
        assert!(updated[0] == 5.0 && updated[4] == 0.0, "the position was known; y did not move: {updated}");
    }

    #[test]
    fn a_phase_turn_moves_the_velocity_along_its_gradient_and_not_when_ambiguous() {
        // Velocity spread w = 0.1 m^2/s^2 per axis, a turn of 0.3 rad with gradient (0, 1.5, 0)
        // rad per m/s and variance v = 0.01 rad^2: the innovation's variance is 1.5^2 w + v, y's
        // velocity moves by -0.3 x 1.5 w over it; x and z do not. With w = 25 the innovation's
        // spread is beyond a third of pi and the turn is not taken.
        let turn = PhaseTurn { phase_rad: 0.3, gradient: Vector3::new(0.0, 1.5, 0.0), variance_rad2: 0.01 };
        let x = Vector6::new(0.0, 0.0, 0.0, 1.0, 2.0, 3.0);
        let spread = |w: f64| Matrix6::from_diagonal(&Vector6::new(1.0, 1.0, 1.0, w, w, w));
        let w = 0.1;
        let (updated, after) = update_turn(&x, &spread(w), &turn).expect("unambiguous");
        let innovation = 1.5 * 1.5 * w + 0.01;
        assert!((updated[4] - (2.0 - 0.3 * 1.5 * w / innovation)).abs() < 1e-12, "{updated}");
        assert!((after[(4, 4)] - (w - (1.5 * w).powi(2) / innovation)).abs() < 1e-12);
        assert!(updated[3] == 1.0 && updated[5] == 3.0 && updated[1] == 0.0, "{updated}");
        assert!(update_turn(&x, &spread(25.0), &turn).is_none(), "ambiguous");
    }
}
