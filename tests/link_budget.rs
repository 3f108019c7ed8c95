//! `auvtb link-budget`: the sonar equation of a profile's physical layer as a field engineer reads it —
//! the JSON fields issue 31 names, the calibrated ranges, the sea's effect, and one-line refusals (exit 2).

mod common;

use common::{bin, repo};
use std::process::{Command, Output};

fn auvtb(args: &[&str]) -> Output {
    Command::new(bin()).arg("link-budget").args(args).current_dir(repo()).output().expect("auvtb runs")
}

fn json(args: &[&str]) -> serde_json::Value {
    let mut all = args.to_vec();
    all.push("--json");
    let out = auvtb(&all);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{args:?}: not JSON ({e})"))
}

fn num(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} is not a number in {v}"))
}

/// Thorp's absorption [dB/km], f in kHz (Thorp 1967), written out here so the test does not use the code.
fn thorp(f: f64) -> f64 {
    let f2 = f * f;
    0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003
}

#[test]
fn json_has_the_fields_the_issue_names() {
    let v = json(&["--profile", "evologics-s2c-im", "--range", "100,500,1000,2000"]);
    assert_eq!(num(&v, "frequency_khz"), 26.0);
    assert_eq!(num(&v, "spreading"), 1.5);
    let ranges = v["ranges"].as_array().expect("ranges is an array");
    assert_eq!(ranges.len(), 4);
    let mut last_per = -1.0;
    for (row, want) in ranges.iter().zip([100.0, 500.0, 1000.0, 2000.0]) {
        for key in ["range_m", "tl_db", "nl_db", "snr_db", "ebn0_db", "ber", "per"] {
            assert!(row[key].is_number(), "{key} missing in {row}");
        }
        assert_eq!(num(row, "range_m"), want);
        // TL = k·10·log10(d) + α(f)·d/1000, k = 1.5.
        let tl = 15.0 * want.log10() + thorp(26.0) * want / 1000.0;
        assert!((num(row, "tl_db") - tl).abs() < 1e-9, "TL at {want} m: {} vs {tl}", num(row, "tl_db"));
        // Eb/N0 = SNR + 10·log10(B/R_b) = SNR + 10·log10(16 000/720).
        let gain = 10.0 * (16_000.0f64 / 720.0).log10();
        assert!((num(row, "ebn0_db") - num(row, "snr_db") - gain).abs() < 1e-9);
        let per = num(row, "per");
        assert!((0.0..=1.0).contains(&per) && per >= last_per, "PER not monotone in range: {ranges:?}");
        last_per = per;
    }
    let r50 = num(&v, "range_per_half_m");
    assert!((r50 - 1000.0).abs() < 5.0, "EvoLogics calibrated at 1000 m, got {r50}");
    // Default ranges when none given.
    assert_eq!(json(&["--profile", "evologics-s2c-im"])["ranges"].as_array().unwrap().len(), 8);
}

#[test]
fn every_shipped_modem_reaches_per_half_at_its_documented_range_and_less_in_a_rougher_sea() {
    for (profile, documented) in [("evologics-s2c-im", 1000.0), ("whoi-umodem-fsk", 3000.0), ("wl-m64", 200.0)] {
        let r50 = num(&json(&["--profile", profile]), "range_per_half_m");
        assert!((r50 / documented - 1.0).abs() < 0.005, "{profile}: PER = 0.5 at {r50} m, documented {documented}");
        let windy = num(&json(&["--profile", profile, "--wind", "15"]), "range_per_half_m");
        let calm = num(&json(&["--profile", profile, "--wind", "1"]), "range_per_half_m");
        let busy = num(&json(&["--profile", profile, "--shipping", "1"]), "range_per_half_m");
        assert!(windy < r50 && r50 < calm, "{profile}: wind 15 / 5 / 1 m/s → {windy} / {r50} / {calm} m");
        assert!(busy <= r50, "{profile}: shipping 1 → {busy} m, 0.5 → {r50} m");
    }
    // A profile file works as well as a built-in name.
    let file = repo().join("configs/links/wl-m64.toml");
    let v = json(&["--profile", file.to_str().unwrap(), "--range", "200"]);
    assert_eq!(num(&v, "frequency_khz"), 46.75);
}

#[test]
fn the_table_names_the_range_at_per_half() {
    let out = auvtb(&["--profile", "evologics-s2c-im", "--range", "1000"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for needle in ["TL_dB", "NL_dB", "SNR_dB", "EbN0_dB", "BER", "PER", "PER = 0.5 at "] {
        assert!(text.contains(needle), "{needle:?} missing:\n{text}");
    }
}

#[test]
fn bad_input_is_one_line_and_exit_2() {
    let cases: [(&[&str], &[&str]); 6] = [
        (&["--profile", "no-such-modem"], &["--profile", "unknown link profile", "evologics-s2c-im"]),
        (&["--profile", "ideal"], &["--profile ideal", "no [physics] section"]),
        (&["--profile", "evologics-s2c-im", "--wind", "-3"], &["--wind", "physics.wind"]),
        (&["--profile", "evologics-s2c-im", "--shipping", "2"], &["--shipping", "physics.shipping"]),
        (&["--profile", "evologics-s2c-im", "--range", "100,0"], &["--range", "metres > 0"]),
        (&["--range", "100"], &["--profile"]),
    ];
    for (args, needles) in cases {
        let out = auvtb(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: one line expected, got {err}");
        for n in needles {
            assert!(err.contains(n), "{args:?}: {n:?} missing in {err}");
        }
        assert!(!err.contains("panicked") && out.stdout.is_empty(), "{args:?}");
    }
}
