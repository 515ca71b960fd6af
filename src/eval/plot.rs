//! The two SVG plots of `tricut bench`, drawn with `plotters` (SVG backend; its built-in text
//! estimate lays out labels, the viewer draws them with its own font).
//!
//! - `time_vs_relmse.svg`: log-log, median time against relMSE, one curve per method per
//!   scene. Each method has its own hue (triplet blue, Jensen–Buhler orange, the reference's
//!   dashed time line grey), scenes differ by marker and shade, and every point is labelled
//!   with its ε or max_error (and light-cut error, `lc`). The triplet's line joins all its
//!   points; Jensen–Buhler's joins its fastest curve (`report::fastest_curve`). relMSE is
//!   clipped at [`RELMSE_FLOOR`] (hollow markers).
//! - `calibration.svg`: the triplet's ε (log) against the measured fraction of lit pixels
//!   within ε on [`CALIBRATION_FLOOR`, 1], one curve per scene, with a dashed line at each
//!   scene's α; a fraction below the floor sits on the bottom edge, hollow.
//!
//! - `time_vs_pixels.svg` (with `--sizes`): log-log, wall time per pixel (top) and the whole
//!   frame's wall time (bottom) against the pixel count, one line per method setting per scene
//!   (hue per method, shade per knob value, marker per scene).
//!
//! Points with a time ≤ 0 (which a log axis cannot show) are left out; the caption says how
//! many.

use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::report::fastest_curve;
use super::results::{BenchResults, CALIBRATION_FLOOR, RELMSE_FLOOR, Row};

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

/// The hue of a method in the run-time plot.
fn method_hue(method: &str) -> RGBColor {
    match method {
        "triplet" => RGBColor(31, 100, 200),
        "jensen-buhler" => RGBColor(230, 110, 0),
        "jensen-buhler-exact" => RGBColor(40, 150, 60),
        _ => RGBColor(100, 100, 100),
    }
}

/// Scene `k`'s shade of `hue`: the first scene full strength, later ones darker or lighter in
/// turn, so scenes stay apart within one method's hue.
fn shade(hue: RGBColor, k: usize) -> RGBColor {
    const MIX: [f64; 5] = [0.0, -0.35, 0.35, -0.6, 0.55];
    let m = MIX[k % MIX.len()];
    let ch = |c: u8| {
        let c = f64::from(c);
        (if m < 0.0 { c * (1.0 + m) } else { c + (255.0 - c) * m }).round() as u8
    };
    RGBColor(ch(hue.0), ch(hue.1), ch(hue.2))
}

/// A scene's marker at `p`: circle, triangle, cross in turn; hollow when `hollow`.
fn marker<DB: DrawingBackend>(
    p: (f64, f64),
    k: usize,
    c: RGBColor,
    hollow: bool,
) -> DynElement<'static, DB, (f64, f64)> {
    let style = if hollow { c.stroke_width(2) } else { c.filled() };
    match k % 3 {
        0 => Circle::new(p, 5, style).into_dyn(),
        1 => TriangleMarker::new(p, 6, style).into_dyn(),
        // A cross has no inside: a clipped one is drawn thin.
        _ => Cross::new(p, 5, c.stroke_width(if hollow { 1 } else { 2 })).into_dyn(),
    }
}

/// A setting as a point or legend label: `ε 0.02`, `0.5`, `0.5 · lc 0.02` (with the light-cut
/// error of jensen-buhler's light-cut variant), empty without a knob.
fn setting_label(method: &str, knob: Option<f64>, lightcut_error: Option<f64>) -> String {
    match (method, knob, lightcut_error) {
        ("triplet", Some(e), _) => format!("ε {e}"),
        (_, Some(v), Some(lc)) => format!("{v} · lc {lc}"),
        (_, Some(v), None) => format!("{v}"),
        _ => String::new(),
    }
}

/// A row's [`setting_label`].
fn knob_label(row: &Row) -> String {
    setting_label(row.method, row.knob, row.lightcut_error)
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

/// The coordinates of a log-log chart.
type LogLog = Cartesian2d<LogCoord<f64>, LogCoord<f64>>;

/// A log-log chart on `area` over `x` × `y`, with its caption, axis names and 12 labelled
/// ticks a side ([`tick_label`]), its mesh drawn.
fn log_log_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    (x_desc, y_desc): (&str, &str),
) -> Result<ChartContext<'a, DB, LogLog>, String> {
    let mut chart = ChartBuilder::on(area)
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
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&|v| tick_label(*v))
        .y_label_formatter(&|v| tick_label(*v))
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// One row of a legend drawn beside a chart: a short line (dashed or solid) at height `y`
/// and its label right of it.
fn legend_row<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    y: i32,
    (c, width, dashed): (RGBColor, u32, bool),
    label: String,
    font_size: u32,
) -> Result<(), String> {
    let line = vec![(8, y), (36, y)];
    if dashed {
        area.draw(&DashedPathElement::new(line, 5, 3, c.stroke_width(width)))
            .map_err(err)?;
    } else {
        area.draw(&PathElement::new(line, c.stroke_width(width))).map_err(err)?;
    }
    area.draw(&Text::new(label, (44, y - 6), ("sans-serif", font_size)))
        .map_err(err)
}

/// The SVG text of `time_vs_relmse.svg`.
///
/// # Errors
/// A message if plotters fails to lay the chart out.
pub fn time_vs_relmse(r: &BenchResults) -> Result<String, String> {
    let plotted = |row: &&Row| row.method != "reference" && row.time_median > 0.0 && !row.relmse.is_nan();
    let points = r.scenes.iter().flat_map(|s| s.rows.iter().filter(plotted));
    let (x0, x1) = log_range(points.clone().map(|row| row.relmse.max(RELMSE_FLOOR)));
    let x0 = x0.max(RELMSE_FLOOR / 1.25);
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
            format!("Run time against relMSE ({left_out} settings with time 0 not shown)")
        } else {
            format!("Run time against relMSE (clipped at {RELMSE_FLOOR:e}: hollow markers)")
        };
        let mut chart = log_log_chart(
            &root,
            &caption,
            (x0, x1),
            (y0, y1),
            ("relMSE (docs/design.md §6)", "median wall time (s)"),
        )?;
        // One hue per method, one shade and marker per scene; the reference a dashed line in
        // the scene's shade of grey. Legend rows: (label, colour, line width, dashed).
        let mut legend: Vec<(String, RGBColor, u32, bool)> = Vec::new();
        for (k, s) in r.scenes.iter().enumerate() {
            for method in ["triplet", "jensen-buhler"] {
                let c = shade(method_hue(method), k);
                let mut pts: Vec<(f64, f64, bool, String)> = s
                    .rows
                    .iter()
                    .filter(|row| row.method == method)
                    .filter(plotted)
                    .map(|row| {
                        (
                            row.relmse.max(RELMSE_FLOOR),
                            row.time_median,
                            row.relmse < RELMSE_FLOOR,
                            knob_label(row),
                        )
                    })
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let width = if method == "triplet" { 2 } else { 1 };
                // Jensen–Buhler's two knobs make a cloud of points: its line joins the fastest
                // curve through them (every point keeps its marker and label). The triplet's
                // one knob is a curve already, joined in ε order.
                let xy: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1)).collect();
                let line: Vec<(f64, f64)> = if method == "triplet" {
                    xy
                } else {
                    fastest_curve(&xy).iter().map(|&i| xy[i]).collect()
                };
                chart
                    .draw_series(LineSeries::new(line, c.stroke_width(width)))
                    .map_err(err)?;
                legend.push((format!("{}: {method}", s.name), c, width, false));
                chart
                    .draw_series(pts.iter().map(|p| marker((p.0, p.1), k, c, p.2)))
                    .map_err(err)?;
                chart
                    .draw_series(pts.iter().map(|p| {
                        EmptyElement::at((p.0, p.1))
                            + Text::new(p.3.clone(), (7, -14), ("sans-serif", 10).into_font().color(&c))
                    }))
                    .map_err(err)?;
            }
            let t = s.reference.seconds;
            if t > 0.0 {
                let c = shade(method_hue("reference"), k);
                chart
                    .draw_series(DashedLineSeries::new(vec![(x0, t), (x1, t)], 8, 5, c.stroke_width(2)))
                    .map_err(err)?;
                let cached = if s.reference.cached {
                    ", cached: not this run"
                } else {
                    ""
                };
                legend.push((format!("{}: reference {t:.3} s{cached}", s.name), c, 2, true));
            }
        }
        for (row, (label, c, width, dashed)) in legend.iter().enumerate() {
            let y = 60 + 18 * row as i32;
            legend_row(&legend_area, y, (*c, *width, *dashed), label.clone(), 12)?;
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
            .build_cartesian_2d((x0..x1).log_scale(), CALIBRATION_FLOOR..1.005)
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
                .filter_map(|row| Some((row.knob?, row.within_own?.max(CALIBRATION_FLOOR))))
                .collect();
            let below: Vec<bool> = s
                .rows
                .iter()
                .filter(|row| row.method == "triplet")
                .filter_map(|row| Some((row.knob?, row.within_own? < CALIBRATION_FLOOR)))
                .map(|(_, b)| b)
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
            let mut hollow: Vec<((f64, f64), bool)> = pts.iter().copied().zip(below).collect();
            hollow.sort_by(|a, b| a.0.0.total_cmp(&b.0.0));
            chart
                .draw_series(hollow.iter().map(|&(p, h)| marker(p, k, c, h)))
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

/// The SVG text of `time_vs_pixels.svg`: the resolution sweep's time per pixel and total time
/// against pixel count (see the module doc). Only the scene entries of the sweep are drawn.
///
/// # Errors
/// A message if plotters fails to lay the chart out.
pub fn time_vs_pixels(r: &BenchResults) -> Result<String, String> {
    const TALL: (u32, u32) = (1200, 1000);
    let entries: Vec<_> = r.scenes.iter().filter(|s| s.sweep_size.is_some()).collect();
    // Scenes by file, in first-seen order: one marker each.
    let mut files: Vec<&str> = Vec::new();
    for e in &entries {
        if !files.contains(&e.scene.as_str()) {
            files.push(&e.scene);
        }
    }
    let rows = || {
        entries
            .iter()
            .flat_map(|e| e.rows.iter())
            .filter(|row| row.time_median > 0.0)
    };
    let (x0, x1) = log_range(entries.iter().map(|e| f64::from(e.width) * f64::from(e.height)));
    let (p0, p1) = log_range(rows().map(|row| row.time_per_pixel_us));
    let (t0, t1) = log_range(rows().map(|row| row.time_median));
    // (label, colour, knob index) of each series, the same in both charts.
    // A series is one setting: the light-cut variant's second knob makes its own series too.
    let mut series: Vec<(usize, &str, Option<f64>, Option<f64>)> = Vec::new();
    for (k, file) in files.iter().enumerate() {
        for e in entries.iter().filter(|e| e.scene == *file) {
            for row in &e.rows {
                let s = (k, row.method, row.knob, row.lightcut_error);
                if !series.contains(&s) {
                    series.push(s);
                }
            }
        }
    }
    let knob_index = |method: &str, knob: Option<f64>| {
        let mut ks: Vec<f64> = series.iter().filter(|s| s.1 == method).filter_map(|s| s.2).collect();
        ks.sort_by(f64::total_cmp);
        ks.dedup();
        knob.and_then(|v| ks.iter().position(|x| *x == v)).unwrap_or(0)
    };
    let mut svg = String::new();
    {
        let whole = SVGBackend::with_string(&mut svg, TALL).into_drawing_area();
        whole.fill(&WHITE).map_err(err)?;
        let (charts, legend_area) = whole.split_horizontally(TALL.0 - LEGEND_WIDTH);
        let (top, bottom) = charts.split_vertically(TALL.1 / 2);
        for (area, (y0, y1), caption, y_desc, per_pixel) in [
            (
                &top,
                (p0, p1),
                "Time per pixel against pixel count",
                "wall time per pixel (µs)",
                true,
            ),
            (
                &bottom,
                (t0, t1),
                "Frame time against pixel count",
                "wall time (s)",
                false,
            ),
        ] {
            let mut chart = log_log_chart(area, caption, (x0, x1), (y0, y1), ("pixels (width × height)", y_desc))?;
            for &(k, method, knob, lc) in &series {
                let c = shade(method_hue(method), knob_index(method, knob));
                let mut pts: Vec<(f64, f64)> = entries
                    .iter()
                    .filter(|e| e.scene == files[k])
                    .flat_map(|e| {
                        let px = f64::from(e.width) * f64::from(e.height);
                        e.rows
                            .iter()
                            .filter(|row| {
                                row.method == method
                                    && row.knob == knob
                                    && row.lightcut_error == lc
                                    && row.time_median > 0.0
                            })
                            .map(move |row| {
                                (
                                    px,
                                    if per_pixel {
                                        row.time_per_pixel_us
                                    } else {
                                        row.time_median
                                    },
                                )
                            })
                    })
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let width = if method == "triplet" { 2 } else { 1 };
                if method == "reference" {
                    chart
                        .draw_series(DashedLineSeries::new(pts.clone(), 8, 5, c.stroke_width(2)))
                        .map_err(err)?;
                } else {
                    chart
                        .draw_series(LineSeries::new(pts.clone(), c.stroke_width(width)))
                        .map_err(err)?;
                }
                chart
                    .draw_series(pts.iter().map(|p| marker(*p, k, c, false)))
                    .map_err(err)?;
            }
        }
        for (row, &(k, method, knob, lc)) in series.iter().enumerate() {
            let c = shade(method_hue(method), knob_index(method, knob));
            let y = 60 + 16 * row as i32;
            let name = files[k]
                .rsplit('/')
                .next()
                .unwrap_or(files[k])
                .trim_end_matches(".toml");
            let knob = match setting_label(method, knob, lc) {
                l if l.is_empty() => l,
                l => format!(" {l}"),
            };
            legend_row(
                &legend_area,
                y,
                (c, 2, method == "reference"),
                format!("{name}: {method}{knob}"),
                11,
            )?;
        }
        whole.present().map_err(err)?;
    }
    Ok(svg)
}
