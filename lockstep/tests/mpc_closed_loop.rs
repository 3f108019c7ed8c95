//! Closed-loop checks of the three MPC schemes on the thesis scenario (§3.5, Table 3.2) and chapter 4's
//! scenario 3, on both the nonlinear and the linear plant, run through the lockstep runner. The figures
//! are the ones `agents/MPC_NOTES.md` documents.

mod common;

use auv_agents::SchemeKind;
use auv_agents::mpc::{MpcParams, TerminalMode};
use auv_plant::PlantModel;
use common::Outcome;

/// Runs `kind` with `mpc` for `steps` steps of the thesis scenario.
fn run_mpc(kind: SchemeKind, mpc: MpcParams, plant: PlantModel, steps: u64) -> Outcome {
    let mut sc = common::thesis(kind, plant, steps);
    sc.control.mpc = mpc;
    common::run(sc)
}

/// Scenario 3 of chapter 4 (configs/thesis/ch4-loe40-fdi7.toml): 40 % LOE on vehicle 2's X axis at
/// t_f = 40 s, Γ̂ = 0.6 · 1.07 reported at t_f + t_d = 44 s when `accommodate`, 600 steps, metrics over
/// [40, 120] s.
fn run_loe(kind: SchemeKind, mpc: MpcParams, plant: PlantModel, accommodate: bool) -> Outcome {
    let mut sc = common::thesis(kind, plant, 600);
    sc.control.mpc = mpc;
    common::loe40(&mut sc, 40.0, accommodate, [40.0, 120.0]);
    common::run(sc)
}

fn describe(kind: SchemeKind, mpc: &MpcParams, plant: PlantModel, o: &Outcome) -> String {
    match (&o.out.metrics, &o.out.failure) {
        (Some(m), None) => format!(
            "{kind:<18} terminal={:<9} nc={} plant={plant:?}: J_x={:.3} J_x~={:.3} J_x^s={:.3} J_u={:.3e} final Σ‖pose err‖={:.4} fallbacks={}",
            mpc.terminal.name(),
            mpc.nc,
            m.j_x,
            m.j_xt,
            m.j_x_s,
            m.j_u,
            o.final_pose_error,
            o.fallbacks()
        ),
        _ => format!(
            "{kind:<18} terminal={:<9} nc={} plant={plant:?}: DIVERGED after {} steps ({:?}) fallbacks={}",
            mpc.terminal.name(),
            mpc.nc,
            o.out.stats.steps,
            o.out.failure,
            o.fallbacks()
        ),
    }
}

const SCHEMES: [SchemeKind; 3] = [SchemeKind::MpcCentralized, SchemeKind::MpcSemi, SchemeKind::MpcDecentralized];

/// |got − want| ≤ rel · |want|, with a message naming the figure.
#[track_caller]
fn close(what: &str, got: f64, want: f64, rel: f64) {
    assert!((got - want).abs() <= rel * want.abs(), "{what}: {got} vs the documented {want} (±{:.1} %)", rel * 100.0);
}

/// `agents/MPC_NOTES.md`, "Default": J_x, J_x̃, J_x^s, J_u, final Σ‖pose error‖ at 40 s per scheme, nonlinear
/// then linear plant. The runs are seeded; the tolerance covers the notes' rounding (and ≈ 1e-3 relative
/// platform noise), not a change of behaviour.
const DEFAULT_TABLE: [[[f64; 5]; 2]; 3] = [
    [[2.430, 22.186, 0.309, 1.602e4, 0.3074], [1.777, 16.615, 0.238, 1.420e4, 0.2382]],
    [[2.505, 23.728, 0.124, 1.535e4, 0.1228], [1.774, 16.947, 0.121, 1.319e4, 0.1205]],
    [[2.816, 26.304, 0.240, 1.407e4, 0.2358], [1.829, 17.299, 0.209, 1.172e4, 0.2084]],
];

const PLANTS: [PlantModel; 2] = [PlantModel::Nonlinear, PlantModel::Linear];

#[test]
fn default_configuration_is_stable_on_both_plants() {
    let mpc = MpcParams::default();
    for (s, kind) in SCHEMES.into_iter().enumerate() {
        for (p, plant) in PLANTS.into_iter().enumerate() {
            let o = run_mpc(kind, mpc, plant, 200);
            eprintln!("{}", describe(kind, &mpc, plant, &o));
            assert!(o.out.failure.is_none(), "{kind} on {plant:?}: {:?}", o.out.failure);
            assert!(o.final_pose_error < 0.5, "{kind} on {plant:?}: final error {}", o.final_pose_error);
            assert_eq!(o.fallbacks(), 0, "the default has no equality to fall back from");
            let m = o.metrics();
            let want = DEFAULT_TABLE[s][p];
            let what = |f: &str| format!("{kind} {plant:?} {f}");
            close(&what("J_x"), m.j_x, want[0], 0.005);
            close(&what("J_x~"), m.j_xt, want[1], 0.005);
            close(&what("J_x^s"), m.j_x_s, want[2], 0.01);
            close(&what("J_u"), m.j_u, want[3], 0.01);
            close(&what("final"), o.final_pose_error, want[4], 0.01);
        }
    }
}

/// `agents/MPC_NOTES.md`, "The literal thesis variant" (`terminal = "equality"`, `nc = 1`): on the linear
/// plant it tracks (J_x 2.89 / 2.84 / 2.89); on the nonlinear plant it does not converge (J_x 62.7 / 55.9 /
/// 62.7, final Σ‖pose error‖ 16.5 / 17.5 / 16.5 m) without tripping the plant's divergence check; no step
/// falls back to the soft form; and centralized and decentralized give identical trajectories (the
/// per-vehicle deadbeat law the notes derive).
#[test]
fn literal_thesis_variant_matches_mpc_notes() {
    let mpc = MpcParams::thesis();
    let jx = [[62.7, 2.89], [55.9, 2.84], [62.7, 2.89]];
    let finals = [16.5, 17.5, 16.5];
    let mut by_scheme = Vec::new();
    for (s, kind) in SCHEMES.into_iter().enumerate() {
        let mut row = Vec::new();
        for (p, plant) in PLANTS.into_iter().enumerate() {
            let o = run_mpc(kind, mpc, plant, 200);
            eprintln!("{}", describe(kind, &mpc, plant, &o));
            assert!(o.out.failure.is_none(), "{kind} on {plant:?}: {:?}", o.out.failure);
            assert_eq!(o.fallbacks(), 0, "{kind} on {plant:?}");
            let m = o.metrics();
            close(&format!("literal {kind} {plant:?} J_x"), m.j_x, jx[s][p], 0.01);
            if plant == PlantModel::Nonlinear {
                close(&format!("literal {kind} final error"), o.final_pose_error, finals[s], 0.02);
                assert!(o.final_pose_error > 10.0, "{kind}: the literal variant converged after all");
            } else {
                assert!(o.final_pose_error < 0.5, "{kind} linear: {}", o.final_pose_error);
            }
            row.push((m.j_x, m.j_u, o.final_pose_error));
        }
        by_scheme.push(row);
    }
    for p in 0..2 {
        let (c, d) = (by_scheme[0][p], by_scheme[2][p]);
        assert!(
            (c.0 - d.0).abs() <= 1e-9 * c.0 && (c.1 - d.1).abs() <= 1e-9 * c.1 && (c.2 - d.2).abs() <= 1e-9 * c.2,
            "{:?}: centralized {c:?} vs decentralized {d:?} are no longer identical",
            PLANTS[p]
        );
        assert!((by_scheme[1][p].0 - c.0).abs() > 1e-3 * c.0, "semi differs from the other two");
    }
}

/// `agents/MPC_NOTES.md`, "Every terminal mode": J_x per scheme and plant (nonlinear, linear), columns
/// equality / soft / cost-only / dare with N_c = 1, then the same with N_c = 3.
const TERMINAL_TABLE: [[[f64; 8]; 2]; 3] = [
    [
        [62.702, 62.702, 749.312, 2.430, 1.822, 1.822, 1.843, 1.847],
        [2.888, 2.888, 9.673, 1.777, 1.740, 1.740, 1.764, 1.768],
    ],
    [
        [55.857, 55.857, 774.560, 2.505, 1.814, 1.814, 1.828, 1.817],
        [2.838, 2.838, 9.508, 1.774, 1.724, 1.724, 1.740, 1.730],
    ],
    [
        [62.702, 62.702, 887.353, 2.816, 1.926, 1.926, 1.951, 1.923],
        [2.888, 2.888, 9.700, 1.829, 1.820, 1.820, 1.842, 1.823],
    ],
];

/// One cell of the terminal-mode table: scheme (index into [`SCHEMES`]), terminal mode, N_c, plant.
type TerminalCase = (usize, TerminalMode, usize, PlantModel);

/// Runs `cases` and checks each against [`TERMINAL_TABLE`] (J_x within 1 %; "div." rows bounded but ≥ 10 m
/// final error, the others < 2 m; no fallbacks).
fn check_terminal_modes(cases: &[TerminalCase]) {
    for &(s, terminal, nc, plant) in cases {
        let kind = SCHEMES[s];
        let t = TerminalMode::ALL.iter().position(|m| *m == terminal).expect("a terminal mode");
        let p = PLANTS.iter().position(|q| *q == plant).expect("a plant");
        let mpc = MpcParams { terminal, nc, ..MpcParams::default() };
        let o = run_mpc(kind, mpc, plant, 200);
        eprintln!("{}", describe(kind, &mpc, plant, &o));
        assert!(o.out.failure.is_none(), "{kind} {terminal:?} nc {nc} {plant:?}: {:?}", o.out.failure);
        assert_eq!(o.fallbacks(), 0, "{kind} {terminal:?} nc {nc} {plant:?}");
        let col = if nc == 1 { t } else { 4 + t };
        let what = format!("{kind} {} nc {nc} {plant:?} J_x", terminal.name());
        close(&what, o.metrics().j_x, TERMINAL_TABLE[s][p][col], 0.01);
        let div = plant == PlantModel::Nonlinear && nc == 1 && terminal != TerminalMode::Dare;
        if div {
            assert!(o.final_pose_error >= 10.0, "{what}: final {} is not a \"div.\" row", o.final_pose_error);
        } else {
            assert!(o.final_pose_error < 2.0, "{what}: final {}", o.final_pose_error);
        }
    }
}

/// Every terminal mode on both plants and every scheme with N_c = `nc`: half of the table.
fn terminal_mode_survey(nc: usize) {
    let mut cases = Vec::new();
    for s in 0..SCHEMES.len() {
        for terminal in TerminalMode::ALL {
            for plant in PLANTS {
                cases.push((s, terminal, nc, plant));
            }
        }
    }
    check_terminal_modes(&cases);
}

/// The terminal-mode table of `agents/MPC_NOTES.md`, N_c = 1 columns (24 runs; ≈ 10 s with the numeric
/// crates optimised as the dev profile has them).
#[test]
fn terminal_mode_survey_nc1() {
    terminal_mode_survey(1);
}

/// The terminal-mode table, N_c = 3 columns (24 runs).
#[test]
fn terminal_mode_survey_nc3() {
    terminal_mode_survey(3);
}

/// How large ρ must be for the L1 penalty to reproduce the hard equality (exact penalty: ρ > ‖λ‖_∞), as
/// `agents/MPC_NOTES.md` states it: ρ = 1e9 and 1e11 reproduce the equality run for every scheme (to 1e-3:
/// ρ = 1e9 to 1e-6, ρ = 1e11 on the nonlinear plant only to 1e-4, where the QP is ill-conditioned);
/// ρ = 1e7 does for semi and decentralized but not for centralized (J_x 100.5 nonlinear, 3.01 linear); ρ = 1e5
/// is exact for none. Runs each (scheme, plant, ρs) of `cases`.
fn check_soft_penalty(cases: &[(SchemeKind, PlantModel, &[f64])]) {
    for &(kind, plant, rhos) in cases {
        let hard = run_mpc(kind, MpcParams::thesis(), plant, 200).metrics().j_x;
        for &rho in rhos {
            let mpc = MpcParams { terminal: TerminalMode::Soft, soft_penalty: rho, ..MpcParams::default() };
            let o = run_mpc(kind, mpc, plant, 200);
            eprintln!("rho={rho:e} {}", describe(kind, &mpc, plant, &o));
            let jx = o.metrics().j_x;
            let exact = (jx - hard).abs() <= 1e-3 * hard;
            let want_exact = rho >= 1e9 || (rho >= 1e7 && kind != SchemeKind::MpcCentralized);
            assert_eq!(exact, want_exact, "{kind} {plant:?} ρ = {rho:e}: J_x {jx} vs hard equality {hard}");
            if rho == 1e7 && kind == SchemeKind::MpcCentralized {
                let want = if plant == PlantModel::Nonlinear { 100.5 } else { 3.01 };
                close(&format!("centralized soft ρ = 1e7 {plant:?} J_x"), jx, want, 0.01);
            }
        }
    }
}

/// Every scheme, plant and ρ ∈ {1e5, 1e7, 1e9, 1e11} (24 runs).
#[test]
fn soft_penalty_exactness_survey() {
    let rhos: &[f64] = &[1e5, 1e7, 1e9, 1e11];
    let cases: Vec<_> = SCHEMES.into_iter().flat_map(|k| PLANTS.map(|p| (k, p, rhos))).collect();
    check_soft_penalty(&cases);
}

/// Does the literal variant's error on the nonlinear plant keep growing? The notes: no divergence and no
/// fallback, the error bounded at 16.5–20.6 m however long it runs, J_x over [0, 40 s] the same from 200 steps
/// on. Runs each scheme of `schemes` for each of `steps` (ascending, 200 among them).
fn check_literal_long_run(schemes: &[SchemeKind], steps: &[u64]) {
    let mpc = MpcParams::thesis();
    for &kind in schemes {
        let mut jx200 = None;
        for &n in steps {
            let o = run_mpc(kind, mpc, PlantModel::Nonlinear, n);
            eprintln!("steps={n} {}", describe(kind, &mpc, PlantModel::Nonlinear, &o));
            assert!(o.out.failure.is_none() && o.out.stats.steps == n, "{kind} {n}: {:?}", o.out.failure);
            assert_eq!(o.fallbacks(), 0, "{kind} {n}");
            assert!((16.0..=21.0).contains(&o.final_pose_error), "{kind} {n} steps: final {}", o.final_pose_error);
            let jx = o.metrics().j_x;
            if n >= 200 {
                let j0 = *jx200.get_or_insert(jx);
                assert!((jx - j0).abs() <= 1e-3 * j0, "{kind} {n} steps: J_x {jx} vs {j0} at 200 steps");
            }
        }
        assert!(jx200.is_some(), "no run of 200 steps or more");
    }
}

/// 100–600 steps (20–120 s), every scheme (12 runs).
#[test]
fn literal_variant_long_run() {
    check_literal_long_run(&SCHEMES, &[100, 200, 400, 600]);
}

/// `agents/MPC_NOTES.md`, "Fault accommodation", nonlinear plant: J_x^s without recovery, J_x^s
/// accommodated, J_x without recovery, J_x accommodated, per scheme.
#[allow(clippy::approx_constant)] // 0.3180 is a measured J_x, not 1/π
const ACCOMMODATION_TABLE: [[f64; 4]; 3] =
    [[0.7721, 0.2139, 0.3180, 0.0218], [0.7630, 0.1501, 0.3158, 0.0165], [0.7745, 0.2125, 0.3715, 0.0218]];

/// The redesign at t_f + t_d must remove most of the faulty vehicle's steady offset: accommodated J_x^s at
/// most half of the no-recovery J_x^s (measured: 0.19–0.28 of it). A redesign that does nothing gives the
/// ratio 1 and fails; so does one that only half-works.
#[test]
fn accommodation_after_a_40_percent_loe_halves_the_steady_state_error() {
    let mpc = MpcParams::default();
    for (s, kind) in SCHEMES.into_iter().enumerate() {
        let without = run_loe(kind, mpc, PlantModel::Nonlinear, false);
        let with = run_loe(kind, mpc, PlantModel::Nonlinear, true);
        eprintln!("no recovery: {}", describe(kind, &mpc, PlantModel::Nonlinear, &without));
        eprintln!("accommodated: {}", describe(kind, &mpc, PlantModel::Nonlinear, &with));
        assert!(with.out.failure.is_none(), "{kind}: {:?}", with.out.failure);
        assert!(with.final_pose_error < 0.5, "{kind}: final Σ‖pose error‖ {}", with.final_pose_error);
        let (w, wo) = (with.metrics(), without.metrics());
        assert!(
            w.j_x_s <= 0.5 * wo.j_x_s,
            "{kind}: J_x^s accommodated {} is not below half of no recovery {}",
            w.j_x_s,
            wo.j_x_s
        );
        let t = ACCOMMODATION_TABLE[s];
        close(&format!("{kind} J_x^s no recovery"), wo.j_x_s, t[0], 0.005);
        close(&format!("{kind} J_x^s accommodated"), w.j_x_s, t[1], 0.005);
        close(&format!("{kind} J_x no recovery"), wo.j_x, t[2], 0.005);
        close(&format!("{kind} J_x accommodated"), w.j_x, t[3], 0.01);
        assert_eq!(with.fallbacks(), 0);
    }
}

/// `agents/MPC_NOTES.md`, "Fault accommodation", linear plant (columns as [`ACCOMMODATION_TABLE`]).
const ACCOMMODATION_TABLE_LINEAR: [[f64; 4]; 3] =
    [[0.7719, 0.2134, 0.3160, 0.0196], [0.7626, 0.1506, 0.3158, 0.0164], [0.7752, 0.2138, 0.3710, 0.0212]];

/// Runs scenario 3 with and without accommodation for each (scheme index, plant) of `cases` and checks
/// the rows of [`ACCOMMODATION_TABLE`] / [`ACCOMMODATION_TABLE_LINEAR`] (J_x^s to 0.5 %, J_x to 1 %, no
/// fallbacks, accommodated J_x^s at most half of no recovery).
fn check_accommodation(cases: &[(usize, PlantModel)]) {
    let mpc = MpcParams::default();
    for &(s, plant) in cases {
        let kind = SCHEMES[s];
        let table = if plant == PlantModel::Nonlinear { ACCOMMODATION_TABLE } else { ACCOMMODATION_TABLE_LINEAR };
        let mut jxs = [0.0; 2];
        for (a, acc) in [false, true].into_iter().enumerate() {
            let o = run_loe(kind, mpc, plant, acc);
            let m = o.metrics();
            eprintln!(
                "{kind:<18} {plant:?} accommodate={acc}: J_x={:.4} J_x^s={:.4} J_u={:.4e} J_total={:.3} final={:.4}",
                m.j_x, m.j_x_s, m.j_u, m.j_total, o.final_pose_error
            );
            let what = |f: &str| format!("{kind} {plant:?} accommodate={acc} {f}");
            close(&what("J_x^s"), m.j_x_s, table[s][a], 0.005);
            close(&what("J_x"), m.j_x, table[s][2 + a], 0.01);
            assert_eq!(o.fallbacks(), 0);
            jxs[a] = m.j_x_s;
        }
        assert!(jxs[1] <= 0.5 * jxs[0], "{kind} {plant:?}: {jxs:?}");
    }
}

/// The chapter-4 numbers of `agents/MPC_NOTES.md` on both plants, checked against its tables:
/// both plants, every scheme (12 runs of 600 steps).
#[test]
fn accommodation_survey() {
    let cases: Vec<_> = (0..SCHEMES.len()).flat_map(|s| PLANTS.map(|p| (s, p))).collect();
    check_accommodation(&cases);
}
