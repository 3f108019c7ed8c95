//! The field kit: the hardened Zenoh configs of one team's deployment, written from a typed spec
//! (`auvtb zenoh-config field`). One router config for the support vessel (TLS, user/password
//! authentication, a default-deny access-control list with one subject per unit), one client config per
//! unit, the router's credentials file, an openssl script that makes the TLS files, and a README that says
//! which file goes on which machine.
//!
//! The ACL gives each unit exactly the keys of `docs/wire.md` §2 that it publishes, built with
//! [`auv_plant::wire::keys`]; every unit may subscribe to the team's keys, and the vehicles are denied
//! ground truth (`plant/0/truth`) both ways, as a real vehicle has none. Pure: the texts are functions of
//! the spec (passwords included), so the kit shipped in `configs/zenoh/field/` is regenerated and compared
//! byte for byte by a test.

#[cfg(test)]
mod tests;
mod text;

use auv_plant::VehicleId;
use auv_plant::wire::TeamId;
use std::collections::BTreeMap;
use std::net::{IpAddr, SocketAddr};

pub use text::{client, readme, router, users};

/// Where a kit's files live on each machine.
pub const ETC: &str = "/etc/auvtb";

/// The router's port when `--listen` is not given (TLS).
pub const DEFAULT_LISTEN: &str = "0.0.0.0:7448";

/// The host the units dial when the router listens on every interface and `--connect` is not given:
/// a placeholder to replace with the vessel's name or address.
pub const PLACEHOLDER_HOST: &str = "VESSEL";

/// The password of every user in a kit made with [`Passwords::Placeholder`].
pub const PLACEHOLDER_PASSWORD: &str = "CHANGE-ME";

/// One argument of a kit that cannot be used: the flag, what was given and the fix.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--{flag} {arg:?}: {why}")]
pub struct FieldKitError {
    /// The flag, without its dashes.
    pub flag: &'static str,
    /// What was given.
    pub arg: String,
    /// What is wrong and how to fix it.
    pub why: String,
}

fn bad(flag: &'static str, arg: &str, why: impl Into<String>) -> FieldKitError {
    FieldKitError { flag, arg: arg.to_string(), why: why.into() }
}

/// A unit of the deployment: one session, one user of the router's ACL, one client config.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Unit {
    /// The plant server (the team's clock), with the acoustic channel as its task unless `--channel external`.
    Plant,
    /// A separate `auvtb channel` process.
    Channel,
    /// The central unit of a centralized scheme.
    Central,
    /// `auvtb record`: reads everything, publishes nothing.
    Recorder,
    /// Vehicle i: its agent and, in HIL, its CAN bridge.
    Vehicle(VehicleId),
}

impl Unit {
    /// The username in the router's ACL and credentials (`plant`, `channel`, `central`, `recorder`,
    /// `vehicle<i>`).
    pub fn user(&self) -> String {
        match self {
            Unit::Plant => "plant".into(),
            Unit::Channel => "channel".into(),
            Unit::Central => "central".into(),
            Unit::Recorder => "recorder".into(),
            Unit::Vehicle(id) => format!("vehicle{id}"),
        }
    }

    /// The name of its client config in the kit.
    pub fn file(&self) -> String {
        format!("{}.json5", self.user())
    }
}

/// The users' passwords.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Passwords {
    /// Every user's password is [`PLACEHOLDER_PASSWORD`] (the repository's example kit).
    Placeholder,
    /// One password per user (drawn at random by `auvtb zenoh-config field`).
    Given(BTreeMap<String, String>),
}

impl Passwords {
    /// The password of `user`; a user without one gets the placeholder.
    pub fn of(&self, user: &str) -> &str {
        match self {
            Passwords::Placeholder => PLACEHOLDER_PASSWORD,
            Passwords::Given(m) => m.get(user).map_or(PLACEHOLDER_PASSWORD, String::as_str),
        }
    }
}

/// What a kit is made for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldSpec {
    /// The team (`<team>` of every key).
    pub team: TeamId,
    /// The vehicles, ascending, each a user `vehicle<i>`.
    pub vehicles: Vec<VehicleId>,
    /// A central unit (centralized schemes).
    pub central: bool,
    /// A separate channel process (`auvtb channel`, `auvtb plant --channel external`).
    pub channel: bool,
    /// A recorder (`auvtb record`).
    pub recorder: bool,
    /// Where the router listens.
    pub listen: SocketAddr,
    /// The name or address the units dial, which the router's certificate names.
    pub connect: String,
    /// The users' passwords.
    pub passwords: Passwords,
}

impl FieldSpec {
    /// The units, in the order the files list them: plant, channel, central, recorder, vehicles.
    pub fn units(&self) -> Vec<Unit> {
        let mut u = vec![Unit::Plant];
        u.extend(self.channel.then_some(Unit::Channel));
        u.extend(self.central.then_some(Unit::Central));
        u.extend(self.recorder.then_some(Unit::Recorder));
        u.extend(self.vehicles.iter().map(|v| Unit::Vehicle(*v)));
        u
    }

    /// The endpoint the units connect to: `tls/<connect>:<port>` (an IPv6 address in brackets).
    pub fn connect_endpoint(&self) -> String {
        match self.connect.parse::<IpAddr>() {
            Ok(IpAddr::V6(a)) => format!("tls/[{a}]:{}", self.listen.port()),
            _ => format!("tls/{}:{}", self.connect, self.listen.port()),
        }
    }
}

/// The kit shipped in `configs/zenoh/field/`: team t1, vehicles 1–5, every optional unit, the router on
/// every interface at port 7448, the placeholder host and passwords.
pub fn example() -> FieldSpec {
    FieldSpec {
        // The default team, t1.
        team: super::NetOptions::default().team,
        vehicles: (1..=5).filter_map(|i| VehicleId::new(i).ok()).collect(),
        central: true,
        channel: true,
        recorder: true,
        listen: SocketAddr::from(([0, 0, 0, 0], 7448)),
        connect: PLACEHOLDER_HOST.to_string(),
        passwords: Passwords::Placeholder,
    }
}

/// One file of a kit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KitFile {
    /// Its name in the kit's directory.
    pub name: String,
    /// Its text.
    pub text: String,
    /// Whether it is a script to run.
    pub executable: bool,
}

/// Every file of the kit of `spec`: `README.md`, `router.json5`, `users.txt`, `make-certs.sh` and one
/// client config per unit.
pub fn kit(spec: &FieldSpec) -> Vec<KitFile> {
    let file = |name: &str, text: String| KitFile { name: name.to_string(), text, executable: false };
    let mut files = vec![
        file("README.md", readme(spec)),
        file("router.json5", router(spec)),
        file("users.txt", users(spec)),
        KitFile { name: "make-certs.sh".into(), text: text::make_certs(spec), executable: true },
    ];
    files.extend(spec.units().into_iter().map(|u| file(&u.file(), client(spec, u))));
    files
}

/// `--vehicles A-B` (inclusive, A ≤ B) or one id `A`; ids 1 … [`VehicleId::MAX`].
pub fn parse_vehicles(arg: &str) -> Result<Vec<VehicleId>, FieldKitError> {
    let id = |s: &str| -> Result<u32, FieldKitError> {
        s.trim()
            .parse::<u32>()
            .map_err(|_| bad("vehicles", arg, format!("{s:?} is not a vehicle id; give A-B, e.g. 1-5")))
    };
    let (a, b) = match arg.split_once('-') {
        Some((a, b)) => (id(a)?, id(b)?),
        None => (id(arg)?, id(arg)?),
    };
    if a > b {
        return Err(bad("vehicles", arg, format!("the range runs backwards; give {b}-{a}")));
    }
    if a == 0 {
        return Err(bad("vehicles", arg, "vehicle ids start at 1 (0 is the plant's and the central unit's)"));
    }
    (a..=b)
        .map(|i| {
            u16::try_from(i)
                .ok()
                .and_then(|i| VehicleId::new(i.into()).ok())
                .ok_or_else(|| bad("vehicles", arg, format!("vehicle id {i} is above the largest, {}", VehicleId::MAX)))
        })
        .collect()
}

/// `--listen ADDR`: an IP socket address, e.g. `0.0.0.0:7448` or `[::]:7448`, with or without Zenoh's
/// `tls/` prefix (the router always listens on TLS).
pub fn parse_listen(arg: &str) -> Result<SocketAddr, FieldKitError> {
    let trimmed = arg.trim();
    let a =
        trimmed.strip_prefix("tls/").unwrap_or(trimmed).parse::<SocketAddr>().map_err(|_| {
            bad("listen", arg, "not an IP address with a port; give e.g. 0.0.0.0:7448 or 10.0.0.1:7448")
        })?;
    if a.port() == 0 {
        return Err(bad("listen", arg, "port 0 is no fixed port for the units to dial; give e.g. 7448"));
    }
    Ok(a)
}

/// `--connect HOST`: an IP address or a DNS name (letters, digits, '-' and '.'), which the router's
/// certificate will name. Without it: the listen address when it is a specific one, else
/// [`PLACEHOLDER_HOST`].
pub fn parse_connect(arg: Option<&str>, listen: &SocketAddr) -> Result<String, FieldKitError> {
    let Some(arg) = arg else {
        return Ok(match listen.ip().is_unspecified() {
            true => PLACEHOLDER_HOST.to_string(),
            false => listen.ip().to_string(),
        });
    };
    if let Ok(ip) = arg.parse::<IpAddr>() {
        if ip.is_unspecified() {
            return Err(bad("connect", arg, "the units cannot dial an unspecified address; give the vessel's"));
        }
        return Ok(ip.to_string());
    }
    let label = |l: &str| {
        !l.is_empty()
            && l.len() <= 63
            && !l.starts_with('-')
            && l.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-')
    };
    if arg.len() <= 253 && arg.split('.').all(label) {
        Ok(arg.to_string())
    } else {
        Err(bad(
            "connect",
            arg,
            "not an IP address or a host name (letters, digits, '-' and '.'); give e.g. vessel.local",
        ))
    }
}

/// `--team T`: a valid team id (1 to 32 of a-z, 0-9, '_' and '-': a Zenoh key chunk without wildcards).
pub fn parse_team(arg: &str) -> Result<TeamId, FieldKitError> {
    TeamId::new(arg).map_err(|_| bad("team", arg, "use 1 to 32 characters of a-z, 0-9, '_' or '-', e.g. t1"))
}
