use super::*;

fn grid(axes: &[(&str, &[&str])], schemes: &[SchemeKind], seeds: std::ops::Range<u64>) -> Grid {
    Grid {
        axes: axes
            .iter()
            .map(|(k, v)| Axis { key: k.to_string(), values: v.iter().map(|s| s.to_string()).collect() })
            .collect(),
        schemes: schemes.to_vec(),
        seeds: seeds.collect(),
    }
}

/// `--set` splits on top-level commas only, keeps arrays and quoted strings whole, and refuses what cannot
/// be a key or a value list.
#[test]
fn set_arguments_parse() {
    let a = Axis::parse("team.leader_gains=[1.0, 0.0, 0], [0,1,0] ,\"a,b\"").unwrap();
    assert_eq!(a.key, "team.leader_gains");
    assert_eq!(a.values, vec!["[1.0, 0.0, 0]", "[0,1,0]", "\"a,b\""]);
    assert_eq!(Axis::parse("links.profile=ideal,wl-m64").unwrap().values, vec!["ideal", "wl-m64"]);
    for bad in [
        "links.profile",
        "=1,2",
        "links..x=1",
        "links.x=",
        "links.x=1,,2",
        "links.x=[1,2",
        "links.x=1]",
        "links.x=\"a",
        "links.x=1,1",
        "scenario.seed=1,2",
        "profile.name=a",
        "lin ks.x=1",
    ] {
        assert!(Axis::parse(bad).is_err(), "{bad} parsed");
    }
    assert_eq!(toml_value("0.25"), toml::Value::Float(0.25));
    assert_eq!(toml_value("4"), toml::Value::Integer(4));
    assert_eq!(toml_value("true"), toml::Value::Boolean(true));
    assert_eq!(toml_value("evologics-s2c-im"), toml::Value::String("evologics-s2c-im".into()));
    assert_eq!(toml_value("\"x y\""), toml::Value::String("x y".into()));
    assert_eq!(toml_value("[1, 0.5]"), toml::Value::Array(vec![toml::Value::Integer(1), toml::Value::Float(0.5)]));
}

/// Every form of `--seeds` resolves to its list; every malformed one is refused with the fix.
#[test]
fn seeds_parse_in_every_form() {
    let ok = |a: &str| parse_seeds(a).unwrap_or_else(|e| panic!("{a}: {e}"));
    assert_eq!(ok("1..6"), vec![1, 2, 3, 4, 5]);
    assert_eq!(ok("1-5"), vec![1, 2, 3, 4, 5]);
    assert_eq!(ok("7"), vec![7]);
    assert_eq!(ok("0-0"), vec![0]);
    assert_eq!(ok("1,3,7"), vec![1, 3, 7]);
    assert_eq!(ok("1-3,7"), vec![1, 2, 3, 7]);
    assert_eq!(ok(" 9, 2..4 ,5-5"), vec![9, 2, 3, 5]);
    assert_eq!(ok("18446744073709551615"), vec![u64::MAX]);
    for (bad, says) in [
        ("5-2", "give 2-5"),
        ("6..1", "A < B"),
        ("5..5", "give 5..6 or 5"),
        ("a..3", "\"a\" is not a seed"),
        ("1..", "\"\" is not a seed"),
        ("", "an empty item"),
        ("1,,3", "an empty item"),
        ("1,", "an empty item"),
        ("-1", "is not a seed"),
        ("1.5", "is not a seed"),
        ("1-3,2", "seed 2 is named twice"),
        ("4,4", "seed 4 is named twice"),
        ("0-1000000", "more than 1000000 seeds"),
        ("1-18446744073709551615", "more than 1000000 seeds"),
    ] {
        let e = parse_seeds(bad).expect_err(bad).to_string();
        assert!(e.starts_with(&format!("--seeds {bad:?}: ")) && e.contains(says), "{bad}: {e}");
    }
    assert_eq!(format_seeds(&[1, 2, 3, 4, 5]), "5 seeds: 1, 2, 3, 4, 5");
    assert_eq!(format_seeds(&[7]), "1 seed: 7");
    let long: Vec<u64> = (1..=20).chain([30, 40, 41]).collect();
    assert_eq!(format_seeds(&long), "23 seeds: 1–20, 30, 40–41");
}

#[test]
fn shards_parse() {
    assert_eq!(Shard::parse("2/3").unwrap(), Shard { k: 2, n: 3 });
    for bad in ["0/3", "4/3", "1/0", "1", "a/b"] {
        assert!(Shard::parse(bad).is_err(), "{bad}");
    }
}

/// `--shard auto` takes K/N from a Slurm array's variables (any first index, a step), and refuses
/// outside an array or in an array it cannot divide.
#[test]
fn shard_auto_reads_a_slurm_array() {
    let from = |vars: &[(&str, &str)]| {
        let vars: Vec<(String, String)> = vars.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        Shard::from_slurm(&move |name| vars.iter().find(|(k, _)| k == name).map(|(_, v)| v.clone()))
    };
    let array = |id: &str, min: &str, count: &str| {
        from(&[("SLURM_ARRAY_TASK_ID", id), ("SLURM_ARRAY_TASK_MIN", min), ("SLURM_ARRAY_TASK_COUNT", count)])
    };
    assert_eq!(array("1", "1", "4").unwrap(), Shard { k: 1, n: 4 });
    assert_eq!(array("4", "1", "4").unwrap(), Shard { k: 4, n: 4 });
    assert_eq!(array("0", "0", "3").unwrap(), Shard { k: 1, n: 3 });
    assert_eq!(array("12", "10", "3").unwrap(), Shard { k: 3, n: 3 });
    let stepped = from(&[
        ("SLURM_ARRAY_TASK_ID", "4"),
        ("SLURM_ARRAY_TASK_MIN", "0"),
        ("SLURM_ARRAY_TASK_COUNT", "3"),
        ("SLURM_ARRAY_TASK_STEP", "2"),
    ]);
    assert_eq!(stepped.unwrap(), Shard { k: 3, n: 3 });
    let err = |r: Result<Shard, SweepError>| r.expect_err("refused").to_string();
    let outside = err(from(&[]));
    assert!(outside.starts_with("--shard auto: SLURM_ARRAY_TASK_ID is not set") && outside.contains("--array=1-N"));
    assert!(err(from(&[("SLURM_ARRAY_TASK_ID", "2")])).contains("SLURM_ARRAY_TASK_MIN is not set"));
    assert!(err(array("x", "1", "2")).contains("SLURM_ARRAY_TASK_ID=\"x\" is not a whole number"));
    // A list array (--array=1,5,9: MIN 1, COUNT 3) gives no K for task 5 or 9.
    assert!(err(array("5", "1", "3")).contains("not one of 3 evenly stepped tasks"));
    assert!(err(array("0", "1", "3")).contains("not one of"));
    assert!(err(array("1", "1", "0")).contains("not one of"));
}

/// The grid's order: first axis slowest, then the other axes, the scheme, the seed; its index is the
/// position; the shards partition it.
#[test]
fn grid_order_and_shards() {
    let g = grid(&[("a", &["1", "2"]), ("b", &["x", "y", "z"])], &[SchemeKind::MpcSemi, SchemeKind::GameSemi], 5..7);
    let pts = g.points();
    assert_eq!(pts.len(), 24);
    assert_eq!(g.len(), 24);
    let got: Vec<(String, String, SchemeKind, u64)> =
        pts.iter().map(|p| (p.values[0].clone(), p.values[1].clone(), p.scheme, p.seed)).collect();
    assert_eq!(got[0], ("1".into(), "x".into(), SchemeKind::MpcSemi, 5));
    assert_eq!(got[1], ("1".into(), "x".into(), SchemeKind::MpcSemi, 6));
    assert_eq!(got[2], ("1".into(), "x".into(), SchemeKind::GameSemi, 5));
    assert_eq!(got[4], ("1".into(), "y".into(), SchemeKind::MpcSemi, 5));
    assert_eq!(got[12], ("2".into(), "x".into(), SchemeKind::MpcSemi, 5));
    assert_eq!(got[23], ("2".into(), "z".into(), SchemeKind::GameSemi, 6));
    assert!(pts.iter().enumerate().all(|(i, p)| p.index == i));
    let keys: std::collections::BTreeSet<_> = pts.iter().map(Point::key).collect();
    assert_eq!(keys.len(), 24, "every point is distinct");
    for n in 1..=5 {
        let mut owners = vec![0; 24];
        for k in 1..=n {
            let s = Shard { k, n };
            for p in &pts {
                if s.owns(p.index) {
                    owners[p.index] += 1;
                }
            }
        }
        assert!(owners.iter().all(|&o| o == 1), "{n} shards: {owners:?}");
    }
    let none = grid(&[], &[SchemeKind::Lqr], 1..2);
    assert_eq!(none.points().len(), 1);
    assert_eq!(none.header()[..3], ["scheme", "seed", "status"]);
    assert_eq!(g.header()[..5], ["scheme", "seed", "a", "b", "status"]);
}

/// A point's config: the seed and scenario keys set by path (tables created), profile keys applied to the
/// text of the profile the point's own links.profile names.
#[test]
fn point_configs_apply_every_key() {
    let base: toml::Table = toml::from_str("[scenario]\nseed = 1\n[links]\nprofile = \"wl-m64\"\n").unwrap();
    let g = grid(
        &[
            ("links.profile", &["ideal", "evologics-s2c-im"]),
            ("profile.loss.bernoulli", &["0.5"]),
            ("fdi.error", &["0.07"]),
        ],
        &[SchemeKind::MpcSemi],
        3..4,
    );
    let profiles = |name: &str| match name {
        "ideal" => Ok("name = \"ideal\"\nmax_payload = 10\n".to_string()),
        "evologics-s2c-im" => Ok("name = \"evo\"\n[loss]\nbernoulli = 0.02\nother = 1\n".to_string()),
        n => Err(crate::links::LinkError::UnknownProfile { name: n.to_string(), known: "ideal".into() }),
    };
    let pts = g.points();
    let c = point_config(&base, &g, &pts[1], &profiles).unwrap();
    assert_eq!(c.scenario["scenario"]["seed"].as_integer(), Some(3));
    assert_eq!(c.scenario["links"]["profile"].as_str(), Some("evologics-s2c-im"));
    assert_eq!(c.scenario["fdi"]["error"].as_float(), Some(0.07));
    let p: toml::Table = toml::from_str(c.profile.as_deref().unwrap()).unwrap();
    assert_eq!(p["name"].as_str(), Some("evo"));
    assert_eq!(p["loss"]["bernoulli"].as_float(), Some(0.5));
    assert_eq!(p["loss"]["other"].as_integer(), Some(1), "the rest of the profile is kept");
    let text = c.with_profile_path(Some("/tmp/p.toml"));
    let back: toml::Table = toml::from_str(&text).unwrap();
    assert_eq!(back["links"]["profile"].as_str(), Some("/tmp/p.toml"));
    let c0 = point_config(&base, &g, &pts[0], &profiles).unwrap();
    let p0: toml::Table = toml::from_str(c0.profile.as_deref().unwrap()).unwrap();
    assert_eq!(p0["max_payload"].as_integer(), Some(10));
    assert_eq!(p0["loss"]["bernoulli"].as_float(), Some(0.5), "a missing table is created");
    // Without profile keys the scenario names its profile as it is and no profile is written.
    let g2 = grid(&[("links.share_period", &["0.4"])], &[SchemeKind::MpcSemi], 1..2);
    let c2 = point_config(&base, &g2, &g2.points()[0], &profiles).unwrap();
    assert_eq!(c2.profile, None);
    assert_eq!(c2.scenario["links"]["share_period"].as_float(), Some(0.4));
    assert_eq!(c2.with_profile_path(None), toml::to_string(&c2.scenario).unwrap());
    // A path through a value, or an unknown profile, names the point and the key.
    let g3 = grid(&[("links.profile.x", &["1"])], &[SchemeKind::MpcSemi], 1..2);
    let e = point_config(&base, &g3, &g3.points()[0], &profiles).unwrap_err().to_string();
    assert!(e.contains("links.profile is a string") && e.contains("mpc-semi seed=1 links.profile.x=1"), "{e}");
    let g4 = grid(&[("links.profile", &["nope"]), ("profile.range_m", &["1"])], &[SchemeKind::MpcSemi], 1..2);
    let e = point_config(&base, &g4, &g4.points()[0], &profiles).unwrap_err().to_string();
    assert!(e.contains("unknown link profile \"nope\""), "{e}");
}

/// CSV fields round-trip through quoting; a cut last line is counted, not read; another header is refused.
#[test]
fn csv_round_trip() {
    let g = grid(&[("team.leader_gains", &["[1, 0]", "[0, 1]"])], &[SchemeKind::GameSemi], 1..3);
    let mut rows = Vec::new();
    for p in g.points() {
        let mut m = vec![String::new(); METRIC_COLUMNS.len()];
        m[0] = "completed".into();
        m[1] = "robust".into();
        m[2] = format!("{}", 1.5 + p.index as f64);
        m[METRIC_COLUMNS.len() - 1] = "said \"no\", twice\nthen stopped".into();
        rows.push(Row { scheme: p.scheme.name().into(), seed: p.seed, values: p.values.clone(), metrics: m });
    }
    let text = csv_text(&g, &rows);
    assert!(text.starts_with("scheme,seed,team.leader_gains,status,formulation,j_x,"), "{text}");
    assert!(text.contains(",\"[1, 0]\",completed,robust,1.5,"), "{text}");
    let (back, cut) = read_csv(&g, &text, "t").unwrap();
    for r in &mut rows {
        *r.metrics.last_mut().unwrap() = "said \"no\", twice then stopped".into();
    }
    assert_eq!((back.clone(), cut), (rows.clone(), 0), "a line break in a field becomes a space");
    assert_eq!(text.lines().count(), 5, "one line per row");
    assert_eq!(back[1].metric("j_x"), Some(2.5));
    assert_eq!(back[1].metric("t_s"), None);
    assert_eq!(back[1].status(), "completed");
    // The last row half written.
    let whole = csv_text(&g, &rows[..3]);
    let partial = format!("{whole}{}", &csv_line(&rows[3].fields())[..20]);
    let (back, cut) = read_csv(&g, &partial, "t").unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((back.len(), cut), (3, 1));
    let other = grid(&[("links.profile", &["ideal"])], &[SchemeKind::GameSemi], 1..3);
    assert!(read_csv(&other, &text, "t").unwrap_err().to_string().contains("header"));
    assert_eq!(parse_csv_line("a,\"b,c\",\"d\"\"e\",").unwrap(), vec!["a", "b,c", "d\"e", ""]);
    assert_eq!(parse_csv_line("\"open"), None);
}

/// Ticks on a numeric axis read as the grid writes its values: 0.30000000000000004 is `0.3` on a grid of
/// tenths; a tick between the grid's values keeps the decimals it needs.
#[test]
fn ticks_are_written_to_the_grid_precision() {
    use figures::{decimals, tick_label};
    let tenths: Vec<String> = ["0.1", "0.3", "0.5", "0.8"].map(String::from).to_vec();
    assert_eq!(decimals(&tenths), 1);
    assert_eq!(decimals(&["0.10".to_string(), "1e-3".to_string(), "x".to_string()]), 3);
    assert_eq!(decimals(&["1".to_string(), "4".to_string()]), 0);
    assert_eq!(decimals(&["ideal".to_string()]), 0);
    assert_eq!(tick_label(0.1 * 3.0, 1), "0.3");
    assert_eq!(tick_label(0.7999999999999999, 1), "0.8");
    assert_eq!(tick_label(0.25, 1), "0.25");
    assert_eq!(tick_label(-1e-17, 1), "0.0");
    assert_eq!(tick_label(2.0, 0), "2");
    assert_eq!(tick_label(1.5, 0), "1.5");
    assert_eq!(tick_label(-0.2, 1), "-0.2");
    // The figure itself: the tick labels of a grid of tenths.
    let g = grid(&[("fdi.error", &["0.1", "0.3", "0.5", "0.8"])], &[SchemeKind::Lqr], 1..2);
    let out = std::env::temp_dir().join(format!("auvtb-ticks-{}", std::process::id()));
    let files = figures::write_all(&out, &g, &[]).unwrap();
    let svg =
        std::fs::read_to_string(files.iter().find(|f| f.extension().is_some_and(|e| e == "svg")).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&out);
    // Every text element's content (plotters writes it on a line of its own).
    let texts: Vec<&str> = svg
        .split("<text")
        .skip(1)
        .filter_map(|t| t.split_once('>')?.1.split_once('<'))
        .map(|(t, _)| t.trim())
        .collect();
    assert!(texts.contains(&"0.3") && texts.contains(&"0.8") && texts.contains(&"fdi.error"), "{texts:?}");
    assert!(texts.iter().all(|t| !t.contains("0000000") && !t.contains("9999999")), "{texts:?}");
}

/// Issue 31's sweep axes: `profile.physics.{wind, shipping, source_level}` reach the physical layer of the
/// point's own profile (on through the scenario's `links.physics`) and `formation.scale` multiplies the
/// formation and the starting positions; the point resolves as `auvtb sweep` resolves it.
#[test]
fn physics_and_spacing_axes_reach_the_resolved_run() {
    let text = include_str!("../../../configs/experiments/links-spacing.toml");
    let base: toml::Table = toml::from_str(text).unwrap();
    let g = grid(
        &[
            ("formation.scale", &["100", "400"]),
            ("profile.physics.wind", &["12.5"]),
            ("profile.physics.shipping", &["0.9"]),
            ("profile.physics.source_level", &["186"]),
        ],
        &[SchemeKind::LqrDistributed],
        1..2,
    );
    let profiles = |name: &str| {
        crate::links::BUILT_IN
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, t)| t.to_string())
            .ok_or_else(|| crate::links::LinkError::UnknownProfile { name: name.to_string(), known: String::new() })
    };
    let dir = std::env::temp_dir().join(format!("auvtb-sweep-physics-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut resolved = Vec::new();
    for p in g.points() {
        let c = point_config(&base, &g, &p, &profiles).unwrap();
        let path = dir.join(format!("p{}.toml", p.index));
        std::fs::write(&path, c.profile.as_deref().expect("profile keys swept: a profile of its own")).unwrap();
        let scenario = c.with_profile_path(Some(path.to_str().unwrap()));
        resolved.push(crate::config::Scenario::parse(&scenario).unwrap().resolve(Some(p.scheme)).unwrap());
    }
    std::fs::remove_dir_all(&dir).unwrap();
    let (near, far) = (&resolved[0], &resolved[1]);
    for r in [near, far] {
        let ph = r.links.profile.physics.as_ref().expect("the EvoLogics profile has [physics]");
        assert!(ph.enabled);
        assert_eq!((ph.wind, ph.shipping, ph.source_level), (12.5, 0.9, 186.0));
    }
    // Vehicle 3 starts at (−0.5, −1.538842) × scale; its offset to vehicle 4 is −1 m × scale.
    assert!((near.initial[2].x - -50.0).abs() < 1e-9 && (far.initial[2].x - -200.0).abs() < 1e-9);
    assert!((far.initial[2].y - 4.0 * near.initial[2].y).abs() < 1e-9);
    let pair = |r: &crate::config::Resolved| r.design.formation.pair(2, 3);
    assert!((pair(near).x.abs() - 100.0).abs() < 1e-9 && (pair(far).x.abs() - 400.0).abs() < 1e-9, "{:?}", pair(far));
    assert_eq!(pair(far).z, pair(near).z, "headings are not scaled");
}
