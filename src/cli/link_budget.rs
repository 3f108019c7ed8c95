//! `auvtb link-budget`: the sonar equation of a modem profile's physical layer, per range — what a field
//! engineer checks before a deployment (`agents/src/link/physics/README.md`).

use anyhow::{Result, anyhow, bail};
use auv_agents::link::physics::{BudgetRow, Physics};

/// The flags of `auvtb link-budget`.
#[derive(clap::Args, Debug)]
pub struct LinkBudgetArgs {
    /// Link profile with a [physics] section: a built-in name (evologics-s2c-im, whoi-umodem-fsk, wl-m64) or a file.
    #[arg(long)]
    pub profile: String,
    /// Ranges [m], comma-separated (default: 50, 100, 200, 500, 1000, 2000, 3000, 5000).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub range: Vec<f64>,
    /// Wind speed [m/s] of the Wenz noise (default: the profile's).
    #[arg(long, allow_negative_numbers = true)]
    pub wind: Option<f64>,
    /// Shipping activity in [0, 1] of the Wenz noise (default: the profile's).
    #[arg(long, allow_negative_numbers = true)]
    pub shipping: Option<f64>,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

const DEFAULT_RANGES: [f64; 8] = [50.0, 100.0, 200.0, 500.0, 1000.0, 2000.0, 3000.0, 5000.0];

/// The layer, the packet size [bit] it is evaluated for (a full packet) and the rows.
fn budget(a: &LinkBudgetArgs) -> Result<(String, Physics, f64, Vec<BudgetRow>)> {
    let profile = auv_lockstep::links::load_profile(&a.profile).map_err(|e| anyhow!("--profile: {e}"))?;
    let Some(mut ph) = profile.physics.clone() else {
        bail!("--profile {}: has no [physics] section (see agents/src/link/physics/README.md)", a.profile);
    };
    if let Some(w) = a.wind {
        ph.wind = w;
    }
    if let Some(s) = a.shipping {
        ph.shipping = s;
    }
    ph.validate("physics").map_err(|e| {
        let flag = match e.field.as_str() {
            "physics.wind" => "--wind",
            "physics.shipping" => "--shipping",
            _ => "--profile",
        };
        anyhow!("{flag}: {e}")
    })?;
    let ranges = if a.range.is_empty() { DEFAULT_RANGES.to_vec() } else { a.range.clone() };
    if let Some(r) = ranges.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
        bail!("--range: {r} is not a range: give metres > 0, e.g. --range 100,500,1000");
    }
    let bytes = profile.payload_limit().unwrap_or(64);
    let bits = profile.frame_bits(bytes);
    let rows = ranges.iter().map(|&r| ph.budget(r, bits)).collect();
    Ok((profile.name, ph, bits, rows))
}

/// Prints the budget; `Ok(true)` on success.
pub fn cmd_link_budget(a: LinkBudgetArgs) -> Result<bool> {
    let (name, ph, bits, rows) = budget(&a)?;
    let r50 = ph.range_at_per(0.5, bits);
    if a.json {
        let v = serde_json::json!({
            "profile": name,
            "frequency_khz": ph.frequency_khz,
            "bandwidth_khz": ph.bandwidth_khz,
            "spreading": ph.spreading,
            "wind": ph.wind,
            "shipping": ph.shipping,
            "bits": bits,
            "range_per_half_m": r50,
            "ranges": rows,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(true);
    }
    outln!(
        "{name}: f_c {} kHz, B {} kHz, SL {} dB re 1 µPa @ 1 m, losses {} dB, k {}, R_b {} bit/s, {:?}, {bits} bit per packet",
        ph.frequency_khz,
        ph.bandwidth_khz,
        ph.source_level,
        ph.losses_db,
        ph.spreading,
        ph.bitrate_bps,
        ph.modulation
    );
    outln!("sea: wind {} m/s, shipping {}; acquisition threshold {} dB", ph.wind, ph.shipping, ph.acquisition_db);
    outln!(
        "{:>9} {:>8} {:>8} {:>8} {:>9} {:>10} {:>8}",
        "range_m",
        "TL_dB",
        "NL_dB",
        "SNR_dB",
        "EbN0_dB",
        "BER",
        "PER"
    );
    for r in &rows {
        let ber = r.ber.map_or("-".to_string(), |b| format!("{b:.3e}"));
        outln!(
            "{:>9.0} {:>8.2} {:>8.2} {:>8.2} {:>9.2} {:>10} {:>8.4}",
            r.range_m,
            r.tl_db,
            r.nl_db,
            r.snr_db,
            r.ebn0_db,
            ber,
            r.per
        );
    }
    match r50 {
        Some(r) => outln!("PER = 0.5 at {r:.0} m"),
        None => outln!("PER stays below 0.5 out to 10 000 km"),
    }
    Ok(true)
}
