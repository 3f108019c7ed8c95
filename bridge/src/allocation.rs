//! Thruster allocation: generalized force τ = [τ_u, τ_v, τ_r] ↦ per-thruster thrust and back.
//!
//! The layout is a set of horizontal thrusters, each at a body position `(x, y)` [m] (x forward, y
//! starboard) pointing at `angle` [rad] from the x axis, with its own thrust range `[min, max]` [N]
//! (asymmetric thrusters push harder forward than in reverse). The configuration matrix `T` (3 × n) maps
//! thrusts to τ: column i is `[cos α, sin α, x sin α − y cos α]`.
//!
//! Allocation is `f = T⁺ τ + (I − T⁺T) c`, with `T⁺` the Moore–Penrose pseudo-inverse and `c` the
//! midpoint of each thruster's range: the null-space term moves the solution towards the centre of the
//! feasible box without changing τ (it is zero for symmetric thrusters). If the result leaves the box,
//! the τ part is scaled uniformly (`f = s T⁺τ + (I − T⁺T) c`, largest feasible `s ∈ [0, 1]`), so the
//! achieved τ keeps the commanded direction. The achieved τ for measured thrusts is `T f`.
//!
//! ```toml
//! [[thruster]]
//! x = 0.3
//! y = 0.2
//! angle_deg = -45.0
//! min = -353.6
//! max = 353.6
//! ```

use nalgebra::{DMatrix, DVector, Vector3};
use serde::{Deserialize, Serialize};

/// One horizontal thruster of the layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThrusterSpec {
    /// Position forward of the centre of gravity [m].
    pub x: f64,
    /// Position to starboard of the centre of gravity [m].
    pub y: f64,
    /// Direction of positive thrust, from the body x axis towards y [deg].
    pub angle_deg: f64,
    /// Largest reverse thrust (≤ 0) [N].
    pub min: f64,
    /// Largest forward thrust (≥ 0) [N].
    pub max: f64,
}

/// A thruster layout, as written in a config (`[[thruster]]` tables).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThrusterLayout {
    /// The thrusters, in CAN node order.
    pub thruster: Vec<ThrusterSpec>,
}

/// An invalid layout; the message names the field and the fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LayoutError {
    /// A field of one thruster is out of range.
    #[error("thruster[{index}].{field} = {value}: {fix}")]
    Field {
        /// Thruster index in the layout.
        index: usize,
        /// Field name.
        field: &'static str,
        /// Offending value.
        value: f64,
        /// What would be accepted.
        fix: &'static str,
    },
    /// The thrusters cannot produce every τ direction.
    #[error("thruster layout has rank {rank} < 3: add or turn thrusters so surge, sway and yaw are all controllable")]
    RankDeficient {
        /// Rank of the configuration matrix.
        rank: usize,
    },
    /// Fewer than three thrusters.
    #[error("thruster layout has {0} thrusters: at least 3 are needed for surge, sway and yaw")]
    TooFew(usize),
}

impl ThrusterLayout {
    /// The default vectored layout: four horizontal thrusters at ±45°, at (±0.3, ±0.2) m, each sized so that
    /// every τ inside the box `|τ_u| ≤ tau_max[0]`, `|τ_v| ≤ tau_max[1]`, `|τ_r| ≤ tau_max[2]` is producible
    /// without saturation (Table 3.1: 400 N, 400 N, 100 N·m ⇒ 353.6 N per thruster).
    pub fn vectored_four(tau_max: [f64; 3]) -> Self {
        let (a, b) = (0.3, 0.2);
        let c = std::f64::consts::FRAC_1_SQRT_2;
        // |f_i| = |±τu ± τv ± τr/(a+b)| / (4c) for the pseudo-inverse of this symmetric layout.
        let f = (tau_max[0].abs() + tau_max[1].abs() + tau_max[2].abs() / (a + b)) / (4.0 * c);
        let f = (f * 10.0).ceil() / 10.0;
        let t = |x: f64, y: f64, angle_deg: f64| ThrusterSpec { x, y, angle_deg, min: -f, max: f };
        Self { thruster: vec![t(a, b, -45.0), t(a, -b, 45.0), t(-a, b, 45.0), t(-a, -b, -45.0)] }
    }

    /// Checks every field; the error names the thruster and the field.
    pub fn validate(&self) -> Result<(), LayoutError> {
        if self.thruster.len() < 3 {
            return Err(LayoutError::TooFew(self.thruster.len()));
        }
        for (index, t) in self.thruster.iter().enumerate() {
            let field = |field, value, fix| Err(LayoutError::Field { index, field, value, fix });
            for (name, v) in [("x", t.x), ("y", t.y), ("angle_deg", t.angle_deg)] {
                if !v.is_finite() {
                    return field(name, v, "must be a finite number");
                }
            }
            if !t.min.is_finite() || t.min > 0.0 {
                return field("min", t.min, "must be a finite number ≤ 0 (largest reverse thrust)");
            }
            if !t.max.is_finite() || t.max < 0.0 {
                return field("max", t.max, "must be a finite number ≥ 0 (largest forward thrust)");
            }
            if t.max - t.min <= 0.0 {
                return field("max", t.max, "max − min must be > 0");
            }
        }
        Ok(())
    }
}

/// Result of one allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct Allocated {
    /// Thrust per thruster [N], within each thruster's range.
    pub thrust: Vec<f64>,
    /// Uniform scale applied to the commanded τ (1 = not saturated).
    pub scale: f64,
    /// The τ these thrusts produce (`scale · τ` when scaled).
    pub tau: Vector3<f64>,
}

/// Allocation for a validated layout (the matrices are computed once).
#[derive(Debug, Clone)]
pub struct ThrusterAllocation {
    layout: ThrusterLayout,
    t: DMatrix<f64>,
    t_pinv: DMatrix<f64>,
    /// (I − T⁺T) c: the null-space offset towards the middle of each thruster's range.
    null_offset: DVector<f64>,
    lo: DVector<f64>,
    hi: DVector<f64>,
}

const FEAS_EPS: f64 = 1e-9;

impl ThrusterAllocation {
    /// Builds the allocation; fails on an invalid or rank-deficient layout.
    pub fn new(layout: ThrusterLayout) -> Result<Self, LayoutError> {
        layout.validate()?;
        let n = layout.thruster.len();
        let mut t = DMatrix::zeros(3, n);
        for (i, th) in layout.thruster.iter().enumerate() {
            let (s, c) = th.angle_deg.to_radians().sin_cos();
            t[(0, i)] = c;
            t[(1, i)] = s;
            t[(2, i)] = th.x * s - th.y * c;
        }
        let rank = t.rank(1e-9);
        if rank < 3 {
            return Err(LayoutError::RankDeficient { rank });
        }
        // Full row rank: T⁺ = Tᵀ (T Tᵀ)⁻¹.
        let ttt = &t * t.transpose();
        let inv = ttt.try_inverse().ok_or(LayoutError::RankDeficient { rank })?;
        let t_pinv = t.transpose() * inv;
        let lo = DVector::from_iterator(n, layout.thruster.iter().map(|t| t.min));
        let hi = DVector::from_iterator(n, layout.thruster.iter().map(|t| t.max));
        let mid = (&lo + &hi) * 0.5;
        let projector = DMatrix::identity(n, n) - &t_pinv * &t;
        let null_offset = projector * mid;
        Ok(Self { layout, t, t_pinv, null_offset, lo, hi })
    }

    /// The layout this allocation was built from.
    pub fn layout(&self) -> &ThrusterLayout {
        &self.layout
    }

    /// Number of thrusters.
    pub fn len(&self) -> usize {
        self.layout.thruster.len()
    }

    /// Always false for a valid layout (at least 3 thrusters).
    pub fn is_empty(&self) -> bool {
        self.layout.thruster.is_empty()
    }

    /// τ ↦ per-thruster thrust. Non-finite τ components are treated as zero.
    pub fn allocate(&self, tau: &Vector3<f64>) -> Allocated {
        let tau = tau.map(|v| if v.is_finite() { v } else { 0.0 });
        let tau_d = DVector::from_column_slice(tau.as_slice());
        let a = &self.t_pinv * tau_d;
        let (base, dir) = if self.feasible(&self.null_offset) {
            (self.null_offset.clone(), a)
        } else {
            // The null-space offset alone is out of range: scale the whole vector (0 is always feasible).
            (DVector::zeros(self.len()), a + &self.null_offset)
        };
        let scale = self.max_scale(&base, &dir);
        let mut f = base + dir * scale;
        for i in 0..f.len() {
            f[i] = f[i].clamp(self.lo[i], self.hi[i]);
        }
        let achieved = self.achieved(f.as_slice());
        Allocated { thrust: f.as_slice().to_vec(), scale, tau: achieved }
    }

    /// The τ produced by the given per-thruster thrusts (`T f`); missing entries count as zero.
    pub fn achieved(&self, thrust: &[f64]) -> Vector3<f64> {
        let mut tau = Vector3::zeros();
        for (i, f) in thrust.iter().take(self.len()).enumerate() {
            let f = if f.is_finite() { *f } else { 0.0 };
            for r in 0..3 {
                tau[r] += self.t[(r, i)] * f;
            }
        }
        tau
    }

    fn feasible(&self, f: &DVector<f64>) -> bool {
        f.iter().zip(self.lo.iter().zip(self.hi.iter())).all(|(v, (l, h))| *v >= l - FEAS_EPS && *v <= h + FEAS_EPS)
    }

    /// Largest s ∈ [0, 1] with base + s·dir inside the box (base itself is inside).
    fn max_scale(&self, base: &DVector<f64>, dir: &DVector<f64>) -> f64 {
        let mut s: f64 = 1.0;
        for i in 0..dir.len() {
            let d = dir[i];
            if d > 0.0 {
                s = s.min(((self.hi[i] - base[i]) / d).max(0.0));
            } else if d < 0.0 {
                s = s.min(((self.lo[i] - base[i]) / d).max(0.0));
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const LIMITS: [f64; 3] = [400.0, 400.0, 100.0];

    fn default_alloc() -> ThrusterAllocation {
        ThrusterAllocation::new(ThrusterLayout::vectored_four(LIMITS)).unwrap()
    }

    fn asymmetric() -> ThrusterAllocation {
        let mut l = ThrusterLayout::vectored_four(LIMITS);
        // The two front thrusters are weaker in reverse.
        for t in &mut l.thruster[..2] {
            t.min = -0.6 * t.max;
        }
        ThrusterAllocation::new(l).unwrap()
    }

    #[test]
    fn default_layout_reaches_table_3_1_corners() {
        let a = default_alloc();
        assert!((a.layout().thruster[0].max - 353.6).abs() < 1e-9);
        for su in [-1.0, 1.0] {
            for sv in [-1.0, 1.0] {
                for sr in [-1.0, 1.0] {
                    let tau = Vector3::new(400.0 * su, 400.0 * sv, 100.0 * sr);
                    let r = a.allocate(&tau);
                    assert_eq!(r.scale, 1.0, "{tau:?}");
                    assert!((r.tau - tau).norm() < 1e-9);
                }
            }
        }
    }

    #[test]
    fn round_trip_pure_axes() {
        let a = default_alloc();
        for tau in [Vector3::new(400.0, 0.0, 0.0), Vector3::new(0.0, -400.0, 0.0), Vector3::new(0.0, 0.0, 100.0)] {
            let r = a.allocate(&tau);
            assert!((a.achieved(&r.thrust) - tau).norm() < 1e-9);
        }
        // Surge only: all four push equally.
        let r = a.allocate(&Vector3::new(100.0, 0.0, 0.0));
        for f in &r.thrust {
            assert!((f - 100.0 / (4.0 * std::f64::consts::FRAC_1_SQRT_2)).abs() < 1e-9);
        }
    }

    #[test]
    fn saturation_keeps_direction() {
        let a = default_alloc();
        let tau = Vector3::new(3000.0, -1000.0, 250.0);
        let r = a.allocate(&tau);
        assert!(r.scale < 1.0 && r.scale > 0.0);
        assert!((r.tau - tau * r.scale).norm() < 1e-6);
        assert!(r.thrust.iter().any(|f| (f.abs() - 353.6).abs() < 1e-9), "one thruster at its limit");
    }

    #[test]
    fn null_space_centres_asymmetric_thrusters() {
        let a = asymmetric();
        let r = a.allocate(&Vector3::zeros());
        assert!(r.tau.norm() < 1e-9);
        // The null-space vector of this layout is (1, 1, −1, −1): zero τ biases the weak-reverse front pair
        // forward and the rear pair backward, without changing τ.
        assert!(r.thrust[0] > 1.0 && r.thrust[1] > 1.0 && r.thrust[2] < -1.0 && r.thrust[3] < -1.0, "{r:?}");
        for (f, t) in r.thrust.iter().zip(&a.layout().thruster) {
            assert!(*f >= t.min && *f <= t.max);
        }
        // Reverse surge uses the weaker reverse range: saturates earlier than forward.
        let fwd = a.allocate(&Vector3::new(900.0, 0.0, 0.0));
        let rev = a.allocate(&Vector3::new(-900.0, 0.0, 0.0));
        assert!(rev.scale < fwd.scale);
    }

    #[test]
    fn invalid_layouts_are_named() {
        let mut l = ThrusterLayout::vectored_four(LIMITS);
        l.thruster[2].min = 5.0;
        let e = ThrusterAllocation::new(l).unwrap_err().to_string();
        assert!(e.contains("thruster[2].min"), "{e}");
        let parallel = ThrusterLayout {
            thruster: (0..4).map(|_| ThrusterSpec { x: 0.0, y: 0.0, angle_deg: 0.0, min: -1.0, max: 1.0 }).collect(),
        };
        assert!(matches!(ThrusterAllocation::new(parallel), Err(LayoutError::RankDeficient { .. })));
        assert!(matches!(ThrusterAllocation::new(ThrusterLayout { thruster: vec![] }), Err(LayoutError::TooFew(0))));
    }

    #[test]
    fn layout_from_toml() {
        let l: ThrusterLayout = toml::from_str(
            "[[thruster]]\nx = 0.3\ny = 0.2\nangle_deg = -45.0\nmin = -100.0\nmax = 150.0\n\
             [[thruster]]\nx = 0.3\ny = -0.2\nangle_deg = 45.0\nmin = -100.0\nmax = 150.0\n\
             [[thruster]]\nx = -0.3\ny = 0.0\nangle_deg = 90.0\nmin = -100.0\nmax = 150.0\n",
        )
        .unwrap();
        assert!(ThrusterAllocation::new(l).is_ok());
        assert!(toml::from_str::<ThrusterLayout>("[[thruster]]\nx = 1.0\nbogus = 2\n").is_err());
    }

    #[test]
    fn non_finite_input_is_zero() {
        let a = default_alloc();
        let r = a.allocate(&Vector3::new(f64::NAN, f64::INFINITY, 0.0));
        assert!(r.thrust.iter().all(|f| f.abs() < 1e-12));
    }

    proptest! {
        #[test]
        fn within_limits_round_trips(u in -400.0..400.0f64, v in -400.0..400.0f64, r in -100.0..100.0f64) {
            let a = default_alloc();
            let tau = Vector3::new(u, v, r);
            let out = a.allocate(&tau);
            prop_assert_eq!(out.scale, 1.0);
            prop_assert!((a.achieved(&out.thrust) - tau).norm() < 1e-8);
        }

        #[test]
        fn always_feasible_and_direction_kept(u in -5e3..5e3f64, v in -5e3..5e3f64, r in -2e3..2e3f64, asym in any::<bool>()) {
            let a = if asym { asymmetric() } else { default_alloc() };
            let tau = Vector3::new(u, v, r);
            let out = a.allocate(&tau);
            for (f, t) in out.thrust.iter().zip(&a.layout().thruster) {
                prop_assert!(*f >= t.min - 1e-9 && *f <= t.max + 1e-9);
            }
            prop_assert!((0.0..=1.0).contains(&out.scale));
            prop_assert!((out.tau - tau * out.scale).norm() < 1e-6 * (1.0 + tau.norm()));
        }
    }
}
