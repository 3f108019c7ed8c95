use super::*;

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
        (d.replace("scheme = \"lqr\"", "scheme = \"warp-drive\""), "scenario.scheme"),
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
    assert_eq!((r.share_schedule, r.command_validity_steps), (ShareSchedule::Every(1), None));
    let r = with("profile = \"evologics-s2c-im\"\ncommand_validity = 1.0").unwrap();
    assert_eq!((r.share_schedule, r.command_validity_steps), (ShareSchedule::Every(20), Some(5)));
    // The frame that fits one turn: 0.8 s between turns at 4 s, 0.4 s at 2 s, less the 0.15 s preamble and
    // 8 m / 1500 m/s across the formation, at 720 bit/s: 58 B and 22 B; none below the 64 B payload limit on
    // ideal links or in TDMA slots.
    assert_eq!(r.share_turn_payload, Some(58));
    let r = with("profile = \"evologics-s2c-im\"\nshare_period = 2.0").unwrap();
    assert_eq!((r.share_schedule, r.share_turn_payload), (ShareSchedule::Every(10), Some(22)));
    assert_eq!(with("").unwrap().share_turn_payload, None);
    assert_eq!(with("profile = \"whoi-umodem-fsk\"").unwrap().share_turn_payload, None);
    let r = with("profile = \"whoi-umodem-fsk\"").unwrap();
    assert_eq!(r.share_schedule, ShareSchedule::Slots);
    let r = with("profile = \"whoi-umodem-fsk\"\nshare_period = 4.0").unwrap();
    assert_eq!(r.share_schedule, ShareSchedule::Every(20));
    let e = with("profile = \"evologics-s2c-im\"\nshare_period = \"slot\"").unwrap_err().to_string();
    assert!(e.contains("links.share_period") && e.contains("TDMA"), "{e}");
    let e = with("share_period = \"often\"").unwrap_err().to_string();
    assert!(e.contains("\"slot\""), "{e}");
    let r = with("trigger = { threshold = 0.05, heartbeat = 4.0 }").unwrap();
    let t = r.trigger.unwrap();
    assert_eq!((t.threshold, t.heartbeat_steps), (0.05, 20));
}
