//! `skysense stress`: sweeps one knob of a scene ([`knob`]), holding the rest, and for each
//! setting scores SkySense (one column per fusion), the other methods of the run and the
//! classical localizer beside the delay-only CRB ([`bound`]), with an ambiguity score per test
//! position and receiver ([`ambiguity`]).
//!
//! Each setting gets a folder `<out>/<i>-<knob>-<value>/` with the edited scenes
//! (`scene-train.toml`, `scene-test.toml`), two synthesized corpora (`corpora/train`: every
//! snapshot labelled, the run's source; `corpora/test`: the run's target, other flights unless
//! `corpus.test_seed` equals `corpus.seed`),
//! the run's features and checkpoints, `ambiguity.json` and `ambiguity.png`. Settings whose scenes
//! equal the previous setting's (the `receivers` knob) reuse its corpora and models. Stage I runs
//! on both corpora's unlabelled frames, stage II on the training corpus and then on the test
//! corpus' `label_fraction` labels; every test-corpus snapshot without a label is scored.
//! `<out>` receives `table.md`, `table.json` and `errors.png` ([`report`]); an existing non-empty
//! `<out>` is refused.

mod ambiguity;
mod bound;
mod config;
mod knob;
mod report;
mod score;

use skysense_dsp::Named;
use std::path::{Path, PathBuf};

use skysense_sim::{Scene, Simulator};

pub use bound::BoundSummary;
pub use config::{StressConfig, StressConfigError};
pub use knob::Knob;
pub use report::Row;
pub use score::MethodError;

use skysense_learn::atomic::{write_bytes, AtomicError};

use crate::eval::PlotOptions;
use crate::run::{Corpus, Estimates, Run, RunError};
use crate::synth::{synthesize, SynthError, SynthSettings};
use knob::{SceneEdit, Setting};

/// Why a sweep failed.
#[derive(Debug, thiserror::Error)]
pub enum StressError {
    /// The stress file is bad.
    #[error(transparent)]
    Config(#[from] config::StressConfigError),
    /// A knob value is bad.
    #[error("knob {knob} = {value:?}: {problem}")]
    Value {
        /// The knob.
        knob: &'static str,
        /// The value.
        value: String,
        /// What is wrong.
        problem: String,
    },
    /// The scene cannot be read or edited.
    #[error("{path}: {problem}")]
    Scene {
        /// The scene file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
    /// The output folder holds files already.
    #[error("{0}: exists and is not empty; stress never overwrites a sweep (choose another output folder)")]
    OutExists(PathBuf),
    /// Synthesis failed.
    #[error(transparent)]
    Synth(Box<SynthError>),
    /// A run stage failed.
    #[error(transparent)]
    Run(Box<RunError>),
    /// The bound could not be computed.
    #[error("bound: {0}")]
    Bound(#[from] skysense_sim::BoundError),
    /// A folder could not be read or created.
    #[error("{path}: {source}")]
    Io {
        /// The folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A file could not be written into place.
    #[error(transparent)]
    Atomic(#[from] AtomicError),
    /// A figure could not be drawn.
    #[error("{path}: {source}")]
    Plot {
        /// The figure's file.
        path: PathBuf,
        /// What went wrong.
        source: crate::eval::PlotError,
    },
}

impl From<SynthError> for StressError {
    fn from(e: SynthError) -> Self {
        StressError::Synth(Box::new(e))
    }
}

impl From<RunError> for StressError {
    fn from(e: RunError) -> Self {
        StressError::Run(Box::new(e))
    }
}

/// A sweep.
#[derive(Debug, Clone)]
pub struct StressSettings {
    /// The scene file swept.
    pub scene: PathBuf,
    /// The knob.
    pub knob: Knob,
    /// Its values, as given.
    pub values: Vec<String>,
    /// The stress file.
    pub config: StressConfig,
    /// Output folder (new or empty).
    pub out: PathBuf,
}

/// One prepared setting: its trained run, the test corpus' snapshots that are scored (every
/// unlabelled one), the receiver positions as surveyed (the training scene's), and the test
/// scene's simulator.
struct Prepared {
    key: (SceneEdit, SceneEdit),
    dir: PathBuf,
    run: Run,
    scored: Vec<usize>,
    surveyed: Vec<[f64; 3]>,
    test_sim: Simulator,
    ambiguity: Vec<(String, f64)>,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> StressError + '_ {
    move |source| StressError::Io { path: path.into(), source }
}

/// Runs the sweep and writes its report; returns the rows and the Markdown table.
pub fn run_stress(s: &StressSettings) -> Result<(Vec<Row>, String), StressError> {
    if s.out.exists() && std::fs::read_dir(&s.out).map_err(io(&s.out))?.next().is_some() {
        return Err(StressError::OutExists(s.out.clone()));
    }
    std::fs::create_dir_all(&s.out).map_err(io(&s.out))?;
    let scene_text = std::fs::read_to_string(&s.scene)
        .map_err(|e| StressError::Scene { path: s.scene.clone(), problem: e.to_string() })?;
    let names = knob::receiver_names(&scene_text, &s.scene)?;
    let outlier = match &s.config.outlier.receiver {
        None => 0,
        Some(name) => names.iter().position(|n| n == name).ok_or_else(|| StressError::Value {
            knob: "outlier",
            value: name.clone(),
            problem: format!("[outlier] receiver is not in the scene (has {names:?})"),
        })?,
    };
    let d = s.config.outlier.direction;
    let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let settings = knob::settings(s.knob, &s.values, &names, (outlier, [d[0] / norm, d[1] / norm, d[2] / norm]))?;
    let mut prepared: Option<Prepared> = None;
    let mut rows = Vec::new();
    for (i, setting) in settings.iter().enumerate() {
        eprintln!("[stress] setting {}/{}: {} = {}", i + 1, settings.len(), s.knob.name(), setting.label);
        let key = (setting.train_edit.clone(), setting.test_edit.clone());
        if prepared.as_ref().is_none_or(|p| p.key != key) {
            prepared = Some(prepare(s, &scene_text, i, setting, key)?);
        }
        let p = prepared.as_mut().expect("prepared above");
        rows.push(score(s, setting, &names, p)?);
        let r = rows.last().expect("pushed");
        let bound = r.bound.rmse_m.map(|b| format!("{b:.3} m")).unwrap_or_else(|| "unbounded".into());
        let methods: Vec<String> = r.methods.iter().map(|m| format!("{} {:.2} m", m.method, m.rmse_m)).collect();
        eprintln!("[stress] {} = {}: bound {bound}; RMSE {}", s.knob.name(), setting.label, methods.join(", "));
    }
    let table = report::write_report(&s.out, s.knob, &s.scene, &rows)?;
    Ok((rows, table))
}

/// A folder name for a setting: its index, the knob and the value with only `[A-Za-z0-9.+-]`.
fn setting_dir(out: &Path, i: usize, knob: Knob, label: &str) -> PathBuf {
    let clean: String =
        label.chars().map(|c| if c.is_ascii_alphanumeric() || "+-.".contains(c) { c } else { '_' }).collect();
    out.join(format!("{i:02}-{}-{clean}", knob.name()))
}

/// Synthesizes, trains and maps the ambiguity of one setting.
fn prepare(
    s: &StressSettings,
    scene_text: &str,
    i: usize,
    setting: &Setting,
    key: (SceneEdit, SceneEdit),
) -> Result<Prepared, StressError> {
    let dir = setting_dir(&s.out, i, s.knob, &setting.label);
    let c = &s.config.corpus;
    let mut corpora = Vec::new();
    for (name, edit, flights, seed) in [
        ("train", &key.0, c.train_flights, c.seed),
        ("test", &key.1, c.test_flights, c.test_seed.unwrap_or(c.seed + 1)),
    ] {
        let scene = dir.join(format!("scene-{name}.toml"));
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        write_bytes(&scene, knob::edit_scene(scene_text, &s.scene, edit)?.as_bytes())?;
        let corpus = std::path::absolute(dir.join("corpora").join(name)).map_err(io(&dir))?;
        eprintln!("[stress] synthesizing {flights} {name} flights into {}", corpus.display());
        let settings = SynthSettings {
            flights,
            seed,
            realism: s.config.realism.clone(),
            decimate: c.decimate,
            max_snapshots: c.max_snapshots,
            ..SynthSettings::new(&scene, &corpus)
        };
        synthesize(&settings, &indicatif::ProgressBar::hidden())?;
        corpora.push((scene, corpus));
    }
    let config = s.config.run_config(&corpora[0].1, &corpora[1].1)?;
    let mut run = Run::open(config, &dir, true)?;
    run.pretrain()?;
    run.train()?;
    // Score every unlabelled test-corpus snapshot; the classical localizer knows the surveyed
    // receiver positions (the training scene's), not the test scene's true ones.
    let data = run.data();
    let labelled: std::collections::HashSet<usize> = data.labels.iter().copied().collect();
    let scored: Vec<usize> = (0..data.target.snapshots()).filter(|i| !labelled.contains(i)).collect();
    let surveyed = data.sources[0].rx_positions.clone();
    let test_scene = Scene::from_file(&corpora[1].0)
        .map_err(|e| StressError::Scene { path: corpora[1].0.clone(), problem: e.to_string() })?;
    let ambiguity = write_ambiguity(s, &dir, &run, &scored, &surveyed)?;
    Ok(Prepared { key, dir, run, scored, surveyed, test_sim: Simulator::new(&test_scene), ambiguity })
}

/// The ambiguity scores of every receiver over the `scored` snapshots: `ambiguity.json` (per
/// position and receiver) and `ambiguity.png` (with the receivers at `surveyed`); returns each
/// receiver's mean score (m).
fn write_ambiguity(
    s: &StressSettings,
    dir: &Path,
    run: &Run,
    scored: &[usize],
    surveyed: &[[f64; 3]],
) -> Result<Vec<(String, f64)>, StressError> {
    let target = &run.data().target;
    let per_receiver = run.ambiguity(scored, s.config.ambiguity.neighbours);
    let positions: Vec<[f64; 3]> = scored.iter().map(|&i| target.positions_m[i]).collect();
    let json = serde_json::json!({
        "definition": "mean distance (m) from the true position to the positions of the k training frames nearest in amplitude-feature space, per receiver",
        "neighbours": s.config.ambiguity.neighbours,
        "positions": positions,
        "receivers": target.receivers,
        "scores_m": per_receiver,
    });
    write_bytes(&dir.join("ambiguity.json"), json.to_string().as_bytes())?;
    let panels: Vec<(&str, &[f64])> =
        target.receivers.iter().map(String::as_str).zip(per_receiver.iter().map(Vec::as_slice)).collect();
    let options = PlotOptions { width_px: 520 * panels.len().max(1) as u32, height_px: 520, overwrite: true };
    let path = dir.join("ambiguity.png");
    ambiguity::map_png(&path, &positions, &panels, surveyed, target.tx_position, &options)
        .map_err(|source| StressError::Plot { path, source })?;
    Ok(target
        .receivers
        .iter()
        .cloned()
        .zip(per_receiver.iter().map(|v| v.iter().sum::<f64>() / v.len().max(1) as f64))
        .collect())
}

/// For each of the `test` snapshots (in order), whether the dropped-out receiver misses it: the
/// earliest `share` of every flight's test snapshots (rounded down); none without a share.
fn dropped_snapshots(target: &Corpus, test: &[usize], share: Option<f64>) -> Vec<bool> {
    let mut missing = vec![false; test.len()];
    let Some(share) = share else { return missing };
    let (flights_of, frame_of) = (&target.frames.flights, &target.frames.frame);
    let mut flights: Vec<i32> = test.iter().map(|&i| flights_of[i]).collect();
    flights.sort_unstable();
    flights.dedup();
    for flight in flights {
        let mut own: Vec<usize> = (0..test.len()).filter(|&j| flights_of[test[j]] == flight).collect();
        own.sort_by_key(|&j| frame_of[test[j]]);
        let count = (share * own.len() as f64).floor() as usize;
        for &j in &own[..count] {
            missing[j] = true;
        }
    }
    missing
}

/// Scores one setting on its prepared data.
fn score(s: &StressSettings, setting: &Setting, names: &[String], p: &mut Prepared) -> Result<Row, StressError> {
    let receivers = &p.run.data().target.receivers;
    let taking_part = setting
        .receivers
        .iter()
        .map(|&m| {
            receivers.iter().position(|r| *r == names[m]).ok_or_else(|| StressError::Value {
                knob: s.knob.name(),
                value: setting.label.clone(),
                problem: format!("receiver {} is not among the run's receivers {receivers:?}", names[m]),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let test = &p.scored;
    let target = &p.run.data().target;
    let truth: Vec<[f64; 3]> = test.iter().map(|&i| target.positions_m[i]).collect();
    let missing = dropped_snapshots(target, test, setting.dropout.map(|(_, f)| f));
    // The snapshots the dropped receiver misses are predicted from the others alone.
    let dropped = setting.dropout.and_then(|(m, _)| receivers.iter().position(|r| *r == names[m]));
    let others: Vec<usize> = taking_part.iter().copied().filter(|&r| Some(r) != dropped).collect();
    let mut predicted: Estimates = Vec::new();
    for (without, receivers) in [(false, &taking_part), (true, &others)] {
        let slots: Vec<usize> = (0..test.len()).filter(|&j| missing[j] == without).collect();
        if slots.is_empty() {
            continue;
        }
        let subset: Vec<usize> = slots.iter().map(|&j| test[j]).collect();
        let part = p.run.estimates(&s.config.fusions, &subset, receivers, &p.surveyed)?;
        if predicted.is_empty() {
            predicted = part.iter().map(|(name, _)| (name.clone(), vec![[0.0; 3]; test.len()])).collect();
        }
        for ((_, all), (_, estimates)) in predicted.iter_mut().zip(part) {
            for (&j, estimate) in slots.iter().zip(estimates) {
                all[j] = estimate;
            }
        }
    }
    let methods = predicted
        .iter()
        .map(|(name, estimate)| MethodError::new(name.clone(), estimate, &truth))
        .collect::<Result<Vec<_>, _>>()?;
    let bound = bound::bound_over(
        &p.test_sim,
        &setting.receivers,
        &truth,
        setting.dropout.map(|(m, _)| (m, missing.as_slice())),
    )?;
    eprintln!("[stress] setting folder {}", p.dir.display());
    Ok(Row {
        value: setting.label.clone(),
        x: setting.x,
        test_snapshots: test.len(),
        bound,
        methods,
        ambiguity_m: p.ambiguity.clone(),
    })
}
