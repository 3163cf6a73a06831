//! Writes one flight: per receiver a channel file (CFR streamed chunk by chunk, echo truth,
//! antenna positions, simulator extras) and a target file (labels and true positions).
//!
//! Simulator extras under `Simulation` (ignored by readers of the real data):
//! - channel files: `Paths/Delay` (s), `Paths/Doppler` (Hz), `Paths/GainDb` (dB of |a|^2),
//!   `Paths/Phase` (rad of a), `Paths/Kind` (0 = bistatic echo, 1 = wall then UAV, 2 = UAV then
//!   wall, 3 = two or more bounces), `Paths/BouncesBefore` and `Paths/BouncesAfter` (specular
//!   bounces between the Tx and the UAV, and between the UAV and the Rx), each (N, P) with P
//!   the most UAV paths of any snapshot and NaN padding; `Snr` (N,)
//!   in dB (mean |H|^2 of the noiseless CFR over the noise variance);
//! - target files: `TruePositions` (N, 3) in m (the labels carry the label noise);
//! - attributes of both: `scene`, `scene_sha256`, `corpus_seed`, `flight_seed` (decimal text,
//!   exact), `flight_plan`, `realism`, `flight_limits` (JSON), `realism_preset`, `decimate`,
//!   `skysense_version`; channel files add `receiver`.

use std::path::{Path, PathBuf};

use indicatif::ProgressBar;
use num_complex::Complex32;
use rayon::prelude::*;
use skysense_sim::flight::{Flight, PlannedFlight};
use skysense_sim::{FlightSynthesis, PathKind, Simulator, SnapshotOutput};

use super::manifest::{CorpusSpec, FileEntry, FlightEntry};
use super::SynthError;
use crate::dataset::{
    layout, write_target_file, CfrShape, ChannelWriter, EchoTruth, ExtraDataset, ExtraValue, Extras, Trajectory,
    WriteOptions,
};

/// Snapshots computed in parallel and appended per write.
const CHUNK_SNAPSHOTS: usize = 256;

/// `Paths/Kind` of a UAV path: 0 the bistatic echo, 1 one bounce before the UAV, 2 one bounce
/// after it, 3 two or more bounces (`Paths/BouncesBefore` and `Paths/BouncesAfter` say where).
fn kind_code(kind: PathKind) -> f64 {
    match kind {
        PathKind::BOUNCE_TARGET => 1.0,
        PathKind::TARGET_BOUNCE => 2.0,
        PathKind::TargetBounces { .. } => 3.0,
        _ => 0.0,
    }
}

/// Bounces of a UAV path (before the UAV, after it).
fn bounces(kind: PathKind) -> (f64, f64) {
    match kind {
        PathKind::TargetBounces { before, after } => (before as f64, after as f64),
        _ => (0.0, 0.0),
    }
}

fn arr(v: skysense_sim::Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Per-snapshot simulator extras of one receiver, gathered while streaming.
#[derive(Default)]
struct ReceiverLog {
    delays: Vec<f64>,
    dopplers: Vec<f64>,
    snr_db: Vec<f64>,
    /// Per snapshot: (delay, doppler, gain dB, phase, kind, bounces before, bounces after) of
    /// each UAV path.
    paths: Vec<Vec<[f64; 7]>>,
}

impl ReceiverLog {
    fn push(&mut self, out: &SnapshotOutput) {
        self.delays.push(out.echo.0);
        self.dopplers.push(out.echo.1);
        self.snr_db.push(out.snr_db);
        self.paths.push(
            out.uav_paths
                .iter()
                .map(|p| {
                    let (before, after) = bounces(p.kind);
                    [p.delay_s, p.doppler_hz, p.gain_db(), p.gain.arg(), kind_code(p.kind), before, after]
                })
                .collect(),
        );
    }

    fn datasets(&self) -> Vec<ExtraDataset> {
        let n = self.paths.len();
        let width = self.paths.iter().map(Vec::len).max().unwrap_or(0);
        let names = [
            "Paths/Delay",
            "Paths/Doppler",
            "Paths/GainDb",
            "Paths/Phase",
            "Paths/Kind",
            "Paths/BouncesBefore",
            "Paths/BouncesAfter",
        ];
        let mut out: Vec<ExtraDataset> = names
            .iter()
            .enumerate()
            .map(|(field, name)| ExtraDataset {
                name: (*name).into(),
                shape: vec![n, width],
                values: self
                    .paths
                    .iter()
                    .flat_map(|row| (0..width).map(move |p| row.get(p).map_or(f64::NAN, |v| v[field])))
                    .collect(),
            })
            .collect();
        out.push(ExtraDataset { name: "Snr".into(), shape: vec![n], values: self.snr_db.clone() });
        out
    }
}

/// Compact JSON text of settings.
fn json<T: serde::Serialize>(value: &T) -> ExtraValue {
    ExtraValue::Text(serde_json::to_string(value).expect("settings serialize"))
}

fn attributes(spec: &CorpusSpec, planned: &PlannedFlight) -> Vec<(String, ExtraValue)> {
    vec![
        ("scene".into(), ExtraValue::Text(spec.scene.name.clone())),
        ("scene_sha256".into(), ExtraValue::Text(spec.scene.sha256.clone())),
        ("corpus_seed".into(), ExtraValue::Text(spec.seed.to_string())),
        ("flight_seed".into(), ExtraValue::Text(planned.seed.to_string())),
        ("flight_plan".into(), json(&planned.plan)),
        ("realism".into(), json(&spec.realism)),
        ("realism_preset".into(), ExtraValue::Text(spec.realism.preset.clone())),
        ("flight_limits".into(), json(&spec.limits)),
        ("decimate".into(), ExtraValue::Number(spec.decimate as f64)),
        ("skysense_version".into(), ExtraValue::Text(env!("CARGO_PKG_VERSION").into())),
    ]
}

/// Appends one batch (index `snapshot * M + rx`) to the M channel writers and their logs.
fn append_batch(
    writers: &mut [ChannelWriter],
    logs: &mut [ReceiverLog],
    batch: &[SnapshotOutput],
) -> Result<(), SynthError> {
    let m = writers.len();
    for (rx, (writer, log)) in writers.iter_mut().zip(logs.iter_mut()).enumerate() {
        let mut data: Vec<Complex32> = Vec::with_capacity(batch.len() / m * batch[rx].cfr.data.len());
        for out in batch.iter().skip(rx).step_by(m) {
            data.extend_from_slice(&out.cfr.data);
            log.push(out);
        }
        writer.append(&data)?;
    }
    Ok(())
}

/// Simulates and writes flight `planned` of the corpus `spec` into `dir`, replacing files of
/// the same names (this flight is not finished by definition); advances `progress` by kept
/// snapshots. Returns the written files, to be checksummed by [`WrittenFlight::digest`].
pub fn write_flight(
    sim: &Simulator,
    spec: &CorpusSpec,
    planned: &PlannedFlight,
    dir: &Path,
    progress: &ProgressBar,
) -> Result<WrittenFlight, SynthError> {
    let sampling = spec.sampling();
    let flight = Flight::new(planned, sim.scene(), &spec.limits)?;
    let synthesis = FlightSynthesis::new(sim, &flight, &spec.realism, sampling, spec.seed, planned.seed)?;
    let n = synthesis.states().len();
    let options = WriteOptions { chunk_snapshots: CHUNK_SNAPSHOTS, deflate: None, overwrite: true };
    let receivers = sim.receivers();
    let mut writers = receivers
        .iter()
        .map(|r| {
            let shape = CfrShape {
                snapshots: n,
                tx_ports: sim.transmitter().array.len(),
                rx_ports: r.array.len(),
                subcarriers: sim.radio().num_subcarriers,
            };
            let path = dir.join(layout::file_name(&planned.name, &r.name, layout::FileKind::Channel));
            ChannelWriter::create(&path, shape, sampling.kept_interval_s(), &options)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut logs: Vec<ReceiverLog> = receivers.iter().map(|_| ReceiverLog::default()).collect();
    // Chunk k is written while chunk k + 1 is simulated (rayon::join), so writing overlaps
    // simulation instead of adding to it.
    let chunk = |start: usize| start..(start + CHUNK_SNAPSHOTS).min(n);
    let mut pending = Some(synthesis.batch(chunk(0)));
    let mut start = 0;
    while let Some(batch) = pending.take() {
        let next = start + batch.len() / receivers.len();
        let (written, computed) = rayon::join(
            || append_batch(&mut writers, &mut logs, &batch),
            || (next < n).then(|| synthesis.batch(chunk(next))),
        );
        written?;
        progress.inc((next - start) as u64);
        pending = computed;
        start = next;
    }
    let common = attributes(spec, planned);
    let mut paths = Vec::with_capacity(2 * receivers.len());
    let tx = arr(sim.transmitter().position);
    let labels: Vec<[f64; 3]> = synthesis.labelled_positions().into_iter().map(arr).collect();
    let trajectory = Trajectory {
        positions: labels,
        velocities: synthesis.states().iter().map(|s| arr(s.velocity)).collect(),
        accelerations: synthesis.states().iter().map(|s| arr(s.acceleration)).collect(),
        snapshot_interval_s: sampling.kept_interval_s(),
    };
    let target_extras = Extras {
        attributes: common.clone(),
        datasets: vec![ExtraDataset {
            name: "TruePositions".into(),
            shape: vec![n, 3],
            values: synthesis.states().iter().flat_map(|s| arr(s.position)).collect(),
        }],
    };
    for ((writer, log), station) in writers.into_iter().zip(&logs).zip(receivers) {
        let mut attributes = common.clone();
        attributes.push(("receiver".into(), ExtraValue::Text(station.name.clone())));
        let extras = Extras { attributes, datasets: log.datasets() };
        let truth = EchoTruth { delays: &log.delays, dopplers: &log.dopplers };
        let channel = writer.finish(truth, tx, arr(station.position), &extras)?;
        let target_path = dir.join(layout::file_name(&planned.name, &station.name, layout::FileKind::Target));
        let target = write_target_file(&target_path, &trajectory, &target_extras, &options)?;
        paths.extend([channel, target]);
    }
    let entry = FlightEntry {
        index: planned.index,
        scenario: planned.name.clone(),
        seed: planned.seed,
        plan: planned.plan.clone(),
        snapshots: n,
        files: Vec::new(),
    };
    Ok(WrittenFlight { entry, paths })
}

/// A flight whose files are complete under their final names but not yet checksummed.
#[derive(Debug)]
pub struct WrittenFlight {
    entry: FlightEntry,
    paths: Vec<PathBuf>,
}

impl WrittenFlight {
    /// The flight's manifest entry, with the SHA-256 of every file (files hashed in parallel).
    pub fn digest(self) -> Result<FlightEntry, SynthError> {
        let files = self.paths.par_iter().map(|p| FileEntry::of(p)).collect::<Result<Vec<_>, _>>()?;
        Ok(FlightEntry { files, ..self.entry })
    }
}
