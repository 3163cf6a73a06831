//! The corpus of hand-made bad inputs under tests/bad-inputs, each with the exact error it must
//! give: `expected.toml` lists every input with the substrings its error must hold (file, field
//! or dataset, and what was wrong); HDF5 inputs are written at test time by `make_hdf5.py`.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use skysense_dsp::frontend::FrontEndConfig;
use skysense_pipeline::dataset::{read_trajectory, ChannelFile, DatasetError};
use skysense_pipeline::features::write_features;
use skysense_pipeline::run::RunConfig;
use skysense_sim::Scene;

use crate::util::{run_python, tempdir};

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("bad-inputs")
}

fn text(case: &toml::Table, key: &str) -> Option<String> {
    case.get(key).map(|v| v.as_str().unwrap_or_else(|| panic!("`{key}` of {case:?} is not a string")).to_string())
}

/// Every dataset of a channel file, read the way the front end and runs read them.
fn read_channel(path: &Path) -> Result<(), DatasetError> {
    let file = ChannelFile::open(path)?;
    file.read_cfr(0..file.shape().snapshots)?;
    file.delays()?;
    file.dopplers()?;
    file.tx_position()?;
    file.rx_position()?;
    Ok(())
}

/// The error of an HDF5 case: its corpus written by make_hdf5.py, then read through `read`.
fn hdf5_error(name: &str, case: &toml::Table) -> String {
    let dir = tempdir();
    let script = std::fs::read_to_string(corpus_dir().join("make_hdf5.py")).unwrap();
    run_python(&script, &[dir.path().to_str().unwrap(), name]);
    let file = || dir.path().join(text(case, "file").unwrap_or_else(|| panic!("{name}: `file` is needed")));
    let read = text(case, "read").unwrap_or_else(|| panic!("{name}: `read` is needed"));
    let err = match read.as_str() {
        "channel" => read_channel(&file()).err().map(|e| e.to_string()),
        "target" => read_trajectory(&file()).err().map(|e| e.to_string()),
        "features" => {
            let out = dir.path().join("out/features.h5");
            let err =
                write_features(dir.path(), &out, &FrontEndConfig { taps: 8, ..Default::default() }, None, false).err();
            assert!(
                !dir.path().join("out").exists() || std::fs::read_dir(dir.path().join("out")).unwrap().next().is_none(),
                "{name}: a failed features run left files"
            );
            err.map(|e| e.to_string())
        }
        other => panic!("{name}: unknown reader `{other}`"),
    };
    err.unwrap_or_else(|| panic!("{name}: `{read}` accepted the bad input"))
}

fn run_error(input: &str) -> String {
    // The run file is read beside an existing corpus folder, so that only its own flaw shows.
    let dir = tempdir();
    std::fs::create_dir(dir.path().join("corpus")).unwrap();
    let path = dir.path().join(Path::new(input).file_name().unwrap());
    std::fs::copy(corpus_dir().join(input), &path).unwrap();
    match RunConfig::from_file(&path) {
        Ok(_) => panic!("{input}: the run file was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn every_bad_input_gives_its_error() {
    let table: toml::Table = std::fs::read_to_string(corpus_dir().join("expected.toml")).unwrap().parse().unwrap();
    let cases = table["case"].as_array().expect("[[case]] entries");
    let (mut files, mut hdf5) = (BTreeSet::new(), BTreeSet::new());
    let mut failures = Vec::new();
    for case in cases {
        let case = case.as_table().expect("a case is a table");
        let (label, err) = if let Some(scene) = text(case, "scene") {
            files.insert(scene.clone());
            match Scene::from_file(corpus_dir().join(&scene)) {
                Ok(_) => (scene.clone(), format!("{scene}: the scene was accepted")),
                Err(e) => (scene, e.to_string()),
            }
        } else if let Some(run) = text(case, "run") {
            files.insert(run.clone());
            let err = run_error(&run);
            (run, err)
        } else if let Some(name) = text(case, "hdf5") {
            hdf5.insert(name.clone());
            let err = hdf5_error(&name, case);
            (name, err)
        } else {
            panic!("a case needs `scene`, `run` or `hdf5`: {case:?}");
        };
        let expected = case["error"].as_array().expect("`error` is a list");
        for part in expected.iter().map(|p| p.as_str().expect("error parts are strings")) {
            if !err.contains(part) {
                failures.push(format!("{label}: error `{err}` lacks `{part}`"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));

    // Nothing in the corpus goes untested.
    for folder in ["scenes", "run"] {
        for entry in std::fs::read_dir(corpus_dir().join(folder)).unwrap() {
            let name = format!("{folder}/{}", entry.unwrap().file_name().to_string_lossy());
            assert!(files.contains(&name), "{name} is not listed in expected.toml");
        }
    }
    let script = std::fs::read_to_string(corpus_dir().join("make_hdf5.py")).unwrap();
    for name in run_python(&script, &["--list"]).lines() {
        assert!(hdf5.contains(name), "make_hdf5.py case {name} is not listed in expected.toml");
    }
}
