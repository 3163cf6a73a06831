"""How much position information a features file holds, without any training.

Usage: .venv/bin/python scripts/knn_probe.py FEATURES.h5 [K]

For each receiver alone and for all receivers' features joined, a K-nearest-neighbour
regressor (Euclidean distance on the standardized features; K = 5 by default) predicts each
query's position as the mean of its neighbours' positions. Two splits are printed:
- "split": the paper's split (queries are the test frames, the first and last 10% of every
  flight; the neighbours come from the middle 80%), the generalization a learned model faces;
- "held-out": 500 random training frames against the other training frames, which have
  neighbours from the same flight a snapshot away (interpolation);
- "other flights": every flight's training frames against the training frames of the other
  flights only (leave one flight out); "covered" keeps only the frames with another flight's
  training frame within 2 m: the same places seen on another flight.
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


def nearest_distance(queries, points):
    """Distance (m) from every query position to the nearest of `points`."""
    out = []
    for start in range(0, len(queries), 1024):
        q = queries[start:start + 1024]
        d = (q * q).sum(1)[:, None] - 2.0 * q @ points.T + (points * points).sum(1)[None, :]
        out.append(np.sqrt(np.maximum(d.min(1), 0.0)))
    return np.concatenate(out)


def main():
    path = sys.argv[1]
    k = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    with h5py.File(path, "r") as f:
        x = np.asarray(f["Features/Data"], dtype=np.float32)
        p = np.asarray(f["Positions/Data"], dtype=np.float64)
        train = np.asarray(f["Split/Train"]).astype(bool)
        mean = np.asarray(f["Normalization/Mean"])
        std = np.asarray(f["Normalization/Std"])
        flights = np.asarray(f["Flights/Data"])
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["Features/Receivers"]]
    x = (x - mean[:, None, :]) / std[:, None, :]
    views = [(name, x[m]) for m, name in enumerate(names)]
    views.append(("joined", np.concatenate([x[m] for m in range(len(names))], axis=1)))
    rng = np.random.default_rng(0)
    idx = np.flatnonzero(train)
    rng.shuffle(idx)
    held, rest = idx[:500], idx[500:]
    print(f"{path}: {x.shape[1]} snapshots, {len(names)} receivers, d = {x.shape[2]}, k = {k}")
    print(f"{'view':>8} {'split (m)':>10} {'held-out (m)':>13} {'other flights (m)':>18} {'covered (m)':>10}")
    for name, v in views:
        split = knn_error(v[train], p[train], v[~train], p[~train], k)
        interp = knn_error(v[rest], p[rest], v[held], p[held], k)
        others, covered = [], []
        for flight in np.unique(flights):
            own, rest_f = train & (flights == flight), train & (flights != flight)
            others.append(knn_error(v[rest_f], p[rest_f], v[own], p[own], k) * own.sum())
            near = np.flatnonzero(own)[nearest_distance(p[own], p[rest_f]) < 2.0]
            if len(near):
                covered.append((knn_error(v[rest_f], p[rest_f], v[near], p[near], k) * len(near), len(near)))
        other = sum(others) / train.sum()
        cov = sum(e for e, _ in covered) / max(1, sum(n for _, n in covered))
        print(f"{name:>8} {split:10.2f} {interp:13.2f} {other:18.2f} {cov:10.2f}")
    centre = p[train].mean(0)
    print(f"reference, every test frame at the training mean: {np.linalg.norm(p[~train] - centre, axis=1).mean():.2f} m")


if __name__ == "__main__":
    main()
