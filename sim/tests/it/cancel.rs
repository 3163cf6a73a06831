//! The mover cancellation (`skysense_sim::cancel`) against the movers' own echoes, which the
//! simulator gives apart.

use num_complex::Complex64;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use skysense_sim::clutter::{draw_movers, ClutterConfig, Mover};
use skysense_sim::{CancelConfig, DirectLocalizer, DpeConfig, MoverCanceller, Simulator, TargetState, Vec3};

use crate::util::shipped;

/// Per receiver, the static-free echo of the UAV at `state` and of `movers` at `t_s` (s), the
/// scene's noise drawn with `seed` (as the corpora make them), and the movers' echo alone.
fn frame(
    sim: &Simulator,
    localizer: &DirectLocalizer,
    state: &TargetState,
    movers: &[Mover],
    t_s: f64,
    seed: u64,
) -> (Vec<Vec<Complex64>>, Vec<Vec<Complex64>>) {
    (0..sim.receivers().len())
        .map(|rx| {
            let clutter: Vec<_> =
                movers.iter().flat_map(|m| sim.scatterer_paths(rx, &m.state_at(t_s), m.scatterer(), 0)).collect();
            let mut paths = sim.target_paths(rx, state);
            paths.extend(clutter.iter().cloned());
            let mut cfr = sim.cfr_with_target_paths(rx, &paths);
            sim.add_noise(&mut cfr, &mut ChaCha8Rng::seed_from_u64(seed * 8 + rx as u64));
            let alone = sim.cfr_of_paths(rx, &clutter).data;
            let alone = alone.iter().map(|v| Complex64::new(v.re.into(), v.im.into())).collect();
            (localizer.without_static(rx, &cfr.data), alone)
        })
        .unzip()
}

fn energy(y: &[Complex64]) -> f64 {
    y.iter().map(Complex64::norm_sqr).sum()
}

#[test]
fn a_cars_and_walkers_echoes_are_cancelled_and_the_uav_found_again() {
    // The corpora's moving clutter (3 walkers of 0.5 m^2, a car of 10 m^2) beside a UAV of
    // 0.01 m^2 on a leg over the flight region: 20 frames of each of four draws. The movers'
    // echo, which the simulator gives apart, is what the cancellation must remove; the direct
    // localizer's best fit must then be the UAV's where, before, a mover's took it.
    let scene = shipped("ilmenau-twin");
    let sim = Simulator::new(&scene);
    let localizer = DirectLocalizer::new(&sim, DpeConfig::default());
    let canceller = MoverCanceller::new(&sim, CancelConfig { gain_limit: 2.0, ..CancelConfig::default() });
    let clutter = ClutterConfig { pedestrians: 3, cars: 1, ..ClutterConfig::default() };
    let (start, v) = (Vec3::new(5.0, 50.0, 30.0), Vec3::new(8.0, 7.5, 0.0));
    let (mut wrong, mut moving) = (0.0, 0.0);
    let (mut found_before, mut found_after, mut found_exact, mut frames) = (0, 0, 0, 0);
    for draw in [3_u64, 7, 17, 28] {
        let movers = draw_movers(&clutter, &scene, 2.0, draw);
        for i in 0..20 {
            let t = 0.1 * i as f64;
            let state = TargetState { position: start + v * t, velocity: v };
            let (echoes, alone) = frame(&sim, &localizer, &state, &movers, t, 100 * draw + i);
            let removed = canceller.movers(&echoes);
            for (r, a) in removed.iter().zip(&alone) {
                // What the cancellation left of the movers and took of the rest (the UAV, noise).
                wrong += energy(&r.iter().zip(a).map(|(r, a)| a - r).collect::<Vec<_>>());
                moving += energy(a);
            }
            let cleaned: Vec<Vec<Complex64>> =
                echoes.iter().zip(&removed).map(|(y, r)| y.iter().zip(r).map(|(y, r)| y - r).collect()).collect();
            let near = |echoes: &[Vec<Complex64>]| {
                let best = &localizer.locate(echoes).expect("a fix")[0];
                (best.position - state.position).length() < 2.0
            };
            let exact: Vec<Vec<Complex64>> =
                echoes.iter().zip(&alone).map(|(y, a)| y.iter().zip(a).map(|(y, a)| y - a).collect()).collect();
            found_exact += near(&exact) as usize;
            found_before += near(&echoes) as usize;
            found_after += near(&cleaned) as usize;
            frames += 1;
        }
    }
    eprintln!(
        "cancelled minus the movers' echo: {:.4} of its energy; best fit within 2 m in \
         {found_before} of {frames} frames before, {found_after} after, {found_exact} without the movers",
        wrong / moving
    );
    assert!(wrong < 0.02 * moving, "{wrong} of {moving}");
    // The movers take the fit in some frames; the cancellation finds the UAV in about as many as
    // their echo's exact removal does.
    assert!(found_exact >= found_before + frames / 10, "{found_before} -> {found_exact} of {frames}");
    assert!(found_after + frames / 20 >= found_exact, "{found_after} against {found_exact} of {frames}");
}

#[test]
fn a_uav_alone_is_not_cancelled() {
    // The UAV at a grid of places over the whole flight region (both flight heights and the
    // region's floor and ceiling), thermal noise: no component of its echo is stronger than
    // twice the scene's strongest UAV echo at its delay.
    let scene = shipped("ilmenau-twin");
    let sim = Simulator::new(&scene);
    let localizer = DirectLocalizer::new(&sim, DpeConfig::default());
    let canceller = MoverCanceller::new(&sim, CancelConfig { gain_limit: 2.0, ..CancelConfig::default() });
    let region = sim.flight_region().clone();
    let (mut taken, mut total, mut places) = (0.0, 0.0, 0);
    for (i, z) in [region.min.z, 15.0, 30.0, region.max.z].into_iter().enumerate() {
        for a in 0..6 {
            for b in 0..6 {
                let f = |lo: f64, hi: f64, j: usize| lo + (hi - lo) * (j as f64 + 0.5) / 6.0;
                let p = Vec3::new(f(region.min.x, region.max.x, a), f(region.min.y, region.max.y, b), z);
                if sim.scene().world.solid_containing(p).is_some() {
                    continue;
                }
                let state = TargetState { position: p, velocity: Vec3::ZERO };
                let (echoes, _) = frame(&sim, &localizer, &state, &[], 0.0, (i * 36 + a * 6 + b) as u64);
                let removed = canceller.movers(&echoes);
                taken += removed.iter().map(|r| energy(r)).sum::<f64>();
                total += echoes.iter().map(|y| energy(y)).sum::<f64>();
                places += 1;
            }
        }
    }
    eprintln!("{places} places: {:.2e} of the echo energy taken", taken / total);
    assert!(places > 100);
    assert!(taken <= 1e-3 * total, "{taken} of {total}");
}
