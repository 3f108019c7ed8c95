//! `auvtb report thesis`: end to end on the linear plant (quick: C12's sweep is tested in the library).

mod common;

use common::{bin, fresh, read};
use std::process::Command;

/// The verdicts of `auvtb report thesis --plant linear --quick` (seeded, deterministic runs; C12's sweep is
/// skipped; C7 is wall-clock and not pinned). A change that moves one is a change of a reproduced result: look
/// at the report, then update this list on purpose.
const LINEAR_QUICK_VERDICTS: [Option<&str>; 15] = [
    Some("does-not-hold"), // C1: linear-plant MPC J_x: centralized 1.78 ≮ semi 1.77
    Some("holds"),         // C2
    Some("does-not-hold"), // C3: semi J_x^s 0.129 > 0.1
    Some("does-not-hold"), // C4: game J_x̃ 16.5 ≮ 16.5
    Some("holds"),         // C5
    Some("does-not-hold"), // C6: cooperative J_x̃ and J_total not lower
    None,                  // C7
    Some("does-not-hold"), // C8: mpc-centralized J_x^s 0.220 > 0.2
    Some("does-not-hold"), // C9
    Some("does-not-hold"), // C10
    Some("holds"),         // C11
    Some("not-evaluated"), // C12: --quick
    Some("does-not-hold"), // C13
    Some("holds"),         // C14
    Some("holds"),         // C15
];

/// The same report's verdicts in the robust formulation (offset-free tracking and the leader observer on),
/// pinned as [`LINEAR_QUICK_VERDICTS`] are (measured 2026-12-23; C7 is wall-clock and not pinned).
const ROBUST_LINEAR_QUICK_VERDICTS: [Option<&str>; 15] = [
    Some("holds"),         // C1: MPC J_x 1.77 < 1.77 < 1.82
    Some("holds"),         // C2
    Some("does-not-hold"), // C3: J_x^s semi 0.016 not the lowest
    Some("does-not-hold"), // C4: game J_x̃ 16.5 ≮ 16.5
    Some("holds"),         // C5
    Some("does-not-hold"), // C6
    None,                  // C7
    Some("does-not-hold"), // C8
    Some("does-not-hold"), // C9
    Some("does-not-hold"), // C10
    Some("does-not-hold"), // C11
    Some("not-evaluated"), // C12: --quick
    Some("holds"),         // C13
    Some("holds"),         // C14
    Some("does-not-hold"), // C15
];

#[test]
fn report_thesis_linear_writes_md_and_json_with_every_claim() {
    let out = fresh("linear");
    let o = Command::new(bin())
        .args(["report", "thesis", "--plant", "linear", "--quick", "--out"])
        .arg(&out)
        .output()
        .expect("auvtb runs");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "exit {:?}\n{stdout}\n{}", o.status, String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("Table 4.13") && stdout.contains("C15"), "{stdout}");
    let md = read(&out.join("report.md"));
    for t in ["3.6", "3.7", "3.8", "4.1", "4.4", "4.10", "4.13"] {
        assert!(md.contains(&format!("### Table {t}:")), "report.md lacks Table {t}");
    }
    let json: serde_json::Value = serde_json::from_str(&read(&out.join("report.json"))).expect("json");
    let all_claims = json["claims"].as_array().expect("claims array");
    assert_eq!(all_claims.len(), 30, "15 claims in each of two formulations");
    let claims: Vec<&serde_json::Value> = all_claims.iter().filter(|c| c["formulation"] == "thesis").collect();
    let offset_free: Vec<&serde_json::Value> = all_claims.iter().filter(|c| c["formulation"] == "robust").collect();
    assert_eq!((claims.len(), offset_free.len()), (15, 15));
    for (i, want) in ROBUST_LINEAR_QUICK_VERDICTS.iter().enumerate() {
        let id = format!("C{}", i + 1);
        let c = offset_free.iter().find(|c| c["id"] == id.as_str()).unwrap_or_else(|| panic!("robust {id} missing"));
        let v = c["verdict"].as_str().expect("verdict");
        let detail = c["detail"].as_str().unwrap_or("");
        assert!(!detail.is_empty(), "robust {id}: detail");
        match *want {
            None => assert!(["holds", "does-not-hold"].contains(&v), "robust {id}: {v}: {detail}"),
            Some(w) => assert_eq!(v, w, "robust {id}: {detail}"),
        }
    }
    for (i, want) in LINEAR_QUICK_VERDICTS.iter().enumerate() {
        let id = format!("C{}", i + 1);
        let c = claims.iter().find(|c| c["id"] == id.as_str()).unwrap_or_else(|| panic!("{id} missing"));
        assert_eq!(c["plant"], "linear");
        let v = c["verdict"].as_str().expect("verdict");
        let detail = c["detail"].as_str().unwrap_or("");
        assert!(!detail.is_empty(), "{id}: detail");
        assert!(c["numbers"].is_object(), "{id}: numbers");
        match *want {
            // C7 compares wall-clock solve times: evaluated, but either verdict is possible on a loaded machine.
            None => assert!(["holds", "does-not-hold"].contains(&v), "{id}: {v}: {detail}"),
            Some(w) => assert_eq!(v, w, "{id}: {detail}"),
        }
        if v != "not-evaluated" {
            assert!(!c["numbers"].as_object().map(|m| m.is_empty()).unwrap_or(true), "{id}: no numbers");
        }
    }
    // The verdicts follow from the numbers the report prints beside them (recomputed here for the ordering
    // and specification claims).
    let claim = |id: &str| claims.iter().find(|c| c["id"] == id).unwrap();
    let num = |id: &str, key: &str| -> f64 {
        claim(id)["numbers"][key].as_f64().unwrap_or_else(|| panic!("{id}: number {key:?} missing or null"))
    };
    let verdict = |ok: bool| if ok { "holds" } else { "does-not-hold" };
    let n = |id: &str, scheme: &str, m: &str, cfg: &str| num(id, &format!("{scheme} {m} (ch{cfg})"));
    let order = |id: &str, fam: [&str; 3]| {
        ["J_x", "J_x̃"].iter().all(|m| {
            let v: Vec<f64> = fam.iter().map(|s| n(id, s, m, "3-nominal")).collect();
            v[0] < v[1] && v[1] < v[2]
        })
    };
    let mpc = ["mpc-centralized", "mpc-semi", "mpc-decentralized"];
    let game = ["game-centralized", "game-semi", "game-decentralized"];
    assert_eq!(claim("C1")["verdict"], verdict(order("C1", mpc)));
    assert_eq!(claim("C4")["verdict"], verdict(order("C4", game)));
    let xs = |id: &str, s: &str, cfg: &str| n(id, s, "J_x^s", cfg);
    let c3 = xs("C3", mpc[1], "3-nominal") <= 0.1
        && xs("C3", mpc[2], "3-nominal") >= xs("C3", mpc[0], "3-nominal")
        && xs("C3", mpc[2], "3-nominal") >= xs("C3", mpc[1], "3-nominal");
    assert_eq!(claim("C3")["verdict"], verdict(c3));
    for (id, cfg, with_game) in
        [("C8", "4-loe5-norecovery", false), ("C9", "4-loe20-fdi20", false), ("C10", "4-loe40-fdi7", true)]
    {
        let ok = xs(id, mpc[0], cfg) <= 0.2
            && xs(id, mpc[1], cfg) <= 0.2
            && xs(id, mpc[2], cfg) > 0.2
            && (!with_game || (xs(id, game[0], cfg) <= 0.2 && xs(id, game[1], cfg) <= 0.2));
        assert_eq!(claim(id)["verdict"], verdict(ok), "{id}");
    }
    let c13 = ["4-multi-2-4", "4-multi-2-4-5"]
        .iter()
        .all(|cfg| [mpc[0], mpc[1], game[0], game[1]].iter().all(|s| xs("C13", s, cfg) <= 0.2));
    assert_eq!(claim("C13")["verdict"], verdict(c13));
    assert_eq!(json["tables"].as_array().map(Vec::len), Some(32));
    // The single-leader comparison: every scheme on both teams in both formulations; with offset-free
    // tracking every chapter-3 scheme ends with J_x^s ≤ 0.1 on both teams, while the thesis's formulation
    // misses it on the single-leader team for the centralized MPC (its steady offset under the current).
    let sl = json["single_leader"].as_array().expect("single_leader");
    assert_eq!(sl.len(), 2);
    for t in sl {
        let rows = t["rows"].as_array().expect("rows");
        assert_eq!(rows.len(), 9, "{t}");
        for r in rows {
            let jx = |k: &str, i: usize| r[k][i].as_f64().unwrap_or_else(|| panic!("{k}[{i}] of {r}"));
            let (all, single) = (jx("all_pinned", 0), jx("single_leader", 0));
            assert!((r["ratio"].as_f64().unwrap() - single / all).abs() < 1e-9 * single, "{r}");
            if t["formulation"] == "robust" {
                assert!(
                    jx("all_pinned", 1) <= 0.1 && jx("single_leader", 1) <= 0.1 || r["scheme"] == "lqr-distributed",
                    "{r}"
                );
            }
        }
        if t["formulation"] == "thesis" {
            let row = rows.iter().find(|r| r["scheme"] == "mpc-centralized").unwrap();
            assert!(row["single_leader"][1].as_f64().unwrap() > 0.1, "{row}");
        }
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn report_rejects_a_bad_plant() {
    let o = Command::new(bin()).args(["report", "thesis", "--plant", "quadratic"]).output().expect("auvtb runs");
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(String::from_utf8_lossy(&o.stderr).lines().count(), 1);
}
