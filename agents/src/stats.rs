//! The run statistics of one control unit, and of a whole run once merged: one type from the controller's
//! design report, through the unit's bookkeeping and the end-of-run summary on the wire, to the `stats` of
//! `metrics.json`.
//!
//! Every figure is declared once, in [`unit_stats!`] below, with its merge rule (how two units' figures
//! combine). Adding a counter is one line there, plus the code that counts it.

use serde::{Deserialize, Serialize};

/// A fault estimate as a controller received it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FdiEvent {
    /// Vehicle the estimate is of.
    pub vehicle: u16,
    /// Step before which it was delivered.
    pub step: u64,
    /// Γ̂.
    pub gamma_hat: [f64; 3],
    /// Detection delay behind it [s], when known.
    pub delay: Option<f64>,
}

/// How two units' values of one figure combine.
mod merge {
    /// Counters add up.
    pub fn sum(a: &mut u64, b: &u64) {
        *a += *b;
    }
    /// The larger, where both report one (a spectral radius: the team is as stable as its worst unit).
    pub fn max(a: &mut Option<f64>, b: &Option<f64>) {
        *a = match (*a, *b) {
            (Some(x), Some(y)) => Some(x.max(y)),
            (x, y) => x.or(y),
        };
    }
    /// The sum, where any unit reports one (a predicted cost summed over units).
    pub fn sum_some(a: &mut Option<f64>, b: &Option<f64>) {
        *a = match (*a, *b) {
            (Some(x), Some(y)) => Some(x + y),
            (x, y) => x.or(y),
        };
    }
    /// The first unit's (a team-wide figure only one unit reports).
    pub fn first<T: Clone>(a: &mut Option<T>, b: &Option<T>) {
        if a.is_none() {
            a.clone_from(b);
        }
    }
    /// Every unit's entries.
    pub fn extend<T: Clone>(a: &mut Vec<T>, b: &[T]) {
        a.extend_from_slice(b);
    }
}

/// A figure that must be finite on the wire (strict decoding of the end-of-run summary).
pub trait Finite {
    /// The first non-finite value, if any.
    fn all_finite(&self) -> bool;
}

impl Finite for u64 {
    fn all_finite(&self) -> bool {
        true
    }
}
impl Finite for Option<f64> {
    fn all_finite(&self) -> bool {
        self.is_none_or(f64::is_finite)
    }
}
impl Finite for Vec<f64> {
    fn all_finite(&self) -> bool {
        self.iter().all(|v| v.is_finite())
    }
}
impl Finite for Option<Vec<f64>> {
    fn all_finite(&self) -> bool {
        self.as_deref().unwrap_or(&[]).iter().all(|v| v.is_finite())
    }
}
impl Finite for Vec<FdiEvent> {
    fn all_finite(&self) -> bool {
        self.iter().all(|e| e.gamma_hat.iter().all(|v| v.is_finite()) && e.delay.is_none_or(f64::is_finite))
    }
}

macro_rules! unit_stats {
    ($( $(#[$attr:meta])* $name:ident : $ty:ty => $merge:ident, )*) => {
        /// One unit's statistics, or a run's once every unit's are [`UnitStats::add`]ed.
        #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct UnitStats {
            $( $(#[$attr])* pub $name: $ty, )*
        }

        impl UnitStats {
            /// Adds another unit's figures, each by its merge rule.
            pub fn add(&mut self, o: &UnitStats) {
                $( merge::$merge(&mut self.$name, &o.$name); )*
            }

            /// The name of the first figure holding a non-finite value.
            pub fn first_non_finite(&self) -> Option<&'static str> {
                $( if !Finite::all_finite(&self.$name) { return Some(stringify!($name)); } )*
                None
            }
        }
    };
}

unit_stats! {
    /// Every unit step's solve time [s]. Carried to the plant; a run's `metrics.json` gives their mean,
    /// median and maximum instead (the run takes them out when it summarises them).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    solve_times: Vec<f64> => extend,
    /// Steps on which a unit fell back from its nominal problem.
    fallbacks: u64 => sum,
    /// MPC solves by the unconstrained minimiser (the fast path, bounds inactive).
    qp_unconstrained: u64 => sum,
    /// MPC solves by the warm-started active set (the fast path, bounds active).
    qp_active_set: u64 => sum,
    /// MPC solves by Clarabel (the equality forms, `solver = "clarabel"`, and the fast path's fallbacks).
    qp_clarabel: u64 => sum,
    /// `solver = "checked"`: the largest |Δu| [N, N·m] between the fast path and Clarabel on the same QP.
    #[serde(skip_serializing_if = "Option::is_none")]
    qp_check_difference: Option<f64> => max,
    /// Unit steps that failed and held the previous command.
    failed_steps: u64 => sum,
    /// Share messages offered to the links.
    messages_offered: u64 => sum,
    /// FDI reports delivered to controllers.
    fdi_deliveries: u64 => sum,
    /// Riccati iterations of the designs, summed over units (t_Iter), redesigns included.
    riccati_iterations: u64 => sum,
    /// Largest predicted closed-loop spectral radius of the designs.
    predicted_spectral_radius: Option<f64> => max,
    /// Neighbour-steps without usable data (lost, late beyond `links.max_age`, or never sent); counted only
    /// for schemes whose agents share data.
    absent_neighbour_steps: u64 => sum,
    /// Online redesigns after FDI estimates, summed over units.
    redesigns: u64 => sum,
    /// Riccati iterations of those redesigns (included in `riccati_iterations`).
    redesign_iterations: u64 => sum,
    /// The post-fault cost the designs predicted at their last redesign, summed over units (performance
    /// indices [4.14], [4.24], [4.37], [4.49]; games only).
    #[serde(skip_serializing_if = "Option::is_none")]
    predicted_cost: Option<f64> => sum_some,
    /// Bargaining weights α of the cooperative design in use at the end of the run (Algorithm 3.1).
    #[serde(skip_serializing_if = "Option::is_none")]
    alpha: Option<Vec<f64>> => first,
    /// Every fault estimate delivered to a controller (emulated FDI, or feedback FDI in HIL runs).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    fdi_events: Vec<FdiEvent> => extend,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_rules() {
        let a = UnitStats {
            solve_times: vec![0.1],
            fallbacks: 2,
            predicted_spectral_radius: Some(0.5),
            predicted_cost: Some(1.0),
            alpha: Some(vec![0.2, 0.8]),
            ..UnitStats::default()
        };
        let b = UnitStats {
            solve_times: vec![0.3],
            fallbacks: 1,
            predicted_spectral_radius: Some(0.9),
            predicted_cost: Some(2.0),
            alpha: Some(vec![0.5, 0.5]),
            ..UnitStats::default()
        };
        let mut m = a.clone();
        m.add(&b);
        assert_eq!(m.solve_times, vec![0.1, 0.3]);
        assert_eq!(m.fallbacks, 3);
        assert_eq!(m.predicted_spectral_radius, Some(0.9));
        assert_eq!(m.predicted_cost, Some(3.0));
        assert_eq!(m.alpha, Some(vec![0.2, 0.8]));
        let mut z = UnitStats::default();
        z.add(&a);
        assert_eq!(z, a, "adding to the empty statistics is the identity");
    }

    #[test]
    fn non_finite_figures_are_named() {
        assert_eq!(UnitStats::default().first_non_finite(), None);
        let s = UnitStats { predicted_spectral_radius: Some(f64::NAN), ..UnitStats::default() };
        assert_eq!(s.first_non_finite(), Some("predicted_spectral_radius"));
        let e = FdiEvent { vehicle: 1, step: 3, gamma_hat: [0.6, 1.0, 1.0], delay: Some(f64::INFINITY) };
        let s = UnitStats { fdi_events: vec![e], ..UnitStats::default() };
        assert_eq!(s.first_non_finite(), Some("fdi_events"));
    }
}
