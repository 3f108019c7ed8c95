//! The claims' strict comparisons at their ties, and what their details and numbers say (mutation testing of
//! `claims/`, docs/mutants.md: the verdict tests alone let a tie pass as an ordering and a wrong number or an
//! empty string into the report).

use super::*;

#[test]
fn a_tie_is_not_lower_or_higher() {
    // C2: semi's J_u must be lower, not equal.
    expect("C2", No, "J_u tied", |f| f.m(NOMINAL, "mpc-semi").j_u = 1.6e4);
    // C3: semi tied with decentralized is not the lowest. The verdict alone cannot show it (decentralized
    // the worst then needs semi ≥ centralized, so semi is not the lowest either way): the detail says so.
    let mut f = Fixture::holding();
    f.m(NOMINAL, "mpc-decentralized").j_x_s = 0.09;
    let c3 = f.claim("C3");
    assert_eq!(c3.verdict, No);
    assert!(c3.detail.contains("semi the lowest: no; semi ≤ 0.1: yes; decentralized the worst: no"), "{}", c3.detail);
    // C5: J_u orders decentralized < semi < centralized strictly.
    expect("C5", No, "decentralized J_u tied with semi", |f| f.m(NOMINAL, "game-decentralized").j_u = 2e4);
    expect("C5", No, "semi J_u tied with centralized", |f| f.m(NOMINAL, "game-semi").j_u = 3e4);
    // C6: lower J_x̃, lower J_total, higher J_x: each strictly.
    let co = "game-cooperative";
    expect("C6", No, "J_x̃ tied", |f| f.m(NOMINAL, co).j_xt = 15.0);
    expect("C6", No, "J_total tied", |f| f.m(NOMINAL, co).j_total = 100.0);
    expect("C6", No, "J_x tied", |f| f.m(NOMINAL, co).j_x = 1.5);
    // C8–C10: decentralized MPC exactly at the spec meets it, so it does not violate it.
    for (id, cfg) in [("C8", LOE5), ("C9", LOE20), ("C10", LOE40)] {
        expect(id, No, "decentralized MPC at the spec", |f| f.m(cfg, "mpc-decentralized").j_x_s = DEGRADED_SPEC);
    }
    // C11: J_total must grow from t_d = 4 to 6 s, not stay.
    for s in ["mpc-semi", "game-semi"] {
        expect("C11", No, "J_total t_d = 6 s equal to 4 s", |f| f.m(LOE40_TD6, s).j_total = 11.0);
    }
    // C15: the index orders the runs as the simulation does, ties included: a flat prediction does not
    // predict a growth, and a growth is not predicted for a flat cost.
    let set =
        |f: &mut Fixture, cfg: &str, p: f64| f.runs.get_mut(&id(cfg, "game-semi")).unwrap().predicted_cost = Some(p);
    expect("C15", No, "prediction flat from 2 to 4 s", |f| set(f, LOE40, 5.0));
    expect("C15", No, "prediction flat from 4 to 6 s", |f| set(f, LOE40_TD6, 6.0));
    expect("C15", No, "cost flat from 2 to 4 s", |f| f.m(LOE40, "game-semi").j_total = 10.0);
    expect("C15", No, "cost flat from 4 to 6 s", |f| f.m(LOE40_TD6, "game-semi").j_total = 11.0);
    // Both flat where the other is flat: the orderings agree, so it holds.
    expect("C15", Yes, "prediction and cost both flat from 4 to 6 s", |f| {
        set(f, LOE40_TD6, 6.0);
        f.m(LOE40_TD6, "game-semi").j_total = 11.0;
    });
}

#[test]
fn the_details_name_the_deciding_numbers() {
    let f = Fixture::holding();
    // C3: each scheme's J_x^s and each part's answer.
    assert_eq!(
        f.claim("C3").detail,
        "J_x^s: mpc-centralized 0.095, mpc-semi 0.090, mpc-decentralized 0.200; semi the lowest: yes; \
         semi ≤ 0.1: yes; decentralized the worst: yes"
    );
    let mut worse = Fixture::holding();
    worse.m(NOMINAL, "mpc-semi").j_x_s = 0.11;
    assert!(worse.claim("C3").detail.contains("semi ≤ 0.1: no;"), "{}", worse.claim("C3").detail);
    // C2: the relative difference, in the detail and as a number; none without a finite reference.
    let c2 = f.claim("C2");
    let rel = c2.numbers["semi/centralized J_x − 1 [%]"].expect("a finite reference");
    assert!((rel - 2.5).abs() < 1e-9, "{rel}");
    assert!(c2.detail.starts_with("semi J_x 2.05 vs centralized 2.00 (+2.5 %, limit +5 %): yes;"), "{}", c2.detail);
    for diverged in ["mpc-centralized", "mpc-semi"] {
        let mut g = Fixture::holding();
        g.diverge(NOMINAL, diverged);
        let c2 = g.claim("C2");
        assert_eq!(c2.numbers["semi/centralized J_x − 1 [%]"], None, "{diverged} diverged");
        assert!(c2.detail.contains("(NaN %"), "{diverged} diverged: {}", c2.detail);
    }
    // C14: both weight vectors to four decimals, and whose α decided.
    let c14 = f.claim("C14");
    let four = thesis::ALPHA_4_13.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", ");
    assert!(c14.detail.starts_with(&format!("α = [{four}] (thesis [{four}]);")), "{}", c14.detail);
    assert!(c14.detail.ends_with("the replayed design agrees: yes)"), "{}", c14.detail);
    let mut g = Fixture::holding();
    g.alpha = AlphaOutcome::Computed(vec![0.2; 5]);
    assert!(g.claim("C14").detail.ends_with("the replayed design agrees: no)"), "{}", g.claim("C14").detail);
    g.alpha = AlphaOutcome::Unavailable("synthetic".into());
    assert!(g.claim("C14").detail.ends_with("as the game-cooperative run reported it (stats.units.alpha))"));
    g.set_run_alpha(None);
    g.alpha = AlphaOutcome::Computed(thesis::ALPHA_4_13.to_vec());
    assert!(g.claim("C14").detail.ends_with(
        "(α is a property of the design; replayed: the scenario's FDI reports fed into the cooperative design)"
    ));
}

#[test]
fn c11_says_when_the_delay_cannot_matter() {
    const NOTE: &str = "the three runs are identical after t_f";
    let f = Fixture::holding();
    assert!(!f.claim("C11").detail.contains(NOTE), "J_total 10 / 11 / 12: {}", f.claim("C11").detail);
    // Equal, and equal to round-off (1e-10 relative): the scheme did not act on the report.
    for (jt, why) in [([1e3; 3], "equal"), ([1e3, 1e3 + 1e-7, 1e3], "within 1e-9 relative")] {
        let mut g = Fixture::holding();
        for (cfg, j) in [LOE40_TD2, LOE40, LOE40_TD6].into_iter().zip(jt) {
            g.m(cfg, "mpc-semi").j_total = j;
        }
        let c11 = g.claim("C11");
        assert_eq!(c11.verdict, No, "{why}");
        let (mpc, game) = c11.detail.split_once("; game-semi").unwrap();
        assert!(mpc.contains(NOTE) && !game.contains(NOTE), "{why}: {}", c11.detail);
    }
    // Apart by 2e-8 relative: a change, however small.
    let mut g = Fixture::holding();
    for (cfg, j) in [(LOE40_TD2, 1e3), (LOE40, 1e3 + 1e-5), (LOE40_TD6, 1e3 + 2e-5)] {
        g.m(cfg, "mpc-semi").j_total = j;
    }
    assert!(!g.claim("C11").detail.contains(NOTE), "{}", g.claim("C11").detail);
    // A diverged run (J_total ∞ at t_d = 6 s) is not "identical" to the others.
    let mut g = Fixture::holding();
    g.diverge(LOE40_TD6, "mpc-semi");
    assert!(!g.claim("C11").detail.contains(NOTE), "{}", g.claim("C11").detail);
}

#[test]
fn c12_takes_each_pairs_own_sweeps() {
    // Thresholds that differ by LOE and family, so that a sweep of another configuration or scheme shows.
    let mut f = Fixture::holding();
    f.sweep(LOE20, 0.2, SchemeKind::GameCentralized, step_at(0.3));
    f.sweep(LOE40, 0.4, SchemeKind::MpcSemi, step_at(0.05));
    let c12 = f.claim("C12");
    assert_eq!(c12.verdict, Yes, "{}", c12.detail);
    for w in &f.sweeps {
        let pct = if w.config == LOE20 { 20.0 } else { 40.0 };
        let key = format!("{} ε_max ({pct}% LOE)", w.scheme);
        assert_eq!(c12.numbers.get(&key), Some(&w.boundary.largest_pass()), "{key}");
    }
    // One pair missing: not evaluated, and the pairs that were evaluated are still in the detail.
    f.sweeps.retain(|w| !(w.config == LOE20 && w.scheme == "game-semi"));
    let c12 = f.claim("C12");
    assert_eq!(c12.verdict, Unknown);
    assert!(
        c12.detail.starts_with("not evaluated: no sweep pair for 20% LOE game; 20% LOE MPC: semi"),
        "{}",
        c12.detail
    );
    f.sweeps.clear();
    f.quick = false;
    f.sweep(LOE20, 0.2, SchemeKind::MpcCentralized, step_at(0.4));
    let c12 = f.claim("C12");
    assert_eq!(c12.detail, "not evaluated: no sweep pair for 20% LOE MPC, 20% LOE game, 40% LOE MPC, 40% LOE game");
}

#[test]
fn c15_reports_the_other_games_and_what_spoils_it() {
    let f = Fixture::holding();
    let c15 = f.claim("C15");
    assert!(c15.detail.contains("At 40 % LOE, t_d = 4 s: no other game scheme ran."), "{}", c15.detail);
    assert!(!c15.detail.contains("diverged") && !c15.detail.contains("does not bear"), "{}", c15.detail);
    let mut g = Fixture::holding();
    g.runs.get_mut(&id(LOE40, "game-centralized")).unwrap().predicted_cost = Some(4.25);
    g.runs.get_mut(&id(LOE40, "game-decentralized")).unwrap().predicted_cost = Some(123.0);
    let c15 = g.claim("C15");
    assert!(
        c15.detail.contains("t_d = 4 s: game-centralized 4.25 (J_total 11.0), game-decentralized 123 (J_total 11.0)."),
        "{}",
        c15.detail
    );
    assert_eq!(c15.numbers["game-centralized predicted (ch4-loe40-fdi7)"], Some(4.25));
    let mut g = Fixture::holding();
    g.diverge(LOE40_TD6, "game-semi");
    let c15 = g.claim("C15");
    assert!(
        c15.detail.ends_with(
            "; ch4-loe40-fdi7-td6 (diverged, counted as ∞: game-semi); a non-finite prediction or a diverged run \
             does not bear the claim out"
        ),
        "{}",
        c15.detail
    );
}
