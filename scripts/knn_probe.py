"""How much position information a features file holds, without any training.

Usage: .venv/bin/python scripts/knn_probe.py FEATURES.h5 [K]

For each receiver alone and for all receivers' features joined, a K-nearest-neighbour
regressor (Euclidean distance on the standardized features; K = 5 by default) predicts each
query's position as the mean of its neighbours' positions. Two splits are printed:
- "split": the paper's split (queries are the test frames, the first and last 10% of every
  flight; the neighbours come from the middle 80%), the generalization a learned model faces;
- "held-out": 500 random training frames against the other training frames, which have
  neighbours from the same flight a snapshot away (interpolation).
Mean 3D errors in metres. Reads the features file layout of `skysense features` (see
pipeline/src/features.rs).
"""

import sys

import h5py
import numpy as np


def knn_error(train_x, train_p, query_x, query_p, k):
    """Mean 3D error (m) of the k-NN position estimate of every query."""
    errors = []
    sq_train = (train_x * train_x).sum(1)
    for start in range(0, len(query_x), 512):
        q = query_x[start:start + 512]
        d = (q * q).sum(1)[:, None] - 2.0 * q @ train_x.T + sq_train[None, :]
        nearest = np.argpartition(d, k, axis=1)[:, :k]
        estimate = train_p[nearest].mean(1)
        errors.append(np.linalg.norm(estimate - query_p[start:start + 512], axis=1))
    return float(np.concatenate(errors).mean())


def main():
    path = sys.argv[1]
    k = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    with h5py.File(path, "r") as f:
        x = np.asarray(f["Features/Data"], dtype=np.float32)
        p = np.asarray(f["Positions/Data"], dtype=np.float64)
        train = np.asarray(f["Split/Train"]).astype(bool)
        mean = np.asarray(f["Normalization/Mean"])
        std = np.asarray(f["Normalization/Std"])
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["Features/Receivers"]]
    x = (x - mean[:, None, :]) / std[:, None, :]
    views = [(name, x[m]) for m, name in enumerate(names)]
    views.append(("joined", np.concatenate([x[m] for m in range(len(names))], axis=1)))
    rng = np.random.default_rng(0)
    idx = np.flatnonzero(train)
    rng.shuffle(idx)
    held, rest = idx[:500], idx[500:]
    print(f"{path}: {x.shape[1]} snapshots, {len(names)} receivers, d = {x.shape[2]}, k = {k}")
    print(f"{'view':>8} {'split (m)':>10} {'held-out (m)':>13}")
    for name, v in views:
        split = knn_error(v[train], p[train], v[~train], p[~train], k)
        interp = knn_error(v[rest], p[rest], v[held], p[held], k)
        print(f"{name:>8} {split:10.2f} {interp:13.2f}")
    centre = p[train].mean(0)
    print(f"reference, every test frame at the training mean: {np.linalg.norm(p[~train] - centre, axis=1).mean():.2f} m")


if __name__ == "__main__":
    main()
