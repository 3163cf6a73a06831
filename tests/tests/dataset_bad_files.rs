//! Each bad-file case gives an error that names the file, the dataset and what was found; a
//! features run over a bad corpus leaves no output file behind.

use std::path::Path;

use skysense_pipeline::dataset::{read_trajectory, scan_scenarios, ChannelFile};
use skysense_pipeline::features::write_features;

use crate::util::{run_python, tempdir};

/// Writes a two-receiver scenario with h5py, then breaks it as `case` says.
const BAD_WRITER: &str = r#"
import sys, numpy as np, h5py
out, case = sys.argv[1], sys.argv[2]
n = {"VGH0": 10, "VGH1": 12 if case == "counts" else 10}
for rx in ["VGH0", "VGH1"]:
    with h5py.File(f"{out}/s_{rx}_channel.h5", "w") as f:
        if case == "dtype" and rx == "VGH0":
            f["Channel/FrequencyResponses/Data"] = np.zeros((n[rx], 8), np.float32)
        elif case == "rank" and rx == "VGH0":
            f["Channel/FrequencyResponses/Data"] = np.zeros((n[rx], 2, 8), np.complex64)
        elif case == "cfr-nan" and rx == "VGH0":
            h = np.ones((n[rx], 1, 1, 8), np.complex64); h[4, 0, 0, 2] = np.nan
            f["Channel/FrequencyResponses/Data"] = h
        elif not (case == "missing-cfr" and rx == "VGH0"):
            f["Channel/FrequencyResponses/Data"] = np.ones((n[rx], 1, 1, 8), np.complex64)
        if not (case == "missing-delay" and rx == "VGH0"):
            f["TargetParameters/Delay/Data"] = np.zeros((n[rx], 1))
        f["TargetParameters/Doppler/Data"] = np.zeros((n[rx], 1))
        f["AntennaPositions/PositionTx/Data"] = np.zeros((1, 3))
        f["AntennaPositions/PositionRx/Data"] = np.zeros((1, 3))
    with h5py.File(f"{out}/s_{rx}_target.h5", "w") as f:
        m = n[rx] - 1 if case == "vgh1-short-target" and rx == "VGH1" else n[rx]
        p = np.full((m, 1, 3), 40.0)
        if case == "position-nan" or (case == "vgh1-position-nan" and rx == "VGH1"):
            p[3, 0, 1] = np.nan; p[7, 0, 2] = np.inf
        if case == "vgh1-positions-apart" and rx == "VGH1":
            p[5, 0, 0] *= 1 + 1e-7
        if case == "vgh1-positions-rounded" and rx == "VGH1":
            p[5, 0, 0] *= 1 + 1e-12
        f["Positions/Data"] = p
        f["Velocities/Data"] = np.zeros((m, 1, 3))
        f["Accelerations/Data"] = np.zeros((m, 1, 3))
"#;

fn bad_corpus(case: &str) -> tempfile::TempDir {
    let dir = tempdir();
    run_python(BAD_WRITER, &[dir.path().to_str().unwrap(), case]);
    dir
}

fn features_error(dir: &Path) -> String {
    let out = dir.join("out").join("features.h5");
    let err = write_features(dir, &out, &Default::default(), None, false).unwrap_err().to_string();
    let left: Vec<_> =
        std::fs::read_dir(dir.join("out")).map(|d| d.map(|e| e.unwrap().path()).collect()).unwrap_or_default();
    assert!(left.is_empty(), "a failed features run left {left:?}");
    err
}

fn assert_contains(err: &str, parts: &[&str]) {
    for part in parts {
        assert!(err.contains(part), "error `{err}` lacks `{part}`");
    }
}

#[test]
fn wrong_cfr_dtype_is_named() {
    let dir = bad_corpus("dtype");
    let err = ChannelFile::open(&dir.path().join("s_VGH0_channel.h5")).unwrap_err().to_string();
    assert_contains(
        &err,
        &["s_VGH0_channel.h5", "Channel/FrequencyResponses/Data", "expected a complex compound", "float"],
    );
    assert_contains(&features_error(dir.path()), &["Channel/FrequencyResponses/Data"]);
}

#[test]
fn wrong_cfr_rank_is_named() {
    let dir = bad_corpus("rank");
    let err = ChannelFile::open(&dir.path().join("s_VGH0_channel.h5")).unwrap_err().to_string();
    assert_contains(
        &err,
        &["s_VGH0_channel.h5", "Channel/FrequencyResponses/Data", "shape [10, 2, 8]", "expected (N, N_tx, N_rx, K)"],
    );
}

#[test]
fn missing_datasets_are_named() {
    let dir = bad_corpus("missing-cfr");
    let err = ChannelFile::open(&dir.path().join("s_VGH0_channel.h5")).unwrap_err().to_string();
    assert_contains(&err, &["s_VGH0_channel.h5", "dataset `Channel/FrequencyResponses/Data` is missing"]);
    let dir = bad_corpus("missing-delay");
    let err = ChannelFile::open(&dir.path().join("s_VGH0_channel.h5")).unwrap().delays().unwrap_err().to_string();
    assert_contains(&err, &["s_VGH0_channel.h5", "dataset `TargetParameters/Delay/Data` is missing"]);
}

#[test]
fn receivers_with_different_snapshot_counts_are_rejected() {
    let dir = bad_corpus("counts");
    let err = scan_scenarios(dir.path()).unwrap()[0].open_channels().unwrap_err().to_string();
    assert_contains(&err, &["scenario s", "snapshot counts disagree", "VGH0 has 10", "VGH1 has 12"]);
    assert_contains(&features_error(dir.path()), &["VGH1 has 12"]);
}

#[test]
fn non_finite_positions_and_cfrs_are_counted() {
    let dir = bad_corpus("position-nan");
    let err = read_trajectory(&dir.path().join("s_VGH0_target.h5")).unwrap_err().to_string();
    assert_contains(&err, &["s_VGH0_target.h5", "Positions/Data", "2 non-finite values", "first at snapshot 3"]);
    assert_contains(&features_error(dir.path()), &["Positions/Data"]);
    let dir = bad_corpus("cfr-nan");
    let err =
        ChannelFile::open(&dir.path().join("s_VGH0_channel.h5")).unwrap().read_cfr(0..10).unwrap_err().to_string();
    assert_contains(
        &err,
        &[
            "s_VGH0_channel.h5",
            "1 of 10 snapshots hold NaN/Inf CFR values",
            "Channel/FrequencyResponses/Data",
            "first at snapshot 4",
        ],
    );
}

#[test]
fn empty_and_non_hdf5_files_are_rejected() {
    let dir = tempdir();
    let empty = dir.path().join("e_VGH0_channel.h5");
    std::fs::write(&empty, b"").unwrap();
    assert_contains(&ChannelFile::open(&empty).unwrap_err().to_string(), &["e_VGH0_channel.h5", "the file is empty"]);
    let text = dir.path().join("t_VGH0_channel.h5");
    std::fs::write(&text, vec![b'x'; 4096]).unwrap();
    assert_contains(&ChannelFile::open(&text).unwrap_err().to_string(), &["t_VGH0_channel.h5", "not an HDF5 file"]);
    let err = scan_scenarios(&dir.path().join("nothing-here")).unwrap_err().to_string();
    assert_contains(&err, &["nothing-here"]);
}

#[test]
fn a_channel_file_without_its_target_is_named() {
    let dir = bad_corpus("ok");
    std::fs::remove_file(dir.path().join("s_VGH1_target.h5")).unwrap();
    let err = scan_scenarios(dir.path()).unwrap_err().to_string();
    assert_contains(&err, &["s_VGH1_channel.h5", "partner file"]);
}

/// Every receiver's target file is read: one that is broken, shorter or elsewhere than the first
/// receiver's is named, while rounding-level differences (1e-12 relative) pass.
#[test]
fn every_receivers_target_file_is_read_and_compared() {
    let dir = bad_corpus("vgh1-position-nan");
    assert_contains(&features_error(dir.path()), &["s_VGH1_target.h5", "Positions/Data", "2 non-finite values"]);
    let inspect = skysense_pipeline::cli::describe(dir.path()).unwrap_err().to_string();
    assert_contains(&inspect, &["s_VGH1_target.h5", "non-finite"]);
    let dir = bad_corpus("vgh1-short-target");
    assert_contains(
        &features_error(dir.path()),
        &["s_VGH0_target.h5", "has 10 target snapshots", "s_VGH1_target.h5", "has 9"],
    );
    let dir = bad_corpus("vgh1-positions-apart");
    assert_contains(
        &features_error(dir.path()),
        &["s_VGH1_target.h5", "Positions/Data", "s_VGH0_target.h5", "snapshot 5"],
    );
    let dir = bad_corpus("vgh1-positions-rounded");
    let trajectory = scan_scenarios(dir.path()).unwrap()[0].read_trajectory().unwrap();
    assert_eq!(trajectory.positions.len(), 10);
}
