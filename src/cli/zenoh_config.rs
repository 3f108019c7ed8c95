//! `auvtb zenoh-config field`: writes a team's field kit (see `auv_testbed::runtime::net::field_kit`).

use anyhow::{Context, Result, anyhow};
use auv_testbed::runtime::net::field_kit::{self, FieldSpec, Passwords};
use std::path::{Path, PathBuf};

/// What `auvtb zenoh-config` writes.
#[derive(Debug, clap::Subcommand)]
pub enum ZenohConfigCommand {
    /// The hardened field kit of one team: the router's config (TLS, user/password, an ACL with a user per
    /// unit), one client config per unit, users.txt, make-certs.sh and a README saying which file goes on
    /// which machine.
    Field(FieldArgs),
}

/// `auvtb zenoh-config field` arguments.
#[derive(Debug, clap::Args)]
pub struct FieldArgs {
    /// The vehicles: A-B (inclusive, 1 ≤ A ≤ B), or one id; each gets the user vehicle<i>.
    #[arg(long)]
    vehicles: String,
    /// A central unit (user `central`), for centralized schemes.
    #[arg(long)]
    central: bool,
    /// A separate `auvtb channel` process (user `channel`; the plant then runs with --channel external).
    #[arg(long)]
    channel: bool,
    /// An `auvtb record` process (user `recorder`, read-only).
    #[arg(long)]
    recorder: bool,
    /// Team id used in every Zenoh key.
    #[arg(long, default_value = "t1")]
    team: String,
    /// Where the router listens (TLS).
    #[arg(long, default_value = field_kit::DEFAULT_LISTEN)]
    listen: String,
    /// The vessel's name or address as the units dial it (the router's certificate names it); default the
    /// --listen address, or the placeholder VESSEL when that is 0.0.0.0 or [::].
    #[arg(long)]
    connect: Option<String>,
    /// The kit's directory (must not hold a kit already).
    #[arg(long)]
    out: PathBuf,
}

/// `auvtb zenoh-config`.
pub fn cmd_zenoh_config(what: ZenohConfigCommand) -> Result<bool> {
    match what {
        ZenohConfigCommand::Field(a) => cmd_field(a),
    }
}

fn cmd_field(a: FieldArgs) -> Result<bool> {
    let vehicles = field_kit::parse_vehicles(&a.vehicles)?;
    let team = field_kit::parse_team(&a.team)?;
    let listen = field_kit::parse_listen(&a.listen)?;
    let connect = field_kit::parse_connect(a.connect.as_deref(), &listen)?;
    let mut spec = FieldSpec {
        team,
        vehicles,
        central: a.central,
        channel: a.channel,
        recorder: a.recorder,
        listen,
        connect,
        passwords: Passwords::Placeholder,
    };
    let mut passwords = std::collections::BTreeMap::new();
    for u in spec.units() {
        passwords.insert(u.user(), random_password()?);
    }
    spec.passwords = Passwords::Given(passwords);
    let files = field_kit::kit(&spec);
    if let Some(f) = files.iter().find(|f| a.out.join(&f.name).exists()) {
        return Err(anyhow!(
            "--out {}: {} exists (a kit is there already); choose another --out or remove it",
            a.out.display(),
            f.name
        ));
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("--out {}: cannot create it", a.out.display()))?;
    for f in &files {
        // Scripts run; files with passwords (users.txt and the clients) are for their owner only.
        let mode = match (f.executable, f.name.ends_with(".md")) {
            (true, _) => 0o755,
            (false, true) => 0o644,
            (false, false) if f.name == "router.json5" => 0o644,
            _ => 0o600,
        };
        write(&a.out.join(&f.name), &f.text, mode)?;
    }
    let users: Vec<String> = spec.units().iter().map(|u| u.user()).collect();
    outln!(
        "field kit of team {} ({}) in {}: {} files; README.md says which goes on which machine; next: sh {}",
        spec.team,
        users.join(", "),
        a.out.display(),
        files.len(),
        a.out.join("make-certs.sh").display()
    );
    Ok(true)
}

/// Creates `path` with `mode` from the start (a password is never readable by others, even briefly).
fn write(path: &Path, text: &str, mode: u32) -> Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(mode)
        .open(path)
        .and_then(|mut f| f.write_all(text.as_bytes()).and_then(|()| f.sync_all()))
        .with_context(|| format!("writing {}", path.display()))
}

/// 128 random bits from the operating system, as 32 hex digits.
fn random_password() -> Result<String> {
    use std::io::Read;
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .map_err(|e| anyhow!("/dev/urandom: {e} (needed to draw the kit's passwords)"))?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}
