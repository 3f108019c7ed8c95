//! The texts of a field kit: router config with its ACL, client configs, credentials, certificate script,
//! README.

use super::{ETC, FieldSpec, PLACEHOLDER_HOST, Passwords, Unit};
use auv_plant::wire::keys::{self, Role};
use std::fmt::Write;

/// What a unit may send to the router: publications, its liveliness token, its config queryable and the
/// queryable's replies.
const PUBLISH: &[&str] = &["put", "liveliness_token", "declare_queryable", "reply"];

/// One rule of the ACL.
struct Rule {
    id: String,
    permission: &'static str,
    flows: &'static [&'static str],
    messages: Vec<&'static str>,
    keys: Vec<String>,
}

fn publish(id: String, keys: Vec<String>) -> Rule {
    Rule { id, permission: "allow", flows: &["ingress"], messages: PUBLISH.to_vec(), keys }
}

fn query(id: String, keys: Vec<String>) -> Rule {
    Rule { id, permission: "allow", flows: &["ingress"], messages: vec!["query"], keys }
}

/// A unit's own rules, per docs/wire.md §2: what it publishes, and what it queries.
fn own_rules(spec: &FieldSpec, unit: Unit) -> Vec<Rule> {
    let t = &spec.team;
    let id = format!("{}-out", unit.user());
    match unit {
        // The plant publishes its keys and runs the channel as a task unless told `--channel external`: the
        // channel's keys are the plant's too. It queries every unit's config (config agreement).
        Unit::Plant => {
            let mut keys = vec![keys::plant_any(t), keys::alive(t, Role::Plant, 0)];
            keys.extend(channel_keys(spec));
            vec![publish(id, keys), query("plant-query".into(), vec![keys::config_any(t)])]
        }
        Unit::Channel => vec![publish(id, channel_keys(spec))],
        // The central unit commands every vehicle (`central/<i>/command`) and answers for `central/0`.
        Unit::Central => vec![publish(id, vec![keys::role_any(t, Role::Central), keys::alive(t, Role::Central, 0)])],
        // The recorder publishes nothing; its probe query waits out its router's processing of its
        // subscription (`record::live::confirm`).
        Unit::Recorder => vec![query("recorder-query".into(), vec![crate::runtime::record::live::probe(t)])],
        // A vehicle's agent and its CAN bridge (HIL), under the vehicle's credentials.
        Unit::Vehicle(v) => vec![publish(
            id,
            vec![
                keys::unit_any(t, Role::Agent, v.get()),
                keys::link_tx(t, v),
                keys::unit_any(t, Role::Bridge, v.get()),
                keys::alive(t, Role::Agent, v.get()),
                keys::alive(t, Role::Bridge, v.get()),
            ],
        )],
    }
}

fn channel_keys(spec: &FieldSpec) -> Vec<String> {
    let t = &spec.team;
    vec![
        keys::link_rx_any(t),
        keys::link_events(t),
        keys::unit_any(t, Role::Channel, 0),
        keys::alive(t, Role::Channel, 0),
    ]
}

/// The rules every unit shares: subscribing to the team, being delivered to, and (vehicles) no truth.
fn shared_rules(spec: &FieldSpec) -> Vec<Rule> {
    let t = &spec.team;
    vec![
        Rule {
            id: "no-truth".into(),
            permission: "deny",
            flows: &["ingress", "egress"],
            messages: vec!["put", "declare_subscriber"],
            keys: vec![keys::truth(t)],
        },
        Rule {
            id: "read-all".into(),
            permission: "allow",
            flows: &["ingress"],
            messages: vec!["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
            keys: vec![keys::everything(t)],
        },
        Rule {
            id: "deliver-all".into(),
            permission: "allow",
            flows: &["egress"],
            messages: vec![
                "put",
                "liveliness_token",
                "declare_subscriber",
                "declare_liveliness_subscriber",
                "declare_queryable",
                "query",
                "reply",
            ],
            keys: vec![keys::everything(t)],
        },
    ]
}

/// The keys a unit may publish (none for the recorder), and the messages of its own rules.
#[cfg(test)]
pub(super) fn own_rule_keys(spec: &FieldSpec, unit: Unit) -> (Vec<String>, Vec<&'static str>) {
    let rules = own_rules(spec, unit);
    let keys = rules.iter().filter(|r| r.messages.contains(&"put")).flat_map(|r| r.keys.clone()).collect();
    (keys, rules.iter().flat_map(|r| r.messages.clone()).collect())
}

/// The rule ids of a unit's policy.
pub(super) fn policy_rules(spec: &FieldSpec, unit: Unit) -> Vec<String> {
    let mut p: Vec<String> = own_rules(spec, unit).into_iter().map(|r| r.id).collect();
    p.extend(["read-all".to_string(), "deliver-all".to_string()]);
    if matches!(unit, Unit::Vehicle(_)) {
        p.push("no-truth".into());
    }
    p
}

fn list(items: impl IntoIterator<Item = impl AsRef<str>>) -> String {
    let quoted: Vec<String> = items.into_iter().map(|s| format!("\"{}\"", s.as_ref())).collect();
    format!("[{}]", quoted.join(", "))
}

fn rule_text(r: &Rule) -> String {
    format!(
        "    {{ id: \"{}\", permission: \"{}\", flows: {},\n      messages: {},\n      key_exprs: {} }},\n",
        r.id,
        r.permission,
        list(r.flows),
        list(&r.messages),
        list(&r.keys)
    )
}

fn who(spec: &FieldSpec) -> String {
    spec.units().iter().map(Unit::user).collect::<Vec<_>>().join(", ")
}

/// The router's config: TLS on `listen`, user/password from `ETC/users.txt`, the ACL.
pub fn router(spec: &FieldSpec) -> String {
    let t = &spec.team;
    let mut s = format!(
        "// The support vessel's router of team {t} (field kit of `auvtb zenoh-config field`): TLS on the wire,\n\
         // user/password authentication of every session ({ETC}/users.txt), and a default-deny access-control\n\
         // list with one subject per unit ({}). Each unit may publish only its own keys (docs/wire.md §2);\n\
         // every unit may subscribe to auvtb/{t}/**, but the vehicles are denied ground truth\n\
         // (auvtb/{t}/plant/0/truth, both ways), as real vehicles have none; the recorder publishes nothing.\n\
         // Run with: auvtb router --zenoh {ETC}/router.json5\n",
        who(spec)
    );
    s.push_str("{\n  mode: \"router\",\n");
    let _ = writeln!(s, "  listen: {{ endpoints: [\"tls/{}\"] }},", spec.listen);
    s.push_str(
        "  scouting: { multicast: { enabled: false }, delay: 0 },\n  timestamping: { enabled: true },\n  transport: {\n",
    );
    let _ = write!(
        s,
        "    link: {{\n      tls: {{\n        root_ca_certificate: \"{ETC}/tls/ca.pem\",\n        \
         listen_private_key: \"{ETC}/tls/router-key.pem\",\n        listen_certificate: \"{ETC}/tls/router-cert.pem\",\n      \
         }},\n    }},\n    auth: {{ usrpwd: {{ dictionary_file: \"{ETC}/users.txt\" }} }},\n  }},\n"
    );
    s.push_str("  access_control: {\n    enabled: true,\n    default_permission: \"deny\",\n    rules: [\n");
    for r in spec.units().into_iter().flat_map(|u| own_rules(spec, u)) {
        s.push_str(&rule_text(&r));
    }
    for r in shared_rules(spec) {
        s.push_str(&rule_text(&r));
    }
    s.push_str("    ],\n    subjects: [\n");
    for u in spec.units() {
        let _ = writeln!(s, "    {{ id: \"{0}\", usernames: [\"{0}\"] }},", u.user());
    }
    s.push_str("    ],\n    policies: [\n");
    for u in spec.units() {
        let _ = writeln!(s, "    {{ subjects: [\"{}\"], rules: {} }},", u.user(), list(policy_rules(spec, u)));
    }
    s.push_str("    ],\n  },\n}\n");
    s
}

/// What a unit runs, with its config (scenario flags left to the deployment).
fn command(spec: &FieldSpec, unit: Unit) -> String {
    let team = if spec.team.as_str() == "t1" { String::new() } else { format!(" --team {}", spec.team) };
    let z = format!("--zenoh {ETC}/{}", unit.file());
    match unit {
        Unit::Plant if spec.channel => format!("auvtb plant --config … --channel external {z}{team}"),
        Unit::Plant => format!("auvtb plant --config … {z}{team}"),
        Unit::Channel => format!("auvtb channel --config … {z}{team}"),
        Unit::Central => format!("auvtb central --config … {z}{team}"),
        Unit::Recorder => format!("auvtb record --config … --out run.mcap {z}{team}"),
        Unit::Vehicle(v) => {
            format!("auvtb agent --id {v} --config … {z}{team}; HIL: auvtb bridge --vehicle {v} {z}{team}")
        }
    }
}

fn machine(unit: Unit) -> String {
    match unit {
        Unit::Plant => "the simulation machine (on the vessel, or beside the vehicles in HIL)".into(),
        Unit::Channel => {
            "the machine of the acoustic channel (any; the plant then runs with `--channel external`)".into()
        }
        Unit::Central => "the central unit's machine (on the vessel)".into(),
        Unit::Recorder => "the recording machine (any)".into(),
        Unit::Vehicle(v) => format!("vehicle {v}"),
    }
}

/// A unit's client config: TLS to the router with the kit's CA, and the unit's own credentials.
pub fn client(spec: &FieldSpec, unit: Unit) -> String {
    format!(
        "// {user} of team {team} (field kit of `auvtb zenoh-config field`): a client of the vessel's router over\n\
         // TLS, authenticated as \"{user}\". Goes on {machine} as {ETC}/{file}, with the kit's CA as\n\
         // {ETC}/tls/ca.pem. Run: {command}\n\
         {{\n  mode: \"client\",\n  connect: {{ endpoints: [\"{endpoint}\"], timeout_ms: 30000, retry: {{ period_init_ms: 100, \
         period_max_ms: 1000 }} }},\n  scouting: {{ multicast: {{ enabled: false }}, delay: 0 }},\n  timestamping: {{ enabled: true }},\n  \
         transport: {{\n    link: {{ tls: {{ root_ca_certificate: \"{ETC}/tls/ca.pem\" }} }},\n    \
         auth: {{ usrpwd: {{ user: \"{user}\", password: \"{password}\" }} }},\n  }},\n}}\n",
        user = unit.user(),
        team = spec.team,
        machine = machine(unit),
        file = unit.file(),
        command = command(spec, unit),
        endpoint = spec.connect_endpoint(),
        password = spec.passwords.of(&unit.user()),
    )
}

/// The router's credentials: `user:password`, one a line.
pub fn users(spec: &FieldSpec) -> String {
    spec.units().iter().map(|u| format!("{}:{}\n", u.user(), spec.passwords.of(&u.user()))).collect()
}

/// The subjectAltName of the router's certificate: the host the units dial, and the listen address when it
/// is a specific other one.
fn san(spec: &FieldSpec) -> String {
    let entry = |h: &str| match h.parse::<std::net::IpAddr>() {
        Ok(_) => format!("IP:{h}"),
        Err(_) => format!("DNS:{h}"),
    };
    let mut s = entry(&spec.connect);
    let ip = spec.listen.ip();
    if !ip.is_unspecified() && ip.to_string() != spec.connect {
        s.push_str(&format!(", IP:{ip}"));
    }
    s
}

/// The openssl script that makes `tls/`: the CA and the router's key and certificate, signed by it.
pub fn make_certs(spec: &FieldSpec) -> String {
    let ec = "-newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes";
    format!(
        "#!/bin/sh\n\
         # Makes the TLS files of team {team}'s field kit with openssl, into tls/ beside this script: a CA\n\
         # (ca.pem; ca-key.pem signs, keep it off the field machines) and the router's key and certificate for\n\
         # {san}, signed by the CA. Run once: sh make-certs.sh\n\
         set -eu\n\
         cd \"$(dirname \"$0\")\"\n\
         if [ -e tls/ca.pem ]; then echo \"tls/ca.pem exists: remove tls/ to make new certificates\" >&2; exit 1; fi\n\
         mkdir -p tls\n\
         cd tls\n\
         printf 'subjectAltName = {san}\\n' > san.ext\n\
         openssl req -x509 {ec} -keyout ca-key.pem -out ca.pem -days 365 -subj /CN=auvtb-{team}-ca\n\
         openssl req {ec} -keyout router-key.pem -out router.csr -subj /CN={host}\n\
         openssl x509 -req -in router.csr -CA ca.pem -CAkey ca-key.pem -CAcreateserial -out router-cert.pem -days 365 -extfile san.ext\n\
         rm -f router.csr san.ext ca.srl\n\
         echo \"made tls/ca.pem, tls/ca-key.pem, tls/router-key.pem, tls/router-cert.pem ({san})\"\n",
        team = spec.team,
        san = san(spec),
        host = spec.connect,
    )
}

/// The kit's README: which file goes on which machine.
pub fn readme(spec: &FieldSpec) -> String {
    let t = &spec.team;
    let ids: Vec<String> = spec.vehicles.iter().map(|v| v.to_string()).collect();
    let mut s = format!(
        "# Field kit of team {t}\n\n\
         Zenoh over TLS on {listen}, user/password authentication, and an access-control list with one user per unit:\n\
         {who}. Vehicles {first}–{last}. Made by `auvtb zenoh-config field` (see docs/deploying.md in the\n\
         repository; the keys each unit may publish are those of docs/wire.md §2).\n\n",
        listen = spec.listen,
        who = who(spec),
        first = ids.first().map_or("", String::as_str),
        last = ids.last().map_or("", String::as_str),
    );
    s.push_str("| file | goes on | as |\n|---|---|---|\n");
    s.push_str(&format!("| `router.json5` | the support vessel (the router) | `{ETC}/router.json5` |\n"));
    s.push_str(&format!("| `users.txt` | the support vessel only (every user's password) | `{ETC}/users.txt` |\n"));
    s.push_str(&format!(
        "| `tls/router-key.pem`, `tls/router-cert.pem` | the support vessel | `{ETC}/tls/` |\n\
         | `tls/ca.pem` | every machine | `{ETC}/tls/ca.pem` |\n\
         | `tls/ca-key.pem` | none: keep it where the certificates are made | |\n"
    ));
    for u in spec.units() {
        s.push_str(&format!("| `{}` | {} | `{ETC}/{}` |\n", u.file(), machine(u), u.file()));
    }
    s.push_str(&format!(
        "\n1. `sh make-certs.sh` makes `tls/` with openssl: a CA and the router's certificate for {}.\n\
         2. Copy each file to its machine; a client file holds its unit's password, `users.txt` all of them.\n\
         3. On the vessel: `auvtb router --zenoh {ETC}/router.json5`.\n\
         4. On each machine, its unit:\n\n",
        san(spec)
    ));
    for u in spec.units() {
        s.push_str(&format!("   - {}: `{}`\n", u.user(), command(spec, u)));
    }
    if spec.connect == PLACEHOLDER_HOST {
        s.push_str(&format!(
            "\nThe units dial `{}`: replace {PLACEHOLDER_HOST} in every client file and in `make-certs.sh` with the vessel's\n\
             name or address, or make the kit again with `--connect HOST`.\n",
            spec.connect_endpoint()
        ));
    }
    if spec.passwords == Passwords::Placeholder {
        s.push_str(&format!(
            "\nEvery password here is the placeholder {}: this is the repository's example kit. Make your own with\n\
             `auvtb zenoh-config field --vehicles A-B … --out DIR`, which draws a random password per user.\n",
            super::PLACEHOLDER_PASSWORD
        ));
    }
    s
}
