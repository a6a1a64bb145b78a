//! Figures with plotters, as PNG and SVG: success rates with Wilson intervals, box
//! plots of time and swing, the swing of one typical episode per planner, and the lift
//! paths seen from above and from the side with the scene drawn (the paper's Figs 4-7).

use std::path::Path;
use std::sync::Once;

use crane_core::{Scenario, SceneKind};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::error::BenchError;
use crate::metrics::{EpisodeRecord, Summary, quartiles};

/// Registers the embedded DejaVu Sans as plotters' "sans-serif" (once per process).
pub fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

pub(crate) fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// A figure that plotters or the PNG encoder could not make: their message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct PlotError(pub String);

/// What a drawing function returns.
pub type PlotResult = Result<(), PlotError>;

pub(crate) fn err<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError(format!("{e:?}"))
}

/// Renders `draw` to `<stem>.png` and `<stem>.svg` in memory; returns (path, bytes).
pub fn render(
    dir: &Path,
    stem: &str,
    size: (u32, u32),
    draw: &dyn Fn(&DrawingArea<BitMapBackend, Shift>) -> PlotResult,
    draw_svg: &dyn Fn(&DrawingArea<SVGBackend, Shift>) -> PlotResult,
) -> Result<Vec<(std::path::PathBuf, Vec<u8>)>, BenchError> {
    render_both(dir, stem, size, draw, draw_svg).map_err(|source| BenchError::Plot {
        figure: stem.to_string(),
        source,
    })
}

fn render_both(
    dir: &Path,
    stem: &str,
    size: (u32, u32),
    draw: &dyn Fn(&DrawingArea<BitMapBackend, Shift>) -> PlotResult,
    draw_svg: &dyn Fn(&DrawingArea<SVGBackend, Shift>) -> PlotResult,
) -> Result<Vec<(std::path::PathBuf, Vec<u8>)>, PlotError> {
    register_fonts();
    let mut rgb = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let area = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        area.fill(&WHITE).map_err(err)?;
        draw(&area)?;
        area.present().map_err(err)?;
    }
    let png = encode_png(&rgb, size)?;
    let mut svg = String::new();
    {
        let area = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        area.fill(&WHITE).map_err(err)?;
        draw_svg(&area)?;
        area.present().map_err(err)?;
    }
    Ok(vec![
        (dir.join(format!("{stem}.png")), png),
        (dir.join(format!("{stem}.svg")), svg.into_bytes()),
    ])
}

fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, PlotError> {
    let img = image::RgbImage::from_raw(w, h, rgb.to_vec()).ok_or_else(|| {
        PlotError(format!(
            "an RGB buffer of {} bytes is not {w}x{h}",
            rgb.len()
        ))
    })?;
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .map_err(err)?;
    Ok(out.into_inner())
}

/// Success rate per planner and scenario with the summaries' 95 % intervals, titled `title`;
/// `reference` values (planner, scenario, rate) are drawn as black bars across.
pub fn success<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &[Summary],
    title: &str,
    reference: &[(String, String, f64)],
) -> PlotResult {
    let scenarios = unique(s.iter().map(|x| x.scenario.as_str()));
    let planners = unique(s.iter().map(|x| x.planner.as_str()));
    let mut chart = grouped_chart(area, title, &scenarios, 1.3, "success rate")?;
    let width = 0.8 / planners.len().max(1) as f64;
    for (pi, p) in planners.iter().enumerate() {
        let c = colour(pi);
        let bars: Vec<&Summary> = s.iter().filter(|x| x.planner == *p).collect();
        let series = bars.iter().filter_map(|b| {
            let g = scenarios.iter().position(|x| *x == b.scenario)? as f64;
            let x0 = g + 0.1 + width * pi as f64;
            Some(Rectangle::new(
                [(x0, 0.0), (x0 + width * 0.9, b.success_rate)],
                c.filled(),
            ))
        });
        chart
            .draw_series(series)
            .map_err(err)?
            .label(*p)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], c.filled()));
        let whiskers = bars.iter().filter_map(|b| {
            let g = scenarios.iter().position(|x| *x == b.scenario)? as f64;
            let xm = g + 0.1 + width * (pi as f64 + 0.45);
            Some(PathElement::new(
                vec![(xm, b.success_ci_low), (xm, b.success_ci_high)],
                BLACK.stroke_width(2),
            ))
        });
        chart.draw_series(whiskers).map_err(err)?;
        // The reference value of this planner (the paper's), a black bar across its own.
        let marks = reference
            .iter()
            .filter(|(rp, _, _)| rp == p)
            .filter_map(|(_, sc, v)| {
                let g = scenarios.iter().position(|x| x == sc)? as f64;
                let x0 = g + 0.1 + width * pi as f64;
                Some(PathElement::new(
                    vec![(x0 - width * 0.1, *v), (x0 + width, *v)],
                    BLACK.stroke_width(4),
                ))
            })
            .collect::<Vec<_>>();
        if !marks.is_empty() {
            chart.draw_series(marks).map_err(err)?;
        }
    }
    if !reference.is_empty() {
        chart
            .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
            .map_err(err)?
            .label("the paper's value")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], BLACK.stroke_width(4)));
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

fn legend<'a, DB: DrawingBackend + 'a, X: Ranged, Y: Ranged>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    position: SeriesLabelPosition,
) -> PlotResult {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(position)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(err)
}

/// A chart with one unit-wide group per scenario on the x axis, labelled at the
/// groups' centres, and `0..ymax` on the y axis.
fn grouped_chart<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    scenarios: &[&str],
    ymax: f64,
    y_desc: &str,
) -> Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>, PlotError> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 24))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..scenarios.len().max(1) as f64, 0.0..ymax)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(scenarios.len().max(1) * 2 + 1)
        .x_label_formatter(&|x| group_label(scenarios, *x))
        .y_desc(y_desc)
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// The scenario name at the centre of its group on the x axis (groups are unit wide).
fn group_label(scenarios: &[&str], x: f64) -> String {
    let i = x.floor() as usize;
    if (x - x.floor() - 0.5).abs() < 1e-6 && i < scenarios.len() {
        scenarios[i].to_string()
    } else {
        String::new()
    }
}

fn unique<'a>(it: impl Iterator<Item = &'a str>) -> Vec<&'a str> {
    let mut v: Vec<&str> = Vec::new();
    for x in it {
        if !v.contains(&x) {
            v.push(x);
        }
    }
    v
}

/// Box plots (quartiles, whiskers at the extremes) of a metric over successful
/// episodes, one box per (scenario, planner).
pub fn boxes<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    records: &[EpisodeRecord],
    title: &str,
    y_desc: &str,
    metric: fn(&EpisodeRecord) -> f64,
) -> PlotResult {
    let scenarios = unique(records.iter().map(|r| r.scenario.as_str()));
    let planners = unique(records.iter().map(|r| r.planner.as_str()));
    let ok: Vec<&EpisodeRecord> = records.iter().filter(|r| r.success()).collect();
    let ymax = ok.iter().map(|r| metric(r)).fold(0.0, f64::max).max(1e-3) * 1.1;
    let mut chart = grouped_chart(area, title, &scenarios, ymax, y_desc)?;
    let width = 0.8 / planners.len().max(1) as f64;
    for (pi, p) in planners.iter().enumerate() {
        let c = colour(pi);
        let mut shapes: Vec<PathElement<(f64, f64)>> = Vec::new();
        let mut rects = Vec::new();
        for (g, sc) in scenarios.iter().enumerate() {
            let xs: Vec<f64> = ok
                .iter()
                .filter(|r| r.planner == *p && r.scenario == *sc)
                .map(|r| metric(r))
                .collect();
            if xs.is_empty() {
                continue;
            }
            let [med, q1, q3] = quartiles(&xs);
            let lo = xs.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let x0 = g as f64 + 0.1 + width * pi as f64;
            let (x1, xm) = (x0 + width * 0.85, x0 + width * 0.425);
            rects.push(Rectangle::new([(x0, q1), (x1, q3)], c.mix(0.35).filled()));
            rects.push(Rectangle::new([(x0, q1), (x1, q3)], c.stroke_width(2)));
            shapes.push(PathElement::new(
                vec![(x0, med), (x1, med)],
                BLACK.stroke_width(2),
            ));
            shapes.push(PathElement::new(
                vec![(xm, q3), (xm, hi)],
                c.stroke_width(1),
            ));
            shapes.push(PathElement::new(
                vec![(xm, q1), (xm, lo)],
                c.stroke_width(1),
            ));
        }
        chart
            .draw_series(rects)
            .map_err(err)?
            .label(*p)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], c.filled()));
        chart.draw_series(shapes).map_err(err)?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

/// The typical episode of a planner: the successful one with the median time, else the
/// first.
pub fn typical<'a>(records: &[&'a EpisodeRecord]) -> Option<&'a EpisodeRecord> {
    let mut ok: Vec<&&EpisodeRecord> = records.iter().filter(|r| r.success()).collect();
    ok.sort_by(|a, b| {
        a.metrics
            .time_s
            .total_cmp(&b.metrics.time_s)
            .then(a.episode.cmp(&b.episode))
    });
    ok.get(ok.len() / 2)
        .map(|r| **r)
        .or_else(|| records.first().copied())
}

/// Swing angle over time of one typical episode per planner, for one scenario.
pub fn swing_trace<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scenario: &Scenario,
    records: &[EpisodeRecord],
) -> PlotResult {
    let planners = unique(records.iter().map(|r| r.planner.as_str()));
    let picks: Vec<(usize, &EpisodeRecord)> = planners
        .iter()
        .enumerate()
        .filter_map(|(i, p)| {
            let mine: Vec<&EpisodeRecord> = records.iter().filter(|r| r.planner == *p).collect();
            typical(&mine).map(|r| (i, r))
        })
        .collect();
    let tmax = picks
        .iter()
        .flat_map(|(_, r)| r.trace.last().map(|t| t.time_s))
        .fold(1.0, f64::max);
    let ymax = picks
        .iter()
        .flat_map(|(_, r)| r.trace.iter().map(|t| t.swing_deg))
        .fold(scenario.limits.theta_thr_deg, f64::max)
        * 1.05;
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "Swing angle, typical episode per planner: {}",
                scenario.name
            ),
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..tmax, 0.0..ymax)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("swing (deg)")
        .draw()
        .map_err(err)?;
    let thr = scenario.limits.theta_thr_deg;
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(0.0, thr), (tmax, thr)],
            RED.stroke_width(1),
        )))
        .map_err(err)?
        .label("theta_thr")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], RED.stroke_width(1)));
    for (i, r) in picks {
        let c = colour(i);
        chart
            .draw_series(LineSeries::new(
                r.trace.iter().map(|t| (t.time_s, t.swing_deg)),
                c.stroke_width(2),
            ))
            .map_err(err)?
            .label(format!(
                "{} (episode {}, {})",
                r.planner, r.episode, r.outcome
            ))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], c.stroke_width(2)));
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

/// Which projection of the lift paths to draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// From above: x (horizontal) and y (vertical).
    Top,
    /// From the side, looking along x: y (horizontal) and z (vertical).
    Side,
}

/// The payload paths of every episode, coloured by planner, over the scene's outlines
/// (axis-aligned boxes of obstacles, environment and truck) and the target region.
pub fn paths<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scenario: &Scenario,
    records: &[EpisodeRecord],
    view: View,
) -> PlotResult {
    let proj = |p: glamx::DVec3| match view {
        View::Top => (p.x, p.y),
        View::Side => (p.y, p.z),
    };
    let items: Vec<_> = scenario
        .scene
        .items
        .iter()
        .filter(|i| i.kind != SceneKind::Ground && i.name != "scanned_ground")
        .map(|i| (i, i.shape.compute_aabb(&i.pose)))
        .collect();
    let mut lo = (f64::INFINITY, f64::INFINITY);
    let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    let mut grow = |p: (f64, f64)| {
        lo = (lo.0.min(p.0), lo.1.min(p.1));
        hi = (hi.0.max(p.0), hi.1.max(p.1));
    };
    for (_, bb) in &items {
        grow(proj(bb.mins.as_dvec3()));
        grow(proj(bb.maxs.as_dvec3()));
    }
    for r in records {
        for t in &r.trace {
            grow(proj(t.payload));
        }
    }
    grow(proj(scenario.payload.start));
    if view == View::Side {
        lo.1 = lo.1.min(0.0);
    }
    let pad = 0.5;
    let (title, xd, yd) = match view {
        View::Top => ("from above", "x (m)", "y (m)"),
        View::Side => ("from the side", "y (m)", "z (m)"),
    };
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("Lift paths {title}: {}", scenario.name),
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d((lo.0 - pad)..(hi.0 + pad), (lo.1 - pad)..(hi.1 + pad))
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(xd)
        .y_desc(yd)
        .draw()
        .map_err(err)?;
    for (item, bb) in &items {
        let (a, b) = (proj(bb.mins.as_dvec3()), proj(bb.maxs.as_dvec3()));
        let fill = match item.kind {
            SceneKind::Truck => RGBColor(170, 170, 170),
            SceneKind::Obstacle => RGBColor(160, 100, 50),
            _ => RGBColor(210, 180, 140),
        };
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [a, b],
                fill.mix(0.6).filled(),
            )))
            .map_err(err)?;
    }
    let t = &scenario.target;
    let (tlo, thi) = (
        t.center - glamx::DVec3::new(t.half_extents[0], t.half_extents[1], 0.0),
        t.center + glamx::DVec3::new(t.half_extents[0], t.half_extents[1], 0.0),
    );
    let (a, b) = (proj(tlo), proj(thi));
    let region = if view == View::Side {
        [(a.0, a.1 - 0.05), (b.0, b.1 + 0.05)]
    } else {
        [a, b]
    };
    chart
        .draw_series(std::iter::once(Rectangle::new(region, RED.stroke_width(2))))
        .map_err(err)?
        .label("target region")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], RED.stroke_width(2)));
    // Paths drawn to a tenth of a pixel's worth of the axes (a 1000-pixel figure):
    // the figure is the same, its SVG a fraction of the size.
    let tol = 1e-4 * ((hi.0 - lo.0).max(hi.1 - lo.1) + 2.0 * pad);
    let planners = unique(records.iter().map(|r| r.planner.as_str()));
    for (pi, p) in planners.iter().enumerate() {
        let c = colour(pi);
        let mut first = true;
        for r in records.iter().filter(|r| r.planner == *p) {
            let pts: Vec<(f64, f64)> = r.trace.iter().map(|t| proj(t.payload)).collect();
            let s = chart
                .draw_series(LineSeries::new(
                    simplify(&pts, tol),
                    c.mix(0.55).stroke_width(1),
                ))
                .map_err(err)?;
            if first {
                s.label(*p).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 14, y)], c.stroke_width(2))
                });
                first = false;
            }
        }
    }
    let start = proj(scenario.payload.start);
    chart
        .draw_series(std::iter::once(Circle::new(start, 5, BLACK.filled())))
        .map_err(err)?
        .label("start")
        .legend(|(x, y)| Circle::new((x + 6, y), 4, BLACK.filled()));
    legend(&mut chart, SeriesLabelPosition::UpperLeft)
}

/// The points of the polyline `pts` that stay within `tol` of it (Ramer-Douglas-Peucker):
/// every dropped point lies within `tol` of the segment drawn in its place.
pub fn simplify(pts: &[(f64, f64)], tol: f64) -> Vec<(f64, f64)> {
    if pts.len() < 3 {
        return pts.to_vec();
    }
    let mut keep = vec![false; pts.len()];
    keep[0] = true;
    keep[pts.len() - 1] = true;
    let mut spans = vec![(0, pts.len() - 1)];
    while let Some((a, b)) = spans.pop() {
        let (p, q) = (pts[a], pts[b]);
        let (dx, dy) = (q.0 - p.0, q.1 - p.1);
        let len2 = dx * dx + dy * dy;
        let dist = |r: (f64, f64)| {
            let t = if len2 > 0.0 {
                (((r.0 - p.0) * dx + (r.1 - p.1) * dy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (r.0 - p.0 - t * dx).hypot(r.1 - p.1 - t * dy)
        };
        let far = (a + 1..b)
            .map(|i| (i, dist(pts[i])))
            .max_by(|x, y| x.1.total_cmp(&y.1));
        if let Some((i, d)) = far
            && d > tol
        {
            keep[i] = true;
            spans.push((a, i));
            spans.push((i, b));
        }
    }
    pts.iter()
        .zip(keep)
        .filter_map(|(p, k)| k.then_some(*p))
        .collect()
}

/// One training run's learning curve: (steps, value) points, labelled; the runs of one
/// `group` (a model's training seeds) share a colour, and the group's first run carries
/// its legend entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// The group it belongs to.
    pub group: String,
    /// Its label in the legend.
    pub label: String,
    /// (steps, value).
    pub points: Vec<(f64, f64)>,
}

/// A labelled curve over several runs: (x, mean, first quartile, third quartile).
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    /// The legend's label.
    pub label: String,
    /// The points, in x order.
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// A chart of values against environment steps, its axes fitted to `pts` (5 % of
/// padding in y; 0 to 1 without finite values), titled `title` at `font` points.
fn steps_chart<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    font: u32,
    y_desc: &str,
    pts: impl Iterator<Item = (f64, f64)>,
) -> Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>, PlotError> {
    let (mut x1, mut y0, mut y1) = (1.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for (x, y) in pts {
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !(y0.is_finite() && y1.is_finite()) {
        (y0, y1) = (0.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.05).max(1e-3);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", font))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x1, (y0 - pad)..(y1 + pad))
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("environment steps")
        .y_desc(y_desc)
        .x_label_formatter(&|x| format!("{:.0}k", x / 1e3))
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// Curves over several runs (training seeds): each band's mean as a line and its
/// interquartile range shaded, one colour and legend entry per band.
pub fn band_curves<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    bands: &[Band],
    title: &str,
    y_desc: &str,
) -> PlotResult {
    let pts = bands
        .iter()
        .flat_map(|b| b.points.iter())
        .flat_map(|&(x, m, lo, hi)| [(x, m), (x, lo), (x, hi)]);
    let mut chart = steps_chart(area, title, 20, y_desc, pts)?;
    for (i, b) in bands.iter().enumerate() {
        let c = colour(i);
        let outline: Vec<(f64, f64)> = b
            .points
            .iter()
            .map(|p| (p.0, p.3))
            .chain(b.points.iter().rev().map(|p| (p.0, p.2)))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(outline, c.mix(0.2).filled())))
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                b.points.iter().map(|p| (p.0, p.1)),
                c.stroke_width(2),
            ))
            .map_err(err)?
            .label(b.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], c.stroke_width(2)));
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight)
}

/// Learning curves (the paper's Figure 3): one line per training run, value against
/// environment steps, the runs of a group in one colour (see [`Curve`]).
pub fn learning_curves<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    curves: &[Curve],
    title: &str,
    y_desc: &str,
) -> PlotResult {
    let pts = curves.iter().flat_map(|c| c.points.iter().copied());
    let mut chart = steps_chart(area, title, 24, y_desc, pts)?;
    let groups = unique(curves.iter().map(|c| c.group.as_str()));
    for (k, curve) in curves.iter().enumerate() {
        let gi = groups.iter().position(|x| *x == curve.group).unwrap_or(0);
        let c = colour(gi);
        let main = curves[..k].iter().all(|o| o.group != curve.group);
        let style = if main {
            c.stroke_width(2)
        } else {
            c.mix(0.35).stroke_width(1)
        };
        let s = chart
            .draw_series(LineSeries::new(curve.points.iter().copied(), style))
            .map_err(err)?;
        if main {
            s.label(curve.label.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 14, y)], c.stroke_width(2))
            });
        }
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight)
}

/// A sweep's lines: each band's value against the swept field (its points' x) with the
/// band (interval or quartiles) shaded, one colour and legend entry per band; with
/// `labels`, x is the index of a value that is not a number and is labelled with it.
pub fn sweep_lines<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    bands: &[Band],
    title: &str,
    x_desc: &str,
    y_desc: &str,
    labels: Option<&[String]>,
) -> PlotResult {
    let pts: Vec<(f64, f64)> = bands
        .iter()
        .flat_map(|b| b.points.iter())
        .flat_map(|&(x, m, lo, hi)| [(x, m), (x, lo), (x, hi)])
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    let fit = |v: &mut dyn Iterator<Item = f64>| {
        v.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(x), hi.max(x))
        })
    };
    let (mut x0, mut x1) = fit(&mut pts.iter().map(|p| p.0));
    let (mut y0, mut y1) = fit(&mut pts.iter().map(|p| p.1));
    if !(x0.is_finite() && x1.is_finite()) {
        (x0, x1) = (0.0, 1.0);
    }
    if !(y0.is_finite() && y1.is_finite()) {
        (y0, y1) = (0.0, 1.0);
    }
    let xpad = ((x1 - x0) * 0.05).max(0.5 * f64::from(u8::from(x1 == x0)) + 1e-3);
    let ypad = ((y1 - y0) * 0.05).max(1e-3);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d((x0 - xpad)..(x1 + xpad), (y0 - ypad)..(y1 + ypad))
        .map_err(err)?;
    let label_of = |x: &f64| match labels {
        Some(l) => {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                l.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        }
        None => {
            let t = format!("{x:.3}");
            let t = t.trim_end_matches('0').trim_end_matches('.');
            if t == "-0" { "0".into() } else { t.to_string() }
        }
    };
    let n_labels = labels.map_or(10, |l| l.len().max(2));
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(n_labels)
        .x_label_formatter(&label_of)
        .draw()
        .map_err(err)?;
    for (i, b) in bands.iter().enumerate() {
        let c = colour(i);
        let finite: Vec<&(f64, f64, f64, f64)> = b
            .points
            .iter()
            .filter(|p| p.1.is_finite() && p.2.is_finite() && p.3.is_finite())
            .collect();
        if finite.len() > 1 {
            let outline: Vec<(f64, f64)> = finite
                .iter()
                .map(|p| (p.0, p.3))
                .chain(finite.iter().rev().map(|p| (p.0, p.2)))
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(outline, c.mix(0.15).filled())))
                .map_err(err)?;
        }
        chart
            .draw_series(
                finite
                    .iter()
                    .map(|p| PathElement::new(vec![(p.0, p.2), (p.0, p.3)], c.stroke_width(1))),
            )
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                finite.iter().map(|p| (p.0, p.1)),
                c.stroke_width(2),
            ))
            .map_err(err)?
            .label(b.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], c.stroke_width(2)));
        chart
            .draw_series(
                finite
                    .iter()
                    .map(|p| Circle::new((p.0, p.1), 3, c.filled())),
            )
            .map_err(err)?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperRight)
}

#[cfg(test)]
mod tests {
    use super::simplify;

    #[test]
    fn simplify_keeps_the_shape_within_the_tolerance() {
        // A densely sampled quarter circle of radius 10 and a straight run.
        let mut pts: Vec<(f64, f64)> = (0..=500)
            .map(|k| {
                let a = std::f64::consts::FRAC_PI_2 * f64::from(k) / 500.0;
                (10.0 * a.cos(), 10.0 * a.sin())
            })
            .collect();
        pts.extend((1..=200).map(|k| (-0.05 * f64::from(k), 10.0)));
        let tol = 0.01;
        let kept = simplify(&pts, tol);
        assert!(
            kept.len() < pts.len() / 10,
            "{} of {}",
            kept.len(),
            pts.len()
        );
        assert_eq!(kept.first(), pts.first());
        assert_eq!(kept.last(), pts.last());
        // Every original point lies within tol of the simplified polyline.
        let seg = |p: (f64, f64), a: (f64, f64), b: (f64, f64)| {
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let t = (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
            (p.0 - a.0 - t * dx).hypot(p.1 - a.1 - t * dy)
        };
        for p in &pts {
            let d = kept
                .windows(2)
                .map(|w| seg(*p, w[0], w[1]))
                .fold(f64::INFINITY, f64::min);
            assert!(d <= tol + 1e-12, "{p:?} is {d} away");
        }
        assert_eq!(simplify(&pts[..2], tol), pts[..2].to_vec());
    }
}
