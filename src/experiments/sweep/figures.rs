//! A sweep's figures: each metric against each swept key, one line per scheme (and per combination of the
//! other keys' values), the mean over the seeds' completed runs with their min–max spread as a bar, and a
//! red × at the top of the plot where runs diverged or failed. SVG files under `plots/`, and `index.html`
//! showing them all.

use super::{Grid, Row};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The metrics drawn: (column, axis label). `delivery` is delivered / offered.
const METRICS: &[(&str, &str)] = &[
    ("j_x", "J_x"),
    ("j_x_s", "J_x^s"),
    ("j_u", "J_u"),
    ("final_error", "final position error [m]"),
    ("delivery", "shares delivered / offered"),
];

/// (mean, min, max) of a point's finite values.
pub type Spread = (f64, f64, f64);

/// One line of a figure: its label and, per x position, (mean, min, max) of the finite values and the
/// number of runs that did not complete.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Scheme (and the other keys' values).
    pub label: String,
    /// Per x position: (x, Some((mean, min, max)) or None, runs not completed).
    pub points: Vec<(f64, Option<Spread>, usize)>,
}

fn value(row: &Row, metric: &str) -> Option<f64> {
    match metric {
        "delivery" => {
            let (o, d) = (row.metric("offered")?, row.metric("delivered")?);
            (o > 0.0).then(|| d / o)
        }
        m => row.metric(m),
    }
    .filter(|v| v.is_finite())
}

/// The x position of each value of axis `a`: the number itself when every value is one, else its index.
pub fn positions(grid: &Grid, a: usize) -> (Vec<f64>, bool) {
    let vals = &grid.axes[a].values;
    let nums: Option<Vec<f64>> = vals.iter().map(|v| v.parse::<f64>().ok().filter(|x| x.is_finite())).collect();
    match nums {
        Some(n) => (n, true),
        None => ((0..vals.len()).map(|i| i as f64).collect(), false),
    }
}

/// The series of `metric` against axis `a`.
pub fn series(grid: &Grid, rows: &[Row], a: usize, metric: &str) -> Vec<Series> {
    let (xs, _) = positions(grid, a);
    // Group by scheme and the other axes' values, in the order the grid lists them.
    let mut groups: Vec<(String, Vec<String>)> = Vec::new();
    for p in grid.points() {
        let mut rest = p.values.clone();
        rest.remove(a);
        let g = (p.scheme.name().to_string(), rest);
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    groups
        .into_iter()
        .map(|(scheme, rest)| {
            let others: Vec<String> = grid
                .axes
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != a)
                .zip(&rest)
                .map(|((_, ax), v)| format!("{}={v}", ax.key))
                .collect();
            let label = if others.is_empty() { scheme.clone() } else { format!("{scheme}, {}", others.join(", ")) };
            let points = grid.axes[a]
                .values
                .iter()
                .zip(&xs)
                .map(|(v, &x)| {
                    let of_x: Vec<&Row> = rows
                        .iter()
                        .filter(|r| {
                            let mut rr = r.values.clone();
                            let here = rr.remove(a);
                            r.scheme == scheme && here == *v && rr == rest
                        })
                        .collect();
                    let bad = of_x.iter().filter(|r| r.status() != "completed").count();
                    let ok: Vec<f64> =
                        of_x.iter().filter(|r| r.status() == "completed").filter_map(|r| value(r, metric)).collect();
                    let stats = (!ok.is_empty()).then(|| {
                        let mean = ok.iter().sum::<f64>() / ok.len() as f64;
                        (
                            mean,
                            ok.iter().copied().fold(f64::INFINITY, f64::min),
                            ok.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                        )
                    });
                    (x, stats, bad)
                })
                .collect();
            Series { label, points }
        })
        .collect()
}

fn colour(i: usize) -> RGBColor {
    let (r, g, b) = Palette99::pick(i).rgb();
    RGBColor(r, g, b)
}

/// One figure as SVG text.
/// Why the sweep's figures could not be made.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// A figure could not be drawn (plotters' reason).
    #[error("drawing: {0}")]
    Draw(String),
    /// A file could not be written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

fn draw(grid: &Grid, a: usize, desc: &str, lines: &[Series]) -> Result<String, FigureError> {
    let (xs, numeric) = positions(grid, a);
    let finite: Vec<f64> =
        lines.iter().flat_map(|s| s.points.iter().filter_map(|p| p.1)).flat_map(|(m, lo, hi)| [m, lo, hi]).collect();
    let (lo, hi) = finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    // A wide positive range is drawn on log10, so one scheme's breakdown does not flatten the others.
    let log = lo > 0.0 && hi / lo > 100.0;
    let tf = |v: f64| if log { v.log10() } else { v };
    let (mut y0, mut y1) = if finite.is_empty() { (0.0, 1.0) } else { (tf(lo), tf(hi)) };
    if y1 - y0 < 1e-12 {
        (y0, y1) = (y0 - 0.5, y1 + 0.5);
    }
    let pad = 0.08 * (y1 - y0);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let (x0, x1) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let xpad = if x1 > x0 { 0.05 * (x1 - x0) } else { 0.5 };
    let (x0, x1) = (x0 - xpad, x1 + xpad);
    let key = &grid.axes[a].key;
    let labels = grid.axes[a].values.clone();
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, (900, 560)).into_drawing_area();
        let e = |e: DrawingAreaErrorKind<std::io::Error>| FigureError::Draw(e.to_string());
        root.fill(&WHITE).map_err(e)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{desc} against {key}"), ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(e)?;
        let decimals = decimals(&labels);
        let fmt_x = move |x: &f64| {
            if numeric {
                tick_label(*x, decimals)
            } else {
                let i = x.round();
                if (x - i).abs() < 1e-6 && i >= 0.0 {
                    labels.get(i as usize).cloned().unwrap_or_default()
                } else {
                    String::new()
                }
            }
        };
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(key.as_str())
            .y_desc(if log { format!("log10 {desc}") } else { desc.to_string() })
            .x_label_formatter(&fmt_x)
            .axis_desc_style(("sans-serif", 16))
            .label_style(("sans-serif", 13))
            .light_line_style(WHITE.mix(0.0))
            .bold_line_style(BLACK.mix(0.12));
        if !numeric {
            mesh.x_labels(xs.len().max(2));
        }
        mesh.draw().map_err(e)?;
        for (i, s) in lines.iter().enumerate() {
            let c = colour(i);
            let pts: Vec<(f64, f64)> =
                s.points.iter().filter_map(|(x, st, _)| st.map(|(m, _, _)| (*x, tf(m)))).collect();
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
                .map_err(e)?
                .label(s.label.as_str())
                .legend(move |(lx, ly)| PathElement::new(vec![(lx, ly), (lx + 24, ly)], c.stroke_width(2)));
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled()))).map_err(e)?;
            chart
                .draw_series(s.points.iter().filter_map(|(x, st, _)| {
                    st.map(|(_, lo, hi)| PathElement::new(vec![(*x, tf(lo)), (*x, tf(hi))], c.stroke_width(1)))
                }))
                .map_err(e)?;
            let top = y1 - pad / 2.0;
            chart
                .draw_series(
                    s.points.iter().filter(|p| p.2 > 0).map(|(x, _, _)| Cross::new((*x, top), 6, RED.stroke_width(2))),
                )
                .map_err(e)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font(("sans-serif", 12))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .draw()
            .map_err(e)?;
        root.present().map_err(e)?;
    }
    Ok(buf)
}

/// Writes `plots/<metric>-vs-<key>.svg` for every metric and swept key, and `index.html`; returns the
/// paths. A sweep without `--set` has no key to draw against: only the page (with the table) is written.
pub fn write_all(out: &Path, grid: &Grid, rows: &[Row]) -> Result<Vec<PathBuf>, FigureError> {
    let dir = out.join("plots");
    std::fs::create_dir_all(&dir).map_err(|source| FigureError::Io { path: dir.clone(), source })?;
    let mut files = Vec::new();
    let mut html = String::from(
        "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>auvtb sweep</title>\
         <style>body{font-family:sans-serif;margin:2em}img{max-width:100%;border:1px solid #ddd;margin:.5em 0}\
         table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 6px}</style></head><body>\n",
    );
    html.push_str(&format!(
        "<h1>Sweep: {} runs</h1>\n<p>Schemes: {}. {}. Each point is the mean over the seeds' completed \
         runs; the bar spans their min and max; a red × marks a point where runs diverged or failed. Data: \
         <a href=\"results.csv\">results.csv</a>, <a href=\"sweep.json\">sweep.json</a>.</p>\n",
        rows.len(),
        grid.schemes.iter().map(|s| s.name()).collect::<Vec<_>>().join(", "),
        escape(&super::format_seeds(&grid.seeds))
    ));
    for (a, axis) in grid.axes.iter().enumerate() {
        html.push_str(&format!("<h2>against {}</h2>\n", escape(&axis.key)));
        for (metric, desc) in METRICS {
            let lines = series(grid, rows, a, metric);
            let svg = draw(grid, a, desc, &lines)?;
            let name = format!("{metric}-vs-{}.svg", axis.key.replace(['.', '/'], "_"));
            let path = dir.join(&name);
            crate::results::atomic::write_atomic(&path, svg.as_bytes())
                .map_err(|source| FigureError::Io { path: path.clone(), source })?;
            html.push_str(&format!("<img src=\"plots/{name}\" alt=\"{desc} against {}\">\n", escape(&axis.key)));
            files.push(path);
        }
    }
    html.push_str("<h2>Runs not completed</h2>\n<table><tr><th>scheme</th><th>seed</th>");
    for a in &grid.axes {
        html.push_str(&format!("<th>{}</th>", escape(&a.key)));
    }
    html.push_str("<th>status</th><th>error</th></tr>\n");
    for r in rows.iter().filter(|r| r.status() != "completed") {
        html.push_str(&format!("<tr><td>{}</td><td>{}</td>", escape(&r.scheme), r.seed));
        for v in &r.values {
            html.push_str(&format!("<td>{}</td>", escape(v)));
        }
        let err = r.metrics.last().map_or("", String::as_str);
        html.push_str(&format!("<td>{}</td><td>{}</td></tr>\n", escape(r.status()), escape(err)));
    }
    html.push_str("</table>\n</body></html>\n");
    let page = out.join("index.html");
    crate::results::atomic::write_atomic(&page, html.as_bytes())
        .map_err(|source| FigureError::Io { path: page.clone(), source })?;
    files.push(page);
    Ok(files)
}

/// The decimals the grid's values are written with: the most of any value that is a number (`0.1, 0.25`
/// → 2), 0 when none is.
pub fn decimals(values: &[String]) -> usize {
    values
        .iter()
        .filter_map(|v| v.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .map(|x| format!("{x}").split_once('.').map_or(0, |(_, d)| d.len()))
        .max()
        .unwrap_or(0)
}

/// A tick at `x` on a numeric axis whose values have `decimals` decimals: with those decimals when they
/// name the tick (0.30000000000000004 → `0.3`), else with as few more as do (a tick between grid values,
/// 0.25 on a grid of 0.1 steps → `0.25`).
pub fn tick_label(x: f64, decimals: usize) -> String {
    let scale = x.abs().max(1.0);
    let text = (decimals..decimals + 8)
        .map(|p| format!("{x:.p$}"))
        .find(|t| t.parse::<f64>().is_ok_and(|y| (y - x).abs() <= 1e-9 * scale))
        .unwrap_or_else(|| format!("{x}"));
    // -0.0 from a tick just below zero.
    match text.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        true => text.trim_start_matches('-').to_string(),
        false => text,
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}
