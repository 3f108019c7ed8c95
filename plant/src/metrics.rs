//! Performance measures of Table 3.5, on ground truth, over a configurable window.
//!
//! With e_i = x_i − x_i^* (tracking error) and x_ij − x_ij^* = e_i − e_j (formation error), over the window
//! [t0, t1] of length T:
//!
//! | measure | definition (Table 3.5) |
//! |---|---|
//! | J_x | Σ_i (1/T) ∫ ‖e_i‖² dt |
//! | J_x̃ | Σ_i Σ_{j≠i} (1/T) ∫ ‖e_i − e_j‖² dt (all ordered pairs) |
//! | J_x^s | Σ_i ‖e_i(t1)‖ |
//! | J_x̃^s | Σ_i Σ_{j≠i} ‖e_i(t1) − e_j(t1)‖ |
//! | J_u | Σ_i (1/T) ∫ ‖δu_i‖² dt, δu_i = u_i − u^* (the saturated command) |
//! | J_total | Σ_i ∫ ‖e_i‖² + ‖Σ_{j≠i} (e_i − e_j)‖² dt (no 1/T, and the norm of the sum, as printed) |
//! | t_s, t̃_s | settling of Σ_i ‖e_i‖ and of Σ_i Σ_{j≠i} ‖e_i − e_j‖ into the band, see [`SettlingBand`] |
//!
//! Integrals use the trapezoid rule on the recorded samples (one per T_s). Heading differences are wrapped
//! to (−π, π]. `ErrorStates` chooses whether ‖·‖ runs over the full state (default) or the pose only.

use crate::model::{Input, State};
use serde::{Deserialize, Serialize};

/// One recorded instant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sample {
    /// Time [s].
    pub t: f64,
    /// True state of each vehicle.
    pub truth: Vec<State>,
    /// Desired state x_i^* of each vehicle.
    pub reference: Vec<State>,
    /// Command of each vehicle (saturated, before faults).
    pub command: Vec<Input>,
}

/// The whole run.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Recording {
    /// Desired input u^* (for δu).
    pub u_star: Input,
    /// Samples in time order.
    pub samples: Vec<Sample>,
}

/// Which state components enter ‖e_i‖.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ErrorStates {
    /// All six states (Table 3.5 writes ‖x_i − x_i^*‖ on the full state).
    #[default]
    Full,
    /// p_x, p_y, p_ψ only.
    Pose,
}

/// Band for the settling times: the signal has settled once it stays within
/// max(`fraction` · its peak over the window, `floor`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SettlingBand {
    /// Fraction of the peak (0.02).
    pub fraction: f64,
    /// Absolute floor (0.05).
    pub floor: f64,
}

impl Default for SettlingBand {
    fn default() -> Self {
        Self { fraction: 0.02, floor: 0.05 }
    }
}

/// Evaluation window [t0, t1] with the settings of the measures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricsWindow {
    /// Start [s].
    pub t0: f64,
    /// End [s].
    pub t1: f64,
    /// State components of the error norm.
    #[serde(default)]
    pub states: ErrorStates,
    /// Settling band.
    #[serde(default)]
    pub band: SettlingBand,
}

/// The measures of Table 3.5.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// Window the measures were taken over.
    pub window: [f64; 2],
    /// Tracking error cost J_x.
    pub j_x: f64,
    /// Formation error cost J_x̃.
    pub j_xt: f64,
    /// Steady-state tracking error J_x^s.
    pub j_x_s: f64,
    /// Steady-state formation error J_x̃^s.
    pub j_xt_s: f64,
    /// Control cost J_u.
    pub j_u: f64,
    /// Total cost J_total.
    pub j_total: f64,
    /// Settling time of the tracking error, from t0; `None` if it has not settled by t1.
    pub t_s: Option<f64>,
    /// Settling time of the formation error, from t0; `None` if it has not settled by t1.
    pub t_s_formation: Option<f64>,
}

/// Why metrics could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MetricsError {
    /// Fewer than two samples fall inside the window.
    #[error(
        "metrics window [{t0}, {t1}] s holds {n} samples of the recording; it needs at least 2 (check metrics.window against scenario.duration)"
    )]
    EmptyWindow {
        /// Start.
        t0: f64,
        /// End.
        t1: f64,
        /// Samples inside.
        n: usize,
    },
    /// Samples have inconsistent team sizes.
    #[error("sample at t = {t} has {got} vehicles, expected {expected}")]
    Ragged {
        /// Time of the bad sample.
        t: f64,
        /// Found.
        got: usize,
        /// Expected.
        expected: usize,
    },
}

/// An angle wrapped to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI { w - std::f64::consts::TAU } else { w }
}

fn tracking_errors(s: &Sample, states: ErrorStates) -> Vec<Vec<f64>> {
    let n = match states {
        ErrorStates::Full => 6,
        ErrorStates::Pose => 3,
    };
    s.truth
        .iter()
        .zip(&s.reference)
        .map(|(x, r)| (0..n).map(|j| if j == 2 { wrap_angle(x[j] - r[j]) } else { x[j] - r[j] }).collect())
        .collect()
}

fn norm2(v: impl Iterator<Item = f64>) -> f64 {
    v.map(|x| x * x).sum()
}

struct Instant {
    t: f64,
    track_sq: f64,
    pair_sq: f64,
    total: f64,
    du_sq: f64,
    track_norm: f64,
    pair_norm: f64,
}

fn instant(s: &Sample, u_star: &Input, states: ErrorStates) -> Instant {
    let e = tracking_errors(s, states);
    let n = e.len();
    let mut inst =
        Instant { t: s.t, track_sq: 0.0, pair_sq: 0.0, total: 0.0, du_sq: 0.0, track_norm: 0.0, pair_norm: 0.0 };
    for i in 0..n {
        let ei = norm2(e[i].iter().copied());
        inst.track_sq += ei;
        inst.track_norm += ei.sqrt();
        let mut sum = vec![0.0; e[i].len()];
        for j in (0..n).filter(|&j| j != i) {
            let d: Vec<f64> = e[i].iter().zip(&e[j]).map(|(a, b)| a - b).collect();
            let dij = norm2(d.iter().copied());
            inst.pair_sq += dij;
            inst.pair_norm += dij.sqrt();
            for (acc, x) in sum.iter_mut().zip(&d) {
                *acc += x;
            }
        }
        inst.total += ei + norm2(sum.into_iter());
        inst.du_sq += (s.command[i] - u_star).norm_squared();
    }
    inst
}

fn trapezoid(xs: &[Instant], f: impl Fn(&Instant) -> f64) -> f64 {
    xs.windows(2).map(|w| 0.5 * (w[1].t - w[0].t) * (f(&w[0]) + f(&w[1]))).sum()
}

/// Time from the window start after which `signal` stays within the band; `None` if it ends outside.
fn settling(xs: &[Instant], band: &SettlingBand, signal: impl Fn(&Instant) -> f64) -> Option<f64> {
    let peak = xs.iter().map(&signal).fold(0.0, f64::max);
    let limit = (band.fraction * peak).max(band.floor);
    let t0 = xs[0].t;
    match xs.iter().rposition(|x| signal(x) > limit) {
        None => Some(0.0),
        Some(last) if last + 1 == xs.len() => None,
        Some(last) => Some(xs[last + 1].t - t0),
    }
}

impl Metrics {
    /// Computes every measure of Table 3.5 over `window`.
    pub fn compute(rec: &Recording, window: &MetricsWindow) -> Result<Self, MetricsError> {
        let eps = 1e-9;
        let inside: Vec<&Sample> =
            rec.samples.iter().filter(|s| s.t >= window.t0 - eps && s.t <= window.t1 + eps).collect();
        if inside.len() < 2 {
            return Err(MetricsError::EmptyWindow { t0: window.t0, t1: window.t1, n: inside.len() });
        }
        let n = inside[0].truth.len();
        for s in &inside {
            for got in [s.truth.len(), s.reference.len(), s.command.len()] {
                if got != n {
                    return Err(MetricsError::Ragged { t: s.t, got, expected: n });
                }
            }
        }
        let xs: Vec<Instant> = inside.iter().map(|s| instant(s, &rec.u_star, window.states)).collect();
        let t_first = xs[0].t;
        let last = xs.last().map(|x| x.t).unwrap_or(t_first);
        let span = last - t_first;
        let end = &xs[xs.len() - 1];
        Ok(Self {
            window: [t_first, last],
            j_x: trapezoid(&xs, |x| x.track_sq) / span,
            j_xt: trapezoid(&xs, |x| x.pair_sq) / span,
            j_x_s: end.track_norm,
            j_xt_s: end.pair_norm,
            j_u: trapezoid(&xs, |x| x.du_sq) / span,
            j_total: trapezoid(&xs, |x| x.total),
            t_s: settling(&xs, &window.band, |x| x.track_norm),
            t_s_formation: settling(&xs, &window.band, |x| x.pair_norm),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector6;

    fn window(t0: f64, t1: f64) -> MetricsWindow {
        MetricsWindow { t0, t1, states: ErrorStates::Full, band: SettlingBand::default() }
    }

    /// Two vehicles; vehicle 0 has error `f(t)` on p_x, vehicle 1 none. Reference is zero.
    fn recording(dt: f64, t_end: f64, f: impl Fn(f64) -> f64, u: f64) -> Recording {
        let steps = (t_end / dt).round() as usize;
        Recording {
            u_star: Input::new(170.0, 0.0, 0.0),
            samples: (0..=steps)
                .map(|k| {
                    let t = k as f64 * dt;
                    Sample {
                        t,
                        truth: vec![Vector6::new(f(t), 0.0, 0.0, 0.0, 0.0, 0.0), Vector6::zeros()],
                        reference: vec![Vector6::zeros(); 2],
                        command: vec![Input::new(170.0 + u, 0.0, 0.0), Input::new(170.0, 0.0, 0.0)],
                    }
                })
                .collect(),
        }
    }

    #[test]
    fn constant_errors_by_hand() {
        // e_0 = 2 on p_x, e_1 = 0: J_x = 4; pairs (0,1),(1,0) each ‖2‖² ⇒ J_x̃ = 8; J_x^s = 2; J_x̃^s = 4;
        // δu_0 = 3 ⇒ J_u = 9; J_total = ∫ (4 + 4) + (0 + 4) dt over 10 s = 120.
        let rec = recording(0.2, 10.0, |_| 2.0, 3.0);
        let m = Metrics::compute(&rec, &window(0.0, 10.0)).unwrap();
        assert!((m.j_x - 4.0).abs() < 1e-12);
        assert!((m.j_xt - 8.0).abs() < 1e-12);
        assert!((m.j_x_s - 2.0).abs() < 1e-12);
        assert!((m.j_xt_s - 4.0).abs() < 1e-12);
        assert!((m.j_u - 9.0).abs() < 1e-12);
        assert!((m.j_total - 120.0).abs() < 1e-9);
        assert_eq!(m.t_s, None, "a constant error never settles");
    }

    #[test]
    fn ramp_integrals_by_hand() {
        // e = a t on [0, T]: (1/T) ∫ a² t² dt = a² T² / 3.
        let (a, t) = (0.5, 8.0);
        let rec = recording(1e-3, t, |s| a * s, 0.0);
        let m = Metrics::compute(&rec, &window(0.0, t)).unwrap();
        assert!((m.j_x / (a * a * t * t / 3.0) - 1.0).abs() < 1e-6, "{}", m.j_x);
        assert!((m.j_x_s - a * t).abs() < 1e-9);
    }

    #[test]
    fn window_selects_samples() {
        let rec = recording(0.2, 10.0, |t| if t < 5.0 { 100.0 } else { 1.0 }, 0.0);
        let m = Metrics::compute(&rec, &window(5.0, 10.0)).unwrap();
        assert!((m.j_x - 1.0).abs() < 1e-12);
        assert!(matches!(Metrics::compute(&rec, &window(20.0, 30.0)), Err(MetricsError::EmptyWindow { .. })));
    }

    #[test]
    fn settling_time_of_an_exponential() {
        // n(t) = 10 e^{−t/τ}: band = 0.2 (2 % of 10 > 0.05), so t_s = τ ln 50 within one sample.
        let tau = 2.0;
        let dt = 0.01;
        let rec = recording(dt, 20.0, |t| 10.0 * (-t / tau).exp(), 0.0);
        let m = Metrics::compute(&rec, &window(0.0, 20.0)).unwrap();
        let want = tau * 50f64.ln();
        let got = m.t_s.unwrap();
        assert!((got - want).abs() <= dt + 1e-9, "{got} vs {want}");
        // The formation signal is 2·n(t) with the same relative band ⇒ same settling time.
        assert!((m.t_s_formation.unwrap() - got).abs() <= dt + 1e-9);
        // A small signal below the floor has settled from the start.
        let rec = recording(0.2, 4.0, |_| 0.01, 0.0);
        assert_eq!(Metrics::compute(&rec, &window(0.0, 4.0)).unwrap().t_s, Some(0.0));
    }

    #[test]
    fn heading_errors_wrap() {
        let mut rec = recording(0.2, 1.0, |_| 0.0, 0.0);
        for s in &mut rec.samples {
            s.truth[0][2] = 2.0 * std::f64::consts::PI + 0.1;
        }
        let m = Metrics::compute(&rec, &window(0.0, 1.0)).unwrap();
        assert!((m.j_x - 0.01).abs() < 1e-12);
    }

    #[test]
    fn pose_only_ignores_velocities() {
        let mut rec = recording(0.2, 1.0, |_| 0.0, 0.0);
        for s in &mut rec.samples {
            s.truth[1][3] = 1.0;
        }
        let full = Metrics::compute(&rec, &window(0.0, 1.0)).unwrap();
        let pose = Metrics::compute(&rec, &MetricsWindow { states: ErrorStates::Pose, ..window(0.0, 1.0) }).unwrap();
        assert!((full.j_x - 1.0).abs() < 1e-12);
        assert_eq!(pose.j_x, 0.0);
    }

    use std::f64::consts::{PI, TAU};

    /// A recording with explicit per-sample truth and reference, zero δu.
    fn explicit(ts: &[f64], truth: impl Fn(f64) -> Vec<State>, reference: impl Fn(f64) -> Vec<State>) -> Recording {
        Recording {
            u_star: Input::zeros(),
            samples: ts
                .iter()
                .map(|&t| {
                    let x = truth(t);
                    let n = x.len();
                    Sample { t, truth: x, reference: reference(t), command: vec![Input::zeros(); n] }
                })
                .collect(),
        }
    }

    fn px(v: f64) -> State {
        Vector6::new(v, 0.0, 0.0, 0.0, 0.0, 0.0)
    }

    #[test]
    fn wrap_angle_by_hand() {
        // (−π, π]: π stays, −π maps to π; angles beyond π come back by whole turns.
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(0.0), 0.0);
        assert_eq!(wrap_angle(0.5), 0.5);
        assert_eq!(wrap_angle(-0.5), -0.5);
        for (a, want) in [
            (1.5 * PI, -0.5 * PI),
            (-1.5 * PI, 0.5 * PI),
            (4.0, 4.0 - TAU),
            (-4.0, TAU - 4.0),
            (7.0, 7.0 - TAU),
            (3.0 * TAU + 1.0, 1.0),
            (-3.0 * TAU - 1.0, -1.0),
        ] {
            let got = wrap_angle(a);
            assert!((got - want).abs() < 1e-12, "wrap_angle({a}) = {got}, want {want}");
            assert!(got > -PI && got <= PI);
        }
    }

    #[test]
    fn heading_error_beyond_pi_takes_the_short_way() {
        // ψ = 3.5 vs ψ* = 0: the error is 3.5 − 2π ≈ −2.783, not 3.5; ψ = 0 vs ψ* = 3.5 gives +2.783.
        let e = 3.5 - TAU;
        for (x, r, want) in [(3.5, 0.0, e), (0.0, 3.5, -e), (1.0, 1.0 + 1.5 * PI, 0.5 * PI)] {
            let heading = |v: f64| vec![Vector6::new(0.0, 0.0, v, 0.0, 0.0, 0.0), Vector6::zeros()];
            let rec = explicit(&[0.0, 1.0], |_| heading(x), |_| heading(r));
            let m = Metrics::compute(&rec, &window(0.0, 1.0)).unwrap();
            assert!((m.j_x - want * want).abs() < 1e-12, "x = {x}, r = {r}: {}", m.j_x);
            assert!((m.j_x_s - want.abs()).abs() < 1e-12);
        }
    }

    #[test]
    fn nonzero_reference_is_subtracted() {
        // Vehicle 0: x = (5, 1, 0.3, 2, 0, 0.1), x* = (3, 4, 0.1, 2, 1, 0.1) ⇒ e_0 = (2, −3, 0.2, 0, −1, 0).
        // Vehicle 1: x = (−1, 2, 0, 0, 0, 0), x* = (−2, 2, 0, 0, 0.5, 0) ⇒ e_1 = (1, 0, 0, 0, −0.5, 0).
        // ‖e_0‖² = 14.04, ‖e_1‖² = 1.25, e_0 − e_1 = (1, −3, 0.2, 0, −0.5, 0), ‖·‖² = 10.29.
        let truth = |_| vec![Vector6::new(5.0, 1.0, 0.3, 2.0, 0.0, 0.1), Vector6::new(-1.0, 2.0, 0.0, 0.0, 0.0, 0.0)];
        let reference =
            |_| vec![Vector6::new(3.0, 4.0, 0.1, 2.0, 1.0, 0.1), Vector6::new(-2.0, 2.0, 0.0, 0.0, 0.5, 0.0)];
        let rec = explicit(&[2.0, 3.0, 4.0], truth, reference);
        let m = Metrics::compute(&rec, &window(2.0, 4.0)).unwrap();
        assert!((m.j_x - (14.04 + 1.25)).abs() < 1e-9, "{}", m.j_x);
        assert!((m.j_xt - 2.0 * 10.29).abs() < 1e-9, "{}", m.j_xt);
        assert!((m.j_x_s - (14.04f64.sqrt() + 1.25f64.sqrt())).abs() < 1e-9);
        assert!((m.j_xt_s - 2.0 * 10.29f64.sqrt()).abs() < 1e-9);
        // J_total: with N = 2, Σ_{j≠i}(e_i − e_j) = ±(e_0 − e_1), so the integrand is 14.04 + 1.25 + 2·10.29
        // over 2 s.
        assert!((m.j_total - 2.0 * (14.04 + 1.25 + 2.0 * 10.29)).abs() < 1e-9, "{}", m.j_total);
        // The pose-only norm keeps (2, −3, 0.2) and (1, 0, 0).
        let pose = Metrics::compute(&rec, &MetricsWindow { states: ErrorStates::Pose, ..window(2.0, 4.0) }).unwrap();
        assert!((pose.j_x - (13.04 + 1.0)).abs() < 1e-9, "{}", pose.j_x);
        assert!((pose.j_xt - 2.0 * 10.04).abs() < 1e-9, "{}", pose.j_xt);
        // Truth equal to a nonzero reference is no error at all.
        let rec = explicit(&[0.0, 1.0], reference, reference);
        let m = Metrics::compute(&rec, &window(0.0, 1.0)).unwrap();
        assert_eq!((m.j_x, m.j_xt, m.j_total), (0.0, 0.0, 0.0));
    }

    #[test]
    fn three_vehicles_by_hand() {
        // e = 1, 2, 4 on p_x. Pairs: |1−2| = 1, |1−4| = 3, |2−4| = 2, each twice ⇒ J_x̃ = 2(1 + 9 + 4) = 28,
        // J_x̃^s = 2(1 + 3 + 2) = 12. Σ_{j≠i}(e_i − e_j) = 3e_i − 7 = −4, −1, 5 ⇒ J_total integrand
        // = (1 + 4 + 16) + (16 + 1 + 25) = 63.
        let rec = explicit(&[0.0, 0.5, 1.5], |_| vec![px(1.0), px(2.0), px(4.0)], |_| vec![Vector6::zeros(); 3]);
        let m = Metrics::compute(&rec, &window(0.0, 1.5)).unwrap();
        assert_eq!(m.j_x, 21.0);
        assert_eq!(m.j_xt, 28.0);
        assert_eq!(m.j_x_s, 7.0);
        assert_eq!(m.j_xt_s, 12.0);
        assert_eq!(m.j_total, 63.0 * 1.5);
    }

    #[test]
    fn trapezoid_on_uneven_samples() {
        // e(t) on p_x: 0 at t = 1, 2 at t = 2, 2 at t = 4 ⇒ ‖e‖² = 0, 4, 4: ∫ = 0.5·1·4 + 2·4 = 10 over T = 3.
        let e = |t: f64| if t < 1.5 { 0.0 } else { 2.0 };
        let rec = explicit(&[1.0, 2.0, 4.0], |t| vec![px(e(t)), Vector6::zeros()], |_| vec![Vector6::zeros(); 2]);
        let m = Metrics::compute(&rec, &window(1.0, 4.0)).unwrap();
        assert_eq!(m.window, [1.0, 4.0]);
        assert!((m.j_x - 10.0 / 3.0).abs() < 1e-12, "{}", m.j_x);
        assert!((m.j_xt - 20.0 / 3.0).abs() < 1e-12, "{}", m.j_xt);
        // J_total integrand 4 + 4 + 4 = 12 where e = 2: ∫ = 0.5·1·12 + 2·12 = 30.
        assert!((m.j_total - 30.0).abs() < 1e-12, "{}", m.j_total);
    }

    #[test]
    fn control_cost_is_about_u_star() {
        // u* = (170, 10, −2), u_0 = (173, 6, −2), u_1 = u* ⇒ ‖δu_0‖² = 9 + 16 = 25 for the whole window.
        let mut rec = recording(0.5, 2.0, |_| 0.0, 0.0);
        rec.u_star = Input::new(170.0, 10.0, -2.0);
        for s in &mut rec.samples {
            s.command = vec![Input::new(173.0, 6.0, -2.0), rec.u_star];
        }
        let m = Metrics::compute(&rec, &window(0.0, 2.0)).unwrap();
        assert!((m.j_u - 25.0).abs() < 1e-12, "{}", m.j_u);
    }

    #[test]
    fn window_edges_and_sample_counts() {
        let rec = explicit(&[0.0, 1.0, 2.0, 3.0], |t| vec![px(t), Vector6::zeros()], |_| vec![Vector6::zeros(); 2]);
        // Edges are inclusive, and the reported window is that of the samples used.
        let m = Metrics::compute(&rec, &window(1.0, 2.0)).unwrap();
        assert_eq!(m.window, [1.0, 2.0]);
        assert_eq!(m.j_x_s, 2.0);
        // Samples up to 1e-9 s outside an edge still count (t0 − 0.5e-9, t1 + 0.5e-9).
        let m = Metrics::compute(&rec, &window(1.0 + 0.5e-9, 2.0 - 0.5e-9)).unwrap();
        assert_eq!(m.window, [1.0, 2.0]);
        // Samples further out do not.
        let m = Metrics::compute(&rec, &window(0.5, 3.5)).unwrap();
        assert_eq!(m.window, [1.0, 3.0]);
        let m = Metrics::compute(&rec, &window(-1.0, 2.5)).unwrap();
        assert_eq!(m.window, [0.0, 2.0]);
        // Exactly two samples are enough; one or none are not.
        assert!(Metrics::compute(&rec, &window(0.0, 1.0)).is_ok());
        assert_eq!(
            Metrics::compute(&rec, &window(1.0, 1.5)),
            Err(MetricsError::EmptyWindow { t0: 1.0, t1: 1.5, n: 1 })
        );
        assert_eq!(
            Metrics::compute(&rec, &window(1.2, 1.5)),
            Err(MetricsError::EmptyWindow { t0: 1.2, t1: 1.5, n: 0 })
        );
    }

    #[test]
    fn ragged_samples_are_rejected() {
        let ok = explicit(&[0.0, 1.0], |_| vec![Vector6::zeros(); 2], |_| vec![Vector6::zeros(); 2]);
        assert!(Metrics::compute(&ok, &window(0.0, 1.0)).is_ok());
        let mut bad = ok.clone();
        bad.samples[1].truth.pop();
        assert_eq!(
            Metrics::compute(&bad, &window(0.0, 1.0)),
            Err(MetricsError::Ragged { t: 1.0, got: 1, expected: 2 })
        );
        let mut bad = ok.clone();
        bad.samples[1].reference.push(Vector6::zeros());
        assert_eq!(
            Metrics::compute(&bad, &window(0.0, 1.0)),
            Err(MetricsError::Ragged { t: 1.0, got: 3, expected: 2 })
        );
        let mut bad = ok;
        bad.samples[0].command.pop();
        assert_eq!(
            Metrics::compute(&bad, &window(0.0, 1.0)),
            Err(MetricsError::Ragged { t: 0.0, got: 1, expected: 2 })
        );
    }

    #[test]
    fn settling_time_of_a_step_from_a_late_window_start() {
        // Tracking norm 10 until t = 2.5, then 0.1: band = max(0.02·10, 0.05) = 0.2; the last sample outside is
        // t = 2.5, so the signal is settled from t = 3.0, i.e. 2.0 s after t0 = 1.0.
        let ts: Vec<f64> = (0..=12).map(|k| k as f64 * 0.5).collect();
        let rec = explicit(
            &ts,
            |t| vec![px(if t <= 2.5 { 10.0 } else { 0.1 }), Vector6::zeros()],
            |_| vec![Vector6::zeros(); 2],
        );
        let m = Metrics::compute(&rec, &window(1.0, 6.0)).unwrap();
        assert_eq!(m.t_s, Some(2.0));
        // The formation norm is 2·10 then 2·0.1 = 0.2 against the band max(0.02·20, 0.05) = 0.4: same time.
        assert_eq!(m.t_s_formation, Some(2.0));
    }

    #[test]
    fn settling_band_edge_counts_as_inside() {
        // Constant tracking norm 0.5 with floor 0.5 and no fraction: exactly on the band edge ⇒ settled from t0.
        let rec = recording(0.5, 2.0, |_| 0.5, 0.0);
        let w = MetricsWindow { band: SettlingBand { fraction: 0.0, floor: 0.5 }, ..window(0.0, 2.0) };
        let m = Metrics::compute(&rec, &w).unwrap();
        assert_eq!(m.t_s, Some(0.0));
        // The formation norm 2·0.5 = 1 is outside up to the end.
        assert_eq!(m.t_s_formation, None);
        // With the fraction: band = 0.5 · peak; the norm drops from 4 to 2 (= band) at t = 1, settled at 1.
        let rec = recording(0.5, 2.0, |t| if t < 0.75 { 4.0 } else { 2.0 }, 0.0);
        let w = MetricsWindow { band: SettlingBand { fraction: 0.5, floor: 0.0 }, ..window(0.0, 2.0) };
        assert_eq!(Metrics::compute(&rec, &w).unwrap().t_s, Some(1.0));
    }
}

#[cfg(test)]
mod properties {
    use super::*;
    use nalgebra::Vector6;
    use proptest::prelude::*;

    proptest! {
        /// Σ_{i≠j} ‖e_i − e_j‖² = 2N Σ‖e_i‖² − 2‖Σ e_i‖² ⇒ J_x̃ ≤ 2N·J_x for every recording, and J_total is at
        /// least T·J_x.
        #[test]
        fn pairwise_cost_is_bounded_by_tracking_cost(
            n in 2usize..6,
            steps in 2usize..20,
            vals in proptest::collection::vec(-5.0f64..5.0, 6 * 6 * 20),
        ) {
            let samples = (0..steps)
                .map(|k| Sample {
                    t: k as f64 * 0.2,
                    truth: (0..n).map(|i| Vector6::from_fn(|r, _| vals[(k * 6 + i) * 6 + r] * 0.3)).collect(),
                    reference: vec![Vector6::zeros(); n],
                    command: vec![Input::zeros(); n],
                })
                .collect();
            let rec = Recording { u_star: Input::zeros(), samples };
            let w = MetricsWindow { t0: 0.0, t1: 100.0, states: ErrorStates::Full, band: SettlingBand::default() };
            let m = Metrics::compute(&rec, &w).unwrap();
            prop_assert!(m.j_xt <= 2.0 * n as f64 * m.j_x * (1.0 + 1e-12) + 1e-12);
            let span = (steps - 1) as f64 * 0.2;
            prop_assert!(m.j_total >= span * m.j_x * (1.0 - 1e-12) - 1e-12);
        }
    }
}
