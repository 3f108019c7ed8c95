use super::*;

#[test]
fn bisection_finds_a_known_threshold() {
    let threshold = 0.3137;
    let mut calls = 0;
    let b = largest_passing(0.0, 0.95, SWEEP_GRID, 1e-3, |x| {
        calls += 1;
        x <= threshold
    });
    let Boundary::Between { pass, fail } = b else { panic!("{b:?}") };
    assert!(pass <= threshold && fail > threshold && fail - pass <= 1e-3, "{pass} {fail}");
    assert!(calls < 30, "{calls} evaluations");
}

#[test]
fn bisection_edges() {
    assert_eq!(largest_passing(0.0, 0.95, 0.05, 1e-3, |_| true), Boundary::HoldsAtTop { hi: 0.95 });
    assert_eq!(largest_passing(0.0, 0.95, 0.05, 1e-3, |_| false), Boundary::NeverPasses { lo: 0.0, hi: 0.95 });
    // Not monotone: fails at ε = 0, passes on [0.03, 0.12], fails above; the upper boundary is reported.
    let b = largest_passing(0.0, 0.25, 0.05, 1e-3, |x| (0.03..=0.12).contains(&x));
    let Boundary::Between { pass, fail } = b else { panic!("{b:?}") };
    assert!(pass <= 0.12 && fail > 0.12 && fail - pass <= 1e-3, "{pass} {fail}");
}

#[test]
fn chapter_4_tables_are_all_present() {
    for i in 1..=13 {
        let id = format!("4.{i}");
        let t = thesis::table(&id).unwrap_or_else(|| panic!("table {id} missing"));
        assert!(t.columns.len() >= 2, "table {id}");
        for c in t.columns {
            assert!(THESIS_CONFIGS.iter().any(|(n, _)| *n == c.config), "{id}: {}", c.config);
            assert!(c.scheme.parse::<SchemeKind>().is_ok(), "{id}: {}", c.scheme);
            assert!(c.values[..8].iter().filter(|v| v.is_some()).count() >= 7, "{id}: {:?}", c.values);
        }
    }
    for id in ["3.6", "3.7", "3.8"] {
        assert!(thesis::table(id).is_some());
    }
    assert_eq!(thesis::table("4.1").map(|t| t.columns[2].values[Measure::JxS.index()]), Some(Some(1.74)));
    assert_eq!(thesis::table("4.13").map(|t| t.columns[1].values[Measure::JxS.index()]), Some(Some(0.19)));
}

#[test]
fn every_embedded_config_resolves_for_every_table_scheme() {
    for t in thesis::TABLES {
        for c in t.columns {
            let key = RunKey {
                config: c.config,
                scheme: c.scheme.parse().unwrap_or(SchemeKind::Lqr),
                plant: PlantModel::Linear,
                fdi_error: None,
                estimated: false,
                formulation: Formulation::Robust,
            };
            assert!(resolve(&key).is_ok_and(|r| r.design.control.offset_free_enabled()), "{} {}", c.config, c.scheme);
        }
    }
}

// ---- C12's sweep (`sweep_with`) on synthetic J_x^s(ε) ----

/// A J_x^s(ε) that meets the spec exactly on ε ≤ `threshold`.
fn step_at(threshold: f64) -> impl FnMut(f64) -> f64 {
    move |e| if e <= threshold { 0.1 } else { 0.3 }
}

#[test]
fn sweep_finds_a_known_threshold_and_records_every_run() {
    // Monotone, threshold inside the range (40 % LOE: scanned up to the clamp 1/0.6 − 1 = 0.667).
    let mut calls = 0;
    let w = sweep_with(PlantModel::Linear, LOE40, 0.4, ErrorModel::GammaRelative, SchemeKind::MpcSemi, 0.07, |e| {
        calls += 1;
        step_at(0.2137)(e)
    });
    assert!((w.scanned_to - (1.0 / 0.6 - 1.0)).abs() < 1e-12, "{}", w.scanned_to);
    let Boundary::Between { pass, fail } = w.boundary else { panic!("{:?}", w.boundary) };
    assert!(pass <= 0.2137 && fail > 0.2137 && fail - pass <= SWEEP_TOL, "{pass} {fail}");
    assert_eq!(w.boundary.largest_pass(), Some(pass));
    // ε = 0 is added to the profile when the scan did not reach it; the profile is sorted and complete.
    assert_eq!(w.runs, calls);
    assert_eq!(w.profile.len(), calls);
    assert_eq!(w.profile[0].0, 0.0);
    assert_eq!(w.at_zero(), Some(0.1));
    assert!(w.profile.windows(2).all(|p| p[0].0 <= p[1].0));
    assert!(w.profile.iter().all(|(e, j)| (*e <= 0.2137) == (*j <= DEGRADED_SPEC)));
    assert!(!w.flat());
    // A 20 % LOE is scanned only to its clamp 0.25 (every ε beyond is the same run).
    let w = sweep_with(
        PlantModel::Linear,
        LOE20,
        0.2,
        ErrorModel::GammaRelative,
        SchemeKind::MpcCentralized,
        0.4,
        step_at(0.3),
    );
    assert_eq!(w.boundary, Boundary::HoldsAtTop { hi: 0.25 });
    assert!(describe(&w).starts_with("≥ 25.0 %"), "{}", describe(&w));
    // Read loss-relative (the default) the same 20 % LOE is scanned over the whole range, so the thesis's
    // 40 % can be found: the threshold 0.43 is.
    let w = sweep_with(
        PlantModel::Linear,
        LOE20,
        0.2,
        ErrorModel::LossRelative,
        SchemeKind::MpcCentralized,
        0.4,
        step_at(0.43),
    );
    assert_eq!(w.scanned_to, SWEEP_RANGE[1]);
    let top = sweep_with(
        PlantModel::Linear,
        LOE20,
        0.2,
        ErrorModel::LossRelative,
        SchemeKind::MpcCentralized,
        0.4,
        step_at(1.0),
    );
    assert!(describe(&top).starts_with("≥ 95.0 % (meets the spec over the whole range scanned)"), "{}", describe(&top));
    let Boundary::Between { pass, fail } = w.boundary else { panic!("{:?}", w.boundary) };
    assert!(pass <= 0.43 && fail > 0.43 && fail - pass <= SWEEP_TOL, "{pass} {fail}");
    // Absolute: clamped at 1 − Γ = 0.2.
    let w =
        sweep_with(PlantModel::Linear, LOE20, 0.2, ErrorModel::Absolute, SchemeKind::MpcCentralized, 0.4, step_at(0.3));
    let Boundary::HoldsAtTop { hi } = w.boundary else { panic!("{:?}", w.boundary) };
    assert!((hi - 0.2).abs() < 1e-12, "{hi}");
}

#[test]
fn sweep_handles_non_monotone_diverged_and_flat_profiles() {
    // Worst at ε = 0, passes on [0.04, 0.11], fails above: the upper end is found, and the report says
    // that accurate FDI fails too.
    let w = sweep_with(PlantModel::Linear, LOE40, 0.4, ErrorModel::GammaRelative, SchemeKind::GameSemi, 0.07, |e| {
        if (0.04..=0.11).contains(&e) { 0.15 } else { 0.25 }
    });
    let Boundary::Between { pass, fail } = w.boundary else { panic!("{:?}", w.boundary) };
    assert!(pass <= 0.11 && fail > 0.11 && fail - pass <= SWEEP_TOL, "{pass} {fail}");
    assert_eq!(w.at_zero(), Some(0.25));
    assert!(describe(&w).contains("fails at ε = 0 too"), "{}", describe(&w));
    // Diverged runs (∞) and NaN fail the spec: passes only below 0.1, diverges above 0.3.
    let w =
        sweep_with(PlantModel::Linear, LOE40, 0.4, ErrorModel::GammaRelative, SchemeKind::GameCentralized, 0.13, |e| {
            if e < 0.1 {
                0.1
            } else if e > 0.3 {
                f64::INFINITY
            } else {
                f64::NAN
            }
        });
    let Boundary::Between { pass, fail } = w.boundary else { panic!("{:?}", w.boundary) };
    assert!(pass < 0.1 && fail >= 0.1 - 1e-12 && fail - pass <= SWEEP_TOL, "{pass} {fail}");
    // Never within spec, and a scheme that ignores the FDI report (flat profile).
    let w = sweep_with(PlantModel::Linear, LOE40, 0.4, ErrorModel::GammaRelative, SchemeKind::MpcSemi, 0.07, |_| {
        f64::INFINITY
    });
    assert_eq!(w.boundary.largest_pass(), None);
    let w = sweep_with(PlantModel::Linear, LOE40, 0.4, ErrorModel::GammaRelative, SchemeKind::MpcSemi, 0.07, |_| 0.5);
    assert!(matches!(w.boundary, Boundary::NeverPasses { .. }) && w.flat(), "{w:?}");
    assert!(describe(&w).contains("does not act on the FDI report"), "{}", describe(&w));
}

// ---- evaluate_claims on synthetic rows with known verdicts ----

const PLANT: PlantModel = PlantModel::Linear;

/// J_x, J_x̃, J_x^s, J_u, J_total of a synthetic completed run.
#[derive(Debug, Clone, Copy)]
struct M(f64, f64, f64, f64, f64);

/// A synthetic completed run (t_solve median 1 ms unless set).
fn row(config: &str, scheme: &str, m: M) -> RunSummary {
    RunSummary {
        config: config.to_string(),
        scheme: scheme.to_string(),
        plant: PLANT,
        fdi_error: None,
        status: RunStatus::Completed,
        metrics: Some(Metrics {
            window: [0.0, 40.0],
            j_x: m.0,
            j_xt: m.1,
            j_x_s: m.2,
            j_xt_s: m.2,
            j_u: m.3,
            j_total: m.4,
            t_s: Some(10.0),
            t_s_formation: Some(10.0),
        }),
        stats: Some(RunStats { steps: 200, t_solve_mean: 1e-3, t_solve_median: 1e-3, ..RunStats::default() }),
        control_error: None,
        predicted_cost: None,
        estimated: false,
        faults: Vec::new(),
    }
}

struct Fixture {
    runs: BTreeMap<String, RunSummary>,
    sweeps: Vec<Sweep>,
    alpha: AlphaOutcome,
    quick: bool,
}

fn id(config: &str, scheme: &str) -> String {
    format!("{config}|{scheme}|{}", plant_name(PLANT))
}

impl Fixture {
    /// Rows on which every claim C1–C15 holds.
    fn holding() -> Self {
        let mut f =
            Fixture { runs: BTreeMap::new(), sweeps: Vec::new(), alpha: AlphaOutcome::Computed(vec![]), quick: false };
        // Chapter 3 (C1–C7).
        f.put(NOMINAL, "mpc-centralized", M(2.0, 20.0, 0.095, 1.6e4, 100.0));
        f.put(NOMINAL, "mpc-semi", M(2.05, 21.0, 0.09, 1.5e4, 100.0));
        f.put(NOMINAL, "mpc-decentralized", M(2.8, 26.0, 0.2, 1.4e4, 100.0));
        f.put(NOMINAL, "game-centralized", M(1.5, 15.0, 0.05, 3e4, 100.0));
        f.put(NOMINAL, "game-semi", M(1.7, 17.0, 0.06, 2e4, 100.0));
        f.put(NOMINAL, "game-decentralized", M(1.9, 19.0, 0.07, 1e4, 100.0));
        f.put(NOMINAL, "game-cooperative", M(1.6, 14.0, 0.05, 2.5e4, 90.0));
        f.median(NOMINAL, "mpc-semi", 1e-4);
        // Chapter 4: centralized and semi within J_x^s ≤ 0.2, decentralized MPC outside (C8–C10, C13).
        for cfg in [LOE5, LOE20, LOE40, LOE40_TD2, LOE40_TD6, MULTI_24, MULTI_245] {
            for (s, jxs) in [
                ("mpc-centralized", 0.15),
                ("mpc-semi", 0.18),
                ("mpc-decentralized", 0.5),
                ("game-centralized", 0.12),
                ("game-semi", 0.15),
                ("game-decentralized", 0.13),
                ("game-cooperative", 0.14),
            ] {
                f.put(cfg, s, M(0.3, 3.0, jxs, 1e4, 11.0));
            }
        }
        // C11: J_total grows with t_d = 2/4/6 s, J_x^s about the same; C15: the index grows with it.
        for s in ["mpc-semi", "game-semi"] {
            for (cfg, jt, jxs) in [(LOE40_TD2, 10.0, 0.15), (LOE40, 11.0, 0.15), (LOE40_TD6, 12.0, 0.155)] {
                f.m(cfg, s).j_total = jt;
                f.m(cfg, s).j_x_s = jxs;
            }
        }
        for (cfg, p) in [(LOE40_TD2, 5.0), (LOE40, 6.0), (LOE40_TD6, 7.0)] {
            f.runs.get_mut(&id(cfg, "game-semi")).unwrap().predicted_cost = Some(p);
        }
        // C14: the thesis's α, from the run and replayed.
        f.set_run_alpha(Some(thesis::ALPHA_4_13.to_vec()));
        f.alpha = AlphaOutcome::Computed(thesis::ALPHA_4_13.to_vec());
        // C12: semi tolerates less FDI error than centralized (thresholds of Table 4.x's sweep).
        for (cfg, loe, cen, semi) in [(LOE20, 0.2, 0.4, 0.2), (LOE40, 0.4, 0.13, 0.07)] {
            f.sweep(cfg, loe, SchemeKind::MpcCentralized, step_at(cen));
            f.sweep(cfg, loe, SchemeKind::MpcSemi, step_at(semi));
            f.sweep(cfg, loe, SchemeKind::GameCentralized, step_at(cen));
            f.sweep(cfg, loe, SchemeKind::GameSemi, step_at(semi));
        }
        f
    }

    fn put(&mut self, config: &str, scheme: &str, m: M) {
        self.runs.insert(id(config, scheme), row(config, scheme, m));
    }

    fn m(&mut self, config: &str, scheme: &str) -> &mut Metrics {
        self.runs.get_mut(&id(config, scheme)).and_then(|r| r.metrics.as_mut()).expect("a completed row")
    }

    fn median(&mut self, config: &str, scheme: &str, t: f64) {
        self.runs.get_mut(&id(config, scheme)).and_then(|r| r.stats.as_mut()).unwrap().t_solve_median = t;
    }

    fn set_run_alpha(&mut self, a: Option<Vec<f64>>) {
        self.runs.get_mut(&id(MULTI_245, "game-cooperative")).and_then(|r| r.stats.as_mut()).unwrap().units.alpha = a;
    }

    /// The run diverged: no metrics, as `run_key` records it (stats and predicted cost kept).
    fn diverge(&mut self, config: &str, scheme: &str) {
        let r = self.runs.get_mut(&id(config, scheme)).unwrap();
        r.status = RunStatus::Diverged("synthetic divergence".into());
        r.metrics = None;
    }

    fn remove(&mut self, config: &str, scheme: &str) {
        self.runs.remove(&id(config, scheme));
    }

    fn sweep(&mut self, config: &str, loe: f64, scheme: SchemeKind, j: impl FnMut(f64) -> f64) {
        self.sweeps.retain(|w| !(w.config == config && w.scheme == scheme.name()));
        self.sweeps.push(sweep_with(PLANT, config, loe, ErrorModel::default(), scheme, 0.0, j));
    }

    fn claims(&self) -> Vec<ClaimResult> {
        let runs = Runs(self.runs.clone());
        evaluate_claims(&runs, PLANT, &self.sweeps, self.quick, &self.alpha)
    }

    fn claim(&self, id: &str) -> ClaimResult {
        self.claims().into_iter().find(|c| c.id == id).unwrap_or_else(|| panic!("{id} missing"))
    }
}

/// Starts from [`Fixture::holding`], applies `edit` and checks claim `id`'s verdict.
#[track_caller]
fn expect(id: &str, verdict: Verdict, why: &str, edit: impl FnOnce(&mut Fixture)) {
    let mut f = Fixture::holding();
    edit(&mut f);
    let c = f.claim(id);
    assert_eq!(c.verdict, verdict, "{id} ({why}): {}", c.detail);
}

use Verdict::{DoesNotHold as No, Holds as Yes, NotEvaluated as Unknown};

#[test]
fn every_claim_holds_on_the_holding_rows() {
    let claims = Fixture::holding().claims();
    let ids: Vec<&str> = claims.iter().map(|c| c.id).collect();
    assert_eq!(ids, (1..=15).map(|i| format!("C{i}")).collect::<Vec<_>>());
    for c in &claims {
        assert_eq!(c.verdict, Verdict::Holds, "{}: {}", c.id, c.detail);
        assert_eq!(c.plant, PLANT);
    }
    // --quick skips the sweep: C12 is not evaluated, nothing else changes.
    let mut f = Fixture::holding();
    f.quick = true;
    let quick = f.claims();
    assert_eq!(quick[11].verdict, Unknown);
    assert!(quick.iter().filter(|c| c.id != "C12").all(|c| c.verdict == Yes));
}

/// Every line says whose claim it is: the project's thresholds (C2's 5 %, C7's 2×) and its hypothesis (C15)
/// are marked, the rest are the thesis's; the rendered report carries the column.
#[test]
fn every_claim_says_whose_it_is() {
    let claims = Fixture::holding().claims();
    for c in &claims {
        let want = match c.id {
            "C2" | "C7" => ClaimSource::ProjectThreshold,
            "C15" => ClaimSource::ProjectHypothesis,
            _ => ClaimSource::Thesis,
        };
        assert_eq!(c.source, want, "{}", c.id);
    }
    assert!(claims.iter().find(|c| c.id == "C15").unwrap().statement.starts_with("Project's hypothesis"));
    assert!(claims.iter().find(|c| c.id == "C2").unwrap().statement.contains("project's threshold"));
    assert!(claims.iter().find(|c| c.id == "C7").unwrap().statement.contains("project's threshold"));
}

#[test]
fn c1_c4_orderings() {
    for (id, family) in [("C1", MPC), ("C4", GAME)] {
        let [cen, semi, dec] = family;
        expect(id, No, "semi J_x below centralized", |f| f.m(NOMINAL, semi).j_x = 1.9);
        expect(id, No, "decentralized J_x̃ below semi", |f| {
            let below = f.m(NOMINAL, semi).j_xt - 0.1;
            f.m(NOMINAL, dec).j_xt = below;
        });
        expect(id, No, "a tie is not an ordering", |f| {
            let tie = f.m(NOMINAL, cen).j_x;
            f.m(NOMINAL, semi).j_x = tie;
        });
        expect(id, No, "centralized diverged (∞, not the best)", |f| f.diverge(NOMINAL, cen));
        expect(id, No, "semi diverged", |f| f.diverge(NOMINAL, semi));
        expect(id, No, "semi missing", |f| f.remove(NOMINAL, semi));
        expect(id, No, "semi J_x NaN", |f| f.m(NOMINAL, semi).j_x = f64::NAN);
        // The documented convention: a diverged run is the worst in every ordering.
        expect(id, Yes, "decentralized diverged is the worst", |f| f.diverge(NOMINAL, dec));
    }
    let mut f = Fixture::holding();
    f.diverge(NOMINAL, "mpc-semi");
    let c = f.claim("C1");
    assert_eq!(c.numbers.get("mpc-semi J_x (ch3-nominal)"), Some(&None), "{:?}", c.numbers);
    assert!(c.detail.contains("counted as ∞: mpc-semi"), "{}", c.detail);
}

#[test]
fn c2_semi_within_five_percent_with_lower_control() {
    expect("C2", Yes, "semi J_x +4.5 %", |f| f.m(NOMINAL, "mpc-semi").j_x = 2.09);
    expect("C2", No, "semi J_x +5.5 %", |f| f.m(NOMINAL, "mpc-semi").j_x = 2.11);
    expect("C2", No, "semi J_u above centralized", |f| f.m(NOMINAL, "mpc-semi").j_u = 1.7e4);
    expect("C2", No, "semi diverged", |f| f.diverge(NOMINAL, "mpc-semi"));
    expect("C2", No, "centralized diverged: no finite reference", |f| f.diverge(NOMINAL, "mpc-centralized"));
    expect("C2", No, "centralized missing", |f| f.remove(NOMINAL, "mpc-centralized"));
    expect("C2", No, "centralized J_x NaN", |f| f.m(NOMINAL, "mpc-centralized").j_x = f64::NAN);
}

#[test]
fn c3_semi_steady_state_and_decentralized_worst() {
    expect("C3", Yes, "semi J_x^s at the spec, still the lowest", |f| {
        f.m(NOMINAL, "mpc-semi").j_x_s = NOMINAL_SPEC;
        f.m(NOMINAL, "mpc-centralized").j_x_s = 0.12;
    });
    expect("C3", No, "semi J_x^s above 0.1", |f| f.m(NOMINAL, "mpc-semi").j_x_s = 0.11);
    expect("C3", No, "semi not the lowest: centralized below it", |f| f.m(NOMINAL, "mpc-centralized").j_x_s = 0.085);
    expect("C3", No, "semi tied with centralized", |f| f.m(NOMINAL, "mpc-centralized").j_x_s = 0.09);
    expect("C3", No, "centralized worse than decentralized", |f| f.m(NOMINAL, "mpc-centralized").j_x_s = 0.21);
    expect("C3", No, "semi diverged", |f| f.diverge(NOMINAL, "mpc-semi"));
    expect("C3", No, "centralized diverged", |f| f.diverge(NOMINAL, "mpc-centralized"));
    expect("C3", No, "semi J_x^s NaN", |f| f.m(NOMINAL, "mpc-semi").j_x_s = f64::NAN);
    expect("C3", Yes, "decentralized diverged is the worst", |f| f.diverge(NOMINAL, "mpc-decentralized"));
}

#[test]
fn c5_game_control_cost_ordering() {
    expect("C5", No, "semi J_u above centralized", |f| f.m(NOMINAL, "game-semi").j_u = 3.1e4);
    expect("C5", No, "decentralized J_u above semi", |f| f.m(NOMINAL, "game-decentralized").j_u = 2.1e4);
    expect("C5", No, "decentralized diverged", |f| f.diverge(NOMINAL, "game-decentralized"));
    expect("C5", No, "semi diverged", |f| f.diverge(NOMINAL, "game-semi"));
    expect("C5", No, "semi J_u NaN", |f| f.m(NOMINAL, "game-semi").j_u = f64::NAN);
}

#[test]
fn c6_cooperative_against_non_cooperative() {
    let co = "game-cooperative";
    expect("C6", No, "cooperative J_x̃ not lower", |f| f.m(NOMINAL, co).j_xt = 15.0);
    expect("C6", No, "cooperative J_total not lower", |f| f.m(NOMINAL, co).j_total = 101.0);
    expect("C6", No, "cooperative J_x not higher", |f| f.m(NOMINAL, co).j_x = 1.4);
    expect("C6", No, "cooperative diverged", |f| f.diverge(NOMINAL, co));
    expect("C6", No, "non-cooperative diverged", |f| f.diverge(NOMINAL, "game-centralized"));
    expect("C6", No, "cooperative missing", |f| f.remove(NOMINAL, co));
}

#[test]
fn c7_solve_time_ratio() {
    expect("C7", Yes, "just over 2×", |f| f.median(NOMINAL, "mpc-semi", 4.9e-4));
    expect("C7", No, "1.7×", |f| f.median(NOMINAL, "mpc-semi", 6e-4));
    expect("C7", No, "semi slower", |f| f.median(NOMINAL, "mpc-semi", 2e-3));
    expect("C7", Unknown, "no solve times", |f| f.runs.get_mut(&id(NOMINAL, "mpc-semi")).unwrap().stats = None);
    expect("C7", Unknown, "semi not run", |f| f.remove(NOMINAL, "mpc-semi"));
    expect("C7", Unknown, "zero semi time", |f| f.median(NOMINAL, "mpc-semi", 0.0));
}

#[test]
fn c8_c10_degraded_specification() {
    for (id, cfg, with_game) in [("C8", LOE5, false), ("C9", LOE20, false), ("C10", LOE40, true)] {
        expect(id, Yes, "centralized at the spec", |f| f.m(cfg, "mpc-centralized").j_x_s = DEGRADED_SPEC);
        expect(id, No, "semi MPC above the spec", |f| f.m(cfg, "mpc-semi").j_x_s = 0.21);
        expect(id, No, "centralized MPC above the spec", |f| f.m(cfg, "mpc-centralized").j_x_s = 0.3);
        expect(id, No, "decentralized MPC within the spec", |f| f.m(cfg, "mpc-decentralized").j_x_s = 0.19);
        expect(id, No, "semi MPC diverged", |f| f.diverge(cfg, "mpc-semi"));
        expect(id, No, "centralized MPC missing", |f| f.remove(cfg, "mpc-centralized"));
        expect(id, No, "semi MPC NaN", |f| f.m(cfg, "mpc-semi").j_x_s = f64::NAN);
        expect(id, Yes, "decentralized MPC diverged violates the spec", |f| f.diverge(cfg, "mpc-decentralized"));
        let game = if with_game { No } else { Yes };
        expect(id, game, "game semi above the spec", |f| f.m(cfg, "game-semi").j_x_s = 0.25);
        expect(id, game, "game centralized diverged", |f| f.diverge(cfg, "game-centralized"));
    }
}

#[test]
fn c11_delay_grows_the_total_cost_not_the_steady_state() {
    for s in ["mpc-semi", "game-semi"] {
        expect("C11", No, "J_total not growing", |f| f.m(LOE40_TD6, s).j_total = 10.5);
        expect("C11", No, "J_total equal", |f| f.m(LOE40, s).j_total = 10.0);
        expect("C11", No, "J_x^s spread > 10 %", |f| f.m(LOE40_TD6, s).j_x_s = 0.2);
        expect("C11", Yes, "J_x^s spread just under 10 %", |f| f.m(LOE40_TD6, s).j_x_s = 0.166);
        expect("C11", No, "t_d = 6 s diverged (J_total ∞ grows, J_x^s not the same)", |f| f.diverge(LOE40_TD6, s));
        expect("C11", No, "t_d = 2 s diverged", |f| f.diverge(LOE40_TD2, s));
        expect("C11", No, "t_d = 4 s missing", |f| f.remove(LOE40, s));
        expect("C11", No, "J_x^s NaN", |f| f.m(LOE40, s).j_x_s = f64::NAN);
    }
}

#[test]
fn c12_semi_tolerates_less_fdi_error() {
    expect("C12", No, "MPC semi tolerates more than centralized", |f| {
        f.sweep(LOE40, 0.4, SchemeKind::MpcSemi, step_at(0.2))
    });
    expect("C12", No, "game semi as tolerant as centralized", |f| {
        f.sweep(LOE20, 0.2, SchemeKind::GameSemi, step_at(0.4))
    });
    expect("C12", Yes, "semi never meets the spec (it tolerates no error at all)", |f| {
        f.sweep(LOE40, 0.4, SchemeKind::GameSemi, |_| f64::INFINITY)
    });
    expect("C12", No, "centralized diverges at every ε", |f| {
        f.sweep(LOE40, 0.4, SchemeKind::MpcCentralized, |_| f64::INFINITY)
    });
    expect("C12", No, "both never meet the spec", |f| {
        f.sweep(LOE40, 0.4, SchemeKind::MpcCentralized, |_| f64::NAN);
        f.sweep(LOE40, 0.4, SchemeKind::MpcSemi, |_| f64::NAN);
    });
    expect("C12", Unknown, "a sweep missing", |f| f.sweeps.retain(|w| !(w.config == LOE20 && w.scheme == "game-semi")));
    expect("C12", Unknown, "no sweeps for this plant", |f| f.sweeps.clear());
}

#[test]
fn c13_multiple_faults() {
    for cfg in [MULTI_24, MULTI_245] {
        for s in ["mpc-centralized", "mpc-semi", "game-centralized", "game-semi"] {
            expect("C13", No, "above the spec", |f| f.m(cfg, s).j_x_s = 0.21);
            expect("C13", No, "diverged", |f| f.diverge(cfg, s));
            expect("C13", No, "NaN", |f| f.m(cfg, s).j_x_s = f64::NAN);
        }
    }
    expect("C13", Yes, "decentralized schemes do not decide", |f| f.m(MULTI_24, "mpc-decentralized").j_x_s = 1.0);
}

#[test]
fn c14_faulty_agents_weigh_less() {
    let a = thesis::ALPHA_4_13;
    expect("C14", No, "a faulty agent outweighs a healthy one", |f| {
        f.set_run_alpha(Some(vec![a[0], 0.23, a[2], a[3], a[4]]))
    });
    expect("C14", No, "equal weights", |f| f.set_run_alpha(Some(vec![0.2; 5])));
    expect("C14", No, "a NaN weight", |f| f.set_run_alpha(Some(vec![a[0], f64::NAN, a[2], a[3], a[4]])));
    expect("C14", No, "four weights", |f| f.set_run_alpha(Some(a[..4].to_vec())));
    // The run's α decides over the replayed one; without it the replayed design is used.
    expect("C14", No, "the run's α decides", |f| {
        f.set_run_alpha(Some(vec![0.2; 5]));
        f.alpha = AlphaOutcome::Computed(a.to_vec());
    });
    expect("C14", Yes, "replayed α when the run has none", |f| f.set_run_alpha(None));
    expect("C14", No, "replayed α wrong", |f| {
        f.set_run_alpha(None);
        f.alpha = AlphaOutcome::Computed(vec![0.1, 0.3, 0.1, 0.2, 0.3]);
    });
    expect("C14", Unknown, "no α at all", |f| {
        f.set_run_alpha(None);
        f.alpha = AlphaOutcome::Unavailable("synthetic".into());
    });
}

#[test]
fn c15_index_predicts_the_growth() {
    let set = |f: &mut Fixture, cfg: &str, p: Option<f64>| {
        f.runs.get_mut(&id(cfg, "game-semi")).unwrap().predicted_cost = p;
    };
    expect("C15", No, "prediction falls while the cost grows", |f| set(f, LOE40_TD6, Some(5.5)));
    expect("C15", No, "prediction grows while the cost falls", |f| f.m(LOE40_TD6, "game-semi").j_total = 10.5);
    expect("C15", No, "t_d = 6 s diverged (∞ is not predicted)", |f| f.diverge(LOE40_TD6, "game-semi"));
    expect("C15", No, "every run diverged", |f| {
        for cfg in [LOE40_TD2, LOE40, LOE40_TD6] {
            f.diverge(cfg, "game-semi");
        }
        for cfg in [LOE40_TD2, LOE40, LOE40_TD6] {
            set(f, cfg, Some(5.0));
        }
    });
    expect("C15", No, "NaN prediction", |f| set(f, LOE40, Some(f64::NAN)));
    expect("C15", No, "J_total NaN", |f| f.m(LOE40, "game-semi").j_total = f64::NAN);
    expect("C15", Unknown, "no prediction", |f| set(f, LOE40_TD2, None));
    expect("C15", Unknown, "run missing", |f| f.remove(LOE40_TD2, "game-semi"));
}

#[test]
fn par_map_keeps_order() {
    let v: Vec<u32> = (0..17).collect();
    assert_eq!(par_map(&v, 3, |x| x * 2), v.iter().map(|x| x * 2).collect::<Vec<_>>());
}

mod details;
