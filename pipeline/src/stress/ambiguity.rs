//! The ambiguity score of a single receiver at a test position: how far apart in space the
//! training positions lie whose features are closest to the test frame's.
//!
//! For receiver m and test frame i with true position x_i, take the k training frames of m
//! (every snapshot of the training corpus) nearest to frame i in amplitude-feature space
//! (Euclidean distance between the normalized tap amplitudes |h_cir| of every port; the phase
//! part of the features is left out, since a tap's phase turns over every wavelength and says
//! nothing about the neighbourhood), with positions y_1..y_k. The score is
//! `s_m(i) = (1/k) sum_j |y_j - x_i|` (m): about the training spacing where receiver m's
//! features pin the position down, large where frames far from x_i look alike to m (a mirror
//! twin, a delay ellipsoid). The map draws it per receiver over the test positions.

use std::path::Path;

use plotters::prelude::*;

use crate::eval::plots::{chart, check_values, equal_aspect, render};
use crate::eval::{PlotError, PlotOptions};

/// Top-view maps of the scores, one panel per receiver: test positions coloured by their score
/// (dark blue 0, yellow the largest score of all panels), the receivers (the panel's own filled,
/// the others open) and the transmitter (red cross). `per_receiver` holds `(name, scores)`,
/// scores in the order of `positions`.
pub fn map_png(
    path: &Path,
    positions: &[[f64; 3]],
    per_receiver: &[(&str, &[f64])],
    receivers: &[[f64; 3]],
    tx: [f64; 3],
    options: &PlotOptions,
) -> Result<std::path::PathBuf, PlotError> {
    for (name, s) in per_receiver {
        check_values(name, s.iter().map(|&v| (v, v)), |v| v >= 0.0, "a score must be >= 0")?;
        if s.len() != positions.len() {
            return Err(PlotError::BadValue {
                series: name.to_string(),
                problem: format!("{} scores for {} positions", s.len(), positions.len()),
            });
        }
    }
    if per_receiver.is_empty() {
        return Err(PlotError::NoData);
    }
    let top = per_receiver.iter().flat_map(|(_, s)| s.iter().copied()).fold(0.0, f64::max).max(1e-9);
    let all: Vec<(f64, f64)> = positions.iter().chain(receivers).chain([&tx]).map(|p| (p[0], p[1])).collect();
    render(path, options, |root| {
        let panels = root.split_evenly((1, per_receiver.len()));
        for (m, ((name, s), panel)) in per_receiver.iter().zip(&panels).enumerate() {
            let title = format!("{name}: ambiguity 0 (blue) to {top:.1} m (yellow)");
            let mut c = chart(panel, &title, ("East (m)", "North (m)"), |(w, h)| {
                equal_aspect(&all, f64::from(w), f64::from(h))
            })?;
            c.draw_series(
                positions.iter().zip(s.iter()).map(|(p, &v)| Circle::new((p[0], p[1]), 3, colormap(v / top).filled())),
            )?;
            c.draw_series(receivers.iter().enumerate().map(|(j, p)| {
                let style = if j == m { BLACK.filled() } else { BLACK.stroke_width(2) };
                TriangleMarker::new((p[0], p[1]), 8, style)
            }))?;
            c.draw_series([Cross::new((tx[0], tx[1]), 8, RED.stroke_width(3))])?;
        }
        Ok(())
    })
}

/// A viridis-like ramp: `v` in [0, 1] from dark blue through teal to yellow.
fn colormap(v: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 4] =
        [(68.0, 1.0, 84.0), (49.0, 104.0, 142.0), (53.0, 183.0, 121.0), (253.0, 231.0, 37.0)];
    let x = v.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |p: f64, q: f64| (p + f * (q - p)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}
