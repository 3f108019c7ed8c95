//! The checks of tests/book.rs that read the code's types or a run's outputs.

use crate::markdown::{Block, Page, Row};
use auv_agents::link::LinkProfile;
use auv_testbed::config::{DEFAULT_SCENARIO, Scenario};
use std::collections::BTreeMap;
use std::path::Path;

/// Keys the reference documents that the scenario types never see: the loader consumes them before the
/// types parse the file. `extends` is exercised by the walk-through test, which runs a file that uses it.
const LOADER_KEYS: &[&str] = &["extends"];

/// Keys documented ahead of their code (work being merged). Each must land in the types: once it does, this
/// test fails until the key is taken off this list, so the list cannot hide a key that never comes.
const PENDING: &[&str] = &[];

/// What a path of a serialized value is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// A table, or an array of tables (its entries' keys are the path's children).
    Table,
    /// A value; `None` in an optional field (its children, if any, are not visible).
    Leaf,
    Null,
}

/// Every dotted path of `v` under `prefix`.
fn walk(v: &serde_json::Value, prefix: &str, out: &mut BTreeMap<String, Kind>) {
    let join = |k: &str| if prefix.is_empty() { k.to_string() } else { format!("{prefix}.{k}") };
    match v {
        serde_json::Value::Object(m) => {
            if !prefix.is_empty() {
                out.insert(prefix.to_string(), Kind::Table);
            }
            for (k, x) in m {
                walk(x, &join(k), out);
            }
        }
        serde_json::Value::Array(a) if a.iter().any(|x| x.is_object()) => {
            out.insert(prefix.to_string(), Kind::Table);
            for x in a {
                walk(x, prefix, out);
            }
        }
        serde_json::Value::Null => {
            out.entry(prefix.to_string()).or_insert(Kind::Null);
        }
        _ => {
            let e = out.entry(prefix.to_string()).or_insert(Kind::Leaf);
            if *e == Kind::Null {
                *e = Kind::Leaf;
            }
        }
    }
}

/// Tables merge key by key; anything else in `over` replaces what `base` has.
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// The config path a reference heading names: `` `[control.mpc]` `` → `control.mpc`, `` `[[faults]]` `` →
/// `faults`, `` `profile` `` → `profile`, "Top level" → ``; `None` for any other heading.
fn section_of(heading: &str) -> Option<String> {
    if heading == "Top level" {
        return Some(String::new());
    }
    let inner = heading.strip_prefix('`')?.strip_suffix('`')?;
    Some(inner.trim_matches(|c| c == '[' || c == ']').to_string())
}

fn is_profile_part(headings: &[String]) -> bool {
    headings.first().is_some_and(|h| h == "Link profile files")
}

/// The documented keys of each part (scenario, profile), with the line that documents each.
fn documented(rows: &[Row]) -> [BTreeMap<String, usize>; 2] {
    let mut parts = [BTreeMap::new(), BTreeMap::new()];
    for r in rows {
        let Some(section) = r.headings.get(1).and_then(|h| section_of(h)) else { continue };
        let Some(key) = r.cells.first().and_then(|c| c.strip_prefix('`')).and_then(|c| c.strip_suffix('`')) else {
            continue;
        };
        let path = if section.is_empty() { key.to_string() } else { format!("{section}.{key}") };
        parts[usize::from(is_profile_part(&r.headings))].insert(path, r.line);
    }
    parts
}

fn scenario_keys(block: Option<&Block>, problems: &mut Vec<String>, out: &mut BTreeMap<String, Kind>) {
    let mut base: toml::Table = DEFAULT_SCENARIO.parse().expect("the embedded default parses as TOML");
    if let Some(b) = block {
        match b.text.parse::<toml::Table>() {
            Ok(t) => merge(&mut base, t),
            Err(e) => return problems.push(format!("docs/config.md:{}: not TOML: {e}", b.line)),
        }
    }
    let text = toml::to_string(&base).expect("a TOML table serializes");
    let line = block.map_or(0, |b| b.line);
    match Scenario::parse(&text) {
        Ok(s) => {
            walk(&serde_json::to_value(&s).expect("a scenario serializes"), "", out);
            if let Err(e) = s.resolve(None) {
                problems.push(format!("docs/config.md:{line}: the example parses but is refused: {e}"));
            }
        }
        Err(e) => problems.push(format!("docs/config.md:{line}: the example is not a scenario: {e}")),
    }
}

fn profile_keys(text: &str, origin: &str, problems: &mut Vec<String>, out: &mut BTreeMap<String, Kind>) {
    match LinkProfile::from_toml_str(text) {
        Ok(p) => walk(&serde_json::to_value(&p).expect("a profile serializes"), "profile", out),
        Err(e) => problems.push(format!("{origin}: not a link profile: {e}")),
    }
}

/// Compares one part's documented keys with the keys its types produced.
fn compare(documented: &BTreeMap<String, usize>, typed: &BTreeMap<String, Kind>, problems: &mut Vec<String>) {
    for (key, line) in documented {
        let exists = typed.contains_key(key);
        if PENDING.contains(&key.as_str()) {
            if exists {
                problems.push(format!("`{key}` has landed in the types: take it off PENDING in tests/book/checks.rs"));
            }
        } else if !exists && !LOADER_KEYS.contains(&key.as_str()) {
            problems.push(format!("docs/config.md:{line}: `{key}` is documented but no config type has it"));
        }
    }
    for (key, kind) in typed {
        let covered = match kind {
            Kind::Table => true,
            Kind::Leaf => documented.contains_key(key),
            Kind::Null => documented.keys().any(|d| d == key || d.starts_with(&format!("{key}."))),
        };
        if !covered {
            problems.push(format!("`{key}` is a config key with no row in docs/config.md"));
        }
    }
}

/// Every disagreement between docs/config.md and the config types.
pub fn reference_problems(page: &Page, repo: &Path) -> Vec<String> {
    let mut problems = Vec::new();
    let (mut scenario, mut profile) = (BTreeMap::new(), BTreeMap::new());
    scenario_keys(None, &mut problems, &mut scenario);
    for b in page.blocks.iter().filter(|b| b.info == "toml") {
        if is_profile_part(&b.headings) {
            profile_keys(&b.text, &format!("docs/config.md:{}", b.line), &mut problems, &mut profile);
        } else {
            scenario_keys(Some(b), &mut problems, &mut scenario);
        }
    }
    let mut shipped: Vec<_> =
        std::fs::read_dir(repo.join("configs/links")).unwrap().map(|e| e.unwrap().path()).collect();
    shipped.sort();
    for p in shipped {
        let text = std::fs::read_to_string(&p).unwrap();
        profile_keys(&text, &p.display().to_string(), &mut problems, &mut profile);
    }
    let [doc_scenario, doc_profile] = documented(&page.rows);
    compare(&doc_scenario, &scenario, &mut problems);
    compare(&doc_profile, &profile, &mut problems);
    problems
}

/// A cell that states a figure: not code, a number at its start (`2.10 → 311`, `≥ 8 s`, `90 %`) and at least
/// half of it digits and number punctuation (so "5 % LOE on AUV 2's X-axis" is prose, not a figure).
fn is_figure(cell: &str) -> bool {
    let t = cell.trim_start_matches(['*', '≥', '≤', '≈', '~', '<', '>', '−', '-', ' ']);
    if cell.starts_with('`') || !t.chars().next().is_some_and(|c| c.is_ascii_digit()) {
        return false;
    }
    let chars: Vec<char> = t.chars().filter(|c| !c.is_whitespace() && *c != '*').collect();
    let numeric = chars.iter().filter(|c| c.is_ascii_digit() || ".,%/×·−-–→".contains(**c)).count();
    2 * numeric >= chars.len()
}

fn has_date(s: &str) -> bool {
    let b = s.as_bytes();
    (0..b.len().saturating_sub(9)).any(|i| {
        let w = &b[i..i + 10];
        w[..2] == *b"20" && w[4] == b'-' && w[7] == b'-' && [2, 3, 5, 6, 8, 9].iter().all(|&j| w[j].is_ascii_digit())
    })
}

/// A code span on one of `lines` that names a command (per line: a fence's backticks do not pair up).
fn has_command(lines: &[String]) -> bool {
    lines.iter().any(|l| {
        l.split('`')
            .skip(1)
            .step_by(2)
            .any(|code| ["auvtb", "cargo ", "scripts/", "tests/"].iter().any(|c| code.contains(c)))
    })
}

/// Tables of measured figures (at least 3 and over 40 % of their body cells, first column aside, are figures) whose
/// source is not stated within the 15 lines before them: a date and a command in backticks.
pub fn unsourced_tables(page: &Page) -> Vec<(usize, String)> {
    let mut tables: Vec<Vec<&Row>> = Vec::new();
    for r in &page.rows {
        match tables.last_mut() {
            Some(t) if t.last().is_some_and(|l| l.line + 1 == r.line) => t.push(r),
            _ => tables.push(vec![r]),
        }
    }
    let mut out = Vec::new();
    for t in tables.iter().filter(|t| t.len() > 2) {
        let cells: Vec<&String> = t[2..].iter().flat_map(|r| r.cells.iter().skip(1)).collect();
        let figures = cells.iter().filter(|c| is_figure(c)).count();
        if figures < 3 || figures * 10 <= cells.len() * 4 {
            continue;
        }
        let start = t[0].line;
        let before = &page.lines[start.saturating_sub(16)..start - 1];
        if !(has_date(&before.join("\n")) && has_command(before)) {
            out.push((start, "a table of measured figures: say the command that regenerates it and the date (YYYY-MM-DD) in the 15 lines before it".to_string()));
        }
    }
    out
}

/// What docs/your-team.md says its commands leave behind, in `d`.
pub fn check_walk_through_outputs(d: &Path) {
    let run = d.join("results/seven-mpc-semi-s1");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["status"], "completed", "the seven-vehicle run: {}", m["status"]);
    let traj = std::fs::read_to_string(run.join("trajectories.csv")).unwrap();
    let vehicles: std::collections::BTreeSet<&str> = traj.lines().skip(1).filter_map(|l| l.split(',').nth(1)).collect();
    assert_eq!(vehicles.len(), 7, "trajectories.csv names vehicles {vehicles:?}");
    for f in ["run.mcap", "formation_xy.svg", "scenario.toml", "report.md"] {
        assert!(run.join(f).is_file(), "the run wrote no {f}");
    }
    let csv = std::fs::read_to_string(d.join("my-team/sweep/results.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col =
        |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}: {header:?}"));
    let (status, profile) = (col("status"), col("links.profile"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 12, "2 schemes × 3 profiles × 2 seeds");
    assert!(rows.iter().all(|r| r[status] == "completed"), "{csv}");
    let profiles: std::collections::BTreeSet<&str> = rows.iter().map(|r| r[profile]).collect();
    assert_eq!(profiles.len(), 3, "{profiles:?}");
    assert!(d.join("my-team/sweep/index.html").is_file(), "the sweep wrote no index.html");
}
