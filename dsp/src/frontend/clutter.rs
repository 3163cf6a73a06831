//! Static-clutter suppression along slow time, per port and subcarrier, applied before the IFFT.
//! The real testbed's static echo (buildings, ground) is tens of dB above the UAV's, so without it
//! the first taps hold mostly the background.

use std::collections::VecDeque;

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
    /// start, of those available): a causal moving-average canceller. Its first snapshots of a
    /// flight are a warm-up (the first one becomes zero).
    Mean,
    /// First difference x[n] - x[n-1]; the first snapshot of a flight becomes zero.
    Diff,
    /// Subtract the mean of the 2 floor(W/2) + 1 snapshots centred on this one (at a flight's
    /// ends, of those available): no warm-up and no lag, but each output waits for the floor(W/2)
    /// snapshots after it, so it serves recorded flights, not a live stream.
    Centred,
}

impl ClutterKind {
    /// Whether each output depends only on the snapshots up to its own (`centred` does not).
    pub fn is_causal(self) -> bool {
        self != ClutterKind::Centred
    }
}

impl Named for ClutterKind {
    const WHAT: &'static str = "clutter filter";
    const ALL: &'static [Self] = &[ClutterKind::None, ClutterKind::Mean, ClutterKind::Diff, ClutterKind::Centred];

    /// The lowercase name used on the command line and in file attributes.
    fn name(self) -> &'static str {
        match self {
            ClutterKind::None => "none",
            ClutterKind::Mean => "mean",
            ClutterKind::Diff => "diff",
            ClutterKind::Centred => "centred",
        }
    }
}

impl std::str::FromStr for ClutterKind {
    type Err = UnknownName;

    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Self::parse(s)
    }
}

/// The filter's state for one receiver's flight: push snapshots in time order, chunk by chunk,
/// and take the filtered snapshots that are ready; [`ClutterFilter::finish`] gives the rest at
/// the flight's end. The causal kinds return every snapshot at once; `centred` returns each one
/// floor(W/2) snapshots later.
#[derive(Debug, Clone)]
pub struct ClutterFilter {
    kind: ClutterKind,
    window: usize,
    width: usize,
    /// `Mean`: the last `window` snapshots (ring buffer); `Diff`: the previous one; `Centred`:
    /// the snapshots `ready - half .. seen` (clipped at 0), oldest first.
    history: VecDeque<Complex32>,
    /// Running sum of the snapshots in `history` (`Mean`, `Centred`; f64 so that long flights do
    /// not drift).
    sum: Vec<Complex64>,
    /// Snapshots pushed so far.
    seen: usize,
    /// Snapshots returned so far (`Centred`).
    ready: usize,
}

impl ClutterFilter {
    /// A filter for snapshots of `width` complex values (N_tx * N_rx * K) and a window of
    /// `window` snapshots (used by `Mean` and `Centred`; at least 1).
    pub fn new(kind: ClutterKind, window: usize, width: usize) -> Self {
        let window = window.max(1);
        let rows = match kind {
            ClutterKind::None => 0,
            ClutterKind::Mean => window,
            ClutterKind::Diff => 1,
            ClutterKind::Centred => 2 * (window / 2) + 1,
        };
        let sums = if matches!(kind, ClutterKind::Mean | ClutterKind::Centred) { width } else { 0 };
        let mut history = VecDeque::with_capacity(rows * width);
        if matches!(kind, ClutterKind::Mean | ClutterKind::Diff) {
            history.resize(rows * width, Complex32::new(0.0, 0.0));
        }
        Self { kind, window, width, history, sum: vec![Complex64::new(0.0, 0.0); sums], seen: 0, ready: 0 }
    }

    /// Pushes `snapshots` (a whole number of snapshots of `width` values) and returns the
    /// filtered snapshots that are ready, in time order, in the same buffer (no copy of a
    /// chunk is made).
    pub fn push(&mut self, mut snapshots: Vec<Complex32>) -> Vec<Complex32> {
        let width = self.width;
        match self.kind {
            ClutterKind::None => {}
            ClutterKind::Mean => snapshots.chunks_exact_mut(width).for_each(|s| self.mean_step(s)),
            ClutterKind::Diff => snapshots.chunks_exact_mut(width).for_each(|s| self.diff_step(s)),
            ClutterKind::Centred => {
                // Output j goes to row j, never ahead of the input row being read: each input
                // row is copied into the history before any output is written.
                let half = self.window / 2;
                let mut written = 0;
                for row in 0..snapshots.len() / width {
                    let snapshot = &snapshots[row * width..(row + 1) * width];
                    self.history.extend(snapshot);
                    for (s, x) in self.sum.iter_mut().zip(snapshot) {
                        *s += Complex64::new(x.re as f64, x.im as f64);
                    }
                    self.seen += 1;
                    if self.seen > self.ready + half {
                        self.centred_step(&mut snapshots[written * width..(written + 1) * width]);
                        written += 1;
                    }
                }
                snapshots.truncate(written * width);
            }
        }
        snapshots
    }

    /// The filtered snapshots still held back at the flight's end (`centred`; none for the
    /// causal kinds).
    pub fn finish(&mut self) -> Vec<Complex32> {
        if self.kind != ClutterKind::Centred {
            return Vec::new();
        }
        let mut out = vec![Complex32::new(0.0, 0.0); (self.seen - self.ready) * self.width];
        for row in out.chunks_exact_mut(self.width) {
            self.centred_step(row);
        }
        out
    }

    /// Writes snapshot `ready` against the mean of `history` into `out` (`width` values) and
    /// drops the snapshot that leaves the next one's window.
    fn centred_step(&mut self, out: &mut [Complex32]) {
        let half = self.window / 2;
        let first = self.ready.saturating_sub(half);
        let count = (self.history.len() / self.width) as f64;
        let row = (self.ready - first) * self.width;
        for (e, out) in out.iter_mut().enumerate() {
            let x = self.history[row + e];
            let mean = self.sum[e] / count;
            *out = Complex32::new((x.re as f64 - mean.re) as f32, (x.im as f64 - mean.im) as f32);
        }
        self.ready += 1;
        if self.ready > half {
            for (s, x) in self.sum.iter_mut().zip(self.history.drain(..self.width)) {
                *s -= Complex64::new(x.re as f64, x.im as f64);
            }
        }
    }

    fn mean_step(&mut self, snapshot: &mut [Complex32]) {
        let slot = self.seen % self.window;
        let full = self.seen >= self.window;
        let count = (self.seen + 1).min(self.window) as f64;
        let row = self.history.range_mut(slot * self.width..(slot + 1) * self.width);
        for ((x, old), sum) in snapshot.iter_mut().zip(row).zip(self.sum.iter_mut()) {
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

    /// Pushes `xs` in chunks of `chunk` and collects every output, the held-back ones included.
    fn filtered(kind: ClutterKind, window: usize, xs: &[Complex32], chunk: usize) -> Vec<Complex32> {
        let mut filter = ClutterFilter::new(kind, window, 1);
        let mut out: Vec<Complex32> = xs.chunks(chunk).flat_map(|part| filter.push(part.to_vec())).collect();
        out.extend(filter.finish());
        out
    }

    #[test]
    fn mean_filter_equals_direct_trailing_mean_across_chunk_boundaries() {
        let xs: Vec<Complex32> = (0..10).map(|i| c((i * i) as f32 * 0.5 + 3.0)).collect();
        let out = filtered(ClutterKind::Mean, 3, &xs, 4);
        for n in 0..xs.len() {
            let lo = n.saturating_sub(2);
            let mean: Complex32 = xs[lo..=n].iter().sum::<Complex32>() / (n - lo + 1) as f32;
            assert!((out[n] - (xs[n] - mean)).norm() < 1e-4, "snapshot {n}");
        }
    }

    #[test]
    fn centred_filter_equals_direct_centred_mean_for_any_chunking() {
        let xs: Vec<Complex32> = (0..13).map(|i| c((i * i) as f32 * 0.25 - i as f32)).collect();
        for window in [1, 4, 5, 30] {
            let half = window / 2;
            for chunk in [1, 3, 13] {
                let out = filtered(ClutterKind::Centred, window, &xs, chunk);
                assert_eq!(out.len(), xs.len(), "window {window}, chunk {chunk}");
                for n in 0..xs.len() {
                    let (lo, hi) = (n.saturating_sub(half), (n + half + 1).min(xs.len()));
                    let mean: Complex32 = xs[lo..hi].iter().sum::<Complex32>() / (hi - lo) as f32;
                    assert!((out[n] - (xs[n] - mean)).norm() < 1e-4, "window {window}, chunk {chunk}, snapshot {n}");
                }
            }
        }
        let mut filter = ClutterFilter::new(ClutterKind::Centred, 4, 1);
        assert!(filter.push(xs[..2].to_vec()).is_empty(), "the first output waits for 2 snapshots after it");
        assert_eq!(filter.push(xs[2..3].to_vec()).len(), 1);
        assert!(!ClutterKind::Centred.is_causal() && ClutterKind::Mean.is_causal());
    }

    #[test]
    fn constant_background_is_removed_and_diff_is_first_difference() {
        let xs: Vec<Complex32> = (0..6).map(|i| c(7.0) + c(i as f32)).collect();
        let out = filtered(ClutterKind::Diff, 1, &xs, 6);
        assert_eq!(out[0], Complex32::new(0.0, 0.0));
        for n in 1..6 {
            assert_eq!(out[n], xs[n] - xs[n - 1]);
        }
        for kind in [ClutterKind::Mean, ClutterKind::Centred] {
            let still = filtered(kind, 4, &[c(5.0); 8], 3);
            assert!(still.len() == 8 && still.iter().all(|x| x.norm() < 1e-6), "{kind:?}");
        }
    }
}
