//! Bistatic delay of the UAV echo at one receiver: static-clutter suppression (the front end's
//! slow-time filter, and optionally an empty-scene background CFR), a coarse peak on the CIR of
//! the front end's IFFT, and a fine search of the continuous delay spectrum around it.
//!
//! With subcarriers f_k = (k - K/2) * spacing, a path of delay tau lands on tap
//! tau * K * spacing of the unitary IFFT; the tap spacing is 1 / (K spacing) (12.5 ns, 3.75 m of
//! bistatic range on `open-field`). The fine stage maximizes the delay spectrum
//! P(tau) = sum_ports |sum_k H_k exp(+j 2 pi f_k tau)|^2 (the zero-padded IFFT in the limit of
//! infinite padding): a grid of 1/32 tap over +-1 tap around the coarse peak, then a
//! golden-section search to 1e-6 tap. For one noise-free path its maximum is the path's delay
//! exactly; a second path within a few taps biases it by its sidelobes: on `open-field` the
//! UAV's echoes via the ground (1-5 taps later) moved the strongest peak by 5-18 cm of
//! bistatic range, and leaving out the one that bounces on both legs still by 1-2 cm. So the estimator fits `components` paths jointly by RELAX (Li & Stoica
//! 1996: detect paths one by one on the residual, then re-estimate each path's delay and
//! amplitude against the others until the delays settle) and reports the earliest component
//! whose power is at least `min_component_fraction` of the strongest: the direct bistatic echo,
//! the shortest target path.

use num_complex::{Complex32, Complex64};
use serde::{Deserialize, Serialize};

use crate::frontend::{ClutterFilter, FrontEnd, FrontEndError};
use crate::Named;
use crate::SPEED_OF_LIGHT;

/// Settings of the delay estimator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DelayConfig {
    /// Bistatic ranges searched, [min, max] m (the echo is longer than the direct path).
    pub range_m: [f64; 2],
    /// Half-width of the tracker's gate around the previous estimate, m (`None`: no tracker,
    /// every snapshot searches the whole range).
    pub gate_m: Option<f64>,
    /// A peak weaker than this fraction of the strongest CIR power in the gate is not a
    /// detection.
    pub min_peak_fraction: f64,
    /// Paths fitted jointly by RELAX (1: the plain peak; 4: the echo and its three ground
    /// bounces in the open, before the UAV, after it, and both).
    pub components: usize,
    /// The echo is the earliest fitted component with at least this fraction of the strongest
    /// component's power.
    pub min_component_fraction: f64,
    /// False-alarm probability over the whole CIR of the noise test every component must pass:
    /// its tap-equivalent power K |a|^2 must exceed mu ln(L / p_fa), with mu the mean noise
    /// power per tap, estimated as the median tap power / ln 2 (exact for one port pair,
    /// conservative for more). Keeps RELAX's spare components, fitted to noise peaks when the
    /// echo is weak, from being taken for the earliest path.
    pub false_alarm: f64,
    /// RELAX sweeps at most.
    pub sweeps: usize,
}

impl Default for DelayConfig {
    fn default() -> Self {
        Self {
            range_m: [0.0, 1000.0],
            gate_m: None,
            min_peak_fraction: 0.0,
            components: 4,
            min_component_fraction: 0.05,
            false_alarm: 1e-3,
            sweeps: 100,
        }
    }
}

/// One detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayEstimate {
    /// Bistatic delay tau, s.
    pub delay_s: f64,
    /// Bistatic range c tau (Tx -> UAV -> Rx), m.
    pub range_m: f64,
    /// The coarse peak's tap index (0-based).
    pub tap: usize,
    /// Delay-spectrum power P(tau) at the estimate (CFR units^2).
    pub power: f64,
}

/// The per-receiver estimator; feed it one receiver's snapshots in time order.
#[derive(Debug, Clone)]
pub struct DelayEstimator {
    front_end: FrontEnd,
    clutter: ClutterFilter,
    background: Option<Vec<Complex32>>,
    config: DelayConfig,
    ports: usize,
    subcarriers: usize,
    spacing_hz: f64,
    previous_m: Option<f64>,
}

impl DelayEstimator {
    /// An estimator for CFRs of `ports` port pairs on `subcarriers` subcarriers `spacing_hz` apart;
    /// `front_end` must keep all K taps and carries the clutter filter settings, which must be
    /// causal ([`FrontEndError::NotCausal`] otherwise: the estimator answers each snapshot as it
    /// comes).
    pub fn new(
        front_end: FrontEnd,
        ports: usize,
        subcarriers: usize,
        spacing_hz: f64,
        config: DelayConfig,
    ) -> Result<Self, FrontEndError> {
        let kind = front_end.config().clutter;
        if !kind.is_causal() {
            return Err(FrontEndError::NotCausal(kind.name()));
        }
        let clutter = front_end.clutter_filter();
        Ok(Self { front_end, clutter, background: None, config, ports, subcarriers, spacing_hz, previous_m: None })
    }

    /// Subtracts `background` (an empty-scene CFR, `[port][subcarrier]`) from every snapshot
    /// before the clutter filter: background subtraction.
    pub fn set_background(&mut self, background: Vec<Complex32>) {
        self.background = Some(background);
    }

    /// The tap spacing in delay, 1 / (K spacing), s.
    pub fn tap_s(&self) -> f64 {
        1.0 / (self.subcarriers as f64 * self.spacing_hz)
    }

    /// The echo's delay in one snapshot `cfr` (`[port][subcarrier]`), or `None` when no tap in
    /// the searched range holds a detection.
    pub fn estimate(&mut self, cfr: &[Complex32]) -> Option<DelayEstimate> {
        let mut h = cfr.to_vec();
        if let Some(bg) = &self.background {
            h.iter_mut().zip(bg).for_each(|(x, b)| *x -= b);
        }
        let h = self.clutter.push(h);
        let taps = self.front_end.taps(&h);
        let k = self.subcarriers;
        let tap_m = SPEED_OF_LIGHT * self.tap_s();
        let (mut lo, mut hi) = (self.config.range_m[0], self.config.range_m[1]);
        if let (Some(gate), Some(prev)) = (self.config.gate_m, self.previous_m) {
            (lo, hi) = (lo.max(prev - gate), hi.min(prev + gate));
        }
        let first = (lo / tap_m).floor().max(0.0) as usize;
        let last = ((hi / tap_m).ceil() as usize).min(self.front_end.config().taps - 1);
        let power = |n: usize| {
            (0..self.ports).map(|p| taps[p * self.front_end.config().taps + n].norm_sqr() as f64).sum::<f64>()
        };
        let (tap, peak) = (first..=last).map(|n| (n, power(n))).max_by(|a, b| a.1.total_cmp(&b.1))?;
        let total_max = (0..k.min(self.front_end.config().taps)).map(power).fold(0.0, f64::max);
        if !(peak > 0.0) || peak < self.config.min_peak_fraction * total_max {
            return None;
        }
        let tap_s = self.tap_s();
        // RELAX: detect components one by one on the residual, then refine each against the
        // others. A component is (delay s, per-port amplitudes).
        let mut comps: Vec<(f64, Vec<Complex64>)> = Vec::new();
        for c in 0..self.config.components.max(1) {
            let residual = self.residual(&h, &comps, None);
            let centre = if c == 0 {
                tap as f64 * tap_s
            } else {
                let taps = self.front_end.taps(&residual);
                let l = self.front_end.config().taps;
                let p = |n: usize| (0..self.ports).map(|q| taps[q * l + n].norm_sqr() as f64).sum::<f64>();
                (first..=last).max_by(|a, b| p(*a).total_cmp(&p(*b)))? as f64 * tap_s
            };
            let tau = self.refine(&residual, centre, 1.0);
            comps.push((tau, self.amplitudes(&residual, tau)));
        }
        for _ in 0..self.config.sweeps {
            let mut moved = 0.0f64;
            for i in 0..comps.len() {
                let residual = self.residual(&h, &comps, Some(i));
                let tau = self.refine(&residual, comps[i].0, 0.5);
                moved = moved.max((tau - comps[i].0).abs());
                comps[i] = (tau, self.amplitudes(&residual, tau));
            }
            if moved < 1e-6 * tap_s {
                break;
            }
        }
        let power = |a: &[Complex64]| a.iter().map(|x| x.norm_sqr()).sum::<f64>();
        let strongest = comps.iter().map(|c| power(&c.1)).fold(0.0, f64::max);
        let noise_floor = self.noise_test_power(&taps);
        let (tau, amps) = comps
            .iter()
            .filter(|c| power(&c.1) >= self.config.min_component_fraction * strongest)
            .filter(|c| k as f64 * power(&c.1) > noise_floor)
            .min_by(|a, b| a.0.total_cmp(&b.0))?;
        let range_m = SPEED_OF_LIGHT * tau;
        self.previous_m = Some(range_m);
        Some(DelayEstimate { delay_s: *tau, range_m, tap, power: power(amps) })
    }

    /// The delay maximizing P(tau) of `h` within +-`half_taps` taps of `centre` (s): a grid of
    /// 1/32 tap, then golden section to 1e-6 tap around the best grid point.
    fn refine(&self, h: &[Complex32], centre: f64, half_taps: f64) -> f64 {
        let tap_s = self.tap_s();
        let n = (32.0 * half_taps).round() as i64;
        let spectrum = |tau: f64| self.spectrum(h, tau);
        let (best, _) = (-n..=n)
            .map(|i| centre + i as f64 / 32.0 * tap_s)
            .map(|t| (t, spectrum(t)))
            .fold((centre, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
        golden_max(&spectrum, best - tap_s / 32.0, best + tap_s / 32.0, 1e-6 * tap_s)
    }

    /// The tap power a component must exceed to count as a path (see
    /// [`DelayConfig::false_alarm`]): the median tap power of the CIR `taps` / ln 2 x
    /// ln(L / p_fa).
    fn noise_test_power(&self, taps: &[Complex32]) -> f64 {
        let l = self.front_end.config().taps;
        let mut powers: Vec<f64> =
            (0..l).map(|n| (0..self.ports).map(|p| taps[p * l + n].norm_sqr() as f64).sum()).collect();
        let mid = powers.len() / 2;
        let median = *powers.select_nth_unstable_by(mid, f64::total_cmp).1;
        median / std::f64::consts::LN_2 * (l as f64 / self.config.false_alarm).ln()
    }

    /// Least-squares amplitude of one path of delay `tau` in `h`, per port:
    /// a = K^-1 sum_k H_k exp(+j 2 pi f_k tau).
    fn amplitudes(&self, h: &[Complex32], tau: f64) -> Vec<Complex64> {
        let k = self.subcarriers;
        (0..self.ports).map(|p| self.correlate(&h[p * k..(p + 1) * k], tau) / k as f64).collect()
    }

    /// `h` minus every component but `skip`: H_k - sum_c a_c exp(-j 2 pi f_k tau_c).
    fn residual(&self, h: &[Complex32], comps: &[(f64, Vec<Complex64>)], skip: Option<usize>) -> Vec<Complex32> {
        let k = self.subcarriers;
        let mut r: Vec<Complex64> = h.iter().map(|x| Complex64::new(x.re as f64, x.im as f64)).collect();
        for (c, (tau, amps)) in comps.iter().enumerate() {
            if Some(c) == skip {
                continue;
            }
            for (p, a) in amps.iter().enumerate() {
                let (start, step) = self.phasors(-tau);
                let mut w = start;
                for x in &mut r[p * k..(p + 1) * k] {
                    *x -= a * w;
                    w *= step;
                }
            }
        }
        r.into_iter().map(|x| Complex32::new(x.re as f32, x.im as f32)).collect()
    }

    /// exp(+j 2 pi f_0 tau) and exp(+j 2 pi spacing tau): the first subcarrier's phasor and the
    /// ratio between neighbours, f_k = (k - K/2) spacing.
    fn phasors(&self, tau: f64) -> (Complex64, Complex64) {
        let two_pi = 2.0 * std::f64::consts::PI;
        (
            Complex64::from_polar(1.0, -two_pi * (self.subcarriers / 2) as f64 * self.spacing_hz * tau),
            Complex64::from_polar(1.0, two_pi * self.spacing_hz * tau),
        )
    }

    /// sum_k x_k exp(+j 2 pi f_k tau) over one port's subcarriers.
    fn correlate(&self, x: &[Complex32], tau: f64) -> Complex64 {
        let (mut w, step) = self.phasors(tau);
        let mut acc = Complex64::new(0.0, 0.0);
        for v in x {
            acc += Complex64::new(v.re as f64, v.im as f64) * w;
            w *= step;
        }
        acc
    }

    /// P(tau) = sum_ports |sum_k H_k exp(+j 2 pi f_k tau)|^2 with f_k = (k - K/2) spacing.
    fn spectrum(&self, h: &[Complex32], tau: f64) -> f64 {
        let k = self.subcarriers;
        (0..self.ports).map(|p| self.correlate(&h[p * k..(p + 1) * k], tau).norm_sqr()).sum()
    }
}

/// Maximum of a unimodal `f` on [a, b] by golden-section search to width `tol`.
fn golden_max(f: &impl Fn(f64) -> f64, mut a: f64, mut b: f64, tol: f64) -> f64 {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut c, mut d) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    while b - a > tol {
        if fc > fd {
            (b, d, fd) = (d, c, fc);
            c = b - g * (b - a);
            fc = f(c);
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    0.5 * (a + b)
}
