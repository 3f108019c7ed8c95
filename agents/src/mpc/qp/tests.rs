use super::*;
use crate::mpc::terminal::TerminalCost;
use auv_plant::{OperatingPoint, VehicleParams, model, zoh};

struct Setup {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    lb: DVector<f64>,
    ub: DVector<f64>,
}

fn setup() -> Setup {
    let d = zoh(&VehicleParams::default(), &OperatingPoint::default(), 0.2);
    let a = DMatrix::from_column_slice(6, 6, d.a.as_slice());
    let b = DMatrix::from_column_slice(6, 3, d.b.as_slice()) * 3.0; // w_ii = 3 on the 5-ring, g = 1
    let c = DMatrix::from_column_slice(3, 6, model::output_matrix().as_slice());
    Setup {
        a,
        b,
        q: c.transpose() * c * 1e5,
        r: DMatrix::identity(3, 3),
        lb: DVector::from_vec(vec![-570.0, -400.0, -100.0]),
        ub: DVector::from_vec(vec![230.0, 400.0, 100.0]),
    }
}

/// Independent KKT check of min ½xᵀPx + qᵀx, A_eq x = b_eq, A_in x ≤ b_in at `x`: primal feasibility,
/// multipliers of the active set by least squares from stationarity (not Clarabel's duals), their signs,
/// and complementarity (inactive multipliers are zero by construction; active rows have zero slack).
fn check_kkt(form: &QpForm, q: &DVector<f64>, b: &DVector<f64>, x: &DVector<f64>) -> usize {
    let scale = 1.0 + q.abs().max() + (&form.p * x).abs().max();
    let ax = &form.a * x;
    let slack = b - &ax;
    for i in 0..form.n_eq {
        assert!(slack[i].abs() < 1e-6 * (1.0 + b[i].abs()), "equality row {i} violated by {}", slack[i]);
    }
    for i in form.n_eq..slack.len() {
        assert!(slack[i] > -1e-6 * (1.0 + b[i].abs()), "inequality row {i} violated by {}", slack[i]);
    }
    let active: Vec<usize> =
        (0..slack.len()).filter(|&i| i < form.n_eq || slack[i] < 1e-5 * (1.0 + b[i].abs())).collect();
    let grad = &form.p * x + q;
    let mut at = DMatrix::zeros(x.len(), active.len());
    for (c, &i) in active.iter().enumerate() {
        at.set_column(c, &form.a.row(i).transpose());
    }
    let lambda =
        if active.is_empty() { DVector::zeros(0) } else { at.clone().svd(true, true).solve(&(-&grad), 1e-12).unwrap() };
    let stationarity = &grad + &at * &lambda;
    assert!(stationarity.abs().max() < 1e-5 * scale, "stationarity residual {}", stationarity.abs().max());
    for (c, &i) in active.iter().enumerate() {
        if i >= form.n_eq {
            assert!(lambda[c] > -1e-5 * scale, "negative multiplier {} on active row {i}", lambda[c]);
            // complementarity on this row: λ_i · slack_i ≈ 0
            assert!((lambda[c] * slack[i]).abs() < 1e-5 * scale);
        }
    }
    active.len() - form.n_eq
}

#[test]
fn kkt_conditions_hold_for_every_form() {
    let s = setup();
    let e0 = DVector::from_vec(vec![0.9, -1.5, 0.3, 0.2, 0.0, -0.1]);
    let q_n = TerminalCost::dare(&s.a, &s.b, &s.q, &s.r).unwrap();
    let lyap = TerminalCost::theorem_2_1(&s.a, &s.q, 1, true).unwrap();
    let cases = [
        (q_n.clone(), TerminalMode::Dare, QpKind::Plain, 3),
        (lyap.clone(), TerminalMode::Soft, QpKind::Soft, 3),
        (lyap, TerminalMode::Equality, QpKind::Hard, 4),
    ];
    let mut saw_active = false;
    for (term, mode, kind, nc) in cases {
        let pred = Prediction::new(&s.a, &s.b, 9, nc);
        let mut qp = MpcQp::new(QpSpec {
            pred,
            q_state: &s.q,
            r: &s.r,
            terminal: term,
            lb: &s.lb,
            ub: &s.ub,
            mode,
            soft_penalty: 1e7,
            solver: QpSolverKind::Clarabel,
        })
        .unwrap();
        let e = if kind == QpKind::Hard { &e0 * 0.05 } else { e0.clone() };
        let sol = qp.solve(&e, &[]).unwrap();
        assert_eq!(sol.kind, kind);
        assert!(!sol.fallback);
        let form = qp.form(kind).unwrap().clone();
        let (q, b) = qp.vectors(kind, &e, &[]);
        // Re-solve to read the full primal vector (slacks included for the soft form).
        let (x, status) = match kind {
            QpKind::Plain => qp.plain.as_mut().unwrap().solve(&q, &b).unwrap(),
            QpKind::Hard => qp.hard.as_mut().unwrap().solve(&q, &b).unwrap(),
            QpKind::Soft => qp.soft.as_mut().unwrap().solve(&q, &b).unwrap(),
        };
        assert!(solved(status));
        let active = check_kkt(&form, &q, &b, &x);
        saw_active |= active > 0;
        if kind == QpKind::Hard {
            assert!(sol.terminal_violation < 1e-6, "{}", sol.terminal_violation);
        }
    }
    assert!(saw_active, "the test should exercise active bounds");
}

/// The literal thesis problem: N_p = 9, N_c = 1, Theorem 2.1 terminal cost and hard equality first.
fn equality_qp(s: &Setup, solver: QpSolverKind) -> MpcQp {
    MpcQp::new(QpSpec {
        pred: Prediction::new(&s.a, &s.b, 9, 1),
        q_state: &s.q,
        r: &s.r,
        terminal: TerminalCost::theorem_2_1(&s.a, &s.q, 1, true).unwrap(),
        lb: &s.lb,
        ub: &s.ub,
        mode: TerminalMode::Equality,
        soft_penalty: 1e7,
        solver,
    })
    .unwrap()
}

/// Uniform numbers in [−1, 1) from a seeded xorshift64 (the tests' own, independent of any crate).
pub(super) fn uniform(mut state: u64) -> impl FnMut() -> f64 {
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
}

#[test]
fn infeasible_equality_falls_back_to_the_exact_penalty() {
    let s = setup();
    let mut qp = equality_qp(&s, QpSolverKind::Clarabel);
    // Small error: N_c = 1 and three equality rows fix δu, and it is within bounds.
    let small = DVector::from_vec(vec![0.01, -0.01, 0.002, 0.0, 0.0, 0.0]);
    let sol = qp.solve(&small, &[]).unwrap();
    assert!(!sol.fallback && sol.kind == QpKind::Hard && sol.terminal_violation < 1e-6);
    // 5 m off: the input that zeroes the unit-circle modes in 9 steps exceeds the thrust limits.
    let big = DVector::from_vec(vec![50.0, -50.0, 5.0, 0.0, 0.0, 0.0]);
    let sol = qp.solve(&big, &[]).unwrap();
    assert!(sol.fallback, "expected the hard problem to be infeasible");
    assert_eq!(sol.kind, QpKind::Soft);
    assert!(sol.terminal_violation > 1e-3);
    for (i, v) in sol.u.iter().enumerate() {
        assert!(*v >= s.lb[i % 3] - 1e-9 && *v <= s.ub[i % 3] + 1e-9);
    }
    // The exact penalty pushes towards the equality as far as the bounds allow: some bound is active.
    assert!(sol.u.iter().enumerate().any(|(i, v)| (v - s.lb[i]).abs() < 1e-3 || (v - s.ub[i]).abs() < 1e-3));
}

/// Over 400 seeded initial errors from 1 cm to 60 m: whenever the hard problem was solved (no fallback),
/// the terminal equality holds in the prediction — checked by re-simulating e(N_p) from the returned
/// input sequence, independently of the QP's own bookkeeping — and every fallback is a real violation
/// of the equality. Both cases must occur.
#[test]
fn terminal_equality_holds_whenever_the_hard_problem_was_feasible() {
    let s = setup();
    let vu = TerminalCost::theorem_2_1(&s.a, &s.q, 1, true).unwrap().vu.unwrap();
    let mut qp = equality_qp(&s, QpSolverKind::Clarabel);
    let mut uniform = uniform(0x9e37_79b9_7f4a_7c15u64);
    let (mut hard, mut fell_back) = (0, 0);
    for i in 0..400 {
        let scale = 10f64.powf(-2.0 + 3.8 * f64::from(i) / 400.0);
        let e0 = DVector::from_fn(6, |r, _| uniform() * scale * if r < 3 { 1.0 } else { 0.1 });
        let sol = qp.solve(&e0, &[]).unwrap();
        let mut e = e0.clone();
        for v in &sol.sequence {
            e = &s.a * e + &s.b * v;
        }
        let violation = (&vu * &e).abs().max();
        let tol = 1e-6 * (1.0 + e0.abs().max());
        if sol.fallback {
            fell_back += 1;
            assert!(violation > tol, "fallback although the equality holds ({violation:e}) at {e0:?}");
        } else {
            hard += 1;
            assert_eq!(sol.kind, QpKind::Hard);
            assert!(violation <= tol, "hard solution violates Ṽ_u e(N_p) = 0 by {violation:e} at {e0:?}");
        }
    }
    assert!(hard > 20 && fell_back > 20, "hard {hard}, fallback {fell_back}: both branches must be exercised");
}

#[test]
fn bad_dimensions_are_errors_not_panics() {
    let s = setup();
    let pred = Prediction::new(&s.a, &s.b, 9, 1);
    let t = TerminalCost::dare(&s.a, &s.b, &s.q, &s.r).unwrap();
    let mut qp = MpcQp::new(QpSpec {
        pred,
        q_state: &s.q,
        r: &s.r,
        terminal: t,
        lb: &s.lb,
        ub: &s.ub,
        mode: TerminalMode::Dare,
        soft_penalty: 1e7,
        solver: QpSolverKind::Clarabel,
    })
    .unwrap();
    assert!(matches!(qp.solve(&DVector::zeros(5), &[]), Err(QpError::Dimensions(_))));
    assert!(matches!(qp.solve(&DVector::from_element(6, f64::NAN), &[]), Err(QpError::Dimensions(_))));
    let pred = Prediction::new(&s.a, &s.b, 9, 1);
    let t = TerminalCost::dare(&s.a, &s.b, &s.q, &s.r).unwrap();
    assert!(
        MpcQp::new(QpSpec {
            pred,
            q_state: &s.q,
            r: &s.r,
            terminal: t,
            lb: &DVector::zeros(2),
            ub: &s.ub,
            mode: TerminalMode::Dare,
            soft_penalty: 1e7,
            solver: QpSolverKind::Clarabel
        })
        .is_err()
    );
}

/// Each weight of the wrong shape on its own — Q = CᵀQC, R or Q_N, and Ṽ_u with other than n columns — is a
/// typed dimension error of the build (not a panic in the condensing products), even while every other weight
/// is right; the right shapes build.
#[test]
fn a_single_weight_of_the_wrong_shape_is_an_error() {
    let s = setup();
    let good = TerminalCost::theorem_2_1(&s.a, &s.q, 1, true).unwrap();
    let (q5, r2) = (DMatrix::<f64>::identity(5, 5), DMatrix::<f64>::identity(2, 2));
    let build = |q: &DMatrix<f64>, r: &DMatrix<f64>, terminal: TerminalCost| {
        MpcQp::new(QpSpec {
            pred: Prediction::new(&s.a, &s.b, 9, 1),
            q_state: q,
            r,
            terminal,
            lb: &s.lb,
            ub: &s.ub,
            mode: TerminalMode::Equality,
            soft_penalty: 1e7,
            solver: QpSolverKind::Clarabel,
        })
    };
    assert!(build(&s.q, &s.r, good.clone()).is_ok());
    let bad_qn = TerminalCost { qn: q5.clone(), ..good.clone() };
    let bad_vu = TerminalCost { vu: good.vu.as_ref().map(|v| v.columns(0, 5).into_owned()), ..good.clone() };
    for (what, built) in [
        ("Q", build(&q5, &s.r, good.clone())),
        ("R", build(&s.q, &r2, good.clone())),
        ("Q_N", build(&s.q, &s.r, bad_qn)),
        ("Ṽ_u", build(&s.q, &s.r, bad_vu)),
    ] {
        assert!(matches!(built, Err(QpError::Dimensions(_))), "{what} of the wrong shape: {built:?}");
    }
}

/// A cost that is identically zero (Q = R = Q_N = 0, no equality) still builds finite data: H = 0, so the
/// conditioning scale must not divide by zero; by hand P = 0 and q = 0 for every e(0), and a solve returns
/// a finite input inside the bounds.
#[test]
fn a_zero_cost_builds_finite_data() {
    let s = setup();
    let (q0, r0) = (DMatrix::<f64>::zeros(6, 6), DMatrix::<f64>::zeros(3, 3));
    let mut qp = MpcQp::new(QpSpec {
        pred: Prediction::new(&s.a, &s.b, 9, 2),
        q_state: &q0,
        r: &r0,
        terminal: TerminalCost { qn: q0.clone(), vu: None, riccati_iterations: 0 },
        lb: &s.lb,
        ub: &s.ub,
        mode: TerminalMode::CostOnly,
        soft_penalty: 1e7,
        solver: QpSolverKind::Fast,
    })
    .unwrap();
    let e0 = DVector::from_vec(vec![0.9, -1.5, 0.3, 0.2, 0.0, -0.1]);
    let form = qp.form(QpKind::Plain).unwrap();
    assert!(form.p.iter().all(|v| *v == 0.0), "P = {}", form.p);
    let (q, b) = qp.vectors(QpKind::Plain, &e0, &[]);
    assert!(q.iter().all(|v| *v == 0.0), "q = {q}");
    assert!(b.iter().all(|v| v.is_finite()));
    let sol = qp.solve(&e0, &[]).unwrap();
    for (i, v) in sol.u.iter().enumerate() {
        assert!(v.is_finite() && *v >= s.lb[i % 3] && *v <= s.ub[i % 3], "u[{i}] = {v}");
    }
}

/// The bound-only form solved by the fast path and by Clarabel alone, over 600 seeded errors from 1 cm to
/// 60 m (N_c = 1 and 3): every fast answer is a KKT point of the form by the independent check above, its
/// cost is never above Clarabel's, the two inputs agree to 1e-6 N with N_c = 1 (the thesis's problem) and to
/// 1e-4 N with N_c = 3 (deep saturation of 9 inputs, where Clarabel's 1e-12 gap still leaves 1e-5 N), and
/// both fast paths (interior and saturated) occur.
#[test]
fn the_fast_path_is_a_kkt_point_and_agrees_with_clarabel() {
    let s = setup();
    for nc in [1, 3] {
        let build = |solver| {
            MpcQp::new(QpSpec {
                pred: Prediction::new(&s.a, &s.b, 9, nc),
                q_state: &s.q,
                r: &s.r,
                terminal: TerminalCost::dare(&s.a, &s.b, &s.q, &s.r).unwrap(),
                lb: &s.lb,
                ub: &s.ub,
                mode: TerminalMode::Dare,
                soft_penalty: 1e7,
                solver,
            })
            .unwrap()
        };
        let mut fast = build(QpSolverKind::Fast);
        let mut reference = build(QpSolverKind::Clarabel);
        assert!(fast.has_fast_path() && !reference.has_fast_path());
        let mut uniform = uniform(0x2545_f491_4f6c_dd1du64);
        let mut worst = 0.0f64;
        for i in 0..600 {
            let scale = 10f64.powf(-2.0 + 3.8 * f64::from(i % 300) / 300.0);
            let e0 = DVector::from_fn(6, |r, _| uniform() * scale * if r < 3 { 1.0 } else { 0.1 });
            let a = fast.solve(&e0, &[]).unwrap();
            let b = reference.solve(&e0, &[]).unwrap();
            assert_eq!(b.path, QpPath::Clarabel);
            assert_ne!(a.path, QpPath::Clarabel, "the fast path gave up at {e0:?}");
            let (q, bv) = fast.vectors(QpKind::Plain, &e0, &[]);
            let form = fast.form(QpKind::Plain).unwrap();
            check_kkt(form, &q, &bv, &a.u);
            let cost = |x: &DVector<f64>| 0.5 * x.dot(&(&form.p * x)) + q.dot(x);
            assert!(cost(&a.u) <= cost(&b.u) + 1e-12 * (1.0 + cost(&b.u).abs()), "fast path costlier at {e0:?}");
            let d = (&a.u - &b.u).amax();
            worst = worst.max(d);
        }
        eprintln!("N_c = {nc}: largest |Δu| {worst:e} N, paths {:?}", fast.path_counts());
        let bound = if nc == 1 { 1e-6 } else { 1e-4 };
        assert!(worst <= bound, "N_c = {nc}: fast and Clarabel inputs differ by {worst:e} N");
        let c = fast.path_counts();
        assert_eq!(c.clarabel, 0);
        assert!(c.unconstrained > 50 && c.active_set > 50, "N_c = {nc}: {c:?}");
        assert_eq!(reference.path_counts(), QpPathCounts { clarabel: 600, ..QpPathCounts::default() });
    }
}

/// The equality forms never take the fast path: it knows box bounds only.
#[test]
fn the_equality_forms_are_left_to_clarabel() {
    let s = setup();
    let mut qp = equality_qp(&s, QpSolverKind::Fast);
    assert!(!qp.has_fast_path());
    let sol = qp.solve(&DVector::from_vec(vec![0.01, -0.01, 0.002, 0.0, 0.0, 0.0]), &[]).unwrap();
    assert_eq!((sol.path, sol.kind), (QpPath::Clarabel, QpKind::Hard));
}

/// A form's solver refuses vectors of the wrong size (either one), and the debug print names the sizes.
#[test]
fn a_form_refuses_vectors_of_the_wrong_size() {
    let s = setup();
    let mut qp = equality_qp(&s, QpSolverKind::Clarabel);
    let (q, b) = qp.vectors(QpKind::Hard, &DVector::zeros(6), &[]);
    let hard = qp.hard.as_mut().unwrap();
    assert!(hard.solve(&q, &b).is_ok());
    assert!(matches!(hard.solve(&DVector::zeros(q.len() + 1), &b), Err(QpError::Dimensions(_))));
    assert!(matches!(hard.solve(&q, &DVector::zeros(b.len() + 1)), Err(QpError::Dimensions(_))));
    let text = format!("{qp:?}");
    assert!(text.contains("MpcQp") && text.contains("np: 9") && text.contains("equality: Some(3)"), "{text}");
}

/// The linear law of the design-time checks (`unconstrained`, `unconstrained_decision`) is the QP's own
/// solution wherever no bound is active: for the plain form it equals the fast path's interior answer, for the
/// hard terminal equality and for the soft form alone it equals Clarabel's solve of the QP (an independent
/// solver), and its expansion is the held sequence.
#[test]
fn the_linear_law_is_the_qp_solution_away_from_the_bounds() {
    let s = setup();
    let e0 = DVector::from_vec(vec![0.01, -0.01, 0.002, 0.0, 0.0, 0.0]);
    let d: Vec<DVector<f64>> = (0..9).map(|h| DVector::from_fn(6, |i, _| 1e-4 * (h as f64 - i as f64))).collect();
    for kind in [QpKind::Plain, QpKind::Hard, QpKind::Soft] {
        // N_c = 4 for the equality forms: with N_c = 1 their three equality rows fix δu alone, and the cost would
        // not enter the law at all. `terminal = "soft"` alone has no hard form: its law is still the
        // equality-constrained minimiser, which the exact penalty reaches while the equality is feasible.
        let (terminal, mode, nc) = match kind {
            QpKind::Hard => (TerminalCost::theorem_2_1(&s.a, &s.q, 1, true).unwrap(), TerminalMode::Equality, 4),
            QpKind::Soft => (TerminalCost::theorem_2_1(&s.a, &s.q, 1, true).unwrap(), TerminalMode::Soft, 4),
            _ => (TerminalCost::dare(&s.a, &s.b, &s.q, &s.r).unwrap(), TerminalMode::Dare, 3),
        };
        let mut qp = thesis_qp(&s, terminal, mode, nc);
        let law = qp.unconstrained_decision(&e0, &d).unwrap();
        let sol = qp.solve(&e0, &d).unwrap();
        assert_eq!(sol.kind, kind);
        if kind == QpKind::Plain {
            assert_eq!(sol.path, QpPath::Unconstrained);
        }
        assert!((&law - &sol.u).amax() < 1e-6 * (1.0 + sol.u.amax()), "{kind:?}: law {law} vs QP {}", sol.u);
        assert!(law.amax() > 1e-3, "{kind:?}: a trivial law would pass");
        let seq = qp.unconstrained(&e0, &d).unwrap();
        assert_eq!(seq.len(), 9);
        assert_eq!(seq, qp.prediction().expand(&law));
    }
}

/// The thesis problem (N_p = 9, ρ = 10⁷) with the fast path where the form allows it.
fn thesis_qp(s: &Setup, terminal: TerminalCost, mode: TerminalMode, nc: usize) -> MpcQp {
    MpcQp::new(QpSpec {
        pred: Prediction::new(&s.a, &s.b, 9, nc),
        q_state: &s.q,
        r: &s.r,
        terminal,
        lb: &s.lb,
        ub: &s.ub,
        mode,
        soft_penalty: 1e7,
        solver: QpSolverKind::Fast,
    })
    .unwrap()
}

/// The soft form's data mean what [2.34]–[2.35] with an exact L1 penalty says: its variables are (U, s); for
/// any U in the box, the point (U, |Ṽ_u e(N_p)|) — e(N_p) re-simulated from the held sequence, independently
/// of the condensed matrices — is feasible; lowering one slack below its row's |Ṽ_u e(N_p)| or moving one
/// input past its bound is not; and the slacks cost ρ in the units of the scaled cost (P = 2H / scale).
/// With the thesis's three equality rows and with one (the first row alone), so that no row-block offset
/// equals another by accident (2 · r_eq = 2 + r_eq at r_eq = 2).
#[test]
fn the_soft_form_is_the_exact_penalty_of_the_terminal_equality() {
    let s = setup();
    let full = TerminalCost::theorem_2_1(&s.a, &s.q, 1, true).unwrap();
    let one_row = TerminalCost { vu: full.vu.as_ref().map(|v| v.rows(0, 1).into_owned()), ..full.clone() };
    let mut next = uniform(0x2545_f491_4f6c_dd1d);
    for terminal in [full, one_row] {
        let vu = terminal.vu.clone().unwrap();
        let r_eq = vu.nrows();
        let nc = 2;
        let qp = thesis_qp(&s, terminal, TerminalMode::Soft, nc);
        let form = qp.form(QpKind::Soft).unwrap();
        let nu = 3 * nc;
        assert_eq!((form.p.nrows(), form.a.ncols(), form.n_eq), (nu + r_eq, nu + r_eq, 0));
        // The design-time law of the same problem meets the equality it penalises, row count whatever.
        let e0 = DVector::from_vec(vec![0.3, -0.2, 0.05, 0.0, 0.01, 0.0]);
        let law = qp.unconstrained_decision(&e0, &[]).unwrap();
        let mut e = e0.clone();
        for v in qp.prediction().expand(&law) {
            e = &s.a * e + &s.b * v;
        }
        assert!((&vu * &e).amax() < 1e-9, "{r_eq} rows: the law leaves Ṽ_u e(N_p) = {}", &vu * &e);
        for _ in 0..20 {
            let e0 = DVector::from_fn(6, |_, _| 5.0 * next());
            let (q, b) = qp.vectors(QpKind::Soft, &e0, &[]);
            assert_eq!((q.len(), b.len()), (nu + r_eq, form.a.nrows()));
            let (g, _) = qp.vectors(QpKind::Plain, &e0, &[]);
            assert_eq!(q.rows(0, nu), g.rows(0, nu), "the inputs' cost is the plain cost");
            for r in 0..r_eq {
                assert_eq!(q[nu + r], 1e7 / qp.scale, "slack {r} costs ρ / scale");
            }
            let u = DVector::from_fn(nu, |i, _| {
                let (lo, hi) = (s.lb[i % 3], s.ub[i % 3]);
                lo + (hi - lo) * 0.5 * (1.0 + next())
            });
            let mut e = e0.clone();
            for v in qp.prediction().expand(&u) {
                e = &s.a * e + &s.b * v;
            }
            let violation = (&vu * &e).abs();
            let mut z = DVector::zeros(nu + r_eq);
            z.rows_mut(0, nu).copy_from(&u);
            z.rows_mut(nu, r_eq).copy_from(&violation);
            let excess = |z: &DVector<f64>| (&form.a * z - &b).max();
            let tol = 1e-9 * (1.0 + e0.amax() * 1e3);
            assert!(excess(&z) <= tol, "(U, |Ṽ_u e(N_p)|) infeasible by {}", excess(&z));
            for r in 0..r_eq {
                let mut low = z.clone();
                low[nu + r] -= 1e-3 + 1e-3 * violation[r];
                assert!(excess(&low) > 1e-4, "slack {r} below |Ṽ_u e(N_p)| accepted");
            }
            for i in 0..nu {
                for (bound, step) in [(s.ub[i % 3], 1.0), (s.lb[i % 3], -1.0)] {
                    let mut out = z.clone();
                    out[i] = bound + step;
                    // The slacks follow the moved input, so only the bound can refuse it.
                    let mut e = e0.clone();
                    for v in qp.prediction().expand(&out.rows(0, nu).into_owned()) {
                        e = &s.a * e + &s.b * v;
                    }
                    out.rows_mut(nu, r_eq).copy_from(&(&vu * &e).abs());
                    assert!(excess(&out) > 0.5, "input {i} past its bound accepted");
                }
            }
        }
    }
}
