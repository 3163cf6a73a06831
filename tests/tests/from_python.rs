//! What Python users run: the README's "From Python" snippet (a PyTorch `Dataset` over a
//! features file, an h5py read of a corpus) through the project's Python, on a features file
//! written by `write_features` from an h5py fixture corpus; and the `skysense paths --json`
//! form read with numpy, whose CFR recomputed the way Sionna's `cfr` does matches ours.

use skysense_dsp::frontend::FrontEndConfig;
use skysense_pipeline::features::write_features;
use skysense_sim::{subcarrier_frequencies, Scene, Simulator, SionnaPaths, TargetState, Vec3};

use crate::util::{run_python, tempdir, write_fixtures};

const README: &str = include_str!("../../README.md");

/// The Python code between the README's `from-python` markers, without the fence.
fn readme_snippet() -> String {
    let begin = README.find("<!-- from-python:begin -->").expect("begin marker in README.md");
    let end = README.find("<!-- from-python:end -->").expect("end marker in README.md");
    let block = &README[begin..end];
    let code = block.split_once("```python\n").expect("a python block").1;
    code.rsplit_once("```").expect("the block's closing fence").0.to_string()
}

/// Checks, after the snippet has run, by plain h5py/numpy reads of the same files.
const CHECKS: &str = r#"
assert len(train) == 240 and train.receivers == ["VGH0", "VGH1"], (len(train), train.receivers)
assert x.shape == (32, 2, 32) and x.dtype == torch.float32 and y.shape == (32, 3), (x.shape, y.shape)
with h5py.File("features.h5", "r") as f:
    raw, pos = f["Features/Data"][()], f["Positions/Data"][()]
    mean, std = f["Normalization/Mean"][()], f["Normalization/Std"][()]
    first = int(np.flatnonzero(f["Split/Train"][()])[0])
feats, where = train[0]
assert np.allclose(feats.numpy(), (raw[:, first] - mean) / std, rtol=1e-6, atol=1e-6)
assert np.array_equal(where.numpy(), pos[first])
assert len(FeaturesDataset("features.h5", train=False)) == 60
expected = np.fromfile("corpus/expected_cfr_VGH0.bin", dtype="<c8").reshape(300, 64)
assert cfr.dtype == np.complex64 and cfr.shape == (300, 64) and np.array_equal(cfr, expected)
print("ok")
"#;

#[test]
fn readme_python_snippet_runs_on_a_features_file() {
    let dir = tempdir();
    let corpus = dir.path().join("corpus");
    std::fs::create_dir(&corpus).unwrap();
    write_fixtures(&corpus, "canonical", 300, 64, &[]);
    let config = FrontEndConfig { taps: 16, ..FrontEndConfig::default() };
    write_features(&corpus, &dir.path().join("features.h5"), &config, None, false).unwrap();
    let script = format!("import os, sys\nos.chdir(sys.argv[1])\n{}\n{CHECKS}", readme_snippet());
    assert_eq!(run_python(&script, &[dir.path().to_str().unwrap()]).trim(), "ok");
}

/// Reads the JSON with numpy: documented shapes and padding, delays from the vertices, and the
/// CFR `sum_p a_p exp(-j 2 pi f_k tau_p)` against the simulator's; prints "ok".
const CHECK_JSON: &str = r#"
import sys, json, numpy as np
out = json.load(open(sys.argv[1]))
freqs = np.fromfile(sys.argv[2], dtype="<f8")
want = np.fromfile(sys.argv[3], dtype="<c8")
assert out["format"] == "skysense-paths-sionna/1" and [r["name"] for r in out["receivers"]] == ["RX0", "RX1"]
tx, D = np.array(out["transmitter"]["position"]), out["max_depth"]
for r in out["receivers"]:
    a = np.array(r["a"]); tau = np.array(r["tau"]); P = len(tau)
    inter = np.array(r["interactions"]); vert = np.array(r["vertices"])
    assert a.shape == (P, 2) and inter.shape == (D, P) and vert.shape == (D, P, 3), (a.shape, inter.shape, vert.shape)
    for key in ["doppler", "theta_t", "phi_t", "theta_r", "phi_r", "kind"]:
        assert len(r[key]) == P, key
    used = (inter != "none") & (inter != "los")
    assert np.all(vert[~used] == 0.0)
    assert set(inter[0][np.array(r["kind"]) == "los"]) == {"los"}
    rx = np.array(r["position"])
    for p in range(P):
        chain = np.vstack([tx, vert[used[:, p], p], rx])
        length = np.linalg.norm(np.diff(chain, axis=0), axis=1).sum()
        assert abs(tau[p] * 299792458.0 - length) < 1e-9 * length, p
        d = (chain[1] - tx) / np.linalg.norm(chain[1] - tx)
        assert abs(np.arccos(d[2]) - r["theta_t"][p]) < 1e-9 and abs(np.arctan2(d[1], d[0]) - r["phi_t"][p]) < 1e-9
    if r["name"] == "RX0":
        h = ((a[:, 0] + 1j * a[:, 1])[None, :] * np.exp(-2j * np.pi * freqs[:, None] * tau[None, :])).sum(axis=1)
        assert np.allclose(h, want, rtol=0, atol=1e-5 * np.abs(want).max()), np.abs(h - want).max()
print("ok")
"#;

#[test]
fn paths_json_reads_like_sionna_paths_in_numpy() {
    let scene = Scene::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/sionna-example/scene.toml")).unwrap();
    let sim = Simulator::new(&scene);
    let state = TargetState { position: Vec3::new(5.0, 40.0, 20.0), velocity: Vec3::new(2.0, -3.0, 0.5) };
    let dir = tempdir();
    let json = dir.path().join("paths.json");
    std::fs::write(&json, serde_json::to_string(&SionnaPaths::new(&sim, &state)).unwrap()).unwrap();
    // RX0 and the Tx have one isotropic element each: the CFR is the plain sum over paths.
    let radio = sim.radio();
    let freqs: Vec<u8> = subcarrier_frequencies(radio.subcarrier_spacing_hz, radio.num_subcarriers)
        .iter()
        .flat_map(|f| f.to_le_bytes())
        .collect();
    let cfr = sim.cfr_of_paths(0, &sim.paths(0, &state));
    let cfr_bytes: Vec<u8> = cfr.data.iter().flat_map(|z| [z.re.to_le_bytes(), z.im.to_le_bytes()].concat()).collect();
    let (f_path, h_path) = (dir.path().join("f.bin"), dir.path().join("h.bin"));
    std::fs::write(&f_path, freqs).unwrap();
    std::fs::write(&h_path, cfr_bytes).unwrap();
    let args = [json.to_str().unwrap(), f_path.to_str().unwrap(), h_path.to_str().unwrap()];
    assert_eq!(run_python(CHECK_JSON, &args).trim(), "ok");
}
