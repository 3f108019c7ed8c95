//! The physical layer inside the channel engine: measured PER, the calibration of the shipped profiles,
//! SINR with overlapping packets, and the drop reasons.

use super::super::{AcousticChannel, DropReason, LinkProfile};
use super::*;
use auv_plant::VehicleId;

fn id(i: u16) -> VehicleId {
    VehicleId::new(i64::from(i)).unwrap()
}

fn shipped(name: &str) -> LinkProfile {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/links");
    LinkProfile::load(&dir.join(format!("{name}.toml"))).unwrap()
}

/// A shipped profile with its physical layer on and no statistical loss, `edit` applied to the layer.
fn on(name: &str, edit: impl FnOnce(&mut Physics)) -> LinkProfile {
    let mut p = shipped(name);
    p.loss = Default::default();
    p.links.clear();
    let ph = p.physics.as_mut().unwrap();
    ph.enabled = true;
    edit(ph);
    p
}

fn full_bits(p: &LinkProfile) -> f64 {
    p.frame_bits(p.payload_limit().unwrap())
}

/// Sends `n` full packets 1 → 2 at `d` metres, one at a time; returns (delivered, drops by reason).
fn run_alone(p: LinkProfile, d: f64, n: u64) -> (u64, super::super::DropCounts) {
    let (bytes, gap) = (p.payload_limit().unwrap(), 10.0);
    let mut ch = AcousticChannel::new(p, &[id(1), id(2)], 11).unwrap();
    for k in 0..n {
        let t = k as f64 * gap;
        ch.offer(t, id(1), bytes, k).unwrap();
        ch.advance(t, |_, _, _| d).unwrap();
    }
    ch.drain(|_, _, _| d).unwrap();
    let s = ch.stats(id(1), id(2)).unwrap();
    (s.delivered, s.dropped)
}

/// 20 000 packets at a range where the closed form gives PER ≈ 0.3: the measured PER is within 5σ of
/// 1 − (1 − BER)^bits.
#[test]
fn measured_per_matches_the_closed_form() {
    let p = on("evologics-s2c-im", |_| {});
    let ph = p.physics.clone().unwrap();
    let bits = full_bits(&p);
    let d = ph.range_at_per(0.3, bits).unwrap();
    let row = ph.budget(d, bits);
    let want = modulation::per_from_ber(row.ber.unwrap(), bits);
    assert!((row.per - want).abs() < 1e-12 && (want - 0.3).abs() < 0.01);
    let n = 20_000;
    let (delivered, dropped) = run_alone(p, d, n);
    let per = 1.0 - delivered as f64 / n as f64;
    let sigma = (want * (1.0 - want) / n as f64).sqrt();
    assert!((per - want).abs() < 5.0 * sigma, "PER {per}, closed form {want} ± {sigma}");
    assert_eq!(dropped.snr + delivered, n, "alone, every loss is the noise's");
}

/// Every shipped modem reaches PER = 0.5 at its documented range in the reference sea (wind 5 m/s,
/// shipping 0.5), for a full packet alone; measured over 10 000 packets at that range for the EvoLogics
/// profile. A windier sea shortens the range and a louder source lengthens it.
#[test]
fn shipped_profiles_are_calibrated_at_their_documented_range() {
    for name in ["evologics-s2c-im", "whoi-umodem-fsk", "wl-m64"] {
        let p = on(name, |_| {});
        let ph = p.physics.as_ref().unwrap();
        assert_eq!((ph.wind, ph.shipping), (REFERENCE_WIND, REFERENCE_SHIPPING), "{name}");
        let range = p.range_m.unwrap();
        let r50 = ph.range_at_per(0.5, full_bits(&p)).unwrap();
        assert!((r50 / range - 1.0).abs() < 0.005, "{name}: PER 0.5 at {r50} m, documented {range} m");
        // Acquisition does not bind at the documented range.
        assert!(ph.budget(range, full_bits(&p)).snr_db > ph.acquisition_db + 2.0, "{name}");
        let windy = Physics { wind: 10.0, ..ph.clone() }.range_at_per(0.5, full_bits(&p)).unwrap();
        let loud = Physics { source_level: ph.source_level + 6.0, ..ph.clone() };
        assert!(windy < r50 && loud.range_at_per(0.5, full_bits(&p)).unwrap() > r50, "{name}");
    }
    let p = on("evologics-s2c-im", |_| {});
    let n = 10_000;
    let (delivered, _) = run_alone(p, 1000.0, n);
    let q = delivered as f64 / n as f64;
    assert!((q - 0.5).abs() < 5.0 * (0.25 / n as f64).sqrt(), "delivered {q} at the documented range");
}

/// Two packets of equal level that overlap at a receiver are both lost below the threshold (reason
/// `interference`, whatever the destructive-collision setting); one 20 dB stronger survives, and each
/// reception carries its level and SINR. A node is deaf while it sends.
#[test]
fn overlapping_packets_at_one_receiver() {
    let p = on("evologics-s2c-im", |ph| ph.acquisition_db = 3.0);
    let ph = p.physics.clone().unwrap();
    let geometry = |near: f64| {
        move |a: VehicleId, b: VehicleId, _t: f64| match (a.get().min(b.get()), a.get().max(b.get())) {
            (1, 2) => near,
            (2, 3) => 300.0,
            _ => 301.0,
        }
    };
    let run = |near: f64| {
        let mut ch = AcousticChannel::new(p.clone(), &[id(1), id(2), id(3)], 3).unwrap();
        ch.record_drops(true);
        ch.offer(0.0, id(1), 64, 1).unwrap();
        ch.offer(0.0, id(3), 64, 3).unwrap();
        let got = ch.drain(geometry(near)).unwrap();
        (got, ch.take_drops())
    };
    let (got, drops) = run(300.0);
    assert!(got.is_empty(), "{got:?}");
    let at2: Vec<_> = drops.iter().filter(|d| d.dst == Some(id(2))).collect();
    assert_eq!(at2.len(), 2);
    for d in &at2 {
        assert_eq!(d.reason, DropReason::Interference);
        let s = d.signal.unwrap();
        assert!(s.sinr_db < 0.1 && (s.level_db - ph.level_db(300.0)).abs() < 0.05, "{s:?}");
    }
    // 1 and 3 both send at 0: each is deaf to the other.
    assert!(drops.iter().filter(|d| d.dst != Some(id(2))).all(|d| d.reason == DropReason::HalfDuplex));
    // 1 at 300/10^(20/15) m: ≥ 20 dB above 3 at receiver 2.
    let near = 300.0 / 10f64.powf(20.0 / 15.0);
    assert!(ph.level_db(near) - ph.level_db(300.0) >= 20.0);
    let (got, drops) = run(near);
    assert_eq!(got.len(), 1);
    assert_eq!((got[0].src, got[0].dst), (id(1), id(2)));
    assert!(got[0].signal.unwrap().sinr_db > 19.0);
    assert!(drops.iter().any(|d| d.src == id(3) && d.dst == Some(id(2)) && d.reason == DropReason::Interference));
}

/// Beyond reach: `undetected`; the range cut-off gives way to the physical layer; mean SINR per link.
#[test]
fn undetected_and_mean_sinr() {
    let p = on("wl-m64", |_| {});
    assert_eq!(p.range_m, Some(200.0));
    let (delivered, dropped) = run_alone(p.clone(), 150.0, 200);
    assert!(delivered > 150 && dropped.out_of_range == 0, "{delivered} {dropped:?}");
    let (delivered, dropped) = run_alone(p.clone(), 5000.0, 50);
    assert_eq!((delivered, dropped.undetected), (0, 50));
    let mut ch = AcousticChannel::new(p.clone(), &[id(1), id(2)], 1).unwrap();
    ch.offer(0.0, id(1), 8, 0).unwrap();
    ch.drain(|_, _, _| 100.0).unwrap();
    let s = ch.stats(id(1), id(2)).unwrap();
    let want = p.physics.as_ref().unwrap().budget(100.0, 64.0).snr_db;
    assert!((s.mean_sinr_db().unwrap() - want).abs() < 1e-9);
    // Off again: the same profile behaves as it did without [physics].
    let mut off = p;
    off.physics.as_mut().unwrap().enabled = false;
    let (delivered, dropped) = run_alone(off, 5000.0, 5);
    assert_eq!((delivered, dropped.out_of_range, dropped.undetected), (0, 5, 0));
}

/// A shipped profile with one impossible physical parameter is refused when it is loaded, with the field
/// named, on or off: negative bandwidth, k outside [1, 2], a PER table that is not monotone, a sea that is
/// not one.
#[test]
fn a_profile_with_an_impossible_physical_parameter_is_refused_with_the_field_named() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/links");
    let text = std::fs::read_to_string(dir.join("evologics-s2c-im.toml")).unwrap();
    assert!(LinkProfile::from_toml_str(&text).is_ok());
    let table = "modulation = \"table\"\nper_table = [{ snr_db = -9.0, per = 0.2 }, { snr_db = -5.0, per = 0.4 }]";
    let cases = [
        ("bandwidth_khz = 16.0", "bandwidth_khz = -16.0", "physics.bandwidth_khz"),
        ("spreading = 1.5", "spreading = 2.1", "physics.spreading"),
        ("spreading = 1.5", "spreading = 0.5", "physics.spreading"),
        ("modulation = \"bpsk\"", table, "physics.per_table[1].per"),
        ("wind = 5.0", "wind = -2.0", "physics.wind"),
        ("shipping = 0.5", "shipping = 1.2", "physics.shipping"),
    ];
    for (from, to, field) in cases {
        for enabled in ["false", "true"] {
            let bad = text.replace(from, to).replace("enabled = false", &format!("enabled = {enabled}"));
            assert_ne!(bad.replace("enabled = true", "enabled = false"), text, "{to}: edit did not apply");
            let e = LinkProfile::from_toml_str(&bad).expect_err(to);
            assert_eq!(e.field, field, "{to}: {e}");
        }
    }
}

/// With the layer on, the engine overrides three statistical switches (module README, "With the layer on"),
/// each pinned on a profile that turns the switch off — `half_duplex = false`, `collisions = "none"`, no
/// `range_m` and fixed propagation — so the layer alone can be what decides. EvoLogics numbers (its
/// `[physics]` comment: α(26 kHz) = 6.53 dB/km, NL = 80.26 dB, SL − losses = 124.93 dB), acquisition raised
/// to 3 dB:
/// - a node is deaf while it sends: 1 and 2 send at once 100 m apart (SNR 124.93 − 30.65 − 80.26 = 14.0 dB,
///   ample alone) and each loses the other's packet to `half-duplex`; sent 10 s apart both arrive;
/// - overlapping arrivals interfere: 1 and 3 at 300 m from 2 (SNR 124.93 − 39.12 − 80.26 = 5.55 dB, 3.59
///   linear) arrive together; SINR = 3.59 / (1 + 3.59) = −1.1 dB < 3 dB, both lost to `interference`;
/// - the distance is asked even without a range cut-off or distance-based delay: at 100 km (TL ≥ 75 + 653
///   dB) the packet is `undetected` (at a distance taken as 0 it would be 44.7 dB above the noise);
/// - `range_m` does not cut: 50 m of range, 100 m apart, delivered.
#[test]
fn the_layer_overrides_half_duplex_collisions_and_range() {
    let p = {
        let mut p = on("evologics-s2c-im", |ph| ph.acquisition_db = 3.0);
        p.half_duplex = false;
        p.collisions = super::super::CollisionModel::None;
        p.range_m = None;
        p.propagation = super::super::Propagation::Fixed { delay_s: 0.0 };
        p
    };
    let reasons = |p: &LinkProfile, n: u16, sends: &[(f64, u16)], d: &dyn Fn(VehicleId, VehicleId) -> f64| {
        let mut ch = AcousticChannel::new(p.clone(), &(1..=n).map(id).collect::<Vec<_>>(), 5).unwrap();
        ch.record_drops(true);
        for (k, &(t, s)) in sends.iter().enumerate() {
            ch.offer(t, id(s), 64, k as u64).unwrap();
        }
        let got = ch.drain(|a, b, _| d(a, b)).unwrap();
        let mut drops: Vec<_> = ch.take_drops().iter().map(|x| (x.src.get(), x.dst.unwrap().get(), x.reason)).collect();
        drops.sort_by_key(|x| (x.0, x.1));
        (got.len(), drops)
    };
    let apart = |_: VehicleId, _: VehicleId| 100.0;
    assert_eq!(
        reasons(&p, 2, &[(0.0, 1), (0.0, 2)], &apart),
        (0, vec![(1, 2, DropReason::HalfDuplex), (2, 1, DropReason::HalfDuplex)])
    );
    assert_eq!(reasons(&p, 2, &[(0.0, 1), (10.0, 2)], &apart), (2, vec![]));
    let around_2 = |a: VehicleId, b: VehicleId| if a.get() == 2 || b.get() == 2 { 300.0 } else { 301.0 };
    let (got, drops) = reasons(&p, 3, &[(0.0, 1), (0.0, 3)], &around_2);
    assert_eq!(got, 0);
    assert_eq!(
        drops.iter().filter(|x| x.1 == 2).collect::<Vec<_>>(),
        [&(1, 2, DropReason::Interference), &(3, 2, DropReason::Interference)]
    );
    let asked = std::cell::Cell::new(0);
    let far = |_: VehicleId, _: VehicleId| {
        asked.set(asked.get() + 1);
        1e5
    };
    assert_eq!(reasons(&p, 2, &[(0.0, 1)], &far), (0, vec![(1, 2, DropReason::Undetected)]));
    assert_eq!(asked.get(), 1, "one transmission, one receiver: one question");
    let short = LinkProfile { range_m: Some(50.0), ..p.clone() };
    assert_eq!(reasons(&short, 2, &[(0.0, 1)], &apart), (1, vec![]));
}
