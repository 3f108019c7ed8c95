//! The players a team game cannot tell apart, so that the coupled recursion [2.49] updates one P_i per
//! class and permutes it onto the rest.
//!
//! A team game's state is the players' error blocks stacked (player i owns block i of s = n / N states).
//! Let T be the permutation that swaps blocks r and j and τ the swap of players r and j. When
//!
//! ```text
//! T A Tᵀ = A,   T B_k = B_τ(k),   T Q_k Tᵀ = Q_τ(k),   R_k = R_τ(k)     for every player k,
//! ```
//!
//! the recursion maps a set of P_i with P_τ(k) = T P_k Tᵀ to another such set ([2.48] gives K_τ(k) = K_k Tᵀ
//! and A_cl = T A_cl Tᵀ), and P_i = Q_i starts it with that property: every iterate, and the limit, has it.
//! So P_j = T P_r Tᵀ for every j in r's class. The centralized game over the complete graph of identical,
//! equally pinned vehicles is one class; after a loss-of-effectiveness fault on one vehicle it is two (the
//! faulty player and the rest), which is the redesign's case: 2 of N Riccati steps instead of N.
//!
//! The test is exact (bitwise equality of the permuted entries), so a game that is symmetric only to
//! round-off is treated as having no symmetry; nothing is approximated.

use nalgebra::DMatrix;

/// The game's matrices the symmetry is read from: A, and B_i, Q_i, R_i a player (those of an
/// `LqGame`).
#[derive(Debug, Clone, Copy)]
pub struct GameMatrices<'a> {
    /// A.
    pub a: &'a DMatrix<f64>,
    /// B_i.
    pub b: &'a [DMatrix<f64>],
    /// Q_i.
    pub q: &'a [DMatrix<f64>],
    /// R_i.
    pub r: &'a [DMatrix<f64>],
}

/// Each player's class: `rep[j]` is the representative r whose swap with j is a symmetry of the game
/// (`rep[r] = r`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Classes {
    rep: Vec<usize>,
    block: usize,
}

/// x with blocks r and j of size s exchanged (an involution).
fn swap(x: usize, r: usize, j: usize, s: usize) -> usize {
    match x / s {
        b if b == r => j * s + x % s,
        b if b == j => r * s + x % s,
        _ => x,
    }
}

fn same_permuted_square(a: &DMatrix<f64>, b: &DMatrix<f64>, r: usize, j: usize, s: usize) -> bool {
    let n = a.nrows();
    (0..n).all(|y| {
        let py = swap(y, r, j, s);
        (0..n).all(|x| a[(swap(x, r, j, s), py)].to_bits() == b[(x, y)].to_bits())
    })
}

/// A matrix's non-zeros as sorted (row, column, bits) triplets: team games are sparse (Q_i lives on one
/// block, B_i on the rows of its neighbours), so a swap is checked on these, not on every entry.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Triplets(Vec<(usize, usize, u64)>);

impl Triplets {
    fn of(m: &DMatrix<f64>) -> Self {
        let mut t: Vec<(usize, usize, u64)> = Vec::new();
        for c in 0..m.ncols() {
            for r in 0..m.nrows() {
                let v = m[(r, c)];
                if v != 0.0 {
                    t.push((r, c, v.to_bits()));
                }
            }
        }
        t.sort_unstable();
        Self(t)
    }

    /// The triplets with their rows (and, for a square state matrix, columns) moved by the swap of blocks
    /// r and j.
    fn swapped(&self, r: usize, j: usize, s: usize, columns: bool) -> Self {
        let mut t: Vec<(usize, usize, u64)> =
            self.0.iter().map(|&(x, y, v)| (swap(x, r, j, s), if columns { swap(y, r, j, s) } else { y }, v)).collect();
        t.sort_unstable();
        Self(t)
    }
}

/// The game's matrices as triplets, R bit for bit.
struct SparseGame {
    a: Triplets,
    b: Vec<Triplets>,
    q: Vec<Triplets>,
    r: Vec<Vec<u64>>,
}

impl SparseGame {
    fn of(game: GameMatrices<'_>) -> Self {
        Self {
            a: Triplets::of(game.a),
            b: game.b.iter().map(Triplets::of).collect(),
            q: game.q.iter().map(Triplets::of).collect(),
            r: game.r.iter().map(|m| m.iter().map(|v| v.to_bits()).collect()).collect(),
        }
    }

    /// Whether swapping players r and j (and their state blocks of size s) maps the game onto itself.
    fn swap_is_symmetry(&self, r: usize, j: usize, s: usize) -> bool {
        let tau = |k: usize| {
            if k == r {
                j
            } else if k == j {
                r
            } else {
                k
            }
        };
        self.a.swapped(r, j, s, true) == self.a
            && (0..self.b.len()).all(|k| {
                let t = tau(k);
                self.r[t] == self.r[k]
                    && self.b[k].swapped(r, j, s, false) == self.b[t]
                    && self.q[k].swapped(r, j, s, true) == self.q[t]
            })
    }
}

impl Classes {
    /// The classes of `game`, or None when it has no symmetry to use (a state that is not N equal blocks, or
    /// every player alone in its class).
    pub fn of(game: GameMatrices<'_>) -> Option<Self> {
        let players = game.b.len();
        if game.q.len() != players || game.r.len() != players {
            return None;
        }
        let n = game.a.nrows();
        if players < 2 || n % players != 0 {
            return None;
        }
        let block = n / players;
        let sparse = SparseGame::of(game);
        if game.b.iter().any(|b| b.nrows() != n) || game.q.iter().any(|q| q.shape() != (n, n)) {
            return None;
        }
        let mut reps: Vec<usize> = Vec::new();
        let mut rep = Vec::with_capacity(players);
        for j in 0..players {
            let r = reps.iter().copied().find(|&r| sparse.swap_is_symmetry(r, j, block));
            rep.push(r.unwrap_or_else(|| {
                reps.push(j);
                j
            }));
        }
        (reps.len() < players).then_some(Self { rep, block })
    }

    /// The number of players.
    pub fn players(&self) -> usize {
        self.rep.len()
    }

    /// Player j's representative.
    pub fn rep(&self, j: usize) -> usize {
        self.rep[j]
    }

    /// How many players representative r stands for (itself included).
    pub fn class_size(&self, r: usize) -> usize {
        self.rep.iter().filter(|&&x| x == r).count()
    }

    /// The state index x with the blocks of players r and j exchanged.
    pub fn swap_index(&self, x: usize, r: usize, j: usize) -> usize {
        swap(x, r, j, self.block)
    }

    /// The representatives, in player order.
    pub fn representatives(&self) -> Vec<usize> {
        (0..self.rep.len()).filter(|&j| self.rep[j] == j).collect()
    }

    /// Whether the P_i have the symmetry (a start for the recursion that keeps it).
    pub fn holds_for(&self, p: &[DMatrix<f64>]) -> bool {
        p.len() == self.rep.len()
            && (0..self.rep.len()).all(|j| same_permuted_square(&p[self.rep[j]], &p[j], self.rep[j], j, self.block))
    }

    /// Fills every non-representative P_j with T P_r Tᵀ of its representative r.
    pub fn fill(&self, p: &mut [DMatrix<f64>]) {
        for j in 0..self.rep.len() {
            let r = self.rep[j];
            if r == j {
                continue;
            }
            let n = p[r].nrows();
            let s = self.block;
            let src = &p[r];
            let permuted = DMatrix::from_fn(n, n, |x, y| src[(swap(x, r, j, s), swap(y, r, j, s))]);
            p[j] = permuted;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::game::coupled::LqGame;
    use crate::game::model::{VehicleBlocks, sub_game};

    impl Classes {
        fn of_game(g: &LqGame) -> Option<Self> {
            Self::of(GameMatrices { a: &g.a, b: &g.b, q: &g.q, r: &g.r })
        }
    }
    use crate::testing::TestTeam;
    use crate::{Topology, design::ControlConfig};

    fn game(n: usize, pinning: &[f64], gamma: &[[f64; 3]]) -> LqGame {
        let d = TestTeam::thesis(n).topology(Topology::Complete).pinning(pinning).build();
        let blocks = VehicleBlocks::new(&d.model, &ControlConfig::default().game);
        sub_game(&blocks, &d.graph.w(), &(0..n).collect::<Vec<_>>(), gamma)
    }

    #[test]
    fn classes_of_team_games() {
        // Complete graph, all pinned: one class.
        let g = game(5, &[1.0; 5], &[[1.0; 3]; 5]);
        let c = Classes::of_game(&g).expect("symmetric");
        assert_eq!(c.representatives(), vec![0]);
        // One faulty vehicle: it and the rest.
        let mut gamma = [[1.0; 3]; 5];
        gamma[2] = [0.6, 1.0, 1.0];
        let c = Classes::of_game(&game(5, &[1.0; 5], &gamma)).expect("symmetric");
        assert_eq!(c.representatives(), vec![0, 2]);
        assert_eq!(c.rep, vec![0, 0, 2, 0, 0]);
        // One pinned vehicle: it and the rest.
        let c = Classes::of_game(&game(4, &[0.0, 1.0, 0.0, 0.0], &[[1.0; 3]; 4])).expect("symmetric");
        assert_eq!(c.rep, vec![0, 1, 0, 0]);
        // Every vehicle pinned differently: nothing to use.
        assert_eq!(Classes::of_game(&game(3, &[1.0, 2.0, 3.0], &[[1.0; 3]; 3])), None);
        // The ring of 5 has rotations, not transpositions: no swap maps it onto itself.
        let d = TestTeam::thesis(5).build();
        let blocks = VehicleBlocks::new(&d.model, &ControlConfig::default().game);
        assert_eq!(Classes::of_game(&sub_game(&blocks, &d.graph.w(), &[0, 1, 2, 3, 4], &[[1.0; 3]; 5])), None);
    }

    /// `fill` reproduces P_j from P_r on a symmetric set, and `holds_for` tells a symmetric set from one
    /// that is not.
    #[test]
    fn fill_and_holds_for_agree() {
        let g = game(4, &[1.0; 4], &[[1.0; 3]; 4]);
        let c = Classes::of_game(&g).unwrap();
        assert!(c.holds_for(&g.q));
        let mut p: Vec<DMatrix<f64>> = vec![DMatrix::zeros(24, 24); 4];
        p[0] = DMatrix::from_fn(24, 24, |x, y| ((x * 31 + y * 17) % 13) as f64 + (x + y) as f64);
        c.fill(&mut p);
        assert!(c.holds_for(&p));
        assert_eq!(p[3][(18, 18)], p[0][(0, 0)]);
        assert_eq!(p[3][(0, 18)], p[0][(18, 0)]);
        p[3][(1, 2)] += 1e-12;
        assert!(!c.holds_for(&p));
    }
}
