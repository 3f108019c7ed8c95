//! The centralized team game [3.11] solved on the classes of players it cannot tell apart, O(1) in the
//! team's size.
//!
//! When every vehicle of a class has the same W-diagonal and Γ̂, and W's off-diagonal entries depend only on
//! the two classes (the complete graph with class-wise pinning, as the centralized schemes run), the team
//! matrices Ā = I ⊗ A and B̄ = [B̄_1 … B̄_N] = (W ⊗ I)(I ⊗ BΓ̂) are [`ClassMatrix`]es, and so are the gains
//! and the closed loop of a symmetric equilibrium. Player i's P_i is unchanged by the permutations that fix
//! i, so it is a class matrix over the partition with i alone ([`Partition::single_out`]); one P per class
//! is carried, as in [`super::symmetry`]. Every step of the recursion — the gain system [2.48], the closed
//! loop, the Riccati step [2.49] — is a product of class matrices, done on components of 6 × 6 and
//! 6m × 6m: nothing of size 6N is formed. The Pareto DARE [3.18]–[3.19] at class-wise weights α and the
//! players' costs tr P_i are solved component by component in the same way.
//!
//! The iterates are those of [`super::coupled::solve_nash_from`] (the same recursion, the same Anderson mix —
//! its dot products are the whole matrices' — and the same stopping test on the largest entry), up to
//! round-off.

use super::anderson::Anderson;
use super::bargaining::ParetoSolution;
use super::coupled::{ANDERSON_DEPTH, ANDERSON_START, GameError, NashSolution, SolverOptions};
use super::equitable::{ClassMatrix, Partition};
use super::lyapunov::dlyap;
use super::model::VehicleBlocks;
use crate::riccati;
use nalgebra::{DMatrix, DVector};

/// The centralized team game on its classes.
#[derive(Debug, Clone)]
pub struct ClassGame {
    part: Partition,
    a: ClassMatrix,
    bbar: ClassMatrix,
    /// W ⊗ I (6 × 6 blocks).
    wk: ClassMatrix,
    b: DMatrix<f64>,
    /// Γ̂ of every vehicle (what B̄ holds).
    gamma: Vec<[f64; 3]>,
    cqc: DMatrix<f64>,
    r: DMatrix<f64>,
}

/// One class's representative r and the game seen from it: the partition with r alone and Ā, B̄ over it,
/// its weight Q_r = e_r e_rᵀ ⊗ CᵀQC and the selector of its input block with R_r.
#[derive(Debug, Clone)]
struct Seat {
    part: Partition,
    own: usize,
    a: ClassMatrix,
    bbar: ClassMatrix,
    q: ClassMatrix,
    sel: ClassMatrix,
    /// √(class size): the class's share of the acceleration's least squares.
    weight: f64,
}

/// A feedback Nash equilibrium of a [`ClassGame`].
#[derive(Debug, Clone, PartialEq)]
pub struct ClassNash {
    part: Partition,
    /// P of each class's first member, over the partition with that member alone.
    p: Vec<ClassMatrix>,
    /// K̄ = [K_1; …; K_N] (3 × 6 blocks).
    k: ClassMatrix,
    /// Iterations (t_Iter).
    pub iterations: usize,
    /// ρ(Ā − B̄ K̄).
    pub spectral_radius: f64,
}

fn zeros(rows: usize, cols: usize) -> impl Fn(usize, usize) -> DMatrix<f64> {
    move |_, _| DMatrix::zeros(rows, cols)
}

impl ClassGame {
    /// The game of `sub_game(blocks, w, all vehicles, gamma)` on its classes, or None when it has none to
    /// use (W or Γ̂ not class-wise, or every vehicle alone in its class).
    pub fn of_team(blocks: &VehicleBlocks, w: &DMatrix<f64>, gamma: &[[f64; 3]]) -> Option<Self> {
        let n = w.nrows();
        if n < 2 || w.ncols() != n || gamma.len() != n {
            return None;
        }
        let keys: Vec<(u64, [u64; 3])> = (0..n).map(|i| (w[(i, i)].to_bits(), gamma[i].map(f64::to_bits))).collect();
        let part = Partition::from_keys(&keys);
        let m = part.classes();
        if m == n {
            return None;
        }
        let mut off: Vec<Vec<Option<u64>>> = vec![vec![None; m]; m];
        for a in 0..n {
            for b in (0..n).filter(|&b| b != a) {
                let slot = &mut off[part.class_of(a)][part.class_of(b)];
                match *slot {
                    None => *slot = Some(w[(a, b)].to_bits()),
                    Some(v) if v == w[(a, b)].to_bits() => {}
                    Some(_) => return None,
                }
            }
        }
        let id = DMatrix::<f64>::identity(6, 6);
        let w_pp: Vec<f64> = (0..m).map(|p| w[(part.first(p), part.first(p))]).collect();
        let wk = ClassMatrix::from_blocks(
            part.sizes(),
            6,
            6,
            |p| &id * w_pp[p],
            |p, c| &id * off[p][c].map_or(0.0, f64::from_bits),
        );
        let bg: Vec<_> = (0..m).map(|p| blocks.b_gamma(&gamma[part.first(p)])).collect();
        let bbar = wk.mul(&ClassMatrix::block_diagonal(part.sizes(), &bg))?;
        let a = ClassMatrix::block_diagonal(part.sizes(), &vec![blocks.a.clone(); m]);
        Some(Self {
            part,
            a,
            bbar,
            wk,
            b: blocks.b.clone(),
            gamma: gamma.to_vec(),
            cqc: blocks.cqc.clone(),
            r: blocks.r.clone(),
        })
    }

    /// The classes of the players.
    pub fn partition(&self) -> &Partition {
        &self.part
    }

    fn seats(&self) -> Option<Vec<Seat>> {
        (0..self.part.classes())
            .map(|c| {
                let r = self.part.first(c);
                let (part, own) = self.part.single_out(r);
                let pick = |x: &DMatrix<f64>| {
                    let (rows, cols) = x.shape();
                    ClassMatrix::from_blocks(
                        part.sizes(),
                        rows,
                        cols,
                        |e| if e == own { x.clone() } else { DMatrix::zeros(rows, cols) },
                        zeros(rows, cols),
                    )
                };
                Some(Seat {
                    a: self.a.refine(&self.part, &part)?,
                    bbar: self.bbar.refine(&self.part, &part)?,
                    q: pick(&self.cqc),
                    sel: pick(&self.r),
                    weight: (self.part.sizes()[c] as f64).sqrt(),
                    part,
                    own,
                })
            })
            .collect()
    }

    /// The stacked gain K̄ of [2.48] from each class's P: row block r of the system is
    /// B̄_rᵀ P_r B̄ (+ R_r on its own block) = row r of B̄ᵀ P_r B̄ over r's partition, and its right side row r
    /// of B̄ᵀ P_r Ā; their blocks are read at r's own class.
    fn gains(&self, seats: &[Seat], p: &[ClassMatrix]) -> Option<ClassMatrix> {
        let mut y = Vec::with_capacity(seats.len());
        let mut z = Vec::with_capacity(seats.len());
        for (s, pr) in seats.iter().zip(p) {
            let btp = s.bbar.transpose().mul(pr)?;
            y.push(btp.mul(&s.bbar)?);
            z.push(btp.mul(&s.a)?);
        }
        let sizes = self.part.sizes();
        let own = |c: usize| seats[c].own;
        let m = ClassMatrix::from_blocks(
            sizes,
            3,
            3,
            |c| y[c].diag_block(own(c)) + &self.r,
            |c, e| y[c].off_block(own(c), e),
        );
        let rhs = ClassMatrix::from_blocks(sizes, 3, 6, |c| z[c].diag_block(own(c)), |c, e| z[c].off_block(own(c), e));
        let k = m.try_inverse()?.mul(&rhs)?;
        k.max_abs().is_finite().then_some(k)
    }

    /// Ā − B̄ K̄.
    pub(crate) fn closed_loop(&self, k: &ClassMatrix) -> Option<ClassMatrix> {
        self.a.sub(&self.bbar.mul(k)?)
    }

    /// A stacked gain K̄ (3N × 6N) as a class matrix of this game, or None if it does not have the game's
    /// classes (to 1e-12 of its largest entry).
    pub(crate) fn gains_of(&self, k: &DMatrix<f64>) -> Option<ClassMatrix> {
        let n = self.part.players();
        if k.shape() != (3 * n, 6 * n) {
            return None;
        }
        let c = ClassMatrix::from_dense(k, &self.part, 3, 6);
        ((&c.to_dense(&self.part) - k).amax() <= 1e-12 * k.amax().max(f64::MIN_POSITIVE)).then_some(c)
    }

    /// w = Σ_j B̄_j (Γ_j − 1) u^* with the nominal B̄_j (W e_j ⊗ B) and Γ the game's Γ̂: the feed-forward
    /// mismatch of a nominal controller on the team, as a whole team vector.
    pub(crate) fn feed_forward_mismatch(&self, u_star: [f64; 3]) -> Option<DVector<f64>> {
        let n = self.part.players();
        let mut v = DVector::zeros(6 * n);
        for (j, g) in self.gamma.iter().enumerate().take(n) {
            let m = DVector::from_fn(3, |c, _| (g[c] - 1.0) * u_star[c]);
            v.rows_mut(6 * j, 6).copy_from(&(&self.b * m));
        }
        self.wk.apply(&self.part, &v)
    }

    /// Σ_i c_i (e_iᵀ CᵀQC e_i + δu_iᵀ R δu_i) with δu = −K̄ e: the weighted stage cost of the players.
    pub(crate) fn stage_cost(&self, c: &[f64], k: &ClassMatrix, e: &DVector<f64>) -> Option<f64> {
        let du = k.apply(&self.part, e)?;
        Some(
            (0..self.part.players())
                .filter(|&i| c[i] != 0.0)
                .map(|i| {
                    let (ei, ui) = (e.rows(6 * i, 6), du.rows(3 * i, 3));
                    c[i] * ((ei.transpose() * &self.cqc * ei)[(0, 0)] + (ui.transpose() * &self.r * ui)[(0, 0)])
                })
                .sum(),
        )
    }

    /// Σ_i c_i Q_i = diag(c) ⊗ CᵀQC and blkdiag(c_i R_i) = diag(c) ⊗ R for class-wise weights c (one per
    /// class).
    fn class_weights(&self, c: &[f64]) -> (ClassMatrix, ClassMatrix) {
        let sizes = self.part.sizes();
        let scaled = |x: &DMatrix<f64>| c.iter().map(|w| x * *w).collect::<Vec<_>>();
        (ClassMatrix::block_diagonal(sizes, &scaled(&self.cqc)), ClassMatrix::block_diagonal(sizes, &scaled(&self.r)))
    }

    /// Σ_i c_i P_i of fixed gains K̄ with class-wise weights `c` (one per class): X = A_clᵀ X A_cl +
    /// Σ_i c_i (Q_i + K_iᵀ R K_i), component by component (the one-solve form of
    /// [`super::coupled::LqGame::weighted_cost_matrix`]).
    pub(crate) fn weighted_cost(&self, c: &[f64], k: &ClassMatrix) -> Result<ClassMatrix, GameError> {
        let dims = || GameError::Dimensions("weighted cost on classes".into());
        let sizes = self.part.sizes();
        let (cq, cr) = self.class_weights(c);
        let s = cq.add(&k.transpose().mul(&cr).and_then(|x| x.mul(k)).ok_or_else(dims)?).ok_or_else(dims)?;
        let acl = self.closed_loop(k).ok_or_else(dims)?;
        dlyap_on_classes(&acl, &s, sizes)
    }

    /// Q_r + K_rᵀ R_r K_r over r's partition: the stage weight of player r under the gains K̄.
    fn stage_weight(&self, s: &Seat, k: &ClassMatrix) -> Option<ClassMatrix> {
        let kr = k.refine(&self.part, &s.part)?;
        s.q.add(&kr.transpose().mul(&s.sel)?.mul(&kr)?)
    }

    /// One step of [2.49] for every class: A_clᵀ P_r A_cl + Q_r + K_rᵀ R_r K_r, symmetrised.
    fn riccati_steps(&self, seats: &[Seat], p: &[ClassMatrix], k: &ClassMatrix) -> Option<Vec<ClassMatrix>> {
        let acl = self.closed_loop(k)?;
        seats
            .iter()
            .zip(p)
            .map(|(s, pr)| {
                let ar = acl.refine(&self.part, &s.part)?;
                Some(ar.transpose().mul(pr)?.mul(&ar)?.add(&self.stage_weight(s, k)?)?.symmetrised())
            })
            .collect()
    }

    fn stack(seats: &[Seat], p: &[ClassMatrix]) -> DVector<f64> {
        let v: Vec<f64> =
            seats.iter().zip(p).flat_map(|(s, pr)| pr.to_isometric().into_iter().map(move |x| x * s.weight)).collect();
        DVector::from_vec(v)
    }

    fn unstack(seats: &[Seat], v: &DVector<f64>, p: &mut [ClassMatrix]) {
        let mut at = 0;
        for (s, pr) in seats.iter().zip(p.iter_mut()) {
            let len = pr.to_isometric().len();
            let part: Vec<f64> = v.as_slice()[at..at + len].iter().map(|x| x / s.weight).collect();
            pr.set_from_isometric(&part);
            at += len;
        }
    }

    /// The start P_r = Q_r of the recursion (the one-stage game), or a previous equilibrium's P over this
    /// game's classes when this game's classes refine the previous one's (a fault splits a class); None if
    /// they do not.
    pub fn start_from(&self, previous: &ClassNash) -> Option<Vec<ClassMatrix>> {
        if !self.part.refines(&previous.part) {
            return None;
        }
        (0..self.part.classes())
            .map(|c| {
                let r = self.part.first(c);
                let old = previous.p.get(previous.part.class_of(r))?;
                old.refine(&previous.part.single_out(r).0, &self.part.single_out(r).0)
            })
            .collect()
    }

    /// The feedback Nash equilibrium by the coupled-Riccati recursion from P_i = Q_i or from `start`
    /// ([`ClassGame::start_from`]): [`super::coupled::solve_nash_from`] on the classes.
    pub fn solve_nash(&self, start: Option<Vec<ClassMatrix>>, opts: &SolverOptions) -> Result<ClassNash, GameError> {
        let seats = self.seats().ok_or_else(|| GameError::Dimensions("class game without seats".into()))?;
        let mut p = match start {
            Some(p) if p.len() == seats.len() => p,
            _ => seats.iter().map(|s| s.q.clone()).collect(),
        };
        let mut change = f64::INFINITY;
        let mut acc = Anderson::new(ANDERSON_DEPTH);
        for it in 1..=opts.max_iter {
            let k = self.gains(&seats, &p).ok_or(GameError::Singular(it))?;
            let next = self.riccati_steps(&seats, &p, &k).ok_or(GameError::Singular(it))?;
            change = next
                .iter()
                .zip(&p)
                .map(|(a, b)| a.sub(b).map_or(f64::INFINITY, |d| d.max_abs()) / a.max_abs().max(f64::MIN_POSITIVE))
                .fold(0.0, f64::max);
            if next.iter().any(|m| !m.max_abs().is_finite()) {
                return Err(GameError::NotConverged { iterations: it, change: f64::INFINITY });
            }
            if change <= opts.tolerance {
                let k = self.gains(&seats, &next).ok_or(GameError::Singular(it))?;
                let rho = self.closed_loop(&k).ok_or(GameError::Singular(it))?.spectral_radius();
                if rho >= 1.0 || rho.is_nan() {
                    return Err(GameError::NotStabilising(rho));
                }
                return Ok(ClassNash { part: self.part.clone(), p: next, k, iterations: it, spectral_radius: rho });
            }
            if change > ANDERSON_START {
                p = next;
            } else {
                let mixed = acc.next(&Self::stack(&seats, &p), &Self::stack(&seats, &next));
                Self::unstack(&seats, &mixed, &mut p);
            }
        }
        Err(GameError::NotConverged { iterations: opts.max_iter, change })
    }

    /// The mean of α over each class (Algorithm 3.1 keeps α class-wise on a game with classes, up to the
    /// round-off of its updates).
    pub fn class_means(&self, alpha: &[f64]) -> Vec<f64> {
        let mut sum = vec![0.0; self.part.classes()];
        for (i, a) in alpha.iter().enumerate().take(self.part.players()) {
            sum[self.part.class_of(i)] += a;
        }
        sum.iter().zip(self.part.sizes()).map(|(s, n)| s / *n as f64).collect()
    }

    /// The Pareto solution [3.17]–[3.19] at the class-wise weights `alpha` (one per class): the DARE of
    /// (Ā, B̄, Σ α_i Q_i, blkdiag(α_i R_i)) component by component, and every player's tr P_i of its gains.
    pub fn pareto(&self, alpha: &[f64], opts: &SolverOptions) -> Result<ParetoSolution, GameError> {
        let m = self.part.classes();
        if alpha.len() != m {
            return Err(GameError::Dimensions(format!("{} weights for {m} classes", alpha.len())));
        }
        let sizes = self.part.sizes();
        let (qa, ra) = self.class_weights(alpha);
        let mut iterations = 0;
        let mut comps = Vec::new();
        for c in ClassMatrix::components_of(&[&self.a, &self.bbar, &qa, &ra]) {
            let sol =
                riccati::dare(c[0], c[1], c[2], c[3], opts.tolerance.min(1e-12), 200).map_err(GameError::Pareto)?;
            iterations = iterations.max(sol.iterations);
            comps.push(sol.p);
        }
        let dims = || GameError::Dimensions("Pareto components".into());
        let pbar = ClassMatrix::with_components(sizes, 6, 6, comps).ok_or_else(dims)?;
        let btp = self.bbar.transpose().mul(&pbar).ok_or_else(dims)?;
        let s = ra.add(&btp.mul(&self.bbar).ok_or_else(dims)?).ok_or_else(dims)?;
        let k = s.try_inverse().ok_or(GameError::Singular(iterations))?.mul(&btp.mul(&self.a).ok_or_else(dims)?);
        let k = k.ok_or_else(dims)?;
        let acl = self.closed_loop(&k).ok_or_else(dims)?;
        let seats = self.seats().ok_or_else(dims)?;
        let mut class_cost = Vec::with_capacity(m);
        for s in &seats {
            let ar = acl.refine(&self.part, &s.part).ok_or_else(dims)?;
            let sw = self.stage_weight(s, &k).ok_or_else(dims)?;
            class_cost.push(dlyap_on_classes(&ar, &sw, s.part.sizes())?.trace());
        }
        let players = self.part.players();
        let kd = k.to_dense(&self.part);
        Ok(ParetoSolution {
            alpha: (0..players).map(|i| alpha[self.part.class_of(i)]).collect(),
            k: (0..players).map(|i| kd.rows(3 * i, 3).into_owned()).collect(),
            p: pbar.to_dense(&self.part),
            costs: (0..players).map(|i| class_cost[self.part.class_of(i)]).collect(),
            iterations,
            spectral_radius: acl.spectral_radius(),
        })
    }
}

/// X = Aᵀ X A + S on the classes of `sizes`: one Lyapunov solve a component (6 × 6 or 6m × 6m).
fn dlyap_on_classes(a: &ClassMatrix, s: &ClassMatrix, sizes: &[usize]) -> Result<ClassMatrix, GameError> {
    let mut comps = Vec::new();
    for c in ClassMatrix::components_of(&[a, s]) {
        comps.push(dlyap(c[0], c[1])?);
    }
    ClassMatrix::with_components(sizes, 6, 6, comps)
        .ok_or_else(|| GameError::Dimensions("Lyapunov components on classes".into()))
}

impl ClassNash {
    /// K̄ = [K_1; …; K_N] (3N × 6N).
    pub fn gain_matrix(&self) -> DMatrix<f64> {
        self.k.to_dense(&self.part)
    }

    /// Every player's expected cost tr P_i (the threat point of Algorithm 3.1).
    pub fn costs(&self) -> Vec<f64> {
        (0..self.part.players()).map(|i| self.p[self.part.class_of(i)].trace()).collect()
    }

    /// Player i's P_i (6N × 6N).
    pub fn player_p(&self, i: usize) -> DMatrix<f64> {
        self.p[self.part.class_of(i)].to_dense(&self.part.single_out(i).0)
    }

    /// The equilibrium with every P_i and K_i written out.
    pub fn to_dense(&self) -> NashSolution {
        let k = self.gain_matrix();
        let n = self.part.players();
        NashSolution {
            k: (0..n).map(|i| k.rows(3 * i, 3).into_owned()).collect(),
            p: (0..n).map(|i| self.player_p(i)).collect(),
            iterations: self.iterations,
            spectral_radius: self.spectral_radius,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::game::bargaining::pareto;
    use crate::game::coupled::{LqGame, recursion};
    use crate::game::model::sub_game;
    use crate::testing::TestTeam;

    fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        (a - b).abs().max() / b.abs().max().max(1e-300)
    }

    /// The whole game and the game on classes of a complete-graph team with pinning `g` and estimates `gamma`.
    fn games(g: &[f64], gamma: &[[f64; 3]]) -> (LqGame, Option<ClassGame>) {
        let n = g.len();
        let d = TestTeam::thesis(n).topology(crate::Topology::Complete).pinning(g).build();
        let blocks = VehicleBlocks::new(&d.model, &d.control.game);
        let w = d.graph.w();
        (sub_game(&blocks, &w, &(0..n).collect::<Vec<_>>(), gamma), ClassGame::of_team(&blocks, &w, gamma))
    }

    fn faulty(n: usize, who: &[usize]) -> Vec<[f64; 3]> {
        (0..n).map(|i| if who.contains(&i) { [0.6, 1.0, 0.8] } else { [1.0; 3] }).collect()
    }

    /// The recursion on classes reaches the equilibrium of the whole recursion with every player's step
    /// computed (no symmetry used: an independent reference), to 1e-9 in every P_i and K_i, in the same
    /// number of steps; and it passes Theorem 2.2's residuals [2.48]/[2.49] on the whole game. Teams: all
    /// pinned (one class), two of six pinned, an LOE on one vehicle (two classes) and on a pinned and an
    /// unpinned vehicle of a seven-vehicle team (four classes).
    #[test]
    fn the_recursion_on_classes_is_the_whole_recursion() {
        let opts = SolverOptions::default();
        for (name, g, gamma) in [
            ("all pinned", vec![1.0; 5], faulty(5, &[])),
            ("two of six pinned", vec![1.0, 0.0, 0.0, 1.0, 0.0, 0.0], faulty(6, &[])),
            ("one faulty", vec![1.0; 5], faulty(5, &[2])),
            ("seven, two faulty", vec![1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0], faulty(7, &[3, 4])),
        ] {
            let (game, cg) = games(&g, &gamma);
            let cg = cg.unwrap_or_else(|| panic!("{name}: the team has classes"));
            let fast = cg.solve_nash(None, &opts).unwrap().to_dense();
            let full = recursion(&game, game.q.clone(), &opts, ANDERSON_DEPTH, false).unwrap();
            for i in 0..game.players() {
                assert!(rel(&fast.p[i], &full.p[i]) < 1e-9, "{name} P_{i}: {:e}", rel(&fast.p[i], &full.p[i]));
                assert!(rel(&fast.k[i], &full.k[i]) < 1e-9, "{name} K_{i}: {:e}", rel(&fast.k[i], &full.k[i]));
            }
            assert_eq!(fast.iterations, full.iterations, "{name}");
            assert!((fast.spectral_radius - full.spectral_radius).abs() < 1e-9, "{name}");
            let (r48, r49) = game.residuals(&fast.k, &fast.p);
            assert!(r48 < 1e-9 && r49 < 1e-9, "{name}: residuals {r48:e} {r49:e}");
        }
    }

    /// A redesign after a fault starts from the nominal equilibrium (its classes refined by the faulty
    /// vehicle) and reaches the cold solve's equilibrium in fewer steps; a start whose classes the new game
    /// does not refine is refused.
    #[test]
    fn a_warm_start_splits_the_classes_of_the_nominal_equilibrium() {
        let opts = SolverOptions::default();
        let (_, nominal) = games(&[1.0; 6], &faulty(6, &[]));
        let nominal = nominal.unwrap().solve_nash(None, &opts).unwrap();
        let (game, cg) = games(&[1.0; 6], &faulty(6, &[4]));
        let cg = cg.unwrap();
        let start = cg.start_from(&nominal).expect("the fault refines the nominal classes");
        let warm = cg.solve_nash(Some(start), &opts).unwrap();
        let cold = cg.solve_nash(None, &opts).unwrap();
        assert!(rel(&warm.gain_matrix(), &cold.gain_matrix()) < 1e-9);
        assert!(warm.iterations < cold.iterations, "{} vs {}", warm.iterations, cold.iterations);
        let (r48, r49) = game.residuals(&warm.to_dense().k, &warm.to_dense().p);
        assert!(r48 < 1e-9 && r49 < 1e-9, "residuals {r48:e} {r49:e}");
        let (_, nominal_game) = games(&[1.0; 6], &faulty(6, &[]));
        assert!(nominal_game.unwrap().start_from(&warm).is_none(), "merged classes are not a refinement");
    }

    /// The Pareto solution on classes is the whole game's DARE [3.18]–[3.19] (gains, P̄, every player's cost
    /// tr P_i, ρ), at equal weights and at class-wise unequal ones with a faulty vehicle.
    #[test]
    fn the_pareto_solution_on_classes_is_the_whole_games() {
        let opts = SolverOptions::default();
        for (g, gamma, alpha) in [
            (vec![1.0; 5], faulty(5, &[]), vec![1.0]),
            (vec![1.0, 0.0, 0.0, 1.0, 0.0], faulty(5, &[2]), vec![0.3, 0.1, 0.25]),
        ] {
            let (game, cg) = games(&g, &gamma);
            let cg = cg.unwrap();
            let players: Vec<f64> = (0..g.len()).map(|i| alpha[cg.partition().class_of(i)]).collect();
            assert_eq!(cg.class_means(&players), alpha);
            let fast = cg.pareto(&alpha, &opts).unwrap();
            let full = pareto(&game, &players, &opts).unwrap();
            assert!(rel(&fast.p, &full.p) < 1e-9, "P̄ {:e}", rel(&fast.p, &full.p));
            for i in 0..g.len() {
                assert!(rel(&fast.k[i], &full.k[i]) < 1e-9, "K_{i}");
                assert!((fast.costs[i] - full.costs[i]).abs() < 1e-9 * full.costs[i], "J_{i}");
            }
            assert!((fast.spectral_radius - full.spectral_radius).abs() < 1e-9);
            assert_eq!(fast.alpha, players);
        }
    }

    /// The predicted post-fault cost [4.14] / [4.24] on classes is the whole game's (`index::predicted_cost`
    /// with Γ := Γ̂): the delay part along E(t+1) = Φ E(t) + w, the nominal part E(f+d)ᵀ P^a E(f+d) and zero
    /// estimation parts, for the sum over the agents and for class-wise α, on a six-vehicle team with two
    /// pinned and an LOE on an unpinned vehicle; a gain without the game's classes gives None.
    #[test]
    fn the_predicted_cost_on_classes_is_the_whole_games() {
        use crate::game::index::{IndexInputs, predicted_cost, predicted_cost_on_classes};
        let opts = SolverOptions::default();
        let g = [1.0, 0.0, 0.0, 1.0, 0.0, 0.0];
        let (_, nominal) = games(&g, &faulty(6, &[]));
        let kn = nominal.unwrap().solve_nash(None, &opts).unwrap().gain_matrix();
        let hat = faulty(6, &[4]);
        let (_, cg) = games(&g, &hat);
        let cg = cg.unwrap();
        let ka = cg.solve_nash(None, &opts).unwrap().gain_matrix();
        let d = TestTeam::thesis(6).topology(crate::Topology::Complete).pinning(&g).build();
        let blocks = VehicleBlocks::new(&d.model, &d.control.game);
        let unit = sub_game(&blocks, &d.graph.w(), &(0..6).collect::<Vec<_>>(), &[[1.0; 3]; 6]);
        let rows = |k: &DMatrix<f64>| (0..6).map(|i| k.rows(3 * i, 3).into_owned()).collect::<Vec<_>>();
        let e_f = DVector::from_fn(36, |i, _| 0.3 * (1.3 * i as f64).cos());
        let u_star = [170.0, 0.0, 0.0];
        let alpha: Vec<f64> = (0..6).map(|i| [0.2, 0.1, 0.15][cg.partition().class_of(i)]).collect();
        for weights in [vec![1.0; 6], alpha] {
            let inputs = IndexInputs {
                game: &unit,
                weights: &weights,
                k_nominal: &rows(&kn),
                k_accommodated: &rows(&ka),
                gamma: &hat,
                gamma_hat: &hat,
                u_star,
            };
            let want = predicted_cost(&inputs, &e_f, 10).unwrap();
            let got = predicted_cost_on_classes(&cg, &weights, &kn, &ka, u_star, &e_f, 10).unwrap().unwrap();
            for (name, a, b) in [("delay", got.delay, want.delay), ("nominal", got.nominal, want.nominal)] {
                assert!((a - b).abs() <= 1e-9 * b.abs(), "{name}: {a} vs {b}");
            }
            assert!(want.delay > 0.0 && want.nominal > 0.0);
            assert_eq!((got.estimation, want.estimation), (0.0, 0.0));
            assert_eq!((got.estimation_first_order, want.estimation_first_order), (0.0, 0.0));
            assert!((got.total - want.total).abs() <= 1e-9 * want.total && got.gamma_assumed && got.delay_steps == 10);
        }
        let mut odd = ka.clone();
        odd[(0, 7)] += 1.0;
        assert!(predicted_cost_on_classes(&cg, &[1.0; 6], &kn, &odd, u_star, &e_f, 10).unwrap().is_none());
    }

    /// Teams without classes to use run on the whole game: a ring (W's off-diagonal entries depend on who
    /// is whose neighbour, not on classes) and a team whose vehicles are all different.
    #[test]
    fn a_team_without_classes_has_no_class_game() {
        let d = TestTeam::thesis(5).topology(crate::Topology::Ring).build();
        let blocks = VehicleBlocks::new(&d.model, &d.control.game);
        assert!(ClassGame::of_team(&blocks, &d.graph.w(), &faulty(5, &[])).is_none());
        let gamma: Vec<[f64; 3]> = (0..3).map(|i| [1.0 - 0.1 * i as f64, 1.0, 1.0]).collect();
        assert!(games(&[1.0; 3], &gamma).1.is_none());
        assert!(games(&[1.0; 3], &faulty(3, &[])).1.is_some());
    }
}
