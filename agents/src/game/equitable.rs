//! Team matrices that permuting the players inside their classes leaves unchanged, held by their
//! components in the basis that block-diagonalises them: O(1) in the team's size for a fixed number of
//! classes.
//!
//! Let the N players fall into classes C_1 … C_m (n_p members each) and let M be a team matrix of N × N
//! blocks of s_r × s_c (6 × 6 for a weight, 6 × 3 for an input matrix, 3 × 6 for a gain). M is unchanged by
//! every permutation of players inside classes exactly when its blocks are
//!
//! ```text
//! M_ab = δ_ab D_p + O_pq        (a ∈ C_p, b ∈ C_q)
//! ```
//!
//! In the orthonormal basis of the class means (1_p / √n_p) and of the zero-sum vectors inside each class,
//! M is block diagonal: n_p − 1 copies of D_p for every class, and the quotient
//! Q̃_pq = δ_pq D_p + √(n_p n_q) O_pq (m s_r × m s_c) on the means. Products, sums, transposes and inverses
//! act component by component, and so do the spectrum and the solutions of DAREs and Lyapunov equations whose
//! data have the structure: a 6N-state team problem becomes m + (classes of two or more) problems of 6 or
//! 6m states. A class of one has no zero-sum vectors; its D is kept at zero.

use nalgebra::{DMatrix, DVector};

/// A partition of the players into classes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Partition {
    class: Vec<usize>,
    sizes: Vec<usize>,
}

impl Partition {
    /// Players with equal keys share a class; classes are numbered in order of their first member.
    pub fn from_keys<K: PartialEq>(keys: &[K]) -> Self {
        let mut firsts: Vec<usize> = Vec::new();
        let mut class = Vec::with_capacity(keys.len());
        for (i, k) in keys.iter().enumerate() {
            let c = firsts.iter().position(|&f| keys[f] == *k).unwrap_or_else(|| {
                firsts.push(i);
                firsts.len() - 1
            });
            class.push(c);
        }
        Self::from_labels(class)
    }

    fn from_labels(class: Vec<usize>) -> Self {
        let m = class.iter().map(|c| c + 1).max().unwrap_or(0);
        let mut sizes = vec![0; m];
        for &c in &class {
            sizes[c] += 1;
        }
        Self { class, sizes }
    }

    /// Number of players.
    pub fn players(&self) -> usize {
        self.class.len()
    }

    /// Number of classes.
    pub fn classes(&self) -> usize {
        self.sizes.len()
    }

    /// Player i's class.
    pub fn class_of(&self, i: usize) -> usize {
        self.class[i]
    }

    /// The members' count of every class.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// The first member of class c.
    pub fn first(&self, c: usize) -> usize {
        self.class.iter().position(|&x| x == c).unwrap_or(0)
    }

    /// The partition with player i in a class of its own (numbered last), and that class: what is left of
    /// a player's class keeps its number. A player alone already keeps its partition.
    pub fn single_out(&self, i: usize) -> (Partition, usize) {
        let c = self.class[i];
        if self.sizes[c] == 1 {
            return (self.clone(), c);
        }
        let mut class = self.class.clone();
        class[i] = self.sizes.len();
        (Self::from_labels(class), self.sizes.len())
    }

    /// Whether every class of `self` lies inside one class of `coarse` (self refines coarse).
    pub fn refines(&self, coarse: &Partition) -> bool {
        self.players() == coarse.players()
            && (0..self.players()).all(|i| coarse.class[self.first(self.class[i])] == coarse.class[i])
    }
}

/// A team matrix with blocks δ_ab D_p + O_pq, held as its components D_p and Q̃ (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct ClassMatrix {
    sizes: Vec<usize>,
    rows: usize,
    cols: usize,
    d: Vec<DMatrix<f64>>,
    q: DMatrix<f64>,
}

impl ClassMatrix {
    /// The matrix whose diagonal blocks of class p are `diag(p)` and whose blocks (a, b), a ∈ C_p, b ∈ C_q,
    /// a ≠ b, are `off(p, q)` (asked for p = q only when the class has two members or more); blocks of
    /// `rows` × `cols`.
    pub fn from_blocks(
        sizes: &[usize],
        rows: usize,
        cols: usize,
        diag: impl Fn(usize) -> DMatrix<f64>,
        off: impl Fn(usize, usize) -> DMatrix<f64>,
    ) -> Self {
        let m = sizes.len();
        let mut q = DMatrix::zeros(m * rows, m * cols);
        let mut d = Vec::with_capacity(m);
        for p in 0..m {
            let own = diag(p);
            // A class of one: its diagonal block is all of it (O_pp), D_p stays zero.
            let o_pp = if sizes[p] > 1 { off(p, p) } else { own.clone() };
            let dp = if sizes[p] > 1 { &own - &o_pp } else { DMatrix::zeros(rows, cols) };
            for c in 0..m {
                let o = if c == p { o_pp.clone() } else { off(p, c) };
                let scale = ((sizes[p] * sizes[c]) as f64).sqrt();
                let block = if c == p { &dp + o * scale } else { o * scale };
                q.view_mut((p * rows, c * cols), (rows, cols)).copy_from(&block);
            }
            d.push(dp);
        }
        Self { sizes: sizes.to_vec(), rows, cols, d, q }
    }

    /// I_N ⊗ X_p: block diagonal, class p's blocks `blocks[p]`.
    pub fn block_diagonal(sizes: &[usize], blocks: &[DMatrix<f64>]) -> Self {
        let (rows, cols) = blocks.first().map_or((0, 0), |b| b.shape());
        Self::from_blocks(sizes, rows, cols, |p| blocks[p].clone(), |_, _| DMatrix::zeros(rows, cols))
    }

    /// The class sizes.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// The block shape.
    pub fn block_shape(&self) -> (usize, usize) {
        (self.rows, self.cols)
    }

    fn q_block(&self, p: usize, c: usize) -> DMatrix<f64> {
        self.q.view((p * self.rows, c * self.cols), (self.rows, self.cols)).into_owned()
    }

    /// O_pq: the block (a, b) for a ∈ C_p, b ∈ C_q, a ≠ b.
    pub fn off_block(&self, p: usize, c: usize) -> DMatrix<f64> {
        let scale = ((self.sizes[p] * self.sizes[c]) as f64).sqrt();
        let mut o = self.q_block(p, c);
        if p == c {
            o -= &self.d[p];
        }
        o / scale
    }

    /// D_p + O_pp: a diagonal block of class p.
    pub fn diag_block(&self, p: usize) -> DMatrix<f64> {
        &self.d[p] + self.off_block(p, p)
    }

    fn same_shape(&self, o: &Self) -> bool {
        self.sizes == o.sizes && self.rows == o.rows && self.cols == o.cols
    }

    /// self · o (None if the classes or block shapes do not match).
    pub fn mul(&self, o: &Self) -> Option<Self> {
        if self.sizes != o.sizes || self.cols != o.rows {
            return None;
        }
        Some(Self {
            sizes: self.sizes.clone(),
            rows: self.rows,
            cols: o.cols,
            d: self.d.iter().zip(&o.d).map(|(a, b)| a * b).collect(),
            q: &self.q * &o.q,
        })
    }

    fn zip(&self, o: &Self, f: impl Fn(&DMatrix<f64>, &DMatrix<f64>) -> DMatrix<f64>) -> Option<Self> {
        self.same_shape(o).then(|| Self {
            sizes: self.sizes.clone(),
            rows: self.rows,
            cols: self.cols,
            d: self.d.iter().zip(&o.d).map(|(a, b)| f(a, b)).collect(),
            q: f(&self.q, &o.q),
        })
    }

    /// self + o.
    pub fn add(&self, o: &Self) -> Option<Self> {
        self.zip(o, |a, b| a + b)
    }

    /// self − o.
    pub fn sub(&self, o: &Self) -> Option<Self> {
        self.zip(o, |a, b| a - b)
    }

    /// c · self.
    pub fn scale(&self, c: f64) -> Self {
        Self { d: self.d.iter().map(|x| x * c).collect(), q: &self.q * c, ..self.clone() }
    }

    /// Mᵀ (the basis is orthonormal, so every component is transposed).
    pub fn transpose(&self) -> Self {
        Self {
            sizes: self.sizes.clone(),
            rows: self.cols,
            cols: self.rows,
            d: self.d.iter().map(|x| x.transpose()).collect(),
            q: self.q.transpose(),
        }
    }

    /// (M + Mᵀ) / 2.
    pub fn symmetrised(&self) -> Self {
        let t = self.transpose();
        self.zip(&t, |a, b| (a + b) * 0.5).unwrap_or_else(|| self.clone())
    }

    /// M⁻¹ (None if a component is singular).
    pub fn try_inverse(&self) -> Option<Self> {
        let mut d = Vec::with_capacity(self.d.len());
        for (p, dp) in self.d.iter().enumerate() {
            d.push(if self.sizes[p] > 1 { dp.clone().try_inverse()? } else { dp.clone() });
        }
        Some(Self { d, q: self.q.clone().try_inverse()?, ..self.clone() })
    }

    /// The components that carry the matrix: D_p of every class of two or more, then Q̃.
    fn components(&self) -> impl Iterator<Item = &DMatrix<f64>> {
        self.d.iter().zip(&self.sizes).filter(|(_, n)| **n > 1).map(|(d, _)| d).chain(std::iter::once(&self.q))
    }

    /// Applies f to every carrying component (D_p of a class of one stays zero).
    pub fn try_map<E>(&self, mut f: impl FnMut(&DMatrix<f64>) -> Result<DMatrix<f64>, E>) -> Result<Self, E> {
        let mut d = Vec::with_capacity(self.d.len());
        for (dp, n) in self.d.iter().zip(&self.sizes) {
            d.push(if *n > 1 { f(dp)? } else { dp.clone() });
        }
        let q = f(&self.q)?;
        let (rows, cols) =
            if self.sizes.is_empty() { (0, 0) } else { (q.nrows() / self.sizes.len(), q.ncols() / self.sizes.len()) };
        Ok(Self { sizes: self.sizes.clone(), rows, cols, d, q })
    }

    /// The components of four matrices with the same classes, side by side (for a DARE or a Lyapunov
    /// equation solved component by component).
    pub fn components_of<'a>(ms: &[&'a Self]) -> Vec<Vec<&'a DMatrix<f64>>> {
        let Some(first) = ms.first() else { return Vec::new() };
        let mut out = Vec::new();
        for (p, n) in first.sizes.iter().enumerate() {
            if *n > 1 {
                out.push(ms.iter().map(|m| &m.d[p]).collect());
            }
        }
        out.push(ms.iter().map(|m| &m.q).collect());
        out
    }

    /// Rebuilds a matrix from new values of its carrying components, in [`ClassMatrix::components_of`]'s order.
    pub fn with_components(sizes: &[usize], rows: usize, cols: usize, mut comps: Vec<DMatrix<f64>>) -> Option<Self> {
        let q = comps.pop()?;
        let mut it = comps.into_iter();
        let mut d = Vec::with_capacity(sizes.len());
        for n in sizes {
            d.push(if *n > 1 { it.next()? } else { DMatrix::zeros(rows, cols) });
        }
        (q.shape() == (sizes.len() * rows, sizes.len() * cols)).then(|| Self {
            sizes: sizes.to_vec(),
            rows,
            cols,
            d,
            q,
        })
    }

    /// tr M = Σ_p (n_p − 1) tr D_p + tr Q̃.
    pub fn trace(&self) -> f64 {
        self.d.iter().zip(&self.sizes).map(|(d, n)| (*n as f64 - 1.0) * d.trace()).sum::<f64>() + self.q.trace()
    }

    /// The largest |entry| of the whole team matrix (over its distinct blocks).
    pub fn max_abs(&self) -> f64 {
        let m = self.sizes.len();
        let mut best = 0.0f64;
        for p in 0..m {
            best = best.max(self.diag_block(p).amax());
            for c in 0..m {
                if c != p || self.sizes[p] > 1 {
                    best = best.max(self.off_block(p, c).amax());
                }
            }
        }
        best
    }

    /// The spectral radius of the team matrix: the largest over its components.
    pub fn spectral_radius(&self) -> f64 {
        self.components().map(crate::riccati::spectral_radius).fold(0.0, f64::max)
    }

    /// The matrix as a vector whose dot products are those of the whole team matrix (Frobenius): the
    /// components weighted by the square roots of their multiplicities (n_p − 1 for D_p, 1 for Q̃).
    pub fn to_isometric(&self) -> Vec<f64> {
        let mut v = Vec::new();
        for (d, n) in self.d.iter().zip(&self.sizes).filter(|(_, n)| **n > 1) {
            let w = (*n as f64 - 1.0).sqrt();
            v.extend(d.iter().map(|x| x * w));
        }
        v.extend(self.q.iter().copied());
        v
    }

    /// The inverse of [`ClassMatrix::to_isometric`] into a matrix of this one's classes and shape (the
    /// slice holds exactly its entries).
    pub fn set_from_isometric(&mut self, v: &[f64]) {
        let mut at = 0;
        for (d, n) in self.d.iter_mut().zip(&self.sizes).filter(|(_, n)| **n > 1) {
            let w = (*n as f64 - 1.0).sqrt();
            let len = d.len();
            d.iter_mut().zip(&v[at..at + len]).for_each(|(x, y)| *x = y / w);
            at += len;
        }
        let len = self.q.len();
        self.q.iter_mut().zip(&v[at..at + len]).for_each(|(x, y)| *x = *y);
    }

    /// The same matrix over a finer partition (`to` refines `from`, the partition this one is over), or
    /// None if it does not.
    pub fn refine(&self, from: &Partition, to: &Partition) -> Option<Self> {
        if from.sizes() != self.sizes.as_slice() || !to.refines(from) {
            return None;
        }
        let parent: Vec<usize> = (0..to.classes()).map(|c| from.class_of(to.first(c))).collect();
        Some(Self::from_blocks(
            to.sizes(),
            self.rows,
            self.cols,
            |c| self.diag_block(parent[c]),
            |c, e| self.off_block(parent[c], parent[e]),
        ))
    }

    /// M v for a whole team vector v (N s_c) over `part`: (M v)_a = D_p v_a + Σ_q O_pq Σ_{b ∈ C_q} v_b, in
    /// O(N m) block products (None if the sizes do not match).
    pub fn apply(&self, part: &Partition, v: &DVector<f64>) -> Option<DVector<f64>> {
        let n = part.players();
        if part.sizes() != self.sizes.as_slice() || v.len() != n * self.cols {
            return None;
        }
        let m = self.sizes.len();
        let mut sums = vec![DVector::zeros(self.cols); m];
        for b in 0..n {
            sums[part.class_of(b)] += v.rows(b * self.cols, self.cols);
        }
        let off: Vec<Vec<DVector<f64>>> =
            (0..m).map(|p| (0..m).map(|c| self.off_block(p, c) * &sums[c]).collect()).collect();
        let mut out = DVector::zeros(n * self.rows);
        for a in 0..n {
            let p = part.class_of(a);
            let mut y = &self.d[p] * v.rows(a * self.cols, self.cols);
            for o in &off[p] {
                y += o;
            }
            out.rows_mut(a * self.rows, self.rows).copy_from(&y);
        }
        Some(out)
    }

    /// The whole team matrix (N s_r × N s_c) over `part` (whose sizes are this matrix's).
    pub fn to_dense(&self, part: &Partition) -> DMatrix<f64> {
        let n = part.players();
        let m = self.sizes.len();
        let diag: Vec<_> = (0..m).map(|p| self.diag_block(p)).collect();
        let off: Vec<Vec<_>> = (0..m).map(|p| (0..m).map(|c| self.off_block(p, c)).collect()).collect();
        let mut out = DMatrix::zeros(n * self.rows, n * self.cols);
        for a in 0..n {
            for b in 0..n {
                let (p, c) = (part.class_of(a), part.class_of(b));
                let block = if a == b { &diag[p] } else { &off[p][c] };
                out.view_mut((a * self.rows, b * self.cols), (self.rows, self.cols)).copy_from(block);
            }
        }
        out
    }

    /// Reads the structure from a whole team matrix over `part` (its blocks at the classes' first members;
    /// exact only if the matrix has the structure).
    pub fn from_dense(m: &DMatrix<f64>, part: &Partition, rows: usize, cols: usize) -> Self {
        let block = |a: usize, b: usize| m.view((a * rows, b * cols), (rows, cols)).into_owned();
        let firsts: Vec<usize> = (0..part.classes()).map(|c| part.first(c)).collect();
        let other = |p: usize, c: usize| {
            let a = firsts[p];
            let b = (0..part.players()).find(|&b| b != a && part.class_of(b) == c).unwrap_or(a);
            block(a, b)
        };
        Self::from_blocks(part.sizes(), rows, cols, |p| block(firsts[p], firsts[p]), other)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random(rows: usize, cols: usize, seed: u64) -> DMatrix<f64> {
        let mut s = seed.wrapping_mul(0x9e3779b97f4a7c15);
        DMatrix::from_fn(rows, cols, |_, _| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        })
    }

    /// A structured dense matrix over `part` with random D_p and O_pq.
    fn structured(part: &Partition, rows: usize, cols: usize, seed: u64) -> DMatrix<f64> {
        let m = part.classes();
        let d: Vec<_> = (0..m).map(|p| random(rows, cols, seed + p as u64)).collect();
        let o: Vec<Vec<_>> =
            (0..m).map(|p| (0..m).map(|c| random(rows, cols, seed + 100 + (p * m + c) as u64)).collect()).collect();
        let n = part.players();
        let mut out = DMatrix::zeros(n * rows, n * cols);
        for a in 0..n {
            for b in 0..n {
                let (p, c) = (part.class_of(a), part.class_of(b));
                let mut blk = o[p][c].clone();
                if a == b {
                    blk += &d[p];
                }
                out.view_mut((a * rows, b * cols), (rows, cols)).copy_from(&blk);
            }
        }
        out
    }

    fn close(a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64) {
        assert_eq!(a.shape(), b.shape());
        let e = (a - b).amax() / b.amax().max(1.0);
        assert!(e < tol, "differ by {e:e}");
    }

    fn part() -> Partition {
        // Classes of 3, 1 and 2 players, interleaved.
        Partition::from_keys(&[0, 1, 0, 2, 2, 0])
    }

    /// Every operation, done on the components, is the operation on the whole dense matrices.
    #[test]
    fn the_components_multiply_add_transpose_and_invert_as_the_team_matrices_do() {
        let part = part();
        assert_eq!(part.sizes(), &[3, 1, 2]);
        let a = structured(&part, 2, 3, 1);
        let b = structured(&part, 3, 2, 7);
        let c = structured(&part, 2, 3, 13);
        let (ca, cb, cc) = (
            ClassMatrix::from_dense(&a, &part, 2, 3),
            ClassMatrix::from_dense(&b, &part, 3, 2),
            ClassMatrix::from_dense(&c, &part, 2, 3),
        );
        close(&ca.to_dense(&part), &a, 1e-14);
        close(&ca.mul(&cb).unwrap().to_dense(&part), &(&a * &b), 1e-13);
        close(&ca.add(&cc).unwrap().to_dense(&part), &(&a + &c), 1e-14);
        close(&ca.sub(&cc).unwrap().to_dense(&part), &(&a - &c), 1e-14);
        close(&ca.transpose().to_dense(&part), &a.transpose(), 1e-14);
        close(&ca.scale(-2.5).to_dense(&part), &(&a * -2.5), 1e-14);
        let sq = &a * &b + DMatrix::identity(12, 12) * 3.0;
        let csq = ClassMatrix::from_dense(&sq, &part, 2, 2);
        close(&csq.try_inverse().unwrap().to_dense(&part), &sq.clone().try_inverse().unwrap(), 1e-12);
        assert!((csq.trace() - sq.trace()).abs() < 1e-12);
        assert!((csq.max_abs() - sq.amax()).abs() < 1e-14);
        assert!((csq.spectral_radius() - crate::riccati::spectral_radius(&sq)).abs() < 1e-10);
        // Dot products: the isometric vector's norm is the Frobenius norm of the team matrix.
        let v = csq.to_isometric();
        let norm: f64 = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((norm - sq.norm()).abs() < 1e-12 * sq.norm());
        let mut back = csq.scale(0.0);
        back.set_from_isometric(&v);
        close(&back.to_dense(&part), &sq, 1e-14);
        // Applied to a vector: the dense product.
        let v = DVector::from_fn(12, |i, _| (i as f64 * 0.7).sin());
        let got = csq.apply(&part, &v).unwrap();
        assert!((&got - &sq * &v).amax() < 1e-12);
        assert!(csq.apply(&part, &DVector::zeros(11)).is_none());
        // Mismatched shapes are refused, not panicked on.
        assert!(ca.mul(&cc).is_none());
        assert!(ca.add(&cb).is_none());
    }

    /// Refining keeps the matrix: singling a player out of its class gives the same dense matrix over the
    /// finer partition, and a partition that is not finer is refused.
    #[test]
    fn a_matrix_refined_to_a_finer_partition_is_the_same_matrix() {
        let part = part();
        let a = structured(&part, 2, 2, 3);
        let ca = ClassMatrix::from_dense(&a, &part, 2, 2);
        let (fine, own) = part.single_out(2);
        assert_eq!(fine.sizes(), &[2, 1, 2, 1]);
        assert_eq!((own, fine.class_of(2)), (3, 3));
        let cf = ca.refine(&part, &fine).unwrap();
        close(&cf.to_dense(&fine), &a, 1e-14);
        assert!(cf.refine(&fine, &part).is_none());
        // A player alone is already singled out.
        assert_eq!(part.single_out(1), (part.clone(), 1));
    }
}
