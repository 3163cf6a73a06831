//! CFR synthesis against a plain DFT and against direct evaluation.

use std::f64::consts::PI;

use num_complex::{Complex32, Complex64};
use skysense_sim::antenna::Array;
use skysense_sim::ofdm::cfr::add_paths;
use skysense_sim::{subcarrier_frequencies, Cfr, ElementPattern, Path, PathKind, Simulator, Vec3};

use crate::util::shipped;

fn path(delay_s: f64, gain: Complex64, departure: Vec3, arrival: Vec3) -> Path {
    Path {
        kind: PathKind::LineOfSight,
        interactions: Vec::new(),
        length_m: delay_s * 299_792_458.0,
        delay_s,
        doppler_hz: 0.0,
        gain,
        departure,
        arrival,
    }
}

/// Plain inverse DFT: h[n] = (1/K) sum_k H[k] exp(+j 2 pi k n / K).
fn idft(h: &[Complex32]) -> Vec<Complex64> {
    let k = h.len();
    (0..k)
        .map(|n| {
            h.iter()
                .enumerate()
                .map(|(i, x)| {
                    let w = Complex64::from_polar(1.0, 2.0 * PI * (i * n % k) as f64 / k as f64);
                    Complex64::new(x.re as f64, x.im as f64) * w
                })
                .sum::<Complex64>()
                / k as f64
        })
        .collect()
}

#[test]
fn single_path_cfr_is_a_phase_ramp_peaking_at_its_tap() {
    let sim = Simulator::new(&shipped("open-field"));
    let radio = sim.radio();
    let (k, spacing) = (radio.num_subcarriers, radio.subcarrier_spacing_hz);
    let a = Complex64::from_polar(1e-3, 0.7);
    for tap in [37.0, 200.25] {
        let tau = tap / (k as f64 * spacing);
        let cfr = sim.cfr_of_paths(0, &[path(tau, a, Vec3::X, Vec3::X)]);
        assert_eq!(cfr.data.len(), k);
        // f_k = 0 at k = K/2: the sample there is the path gain itself.
        let centre = cfr.data[k / 2];
        assert!((Complex64::new(centre.re as f64, centre.im as f64) - a).norm() < 1e-6 * a.norm());
        let step = Complex64::from_polar(1.0, -2.0 * PI * spacing * tau);
        for w in cfr.data.windows(2) {
            let (h0, h1) =
                (Complex64::new(w[0].re as f64, w[0].im as f64), Complex64::new(w[1].re as f64, w[1].im as f64));
            assert!(((h0.norm() - a.norm()) / a.norm()).abs() < 1e-5);
            assert!((h1 / h0 - step).norm() < 1e-5);
        }
        let h = idft(&cfr.data);
        let peak = (0..k).max_by(|&i, &j| h[i].norm().total_cmp(&h[j].norm())).unwrap();
        assert_eq!(peak, tap.round() as usize);
        if tap.fract() == 0.0 {
            assert!((h[peak].norm() - a.norm()).abs() / a.norm() < 1e-5);
            let leak: f64 = (0..k).filter(|&i| i != peak).map(|i| h[i].norm()).fold(0.0, f64::max);
            assert!(leak < 1e-5 * a.norm(), "leakage {leak}");
        }
    }
}

#[test]
fn recurrence_matches_direct_evaluation_with_arrays() {
    let lambda = 299_792_458.0 / 3.75e9;
    let tx = Array::new(1, 4, lambda / 2.0, ElementPattern::Isotropic, 0.3, 0.0);
    let rx = Array::new(2, 3, lambda / 2.0, ElementPattern::Tr38901, -1.0, 0.2);
    let (k, spacing) = (1280, 62.5e3);
    let paths: Vec<Path> = (0..7)
        .map(|i| {
            let f = i as f64;
            let dir = |a: f64, e: f64| Vec3::new(e.cos() * a.cos(), e.cos() * a.sin(), e.sin());
            path(
                (50.0 + 37.3 * f) * 1e-9,
                Complex64::from_polar(1e-4 / (1.0 + f), 0.9 * f),
                dir(0.4 * f, 0.1 * f - 0.3),
                dir(-0.7 * f, 0.05 * f),
            )
        })
        .collect();
    let mut cfr = Cfr::zeros(4, 6, k);
    add_paths(&mut cfr, &paths, &tx, &rx, lambda, spacing);
    let freqs = subcarrier_frequencies(spacing, k);
    let mut worst: f64 = 0.0;
    let scale: f64 = paths.iter().map(|p| p.gain.norm()).sum();
    for t in 0..4 {
        for r in 0..6 {
            for (kk, f) in freqs.iter().enumerate() {
                let direct: Complex64 = paths
                    .iter()
                    .map(|p| {
                        let at = Complex64::from_polar(1.0, 2.0 * PI * tx.elements[t].dot(p.departure) / lambda);
                        let ar = Complex64::from_polar(1.0, 2.0 * PI * rx.elements[r].dot(p.arrival) / lambda);
                        p.gain * at * ar * Complex64::from_polar(1.0, -2.0 * PI * f * p.delay_s)
                    })
                    .sum();
                let got = cfr.port(t, r)[kk];
                worst = worst.max((Complex64::new(got.re as f64, got.im as f64) - direct).norm() / scale);
            }
        }
    }
    assert!(worst < 2e-6, "worst relative error {worst}");
}

#[test]
fn noise_has_the_configured_variance() {
    // open-field uses a fixed SNR of 30 dB against the mean |H|^2 of the noiseless CFR.
    let sim = Simulator::new(&shipped("open-field"));
    let state = skysense_sim::TargetState { position: Vec3::new(5.0, 5.0, 20.0), velocity: Vec3::ZERO };
    let clean = sim.clean_cfr(0, &state);
    let signal: f64 = clean.data.iter().map(|h| h.norm_sqr() as f64).sum::<f64>() / clean.data.len() as f64;
    let mut noise = 0.0;
    let draws = 20;
    for seed in 0..draws {
        let noisy = sim.cfr(0, &state, seed);
        noise += noisy.data.iter().zip(&clean.data).map(|(a, b)| (a - b).norm_sqr() as f64).sum::<f64>();
    }
    let variance = noise / (draws as usize * clean.data.len()) as f64;
    let snr_db = 10.0 * (signal / variance).log10();
    assert!((snr_db - 30.0).abs() < 0.2, "measured SNR {snr_db} dB");
}

#[test]
fn cached_static_cfr_plus_target_paths_equals_synthesis_of_all_paths() {
    // street-canyon: 4-element ULA at the Tx, 2 x 2 UPA at RX0, diffuse scattering on.
    let sim = Simulator::new(&shipped("street-canyon"));
    let state = skysense_sim::TargetState { position: Vec3::new(-10.0, 2.0, 20.0), velocity: Vec3::new(5.0, 1.0, 0.0) };
    for rx in 0..sim.receivers().len() {
        let all = sim.cfr_of_paths(rx, &sim.paths(rx, &state));
        let cached = sim.clean_cfr(rx, &state);
        assert_eq!((cached.num_tx, cached.num_rx), (4, if rx == 0 { 4 } else { 1 }));
        let scale: f32 = all.data.iter().map(|h| h.norm()).fold(0.0, f32::max);
        for (a, b) in all.data.iter().zip(&cached.data) {
            assert!((a - b).norm() <= 1e-5 * scale);
        }
    }
}
