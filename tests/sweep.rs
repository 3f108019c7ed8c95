//! `auvtb sweep`'s contract, end to end through the binary: the CSV's columns and one row per run, every
//! column of every row equal to what `auvtb run --json` reports for the same point, the swept keys
//! reaching the runs (scenario keys and link-profile keys), the figures drawing the swept values,
//! `--resume` running only what is missing, and two shards merging to the CSV of one unsharded run.

mod common;

use common::{bin, scratch, short_scenario};
use std::path::Path;
use std::process::{Command, Output};

fn auvtb(args: &[&str]) -> Output {
    Command::new(bin()).args(args).output().expect("auvtb runs")
}

fn ok(args: &[&str]) -> String {
    let o = auvtb(args);
    assert!(o.status.success(), "auvtb {args:?} failed: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The CSV as rows of fields, the wall-clock column blanked (it is the only one two runs of one point do
/// not share).
fn table(dir: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    let mut rows: Vec<Vec<String>> = text.lines().map(|l| l.split(',').map(str::to_string).collect()).collect();
    let t = rows[0].iter().position(|c| c == "t_solve_median_s").expect("t_solve_median_s column");
    for r in rows.iter_mut().skip(1) {
        r[t].clear();
    }
    rows
}

fn col(rows: &[Vec<String>], name: &str) -> usize {
    rows[0].iter().position(|c| c == name).unwrap_or_else(|| panic!("no column {name}: {:?}", rows[0]))
}

/// One point of the grid run on its own by `auvtb run --json`, its scenario and link profile written here
/// (not by the sweep): `links.share_period` in the scenario, `loss.bernoulli` in a copy of the ideal profile.
fn run_point(d: &Path, scenario: &str, scheme: &str, seed: &str, period: &str, loss: &str) -> serde_json::Value {
    let tag = format!("{scheme}-{seed}-{period}-{loss}");
    let ideal = common::read_repo("configs/links/ideal.toml");
    let profile = d.join(format!("profile-{loss}.toml"));
    std::fs::write(&profile, format!("{ideal}\n[loss]\nbernoulli = {loss}\n")).unwrap();
    let text = std::fs::read_to_string(scenario).unwrap();
    assert!(!text.contains("[links]"), "the short scenario already has a [links] table");
    let point = d.join(format!("point-{tag}.toml"));
    std::fs::write(&point, format!("{text}\n[links]\nshare_period = {period}\n")).unwrap();
    let out = d.join(format!("run-{tag}"));
    let stdout = ok(&[
        "run",
        "--config",
        point.to_str().unwrap(),
        "--scheme",
        scheme,
        "--seed",
        seed,
        "--links",
        profile.to_str().unwrap(),
        "--in-process-direct",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let mut m: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    // The largest final position error over the vehicles, from the run's own trajectories.csv.
    let csv = std::fs::read_to_string(out.join("trajectories.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    let t_end = rows.last().unwrap()[0];
    let final_error = rows
        .iter()
        .filter(|r| r[0] == t_end)
        .map(|r| ((r[2] - r[8]).powi(2) + (r[3] - r[9]).powi(2)).sqrt())
        .fold(0.0f64, f64::max);
    m["final_error_from_trajectories"] = final_error.into();
    m
}

/// Every column of a sweep row against the same point's `auvtb run --json` (the wall-clock solve time
/// only as a positive number: it differs from run to run).
fn cross_check(rows: &[Vec<String>], r: &[String], m: &serde_json::Value) {
    let cell = |name: &str| r[col(rows, name)].as_str();
    let num =
        |name: &str| -> f64 { cell(name).parse().unwrap_or_else(|_| panic!("{name} = {:?} in {r:?}", cell(name))) };
    let close = |name: &str, want: f64| {
        let got = num(name);
        assert!((got - want).abs() <= 1e-12 * want.abs().max(1e-300), "{name}: sweep {got}, run {want} ({r:?})");
    };
    assert_eq!(cell("status"), m["status"].as_str().unwrap(), "{r:?}");
    let metrics = &m["metrics"];
    for name in ["j_x", "j_xt", "j_x_s", "j_xt_s", "j_u", "j_total"] {
        close(name, metrics[name].as_f64().unwrap_or_else(|| panic!("run has no {name}: {metrics}")));
    }
    match metrics["t_s"].as_f64() {
        Some(t) => close("t_s", t),
        None => assert_eq!(cell("t_s"), "", "t_s: the run did not settle ({r:?})"),
    }
    close("final_error", m["final_error_from_trajectories"].as_f64().unwrap());
    let totals = &m["links"]["totals"];
    for name in ["offered", "delivered", "bytes_on_air"] {
        close(name, totals[name].as_f64().unwrap_or_else(|| panic!("run has no links.totals.{name}: {totals}")));
    }
    let dropped: f64 = totals["dropped"].as_object().unwrap().values().map(|v| v.as_f64().unwrap()).sum();
    close("dropped", dropped);
    let delivered = totals["delivered"].as_f64().unwrap();
    if delivered > 0.0 {
        close("mean_delay_s", totals["delay_sum_s"].as_f64().unwrap() / delivered);
    } else {
        assert_eq!(cell("mean_delay_s"), "", "mean_delay_s without a delivery ({r:?})");
    }
    // The sweep's scenario has no fault: every FDI decision would be a false alarm, and there is none to time.
    let events = m["stats"]["fdi_events"].as_array().map_or(0, Vec::len) as f64;
    close("fdi_decisions", events);
    close("fdi_false_alarms", 0.0);
    assert_eq!((cell("fdi_delay_s"), cell("fdi_error")), ("", ""), "no fault, no delay or error ({r:?})");
    assert!(cell("t_solve_median_s").parse::<f64>().is_ok_and(|t| t >= 0.0), "t_solve_median_s: {r:?}");
    let error = m["failure"].as_str().or(m["control_error"].as_str()).unwrap_or("");
    assert_eq!(cell("error"), error, "{r:?}");
}

const SET: [&str; 4] = ["--set", "links.share_period=0.2,0.4", "--set", "profile.loss.bernoulli=0,0.6"];

fn sweep(scenario: &str, out: &Path, extra: &[&str]) -> String {
    let mut args = vec!["sweep", "--config", scenario, "--schemes", "lqr-distributed,mpc-semi", "--seeds", "1..3"];
    args.extend(SET);
    args.extend(["--jobs", "2", "--out", out.to_str().unwrap()]);
    args.extend(extra);
    ok(&args)
}

#[test]
fn sweep_writes_the_csv_contract_resumes_and_merges_shards() {
    let d = scratch("sweep");
    let scenario = short_scenario(&d, 4.0);
    let scenario = scenario.to_str().unwrap();
    let full = d.join("full");
    let said = sweep(scenario, &full, &[]);
    assert!(said.contains("ran 16, skipped 0"), "{said}");
    let timed = {
        let text = std::fs::read_to_string(full.join("results.csv")).unwrap();
        text.lines().map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>()).collect::<Vec<_>>()
    };

    // The columns, in order, and one row per point of the 2 × 2 × 2 schemes × 2 seeds grid.
    let rows = table(&full);
    let header: Vec<&str> = rows[0].iter().map(String::as_str).collect();
    assert_eq!(
        header,
        [
            "scheme",
            "seed",
            "links.share_period",
            "profile.loss.bernoulli",
            "status",
            "formulation",
            "j_x",
            "j_xt",
            "j_x_s",
            "j_xt_s",
            "j_u",
            "j_total",
            "t_s",
            "final_error",
            "offered",
            "delivered",
            "dropped",
            "bytes_on_air",
            "mean_delay_s",
            "fdi_decisions",
            "fdi_false_alarms",
            "fdi_delay_s",
            "fdi_error",
            "t_solve_median_s",
            "error"
        ]
    );
    assert_eq!(rows.len(), 17);
    let points: std::collections::BTreeSet<&[String]> = rows[1..].iter().map(|r| &r[..4]).collect();
    assert_eq!(points.len(), 16, "one row per point");
    let (status, offered, dropped, jx) =
        (col(&rows, "status"), col(&rows, "offered"), col(&rows, "dropped"), col(&rows, "j_x"));
    assert!(rows[1..].iter().all(|r| r[status] == "completed"), "{rows:?}");
    // The short scenario is cut from ch3-nominal, which states the thesis's formulation.
    let formulation = col(&rows, "formulation");
    assert!(rows[1..].iter().all(|r| r[formulation] == "thesis"), "{rows:?}");
    // The swept keys reach the runs: a 0.4 s share period offers half the shares of 0.2 s; a 60 % loss in
    // the profile drops about 60 % of the shares, none without it; the seed changes the run.
    let num = |r: &Vec<String>, c: usize| r[c].parse::<f64>().unwrap_or_else(|_| panic!("{r:?} col {c}"));
    let find = |scheme: &str, seed: &str, period: &str, loss: &str| {
        rows[1..].iter().find(|r| r[0] == scheme && r[1] == seed && r[2] == period && r[3] == loss).unwrap()
    };
    let base = find("mpc-semi", "1", "0.2", "0");
    let slow = find("mpc-semi", "1", "0.4", "0");
    let lossy = find("mpc-semi", "1", "0.2", "0.6");
    assert_eq!(num(base, dropped), 0.0, "the short scenario's profile is ideal: {base:?}");
    assert!((num(slow, offered) / num(base, offered) - 0.5).abs() < 0.05, "{slow:?} vs {base:?}");
    let frac = num(lossy, dropped) / num(lossy, offered);
    assert!((0.45..0.75).contains(&frac), "60 % loss dropped {frac} of the shares: {lossy:?}");
    assert_ne!(num(base, jx), num(find("mpc-semi", "2", "0.2", "0"), jx), "seed 2 ran like seed 1");
    // Every column of every row is what `auvtb run` reports for that point (a swapped or misfilled column
    // cannot pass: the runs differ in every metric).
    for r in &timed[1..] {
        cross_check(&timed, r, &run_point(&d, scenario, &r[0], &r[1], &r[2], &r[3]));
    }
    // sweep.json and the figures.
    let sj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(full.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(sj["points"], 16);
    assert_eq!(sj["grid"]["axes"][1]["key"], "profile.loss.bernoulli");
    assert!(sj["resolved_base"].as_str().unwrap().contains("[links]"));
    // The figures: SVG documents titled with the metric and the swept key, one legend entry per line
    // (scheme), the swept values on the x axis; the page embeds every figure.
    for (f, title, ticks) in [
        ("plots/j_x-vs-links_share_period.svg", "J_x against links.share_period", ["0.2", "0.4"]),
        ("plots/delivery-vs-profile_loss_bernoulli.svg", "against profile.loss.bernoulli", ["0", "0.6"]),
    ] {
        let text = std::fs::read_to_string(full.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(
            text.trim_start().starts_with("<svg") && text.trim_end().ends_with("</svg>"),
            "{f}: not an SVG document"
        );
        assert!(text.contains(title), "{f}: no title {title:?}");
        for scheme in ["lqr-distributed", "mpc-semi"] {
            assert!(text.contains(scheme), "{f}: no line for {scheme}");
        }
        // Tick labels are `<text>` elements holding a number (plotters writes the value on its own line,
        // with the round-off of its tick arithmetic, e.g. 0.19999999999999998 for 0.2).
        let labels: Vec<f64> = text
            .split("<text")
            .skip(1)
            .filter_map(|t| t.split_once('>').and_then(|(_, rest)| rest.split('<').next()))
            .filter_map(|v| v.trim().parse().ok())
            .collect();
        for t in ticks {
            let t: f64 = t.parse().unwrap();
            assert!(labels.iter().any(|l| (l - t).abs() < 1e-9), "{f}: no x tick {t} among {labels:?}");
        }
        assert!(text.matches("<polyline").count() >= 2, "{f}: fewer than two lines");
    }
    let html = std::fs::read_to_string(full.join("index.html")).unwrap();
    for f in ["plots/j_x-vs-links_share_period.svg", "plots/delivery-vs-profile_loss_bernoulli.svg"] {
        assert!(html.contains(&format!("<img src=\"{f}\"")), "index.html does not embed {f}");
    }

    // An existing sweep is not overwritten without --resume.
    let o = auvtb(&["sweep", "--config", scenario, "--out", full.to_str().unwrap()]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--resume"));

    // --resume after a sweep killed mid-write: 5 rows lost, a sixth cut short.
    let csv = full.join("results.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let kept = format!("{}\n{}", lines[..11].join("\n"), &lines[11][..12]);
    std::fs::write(&csv, kept).unwrap();
    let said = sweep(scenario, &full, &["--resume"]);
    assert!(said.contains("ran 6, skipped 10"), "{said}");
    assert_eq!(table(&full), rows, "the resumed sweep's CSV");
    let said = sweep(scenario, &full, &["--resume"]);
    assert!(said.contains("ran 0, skipped 16"), "{said}");

    // Two shards merge to the unsharded CSV; one shard alone does not merge.
    let (s1, s2, merged) = (d.join("s1"), d.join("s2"), d.join("merged"));
    assert!(sweep(scenario, &s1, &["--shard", "1/2"]).contains("ran 8,"));
    assert!(sweep(scenario, &s2, &["--shard", "2/2"]).contains("ran 8,"));
    let m = merged.to_str().unwrap();
    let o = auvtb(&["sweep", "merge", s1.to_str().unwrap(), "--out", m]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("8 of the grid's 16"));
    ok(&["sweep", "merge", s1.to_str().unwrap(), s2.to_str().unwrap(), "--out", m]);
    assert_eq!(table(&merged), rows, "merged shards");
    // A directory of another sweep is no shard of this one.
    let other = d.join("other");
    ok(&["sweep", "--config", scenario, "--schemes", "lqr", "--out", other.to_str().unwrap()]);
    let o = auvtb(&["sweep", "merge", s1.to_str().unwrap(), other.to_str().unwrap(), "--out", m]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("not a shard"));
}

/// Bad input stops the sweep before any run, with one line naming the argument or the point and key.
#[test]
fn sweep_refuses_bad_input() {
    let d = scratch("sweep-bad");
    let scenario = short_scenario(&d, 4.0);
    let scenario = scenario.to_str().unwrap();
    let out = d.join("o");
    let out = out.to_str().unwrap();
    for (args, says) in [
        (vec!["--set", "links.nope=1"], "links.nope=1"),
        (vec!["--set", "profile.loss.bernoulli=2"], "profile.loss.bernoulli=2"),
        (vec!["--set", "links.profile=atlantis"], "atlantis"),
        (vec!["--set", "links.share_period"], "KEY=V1"),
        (vec!["--set", "fdi.error=0.1", "--set", "fdi.error=0.2"], "swept twice"),
        (vec!["--schemes", "mpc,lqr"], "unknown scheme"),
        (vec!["--seeds", "3..1"], "--seeds"),
        (vec!["--seeds", "5-2"], "--seeds \"5-2\": 5-2 runs backwards: give 2-5"),
        (vec!["--seeds", "1,,3"], "--seeds \"1,,3\": an empty item"),
        (vec!["--seeds", "1-3,2"], "seed 2 is named twice"),
        (vec!["--shard", "3/2"], "--shard"),
        (vec!["--shard", "auto"], "--shard auto: SLURM_ARRAY_TASK_ID is not set"),
    ] {
        let mut a = vec!["sweep", "--config", scenario, "--out", out];
        a.extend(&args);
        let o = Command::new(bin())
            .args(&a)
            .env_remove("SLURM_ARRAY_TASK_ID")
            .env_remove("SLURM_ARRAY_TASK_MIN")
            .env_remove("SLURM_ARRAY_TASK_COUNT")
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} ran");
        assert!(err.contains(says), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(!Path::new(out).join("results.csv").exists(), "{args:?} wrote results");
    }
}

/// `--shard auto` in a Slurm array task (task 2 of 2, array 1-2) runs that task's half of the grid, and
/// the header, sweep.json and the page list the seeds as resolved (`1-3,7`: four seeds).
#[test]
fn shard_auto_takes_the_slurm_array_task_and_lists_the_seeds() {
    let d = scratch("sweep-auto");
    let scenario = short_scenario(&d, 2.0);
    let out = d.join("o");
    let o = Command::new(bin())
        .args(["sweep", "--config", scenario.to_str().unwrap(), "--schemes", "lqr", "--seeds", "1-3,7"])
        .args(["--shard", "auto", "--jobs", "1", "--out", out.to_str().unwrap()])
        .env("SLURM_ARRAY_TASK_ID", "2")
        .env("SLURM_ARRAY_TASK_MIN", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "2")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("4 points in the grid (4 seeds: 1, 2, 3, 7), 2 to run here (shard 2/2)"), "{err}");
    // Points 1 and 3 of the grid (0-based): seeds 2 and 7.
    let rows = table(&out);
    let seeds: Vec<&str> = rows.iter().skip(1).map(|r| r[col(&rows, "seed")].as_str()).collect();
    assert_eq!(seeds, ["2", "7"]);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(json["grid"]["seeds"], serde_json::json!([1, 2, 3, 7]));
    assert_eq!(json["shard"], serde_json::json!({"k": 2, "n": 2}));
    let page = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(page.contains("4 seeds: 1, 2, 3, 7."), "{page}");
}
