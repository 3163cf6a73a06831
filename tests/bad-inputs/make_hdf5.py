"""Writes one bad HDF5 corpus of the bad-input corpus (tests/bad-inputs/expected.toml) with h5py.

usage: make_hdf5.py OUT_DIR CASE   (or: make_hdf5.py --list)
Each case is a scenario `s` with receivers VGH0 and VGH1 of the ISAC UAV layout, valid but for
what the case's name says; binary files are made here at test time rather than committed.
"""
import sys
import numpy as np
import h5py

CASES = [
    "truncated",             # VGH0's channel file cut to 60% of its bytes
    "cut-in-superblock",     # VGH0's channel file cut to its first 40 bytes
    "positions-int",         # VGH0's positions stored as int64
    "delay-text",            # VGH0's delays stored as strings
    "target-count-mismatch", # channel files of 10 snapshots, target files of 12
    "cfr-nan-3-of-100",      # 3 of VGH1's 100 snapshots hold NaN or Inf
    "huge-declared-shape",   # VGH0's positions declare 2^40 snapshots (chunked, never written)
    "subcarrier-mismatch",   # VGH0 has 8 subcarriers, VGH1 16
]


def write(out, case):
    n_channel = 100 if case == "cfr-nan-3-of-100" else 10
    n_target = 12 if case == "target-count-mismatch" else n_channel
    rng = np.random.default_rng(7)
    # One flight, one trajectory: every receiver's target file holds the same positions.
    track = np.cumsum(np.random.default_rng(8).normal(0, 0.1, size=(n_target, 1, 3)), axis=0) + 20.0
    for rx in ["VGH0", "VGH1"]:
        k = 16 if (case == "subcarrier-mismatch" and rx == "VGH1") else 8
        with h5py.File(f"{out}/s_{rx}_channel.h5", "w") as f:
            h = (rng.normal(size=(n_channel, 1, 1, k)) + 1j * rng.normal(size=(n_channel, 1, 1, k))).astype(np.complex64)
            if case == "cfr-nan-3-of-100" and rx == "VGH1":
                h[10, 0, 0, 3] = np.nan
                h[11, 0, 0, 0] = np.inf
                h[57, 0, 0, 7] = complex(0, np.nan)
            f["Channel/FrequencyResponses/Data"] = h
            if case == "delay-text" and rx == "VGH0":
                f["TargetParameters/Delay/Data"] = np.array([b"1e-7"] * n_channel).reshape(n_channel, 1)
            else:
                f["TargetParameters/Delay/Data"] = np.full((n_channel, 1), 1e-7)
            f["TargetParameters/Doppler/Data"] = np.zeros((n_channel, 1))
            f["AntennaPositions/PositionTx/Data"] = np.array([[0.0, 0.0, 10.0]])
            f["AntennaPositions/PositionRx/Data"] = np.array([[30.0, 0.0, 5.0]])
        with h5py.File(f"{out}/s_{rx}_target.h5", "w") as f:
            p = track
            if case == "positions-int" and rx == "VGH0":
                f["Positions/Data"] = p.astype(np.int64)
            elif case == "huge-declared-shape" and rx == "VGH0":
                f.create_dataset("Positions/Data", shape=(2**40, 1, 3), dtype="f8", chunks=(1, 1, 3))
            else:
                f["Positions/Data"] = p
            f["Velocities/Data"] = np.zeros((n_target, 1, 3))
            f["Accelerations/Data"] = np.zeros((n_target, 1, 3))
    if case in ("truncated", "cut-in-superblock"):
        path = f"{out}/s_VGH0_channel.h5"
        data = open(path, "rb").read()
        open(path, "wb").write(data[: 40 if case == "cut-in-superblock" else len(data) * 6 // 10])


if __name__ == "__main__":
    if sys.argv[1] == "--list":
        print("\n".join(CASES))
    else:
        assert sys.argv[2] in CASES, sys.argv[2]
        write(sys.argv[1], sys.argv[2])
