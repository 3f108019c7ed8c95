use super::*;
use crate::schedule::ShareSchedule;

#[test]
fn the_embedded_default_resolves() {
    let r = Scenario::parse(DEFAULT_SCENARIO).unwrap().resolve(None).unwrap();
    assert_eq!(r.ids.len(), 5);
    assert_eq!(r.steps, 200);
    assert_eq!(r.design.graph.neighbours(0), vec![1, 4]);
}

#[test]
fn a_three_hour_mission_is_accepted_and_the_bound_is_where_it_says() {
    let hours = |h: f64| {
        DEFAULT_SCENARIO
            .replace("duration = 40.0", &format!("duration = {:?}", h * 3600.0))
            .replace("window = [0.0, 40.0]", &format!("window = [0.0, {:?}]", h * 3600.0))
    };
    let r = Scenario::parse(&hours(3.0)).unwrap().resolve(None).unwrap();
    assert_eq!(r.steps, 54_000);
    // 5 vehicles at 0.2 s: 2e7 vehicle-steps is 800 000 s ≈ 222 h.
    assert!(Scenario::parse(&hours(222.0)).unwrap().resolve(None).is_ok());
    let e = Scenario::parse(&hours(223.0)).unwrap().resolve(None).unwrap_err();
    assert!(e.to_string().contains("vehicle-steps"), "{e}");
}

fn rejected(text: &str) -> ConfigError {
    match Scenario::parse(text) {
        Err(e) => e,
        Ok(s) => s.resolve(None).expect_err("config should have been rejected"),
    }
}

#[test]
fn broken_configs_name_the_field() {
    let d = DEFAULT_SCENARIO;
    let lqr = "[control.lqr]\nq = [1e5, 1e5, 1e5]\nr = [1.0, 1.0, 1.0]";
    let cases = [
        (d.replace("ts = 0.2", "ts = -0.2"), "model.ts"),
        (d.replace("scheme = \"mpc-semi\"", "scheme = \"warp-drive\""), "scenario.scheme"),
        (d.replace("id = 5", "id = 4"), "team.vehicles[4].id"),
        (
            d.replace("leader_gains = [1.0, 1.0, 1.0, 1.0, 1.0]", "leader_gains = [0.0, 0.0, 0.0, 0.0, 0.0]"),
            "team.leader_gains",
        ),
        (d.replace("leader_gains = [1.0, 1.0, 1.0, 1.0, 1.0]", "leader_gains = [1.0, 1.0]"), "team.leader_gains"),
        (d.replace("offset = [0.0, 4.0, 0.0]", "offset = [0.0, 5.0, 0.0]"), "formation.pairs"),
        (d.replace("topology = \"ring\"", "topology = { edges = [[1, 2], [3, 4], [4, 5]] }"), "team.topology"),
        (d.replace(lqr, "[control.lqr]\nq = [1e5, 1e5, 1e5]\nr = [1.0, -1.0, 1.0]"), "control.lqr.r"),
        (d.replace("substeps = 10", "substeps = 2"), "plant.substeps"),
        (d.replace("duration = 40.0", "duration = 10.0"), "metrics.window"),
        (d.replace("id = 3", "id = 0"), "line"),
        (format!("{d}\n[bogus]\nx = 1\n"), "line"),
        (d.replace("[metrics]", "[links]\nshare_period = 0.3\n\n[metrics]"), "links.share_period"),
        (
            d.replace("[metrics]", "[links]\ntrigger = { threshold = 0.0, heartbeat = 4.0 }\n\n[metrics]"),
            "links.trigger.threshold",
        ),
        (
            d.replace("[metrics]", "[links]\ntrigger = { threshold = 0.1, heartbeat = 0.1 }\n\n[metrics]"),
            "links.trigger.heartbeat",
        ),
        (d.replace("[metrics]", "[links]\ntrigger = { threshold = 0.1 }\n\n[metrics]"), "line"),
        (format!("{d}\n[[faults]]\nvehicle = 9\naxis = \"x\"\nt_f = 1.0\nkind = \"float\"\n"), "faults[0].vehicle"),
        (format!("{d}\n[[faults]]\nvehicle = 2\naxis = \"x\"\nt_f = 1.0\nkind = \"loe\"\n"), "faults[0].loss"),
        (format!("{d}\n[[faults]]\nvehicle = 2\naxis = \"x\"\nt_f = 1.0\nkind = \"loe\"\nloss = 1.5\n"), "faults[0]"),
        (format!("{d}\n[fdi]\nerror = 2.0\n"), "fdi.error"),
        (format!("{d}\n[fdi]\nerror_model = \"guess\"\n"), "line"),
        (
            format!(
                "{d}\n[[faults]]\nvehicle = 2\naxis = \"x\"\nt_f = 1.0\nkind = \"loe\"\nloss = 0.2\nfdi_error = -1.0\n"
            ),
            "faults[0].fdi_error",
        ),
        (d.replace("duration = 40.0", "duration = 1e300"), "scenario.duration"),
        (d.replace("duration = 40.0", "duration = 9e5"), "scenario.duration"),
    ];
    for (text, field) in cases {
        assert_ne!(text, d, "the edit for {field} did not apply");
        let e = rejected(&text);
        assert!(e.field.starts_with(field), "expected field {field}, got {e}");
        assert!(!e.to_string().contains('\n'));
    }
}

/// The thesis's Scenario 5 as shipped: each fault carries its own FDI error (7 / 20 / 7 %), read
/// loss-relative by default, and the emulated FDI reports Γ̂ = 1 − (1 − Γ)(1 − e) per vehicle.
#[test]
fn per_fault_fdi_errors_reach_the_emulated_fdi() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/thesis/ch4-multi-2-4-5.toml"))
        .unwrap();
    let r = Scenario::parse(&text).unwrap().resolve(None).unwrap();
    assert_eq!(r.scenario.fdi.error_model, auv_agents::fdi::ErrorModel::LossRelative);
    assert_eq!(r.fdi_errors, vec![0.07, 0.2, 0.07]);
    let fdi = r.fdi_emulator();
    let got: Vec<(usize, f64)> = fdi.reports().iter().map(|p| (p.vehicle, p.gamma_hat[0])).collect();
    let want = [(1, 1.0 - 0.4 * 0.93), (3, 1.0 - 0.2 * 0.8), (4, 1.0 - 0.4 * 0.93)];
    assert_eq!(got.len(), 3, "{got:?}");
    for ((v, g), (wv, wg)) in got.iter().zip(want) {
        assert_eq!(*v, wv);
        assert!((g - wg).abs() < 1e-12, "vehicle {v}: Γ̂ {g} ≠ {wg}");
    }
    // Without the per-fault entry every fault takes [fdi] error; another reading changes Γ̂.
    let text = text
        .replace("fdi_error = 0.2", "")
        .replace("error_model = \"loss-relative\"", "error_model = \"gamma-relative\"");
    let r = Scenario::parse(&text).unwrap().resolve(None).unwrap();
    assert_eq!(r.fdi_errors, vec![0.07; 3]);
    assert!((r.fdi_emulator().reports()[1].gamma_hat[0] - 0.8 * 1.07).abs() < 1e-12);
}

/// The share schedule: the scenario's `links.share_period`, else the profile's documented one, else every
/// step; `"slot"` needs a TDMA profile.
#[test]
fn the_share_schedule_comes_from_the_scenario_or_the_profile() {
    let with = |links: &str| {
        let text = DEFAULT_SCENARIO.replace("[metrics]", &format!("[links]\n{links}\n\n[metrics]"));
        Scenario::parse(&text).and_then(|s| s.resolve(None))
    };
    let r = with("").unwrap();
    assert_eq!((r.links.schedule(), r.links.command_validity_steps), (ShareSchedule::Every(1), None));
    let r = with("profile = \"evologics-s2c-im\"\ncommand_validity = 1.0").unwrap();
    assert_eq!((r.links.schedule(), r.links.command_validity_steps), (ShareSchedule::Every(20), Some(5)));
    // The frame that fits one turn: 0.8 s between turns at 4 s, 0.4 s at 2 s, less the 0.15 s preamble and
    // 8 m / 1500 m/s across the formation, at 720 bit/s: 58 B and 22 B; none below the 64 B payload limit on
    // ideal links or in TDMA slots.
    assert_eq!(r.links.turn_payload, Some(58));
    let r = with("profile = \"evologics-s2c-im\"\nshare_period = 2.0").unwrap();
    assert_eq!((r.links.schedule(), r.links.turn_payload), (ShareSchedule::Every(10), Some(22)));
    assert_eq!(with("").unwrap().links.turn_payload, None);
    assert_eq!(with("profile = \"whoi-umodem-fsk\"").unwrap().links.turn_payload, None);
    let r = with("profile = \"whoi-umodem-fsk\"").unwrap();
    assert_eq!(r.links.schedule(), ShareSchedule::Slots);
    let r = with("profile = \"whoi-umodem-fsk\"\nshare_period = 4.0").unwrap();
    assert_eq!(r.links.schedule(), ShareSchedule::Every(20));
    let e = with("profile = \"evologics-s2c-im\"\nshare_period = \"slot\"").unwrap_err().to_string();
    assert!(e.contains("links.share_period") && e.contains("TDMA"), "{e}");
    let e = with("share_period = \"often\"").unwrap_err().to_string();
    assert!(e.contains("\"slot\""), "{e}");
    let r = with("trigger = { threshold = 0.05, heartbeat = 4.0 }").unwrap();
    let t = r.links.trigger.unwrap();
    assert_eq!((t.threshold, t.heartbeat_steps), (0.05, 20));
}

/// A scratch directory of this test process (removed by the caller's last line, left on failure to look at).
fn extends_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("auvtb-extends-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A file that extends the thesis's scenario states only what differs, and resolves to the same scenario
/// with those keys changed (a chain of two, the base in another directory, relative paths).
#[test]
fn extends_lays_a_file_over_its_base_and_chains() {
    let d = extends_dir("chain");
    std::fs::create_dir_all(d.join("thesis")).unwrap();
    std::fs::write(d.join("thesis/base.toml"), DEFAULT_SCENARIO).unwrap();
    std::fs::write(d.join("mid.toml"), "extends = \"thesis/base.toml\"\n[scenario]\nname = \"mid\"\nseed = 7\n")
        .unwrap();
    std::fs::create_dir_all(d.join("mine")).unwrap();
    std::fs::write(
        d.join("mine/top.toml"),
        "extends = \"../mid.toml\"\n[scenario]\nname = \"top\"\n[team]\nleader_gains = [1, 0, 0, 0, 0]\n[control]\nformulation = \"robust\"\n",
    )
    .unwrap();
    let top = Scenario::load(&d.join("mine/top.toml")).unwrap();
    let mut want = Scenario::parse(DEFAULT_SCENARIO).unwrap();
    want.scenario.name = "top".into();
    want.scenario.seed = 7;
    want.team.leader_gains = vec![1.0, 0.0, 0.0, 0.0, 0.0];
    want.control.formulation = auv_agents::Formulation::Robust;
    assert_eq!(top, want);
    // The flattened text is the same scenario (the sweep edits it as a table).
    let text = Scenario::load_text(&d.join("mine/top.toml")).unwrap();
    assert!(!text.contains("extends"), "{text}");
    assert_eq!(Scenario::parse(&text).unwrap(), want);
    // A file without `extends` is read as it is, line numbers in its errors.
    std::fs::write(d.join("bad.toml"), "[scenario]\nname = \"x\"\nduration = 1.0\nbogus = 1\n").unwrap();
    let e = Scenario::load(&d.join("bad.toml")).unwrap_err();
    assert_eq!(e.field, "line 4", "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

/// A cycle is refused with the chain named; a missing base names the file and the rule for paths; a
/// non-string `extends` says what to write; a file that misses a required section says which and how.
#[test]
fn extends_refuses_cycles_missing_bases_and_bad_values() {
    let d = extends_dir("refuse");
    std::fs::write(d.join("a.toml"), "extends = \"b.toml\"\n").unwrap();
    std::fs::write(d.join("b.toml"), "extends = \"c.toml\"\n").unwrap();
    std::fs::write(d.join("c.toml"), "extends = \"a.toml\"\n").unwrap();
    let e = Scenario::load(&d.join("a.toml")).unwrap_err().to_string();
    assert!(e.starts_with("extends: the chain comes back"), "{e}");
    let [a, b, c] =
        ["a", "b", "c"].map(|n| std::fs::canonicalize(d.join(format!("{n}.toml"))).unwrap().display().to_string());
    assert!(e.contains(&format!("{a} → {b} → {c} → {a}")), "{e}");
    std::fs::write(d.join("self.toml"), "extends = \"self.toml\"\n").unwrap();
    assert!(Scenario::load(&d.join("self.toml")).unwrap_err().to_string().contains("comes back"));

    std::fs::write(d.join("orphan.toml"), "extends = \"nowhere/base.toml\"\n").unwrap();
    let e = Scenario::load(&d.join("orphan.toml")).unwrap_err();
    assert!(e.field.ends_with("orphan.toml: extends"), "{e}");
    assert!(
        e.message.contains("nowhere/base.toml does not exist") && e.message.contains("relative to the file"),
        "{e}"
    );

    std::fs::write(d.join("number.toml"), "extends = 3\n").unwrap();
    let e = Scenario::load(&d.join("number.toml")).unwrap_err();
    assert!(e.message.contains("must be a path string"), "{e}");

    let e = Scenario::parse("[scenario]\nname = \"x\"\nduration = 1.0\n").unwrap_err();
    assert!(e.message.contains("missing field `team`") && e.message.contains("extends = \"PATH\""), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

/// The shipped example of a team of one's own extends the shipped base, runs the robust formulation with no
/// [control] section, and has nothing to warn about; the same team in the thesis formulation is warned of.
#[test]
fn the_shipped_seven_vehicle_team_extends_the_base_and_runs_robust() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/teams");
    let sc = Scenario::load(&root.join("seven-line.toml")).unwrap();
    assert_eq!(sc.team.vehicles.len(), 7);
    assert_eq!(sc.vehicle, Scenario::parse(DEFAULT_SCENARIO).unwrap().vehicle, "the thesis's AUV from the base");
    let r = sc.clone().resolve(None).unwrap();
    assert_eq!(r.design.control.formulation_report().label, "robust");
    assert!(r.warnings().is_empty(), "{:?}", r.warnings());
    let mut thesis = sc;
    thesis.control.formulation = auv_agents::Formulation::Thesis;
    let w = thesis.resolve(None).unwrap().warnings();
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        w[0].contains("vehicle(s) 1, 2, 3, 5, 6, 7 unpinned") && w[0].contains("control.formulation = \"thesis\""),
        "{w:?}"
    );
}

/// `formulation` takes the two names only, and the error names the field.
#[test]
fn a_bad_formulation_is_refused_with_the_field_named() {
    let e = Scenario::parse(
        &format!("{DEFAULT_SCENARIO}\n").replace("formulation = \"thesis\"", "formulation = \"offset-free\""),
    )
    .unwrap_err();
    assert!(e.message.contains("unknown variant `offset-free`") && e.message.contains("robust"), "{e}");
}

/// The thesis's single-leader file warns (it is the thesis's formulation with unpinned vehicles); its
/// all-pinned sibling does not; the oracle lqr uses no graph and never warns.
#[test]
fn the_thesis_formulation_warns_only_where_vehicles_are_unpinned() {
    let single = include_str!("../../../configs/thesis/ch3-single-leader.toml");
    let w = Scenario::parse(single).unwrap().resolve(Some(SchemeKind::MpcSemi)).unwrap().warnings();
    assert_eq!(w.len(), 1);
    assert!(w[0].contains("offset-free tracking and the leader observer off"), "{w:?}");
    assert!(Scenario::parse(single).unwrap().resolve(Some(SchemeKind::Lqr)).unwrap().warnings().is_empty());
    assert!(Scenario::parse(DEFAULT_SCENARIO).unwrap().resolve(None).unwrap().warnings().is_empty());
    let mut one_off = Scenario::parse(single).unwrap();
    one_off.control.formulation = auv_agents::Formulation::Robust;
    one_off.control.leader_observer.enabled = Some(false);
    let w = one_off.resolve(Some(SchemeKind::MpcSemi)).unwrap().warnings();
    assert!(
        w.len() == 1 && w[0].contains(" the leader observer off") && !w[0].contains("offset-free tracking"),
        "{w:?}"
    );
}

#[test]
fn formation_scale_multiplies_offsets_and_positions_and_refuses_what_is_not_a_factor() {
    let plain = Scenario::parse(DEFAULT_SCENARIO).unwrap().resolve(None).unwrap();
    let scaled = |k: &str| DEFAULT_SCENARIO.replacen("[formation]", &format!("[formation]\nscale = {k}"), 1);
    let twice = Scenario::parse(&scaled("2.0")).unwrap().resolve(None).unwrap();
    for (i, (a, b)) in plain.initial.iter().zip(&twice.initial).enumerate() {
        assert_eq!((b[0], b[1]), (2.0 * a[0], 2.0 * a[1]), "vehicle {i}: positions doubled");
        assert_eq!(&b.as_slice()[2..], &a.as_slice()[2..], "vehicle {i}: heading and velocities kept");
    }
    for (a, b) in plain.design.formation.offsets().iter().zip(twice.design.formation.offsets()) {
        assert_eq!((b.x, b.y, b.z), (2.0 * a.x, 2.0 * a.y, a.z));
    }
    assert_eq!(Scenario::parse(&scaled("1.0")).unwrap().resolve(None).unwrap().initial, plain.initial);
    for k in ["0.0", "-1.0", "nan", "inf"] {
        let e = rejected(&scaled(k)).to_string();
        assert!(e.contains("formation.scale") && e.contains("factor > 0"), "{k}: {e}");
    }
}

#[test]
fn links_physics_turns_the_profiles_physical_layer_on_or_off() {
    let spacing = include_str!("../../../configs/experiments/links-spacing.toml");
    let on = Scenario::parse(spacing).unwrap().resolve(None).unwrap();
    assert!(on.links.profile.physical().is_some(), "the spacing experiment has the layer on");
    let off = Scenario::parse(&spacing.replace("physics = true", "physics = false")).unwrap().resolve(None).unwrap();
    assert!(off.links.profile.physical().is_none());
    let shipped = Scenario::parse(&spacing.replace("physics = true", "")).unwrap().resolve(None).unwrap();
    assert!(shipped.links.profile.physical().is_none(), "absent: as the profile says (off)");
    let e = rejected(&spacing.replace("profile = \"evologics-s2c-im\"", "profile = \"ideal\"")).to_string();
    assert!(e.contains("links.physics") && e.contains("no [physics] section"), "{e}");
}

/// `[fdi] mode` takes its three names only; the estimator's and detector's tuning is range-checked with the
/// field named; the default stays the emulated FDI.
#[test]
fn fdi_mode_and_tuning_are_validated_with_the_field_named() {
    let with = |fdi: &str| format!("{DEFAULT_SCENARIO}\n[fdi]\n{fdi}\n");
    assert_eq!(Scenario::parse(DEFAULT_SCENARIO).unwrap().fdi.mode, auv_agents::fdi::FdiMode::Emulated);
    let e = Scenario::parse(&with("mode = \"oracle\"")).unwrap_err();
    assert!(e.message.contains("unknown variant `oracle`") && e.message.contains("estimated"), "{e}");
    for (fdi, field) in [
        ("mode = \"estimated\"\ndetector = { threshold = 0.0 }", "fdi.detector.threshold"),
        ("mode = \"estimated\"\ndetector = { threshold = 1.0 }", "fdi.detector.threshold"),
        ("mode = \"estimated\"\ndetector = { threshold = 0.1, hysteresis = 0.1 }", "fdi.detector.hysteresis"),
        ("mode = \"estimated\"\nestimator = { forgetting = 0.0 }", "fdi.estimator.forgetting"),
        ("mode = \"estimated\"\nestimator = { forgetting = 1.5 }", "fdi.estimator.forgetting"),
        ("mode = \"estimated\"\nestimator = { current_forgetting = -0.1 }", "fdi.estimator.current_forgetting"),
        ("mode = \"estimated\"\nestimator = { excitation = 1.0 }", "fdi.estimator.excitation"),
    ] {
        let e = rejected(&with(fdi));
        assert_eq!(e.field, field, "{fdi}: {e}");
    }
    let sc = Scenario::parse(&with("mode = \"estimated\"\nestimator = { forgetting = 1.0 }")).unwrap();
    assert_eq!(sc.fdi.mode, auv_agents::fdi::FdiMode::Estimated);
    assert!(sc.resolve(None).is_ok(), "μ = 1 (no forgetting) is allowed");
    let e = Scenario::parse(&with("mode = \"estimated\"\nestimator = { forget = 0.9 }")).unwrap_err();
    assert!(e.message.contains("forget"), "{e}");
}
