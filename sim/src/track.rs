//! A particle filter over a flight with the direct localizer's hypotheses as measurements, so
//! that the places on the ring and the interference fringes that one snapshot cannot tell apart
//! are carried until the motion decides.
//!
//! State: position and velocity (m, m/s), a nearly-constant-velocity model with white
//! acceleration of standard deviation `acceleration_mps2` per axis. Measurement: a snapshot's
//! hypotheses h with positions `mu_h` and fit covariances `S_h`; a particle at p has the
//! likelihood `miss / V + (1 - miss) sum_h pi_h N(p; mu_h, S_h + r^2 I)`, with V the flight
//! region's volume, `r = spread_m` the spread of a hypothesis around its fringe, and `pi_h` the
//! hypotheses' weights from their fits: the concentrated log-likelihood
//! `-|y - alpha g(p)|^2 / sigma^2` differs between two hypotheses by
//! `n (explained_h - explained_best) / (1 - explained_best)` with n the CFR entries and the
//! noise variance estimated from the best fit's residual ([`hypothesis_weights`]).
//! Systematic resampling when the effective sample size falls below half the particles; at every
//! snapshot a share of the particles is renewed at its hypotheses, so that a lost track is found
//! again. The estimate is the posterior's main mode, not its mean.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::dpe::Hypothesis;
use crate::math::Vec3;
use crate::scene::FlightRegion;

/// Settings of the tracker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerConfig {
    /// Particles.
    pub particles: usize,
    /// Standard deviation of the white acceleration per axis (m/s^2).
    pub acceleration_mps2: f64,
    /// Spread of a hypothesis around its position beyond its fit covariance (m).
    pub spread_m: f64,
    /// Probability that no hypothesis is near the UAV at a snapshot.
    pub miss: f64,
    /// Initial velocity standard deviation per axis (m/s).
    pub initial_speed_mps: f64,
    /// Seed of the particle draws.
    pub seed: u64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self { particles: 4000, acceleration_mps2: 3.0, spread_m: 0.3, miss: 0.2, initial_speed_mps: 8.0, seed: 0 }
    }
}

/// The filter's estimate at one snapshot.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackPoint {
    /// Posterior mean position (m).
    pub position: Vec3,
    /// Posterior mean velocity (m/s).
    pub velocity: Vec3,
    /// Posterior standard deviation of the position per axis (m).
    pub position_std_m: Vec3,
}

/// The weights `pi_h` of a snapshot's hypotheses (summing to 1) from their fits, for fits over
/// `entries` CFR entries in all (see the module docs); equal weights when the best fit has no
/// residual to estimate the noise from.
pub fn hypothesis_weights(hypotheses: &[Hypothesis], entries: usize, temper: f64) -> Vec<f64> {
    let best = hypotheses.iter().map(|h| h.explained).fold(f64::NEG_INFINITY, f64::max);
    let residual = 1.0 - best;
    let log: Vec<f64> = hypotheses
        .iter()
        .map(|h| if residual > 1e-12 { temper * entries as f64 * (h.explained - best) / residual } else { 0.0 })
        .collect();
    let sum: f64 = log.iter().map(|l| l.exp()).sum();
    log.iter().map(|l| l.exp() / sum).collect()
}

/// A particle filter over one flight.
pub struct Tracker {
    config: TrackerConfig,
    region: FlightRegion,
    rng: ChaCha8Rng,
    particles: Vec<(Vec3, Vec3)>,
    weights: Vec<f64>,
}

impl Tracker {
    /// A tracker in `region`, particles drawn at the first update.
    pub fn new(config: TrackerConfig, region: FlightRegion) -> Tracker {
        let rng = ChaCha8Rng::seed_from_u64(config.seed);
        Tracker { config, region, rng, particles: Vec::new(), weights: Vec::new() }
    }

    /// Moves the particles by `dt_s` (s) and weighs them by the snapshot's `hypotheses` (with
    /// `weights` from [`hypothesis_weights`]); returns the estimate. The first call draws the
    /// particles around the hypotheses; a snapshot without hypotheses only predicts.
    pub fn update(&mut self, dt_s: f64, hypotheses: &[Hypothesis], weights: &[f64]) -> Option<TrackPoint> {
        if self.particles.is_empty() {
            if hypotheses.is_empty() {
                return None;
            }
            self.initialize(hypotheses, weights);
        } else {
            self.predict(dt_s);
            self.renew(hypotheses, weights);
            self.weigh(hypotheses, weights);
        }
        Some(self.estimate())
    }

    fn gaussian(&mut self) -> Vec3 {
        let mut draw = || -> f64 { StandardNormal.sample(&mut self.rng) };
        Vec3::new(draw(), draw(), draw())
    }

    /// A particle around `hypothesis` (its spread plus the fit's) with a random velocity.
    fn draw_at(&mut self, hypothesis: &Hypothesis) -> (Vec3, Vec3) {
        let spread = self.config.spread_m + hypothesis.covariance_m2.map_or(0.0, |c| c.trace().sqrt());
        let p = hypothesis.position + self.gaussian() * spread;
        (p, self.gaussian() * self.config.initial_speed_mps)
    }

    fn initialize(&mut self, hypotheses: &[Hypothesis], weights: &[f64]) {
        let n = self.config.particles;
        for i in 0..n {
            // Hypotheses in proportion to their weights, spread evenly over the particles.
            let particle = self.draw_at(&hypotheses[pick(weights, (i as f64 + 0.5) / n as f64)]);
            self.particles.push(particle);
        }
        self.weights = vec![1.0 / n as f64; n];
    }

    /// Replaces a share [`RENEWAL`] of the particles (every k-th) by new ones drawn at the
    /// snapshot's hypotheses with random velocities, at the mean weight: a lost track can be
    /// found again, and a new one is weighed like the rest.
    fn renew(&mut self, hypotheses: &[Hypothesis], weights: &[f64]) {
        if hypotheses.is_empty() {
            return;
        }
        let n = self.particles.len();
        let every = (1.0 / RENEWAL).round() as usize;
        let offset = self.rng.random_range(0..every);
        for i in (offset..n).step_by(every) {
            let h = pick(weights, self.rng.random());
            self.particles[i] = self.draw_at(&hypotheses[h]);
            self.weights[i] = 1.0 / n as f64;
        }
        let sum: f64 = self.weights.iter().sum();
        self.weights.iter_mut().for_each(|w| *w /= sum);
    }

    fn predict(&mut self, dt_s: f64) {
        let sigma = self.config.acceleration_mps2;
        for i in 0..self.particles.len() {
            let a = self.gaussian() * sigma;
            let (p, v) = self.particles[i];
            self.particles[i] = (p + v * dt_s + a * (0.5 * dt_s * dt_s), v + a * dt_s);
        }
    }

    fn weigh(&mut self, hypotheses: &[Hypothesis], weights: &[f64]) {
        if hypotheses.is_empty() {
            return;
        }
        let size = self.region.max - self.region.min;
        let floor = self.config.miss / (size.x * size.y * size.z).max(1e-9);
        let spread2 = self.config.spread_m * self.config.spread_m;
        let terms: Vec<(Vec3, f64, f64)> = hypotheses
            .iter()
            .zip(weights)
            .map(|(h, w)| {
                // An isotropic Gaussian of the fit's mean variance plus the spread.
                let var = spread2 + h.covariance_m2.map_or(0.0, |c| c.trace() / 3.0);
                (h.position, (1.0 - self.config.miss) * w / (2.0 * std::f64::consts::PI * var).powf(1.5), var)
            })
            .collect();
        for ((p, _), weight) in self.particles.iter().zip(self.weights.iter_mut()) {
            let likelihood: f64 =
                terms.iter().map(|(mu, scale, var)| scale * (-(*p - *mu).length_squared() / (2.0 * var)).exp()).sum();
            *weight *= floor + likelihood;
        }
        let sum: f64 = self.weights.iter().sum();
        if !(sum > 0.0) || !sum.is_finite() {
            let n = self.weights.len();
            self.weights.iter_mut().for_each(|w| *w = 1.0 / n as f64);
            return;
        }
        self.weights.iter_mut().for_each(|w| *w /= sum);
        let ess = 1.0 / self.weights.iter().map(|w| w * w).sum::<f64>();
        if ess < 0.5 * self.weights.len() as f64 {
            self.resample();
        }
    }

    /// Systematic resampling.
    fn resample(&mut self) {
        let n = self.particles.len();
        let offset: f64 = self.rng.random();
        let mut cumulative = 0.0;
        let mut j = 0;
        let mut next = Vec::with_capacity(n);
        for (i, w) in self.weights.iter().enumerate() {
            cumulative += w;
            while j < n && (j as f64 + offset) / n as f64 <= cumulative {
                next.push(self.particles[i]);
                j += 1;
            }
        }
        while next.len() < n {
            next.push(self.particles[n - 1]);
        }
        self.particles = next;
        self.weights = vec![1.0 / n as f64; n];
    }

    /// The mean and spread of the particles within [`MODE_RADIUS_M`] of the particle with the
    /// most weight around it (the posterior's main mode: the mean over two sides of a ring would
    /// lie on neither).
    fn estimate(&self) -> TrackPoint {
        let n = self.particles.len();
        let stride = (n / 200).max(1);
        let r2 = MODE_RADIUS_M * MODE_RADIUS_M;
        let mass = |c: Vec3| -> f64 {
            self.particles
                .iter()
                .zip(&self.weights)
                .filter(|((q, _), _)| (*q - c).length_squared() < r2)
                .map(|(_, w)| w)
                .sum()
        };
        let centre = (0..n).step_by(stride).map(|i| self.particles[i].0).max_by(|a, b| mass(*a).total_cmp(&mass(*b)));
        let centre = centre.unwrap_or(Vec3::ZERO);
        let (mut p, mut v, mut total) = (Vec3::ZERO, Vec3::ZERO, 0.0);
        for ((q, u), w) in self.particles.iter().zip(&self.weights) {
            if (*q - centre).length_squared() < r2 {
                p += *q * *w;
                v += *u * *w;
                total += w;
            }
        }
        let (p, v) = if total > 0.0 { (p / total, v / total) } else { (centre, Vec3::ZERO) };
        let mut var = Vec3::ZERO;
        for ((q, _), w) in self.particles.iter().zip(&self.weights) {
            if (*q - centre).length_squared() < r2 {
                let d = *q - p;
                var += d * d * (*w / total.max(f64::MIN_POSITIVE));
            }
        }
        TrackPoint { position: p, velocity: v, position_std_m: Vec3::new(var.x.sqrt(), var.y.sqrt(), var.z.sqrt()) }
    }
}

/// Share of the particles renewed at every snapshot's hypotheses.
const RENEWAL: f64 = 0.05;

/// Radius (m) of the posterior mode [`Tracker`] reports.
const MODE_RADIUS_M: f64 = 3.0;

/// The index whose cumulative weight first reaches `u` in [0, 1).
fn pick(weights: &[f64], u: f64) -> usize {
    let mut cumulative = 0.0;
    for (i, w) in weights.iter().enumerate() {
        cumulative += w;
        if u < cumulative {
            return i;
        }
    }
    weights.len() - 1
}
