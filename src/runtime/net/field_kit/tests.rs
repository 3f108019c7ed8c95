use super::text::{own_rule_keys, policy_rules};
use super::*;
use auv_plant::wire::keys::{self, Role};
use zenoh::key_expr::KeyExpr;

fn v(i: u16) -> VehicleId {
    VehicleId::new(i.into()).unwrap()
}

fn spec(vehicles: std::ops::RangeInclusive<u16>, team: &str) -> FieldSpec {
    FieldSpec {
        team: TeamId::new(team).unwrap(),
        vehicles: vehicles.map(v).collect(),
        central: true,
        channel: true,
        recorder: true,
        listen: "127.0.0.1:7448".parse().unwrap(),
        connect: "localhost".into(),
        passwords: Passwords::Placeholder,
    }
}

/// Whether one of `exprs` includes the concrete key `key` (Zenoh's own key-expression semantics).
fn allowed(exprs: &[String], key: &str) -> bool {
    let k = KeyExpr::try_from(key.to_string()).unwrap();
    exprs.iter().any(|e| KeyExpr::try_from(e.clone()).unwrap().includes(&k))
}

/// Every key each unit publishes (docs/wire.md §2: puts, liveliness tokens, config queryables) in a team of
/// vehicles 1–7 with a central unit.
fn published(t: &TeamId, unit: Unit) -> Vec<String> {
    let team = 1..=7u16;
    match unit {
        Unit::Plant => {
            let mut k = vec![keys::clock(t), keys::truth(t), keys::summary_ack(t), keys::alive(t, Role::Plant, 0)];
            k.extend(team.map(|i| keys::measurement(t, v(i))));
            k.extend(published(t, Unit::Channel));
            k
        }
        Unit::Channel => {
            let mut k = vec![
                keys::link_events(t),
                keys::alive(t, Role::Channel, 0),
                keys::summary(t, Role::Channel, 0),
                keys::config(t, Role::Channel, 0),
            ];
            k.extend(team.map(|i| keys::link_rx(t, v(i))));
            k
        }
        Unit::Central => {
            let mut k = vec![
                keys::alive(t, Role::Central, 0),
                keys::summary(t, Role::Central, 0),
                keys::fdi(t, Role::Central, 0),
                keys::config(t, Role::Central, 0),
            ];
            k.extend(team.map(|i| keys::command(t, Role::Central, v(i))));
            k
        }
        Unit::Recorder => vec![],
        Unit::Vehicle(id) => {
            let i = id.get();
            vec![
                keys::command(t, Role::Agent, id),
                keys::summary(t, Role::Agent, i),
                keys::fdi(t, Role::Agent, i),
                keys::config(t, Role::Agent, i),
                keys::link_tx(t, id),
                keys::alive(t, Role::Agent, i),
                keys::thrust(t, id),
                keys::can(t, id),
                keys::alive(t, Role::Bridge, i),
            ]
        }
    }
}

/// The ACL is exactly what each unit needs: its own rule admits every key it publishes and none that
/// another unit publishes (the plant's channel task aside); the vehicles' policies hold the truth denial,
/// the others' do not; the recorder has no publishing rule.
#[test]
fn each_unit_may_publish_its_keys_and_no_others() {
    let s = spec(1..=7, "t1");
    let t = &s.team;
    for unit in s.units() {
        let (mine, messages) = own_rule_keys(&s, unit);
        for k in published(t, unit) {
            assert!(allowed(&mine, &k), "{} may not publish {k}: {mine:?}", unit.user());
        }
        for other in s.units().into_iter().filter(|o| *o != unit) {
            let shared = published(t, other).into_iter().filter(|k| published(t, unit).contains(k));
            let shared: Vec<String> = shared.collect();
            for k in published(t, other).into_iter().filter(|k| !shared.contains(k)) {
                assert!(!allowed(&mine, &k), "{} may publish {}'s key {k}", unit.user(), other.user());
            }
        }
        let rules = policy_rules(&s, unit);
        assert_eq!(rules.contains(&"no-truth".to_string()), matches!(unit, Unit::Vehicle(_)), "{}", unit.user());
        // Only the plant (config agreement) and the recorder (its probe) query.
        assert_eq!(messages.contains(&"query"), matches!(unit, Unit::Plant | Unit::Recorder), "{}", unit.user());
    }
    // The recorder is read-only: its own rule lets it send its probe query and nothing else.
    assert_eq!(own_rule_keys(&s, Unit::Recorder), (vec![], vec!["query"]));
    // Another team's keys are nobody's.
    let other = TeamId::new("t2").unwrap();
    assert!(!allowed(&own_rule_keys(&s, Unit::Plant).0, &keys::clock(&other)));
}

/// Every file Zenoh reads parses as a Zenoh config, and the router's ACL names one subject per unit with a
/// policy each; the credentials file has one line per unit.
#[test]
fn the_configs_parse_as_zenoh_configs() {
    for s in [spec(1..=5, "t1"), spec(3..=9, "fleet_b-2"), example()] {
        let files = kit(&s);
        for f in files.iter().filter(|f| f.name.ends_with(".json5")) {
            zenoh::Config::from_json5(&f.text).unwrap_or_else(|e| panic!("{}: {e}\n{}", f.name, f.text));
        }
        let router = &files.iter().find(|f| f.name == "router.json5").unwrap().text;
        for u in s.units() {
            assert!(router.contains(&format!("{{ id: \"{0}\", usernames: [\"{0}\"] }}", u.user())), "{}", u.user());
            assert!(router.contains(&format!("{{ subjects: [\"{}\"], rules: ", u.user())), "{}", u.user());
        }
        assert_eq!(users(&s).lines().count(), s.units().len());
        assert_eq!(files.len(), 4 + s.units().len());
    }
}

/// A unit's client config dials the router by the connect host and the listen port, with its own user and
/// password; users.txt holds the same.
#[test]
fn clients_carry_their_own_credentials() {
    let mut s = spec(1..=2, "t1");
    s.passwords = Passwords::Given([("vehicle2".to_string(), "s3cret".to_string())].into());
    let c = client(&s, Unit::Vehicle(v(2)));
    assert!(c.contains("endpoints: [\"tls/localhost:7448\"]"), "{c}");
    assert!(c.contains("user: \"vehicle2\", password: \"s3cret\""), "{c}");
    assert!(users(&s).contains("vehicle2:s3cret\n"));
    s.connect = "fd00::1".into();
    assert!(client(&s, Unit::Plant).contains("tls/[fd00::1]:7448"));
}

#[test]
fn arguments_parse_or_name_the_fix() {
    assert_eq!(parse_vehicles("1-7").unwrap(), (1..=7).map(v).collect::<Vec<_>>());
    assert_eq!(parse_vehicles("4").unwrap(), vec![v(4)]);
    assert_eq!(parse_vehicles(" 2 - 3 ").unwrap(), vec![v(2), v(3)]);
    for (arg, says) in [
        ("5-2", "give 2-5"),
        ("0-3", "start at 1"),
        ("1-1000", "above the largest"),
        ("a-3", "not a vehicle id"),
        ("", "not a vehicle id"),
        ("1..5", "not a vehicle id"),
        ("-3", "not a vehicle id"),
    ] {
        let e = parse_vehicles(arg).unwrap_err().to_string();
        assert!(e.starts_with("--vehicles ") && e.contains(says), "{arg}: {e}");
    }
    assert_eq!(parse_listen("[::]:7448").unwrap().port(), 7448);
    assert_eq!(parse_listen("tls/0.0.0.0:7448").unwrap(), parse_listen("0.0.0.0:7448").unwrap());
    for bad in ["0.0.0.0", "vessel:7448", "0.0.0.0:0", "1.2.3.4:99999", "tcp/0.0.0.0:7448", "tls/"] {
        assert!(parse_listen(bad).unwrap_err().to_string().starts_with("--listen "), "{bad}");
    }
    let any: SocketAddr = "0.0.0.0:7448".parse().unwrap();
    let one: SocketAddr = "10.0.0.1:7448".parse().unwrap();
    assert_eq!(parse_connect(None, &any).unwrap(), PLACEHOLDER_HOST);
    assert_eq!(parse_connect(None, &one).unwrap(), "10.0.0.1");
    assert_eq!(parse_connect(Some("vessel.local"), &any).unwrap(), "vessel.local");
    for bad in ["0.0.0.0", "a b", "x\"y", "-a.b", "a..b", ""] {
        assert!(parse_connect(Some(bad), &any).unwrap_err().to_string().starts_with("--connect "), "{bad}");
    }
    assert_eq!(parse_team("fleet_b-2").unwrap().as_str(), "fleet_b-2");
    for bad in ["", "T1", "a/b", "a*", "**", "$x", "abcdefghijklmnopqrstuvwxyz0123456"] {
        assert!(parse_team(bad).unwrap_err().to_string().starts_with("--team "), "{bad}");
    }
    assert_eq!(example().listen, parse_listen(DEFAULT_LISTEN).unwrap());
}

/// The kit shipped in configs/zenoh/field/ is this code's output for [`example`], byte for byte (with
/// `AUVTB_WRITE_KIT=1` the test writes it instead).
#[test]
fn the_shipped_kit_is_generated() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/zenoh/field");
    let files = kit(&example());
    if std::env::var_os("AUVTB_WRITE_KIT").is_some() {
        std::fs::create_dir_all(&dir).unwrap();
        for f in &files {
            std::fs::write(dir.join(&f.name), &f.text).unwrap();
        }
    }
    // Files only: `sh make-certs.sh` run in place makes a tls/ directory beside them.
    let mut shipped: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap())
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    shipped.sort();
    let mut names: Vec<String> = files.iter().map(|f| f.name.clone()).collect();
    names.sort();
    assert_eq!(shipped, names, "configs/zenoh/field/ holds other files than the kit (AUVTB_WRITE_KIT=1 rewrites it)");
    for f in &files {
        let on_disk = std::fs::read_to_string(dir.join(&f.name)).unwrap();
        assert!(
            on_disk == f.text,
            "configs/zenoh/field/{} differs from the generated text (AUVTB_WRITE_KIT=1 rewrites it)",
            f.name
        );
    }
}
