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
            for hypothesis in self.localizer.locate(echoes).unwrap_or_default().into_iter().filter(far) {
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
        let ratio = |explained: f64| log_likelihood_ratio(explained, best, entries);
        let decay = (-1.0 / config.memory_frames.max(1e-9)).exp();
        let inherited = refitted.iter().map(|t| t.score).fold(f64::INFINITY, f64::min);
        let inherited = if inherited.is_finite() { inherited } else { 0.0 };
        let mut tracks: Vec<Track> = refitted
            .into_iter()
            .map(|t| Track { score: decay * t.score, ..t })
            .chain(born.into_iter().map(|t| Track { score: decay * inherited, ..t }))
            .map(|t| Track { score: t.score + ratio(t.point.explained), ..t })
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
            self.lives[track.id].points.push((track.point.clone(), ratio(track.point.explained)));
        }
        self.worst.push(kept.iter().map(|t| ratio(t.point.explained)).fold(0.0, f64::min));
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
