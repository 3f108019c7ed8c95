//! Chapter 3's claims C1–C7: the nominal formation (ch3-nominal), §3.5's Tables 3.6–3.8.

use super::*;

/// C1 and C4: J_x and J_x̃ order centralized < semi < decentralized within one family.
fn ordering_claim(c: &mut Claims<'_>, id: &'static str, statement: &'static str, family: &str, schemes: [&str; 3]) {
    let mut nums = Nums::new();
    let mut parts = Vec::new();
    let mut ok = true;
    for m in [Measure::Jx, Measure::Jxt] {
        let v: Vec<f64> = schemes.iter().map(|s| c.cost(NOMINAL, s, m, &mut nums)).collect();
        let holds = v[0] < v[1] && v[1] < v[2];
        ok &= holds;
        parts.push(format!(
            "{family} {}: {} < {} < {} {}",
            m.label(),
            fc(v[0]),
            fc(v[1]),
            fc(v[2]),
            if holds { "holds" } else { "does not hold" }
        ));
    }
    let detail = format!("{}{}", parts.join("; "), c.diverged_note(NOMINAL, &schemes));
    c.push(id, statement, Verdict::of(ok), detail, nums);
}

/// C1 (§3.5.1, Table 3.6): the MPC schemes' J_x and J_x̃ order centralized < semi < decentralized.
pub(super) fn c1_mpc_ordering(c: &mut Claims<'_>) {
    ordering_claim(c, "C1", "MPC: J_x and J_x̃ order centralized < semi < decentralized (Table 3.6)", "MPC", MPC);
}

/// C2 (§3.5.1, Table 3.6): semi MPC's J_x is within 5 % of centralized (the project's threshold for "close"),
/// with a lower J_u.
pub(super) fn c2_semi_close_to_centralized(c: &mut Claims<'_>) {
    let mut nums = Nums::new();
    let jc = c.cost(NOMINAL, MPC[0], Measure::Jx, &mut nums);
    let js = c.cost(NOMINAL, MPC[1], Measure::Jx, &mut nums);
    let uc = c.cost(NOMINAL, MPC[0], Measure::Ju, &mut nums);
    let us = c.cost(NOMINAL, MPC[1], Measure::Ju, &mut nums);
    // "Within 5 % of centralized" needs a finite reference: a diverged centralized run (J_x = ∞) is not
    // one that semi is close to, so the claim does not hold then.
    let within = jc.is_finite() && js <= 1.05 * jc;
    let lower_u = us < uc;
    let rel = if jc.is_finite() && js.is_finite() { (js / jc - 1.0) * 100.0 } else { f64::NAN };
    nums.insert("semi/centralized J_x − 1 [%]".into(), rel.is_finite().then_some(rel));
    let detail = format!(
        "semi J_x {} vs centralized {} ({:+.1} %, limit +5 %): {}; J_u semi {} < centralized {}: {}{}",
        fc(js),
        fc(jc),
        rel,
        yes(within),
        fc(us),
        fc(uc),
        yes(lower_u),
        c.diverged_note(NOMINAL, &MPC[..2])
    );
    c.push(
        "C2",
        "MPC: semi J_x close to centralized (\"close\": within 5 %, the project's threshold), with lower J_u (Table 3.6)",
        Verdict::of(within && lower_u),
        detail,
        nums,
    );
}

/// C3 (§3.5.1 and §3.6, Table 3.6): semi MPC has the lowest J_x^s, within the nominal spec 0.1; decentralized
/// the highest.
pub(super) fn c3_semi_steady_state(c: &mut Claims<'_>) {
    let mut nums = Nums::new();
    let v = spec_line(c, NOMINAL, &MPC, &mut nums);
    let semi_lowest = v[1].1 < v[0].1 && v[1].1 < v[2].1;
    let semi_ok = v[1].1 <= NOMINAL_SPEC;
    let dec_worst = v[2].1 >= v[0].1 && v[2].1 >= v[1].1;
    let detail = format!(
        "J_x^s: {}; semi the lowest: {}; semi ≤ {NOMINAL_SPEC}: {}; decentralized the worst: {}{}",
        fmt_spec(&v),
        yes(semi_lowest),
        yes(semi_ok),
        yes(dec_worst),
        c.diverged_note(NOMINAL, &MPC)
    );
    c.push(
        "C3",
        "MPC: semi has the lowest J_x^s, within the spec 0.1; decentralized the highest (Table 3.6, §3.6)",
        Verdict::of(semi_lowest && semi_ok && dec_worst),
        detail,
        nums,
    );
}

/// C4 (§3.5.2, Table 3.7): the non-cooperative games' J_x and J_x̃ order centralized < semi < decentralized.
pub(super) fn c4_game_ordering(c: &mut Claims<'_>) {
    ordering_claim(c, "C4", "Game: J_x and J_x̃ order centralized < semi < decentralized (Table 3.7)", "game", GAME);
}

/// C5 (§3.5.2, Table 3.7): the games' J_u orders decentralized < semi < centralized.
pub(super) fn c5_game_control_ordering(c: &mut Claims<'_>) {
    let mut nums = Nums::new();
    let v: Vec<f64> = GAME.iter().map(|s| c.cost(NOMINAL, s, Measure::Ju, &mut nums)).collect();
    let ok = v[2] < v[1] && v[1] < v[0];
    let detail = format!(
        "game J_u: decentralized {} < semi {} < centralized {}: {}{}",
        fc(v[2]),
        fc(v[1]),
        fc(v[0]),
        yes(ok),
        c.diverged_note(NOMINAL, &GAME)
    );
    c.push("C5", "Game: J_u orders decentralized < semi < centralized", Verdict::of(ok), detail, nums);
}

/// C6 (§3.5.3, Table 3.8): the cooperative centralized game has a lower J_x̃ and J_total and a higher J_x than
/// the non-cooperative one.
pub(super) fn c6_cooperative_game(c: &mut Claims<'_>) {
    let mut nums = Nums::new();
    let (nc, co) = ("game-centralized", "game-cooperative");
    // (non-cooperative, cooperative).
    let mut pair = |m: Measure| (c.cost(NOMINAL, nc, m, &mut nums), c.cost(NOMINAL, co, m, &mut nums));
    let (xt, tot, x) = (pair(Measure::Jxt), pair(Measure::Jtotal), pair(Measure::Jx));
    let (a, b, d) = (xt.1 < xt.0, tot.1 < tot.0, x.1 > x.0);
    let detail = format!(
        "cooperative vs non-cooperative: J_x̃ {} < {}: {}; J_total {} < {}: {}; J_x {} > {}: {}{}",
        fc(xt.1),
        fc(xt.0),
        yes(a),
        fc(tot.1),
        fc(tot.0),
        yes(b),
        fc(x.1),
        fc(x.0),
        yes(d),
        c.diverged_note(NOMINAL, &[nc, co])
    );
    c.push(
        "C6",
        "Cooperative centralized game: lower J_x̃ and J_total, higher J_x than non-cooperative (Table 3.8)",
        Verdict::of(a && b && d),
        detail,
        nums,
    );
}

/// C7 (§3.5.1, Table 3.6's t_solve row): semi MPC solves a step at least 2× faster than centralized (the
/// project's threshold for "lower computation loads").
pub(super) fn c7_solve_time(c: &mut Claims<'_>) {
    const STATEMENT: &str =
        "Semi MPC has lower computation loads than centralized (≥ 2× faster per step: the project's threshold)";
    let mut nums = Nums::new();
    // The median is robust to the preemption a shared machine adds to single steps; the mean is printed too.
    let median = |scheme: &str| c.stats(NOMINAL, scheme).map(|s| s.t_solve_median);
    let mean = |scheme: &str| c.run(NOMINAL, scheme).and_then(|r| r.value(Measure::TSolve));
    let (tc, ts) = (median(MPC[0]), median(MPC[1]));
    let (mc, ms) = (mean(MPC[0]), mean(MPC[1]));
    nums.insert("mpc-centralized t_solve median [s]".into(), tc);
    nums.insert("mpc-semi t_solve median [s] (one agent)".into(), ts);
    nums.insert("mpc-centralized t_solve mean [s]".into(), mc);
    nums.insert("mpc-semi t_solve mean [s] (one agent)".into(), ms);
    let (tc, ts) = match (tc, ts) {
        (Some(tc), Some(ts)) if ts > 0.0 => (tc, ts),
        _ => {
            let why = "not evaluated: no solve times (a run failed to start)";
            return c.push("C7", STATEMENT, Verdict::NotEvaluated, why.into(), nums);
        }
    };
    let ratio = tc / ts;
    nums.insert("ratio (medians)".into(), Some(ratio));
    let detail = format!(
        "median solve per unit step: centralized {:.3} ms vs semi {:.3} ms (one agent's QP; means {:.3} vs \
         {:.3} ms): {:.1}× (thesis 0.53 s vs 0.06 s ≈ 9×; its \"lower computation loads\" taken as ≥ 2×, \
         the project's threshold; wall-clock, so it varies with machine load)",
        tc * 1e3,
        ts * 1e3,
        mc.unwrap_or(f64::NAN) * 1e3,
        ms.unwrap_or(f64::NAN) * 1e3,
        ratio
    );
    c.push("C7", STATEMENT, Verdict::of(ratio >= 2.0), detail, nums);
}
