//! Chapter 4's claims C8–C15: fault accommodation, §4.5's Tables 4.1–4.13 and the performance index [4.37].

use super::*;

/// The t_d = 2/4/6 s runs of Tables 4.4 and 4.10 (40 % LOE, 7 % FDI error).
const DELAYS: [&str; 3] = [LOE40_TD2, LOE40, LOE40_TD6];

/// C8–C10: centralized and semi meet J_x^s ≤ 0.2, decentralized MPC violates it.
fn fault_spec_claim(c: &mut Claims<'_>, id: &'static str, statement: &'static str, config: &str, with_game: bool) {
    let mut nums = Nums::new();
    let mpc = spec_line(c, config, &MPC, &mut nums);
    let meet_mpc = mpc[0].1 <= DEGRADED_SPEC && mpc[1].1 <= DEGRADED_SPEC;
    let dec_violates = mpc[2].1 > DEGRADED_SPEC;
    let game = spec_line(c, config, &GAME, &mut nums);
    let meet_game = game[0].1 <= DEGRADED_SPEC && game[1].1 <= DEGRADED_SPEC;
    let ok = meet_mpc && dec_violates && (!with_game || meet_game);
    let mut detail = format!(
        "J_x^s (spec ≤ {DEGRADED_SPEC}): {}; centralized/semi meet it: {}; decentralized MPC violates it: {}",
        fmt_spec(&mpc),
        yes(meet_mpc),
        yes(dec_violates)
    );
    let _ = write!(
        detail,
        ". Game{}: {}; centralized/semi meet it: {} (the thesis's own game-decentralized J_x^s is 0.13, within the spec)",
        if with_game { " (decides too)" } else { " (for information)" },
        fmt_spec(&game),
        yes(meet_game)
    );
    let mut all: Vec<&str> = MPC.to_vec();
    all.extend(GAME);
    detail.push_str(&c.diverged_note(config, &all));
    c.push(id, statement, Verdict::of(ok), detail, nums);
}

/// C8 (§4.5.1, Table 4.1): 5 % LOE without recovery; centralized and semi MPC meet J_x^s ≤ 0.2, decentralized
/// MPC violates it.
pub(super) fn c8_loe5(c: &mut Claims<'_>) {
    fault_spec_claim(
        c,
        "C8",
        "5 % LOE, no recovery: centralized and semi meet J_x^s ≤ 0.2, decentralized MPC violates it (Table 4.1)",
        LOE5,
        false,
    );
}

/// C9 (§4.5.1, Table 4.2): 20 % LOE with a 20 % FDI error; as C8, with accommodation.
pub(super) fn c9_loe20(c: &mut Claims<'_>) {
    fault_spec_claim(
        c,
        "C9",
        "20 % LOE, 20 % FDI error: centralized and semi accommodation meet the spec, decentralized MPC violates it (Table 4.2)",
        LOE20,
        false,
    );
}

/// C10 (§4.5.1 and §4.5.2, Tables 4.3 and 4.9): 40 % LOE with a 7 % FDI error; as C9, the games deciding too.
pub(super) fn c10_loe40(c: &mut Claims<'_>) {
    fault_spec_claim(
        c,
        "C10",
        "40 % LOE, 7 % FDI error: as C9, for MPC and games (Tables 4.3, 4.9; the thesis's text says the decentralized game violates the spec, its Table 4.9 gives 0.13 < 0.2)",
        LOE40,
        true,
    );
}

/// C11 (§4.5.1 and §4.5.2, Tables 4.4 and 4.10): with the FDI delay t_d = 2/4/6 s, J_total grows and J_x^s
/// stays the same, for semi MPC and the semi game.
pub(super) fn c11_fdi_delay(c: &mut Claims<'_>) {
    let mut nums = Nums::new();
    let mut parts = Vec::new();
    let mut ok = true;
    for scheme in ["mpc-semi", "game-semi"] {
        let (holds, part) = c11_scheme(c, scheme, &mut nums);
        ok &= holds;
        parts.push(part);
    }
    c.push(
        "C11",
        "FDI delay 2/4/6 s: J_total grows with t_d, J_x^s stays the same (Tables 4.4, 4.10)",
        Verdict::of(ok),
        parts.join("; "),
        nums,
    );
}

/// C11 for one scheme: whether it holds, and its part of the detail.
fn c11_scheme(c: &Claims<'_>, scheme: &str, nums: &mut Nums) -> (bool, String) {
    let tot: Vec<f64> = DELAYS.iter().map(|f| c.cost(f, scheme, Measure::Jtotal, nums)).collect();
    let xs: Vec<f64> = DELAYS.iter().map(|f| c.cost(f, scheme, Measure::JxS, nums)).collect();
    let grows = tot[0] < tot[1] && tot[1] < tot[2];
    let (lo, hi) = range(&xs);
    let same = hi.is_finite() && hi - lo <= 0.1 * hi;
    let (tlo, thi) = range(&tot);
    let identical = thi.is_finite() && thi - tlo <= 1e-9 * thi.abs();
    let note = if identical {
        " (the three runs are identical after t_f: the scheme does not act on the FDI report, so t_d has no effect)"
    } else {
        ""
    };
    let part = format!(
        "{scheme}: J_total t_d = 2/4/6 s: {} < {} < {}: {}; J_x^s {} / {} / {} the same (spread ≤ 10 %): {}{}{}",
        fc(tot[0]),
        fc(tot[1]),
        fc(tot[2]),
        yes(grows),
        fc(xs[0]),
        fc(xs[1]),
        fc(xs[2]),
        yes(same),
        note,
        c.diverged_note(LOE40_TD2, &[scheme])
    );
    (grows && same, part)
}

/// C12 (§4.5.1 and §4.5.2, the text of Tables 4.2, 4.3 and 4.9): the largest FDI error that still meets
/// J_x^s ≤ 0.2 is smaller for semi than for centralized, found by the FDI-error sweep (not run with `--quick`).
pub(super) fn c12_fdi_error_tolerance(c: &mut Claims<'_>, sweeps: &[Sweep], quick: bool) {
    let statement = "Largest FDI error meeting J_x^s ≤ 0.2 is smaller for semi than for centralized (thesis: 20 % vs 40 % at 20 % LOE, 7 % vs 13 % at 40 %; found by a sweep)";
    let mine: Vec<&Sweep> = sweeps.iter().filter(|s| s.plant == c.plant).collect();
    if quick || mine.is_empty() {
        let why = "not evaluated: the FDI-error sweep was skipped (--quick)";
        return c.push("C12", statement, Verdict::NotEvaluated, why.into(), Nums::new());
    }
    let mut nums = Nums::new();
    let mut parts = Vec::new();
    let mut missing = Vec::new();
    let mut ok = true;
    for (loe, cfg) in [(0.2, LOE20), (0.4, LOE40)] {
        for (family, cen, semi) in [("MPC", "mpc-centralized", "mpc-semi"), ("game", "game-centralized", "game-semi")] {
            let find = |s: &str| mine.iter().find(|w| w.config == cfg && w.scheme == s);
            let (Some(a), Some(b)) = (find(cen), find(semi)) else {
                // A pair without both sweeps decides nothing; the claim must not hold by omission.
                missing.push(format!("{}% LOE {family}", loe * 100.0));
                continue;
            };
            let ea = a.boundary.largest_pass();
            let eb = b.boundary.largest_pass();
            nums.insert(format!("{cen} ε_max ({}% LOE)", loe * 100.0), ea);
            nums.insert(format!("{semi} ε_max ({}% LOE)", loe * 100.0), eb);
            let smaller = matches!((ea, eb), (Some(x), Some(y)) if y < x) || (ea.is_some() && eb.is_none());
            ok &= smaller;
            parts.push(format!(
                "{}% LOE {family}: semi {} vs centralized {} (thesis {:.0} % vs {:.0} %): {}",
                loe * 100.0,
                describe(b),
                describe(a),
                b.thesis * 100.0,
                a.thesis * 100.0,
                yes(smaller)
            ));
        }
    }
    if missing.is_empty() {
        return c.push("C12", statement, Verdict::of(ok), parts.join("; "), nums);
    }
    let mut detail = format!("not evaluated: no sweep pair for {}", missing.join(", "));
    if !parts.is_empty() {
        let _ = write!(detail, "; {}", parts.join("; "));
    }
    c.push("C12", statement, Verdict::NotEvaluated, detail, nums);
}

/// C13 (§4.5.1 and §4.5.2, Tables 4.5, 4.6, 4.11, 4.12): with faults on agents 2, 4 (and 5), centralized and
/// semi, MPC and game, meet J_x^s ≤ 0.2.
pub(super) fn c13_multiple_faults(c: &mut Claims<'_>) {
    let mut nums = Nums::new();
    let schemes = ["mpc-centralized", "mpc-semi", "game-centralized", "game-semi"];
    let a = spec_line(c, MULTI_24, &schemes, &mut nums);
    let b = spec_line(c, MULTI_245, &schemes, &mut nums);
    let ok = a.iter().chain(&b).all(|(_, x)| *x <= DEGRADED_SPEC);
    let detail = format!(
        "J_x^s (spec ≤ {DEGRADED_SPEC}): faults on 2, 4: {}; faults on 2, 4, 5: {}{}{}",
        fmt_spec(&a),
        fmt_spec(&b),
        c.diverged_note(MULTI_24, &schemes),
        c.diverged_note(MULTI_245, &schemes)
    );
    c.push(
        "C13",
        "Multiple faulty agents: centralized and semi meet the spec (Tables 4.5, 4.6, 4.11, 4.12; the thesis's text says decentralized violates it, its Table 4.12 gives the decentralized game 0.13 < 0.2)",
        Verdict::of(ok),
        detail,
        nums,
    );
}

/// C14 (§4.5.3, Table 4.13): the cooperative accommodation's bargaining gives the faulty agents 2, 4, 5 lower
/// weights α than the healthy agents 1, 3.
pub(super) fn c14_bargaining_weights(c: &mut Claims<'_>, alpha: &AlphaOutcome) {
    let statement = "Cooperative accommodation with bargaining gives the faulty agents (2, 4, 5) lower α (Table 4.13)";
    let (chosen, source) = c14_alpha(c, alpha);
    let a = match &chosen {
        AlphaOutcome::Computed(a) => a,
        AlphaOutcome::Unavailable(why) => {
            let why = format!("not evaluated: α not reported ({why})");
            return c.push("C14", statement, Verdict::NotEvaluated, why, Nums::new());
        }
    };
    let mut nums = Nums::new();
    for (i, (x, t)) in a.iter().zip(thesis::ALPHA_4_13).enumerate() {
        nums.insert(format!("α_{} ours", i + 1), Some(*x));
        nums.insert(format!("α_{} thesis", i + 1), Some(t));
    }
    let weights = |agents: &[usize]| agents.iter().filter_map(|i| a.get(*i)).copied().collect::<Vec<f64>>();
    let healthy_min = range(&weights(&[0, 2])).0;
    let faulty_max = range(&weights(&[1, 3, 4])).1;
    let ok = a.len() == 5 && a.iter().all(|x| x.is_finite()) && faulty_max < healthy_min;
    let detail = format!(
        "α = [{}] (thesis [{}]); largest faulty-agent weight {} < smallest healthy weight {}: {} \
         (α is a property of the design; {source})",
        fmt_weights(a),
        fmt_weights(&thesis::ALPHA_4_13),
        fc(faulty_max),
        fc(healthy_min),
        yes(ok)
    );
    c.push("C14", statement, Verdict::of(ok), detail, nums);
}

/// C14's α and where it came from: the run's own (stats.units.alpha, re-bargained online after the FDI
/// reports) when it ran; the replayed design otherwise, and as a cross-check.
fn c14_alpha(c: &Claims<'_>, alpha: &AlphaOutcome) -> (AlphaOutcome, String) {
    let from_run = c.stats(MULTI_245, "game-cooperative").and_then(|s| s.units.alpha.clone());
    let replayed = match alpha {
        AlphaOutcome::Computed(a) => Some(a.clone()),
        AlphaOutcome::Unavailable(_) => None,
    };
    let source = match (&from_run, &replayed) {
        (Some(a), Some(b)) => format!(
            "as the game-cooperative run reported it (stats.units.alpha); the replayed design agrees: {}",
            yes(a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9))
        ),
        (Some(_), None) => "as the game-cooperative run reported it (stats.units.alpha)".to_string(),
        _ => "replayed: the scenario's FDI reports fed into the cooperative design".to_string(),
    };
    let chosen = match from_run.or(replayed) {
        Some(a) => AlphaOutcome::Computed(a),
        None => alpha.clone(),
    };
    (chosen, source)
}

/// Weights to four decimals, comma-separated.
fn fmt_weights(a: &[f64]) -> String {
    a.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", ")
}

/// C15 (the project's hypothesis on §4.3.2's performance index [4.37]): the index orders the semi game's
/// post-fault cost over t_d = 2/4/6 s (Table 4.10's runs) as the simulation does.
pub(super) fn c15_performance_index(c: &mut Claims<'_>) {
    let statement = "Project's hypothesis: the performance index [4.37] orders the post-fault cost over t_d = 2/4/6 s as the simulation does (the thesis derives the indices \"to have a measure of the impact\" of FDI imperfections, never evaluates them)";
    let mut nums = Nums::new();
    let scheme = "game-semi";
    let pred: Vec<Option<f64>> = DELAYS.iter().map(|f| c.run(f, scheme).and_then(|r| r.predicted_cost)).collect();
    if !pred.iter().all(Option::is_some) {
        let why = format!("not evaluated: {scheme} reported no predicted cost for one of the t_d = 2/4/6 s runs");
        return c.push("C15", statement, Verdict::NotEvaluated, why, nums);
    }
    let p: Vec<f64> = pred.iter().flatten().copied().collect();
    let sim: Vec<f64> = DELAYS.iter().map(|f| c.cost(f, scheme, Measure::Jtotal, &mut nums)).collect();
    for (f, v) in DELAYS.iter().zip(&p) {
        nums.insert(format!("{scheme} predicted ({})", short(f)), Some(*v));
    }
    let others = c15_other_games(c, &mut nums);
    // A non-finite prediction predicts nothing, and a diverged run (J_total = ∞) is a cost the finite
    // index did not predict: neither may let the claim hold through the comparisons below.
    let finite = p.iter().chain(&sim).all(|x| x.is_finite());
    let ok = finite && (p[0] < p[1]) == (sim[0] < sim[1]) && (p[1] < p[2]) == (sim[1] < sim[2]);
    let mut detail = format!(
        "{scheme} [4.37], summed over agents, t_d = 2/4/6 s: predicted {} / {} / {} vs simulated J_total {} / {} / {}: \
         growth agrees: {}. At 40 % LOE, t_d = 4 s: {}. The run-time index takes Γ := Γ̂ (an agent cannot know \
         its estimation error), so its growth with ε is not observable in a run; that part is checked \
         analytically in auv-agents (game::tests, C15)",
        fc(p[0]),
        fc(p[1]),
        fc(p[2]),
        fc(sim[0]),
        fc(sim[1]),
        fc(sim[2]),
        yes(ok),
        if others.is_empty() { "no other game scheme ran".to_string() } else { others.join(", ") }
    );
    for f in DELAYS {
        let note = c.diverged_note(f, &[scheme]);
        if !note.is_empty() {
            let _ = write!(detail, "; {}{note}", short(f));
        }
    }
    if !finite {
        detail.push_str("; a non-finite prediction or a diverged run does not bear the claim out");
    }
    c.push("C15", statement, Verdict::of(ok), detail, nums);
}

/// C15's information line: the other game schemes' index [4.37] at 40 % LOE, t_d = 4 s, beside their J_total.
fn c15_other_games(c: &Claims<'_>, nums: &mut Nums) -> Vec<String> {
    ["game-centralized", "game-cooperative", "game-decentralized"]
        .iter()
        .filter_map(|s| {
            let r = c.run(LOE40, s)?;
            let v = r.predicted_cost?;
            nums.insert(format!("{s} predicted ({})", short(LOE40)), Some(v));
            Some(format!("{s} {} (J_total {})", fc(v), fc(r.cost(Measure::Jtotal))))
        })
        .collect()
}
