//! `skysense inspect`: what the dataset's own Python reader shows of a file or a scenario
//! directory: CFR shape, ground-truth shapes, antenna positions, UAV position range, duration.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::dataset::{self, layout, ChannelFile, FileKind, Trajectory};

/// Arguments of `skysense inspect`.
#[derive(Debug, clap::Args)]
pub struct InspectArgs {
    /// A `*_channel.h5` or `*_target.h5` file, or a scenario directory.
    pub path: PathBuf,
}

fn xyz(p: [f64; 3]) -> String {
    format!("({:.3}, {:.3}, {:.3})", p[0], p[1], p[2])
}

/// Describes a channel file.
pub fn describe_channel(channel: &ChannelFile) -> anyhow::Result<String> {
    let s = channel.shape();
    let mut out = String::new();
    writeln!(out, "{}", channel.path().display())?;
    writeln!(
        out,
        "  {}: ({}, {}, {}, {}) complex64  (reader's squeeze: ({}, {}))",
        layout::CFR,
        s.snapshots,
        s.tx_ports,
        s.rx_ports,
        s.subcarriers,
        s.snapshots,
        s.subcarriers
    )?;
    let (delays, dopplers) = (channel.delays()?, channel.dopplers()?);
    let range = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    };
    let (dlo, dhi) = range(&delays);
    let (flo, fhi) = range(&dopplers);
    writeln!(out, "  {}: ({}, 1), {:.3} .. {:.3} us", layout::DELAY, delays.len(), dlo * 1e6, dhi * 1e6)?;
    writeln!(out, "  {}: ({}, 1), {:.1} .. {:.1} Hz", layout::DOPPLER, dopplers.len(), flo, fhi)?;
    writeln!(out, "  Tx position: {} m", xyz(channel.tx_position()?))?;
    writeln!(out, "  Rx position: {} m", xyz(channel.rx_position()?))?;
    let dt = channel.snapshot_interval_s();
    writeln!(out, "  duration: {:.3} s ({} snapshots every {:.0} us)", s.snapshots as f64 * dt, s.snapshots, dt * 1e6)?;
    Ok(out)
}

/// Describes a target file's trajectory.
pub fn describe_trajectory(path: &Path, t: &Trajectory) -> String {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in &t.positions {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let speed = t.velocities.iter().map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).fold(0.0, f64::max);
    let n = t.positions.len();
    format!(
        "{}\n  {}: ({n}, 3) float64\n  UAV x {:.2} .. {:.2} m, y {:.2} .. {:.2} m, z {:.2} .. {:.2} m; top speed {:.2} m/s\n  duration: {:.3} s\n",
        path.display(),
        layout::POSITIONS,
        lo[0],
        hi[0],
        lo[1],
        hi[1],
        lo[2],
        hi[2],
        speed,
        n as f64 * t.snapshot_interval_s
    )
}

/// Describes a file or a scenario directory.
pub fn describe(path: &Path) -> anyhow::Result<String> {
    if path.is_dir() {
        let mut out = String::new();
        let scenarios = dataset::scan_scenarios(path)?;
        writeln!(out, "{}: {} scenarios", path.display(), scenarios.len())?;
        for scenario in &scenarios {
            let channels = scenario.open_channels()?;
            writeln!(out, "scenario {} (receivers {})", scenario.name, scenario.receiver_names().join(", "))?;
            for channel in &channels {
                out.push_str(&describe_channel(channel)?);
            }
            let target = &scenario.receivers[0].target;
            out.push_str(&describe_trajectory(target, &scenario.read_trajectory()?));
        }
        return Ok(out);
    }
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
    match layout::parse_file_name(name).map(|(_, _, kind)| kind) {
        Some(FileKind::Target) => Ok(describe_trajectory(path, &dataset::read_trajectory(path)?)),
        _ => describe_channel(&ChannelFile::open(path)?),
    }
}

/// Runs `skysense inspect`.
pub fn run(args: &InspectArgs) -> anyhow::Result<()> {
    print!("{}", describe(&args.path)?);
    Ok(())
}
