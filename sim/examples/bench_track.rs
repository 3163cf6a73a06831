//! The tracker over straight flights on ilmenau-twin: its error against the single-snapshot fixes.
//!
//! `cargo run --release -p skysense-sim --example bench_track [-- FLIGHTS [FRAMES [DT_S]]]`
//! (`SEED=N` draws other flights; `REFITS`, `ACCELERATION` and `VERTICAL_ACCELERATION` (m/s^2), `CLIMB`
//! (m/s), `TRACKS`, `SPAWN_EVERY`, `MEMORY`, `DOPPLER` (`true`/`false`), `RING_SPAN`, `RING_STEP`
//! (m), `RING_STARTS` override
//! the tracker's defaults, `GRID` (m), `CANDIDATES`, `HYPOTHESES`, `ITERATIONS` the global
//! fit's; `DEBUG=1` prints every frame's errors; `DIAG=1` compares, per flight,
//! the echoes' log-likelihood ratio at the truth with that at the smoother's estimates, both
//! refined by 3 Gauss-Newton steps, and every 10th frame how far a fit of 24 steps started
//! 0.1-2 m from the truth ends from the truth's own fit: the width of the truth's basin)
//!
//! Each flight is a straight 11 m/s leg at a random altitude and heading inside the flight
//! region, clear of the buildings; every `DT_S` (default 0.01 s, the corpora's frame interval) a
//! frame: each receiver's CFR with the scene's thermal noise, the static CFR of the scene
//! subtracted, the tracker's update (with the direct localizer's global fit every
//! `spawn_every` frames); the snapshot fix is the global fit's best hypothesis at every frame.
//! Prints, over the frames after the first 10 of every flight, the mean and median 3D error of
//! the snapshot fix, the causal tracker and the smoother, and the tracker's frames per second
//! (flights one after the other, each frame's fits in parallel on all rayon threads).

use std::time::{Duration, Instant};

use num_complex::Complex64;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skysense_sim::{
    log_likelihood_ratio, DirectLocalizer, DpeConfig, Scene, Simulator, TargetState, Tracker, TrackerConfig, Vec3,
};

/// Frames at the start of a flight left out of the errors (the tracker's convergence).
const BURN_IN: usize = 10;

fn var<T: std::str::FromStr>(name: &str) -> Option<T> {
    std::env::var(name).ok().and_then(|v| v.parse().ok())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let flights: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(4);
    let frames: usize = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(100);
    let dt: f64 = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(0.01);
    let seed: u64 = var("SEED").unwrap_or(1);
    let defaults = TrackerConfig::default();
    let config = TrackerConfig {
        refits: var("REFITS").unwrap_or(defaults.refits),
        acceleration_mps2: var("ACCELERATION").unwrap_or(defaults.acceleration_mps2),
        tracks: var("TRACKS").unwrap_or(defaults.tracks),
        spawn_every: var("SPAWN_EVERY").unwrap_or(defaults.spawn_every),
        memory_frames: var("MEMORY").unwrap_or(defaults.memory_frames),
        doppler: var("DOPPLER").unwrap_or(defaults.doppler),
        vertical_acceleration_mps2: var("VERTICAL_ACCELERATION").unwrap_or(defaults.vertical_acceleration_mps2),
        climb_mps: var("CLIMB").unwrap_or(defaults.climb_mps),
        ring_span_m: var("RING_SPAN").unwrap_or(defaults.ring_span_m),
        ring_step_m: var("RING_STEP").unwrap_or(defaults.ring_step_m),
        ring_starts: var("RING_STARTS").unwrap_or(defaults.ring_starts),
        ring_tracks: var("RING_TRACKS").unwrap_or(defaults.ring_tracks),
        posterior_temperature: var("TEMPERATURE").unwrap_or(defaults.posterior_temperature),
        ..defaults
    };
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/ilmenau-twin.toml");
    let sim = Simulator::new(&Scene::from_file(path).unwrap_or_else(|e| panic!("{e}")));
    let fit = DpeConfig::default();
    let fit = DpeConfig {
        grid_step_m: var("GRID").unwrap_or(fit.grid_step_m),
        candidates: var("CANDIDATES").unwrap_or(fit.candidates),
        hypotheses: var("HYPOTHESES").unwrap_or(fit.hypotheses),
        iterations: var("ITERATIONS").unwrap_or(fit.iterations),
        ..fit
    };
    let localizer = DirectLocalizer::new(&sim, fit);
    let region = sim.flight_region().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let speed = 11.0;
    let mut legs = Vec::new();
    while legs.len() < flights {
        let start = region.min + (region.max - region.min) * Vec3::new(rng.random(), rng.random(), rng.random());
        let heading: f64 = rng.random::<f64>() * std::f64::consts::TAU;
        let v = Vec3::new(heading.cos(), heading.sin(), 0.0) * speed;
        let inside = |p: Vec3| p.cmpge(region.min).all() && p.cmple(region.max).all();
        let clear = (0..=frames).all(|i| {
            let p = start + v * (i as f64 * dt);
            inside(p) && sim.scene().world.solid_containing(p).is_none()
        });
        if clear {
            legs.push((start, v));
        }
    }
    let diagnose = std::env::var_os("DIAG").is_some();
    let (mut snapshot, mut causal, mut smooth) = (Vec::new(), Vec::new(), Vec::new());
    let mut tracking = Duration::ZERO;
    for (f, &(start, v)) in legs.iter().enumerate() {
        let mut tracker = Tracker::new(&localizer, config);
        let mut truths = Vec::new();
        // With DIAG, every frame's echoes, for the comparison at the flight's end.
        let mut seen: Vec<Vec<Vec<Complex64>>> = Vec::new();
        for i in 0..frames {
            let state = TargetState { position: start + v * (i as f64 * dt), velocity: v };
            let echoes: Vec<_> = (0..sim.receivers().len())
                .map(|rx| {
                    let seed = 1_000_000 * seed + 1000 * f as u64 + i as u64;
                    localizer.without_static(rx, &sim.cfr(rx, &state, seed * 8 + rx as u64).data)
                })
                .collect();
            let clock = Instant::now();
            let track = tracker.update(dt, &echoes);
            tracking += clock.elapsed();
            if std::env::var_os("DEBUG").is_some() {
                let nearest =
                    tracker.tracks().map(|t| (t.position - state.position).length()).fold(f64::INFINITY, f64::min);
                let lead = track.as_ref().map_or(f64::NAN, |t| (t.position - state.position).length());
                eprintln!(
                    "frame {i}: lead {lead:.2} m, nearest track {nearest:.2} m, {} tracks",
                    tracker.tracks().count()
                );
            }
            if i >= BURN_IN {
                let best = localizer.locate(&echoes).ok().and_then(|h| h.first().map(|h| h.position));
                snapshot.push(best.map_or(f64::NAN, |p| (p - state.position).length()));
                causal.push(track.map_or(f64::NAN, |t| (t.position - state.position).length()));
            }
            truths.push(state.position);
            if diagnose {
                seen.push(echoes);
            }
        }
        let smoothed = tracker.smoothed();
        for (point, truth) in smoothed.iter().zip(&truths).skip(BURN_IN) {
            smooth.push(point.as_ref().map_or(f64::NAN, |p| (p.position - *truth).length()));
        }
        if diagnose {
            let (mut llr, mut dz, mut n) = (0.0, 0.0, 0);
            for (i, ((point, truth), echoes)) in smoothed.iter().zip(&truths).zip(&seen).enumerate().skip(BURN_IN) {
                let Some(point) = point else { continue };
                llr += truth_against(&localizer, echoes, *truth, point.position, i % 10 == 0);
                dz += (point.position.z - truth.z).abs();
                n += 1;
            }
            let dz = dz / n.max(1) as f64;
            eprintln!(
                "  flight {}: mean |dz| {dz:.2} m, log-likelihood ratio truth - estimate {llr:.1} over {n} frames",
                f + 1
            );
        }
        let mean = |v: &[f64]| v.iter().filter(|e| e.is_finite()).sum::<f64>() / v.len().max(1) as f64;
        let scored = frames.saturating_sub(BURN_IN);
        eprintln!(
            "flight {} of {flights}: snapshot {:.2} m, tracker {:.2} m, smoother {:.2} m",
            f + 1,
            mean(&snapshot[snapshot.len() - scored..]),
            mean(&causal[causal.len() - scored..]),
            mean(&smooth[smooth.len() - scored..])
        );
    }
    let summary = |v: &[f64]| {
        let mut v: Vec<f64> = v.iter().copied().filter(|e| e.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        let within = 100.0 * v.iter().filter(|e| **e < 1.0).count() as f64 / v.len().max(1) as f64;
        (v.iter().sum::<f64>() / v.len().max(1) as f64, v.get(v.len() / 2).copied().unwrap_or(f64::NAN), within)
    };
    println!(
        "ilmenau-twin: {flights} straight flights x {frames} frames every {dt} s, {} frames scored; {config:?}",
        snapshot.len()
    );
    for (label, errors) in [("snapshot fix", &snapshot), ("tracker (causal)", &causal), ("smoother", &smooth)] {
        let (mean, median, within) = summary(errors);
        println!("{label}: mean {mean:.2} m, median {median:.2} m, within 1 m {within:.0} %");
    }
    println!(
        "tracker: {:.1} frames/s on {} rayon threads",
        (flights * frames) as f64 / tracking.as_secs_f64(),
        rayon::current_num_threads()
    );
}

/// The echoes' log-likelihood ratio at the `truth` against that at the `estimate` (m), each
/// refined by 3 Gauss-Newton steps; with `basin`, also prints how far fits started 0.1-2 m
/// from the truth along each axis end from the truth's own fit (the worst of the six).
fn truth_against(
    localizer: &DirectLocalizer,
    echoes: &[Vec<Complex64>],
    truth: Vec3,
    estimate: Vec3,
    basin: bool,
) -> f64 {
    let at_truth = localizer.refine_from(echoes, truth, 3);
    let at_estimate = localizer.refine_from(echoes, estimate, 3);
    if basin {
        // As many steps as the global fit's, each at most 0.1 m: far enough to cross a basin.
        let own = localizer.refine_from(echoes, truth, 24).position;
        let mut line = String::new();
        for offset in [0.1, 0.2, 0.3, 0.5, 1.0, 2.0] {
            let worst = [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z]
                .map(|d| (localizer.refine_from(echoes, truth + d * offset, 24).position - own).length())
                .into_iter()
                .fold(0.0, f64::max);
            line += &format!(" {offset} m: {worst:.2} m,");
        }
        eprintln!(
            "    the truth's own fit {:.2} m from it; fits started off it by{line} end so far from that",
            (own - truth).length()
        );
    }
    let best = at_truth.explained.max(at_estimate.explained);
    let entries: usize = echoes.iter().map(Vec::len).sum();
    log_likelihood_ratio(at_truth.explained, best, entries) - log_likelihood_ratio(at_estimate.explained, best, entries)
}
