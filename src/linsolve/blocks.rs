//! A matrix whose nonzero entries make independent diagonal blocks, solved
//! block by block: a coupled model's mass matrix M. Its PD nodes outside
//! the BEM regions carry their lumped mass alone (M shares K's pattern, so
//! their bond entries are stored zeros), and each BEM region's M̄ is a
//! dense block of its DOFs; no entry couples two of these. So `M⁻¹` is
//! `1/m` on the single DOFs and one dense LU per block (`DenseLu`: rows
//! scaled by powers of two, partial pivoting), which is all the
//! factorization there is to do: the block elimination
//! ([`super::schur::FaerSchur`]) found the same blocks through its
//! symmetry map, partition, Cholesky factor of the (diagonal) SPD part and
//! interface elimination, 0.15 s on the notched plate BEM-PD's M, where
//! this takes the blocks' LUs alone.
//!
//! The blocks are the connected components of the graph of the nonzero
//! off-diagonal entries, found at each factorization (values decide them,
//! not the stored pattern). [`BlockDiagonal::fits`] tells whether a matrix
//! has no block above [`MAX_BLOCK`] DOFs.

use faer::Mat;
use sprs::CsMat;

use super::regions::{join, root, DenseLu, Scratch};
use super::{LinearSolver, SolverStats};
use crate::error::Error;

/// Largest block factored dense (its LU takes `(2/3) n³` flops: about
/// 0.1 s at 1250, Kalthoff–Winkler at 1.25 mm's outer regions).
pub const MAX_BLOCK: usize = 2500;

/// One dense block: its DOFs in increasing order and their LU.
struct Block {
    dofs: Vec<usize>,
    lu: DenseLu,
    /// The block's part of a right-hand side (scratch).
    x: Mat<f64>,
}

/// `1/a_ii` on the DOFs that are blocks of their own, a dense LU on the
/// others (module doc).
#[derive(Default)]
pub struct BlockDiagonal {
    /// `1/a_ii` where DOF i is alone, 0 on the blocks' DOFs.
    inverse: Vec<f64>,
    blocks: Vec<Block>,
    mem: Scratch,
    stats: SolverStats,
}

/// The connected components of the graph of `a`'s nonzero off-diagonal
/// entries with more than one DOF, each in increasing order.
fn components(a: &CsMat<f64>) -> Vec<Vec<usize>> {
    let n = a.rows();
    let mut parent: Vec<usize> = (0..n).collect();
    for (j, col) in a.outer_iterator().enumerate() {
        for (i, &v) in col.iter() {
            if i != j && v != 0.0 {
                join(&mut parent, i, j);
            }
        }
    }
    let mut index = vec![usize::MAX; n];
    let mut out: Vec<Vec<usize>> = Vec::new();
    for k in 0..n {
        let r = root(&mut parent, k);
        if index[r] == usize::MAX {
            index[r] = out.len();
            out.push(Vec::new());
        }
        out[index[r]].push(k);
    }
    out.retain(|c| c.len() > 1);
    out
}

impl BlockDiagonal {
    /// True when every block of `a`'s nonzero entries has at most
    /// [`MAX_BLOCK`] DOFs.
    pub fn fits(a: &CsMat<f64>) -> bool {
        components(a).iter().all(|c| c.len() <= MAX_BLOCK)
    }
}

impl LinearSolver for BlockDiagonal {
    fn name(&self) -> &'static str {
        "faer-blocks"
    }

    fn analyze(&mut self, _a: &CsMat<f64>) -> Result<(), Error> {
        // the blocks follow the values: found by each factorization
        Ok(())
    }

    fn factorize(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        let t0 = std::time::Instant::now();
        if !a.is_csc() || a.rows() != a.cols() {
            return Err(Error::Solver("the block solver takes a square CSC matrix".into()));
        }
        let n = a.rows();
        let comps = components(a);
        if let Some(c) = comps.iter().find(|c| c.len() > MAX_BLOCK) {
            return Err(Error::Solver(format!(
                "a block of {} DOFs is over the dense limit {MAX_BLOCK}",
                c.len()
            )));
        }
        // position of each DOF in its block (usize::MAX: alone)
        let mut pos = vec![usize::MAX; n];
        let mut owner = vec![usize::MAX; n];
        for (b, c) in comps.iter().enumerate() {
            for (k, &d) in c.iter().enumerate() {
                (pos[d], owner[d]) = (k, b);
            }
        }
        let mut dense: Vec<Mat<f64>> = comps.iter().map(|c| Mat::zeros(c.len(), c.len())).collect();
        // NaN until a single DOF's diagonal is read (a missing one is a zero pivot)
        self.inverse = (0..n)
            .map(|d| if owner[d] == usize::MAX { f64::NAN } else { 0.0 })
            .collect();
        for (j, col) in a.outer_iterator().enumerate() {
            for (i, &v) in col.iter() {
                match (owner[j] == usize::MAX, i == j) {
                    (true, true) => self.inverse[j] = 1.0 / v,
                    (true, false) => {} // a stored zero (components above)
                    (false, _) if owner[i] == owner[j] => dense[owner[j]][(pos[i], pos[j])] = v,
                    (false, _) => {} // a stored zero between blocks
                }
            }
        }
        if let Some(i) = (0..n).find(|&i| owner[i] == usize::MAX && !self.inverse[i].is_finite()) {
            return Err(Error::Solver(format!("zero pivot at DOF {i}")));
        }
        self.blocks.clear();
        for (c, m) in comps.into_iter().zip(dense) {
            let mut lu = DenseLu::empty();
            if !lu.factor(m, &mut self.mem) {
                return Err(Error::Solver(format!(
                    "a block of {} DOFs (from DOF {}) is singular",
                    c.len(),
                    c[0]
                )));
            }
            let x = Mat::zeros(c.len(), 1);
            self.blocks.push(Block { dofs: c, lu, x });
        }
        self.stats.factorizations += 1;
        self.stats.factor_s += t0.elapsed().as_secs_f64();
        let entries: usize = self.blocks.iter().map(|b| b.dofs.len().pow(2)).sum();
        self.stats.factor_nnz = Some(entries + n);
        self.stats.solve_bytes = Some(8 * (entries + n));
        Ok(())
    }

    fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        let t0 = std::time::Instant::now();
        for (x, &inv) in rhs.iter_mut().zip(&self.inverse) {
            if inv != 0.0 {
                *x *= inv;
            }
        }
        for b in &mut self.blocks {
            for (k, &d) in b.dofs.iter().enumerate() {
                b.x[(k, 0)] = rhs[d];
            }
            b.lu.solve(b.x.as_mut(), &mut self.mem);
            for (k, &d) in b.dofs.iter().enumerate() {
                rhs[d] = b.x[(k, 0)];
            }
        }
        self.stats.solves += 1;
        self.stats.solve_s += t0.elapsed().as_secs_f64();
        Ok(())
    }

    fn stats(&self) -> &SolverStats {
        &self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 7×7 matrix with three blocks by its nonzeros, {0, 3, 5} (a dense
    /// unsymmetric 3×3 one), {2, 6} and the single DOFs 1 and 4, and
    /// stored zeros that join them in the pattern: its solve equals the
    /// dense LU's, to round-off of a 7×7 system (1e-14 of |x|), and the
    /// blocks are those of the values.
    #[test]
    fn blocks_of_the_nonzeros_solve_as_the_whole_matrix() {
        let n = 7;
        let mut dense = nalgebra::DMatrix::<f64>::zeros(n, n);
        let block = [0, 3, 5];
        for (a, &i) in block.iter().enumerate() {
            for (b, &j) in block.iter().enumerate() {
                dense[(i, j)] = if i == j {
                    4.0 + a as f64
                } else {
                    0.5 + 0.25 * a as f64 - 0.3 * b as f64
                };
            }
        }
        dense[(2, 2)] = 3.0;
        dense[(6, 6)] = 2.5;
        dense[(2, 6)] = -1.0;
        dense[(6, 2)] = 0.75;
        dense[(1, 1)] = 2.0;
        dense[(4, 4)] = 5.0;
        let mut tri = sprs::TriMat::new((n, n));
        for j in 0..n {
            for i in 0..n {
                if dense[(i, j)] != 0.0 {
                    tri.add_triplet(i, j, dense[(i, j)]);
                }
            }
        }
        // stored zeros between the blocks (as M's bond entries)
        for (i, j) in [(0, 1), (1, 0), (3, 6), (6, 3), (4, 2)] {
            tri.add_triplet(i, j, 0.0);
        }
        let a: CsMat<f64> = tri.to_csc();
        assert_eq!(components(&a), vec![vec![0, 3, 5], vec![2, 6]]);
        assert!(BlockDiagonal::fits(&a));
        let mut s = BlockDiagonal::default();
        s.factorize(&a).unwrap();
        let x0: Vec<f64> = (0..n).map(|i| 1.0 + 0.7 * i as f64 - 0.1 * (i * i) as f64).collect();
        let b = &dense * nalgebra::DVector::from_vec(x0.clone());
        let mut x = b.as_slice().to_vec();
        s.solve_in_place(&mut x).unwrap();
        let scale = x0.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        for (got, want) in x.iter().zip(&x0) {
            assert!((got - want).abs() <= 1e-14 * scale, "{got} against {want}");
        }
        assert_eq!(s.stats().factorizations, 1);
    }

    /// A zero on a single DOF's diagonal and a singular block are errors.
    #[test]
    fn a_zero_pivot_is_an_error() {
        let mut tri = sprs::TriMat::new((3, 3));
        tri.add_triplet(0, 0, 1.0);
        tri.add_triplet(1, 1, 0.0);
        tri.add_triplet(2, 2, 1.0);
        assert!(BlockDiagonal::default().factorize(&tri.to_csc()).is_err());
        let mut tri = sprs::TriMat::new((2, 2));
        for (i, j) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
            tri.add_triplet(i, j, 1.0);
        }
        assert!(BlockDiagonal::default().factorize(&tri.to_csc()).is_err());
    }
}
