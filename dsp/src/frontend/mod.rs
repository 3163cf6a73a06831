//! The CSI front end shared by synthetic and real CFRs (paper section II-A): optional alignment of
//! each snapshot on the static echo ([`AlignKind`]), optional static-clutter suppression along slow
//! time, a unitary IFFT over the K subcarriers, truncation to the first L delay taps, and
//! amplitude/phase features.
//!
//! Feature order, for one snapshot of one receiver with ports (tx, rx) and taps l < L, and
//! `port = tx * N_rx + rx`:
//! - `phase = raw`: `h = [A, Phi]`, d = 2 N_tx N_rx L, with `A[port * L + l] = |H_cir|` and
//!   `Phi[port * L + l] = arg H_cir` in (-pi, pi];
//! - `phase = sincos`: `h = [A, cos Phi, sin Phi]`, d = 3 N_tx N_rx L.

mod align;
mod clutter;
mod timing;

pub use align::{AlignKind, Aligner};
pub use clutter::{ClutterFilter, ClutterKind};
pub use timing::{advance, local_lines, ClockEstimator};

use std::sync::Arc;

use num_complex::Complex32;
use rayon::prelude::*;
use rustfft::{Fft, FftPlanner};
use serde::{Deserialize, Serialize};

use crate::{Named, UnknownName};

/// How the phase of each tap enters the feature vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PhaseForm {
    /// The angle in radians, (-pi, pi].
    #[default]
    Raw,
    /// cos and sin of the angle (no wrap discontinuity).
    Sincos,
}

impl Named for PhaseForm {
    const WHAT: &'static str = "phase form";
    const ALL: &'static [Self] = &[PhaseForm::Raw, PhaseForm::Sincos];

    /// The lowercase name used on the command line and in file attributes.
    fn name(self) -> &'static str {
        match self {
            PhaseForm::Raw => "raw",
            PhaseForm::Sincos => "sincos",
        }
    }
}

impl std::str::FromStr for PhaseForm {
    type Err = UnknownName;

    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Self::parse(s)
    }
}

/// Front-end settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrontEndConfig {
    /// Delay taps kept after the IFFT, L (tap spacing 1 / (K * subcarrier spacing)).
    pub taps: usize,
    /// Alignment on the static echo, before the clutter filter.
    pub align: AlignKind,
    /// Static-clutter suppression before the IFFT.
    pub clutter: ClutterKind,
    /// Window of the `mean` and `centred` clutter filters, in snapshots.
    pub window: usize,
    /// Phase representation.
    pub phase: PhaseForm,
}

impl FrontEndConfig {
    /// The amplitude columns A at the start of a feature vector of length `feature_len`
    /// (`[A, Phi]` or `[A, cos Phi, sin Phi]`).
    pub fn amplitude_len(&self, feature_len: usize) -> usize {
        match self.phase {
            PhaseForm::Raw => feature_len / 2,
            PhaseForm::Sincos => feature_len / 3,
        }
    }
}

impl Default for FrontEndConfig {
    fn default() -> Self {
        Self { taps: 64, align: AlignKind::None, clutter: ClutterKind::None, window: 64, phase: PhaseForm::Raw }
    }
}

/// Settings that do not fit the CFR.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FrontEndError {
    /// L must lie in 1..=K.
    #[error("taps = {taps} must lie in 1..={subcarriers} (the number of subcarriers)")]
    Taps {
        /// Requested L.
        taps: usize,
        /// K of the CFR.
        subcarriers: usize,
    },
    /// The clutter window must be at least one snapshot.
    #[error("the clutter window must be at least 1 snapshot")]
    Window,
    /// A snapshot-by-snapshot consumer was given a filter that needs later snapshots.
    #[error("the `{0}` clutter filter needs the snapshots after each one; this path filters snapshot by snapshot (use mean or diff)")]
    NotCausal(&'static str),
}

/// A planned front end for CFRs of `ports` port pairs and `subcarriers` subcarriers. The FFT is
/// planned once and reused; snapshots are processed in parallel blocks.
#[derive(Clone)]
pub struct FrontEnd {
    config: FrontEndConfig,
    ports: usize,
    subcarriers: usize,
    ifft: Arc<dyn Fft<f32>>,
}

impl std::fmt::Debug for FrontEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrontEnd")
            .field("config", &self.config)
            .field("ports", &self.ports)
            .field("subcarriers", &self.subcarriers)
            .finish()
    }
}

/// Snapshots per parallel work item: large enough to amortize scheduling, small enough for cache.
const BLOCK_SNAPSHOTS: usize = 32;

impl FrontEnd {
    /// Plans the front end; `ports` = N_tx * N_rx.
    pub fn new(config: FrontEndConfig, ports: usize, subcarriers: usize) -> Result<Self, FrontEndError> {
        if config.taps == 0 || config.taps > subcarriers {
            return Err(FrontEndError::Taps { taps: config.taps, subcarriers });
        }
        if config.window == 0 {
            return Err(FrontEndError::Window);
        }
        let ifft = FftPlanner::new().plan_fft_inverse(subcarriers);
        Ok(Self { config, ports, subcarriers, ifft })
    }

    /// The settings.
    pub fn config(&self) -> &FrontEndConfig {
        &self.config
    }

    /// Feature length d per snapshot (see the module docs for the order).
    pub fn feature_len(&self) -> usize {
        let parts = match self.config.phase {
            PhaseForm::Raw => 2,
            PhaseForm::Sincos => 3,
        };
        parts * self.ports * self.config.taps
    }

    /// An aligner in its initial state, for one receiver's flight.
    pub fn aligner(&self) -> Aligner {
        Aligner::new(self.config.align, self.ports, self.subcarriers)
    }

    /// A clutter filter in its initial state, for one receiver's flight.
    pub fn clutter_filter(&self) -> ClutterFilter {
        ClutterFilter::new(self.config.clutter, self.config.window, self.ports * self.subcarriers)
    }

    /// The first L taps of the unitary IFFT, `[snapshot][port][tap]`, of `cfr` given as
    /// `[snapshot][port][subcarrier]` (no clutter filtering: that is stateful, see
    /// [`FrontEnd::clutter_filter`]).
    pub fn taps(&self, cfr: &[Complex32]) -> Vec<Complex32> {
        let taps = self.config.taps;
        self.map_snapshots(cfr, self.ports * taps, |cir, out| {
            for (port, out) in out.chunks_exact_mut(taps).enumerate() {
                out.copy_from_slice(&cir[port * self.subcarriers..port * self.subcarriers + taps]);
            }
        })
    }

    /// Feature vectors `[snapshot][d]` of `cfr` (`[snapshot][port][subcarrier]`).
    pub fn features(&self, cfr: &[Complex32]) -> Vec<f32> {
        let (taps, ports, phase) = (self.config.taps, self.ports, self.config.phase);
        let block = ports * taps;
        self.map_snapshots(cfr, self.feature_len(), |cir, out| {
            for port in 0..ports {
                let kept = &cir[port * self.subcarriers..port * self.subcarriers + taps];
                for (l, h) in kept.iter().enumerate() {
                    let i = port * taps + l;
                    out[i] = h.norm();
                    match phase {
                        PhaseForm::Raw => out[block + i] = h.arg(),
                        PhaseForm::Sincos => {
                            let (sin, cos) = h.arg().sin_cos();
                            out[block + i] = cos;
                            out[2 * block + i] = sin;
                        }
                    }
                }
            }
        })
    }

    /// Runs the scaled IFFT on blocks of snapshots in parallel and lets `emit` turn each
    /// snapshot's full CIR (`[port][K]`) into `out_len` outputs.
    fn map_snapshots<T, F>(&self, cfr: &[Complex32], out_len: usize, emit: F) -> Vec<T>
    where
        T: Copy + Default + Send,
        F: Fn(&[Complex32], &mut [T]) + Sync,
    {
        let width = self.ports * self.subcarriers;
        assert_eq!(cfr.len() % width, 0, "CFR length must be a whole number of snapshots");
        let snapshots = cfr.len() / width;
        let mut out = vec![T::default(); snapshots * out_len];
        let scale = 1.0 / (self.subcarriers as f32).sqrt();
        let scratch_len = self.ifft.get_inplace_scratch_len();
        out.par_chunks_mut(BLOCK_SNAPSHOTS * out_len).zip(cfr.par_chunks(BLOCK_SNAPSHOTS * width)).for_each_init(
            || (Vec::with_capacity(BLOCK_SNAPSHOTS * width), vec![Complex32::default(); scratch_len]),
            |(buffer, scratch), (out, input)| {
                buffer.clear();
                buffer.extend(input.iter().map(|x| x * scale));
                self.ifft.process_with_scratch(buffer, scratch);
                for (cir, out) in buffer.chunks_exact(width).zip(out.chunks_exact_mut(out_len)) {
                    emit(cir, out);
                }
            },
        );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn front_end(taps: usize, phase: PhaseForm, k: usize) -> FrontEnd {
        FrontEnd::new(FrontEndConfig { taps, phase, ..Default::default() }, 1, k).unwrap()
    }

    /// Direct DFT, an independent route: x[n] = K^-1/2 sum_k X[k] exp(+j 2 pi k n / K).
    fn idft(x: &[Complex32], n: usize) -> Complex32 {
        let k_len = x.len() as f64;
        let (mut re, mut im) = (0.0f64, 0.0f64);
        for (k, v) in x.iter().enumerate() {
            let (s, c) = (2.0 * std::f64::consts::PI * (k * n) as f64 / k_len).sin_cos();
            re += v.re as f64 * c - v.im as f64 * s;
            im += v.re as f64 * s + v.im as f64 * c;
        }
        Complex32::new((re / k_len.sqrt()) as f32, (im / k_len.sqrt()) as f32)
    }

    #[test]
    fn taps_equal_direct_unitary_idft_and_features_follow_documented_order() {
        let k = 48;
        let cfr: Vec<Complex32> =
            (0..3 * k).map(|i| Complex32::new((i as f32 * 0.37).sin(), (i as f32 * 0.11).cos())).collect();
        let fe = front_end(5, PhaseForm::Sincos, k);
        let taps = fe.taps(&cfr);
        let feats = fe.features(&cfr);
        assert_eq!(fe.feature_len(), 15);
        for s in 0..3 {
            for l in 0..5 {
                let want = idft(&cfr[s * k..(s + 1) * k], l);
                assert!((taps[s * 5 + l] - want).norm() < 1e-5);
                let f = &feats[s * 15..(s + 1) * 15];
                assert!((f[l] - want.norm()).abs() < 1e-5);
                assert!((f[5 + l] - want.arg().cos()).abs() < 1e-4);
                assert!((f[10 + l] - want.arg().sin()).abs() < 1e-4);
            }
        }
    }

    #[test]
    fn bad_settings_are_rejected() {
        let cfg = FrontEndConfig { taps: 65, ..Default::default() };
        assert_eq!(FrontEnd::new(cfg, 1, 64).unwrap_err(), FrontEndError::Taps { taps: 65, subcarriers: 64 });
        let cfg = FrontEndConfig { window: 0, ..Default::default() };
        assert_eq!(FrontEnd::new(cfg, 1, 64).unwrap_err(), FrontEndError::Window);
    }
}
