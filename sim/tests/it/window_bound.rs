//! The bound over a window of snapshots (`skysense_sim::bound::motion`): its Doppler model
//! against the Fisher information of finite differences of the simulated CFRs along a
//! constant-velocity window, its track model against the static integration it must reduce to
//! for a hovering UAV, the ordering of the models, and what the Doppler adds at the testbed.

use nalgebra::{DMatrix, Matrix6};
use num_complex::Complex64;
use skysense_sim::bound::window_fisher;
use skysense_sim::{
    echo_crb, window_crb, Axes, EchoTerms, Motion, NoiseModel, PathKind, Simulator, TargetState, Vec3, Window,
};

use crate::util::shipped;

fn with_snr(name: &str, snr_db: f64) -> Simulator {
    let mut scene = shipped(name);
    scene.noise = NoiseModel::Snr { snr: 10f64.powf(snr_db / 10.0) };
    Simulator::new(&scene)
}

fn flying(p: Vec3, v: Vec3) -> TargetState {
    TargetState { position: p, velocity: v }
}

/// 8 snapshots 1 ms apart: at 5 m/s the UAV moves 35 mm, about a carrier wavelength of path.
const WINDOW: Window = Window { snapshots: 8, interval_s: 1e-3 };

/// The `Doppler` model's Fisher information of `(p, v T)` by another route: central differences
/// of the simulated CFRs of the kept paths stacked over the window's snapshots, one unknown
/// complex amplitude shared by the window (one column: the stacked CFR), rows whitened by each
/// snapshot's noise.
fn finite_difference_fisher(sim: &Simulator, rx: usize, state: &TargetState, direct_only: bool) -> Matrix6<f64> {
    let half = WINDOW.half_s();
    let centre = 0.5 * (WINDOW.snapshots as f64 - 1.0);
    let radio = sim.radio();
    // The stacked, whitened CFR for theta = (p, w).
    let stacked = |theta: [f64; 6]| -> Vec<Complex64> {
        let mut out = Vec::new();
        for k in 0..WINDOW.snapshots {
            let s = (k as f64 - centre) / centre;
            let p = Vec3::new(theta[0] + s * theta[3], theta[1] + s * theta[4], theta[2] + s * theta[5]);
            let all = sim.target_paths(rx, &flying(p, state.velocity));
            let clean = sim.cfr_with_target_paths(rx, &all);
            let variance = sim.scene().noise.variance(&clean.data, radio.subcarrier_spacing_hz, radio.num_subcarriers);
            let kept: Vec<_> = all.into_iter().filter(|p| !direct_only || p.kind == PathKind::Target).collect();
            let cfr = sim.cfr_of_paths(rx, &kept);
            out.extend(cfr.data.iter().map(|v| Complex64::new(v.re.into(), v.im.into()) / variance.sqrt()));
        }
        out
    };
    let (p, w) = (state.position, state.velocity * half);
    let theta = [p.x, p.y, p.z, w.x, w.y, w.z];
    let mu = stacked(theta);
    let n = mu.len();
    let h = 2e-4;
    let mut d = DMatrix::<Complex64>::zeros(n, 6);
    for a in 0..6 {
        let (mut up, mut down) = (theta, theta);
        up[a] += h;
        down[a] -= h;
        let (up, down) = (stacked(up), stacked(down));
        for e in 0..n {
            d[(e, a)] = (up[e] - down[e]) / (2.0 * h);
        }
    }
    let g = DMatrix::from_column_slice(n, 1, &mu);
    let coefficient = (g.adjoint() * &d) / (g.adjoint() * &g)[(0, 0)];
    let info = d.adjoint() * (&d - &g * coefficient);
    Matrix6::from_fn(|i, j| 2.0 * info[(i, j)].re)
}

fn relative(a: &Matrix6<f64>, b: &Matrix6<f64>) -> f64 {
    (a - b).norm() / b.norm()
}

#[test]
fn doppler_terms_match_the_fisher_information_of_the_simulated_cfrs() {
    let sim = with_snr("ilmenau-twin", 20.0);
    let state = flying(Vec3::new(30.0, 60.0, 30.0), Vec3::new(4.0, -3.0, 1.0));
    for rx in 0..3 {
        for (terms, direct_only) in [(EchoTerms::Scene, false), (EchoTerms::Direct, true)] {
            let analytic = window_fisher(&sim, rx, &state, WINDOW, terms, Motion::Doppler).unwrap();
            let numeric = finite_difference_fisher(&sim, rx, &state, direct_only);
            // The analytic form leaves out the amplitudes' and array factors' change with p.
            assert!(relative(&analytic, &numeric) < 0.02, "rx {rx} {terms:?}: {analytic} vs {numeric}");
        }
    }
}

#[test]
fn a_hovering_track_is_the_static_integration_of_its_snapshots() {
    // With v = 0 every snapshot sees the same echo: sum_k s_k = 0 decouples p from v T and the
    // position's information is K times one snapshot's.
    let sim = with_snr("open-field", 10.0);
    let state = flying(Vec3::new(12.0, -7.0, 30.0), Vec3::ZERO);
    for terms in [EchoTerms::Direct, EchoTerms::Scene] {
        let track = window_crb(&sim, &[0, 1, 2], &state, WINDOW, terms, Motion::Track, Axes::Full3d).unwrap();
        let stat = echo_crb(&sim, &[0, 1, 2], &state, WINDOW.snapshots, terms, Axes::Full3d).unwrap();
        let (a, b) = (track.bounded().unwrap(), stat.bounded().unwrap());
        assert!((a.rmse_m / b.rmse_m - 1.0).abs() < 1e-6, "{terms:?}: {} vs {}", a.rmse_m, b.rmse_m);
        assert!((a.gdop / b.gdop - 1.0).abs() < 1e-6);
    }
}

#[test]
fn coherence_adds_information_and_hovering_stays_finite() {
    let sim = with_snr("ilmenau-twin", 20.0);
    let receivers = [0, 1, 2];
    let mut compared = Vec::new();
    for v in [Vec3::new(5.0, 0.0, 0.0), Vec3::new(0.0, 4.0, -2.0), Vec3::ZERO] {
        let state = flying(Vec3::new(20.0, 50.0, 25.0), v);
        for terms in [EchoTerms::Direct, EchoTerms::Bounces, EchoTerms::Scene] {
            let rmse = |motion| {
                let outcome = window_crb(&sim, &receivers, &state, WINDOW, terms, motion, Axes::Full3d).unwrap();
                if let Some(b) = outcome.bounded() {
                    assert!(b.rmse_m.is_finite() && b.covariance_m2.iter().all(|c| c.is_finite()));
                }
                outcome.rmse_m().unwrap_or(f64::INFINITY)
            };
            let (track, doppler) = (rmse(Motion::Track), rmse(Motion::Doppler));
            // Where the track's bound is well conditioned the coherent window only adds
            // information. Where it is kilometres (the ring with bounce amplitudes unknown),
            // J is near singular and the conditioning check (a numerical judgement) may call
            // one of the two `Unbounded` and not the other: both are "not localized".
            if track < 1e3 {
                assert!(doppler <= track * (1.0 + 1e-6), "v {v} {terms:?}: doppler {doppler} vs track {track}");
                compared.push(format!("{v} {terms:?}"));
            }
        }
    }
    // The comparison is made at least with the scene's gains known, at every velocity.
    assert!(compared.len() >= 3, "compared only {compared:?}");
}

#[test]
fn the_window_is_checked() {
    let sim = with_snr("open-field", 10.0);
    let state = flying(Vec3::new(12.0, -7.0, 30.0), Vec3::X);
    for window in [Window { snapshots: 1, interval_s: 1e-3 }, Window { snapshots: 4, interval_s: 0.0 }] {
        let err = window_crb(&sim, &[0], &state, window, EchoTerms::Direct, Motion::Track, Axes::Full3d).unwrap_err();
        assert!(err.to_string().contains("window"), "{err}");
    }
}
