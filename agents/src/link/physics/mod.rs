//! The physical layer of the channel engine: the passive sonar equation per packet and receiver.
//!
//! SNR = SL + DI − losses − TL(d) − NL [dB], with TL from [`acoustics::transmission_loss_db`] (Thorp
//! absorption), NL from Wenz's four noise terms over the band (or a fixed level); every other arrival that
//! overlaps a packet at its receiver adds its received power to the noise, chunk by chunk ([`sinr`]).
//! Eb/N0 = SINR·B/R_b (B in Hz, R_b the bit rate: the in-band SINR is *not* taken as Eb/N0), BER from the
//! modulation, PER = 1 − (1 − BER)^bits over payload and overhead bits (or a PER-vs-SNR table). A packet
//! whose SINR at its start is below the acquisition threshold is not detected at all. Levels in dB re 1 µPa,
//! frequencies in kHz, distances in m (module README: the unit convention and the calibration).

pub mod acoustics;
#[cfg(test)]
mod engine_tests;
pub mod modulation;
pub mod sinr;
#[cfg(test)]
mod tests;

use super::check::{ProfileError, perr, positive};
use acoustics::{band_noise_db, db_to_power, power_to_db, transmission_loss_db};
pub use modulation::{Modulation, PerPoint};
use serde::{Deserialize, Serialize};
pub use sinr::{Chunk, Interferer};

/// The reference sea of the calibration: wind 5 m/s, shipping activity 0.5.
pub const REFERENCE_WIND: f64 = 5.0;
/// See [`REFERENCE_WIND`].
pub const REFERENCE_SHIPPING: f64 = 0.5;

/// A profile's physical parameters (`[physics]` in `configs/links/`; module README for each field's source).
///
/// ```toml
/// [physics]
/// enabled = true
/// frequency_khz = 26.0       # centre frequency
/// bandwidth_khz = 16.0
/// source_level = 180.0    # dB re 1 µPa @ 1 m
/// losses_db = 60.0           # implementation losses: the calibration (README)
/// spreading = 1.5            # k: 1 cylindrical, 1.5 practical, 2 spherical
/// bitrate_bps = 720.0        # R_b of Eb/N0 = SINR·B/R_b
/// modulation = "bpsk"        # "qpsk", "fsk", or "table" with per_table = [{ snr_db, per }, …]
/// overhead_bits = 48
/// acquisition_db = -12.0     # SINR at the packet's start below which it is not detected
/// wind = 5.0                 # m/s
/// shipping = 0.5             # 0…1
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Physics {
    /// Whether the physical layer decides receptions (off: the profile behaves as without `[physics]`).
    #[serde(default = "yes")]
    pub enabled: bool,
    /// Centre frequency f_c [kHz].
    pub frequency_khz: f64,
    /// Bandwidth B [kHz].
    pub bandwidth_khz: f64,
    /// Source level SL [dB re 1 µPa @ 1 m].
    pub source_level: f64,
    /// Directivity index DI of the transducers [dB] (0: omnidirectional).
    #[serde(default)]
    pub directivity_db: f64,
    /// Implementation losses [dB] subtracted from the budget: what Thorp and Wenz leave out (multipath,
    /// Doppler, receiver noise figure, the modem's real coding); the calibration parameter.
    #[serde(default)]
    pub losses_db: f64,
    /// Spreading factor k of TL = k·10·log10(d) + α·d/1000, in [1, 2].
    #[serde(default = "practical")]
    pub spreading: f64,
    /// Bit rate R_b [bit/s] of Eb/N0 = SINR·B/R_b.
    pub bitrate_bps: f64,
    /// Modulation (BER formula) or `table`.
    #[serde(default)]
    pub modulation: Modulation,
    /// PER-vs-SNR table of a full packet, for `modulation = "table"`: increasing `snr_db`, non-increasing `per`.
    #[serde(default)]
    pub per_table: Option<Vec<PerPoint>>,
    /// Bits on air besides the payload (header, addresses, CRC) [bit].
    #[serde(default)]
    pub overhead_bits: u32,
    /// Acquisition threshold: the SINR [dB] at a packet's start below which the receiver does not detect it.
    pub acquisition_db: f64,
    /// Wind speed w [m/s] of the Wenz wind term.
    #[serde(default = "reference_wind")]
    pub wind: f64,
    /// Shipping activity s ∈ [0, 1] of the Wenz shipping term.
    #[serde(default = "reference_shipping")]
    pub shipping: f64,
    /// A fixed in-band noise level NL [dB re 1 µPa²] in place of Wenz's.
    #[serde(default)]
    pub noise_level_db: Option<f64>,
}

fn yes() -> bool {
    true
}
fn practical() -> f64 {
    1.5
}
fn reference_wind() -> f64 {
    REFERENCE_WIND
}
fn reference_shipping() -> f64 {
    REFERENCE_SHIPPING
}

fn finite(field: &str, v: f64) -> Result<(), ProfileError> {
    if v.is_finite() { Ok(()) } else { Err(perr(field, format!("{v}: must be a finite number"))) }
}

/// One row of a link budget: the sonar equation at one range for a packet alone on the channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BudgetRow {
    /// Range [m].
    pub range_m: f64,
    /// Transmission loss [dB].
    pub tl_db: f64,
    /// In-band noise level [dB re 1 µPa²].
    pub nl_db: f64,
    /// SNR = SL + DI − losses − TL − NL [dB].
    pub snr_db: f64,
    /// Eb/N0 = SNR + 10·log10(B/R_b) [dB].
    pub ebn0_db: f64,
    /// Bit error rate (`None` with a PER table).
    pub ber: Option<f64>,
    /// Packet error rate, acquisition included.
    pub per: f64,
}

/// The link-level verdict on one reception.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Decoded.
    Received,
    /// SNR (noise alone) below the acquisition threshold.
    Undetected,
    /// Lost to bit errors that the noise alone would have caused.
    Snr,
    /// Lost because of the interference: not acquired, or bit errors the noise alone would not have caused.
    Interference,
}

/// What a receiver makes of one packet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reception {
    /// Received level [dB re 1 µPa].
    pub level_db: f64,
    /// SNR against the ambient noise alone [dB].
    pub snr_db: f64,
    /// Lowest SINR over the packet's chunks [dB] (the number reported per packet).
    pub sinr_db: f64,
    /// SINR of the first chunk, where the receiver acquires the packet [dB].
    pub acquire_sinr_db: f64,
    /// PER with the interference.
    pub per: f64,
    /// PER with the ambient noise alone (≤ `per`).
    pub per_noise: f64,
}

impl Reception {
    /// The verdict for the packet's uniform draw `u` ∈ [0, 1): lost if `u < per`, and then to the noise if
    /// `u < per_noise` as well, else to the interference.
    pub fn verdict(&self, acquisition_db: f64, u: f64) -> Verdict {
        if self.snr_db.is_nan() || self.snr_db < acquisition_db {
            Verdict::Undetected
        } else if self.acquire_sinr_db < acquisition_db {
            Verdict::Interference
        } else if u < self.per_noise {
            Verdict::Snr
        } else if u < self.per {
            Verdict::Interference
        } else {
            Verdict::Received
        }
    }
}

impl Physics {
    /// Checks every field; errors name it as `{field}.name` (`physics.bandwidth_khz`).
    pub fn validate(&self, field: &str) -> Result<(), ProfileError> {
        let f = |n: &str| format!("{field}.{n}");
        positive(&f("frequency_khz"), self.frequency_khz)?;
        positive(&f("bandwidth_khz"), self.bandwidth_khz)?;
        if self.bandwidth_khz > 2.0 * self.frequency_khz {
            return Err(perr(f("bandwidth_khz"), "the band reaches below 0 Hz: at most twice frequency_khz"));
        }
        finite(&f("source_level"), self.source_level)?;
        finite(&f("directivity_db"), self.directivity_db)?;
        finite(&f("losses_db"), self.losses_db)?;
        if !(1.0..=2.0).contains(&self.spreading) {
            return Err(perr(
                f("spreading"),
                format!("{}: k must be in [1, 2] (1 cylindrical, 2 spherical)", self.spreading),
            ));
        }
        positive(&f("bitrate_bps"), self.bitrate_bps)?;
        finite(&f("acquisition_db"), self.acquisition_db)?;
        if !(self.wind.is_finite() && self.wind >= 0.0) {
            return Err(perr(f("wind"), format!("{}: a wind speed is a finite number of m/s ≥ 0", self.wind)));
        }
        if !(0.0..=1.0).contains(&self.shipping) {
            return Err(perr(f("shipping"), format!("{}: shipping activity must be in [0, 1]", self.shipping)));
        }
        if let Some(nl) = self.noise_level_db {
            finite(&f("noise_level_db"), nl)?;
        }
        match (&self.per_table, self.modulation) {
            (None, Modulation::Table) => {
                Err(perr(f("per_table"), "modulation = \"table\" needs per_table = [{ snr_db, per }, …]"))
            }
            (Some(_), m) if m != Modulation::Table => {
                Err(perr(f("per_table"), "a PER table needs modulation = \"table\" (or remove the table)"))
            }
            (Some(t), _) => check_table(&f("per_table"), t),
            (None, _) => Ok(()),
        }
    }

    /// Whether the layer is on.
    pub fn on(&self) -> bool {
        self.enabled
    }

    /// In-band noise level NL [dB re 1 µPa²]: the fixed level, or Wenz at f_c plus 10·log10(B).
    pub fn noise_db(&self) -> f64 {
        self.noise_level_db
            .unwrap_or_else(|| band_noise_db(self.frequency_khz, self.bandwidth_khz, self.shipping, self.wind))
    }

    /// Transmission loss at `d_m` [dB].
    pub fn tl_db(&self, d_m: f64) -> f64 {
        transmission_loss_db(d_m, self.frequency_khz, self.spreading)
    }

    /// Received level at `d_m`: SL + DI − losses − TL [dB re 1 µPa].
    pub fn level_db(&self, d_m: f64) -> f64 {
        self.source_level + self.directivity_db - self.losses_db - self.tl_db(d_m)
    }

    /// 10·log10(B/R_b): what Eb/N0 adds to the in-band SINR [dB].
    pub fn processing_gain_db(&self) -> f64 {
        power_to_db(self.bandwidth_khz * 1000.0 / self.bitrate_bps)
    }

    /// ln of the probability that a chunk carrying `weight` of a `bits`-bit packet survives at `sinr` (linear).
    fn ln_survival(&self, sinr: f64, weight: f64, bits: f64) -> f64 {
        let gain = self.bandwidth_khz * 1000.0 / self.bitrate_bps;
        match (self.modulation.ber(sinr * gain), &self.per_table) {
            (Some(ber), _) => weight * bits * (-ber.min(1.0)).ln_1p(),
            (None, Some(t)) => weight * (-modulation::table_per(t, power_to_db(sinr)).min(1.0)).ln_1p(),
            (None, None) => f64::NEG_INFINITY,
        }
    }

    /// A packet of `bits` bits received at `level_db` over `chunks` (each with its interference), in a
    /// noise of `noise_db` (usually [`Self::noise_db`], computed once per channel).
    pub fn receive(&self, level_db: f64, noise_db: f64, chunks: &[Chunk], bits: f64) -> Reception {
        let (s, n) = (db_to_power(level_db), db_to_power(noise_db));
        let snr = s / n;
        let (mut ln_ps, mut min_sinr) = (0.0, f64::INFINITY);
        for c in chunks {
            let sinr = s / (n + c.interference);
            min_sinr = min_sinr.min(sinr);
            ln_ps += self.ln_survival(sinr, c.weight, bits);
        }
        let first = chunks.first().map_or(snr, |c| s / (n + c.interference));
        Reception {
            level_db,
            snr_db: power_to_db(snr),
            sinr_db: power_to_db(min_sinr.min(snr)),
            acquire_sinr_db: power_to_db(first),
            per: -ln_ps.exp_m1(),
            per_noise: -self.ln_survival(snr, 1.0, bits).exp_m1(),
        }
    }

    /// The link budget at `range_m` for a `bits`-bit packet alone on the channel (PER 1 below acquisition).
    pub fn budget(&self, range_m: f64, bits: f64) -> BudgetRow {
        let (tl_db, nl_db) = (self.tl_db(range_m), self.noise_db());
        let snr_db = self.source_level + self.directivity_db - self.losses_db - tl_db - nl_db;
        let ebn0_db = snr_db + self.processing_gain_db();
        let ber = self.modulation.ber(db_to_power(ebn0_db));
        let per =
            if snr_db < self.acquisition_db { 1.0 } else { -self.ln_survival(db_to_power(snr_db), 1.0, bits).exp_m1() };
        BudgetRow { range_m, tl_db, nl_db, snr_db, ebn0_db, ber, per }
    }

    /// The shortest range [m] at which a `bits`-bit packet alone reaches PER ≥ `per` (bisection to 1 mm;
    /// PER never decreases with range), or `None` if it does not by 10 000 km.
    pub fn range_at_per(&self, per: f64, bits: f64) -> Option<f64> {
        let (mut lo, mut hi) = (1.0, 1e7);
        if self.budget(hi, bits).per < per {
            return None;
        }
        if self.budget(lo, bits).per >= per {
            return Some(lo);
        }
        while hi - lo > 1e-3 {
            let mid = 0.5 * (lo + hi);
            if self.budget(mid, bits).per >= per { hi = mid } else { lo = mid }
        }
        Some(hi)
    }
}

fn check_table(field: &str, t: &[PerPoint]) -> Result<(), ProfileError> {
    if t.is_empty() {
        return Err(perr(field, "is empty: give at least one { snr_db, per } point"));
    }
    for (i, p) in t.iter().enumerate() {
        finite(&format!("{field}[{i}].snr_db"), p.snr_db)?;
        if !(0.0..=1.0).contains(&p.per) {
            return Err(perr(format!("{field}[{i}].per"), format!("{}: a PER must be in [0, 1]", p.per)));
        }
        if i > 0 && p.snr_db <= t[i - 1].snr_db {
            return Err(perr(format!("{field}[{i}].snr_db"), "points must be sorted by strictly increasing snr_db"));
        }
        if i > 0 && p.per > t[i - 1].per {
            return Err(perr(
                format!("{field}[{i}].per"),
                format!("{} > {}: the table is not monotone (PER must not rise with SNR)", p.per, t[i - 1].per),
            ));
        }
    }
    Ok(())
}
