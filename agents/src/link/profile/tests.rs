use super::*;

fn base() -> &'static str {
    "name = \"t\"\nmax_payload = 64\nairtime = { preamble_s = 0.15, bitrate_bps = 720.0 }\n"
}

#[test]
fn airtime_formula_and_table() {
    let p = LinkProfile::from_toml_str(base()).unwrap();
    // 0.15 s + 64·8/720 s.
    assert!((p.airtime.of(64).unwrap() - (0.15 + 512.0 / 720.0)).abs() < 1e-12);
    assert!((p.airtime.of(0).unwrap() - 0.15).abs() < 1e-12);
    let t = LinkProfile::from_toml_str(
        "name = \"t\"\nairtime = { table = [{ bytes = 8, seconds = 1.0 }, { bytes = 32, seconds = 3.2 }] }\n",
    )
    .unwrap();
    assert_eq!(t.airtime.of(1), Some(1.0));
    assert_eq!(t.airtime.of(8), Some(1.0));
    assert_eq!(t.airtime.of(9), Some(3.2));
    assert_eq!(t.airtime.of(33), None);
    assert_eq!(t.payload_limit(), Some(32));
    assert_eq!(LinkProfile::ideal().airtime.of(10_000), Some(0.0));
}

fn field_of(text: &str) -> String {
    match LinkProfile::from_toml_str(text) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => e.field,
    }
}

#[test]
fn errors_name_the_field() {
    let b = base();
    assert_eq!(field_of(&format!("{b}processing_s = -1.0\n")), "processing_s");
    assert_eq!(field_of(&format!("{b}sound_speed_mps = 0.0\n")), "sound_speed_mps");
    assert_eq!(field_of(&format!("{b}range_m = nan\n")), "range_m");
    assert_eq!(field_of(&format!("{b}loss = {{ bernoulli = 1.5 }}\n")), "loss.bernoulli");
    assert_eq!(
        field_of(&format!("{b}loss = {{ gilbert_elliott = {{ mean_good_s = 0.0, mean_bad_s = 1.0 }} }}\n")),
        "loss.gilbert_elliott.mean_good_s"
    );
    assert_eq!(field_of(&format!("{b}propagation = {{ model = \"fixed\", delay_s = -2.0 }}\n")), "propagation.delay_s");
    assert_eq!(field_of(&format!("{b}tdma = {{ slot_s = 0.5 }}\n")), "tdma.slot_s");
    assert_eq!(field_of(&format!("{b}tdma = {{ slot_s = 2.0, guard_s = 2.0 }}\n")), "tdma.guard_s");
    assert_eq!(field_of(&format!("{b}[[outages]]\nstart = 5.0\nend = 1.0\n")), "outages[0].end");
    assert_eq!(field_of(&format!("{b}[[links]]\nsrc = 1\ndst = 1\n")), "links[0].dst");
    assert_eq!(field_of(&format!("{b}[[links]]\nsrc = 1\ndst = 2\n[[links]]\nsrc = 1\ndst = 2\n")), "links[1]");
    assert_eq!(field_of(&format!("{b}[[links]]\nsrc = 1\ndst = 2\nrange_m = -1.0\n")), "links[0].range_m");
    assert_eq!(field_of("name = \"t\"\nairtime = { bitrate_bps = -3.0 }\n"), "airtime.bitrate_bps");
    assert_eq!(
        field_of("name = \"t\"\nairtime = { preamble_s = 1.0, table = [{ bytes = 8, seconds = 1.0 }] }\n"),
        "airtime"
    );
    assert_eq!(
        field_of("name = \"t\"\nmax_payload = 64\nairtime = { table = [{ bytes = 8, seconds = 1.0 }] }\n"),
        "max_payload"
    );
    assert_eq!(field_of("name = \"t\"\ntdma = { slot_s = 2.0 }\nairtime = { bitrate_bps = 80.0 }\n"), "max_payload");
    assert_eq!(field_of("name = \"t\"\nmax_payload = 0\n"), "max_payload");
    // Unknown fields and syntax errors point at a line.
    assert!(field_of(&format!("{b}bogus = 1\n")).starts_with("line"));
    assert!(field_of(&format!("{b}queue = {{ policy = \"drop-random\" }}\n")).starts_with("line"));
}

#[test]
fn overrides_replace_receiver_side_parameters() {
    let p = LinkProfile::from_toml_str(&format!(
        "{}range_m = 500.0\nloss = {{ bernoulli = 0.1 }}\n[[links]]\nsrc = 1\ndst = 2\nrange_m = inf\nloss = {{ bernoulli = 0.5 }}\npropagation = {{ model = \"fixed\", delay_s = 0.3 }}\n",
        base()
    ))
    .unwrap();
    let id = |i| VehicleId::new(i).unwrap();
    let l12 = p.link(id(1), id(2));
    assert_eq!(l12.range_m, f64::INFINITY);
    assert_eq!(l12.loss.bernoulli, 0.5);
    assert_eq!(l12.propagation, Propagation::Fixed { delay_s: 0.3 });
    let l21 = p.link(id(2), id(1));
    assert_eq!(l21.range_m, 500.0);
    assert_eq!(l21.loss.bernoulli, 0.1);
    assert_eq!(l21.propagation, Propagation::Distance);
}
