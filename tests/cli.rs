//! End-to-end tests of the `auvtb` binary: the CLI contract other tools rely on.

mod common;

use auv_agents::SchemeKind;
use auv_testbed::config::Scenario;
use common::{bin, free_port, read_repo, repo, scratch};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn auvtb(args: &[&str], cwd: &Path) -> Output {
    Command::new(bin()).args(args).current_dir(cwd).output().expect("auvtb runs")
}

/// FNV-1a, enough to compare recordings.
fn hash(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325u64, |h, b| (h ^ u64::from(*b)).wrapping_mul(0x100000001b3))
}

/// The main job (`auvtb` alone = `auvtb run`: ch3-nominal's own scheme, mpc-semi, seed 1, nonlinear plant,
/// the thesis formulation the file states), as measured.
const MAIN_J_X: f64 = 2.502355672620889;
const MAIN_J_X_S: f64 = 0.13044169500580785;
const MAIN_J_U: f64 = 15350.20216682562;
const MAIN_J_TOTAL: f64 = 2470.0692748399088;

/// `auvtb run --scheme lqr` on the embedded default (the oracle baseline), as measured.
const DEFAULT_J_X: f64 = 1.870173441843716;
const DEFAULT_J_X_S: f64 = 0.11051506309907741;
const DEFAULT_J_U: f64 = 19975.20473571202;
const DEFAULT_J_TOTAL: f64 = 1858.795622764367;

#[test]
fn default_run_prints_the_table_and_writes_results() {
    let d = scratch("default");
    let out = auvtb(&[], &d);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    for word in ["J_x", "J_x~", "J_u", "J_total", "t_s"] {
        assert!(stdout.contains(word), "table lacks {word}:\n{stdout}");
    }
    assert!(stdout.contains("thesis"), "the main job shows the thesis's column:\n{stdout}");
    assert!(stdout.contains("2.580"), "the thesis's J_x of semi-decentralized MPC (Table 3.6):\n{stdout}");
    assert!(stdout.contains("auvtb report thesis"), "the main job points to the report:\n{stdout}");
    let run = d.join("results/ch3-nominal-mpc-semi-s1");
    for f in [
        "scenario.toml",
        "manifest.json",
        "metrics.json",
        "trajectories.csv",
        "report.md",
        "error_x.svg",
        "error_y.svg",
        "error_psi.svg",
        "error_surge.svg",
        "thrust_x.svg",
        "formation_xy.svg",
        "run.mcap",
        // The link timeline: mpc-semi is distributed, and the channel's link events are recorded by default.
        "links.svg",
    ] {
        assert!(run.join(f).is_file(), "missing {f}");
    }
    let count = std::fs::read_dir(&run).unwrap().count();
    assert!(
        stdout.contains(&format!("({count} files)")),
        "the file count printed is the folder's ({count}):\n{stdout}"
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["status"], "completed");
    // The run is seeded and deterministic: the measures are pinned (re-measure with `auvtb run --json` after a
    // change that is meant to move them). The tolerance is for floating-point noise across platforms only.
    for (k, want) in [("j_x", MAIN_J_X), ("j_x_s", MAIN_J_X_S), ("j_u", MAIN_J_U), ("j_total", MAIN_J_TOTAL)] {
        let got = m["metrics"][k].as_f64().unwrap();
        assert!((got - want).abs() <= 1e-6 * want, "{k} = {got}, pinned {want}");
    }
    assert_eq!(m["scheme"], "mpc-semi");
    assert_eq!(m["formulation"]["label"], "thesis");
    assert!(stdout.lines().next().unwrap().contains("· scheme mpc-semi · formulation thesis ·"), "{stdout}");
    let csv = std::fs::read_to_string(run.join("trajectories.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 201 * 5);
    // The resolved scenario in the results repeats the run byte for byte, in process.
    let again = auvtb(&["run", "--config", run.join("scenario.toml").to_str().unwrap(), "--out", "again"], &d);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    assert_eq!(std::fs::read_to_string(d.join("again/trajectories.csv")).unwrap(), csv);
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["auvtb"], env!("CARGO_PKG_VERSION"));
    assert_eq!((manifest["scheme"].as_str(), manifest["formulation"].as_str()), (Some("mpc-semi"), Some("thesis")));
    // `auvtb run` is the main job without its closing hint: the same scheme, the same numbers.
    let run_out = auvtb(&["run", "--json", "--out", "plain-run"], &d);
    assert!(run_out.status.success(), "{}", String::from_utf8_lossy(&run_out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&run_out.stdout).expect("stdout is JSON");
    assert_eq!(v["scheme"], "mpc-semi");
    assert_eq!(v["metrics"]["j_x"], m["metrics"]["j_x"]);
    assert_eq!(v["thesis"]["j_x"].as_f64(), Some(2.580), "`auvtb run` has the thesis column too");
    assert!(
        manifest["wall_time_s"].as_f64().unwrap() > 0.0 && manifest["started_utc"].as_str().unwrap().ends_with('Z')
    );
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
    let out = auvtb(&["run", "--json", "--scheme", "lqr", "--out", "r"], &d);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is JSON");
    assert_eq!(v["scheme"], "lqr");
    assert_eq!(v["formulation"]["name"], "thesis", "the embedded default states the thesis's formulation");
    assert_eq!(v["formulation"]["label"], "thesis");
    assert_eq!(
        (v["formulation"]["offset_free"].as_bool(), v["formulation"]["leader_observer"].as_bool()),
        (Some(false), Some(false))
    );
    for (k, want) in
        [("j_x", DEFAULT_J_X), ("j_x_s", DEFAULT_J_X_S), ("j_u", DEFAULT_J_U), ("j_total", DEFAULT_J_TOTAL)]
    {
        let got = v["metrics"][k].as_f64().unwrap();
        assert!((got - want).abs() <= 1e-6 * want, "{k} = {got}, pinned {want}");
    }
    assert_eq!(v["metrics"]["t_s"].as_f64(), Some(6.4));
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
    let base = read_repo("configs/thesis/ch3-nominal.toml");
    let cases = [
        ("ts", base.replace("ts = 0.2", "ts = 0.0"), "model.ts"),
        (
            "graph",
            base.replace("topology = \"ring\"", "topology = { edges = [[1, 2], [2, 3], [4, 5]] }"),
            "not connected",
        ),
        ("dup", base.replace("id = 2", "id = 1"), "duplicate"),
        ("scheme", base.replace("scheme = \"mpc-semi\"", "scheme = \"nope\""), "unknown scheme"),
        (
            "formulation",
            base.replace("formulation = \"thesis\"", "formulation = \"offset-free\""),
            "unknown variant `offset-free`, expected `thesis` or `robust`",
        ),
        ("cycle", format!("extends = \"cycle.toml\"\n{base}"), "the chain comes back to a file already in it"),
        ("orphan", format!("extends = \"no-such-base.toml\"\n{base}"), "no-such-base.toml does not exist"),
        ("partial", "[scenario]\nname = \"p\"\nduration = 5.0\n".to_string(), "extends = \"PATH\""),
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

/// The thesis scenarios every scheme runs on in [`every_thesis_config_runs`]: one of each kind (nominal,
/// single leader, fault without recovery, fault with FDI and accommodation, three faulty vehicles). The other
/// four differ from one of these only in the LOE, the FDI error or the delay, and every scheme the thesis's
/// tables pair with them runs in `tests/report.rs`.
const EVERY_SCHEME_ON: [&str; 5] = [
    "ch3-nominal.toml",
    "ch3-single-leader.toml",
    "ch4-loe5-norecovery.toml",
    "ch4-loe40-fdi7.toml",
    "ch4-multi-2-4-5.toml",
];

/// Every thesis scenario through the binary with its own scheme (the CLI path), then every scheme on
/// [`EVERY_SCHEME_ON`] in-process (`runner::run`, the `--in-process-direct` loop): each completes with
/// finite Table 3.5 measures.
#[test]
fn every_thesis_config_runs() {
    let d = scratch("all");
    let mut dir: Vec<_> =
        std::fs::read_dir(repo().join("configs/thesis")).unwrap().map(|e| e.unwrap().path()).collect();
    dir.sort();
    assert!(dir.len() >= 9);
    for p in &dir {
        let out = auvtb(&["run", "--json", "--config", p.to_str().unwrap(), "--out", "r"], &d);
        assert!(out.status.success(), "{}: {}", p.display(), String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["status"], "completed", "{}", p.display());
    }
    let names: Vec<String> = dir.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
    for c in EVERY_SCHEME_ON {
        assert!(names.iter().any(|n| n == c), "{c} is not in configs/thesis");
    }
    let jobs: Vec<(PathBuf, SchemeKind)> = EVERY_SCHEME_ON
        .iter()
        .flat_map(|c| SchemeKind::ALL.iter().map(move |k| (repo().join("configs/thesis").join(c), *k)))
        .collect();
    let results = auv_testbed::report::par_map(&jobs, 2, |(p, k)| {
        let name = format!("{} {}", p.file_name().unwrap().to_string_lossy(), k.name());
        let r = Scenario::load(p).and_then(|s| s.resolve(Some(*k))).unwrap_or_else(|e| panic!("{name}: {e}"));
        let out = auv_testbed::runner::run(&r).unwrap_or_else(|e| panic!("{name}: {e}"));
        (name, out.failure.map(|e| e.to_string()), out.metrics)
    });
    assert_eq!(results.len(), EVERY_SCHEME_ON.len() * SchemeKind::ALL.len());
    for (name, failure, metrics) in results {
        assert_eq!(failure, None, "{name}");
        let m = metrics.unwrap_or_else(|| panic!("{name}: no metrics"));
        let all = [m.j_x, m.j_xt, m.j_x_s, m.j_xt_s, m.j_u, m.j_total];
        assert!(all.iter().all(|v| v.is_finite() && *v >= 0.0), "{name}: {m:?}");
    }
}

#[test]
fn schemes_lists_the_baseline() {
    let out = auvtb(&["schemes"], &repo());
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("lqr"));
    // The MPC schemes' departure from the thesis is disclosed where they are listed.
    assert!(text.contains("terminal = \"dare\"") && text.contains("terminal equality constraint"), "{text}");
}

fn json_of(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

type Mat = Vec<Vec<f64>>;

fn matrix(v: &serde_json::Value) -> Mat {
    v.as_array().unwrap().iter().map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()).collect()
}

fn mul(a: &[Vec<f64>], b: &[Vec<f64>]) -> Mat {
    (0..a.len()).map(|i| (0..b[0].len()).map(|j| (0..b.len()).map(|k| a[i][k] * b[k][j]).sum()).collect()).collect()
}

fn transpose(a: &[Vec<f64>]) -> Mat {
    (0..a[0].len()).map(|j| a.iter().map(|r| r[j]).collect()).collect()
}

fn add(a: &[Vec<f64>], b: &[Vec<f64>]) -> Mat {
    a.iter().zip(b).map(|(x, y)| x.iter().zip(y).map(|(p, q)| p + q).collect()).collect()
}

fn sub(a: &[Vec<f64>], b: &[Vec<f64>]) -> Mat {
    a.iter().zip(b).map(|(x, y)| x.iter().zip(y).map(|(p, q)| p - q).collect()).collect()
}

fn zeros(r: usize, c: usize) -> Mat {
    vec![vec![0.0; c]; r]
}

fn diag(d: &[f64]) -> Mat {
    let mut m = zeros(d.len(), d.len());
    for (i, v) in d.iter().enumerate() {
        m[i][i] = *v;
    }
    m
}

fn max_abs(a: &[Vec<f64>]) -> f64 {
    a.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// X = M⁻¹ Y by Gauss–Jordan elimination with partial pivoting (M square, small).
fn solve(m: &[Vec<f64>], y: &[Vec<f64>]) -> Mat {
    let n = m.len();
    let mut a: Mat = m.iter().zip(y).map(|(r, s)| r.iter().chain(s).copied().collect()).collect();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs())).unwrap();
        a.swap(c, p);
        assert!(a[c][c].abs() > 1e-300, "singular");
        let piv = a[c][c];
        a[c].iter_mut().for_each(|v| *v /= piv);
        for r in 0..n {
            if r != c {
                let f = a[r][c];
                let row_c = a[c].clone();
                a[r].iter_mut().zip(&row_c).for_each(|(v, w)| *v -= f * w);
            }
        }
    }
    a.into_iter().map(|r| r[n..].to_vec()).collect()
}

/// The block matrix with `blocks[i][j]` (all the same shape) at block position (i, j).
fn kron(w: &[Vec<f64>], b: &[Vec<f64>]) -> Mat {
    let (r, c) = (b.len(), b[0].len());
    let mut out = zeros(w.len() * r, w[0].len() * c);
    for (i, wr) in w.iter().enumerate() {
        for (j, wij) in wr.iter().enumerate() {
            for k in 0..r {
                for l in 0..c {
                    out[i * r + k][j * c + l] = wij * b[k][l];
                }
            }
        }
    }
    out
}

/// The scenario's weights: `[control.lqr]` (or `[control.game]`) q and r, with the documented defaults where
/// the file has none (lqr: Table 3.4's MPC weights Q = 1e5 I, R = I; game: Table 3.4's Q = 1e5 I, R = 10 I).
fn weights(cfg: &toml::Table, section: &str, default_r: f64) -> ([f64; 3], [f64; 3]) {
    let sec = cfg.get("control").and_then(|c| c.get(section));
    let get = |k: &str, d: f64| -> [f64; 3] {
        match sec.and_then(|s| s.get(k)).and_then(|v| v.as_array()) {
            Some(a) => std::array::from_fn(|i| a[i].as_float().or(a[i].as_integer().map(|v| v as f64)).unwrap()),
            None => [d; 3],
        }
    };
    (get("q", 1e5), get("r", default_r))
}

/// Cᵀ diag(q) C with C = [I₃ 0] (the pose output [2.23c]).
fn pose_weight(q: &[f64; 3]) -> Mat {
    let mut m = zeros(6, 6);
    for i in 0..3 {
        m[i][i] = q[i];
    }
    m
}

/// Relative residuals of the coupled Riccati equations of an N-player game, as the thesis writes them for
/// the centralized game ([3.13]–[3.14], Theorem 2.2's [2.48]–[2.49]) and the decentralized neighbourhood
/// games ([3.37]–[3.38]):
///   (B_iᵀP_iB_i + R_i) K_i + B_iᵀP_i Σ_{j≠i} B_jK_j − B_iᵀP_iA = 0                       [2.48]
///   P_i − (A − Σ_j B_jK_j)ᵀ P_i (A − Σ_j B_jK_j) − Q_i − K_iᵀR_iK_i = 0                   [2.49]
/// with A, B_j, Q_i, R_i built here from `auvtb model` and the config, not taken from the program.
fn coupled_riccati_residuals(a: &Mat, b: &[Mat], q: &[Mat], r: &Mat, k: &[Mat], p: &[Mat]) -> (f64, f64) {
    let mut acl = a.clone();
    for (bj, kj) in b.iter().zip(k) {
        acl = sub(&acl, &mul(bj, kj));
    }
    let (mut r48, mut r49) = (0.0f64, 0.0f64);
    for i in 0..b.len() {
        let btp = mul(&transpose(&b[i]), &p[i]);
        let mut lhs = mul(&add(&mul(&btp, &b[i]), r), &k[i]);
        for j in (0..b.len()).filter(|j| *j != i) {
            lhs = add(&lhs, &mul(&mul(&btp, &b[j]), &k[j]));
        }
        let rhs = mul(&btp, a);
        r48 = r48.max(max_abs(&sub(&lhs, &rhs)) / max_abs(&rhs).max(1.0));
        let next = add(&add(&mul(&mul(&transpose(&acl), &p[i]), &acl), &q[i]), &mul(&mul(&transpose(&k[i]), r), &k[i]));
        r49 = r49.max(max_abs(&sub(&p[i], &next)) / max_abs(&p[i]).max(1.0));
    }
    (r48, r49)
}

/// `auvtb gains --json` against an outside oracle built from `auvtb model --json` and the scenario file:
/// every LQR gain satisfies the DARE's gain equation (R + BᵀPB) K = BᵀPA and its P the DARE
/// P = AᵀPA − AᵀPB(R + BᵀPB)⁻¹BᵀPA + Q, with Q = Cᵀ diag(q) C and R from `[control.lqr]`; every P is
/// symmetric; the centralized Nash gains solve the N coupled AREs [3.13]–[3.14] and every decentralized
/// agent's neighbourhood gains its |N̄_i| coupled AREs [3.37]–[3.38] (residuals of [2.48]–[2.49], with
/// W = ℒ + G from the config's graph and Table 3.4's game weights); bargaining weights sum to one and drop
/// for the faulty vehicles when designed with the config's FDI estimates; MPC schemes are refused with one
/// line.
#[test]
fn gains_json_satisfies_the_riccati_equations() {
    let d = scratch("gains");
    let cfg_path = repo().join("configs/thesis/ch3-nominal.toml");
    let cfg: toml::Table = std::fs::read_to_string(&cfg_path).unwrap().parse().unwrap();
    let model = json_of(&auvtb(&["model", "--json", "--config", cfg_path.to_str().unwrap()], &d));
    let (a, b) = (matrix(&model["A"]), matrix(&model["B"]));
    let (q, r) = weights(&cfg, "lqr", 1.0);
    let (q_lqr, r_lqr) = (pose_weight(&q), diag(&r));
    let lqr = json_of(&auvtb(&["gains", "--scheme", "lqr", "--json", "--config", cfg_path.to_str().unwrap()], &d));
    let units = lqr["units"].as_array().unwrap();
    assert_eq!(units.len(), 5);
    for u in units {
        let p0 = &u["players"][0];
        let (k, p) = (matrix(&p0["k"]), matrix(&p0["p"]));
        let bt_p = mul(&transpose(&b), &p);
        let s = add(&r_lqr, &mul(&bt_p, &b));
        let rhs = mul(&bt_p, &a);
        let scale = max_abs(&rhs);
        let res = max_abs(&sub(&mul(&s, &k), &rhs));
        assert!(res <= 1e-8 * scale, "unit {}: gain-equation residual {res:e} (scale {scale:e})", u["unit"]);
        // The DARE itself, with the config's Q: P = AᵀPA − AᵀPB (R + BᵀPB)⁻¹ BᵀPA + Q.
        let at = transpose(&a);
        let dare = add(&sub(&mul(&mul(&at, &p), &a), &mul(&transpose(&rhs), &solve(&s, &rhs))), &q_lqr);
        let res = max_abs(&sub(&dare, &p)) / max_abs(&p);
        assert!(res <= 1e-9, "unit {}: DARE residual {res:e}", u["unit"]);
        let asym = max_abs(&sub(&p, &transpose(&p)));
        assert!(asym <= 1e-9 * max_abs(&p), "P not symmetric: {asym:e}");
    }

    // The game schemes' oracle: W = ℒ + G of the complete graph (centralized) and of the units' own
    // neighbourhoods (decentralized), Ā = I ⊗ A, B̄_j = (W e_j) ⊗ B, Q_i on player i's own error block.
    let (qg, rg) = weights(&cfg, "game", 10.0);
    let (cqc, r_game) = (pose_weight(&qg), diag(&rg));
    let g: Vec<f64> = cfg["team"]["leader_gains"].as_array().unwrap().iter().map(|v| v.as_float().unwrap()).collect();
    let n = g.len();
    assert_eq!(cfg["team"]["centralized_topology"].as_str(), Some("complete"));
    let game = |w: &Mat| -> (Mat, Vec<Mat>, Vec<Mat>) {
        let m = w.len();
        let big_a = kron(&diag(&vec![1.0; m]), &a);
        let bs = (0..m).map(|j| kron(&w.iter().map(|row| vec![row[j]]).collect::<Mat>(), &b)).collect();
        let qs = (0..m)
            .map(|i| {
                let mut sel = zeros(m, m);
                sel[i][i] = 1.0;
                kron(&sel, &cqc)
            })
            .collect();
        (big_a, bs, qs)
    };
    let nash = json_of(&auvtb(&["gains", "--scheme", "game-centralized", "--json"], &d));
    let players = nash["units"][0]["players"].as_array().unwrap();
    assert_eq!(players.len(), n);
    let w_complete: Mat =
        (0..n).map(|i| (0..n).map(|j| if i == j { (n - 1) as f64 + g[i] } else { -1.0 }).collect()).collect();
    let (big_a, bs, qs) = game(&w_complete);
    let ks: Vec<Mat> = players.iter().map(|p| matrix(&p["k"])).collect();
    let ps: Vec<Mat> = players.iter().map(|p| matrix(&p["p"])).collect();
    for (k, p) in ks.iter().zip(&ps) {
        assert_eq!((k.len(), k[0].len(), p.len()), (3, 6 * n, 6 * n));
    }
    let (r48, r49) = coupled_riccati_residuals(&big_a, &bs, &qs, &r_game, &ks, &ps);
    assert!(r48 < 1e-8 && r49 < 1e-8, "centralized Nash [3.13]–[3.14]: residuals {r48:e}, {r49:e}");
    assert!(nash["team_spectral_radius"].as_f64().unwrap() < 1.0);

    let dec = json_of(&auvtb(&["gains", "--scheme", "game-decentralized", "--json"], &d));
    let dunits = dec["units"].as_array().unwrap();
    let members: Vec<Vec<u64>> =
        dunits.iter().map(|u| u["members"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect()).collect();
    // The graph's edges from the units' neighbourhoods (vehicle ids 1..=n in team order), W = ℒ + G.
    let adjacent = |x: u64, y: u64| x != y && members[(x - 1) as usize][1..].contains(&y);
    for u in dunits {
        let m: Vec<u64> = u["members"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
        assert_eq!(m[0].to_string(), u["unit"].as_str().unwrap());
        let w: Mat = m
            .iter()
            .map(|&x| {
                m.iter()
                    .map(|&y| {
                        if x == y {
                            members[(x - 1) as usize].len() as f64 - 1.0 + g[(x - 1) as usize]
                        } else if adjacent(x, y) {
                            -1.0
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect();
        let (la, lb, lq) = game(&w);
        let pl = u["players"].as_array().unwrap();
        let ks: Vec<Mat> = pl.iter().map(|p| matrix(&p["k"])).collect();
        let ps: Vec<Mat> = pl.iter().map(|p| matrix(&p["p"])).collect();
        let (r48, r49) = coupled_riccati_residuals(&la, &lb, &lq, &r_game, &ks, &ps);
        assert!(r48 < 1e-8 && r49 < 1e-8, "agent {}: [3.37]–[3.38] residuals {r48:e}, {r49:e}", u["unit"]);
        assert_eq!(pl.iter().filter(|p| p["applied"] == true).count(), 1);
    }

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
    let mut child = Command::new(bin())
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
    let status = child.wait().unwrap();
    assert!(!err.contains("panicked"), "{err}");
    // Ended as a filter ends: by SIGPIPE, with nothing on stderr (a finished command exits 0 instead).
    use std::os::unix::process::ExitStatusExt;
    assert!(status.signal() == Some(13) || status.success(), "{status:?} {err}");
    assert!(err.is_empty(), "{err}");
}

/// A process on the network ignores SIGPIPE: under the default disposition the first write to a TCP or TLS
/// peer that had vanished killed the router (status 141, nothing logged), and every later connect timed out
/// against the dead listener. Read from the kernel's view of the running router (/proc/PID/status, SigIgn).
#[test]
fn a_router_survives_a_vanished_peer_by_ignoring_sigpipe() {
    use std::io::{BufRead, BufReader};
    let port = free_port();
    let mut child = common::router_command(&["--listen", &format!("tcp/127.0.0.1:{port}")])
        .env_remove("RUST_LOG")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stderr.take().unwrap()).read_line(&mut first).unwrap();
    let status = std::fs::read_to_string(format!("/proc/{}/status", child.id())).unwrap();
    let _ = child.kill();
    let _ = child.wait();
    assert!(first.contains("router up"), "{first}");
    let ignored = status.lines().find_map(|l| l.strip_prefix("SigIgn:")).expect("SigIgn in /proc status");
    let mask = u64::from_str_radix(ignored.trim(), 16).unwrap();
    assert_ne!(mask & (1 << (13 - 1)), 0, "SIGPIPE is not ignored by the router (SigIgn {ignored})");
}

/// `auvtb zenoh-config field` writes a kit for the units asked for: a distinct random password per user,
/// the same in its client file and in users.txt, files with passwords readable by their owner only, the
/// ACL in the team's keys. It never overwrites a kit, and bad arguments exit 2 with one line naming the
/// flag and the fix.
#[test]
fn zenoh_config_field_writes_a_kit_and_refuses_bad_arguments() {
    use std::os::unix::fs::PermissionsExt;
    let d = scratch("kit");
    let args = ["zenoh-config", "field", "--vehicles", "2-4", "--central", "--team", "f2", "--out", "kit"];
    let out = auvtb(&args, &d);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let kit = d.join("kit");
    let mut names: Vec<String> =
        std::fs::read_dir(&kit).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    let want = ["README.md", "central.json5", "make-certs.sh", "plant.json5", "router.json5", "users.txt"]
        .into_iter()
        .map(String::from)
        .chain((2..=4).map(|i| format!("vehicle{i}.json5")));
    let mut want: Vec<String> = want.collect();
    want.sort();
    assert_eq!(names, want);
    let users = std::fs::read_to_string(kit.join("users.txt")).unwrap();
    let mut seen = std::collections::BTreeSet::new();
    for line in users.lines() {
        let (user, pw) = line.split_once(':').unwrap();
        assert!(pw.len() == 32 && pw.bytes().all(|b| b.is_ascii_hexdigit()), "{line}");
        assert!(seen.insert(pw.to_string()), "{user} shares a password");
        let client = std::fs::read_to_string(kit.join(format!("{user}.json5"))).unwrap();
        assert!(client.contains(&format!("user: \"{user}\", password: \"{pw}\"")), "{client}");
    }
    assert_eq!(seen.len(), 5);
    let mode = |f: &str| std::fs::metadata(kit.join(f)).unwrap().permissions().mode() & 0o777;
    assert_eq!((mode("users.txt"), mode("vehicle3.json5"), mode("make-certs.sh")), (0o600, 0o600, 0o755));
    let router = std::fs::read_to_string(kit.join("router.json5")).unwrap();
    assert!(router.contains("\"auvtb/f2/agent/4/**\"") && router.contains("\"auvtb/f2/central/**\""), "{router}");
    assert!(!router.contains("vehicle5") && !router.contains("auvtb/t1/"), "{router}");
    let again = auvtb(&args, &d);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("exists"), "{}", String::from_utf8_lossy(&again.stderr));
    assert_eq!(std::fs::read_to_string(kit.join("users.txt")).unwrap(), users, "the kit was overwritten");

    for (extra, says) in [
        (&["--vehicles", "5-2"][..], "--vehicles \"5-2\": the range runs backwards; give 2-5"),
        (&["--vehicles", "0-3"], "--vehicles \"0-3\": vehicle ids start at 1"),
        (&["--vehicles", "1-5000"], "above the largest"),
        (&["--vehicles", "1-5", "--team", "T*"], "--team \"T*\": use 1 to 32 characters"),
        (&["--vehicles", "1-5", "--listen", "vessel:7448"], "--listen \"vessel:7448\": not an IP address"),
        (&["--vehicles", "1-5", "--connect", "a b"], "--connect \"a b\""),
    ] {
        let o = auvtb(&[&["zenoh-config", "field", "--out", "bad"][..], extra].concat(), &d);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(says), "{extra:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{extra:?}: {err}");
        assert!(!d.join("bad").exists(), "{extra:?} wrote a kit");
    }
}
