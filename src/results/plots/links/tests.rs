//! The link timeline: the data-age series against hand-worked answers, and what the SVG shows.

use super::*;
use crate::links::PacketDrop;
use crate::runtime::net::messages::DeliveryEvent;
use auv_plant::VehicleId;

const TS: f64 = 0.2;

fn id(i: u16) -> VehicleId {
    VehicleId::new(i64::from(i)).unwrap()
}

fn delivery(src: u16, dst: u16, sent_step: u64, delay_s: f64) -> DeliveryEvent {
    DeliveryEvent { src, dst, sent_step, delay_s, level_db: None, sinr_db: None }
}

fn drop(src: u16, dst: Option<u16>, sent_step: u64, reason: DropReason) -> PacketDrop {
    let time = sent_step as f64 * TS + 0.05;
    PacketDrop { src: id(src), dst: dst.map(id), sent_step, reason, time, level_db: None, sinr_db: None }
}

fn step(k: u64, delivered: Vec<DeliveryEvent>, dropped: Vec<PacketDrop>) -> StepEvents {
    StepEvents { k, events: LinkEventsMsg { delivered, dropped } }
}

fn labels() -> BTreeMap<u16, String> {
    (1..=4).map(|i| (i, format!("AUV {i}"))).collect()
}

fn assert_ages(got: &AgeSeries, want: &[Option<f64>], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: {got:?}");
    for (k, ((t, g), w)) in (1..).zip(got.iter().zip(want)) {
        assert!((t - f64::from(k) * TS).abs() < 1e-12, "{what}: step {k} at t = {t}");
        match (g, w) {
            (None, None) => {}
            (Some(g), Some(w)) => assert!((g - w).abs() < 1e-12, "{what}: step {k}: age {g}, expected {w}"),
            _ => panic!("{what}: step {k}: age {g:?}, expected {w:?}"),
        }
    }
}

/// Steps 1..=6 in reverse order: 1 → 2 gets the share of step 1 at step 3 and nothing after, and loses
/// a packet at step 5; 2 → 1 gets step 3's share at step 4 and then, late, step 2's; 3 → 1 only loses.
fn events() -> Vec<StepEvents> {
    let mut steps = vec![
        step(1, vec![], vec![]),
        step(2, vec![], vec![drop(3, Some(1), 1, DropReason::Loss)]),
        step(3, vec![delivery(1, 2, 1, 0.35)], vec![]),
        step(4, vec![delivery(2, 1, 3, 0.15)], vec![]),
        step(5, vec![delivery(2, 1, 2, 0.55)], vec![drop(1, Some(2), 4, DropReason::Loss)]),
        step(6, vec![], vec![]),
    ];
    steps.reverse();
    steps
}

#[test]
fn the_data_age_is_that_of_the_newest_share_delivered() {
    let ages = data_age(TS, &events()).unwrap();
    assert_eq!(ages.keys().copied().collect::<Vec<_>>(), [(1, 2), (2, 1), (3, 1)]);
    // Delivered at step 3, sent at step 1: 2·T_s, then one T_s more each step; the drop at step 5 changes
    // nothing.
    assert_ages(&ages[&(1, 2)], &[None, None, Some(0.4), Some(0.6), Some(0.8), Some(1.0)], "1 → 2");
    // Step 3's share at step 4 (age T_s); step 2's arriving at step 5 is older than what 1 has: 2·T_s, 3·T_s.
    assert_ages(&ages[&(2, 1)], &[None, None, None, Some(0.2), Some(0.4), Some(0.6)], "2 → 1");
    // Nothing ever arrived.
    assert_ages(&ages[&(3, 1)], &[None; 6], "3 → 1");
}

#[test]
fn the_data_age_of_odd_inputs() {
    // A step given twice counts once, with both messages' deliveries.
    let twice = [step(2, vec![delivery(1, 2, 1, 0.1)], vec![]), step(2, vec![delivery(1, 2, 2, 0.1)], vec![])];
    let ages = data_age(TS, &twice).unwrap();
    assert_eq!(ages[&(1, 2)], vec![(0.4, Some(0.0))]);
    // A share stamped after its arrival step counts as fresh rather than of negative age.
    let ahead = data_age(TS, &[step(1, vec![delivery(1, 2, 5, 0.1)], vec![])]).unwrap();
    assert_eq!(ahead[&(1, 2)], vec![(TS, Some(0.0))]);
    assert!(data_age(TS, &[]).unwrap().is_empty());
    for ts in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        assert!(matches!(data_age(ts, &events()), Err(PlotError::StepPeriod(_))), "T_s = {ts}");
        assert!(matches!(render_links(ts, &events(), &labels()), Err(PlotError::StepPeriod(_))), "T_s = {ts}");
    }
}

#[test]
fn step_lines_hold_each_age_until_the_next_step() {
    let series = vec![(0.2, None), (0.4, Some(0.2)), (0.6, Some(0.4)), (0.8, None), (1.0, Some(0.2))];
    assert_eq!(step_segments(&series), vec![vec![(0.4, 0.2), (0.6, 0.2), (0.6, 0.4)], vec![(1.0, 0.2)]]);
}

/// `svg`'s `<text>` elements whose content is exactly `text`.
fn texts(svg: &str, text: &str) -> usize {
    svg.matches(&format!(">\n{text}\n</text>")).count()
}

fn hex(c: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// Elements of kind `tag` (`<line`, `<polyline`, …) stroked in `colour`.
fn stroked(svg: &str, tag: &str, colour: RGBColor) -> usize {
    let want = format!("stroke=\"{}\"", hex(colour));
    svg.split(tag).skip(1).filter(|el| el.split('>').next().is_some_and(|a| a.contains(&want))).count()
}

#[test]
fn the_figure_has_a_row_per_link_and_a_legend_entry_per_reason_present() {
    let mut steps = events();
    // Vehicle 4's queue overflows: a drop at the sender, for every receiver; 4 has no link row of its own.
    steps.push(step(6, vec![], vec![drop(4, None, 5, DropReason::QueueFull)]));
    // A collision on 2 → 1.
    steps.push(step(6, vec![], vec![drop(2, Some(1), 5, DropReason::Collision)]));
    let svg = render_links(TS, &steps, &labels()).unwrap().expect("events name links: a figure");
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    for row in ["AUV 1 → AUV 2", "AUV 2 → AUV 1", "AUV 3 → AUV 1", "AUV 4 → all"] {
        assert_eq!(texts(&svg, row), 1, "row label {row:?}");
    }
    assert_eq!(svg.matches(" → ").count(), 4, "one row per link, nothing else");
    for entry in ["delivered", "loss", "collision", "queue full"] {
        assert_eq!(texts(&svg, entry), 1, "legend entry {entry:?}");
    }
    for absent in ["too large", "out of range", "outage", "half duplex"] {
        assert_eq!(texts(&svg, absent), 0, "no {absent:?} drop, no legend entry");
    }
    for text in ["time [s]", "data age [s]"] {
        assert_eq!(texts(&svg, text), 1, "{text:?}");
    }
    // A dot per delivery (three) and the legend's; a cross (two strokes) per drop and the legend's.
    assert_eq!(svg.matches("<circle").count(), 3 + 1);
    assert_eq!(stroked(&svg, "<line", reason_style(DropReason::Loss).1), 2 * (2 + 1));
    assert_eq!(stroked(&svg, "<line", reason_style(DropReason::Collision).1), 2 * (1 + 1));
    assert_eq!(stroked(&svg, "<line", reason_style(DropReason::QueueFull).1), 2 * (1 + 1));
    // The data age: a step line for each link that got something (rows 0 and 1), none for the others.
    assert_eq!(stroked(&svg, "<polyline", colour(0)), 1);
    assert_eq!(stroked(&svg, "<polyline", colour(1)), 1);
    assert_eq!(stroked(&svg, "<polyline", colour(2)), 0);
    assert!(!svg.contains("NaN"));
}

#[test]
fn a_sender_drop_is_marked_on_every_row_of_its_sender() {
    let steps = [
        step(1, vec![delivery(1, 2, 0, 0.1), delivery(1, 3, 0, 0.1)], vec![]),
        step(2, vec![], vec![drop(1, None, 1, DropReason::TooLarge)]),
    ];
    let svg = render_links(TS, &steps, &labels()).unwrap().unwrap();
    assert_eq!(svg.matches(" → ").count(), 2, "no `→ all` row for a sender with links");
    assert_eq!(stroked(&svg, "<line", reason_style(DropReason::TooLarge).1), 2 * (2 + 1));
    assert_eq!(texts(&svg, "too large"), 1);
}

#[test]
fn no_events_no_figure() {
    let dir = std::env::temp_dir().join(format!("auvtb-links-none-{}", std::process::id()));
    let quiet: Vec<StepEvents> = (1..=5).map(|k| step(k, vec![], vec![])).collect();
    assert!(render_links(TS, &quiet, &labels()).unwrap().is_none());
    assert!(render_links(TS, &[], &labels()).unwrap().is_none());
    assert!(write_links(TS, &quiet, &labels(), &dir).unwrap().is_none());
    assert!(!dir.join(LINKS_FILE).exists(), "nothing written");
}

#[test]
fn a_single_step_and_odd_values_still_plot() {
    let dir = std::env::temp_dir().join(format!("auvtb-links-one-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut nan = drop(1, Some(2), 0, DropReason::Outage);
    nan.time = f64::NAN;
    let one = [step(1, vec![delivery(1, 2, 0, 0.1), delivery(2, 1, 0, f64::INFINITY)], vec![nan])];
    let path = write_links(TS, &one, &BTreeMap::new(), &dir).unwrap().expect("a figure");
    assert_eq!(path, dir.join(LINKS_FILE));
    let svg = std::fs::read_to_string(&path).unwrap();
    // Unlabelled vehicles by id; the non-finite delivery and drop are left out, their links kept.
    assert_eq!(texts(&svg, "vehicle 1 → vehicle 2"), 1);
    assert_eq!(texts(&svg, "vehicle 2 → vehicle 1"), 1);
    assert_eq!(svg.matches("<circle").count(), 1 + 1);
    assert_eq!(texts(&svg, "outage"), 0);
    assert!(!svg.contains("NaN") && !svg.contains("inf"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn physical_layer_numbers_get_their_panels() {
    let caption = "(c) physical layer: lowest chunk SINR per packet (dots delivered, crosses dropped)";
    // Without the physical layer: no SINR or level panel.
    let plain = render_links(TS, &events(), &labels()).unwrap().unwrap();
    assert_eq!(texts(&plain, caption), 0);
    assert_eq!(texts(&plain, "SINR [dB]"), 0);
    // With it: two deliveries and two drops carry their numbers; a sender drop has none.
    let mut ok = delivery(1, 2, 0, 0.3);
    (ok.level_db, ok.sinr_db) = (Some(110.0), Some(-4.0));
    let mut ok2 = delivery(2, 1, 1, 0.3);
    (ok2.level_db, ok2.sinr_db) = (Some(104.0), Some(-9.5));
    let mut jammed = drop(1, Some(2), 2, DropReason::Interference);
    (jammed.level_db, jammed.sinr_db) = (Some(105.0), Some(-14.0));
    let mut faint = drop(2, Some(1), 2, DropReason::Undetected);
    (faint.level_db, faint.sinr_db) = (Some(90.0), Some(-25.0));
    let steps =
        [step(2, vec![ok], vec![]), step(3, vec![ok2], vec![jammed, faint, drop(3, None, 2, DropReason::QueueFull)])];
    let svg = render_links(TS, &steps, &labels()).unwrap().unwrap();
    assert_eq!(texts(&svg, caption), 1);
    assert_eq!(texts(&svg, "(d) physical layer: received level per packet"), 1);
    assert_eq!(texts(&svg, "SINR [dB]"), 1);
    assert_eq!(texts(&svg, "RL [dB re 1 µPa]"), 1);
    assert_eq!(texts(&svg, "time [s]"), 3, "(b), (c) and (d)");
    assert_eq!(texts(&svg, "interference"), 1, "legend entry");
    assert_eq!(texts(&svg, "undetected"), 1, "legend entry");
    // Dots: 2 in (a), 2 in each of (c) and (d), the legend's. Crosses: (a), (c), (d) and the legend's.
    assert_eq!(svg.matches("<circle").count(), 2 + 2 * 2 + 1);
    assert_eq!(stroked(&svg, "<line", reason_style(DropReason::Interference).1), 2 * (3 + 1));
    assert_eq!(stroked(&svg, "<line", reason_style(DropReason::Undetected).1), 2 * (3 + 1));
    assert!(!svg.contains("NaN"));
}
