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
