//! The report's plots, each drawn once for both backends and written as PNG (plotters'
//! bitmap backend into an RGB buffer, encoded by `image`) and SVG:
//!
//! - `trace_error_cdf_<scene>`: the empirical CDF of trace error, one curve per strategy, with
//!   the paper's 0.5 mm marked;
//! - `closure_gap_vs_path_length`: closure gap against the CAD path's length, all scenes;
//! - `trace_error_vs_<key>`: trace error against each perturbation size present
//!   (`placement_mm`, `cameras_deg`, ...), all scenes;
//! - `predicted_<height|orientation|trace>`: the self-check's calibration, each traced run's
//!   measured error against the bound it predicted before the trace, with the diagonal (a run
//!   below it was covered; the title counts them). A sweep with `--force` traces the runs the
//!   check refuses too, so that every run is on the plot.
//!
//! Points and curves are coloured by strategy, the same colour in every plot. Text is drawn
//! with DejaVu Sans (a Latin subset in `assets/fonts/`, embedded), so nothing depends on the
//! system's fonts.

use std::collections::{BTreeMap, BTreeSet};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::ReportError;
use super::stats::{cdf_steps, sorted};
use super::summary::TRACE_TOLERANCE_MM;
use crate::sweep::SweepLine;

/// Width and height of every plot, px.
pub const PLOT_SIZE_PX: (u32, u32) = (800, 500);

/// The embedded font: DejaVu Sans 2.37, Basic Latin, Latin-1 and a few symbols (see
/// `assets/fonts/README.md`).
const FONT_FILE: &str = "DejaVuSans-subset.ttf";
static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans-subset.ttf");

/// Strategy colours (matplotlib's tab10), in the order of the strategies' names.
const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// How a plot draws its series.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlotKind {
    /// Staircase curves, and a vertical line at the paper's tolerance.
    Cdf,
    /// Points.
    Scatter,
    /// Points and the diagonal y = x (measured against predicted).
    Calibration,
}

/// One strategy's points in a plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub strategy: String,
    pub points: Vec<(f64, f64)>,
}

/// One plot, ready to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct Plot {
    /// File name without extension.
    pub stem: String,
    pub title: String,
    pub x_desc: String,
    pub y_desc: String,
    pub kind: PlotKind,
    pub series: Vec<Series>,
}

/// The files of one written plot.
#[derive(Debug, Clone, PartialEq)]
pub struct PlotFiles {
    pub title: String,
    pub png: PathBuf,
    pub svg: PathBuf,
}

/// Every plot of `runs` (plots without points are left out).
pub fn plots(runs: &[SweepLine]) -> Vec<Plot> {
    let strategies: BTreeSet<&str> = runs.iter().map(|r| r.strategy.as_str()).collect();
    let scenes: BTreeSet<&str> = runs.iter().map(|r| r.scene.as_str()).collect();
    let mut plots = Vec::new();
    let mut stems = BTreeSet::new();

    for scene in scenes {
        let series = strategies
            .iter()
            .map(|&strategy| {
                let traces: Vec<f64> = runs
                    .iter()
                    .filter(|r| r.scene == scene && r.strategy == strategy)
                    .filter_map(|r| r.metrics.as_ref()?.trace_error_mm)
                    .collect();
                Series {
                    strategy: strategy.to_string(),
                    points: cdf_steps(&sorted(&traces)),
                }
            })
            .collect();
        plots.push(Plot {
            stem: unique_stem(
                &mut stems,
                &format!("trace_error_cdf_{}", scene_slug(scene)),
            ),
            title: format!("Trace error CDF, {scene}"),
            x_desc: "trace error, mm".into(),
            y_desc: "share of runs".into(),
            kind: PlotKind::Cdf,
            series,
        });
    }

    plots.push(Plot {
        stem: unique_stem(&mut stems, "closure_gap_vs_path_length"),
        title: "Closure gap against path length".into(),
        x_desc: "CAD path length, mm".into(),
        y_desc: "closure gap, mm".into(),
        kind: PlotKind::Scatter,
        series: scatter(runs, &strategies, |r| {
            Some((r.path_length_mm, r.metrics.as_ref()?.closure_gap_mm))
        }),
    });

    let keys: BTreeSet<&str> = runs
        .iter()
        .filter(|r| {
            r.metrics
                .as_ref()
                .is_some_and(|m| m.trace_error_mm.is_some())
        })
        .flat_map(|r| r.perturbation_sizes.keys().map(String::as_str))
        .collect();
    for key in keys {
        plots.push(Plot {
            stem: unique_stem(&mut stems, &format!("trace_error_vs_{}", slug(key))),
            title: format!("Trace error against {key}"),
            x_desc: key.to_string(),
            y_desc: "trace error, mm".into(),
            kind: PlotKind::Scatter,
            series: scatter(runs, &strategies, |r| {
                Some((
                    *r.perturbation_sizes.get(key)?,
                    r.metrics.as_ref()?.trace_error_mm?,
                ))
            }),
        });
    }

    type Pair = fn(&crate::sweep::RunMetrics) -> Option<(f64, f64)>;
    let calibrations: [(&str, &str, &str, Pair); 3] = [
        ("height", "height error", "mm", |m| {
            Some((m.predicted.as_ref()?.height_mm, m.max_height_error_mm))
        }),
        ("orientation", "orientation error", "deg", |m| {
            Some((
                m.predicted.as_ref()?.orientation_deg,
                m.max_orientation_error_deg,
            ))
        }),
        ("trace", "trace and start error", "mm", |m| {
            let measured = m.trace_error_mm?.max(m.start_error_mm.unwrap_or(0.0));
            Some((m.predicted.as_ref()?.trace_mm, measured))
        }),
    ];
    for (name, what, unit, pair) in calibrations {
        let series = scatter(runs, &strategies, |r| pair(r.metrics.as_ref()?));
        let total: usize = series.iter().map(|s| s.points.len()).sum();
        let covered: usize = series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(|(predicted, measured)| measured <= predicted)
            .count();
        plots.push(Plot {
            stem: unique_stem(&mut stems, &format!("predicted_{name}")),
            title: format!("Measured {what} against predicted ({covered} of {total} covered)"),
            x_desc: format!("predicted bound, {unit}"),
            y_desc: format!("measured, {unit}"),
            kind: PlotKind::Calibration,
            series,
        });
    }

    plots.retain(|plot| plot.series.iter().any(|s| !s.points.is_empty()));
    plots
}

/// Draw `plot` into `dir` as `<stem>.png` and `<stem>.svg`.
pub fn write_plot(
    plot: &Plot,
    strategies: &[String],
    dir: &Path,
) -> Result<PlotFiles, ReportError> {
    register_font()?;
    let (width_px, height_px) = PLOT_SIZE_PX;
    let png = dir.join(format!("{}.png", plot.stem));
    let svg = dir.join(format!("{}.svg", plot.stem));

    let mut rgb = vec![255u8; (width_px * height_px * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, PLOT_SIZE_PX).into_drawing_area();
        draw(plot, strategies, &root).map_err(|e| plot_error(&png, e))?;
        root.present().map_err(|e| plot_error(&png, e))?;
    }
    write_png(&png, &rgb, PLOT_SIZE_PX)?;

    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, PLOT_SIZE_PX).into_drawing_area();
        draw(plot, strategies, &root).map_err(|e| plot_error(&svg, e))?;
        root.present().map_err(|e| plot_error(&svg, e))?;
    }
    std::fs::write(&svg, text).map_err(|source| ReportError::Write {
        path: svg.clone(),
        source,
    })?;

    Ok(PlotFiles {
        title: plot.title.clone(),
        png,
        svg,
    })
}

/// Encode an RGB buffer as PNG with the best compression (a plot is a few solid colours:
/// about a fifth of the size with image's default `Fast`).
fn write_png(
    path: &Path,
    rgb: &[u8],
    (width_px, height_px): (u32, u32),
) -> Result<(), ReportError> {
    use image::ImageEncoder;
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    let png_error = |source| ReportError::Png {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(|source| ReportError::Write {
        path: path.to_path_buf(),
        source,
    })?;
    let mut writer = std::io::BufWriter::new(file);
    PngEncoder::new_with_quality(&mut writer, CompressionType::Best, FilterType::Adaptive)
        .write_image(rgb, width_px, height_px, image::ExtendedColorType::Rgb8)
        .map_err(png_error)?;
    std::io::Write::flush(&mut writer).map_err(|source| ReportError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// The colour of `strategy`: its place among all strategies of the report.
fn color_of(strategies: &[String], strategy: &str) -> RGBColor {
    let at = strategies.iter().position(|s| s == strategy).unwrap_or(0);
    COLORS[at % COLORS.len()]
}

fn draw<DB: DrawingBackend>(
    plot: &Plot,
    strategies: &[String],
    root: &DrawingArea<DB, Shift>,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let points = plot.series.iter().flat_map(|s| s.points.iter());
    let (mut x_range, mut y_range) = (
        padded(points.clone().map(|p| p.0)),
        padded(points.map(|p| p.1)),
    );
    if plot.kind == PlotKind::Cdf {
        x_range = 0.0..x_range.end.max(1.1 * TRACE_TOLERANCE_MM);
        y_range = 0.0..1.02;
    }
    if plot.kind == PlotKind::Calibration {
        // One scale on both axes from 0, so that the diagonal is the bound.
        let end = x_range.end.max(y_range.end);
        x_range = 0.0..end;
        y_range = 0.0..end;
    }
    let diagonal_end = x_range.end;
    let mut chart = ChartBuilder::on(root)
        .caption(&plot.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(x_range, y_range)?;
    chart
        .configure_mesh()
        .x_desc(plot.x_desc.as_str())
        .y_desc(plot.y_desc.as_str())
        .label_style(("sans-serif", 14))
        .bold_line_style(RGBColor(215, 215, 215))
        .light_line_style(RGBColor(240, 240, 240))
        .axis_desc_style(("sans-serif", 16))
        .draw()?;

    if plot.kind == PlotKind::Cdf {
        chart
            .draw_series(LineSeries::new(
                [(TRACE_TOLERANCE_MM, 0.0), (TRACE_TOLERANCE_MM, 1.02)],
                BLACK.mix(0.5).stroke_width(1),
            ))?
            .label("paper's 0.5 mm")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.mix(0.5)));
    }
    if plot.kind == PlotKind::Calibration {
        chart
            .draw_series(LineSeries::new(
                [(0.0, 0.0), (diagonal_end, diagonal_end)],
                BLACK.mix(0.5).stroke_width(1),
            ))?
            .label("measured = predicted")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.mix(0.5)));
    }
    for series in plot.series.iter().filter(|s| !s.points.is_empty()) {
        let color = color_of(strategies, &series.strategy);
        let label = format!("{} ({})", series.strategy, runs_in(plot.kind, series));
        let drawn = match plot.kind {
            PlotKind::Cdf => chart.draw_series(LineSeries::new(
                series.points.iter().copied(),
                color.stroke_width(2),
            ))?,
            PlotKind::Scatter | PlotKind::Calibration => chart.draw_series(
                series
                    .points
                    .iter()
                    .map(|&p| Circle::new(p, 3, color.mix(0.7).filled())),
            )?,
        };
        drawn
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .position(match plot.kind {
            PlotKind::Cdf => SeriesLabelPosition::LowerRight,
            PlotKind::Scatter => SeriesLabelPosition::UpperRight,
            PlotKind::Calibration => SeriesLabelPosition::UpperLeft,
        })
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .draw()?;
    Ok(())
}

/// How many runs a series holds (a CDF has two corners per run).
fn runs_in(kind: PlotKind, series: &Series) -> usize {
    match kind {
        PlotKind::Cdf => series.points.len() / 2,
        PlotKind::Scatter | PlotKind::Calibration => series.points.len(),
    }
}

fn scatter(
    runs: &[SweepLine],
    strategies: &BTreeSet<&str>,
    point: impl Fn(&SweepLine) -> Option<(f64, f64)>,
) -> Vec<Series> {
    let mut by_strategy: BTreeMap<&str, Vec<(f64, f64)>> =
        strategies.iter().map(|&s| (s, Vec::new())).collect();
    for run in runs {
        if let (Some(p), Some(points)) = (point(run), by_strategy.get_mut(run.strategy.as_str())) {
            points.push(p);
        }
    }
    by_strategy
        .into_iter()
        .map(|(strategy, points)| Series {
            strategy: strategy.to_string(),
            points,
        })
        .collect()
}

/// The values' range with 5 % room either side (a range around the value when all are equal;
/// 0..1 when there are none).
fn padded(values: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if lo > hi {
        return 0.0..1.0;
    }
    let room = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.1 * lo.abs().max(1e-3)
    };
    (lo - room)..(hi + room)
}

fn slug(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// A scene file's name without folder and extension, made safe for a file name.
fn scene_slug(scene: &str) -> String {
    let stem = Path::new(scene)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    slug(&stem)
}

/// `stem`, or `stem_2`, `stem_3`, ... when taken (two scenes with the same file name).
fn unique_stem(taken: &mut BTreeSet<String>, stem: &str) -> String {
    let mut candidate = stem.to_string();
    let mut n = 2;
    while taken.contains(&candidate) {
        candidate = format!("{stem}_{n}");
        n += 1;
    }
    taken.insert(candidate.clone());
    candidate
}

fn plot_error<E: std::error::Error + Send + Sync>(
    path: &Path,
    error: DrawingAreaErrorKind<E>,
) -> ReportError {
    ReportError::Plot {
        path: path.to_path_buf(),
        message: error.to_string(),
    }
}

/// Register the embedded font as plotters' "sans-serif", once per process.
fn register_font() -> Result<(), ReportError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT_BYTES).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(ReportError::Font { name: FONT_FILE })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn padded_ranges_hold_every_value_and_never_collapse() {
        let two = padded([1.0, 3.0].into_iter());
        assert!((two.start - 0.9).abs() < 1e-12 && (two.end - 3.1).abs() < 1e-12);
        let one = padded([2.0].into_iter());
        assert!(one.start < 2.0 && one.end > 2.0);
        let zero = padded([0.0, 0.0].into_iter());
        assert!(zero.start < 0.0 && zero.end > 0.0);
        assert_eq!(padded(std::iter::empty()), 0.0..1.0);
    }

    #[test]
    fn stems_are_file_safe_and_unique() {
        let mut taken = BTreeSet::new();
        assert_eq!(scene_slug("scenes/sphere square30.toml"), "sphere_square30");
        assert_eq!(unique_stem(&mut taken, "a"), "a");
        assert_eq!(unique_stem(&mut taken, "a"), "a_2");
        assert_eq!(unique_stem(&mut taken, "a"), "a_3");
    }
}
