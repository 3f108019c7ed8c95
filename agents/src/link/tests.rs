//! Mechanism tests (one per parameter) and property tests of the channel engine.

use super::*;
use auv_plant::VehicleId;
use proptest::prelude::*;

fn id(i: u16) -> VehicleId {
    VehicleId::new(i64::from(i)).unwrap()
}

fn team(n: u16) -> Vec<VehicleId> {
    (1..=n).map(id).collect()
}

/// 1 s of airtime per packet (≤ 64 B), no propagation delay, nothing else unless `extra` says so.
fn profile(extra: &str) -> LinkProfile {
    let top = extra.split("[[").next().unwrap_or_default();
    let fixed = if top.lines().any(|l| l.starts_with("propagation")) {
        ""
    } else {
        "propagation = { model = \"fixed\", delay_s = 0.0 }\n"
    };
    LinkProfile::from_toml_str(&format!(
        "name = \"test\"\nmax_payload = 64\nairtime = {{ preamble_s = 1.0 }}\n{fixed}{extra}"
    ))
    .unwrap()
}

fn channel(extra: &str, n: u16) -> AcousticChannel {
    AcousticChannel::new(profile(extra), &team(n), 7).unwrap()
}

fn near(_: VehicleId, _: VehicleId, _: f64) -> f64 {
    10.0
}

fn configs_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/links")
}

fn load(name: &str) -> LinkProfile {
    LinkProfile::load(&configs_dir().join(format!("{name}.toml"))).unwrap()
}

#[test]
fn every_profile_in_configs_parses_and_validates() {
    let mut names = Vec::new();
    for e in std::fs::read_dir(configs_dir()).unwrap() {
        let path = e.unwrap().path();
        if path.extension().is_some_and(|x| x == "toml") {
            let p = LinkProfile::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(AcousticChannel::new(p.clone(), &team(5), 1).is_ok(), "{}", path.display());
            names.push(p.name);
        }
    }
    names.sort();
    assert_eq!(names, ["evologics-s2c-im", "ideal", "whoi-umodem-fsk", "wl-m64"]);
    // The documented numbers.
    let evo = load("evologics-s2c-im");
    assert_eq!(evo.max_payload, Some(64));
    assert!((evo.airtime.of(64).unwrap() - (0.15 + 64.0 * 0.0111)).abs() < 0.002);
    let whoi = load("whoi-umodem-fsk");
    assert_eq!((whoi.payload_limit(), whoi.airtime.of(1)), (Some(32), Some(3.2)));
    assert!((whoi.airtime.of(32).unwrap() - 32.0 * 8.0 / 80.0).abs() < 1e-12);
    let m64 = load("wl-m64");
    assert_eq!(m64.payload_limit(), Some(8));
    assert_eq!(LinkProfile::load(&configs_dir().join("ideal.toml")).unwrap().payload_limit(), None);
}

/// Ideal is a behaviour, not a name: the shipped file is ideal, and so is a renamed copy; the same file
/// with a loss rate, a delay or a payload limit is not, and no modem profile is.
#[test]
fn ideal_is_decided_by_the_fields() {
    let text = std::fs::read_to_string(configs_dir().join("ideal.toml")).unwrap();
    let ideal = LinkProfile::from_toml_str(&text).unwrap();
    assert!(ideal.is_ideal() && LinkProfile::ideal().is_ideal());
    let renamed = LinkProfile::from_toml_str(&text.replace("name = \"ideal\"", "name = \"lab\"")).unwrap();
    assert!(renamed.is_ideal());
    for change in ["loss = { bernoulli = 0.1 }", "max_payload = 64", "processing_s = 0.1"] {
        let p = LinkProfile::from_toml_str(&format!("{change}\n{text}")).unwrap();
        assert!(!p.is_ideal(), "{change}");
    }
    let delayed = text.replace("delay_s = 0.0", "delay_s = 0.5");
    assert!(!LinkProfile::from_toml_str(&delayed).unwrap().is_ideal());
    for name in ["evologics-s2c-im", "whoi-umodem-fsk", "wl-m64"] {
        assert!(!load(name).is_ideal(), "{name}");
    }
}

#[test]
fn ideal_is_instant_lossless_and_unlimited() {
    let mut ch = AcousticChannel::new(load("ideal"), &team(5), 1).unwrap();
    ch.offer(3.2, id(2), 100_000, 9).unwrap();
    let d = ch.advance(3.2, |_, _, _| f64::NAN).unwrap();
    assert_eq!(d.len(), 4);
    assert!(d.iter().all(|d| d.src == id(2) && d.msg_id == 9 && d.sent == 3.2 && d.arrival == 3.2));
    assert_eq!(ch.totals().delivered, 4);
}

#[test]
fn airtime_plus_distance_over_sound_speed_plus_processing() {
    let mut ch = AcousticChannel::new(load("evologics-s2c-im"), &team(2), 1).unwrap();
    ch.offer(1.0, id(1), 10, 1).unwrap();
    let d = ch.drain(|_, _, _| 750.0).unwrap();
    assert_eq!(d.len(), 1, "{:?}", ch.stats(id(1), id(2)));
    let expected = 1.0 + (0.15 + 80.0 / 720.0) + 750.0 / 1500.0 + 0.05;
    assert!((d[0].arrival - expected).abs() < 1e-12, "{} vs {expected}", d[0].arrival);
    assert!((ch.stats(id(1), id(2)).unwrap().mean_delay_s().unwrap() - (expected - 1.0)).abs() < 1e-12);
    // Fixed propagation ignores the geometry.
    let mut fixed = channel("[[links]]\nsrc = 1\ndst = 2\npropagation = { model = \"fixed\", delay_s = 0.4 }\n", 2);
    fixed.offer(0.0, id(1), 1, 1).unwrap();
    fixed.offer(0.0, id(2), 1, 2).unwrap();
    let d = fixed.drain(|_, _, _| 1e6).unwrap();
    assert_eq!(d.iter().map(|d| (d.msg_id, d.arrival)).collect::<Vec<_>>(), [(2, 1.0), (1, 1.4)]);
}

#[test]
fn too_large_is_rejected_at_send_and_counted_on_every_link() {
    let mut ch = AcousticChannel::new(load("evologics-s2c-im"), &team(3), 1).unwrap();
    assert_eq!(ch.offer(0.0, id(1), 65, 1), Err(SendError::TooLarge { len: 65, max: 64 }));
    assert!(ch.drain(near).unwrap().is_empty());
    for dst in [2, 3] {
        let s = ch.stats(id(1), id(dst)).unwrap();
        assert_eq!((s.offered, s.dropped.too_large, s.bytes_on_air), (1, 1, 0));
    }
    assert_eq!(ch.node_stats(id(1)).unwrap().transmitted, 0);
}

#[test]
fn full_queue_drops_by_policy() {
    for (policy, survivors, err) in [("drop-newest", [1, 2], Some(SendError::QueueFull)), ("drop-oldest", [1, 3], None)]
    {
        let mut ch = channel(&format!("queue = {{ capacity = 1, policy = \"{policy}\" }}\n"), 2);
        ch.record_drops(true);
        assert_eq!(ch.offer(0.0, id(1), 8, 1), Ok(())); // on air at once
        assert_eq!(ch.offer(0.0, id(1), 8, 2), Ok(())); // waits
        assert_eq!(ch.offer(0.0, id(1), 8, 3).err(), err); // one too many
        assert_eq!(ch.queue_len(id(1)), Some(1));
        let d = ch.drain(near).unwrap();
        assert_eq!(d.iter().map(|d| d.msg_id).collect::<Vec<_>>(), survivors, "{policy}");
        assert_eq!(d.iter().map(|d| d.arrival).collect::<Vec<_>>(), [1.0, 2.0], "served back to back");
        let s = ch.stats(id(1), id(2)).unwrap();
        assert_eq!((s.offered, s.delivered, s.dropped.queue_full), (3, 2, 1));
        let victim = if policy == "drop-newest" { 3 } else { 2 };
        assert_eq!(
            ch.take_drops(),
            [Dropped { src: id(1), dst: None, msg_id: victim, reason: DropReason::QueueFull, time: 0.0, signal: None }]
        );
    }
    // A packet queued behind one on air leaves the queue when it starts, freeing its place.
    let mut ch = channel("queue = { capacity = 1, policy = \"drop-newest\" }\n", 2);
    for (k, t) in [0.0, 0.0, 1.0].into_iter().enumerate() {
        assert_eq!(ch.offer(t, id(1), 8, k as u64), Ok(()));
    }
    assert_eq!(ch.drain(near).unwrap().len(), 3);
}

#[test]
fn tdma_transmits_only_in_own_slots() {
    // Slots of 2 s with a 0.5 s guard: node 1 may transmit in [0, 1.5], node 2 in [2, 3.5], node 3 in [4, 5.5],
    // frame 6 s; each packet takes 1 s.
    let mut ch = channel("tdma = { slot_s = 2.0, guard_s = 0.5 }\n", 3);
    ch.offer(0.3, id(1), 8, 10).unwrap(); // fits: 0.3 + 1 ≤ 1.5
    ch.offer(0.3, id(2), 8, 20).unwrap(); // waits for 2.0
    ch.offer(0.3, id(3), 8, 30).unwrap(); // waits for 4.0
    ch.offer(1.3, id(1), 8, 11).unwrap(); // modem busy until 1.3, 2.3 > 1.5: next frame, 6.0
    ch.offer(4.7, id(3), 8, 31).unwrap(); // 5.0 + 1 > 5.5: next frame, 10.0
    let d = ch.drain(near).unwrap();
    let start = |m: u64| d.iter().find(|d| d.msg_id == m).map(|d| d.arrival - 1.0).unwrap();
    for (m, s) in [(10, 0.3), (20, 2.0), (30, 4.0), (11, 6.0), (31, 10.0)] {
        assert!((start(m) - s).abs() < 1e-12, "msg {m} started at {} not {s}", start(m));
    }
    assert_eq!(d.len(), 10);
    // An explicit order can give a node several slots.
    let mut ch = channel("tdma = { slot_s = 1.0, order = [2, 1, 2] }\n", 2);
    ch.offer(0.0, id(2), 8, 1).unwrap();
    ch.offer(0.0, id(2), 8, 2).unwrap();
    ch.offer(0.0, id(2), 8, 3).unwrap();
    let starts: Vec<f64> = ch.drain(near).unwrap().iter().map(|d| d.arrival - 1.0).collect();
    assert_eq!(starts, [0.0, 2.0, 3.0]);
    let no_slot = AcousticChannel::new(profile("tdma = { slot_s = 1.0, order = [1] }\n"), &team(2), 1);
    assert_eq!(no_slot.unwrap_err().field, "tdma.order");
}

#[test]
fn half_duplex_modem_cannot_hear_while_transmitting() {
    let run = |extra: &str, second: f64| {
        let mut ch = channel(extra, 2);
        ch.offer(0.0, id(1), 8, 1).unwrap();
        ch.offer(second, id(2), 8, 2).unwrap();
        ch.drain(near).unwrap();
        (*ch.stats(id(1), id(2)).unwrap(), *ch.stats(id(2), id(1)).unwrap())
    };
    let (a, b) = run("half_duplex = true\n", 0.5);
    assert_eq!((a.delivered, a.dropped.half_duplex, b.delivered, b.dropped.half_duplex), (0, 1, 0, 1));
    let (a, b) = run("half_duplex = true\n", 1.0); // back to back: touching is not overlapping
    assert_eq!((a.delivered, b.delivered), (1, 1));
    let (a, b) = run("half_duplex = false\n", 0.5);
    assert_eq!((a.delivered, b.delivered), (1, 1));
}

#[test]
fn overlapping_arrivals_collide_and_propagation_can_separate_them() {
    // Nodes on a line: 1 at 0 m, 2 at 1500 m, 3 at 3000 m; distance-based propagation, full duplex.
    let pos = |v: VehicleId| f64::from(v.get() - 1) * 1500.0;
    let dist = move |a: VehicleId, b: VehicleId, _: f64| (pos(a) - pos(b)).abs();
    let run = |second: f64| {
        let mut ch = channel("propagation = { model = \"distance\" }\ncollisions = \"destructive\"\n", 3);
        ch.offer(0.0, id(1), 8, 1).unwrap();
        ch.offer(second, id(2), 8, 2).unwrap();
        ch.drain(dist).unwrap();
        ch
    };
    // Both at 0: at node 3, 1's packet occupies [2, 3] and 2's [1, 2]: they touch, no collision; at node 1
    // and 2 only one arrival each.
    let ch = run(0.0);
    assert_eq!(ch.totals().dropped.collision, 0);
    // 2 sends at 0.5: at node 3 [2, 3] and [1.5, 2.5] overlap: both lost there, delivered elsewhere.
    let ch = run(0.5);
    assert_eq!(ch.stats(id(1), id(3)).unwrap().dropped.collision, 1);
    assert_eq!(ch.stats(id(2), id(3)).unwrap().dropped.collision, 1);
    assert_eq!(ch.stats(id(1), id(2)).unwrap().delivered, 1);
    assert_eq!(ch.stats(id(2), id(1)).unwrap().delivered, 1);
    // Collisions off: everything arrives.
    let mut ch = channel("propagation = { model = \"distance\" }\n", 3);
    ch.offer(0.0, id(1), 8, 1).unwrap();
    ch.offer(0.5, id(2), 8, 2).unwrap();
    assert_eq!(ch.drain(dist).unwrap().len(), 4);
}

#[test]
fn outages_make_links_down_nodes_deaf_or_mute() {
    let extra = "[[outages]]\nstart = 10.0\nend = 20.0\ndst = 2\n\
                 [[outages]]\nstart = 30.0\nend = 40.0\nsrc = 1\ndst = 3\n\
                 [[outages]]\nstart = 50.0\nend = 60.0\nsrc = 3\n";
    let mut ch = channel(extra, 3);
    for t in [5.0, 9.5, 15.0, 19.9, 20.0, 35.0, 55.0] {
        ch.offer(t, id(1), 8, t as u64).unwrap();
        ch.offer(t, id(3), 8, 100 + t as u64).unwrap();
    }
    ch.drain(near).unwrap();
    // Deaf 2 in [10, 20): arrivals [9.5, 10.5], [15, 16], [19.9, 20.9] lost; [20, 21] is not.
    assert_eq!(ch.stats(id(1), id(2)).unwrap().dropped.outage, 3);
    assert_eq!(ch.stats(id(3), id(2)).unwrap().dropped.outage, 3 + 1); // + mute at 55
    // Link 1 → 3 down in [30, 40): the packet at 35 only; 3 → 1 unaffected.
    assert_eq!(ch.stats(id(1), id(3)).unwrap().dropped.outage, 1);
    // 3 mute in [50, 60): its packet at 55 reaches nobody; 1's does.
    assert_eq!(ch.stats(id(3), id(1)).unwrap().dropped.outage, 1);
    assert_eq!(ch.stats(id(1), id(3)).unwrap().delivered, 6);
    assert_eq!(ch.totals().dropped.total(), ch.totals().dropped.outage);
}

#[test]
fn range_cut_off_and_unknown_distances() {
    let mut ch = channel("range_m = 1000.0\n[[links]]\nsrc = 1\ndst = 3\nrange_m = inf\n", 3);
    for (k, d) in [999.0, 1000.0, 1000.5, f64::NAN, -1.0].into_iter().enumerate() {
        ch.offer(k as f64 * 10.0, id(1), 8, k as u64).unwrap();
        ch.advance(k as f64 * 10.0 + 5.0, move |_, _, _| d).unwrap();
    }
    let s = ch.stats(id(1), id(2)).unwrap();
    assert_eq!((s.delivered, s.dropped.out_of_range), (2, 3));
    // The override lifts the cut-off; with fixed propagation the distance is then never consulted.
    let s = ch.stats(id(1), id(3)).unwrap();
    assert_eq!((s.delivered, s.dropped.out_of_range), (5, 0));
}

/// TDMA slot starts as the share scheduler asks for them: half-open windows [t0, t1), any frame. Slots of
/// 2 s for 3 nodes: node 1's start at 0, 6, 12 …, node 2's at 2, 8 …, node 3's at 4, 10 …
#[test]
fn slot_begins_in_finds_each_slot_start_in_half_open_windows() {
    let ch = channel("tdma = { slot_s = 2.0, guard_s = 0.5 }\n", 3);
    assert_eq!(ch.tdma_frame_s(), Some(6.0));
    let b = |v, t0, t1| ch.slot_begins_in(id(v), t0, t1).unwrap();
    assert!(b(2, 1.5, 2.5));
    assert!(b(2, 2.0, 2.1), "t0 is inside the window");
    assert!(!b(2, 1.0, 2.0), "t1 is outside it");
    assert!(!b(2, 2.1, 7.9));
    assert!(b(2, 7.9, 8.1), "the next frame");
    assert!(b(2, 602.0, 602.5), "frame 100");
    assert!(!b(2, 603.0, 607.9));
    assert!(b(1, 0.0, 0.1) && !b(1, 0.1, 5.9) && b(1, 5.9, 6.1));
    assert!(b(3, 3.0, 5.0) && !b(3, 4.5, 9.9) && b(3, 9.9, 10.0 + 1e-6));
    assert!(b(1, 0.5, 13.0), "a window over several frames");
    assert_eq!(ch.slot_begins_in(id(9), 0.0, 1.0), None);
    let plain = channel("", 3);
    assert_eq!((plain.slot_begins_in(id(1), 0.0, 10.0), plain.tdma_frame_s()), (None, None));
}

/// Every counter of a sender and of each of its links, exactly, on a 3-node team where node 2 sends (so a
/// link index that ignores the sender shows): two packets of 8 and 20 B, 1 s each, one oversized offer and
/// one dropped for a full queue.
#[test]
fn sender_and_link_counters_are_exact() {
    let mut ch =
        AcousticChannel::new(profile("queue = { capacity = 1, policy = \"drop-newest\" }\n"), &team(3), 42).unwrap();
    assert_eq!((ch.nodes(), ch.seed(), ch.horizon()), (&team(3)[..], 42, f64::NEG_INFINITY));
    assert_eq!((ch.airtime(64), ch.airtime(65)), (Some(1.0), None), "the payload limit itself fits");
    assert_eq!(ch.queue_len(id(2)), Some(0));
    ch.offer(0.0, id(2), 8, 1).unwrap(); // on air [0, 1]
    ch.offer(0.0, id(2), 20, 2).unwrap(); // queued
    assert_eq!(ch.queue_len(id(2)), Some(1));
    assert_eq!(ch.offer(0.0, id(2), 4, 3), Err(SendError::QueueFull));
    assert!(ch.offer(0.5, id(2), 65, 4).is_err());
    let d = ch.drain(near).unwrap();
    assert_eq!(ch.horizon(), 2.0);
    assert_eq!(d.len(), 4);
    let ns = *ch.node_stats(id(2)).unwrap();
    assert_eq!((ns.offered, ns.too_large, ns.queue_full, ns.transmitted, ns.bytes_on_air), (4, 1, 1, 2, 28));
    assert!((ns.airtime_s - 2.0).abs() < 1e-12);
    for dst in [1, 3] {
        let s = *ch.stats(id(2), id(dst)).unwrap();
        assert_eq!((s.offered, s.delivered, s.bytes_on_air, s.bytes_delivered), (4, 2, 28, 28), "2 → {dst}");
        assert_eq!((s.dropped.too_large, s.dropped.queue_full, s.dropped.total()), (1, 1, 2));
        // Delays: 1 s for the first (on air at once), 2 s for the second (queued behind it).
        assert!((s.delay_sum_s - 3.0).abs() < 1e-12 && (s.max_delay_s - 2.0).abs() < 1e-12, "{s:?}");
    }
    for (src, dst) in [(1, 2), (1, 3), (3, 1), (3, 2)] {
        assert_eq!(*ch.stats(id(src), id(dst)).unwrap(), LinkStats::default(), "{src} → {dst}");
    }
}

/// Per-link receiver parameters belong to their link only, for any sender: node 2's link to 3 loses
/// everything (Bernoulli 1, and separately a Gilbert–Elliott chain that loses in both states), its link to
/// 1 and node 1's links lose nothing. Loss rules combine by "or": Bernoulli 1 with a lossless chain loses all.
#[test]
fn link_overrides_apply_to_their_own_link() {
    for loss in [
        "{ bernoulli = 1.0 }",
        "{ gilbert_elliott = { mean_good_s = 5.0, mean_bad_s = 1.0, loss_good = 1.0, loss_bad = 1.0 } }",
        "{ bernoulli = 1.0, gilbert_elliott = { mean_good_s = 5.0, mean_bad_s = 1.0, loss_good = 0.0, loss_bad = 0.0 } }",
    ] {
        let mut ch = channel(&format!("[[links]]\nsrc = 2\ndst = 3\nloss = {loss}\n"), 3);
        for k in 0..10u32 {
            ch.offer(f64::from(k) * 2.0, id(2), 8, u64::from(k)).unwrap();
            ch.offer(f64::from(k) * 2.0, id(1), 8, 100 + u64::from(k)).unwrap();
        }
        ch.drain(near).unwrap();
        let got = |s, d| {
            let st = ch.stats(id(s), id(d)).unwrap();
            (st.delivered, st.dropped.loss)
        };
        assert_eq!(got(2, 3), (0, 10), "{loss}");
        for (s, d) in [(2, 1), (1, 2), (1, 3)] {
            assert_eq!(got(s, d), (10, 0), "{loss}: {s} → {d}");
        }
    }
}

/// The range cut-off is strict (exactly at range arrives), decided per packet; under distance-based
/// propagation an unknown distance is out of range and its drop is logged at the end of its airtime, not at
/// a time computed from the unknown distance.
#[test]
fn range_is_decided_per_packet_and_unknown_distances_drop_at_a_finite_time() {
    let mut ch = channel("range_m = 1000.0\npropagation = { model = \"distance\" }\n", 2);
    ch.record_drops(true);
    for (k, d) in [1000.0, 1000.5, 999.0, f64::NAN].into_iter().enumerate() {
        let t = k as f64 * 10.0;
        ch.offer(t, id(1), 8, k as u64).unwrap();
        ch.advance(t + 5.0, move |_, _, _| d).unwrap();
    }
    let drops = ch.take_drops();
    assert_eq!(
        drops.iter().map(|d| (d.msg_id, d.reason)).collect::<Vec<_>>(),
        [(1, DropReason::OutOfRange), (3, DropReason::OutOfRange)]
    );
    assert_eq!(drops[1].time, 31.0, "the unknown-distance drop is logged at the end of its airtime");
    assert_eq!(ch.stats(id(1), id(2)).unwrap().delivered, 2);
}

/// An outage is the half-open [start, end): an arrival that begins exactly at its end is heard, one that
/// ends exactly at its start is lost (the reception interval is closed).
#[test]
fn outage_edges() {
    let mut ch = channel("[[outages]]\nstart = 10.0\nend = 20.0\ndst = 2\n", 2);
    ch.record_drops(true);
    for (k, t) in [9.0, 20.0, 8.5].into_iter().enumerate() {
        let mut c = ch.clone();
        c.offer(t, id(1), 8, k as u64).unwrap();
        c.drain(near).unwrap();
        let lost = !c.take_drops().is_empty();
        assert_eq!(lost, t == 9.0, "packet on air from {t} s");
    }
    ch.offer(0.0, id(1), 8, 0).unwrap();
    assert_eq!(ch.drain(near).unwrap().len(), 1);
}

/// A loss draw equal to the loss probability is not a loss: a packet is lost iff its draw u < p, strictly,
/// for the Bernoulli draw and for the Gilbert–Elliott one alike. The seeds were found off-line by running
/// SplitMix64 (a bijection) backwards from the wanted 64 bits through the three rounds of `rng::bits`, so
/// that the draw of packet 0 on 1 → 2 is exactly 0.5 (bits 2⁶³) or the draw just below it, 0.5 − 2⁻⁵³
/// (bits 2⁶³ − 2¹¹); the test checks each draw first. With p = 0.5 the first is delivered, the second lost.
#[test]
fn a_loss_draw_equal_to_the_probability_is_not_a_loss() {
    use rng::Purpose::{Bernoulli, GilbertLoss};
    const BERNOULLI_HALF: u64 = 0x80e2_05e8_663f_0f57;
    const BERNOULLI_BELOW: u64 = 0x997a_3b3e_e263_26f5;
    const GILBERT_HALF: u64 = 0xe28a_0fa3_e1d6_9a6d;
    let below = 0.5 - f64::EPSILON / 2.0;
    for (purpose, seed, u) in
        [(Bernoulli, BERNOULLI_HALF, 0.5), (Bernoulli, BERNOULLI_BELOW, below), (GilbertLoss, GILBERT_HALF, 0.5)]
    {
        assert_eq!(rng::uniform(seed, purpose, 1, 2, 0), u, "{purpose:?} draw of seed {seed:#x}");
    }
    let delivered = |loss: &str, seed: u64| {
        let mut ch = AcousticChannel::new(profile(&format!("loss = {loss}\n")), &team(2), seed).unwrap();
        ch.offer(0.0, id(1), 8, 1).unwrap();
        ch.drain(near).unwrap().len()
    };
    let bernoulli = "{ bernoulli = 0.5 }";
    assert_eq!(delivered(bernoulli, BERNOULLI_HALF), 1, "u = p: delivered");
    assert_eq!(delivered(bernoulli, BERNOULLI_BELOW), 0, "u < p: lost");
    let chain = "{ gilbert_elliott = { mean_good_s = 5.0, mean_bad_s = 1.0, loss_good = 0.5, loss_bad = 0.5 } }";
    assert_eq!(delivered(chain, GILBERT_HALF), 1, "u = p, in either state: delivered");
}

#[test]
fn bad_times_nodes_and_teams_are_errors_not_panics() {
    let mut ch = channel("", 2);
    assert_eq!(ch.offer(0.0, id(9), 8, 1), Err(SendError::UnknownNode(id(9))));
    assert!(matches!(ch.offer(f64::NAN, id(1), 8, 1), Err(SendError::Time(TimeError::NotFinite(_)))));
    ch.advance(5.0, near).unwrap();
    assert!(matches!(ch.offer(4.0, id(1), 8, 1), Err(SendError::Time(TimeError::Reversed { .. }))));
    assert!(ch.advance(4.0, near).is_err());
    assert!(ch.advance(f64::INFINITY, near).is_err());
    ch.offer(5.0, id(1), 8, 1).unwrap();
    assert!(ch.offer(4.5, id(1), 8, 1).is_err());
    let err = |extra: &str, nodes: &[VehicleId]| AcousticChannel::new(profile(extra), nodes, 1).unwrap_err().field;
    assert_eq!(err("", &[]), "nodes");
    assert_eq!(err("", &[id(1), id(1)]), "nodes");
    assert_eq!(err("[[links]]\nsrc = 4\ndst = 1\n", &team(3)), "links[0].src");
    assert_eq!(err("[[outages]]\nstart = 0.0\nend = 1.0\ndst = 4\n", &team(3)), "outages[0].dst");
}

#[test]
fn a_single_node_team_offers_to_nobody() {
    let mut ch = channel("", 1);
    ch.offer(0.0, id(1), 8, 1).unwrap();
    assert!(ch.drain(near).unwrap().is_empty());
    assert_eq!(ch.node_stats(id(1)).unwrap().transmitted, 1);
    assert_eq!(ch.next_event_time(), None);
}

#[test]
fn each_receiver_draws_its_own_loss_and_the_seed_decides() {
    let run = |seed| {
        let mut ch = AcousticChannel::new(profile("loss = { bernoulli = 0.5 }\n"), &team(3), seed).unwrap();
        for k in 0..200u32 {
            ch.offer(f64::from(k) * 2.0, id(1), 8, u64::from(k)).unwrap();
        }
        ch.drain(near).unwrap()
    };
    let a = run(1);
    assert_eq!(a, run(1));
    assert_ne!(a, run(2));
    let got = |dst: u16| a.iter().filter(|d| d.dst == id(dst)).map(|d| d.msg_id).collect::<Vec<_>>();
    assert_ne!(got(2), got(3));
}

/// One random scenario: a profile, a team, offers at increasing times and a moving geometry.
#[derive(Debug, Clone)]
struct Scenario {
    extra: String,
    n: u16,
    seed: u64,
    offers: Vec<(f64, u16, usize)>,
    positions: Vec<(f64, f64)>,
    splits: Vec<f64>,
}

fn scenario() -> impl Strategy<Value = Scenario> {
    let extras = prop::sample::select(vec![
        "".to_string(),
        "half_duplex = true\ncollisions = \"destructive\"\npropagation = { model = \"distance\" }\n".into(),
        "half_duplex = true\ncollisions = \"destructive\"\nqueue = { capacity = 1 }\nloss = { bernoulli = 0.3 }\n"
            .into(),
        "tdma = { slot_s = 1.5, guard_s = 0.3 }\npropagation = { model = \"distance\" }\nrange_m = 900.0\nqueue = { capacity = 2, policy = \"drop-newest\" }\n".into(),
        "airtime = { preamble_s = 0.15, bitrate_bps = 720.0 }\nprocessing_s = 0.05\ncollisions = \"destructive\"\npropagation = { model = \"distance\" }\nloss = { gilbert_elliott = { mean_good_s = 5.0, mean_bad_s = 2.0, loss_bad = 0.9 } }\n[[outages]]\nstart = 3.0\nend = 6.0\ndst = 2\n".into(),
    ]);
    (extras, 2u16..6, any::<u64>()).prop_flat_map(|(extra, n, seed)| {
        let offers = prop::collection::vec((0.0..1.5f64, 1..=n, 0usize..80), 1..40);
        let positions = prop::collection::vec((0.0..1000.0f64, -20.0..20.0f64), n as usize);
        let splits = prop::collection::vec(0.0..40.0f64, 0..12);
        (Just(extra), Just(n), Just(seed), offers, positions, splits).prop_map(
            |(extra, n, seed, gaps, positions, splits)| {
                let mut t = 0.0;
                let offers = gaps
                    .into_iter()
                    .map(|(dt, s, len)| {
                        t += dt;
                        (t, s, len)
                    })
                    .collect();
                Scenario { extra, n, seed, offers, positions, splits }
            },
        )
    })
}

impl Scenario {
    fn profile(&self) -> LinkProfile {
        // `extra` may replace the default airtime (1 s) and propagation (none).
        let mut text = "name = \"p\"\nmax_payload = 64\n".to_string();
        if !self.extra.contains("airtime") {
            text.push_str("airtime = { preamble_s = 1.0 }\n");
        }
        if !self.extra.contains("propagation") {
            text.push_str("propagation = { model = \"fixed\", delay_s = 0.0 }\n");
        }
        LinkProfile::from_toml_str(&format!("{text}{}", self.extra)).unwrap()
    }

    fn distance(&self) -> impl Fn(VehicleId, VehicleId, f64) -> f64 + '_ {
        move |a, b, t| {
            let p = |v: VehicleId| {
                let (x, v) = self.positions[usize::from(v.get() - 1)];
                x + v * t
            };
            (p(a) - p(b)).abs()
        }
    }

    /// Offers everything, advancing to each split point (and, if `at_offers`, to every offer time) on the way.
    fn run(&self, splits: &[f64], at_offers: bool) -> (Vec<Delivery>, AcousticChannel) {
        let mut ch = AcousticChannel::new(self.profile(), &team(self.n), self.seed).unwrap();
        let mut splits = splits.to_vec();
        splits.sort_by(f64::total_cmp);
        let mut splits = splits.into_iter().peekable();
        let mut out = Vec::new();
        for (k, &(t, s, len)) in self.offers.iter().enumerate() {
            while let Some(x) = splits.next_if(|&x| x <= t) {
                out.extend(ch.advance(x.max(ch.horizon()), self.distance()).unwrap());
            }
            if at_offers {
                out.extend(ch.advance(t, self.distance()).unwrap());
            }
            let _ = ch.offer(t, id(s), len, k as u64);
        }
        for x in splits {
            out.extend(ch.advance(x.max(ch.horizon()), self.distance()).unwrap());
        }
        out.extend(ch.drain(self.distance()).unwrap());
        (out, ch)
    }
}

fn sorted(mut d: Vec<Delivery>) -> Vec<Delivery> {
    d.sort_by(|a, b| {
        a.arrival.total_cmp(&b.arrival).then(a.dst.cmp(&b.dst)).then(a.src.cmp(&b.src)).then(a.msg_id.cmp(&b.msg_id))
    });
    d
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn same_offers_same_deliveries_whatever_the_advance_calls(sc in scenario()) {
        let (once, a) = sc.run(&[], false);
        let (split, b) = sc.run(&sc.splits, true);
        prop_assert_eq!(sorted(once), sorted(split));
        prop_assert_eq!(a.link_stats().map(|(s, d, x)| (s, d, *x)).collect::<Vec<_>>(),
                        b.link_stats().map(|(s, d, x)| (s, d, *x)).collect::<Vec<_>>());
    }

    #[test]
    fn nothing_arrives_before_airtime_plus_propagation_and_counts_conserve(sc in scenario()) {
        let (d, ch) = sc.run(&sc.splits, false);
        let p = sc.profile();
        let dist = sc.distance();
        for x in &d {
            let air = ch.airtime(x.bytes).unwrap();
            let link = p.link(x.src, x.dst);
            // The transmission started at ≥ sent; propagation is evaluated at the start, ≥ the value at
            // `sent` minus what the geometry can change in the wait (speeds ≤ 40 m/s relative).
            let prop = match link.propagation {
                Propagation::Fixed { delay_s } => delay_s,
                Propagation::Distance => {
                    let wait = x.arrival - x.sent;
                    ((dist(x.src, x.dst, x.sent) - 40.0 * wait) / p.sound_speed_mps).max(0.0)
                }
            };
            prop_assert!(x.arrival >= x.sent + air + prop + link.processing_s - 1e-9, "{:?}", x);
        }
        for (s, t, st) in ch.link_stats() {
            prop_assert_eq!(st.offered, st.delivered + st.dropped.total(), "{} → {}: {:?}", s, t, st);
            prop_assert_eq!(st.in_flight(), 0);
            prop_assert_eq!(st.delivered as usize, d.iter().filter(|x| x.src == s && x.dst == t).count());
            let offered = sc.offers.iter().filter(|o| o.1 == s.get()).count() as u64;
            prop_assert_eq!(st.offered, offered);
        }
        prop_assert_eq!(ch.next_event_time(), None);
    }
}
