//! End-to-end tests of the `auvtb` binary: the CLI contract other tools rely on.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn auvtb(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_auvtb")).args(args).current_dir(cwd).output().expect("auvtb runs")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("auvtb-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// FNV-1a, enough to compare recordings.
fn hash(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325u64, |h, b| (h ^ u64::from(*b)).wrapping_mul(0x100000001b3))
}

#[test]
fn default_run_prints_the_table_and_writes_results() {
    let d = scratch("default");
    let out = auvtb(&[], &d);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    for word in ["J_x", "J_x~", "J_u", "J_total", "t_s"] {
        assert!(stdout.contains(word), "table lacks {word}:\n{stdout}");
    }
    let run = d.join("results/ch3-nominal-lqr-s1");
    for f in [
        "metrics.json",
        "trajectories.csv",
        "report.md",
        "error_x.svg",
        "error_y.svg",
        "error_psi.svg",
        "error_surge.svg",
        "thrust_x.svg",
    ] {
        assert!(run.join(f).is_file(), "missing {f}");
    }
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["status"], "completed");
    let jx = m["metrics"]["j_x"].as_f64().unwrap();
    assert!(jx > 0.1 && jx < 10.0, "J_x = {jx}");
    // The baseline LQR tracks: the steady-state error is within the thesis's specification band.
    assert!(m["metrics"]["j_x_s"].as_f64().unwrap() < 0.3);
    let csv = std::fs::read_to_string(run.join("trajectories.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 201 * 5);
}

#[test]
fn same_seed_is_byte_identical_other_seed_differs() {
    let d = scratch("seeds");
    let traj = |dir: &str, seed: &str| {
        let out = auvtb(&["run", "--seed", seed, "--out", dir], &d);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        std::fs::read(d.join(dir).join("trajectories.csv")).unwrap()
    };
    let a = traj("a", "7");
    let b = traj("b", "7");
    let c = traj("c", "8");
    assert_eq!(hash(&a), hash(&b));
    assert_eq!(a, b);
    assert_ne!(hash(&a), hash(&c));
    // The initial state is the same; the noise (and so the commands) is not.
    let first =
        |t: &[u8]| String::from_utf8_lossy(t).lines().nth(1).unwrap().split(',').take(8).collect::<Vec<_>>().join(",");
    assert_eq!(first(&a), first(&c));
}

#[test]
fn json_flag_prints_metrics_json() {
    let d = scratch("json");
    let out = auvtb(&["run", "--json", "--out", "r"], &d);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is JSON");
    assert_eq!(v["scheme"], "lqr");
    assert!(v["metrics"]["j_total"].as_f64().unwrap() > 0.0);
}

#[test]
fn model_json_matches_an_independent_zoh() {
    let d = scratch("model");
    let out =
        auvtb(&["model", "--json", "--config", repo().join("configs/thesis/ch3-nominal.toml").to_str().unwrap()], &d);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let get = |k: &str| -> Vec<Vec<f64>> {
        v[k].as_array()
            .unwrap()
            .iter()
            .map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect())
            .collect()
    };
    // Independent model at rest: ẋ = [u, v, r, −d/m ν + τ/m]. A and B in closed form:
    // velocity i decays as e^{−a_i T}, a_i = d_i/m_i; position integrates it.
    let (m, dmp, ts) = ([200.0f64, 250.0, 80.0], [170.0f64, 100.0, 50.0], 0.2f64);
    let a = get("A");
    let b = get("B");
    for i in 0..3 {
        let ai = dmp[i] / m[i];
        let e = (-ai * ts).exp();
        let mut want_a = vec![vec![0.0; 6]; 6];
        for (k, row) in want_a.iter_mut().enumerate().take(3) {
            row[k] = 1.0;
        }
        want_a[i][3 + i] = (1.0 - e) / ai;
        want_a[3 + i][3 + i] = e;
        for c in 0..6 {
            assert!((a[i][c] - want_a[i][c]).abs() < 1e-9, "A[{i}][{c}]");
            assert!((a[3 + i][c] - want_a[3 + i][c]).abs() < 1e-9, "A[{}][{c}]", 3 + i);
        }
        let b_vel = (1.0 - e) / dmp[i];
        let b_pos = (ts - (1.0 - e) / ai) / dmp[i];
        for (c, (bv, bp)) in b[3 + i].iter().zip(&b[i]).enumerate() {
            let (wv, wp) = if c == i { (b_vel, b_pos) } else { (0.0, 0.0) };
            assert!((bv - wv).abs() < 1e-9, "B[{}][{c}]", 3 + i);
            assert!((bp - wp).abs() < 1e-9, "B[{i}][{c}]");
        }
    }
    assert_eq!(v["eigenvalues"].as_array().unwrap().len(), 6);
}

#[test]
fn broken_configs_exit_nonzero_with_one_line() {
    let d = scratch("broken");
    let base = std::fs::read_to_string(repo().join("configs/thesis/ch3-nominal.toml")).unwrap();
    let cases = [
        ("ts", base.replace("ts = 0.2", "ts = 0.0"), "model.ts"),
        (
            "graph",
            base.replace("topology = \"ring\"", "topology = { edges = [[1, 2], [2, 3], [4, 5]] }"),
            "not connected",
        ),
        ("dup", base.replace("id = 2", "id = 1"), "duplicate"),
        ("scheme", base.replace("scheme = \"lqr\"", "scheme = \"nope\""), "unknown scheme"),
        ("offsets", base.replace("offset = [0.0, -6.0, 0.0]", "offset = [0.0, -5.0, 0.0]"), "do not close"),
        ("r", base.replace("r = [1.0, 1.0, 1.0]", "r = [0.0, 1.0, 1.0]"), "positive definite"),
        ("syntax", base.replace("[plant]", "[plant"), "line"),
    ];
    for (name, text, needle) in cases {
        assert_ne!(text, base, "edit {name} did not apply");
        let p = d.join(format!("{name}.toml"));
        std::fs::write(&p, text).unwrap();
        let out = auvtb(&["run", "--config", p.to_str().unwrap()], &d);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{name}: one line expected, got {err}");
        assert!(err.contains(needle), "{name}: {err}");
        assert!(!err.contains("panicked"));
    }
    let out = auvtb(&["run", "--config", "/nonexistent.toml"], &d);
    assert_eq!(out.status.code(), Some(2));
    let out = auvtb(&["run", "--scheme", "bogus"], &d);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("lqr"));
    let out = auvtb(&["run", "--seed", "minus-one"], &d);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(String::from_utf8_lossy(&out.stderr).trim_end().lines().count(), 1);
}

#[test]
fn every_thesis_config_runs() {
    let d = scratch("all");
    let mut dir: Vec<_> =
        std::fs::read_dir(repo().join("configs/thesis")).unwrap().map(|e| e.unwrap().path()).collect();
    dir.sort();
    assert!(dir.len() >= 9);
    for p in dir {
        let out = auvtb(&["run", "--json", "--config", p.to_str().unwrap(), "--out", "r"], &d);
        assert!(out.status.success(), "{}: {}", p.display(), String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["status"], "completed", "{}", p.display());
    }
}

#[test]
fn schemes_lists_the_baseline() {
    let out = auvtb(&["schemes"], &repo());
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("lqr"));
}

fn json_of(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn matrix(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()).collect()
}

fn mul(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<Vec<f64>> {
    (0..a.len()).map(|i| (0..b[0].len()).map(|j| (0..b.len()).map(|k| a[i][k] * b[k][j]).sum()).collect()).collect()
}

fn transpose(a: &[Vec<f64>]) -> Vec<Vec<f64>> {
    (0..a[0].len()).map(|j| a.iter().map(|r| r[j]).collect()).collect()
}

/// `auvtb gains --json` against an outside oracle: every LQR gain satisfies the DARE's gain equation
/// (R + BᵀPB) K = BᵀPA with A, B from `auvtb model --json` and R = I from the config; every P is symmetric;
/// the game reports have the documented shapes; bargaining weights sum to one and drop for the faulty
/// vehicles when designed with the config's FDI estimates; MPC schemes are refused with one line.
#[test]
fn gains_json_satisfies_the_riccati_gain_equation() {
    let d = scratch("gains");
    let model = json_of(&auvtb(&["model", "--json"], &d));
    let (a, b) = (matrix(&model["A"]), matrix(&model["B"]));
    let lqr = json_of(&auvtb(&["gains", "--scheme", "lqr", "--json"], &d));
    let units = lqr["units"].as_array().unwrap();
    assert_eq!(units.len(), 5);
    for u in units {
        let p0 = &u["players"][0];
        let (k, p) = (matrix(&p0["k"]), matrix(&p0["p"]));
        let bt_p = mul(&transpose(&b), &p);
        let mut lhs = mul(&bt_p, &b);
        for (i, row) in lhs.iter_mut().enumerate() {
            row[i] += 1.0; // R = I
        }
        let lhs = mul(&lhs, &k);
        let rhs = mul(&bt_p, &a);
        let scale = rhs.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
        let res = lhs.iter().flatten().zip(rhs.iter().flatten()).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(res <= 1e-8 * scale, "unit {}: gain-equation residual {res:e} (scale {scale:e})", u["unit"]);
        let pt = transpose(&p);
        let asym = p.iter().flatten().zip(pt.iter().flatten()).fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(asym <= 1e-9 * scale.max(1.0), "P not symmetric: {asym:e}");
    }
    let nash = json_of(&auvtb(&["gains", "--scheme", "game-centralized", "--json"], &d));
    let players = nash["units"][0]["players"].as_array().unwrap();
    assert_eq!(players.len(), 5);
    for p in players {
        assert_eq!((matrix(&p["k"]).len(), matrix(&p["k"])[0].len(), matrix(&p["p"]).len()), (3, 30, 30));
    }
    assert!(nash["team_spectral_radius"].as_f64().unwrap() < 1.0);
    let cfg = repo().join("configs/thesis/ch4-multi-2-4-5.toml");
    let coop = json_of(&auvtb(
        &["gains", "--scheme", "game-cooperative", "--config", cfg.to_str().unwrap(), "--estimated", "--json"],
        &d,
    ));
    let alpha: Vec<f64> = coop["units"][0]["alpha"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert!((alpha.iter().sum::<f64>() - 1.0).abs() < 1e-9, "{alpha:?}");
    assert!(alpha[1].max(alpha[3]).max(alpha[4]) < alpha[0].min(alpha[2]), "faulty 2, 4, 5 weigh less: {alpha:?}");
    let semi = json_of(&auvtb(&["gains", "--scheme", "game-semi", "--json"], &d));
    assert!(semi["exchange"]["bytes"].as_u64().unwrap() > 0);
    let dec = json_of(&auvtb(&["gains", "--scheme", "game-decentralized", "--gamma", "2=0.6", "--json"], &d));
    assert_eq!(dec["gamma_hat"][1][0].as_f64(), Some(0.6));
    let out = auvtb(&["gains", "--scheme", "mpc-semi"], &d);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.lines().count() == 1 && err.contains("no static gain"), "{err}");
    let out = auvtb(&["gains", "--gamma", "2=1.5"], &d);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("(0, 1]"));
}

/// A reader that goes away early (`auvtb gains | head -1`) ends the command quietly, never with a panic.
#[test]
fn a_closed_stdout_is_not_a_panic() {
    use std::io::Read;
    let mut child = Command::new(env!("CARGO_BIN_EXE_auvtb"))
        .args(["gains", "--scheme", "game-centralized"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 16];
    child.stdout.as_mut().unwrap().read_exact(&mut first).unwrap();
    drop(child.stdout.take());
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    let _ = child.wait().unwrap();
    assert!(!err.contains("panicked"), "{err}");
}
