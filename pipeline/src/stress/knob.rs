//! The knobs of `skysense stress` and what one value of each does: an edit of the scene that the
//! training and the test corpora are synthesized from, and the receivers that take part at test
//! time.
//!
//! - `snr`: `noise.snr_db` (dB; the scene's noise model must be `snr`), both corpora.
//! - `bandwidth`: `radio.num_subcarriers` (the used subcarriers, same spacing), both corpora.
//! - `geometry`: t >= 0 spreads the receivers: each receiver's horizontal position becomes
//!   `q + t (p - q)`, with p its position in the scene and q its projection on the horizontal
//!   line through the receivers' centroid along their principal direction (least-squares line);
//!   t = 0 is a collinear layout (as the real testbed's nearly collinear 54 m line), t = 1 the
//!   scene's, t > 1 spreads it further. Heights are kept. Both corpora.
//! - `outlier`: the outlier receiver (stress file `[outlier]`) stands d metres away from its
//!   surveyed position along `outlier.direction` in the test corpus only: every method was
//!   trained on the surveyed layout, and the classical localizer uses the surveyed position.
//! - `receivers`: the subset of receivers that take part at test time (`RX0+RX2`; `all` expands
//!   to every non-empty subset); one training serves every subset.
//! - `symmetry`: the test flights' distance d (m) from the symmetry plane y = 0 (as in
//!   `mirror-ambiguity`): the test corpus' flight region is narrowed to y in [d - 1, d + 1];
//!   the training corpus covers the scene's region.
//! - `dropout`: the outlier receiver (stress file `[outlier]`) is missing from the earliest share
//!   f in [0, 1] of every test flight's test snapshots (a stretch of each test segment seen by
//!   the other receivers only); the methods fuse what is left.
//! - `multipath`: the number n of the scene's `[[buildings]]` kept (the first n, in file order),
//!   so that reflecting facades are added one building at a time; both corpora.

use std::path::Path;

use skysense_dsp::{Named, UnknownName};

use super::StressError;

/// A swept quantity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Knob {
    /// Echo SNR via the scene's `noise.snr_db` (dB).
    Snr,
    /// Used subcarriers K.
    Bandwidth,
    /// Receiver spread t (0 collinear, 1 the scene's layout).
    Geometry,
    /// Position error of one receiver (m), test corpus only.
    Outlier,
    /// Receivers taking part at test time.
    Receivers,
    /// Distance of the test flights from the symmetry plane y = 0 (m), test corpus only.
    Symmetry,
    /// Buildings kept (the first n of the scene file), both corpora.
    Multipath,
    /// Share of each test flight's test snapshots the outlier receiver misses.
    Dropout,
}

impl Named for Knob {
    const WHAT: &'static str = "knob";
    const ALL: &'static [Self] = &[
        Knob::Snr,
        Knob::Bandwidth,
        Knob::Geometry,
        Knob::Outlier,
        Knob::Receivers,
        Knob::Symmetry,
        Knob::Multipath,
        Knob::Dropout,
    ];

    /// The name on the command line and in reports.
    fn name(self) -> &'static str {
        match self {
            Knob::Snr => "snr",
            Knob::Bandwidth => "bandwidth",
            Knob::Geometry => "geometry",
            Knob::Outlier => "outlier",
            Knob::Receivers => "receivers",
            Knob::Symmetry => "symmetry",
            Knob::Multipath => "multipath",
            Knob::Dropout => "dropout",
        }
    }
}

impl std::str::FromStr for Knob {
    type Err = UnknownName;

    fn from_str(s: &str) -> Result<Self, UnknownName> {
        Self::parse(s)
    }
}

impl Knob {
    /// The axis label of the knob's curve.
    pub fn axis(self) -> &'static str {
        match self {
            Knob::Snr => "SNR (dB)",
            Knob::Bandwidth => "used subcarriers",
            Knob::Geometry => "receiver spread t (0: collinear, 1: scene)",
            Knob::Outlier => "position error of the outlier receiver (m)",
            Knob::Receivers => "receiver subset (see the table)",
            Knob::Symmetry => "test flights' distance from the plane y = 0 (m)",
            Knob::Multipath => "buildings kept",
            Knob::Dropout => "share of test snapshots without the outlier receiver",
        }
    }
}

/// One setting of a knob.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// The value as shown in reports.
    pub label: String,
    /// The value on the curve's x axis.
    pub x: f64,
    /// Scene edits of the training and of the test corpus.
    pub train_edit: SceneEdit,
    /// See `train_edit`.
    pub test_edit: SceneEdit,
    /// Receivers (scene indices) that take part at test time.
    pub receivers: Vec<usize>,
    /// A receiver (scene index) missing from the earliest share of each test flight's test
    /// snapshots, and that share.
    pub dropout: Option<(usize, f64)>,
}

/// An edit of the scene file.
#[derive(Debug, Clone, PartialEq)]
pub enum SceneEdit {
    /// The scene as it is.
    None,
    /// `noise.snr_db`.
    Snr(f64),
    /// `radio.num_subcarriers`.
    Subcarriers(i64),
    /// Receiver spread t.
    Spread(f64),
    /// The flight region's y range narrowed to [y - 1, y + 1] (m).
    FlightBand(f64),
    /// Only the first n buildings kept.
    Buildings(usize),
    /// Receiver `index` displaced by `offset` (m).
    Displace {
        /// Scene index of the receiver.
        index: usize,
        /// Displacement (m).
        offset: [f64; 3],
    },
}

fn bad(knob: Knob, value: &str, problem: &str) -> StressError {
    StressError::Value { knob: knob.name(), value: value.into(), problem: problem.into() }
}

fn number(knob: Knob, value: &str) -> Result<f64, StressError> {
    let v: f64 = value.trim().parse().map_err(|_| bad(knob, value, "is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(bad(knob, value, "is not finite"))
    }
}

/// The settings of `knob` for the values given on the command line; `names` are the scene's
/// receivers, `outlier` the displaced receiver's index and unit direction.
pub fn settings(
    knob: Knob,
    values: &[String],
    names: &[String],
    outlier: (usize, [f64; 3]),
) -> Result<Vec<Setting>, StressError> {
    let all: Vec<usize> = (0..names.len()).collect();
    let plain = |label: &str, x: f64, edit: SceneEdit| Setting {
        label: label.into(),
        x,
        train_edit: edit.clone(),
        test_edit: edit,
        receivers: all.clone(),
        dropout: None,
    };
    let mut out = Vec::new();
    for value in values {
        let v = value.trim();
        match knob {
            Knob::Snr => out.push(plain(v, number(knob, v)?, SceneEdit::Snr(number(knob, v)?))),
            Knob::Bandwidth => {
                let k: i64 = v.parse().map_err(|_| bad(knob, v, "is not a whole number of subcarriers"))?;
                if k < 2 {
                    return Err(bad(knob, v, "needs at least 2 subcarriers"));
                }
                out.push(plain(v, k as f64, SceneEdit::Subcarriers(k)));
            }
            Knob::Geometry => {
                let t = number(knob, v)?;
                if t < 0.0 {
                    return Err(bad(knob, v, "the spread t must be >= 0"));
                }
                out.push(plain(v, t, SceneEdit::Spread(t)));
            }
            Knob::Outlier => {
                let d = number(knob, v)?;
                let (index, u) = outlier;
                let offset = [d * u[0], d * u[1], d * u[2]];
                out.push(Setting {
                    label: v.into(),
                    x: d,
                    train_edit: SceneEdit::None,
                    test_edit: SceneEdit::Displace { index, offset },
                    receivers: all.clone(),
                    dropout: None,
                });
            }
            Knob::Symmetry => {
                let d = number(knob, v)?;
                let s = Setting {
                    label: v.into(),
                    x: d,
                    train_edit: SceneEdit::None,
                    test_edit: SceneEdit::FlightBand(d),
                    receivers: all.clone(),
                    dropout: None,
                };
                out.push(s);
            }
            Knob::Dropout => {
                let f = number(knob, v)?;
                if !(0.0..=1.0).contains(&f) {
                    return Err(bad(knob, v, "the share must lie in [0, 1]"));
                }
                let (index, _) = outlier;
                let s = Setting {
                    label: v.into(),
                    x: f,
                    train_edit: SceneEdit::None,
                    test_edit: SceneEdit::None,
                    receivers: all.clone(),
                    dropout: Some((index, f)),
                };
                out.push(s);
            }
            Knob::Multipath => {
                let n: usize = v.parse().map_err(|_| bad(knob, v, "is not a whole number of buildings"))?;
                out.push(plain(v, n as f64, SceneEdit::Buildings(n)));
            }
            Knob::Receivers => {
                let subsets: Vec<Vec<usize>> = if v == "all" {
                    (1..1usize << names.len())
                        .map(|mask| all.iter().copied().filter(|m| mask >> m & 1 == 1).collect())
                        .collect()
                } else {
                    let subset = v
                        .split('+')
                        .map(|n| {
                            names.iter().position(|r| r == n.trim()).ok_or_else(|| {
                                bad(knob, v, &format!("names a receiver not in the scene (has {names:?})"))
                            })
                        })
                        .collect::<Result<Vec<_>, _>>()?;
                    vec![subset]
                };
                for subset in subsets {
                    let label = subset.iter().map(|&m| names[m].as_str()).collect::<Vec<_>>().join("+");
                    out.push(Setting {
                        label,
                        x: (out.len() + 1) as f64,
                        train_edit: SceneEdit::None,
                        test_edit: SceneEdit::None,
                        receivers: subset,
                        dropout: None,
                    });
                }
            }
        }
    }
    if out.is_empty() {
        return Err(bad(knob, "", "no values given"));
    }
    Ok(out)
}

/// The scene file's text after `edit`, with relative file references (`scene`, mesh `file`)
/// made absolute against `scene_path`'s folder so that the edited copy can live elsewhere.
pub fn edit_scene(text: &str, scene_path: &Path, edit: &SceneEdit) -> Result<String, StressError> {
    let fail = |problem: String| StressError::Scene { path: scene_path.into(), problem };
    let mut doc: toml::Table = toml::from_str(text).map_err(|e| fail(e.to_string()))?;
    let base = std::path::absolute(scene_path).map_err(|e| fail(e.to_string()))?;
    let base = base.parent().unwrap_or(Path::new("/"));
    let absolute = |v: &mut toml::Value| {
        if let Some(s) = v.as_str() {
            *v = toml::Value::String(base.join(s).display().to_string());
        }
    };
    if let Some(v) = doc.get_mut("scene") {
        absolute(v);
    }
    if let Some(buildings) = doc.get_mut("buildings").and_then(|b| b.as_array_mut()) {
        for b in buildings.iter_mut().filter_map(|b| b.as_table_mut()) {
            if let Some(v) = b.get_mut("file") {
                absolute(v);
            }
        }
    }
    match edit {
        SceneEdit::None => {}
        SceneEdit::Snr(db) => {
            let noise = doc
                .get_mut("noise")
                .and_then(|n| n.as_table_mut())
                .ok_or_else(|| fail("has no [noise] table".into()))?;
            if noise.get("model").and_then(|m| m.as_str()) != Some("snr") {
                return Err(fail("the snr knob needs `noise.model = \"snr\"`".into()));
            }
            noise.insert("snr_db".into(), toml::Value::Float(*db));
        }
        SceneEdit::Subcarriers(k) => {
            let radio = doc
                .get_mut("radio")
                .and_then(|r| r.as_table_mut())
                .ok_or_else(|| fail("has no [radio] table".into()))?;
            radio.insert("num_subcarriers".into(), toml::Value::Integer(*k));
        }
        SceneEdit::Spread(t) => {
            let mut positions = receiver_positions(&doc).map_err(fail)?;
            spread(&mut positions, *t);
            set_receiver_positions(&mut doc, &positions);
        }
        SceneEdit::FlightBand(y) => {
            let flight = doc
                .get_mut("flight")
                .and_then(|f| f.as_table_mut())
                .ok_or_else(|| fail("has no [flight] table".into()))?;
            for (key, bound) in [("min", y - 1.0), ("max", y + 1.0)] {
                let corner = flight
                    .get_mut(key)
                    .and_then(|c| c.as_array_mut())
                    .filter(|c| c.len() == 3)
                    .ok_or_else(|| fail(format!("has no 3-element flight.{key}")))?;
                corner[1] = toml::Value::Float(bound);
            }
        }
        SceneEdit::Buildings(n) => {
            let count = doc.get("buildings").and_then(|b| b.as_array()).map_or(0, |b| b.len());
            if *n > count {
                return Err(fail(format!("has {count} buildings, fewer than the {n} asked for")));
            }
            if let Some(buildings) = doc.get_mut("buildings").and_then(|b| b.as_array_mut()) {
                buildings.truncate(*n);
            }
        }
        SceneEdit::Displace { index, offset } => {
            let mut positions = receiver_positions(&doc).map_err(fail)?;
            let p = positions.get_mut(*index).ok_or_else(|| fail(format!("has no receiver {index}")))?;
            for a in 0..3 {
                p[a] += offset[a];
            }
            set_receiver_positions(&mut doc, &positions);
        }
    }
    toml::to_string(&doc).map_err(|e| fail(e.to_string()))
}

/// Receiver names of a scene file's text.
pub fn receiver_names(text: &str, scene_path: &Path) -> Result<Vec<String>, StressError> {
    let doc: toml::Table =
        toml::from_str(text).map_err(|e| StressError::Scene { path: scene_path.into(), problem: e.to_string() })?;
    Ok(receivers(&doc).iter().map(|r| r.get("name").and_then(|n| n.as_str()).unwrap_or("?").to_string()).collect())
}

fn receivers(doc: &toml::Table) -> Vec<&toml::Table> {
    doc.get("receivers")
        .and_then(|r| r.as_array())
        .map(|a| a.iter().filter_map(|r| r.as_table()).collect())
        .unwrap_or_default()
}

fn receiver_positions(doc: &toml::Table) -> Result<Vec<[f64; 3]>, String> {
    receivers(doc)
        .iter()
        .map(|r| {
            let p = r.get("position").and_then(|p| p.as_array()).ok_or("a receiver has no position")?;
            let v: Vec<f64> =
                p.iter().filter_map(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64))).collect();
            <[f64; 3]>::try_from(v).map_err(|_| "a receiver position is not three numbers".to_string())
        })
        .collect()
}

fn set_receiver_positions(doc: &mut toml::Table, positions: &[[f64; 3]]) {
    if let Some(list) = doc.get_mut("receivers").and_then(|r| r.as_array_mut()) {
        for (r, p) in list.iter_mut().filter_map(|r| r.as_table_mut()).zip(positions) {
            r.insert("position".into(), toml::Value::Array(p.iter().map(|&v| toml::Value::Float(v)).collect()));
        }
    }
}

/// Moves each horizontal position to `q + t (p - q)`, q its projection on the receivers'
/// least-squares horizontal line (through the centroid, along the principal axis).
pub fn spread(positions: &mut [[f64; 3]], t: f64) {
    let n = positions.len().max(1) as f64;
    let (cx, cy) = (positions.iter().map(|p| p[0]).sum::<f64>() / n, positions.iter().map(|p| p[1]).sum::<f64>() / n);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in positions.iter() {
        let (dx, dy) = (p[0] - cx, p[1] - cy);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    // Principal axis of the 2x2 scatter matrix.
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (ux, uy) = (angle.cos(), angle.sin());
    for p in positions.iter_mut() {
        let along = (p[0] - cx) * ux + (p[1] - cy) * uy;
        let (qx, qy) = (cx + along * ux, cy + along * uy);
        p[0] = qx + t * (p[0] - qx);
        p[1] = qy + t * (p[1] - qy);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_zero_is_collinear_and_one_is_the_scene() {
        let scene = [[40.0, 0.0, 10.0], [20.0, 30.0, 8.0], [-30.0, -25.0, 12.0]];
        let mut same = scene;
        spread(&mut same, 1.0);
        assert!(same.iter().flatten().zip(scene.iter().flatten()).all(|(a, b)| (a - b).abs() < 1e-9));
        let mut line = scene;
        spread(&mut line, 0.0);
        let cross =
            |a: [f64; 3], b: [f64; 3], c: [f64; 3]| (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        assert!(cross(line[0], line[1], line[2]).abs() < 1e-6, "{line:?}");
        assert!(cross(scene[0], scene[1], scene[2]).abs() > 100.0);
        assert!(line.iter().zip(&scene).all(|(a, b)| a[2] == b[2]), "heights kept");
    }

    #[test]
    fn scene_edits_reach_the_file_and_bad_values_are_refused() {
        let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/mirror-ambiguity.toml"));
        let text = std::fs::read_to_string(path).unwrap();
        let names = receiver_names(&text, path).unwrap();
        assert_eq!(names, ["RX0", "RX1", "RX2"]);
        let edited = edit_scene(&text, path, &SceneEdit::Displace { index: 1, offset: [20.0, 0.0, 0.0] }).unwrap();
        let scene = skysense_sim::Scene::from_toml_str(&edited, path).unwrap();
        assert_eq!(scene.receivers[1].position.x, 40.0);
        let edited = edit_scene(&text, path, &SceneEdit::Snr(3.0)).unwrap();
        assert!(edited.contains("snr_db = 3.0"), "{edited}");
        let values = ["all".to_string()];
        let subsets = settings(Knob::Receivers, &values, &names, (0, [1.0, 0.0, 0.0])).unwrap();
        assert_eq!(subsets.len(), 7);
        assert_eq!(subsets[6].label, "RX0+RX1+RX2");
        assert!(settings(Knob::Receivers, &["RX0+RX9".to_string()], &names, (0, [1.0, 0.0, 0.0])).is_err());
        assert!(settings(Knob::Snr, &["loud".to_string()], &names, (0, [1.0, 0.0, 0.0])).is_err());
        assert!(settings(Knob::Bandwidth, &["1".to_string()], &names, (0, [1.0, 0.0, 0.0])).is_err());
    }

    #[test]
    fn symmetry_narrows_the_test_flights_and_multipath_drops_buildings() {
        let path = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenes/mirror-ambiguity.toml"));
        let text = std::fs::read_to_string(path).unwrap();
        let names = receiver_names(&text, path).unwrap();
        let set = settings(Knob::Symmetry, &["12".to_string()], &names, (0, [1.0, 0.0, 0.0])).unwrap();
        assert_eq!((&set[0].train_edit, &set[0].test_edit), (&SceneEdit::None, &SceneEdit::FlightBand(12.0)));
        let scene =
            skysense_sim::Scene::from_toml_str(&edit_scene(&text, path, &set[0].test_edit).unwrap(), path).unwrap();
        assert_eq!((scene.flight.min.y, scene.flight.max.y), (11.0, 13.0));
        let one = skysense_sim::Scene::from_toml_str(&edit_scene(&text, path, &SceneEdit::Buildings(1)).unwrap(), path)
            .unwrap();
        assert_eq!(one.buildings.len(), 1);
        assert!(edit_scene(&text, path, &SceneEdit::Buildings(3)).is_err(), "the scene has two buildings");
    }
}
