//! SVG figures of a run: the thesis's figure set, drawn from a [`Recording`] with plotters' SVG backend.
//!
//! | file | signal | unit |
//! |---|---|---|
//! | `error_x.svg` | p_x − p_x^* | m |
//! | `error_y.svg` | p_y − p_y^* | m |
//! | `error_psi.svg` | ψ − ψ^*, wrapped to (−π, π] | rad |
//! | `error_surge.svg` | v_u − v_u^* | m/s |
//! | `thrust_x.svg` | τ_u command | N |
//! | `formation_xy.svg` | the XY map: each vehicle's true path p_y against p_x (solid) and its desired path (dashed), a dot where it ended | m |
//! | `links.svg` | the link timeline ([`links`]): deliveries and drops per directed link, and each link's data age | s |
//!
//! Every figure but the map has time [s] on the x axis and one line per vehicle, with a legend. The y range is taken
//! from the data with a small margin; a constant signal gets a range around its value. Non-finite samples
//! (a diverged run) are left out and break the line rather than being joined across.
//!
//! Text is emitted as SVG `<text>` elements, so no font files are needed (plotters' `ttf` feature stays
//! off); label widths used for layout are plotters' built-in estimate.
//!
//! The link timeline is drawn from the recording's link events, not from the samples, and only for runs
//! whose recording has them ([`links::write_links`]).

pub mod links;

use std::path::{Path, PathBuf};

use auv_plant::metrics::{Recording, Sample, wrap_angle};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// Why a plot could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The recording holds no samples.
    #[error("the recording holds no samples; nothing to plot")]
    EmptyRecording,
    /// The recording has samples but no vehicles.
    #[error("the recording has no vehicles; nothing to plot")]
    NoVehicles,
    /// A sample's team size differs from the first sample's.
    #[error("sample at t = {t} has {got} entries in `{field}`, expected {expected} vehicles")]
    Ragged {
        /// Time of the bad sample [s].
        t: f64,
        /// Which per-vehicle list is off (`truth`, `reference` or `command`).
        field: &'static str,
        /// Found.
        got: usize,
        /// Vehicles in the first sample.
        expected: usize,
    },
    /// The number of legend labels differs from the number of vehicles.
    #[error("{got} vehicle labels given for a recording of {expected} vehicles")]
    LabelCount {
        /// Labels given.
        got: usize,
        /// Vehicles in the recording.
        expected: usize,
    },
    /// The data spans a range that cannot be mapped onto an axis (overflows f64).
    #[error("{figure}: the data range [{lo}, {hi}] cannot be plotted")]
    Range {
        /// File name of the figure.
        figure: &'static str,
        /// Smallest finite value.
        lo: f64,
        /// Largest finite value.
        hi: f64,
    },
    /// The step period is not a positive finite number of seconds.
    #[error("T_s = {0} s: the step period must be positive and finite")]
    StepPeriod(f64),
    /// plotters failed while drawing.
    #[error("{figure}: drawing failed: {message}")]
    Draw {
        /// File name of the figure.
        figure: &'static str,
        /// plotters' error message.
        message: String,
    },
    /// Creating the directory or writing / renaming a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// Path that could not be written.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
}

/// One figure of the set.
struct Figure {
    file: &'static str,
    title: &'static str,
    y_desc: &'static str,
    /// Value of vehicle `i` at a sample; the caller guarantees `i` is in range for every list.
    value: fn(&Sample, usize) -> f64,
}

const FIGURES: [Figure; 5] = [
    Figure {
        file: "error_x.svg",
        title: "Tracking error in x",
        y_desc: "p_x − p_x* [m]",
        value: |s, i| s.truth[i][0] - s.reference[i][0],
    },
    Figure {
        file: "error_y.svg",
        title: "Tracking error in y",
        y_desc: "p_y − p_y* [m]",
        value: |s, i| s.truth[i][1] - s.reference[i][1],
    },
    Figure {
        file: "error_psi.svg",
        title: "Heading error",
        y_desc: "ψ − ψ* [rad]",
        value: |s, i| wrap_angle(s.truth[i][2] - s.reference[i][2]),
    },
    Figure {
        file: "error_surge.svg",
        title: "Surge velocity error",
        y_desc: "v_u − v_u* [m/s]",
        value: |s, i| s.truth[i][3] - s.reference[i][3],
    },
    Figure { file: "thrust_x.svg", title: "Surge thrust command", y_desc: "τ_u [N]", value: |s, i| s.command[i][0] },
];

const SIZE: (u32, u32) = (900, 540);

/// Tableau 10: distinct, colour-blind-friendly line colours; vehicles beyond ten fall back to Palette99.
const COLOURS: [RGBColor; 10] = [
    RGBColor(0x1F, 0x77, 0xB4),
    RGBColor(0xFF, 0x7F, 0x0E),
    RGBColor(0x2C, 0xA0, 0x2C),
    RGBColor(0xD6, 0x27, 0x28),
    RGBColor(0x94, 0x67, 0xBD),
    RGBColor(0x8C, 0x56, 0x4B),
    RGBColor(0xE3, 0x77, 0xC2),
    RGBColor(0x7F, 0x7F, 0x7F),
    RGBColor(0xBC, 0xBD, 0x22),
    RGBColor(0x17, 0xBE, 0xCF),
];

fn colour(i: usize) -> RGBColor {
    match COLOURS.get(i) {
        Some(&c) => c,
        None => {
            let (r, g, b) = Palette99::pick(i).rgb();
            RGBColor(r, g, b)
        }
    }
}

/// Writes the figure set into `dir` (created if missing) and returns the paths written.
///
/// `labels` name the vehicles in the legend, one per vehicle in recording order. Each file is written to
/// `<name>.tmp` and renamed into place, so a reader never sees a half-written figure.
pub fn write_figures(rec: &Recording, labels: &[String], dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let n = check(rec, labels)?;
    std::fs::create_dir_all(dir).map_err(|source| PlotError::Io { path: dir.to_path_buf(), source })?;
    let mut written = Vec::with_capacity(FIGURES.len());
    for fig in &FIGURES {
        let svg = render(fig, rec, n, labels)?;
        let path = dir.join(fig.file);
        write_atomic(&path, svg.as_bytes())?;
        written.push(path);
    }
    let path = dir.join(MAP_FILE);
    write_atomic(&path, render_map(rec, n, labels)?.as_bytes())?;
    written.push(path);
    Ok(written)
}

/// The XY map's file name.
pub const MAP_FILE: &str = "formation_xy.svg";

/// Widens the shorter of two axis ranges about its middle so that a metre is as long on both axes of a
/// plotting area `aspect` times wider than high.
fn equal_scale((x0, x1): (f64, f64), (y0, y1): (f64, f64), aspect: f64) -> ((f64, f64), (f64, f64)) {
    let (w, h) = (x1 - x0, y1 - y0);
    if w / h < aspect {
        let (mid, half) = (0.5 * (x0 + x1), 0.5 * h * aspect);
        ((mid - half, mid + half), (y0, y1))
    } else {
        let (mid, half) = (0.5 * (y0 + y1), 0.5 * w / aspect);
        ((x0, x1), (mid - half, mid + half))
    }
}

/// Draws the XY map into an SVG string.
fn render_map(rec: &Recording, n: usize, labels: &[String]) -> Result<String, PlotError> {
    let path_of = |i: usize, desired: bool| {
        segments(rec.samples.iter().map(|s| {
            let x = if desired { &s.reference[i] } else { &s.truth[i] };
            (x[0], x[1])
        }))
    };
    let truth: Vec<_> = (0..n).map(|i| path_of(i, false)).collect();
    let desired: Vec<_> = (0..n).map(|i| path_of(i, true)).collect();
    let all = || truth.iter().chain(&desired).flatten().flatten();
    let (x_lo, x_hi) = extent(all().map(|p| p.0)).unwrap_or((0.0, 0.0));
    let (y_lo, y_hi) = extent(all().map(|p| p.1)).unwrap_or((0.0, 0.0));
    let x = value_range(x_lo, x_hi).ok_or(PlotError::Range { figure: MAP_FILE, lo: x_lo, hi: x_hi })?;
    let y = value_range(y_lo, y_hi).ok_or(PlotError::Range { figure: MAP_FILE, lo: y_lo, hi: y_hi })?;
    // The plotting area is about (900 − 80 − 32) × (540 − 50 − 32 − 40) px.
    let (x, y) = equal_scale(x, y, 788.0 / 418.0);
    draw_map(&truth, &desired, labels, x, y).map_err(|e| PlotError::Draw { figure: MAP_FILE, message: e.to_string() })
}

fn draw_map(
    truth: &[Vec<Vec<(f64, f64)>>],
    desired: &[Vec<Vec<(f64, f64)>>],
    labels: &[String],
    x: (f64, f64),
    y: (f64, f64),
) -> DrawResult<String> {
    let text = ("Formation: true paths (solid), desired (dashed)", "p_x [m]", "p_y [m]");
    chart_svg(text, x, y, SeriesLabelPosition::UpperLeft, |chart| {
        for (i, ((segs, wanted), label)) in truth.iter().zip(desired).zip(labels).enumerate() {
            let c = colour(i);
            for seg in wanted {
                chart.draw_series(DashedLineSeries::new(seg.iter().copied(), 6, 4, c.mix(0.6).stroke_width(1)))?;
            }
            draw_path(chart, segs, label, c)?;
            if let Some(end) = segs.last().and_then(|s| s.last()) {
                chart.draw_series(std::iter::once(Circle::new(*end, 5, c.filled())))?;
            }
        }
        Ok(())
    })
}

type DrawResult<T> = Result<T, DrawingAreaErrorKind<std::io::Error>>;
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// One chart as an SVG string: the figures' common frame (size, caption, mesh, legend box) around what
/// `series` draws.
fn chart_svg(
    (title, x_desc, y_desc): (&str, &str, &str),
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    legend: SeriesLabelPosition,
    series: impl FnOnce(&mut Chart<'_, '_>) -> DrawResult<()>,
) -> DrawResult<String> {
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 24))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .axis_desc_style(("sans-serif", 18))
            .label_style(("sans-serif", 15))
            .light_line_style(WHITE.mix(0.0))
            .bold_line_style(BLACK.mix(0.12))
            .draw()?;
        series(&mut chart)?;
        chart
            .configure_series_labels()
            .position(legend)
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .draw()?;
        root.present()?;
    }
    Ok(buf)
}

/// One vehicle's line, in finite segments; the first carries the legend entry (a vehicle with no finite
/// data still gets one).
fn draw_path(chart: &mut Chart<'_, '_>, segs: &[Vec<(f64, f64)>], label: &str, c: RGBColor) -> DrawResult<()> {
    let first = segs.first().map(Vec::as_slice).unwrap_or(&[]);
    chart
        .draw_series(LineSeries::new(first.iter().copied(), c.stroke_width(2)))?
        .label(label)
        .legend(move |(lx, ly)| PathElement::new(vec![(lx, ly), (lx + 24, ly)], c.stroke_width(2)));
    for seg in segs.iter().skip(1) {
        chart.draw_series(LineSeries::new(seg.iter().copied(), c.stroke_width(2)))?;
    }
    Ok(())
}

/// Validates the recording against the labels and returns the team size.
fn check(rec: &Recording, labels: &[String]) -> Result<usize, PlotError> {
    let first = rec.samples.first().ok_or(PlotError::EmptyRecording)?;
    let n = first.truth.len();
    if n == 0 {
        return Err(PlotError::NoVehicles);
    }
    for s in &rec.samples {
        for (field, got) in [("truth", s.truth.len()), ("reference", s.reference.len()), ("command", s.command.len())] {
            if got != n {
                return Err(PlotError::Ragged { t: s.t, field, got, expected: n });
            }
        }
    }
    if labels.len() != n {
        return Err(PlotError::LabelCount { got: labels.len(), expected: n });
    }
    Ok(n)
}

/// Splits a vehicle's (t, value) series into runs of finite points.
fn segments(points: impl Iterator<Item = (f64, f64)>) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current = Vec::new();
    for (t, v) in points {
        if t.is_finite() && v.is_finite() {
            current.push((t, v));
        } else if !current.is_empty() {
            out.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

/// Smallest and largest of the values; `None` if there are none.
fn extent(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values.fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// Axis range for finite data in [lo, hi]: 5 % margin each side, or ±10 % of the value (at least ±0.1)
/// around a constant signal. `None` if the result overflows.
fn value_range(lo: f64, hi: f64) -> Option<(f64, f64)> {
    let span = hi - lo;
    let scale = lo.abs().max(hi.abs()).max(1.0);
    let (a, b) = if span <= 1e-9 * scale {
        let mid = 0.5 * (lo + hi);
        let pad = 0.1 * mid.abs().max(1.0);
        (mid - pad, mid + pad)
    } else {
        let pad = 0.05 * span;
        (lo - pad, hi + pad)
    };
    (a.is_finite() && b.is_finite() && (b - a).is_finite() && b > a).then_some((a, b))
}

/// Time axis range: the data span, or ±0.5 s around a single instant.
fn time_range(lo: f64, hi: f64) -> Option<(f64, f64)> {
    let (a, b) = if hi - lo <= 1e-9 * lo.abs().max(hi.abs()).max(1.0) { (lo - 0.5, hi + 0.5) } else { (lo, hi) };
    (a.is_finite() && b.is_finite() && (b - a).is_finite() && b > a).then_some((a, b))
}

/// Draws one figure into an SVG string.
fn render(fig: &Figure, rec: &Recording, n: usize, labels: &[String]) -> Result<String, PlotError> {
    let lines: Vec<Vec<Vec<(f64, f64)>>> =
        (0..n).map(|i| segments(rec.samples.iter().map(|s| (s.t, (fig.value)(s, i))))).collect();
    let finite = || lines.iter().flatten().flatten();
    let (t_lo, t_hi) = extent(finite().map(|p| p.0)).unwrap_or((0.0, 1.0));
    let (v_lo, v_hi) = extent(finite().map(|p| p.1)).unwrap_or((0.0, 0.0));
    let x = time_range(t_lo, t_hi).ok_or(PlotError::Range { figure: fig.file, lo: t_lo, hi: t_hi })?;
    let y = value_range(v_lo, v_hi).ok_or(PlotError::Range { figure: fig.file, lo: v_lo, hi: v_hi })?;
    draw(fig, &lines, labels, x, y).map_err(|e| PlotError::Draw { figure: fig.file, message: e.to_string() })
}

fn draw(
    fig: &Figure,
    lines: &[Vec<Vec<(f64, f64)>>],
    labels: &[String],
    x: (f64, f64),
    y: (f64, f64),
) -> DrawResult<String> {
    chart_svg((fig.title, "time [s]", fig.y_desc), x, y, SeriesLabelPosition::UpperRight, |chart| {
        for (i, (segs, label)) in lines.iter().zip(labels).enumerate() {
            draw_path(chart, segs, label, colour(i))?;
        }
        Ok(())
    })
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), PlotError> {
    crate::results::atomic::write_atomic(path, bytes)
        .map_err(|source| PlotError::Io { path: path.to_path_buf(), source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use auv_plant::model::{Input, State};

    /// A unique, empty scratch directory under the system temp dir.
    fn scratch(tag: &str) -> PathBuf {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
        let dir = std::env::temp_dir().join(format!(
            "auvtb-plots-{tag}-{}-{nanos}-{}",
            std::process::id(),
            NEXT.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// Two vehicles, 50 samples at 0.1 s: decaying errors, one heading across the ±π seam.
    fn recording() -> Recording {
        Recording {
            u_star: Input::new(170.0, 0.0, 0.0),
            samples: (0..50)
                .map(|k| {
                    let t = k as f64 * 0.1;
                    let d = (-t).exp();
                    Sample {
                        t,
                        truth: vec![
                            State::new(1.0 + 2.0 * d, -d, 3.1 + 0.1 * d, 1.0 + 0.3 * d, 0.0, 0.0),
                            State::new(-d, 0.5 * d, -0.2 * d, 1.0 - 0.1 * d, 0.0, 0.0),
                        ],
                        reference: vec![State::new(1.0, 0.0, -3.1, 1.0, 0.0, 0.0), State::zeros()],
                        command: vec![Input::new(170.0 + 20.0 * d, 0.0, 0.0), Input::new(170.0, 0.0, 0.0)],
                    }
                })
                .collect(),
        }
    }

    fn labels(n: usize) -> Vec<String> {
        (1..=n).map(|i| format!("AUV {i}")).collect()
    }

    /// Coordinate pairs of the longest polyline stroked in `colour`.
    fn longest_polyline(svg: &str, colour: &str) -> usize {
        svg.split("<polyline")
            .skip(1)
            .filter(|el| el.contains(&format!("stroke=\"{colour}\"")))
            .filter_map(|el| el.split("points=\"").nth(1).and_then(|p| p.split('"').next()))
            .map(|p| p.split_whitespace().count())
            .max()
            .unwrap_or(0)
    }

    #[test]
    fn writes_the_figure_set() {
        let dir = scratch("set");
        let paths = write_figures(&recording(), &labels(2), &dir).unwrap();
        let names: Vec<_> = paths.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
        assert_eq!(
            names,
            ["error_x.svg", "error_y.svg", "error_psi.svg", "error_surge.svg", "thrust_x.svg", "formation_xy.svg"]
        );
        for (path, fig) in paths.iter().zip(&FIGURES) {
            assert_eq!(path.parent(), Some(dir.as_path()));
            let svg = std::fs::read_to_string(path).unwrap();
            assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"), "{}", &svg[..svg.len().min(80)]);
            assert!(svg.trim_end().ends_with("</svg>"));
            for i in 0..2 {
                let c = colour(i);
                let hex = format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2);
                let pts = longest_polyline(&svg, &hex);
                assert!(pts >= 40, "{}: vehicle {i} line has {pts} points", fig.file);
            }
            // Legend, title and axis descriptions are real <text> elements.
            for text in ["AUV 1", "AUV 2", fig.title, fig.y_desc, "time [s]"] {
                assert!(svg.contains(&format!("{text}\n</text>")), "{}: missing {text:?}", fig.file);
            }
            assert!(svg.matches("<text").count() >= 5);
            let mut tmp = path.as_os_str().to_owned();
            tmp.push(".tmp");
            assert!(!Path::new(&tmp).exists(), "temporary left behind");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_map_draws_every_path_at_one_scale() {
        let dir = scratch("map");
        write_figures(&recording(), &labels(2), &dir).unwrap();
        let svg = std::fs::read_to_string(dir.join(MAP_FILE)).unwrap();
        for i in 0..2 {
            let c = colour(i);
            let hex = format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2);
            assert!(longest_polyline(&svg, &hex) >= 40, "vehicle {i}'s true path");
        }
        assert_eq!(svg.matches("<circle").count(), 2, "one end dot per vehicle");
        for text in ["AUV 1", "AUV 2", "p_x [m]", "p_y [m]"] {
            assert!(svg.contains(&format!("{text}\n</text>")), "missing {text:?}");
        }
        assert_eq!(equal_scale((0.0, 1.0), (0.0, 4.0), 2.0), ((-3.5, 4.5), (0.0, 4.0)));
        assert_eq!(equal_scale((0.0, 10.0), (0.0, 1.0), 2.0), ((0.0, 10.0), (-2.0, 3.0)));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn constant_and_nonfinite_signals_still_plot() {
        let dir = scratch("flat");
        let mut rec = recording();
        for s in &mut rec.samples {
            s.reference = s.truth.clone();
            s.command = vec![Input::new(170.0, 0.0, 0.0); 2];
        }
        rec.samples[10].truth[0][0] = f64::NAN;
        rec.samples[20].truth[1][0] = f64::INFINITY;
        let paths = write_figures(&rec, &labels(2), &dir).unwrap();
        assert_eq!(paths.len(), 6);
        let svg = std::fs::read_to_string(dir.join("error_x.svg")).unwrap();
        assert!(!svg.contains("NaN"));
        assert!(longest_polyline(&svg, "#1F77B4") >= 30);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn ranges() {
        assert_eq!(value_range(0.0, 0.0), Some((-0.1, 0.1)));
        let (a, b) = value_range(170.0, 170.0).unwrap();
        assert!(a < 170.0 && b > 170.0);
        assert_eq!(value_range(0.0, 10.0), Some((-0.5, 10.5)));
        assert_eq!(value_range(-f64::MAX, f64::MAX), None);
        assert_eq!(time_range(2.0, 2.0), Some((1.5, 2.5)));
        assert_eq!(time_range(0.0, 4.9), Some((0.0, 4.9)));
        assert!((wrap_angle(-std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(3.1 - -3.1) - (6.2 - std::f64::consts::TAU)).abs() < 1e-12);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let dir = scratch("bad");
        let empty = Recording::default();
        assert!(matches!(write_figures(&empty, &[], &dir), Err(PlotError::EmptyRecording)));
        let rec = recording();
        assert!(matches!(write_figures(&rec, &labels(3), &dir), Err(PlotError::LabelCount { got: 3, expected: 2 })));
        let mut ragged = recording();
        ragged.samples[7].command.pop();
        assert!(matches!(
            write_figures(&ragged, &labels(2), &dir),
            Err(PlotError::Ragged { field: "command", got: 1, expected: 2, .. })
        ));
        let mut none = recording();
        for s in &mut none.samples {
            s.truth.clear();
            s.reference.clear();
            s.command.clear();
        }
        assert!(matches!(write_figures(&none, &[], &dir), Err(PlotError::NoVehicles)));
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "nothing written on error");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
