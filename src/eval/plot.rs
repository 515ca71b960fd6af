//! The two SVG plots of `tricut bench`, drawn with `plotters` (SVG backend; its built-in text
//! estimate lays out labels, the viewer draws them with its own font).
//!
//! - `time_vs_relmse.svg`: log-log, median time against relMSE, one curve per method per
//!   scene (one colour per scene: the triplet thick with dots, Jensen–Buhler thin with
//!   triangles), and each scene's reference time as a dashed horizontal line.
//! - `calibration.svg`: the triplet's ε (log) against the measured fraction of lit pixels
//!   within ε, one curve per scene, with a dashed line at each scene's α.
//!
//! Points that a log axis cannot show (relMSE or time ≤ 0: the reference itself, or a method
//! that reproduced it exactly) are left out; the caption says how many.

use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::bench::{BenchResults, Row};

const SIZE: (u32, u32) = (900, 600);
/// The run-time plot is wider: its legend (three entries a scene) stands right of the chart,
/// where it hides no curve (inside the chart it covered the triplet curves at ε ≤ 0.02).
const WIDE: (u32, u32) = (1200, 600);
/// Pixels right of the run-time chart kept for its legend.
const LEGEND_WIDTH: u32 = 320;

/// Series colours, one per scene; chosen to stay apart on white.
const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 100, 180),
    RGBColor(220, 100, 20),
    RGBColor(40, 150, 60),
    RGBColor(190, 40, 50),
    RGBColor(120, 80, 170),
    RGBColor(130, 90, 60),
    RGBColor(210, 90, 170),
    RGBColor(90, 90, 90),
];

fn colour(k: usize) -> RGBColor {
    COLOURS[k % COLOURS.len()]
}

/// A log axis range around positive `values`, widened to whole decades so that every axis has
/// at least two labelled decade ticks.
fn log_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| *v > 0.0 && v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return (1e-3, 1.0);
    }
    let a = 10f64.powf(lo.log10().floor());
    let b = 10f64.powf(hi.log10().ceil());
    let b = if b > a { b } else { 10.0 * a };
    // A little beyond the decades: plotters labels only the decades inside the range (and
    // 10^floor(log10 x) may round to just above one), and a point on the frame is half hidden.
    (a / 1.25, b * 1.25)
}

/// A tick label: plain decimals in [0.01, 10⁴), else one significant digit in scientific form.
fn tick_label(v: f64) -> String {
    if (1e-2..1e4).contains(&v) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.0e}")
    }
}

fn err(e: impl std::fmt::Debug) -> String {
    format!("cannot draw the plot: {e:?}")
}

/// The SVG text of `time_vs_relmse.svg`.
///
/// # Errors
/// A message if plotters fails to lay the chart out.
pub fn time_vs_relmse(r: &BenchResults) -> Result<String, String> {
    let plotted = |row: &&Row| row.method != "reference" && row.relmse > 0.0 && row.time_median > 0.0;
    let points = r.scenes.iter().flat_map(|s| s.rows.iter().filter(plotted));
    let (x0, x1) = log_range(points.clone().map(|row| row.relmse));
    let times = points
        .clone()
        .map(|row| row.time_median)
        .chain(r.scenes.iter().map(|s| s.reference.seconds));
    let (y0, y1) = log_range(times);
    let left_out = r
        .scenes
        .iter()
        .flat_map(|s| &s.rows)
        .filter(|row| row.method != "reference" && !plotted(row))
        .count();

    let mut svg = String::new();
    {
        let whole = SVGBackend::with_string(&mut svg, WIDE).into_drawing_area();
        whole.fill(&WHITE).map_err(err)?;
        let (root, legend_area) = whole.split_horizontally(WIDE.0 - LEGEND_WIDTH);
        let caption = if left_out > 0 {
            format!("Run time against relMSE ({left_out} settings with relMSE 0 not shown)")
        } else {
            "Run time against relMSE".to_string()
        };
        let mut chart = ChartBuilder::on(&root)
            .caption(caption, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_labels(12)
            .y_labels(12)
            .x_desc("relMSE (docs/design.md §6)")
            .y_desc("median wall time (s)")
            .x_label_formatter(&|v| tick_label(*v))
            .y_label_formatter(&|v| tick_label(*v))
            .draw()
            .map_err(err)?;
        // One colour per scene; the triplet is a thick line with dots, Jensen–Buhler a thin line
        // with triangles, the reference a dashed line. Legend rows: (label, colour, line width,
        // dashed).
        let mut legend: Vec<(String, RGBColor, u32, bool)> = Vec::new();
        for (k, s) in r.scenes.iter().enumerate() {
            let c = colour(k);
            for method in ["triplet", "jensen-buhler"] {
                let mut pts: Vec<(f64, f64)> = s
                    .rows
                    .iter()
                    .filter(|row| row.method == method)
                    .filter(plotted)
                    .map(|row| (row.relmse, row.time_median))
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let width = if method == "triplet" { 2 } else { 1 };
                chart
                    .draw_series(LineSeries::new(pts.clone(), c.stroke_width(width)))
                    .map_err(err)?;
                legend.push((format!("{}: {method}", s.name), c, width, false));
                if method == "triplet" {
                    chart
                        .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
                        .map_err(err)?;
                } else {
                    chart
                        .draw_series(pts.iter().map(|&p| TriangleMarker::new(p, 5, c.filled())))
                        .map_err(err)?;
                }
            }
            let t = s.reference.seconds;
            if t > 0.0 {
                chart
                    .draw_series(DashedLineSeries::new(vec![(x0, t), (x1, t)], 8, 5, c.stroke_width(2)))
                    .map_err(err)?;
                legend.push((format!("{}: reference {t:.3} s", s.name), c, 2, true));
            }
        }
        for (row, (label, c, width, dashed)) in legend.iter().enumerate() {
            let y = 60 + 18 * row as i32;
            let line = vec![(8, y), (36, y)];
            if *dashed {
                legend_area
                    .draw(&DashedPathElement::new(line, 5, 3, c.stroke_width(*width)))
                    .map_err(err)?;
            } else {
                legend_area
                    .draw(&PathElement::new(line, c.stroke_width(*width)))
                    .map_err(err)?;
            }
            legend_area
                .draw(&Text::new(label.clone(), (44, y - 6), ("sans-serif", 12)))
                .map_err(err)?;
        }
        whole.present().map_err(err)?;
    }
    Ok(svg)
}

/// The SVG text of `calibration.svg`.
///
/// # Errors
/// A message if plotters fails to lay the chart out.
pub fn calibration(r: &BenchResults) -> Result<String, String> {
    let eps = r
        .scenes
        .iter()
        .flat_map(|s| s.rows.iter().filter(|row| row.method == "triplet"))
        .filter_map(|row| row.knob);
    let (x0, x1) = log_range(eps);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Calibration: lit pixels within ε of the reference, triplet run at ε",
                ("sans-serif", 20),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d((x0..x1).log_scale(), 0.0..1.02)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_labels(12)
            .x_desc("ε (requested relative error)")
            .y_desc("fraction of lit pixels within ε")
            .x_label_formatter(&|v| tick_label(*v))
            .draw()
            .map_err(err)?;
        let mut alphas: Vec<f64> = Vec::new();
        for (k, s) in r.scenes.iter().enumerate() {
            let c = colour(k);
            let mut pts: Vec<(f64, f64)> = s
                .rows
                .iter()
                .filter(|row| row.method == "triplet")
                .filter_map(|row| Some((row.knob?, row.within_own?)))
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            if !alphas.contains(&s.alpha) {
                alphas.push(s.alpha);
            }
            if pts.is_empty() {
                continue;
            }
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(err)?
                .label(format!("{} (α = {})", s.name, s.alpha))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
                .map_err(err)?;
        }
        for a in alphas {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(x0, a), (x1, a)],
                    8,
                    5,
                    BLACK.stroke_width(1),
                ))
                .map_err(err)?
                .label(format!("α = {a}"))
                .legend(|(x, y)| DashedPathElement::new(vec![(x, y), (x + 20, y)], 5, 3, BLACK.stroke_width(1)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}
