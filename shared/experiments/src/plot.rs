//! SVG plots in the style of the paper's figures (plotters, SVG backend, no fonts needed).
//!
//! Every function renders into a `String`; [`write_svg`] puts it into the output directory. The
//! output depends only on the data, so the same seed gives byte-identical files.

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

use crate::ExperimentError;

/// Line colours, in the order series are drawn (blue, red, green, black, orange, purple).
const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(0, 0, 0),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
];

/// The size of every figure, pixels.
const SIZE: (u32, u32) = (800, 500);

/// One curve of a line chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The legend entry; empty = none (e.g. further members of a group of curves).
    pub label: String,
    /// Colour index into the palette; `None` = by the series' position.
    pub color: Option<usize>,
    /// The points `(x, y)`, in drawing order.
    pub points: Vec<(f64, f64)>,
    /// Draw as a staircase (value held until the next point), as the paper's Figure 6 does for
    /// estimates held between readings.
    pub step: bool,
}

impl Series {
    /// An error held between readings (a staircase) from `0` at `t = 0`, then `values` at the
    /// times `t_s`.
    pub fn held(
        label: String,
        color: Option<usize>,
        t_s: &[f64],
        values: impl Iterator<Item = f64>,
    ) -> Self {
        let mut points = vec![(0.0, 0.0)];
        points.extend(t_s.iter().copied().zip(values));
        Self {
            label,
            color,
            points,
            step: true,
        }
    }
}

/// A line chart: several series over common axes, optional horizontal guide lines.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LineChart {
    /// The caption above the plot.
    pub title: String,
    /// The x axis label (with unit).
    pub x_label: String,
    /// The y axis label (with unit).
    pub y_label: String,
    /// The curves.
    pub series: Vec<Series>,
    /// Horizontal dashed guide lines `(y, label)`, e.g. the paper's ±0.2 rad bound.
    pub guides: Vec<(f64, String)>,
}

/// One group of points of a scatter plot.
#[derive(Debug, Clone, PartialEq)]
pub struct PointGroup {
    /// The legend entry.
    pub label: String,
    /// The points `(x, y)`.
    pub points: Vec<(f64, f64)>,
}

fn plot_err(e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Plot(e.to_string())
}

/// The range of `values` with 5 % padding; a degenerate range is widened to ±1 (or ±10 %).
fn padded_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() || !hi.is_finite() {
        return (-1.0, 1.0);
    }
    if hi - lo <= f64::EPSILON * (1.0 + lo.abs().max(hi.abs())) {
        let pad = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - pad, hi + pad);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// The corner of the plot area with the fewest data points in its 35 % × 30 % box, for the
/// legend (ties: upper right, upper left, lower right, lower left).
fn legend_corner<'a>(
    points: impl Iterator<Item = &'a (f64, f64)>,
    xr: (f64, f64),
    yr: (f64, f64),
) -> SeriesLabelPosition {
    let mut counts = [0usize; 4];
    for &(x, y) in points {
        let u = (x - xr.0) / (xr.1 - xr.0);
        let v = (y - yr.0) / (yr.1 - yr.0);
        let (right, left, top, bottom) = (u > 0.65, u < 0.35, v > 0.7, v < 0.3);
        counts[0] += usize::from(right && top);
        counts[1] += usize::from(left && top);
        counts[2] += usize::from(right && bottom);
        counts[3] += usize::from(left && bottom);
    }
    match (0..4).min_by_key(|&i| (counts[i], i)).unwrap_or(0) {
        1 => SeriesLabelPosition::UpperLeft,
        2 => SeriesLabelPosition::LowerRight,
        3 => SeriesLabelPosition::LowerLeft,
        _ => SeriesLabelPosition::UpperRight,
    }
}

/// Expands a series to a staircase: each value held until the next point's x.
fn staircase(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(points.len() * 2);
    for (i, &(x, y)) in points.iter().enumerate() {
        if i > 0 {
            out.push((x, points[i - 1].1));
        }
        out.push((x, y));
    }
    out
}

/// The frame every plot shares: caption, axes, their labels and the mesh.
struct Frame<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    /// The x range.
    x: (f64, f64),
    /// The y range.
    y: (f64, f64),
    /// Width of the y label area, pixels.
    y_label_area: u32,
    /// Where the legend goes; `None` = no legend.
    legend: Option<SeriesLabelPosition>,
}

/// The drawing area of a plot.
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Renders `frame` with what `draw` puts in it, then the legend, to SVG text.
fn render(
    frame: Frame<'_>,
    draw: impl FnOnce(&mut Chart<'_, '_>) -> Result<(), ExperimentError>,
) -> Result<String, ExperimentError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut c = ChartBuilder::on(&root)
            .caption(frame.title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(frame.y_label_area)
            .build_cartesian_2d(frame.x.0..frame.x.1, frame.y.0..frame.y.1)
            .map_err(plot_err)?;
        c.configure_mesh()
            .x_desc(frame.x_label)
            .y_desc(frame.y_label)
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(plot_err)?;
        draw(&mut c)?;
        if let Some(position) = frame.legend {
            c.configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .position(position)
                .draw()
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(svg)
}

/// Renders a line chart to SVG text.
pub fn line_chart(chart: &LineChart) -> Result<String, ExperimentError> {
    let drawn: Vec<Vec<(f64, f64)>> = chart
        .series
        .iter()
        .map(|s| {
            if s.step {
                staircase(&s.points)
            } else {
                s.points.clone()
            }
        })
        .collect();
    let xr = padded_range(drawn.iter().flatten().map(|p| p.0));
    let yr = padded_range(
        drawn
            .iter()
            .flatten()
            .map(|p| p.1)
            .chain(chart.guides.iter().map(|g| g.0)),
    );
    let frame = Frame {
        title: &chart.title,
        x_label: &chart.x_label,
        y_label: &chart.y_label,
        x: xr,
        y: yr,
        y_label_area: 70,
        legend: Some(legend_corner(drawn.iter().flatten(), xr, yr)),
    };
    render(frame, |c| {
        for (i, (s, pts)) in chart.series.iter().zip(&drawn).enumerate() {
            let color = COLORS[s.color.unwrap_or(i) % COLORS.len()];
            let drawn = c
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                .map_err(plot_err)?;
            if !s.label.is_empty() {
                drawn
                    .label(s.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            }
        }
        for (y, label) in &chart.guides {
            let y = *y;
            c.draw_series(DashedLineSeries::new(
                vec![(xr.0, y), (xr.1, y)],
                6,
                4,
                BLACK.mix(0.6).stroke_width(1),
            ))
            .map_err(plot_err)?;
            c.draw_series(std::iter::once(Text::new(
                label.clone(),
                (xr.0 + 0.01 * (xr.1 - xr.0), y),
                ("sans-serif", 12),
            )))
            .map_err(plot_err)?;
        }
        Ok(())
    })
}

/// Renders a histogram of `values` with `bins` equal bins to SVG text.
pub fn histogram(
    title: &str,
    x_label: &str,
    values: &[f64],
    bins: usize,
) -> Result<String, ExperimentError> {
    let bins = bins.max(1);
    let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let (lo, hi) = padded_range(finite.iter().copied());
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0u32; bins];
    for v in &finite {
        let k = (((v - lo) / width) as usize).min(bins - 1);
        counts[k] += 1;
    }
    let top = f64::from(counts.iter().copied().max().unwrap_or(0).max(1)) * 1.1;
    let frame = Frame {
        title,
        x_label,
        y_label: "count",
        x: (lo, hi),
        y: (0.0, top),
        y_label_area: 60,
        legend: None,
    };
    render(frame, |c| {
        c.draw_series(counts.iter().enumerate().map(|(k, &n)| {
            let x0 = lo + k as f64 * width;
            Rectangle::new(
                [(x0, 0.0), (x0 + width, f64::from(n))],
                COLORS[0].mix(0.7).filled(),
            )
        }))
        .map_err(plot_err)?;
        Ok(())
    })
}

/// Renders a scatter plot of point groups to SVG text.
pub fn scatter(
    title: &str,
    x_label: &str,
    y_label: &str,
    groups: &[PointGroup],
) -> Result<String, ExperimentError> {
    let xr = padded_range(groups.iter().flat_map(|g| g.points.iter().map(|p| p.0)));
    let yr = padded_range(groups.iter().flat_map(|g| g.points.iter().map(|p| p.1)));
    let frame = Frame {
        title,
        x_label,
        y_label,
        x: xr,
        y: yr,
        y_label_area: 70,
        legend: Some(legend_corner(
            groups.iter().flat_map(|g| g.points.iter()),
            xr,
            yr,
        )),
    };
    render(frame, |c| {
        for (i, g) in groups.iter().enumerate() {
            let color = COLORS[i % COLORS.len()];
            c.draw_series(
                g.points
                    .iter()
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .map(|&p| Circle::new(p, 3, color.filled())),
            )
            .map_err(plot_err)?
            .label(g.label.as_str())
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, color.filled()));
        }
        Ok(())
    })
}

/// Writes `svg` to `dir/name` (creating `dir`), returning the path written.
pub fn write_svg(dir: &Path, name: &str, svg: &str) -> Result<PathBuf, ExperimentError> {
    std::fs::create_dir_all(dir).map_err(|source| ExperimentError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let path = dir.join(name);
    std::fs::write(&path, svg).map_err(|source| ExperimentError::Io {
        path: path.clone(),
        source,
    })?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chart() -> LineChart {
        LineChart {
            title: "t".into(),
            x_label: "t [s]".into(),
            y_label: "e [rad]".into(),
            series: vec![Series {
                label: "a".into(),
                color: None,
                points: vec![(0.0, 0.0), (1.0, 0.5), (2.0, -0.1)],
                step: true,
            }],
            guides: vec![(0.2, "+0.2".into())],
        }
    }

    #[test]
    fn line_chart_is_svg_and_deterministic() {
        let a = line_chart(&chart()).unwrap();
        let b = line_chart(&chart()).unwrap();
        assert!(a.starts_with("<svg") && a.contains("</svg>"));
        assert_eq!(a, b);
        let mut other = chart();
        other.series[0].points[1].1 = 0.6;
        assert_ne!(a, line_chart(&other).unwrap());
    }

    #[test]
    fn legend_goes_to_the_emptiest_corner() {
        let pts = [(0.9, 0.9), (0.1, 0.9), (0.9, 0.1)];
        let pos = legend_corner(pts.iter(), (0.0, 1.0), (0.0, 1.0));
        assert!(matches!(pos, SeriesLabelPosition::LowerLeft));
        let pos = legend_corner([].iter(), (0.0, 1.0), (0.0, 1.0));
        assert!(matches!(pos, SeriesLabelPosition::UpperRight));
    }

    #[test]
    fn staircase_holds_values() {
        let s = staircase(&[(0.0, 1.0), (1.0, 2.0), (2.0, 3.0)]);
        assert_eq!(
            s,
            vec![(0.0, 1.0), (1.0, 1.0), (1.0, 2.0), (2.0, 2.0), (2.0, 3.0)]
        );
    }

    #[test]
    fn histogram_and_scatter_survive_degenerate_data() {
        assert!(histogram("h", "x", &[], 10).unwrap().contains("</svg>"));
        assert!(
            histogram("h", "x", &[1.0, 1.0, f64::NAN], 5)
                .unwrap()
                .contains("</svg>")
        );
        let g = PointGroup {
            label: "g".into(),
            points: vec![(0.0, 0.0), (f64::NAN, 1.0)],
        };
        assert!(scatter("s", "x", "y", &[g]).unwrap().contains("</svg>"));
    }
}
