//! What users run, through the `skysense` binary, from a folder that is not the repository's:
//! the shipped scenes and configs by name, `paths --json` against the closed form, `inspect`,
//! a synth resume over a corrupted finished file, every method and backbone through the run
//! pipeline at tiny sizes with `--label-curve` and `--no-sim`, and the demo at a reduced size.

use std::path::Path;

use serde_json::Value;

use crate::util::{record, run_python, seed, skysense, tempdir, torch_threads};

const C: f64 = 299_792_458.0;

/// Runs `skysense ARGS` in `cwd`; returns stdout, panics with stderr on failure.
fn skysense_in(cwd: &Path, args: &[&str]) -> String {
    let out = skysense().current_dir(cwd).args(args).output().expect("cannot start skysense");
    assert!(
        out.status.success(),
        "skysense {} failed:\n{}\n--- stdout\n{}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8(out.stdout).expect("utf-8 output")
}

/// `skysense synth` of 2 flights of the shipped `ilmenau-twin` (by name) with `seed`, every 64th
/// snapshot, at most `snapshots` per flight, into `cwd/out`; returns its stdout.
fn synth_twin(cwd: &Path, out: &str, seed: u64, snapshots: usize) -> String {
    let (seed, snapshots) = (seed.to_string(), snapshots.to_string());
    let flags = ["--flights", "2", "--seed", &seed, "--decimate", "64", "--max-snapshots", &snapshots, "--quiet"];
    let args: Vec<&str> = ["synth", "--scene", "ilmenau-twin", "--out", out].into_iter().chain(flags).collect();
    skysense_in(cwd, &args)
}

fn xyz(v: &Value) -> [f64; 3] {
    [0, 1, 2].map(|i| v[i].as_f64().unwrap())
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// `paths --json` on the shipped `open-field` (named, not a path) for a moving UAV: per receiver
/// the line of sight, the ground bounce (image of the Tx below z = 0) and the target echo have
/// the closed-form delays, free-space and radar-equation magnitudes, and the bistatic Doppler.
#[test]
fn paths_json_on_open_field_matches_the_closed_form() {
    let dir = tempdir();
    let (p, v) = ([12.0, 25.0, 30.0], [3.0, -4.0, 1.5]);
    let text = skysense_in(
        dir.path(),
        &["paths", "--scene", "open-field", "--target", "12,25,30", "--velocity", "3,-4,1.5", "--json"],
    );
    let json: Value = serde_json::from_str(&text).unwrap();
    let lambda = C / json["frequency_hz"].as_f64().unwrap();
    let tx = xyz(&json["transmitter"]["position"]);
    let image = [tx[0], tx[1], -tx[2]];
    let rcs: f64 = 0.01; // `[target] rcs_m2` of open-field.toml
    let receivers = json["receivers"].as_array().unwrap();
    assert_eq!(receivers.len(), 3);
    for rx in receivers {
        let r = xyz(&rx["position"]);
        let kinds: Vec<&str> = rx["kind"].as_array().unwrap().iter().map(|k| k.as_str().unwrap()).collect();
        let path =
            |kind: &str| kinds.iter().position(|k| *k == kind).unwrap_or_else(|| panic!("no {kind} path in {kinds:?}"));
        let tau = |i: usize| rx["tau"][i].as_f64().unwrap();
        let gain = |i: usize| rx["a"][i][0].as_f64().unwrap().hypot(rx["a"][i][1].as_f64().unwrap());
        let (los, ground, target) = (path("los"), path("ground"), path("target"));
        let d = distance(tx, r);
        assert!((tau(los) - d / C).abs() < 1e-15, "{}: LoS delay {} s, closed form {} s", rx["name"], tau(los), d / C);
        assert!(
            (gain(los) / (lambda / (4.0 * std::f64::consts::PI * d)) - 1.0).abs() < 1e-9,
            "{}: LoS gain {}",
            rx["name"],
            gain(los)
        );
        assert!((tau(ground) - distance(image, r) / C).abs() < 1e-15, "{}: ground delay {} s", rx["name"], tau(ground));
        let (r1, r2) = (distance(tx, p), distance(p, r));
        assert!((tau(target) - (r1 + r2) / C).abs() < 1e-15, "{}: target delay {} s", rx["name"], tau(target));
        let radar = rcs.sqrt() * lambda / (4.0 * std::f64::consts::PI).powf(1.5) / (r1 * r2);
        assert!(
            (gain(target) / radar - 1.0).abs() < 1e-9,
            "{}: target gain {} against {radar}",
            rx["name"],
            gain(target)
        );
        // f_D = -(1/lambda) d(r1 + r2)/dt = -v . (u_tx->p + u_rx->p) / lambda.
        let u = |a: [f64; 3], b: f64| [0, 1, 2].map(|i| (p[i] - a[i]) / b);
        let (u1, u2) = (u(tx, r1), u(r, r2));
        let doppler = -(0..3).map(|i| v[i] * (u1[i] + u2[i])).sum::<f64>() / lambda;
        let found = rx["doppler"][target].as_f64().unwrap();
        assert!(
            (found - doppler).abs() < 1e-9 * doppler.abs().max(1.0),
            "{}: Doppler {found} Hz, closed form {doppler} Hz",
            rx["name"]
        );
        assert_eq!(rx["doppler"][los].as_f64(), Some(0.0));
    }
}

/// A corpus synthesized from the shipped scene by name, `inspect` of it, and a resume after a
/// finished file was corrupted: the bad flight is written again and the corpus ends as an
/// uninterrupted run's (same files, same checksums apart from HDF5's creation times, same CFR
/// bytes).
#[test]
fn synth_by_scene_name_inspect_and_resume_over_a_corrupted_file() {
    let dir = tempdir();
    let run = |out: &str| synth_twin(dir.path(), out, 5, 40);
    run("whole");
    run("resumed");
    let inspect = skysense_in(dir.path(), &["inspect", "resumed"]);
    assert!(inspect.contains("2 scenarios") && inspect.contains("VGH0") && inspect.contains("VGH2"), "{inspect}");

    let resumed = dir.path().join("resumed");
    let manifest = skysense_pipeline::synth::Manifest::read(&resumed.join("manifest.json")).unwrap();
    let victim = resumed.join(&manifest.flights[1].files[0].name);
    let mut bytes = std::fs::read(&victim).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0xff;
    std::fs::write(&victim, bytes).unwrap();
    let out = run("resumed");
    assert!(out.contains("1 kept from an earlier run"), "{out}");
    let again = skysense_pipeline::synth::Manifest::read(&resumed.join("manifest.json")).unwrap();
    assert_eq!(crate::synth::flights_of(&again), crate::synth::flights_of(&manifest));
    assert_eq!(crate::synth::cfr_bits(&resumed), crate::synth::cfr_bits(&dir.path().join("whole")));
}

/// A tiny run file over `corpus` (source and target): every learned method on `backbone`.
fn tiny_run(methods: &str, backbone: &str) -> String {
    format!(
        r#"source = ["corpus"]
target = ["corpus"]
label_fraction = 0.1
seed = {seed}
torch_threads = {threads}
methods = [{methods}]
[frontend]
taps = 16
[pretrain]
steps = 10
segments = 2
segment_len = 8
[train]
source_steps = 30
target_steps = 10
batch_size = 32
[eval]
steps = [1]
ddpm_steps = [10, 1]
hypotheses = 2
[baselines]
gp.steps = 5
[model.encoder]
width = 32
latent_dim = 8
projector_width = 32
projection_dim = 8
[model.backbone]
kind = "{backbone}"
mlp = {{ width = 32, blocks = 1 }}
cnn = {{ channels = 4, length = 8, blocks = 1, head_width = 32 }}
unet = {{ channels = 4, length = 8, levels = 2, head_width = 32 }}
"#,
        seed = seed(3),
        threads = torch_threads()
    )
}

fn metrics(run: &Path) -> Vec<Value> {
    serde_json::from_str(&std::fs::read_to_string(run.join("report/metrics.json")).unwrap()).unwrap()
}

/// Every learned method with the CNN backbone and a two-fraction label curve, then SkySense
/// with the U-Net alone and `--no-sim`, all through `skysense sim2real` from another folder.
/// Checks what each run must leave: a fused row per method, the curve's runs and plot, and the
/// `--no-sim` run recording that it used no source corpus.
#[test]
fn every_method_and_backbone_runs_through_sim2real_with_label_curve_and_no_sim() {
    let dir = tempdir();
    synth_twin(dir.path(), "corpus", 4, 80);
    let methods = r#""skysense", "discriminative", "ddpm", "fc-ae-gpr", "sslul""#;
    std::fs::write(dir.path().join("cnn.toml"), tiny_run(methods, "cnn")).unwrap();
    skysense_in(dir.path(), &["sim2real", "--config", "cnn.toml", "--out", "cnn", "--label-curve", "0.2,0.5"]);
    let cnn = metrics(&dir.path().join("cnn"));
    for method in ["skysense", "discriminative", "ddpm", "fc-ae-gpr", "sslul"] {
        let fused = cnn
            .iter()
            .find(|r| r["method"] == method && r["view"] == "fusion")
            .unwrap_or_else(|| panic!("no fused {method} row"));
        assert!(fused["stats"]["mean_cm"].as_f64().unwrap().is_finite(), "{fused}");
        if method != "fc-ae-gpr" {
            assert_eq!(fused["backbone"], "cnn", "{fused}");
        }
    }
    for fraction in ["0.2", "0.5"] {
        assert!(
            dir.path().join(format!("cnn/labels-{fraction}/report/metrics.json")).is_file(),
            "label curve point {fraction}"
        );
    }
    assert!(std::fs::read(dir.path().join("cnn/report/label_curve.png")).unwrap().starts_with(b"\x89PNG"));

    std::fs::write(dir.path().join("unet.toml"), tiny_run(r#""skysense""#, "unet")).unwrap();
    skysense_in(dir.path(), &["sim2real", "--config", "unet.toml", "--out", "unet", "--no-sim"]);
    let unet = metrics(&dir.path().join("unet"));
    assert!(
        unet.iter().any(|r| r["method"] == "skysense" && r["backbone"] == "unet" && r["view"] == "fusion"),
        "{unet:?}"
    );
    let versions: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("unet/versions.json")).unwrap()).unwrap();
    assert_eq!(versions["sim_pretraining"], false, "{versions}");
    assert!(std::fs::read_to_string(dir.path().join("unet/run.toml")).unwrap().contains("source = []"));
}

/// The number after `label` in the demo report's summary sentence, in cm.
fn report_cm(report: &str, label: &str) -> f64 {
    let at = report.find(label).unwrap_or_else(|| panic!("`{label}` not in report.md:\n{report}")) + label.len();
    report[at..].trim_start().split(' ').next().unwrap().parse().unwrap_or_else(|e| panic!("`{label}`: {e}\n{report}"))
}

/// `skysense demo` from an empty folder (the shipped scenes and run file are the binary's own),
/// reduced to one label-curve point: `report.md` holds a parsable table, SkySense's fused error
/// is below that of predicting the mean position, and pre-training on the simulated `ideal` twin
/// lowers the error on the `measured-like` perturbed twin (another scene, seed and realism)
/// against `--no-sim`. The corpora keep the demo's size: its cost is training, not synthesis
/// (whose 72,000 CFRs take seconds), and with fewer target flights the 1% of labels falls to a
/// handful (6 source flights of 300 snapshots: 0.98 of the mean position's error, no learning).
/// Spread over seeds and thread counts in BENCHMARKS.md.
#[test]
fn demo_from_any_folder_beats_the_mean_and_gains_from_simulation() {
    let dir = tempdir();
    let demo_seed = seed(0).to_string();
    skysense_in(dir.path(), &["demo", "--out", "demo", "--label-curve", "0.02", "--seed", &demo_seed]);
    let out = dir.path().join("demo");
    assert!(
        out.join("scenes/ilmenau-twin.toml").is_file() && out.join("scenes/meshes/tower.obj").is_file(),
        "the demo keeps the scenes it used"
    );
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    let rows: Vec<Vec<&str>> = report
        .lines()
        .filter(|l| l.starts_with('|') && !l.starts_with("| ---") && !l.starts_with("|---"))
        .map(|l| l.trim_matches('|').split('|').map(str::trim).collect())
        .collect();
    assert!(rows.len() >= 4, "a header and a row per method: {report}");
    assert!(rows.iter().all(|r| r.len() == rows[0].len()), "ragged table: {report}");
    for method in ["skysense", "discriminative", "ddpm"] {
        let row = rows.iter().find(|r| r.contains(&method)).unwrap_or_else(|| panic!("no {method} row: {report}"));
        assert!(row.iter().filter(|c| c.parse::<f64>().is_ok()).count() >= 2, "{method}: no numbers in {row:?}");
    }
    let with_sim = report_cm(&report, "SkySense fusion, mean 3D error:");
    let without = report_cm(&report, "with simulated pre-training,");
    let mean = report_cm(&report, "every test point at the mean labelled position:");
    record("demo-reduced", &[("skysense_over_mean", with_sim / mean), ("with_sim_over_no_sim", with_sim / without)]);
    // Measured at seed offsets 0-4 before the front end aligned (the demo's run file fixes 1
    // libtorch thread): SkySense / mean position 0.70, 0.89, < 0.9, < 0.9, 0.93; with / without
    // simulation 0.80, 0.92, < 1, < 1, 0.89 (BENCHMARKS.md). Aligned, the whole demo at offset 0
    // gives 0.42 and 0.60. A model that learned nothing scores 0.98-1.02.
    assert!(with_sim < 0.97 * mean, "SkySense {with_sim} cm against {mean} cm for the mean position");
    assert!(with_sim < without, "pre-training on simulation: {with_sim} cm, without: {without} cm");
}

#[test]
fn paths_targets_answers_every_row_of_a_csv_or_npy_like_one_target_each() {
    let dir = tempdir();
    // numpy writes the .npy (float32, Fortran order: the reader must honour both); the CSV has
    // a comment, a header, a row without velocity (it takes --velocity) and one with.
    let npy = dir.path().join("targets.npy");
    let script = "import sys, numpy as np\n\
        a = np.array([[12, 25, 30, 3, -4, 1.5], [-20, 10, 45, 0, 2, 0]], dtype=np.float32)\n\
        np.save(sys.argv[1], np.asfortranarray(a))";
    run_python(script, &[npy.to_str().unwrap()]);
    let csv = dir.path().join("targets.csv");
    std::fs::write(&csv, "# two UAV states\nx,y,z,vx,vy,vz\n12, 25, 30, 3, -4, 1.5\n-20,10,45\n").unwrap();
    let single = |target: &str, velocity: &str| -> Value {
        let text = skysense_in(
            dir.path(),
            &["paths", "--scene", "open-field", "--target", target, "--velocity", velocity, "--json"],
        );
        serde_json::from_str(&text).unwrap()
    };
    let want = vec![single("12,25,30", "3,-4,1.5"), single("-20,10,45", "0,2,0")];
    for file in [&npy, &csv] {
        let args = ["paths", "--scene", "open-field", "--targets", file.to_str().unwrap(), "--velocity", "0,2,0"];
        let json: Value = serde_json::from_str(&skysense_in(dir.path(), &[&args[..], &["--json"]].concat())).unwrap();
        assert_eq!(json.as_array().map(Vec::len), Some(2), "{}", file.display());
        assert_eq!(json, Value::Array(want.clone()), "{}", file.display());
        let text = skysense_in(dir.path(), &args);
        assert_eq!(text.matches("scene open-field: target at").count(), 2, "{text}");
    }
    // Bad files are named with the row or shape.
    let fails = |name: &str, content: &[u8]| -> String {
        let path = dir.path().join(name);
        std::fs::write(&path, content).unwrap();
        let out = skysense()
            .current_dir(dir.path())
            .args(["paths", "--scene", "open-field", "--targets", path.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(!out.status.success(), "{name} was accepted");
        let stderr = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(stderr.contains(name), "{name}: {stderr}");
        stderr
    };
    assert!(fails("bad.csv", b"1,2,3\n4,five,6\n").contains("line 2"));
    assert!(fails("short.csv", b"1,2,3\n4,5\n").contains("row 2: 2 values"));
    assert!(fails("empty.csv", b"x,y,z\n").contains("no UAV states"));
    assert!(fails("targets.txt", b"1,2,3\n").contains(".csv or a .npy"));
    let flat = dir.path().join("flat.npy");
    run_python("import sys, numpy as np\nnp.save(sys.argv[1], np.zeros(6))", &[flat.to_str().unwrap()]);
    assert!(fails("flat.npy", &std::fs::read(&flat).unwrap()).contains("shape [6]"));
}

#[test]
fn bound_maps_the_flight_region_per_altitude_and_terms() {
    let dir = tempdir();
    let out = dir.path().join("bound");
    let terms = ["direct", "scene", "direct+doppler"];
    let args = ["bound", "--scene", "open-field", "--grid", "4", "--altitudes", "20,35", "--terms", &terms.join(",")];
    let text = skysense_in(dir.path(), &[&args[..], &["--window", "4", "--out", out.to_str().unwrap()]].concat());
    assert_eq!(text.matches("median").count() + text.matches("unbounded").count(), 6, "{text}");
    let json: Value = serde_json::from_slice(&std::fs::read(out.join("bound.json")).unwrap()).unwrap();
    let planes = json["planes"].as_array().unwrap();
    assert_eq!(planes.len(), 6);
    let named: Vec<&str> = planes.iter().map(|p| p["terms"].as_str().unwrap()).collect();
    assert_eq!(named, [terms, terms].concat());
    assert_eq!((json["window_snapshots"].as_u64(), json["velocity_mps"][0].as_f64()), (Some(4), Some(5.0)));
    assert_eq!((json["east_m"].as_array().unwrap().len(), json["north_m"].as_array().unwrap().len()), (4, 4));
    for plane in planes {
        let cells = plane["rmse_m"].as_array().unwrap();
        assert_eq!(cells.len(), 16);
        // Open field, receivers around the Tx: every cell is bounded, by a positive number.
        assert!(cells.iter().all(|c| c.as_f64().is_some_and(|v| v > 0.0 && v.is_finite())), "{plane}");
    }
    assert_eq!(&std::fs::read(out.join("bound.png")).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
    // Bad input is named.
    for (bad, want) in [
        (["--terms", "angles"], "--terms"),
        (["--terms", "scene+angles"], "unknown motion model `angles`"),
        (["--altitudes", "500"], "outside the flight region"),
        (["--velocity", "1,2"], "--velocity: 3 components"),
        (["--window", "1"], "a window of 1 snapshot(s)"),
    ] {
        let out = skysense()
            .current_dir(dir.path())
            .args(["bound", "--scene", "open-field", "--grid", "4", "--out", "x", bad[0], bad[1]])
            .output()
            .unwrap();
        assert!(!out.status.success());
        assert!(String::from_utf8_lossy(&out.stderr).contains(want), "{}", String::from_utf8_lossy(&out.stderr));
    }
}

/// A label curve retrains at other label fractions; a physics condition anchored at the run's
/// own labels would give every fraction those labels, so the request is refused before the run
/// folder is touched.
#[test]
fn a_label_curve_over_a_condition_anchored_at_the_labels_is_refused_before_anything_runs() {
    let dir = tempdir();
    synth_twin(dir.path(), "corpus", 1, 8);
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/ilmenau-twin.toml");
    let run = format!(
        "target = [\"corpus\"]\ncondition = [\"csi\", \"physics\"]\n[physics]\nscene = {:?}\nruns = \"anchored\"\n",
        scene.display().to_string()
    );
    std::fs::write(dir.path().join("anchored.toml"), run).unwrap();
    let args = ["sim2real", "--config", "anchored.toml", "--out", "run", "--label-curve", "0.5"];
    let out = skysense().current_dir(dir.path()).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("label curve") && stderr.contains("anchored"), "{stderr}");
    assert!(!dir.path().join("run").exists(), "nothing was written");
}
