//! Front-end throughput (CFRs per second) for K = 1280, L = 64 on a batch of snapshots, against
//! numpy timed in the same run on the same batch size (`np.fft.ifft`, and numpy's whole front end:
//! ifft + truncation + abs + angle), as ratios.
//!
//! `cargo run --release -p skysense-pipeline --example bench_frontend [SNAPSHOTS]` (default
//! 100000), with the project's Python (`SKYSENSE_PYTHON` or `.venv/bin/python`) on hand.

use std::time::Instant;

use num_complex::Complex32;
use skysense_dsp::frontend::{FrontEnd, FrontEndConfig};

const NUMPY: &str = r#"
import sys, time, numpy as np
n, k, taps = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
rng = np.random.default_rng(0)
x = (rng.standard_normal((n, k), dtype=np.float32) + 1j * rng.standard_normal((n, k), dtype=np.float32)).astype(np.complex64)
best_fft, best_all = 1e9, 1e9
for _ in range(3):
    t = time.perf_counter(); h = np.fft.ifft(x, axis=1, norm="ortho"); best_fft = min(best_fft, time.perf_counter() - t)
    t = time.perf_counter(); h = np.fft.ifft(x, axis=1, norm="ortho")[:, :taps]; f = np.concatenate([np.abs(h), np.angle(h)], axis=1).astype(np.float32); best_all = min(best_all, time.perf_counter() - t)
print(best_fft, best_all, np.__version__)
"#;

fn main() {
    let n: usize = std::env::args().nth(1).map(|a| a.parse().expect("SNAPSHOTS is a number")).unwrap_or(100_000);
    let (k, taps) = (1280, 64);
    let cfr: Vec<Complex32> = (0..n * k)
        .map(|i| {
            let x = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            Complex32::new((x >> 40) as f32 / 16_777_216.0 - 0.5, ((x >> 16) & 0xFF_FFFF) as f32 / 16_777_216.0 - 0.5)
        })
        .collect();
    let fe = FrontEnd::new(FrontEndConfig { taps, ..Default::default() }, 1, k).unwrap();
    let time_rust = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        (0..3)
            .map(|_| {
                let t = Instant::now();
                let features = pool.install(|| fe.features(&cfr));
                std::hint::black_box(features);
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
    };
    let rust_1 = time_rust(1);
    let rust_2 = time_rust(2);
    let python = std::env::var("SKYSENSE_PYTHON")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../.venv/bin/python").into());
    let out = std::process::Command::new(&python)
        .args(["-c", NUMPY, &n.to_string(), &k.to_string(), &taps.to_string()])
        .output()
        .expect("run the project's Python");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let fields: Vec<&str> = text.split_whitespace().collect();
    let (np_fft, np_all): (f64, f64) = (fields[0].parse().unwrap(), fields[1].parse().unwrap());
    let rate = |s: f64| n as f64 / s;
    println!("front end, K = {k}, L = {taps}, {n} snapshots (best of 3)");
    println!("  numpy {} ifft only:          {:>12.0} CFR/s", fields[2], rate(np_fft));
    println!("  numpy ifft+taps+abs+angle:    {:>12.0} CFR/s", rate(np_all));
    println!(
        "  skysense, 1 thread:           {:>12.0} CFR/s  ({:.2}x numpy ifft, {:.2}x numpy front end)",
        rate(rust_1),
        np_fft / rust_1,
        np_all / rust_1
    );
    println!(
        "  skysense, 2 threads:          {:>12.0} CFR/s  ({:.2}x numpy ifft, {:.2}x numpy front end)",
        rate(rust_2),
        np_fft / rust_2,
        np_all / rust_2
    );
}
