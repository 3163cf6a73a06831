//! The bound from the UAV's whole echo (`skysense_sim::bound::multipath`): its delay gradients
//! against finite differences of the simulator's path delays, its scene terms against the
//! Fisher information of finite differences of the simulated CFR, the direct-echo case
//! against the delay bound, and what the bounces do to the ring at ilmenau-twin.

use nalgebra::{DMatrix, Matrix3};
use num_complex::Complex64;
use skysense_sim::bound::{echo_fisher, echo_snr, path_delay_gradient};
use skysense_sim::{echo_crb, simulator_crb, Axes, EchoTerms, NoiseModel, Simulator, TargetState, Vec3};

use crate::util::shipped;

fn with_snr(name: &str, snr_db: f64) -> Simulator {
    let mut scene = shipped(name);
    scene.noise = NoiseModel::Snr { snr: 10f64.powf(snr_db / 10.0) };
    Simulator::new(&scene)
}

fn state(x: f64, y: f64, z: f64) -> TargetState {
    TargetState { position: Vec3::new(x, y, z), velocity: Vec3::ZERO }
}

fn frobenius_rel(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    (a - b).norm() / b.norm()
}

#[test]
fn delay_gradients_of_every_uav_path_match_finite_differences() {
    // Street canyon: echoes with facade and ground bounces on either leg and both.
    let sim = with_snr("street-canyon", 20.0);
    let (tx, h) = (sim.transmitter().position, 1e-4);
    let (mut checked, mut bounced) = (0, 0);
    for p in [Vec3::new(-40.0, 18.0, 12.0), Vec3::new(-20.0, 15.0, 30.0)] {
        for rx in 0..sim.receivers().len() {
            let receiver = sim.receivers()[rx].position;
            let paths = sim.target_paths(rx, &state(p.x, p.y, p.z));
            for path in &paths {
                let g = path_delay_gradient(path, tx, receiver, p);
                for (axis, step) in [Vec3::X, Vec3::Y, Vec3::Z].into_iter().enumerate() {
                    let delay = |q: Vec3| {
                        let moved = sim.target_paths(rx, &state(q.x, q.y, q.z));
                        let twin = moved.iter().find(|m| {
                            m.kind == path.kind
                                && m.interactions.len() == path.interactions.len()
                                && m.interactions
                                    .iter()
                                    .zip(&path.interactions)
                                    .all(|(a, b)| a.kind == b.kind && (a.point - b.point).length() < 0.01)
                        });
                        twin.map(|t| t.delay_s)
                    };
                    let (Some(up), Some(down)) = (delay(p + step * h), delay(p - step * h)) else { continue };
                    let fd = (up - down) / (2.0 * h);
                    let analytic = g.to_array()[axis];
                    assert!(
                        (fd - analytic).abs() <= 1e-6 * g.length() + 1e-15,
                        "{} axis {axis}: {fd} vs {analytic}",
                        path.kind
                    );
                    checked += 1;
                    bounced += usize::from(path.interactions.len() > 1);
                }
            }
        }
    }
    assert!(checked >= 20 && bounced >= 10, "{checked} derivatives checked, {bounced} of bounced paths");
}

/// The Fisher information of p from central differences of the simulated UAV CFR of `rx`, with
/// one unknown complex amplitude (the `Scene` model by another route).
fn finite_difference_fisher(sim: &Simulator, rx: usize, p: Vec3) -> Matrix3<f64> {
    let h = 2e-4;
    let cfr = |q: Vec3| -> Vec<Complex64> {
        let paths = sim.target_paths(rx, &state(q.x, q.y, q.z));
        sim.cfr_of_paths(rx, &paths).data.iter().map(|v| Complex64::new(v.re.into(), v.im.into())).collect()
    };
    let mu = cfr(p);
    let n = mu.len();
    let mut d = DMatrix::<Complex64>::zeros(n, 3);
    for (axis, step) in [Vec3::X, Vec3::Y, Vec3::Z].into_iter().enumerate() {
        let (up, down) = (cfr(p + step * h), cfr(p - step * h));
        for e in 0..n {
            d[(e, axis)] = (up[e] - down[e]) / (2.0 * h);
        }
    }
    let g = DMatrix::from_column_slice(n, 1, &mu);
    let coefficient = (g.adjoint() * &d) / (g.adjoint() * &g)[(0, 0)];
    let projected = &d - &g * coefficient;
    let info = d.adjoint() * projected;
    let paths = sim.target_paths(rx, &state(p.x, p.y, p.z));
    let clean = sim.cfr_with_target_paths(rx, &paths);
    let radio = sim.radio();
    let variance = sim.scene().noise.variance(&clean.data, radio.subcarrier_spacing_hz, radio.num_subcarriers);
    Matrix3::from_fn(|i, j| 2.0 / variance * info[(i, j)].re)
}

#[test]
fn scene_terms_match_the_fisher_information_of_the_simulated_cfr() {
    let sim = with_snr("ilmenau-twin", 20.0);
    for p in [Vec3::new(30.0, 60.0, 30.0), Vec3::new(0.0, 40.0, 15.0)] {
        for rx in 0..3 {
            let analytic = echo_fisher(&sim, rx, &state(p.x, p.y, p.z), 1, EchoTerms::Scene).unwrap();
            let numeric = finite_difference_fisher(&sim, rx, p);
            // The analytic form leaves out the amplitudes' and array factors' change with p.
            assert!(frobenius_rel(&analytic, &numeric) < 0.02, "rx {rx} at {p}: {analytic} vs {numeric}");
        }
    }
}

#[test]
fn the_direct_echo_alone_gives_the_delay_bound() {
    // open-field: receivers around the Tx, so that the delays alone bound the position.
    let sim = with_snr("open-field", 20.0);
    let s = state(12.0, -7.0, 30.0);
    let snr: Vec<f64> = (0..3).map(|rx| echo_snr(&sim, rx, &s, 1).unwrap()).collect();
    let delay = simulator_crb(&sim, s.position, &[0, 1, 2], &snr, Axes::Full3d).unwrap();
    let echo = echo_crb(&sim, &[0, 1, 2], &s, 1, EchoTerms::Direct, Axes::Full3d).unwrap();
    let (a, b) = (delay.bounded().unwrap(), echo.bounded().unwrap());
    assert!(frobenius_rel(&b.fisher, &a.fisher) < 1e-4, "{} vs {}", b.fisher, a.fisher);
    assert!((b.rmse_m / a.rmse_m - 1.0).abs() < 1e-3 && (b.gdop / a.gdop - 1.0).abs() < 1e-3);
}

#[test]
fn known_bounces_break_the_ring_of_the_collinear_testbed() {
    // The Tx and the receivers are nearly on one line: the direct echoes leave the position
    // unbounded along the ring (or nearly so, at any SNR: the conditioning is geometric); the
    // scene's roof bounces, with their gains and phases known, leave centimetres (noise 60 dB
    // below the full CFR, echo SNR about 1e4 over the band); with their amplitudes unknown
    // they add far less.
    let sim = with_snr("ilmenau-twin", 60.0);
    let s = state(30.0, 60.0, 30.0);
    let rmse =
        |terms| echo_crb(&sim, &[0, 1, 2], &s, 1, terms, Axes::Full3d).unwrap().rmse_m().unwrap_or(f64::INFINITY);
    let (direct, bounces, scene) = (rmse(EchoTerms::Direct), rmse(EchoTerms::Bounces), rmse(EchoTerms::Scene));
    eprintln!("bound at (30, 60, 30): direct {direct:.3} m, bounces {bounces:.3} m, scene {scene:.4} m");
    assert!(direct > 100.0 * scene, "{direct}");
    assert!(scene < 0.05, "{scene}");
    assert!(bounces > scene, "{bounces} vs {scene}");
}
