//! The report's PNG figures: the error CDF, mean error versus label fraction, mean error versus
//! inference steps, and a top view of true and estimated positions with the receivers.
//!
//! Each figure is drawn by plotters into an in-memory RGB bitmap, PNG-encoded with the `image`
//! crate into the temporary file of an [`AtomicPath`] and renamed into place, so a reader never sees
//! a partial PNG.
//! Text is set in the system's sans-serif face (plotters' `ttf` feature, found through
//! fontconfig), so the machine needs one installed font (Debian: `fonts-dejavu-core`).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};

use image::ImageEncoder;
use plotters::chart::SeriesAnno;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;

use super::metrics::empirical_cdf;
use skysense_learn::atomic::{AtomicError, AtomicPath};

/// Size and overwrite policy of a figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlotOptions {
    /// Image width (pixels), at least [`PlotOptions::MIN_SIZE`]`.0`.
    pub width_px: u32,
    /// Image height (pixels), at least [`PlotOptions::MIN_SIZE`]`.1`.
    pub height_px: u32,
    /// Replace an existing file at the path (otherwise that is an error).
    pub overwrite: bool,
}

impl PlotOptions {
    /// The smallest figure that leaves room for title, axis labels and a plot (width, height px).
    pub const MIN_SIZE: (u32, u32) = (320, 240);
}

impl Default for PlotOptions {
    /// 960 x 720 pixels, no overwriting.
    fn default() -> Self {
        Self { width_px: 960, height_px: 720, overwrite: false }
    }
}

/// Errors of the plot functions.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The requested size is below [`PlotOptions::MIN_SIZE`].
    #[error("figure size {width_px}x{height_px} px is below the minimum {min:?}")]
    TooSmall {
        /// Requested width (px).
        width_px: u32,
        /// Requested height (px).
        height_px: u32,
        /// The minimum (width, height) in px.
        min: (u32, u32),
    },
    /// No series holds a point.
    #[error("nothing to plot: no series holds a point")]
    NoData,
    /// A series holds a value that cannot be plotted.
    #[error("series {series:?}: {problem}")]
    BadValue {
        /// The series' label.
        series: String,
        /// What is wrong, with the value.
        problem: String,
    },
    /// The output path exists (and overwriting was not asked for) or could not be prepared.
    #[error(transparent)]
    Output(#[from] AtomicError),
    /// Drawing failed (for example, no usable font was found).
    #[error("{path}: drawing failed: {message}")]
    Draw {
        /// The figure's final path.
        path: PathBuf,
        /// The plotters error.
        message: String,
    },
    /// Encoding or writing the PNG failed.
    #[error("{path}: writing the PNG failed: {message}")]
    Encode {
        /// The figure's final path.
        path: PathBuf,
        /// The underlying error.
        message: String,
    },
}

/// CDF of localization errors, one curve per method: `curves` are `(label, errors_cm)`, errors in
/// cm, each non-negative and finite. X: error (cm) from 0 to the largest error; Y: share of test
/// points. Returns the path written. Errors if no curve holds a point, a value is negative or
/// not finite, or the file cannot be written.
pub fn error_cdf_png(path: &Path, curves: &[(&str, &[f64])], options: &PlotOptions) -> Result<PathBuf, PlotError> {
    for (label, errors) in curves {
        check_values(label, errors.iter().map(|&e| (e, 0.0)), |e| e >= 0.0, "error_cm must be >= 0")?;
    }
    let x_max = curves.iter().flat_map(|(_, e)| e.iter().copied()).fold(f64::NAN, f64::max);
    if x_max.is_nan() {
        return Err(PlotError::NoData);
    }
    render(path, options, |root| {
        let x_range = 0.0..if x_max > 0.0 { x_max * 1.02 } else { 1.0 };
        let mut chart = chart(root, "CDF of 3D localization error", ("3D error (cm)", "share of test points"), |_| {
            (x_range, 0.0..1.0)
        })?;
        for (i, (label, errors)) in curves.iter().enumerate() {
            // Step function: from (x_i, F_{i-1}) up to (x_i, F_i), starting at F = 0.
            let mut steps = Vec::with_capacity(2 * errors.len());
            let mut previous = 0.0;
            for (x, f) in empirical_cdf(errors) {
                steps.extend([(x, previous), (x, f)]);
                previous = f;
            }
            legend_line(chart.draw_series(LineSeries::new(steps, color(i).stroke_width(2)))?, label, i);
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight)
    })
}

/// Mean error versus label fraction, one line per method: `series` are `(label, [(fraction,
/// mean_cm)])`, fraction in (0, 1] of the training snapshots, mean error in cm. X: labels (%) on a
/// log scale with ticks at the fractions given (e.g. 0.1, 0.2, 0.5, 1 %); Y: mean 3D error (cm).
/// Points are joined in order of fraction. Errors as [`error_cdf_png`], or for a fraction outside
/// (0, 1].
pub fn label_curve_png(
    path: &Path,
    series: &[(&str, Vec<(f64, f64)>)],
    options: &PlotOptions,
) -> Result<PathBuf, PlotError> {
    for (label, points) in series {
        check_values(label, points.iter().copied(), |f| f > 0.0 && f <= 1.0, "label fraction must be in (0, 1]")?;
    }
    let percent: Vec<(&str, Vec<(f64, f64)>)> =
        series.iter().map(|(l, p)| (*l, p.iter().map(|&(f, e)| (100.0 * f, e)).collect())).collect();
    curve_png(path, options, "Mean error versus label fraction", "labeled training snapshots (%)", &percent)
}

/// Mean error versus inference steps, one line per method: `series` are `(label, [(steps,
/// mean_cm)])`, steps >= 1. X: steps on a log scale with ticks at the step counts given; Y: mean
/// 3D error (cm). Errors as [`error_cdf_png`], or for 0 steps.
pub fn steps_curve_png(
    path: &Path,
    series: &[(&str, Vec<(usize, f64)>)],
    options: &PlotOptions,
) -> Result<PathBuf, PlotError> {
    let as_f64: Vec<(&str, Vec<(f64, f64)>)> =
        series.iter().map(|(l, p)| (*l, p.iter().map(|&(s, e)| (s as f64, e)).collect())).collect();
    for (label, points) in &as_f64 {
        check_values(label, points.iter().copied(), |s| s >= 1.0, "steps must be >= 1")?;
    }
    curve_png(path, options, "Mean error versus inference steps", "inference steps", &as_f64)
}

/// Top view (East/North, metres, equal scale on both axes) of the true positions `truth` `[N][3]`,
/// each method's estimates `estimates` `(label, [M][3])`, the receivers `(name, [3])` (triangles,
/// named) and the transmitter `tx` (cross). Up is ignored. Empty `truth` or estimates are fine
/// (the transmitter is always drawn). Errors if a position is not finite or the file cannot be
/// written.
pub fn top_view_png(
    path: &Path,
    truth: &[[f64; 3]],
    estimates: &[(&str, &[[f64; 3]])],
    receivers: &[(&str, [f64; 3])],
    tx: [f64; 3],
    options: &PlotOptions,
) -> Result<PathBuf, PlotError> {
    let east_north = |p: &[[f64; 3]]| p.iter().map(|q| (q[0], q[1])).collect::<Vec<_>>();
    let any = |_| true;
    check_values("truth", east_north(truth), any, "")?;
    for (label, points) in estimates {
        check_values(label, east_north(points), any, "")?;
    }
    let stations: Vec<[f64; 3]> = receivers.iter().map(|(_, p)| *p).chain([tx]).collect();
    for (name, p) in receivers.iter().map(|(n, p)| (*n, p)).chain([("tx", &tx)]) {
        check_values(name, east_north(&[*p]), any, "")?;
    }
    let all: Vec<(f64, f64)> = [truth, &stations]
        .into_iter()
        .chain(estimates.iter().map(|(_, p)| *p))
        .flat_map(|p| p.iter().map(|q| (q[0], q[1])))
        .collect();
    render(path, options, |root| {
        let font = ("sans-serif", 15);
        let mut chart = chart(root, "Top view", ("East (m)", "North (m)"), |(w, h)| {
            equal_aspect(&all, f64::from(w), f64::from(h))
        })?;
        let truth_series = chart.draw_series(truth.iter().map(|p| Circle::new((p[0], p[1]), 2, BLACK.filled())))?;
        truth_series.label("truth").legend(|(x, y)| Circle::new((x + 10, y), 3, BLACK.filled()));
        for (i, (label, points)) in estimates.iter().enumerate() {
            let c = color(i);
            chart
                .draw_series(points.iter().map(|p| Circle::new((p[0], p[1]), 2, c.mix(0.7).filled())))?
                .label(*label)
                .legend(move |(x, y)| Circle::new((x + 10, y), 3, c.filled()));
        }
        chart
            .draw_series(receivers.iter().map(|(name, p)| {
                EmptyElement::at((p[0], p[1]))
                    + TriangleMarker::new((0, 0), 8, BLACK.filled())
                    + Text::new(name.to_string(), (8, -18), font)
            }))?
            .label("receivers")
            .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, BLACK.filled()));
        chart
            .draw_series([EmptyElement::at((tx[0], tx[1])) + Cross::new((0, 0), 8, RED.stroke_width(3))])?
            .label("transmitter")
            .legend(|(x, y)| Cross::new((x + 10, y), 6, RED.stroke_width(3)));
        legend(&mut chart, SeriesLabelPosition::UpperRight)
    })
}

/// One panel of [`bound_map_png`]: its title and the value per cell (row-major over (north,
/// east); `None` drawn grey).
pub struct MapPanel<'a> {
    /// Panel title.
    pub title: String,
    /// Values per cell (m), `north.len() * east.len()` of them.
    pub values: &'a [Option<f64>],
}

/// A grid of maps (`columns` panels per row) of values on the cells centred at `east` x
/// `north` (m), coloured by log10 of the value on one scale shared by all panels (viridis, the
/// range in the title), with the receivers and the transmitter marked. Errors if a panel's size
/// does not match the grid or the file cannot be written.
pub fn bound_map_png(
    path: &Path,
    title: &str,
    (east, north): (&[f64], &[f64]),
    panels: &[MapPanel<'_>],
    columns: usize,
    stations: &[(&str, [f64; 3])],
    options: &PlotOptions,
) -> Result<PathBuf, PlotError> {
    if panels.is_empty() || east.len() < 2 || north.len() < 2 {
        return Err(PlotError::NoData);
    }
    for panel in panels {
        if panel.values.len() != east.len() * north.len() {
            let problem = format!("{} values for a {} x {} grid", panel.values.len(), east.len(), north.len());
            return Err(PlotError::BadValue { series: panel.title.clone(), problem });
        }
        check_values(
            &panel.title,
            panel.values.iter().flatten().map(|v| (*v, 0.0)),
            |v| v > 0.0,
            "a value must be positive",
        )?;
    }
    let logs = || panels.iter().flat_map(|p| p.values.iter().flatten()).map(|v| v.log10());
    let (lo, hi) = (logs().fold(f64::INFINITY, f64::min), logs().fold(f64::NEG_INFINITY, f64::max));
    let (lo, hi) = if lo.is_finite() { (lo, hi.max(lo + 1e-6)) } else { (0.0, 1.0) };
    let (dx, dy) = (east[1] - east[0], north[1] - north[0]);
    let heading =
        format!("{title}; colour: log10 from {:.3} m to {:.3} m, grey: unbounded", 10f64.powf(lo), 10f64.powf(hi));
    render(path, options, |root| {
        let body = root.titled(&heading, TEXT)?;
        let rows = panels.len().div_ceil(columns.max(1));
        let areas = body.split_evenly((rows, columns.max(1)));
        for (panel, area) in panels.iter().zip(&areas) {
            // The cells, and the stations wherever they stand.
            let xs = stations.iter().map(|s| s.1[0]).chain([east[0] - dx / 2.0, east[east.len() - 1] + dx / 2.0]);
            let ys = stations.iter().map(|s| s.1[1]).chain([north[0] - dy / 2.0, north[north.len() - 1] + dy / 2.0]);
            let span = |v: Vec<f64>| {
                let (lo, hi) = (
                    v.iter().copied().fold(f64::INFINITY, f64::min),
                    v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                );
                let pad = 0.03 * (hi - lo);
                (lo - pad)..(hi + pad)
            };
            let (x, y) = (span(xs.collect()), span(ys.collect()));
            let mut chart = chart(area, &panel.title, ("East (m)", "North (m)"), |_| (x, y))?;
            chart.draw_series(panel.values.iter().enumerate().map(|(i, v)| {
                let (cx, cy) = (east[i % east.len()], north[i / east.len()]);
                let fill = match v {
                    Some(v) => ViridisRGB.get_color_normalized(v.log10() as f32, lo as f32, hi as f32).filled(),
                    None => RGBColor(190, 190, 190).filled(),
                };
                Rectangle::new([(cx - dx / 2.0, cy - dy / 2.0), (cx + dx / 2.0, cy + dy / 2.0)], fill)
            }))?;
            chart.draw_series(stations.iter().map(|(name, p)| {
                EmptyElement::at((p[0], p[1]))
                    + TriangleMarker::new((0, 0), 6, RED.filled())
                    + Text::new(name.to_string(), (6, -14), ("sans-serif", 12))
            }))?;
        }
        Ok(())
    })
}

pub(crate) type Area<'b> = DrawingArea<BitMapBackend<'b>, Shift>;
pub(crate) type Chart<'b, X, Y> = ChartContext<'b, BitMapBackend<'b>, Cartesian2d<X, Y>>;
pub(crate) type DrawResult<T> = Result<T, Box<dyn std::error::Error>>;

/// Margin around the plot, and the heights of the x and widths of the y label areas (px).
const MARGIN_PX: u32 = 16;
const X_LABEL_AREA_PX: u32 = 56;
const Y_LABEL_AREA_PX: u32 = 80;
const TEXT: (&str, u32) = ("sans-serif", 16);
const TITLE: (&str, u32) = ("sans-serif", 24);

/// A colour-blind-safe palette (matplotlib's tab10), cycled.
pub(crate) fn color(i: usize) -> RGBColor {
    const TAB10: [(u8, u8, u8); 10] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ];
    let (r, g, b) = TAB10[i % TAB10.len()];
    RGBColor(r, g, b)
}

/// The style shared by all figures: titles the area, lays out margins and label areas, builds
/// the axes from `ranges(plot_area_px)` (the plot area's width and height in pixels, so a figure
/// can fix its aspect) and draws the grid with the axis descriptions `(x, y)` and [`tick`] labels.
pub(crate) fn chart<'b, X, Y>(
    root: &Area<'b>,
    title: &str,
    (x_desc, y_desc): (&str, &str),
    ranges: impl FnOnce((u32, u32)) -> (X, Y),
) -> DrawResult<Chart<'b, X::CoordDescType, Y::CoordDescType>>
where
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<<X::CoordDescType as Ranged>::ValueType>,
    Y::CoordDescType: ValueFormatter<<Y::CoordDescType as Ranged>::ValueType>,
{
    let body = root.titled(title, TITLE)?;
    let (w, h) = body.dim_in_pixel();
    let plot_px = (
        w.saturating_sub(2 * MARGIN_PX + Y_LABEL_AREA_PX).max(1),
        h.saturating_sub(2 * MARGIN_PX + X_LABEL_AREA_PX).max(1),
    );
    let (x, y) = ranges(plot_px);
    let mut chart = ChartBuilder::on(&body)
        .margin(MARGIN_PX)
        .x_label_area_size(X_LABEL_AREA_PX)
        .y_label_area_size(Y_LABEL_AREA_PX)
        .build_cartesian_2d(x, y)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style(TEXT)
        .axis_desc_style(TEXT)
        .draw()?;
    Ok(chart)
}

/// An axis label: at most 3 decimals, trailing zeros dropped (`0.1`, `2.5`, `1000`).
fn tick(v: &f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// Gives a drawn line series its legend entry: `label` with a short line in palette colour `i`.
pub(crate) fn legend_line<'b>(series: &mut SeriesAnno<'b, BitMapBackend<'b>>, label: &str, i: usize) {
    series.label(label).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color(i).stroke_width(2)));
}

/// Draws the legend box of all labelled series at `position`.
pub(crate) fn legend<X: Ranged, Y: Ranged>(
    chart: &mut Chart<'_, X, Y>,
    position: SeriesLabelPosition,
) -> DrawResult<()> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font(TEXT)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// A line-and-marker chart of `(x, y)` series on a log x axis (positive x), linear y from 0 in cm,
/// with x ticks at the x values present. The shared body of the label and steps curves.
fn curve_png(
    path: &Path,
    options: &PlotOptions,
    title: &str,
    x_desc: &str,
    series: &[(&str, Vec<(f64, f64)>)],
) -> Result<PathBuf, PlotError> {
    let mut xs: Vec<f64> = series.iter().flat_map(|(_, p)| p.iter().map(|&(x, _)| x)).collect();
    if xs.is_empty() {
        return Err(PlotError::NoData);
    }
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let y_max = series.iter().flat_map(|(_, p)| p.iter().map(|&(_, y)| y)).fold(0.0, f64::max);
    let x_range = xs[0] / 1.25..xs[xs.len() - 1] * 1.25;
    render(path, options, |root| {
        let mut chart = chart(root, title, (x_desc, "mean 3D error (cm)"), |_| {
            (x_range.log_scale().with_key_points(xs), 0.0..if y_max > 0.0 { y_max * 1.1 } else { 1.0 })
        })?;
        draw_curves(&mut chart, series)?;
        legend(&mut chart, SeriesLabelPosition::UpperRight)
    })
}

/// Draws every `(label, points)` series as a line with dots in palette order (points sorted
/// by x), each with its legend entry.
pub(crate) fn draw_curves<X, Y, L>(chart: &mut Chart<'_, X, Y>, series: &[(L, Vec<(f64, f64)>)]) -> DrawResult<()>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
    L: AsRef<str>,
{
    for (i, (label, points)) in series.iter().enumerate() {
        let mut points = points.clone();
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        let c = color(i);
        legend_line(chart.draw_series(LineSeries::new(points.iter().copied(), c.stroke_width(2)))?, label.as_ref(), i);
        chart.draw_series(points.iter().map(|&p| Circle::new(p, 4, c.filled())))?;
    }
    Ok(())
}

/// Ranges around `points` (East, North, m), padded by 5%, widened on one axis so that a metre
/// takes as many pixels across as up on a `w` x `h` px plot area.
pub(crate) fn equal_aspect(points: &[(f64, f64)], w: f64, h: f64) -> (Range<f64>, Range<f64>) {
    let span = |v: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)));
        (0.5 * (lo + hi), (hi - lo).max(1.0) * 1.1)
    };
    let (cx, sx) = span(&mut points.iter().map(|p| p.0));
    let (cy, sy) = span(&mut points.iter().map(|p| p.1));
    let metres_per_px = (sx / w).max(sy / h);
    let (hx, hy) = (0.5 * metres_per_px * w, 0.5 * metres_per_px * h);
    (cx - hx..cx + hx, cy - hy..cy + hy)
}

/// Checks that every `(x, y)` of a series is finite and `x` passes `valid_x` (else `problem`).
pub(crate) fn check_values(
    series: &str,
    points: impl IntoIterator<Item = (f64, f64)>,
    valid_x: impl Fn(f64) -> bool,
    problem: &str,
) -> Result<(), PlotError> {
    for (x, y) in points {
        let message = if !(x.is_finite() && y.is_finite()) {
            format!("({x}, {y}) is not finite")
        } else if !valid_x(x) {
            format!("{problem}, got {x}")
        } else {
            continue;
        };
        return Err(PlotError::BadValue { series: series.to_string(), problem: message });
    }
    Ok(())
}

/// Draws `figure` on a white in-memory bitmap of the requested size and writes it atomically to
/// `path` as PNG.
pub(crate) fn render(
    path: &Path,
    options: &PlotOptions,
    figure: impl FnOnce(&Area<'_>) -> DrawResult<()>,
) -> Result<PathBuf, PlotError> {
    let PlotOptions { width_px, height_px, overwrite } = *options;
    let min = PlotOptions::MIN_SIZE;
    if width_px < min.0 || height_px < min.1 {
        return Err(PlotError::TooSmall { width_px, height_px, min });
    }
    let out = AtomicPath::new(path, overwrite)?;
    let mut rgb = vec![0u8; 3 * width_px as usize * height_px as usize];
    draw_rgb(&mut rgb, (width_px, height_px), figure)
        .map_err(|e| PlotError::Draw { path: path.to_path_buf(), message: e.to_string() })?;
    write_png(out.temp_path(), &rgb, (width_px, height_px))
        .map_err(|e| PlotError::Encode { path: path.to_path_buf(), message: e.to_string() })?;
    Ok(out.commit()?)
}

/// Draws `figure` on `rgb` (`3 w h` bytes, row-major RGB), filled white first.
fn draw_rgb(rgb: &mut [u8], size: (u32, u32), figure: impl FnOnce(&Area<'_>) -> DrawResult<()>) -> DrawResult<()> {
    let root = BitMapBackend::with_buffer(rgb, size).into_drawing_area();
    root.fill(&WHITE)?;
    figure(&root)?;
    root.present()?;
    Ok(())
}

/// Encodes `rgb` (`3 w h` bytes) as an 8-bit RGB PNG into a new file at `path`.
fn write_png(path: &Path, rgb: &[u8], (w, h): (u32, u32)) -> DrawResult<()> {
    let mut file = BufWriter::new(File::create(path)?);
    image::codecs::png::PngEncoder::new(&mut file).write_image(rgb, w, h, image::ColorType::Rgb8)?;
    file.flush()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: PlotOptions = PlotOptions { width_px: 400, height_px: 300, overwrite: false };

    /// Checks the file is a PNG of `SMALL`'s size (signature and IHDR bytes, then a full decode),
    /// not blank, and the only file in its folder (no temporary left behind).
    fn assert_png(path: &Path) {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(&bytes[12..16], b"IHDR");
        assert_eq!(u32::from_be_bytes(bytes[16..20].try_into().unwrap()), SMALL.width_px);
        assert_eq!(u32::from_be_bytes(bytes[20..24].try_into().unwrap()), SMALL.height_px);
        let img = image::load_from_memory(&bytes).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (SMALL.width_px, SMALL.height_px));
        assert!(img.pixels().any(|p| p.0 != [255, 255, 255]), "blank image");
        let names: Vec<_> =
            std::fs::read_dir(path.parent().unwrap()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, vec![path.file_name().unwrap().to_owned()]);
    }

    #[test]
    fn error_cdf_writes_a_png_and_refuses_to_overwrite() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cdf.png");
        let a = [3.0, 1.0, 2.0, 8.5];
        let b = [10.0, 20.0, 15.0];
        assert_eq!(error_cdf_png(&path, &[("skysense", &a), ("ddpm", &b)], &SMALL).unwrap(), path);
        assert_png(&path);
        assert!(matches!(
            error_cdf_png(&path, &[("a", &a)], &SMALL),
            Err(PlotError::Output(AtomicError::Exists { .. }))
        ));
        error_cdf_png(&path, &[("a", &a)], &PlotOptions { overwrite: true, ..SMALL }).unwrap();
        assert_png(&path);
    }

    #[test]
    fn label_and_steps_curves_write_pngs() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("labels.png");
        let fractions = vec![(0.01, 9.8), (0.001, 40.0), (0.002, 30.0), (0.005, 15.0)];
        label_curve_png(&path, &[("skysense", fractions), ("sslul", vec![(0.001, 120.0), (0.01, 60.0)])], &SMALL)
            .unwrap();
        assert_png(&path);

        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("steps.png");
        let steps = [("skysense", vec![(1, 20.0), (2, 19.0)]), ("ddpm", vec![(1, 900.0), (10, 400.0), (1000, 60.0)])];
        steps_curve_png(&path, &steps, &SMALL).unwrap();
        assert_png(&path);
    }

    #[test]
    fn top_view_writes_a_png() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("top.png");
        let truth: Vec<[f64; 3]> = (0..50).map(|i| [i as f64, 0.5 * i as f64, 15.0]).collect();
        let est: Vec<[f64; 3]> = truth.iter().map(|p| [p[0] + 0.3, p[1] - 0.2, p[2]]).collect();
        let receivers = [("VGH0", [-5.0, 10.0, 20.0]), ("VGH1", [60.0, 5.0, 20.0])];
        top_view_png(&path, &truth, &[("skysense", &est)], &receivers, [20.0, -10.0, 30.0], &SMALL).unwrap();
        assert_png(&path);
    }

    #[test]
    fn bad_inputs_are_errors_and_leave_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.png");
        assert!(matches!(error_cdf_png(&path, &[], &SMALL), Err(PlotError::NoData)));
        assert!(matches!(error_cdf_png(&path, &[("a", &[])], &SMALL), Err(PlotError::NoData)));
        assert!(matches!(error_cdf_png(&path, &[("a", &[f64::NAN])], &SMALL), Err(PlotError::BadValue { .. })));
        assert!(matches!(label_curve_png(&path, &[("a", vec![(2.0, 1.0)])], &SMALL), Err(PlotError::BadValue { .. })));
        assert!(matches!(steps_curve_png(&path, &[("a", vec![(0, 1.0)])], &SMALL), Err(PlotError::BadValue { .. })));
        assert!(matches!(steps_curve_png(&path, &[("a", vec![])], &SMALL), Err(PlotError::NoData)));
        let tiny = PlotOptions { width_px: 10, ..SMALL };
        assert!(matches!(error_cdf_png(&path, &[("a", &[1.0])], &tiny), Err(PlotError::TooSmall { .. })));
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn tick_labels_are_short() {
        let labels: Vec<String> = [0.1, 0.2000000001, 2.5, 1000.0, -0.0001, 1238.43].iter().map(tick).collect();
        assert_eq!(labels, ["0.1", "0.2", "2.5", "1000", "0", "1238.43"]);
    }

    #[test]
    fn equal_aspect_gives_equal_metres_per_pixel() {
        let (x, y) = equal_aspect(&[(0.0, 0.0), (100.0, 10.0)], 400.0, 200.0);
        assert!(((x.end - x.start) / 400.0 - (y.end - y.start) / 200.0).abs() < 1e-12);
        assert!(x.start < 0.0 && x.end > 100.0 && y.start < 0.0 && y.end > 10.0);
    }
}
