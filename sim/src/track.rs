//! A multiple-hypothesis tracker over a flight with the direct localizer in the loop: the places
//! on the ring and the interference fringes that one snapshot cannot tell apart are carried as
//! separate tracks until the fits over many frames decide.
//!
//! Each track has a position and a velocity (m, m/s). At every frame it is predicted with its
//! velocity and refitted locally to the frame's echoes ([`DirectLocalizer::refine_from`], a few
//! Gauss-Newton steps from the prediction); its velocity follows its moves (an alpha-beta filter
//! with gain `velocity_gain`). Every `spawn_every` frames (and whenever no track is left) the
//! global fit ([`DirectLocalizer::locate`]) adds its hypotheses as new tracks. Tracks are
//! ranked by their fits: with `e` a track's explained share of the echo energy, `e*` the best of
//! the frame's and `n` the CFR entries, the frame's concentrated log-likelihood ratio is
//! `n (e - e*) / (1 - e*)` (the noise variance estimated from the best fit's residual). A
//! track's score
//! sums these with the weight `exp(-age / memory_frames)`; a new track inherits the worst
//! score of the tracks it joins, so that it must outfit them to lead.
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
//! the frame's worst ratio).

use nalgebra::Matrix3;
use num_complex::Complex64;
use rayon::prelude::*;

use crate::dpe::{DirectLocalizer, DpeError, Hypothesis};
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
    /// Gain of the velocity update from a track's latest move (0..=1).
    pub velocity_gain: f64,
    /// Largest speed a track may take (m/s).
    pub max_speed_mps: f64,
    /// Two tracks closer than this merge into the better-scored one (m).
    pub separation_m: f64,
    /// Weight of a frame's [`PositionPrior`] log density in its tracks' scores (0: the prior
    /// only seeds a hypothesis).
    pub prior_weight: f64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            tracks: 8,
            refits: 3,
            spawn_every: 10,
            memory_frames: 20.0,
            velocity_gain: 0.3,
            max_speed_mps: 25.0,
            separation_m: 0.3,
            prior_weight: 1.0,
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
    /// Covariance of the frame's fit (m^2), `None` where its normal matrix is singular.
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
        let r = nalgebra::Vector3::new(p.x - self.mean.x, p.y - self.mean.y, p.z - self.mean.z);
        r.dot(&(self.precision * r))
    }
}

/// One carried track.
#[derive(Clone, Debug)]
struct Track {
    id: usize,
    point: TrackPoint,
    score: f64,
}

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
}

impl<'a> Tracker<'a> {
    /// A tracker fitting with `localizer` (the scene it believes), with `config`.
    pub fn new(localizer: &'a DirectLocalizer<'a>, config: TrackerConfig) -> Self {
        Tracker { localizer, config, tracks: Vec::new(), lives: Vec::new(), worst: Vec::new() }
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
        let refitted: Vec<Track> = self
            .tracks
            .par_iter()
            .map(|track| {
                let predicted = track.point.position + track.point.velocity * dt_s;
                let fit = self.localizer.refine_from(echoes, predicted, config.refits);
                let moved = if dt_s > 0.0 { (fit.position - track.point.position) / dt_s } else { Vec3::ZERO };
                let velocity = track.point.velocity + (moved - track.point.velocity) * config.velocity_gain;
                let point = self.point(fit, velocity);
                Track { id: track.id, point, score: track.score }
            })
            .collect();
        let frame = self.worst.len();
        let mut born = Vec::new();
        if refitted.is_empty() || frame.is_multiple_of(config.spawn_every.max(1)) {
            let far = |h: &Hypothesis| {
                refitted.iter().all(|t| (t.point.position - h.position).length() >= config.separation_m)
            };
            let mut hypotheses = self.localizer.locate(echoes).unwrap_or_default();
            if let Some(prior) = prior {
                hypotheses.push(self.localizer.refine_from(echoes, prior.mean(), REFINE_FROM_PRIOR));
            }
            let mut spawned: Vec<Vec3> = Vec::new();
            for hypothesis in hypotheses.into_iter().filter(far) {
                if spawned.iter().any(|p| (*p - hypothesis.position).length() < config.separation_m) {
                    continue;
                }
                spawned.push(hypothesis.position);
                born.push(Track { id: self.lives.len(), point: self.point(hypothesis, Vec3::ZERO), score: 0.0 });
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
        Ok(self.tracks[0].point.clone())
    }

    /// The tracks carried now, best-scored first.
    pub fn tracks(&self) -> impl Iterator<Item = &TrackPoint> {
        self.tracks.iter().map(|t| &t.point)
    }

    /// The tracks carried on, with no fit, over a frame without data.
    fn coast(&mut self, dt_s: f64) {
        for track in &mut self.tracks {
            track.point.position += track.point.velocity * dt_s;
            self.lives[track.id].points.push((track.point.clone(), 0.0));
        }
        self.worst.push(0.0);
    }

    /// A track's point from its frame's fit, with the velocity bounded by the largest speed.
    fn point(&self, fit: Hypothesis, velocity: Vec3) -> TrackPoint {
        let speed = velocity.length();
        let velocity =
            if speed > self.config.max_speed_mps { velocity * (self.config.max_speed_mps / speed) } else { velocity };
        TrackPoint { position: fit.position, velocity, covariance_m2: fit.covariance_m2, explained: fit.explained }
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
        let mut best: Vec<Option<(f64, &TrackPoint)>> = vec![None; n];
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
                let t = start + i;
                if best[t].is_none_or(|(b, _)| score > b) {
                    best[t] = Some((score, &life.points[i].0));
                }
            }
        }
        best.into_iter().map(|b| b.map(|(_, p)| p.clone())).collect()
    }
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
