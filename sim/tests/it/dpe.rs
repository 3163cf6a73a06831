//! Direct position estimation (`skysense_sim::dpe`) on ilmenau-twin CFRs: the refinement from
//! within an interference fringe, the global fit on noiseless echoes, and bad input.

use num_complex::Complex64;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skysense_sim::{DirectLocalizer, DpeConfig, DpeError, Simulator, TargetState, Vec3};

use crate::util::shipped;

fn echoes(sim: &Simulator, localizer: &DirectLocalizer, p: Vec3) -> Vec<Vec<num_complex::Complex64>> {
    let s = TargetState { position: p, velocity: Vec3::ZERO };
    (0..sim.receivers().len()).map(|rx| localizer.without_static(rx, &sim.clean_cfr(rx, &s).data)).collect()
}

#[test]
fn refinement_converges_from_within_a_fringe() {
    // The roof and ground bounces' interference with the direct echo makes the fit periodic
    // (ground-bounce fringes only decimetres apart at low elevation): from a few centimetres
    // off, Gauss-Newton lands on the truth and explains all the echo.
    let sim = Simulator::new(&shipped("ilmenau-twin"));
    let localizer = DirectLocalizer::new(&sim, DpeConfig::default());
    // (Away from visibility edges: at (50, 80, 9.975) a bounce disappears and the fit jumps.)
    for truth in [Vec3::new(30.0, 60.0, 30.0), Vec3::new(5.0, 45.0, 18.0), Vec3::new(45.0, 70.0, 22.0)] {
        let start = truth + Vec3::new(0.02, -0.015, 0.02);
        let fit = localizer.refine_from(&echoes(&sim, &localizer, truth), start, DpeConfig::default().iterations);
        assert!((fit.position - truth).length() < 1e-3, "{truth}: {fit:?}");
        assert!(fit.explained > 0.999_999 && fit.explained <= 1.0 + 1e-9, "{}", fit.explained);
    }
}

#[test]
fn a_fit_reports_each_receivers_echo_gain_against_the_scenes_model() {
    // The noiseless echo of each receiver scaled by a known complex amplitude (an RCS and a
    // receiver gain the scene does not know): fitted at the truth, the gains are those
    // amplitudes' magnitudes; far outside the scene they stay finite.
    let sim = Simulator::new(&shipped("ilmenau-twin"));
    let localizer = DirectLocalizer::new(&sim, DpeConfig::default());
    let truth = Vec3::new(30.0, 60.0, 30.0);
    let amplitudes =
        [Complex64::from_polar(0.5, 1.0), Complex64::from_polar(3.0, -2.0), Complex64::from_polar(1.0, 0.3)];
    let mut scaled = echoes(&sim, &localizer, truth);
    for (y, a) in scaled.iter_mut().zip(amplitudes) {
        y.iter_mut().for_each(|v| *v *= a);
    }
    let fit = localizer.refine_from(&scaled, truth, 0);
    assert_eq!(fit.gains.len(), amplitudes.len());
    for (gain, a) in fit.gains.iter().zip(amplitudes) {
        assert!((gain - a.norm()).abs() < 1e-4 * a.norm(), "{:?} against {amplitudes:?}", fit.gains);
    }
    let far = localizer.refine_from(&scaled, Vec3::new(-500.0, -500.0, 30.0), 0);
    assert!(far.gains.iter().all(|g| g.is_finite() && *g >= 0.0), "{far:?}");
}

#[test]
fn the_global_fit_finds_noiseless_uavs_along_the_ring() {
    // Measured over 3 x 20 positions (bench_dpe, NOISELESS=1, seeds 7..9): the best hypothesis
    // within 1 m at 55-65 % of them; the rest are other fringes or other places on the ring.
    let sim = Simulator::new(&shipped("ilmenau-twin"));
    let localizer = DirectLocalizer::new(&sim, DpeConfig::default());
    let region = sim.flight_region().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (mut tried, mut close) = (0, 0);
    while tried < 12 {
        let p = region.min + (region.max - region.min) * Vec3::new(rng.random(), rng.random(), rng.random());
        if sim.scene().world.solid_containing(p).is_some() {
            continue;
        }
        tried += 1;
        let hypotheses = localizer.locate(&echoes(&sim, &localizer, p)).unwrap();
        assert!(!hypotheses.is_empty() && hypotheses.len() <= DpeConfig::default().hypotheses);
        assert!(hypotheses.windows(2).all(|w| w[0].explained >= w[1].explained), "best first");
        for h in &hypotheses {
            assert!(h.position.is_finite() && h.explained.is_finite() && h.explained <= 1.0 + 1e-9, "{h:?}");
        }
        close += usize::from((hypotheses[0].position - p).length() < 1.0);
    }
    assert!(close >= 4, "{close} of {tried} within 1 m");
}

#[test]
fn bad_input_is_an_error_not_a_nan() {
    let sim = Simulator::new(&shipped("ilmenau-twin"));
    let localizer = DirectLocalizer::new(&sim, DpeConfig::default());
    let k = sim.radio().num_subcarriers;
    let zero = vec![num_complex::Complex64::new(0.0, 0.0); k];
    assert_eq!(localizer.locate(&[zero.clone(), zero.clone()]), Err(DpeError::Receivers { given: 2, receivers: 3 }));
    assert!(matches!(localizer.locate(&[zero.clone(), zero.clone(), zero.clone()]), Err(DpeError::NoFix(_))));
    let mut nan = zero.clone();
    nan[3].re = f64::NAN;
    assert_eq!(localizer.locate(&[zero.clone(), nan, zero.clone()]), Err(DpeError::NonFinite(1)));
    assert!(matches!(
        localizer.locate(&[zero.clone(), zero[..10].to_vec(), zero]),
        Err(DpeError::Length { receiver: 1, .. })
    ));
}

#[test]
fn the_local_fit_reaches_the_bound_with_bounce_terms_at_high_snr() {
    // open-field at 50 dB: 200 noise draws of the UAV's echo (direct and ground bounces), each
    // fitted by Gauss-Newton from the truth (the local maximum-likelihood estimate of the
    // scene-aware model): its RMSE against the bound with the scene's bounce terms. Measured
    // over seeds 1..8 at both points: ratios 0.96-1.12 (the RMSE of 200 draws scatters by about
    // 5 %). At lower SNR the fit stays above the bound: 1.24-1.25 at 30 dB and 1.32 at 40 dB
    // (12, -7, 30), where the fit's nonlinearity over the interference fringes and the paths'
    // amplitude and array-factor change with position, which the bound leaves out, matter;
    // at 20 dB it falls below (0.57), the threshold regime where the local fit's start at the
    // truth acts as prior knowledge.
    use rand_distr::{Distribution, Normal};
    let mut scene = shipped("open-field");
    scene.noise = skysense_sim::NoiseModel::Snr { snr: 1e5 };
    let sim = Simulator::new(&scene);
    let localizer = DirectLocalizer::new(&sim, DpeConfig::default());
    for (truth, seed) in [(Vec3::new(12.0, -7.0, 30.0), 1), (Vec3::new(-20.0, 15.0, 18.0), 2)] {
        let state = TargetState { position: truth, velocity: Vec3::ZERO };
        let bound = skysense_sim::echo_crb(
            &sim,
            &[0, 1, 2],
            &state,
            1,
            skysense_sim::EchoTerms::Scene,
            skysense_sim::Axes::Full3d,
        )
        .unwrap()
        .rmse_m()
        .expect("bounded in the open field");
        let clean = echoes(&sim, &localizer, truth);
        let radio = sim.radio();
        let sigma: Vec<f64> = (0..3)
            .map(|rx| {
                let full = sim.clean_cfr(rx, &state);
                (sim.scene().noise.variance(&full.data, radio.subcarrier_spacing_hz, radio.num_subcarriers) / 2.0)
                    .sqrt()
            })
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let draws = 200;
        let mut squared = 0.0;
        for _ in 0..draws {
            let noisy: Vec<Vec<num_complex::Complex64>> = clean
                .iter()
                .zip(&sigma)
                .map(|(y, &s)| {
                    let normal = Normal::new(0.0, s).unwrap();
                    y.iter()
                        .map(|v| v + num_complex::Complex64::new(normal.sample(&mut rng), normal.sample(&mut rng)))
                        .collect()
                })
                .collect();
            let fit = localizer.refine_from(&noisy, truth, DpeConfig::default().iterations);
            squared += (fit.position - truth).length_squared();
        }
        let rmse = (squared / draws as f64).sqrt();
        eprintln!("open-field at {truth}: fit RMSE {rmse:.4} m, bound {bound:.4} m, ratio {:.3}", rmse / bound);
        assert!((0.8..=1.25).contains(&(rmse / bound)), "RMSE {rmse} m against the bound {bound} m");
    }
}

#[test]
fn the_phase_turn_vanishes_at_the_true_motion_and_moves_as_its_gradient_says() {
    // Noiseless echoes 10 ms apart of a UAV at about 11 m/s: at the true velocity every receiver's
    // turn is 0; 0.2 m/s off (4 mm of range in the interval, a twentieth of a wavelength) it is
    // the gradient's prediction, checked against the turns themselves at the believed velocity.
    let sim = Simulator::new(&shipped("ilmenau-twin"));
    let localizer = DirectLocalizer::new(&sim, DpeConfig::default());
    let dt = 0.01;
    for (p, v) in [
        (Vec3::new(30.0, 60.0, 30.0), Vec3::new(8.0, -7.0, 1.0)),
        (Vec3::new(5.0, 45.0, 18.0), Vec3::new(-3.0, 10.0, -2.0)),
    ] {
        let (before, now) = (echoes(&sim, &localizer, p - v * dt), echoes(&sim, &localizer, p));
        let truth = localizer.phase_turns(&before, &now, p, v, dt);
        assert_eq!(truth.len(), sim.receivers().len());
        // Independently, the direct echo's closed form: the turn moves by k dt (u_tx + u_rx) per
        // m/s, u the unit vectors from the stations to the UAV (the bounces add a
        // little: within 1% here).
        let k = std::f64::consts::TAU * sim.radio().carrier_hz / skysense_sim::math::SPEED_OF_LIGHT;
        for (turn, rx) in truth.iter().zip(sim.receivers()) {
            let bistatic = (p - sim.transmitter().position).normalize() + (p - rx.position).normalize();
            let expected = nalgebra::Vector3::new(bistatic.x, bistatic.y, bistatic.z) * (k * dt);
            let off = (turn.gradient - expected).norm() / expected.norm();
            assert!(off < 0.05, "{p} {}: gradient {:?} against {expected:?}", rx.name, turn.gradient);
        }
        for turn in &truth {
            assert!(turn.phase_rad.abs() < 1e-6, "{p}: {turn:?}");
            assert!(turn.variance_rad2.abs() < 1e-12, "noiseless: {turn:?}");
        }
        for offset in [Vec3::new(0.2, 0.0, 0.0), Vec3::new(0.0, -0.2, 0.0), Vec3::new(0.0, 0.0, 0.2)] {
            let offset_v = nalgebra::Vector3::new(offset.x, offset.y, offset.z);
            for (turn, at_truth) in localizer.phase_turns(&before, &now, p, v + offset, dt).iter().zip(&truth) {
                let predicted = at_truth.gradient.dot(&offset_v);
                assert!((turn.phase_rad - predicted).abs() < 0.05 * predicted.abs() + 1e-4, "{p} {offset}: {turn:?}");
                // From the believed velocity: the truth lies -offset away, where the turn is 0.
                let back = turn.phase_rad - turn.gradient.dot(&offset_v);
                assert!(back.abs() < 0.05 * predicted.abs() + 1e-4, "{p} {offset}: {turn:?}");
            }
        }
        // Along y, the main direction of the bistatic range's gradient here, 0.2 m/s turns every
        // receiver's echo by about 78.5 rad/m x 0.01 s x 1.9 x 0.2 m/s = 0.3 rad.
        for turn in localizer.phase_turns(&before, &now, p, v + Vec3::new(0.0, 0.2, 0.0), dt) {
            assert!(turn.phase_rad.abs() > 0.1, "{p}: {turn:?}");
        }
    }
}

#[test]
fn the_search_along_the_ring_leaves_a_wrong_fringe_for_the_truth() {
    // A local fit started 0.8-8 m off the truth in height stays on another fringe or place
    // along the ring (a track held there). Reading the model along the ring through it, with
    // the tracker's span and step and 12 of its maxima refined, finds a fit at least as good
    // every time, and the truth itself (all of the noiseless echo explained) from most starts:
    // 16 of the 27 that stay off here (12 with the tracker's 6 maxima per ring, which it
    // searches through every track it carries). The rest are places where the ring through
    // the stuck fit's ranges passes the truth's narrow basin by (a noiseless, deterministic
    // check).
    let sim = Simulator::new(&shipped("ilmenau-twin"));
    let localizer = DirectLocalizer::new(&sim, DpeConfig::default());
    let tracker = skysense_sim::TrackerConfig::default();
    let maxima = 12;
    let (mut stuck, mut found) = (0, 0);
    for truth in [
        Vec3::new(30.0, 60.0, 30.0),
        Vec3::new(5.0, 45.0, 18.0),
        Vec3::new(45.0, 70.0, 22.0),
        Vec3::new(20.0, 50.0, 15.0),
        Vec3::new(40.0, 40.0, 30.0),
        Vec3::new(10.0, 70.0, 25.0),
    ] {
        let clean = echoes(&sim, &localizer, truth);
        for dz in [0.8, -1.6, 3.0, -5.0, 8.0] {
            let wrong = localizer.refine_from(&clean, truth + Vec3::new(0.0, 0.0, dz), DpeConfig::default().iterations);
            if (wrong.position - truth).length() < 0.3 {
                continue;
            }
            stuck += 1;
            let fits =
                localizer.along_rings(&clean, &[wrong.position], tracker.ring_span_m, tracker.ring_step_m, maxima);
            assert!(!fits.is_empty() && fits.len() <= maxima);
            assert!(fits.windows(2).all(|w| w[0].explained >= w[1].explained), "best first");
            let best = &fits[0];
            assert!(best.explained >= wrong.explained, "{truth} from {}: {best:?} against {wrong:?}", wrong.position);
            found += usize::from((best.position - truth).length() < 0.01 && best.explained > 0.999_99);
        }
    }
    assert!(stuck >= 25, "only {stuck} of 30 starts stayed off the truth");
    assert!(found >= 14, "the truth found from {found} of {stuck} starts");
}
