//! The information-exchange graph (thesis §3.2–§3.4).
//!
//! Undirected graph over the team with adjacency 𝒜 = [a_ij], degree matrix 𝒟, Laplacian ℒ = 𝒟 − 𝒜, the
//! pinning gains G = diag(g_i) to the virtual leader, and W = ℒ + G, whose i-th row w_i defines agent i's
//! formation error [3.21].

use auv_plant::VehicleId;
use nalgebra::{DMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// How the vehicles are connected.
///
/// ```toml
/// [team]
/// topology = "ring"                 # 1–2–3–…–N–1 in the order of the vehicle list
/// # topology = "complete"
/// # topology = { edges = [[1, 2], [2, 3], [3, 1]] }
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Topology {
    /// Each vehicle linked to the previous and next in the list, the last to the first.
    Ring,
    /// Every pair linked (the centralized schemes' graph).
    Complete,
    /// An explicit undirected edge list, by vehicle id.
    Edges(Vec<[VehicleId; 2]>),
}

/// Why a graph was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraphError {
    /// Two vehicles share an id.
    #[error("duplicate vehicle id {0}: give every vehicle its own id")]
    DuplicateId(VehicleId),
    /// An edge names a vehicle that is not in the team.
    #[error("edge {0}–{1} names a vehicle that is not in the team")]
    UnknownVehicle(VehicleId, VehicleId),
    /// An edge from a vehicle to itself.
    #[error("edge {0}–{0} is a self-loop: remove it")]
    SelfLoop(VehicleId),
    /// Not every vehicle can be reached.
    #[error(
        "the graph is not connected: vehicle(s) {0} cannot be reached from vehicle {1}; add edges or use topology = \"ring\""
    )]
    Disconnected(String, VehicleId),
    /// Wrong number of leader gains.
    #[error("leader_gains has {got} entries for {expected} vehicles: give one g_i per vehicle")]
    GainCount {
        /// Entries given.
        got: usize,
        /// Team size.
        expected: usize,
    },
    /// A negative or non-finite gain.
    #[error("leader_gains[{0}] = {1}: each g_i must be a finite number ≥ 0")]
    BadGain(usize, f64),
    /// No vehicle is pinned to the leader: W is singular.
    #[error("every leader gain is 0: at least one vehicle must see the virtual leader (set its g_i > 0)")]
    NoLeader,
    /// A ring needs three vehicles.
    #[error("a ring needs at least 3 vehicles (have {0}); use topology = \"complete\"")]
    RingTooSmall(usize),
    /// The team is empty.
    #[error("the team has no vehicles")]
    Empty,
}

/// The validated graph.
#[derive(Debug, Clone, PartialEq)]
pub struct FormationGraph {
    ids: Vec<VehicleId>,
    adjacency: DMatrix<f64>,
    gains: Vec<f64>,
}

impl FormationGraph {
    /// Builds and validates the graph of `ids` (their order is the team order) with pinning gains `g`.
    pub fn new(ids: &[VehicleId], topology: &Topology, g: &[f64]) -> Result<Self, GraphError> {
        let n = ids.len();
        if n == 0 {
            return Err(GraphError::Empty);
        }
        for (i, id) in ids.iter().enumerate() {
            if ids[..i].contains(id) {
                return Err(GraphError::DuplicateId(*id));
            }
        }
        if g.len() != n {
            return Err(GraphError::GainCount { got: g.len(), expected: n });
        }
        if let Some((i, v)) = g.iter().enumerate().find(|(_, v)| !v.is_finite() || **v < 0.0) {
            return Err(GraphError::BadGain(i, *v));
        }
        if g.iter().all(|v| *v == 0.0) {
            return Err(GraphError::NoLeader);
        }
        let mut a = DMatrix::zeros(n, n);
        match topology {
            Topology::Ring => {
                if n < 3 {
                    return Err(GraphError::RingTooSmall(n));
                }
                for i in 0..n {
                    let j = (i + 1) % n;
                    a[(i, j)] = 1.0;
                    a[(j, i)] = 1.0;
                }
            }
            Topology::Complete => {
                for i in 0..n {
                    for j in 0..n {
                        if i != j {
                            a[(i, j)] = 1.0;
                        }
                    }
                }
            }
            Topology::Edges(edges) => {
                for [p, q] in edges {
                    if p == q {
                        return Err(GraphError::SelfLoop(*p));
                    }
                    let (Some(i), Some(j)) = (ids.iter().position(|x| x == p), ids.iter().position(|x| x == q)) else {
                        return Err(GraphError::UnknownVehicle(*p, *q));
                    };
                    a[(i, j)] = 1.0;
                    a[(j, i)] = 1.0;
                }
            }
        }
        let graph = Self { ids: ids.to_vec(), adjacency: a, gains: g.to_vec() };
        let unreached = graph.unreachable_from(0);
        if !unreached.is_empty() {
            let names: Vec<String> = unreached.iter().map(|&i| ids[i].to_string()).collect();
            return Err(GraphError::Disconnected(names.join(", "), ids[0]));
        }
        Ok(graph)
    }

    fn unreachable_from(&self, start: usize) -> Vec<usize> {
        let n = self.len();
        let mut seen = vec![false; n];
        let mut stack = vec![start];
        seen[start] = true;
        while let Some(i) = stack.pop() {
            for j in self.neighbours(i) {
                if !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        (0..n).filter(|&i| !seen[i]).collect()
    }

    /// Team size N_v.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Whether the team is empty (never, once validated).
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Vehicle ids in team order.
    pub fn ids(&self) -> &[VehicleId] {
        &self.ids
    }

    /// Team index of `id`.
    pub fn index_of(&self, id: VehicleId) -> Option<usize> {
        self.ids.iter().position(|x| *x == id)
    }

    /// Adjacency matrix 𝒜.
    pub fn adjacency(&self) -> &DMatrix<f64> {
        &self.adjacency
    }

    /// Pinning gains g_i.
    pub fn leader_gains(&self) -> &[f64] {
        &self.gains
    }

    /// Laplacian ℒ = 𝒟 − 𝒜.
    pub fn laplacian(&self) -> DMatrix<f64> {
        let n = self.len();
        let mut l = -self.adjacency.clone();
        for i in 0..n {
            l[(i, i)] = self.adjacency.row(i).sum();
        }
        l
    }

    /// W = ℒ + G.
    pub fn w(&self) -> DMatrix<f64> {
        let mut w = self.laplacian();
        for (i, g) in self.gains.iter().enumerate() {
            w[(i, i)] += g;
        }
        w
    }

    /// Neighbour set N_i (team indices, ascending).
    pub fn neighbours(&self, i: usize) -> Vec<usize> {
        (0..self.len()).filter(|&j| self.adjacency[(i, j)] != 0.0).collect()
    }

    /// Closed neighbourhood N̄_i = {i} ∪ N_i, with i first.
    pub fn closed_neighbourhood(&self, i: usize) -> Vec<usize> {
        std::iter::once(i).chain(self.neighbours(i)).collect()
    }

    /// λ₂(ℒ), the algebraic connectivity (Remark 3.5): > 0 exactly when the graph is connected.
    pub fn algebraic_connectivity(&self) -> f64 {
        let mut ev: Vec<f64> = SymmetricEigen::new(self.laplacian()).eigenvalues.iter().copied().collect();
        ev.sort_by(f64::total_cmp);
        ev.get(1).copied().unwrap_or(0.0)
    }

    /// The same team and gains on another topology (e.g. the complete graph of the centralized schemes).
    pub fn with_topology(&self, topology: &Topology) -> Result<Self, GraphError> {
        Self::new(&self.ids, topology, &self.gains)
    }

    /// The same team and edges with other pinning gains (the leader observer's G′).
    pub fn with_leader_gains(&self, g: &[f64]) -> Result<Self, GraphError> {
        if g.len() != self.len() {
            return Err(GraphError::GainCount { got: g.len(), expected: self.len() });
        }
        if let Some((i, v)) = g.iter().enumerate().find(|(_, v)| !v.is_finite() || **v < 0.0) {
            return Err(GraphError::BadGain(i, *v));
        }
        if g.iter().all(|v| *v == 0.0) {
            return Err(GraphError::NoLeader);
        }
        Ok(Self { ids: self.ids.clone(), adjacency: self.adjacency.clone(), gains: g.to_vec() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ids(n: usize) -> Vec<VehicleId> {
        (1..=n as i64).map(|i| VehicleId::new(i).unwrap()).collect()
    }

    #[test]
    fn ring_of_five() {
        let g = FormationGraph::new(&ids(5), &Topology::Ring, &[1.0; 5]).unwrap();
        assert_eq!(g.neighbours(0), vec![1, 4]);
        assert_eq!(g.closed_neighbourhood(2), vec![2, 1, 3]);
        let l = g.laplacian();
        for i in 0..5 {
            assert_eq!(l.row(i).sum(), 0.0);
            assert_eq!(l[(i, i)], 2.0);
        }
        // λ₂ of the 5-ring: 2 − 2 cos(2π/5).
        let want = 2.0 - 2.0 * (2.0 * std::f64::consts::PI / 5.0).cos();
        assert!((g.algebraic_connectivity() - want).abs() < 1e-12);
        let w = g.w();
        assert_eq!(w[(0, 0)], 3.0);
        assert_eq!(w[(0, 1)], -1.0);
        assert_eq!(w[(0, 2)], 0.0);
    }

    #[test]
    fn complete_graph_has_larger_connectivity() {
        let ring = FormationGraph::new(&ids(5), &Topology::Ring, &[1.0; 5]).unwrap();
        let full = ring.with_topology(&Topology::Complete).unwrap();
        assert!((full.algebraic_connectivity() - 5.0).abs() < 1e-12);
        assert!(full.algebraic_connectivity() > ring.algebraic_connectivity());
    }

    #[test]
    fn invalid_graphs_are_rejected_with_reasons() {
        let v = ids(4);
        let e = |a: i64, b: i64| [VehicleId::new(a).unwrap(), VehicleId::new(b).unwrap()];
        let split = Topology::Edges(vec![e(1, 2), e(3, 4)]);
        let err = FormationGraph::new(&v, &split, &[1.0; 4]).unwrap_err();
        assert!(matches!(err, GraphError::Disconnected(ref s, _) if s == "3, 4"), "{err}");
        assert!(matches!(
            FormationGraph::new(&v, &Topology::Edges(vec![e(1, 1)]), &[1.0; 4]),
            Err(GraphError::SelfLoop(_))
        ));
        assert!(matches!(
            FormationGraph::new(&v, &Topology::Edges(vec![e(1, 9)]), &[1.0; 4]),
            Err(GraphError::UnknownVehicle(..))
        ));
        assert!(matches!(FormationGraph::new(&v, &Topology::Ring, &[0.0; 4]), Err(GraphError::NoLeader)));
        assert!(matches!(FormationGraph::new(&v, &Topology::Ring, &[1.0; 3]), Err(GraphError::GainCount { .. })));
        assert!(matches!(
            FormationGraph::new(&v, &Topology::Ring, &[1.0, -1.0, 0.0, 0.0]),
            Err(GraphError::BadGain(1, _))
        ));
        let dup = [v[0], v[1], v[0]];
        assert!(matches!(FormationGraph::new(&dup, &Topology::Ring, &[1.0; 3]), Err(GraphError::DuplicateId(_))));
        assert!(matches!(FormationGraph::new(&v[..2], &Topology::Ring, &[1.0; 2]), Err(GraphError::RingTooSmall(2))));
    }

    /// Laplacian identities on an explicit path 1–2–3–4 with a chord 2–4: ℒ𝟏 = 0, ℒ = ℒᵀ, tr ℒ = 2|E|,
    /// ℒ_ii = deg(i), ℒ_ij = −a_ij, W = ℒ + G, and λ₂ of the known spectrum.
    #[test]
    fn laplacian_identities_on_explicit_edges() {
        let v = ids(4);
        let e = |a: usize, b: usize| [v[a], v[b]];
        let gains = [0.0, 0.5, 0.0, 2.0];
        let g = FormationGraph::new(&v, &Topology::Edges(vec![e(0, 1), e(1, 2), e(2, 3), e(1, 3)]), &gains).unwrap();
        assert_eq!((g.len(), g.is_empty(), g.ids()), (4, false, &v[..]));
        assert_eq!(g.leader_gains(), &gains[..]);
        assert_eq!(
            (g.index_of(v[0]), g.index_of(v[3]), g.index_of(VehicleId::new(9).unwrap())),
            (Some(0), Some(3), None)
        );
        let a = g.adjacency();
        let want_a = DMatrix::from_row_slice(
            4,
            4,
            &[
                0.0, 1.0, 0.0, 0.0, //
                1.0, 0.0, 1.0, 1.0, //
                0.0, 1.0, 0.0, 1.0, //
                0.0, 1.0, 1.0, 0.0,
            ],
        );
        assert_eq!(a, &want_a);
        assert_eq!(g.neighbours(1), vec![0, 2, 3]);
        assert_eq!(g.neighbours(0), vec![1]);
        assert_eq!(g.closed_neighbourhood(3), vec![3, 1, 2]);
        let l = g.laplacian();
        let deg = [1.0, 3.0, 2.0, 2.0];
        for i in 0..4 {
            assert_eq!(l.row(i).sum(), 0.0, "ℒ𝟏 = 0");
            assert_eq!(l[(i, i)], deg[i]);
            for j in 0..4 {
                assert_eq!(l[(i, j)], l[(j, i)]);
                if i != j {
                    assert_eq!(l[(i, j)], -want_a[(i, j)]);
                }
            }
        }
        assert_eq!(l.trace(), 2.0 * 4.0);
        let w = g.w();
        for i in 0..4 {
            for j in 0..4 {
                assert_eq!(w[(i, j)], l[(i, j)] + if i == j { gains[i] } else { 0.0 });
            }
        }
        // The spectrum of this graph's ℒ is {0, 1, 3, 4}: its characteristic polynomial is λ(λ−1)(λ−3)(λ−4).
        assert!((g.algebraic_connectivity() - 1.0).abs() < 1e-12, "{}", g.algebraic_connectivity());
        // A path of 3 (λ₂ = 1) from the ring of another team, and the complete graph of 3 (λ₂ = 3).
        let p3 = FormationGraph::new(&ids(3), &Topology::Edges(vec![e(0, 1), e(1, 2)]), &[1.0; 3]).unwrap();
        assert!((p3.algebraic_connectivity() - 1.0).abs() < 1e-12);
        let k3 = p3.with_topology(&Topology::Complete).unwrap();
        assert_eq!(k3.leader_gains(), &[1.0; 3]);
        assert!((k3.algebraic_connectivity() - 3.0).abs() < 1e-12);
        // A single vehicle: connected, λ₂ undefined (0).
        let one = FormationGraph::new(&ids(1), &Topology::Complete, &[1.0]).unwrap();
        assert_eq!((one.len(), one.algebraic_connectivity()), (1, 0.0));
        assert_eq!(one.neighbours(0), Vec::<usize>::new());
        assert!(matches!(FormationGraph::new(&[], &Topology::Complete, &[]), Err(GraphError::Empty)));
    }

    #[test]
    fn disconnection_names_every_unreached_vehicle() {
        let v = ids(5);
        let e = |a: usize, b: usize| [v[a], v[b]];
        // 1–3 and 2–4–5: from vehicle 1 only 3 is reached.
        let err = FormationGraph::new(&v, &Topology::Edges(vec![e(0, 2), e(1, 3), e(3, 4)]), &[1.0; 5]).unwrap_err();
        assert_eq!(err, GraphError::Disconnected("2, 4, 5".into(), v[0]));
        // An isolated vehicle 5 at the end.
        let err = FormationGraph::new(&v, &Topology::Edges(vec![e(0, 1), e(1, 2), e(2, 3)]), &[1.0; 5]).unwrap_err();
        assert_eq!(err, GraphError::Disconnected("5".into(), v[0]));
        // Reachable only through a chain (depth-first must follow it all the way).
        assert!(FormationGraph::new(&v, &Topology::Edges(vec![e(4, 3), e(3, 2), e(2, 1), e(1, 0)]), &[1.0; 5]).is_ok());
        assert!(matches!(
            FormationGraph::new(&v, &Topology::Ring, &[1.0, f64::NAN, 0.0, 0.0, 0.0]),
            Err(GraphError::BadGain(1, _))
        ));
    }

    #[test]
    fn w_is_positive_definite_when_connected_and_pinned() {
        // Single leader: g = [1, 0, 0, 0, 0] (the thesis's other reading).
        let g = FormationGraph::new(&ids(5), &Topology::Ring, &[1.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
        let ev = SymmetricEigen::new(g.w()).eigenvalues;
        assert!(ev.iter().all(|x| *x > 1e-9), "{ev}");
    }
}
