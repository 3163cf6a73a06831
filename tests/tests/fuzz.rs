//! Seeded property tests (fuzzing) of the scene parser, the run-config parser and the HDF5 reader.
//!
//! Each target edits a valid input with seeded random edits ([`mutate`]) and feeds it through the
//! entry points the CLI uses, for a fixed number of cases from a fixed seed, so CI runs the same
//! cases every time. A case passes when it ends in `Ok` or in an error value whose message names
//! the input; a panic (caught by proptest, which then shrinks the edits and reports the smallest
//! failing list), a case that outlives [`CASE_LIMIT`] ([`watchdog`]) or a crash of the process
//! fails the test. Accepted inputs must also satisfy the parser's promises (e.g. a run file that
//! parses has `taps >= 1`). The case counts are sized so that the targets together take well
//! under a minute in release on 2 cores; BENCHMARKS.md ("Fuzzing") has the figures and findings.

mod mutate;
mod watchdog;

use std::path::Path;
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use skysense_dsp::frontend::FrontEndConfig;
use skysense_pipeline::dataset::{read_trajectory, scan_scenarios, ChannelFile};
use skysense_pipeline::features::write_features;
use skysense_pipeline::run::RunConfig;
use skysense_sim::scene::mesh_file::read_mesh;
use skysense_sim::Scene;

use crate::util::{tempdir, write_fixtures};
use mutate::{apply_bytes, apply_text, byte_edits, text_edits};
use watchdog::watchdog;

/// Cases of the scene-TOML target (each a full scene validation, geometry included).
const SCENE_CASES: u32 = 8000;
/// Cases of the Mitsuba-XML target (each loads a Sionna-style scene).
const XML_CASES: u32 = 1000;
/// Cases of the PLY/OBJ mesh target.
const MESH_CASES: u32 = 4000;
/// Cases of the run-file target.
const RUN_CONFIG_CASES: u32 = 10000;
/// Cases of the HDF5 target (each writes a mutated file and reads the corpus three ways).
const HDF5_CASES: u32 = 2000;
/// The longest one case may take before the watchdog ends the process.
const CASE_LIMIT: Duration = Duration::from_secs(30);

/// A runner of `cases` cases from a fixed seed, without persisted failures. For longer runs
/// outside CI, `SKYSENSE_FUZZ_SCALE=k` runs k times the cases and `SKYSENSE_FUZZ_SEED=s` shifts
/// every target's seed by s.
fn runner(cases: u32, seed: u8) -> TestRunner {
    let env = |name: &str| std::env::var(name).ok().and_then(|v| v.parse::<u32>().ok());
    let cases = cases * env("SKYSENSE_FUZZ_SCALE").unwrap_or(1);
    let seed = seed.wrapping_add(env("SKYSENSE_FUZZ_SEED").unwrap_or(0) as u8);
    let config = Config { cases, failure_persistence: None, max_shrink_iters: 512, ..Config::default() };
    TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[seed; 32]))
}

/// Runs `test` on `cases` cases of `strategy` (`test` says whether the input was accepted), panicking with proptest's minimal failing input
/// if any case panics or fails; prints the executions and time for BENCHMARKS.md. With
/// `SKYSENSE_FUZZ_TRACE` set, each case's edits are printed before it runs (to find the case that
/// crashes the process).
fn fuzz<S: Strategy>(
    name: &str,
    cases: u32,
    seed: u8,
    strategy: S,
    test: impl Fn(S::Value) -> Result<bool, TestCaseError>,
) where
    S::Value: std::fmt::Debug,
{
    let start = Instant::now();
    let executions = std::cell::Cell::new(0u32);
    let accepted = std::cell::Cell::new(0u32);
    let trace = std::env::var_os("SKYSENSE_FUZZ_TRACE").is_some();
    let result = runner(cases, seed).run(&strategy, |input| {
        executions.set(executions.get() + 1);
        let _guard = watchdog(name, executions.get(), CASE_LIMIT);
        if trace {
            eprintln!("fuzz {name} case {}: {input:?}", executions.get());
        }
        accepted.set(accepted.get() + u32::from(test(input)?));
        Ok(())
    });
    if let Err(e) = result {
        panic!("fuzz target {name}: {e}");
    }
    let seconds = start.elapsed().as_secs_f64();
    eprintln!("fuzz {name}: {} executions ({} accepted) in {seconds:.2} s", executions.get(), accepted.get());
}

/// Checks that an error message is non-empty and names `what`; the input was rejected.
fn names(err: &str, what: &str) -> Result<bool, TestCaseError> {
    prop_assert!(!err.trim().is_empty() && err.contains(what), "error `{err}` does not name `{what}`");
    Ok(false)
}

fn scenes_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes")
}

#[test]
fn scene_toml_parser_survives_mutations() {
    let example = include_str!("../../scenes/example.toml");
    let canyon = include_str!("../../scenes/street-canyon.toml");
    // Parsed as if beside the shipped scenes, so that mesh paths resolve.
    let file = scenes_dir().join("fuzzed.toml");
    fuzz("scene-toml", SCENE_CASES, 1, (any::<bool>(), text_edits()), |(which, edits)| {
        let text = apply_text(if which { example } else { canyon }, &edits);
        match Scene::from_toml_str(&text, &file) {
            Ok(scene) => {
                prop_assert!(scene.radio.num_subcarriers >= 1 && scene.radio.subcarrier_spacing_hz > 0.0);
                prop_assert!(scene.target.rcs_m2 > 0.0 && scene.target.rcs_m2.is_finite());
                prop_assert!(scene.world.first_overlap().is_none());
                Ok(true)
            }
            Err(e) => names(&e.to_string(), "scenes/"),
        }
    });
}

#[test]
fn mitsuba_xml_reader_survives_mutations() {
    let source = scenes_dir().join("sionna-example");
    let xml = std::fs::read_to_string(source.join("scene.xml")).unwrap();
    let toml = std::fs::read_to_string(source.join("scene.toml")).unwrap();
    let dir = tempdir();
    std::fs::create_dir_all(dir.path().join("meshes")).unwrap();
    for mesh in std::fs::read_dir(source.join("meshes")).unwrap() {
        let mesh = mesh.unwrap().path();
        std::fs::copy(&mesh, dir.path().join("meshes").join(mesh.file_name().unwrap())).unwrap();
    }
    let scene_toml = dir.path().join("scene.toml");
    std::fs::write(&scene_toml, toml).unwrap();
    fuzz("mitsuba-xml", XML_CASES, 2, text_edits(), |edits| {
        std::fs::write(dir.path().join("scene.xml"), apply_text(&xml, &edits)).unwrap();
        match Scene::from_file(&scene_toml) {
            Ok(_) => Ok(true),
            Err(e) => names(&e.to_string(), &dir.path().display().to_string()),
        }
    });
}

/// `scenes/meshes/depot.ply` rewritten as binary little-endian PLY.
fn binary_depot() -> Vec<u8> {
    let text = std::fs::read_to_string(scenes_dir().join("meshes/depot.ply")).unwrap();
    let (header, body) = text.split_once("end_header\n").unwrap();
    let mut out = header.replace("format ascii 1.0", "format binary_little_endian 1.0").into_bytes();
    out.extend_from_slice(b"end_header\n");
    for line in body.lines().filter(|l| !l.trim().is_empty()) {
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.len() == 3 {
            fields.iter().for_each(|f| out.extend_from_slice(&f.parse::<f32>().unwrap().to_le_bytes()));
        } else {
            out.push(fields[0].parse::<u8>().unwrap());
            fields[1..].iter().for_each(|f| out.extend_from_slice(&f.parse::<i32>().unwrap().to_le_bytes()));
        }
    }
    out
}

#[test]
fn mesh_readers_survive_mutations() {
    let inputs: Vec<(&str, Vec<u8>)> = vec![
        ("ply", std::fs::read(scenes_dir().join("meshes/depot.ply")).unwrap()),
        ("ply", binary_depot()),
        ("obj", std::fs::read(scenes_dir().join("meshes/tower.obj")).unwrap()),
    ];
    assert!(read_mesh_bytes(&inputs[1].1, "ply", &tempdir()).is_ok(), "the binary depot reads");
    let dir = tempdir();
    fuzz("mesh", MESH_CASES, 3, (0..inputs.len(), byte_edits(256)), |(which, edits)| {
        let (ext, bytes) = &inputs[which];
        match read_mesh_bytes(&apply_bytes(bytes, &edits), ext, &dir) {
            Ok(()) => Ok(true),
            Err(e) => names(&e, "fuzzed."),
        }
    });
}

fn read_mesh_bytes(bytes: &[u8], ext: &str, dir: &tempfile::TempDir) -> Result<(), String> {
    let path = dir.path().join(format!("fuzzed.{ext}"));
    std::fs::write(&path, bytes).unwrap();
    let mesh = read_mesh(&path).map_err(|e| e.to_string())?;
    assert!(mesh.triangles.iter().flatten().all(|&i| (i as usize) < mesh.vertices.len()), "indices in range");
    Ok(())
}

#[test]
fn run_config_parser_survives_mutations() {
    let demo = include_str!("../../configs/demo.toml");
    let benchmark = include_str!("../../configs/benchmark.toml");
    let dir = tempdir();
    for corpus in ["corpora/sim", "corpora/target"] {
        std::fs::create_dir_all(dir.path().join(corpus)).unwrap();
    }
    let path = dir.path().join("run.toml");
    fuzz("run-config", RUN_CONFIG_CASES, 4, (any::<bool>(), text_edits()), |(which, edits)| {
        let text = apply_text(if which { demo } else { benchmark }, &edits);
        match RunConfig::from_toml(&text, &path) {
            Ok(c) => {
                prop_assert!(!c.target.is_empty() && c.label_fraction > 0.0 && c.label_fraction <= 1.0);
                prop_assert!(c.frontend.taps >= 1 && c.train.batch_size >= 1 && c.torch_threads >= 1);
                prop_assert!(!c.eval.steps.is_empty() && !c.eval.steps.contains(&0) && !c.methods.is_empty());
                Ok(true)
            }
            Err(e) => names(&e.to_string(), "run.toml"),
        }
    });
}

/// Reads everything of one corpus through the public readers and the features entry point
/// `skysense features` uses; every reader error must name the file it read. Returns whether the
/// features were written.
fn read_corpus(dir: &Path, out: &Path) -> Result<bool, TestCaseError> {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name.ends_with("_channel.h5") {
            let read = ChannelFile::open(&path).and_then(|f| {
                let n = f.shape().snapshots;
                for start in (0..n).step_by(7) {
                    f.read_cfr(start..(start + 7).min(n))?;
                }
                f.delays()?;
                f.dopplers()?;
                f.tx_position()?;
                f.rx_position()?;
                f.snapshot_interval_s();
                Ok(())
            });
            if let Err(e) = read {
                names(&e.to_string(), &name)?;
            }
        } else if name.ends_with("_target.h5") {
            if let Err(e) = read_trajectory(&path) {
                names(&e.to_string(), &name)?;
            }
        }
    }
    if let Ok(scenarios) = scan_scenarios(dir) {
        for scenario in scenarios {
            let _ = scenario.open_channels();
        }
    }
    let config = FrontEndConfig { taps: 8, ..Default::default() };
    match write_features(dir, out, &config, None, true) {
        Ok(_) => Ok(true),
        Err(e) => {
            prop_assert!(!e.to_string().trim().is_empty());
            Ok(false)
        }
    }
}

#[test]
fn hdf5_reader_survives_mutations() {
    // Two stored forms of the same scenario: complex compounds r/i with float triplets, and
    // real/imag compounds with three-float position compounds.
    let mut originals = Vec::new();
    for form in ["canonical", "realimag"] {
        let dir = tempdir();
        write_fixtures(dir.path(), form, 20, 16, &["VGH0"]);
        for kind in ["channel", "target"] {
            let name = format!("1to2_H15_V11_VGH0_{kind}.h5");
            originals.push((form, name.clone(), std::fs::read(dir.path().join(&name)).unwrap()));
        }
    }
    let work = tempdir();
    let out = work.path().join("out/features.h5");
    fuzz("hdf5", HDF5_CASES, 5, (0..originals.len(), byte_edits(4096)), |(which, edits)| {
        let (form, name, _) = &originals[which];
        let corpus = work.path().join("corpus");
        let _ = std::fs::remove_dir_all(&corpus);
        std::fs::create_dir_all(&corpus).unwrap();
        for (f, n, b) in &originals {
            if f == form {
                std::fs::write(corpus.join(n), if n == name { apply_bytes(b, &edits) } else { b.clone() }).unwrap();
            }
        }
        read_corpus(&corpus, &out)
    });
}
