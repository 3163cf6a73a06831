//! UAV states for `skysense paths --targets FILE`: a CSV or a NumPy `.npy` array, one state a
//! row, `x, y, z` (m) or `x, y, z, vx, vy, vz` (m, m/s).
//!
//! CSV: comma-separated numbers; lines starting with `#` are comments and a first row that
//! is not numeric is a header. NPY: a float64 or float32 array of shape (N, 3) or (N, 6), in
//! C or Fortran order. Rows of three take the velocity given on the command line.

use std::path::Path;

use anyhow::{bail, Context};
use skysense_sim::{TargetState, Vec3};

/// Reads the states in `file` (format by extension: `.csv` or `.npy`), with `velocity` (m/s)
/// for rows that give a position only. Errors name the file, the row and what was wrong.
pub fn read_targets(file: &Path, velocity: Vec3) -> anyhow::Result<Vec<TargetState>> {
    let extension = file.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let rows = match extension.as_deref() {
        Some("csv") => csv_rows(file)?,
        Some("npy") => npy_rows(file)?,
        _ => bail!("{}: --targets takes a .csv or a .npy file", file.display()),
    };
    if rows.is_empty() {
        bail!("{}: no UAV states (rows of x,y,z or x,y,z,vx,vy,vz)", file.display());
    }
    rows.iter()
        .enumerate()
        .map(|(i, row)| {
            if let Some(bad) = row.iter().find(|v| !v.is_finite()) {
                bail!("{}: row {}: {bad} is not finite", file.display(), i + 1);
            }
            Ok(match row.as_slice() {
                [x, y, z] => TargetState { position: Vec3::new(*x, *y, *z), velocity },
                [x, y, z, vx, vy, vz] => {
                    TargetState { position: Vec3::new(*x, *y, *z), velocity: Vec3::new(*vx, *vy, *vz) }
                }
                other => bail!("{}: row {}: {} values, expected 3 or 6", file.display(), i + 1, other.len()),
            })
        })
        .collect()
}

fn csv_rows(file: &Path) -> anyhow::Result<Vec<Vec<f64>>> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .comment(Some(b'#'))
        .flexible(true)
        .trim(csv::Trim::All)
        .from_path(file)
        .with_context(|| format!("{}: cannot read", file.display()))?;
    let mut rows = Vec::new();
    for (i, record) in reader.records().enumerate() {
        let record = record.with_context(|| format!("{}: not CSV", file.display()))?;
        let line = record.position().map_or(i as u64 + 1, csv::Position::line);
        let numbers: Result<Vec<f64>, _> = record.iter().map(str::parse::<f64>).collect();
        match numbers {
            Ok(row) => rows.push(row),
            Err(_) if rows.is_empty() && i == 0 => {} // a header
            Err(_) => {
                let text: Vec<&str> = record.iter().collect();
                bail!("{}: line {line}: {:?} is not a row of numbers", file.display(), text.join(","));
            }
        }
    }
    Ok(rows)
}

fn npy_rows(file: &Path) -> anyhow::Result<Vec<Vec<f64>>> {
    let bytes = std::fs::read(file).with_context(|| format!("{}: cannot read", file.display()))?;
    let npy = |what: &str| {
        npyz::NpyFile::new(&bytes[..]).with_context(|| format!("{}: not a NumPy .npy file ({what})", file.display()))
    };
    let header = npy("header")?;
    let (shape, order) = (header.shape().to_vec(), header.order());
    let &[n, width] = shape.as_slice() else {
        bail!("{}: shape {shape:?}, expected (N, 3) or (N, 6)", file.display());
    };
    let values: Vec<f64> = match header.into_vec::<f64>() {
        Ok(values) => values,
        Err(_) => npy("data")?
            .into_vec::<f32>()
            .with_context(|| format!("{}: the array is neither float64 nor float32", file.display()))?
            .into_iter()
            .map(f64::from)
            .collect(),
    };
    let (n, width) = (n as usize, width as usize);
    let at = |row: usize, column: usize| match order {
        npyz::Order::C => values[row * width + column],
        npyz::Order::Fortran => values[column * n + row],
    };
    Ok((0..n).map(|row| (0..width).map(|column| at(row, column)).collect()).collect())
}
