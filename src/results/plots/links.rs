//! The link timeline `links.svg`: what the acoustic channel did on each directed link of the formation
//! graph, drawn from its per-step outcomes ([`LinkEventsMsg`] on `link/0/events`, recorded in `run.mcap`).
//!
//! Two panels share the time axis [s]:
//! - (a) one row per directed link `src → dst` the events name: a dot at each delivery's arrival time
//!   (send step · T_s + delay), a cross at each drop at the time it was decided, coloured by its reason
//!   (legend above the panel). A drop at the sender (queue full, too large) concerns every receiver and is
//!   marked on every row of that sender, or on a row `src → all` if the sender has none;
//! - (b) each link's data age ([`data_age`]) at every step time, as a step line in the colour of its row
//!   label in (a), absent before the link's first delivery;
//! - only when the physical layer is on (`agents/src/link/physics/`, the events carry `level_db` and
//!   `sinr_db`): (c) each evaluated packet's lowest chunk SINR [dB] and (d) its received level
//!   [dB re 1 µPa] at its time, a dot in its row's colour for a delivery, a cross in the reason's colour
//!   for a drop (`snr`, `interference`, `undetected`, …).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use auv_agents::link::DropReason;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{DrawResult, PlotError, colour, extent, time_range, value_range, write_atomic};
use crate::runtime::net::messages::LinkEventsMsg;

/// The link timeline's file name.
pub const LINKS_FILE: &str = "links.svg";

/// The channel's outcomes of step k: what it reported for ((k−1)·T_s, k·T_s] (a `link/0/events` message:
/// its header's step and its body).
#[derive(Debug, Clone, PartialEq)]
pub struct StepEvents {
    /// The step.
    pub k: u64,
    /// Its deliveries and drops.
    pub events: LinkEventsMsg,
}

/// A directed link `(src, dst)`, by vehicle id.
pub type Link = (u16, u16);

/// One link's data age at each step time: `(k·T_s, age [s])`, `None` before the link's first delivery.
pub type AgeSeries = Vec<(f64, Option<f64>)>;

/// A row of panel (a): a directed link, or (`None`) every receiver of a sender that has no link row.
type Row = (u16, Option<u16>);

/// Marks of panel (a): (time [s], row index).
type Marks = Vec<(f64, usize)>;

/// Colour of the delivery dots.
const DELIVERED: RGBColor = RGBColor(0x30, 0x30, 0x30);

/// Height of each physical-layer panel, (c) and (d) [px].
const SIGNAL_H: u32 = 300;

/// Width of the row labels' area left of both panels (the same for both, so their time axes line up).
const LABEL_AREA: u32 = 140;

/// Legend text and colour of a drop reason.
fn reason_style(r: DropReason) -> (&'static str, RGBColor) {
    match r {
        DropReason::TooLarge => ("too large", RGBColor(0x8C, 0x56, 0x4B)),
        DropReason::QueueFull => ("queue full", RGBColor(0x94, 0x67, 0xBD)),
        DropReason::Loss => ("loss", RGBColor(0xD6, 0x27, 0x28)),
        DropReason::Collision => ("collision", RGBColor(0xFF, 0x7F, 0x0E)),
        DropReason::OutOfRange => ("out of range", RGBColor(0x17, 0xBE, 0xCF)),
        DropReason::Outage => ("outage", RGBColor(0xE3, 0x77, 0xC2)),
        DropReason::HalfDuplex => ("half duplex", RGBColor(0xBC, 0xBD, 0x22)),
        DropReason::Snr => ("snr", RGBColor(0x7F, 0x7F, 0x7F)),
        DropReason::Interference => ("interference", RGBColor(0x1F, 0x77, 0xB4)),
        DropReason::Undetected => ("undetected", RGBColor(0x2C, 0xA0, 0x2C)),
    }
}

fn check_ts(ts: f64) -> Result<(), PlotError> {
    if ts.is_finite() && ts > 0.0 { Ok(()) } else { Err(PlotError::StepPeriod(ts)) }
}

/// The steps in order, the messages of a step given twice taken together.
fn by_step(steps: &[StepEvents]) -> BTreeMap<u64, Vec<&LinkEventsMsg>> {
    let mut m: BTreeMap<u64, Vec<&LinkEventsMsg>> = BTreeMap::new();
    for s in steps {
        m.entry(s.k).or_default().push(&s.events);
    }
    m
}

/// The directed links the events name: every pair with a delivery or a drop at its receiver.
fn named_links(steps: &[StepEvents]) -> BTreeSet<Link> {
    let mut links = BTreeSet::new();
    for e in steps.iter().map(|s| &s.events) {
        links.extend(e.delivered.iter().map(|d| (d.src, d.dst)));
        links.extend(e.dropped.iter().filter_map(|d| d.dst.map(|dst| (d.src.get(), dst.get()))));
    }
    links
}

/// The data age of every directed link the events name, at each step time t = k·T_s of the steps given
/// (in order of k): t − s·T_s, where s is the newest send step among the shares delivered on that link by
/// step k (a late packet carrying an older share does not make the data older; a drop changes nothing).
/// `None` until the link's first delivery.
pub fn data_age(ts: f64, steps: &[StepEvents]) -> Result<BTreeMap<Link, AgeSeries>, PlotError> {
    check_ts(ts)?;
    let merged = by_step(steps);
    let mut newest: BTreeMap<Link, Option<u64>> = named_links(steps).into_iter().map(|l| (l, None)).collect();
    let mut ages: BTreeMap<Link, AgeSeries> = newest.keys().map(|l| (*l, Vec::with_capacity(merged.len()))).collect();
    for (&k, msgs) in &merged {
        for d in msgs.iter().flat_map(|m| &m.delivered) {
            if let Some(n) = newest.get_mut(&(d.src, d.dst)) {
                *n = Some(n.map_or(d.sent_step, |s| s.max(d.sent_step)));
            }
        }
        let t = k as f64 * ts;
        for (link, n) in &newest {
            // A share stamped after the step it arrived at (no channel does that) counts as fresh.
            let age = n.map(|s| k.saturating_sub(s) as f64 * ts);
            if let Some(series) = ages.get_mut(link) {
                series.push((t, age));
            }
        }
    }
    Ok(ages)
}

/// A data-age series as step lines: each value held until the next step time, one line per run of
/// finite values.
fn step_segments(series: &AgeSeries) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for &(t, age) in series {
        match age {
            Some(a) if a.is_finite() && t.is_finite() => {
                if let Some(&(_, held)) = current.last() {
                    current.push((t, held));
                }
                current.push((t, a));
            }
            _ if !current.is_empty() => out.push(std::mem::take(&mut current)),
            _ => {}
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

/// What the figure shows, computed from the events.
struct Timeline {
    labels: Vec<String>,
    deliveries: Marks,
    /// Per reason present, in [`DropReason::ALL`] order.
    drops: Vec<(DropReason, Marks)>,
    /// Per row: its data age as step lines (none for a `src → all` row).
    ages: Vec<Vec<Vec<(f64, f64)>>>,
    /// Physical layer: every evaluated packet with its SINR and received level (empty without it).
    signals: Vec<SignalMark>,
}

/// A packet the physical layer evaluated, for panels (c) and (d).
#[derive(Debug, Clone, Copy)]
struct SignalMark {
    /// Arrival (delivery) or decision (drop) time [s].
    t: f64,
    /// Row of panel (a).
    row: usize,
    /// Lowest chunk SINR [dB].
    sinr_db: f64,
    /// Received level [dB re 1 µPa].
    level_db: f64,
    /// `None`: delivered.
    reason: Option<DropReason>,
}

impl SignalMark {
    /// A mark when both numbers are there and finite.
    fn new(t: f64, row: usize, sinr: Option<f64>, level: Option<f64>, reason: Option<DropReason>) -> Option<Self> {
        match (sinr, level) {
            (Some(sinr_db), Some(level_db)) if sinr_db.is_finite() && level_db.is_finite() => {
                Some(Self { t, row, sinr_db, level_db, reason })
            }
            _ => None,
        }
    }
}

/// Draws `links.svg` into a string; `Ok(None)` when the events name no link (no delivery, no drop).
///
/// `labels` name the vehicles by id (an id without one is shown as `vehicle <id>`).
pub fn render_links(
    ts: f64,
    steps: &[StepEvents],
    labels: &BTreeMap<u16, String>,
) -> Result<Option<String>, PlotError> {
    let ages = data_age(ts, steps)?;
    let mut rows: Vec<Row> = ages.keys().map(|&(s, d)| (s, Some(d))).collect();
    let senders: BTreeSet<u16> = ages.keys().map(|l| l.0).collect();
    let events = || steps.iter().map(|s| &s.events);
    let unlinked: BTreeSet<u16> =
        events().flat_map(|e| &e.dropped).map(|d| d.src.get()).filter(|s| !senders.contains(s)).collect();
    rows.extend(unlinked.into_iter().map(|s| (s, None)));
    rows.sort_unstable();
    if rows.is_empty() {
        return Ok(None);
    }
    let index: BTreeMap<Row, usize> = rows.iter().enumerate().map(|(i, r)| (*r, i)).collect();
    let mut deliveries = Marks::new();
    let mut drops: BTreeMap<usize, Marks> = BTreeMap::new();
    let mut signals = Vec::new();
    for e in events() {
        for d in &e.delivered {
            let t = d.sent_step as f64 * ts + d.delay_s;
            if let (true, Some(&i)) = (t.is_finite(), index.get(&(d.src, Some(d.dst)))) {
                deliveries.push((t, i));
                signals.extend(SignalMark::new(t, i, d.sinr_db, d.level_db, None));
            }
        }
        for d in e.dropped.iter().filter(|d| d.time.is_finite()) {
            let reason = DropReason::ALL.iter().position(|r| *r == d.reason).unwrap_or(0);
            let src = d.src.get();
            if let Some(&i) = d.dst.and_then(|dst| index.get(&(src, Some(dst.get())))) {
                signals.extend(SignalMark::new(d.time, i, d.sinr_db, d.level_db, Some(d.reason)));
            }
            let marks = drops.entry(reason).or_default();
            match d.dst {
                Some(dst) => marks.extend(index.get(&(src, Some(dst.get()))).map(|&i| (d.time, i))),
                None => marks.extend(rows.iter().enumerate().filter(|(_, r)| r.0 == src).map(|(i, _)| (d.time, i))),
            }
        }
    }
    let step_times = by_step(steps).into_keys().map(|k| k as f64 * ts).collect::<Vec<_>>();
    let times = step_times.iter().copied().chain(deliveries.iter().map(|m| m.0));
    let (t_lo, t_hi) = extent(times.chain(drops.values().flatten().map(|m| m.0))).unwrap_or((0.0, 0.0));
    let x = time_range(t_lo, t_hi).ok_or(PlotError::Range { figure: LINKS_FILE, lo: t_lo, hi: t_hi })?;
    let name = |id: u16| labels.get(&id).cloned().unwrap_or_else(|| format!("vehicle {id}"));
    let timeline = Timeline {
        labels: rows.iter().map(|&(s, d)| format!("{} → {}", name(s), d.map_or_else(|| "all".into(), name))).collect(),
        deliveries,
        drops: drops.into_iter().map(|(r, m)| (DropReason::ALL[r], m)).collect(),
        ages: rows
            .iter()
            .map(|&(s, d)| d.and_then(|d| ages.get(&(s, d))).map(step_segments).unwrap_or_default())
            .collect(),
        signals,
    };
    let max_age = extent(timeline.ages.iter().flatten().flatten().map(|p| p.1)).map_or(0.0, |e| e.1);
    let y = value_range(0.0, max_age).ok_or(PlotError::Range { figure: LINKS_FILE, lo: 0.0, hi: max_age })?;
    draw(&timeline, x, y).map(Some).map_err(|e| PlotError::Draw { figure: LINKS_FILE, message: e.to_string() })
}

/// Writes `links.svg` into `dir` (created if missing) and returns its path; `Ok(None)`, and nothing
/// written, when the events name no link ([`render_links`]).
pub fn write_links(
    ts: f64,
    steps: &[StepEvents],
    labels: &BTreeMap<u16, String>,
    dir: &Path,
) -> Result<Option<PathBuf>, PlotError> {
    let Some(svg) = render_links(ts, steps, labels)? else {
        return Ok(None);
    };
    std::fs::create_dir_all(dir).map_err(|source| PlotError::Io { path: dir.to_path_buf(), source })?;
    let path = dir.join(LINKS_FILE);
    write_atomic(&path, svg.as_bytes())?;
    Ok(Some(path))
}

/// Height of a row of panel (a) [px]: 20 for up to 20 links, less for more (panel at most ~400 px).
fn row_height(rows: usize) -> u32 {
    if rows <= 20 { 20 } else { (400 / rows as u32).max(3) }
}

fn draw(tl: &Timeline, (x0, x1): (f64, f64), (y0, y1): (f64, f64)) -> DrawResult<String> {
    let n = tl.labels.len();
    let row_px = row_height(n);
    let top_h = n as u32 * row_px + 100;
    let (legend_h, bottom_h) = (30, 380);
    let signal_h = if tl.signals.is_empty() { 0 } else { 2 * SIGNAL_H };
    let mut buf = String::new();
    {
        let height = 50 + legend_h + top_h + bottom_h + signal_h;
        let root = SVGBackend::with_string(&mut buf, (900, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let body = root.titled("Acoustic links: deliveries, drops and data age", ("sans-serif", 24))?;
        let (legend, rest) = body.split_vertically(legend_h);
        let (top, rest) = rest.split_vertically(top_h);
        let (bottom, physical) = rest.split_vertically(bottom_h);
        draw_legend(&legend, &tl.drops)?;

        let row_y = |i: usize| (n - 1 - i) as f64;
        let mut a = ChartBuilder::on(&top)
            .caption("(a) per directed link: deliveries (dots) and drops (crosses)", ("sans-serif", 18))
            .margin(16)
            .x_label_area_size(30)
            .y_label_area_size(LABEL_AREA)
            .build_cartesian_2d(x0..x1, -0.5..n as f64 - 0.5)?;
        a.configure_mesh()
            .disable_y_mesh()
            .disable_y_axis()
            .label_style(("sans-serif", 15))
            .light_line_style(WHITE.mix(0.0))
            .bold_line_style(BLACK.mix(0.12))
            .draw()?;
        for i in 0..n {
            a.draw_series(LineSeries::new([(x0, row_y(i)), (x1, row_y(i))], BLACK.mix(0.1)))?;
        }
        a.draw_series(tl.deliveries.iter().map(|&(t, i)| Circle::new((t, row_y(i)), 3, DELIVERED.filled())))?;
        for (reason, marks) in &tl.drops {
            let c = reason_style(*reason).1;
            a.draw_series(marks.iter().map(|&(t, i)| Cross::new((t, row_y(i)), 4, c.stroke_width(2))))?;
        }
        // The row labels, right-aligned just left of the plotting area, in the colour of the row's line in (b).
        let size = (f64::from(row_px) * 0.75).clamp(5.0, 14.0);
        for (i, label) in tl.labels.iter().enumerate() {
            let (px, py) = a.backend_coord(&(x0, row_y(i)));
            let style = ("sans-serif", size).into_font().color(&colour(i)).pos(Pos::new(HPos::Right, VPos::Center));
            root.draw(&Text::new(label.clone(), (px - 8, py), style))?;
        }

        let mut b = ChartBuilder::on(&bottom)
            .caption("(b) data age of the newest share per link (colours as the rows of (a))", ("sans-serif", 18))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(LABEL_AREA)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        b.configure_mesh()
            .x_desc("time [s]")
            .y_desc("data age [s]")
            .axis_desc_style(("sans-serif", 18))
            .label_style(("sans-serif", 15))
            .light_line_style(WHITE.mix(0.0))
            .bold_line_style(BLACK.mix(0.12))
            .draw()?;
        for (i, segs) in tl.ages.iter().enumerate() {
            for seg in segs {
                b.draw_series(LineSeries::new(seg.iter().copied(), colour(i).stroke_width(2)))?;
            }
        }
        if !tl.signals.is_empty() {
            let (c, d) = physical.split_vertically(SIGNAL_H);
            let sinr = "(c) physical layer: lowest chunk SINR per packet (dots delivered, crosses dropped)";
            draw_signal(&c, sinr, "SINR [dB]", x0..x1, &tl.signals, |m| m.sinr_db)?;
            let level = "(d) physical layer: received level per packet";
            draw_signal(&d, level, "RL [dB re 1 µPa]", x0..x1, &tl.signals, |m| m.level_db)?;
        }
        root.present()?;
    }
    Ok(buf)
}

/// A physical-layer panel: one number per evaluated packet against time, a dot in the row's colour for a
/// delivery, a cross in the reason's colour for a drop.
fn draw_signal<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    y_desc: &str,
    x: std::ops::Range<f64>,
    marks: &[SignalMark],
    value: impl Fn(&SignalMark) -> f64,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (lo, hi) = extent(marks.iter().map(&value)).unwrap_or((0.0, 0.0));
    let (y0, y1) = value_range(lo, hi).unwrap_or((lo - 1.0, hi + 1.0));
    let mut ch = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 18))
        .margin(16)
        .x_label_area_size(40)
        .y_label_area_size(LABEL_AREA)
        .build_cartesian_2d(x, y0..y1)?;
    ch.configure_mesh()
        .x_desc("time [s]")
        .y_desc(y_desc)
        .axis_desc_style(("sans-serif", 18))
        .label_style(("sans-serif", 15))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.12))
        .draw()?;
    ch.draw_series(
        marks.iter().filter(|m| m.reason.is_none()).map(|m| Circle::new((m.t, value(m)), 3, colour(m.row).filled())),
    )?;
    for m in marks {
        if let Some(r) = m.reason {
            ch.draw_series([Cross::new((m.t, value(m)), 4, reason_style(r).1.stroke_width(2))])?;
        }
    }
    Ok(())
}

/// The legend strip above panel (a): the delivery dot, then a cross per drop reason present.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    drops: &[(DropReason, Marks)],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let font = ("sans-serif", 15).into_font();
    let (mut x, y) = (LABEL_AREA as i32, 15);
    let mut entry = |text: &str, mark: &dyn Fn((i32, i32)) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>>| {
        mark((x, y))?;
        let style = font.color(&BLACK).pos(Pos::new(HPos::Left, VPos::Center));
        area.draw(&Text::new(text.to_string(), (x + 10, y), style))?;
        let (w, _) = area.estimate_text_size(text, &font.clone().into())?;
        x += 10 + w as i32 + 24;
        Ok(())
    };
    entry("delivered", &|p| area.draw(&Circle::new(p, 3, DELIVERED.filled())))?;
    for (reason, _) in drops {
        let (text, c) = reason_style(*reason);
        entry(text, &|p| area.draw(&Cross::new(p, 4, c.stroke_width(2))))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
