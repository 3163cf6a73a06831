//! `skysense features` and `skysense inspect` from the command line, on an h5py-written corpus;
//! the features file's layout and numbers checked by h5py and numpy.

use clap::Parser;
use skysense_pipeline::cli::{self, Cli};
use skysense_pipeline::features::Features;

use crate::util::{run_python, tempdir, write_fixtures};

/// Recomputes the features with numpy from the corpus and checks the file's contract.
const CHECK_FEATURES: &str = r#"
import sys, glob, numpy as np, h5py
corpus, path, taps, window = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
with h5py.File(path, "r") as f:
    data = f["Features/Data"]
    assert data.dtype == np.float32, data.dtype
    receivers = [r.decode() if isinstance(r, bytes) else r for r in f["Features/Receivers"][()]]
    assert receivers == ["VGH0", "VGH1"], receivers
    assert f["Positions/Data"].dtype == np.float64 and f["Positions/Data"].shape == (300, 3)
    assert f["Flights/Data"].dtype.kind == "i" and f["Flights/Data"].shape == (300,)
    assert [n.decode() if isinstance(n, bytes) else n for n in f["Flights/Names"][()]] == ["1to2_H15_V11"]
    t = f["Time/Data"][()]
    assert abs(t[1] - 320e-6) < 1e-12 and t[0] == 0.0
    train = f["Split/Train"][()].astype(bool)
    assert train.sum() == 240 and not train[:30].any() and not train[-30:].any()
    attrs = f["Features"].attrs
    assert attrs["taps"] == taps and attrs["clutter"] == "mean" and attrs["phase"] == "raw", dict(attrs)
    feats = data[()]
    mean, std = f["Normalization/Mean"][()], f["Normalization/Std"][()]
    assert feats.shape == (2, 300, 2 * taps) and mean.shape == (2, 2 * taps)
    for m, rx in enumerate(receivers):
        with h5py.File(glob.glob(f"{corpus}/*_{rx}_channel.h5")[0], "r") as c:
            y = np.array(c["Channel/FrequencyResponses/Data"]).view(np.complex64).squeeze().astype(np.complex128)
        n = y.shape[0]
        cs = np.cumsum(np.vstack([np.zeros((1, y.shape[1])), y]), axis=0)
        lo = np.maximum(np.arange(n) + 1 - window, 0)
        y = y - (cs[np.arange(n) + 1] - cs[lo]) / (np.arange(n) + 1 - lo)[:, None]
        h = np.fft.ifft(y, axis=1, norm="ortho")[:, :taps]
        amp = np.abs(h)
        assert np.max(np.abs(feats[m][:, :taps] - amp)) < 1e-5 * amp.max(), m
        want_mean = feats[m][train].astype(np.float64).mean(axis=0)
        want_std = feats[m][train].astype(np.float64).std(axis=0)
        assert np.allclose(mean[m], want_mean, rtol=1e-5, atol=1e-6)
        assert np.allclose(std[m], want_std, rtol=1e-4, atol=1e-6)
print("ok")
"#;

#[test]
fn features_command_writes_the_documented_contract() {
    let dir = tempdir();
    let corpus = dir.path().join("corpus");
    std::fs::create_dir(&corpus).unwrap();
    write_fixtures(&corpus, "canonical", 300, 64, &[]);
    let out = dir.path().join("features.h5");
    let args = [
        "skysense",
        "features",
        "--in",
        corpus.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--taps",
        "16",
        "--clutter",
        "mean",
        "--window",
        "8",
    ];
    cli::run(Cli::parse_from(args)).unwrap();
    assert_eq!(run_python(CHECK_FEATURES, &[corpus.to_str().unwrap(), out.to_str().unwrap(), "16", "8"]).trim(), "ok");

    let features = Features::read(&out).unwrap();
    assert_eq!((features.receivers.len(), features.snapshots(), features.feature_len), (2, 300, 32));
    assert_eq!(features.train.iter().filter(|t| **t).count(), 240);

    // A second run does not silently replace the file; --force does.
    let err = cli::run(Cli::parse_from(args)).unwrap_err().to_string();
    assert!(err.contains("already exists"), "{err}");
    let forced: Vec<&str> = args.iter().copied().chain(["--force"]).collect();
    cli::run(Cli::parse_from(forced)).unwrap();
}

#[test]
fn inspect_shows_what_the_python_reader_shows() {
    let dir = tempdir();
    write_fixtures(dir.path(), "squeezed", 50, 64, &[]);
    let text = skysense_pipeline::cli::describe(dir.path()).unwrap();
    for part in [
        "1 scenarios",
        "scenario 1to2_H15_V11 (receivers VGH0, VGH1)",
        "Channel/FrequencyResponses/Data: (50, 1, 1, 64) complex64  (reader's squeeze: (50, 64))",
        "TargetParameters/Delay/Data: (50, 1)",
        "Tx position: (-125.000, 1240.000, 16.000) m",
        "Positions/Data: (50, 3) float64",
        "duration: 0.016 s",
    ] {
        assert!(text.contains(part), "inspect output lacks `{part}`:\n{text}");
    }
}

/// Checks the `Physics` group of a features file of an ilmenau-twin corpus with numpy: its
/// layout, the fixes against the labels, the measured Doppler against the direct echo's
/// Doppler from the labelled positions' finite differences.
const CHECK_PHYSICS: &str = r#"
import sys, json, numpy as np, h5py
path, stations, wavelength = sys.argv[1], json.loads(sys.argv[2]), float(sys.argv[3])
with h5py.File(path, "r") as f:
    p = f["Physics"]
    n = f["Positions/Data"].shape[0]
    m = len(f["Features/Receivers"][()])
    shapes = {k: p[k].shape for k in p}
    want = {"Fix": (n, 3), "FixCovariance": (n, 3, 3), "FixExplained": (n,), "Track": (n, 3), "TrackVelocity": (n, 3),
            "TrackCovariance": (n, 3, 3), "Delays": (m, n, 4), "Doppler": (m, n)}
    assert shapes == want, shapes
    assert all(p[k].dtype == np.float64 for k in p)
    assert p.attrs["paths"] == 4 and p.attrs["scene"].endswith("ilmenau-twin.toml"), dict(p.attrs)
    truth, t = f["Positions/Data"][()], f["Time/Data"][()]
    fix, track = p["Fix"][()], p["Track"][()]
    fixed = ~np.isnan(fix[:, 0])
    assert fixed.mean() >= 0.9, fixed.mean()
    cov = p["FixCovariance"][()][fixed]
    ok = ~np.isnan(cov[:, 0, 0])
    assert np.allclose(cov[ok], np.transpose(cov[ok], (0, 2, 1))) and (cov[ok][:, [0, 1, 2], [0, 1, 2]] > 0).all()
    assert not np.isnan(track).any()
    fix_error = np.linalg.norm(fix[fixed] - truth[fixed], axis=1)
    track_error = np.linalg.norm(track - truth, axis=1)
    delays = p["Delays"][()]
    # The direct echo's delay at the fix is the first one, ascending after it.
    assert (np.diff(delays, axis=2)[~np.isnan(np.diff(delays, axis=2))] > 0).all()
    tx = np.array(stations["tx"])
    doppler = p["Doppler"][()]
    assert np.isnan(doppler[:, 0]).all()
    # The slow-time clutter removal takes an echo whose phase turns less than about a cycle per
    # window with the clutter: the Doppler is measured above that notch only.
    notch = 2.0 / (p.attrs["clutter_window"] * (t[1] - t[0]))
    misses = {}
    for r, rx in enumerate(stations["rx"]):
        length = np.linalg.norm(truth - tx, axis=1) + np.linalg.norm(truth - np.array(rx), axis=1)
        true = -np.gradient(length, t)[1:] / wavelength
        measured = doppler[r, 1:]
        above = np.abs(true) > notch
        if above.sum() >= 10:
            misses[r] = float(np.median(np.abs(measured[above] - true[above]) / np.abs(true[above])))
    print(json.dumps({"fix_median_m": float(np.median(fix_error)), "track_median_m": float(np.median(track_error)),
                      "notch_hz": notch, "doppler_miss": misses}))
"#;

#[test]
fn physics_measurements_go_into_the_features_file() {
    // One ilmenau-twin flight, every 4th snapshot (1.28 ms: the echo's Doppler is unambiguous
    // up to 390 Hz), 80 snapshots. A flight starts from a hover, and the slow-time clutter
    // removal takes whatever stands still during its window, a hovering UAV included: with
    // the default limits the UAV would still move at 1 cm/s here, so this one may accelerate at
    // 100 m/s^2 and is at its cruise speed after about 50 ms.
    let dir = tempdir();
    let scene_path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/ilmenau-twin.toml");
    let settings = skysense_pipeline::synth::SynthSettings {
        flights: 1,
        seed: crate::util::seed(5),
        realism: skysense_sim::Realism::ideal(),
        limits: skysense_sim::flight::FlightLimits { max_accel_mps2: 100.0, max_jerk_mps3: 1e5 },
        decimate: 4,
        max_snapshots: Some(80),
        ..skysense_pipeline::synth::SynthSettings::new(&scene_path, dir.path().join("corpus"))
    };
    skysense_pipeline::synth::synthesize(&settings, &indicatif::ProgressBar::hidden()).unwrap();
    let out = dir.path().join("features.h5");
    let (corpus, file) = (dir.path().join("corpus"), out.to_str().unwrap().to_string());
    let args = ["skysense", "features", "--in", corpus.to_str().unwrap(), "--out", &file, "--physics-scene"];
    cli::run(Cli::parse_from(args.iter().copied().chain(["ilmenau-twin"]))).unwrap();

    let scene = skysense_sim::Scene::from_file(&scene_path).unwrap();
    let sim = skysense_sim::Simulator::new(&scene);
    let stations = serde_json::json!({
        "tx": sim.transmitter().position.to_array(),
        "rx": sim.receivers().iter().map(|r| r.position.to_array()).collect::<Vec<_>>(),
    });
    let wavelength = 299_792_458.0 / scene.radio.carrier_hz;
    let report = run_python(CHECK_PHYSICS, &[&file, &stations.to_string(), &wavelength.to_string()]);
    eprintln!("{report}");
    let report: serde_json::Value = serde_json::from_str(report.trim()).unwrap();
    crate::util::record(
        "physics-features",
        &[
            ("fix_median_m", report["fix_median_m"].as_f64().unwrap()),
            ("track_median_m", report["track_median_m"].as_f64().unwrap()),
        ],
    );
    let misses = report["doppler_miss"].as_object().unwrap();
    assert!(misses.len() >= 2, "too few receivers see a Doppler above the notch: {report}");
    for miss in misses.values() {
        // The echo's phase turn between snapshots, projected on the scene's echo at the
        // estimate, against the true direct-echo Doppler where that is above the clutter
        // filter's notch (a receiver whose range the UAV crosses slowly has too few snapshots
        // above it): median relative misses 0.07-0.35 over test seeds 0..3, so at most 50%.
        // The rest is the bounces' own Doppler in the projection and the clutter mean's bias.
        assert!(miss.as_f64().unwrap() < 0.5, "{report}");
    }

    // The reader gives the same group; a features file without it reads as before.
    let features = Features::read(&out).unwrap();
    let physics = features.physics.expect("the Physics group");
    assert_eq!((physics.fix.len(), physics.doppler.len()), (80, 3 * 80));
    // A scene without the corpus' receivers is named.
    let err = cli::run(Cli::parse_from(args.iter().copied().chain(["open-field", "--force"]))).unwrap_err();
    assert!(err.to_string().contains("is not in the scene model"), "{err}");
}
