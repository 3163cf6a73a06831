//! `skysense demo`, the README's main job. Until the synthetic-corpus command lands it writes a
//! small closed-form corpus (line of sight plus the UAV's bistatic echo, free-space amplitudes) in
//! the real dataset's layout, inspects it, and runs the front end over it, checking that the
//! echo's CIR peak sits at the tap its delay predicts.

use std::f64::consts::PI;
use std::path::PathBuf;

use num_complex::Complex32;

use super::inspect::describe;
use crate::dataset::{layout, ChannelWriter, CfrShape, EchoTruth, Extras, Trajectory, WriteOptions, write_target_file};
use crate::features::{write_features, Features};
use crate::frontend::{ClutterKind, FrontEndConfig};

/// Arguments of `skysense demo`.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Output folder (replaced if it holds an earlier demo).
    #[arg(long, default_value = "out/demo")]
    pub out: PathBuf,
    /// Snapshots per flight.
    #[arg(long, default_value_t = 2000)]
    pub snapshots: usize,
}

const C: f64 = 299_792_458.0;
const CARRIER_HZ: f64 = 3.75e9;
const SPACING_HZ: f64 = 62.5e3;
const SUBCARRIERS: usize = 1280;

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// CFR of one snapshot: a path of length d and amplitude a contributes
/// a exp(-j 2 pi (f_c + f_k) d / c), f_k = (k - K/2) spacing.
fn cfr(paths: &[(f64, f64)]) -> Vec<Complex32> {
    (0..SUBCARRIERS)
        .map(|k| {
            let f = CARRIER_HZ + (k as f64 - SUBCARRIERS as f64 / 2.0) * SPACING_HZ;
            paths.iter().fold(Complex32::new(0.0, 0.0), |acc, &(d, a)| {
                let phase = -2.0 * PI * f * d / C;
                acc + Complex32::new((a * phase.cos()) as f32, (a * phase.sin()) as f32)
            })
        })
        .collect()
}

/// Runs `skysense demo`.
pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    let corpus = args.out.join("corpus");
    if corpus.exists() {
        std::fs::remove_dir_all(&corpus)?;
    }
    let tx = [0.0, 0.0, 15.0];
    let receivers = [("VGH0", [-11.4, 7.2, 15.0]), ("VGH1", [-22.9, 14.5, 15.0]), ("VGH2", [-45.6, 29.1, 15.0])];
    let lambda = C / CARRIER_HZ;
    let rcs: f64 = 0.1;
    let dt = layout::DEFAULT_SNAPSHOT_INTERVAL_S;
    let n = args.snapshots;
    let options = WriteOptions::default();
    println!("[demo] writing a closed-form corpus ({} snapshots x 3 receivers x 2 flights) to {}", n, corpus.display());
    for (flight, (start, velocity)) in [([-20.0, 40.0, 15.0], [4.0, 3.0, 0.0]), ([10.0, 30.0, 30.0], [-3.0, 4.0, 0.0])].into_iter().enumerate() {
        let scenario = format!("{}to{}_H{}_V5", flight, flight + 1, start[2]);
        let positions: Vec<[f64; 3]> =
            (0..n).map(|i| std::array::from_fn(|a| start[a] + velocity[a] * i as f64 * dt)).collect();
        for (name, rx) in receivers {
            let mut writer = ChannelWriter::create(
                &corpus.join(layout::file_name(&scenario, name, layout::FileKind::Channel)),
                CfrShape { snapshots: n, tx_ports: 1, rx_ports: 1, subcarriers: SUBCARRIERS },
                dt,
                &options,
            )?;
            let (mut delays, mut dopplers) = (Vec::with_capacity(n), Vec::with_capacity(n));
            let los = (dist(tx, rx), lambda / (4.0 * PI * dist(tx, rx)));
            for p in &positions {
                let (r1, r2) = (dist(tx, *p), dist(*p, rx));
                let echo = (r1 + r2, rcs.sqrt() * lambda / ((4.0 * PI).powf(1.5) * r1 * r2));
                writer.append(&cfr(&[los, echo]))?;
                delays.push((r1 + r2) / C);
                let rate: f64 = (0..3).map(|a| velocity[a] * ((p[a] - tx[a]) / r1 + (p[a] - rx[a]) / r2)).sum();
                dopplers.push(-rate / lambda);
            }
            writer.finish(EchoTruth { delays: &delays, dopplers: &dopplers }, tx, rx, &Extras::default())?;
            let trajectory = Trajectory {
                positions: positions.clone(),
                velocities: vec![velocity; n],
                accelerations: vec![[0.0; 3]; n],
                snapshot_interval_s: dt,
            };
            write_target_file(&corpus.join(layout::file_name(&scenario, name, layout::FileKind::Target)), &trajectory, &Extras::default(), &options)?;
        }
    }
    println!("[demo] inspect:");
    print!("{}", describe(&corpus)?);
    let config = FrontEndConfig { taps: 64, clutter: ClutterKind::Mean, window: 64, ..Default::default() };
    let features_path = args.out.join("features.h5");
    let summary = write_features(&corpus, &features_path, &config, true)?;
    println!("[demo] features: {} ({} receivers, {} snapshots, d = {})", summary.path.display(), summary.receivers.len(), summary.snapshots, summary.feature_len);
    let features = Features::read(&features_path)?;
    let tap_s = 1.0 / (SUBCARRIERS as f64 * SPACING_HZ);
    for (r, (name, rx)) in receivers.iter().enumerate() {
        let i = n / 2;
        let row = &features.data[(r * features.snapshots() + i) * summary.feature_len..][..config.taps];
        let peak = (0..config.taps).max_by(|&a, &b| row[a].total_cmp(&row[b])).unwrap_or(0);
        let p = features.positions[i];
        let expected = (dist(tx, p) + dist(p, *rx)) / C / tap_s;
        println!("[demo] {name}: echo CIR peak at tap {peak}, bistatic delay predicts tap {expected:.2}");
    }
    println!("[demo] done; outputs in {}", args.out.display());
    Ok(())
}
