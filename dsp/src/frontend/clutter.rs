//! Static-clutter suppression along slow time, per port and subcarrier, applied before the IFFT.
//! The real testbed's static echo (buildings, ground) is tens of dB above the UAV's, so without it
//! the first taps hold mostly the background.

use num_complex::{Complex32, Complex64};
use serde::{Deserialize, Serialize};

use crate::{Named, UnknownName};

/// Which static-clutter filter runs along slow time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClutterKind {
    /// No suppression.
    #[default]
    None,
    /// Subtract the mean of the W most recent snapshots (the current one included; at a flight's
    /// start, of those available): a causal moving-average canceller.
    Mean,
    /// First difference x[n] - x[n-1]; the first snapshot of a flight becomes zero.
    Diff,
}

impl Named for ClutterKind {
    const WHAT: &'static str = "clutter filter";
    const ALL: &'static [Self] = &[ClutterKind::None, ClutterKind::Mean, ClutterKind::Diff];

    /// The lowercase name used on the command line and in file attributes.
    fn name(self) -> &'static str {
        match self {
            ClutterKind::None => "none",
            ClutterKind::Mean => "mean",
            ClutterKind::Diff => "diff",
        }
    }
}

impl std::str::FromStr for ClutterKind {
    type Err = UnknownName;

    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Self::parse(s)
    }
}

/// The filter's state for one receiver's flight; feed snapshots in time order, chunk by chunk.
#[derive(Debug, Clone)]
pub struct ClutterFilter {
    kind: ClutterKind,
    window: usize,
    width: usize,
    /// The last `window` snapshots (ring buffer), for `Mean`; the previous one, for `Diff`.
    history: Vec<Complex32>,
    /// Running sum of the snapshots in `history`, for `Mean` (f64 so that long flights do not drift).
    sum: Vec<Complex64>,
    seen: usize,
}

impl ClutterFilter {
    /// A filter for snapshots of `width` complex values (N_tx * N_rx * K) and a window of
    /// `window` snapshots (used by `Mean` only; at least 1).
    pub fn new(kind: ClutterKind, window: usize, width: usize) -> Self {
        let rows = match kind {
            ClutterKind::None => 0,
            ClutterKind::Mean => window.max(1),
            ClutterKind::Diff => 1,
        };
        let sums = if kind == ClutterKind::Mean { width } else { 0 };
        Self {
            kind,
            window: window.max(1),
            width,
            history: vec![Complex32::new(0.0, 0.0); rows * width],
            sum: vec![Complex64::new(0.0, 0.0); sums],
            seen: 0,
        }
    }

    /// Filters `snapshots` (a whole number of snapshots of `width` values) in place.
    pub fn apply(&mut self, snapshots: &mut [Complex32]) {
        match self.kind {
            ClutterKind::None => {}
            ClutterKind::Mean => snapshots.chunks_exact_mut(self.width).for_each(|s| self.mean_step(s)),
            ClutterKind::Diff => snapshots.chunks_exact_mut(self.width).for_each(|s| self.diff_step(s)),
        }
    }

    fn mean_step(&mut self, snapshot: &mut [Complex32]) {
        let slot = self.seen % self.window;
        let row = &mut self.history[slot * self.width..(slot + 1) * self.width];
        let full = self.seen >= self.window;
        let count = (self.seen + 1).min(self.window) as f64;
        for ((x, old), sum) in snapshot.iter_mut().zip(row.iter_mut()).zip(self.sum.iter_mut()) {
            if full {
                *sum -= Complex64::new(old.re as f64, old.im as f64);
            }
            *sum += Complex64::new(x.re as f64, x.im as f64);
            *old = *x;
            let mean = *sum / count;
            *x = Complex32::new((x.re as f64 - mean.re) as f32, (x.im as f64 - mean.im) as f32);
        }
        self.seen += 1;
    }

    fn diff_step(&mut self, snapshot: &mut [Complex32]) {
        let first = self.seen == 0;
        for (x, prev) in snapshot.iter_mut().zip(self.history.iter_mut()) {
            let current = *x;
            *x = if first { Complex32::new(0.0, 0.0) } else { current - *prev };
            *prev = current;
        }
        self.seen += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(re: f32) -> Complex32 {
        Complex32::new(re, -re)
    }

    #[test]
    fn mean_filter_equals_direct_trailing_mean_across_chunk_boundaries() {
        let xs: Vec<Complex32> = (0..10).map(|i| c((i * i) as f32 * 0.5 + 3.0)).collect();
        let mut filter = ClutterFilter::new(ClutterKind::Mean, 3, 1);
        let mut out = xs.clone();
        let (a, b) = out.split_at_mut(4);
        filter.apply(a);
        filter.apply(b);
        for n in 0..xs.len() {
            let lo = n.saturating_sub(2);
            let mean: Complex32 = xs[lo..=n].iter().sum::<Complex32>() / (n - lo + 1) as f32;
            assert!((out[n] - (xs[n] - mean)).norm() < 1e-4, "snapshot {n}");
        }
    }

    #[test]
    fn constant_background_is_removed_and_diff_is_first_difference() {
        let xs: Vec<Complex32> = (0..6).map(|i| c(7.0) + c(i as f32)).collect();
        let mut out = xs.clone();
        ClutterFilter::new(ClutterKind::Diff, 1, 1).apply(&mut out);
        assert_eq!(out[0], Complex32::new(0.0, 0.0));
        for n in 1..6 {
            assert_eq!(out[n], xs[n] - xs[n - 1]);
        }
        let mut still = vec![c(5.0); 8];
        ClutterFilter::new(ClutterKind::Mean, 4, 1).apply(&mut still);
        assert!(still.iter().all(|x| x.norm() < 1e-6));
    }
}
