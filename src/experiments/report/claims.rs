//! The claims C1–C15 (docs/thesis-claims.md), judged on the runs, and the cooperative game's bargaining weights.

use super::*;

pub(super) struct Claims<'a> {
    runs: &'a Runs,
    plant: PlantModel,
    out: Vec<ClaimResult>,
}

impl Claims<'_> {
    pub(super) fn run(&self, config: &str, scheme: &str) -> Option<&RunSummary> {
        self.runs.get(config, scheme, self.plant)
    }

    /// Our cost (∞ if diverged, missing or NaN) and its name for the numbers map.
    pub(super) fn cost(&self, config: &str, scheme: &str, m: Measure, nums: &mut BTreeMap<String, Option<f64>>) -> f64 {
        let run = self.run(config, scheme);
        let v = run.and_then(|r| r.value(m)).filter(|x| !x.is_nan());
        let short = config.trim_end_matches(".toml");
        nums.insert(format!("{scheme} {} ({short})", m.label()), v);
        v.unwrap_or(f64::INFINITY)
    }

    pub(super) fn push(
        &mut self,
        id: &'static str,
        statement: &'static str,
        verdict: Verdict,
        detail: String,
        numbers: Nums,
    ) {
        self.out.push(ClaimResult {
            id,
            source: ClaimSource::of(id),
            plant: self.plant,
            formulation: Formulation::Thesis,
            statement,
            verdict,
            detail,
            numbers,
        });
    }

    pub(super) fn diverged_note(&self, config: &str, schemes: &[&str]) -> String {
        let d: Vec<&str> =
            schemes.iter().copied().filter(|s| self.run(config, s).is_none_or(|r| !r.completed())).collect();
        if d.is_empty() { String::new() } else { format!(" (diverged, counted as ∞: {})", d.join(", ")) }
    }
}

pub(super) type Nums = BTreeMap<String, Option<f64>>;

pub(super) const MPC: [&str; 3] = ["mpc-centralized", "mpc-semi", "mpc-decentralized"];
pub(super) const GAME: [&str; 3] = ["game-centralized", "game-semi", "game-decentralized"];

pub(super) fn ordering_claim(
    c: &mut Claims<'_>,
    id: &'static str,
    statement: &'static str,
    family: &str,
    schemes: [&str; 3],
) {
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

pub(super) fn spec_line(c: &Claims<'_>, config: &str, schemes: &[&str], nums: &mut Nums) -> Vec<(String, f64)> {
    schemes.iter().map(|s| (s.to_string(), c.cost(config, s, Measure::JxS, nums))).collect()
}

pub(super) fn fmt_spec(v: &[(String, f64)]) -> String {
    v.iter().map(|(s, x)| format!("{s} {}", fc(*x))).collect::<Vec<_>>().join(", ")
}

/// C8–C10: centralized and semi meet J_x^s ≤ 0.2, decentralized MPC violates it.
pub(super) fn fault_spec_claim(
    c: &mut Claims<'_>,
    id: &'static str,
    statement: &'static str,
    config: &str,
    with_game: bool,
) {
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

pub(super) fn yes(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

pub(super) fn evaluate_claims(
    runs: &Runs,
    plant: PlantModel,
    sweeps: &[Sweep],
    quick: bool,
    alpha: &AlphaOutcome,
) -> Vec<ClaimResult> {
    let mut c = Claims { runs, plant, out: Vec::new() };
    ordering_claim(&mut c, "C1", "MPC: J_x and J_x̃ order centralized < semi < decentralized (Table 3.6)", "MPC", MPC);

    {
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

    {
        let mut nums = Nums::new();
        let v = spec_line(&c, NOMINAL, &MPC, &mut nums);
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

    ordering_claim(
        &mut c,
        "C4",
        "Game: J_x and J_x̃ order centralized < semi < decentralized (Table 3.7)",
        "game",
        GAME,
    );

    {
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

    {
        let mut nums = Nums::new();
        let (nc, co) = ("game-centralized", "game-cooperative");
        let xt = (c.cost(NOMINAL, nc, Measure::Jxt, &mut nums), c.cost(NOMINAL, co, Measure::Jxt, &mut nums));
        let tot = (c.cost(NOMINAL, nc, Measure::Jtotal, &mut nums), c.cost(NOMINAL, co, Measure::Jtotal, &mut nums));
        let x = (c.cost(NOMINAL, nc, Measure::Jx, &mut nums), c.cost(NOMINAL, co, Measure::Jx, &mut nums));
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

    {
        let mut nums = Nums::new();
        // The median is robust to the preemption a shared machine adds to single steps; the mean is printed too.
        let median = |scheme: &str| c.run(NOMINAL, scheme).and_then(|r| r.stats.as_ref()).map(|s| s.t_solve_median);
        let mean = |scheme: &str| c.run(NOMINAL, scheme).and_then(|r| r.value(Measure::TSolve));
        let (tc, ts) = (median(MPC[0]), median(MPC[1]));
        let (mc, ms) = (mean(MPC[0]), mean(MPC[1]));
        nums.insert("mpc-centralized t_solve median [s]".into(), tc);
        nums.insert("mpc-semi t_solve median [s] (one agent)".into(), ts);
        nums.insert("mpc-centralized t_solve mean [s]".into(), mc);
        nums.insert("mpc-semi t_solve mean [s] (one agent)".into(), ms);
        match (tc, ts) {
            (Some(tc), Some(ts)) if ts > 0.0 => {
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
                c.push(
                    "C7",
                    "Semi MPC has lower computation loads than centralized (≥ 2× faster per step: the project's threshold)",
                    Verdict::of(ratio >= 2.0),
                    detail,
                    nums,
                );
            }
            _ => c.push(
                "C7",
                "Semi MPC has lower computation loads than centralized (≥ 2× faster per step: the project's threshold)",
                Verdict::NotEvaluated,
                "not evaluated: no solve times (a run failed to start)".into(),
                nums,
            ),
        }
    }

    fault_spec_claim(
        &mut c,
        "C8",
        "5 % LOE, no recovery: centralized and semi meet J_x^s ≤ 0.2, decentralized MPC violates it (Table 4.1)",
        LOE5,
        false,
    );
    fault_spec_claim(
        &mut c,
        "C9",
        "20 % LOE, 20 % FDI error: centralized and semi accommodation meet the spec, decentralized MPC violates it (Table 4.2)",
        LOE20,
        false,
    );
    fault_spec_claim(
        &mut c,
        "C10",
        "40 % LOE, 7 % FDI error: as C9, for MPC and games (Tables 4.3, 4.9; the thesis's text says the decentralized game violates the spec, its Table 4.9 gives 0.13 < 0.2)",
        LOE40,
        true,
    );

    {
        let mut nums = Nums::new();
        let mut parts = Vec::new();
        let mut ok = true;
        for scheme in ["mpc-semi", "game-semi"] {
            let cfgs = [LOE40_TD2, LOE40, LOE40_TD6];
            let tot: Vec<f64> = cfgs.iter().map(|f| c.cost(f, scheme, Measure::Jtotal, &mut nums)).collect();
            let xs: Vec<f64> = cfgs.iter().map(|f| c.cost(f, scheme, Measure::JxS, &mut nums)).collect();
            let grows = tot[0] < tot[1] && tot[1] < tot[2];
            let (lo, hi) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
            let same = hi.is_finite() && hi - lo <= 0.1 * hi;
            ok &= grows && same;
            let (tlo, thi) = tot.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
            let identical = thi.is_finite() && thi - tlo <= 1e-9 * thi.abs();
            let note = if identical {
                " (the three runs are identical after t_f: the scheme does not act on the FDI report, so t_d has no effect)"
            } else {
                ""
            };
            parts.push(format!(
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
            ));
        }
        c.push(
            "C11",
            "FDI delay 2/4/6 s: J_total grows with t_d, J_x^s stays the same (Tables 4.4, 4.10)",
            Verdict::of(ok),
            parts.join("; "),
            nums,
        );
    }

    {
        let statement = "Largest FDI error meeting J_x^s ≤ 0.2 is smaller for semi than for centralized (thesis: 20 % vs 40 % at 20 % LOE, 7 % vs 13 % at 40 %; found by a sweep)";
        let mine: Vec<&Sweep> = sweeps.iter().filter(|s| s.plant == plant).collect();
        if quick || mine.is_empty() {
            c.push(
                "C12",
                statement,
                Verdict::NotEvaluated,
                "not evaluated: the FDI-error sweep was skipped (--quick)".into(),
                Nums::new(),
            );
        } else {
            let mut nums = Nums::new();
            let mut parts = Vec::new();
            let mut missing = Vec::new();
            let mut ok = true;
            for (loe, cfg) in [(0.2, LOE20), (0.4, LOE40)] {
                for (family, cen, semi) in
                    [("MPC", "mpc-centralized", "mpc-semi"), ("game", "game-centralized", "game-semi")]
                {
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
                c.push("C12", statement, Verdict::of(ok), parts.join("; "), nums);
            } else {
                let mut detail = format!("not evaluated: no sweep pair for {}", missing.join(", "));
                if !parts.is_empty() {
                    let _ = write!(detail, "; {}", parts.join("; "));
                }
                c.push("C12", statement, Verdict::NotEvaluated, detail, nums);
            }
        }
    }

    {
        let mut nums = Nums::new();
        let schemes = ["mpc-centralized", "mpc-semi", "game-centralized", "game-semi"];
        let a = spec_line(&c, MULTI_24, &schemes, &mut nums);
        let b = spec_line(&c, MULTI_245, &schemes, &mut nums);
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

    {
        let statement =
            "Cooperative accommodation with bargaining gives the faulty agents (2, 4, 5) lower α (Table 4.13)";
        // The run's own α (stats.units.alpha, re-bargained online after the FDI reports) when it ran; the replayed
        // design otherwise, and as a cross-check.
        let from_run =
            c.run(MULTI_245, "game-cooperative").and_then(|r| r.stats.as_ref()).and_then(|s| s.units.alpha.clone());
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
        match &chosen {
            AlphaOutcome::Computed(a) => {
                let mut nums = Nums::new();
                for (i, (x, t)) in a.iter().zip(thesis::ALPHA_4_13).enumerate() {
                    nums.insert(format!("α_{} ours", i + 1), Some(*x));
                    nums.insert(format!("α_{} thesis", i + 1), Some(t));
                }
                let healthy_min = [0usize, 2].iter().filter_map(|i| a.get(*i)).copied().fold(f64::INFINITY, f64::min);
                let faulty_max =
                    [1usize, 3, 4].iter().filter_map(|i| a.get(*i)).copied().fold(f64::NEG_INFINITY, f64::max);
                let ok = a.len() == 5 && a.iter().all(|x| x.is_finite()) && faulty_max < healthy_min;
                let detail = format!(
                    "α = [{}] (thesis [{}]); largest faulty-agent weight {} < smallest healthy weight {}: {} \
                     (α is a property of the design; {source})",
                    a.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", "),
                    thesis::ALPHA_4_13.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", "),
                    fc(faulty_max),
                    fc(healthy_min),
                    yes(ok)
                );
                c.push("C14", statement, Verdict::of(ok), detail, nums);
            }
            AlphaOutcome::Unavailable(why) => c.push(
                "C14",
                statement,
                Verdict::NotEvaluated,
                format!("not evaluated: α not reported ({why})"),
                Nums::new(),
            ),
        }
    }

    {
        let statement = "Project's hypothesis: the performance index [4.37] orders the post-fault cost over t_d = 2/4/6 s as the simulation does (the thesis derives the indices \"to have a measure of the impact\" of FDI imperfections, never evaluates them)";
        let mut nums = Nums::new();
        let cfgs = [LOE40_TD2, LOE40, LOE40_TD6];
        let scheme = "game-semi";
        let pred: Vec<Option<f64>> = cfgs.iter().map(|f| c.run(f, scheme).and_then(|r| r.predicted_cost)).collect();
        if pred.iter().all(Option::is_some) {
            let p: Vec<f64> = pred.iter().flatten().copied().collect();
            let sim: Vec<f64> = cfgs.iter().map(|f| c.cost(f, scheme, Measure::Jtotal, &mut nums)).collect();
            for (f, v) in cfgs.iter().zip(&p) {
                nums.insert(format!("{scheme} predicted ({})", f.trim_end_matches(".toml")), Some(*v));
            }
            let others: Vec<String> = ["game-centralized", "game-cooperative", "game-decentralized"]
                .iter()
                .filter_map(|s| {
                    let r = c.run(LOE40, s)?;
                    let v = r.predicted_cost?;
                    nums.insert(format!("{s} predicted ({})", LOE40.trim_end_matches(".toml")), Some(v));
                    Some(format!("{s} {} (J_total {})", fc(v), fc(r.cost(Measure::Jtotal))))
                })
                .collect();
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
            for f in cfgs {
                let note = c.diverged_note(f, &[scheme]);
                if !note.is_empty() {
                    let _ = write!(detail, "; {}{note}", f.trim_end_matches(".toml"));
                }
            }
            if !finite {
                detail.push_str("; a non-finite prediction or a diverged run does not bear the claim out");
            }
            c.push("C15", statement, Verdict::of(ok), detail, nums);
        } else {
            c.push(
                "C15",
                statement,
                Verdict::NotEvaluated,
                format!("not evaluated: {scheme} reported no predicted cost for one of the t_d = 2/4/6 s runs"),
                nums,
            );
        }
    }
    c.out
}

/// C14's figure: the cooperative design's α, or why it is not available.
#[derive(Debug, Clone)]
pub enum AlphaOutcome {
    /// α.
    Computed(Vec<f64>),
    /// Why not.
    Unavailable(String),
}

/// Hook for C14: the cooperative centralized design's bargaining weights α after the FDI reports of the Table
/// 4.13 scenario (40 / 20 / 40 % LOE on 2, 4, 5, 7 % error), by replaying the scenario's FDI reports into a
/// stand-alone cooperative design (C14 prefers the run's own `stats.units.alpha` and cross-checks the two).
pub fn cooperative_alpha() -> AlphaOutcome {
    let key = RunKey {
        config: MULTI_245,
        scheme: SchemeKind::GameCooperative,
        plant: PlantModel::Nonlinear,
        fdi_error: None,
        estimated: false,
        formulation: Formulation::Thesis,
    };
    let r = match resolve(&key) {
        Ok(r) => r,
        Err(e) => return AlphaOutcome::Unavailable(e.to_string()),
    };
    let mut design = match GameCentral::new(&r.design, Mode::Cooperative) {
        Ok(d) => d,
        Err(e) => return AlphaOutcome::Unavailable(format!("cooperative design: {e}")),
    };
    let fdi = r.fdi_emulator();
    for rep in fdi.reports() {
        let Some(vehicle) = r.ids.get(rep.vehicle).copied() else { continue };
        if let Err(e) = design.on_fault_estimate(&FaultEstimate {
            vehicle,
            gamma_hat: rep.gamma_hat,
            delay: Some(r.scenario.fdi.delay),
        }) {
            return AlphaOutcome::Unavailable(format!("cooperative redesign: {e}"));
        }
    }
    match design.alpha() {
        Some(a) => AlphaOutcome::Computed(a.to_vec()),
        None => AlphaOutcome::Unavailable("the cooperative design has no bargaining weights".into()),
    }
}
