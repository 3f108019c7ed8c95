//! The sonar equation's sea terms: Thorp absorption, transmission loss and Wenz ambient noise.
//!
//! Unit convention: frequencies in **kHz**, distances in **m** (absorption is tabulated per km, so the
//! loss term is α(f)·d/1000), levels in **dB re 1 µPa** (noise spectral density in dB re 1 µPa²/Hz,
//! band noise in dB re 1 µPa² over the band).

/// Thorp's absorption coefficient α(f) [dB/km] at `f_khz` [kHz] (Thorp 1967, as used by ns-3's
/// `UanPropModelThorp` and Stojanovic 2007): for f ≥ 0.4 kHz
/// α = 0.11 f²/(1 + f²) + 44 f²/(4100 + f²) + 2.75·10⁻⁴ f² + 0.003;
/// below 0.4 kHz the low-frequency form α = 0.002 + 0.11 f²/(1 + f²) + 0.011 f².
pub fn thorp_db_per_km(f_khz: f64) -> f64 {
    let f2 = f_khz * f_khz;
    if f_khz >= 0.4 {
        0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003
    } else {
        0.002 + 0.11 * f2 / (1.0 + f2) + 0.011 * f2
    }
}

/// Transmission loss TL = k·10·log10(d) + α(f)·d/1000 [dB] over `d_m` metres at `f_khz`, with spreading
/// factor `k` (1 cylindrical, 1.5 practical, 2 spherical). Distances below 1 m count as 1 m (the reference
/// distance of the source level), so TL ≥ 0.
pub fn transmission_loss_db(d_m: f64, f_khz: f64, k: f64) -> f64 {
    let d = d_m.max(1.0);
    k * 10.0 * d.log10() + thorp_db_per_km(f_khz) * d / 1000.0
}

/// The four Wenz terms at one frequency [dB re 1 µPa²/Hz] (Coates 1989 / Stojanovic 2007 fits of Wenz
/// 1962; the same four as ns-3's `UanNoiseModelDefault`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WenzTerms {
    /// Turbulence: 17 − 30 log f.
    pub turbulence: f64,
    /// Shipping: 40 + 20(s − 0.5) + 26 log f − 60 log(f + 0.03).
    pub shipping: f64,
    /// Wind-driven surface agitation: 50 + 7.5 √w + 20 log f − 40 log(f + 0.4).
    pub wind: f64,
    /// Thermal: −15 + 20 log f.
    pub thermal: f64,
}

impl WenzTerms {
    /// The terms at `f_khz` for shipping activity `s` ∈ [0, 1] and wind speed `w` [m/s].
    pub fn at(f_khz: f64, s: f64, w: f64) -> Self {
        let lf = f_khz.log10();
        Self {
            turbulence: 17.0 - 30.0 * lf,
            shipping: 40.0 + 20.0 * (s - 0.5) + 26.0 * lf - 60.0 * (f_khz + 0.03).log10(),
            wind: 50.0 + 7.5 * w.sqrt() + 20.0 * lf - 40.0 * (f_khz + 0.4).log10(),
            thermal: -15.0 + 20.0 * lf,
        }
    }

    /// The four terms summed as powers [dB re 1 µPa²/Hz].
    pub fn total_db(&self) -> f64 {
        let p: f64 = [self.turbulence, self.shipping, self.wind, self.thermal].iter().map(|l| db_to_power(*l)).sum();
        power_to_db(p)
    }
}

/// Ambient noise level in the band, NL = N(f_c) + 10·log10(B) [dB re 1 µPa²], with N the Wenz spectral
/// density at the centre frequency and B the bandwidth in Hz (the density taken flat across the band).
pub fn band_noise_db(fc_khz: f64, bandwidth_khz: f64, shipping: f64, wind: f64) -> f64 {
    WenzTerms::at(fc_khz, shipping, wind).total_db() + 10.0 * (bandwidth_khz * 1000.0).log10()
}

/// A level in dB as a linear power ratio.
pub fn db_to_power(db: f64) -> f64 {
    10f64.powf(db / 10.0)
}

/// A linear power ratio in dB (−∞ for 0).
pub fn power_to_db(p: f64) -> f64 {
    10.0 * p.log10()
}
