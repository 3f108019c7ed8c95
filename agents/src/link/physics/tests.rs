//! Closed forms of the sonar equation and property tests of the reception model.

use super::acoustics::*;
use super::modulation::*;
use super::sinr::*;
use super::*;
use proptest::prelude::*;

/// An S2C-like layer at 26 kHz: BPSK, 16 kHz band, 720 bit/s, acquisition at −12 dB.
fn layer() -> Physics {
    toml::from_str::<Physics>(
        "frequency_khz = 26.0\nbandwidth_khz = 16.0\nsource_level = 180.0\nlosses_db = 60.0\n\
         bitrate_bps = 720.0\nacquisition_db = -12.0\noverhead_bits = 48\n",
    )
    .unwrap()
}

#[test]
fn thorp_absorption_at_the_modem_bands() {
    for (f, want) in [(10.0, 1.19), (24.0, 5.69), (26.0, 6.53)] {
        let a = thorp_db_per_km(f);
        assert!((a - want).abs() <= 0.01, "α({f} kHz) = {a}, want {want}");
    }
    // The low-frequency form joins the high one near 0.4 kHz (within 0.003 dB/km) and is positive.
    assert!((thorp_db_per_km(0.3999) - thorp_db_per_km(0.4)).abs() < 3e-3);
    assert!(thorp_db_per_km(0.1) > 0.0);
}

#[test]
fn transmission_loss_at_one_km() {
    let tl = transmission_loss_db(1000.0, 24.0, 1.5);
    assert!((tl - 50.7).abs() <= 0.05, "TL = {tl}");
    assert_eq!(transmission_loss_db(0.5, 24.0, 2.0), transmission_loss_db(1.0, 24.0, 2.0));
    assert!((transmission_loss_db(100.0, 1e-9, 2.0) - 40.0 - 0.002 * 0.1).abs() < 1e-9);
}

#[test]
fn wenz_noise_is_the_four_term_power_sum() {
    // By hand at 24 kHz, s = 0.5, w = 5 m/s (log10 24 = 1.380211):
    // turbulence 17 − 41.406 = −24.41; shipping 40 + 0 + 35.886 − 82.846 = −6.96;
    // wind 50 + 16.771 + 27.604 − 41.496·… = 38.88; thermal −15 + 27.604 = 12.60.
    let hand = [-24.41f64, -6.96, 38.88, 12.60];
    let sum = 10.0 * hand.iter().map(|l| 10f64.powf(l / 10.0)).sum::<f64>().log10();
    let n = WenzTerms::at(24.0, 0.5, 5.0).total_db();
    assert!((n - sum).abs() < 0.5, "N = {n}, hand {sum}");
    assert!((n - 38.89).abs() < 0.05, "{n}");
    // Band noise adds 10·log10(B): 5 kHz → +36.99 dB.
    assert!((band_noise_db(24.0, 5.0, 0.5, 5.0) - (n + 36.9897)).abs() < 1e-3);
    // More wind, more shipping: louder.
    assert!(band_noise_db(24.0, 5.0, 0.5, 10.0) > band_noise_db(24.0, 5.0, 0.5, 5.0));
    assert!(band_noise_db(1.0, 1.0, 1.0, 5.0) > band_noise_db(1.0, 1.0, 0.0, 5.0));
}

#[test]
fn bit_error_rates_against_fixed_numbers() {
    // Eb/N0 = 0, 4, 10 dB: BPSK ½erfc(√x), FSK ½exp(−x/2).
    let bpsk = [7.864960352514e-2, 1.250081804074e-2, 3.872108215522e-6];
    let fsk = [0.3032653298563, 0.1424035434815, 3.368973499543e-3];
    for (i, db) in [0.0, 4.0, 10.0].into_iter().enumerate() {
        let x = db_to_power(db);
        let b = Modulation::Bpsk.ber(x).unwrap();
        assert!((b / bpsk[i] - 1.0).abs() < 1e-9, "BPSK at {db} dB: {b}");
        assert_eq!(Modulation::Qpsk.ber(x), Some(b));
        let f = Modulation::Fsk.ber(x).unwrap();
        assert!((f / fsk[i] - 1.0).abs() < 1e-9, "FSK at {db} dB: {f}");
    }
    assert_eq!(Modulation::Table.ber(1.0), None);
    // erfc across the series/continued-fraction seam and its symmetry.
    assert!((erfc(1.999_999) / erfc(2.000_001) - 1.0).abs() < 1e-5);
    assert!((erfc(-0.5) - (2.0 - erfc(0.5))).abs() < 1e-15);
    assert!((erfc(3.0) - 2.209049699858544e-5).abs() < 1e-18);
}

#[test]
fn per_from_ber_and_tables() {
    assert!((per_from_ber(1e-3, 560.0) - (1.0 - 0.999f64.powf(560.0))).abs() < 1e-12);
    assert_eq!(per_from_ber(1.0, 8.0), 1.0);
    let t = [PerPoint { snr_db: 0.0, per: 1.0 }, PerPoint { snr_db: 10.0, per: 0.0 }];
    assert_eq!((table_per(&t, -5.0), table_per(&t, 5.0), table_per(&t, 20.0)), (1.0, 0.5, 0.0));
}

/// Alone on the channel, the reception's PER is the budget's and 1 − (1 − BER)^bits.
#[test]
fn a_packet_alone_follows_the_sonar_equation() {
    let p = layer();
    let bits = 8.0 * 64.0 + 48.0;
    let row = p.budget(900.0, bits);
    let r = p.receive(p.level_db(900.0), p.noise_db(), &chunks(0.0, 1.0, &[]), bits);
    assert!((r.snr_db - row.snr_db).abs() < 1e-9 && (r.sinr_db - r.snr_db).abs() < 1e-9);
    assert!((row.ebn0_db - row.snr_db - 10.0 * (16000.0f64 / 720.0).log10()).abs() < 1e-9);
    let want = per_from_ber(row.ber.unwrap(), bits);
    assert!((r.per - want).abs() < 1e-12 && (row.per - want).abs() < 1e-12 && r.per == r.per_noise);
    // The range of PER = 1/2 is where the budget says so, and PER grows through it.
    let r50 = p.range_at_per(0.5, bits).unwrap();
    assert!((p.budget(r50, bits).per - 0.5).abs() < 1e-3, "{r50}");
    assert!(p.budget(0.9 * r50, bits).per < 0.5 && p.budget(1.1 * r50, bits).per > 0.5);
}

#[test]
fn chunks_cut_at_every_edge() {
    let i = [Interferer { start: 0.25, end: 0.5, power: 2.0 }, Interferer { start: 0.4, end: 2.0, power: 1.0 }];
    let c = chunks(0.0, 1.0, &i);
    let w: Vec<f64> = c.iter().map(|c| c.weight).collect();
    let p: Vec<f64> = c.iter().map(|c| c.interference).collect();
    assert_eq!(p, [0.0, 2.0, 3.0, 1.0]);
    for (a, b) in w.iter().zip([0.25, 0.15, 0.1, 0.5]) {
        assert!((a - b).abs() < 1e-12, "{w:?}");
    }
    // Touching intervals do not overlap.
    assert_eq!(chunks(0.0, 1.0, &[Interferer { start: 1.0, end: 2.0, power: 5.0 }]).len(), 1);
}

/// Two packets of equal level that start together: both SINRs ≈ 0 dB, below a 3 dB threshold, both lost
/// to interference; one 20 dB stronger keeps its SINR near 20 dB and survives, the weaker does not.
#[test]
fn equal_packets_are_both_lost_and_a_louder_one_survives() {
    let p = Physics { acquisition_db: 3.0, ..layer() };
    let (noise, bits, lvl) = (p.noise_db(), 560.0, p.noise_db() + 30.0);
    let over = |own: f64, other: f64| {
        let i = [Interferer { start: 0.0, end: 1.0, power: db_to_power(other) }];
        p.receive(own, noise, &chunks(0.0, 1.0, &i), bits)
    };
    for r in [over(lvl, lvl), over(lvl, lvl)] {
        assert!(r.sinr_db < 0.0 && r.snr_db > 29.9);
        assert_eq!(r.verdict(p.acquisition_db, 0.99), Verdict::Interference);
    }
    let strong = over(lvl + 20.0, lvl);
    assert!(strong.sinr_db > 19.9 && strong.sinr_db < 20.0);
    assert_eq!(strong.verdict(p.acquisition_db, 0.0), Verdict::Received);
    assert_eq!(over(lvl, lvl + 20.0).verdict(p.acquisition_db, 0.99), Verdict::Interference);
    // Alone and too faint to acquire: undetected.
    let faint = p.receive(noise - 20.0, noise, &chunks(0.0, 1.0, &[]), bits);
    assert_eq!(faint.verdict(p.acquisition_db, 0.99), Verdict::Undetected);
}

fn field_of(extra: &str) -> String {
    let base = "frequency_khz = 26.0\nbandwidth_khz = 16.0\nsource_level = 180.0\nbitrate_bps = 720.0\n\
                acquisition_db = -12.0\n";
    let p: Physics = toml::from_str(&format!("{base}{extra}")).unwrap();
    p.validate("physics").expect_err(extra).field
}

#[test]
fn impossible_parameters_are_refused_with_the_field_named() {
    assert_eq!(field_of("spreading = 2.5\n"), "physics.spreading");
    assert_eq!(field_of("spreading = 0.9\n"), "physics.spreading");
    assert_eq!(field_of("wind = -1.0\n"), "physics.wind");
    assert_eq!(field_of("shipping = 1.5\n"), "physics.shipping");
    assert_eq!(field_of("modulation = \"table\"\n"), "physics.per_table");
    assert_eq!(field_of("per_table = [{ snr_db = 0.0, per = 1.0 }]\n"), "physics.per_table");
    let rising = "modulation = \"table\"\nper_table = [{ snr_db = 0.0, per = 0.5 }, { snr_db = 3.0, per = 0.6 }]\n";
    assert_eq!(field_of(rising), "physics.per_table[1].per");
    let unsorted = "modulation = \"table\"\nper_table = [{ snr_db = 3.0, per = 0.5 }, { snr_db = 0.0, per = 0.1 }]\n";
    assert_eq!(field_of(unsorted), "physics.per_table[1].snr_db");
    let base = "frequency_khz = 26.0\nsource_level = 180.0\nbitrate_bps = 720.0\nacquisition_db = -12.0\n";
    let neg: Physics = toml::from_str(&format!("{base}bandwidth_khz = -4.0\n")).unwrap();
    assert_eq!(neg.validate("physics").unwrap_err().field, "physics.bandwidth_khz");
    assert!(layer().validate("physics").is_ok());
}

fn any_modulation() -> impl Strategy<Value = Physics> {
    (0usize..4, 1.0f64..=2.0, 4.0f64..60.0).prop_map(|(m, k, f)| {
        let mut p = Physics { spreading: k, frequency_khz: f, bandwidth_khz: f / 2.0, ..layer() };
        p.modulation = [Modulation::Bpsk, Modulation::Qpsk, Modulation::Fsk, Modulation::Table][m];
        if p.modulation == Modulation::Table {
            p.per_table = Some(vec![
                PerPoint { snr_db: -15.0, per: 1.0 },
                PerPoint { snr_db: -8.0, per: 0.3 },
                PerPoint { snr_db: -2.0, per: 0.0 },
            ]);
        }
        p
    })
}

proptest! {
    /// PER never decreases with distance, with noise (wind, shipping) or with interference power.
    #[test]
    fn per_is_monotone(p in any_modulation(), d in 1.0f64..8000.0, dd in 0.0f64..2000.0,
                       w in 0.0f64..20.0, dw in 0.0f64..10.0, s in 0.0f64..1.0, ds in 0.0f64..1.0,
                       i in 0.0f64..1e9, di in 0.0f64..1e9, at in 0.0f64..1.0) {
        let bits = 300.0;
        prop_assert!(p.budget(d + dd, bits).per >= p.budget(d, bits).per);
        let calm = Physics { wind: w, shipping: s * (1.0 - ds), ..p.clone() };
        let rough = Physics { wind: w + dw, shipping: s * (1.0 - ds) + ds * s.max(0.0), ..p.clone() };
        prop_assert!(rough.budget(d, bits).per >= calm.budget(d, bits).per);
        let lvl = p.level_db(d);
        let with = |power: f64| {
            let c = chunks(0.0, 1.0, &[Interferer { start: at, end: 2.0, power }]);
            p.receive(lvl, p.noise_db(), &c, bits)
        };
        let (a, b) = (with(i), with(i + di));
        prop_assert!(b.per >= a.per - 1e-12 && a.per >= a.per_noise - 1e-12);
        prop_assert!(b.sinr_db <= a.sinr_db);
    }
}
