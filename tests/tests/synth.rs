//! `skysense synth` end to end: h5py reads the corpus with the dataset's own snippet, the
//! stored truth agrees with the stored positions by the bistatic formula, the CIR after clutter
//! suppression peaks at the echo's tap (numpy), bytes do not depend on threads or shards, and
//! the trajectories are smooth and within limits. (Killed runs: `crash.rs`.)

use std::path::Path;

use clap::Parser;
use skysense_pipeline::cli::{self, Cli};
use skysense_pipeline::dataset::{read_trajectory, scan_scenarios, ChannelFile};
use skysense_pipeline::synth::Manifest;

use crate::util::{run_python, tempdir};

fn scene() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/ilmenau-twin.toml").display().to_string()
}

pub(crate) fn synth_args(out: &Path, extra: &[&str]) -> Vec<String> {
    let mut args: Vec<String> = ["skysense", "synth", "--scene", &scene(), "--out", out.to_str().unwrap(), "--quiet"]
        .map(String::from)
        .to_vec();
    args.extend(extra.iter().map(|s| s.to_string()));
    args
}

pub(crate) fn synth(out: &Path, extra: &[&str]) {
    cli::run(Cli::parse_from(synth_args(out, extra))).unwrap();
}

/// Every channel file's CFR bits, keyed by file name, in name order.
pub(crate) fn cfr_bits(dir: &Path) -> Vec<(String, Vec<u32>)> {
    let mut out = Vec::new();
    for scenario in scan_scenarios(dir).unwrap() {
        for files in &scenario.receivers {
            let channel = ChannelFile::open(&files.channel).unwrap();
            let cfr = channel.read_cfr(0..channel.shape().snapshots).unwrap();
            let name = files.channel.file_name().unwrap().to_string_lossy().into_owned();
            out.push((name, cfr.iter().flat_map(|c| [c.re.to_bits(), c.im.to_bits()]).collect()));
        }
    }
    out
}

/// The manifest's flights without checksums (HDF5 files embed creation times).
pub(crate) fn flights_of(manifest: &Manifest) -> Vec<(usize, String, u64, usize, Vec<String>)> {
    manifest
        .flights
        .iter()
        .map(|f| (f.index, f.scenario.clone(), f.seed, f.snapshots, f.files.iter().map(|x| x.name.clone()).collect()))
        .collect()
}

const CHECK_CORPUS: &str = r#"
import glob, json, os, sys
import h5py, numpy as np
d, K, spacing = sys.argv[1], 1280, 62.5e3
c = 299792458.0
manifest = json.load(open(os.path.join(d, "manifest.json")))
delay_err, hits, echoes, files, two_bounce = 0.0, 0, 0, 0, 0
for entry in manifest["flights"]:
    n = entry["snapshots"]
    for name in entry["files"]:
        name = name["name"]
        if not name.endswith("_channel.h5"):
            continue
        files += 1
        with h5py.File(os.path.join(d, name), "r") as f:
            H = np.array(f["Channel/FrequencyResponses/Data"]).view(np.complex64).squeeze()
            assert H.shape == (n, K), H.shape
            assert f["Channel/FrequencyResponses/Data"].shape == (n, 1, 1, K)
            delay = np.array(f["TargetParameters/Delay/Data"])
            assert delay.shape == (n, 1) and f["TargetParameters/Doppler/Data"].shape == (n, 1)
            tx = np.array(f["AntennaPositions/PositionTx/Data"]).squeeze()
            rx = np.array(f["AntennaPositions/PositionRx/Data"]).squeeze()
            kinds = np.array(f["Simulation/Paths/Kind"])
            bounces = np.array(f["Simulation/Paths/BouncesBefore"]), np.array(f["Simulation/Paths/BouncesAfter"])
            used = ~np.isnan(kinds)
            assert (used == ~np.isnan(bounces[0])).all() and (used == ~np.isnan(bounces[1])).all()
            total = np.where(used, bounces[0] + bounces[1], -1)
            code = np.select([total == 0, (bounces[0] == 1) & (total == 1), (bounces[1] == 1) & (total == 1), total >= 2], [0, 1, 2, 3], -1)
            assert (code[used] == kinds[used]).all(), "Paths/Kind disagrees with Paths/Bounces*"
            two_bounce += int((total >= 2).sum())
            realism = json.loads(f["Simulation"].attrs["realism"])
            assert realism["preset"] == "ideal" and realism == manifest["corpus"]["realism"]
        with h5py.File(os.path.join(d, name.replace("_channel.h5", "_target.h5")), "r") as f:
            P = np.array(f["Positions/Data"]).view(np.float64).squeeze()
            V = np.array(f["Velocities/Data"]).squeeze()
            assert P.shape == (n, 3) and f["Positions/Data"].shape == (n, 1, 3)
            assert f["Velocities/Data"].shape == (n, 1, 3) and f["Accelerations/Data"].shape == (n, 1, 3)
        bistatic = np.linalg.norm(P - tx, axis=1) + np.linalg.norm(P - rx, axis=1)
        delay_err = max(delay_err, np.max(np.abs(delay[:, 0] - bistatic / c)))
        # Static clutter suppression (mean over the flight), IFFT over the subcarriers; the mean
        # also cancels a UAV that barely moves, so only snapshots faster than 1 m/s count.
        cir = np.abs(np.fft.ifft(H - H.mean(axis=0), axis=1))
        visible = (kinds == 0).any(axis=1) & (np.linalg.norm(V, axis=1) > 1.0)
        expected = delay[:, 0] * K * spacing
        peak = np.argmax(cir, axis=1)
        echoes += int(visible.sum())
        hits += int((np.abs(peak - expected) <= 1.0)[visible].sum())
print(json.dumps({"files": files, "delay_err": delay_err, "echoes": echoes, "hits": hits, "two_bounce": two_bounce}))
"#;

#[test]
fn h5py_reads_the_corpus_and_the_truth_matches_geometry_and_cir() {
    let dir = tempdir();
    let out = dir.path().join("corpus");
    synth(&out, &["--flights", "4", "--seed", "3", "--realism", "ideal", "--decimate", "50", "--max-snapshots", "300"]);
    let report: serde_json::Value =
        serde_json::from_str(run_python(CHECK_CORPUS, &[out.to_str().unwrap()]).trim()).unwrap();
    assert_eq!(report["files"], 12, "{report}");
    assert!(report["delay_err"].as_f64().unwrap() < 1e-14, "{report}");
    let (hits, echoes) = (report["hits"].as_u64().unwrap(), report["echoes"].as_u64().unwrap());
    assert!(echoes > 2000 && hits as f64 >= 0.98 * echoes as f64, "{report}");
    assert!(report["two_bounce"].as_u64().unwrap() > 0, "no UAV path with two bounces: {report}");

    // Trajectories: velocities are the finite difference of positions; speeds within the plan.
    let manifest = Manifest::read(&out.join("manifest.json")).unwrap();
    for entry in &manifest.flights {
        let target = out.join(&entry.files[1].name);
        let t = read_trajectory(&target).unwrap();
        let dt = t.snapshot_interval_s;
        assert_eq!(dt, 50.0 * 320e-6);
        let plan = serde_json::to_value(&entry.plan).unwrap();
        let limit = plan["max_speed_mps"].as_f64().unwrap_or(1.0);
        for i in 1..t.positions.len() - 1 {
            for a in 0..3 {
                let fd = (t.positions[i + 1][a] - t.positions[i - 1][a]) / (2.0 * dt);
                assert!(
                    (fd - t.velocities[i][a]).abs() < 1e-3,
                    "{} snapshot {i}: {fd} vs {}",
                    entry.scenario,
                    t.velocities[i][a]
                );
                let fd = (t.velocities[i + 1][a] - t.velocities[i - 1][a]) / (2.0 * dt);
                assert!((fd - t.accelerations[i][a]).abs() < 0.05, "{} acceleration at {i}", entry.scenario);
            }
            let speed = t.velocities[i].iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!(speed <= limit + 1e-9, "{}: {speed} m/s over {limit}", entry.scenario);
        }
    }
}

#[test]
fn measured_like_labels_carry_rtk_noise_and_files_store_every_knob() {
    let dir = tempdir();
    synth(dir.path(), &["--flights", "1", "--decimate", "50", "--max-snapshots", "200"]);
    let script = r#"
import glob, json, sys, h5py, numpy as np
target = sorted(glob.glob(sys.argv[1] + "/*_VGH1_target.h5"))[0]
with h5py.File(target, "r") as f:
    labels = np.array(f["Positions/Data"]).squeeze()
    truth = np.array(f["Simulation/TruePositions"])
    realism = json.loads(f["Simulation"].attrs["realism"])
err = np.linalg.norm(labels - truth, axis=1)
print(json.dumps({"rms": float(np.sqrt(np.mean(err ** 2))), "max": float(err.max()), "realism": realism}))
"#;
    let report: serde_json::Value =
        serde_json::from_str(run_python(script, &[dir.path().to_str().unwrap()]).trim()).unwrap();
    let rms = report["rms"].as_f64().unwrap();
    assert!(rms > 0.003 && rms < 0.06 && report["max"].as_f64().unwrap() < 0.2, "{report}");
    let realism = &report["realism"];
    assert_eq!(realism["preset"], "measured-like");
    assert_eq!(realism["impairments"]["quantization_bits"], 12);
    assert_eq!(realism["clutter"]["cars"], 1);
    assert_eq!(realism["labels"]["horizontal_std_m"], 0.01);
}

#[test]
fn same_seed_gives_the_same_cfr_bytes_for_any_threads_and_shards() {
    let dir = tempdir();
    let common = ["--flights", "4", "--seed", "11", "--decimate", "40", "--max-snapshots", "30"];
    let one = dir.path().join("one");
    let two = dir.path().join("two");
    synth(&one, &[&common[..], &["--threads", "1"]].concat());
    synth(&two, &[&common[..], &["--threads", "2"]].concat());
    let merged = dir.path().join("merged");
    let mut shard_dirs = Vec::new();
    for i in 0..4 {
        let shard_dir = dir.path().join(format!("shard{i}"));
        synth(&shard_dir, &[&common[..], &["--shard", &format!("{i}/4")]].concat());
        assert!(shard_dir.join(format!("manifest-shard-{i}-of-4.json")).exists());
        shard_dirs.push(shard_dir.to_str().unwrap().to_string());
    }
    let mut args =
        vec!["skysense".to_string(), "synth".into(), "--merge".into(), "--out".into(), merged.display().to_string()];
    args.extend(shard_dirs.iter().cloned());
    // Merging three of four shards is refused.
    let err = cli::run(Cli::parse_from(&args[..args.len() - 1])).unwrap_err().to_string();
    assert!(err.contains("shard 3/4 is missing"), "{err}");
    cli::run(Cli::parse_from(&args)).unwrap();

    let reference = cfr_bits(&one);
    assert_eq!(reference.len(), 12);
    assert!(reference == cfr_bits(&two), "1 vs 2 threads differ");
    assert!(reference == cfr_bits(&merged), "1 vs 4 shards differ");
    let (m1, m4) =
        (Manifest::read(&one.join("manifest.json")).unwrap(), Manifest::read(&merged.join("manifest.json")).unwrap());
    assert_eq!(m1.corpus, m4.corpus);
    assert_eq!(flights_of(&m1), flights_of(&m4));
    let labels = |d: &Path| -> Vec<Vec<[f64; 3]>> {
        m1.flights.iter().map(|f| read_trajectory(&d.join(&f.files[1].name)).unwrap().positions).collect()
    };
    assert_eq!(labels(&one), labels(&merged), "label noise differs between 1 and 4 shards");
}
