//! `auvtb report thesis`: end to end on the linear plant (quick: C12's sweep is tested in the library).

use std::path::PathBuf;
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auvtb-report-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn report_thesis_linear_writes_md_and_json_with_every_claim() {
    let out = scratch("linear");
    let o = Command::new(env!("CARGO_BIN_EXE_auvtb"))
        .args(["report", "thesis", "--plant", "linear", "--quick", "--out"])
        .arg(&out)
        .output()
        .expect("auvtb runs");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "exit {:?}\n{stdout}\n{}", o.status, String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("Table 4.13") && stdout.contains("C15"), "{stdout}");
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    for t in ["3.6", "3.7", "3.8", "4.1", "4.4", "4.10", "4.13"] {
        assert!(md.contains(&format!("### Table {t}:")), "report.md lacks Table {t}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).expect("report.json")).expect("json");
    let claims = json["claims"].as_array().expect("claims array");
    for i in 1..=15 {
        let id = format!("C{i}");
        let c = claims.iter().find(|c| c["id"] == id.as_str()).unwrap_or_else(|| panic!("{id} missing"));
        assert_eq!(c["plant"], "linear");
        let v = c["verdict"].as_str().expect("verdict");
        assert!(["holds", "does-not-hold", "not-evaluated"].contains(&v), "{id}: {v}");
        assert!(c["numbers"].is_object(), "{id}: numbers");
        assert!(!c["detail"].as_str().unwrap_or("").is_empty(), "{id}: detail");
        if v != "not-evaluated" {
            assert!(!c["numbers"].as_object().map(|m| m.is_empty()).unwrap_or(true), "{id}: no numbers");
        }
    }
    assert_eq!(claims.len(), 15);
    assert_eq!(json["tables"].as_array().map(Vec::len), Some(16));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn report_rejects_a_bad_plant() {
    let o = Command::new(env!("CARGO_BIN_EXE_auvtb"))
        .args(["report", "thesis", "--plant", "quadratic"])
        .output()
        .expect("auvtb runs");
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(String::from_utf8_lossy(&o.stderr).lines().count(), 1);
}
