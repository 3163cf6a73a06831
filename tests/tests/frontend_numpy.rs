//! The front end against numpy: `np.fft.ifft(x, norm="ortho")`, the same truncation and angle,
//! with and without clutter suppression; and a CFR with a known delay.

use num_complex::Complex32;
use skysense_dsp::frontend::{ClutterKind, FrontEnd, FrontEndConfig, PhaseForm};
use skysense_dsp::Named;

use crate::util::{read_f32, run_python, tempdir};

/// numpy reference: writes random CFRs and their features after the given clutter filter.
const NUMPY_FRONT_END: &str = r#"
import sys, numpy as np
out, n, k, taps, clutter, window, phase = sys.argv[1], *map(int, sys.argv[2:5]), sys.argv[5], int(sys.argv[6]), sys.argv[7]
rng = np.random.default_rng(7)
x = (rng.normal(size=(n, k)) + 1j * rng.normal(size=(n, k))).astype(np.complex64)
x.tofile(f"{out}/cfr.bin")
y = x.astype(np.complex128)
if clutter == "mean":
    c = np.cumsum(np.vstack([np.zeros((1, k)), y]), axis=0)
    lo = np.maximum(np.arange(n) + 1 - window, 0)
    y = y - (c[np.arange(n) + 1] - c[lo]) / (np.arange(n) + 1 - lo)[:, None]
elif clutter == "centred":
    c = np.cumsum(np.vstack([np.zeros((1, k)), y]), axis=0)
    lo = np.maximum(np.arange(n) - window // 2, 0)
    hi = np.minimum(np.arange(n) + window // 2 + 1, n)
    y = y - (c[hi] - c[lo]) / (hi - lo)[:, None]
elif clutter == "diff":
    y = np.vstack([np.zeros((1, k)), y[1:] - y[:-1]])
h = np.fft.ifft(y, axis=1, norm="ortho")[:, :taps]
parts = [np.abs(h), np.angle(h)] if phase == "raw" else [np.abs(h), np.cos(np.angle(h)), np.sin(np.angle(h))]
np.concatenate(parts, axis=1).astype("<f4").tofile(f"{out}/features.bin")
"#;

fn compare_with_numpy(clutter: ClutterKind, phase: PhaseForm) {
    let dir = tempdir();
    let (n, k, taps, window) = (200, 1280, 64, 16);
    run_python(
        NUMPY_FRONT_END,
        &[
            dir.path().to_str().unwrap(),
            &n.to_string(),
            &k.to_string(),
            &taps.to_string(),
            clutter.name(),
            &window.to_string(),
            phase.name(),
        ],
    );
    let raw = read_f32(&dir.path().join("cfr.bin"));
    let cfr: Vec<Complex32> = raw.chunks_exact(2).map(|c| Complex32::new(c[0], c[1])).collect();
    let expected = read_f32(&dir.path().join("features.bin"));
    let fe = FrontEnd::new(FrontEndConfig { taps, clutter, window, phase, ..Default::default() }, 1, k).unwrap();
    let mut filter = fe.clutter_filter();
    let (head, tail) = cfr.split_at(77 * k);
    let mut filtered = filter.push(head.to_vec());
    filtered.extend(filter.push(tail.to_vec()));
    filtered.extend(filter.finish());
    let got = fe.features(&filtered);
    assert_eq!(got.len(), expected.len());
    let d = fe.feature_len();
    let (mut err, mut norm) = (0f64, 0f64);
    for (i, (g, e)) in got.iter().zip(&expected).enumerate() {
        let is_angle = phase == PhaseForm::Raw && i % d >= taps;
        let mut diff = (*g - *e) as f64;
        if is_angle {
            diff = (diff + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
        }
        err += diff * diff;
        norm += (*e as f64) * (*e as f64);
    }
    let relative = (err / norm).sqrt();
    assert!(relative < 1e-5, "{clutter:?} {phase:?}: relative error {relative:e}");
}

#[test]
fn raw_phase_matches_numpy() {
    compare_with_numpy(ClutterKind::None, PhaseForm::Raw);
}

#[test]
fn sincos_phase_matches_numpy() {
    compare_with_numpy(ClutterKind::None, PhaseForm::Sincos);
}

#[test]
fn mean_clutter_filter_matches_numpy() {
    compare_with_numpy(ClutterKind::Mean, PhaseForm::Raw);
}

#[test]
fn centred_clutter_filter_matches_numpy() {
    compare_with_numpy(ClutterKind::Centred, PhaseForm::Sincos);
}

#[test]
fn diff_clutter_filter_matches_numpy() {
    compare_with_numpy(ClutterKind::Diff, PhaseForm::Sincos);
}

#[test]
fn a_single_path_peaks_at_its_delay_tap() {
    let (k, spacing) = (1280usize, 62.5e3f64);
    let tau = 7.0 / (k as f64 * spacing);
    let amplitude = 0.25f64;
    let cfr: Vec<Complex32> = (0..k)
        .map(|i| {
            let f = (i as f64 - k as f64 / 2.0) * spacing;
            let phase = -2.0 * std::f64::consts::PI * f * tau;
            Complex32::new((amplitude * phase.cos()) as f32, (amplitude * phase.sin()) as f32)
        })
        .collect();
    let fe = FrontEnd::new(FrontEndConfig::default(), 1, k).unwrap();
    let features = fe.features(&cfr);
    let amplitudes = &features[..64];
    let peak = (0..64).max_by(|&a, &b| amplitudes[a].total_cmp(&amplitudes[b])).unwrap();
    assert_eq!(peak, 7);
    // Unitary IFFT of K equal-magnitude phasors aligned at tap 7: amplitude * sqrt(K) there, ~0 elsewhere.
    let want = amplitude * (k as f64).sqrt();
    assert!((amplitudes[7] as f64 - want).abs() < 1e-4 * want, "{} vs {want}", amplitudes[7]);
    assert!(amplitudes.iter().enumerate().filter(|(i, _)| *i != 7).all(|(_, a)| (*a as f64) < 1e-4 * want));
}
