//! Formation geometry, the virtual leader [3.2] and the formation errors [3.3]–[3.5], [3.20]–[3.22].
//!
//! The desired state of vehicle i is x_i^*(k) = x^*(k) + [d_i; 0], where x^*(k) is the virtual leader
//! and d_i the vehicle's pose offset; x_ij^* = x_i^* − x_j^* = d_i − d_j (Table 3.3 gives these pairwise).
//! Offsets enter only position states, whose columns of A are the identity, so x_i^* obeys [3.2] too.

use crate::graph::FormationGraph;
use auv_plant::{Discretization, Input, State, VehicleId};
use nalgebra::{DVector, Matrix3, Vector3};

/// Why a formation was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FormationError {
    /// A pair names an unknown vehicle.
    #[error("formation pair {0}–{1} names a vehicle that is not in the team")]
    UnknownVehicle(VehicleId, VehicleId),
    /// Offsets around a cycle do not sum to zero.
    #[error(
        "formation offsets do not close: going round the pairs, {0}'s offset comes out as {1:?} and as {2:?}; make the pair offsets sum to zero around every cycle"
    )]
    NotClosed(VehicleId, [f64; 3], [f64; 3]),
    /// The pairs leave some vehicle without an offset.
    #[error("formation pairs do not reach vehicle(s) {0}: add a pair that links each vehicle")]
    Unreached(String),
    /// A non-finite number.
    #[error("formation offset of {0} is not finite")]
    NotFinite(VehicleId),
}

/// Desired pose offsets d_i of every vehicle from the virtual leader.
#[derive(Debug, Clone, PartialEq)]
pub struct Formation {
    offsets: Vec<Vector3<f64>>,
}

impl Formation {
    /// Offsets given directly, one per vehicle in team order.
    pub fn from_offsets(offsets: Vec<Vector3<f64>>) -> Self {
        Self { offsets }
    }

    /// Offsets from pairwise x_ij^* = d_i − d_j (Table 3.3), anchored by d_anchor; every cycle of the
    /// pairs must close within `tol`.
    pub fn from_pairs(
        ids: &[VehicleId],
        pairs: &[(VehicleId, VehicleId, [f64; 3])],
        anchor: (VehicleId, [f64; 3]),
        tol: f64,
    ) -> Result<Self, FormationError> {
        let idx = |id: VehicleId| ids.iter().position(|x| *x == id);
        let mut edges = Vec::with_capacity(pairs.len());
        for (i, j, d) in pairs {
            let (Some(a), Some(b)) = (idx(*i), idx(*j)) else {
                return Err(FormationError::UnknownVehicle(*i, *j));
            };
            if d.iter().any(|v| !v.is_finite()) {
                return Err(FormationError::NotFinite(*i));
            }
            edges.push((a, b, Vector3::from(*d)));
        }
        let Some(root) = idx(anchor.0) else {
            return Err(FormationError::UnknownVehicle(anchor.0, anchor.0));
        };
        let mut d: Vec<Option<Vector3<f64>>> = vec![None; ids.len()];
        d[root] = Some(Vector3::from(anchor.1));
        let mut stack = vec![root];
        while let Some(k) = stack.pop() {
            let dk = d[k].unwrap_or_default();
            for (a, b, off) in &edges {
                // d_a − d_b = off
                let (other, value) = if *a == k {
                    (*b, dk - off)
                } else if *b == k {
                    (*a, dk + off)
                } else {
                    continue;
                };
                match d[other] {
                    None => {
                        d[other] = Some(value);
                        stack.push(other);
                    }
                    Some(existing) if (existing - value).abs().max() > tol => {
                        return Err(FormationError::NotClosed(ids[other], existing.into(), value.into()));
                    }
                    Some(_) => {}
                }
            }
        }
        let missing: Vec<String> =
            d.iter().enumerate().filter(|(_, x)| x.is_none()).map(|(i, _)| ids[i].to_string()).collect();
        if !missing.is_empty() {
            return Err(FormationError::Unreached(missing.join(", ")));
        }
        Ok(Self { offsets: d.into_iter().map(|x| x.unwrap_or_default()).collect() })
    }

    /// d_i of every vehicle.
    pub fn offsets(&self) -> &[Vector3<f64>] {
        &self.offsets
    }

    /// x_i^* given the leader state.
    pub fn desired(&self, i: usize, leader: &State) -> State {
        let mut x = *leader;
        for j in 0..3 {
            x[j] += self.offsets[i][j];
        }
        x
    }

    /// x_ij^* on the pose (the velocities of the offsets are zero).
    pub fn pair(&self, i: usize, j: usize) -> Vector3<f64> {
        self.offsets[i] - self.offsets[j]
    }
}

/// The virtual leader x^*(k+1) = A x^*(k) + B u^* [3.2].
#[derive(Debug, Clone, PartialEq)]
pub struct VirtualLeader {
    model: Discretization,
    initial: State,
    u_star: Input,
    cache: (u64, State),
}

impl VirtualLeader {
    /// Leader starting at `initial`, driven by the constant `u_star`.
    pub fn new(model: Discretization, initial: State, u_star: Input) -> Self {
        Self { model, initial, u_star, cache: (0, initial) }
    }

    /// Desired input u^*.
    pub fn u_star(&self) -> Input {
        self.u_star
    }

    /// x^*(k); steps forward from the last query (O(1) per step in a run), restarting if k goes back.
    pub fn at(&mut self, k: u64) -> State {
        if k < self.cache.0 {
            self.cache = (0, self.initial);
        }
        while self.cache.0 < k {
            self.cache.1 = self.model.a * self.cache.1 + self.model.b * self.u_star;
            self.cache.0 += 1;
        }
        self.cache.1
    }
}

/// x_o shifted to where vehicle j would be if it were in formation relative to vehicle o:
/// x_o + [d_j − d_o; 0].
pub fn shift_offset(x_o: &State, formation: &Formation, o: usize, j: usize) -> State {
    let mut x = *x_o;
    let d = formation.offsets[j] - formation.offsets[o];
    for r in 0..3 {
        x[r] += d[r];
    }
    x
}

/// What one unit can form of the formation errors [3.20] from what it knows: relative states always, the
/// pinning term only with the leader state (a unit with `leader` None — an agent with g_i = 0 — never
/// uses x^*, so its errors do not depend on it).
#[derive(Debug, Clone, Copy)]
pub struct LocalView<'a> {
    /// W = ℒ + G.
    pub w: &'a nalgebra::DMatrix<f64>,
    /// G = diag(g_i).
    pub gains: &'a [f64],
    /// The offsets d_i.
    pub formation: &'a Formation,
    /// x^*(k), when the unit sees the leader.
    pub leader: Option<&'a State>,
}

impl LocalView<'_> {
    /// The state taken for a vehicle the unit has not heard from, when the unit sees the leader: on its
    /// reference (the thesis's assumption for non-neighbours in [3.31]). A unit that does not see the
    /// leader assumes nothing (None): in [`LocalView::error`] such a vehicle then contributes nothing to a
    /// row, i.e. it is taken in formation relative to that row's vehicle — for the agent's own row, relative
    /// to the agent itself.
    pub fn absent(&self, j: usize) -> Option<State> {
        self.leader.map(|l| self.formation.desired(j, l))
    }

    /// e_row = Σ_{n∈N_row} a_rn (x_row − x_n − x_rn^*) + g_row (x_row − x_row^*) [3.20], with `estimate(n)`
    /// the unit's x̂_n (None: n contributes nothing, i.e. it is taken in formation relative to `row`) and the
    /// pinning term only when the leader is known. Zero if x̂_row is not known.
    pub fn error(&self, row: usize, estimate: impl Fn(usize) -> Option<State>) -> State {
        let Some(x_row) = estimate(row) else { return State::zeros() };
        let mut e = State::zeros();
        for n in 0..self.w.ncols() {
            let a = -self.w[(row, n)];
            if n == row || a == 0.0 {
                continue;
            }
            if let Some(x_n) = estimate(n) {
                let mut diff = x_row - x_n;
                let d = self.formation.pair(row, n);
                for r in 0..3 {
                    diff[r] -= d[r];
                }
                diff[2] = wrap_angle(diff[2]);
                e += diff * a;
            }
        }
        let g = self.gains.get(row).copied().unwrap_or(0.0);
        if let Some(l) = self.leader
            && g != 0.0
        {
            e += state_error(&x_row, &self.formation.desired(row, l)) * g;
        }
        e
    }
}

/// An angle wrapped to (−π, π], as every controller computes its heading errors.
///
/// Not [`auv_plant::metrics::wrap_angle`], on purpose: this one shifts by π before and after the
/// remainder, so it rounds differently (wrap_angle(0.1) = 0.10000000000000009 here, 0.1 there; about half
/// of all small angles differ in the last bit). The two agree to within a few ulps of |a| + π, but the recorded
/// trajectory digests (tests/digests) depend on these exact bits, so the controllers keep this arithmetic
/// and the plant's metrics keep theirs.
pub fn wrap_angle(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI { w + std::f64::consts::TAU } else { w }
}

/// δx = x − x^* with the heading error wrapped to (−π, π].
pub fn state_error(x: &State, reference: &State) -> State {
    let mut d = x - reference;
    d[2] = wrap_angle(d[2]);
    d
}

/// The correction vehicle j makes towards its lane x_j^* = x^* + its offset, δu = −K (x − x_j^*), K the
/// single-vehicle LQR gain; zero when x^* (`leader`) is unknown. Used to carry a stale neighbour state
/// forward where none of its inputs is known.
pub fn lane_correction(
    gain: &nalgebra::Matrix3x6<f64>,
    formation: &Formation,
    j: usize,
    x: &State,
    leader: Option<State>,
) -> Input {
    leader.map_or_else(Input::zeros, |l| -(gain * state_error(x, &formation.desired(j, &l))))
}

/// δX = [(x_1 − x_1^*)ᵀ … (x_N − x_N^*)ᵀ]ᵀ, the augmented state error [3.5].
pub fn state_errors(states: &[State], desired: &[State]) -> Vec<State> {
    states.iter().zip(desired).map(|(x, r)| x - r).collect()
}

/// e_i = (w_i ⊗ I_6) δX = Σ_j w_ij δx_j [3.21], equivalently [3.20]:
/// Σ_{j∈N_i} a_ij (x_i − x_j − x_ij^*) + g_i (x_i − x_i^*).
pub fn formation_error(graph: &FormationGraph, i: usize, delta_x: &[State]) -> State {
    let w = graph.w();
    let mut e = State::zeros();
    for (j, dx) in delta_x.iter().enumerate() {
        let wij = w[(i, j)];
        if wij != 0.0 {
            e += dx * wij;
        }
    }
    e
}

/// E = (W ⊗ I_6) δX [3.5] for the whole team, stacked.
pub fn team_formation_error(graph: &FormationGraph, delta_x: &[State]) -> DVector<f64> {
    let n = graph.len();
    let mut e = DVector::zeros(6 * n);
    for i in 0..n {
        e.rows_mut(6 * i, 6).copy_from(&formation_error(graph, i, delta_x));
    }
    e
}

/// The cruise velocities of the virtual leader: the fixed point v = A_vv v + B_v u^* of the model's
/// velocity rows, or None when those rows depend on the pose or have no unique fixed point (then the pose
/// alone does not determine x^*, and the observer is refused).
pub fn cruise_velocity(model: &Discretization, u_star: &Input) -> Option<Vector3<f64>> {
    let a = &model.a;
    if (3..6).any(|r| (0..3).any(|c| a[(r, c)] != 0.0)) {
        return None;
    }
    let a_vv: Matrix3<f64> = a.fixed_view::<3, 3>(3, 3).into_owned();
    let b_v = model.b.fixed_view::<3, 3>(3, 0) * u_star;
    let v = (Matrix3::identity() - a_vv).try_inverse()? * b_v;
    v.iter().all(|x| x.is_finite()).then_some(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::Topology;
    use auv_plant::{OperatingPoint, VehicleParams, zoh};
    use nalgebra::Vector6;

    #[test]
    fn wrap_angle_agrees_with_the_plants_to_a_few_ulps() {
        let pi = std::f64::consts::PI;
        assert_eq!(wrap_angle(pi), pi);
        assert_eq!(wrap_angle(-pi), pi);
        for k in -2000..=2000 {
            let a = k as f64 * 0.01;
            let (ours, plant) = (wrap_angle(a), auv_plant::metrics::wrap_angle(a));
            assert!((ours - plant).abs() <= 4.0 * f64::EPSILON * (a.abs() + pi), "{a}: {ours} vs {plant}");
        }
    }

    fn ids(n: usize) -> Vec<VehicleId> {
        (1..=n as i64).map(|i| VehicleId::new(i).unwrap()).collect()
    }

    fn table_3_3() -> Vec<(VehicleId, VehicleId, [f64; 3])> {
        let v = ids(5);
        vec![
            (v[0], v[1], [0.0, 2.0, 0.0]),
            (v[1], v[2], [0.0, 2.0, 0.0]),
            (v[2], v[3], [0.0, -6.0, 0.0]),
            (v[3], v[4], [0.0, -2.0, 0.0]),
            (v[4], v[0], [0.0, 4.0, 0.0]),
        ]
    }

    #[test]
    fn table_3_3_closes_into_a_line() {
        let v = ids(5);
        let f = Formation::from_pairs(&v, &table_3_3(), (v[0], [0.0; 3]), 1e-9).unwrap();
        let ys: Vec<f64> = f.offsets().iter().map(|d| d[1]).collect();
        assert_eq!(ys, vec![0.0, -2.0, -4.0, 2.0, 4.0]);
        for (i, j, d) in table_3_3() {
            let (a, b) = (v.iter().position(|x| *x == i).unwrap(), v.iter().position(|x| *x == j).unwrap());
            assert_eq!(f.pair(a, b), Vector3::from(d));
        }
    }

    #[test]
    fn offsets_that_do_not_close_are_rejected() {
        let v = ids(5);
        let mut pairs = table_3_3();
        pairs[4].2 = [0.0, 3.0, 0.0];
        assert!(matches!(
            Formation::from_pairs(&v, &pairs, (v[0], [0.0; 3]), 1e-9),
            Err(FormationError::NotClosed(..))
        ));
        pairs.truncate(2);
        assert!(
            matches!(Formation::from_pairs(&v, &pairs, (v[0], [0.0; 3]), 1e-9), Err(FormationError::Unreached(ref s)) if s == "4, 5")
        );
    }

    #[test]
    fn formation_error_matches_3_20() {
        let v = ids(5);
        let g = FormationGraph::new(&v, &Topology::Ring, &[1.0, 0.0, 0.5, 0.0, 0.0]).unwrap();
        let f = Formation::from_pairs(&v, &table_3_3(), (v[0], [0.0; 3]), 1e-9).unwrap();
        let leader = Vector6::new(3.0, 1.0, 0.1, 1.0, 0.0, 0.0);
        let desired: Vec<State> = (0..5).map(|i| f.desired(i, &leader)).collect();
        let states: Vec<State> = (0..5).map(|i| Vector6::from_fn(|r, _| (i * 7 + r) as f64 * 0.13 - 0.4)).collect();
        let dx = state_errors(&states, &desired);
        for i in 0..5 {
            // [3.20] written out with the relative offsets.
            let mut e = State::zeros();
            for j in g.neighbours(i) {
                let mut xij_star = State::zeros();
                xij_star.fixed_rows_mut::<3>(0).copy_from(&f.pair(i, j));
                e += states[i] - states[j] - xij_star;
            }
            e += (states[i] - desired[i]) * g.leader_gains()[i];
            assert!((formation_error(&g, i, &dx) - e).abs().max() < 1e-12);
        }
        let big = team_formation_error(&g, &dx);
        assert!((big.rows(6, 6) - formation_error(&g, 1, &dx)).abs().max() < 1e-15);
    }

    /// The exact bits of the shift-by-π arithmetic that the trajectory digests depend on (see [`wrap_angle`]),
    /// computed by hand with IEEE fmod: shifting by −π instead of +π is the same angle but other bits.
    #[test]
    #[allow(clippy::approx_constant)] // −3.14 is an angle near −π, not an approximation of it
    fn wrap_angle_keeps_its_exact_bits() {
        assert_eq!(wrap_angle(0.1), 0.10000000000000009);
        assert_eq!(wrap_angle(-3.14), -3.14);
        assert_eq!(wrap_angle(-15.99), 2.8595559215387585);
        assert_eq!(wrap_angle(7.0), 0.7168146928204138);
    }

    #[test]
    fn wrap_angle_and_state_error_known_values() {
        let pi = std::f64::consts::PI;
        for (a, want) in
            [(0.0, 0.0), (0.5, 0.5), (-0.5, -0.5), (3.0 * pi / 2.0, -pi / 2.0), (-3.0 * pi / 2.0, pi / 2.0)]
        {
            assert!((wrap_angle(a) - want).abs() < 1e-12, "{a}: {}", wrap_angle(a));
        }
        assert!((wrap_angle(7.0) - (7.0 - 2.0 * pi)).abs() < 1e-12);
        let x = Vector6::new(1.0, 2.0, 3.0, 0.5, 0.25, -0.125);
        let r = Vector6::new(0.5, -1.0, -3.0, 0.0, 1.0, 0.0);
        let d = state_error(&x, &r);
        assert_eq!((d[0], d[1]), (0.5, 3.0));
        assert!((d[2] - (6.0 - 2.0 * pi)).abs() < 1e-12, "heading wrapped: {}", d[2]);
        assert_eq!((d[3], d[4], d[5]), (0.5, -0.75, -0.125));
        // The stacked errors are plain differences (no wrap: [3.5] is linear).
        let e = state_errors(&[x, r], &[r, r]);
        assert_eq!(e, vec![x - r, State::zeros()]);
    }

    #[test]
    fn offsets_shift_and_desired_states_by_hand() {
        let f = Formation::from_offsets(vec![Vector3::new(0.0, 0.0, 0.0), Vector3::new(1.0, -2.0, 0.5)]);
        assert_eq!(f.offsets(), &[Vector3::zeros(), Vector3::new(1.0, -2.0, 0.5)]);
        assert_eq!(f.pair(1, 0), Vector3::new(1.0, -2.0, 0.5));
        assert_eq!(f.pair(0, 1), Vector3::new(-1.0, 2.0, -0.5));
        let leader = Vector6::new(10.0, 20.0, 0.1, 1.0, 0.0, 0.0);
        assert_eq!(f.desired(1, &leader), Vector6::new(11.0, 18.0, 0.6, 1.0, 0.0, 0.0));
        assert_eq!(f.desired(0, &leader), leader);
        let x_o = Vector6::new(1.0, 1.0, 0.0, 0.3, 0.2, 0.1);
        assert_eq!(shift_offset(&x_o, &f, 0, 1), Vector6::new(2.0, -1.0, 0.5, 0.3, 0.2, 0.1));
        assert_eq!(shift_offset(&x_o, &f, 1, 0), Vector6::new(0.0, 3.0, -0.5, 0.3, 0.2, 0.1));
        assert_eq!(shift_offset(&x_o, &f, 1, 1), x_o);
    }

    #[test]
    fn from_pairs_rejects_unknown_and_non_finite() {
        let v = ids(3);
        let stranger = VehicleId::new(9).unwrap();
        let pairs = vec![(v[0], v[1], [1.0, 0.0, 0.0]), (v[1], v[2], [1.0, 0.0, 0.0])];
        let f = Formation::from_pairs(&v, &pairs, (v[1], [5.0, 5.0, 0.0]), 1e-9).unwrap();
        // d_1 − d_2 = 1 and d_2 − d_3 = 1 around d_2 = 5: d = [6, 5, 4] in x.
        let xs: Vec<f64> = f.offsets().iter().map(|d| d[0]).collect();
        assert_eq!(xs, vec![6.0, 5.0, 4.0]);
        assert!(f.offsets().iter().all(|d| d[1] == 5.0));
        assert_eq!(
            Formation::from_pairs(&v, &[(v[0], stranger, [0.0; 3])], (v[0], [0.0; 3]), 1e-9),
            Err(FormationError::UnknownVehicle(v[0], stranger))
        );
        assert_eq!(
            Formation::from_pairs(&v, &[(stranger, v[0], [0.0; 3])], (v[0], [0.0; 3]), 1e-9),
            Err(FormationError::UnknownVehicle(stranger, v[0]))
        );
        assert_eq!(
            Formation::from_pairs(&v, &pairs, (stranger, [0.0; 3]), 1e-9),
            Err(FormationError::UnknownVehicle(stranger, stranger))
        );
        assert_eq!(
            Formation::from_pairs(&v, &[(v[1], v[0], [0.0, f64::NAN, 0.0])], (v[0], [0.0; 3]), 1e-9),
            Err(FormationError::NotFinite(v[1]))
        );
        // A cycle that closes exactly is accepted even with no tolerance at all; one that closes to within
        // the tolerance is accepted, one just outside it is not.
        let mut exact = pairs.clone();
        exact.push((v[2], v[0], [-2.0, 0.0, 0.0]));
        assert!(Formation::from_pairs(&v, &exact, (v[0], [0.0; 3]), 0.0).is_ok());
        let mut cyc = pairs.clone();
        cyc.push((v[2], v[0], [-2.0 + 1e-7, 0.0, 0.0]));
        assert!(Formation::from_pairs(&v, &cyc, (v[0], [0.0; 3]), 1e-6).is_ok());
        assert!(matches!(Formation::from_pairs(&v, &cyc, (v[0], [0.0; 3]), 1e-8), Err(FormationError::NotClosed(..))));
    }

    /// [3.20] from a unit's view, against numbers written out by hand on a 3-vehicle path 1–2–3 with g = [1, 0, 0].
    #[test]
    fn local_view_error_by_hand() {
        let v = ids(3);
        let e = |a: usize, b: usize| [v[a], v[b]];
        let g = FormationGraph::new(&v, &Topology::Edges(vec![e(0, 1), e(1, 2)]), &[2.0, 0.0, 0.0]).unwrap();
        let w = g.w();
        let f = Formation::from_offsets(vec![
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.0, -2.0, 0.0),
            Vector3::new(0.0, -4.0, 0.0),
        ]);
        let leader = Vector6::new(1.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        let xs = [
            Vector6::new(1.5, 0.0, 0.0, 1.0, 0.0, 0.0),
            Vector6::new(1.0, -1.0, 0.2, 1.0, 0.0, 0.0),
            Vector6::new(1.0, -4.5, 0.0, 0.5, 0.0, 0.0),
        ];
        let seen = LocalView { w: &w, gains: g.leader_gains(), formation: &f, leader: Some(&leader) };
        // Row 0: a_01 (x_0 − x_1 − (d_0 − d_1)) + g_0 (x_0 − x_0^*) = [0.5, −1, −0.2, 0…] + 2·[0.5, 0, 0, 0…].
        let e0 = seen.error(0, |n| Some(xs[n]));
        assert!((e0 - Vector6::new(1.5, -1.0, -0.2, 0.0, 0.0, 0.0)).abs().max() < 1e-12, "{e0}");
        // Row 1 (not pinned): (x_1 − x_0 − (−2 e_y)) + (x_1 − x_2 − (2 e_y)) = [−0.5, 1, 0.2, 0] + [0, 1.5, 0.2, 0.5].
        let e1 = seen.error(1, |n| Some(xs[n]));
        assert!((e1 - Vector6::new(-0.5, 2.5, 0.4, 0.5, 0.0, 0.0)).abs().max() < 1e-12, "{e1}");
        // A neighbour not heard from contributes nothing; an unknown own state gives zero.
        let e1_partial = seen.error(1, |n| (n != 2).then_some(xs[n]));
        assert!((e1_partial - Vector6::new(-0.5, 1.0, 0.2, 0.0, 0.0, 0.0)).abs().max() < 1e-12);
        assert_eq!(seen.error(1, |n| (n != 1).then_some(xs[n])), State::zeros());
        // Vehicle 3 is not vehicle 1's neighbour: even a non-finite estimate of it cannot leak into row 0.
        let e0_nan = seen.error(0, |n| Some(if n == 2 { State::from_element(f64::NAN) } else { xs[n] }));
        assert_eq!(e0_nan, e0);
        // Edge weights scale their terms: W of the same path with a_01 = 3 (ℒ_00 = 3, W_00 = 3 + g_0).
        let mut w3 = w.clone();
        w3[(0, 1)] = -3.0;
        w3[(1, 0)] = -3.0;
        w3[(0, 0)] = 5.0;
        w3[(1, 1)] = 4.0;
        let weighted = LocalView { w: &w3, ..seen };
        let e0_w = weighted.error(0, |n| Some(xs[n]));
        assert!((e0_w - Vector6::new(2.5, -3.0, -0.6, 0.0, 0.0, 0.0)).abs().max() < 1e-12, "{e0_w}");
        // Without the leader the pinning term is dropped, and nothing is assumed for absent vehicles.
        let blind = LocalView { leader: None, ..seen };
        let e0_blind = blind.error(0, |n| Some(xs[n]));
        assert!((e0_blind - Vector6::new(0.5, -1.0, -0.2, 0.0, 0.0, 0.0)).abs().max() < 1e-12, "{e0_blind}");
        assert_eq!(blind.absent(2), None);
        assert_eq!(seen.absent(2), Some(Vector6::new(1.0, -4.0, 0.0, 1.0, 0.0, 0.0)));
        // Heading differences are wrapped: 3 rad against −3 rad is 6 − 2π, not 6.
        let turned = [Vector6::new(0.0, 0.0, 3.0, 0.0, 0.0, 0.0), Vector6::new(0.0, 2.0, -3.0, 0.0, 0.0, 0.0), xs[2]];
        let e_turn = blind.error(0, |n| Some(turned[n]));
        assert!((e_turn[2] - (6.0 - 2.0 * std::f64::consts::PI)).abs() < 1e-12, "{e_turn}");
        // The team error stacks every row of (W ⊗ I) δX.
        let desired: Vec<State> = (0..3).map(|i| f.desired(i, &leader)).collect();
        let dx = state_errors(&xs, &desired);
        let big = team_formation_error(&g, &dx);
        assert_eq!(big.len(), 18);
        for i in 0..3 {
            let mut want = State::zeros();
            for j in 0..3 {
                want += dx[j] * w[(i, j)];
            }
            assert!((big.rows(6 * i, 6) - want).abs().max() < 1e-12);
        }
        assert!((big.rows(0, 6) - e0).abs().max() < 1e-12, "the two forms of [3.20]/[3.21] agree");
    }

    #[test]
    fn leader_restarts_when_asked_for_an_earlier_step() {
        let p = VehicleParams::default();
        let d = zoh(&p, &OperatingPoint::default(), 0.2);
        let x0 = Vector6::new(1.0, 2.0, 0.0, 0.0, 0.0, 0.0);
        let u = Input::new(170.0, 0.0, 0.0);
        let mut l = VirtualLeader::new(d.clone(), x0, u);
        assert_eq!(l.u_star(), u);
        assert_eq!(l.at(0), x0);
        // Surge from rest under τ_u = 170 N, m_u = 200 kg, d_u = 170 kg/s: v_u(t) = 1 − e^{−0.85 t}.
        let v1 = l.at(1)[3];
        assert!((v1 - (1.0 - (-0.85f64 * 0.2).exp())).abs() < 1e-12, "{v1}");
        let far = l.at(50);
        let t = 50.0 * 0.2;
        let want_x = 1.0 + t - (1.0 - (-0.85f64 * t).exp()) / 0.85;
        assert!((far[0] - want_x).abs() < 1e-9, "{} vs {want_x}", far[0]);
        assert_eq!(l.at(1)[3], v1, "going back restarts from the initial state");
        assert_eq!(l.at(50), far);
        assert_eq!(l.at(0), x0);
    }

    #[test]
    fn leader_cruises_at_one_metre_per_second() {
        let p = VehicleParams::default();
        let d = zoh(&p, &OperatingPoint::default(), 0.2);
        let mut l = VirtualLeader::new(d, Vector6::new(0.0, 0.0, 0.0, 1.0, 0.0, 0.0), Input::new(170.0, 0.0, 0.0));
        let x = l.at(200);
        assert!((x[0] - 40.0).abs() < 1e-9 && (x[3] - 1.0).abs() < 1e-12);
        assert_eq!(l.at(5)[0], l.at(5)[0]);
        assert!((l.at(5)[0] - 1.0).abs() < 1e-12);
    }
}
