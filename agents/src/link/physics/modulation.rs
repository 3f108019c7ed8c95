//! Bit and packet error rates: coherent BPSK/QPSK, non-coherent binary FSK, or a measured PER-vs-SNR table.

use serde::{Deserialize, Serialize};

/// The complementary error function erfc(x), to ≈ 1e-14 relative: the Maclaurin series of erf below
/// |x| = 2, the continued fraction erfc(x) = e^(−x²)/√π · 1/(x + ½/(x + 1/(x + 3⁄2/(x + …)))) above.
pub fn erfc(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    if x < 0.0 {
        return 2.0 - erfc(-x);
    }
    if x < 2.0 {
        // erf(x) = 2/√π · Σ (−1)ⁿ x^(2n+1) / (n! (2n+1))
        let (mut term, mut sum, x2) = (x, x, x * x);
        for n in 1..80 {
            term *= -x2 / n as f64;
            let add = term / (2 * n + 1) as f64;
            sum += add;
            if add.abs() < 1e-17 * sum.abs() {
                break;
            }
        }
        return 1.0 - sum * std::f64::consts::FRAC_2_SQRT_PI;
    }
    if x > 27.0 {
        return 0.0;
    }
    let mut f = x;
    for n in (1..=60).rev() {
        f = x + (n as f64 / 2.0) / f;
    }
    (-x * x).exp() / (std::f64::consts::PI.sqrt() * f)
}

/// The modulation that turns Eb/N0 into a bit error rate (or a table that turns SINR into a PER).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Modulation {
    /// Coherent BPSK: BER = ½·erfc(√(Eb/N0)).
    #[default]
    Bpsk,
    /// Coherent Gray-coded QPSK: the same BER per bit as BPSK, ½·erfc(√(Eb/N0)).
    Qpsk,
    /// Non-coherent binary FSK: BER = ½·exp(−Eb/2N0).
    Fsk,
    /// A measured PER-vs-SNR table (`per_table`): for coded modems, whose packet error is not a function of
    /// an uncoded BER.
    Table,
}

impl Modulation {
    /// Bit error rate at `ebn0` (a linear ratio, not dB); `None` for [`Modulation::Table`].
    pub fn ber(self, ebn0: f64) -> Option<f64> {
        let e = ebn0.max(0.0);
        match self {
            Modulation::Bpsk | Modulation::Qpsk => Some(0.5 * erfc(e.sqrt())),
            Modulation::Fsk => Some(0.5 * (-e / 2.0).exp()),
            Modulation::Table => None,
        }
    }
}

/// One point of a PER-vs-SNR table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerPoint {
    /// In-band SINR [dB].
    pub snr_db: f64,
    /// Packet error rate of a full packet at that SINR.
    pub per: f64,
}

/// A PER at `snr_db` from a table sorted by increasing `snr_db` with non-increasing `per`: linear in dB
/// between points, the first point's PER below the table, the last one's above.
pub fn table_per(table: &[PerPoint], snr_db: f64) -> f64 {
    let (Some(first), Some(last)) = (table.first(), table.last()) else { return 1.0 };
    if snr_db.is_nan() || snr_db <= first.snr_db {
        return first.per;
    }
    if snr_db >= last.snr_db {
        return last.per;
    }
    let i = table.partition_point(|p| p.snr_db <= snr_db);
    let (a, b) = (table[i - 1], table[i]);
    a.per + (b.per - a.per) * (snr_db - a.snr_db) / (b.snr_db - a.snr_db)
}

/// PER of a packet of `bits` bits (payload and overhead) with independent bit errors: 1 − (1 − BER)^bits.
pub fn per_from_ber(ber: f64, bits: f64) -> f64 {
    if bits <= 0.0 {
        return 0.0;
    }
    -(bits * (-ber.clamp(0.0, 1.0)).ln_1p()).exp_m1()
}
