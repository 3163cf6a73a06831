#!/usr/bin/env python3
"""Side by side with Sionna RT on its own scenes: paths, gains, phases and CFRs.

    python scripts/compare_sionna.py PEER_SCENES_DIR SKYSENSE_BINARY [--samples N]

Needs `sionna-rt` (2.x, CPU/LLVM is enough) in the Python that runs it; it is not part of the
project's environment and no test runs this script. PEER_SCENES_DIR holds `ground_box/` and
`street_canyon/` (Mitsuba XML + PLY) as described in its README; the stations, UAV and radio
settings below are that README's.

Static paths: Sionna's PathSolver at depth 2 (LoS and specular reflections). UAV paths: Sionna
solves the two legs as links of their own (Tx -> a receiver at the UAV, a transmitter at the
UAV -> the receivers, isotropic vertically polarized elements at both ends) and every pair of
leg paths with at most 2 bounces together is one UAV path of gain
`a_1 a_2 sqrt(4 pi sigma) / lambda` (the bistatic radar equation over the two free-space legs;
the UAV scatters the co-polar field, the simulator's model). Paths are matched by their
interaction vertices (1 cm). Prints, per scene and receiver: paths found by each, missing ones
(with their power relative to the direct echo), gain and phase differences of the matched
paths, and the NMSE of our CFR against Sionna's for the static and the UAV part.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

SETTINGS = {
    "ground_box": {
        "xml": "ground_box.xml",
        "tx": [-50.0, 0.0, 10.0],
        "rx": [[50.0, -30.0, 5.0], [30.0, 20.0, 5.0], [10.0, 70.0, 20.0]],
        "uav": [0.0, 10.0, 60.0],
        "velocity": [10.0, -5.0, 1.0],
    },
    "street_canyon": {
        "xml": "simple_street_canyon.xml",
        "tx": [-80.0, 0.0, 10.0],
        "rx": [[-20.0, 5.0, 1.5], [20.0, -5.0, 1.5], [24.0, 30.0, 1.5]],
        "uav": [24.0, 5.0, 45.0],
        "velocity": [10.0, 0.0, 0.0],
    },
}
CARRIER, SPACING, K, RCS, DEPTH = 3.75e9, 62.5e3, 1280, 0.0524, 2
LAMBDA = 299792458.0 / CARRIER
FREQS = (np.arange(K) - K // 2) * SPACING


def our_paths(binary, folder, name, s):
    """`skysense paths --json` on a TOML beside a copy of the scene's XML."""
    toml = f"""name = "{name}"
scene = "{s['xml']}"
[radio]
carrier_hz = {CARRIER}
subcarrier_spacing_hz = {SPACING}
num_subcarriers = {K}
snapshot_interval_s = 320e-6
polarization = "vertical"
reflection_order = {DEPTH}
[transmitter]
name = "Tx"
position = {s['tx']}
""" + "".join(f'[[receivers]]\nname = "RX{i}"\nposition = {p}\n' for i, p in enumerate(s["rx"])) + f"""
[target]
rcs_m2 = {RCS}
bounces = {DEPTH}
[noise]
model = "none"
[flight]
min = [-100.0, -100.0, 5.0]
max = [100.0, 100.0, 80.0]
"""
    path = os.path.join(folder, "scene.toml")
    with open(path, "w") as f:
        f.write(toml)
    target = ",".join(map(str, s["uav"]))
    velocity = ",".join(map(str, s["velocity"]))
    out = subprocess.run(
        [binary, "paths", "--scene", path, "--target", target, "--velocity", velocity, "--json"],
        check=True, capture_output=True, text=True,
    ).stdout
    return json.loads(out)


def sionna_links(rt, xml, tx, rxs, samples):
    """Sionna's paths from one transmitter at `tx` to receivers at `rxs`: per receiver a list
    of (gain, vertices (n, 3)). Sionna's `a` leaves out the propagation phase (its CFR applies
    `exp(-j 2 pi f tau)` at the frequencies asked for), so it is multiplied in here at the
    carrier, `exp(-j 2 pi f_c tau)`, as our gains carry it."""
    scene = rt.load_scene(xml, merge_shapes=False)
    scene.frequency = CARRIER
    array = dict(num_rows=1, num_cols=1, vertical_spacing=0.5, horizontal_spacing=0.5, pattern="iso", polarization="V")
    scene.tx_array = rt.PlanarArray(**array)
    scene.rx_array = rt.PlanarArray(**array)
    scene.add(rt.Transmitter("tx", position=tx))
    for i, p in enumerate(rxs):
        scene.add(rt.Receiver(f"rx{i}", position=p))
    paths = rt.PathSolver()(
        scene, max_depth=DEPTH, los=True, specular_reflection=True, diffuse_reflection=False,
        refraction=False, synthetic_array=True, samples_per_src=samples, max_num_paths_per_src=10**6,
    )
    a_re, a_im = (np.array(x) for x in paths.a)
    a = (a_re + 1j * a_im)  # (rx, rx_ant, tx, tx_ant, paths)
    inter = np.array(paths.interactions)  # (depth, rx, tx, paths)
    vert = np.array(paths.vertices)  # (depth, rx, tx, paths, 3)
    valid = np.array(paths.valid)  # (rx, tx, paths)
    tau = np.array(paths.tau)  # (rx, tx, paths) s
    a = a * np.exp(-2j * np.pi * CARRIER * tau)[:, None, :, None, :]
    out = []
    for r in range(len(rxs)):
        links = []
        for p in np.nonzero(valid[r, 0])[0]:
            used = inter[:, r, 0, p] != 0
            links.append((a[r, 0, 0, 0, p], vert[used, r, 0, p].reshape(-1, 3)))
        out.append(links)
    return out


def match(ours, theirs):
    """Pairs (our index, their index) with equal vertex sequences (1 cm)."""
    pairs, taken = [], set()
    for i, v in enumerate(ours):
        for j, w in enumerate(theirs):
            if j not in taken and v.shape == w.shape and (v.size == 0 or np.abs(v - w).max() < 0.01):
                pairs.append((i, j))
                taken.add(j)
                break
    return pairs


def cfr(gains, lengths):
    return sum(g * np.exp(-2j * np.pi * FREQS * d / 299792458.0) for g, d in zip(gains, lengths))


def nmse_db(ours, theirs):
    return 10 * np.log10(np.sum(np.abs(ours - theirs) ** 2) / np.sum(np.abs(theirs) ** 2))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("peer_scenes")
    parser.add_argument("skysense")
    parser.add_argument("--samples", type=int, default=10**6, help="Sionna's rays per source")
    args = parser.parse_args()
    import sionna.rt as rt

    report = {}  # scene/receiver -> per group figures
    for name, s in SETTINGS.items():
        src = os.path.join(args.peer_scenes, name)
        with tempfile.TemporaryDirectory() as folder:
            for entry in os.listdir(src):
                copy = shutil.copytree if os.path.isdir(os.path.join(src, entry)) else shutil.copy
                copy(os.path.join(src, entry), os.path.join(folder, entry))
            mine = our_paths(args.skysense, folder, name, s)
            xml = os.path.join(folder, s["xml"])
            static = sionna_links(rt, xml, s["tx"], s["rx"], args.samples)
            to_uav = sionna_links(rt, xml, s["tx"], [s["uav"]], args.samples)[0]
            from_uav = sionna_links(rt, xml, s["uav"], s["rx"], args.samples)
        uav = np.array(s["uav"])
        tx = np.array(s["tx"])
        for r, receiver in enumerate(mine["receivers"]):
            rx = np.array(receiver["position"])
            a = np.array(receiver["a"])[:, 0] + 1j * np.array(receiver["a"])[:, 1]
            inter, vert = np.array(receiver["interactions"]), np.array(receiver["vertices"])
            groups = {"static": ([], [], []), "target": ([], [], [])}
            for p, kind in enumerate(receiver["kind"]):
                used = (inter[:, p] != "none") & (inter[:, p] != "los")
                v = vert[used, p]
                chain = np.vstack([tx, v, rx]) if len(v) else np.vstack([tx, rx])
                group = groups["target" if "target" in kind else "static"]
                group[0].append(a[p])
                group[1].append(v[inter[used, p] != "target"].reshape(-1, 3))
                group[2].append(np.sum(np.linalg.norm(np.diff(chain, axis=0), axis=1)))
            # Sionna's UAV paths: every pair of legs with at most DEPTH bounces together.
            theirs_target = []
            for a1, v1 in to_uav:
                for a2, v2 in from_uav[r]:
                    if len(v1) + len(v2) <= DEPTH:
                        chain = np.vstack([tx, v1, uav, v2, rx])
                        length = np.sum(np.linalg.norm(np.diff(chain, axis=0), axis=1))
                        gain = a1 * a2 * np.sqrt(4 * np.pi * RCS) / LAMBDA
                        theirs_target.append((gain, np.vstack([v1, v2]).reshape(-1, 3), length))
            theirs_static = []
            for g, v in static[r]:
                chain = np.vstack([tx, v, rx]) if len(v) else np.vstack([tx, rx])
                theirs_static.append((g, v, np.sum(np.linalg.norm(np.diff(chain, axis=0), axis=1))))
            line = {}
            for group, theirs in (("static", theirs_static), ("target", theirs_target)):
                gains, verts, lengths = groups[group]
                pairs = match([np.asarray(v).reshape(-1, 3) for v in verts], [t[1] for t in theirs])
                matched = {j for _, j in pairs}
                reference = max((abs(t[0]) for t in theirs), default=1.0)
                missing = [20 * np.log10(abs(t[0]) / reference) for j, t in enumerate(theirs) if j not in matched]
                d_gain = [20 * np.log10(abs(gains[i]) / abs(theirs[j][0])) for i, j in pairs]
                d_phase = [np.degrees(np.angle(gains[i] / theirs[j][0])) for i, j in pairs]
                ours_h = cfr(gains, lengths)
                theirs_h = cfr([t[0] for t in theirs], [t[2] for t in theirs])
                line[group] = {
                    "ours": len(gains),
                    "sionna": len(theirs),
                    "matched": len(pairs),
                    "missing_db": sorted(round(m, 1) for m in missing),
                    "max_gain_db": round(max(map(abs, d_gain), default=0.0), 4),
                    "max_phase_deg": round(max(map(abs, d_phase), default=0.0), 4),
                    "nmse_db": round(float(nmse_db(ours_h, theirs_h)), 1),
                }
            report[f"{name}/{receiver['name']}"] = line
            print(f"{name} {receiver['name']}: {json.dumps(line)}", flush=True)


if __name__ == "__main__":
    main()
