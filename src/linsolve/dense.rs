//! A dense LU of the whole K*, for the small coupled systems of the
//! cantilever benchmarks (at most [`MAX_N`] DOFs), where a sparse LU's
//! fill is already that of a dense matrix and its bookkeeping costs more
//! than the flops: on the 152-DOF `collocation_dx3` K* faer's sparse LU
//! holds ~42 700 factor entries against the dense 23 104, and analyses and
//! factors in 0.8 ms against 0.3 ms here (PERFORMANCE.md §2).
//!
//! Rows scaled by powers of two and partial pivoting (`linsolve::regions`'s
//! LU); [`super::schur::FaerSchur`] takes it where it applies and its
//! probe solve is accurate.
//!
//! The matrix is factored in the reverse Cuthill–McKee order of its
//! pattern (sprs) when that order's profile is the smaller: a coupled
//! cantilever's PD block is banded, its BEM block dense, and the LU of the
//! reordered matrix keeps most of its zeros at the ends of its columns,
//! which the substitution skips (`DenseLu`): on the two-subdomain
//! cantilever's 152-DOF K* it reads 9 017 entries instead of 23 104
//! (scipy's LU of the same orderings agrees).

use faer::{Mat, MatMut};
use sprs::CsMat;

use super::regions::{DenseLu, Scratch};
use super::{LinearSolver, SolverStats};
use crate::error::Error;

/// Largest matrix factored dense: its LU takes `(2/3) n³` flops (0.3 ms
/// at 152, 0.5 ms at 232 measured here) and its solve reads `n²` entries
/// (8.5 and 15 µs; faer's sparse LU solves these two in 9 and 15 µs, and
/// the 368-DOF `collocation_dx1.5` faster than a dense solve, 27 against
/// 39 µs).
pub const MAX_N: usize = 300;

/// faer's dense LU of a sparse matrix (module doc).
#[derive(Default)]
pub struct FaerDense {
    lu: Option<DenseLu>,
    /// The order analysed (None: not yet).
    analysed: Option<usize>,
    /// The DOF factored in each position (None: the matrix's own order).
    order: Option<Vec<usize>>,
    mem: Scratch,
    stats: SolverStats,
    /// The solves are not timed ([`LinearSolver::time_solves`]).
    untimed_solves: bool,
}

/// The profile of the symmetric pattern `s` (rows' sorted columns, CSR
/// arrays) in the order `q` (the vertex in each position): for each row,
/// the distance from the diagonal to its first entry.
fn profile(ptr: &[usize], idx: &[usize], q: &[usize]) -> usize {
    let mut pos = vec![0; q.len()];
    for (k, &v) in q.iter().enumerate() {
        pos[v] = k;
    }
    (0..q.len())
        .map(|i| {
            let first = idx[ptr[q[i]]..ptr[q[i] + 1]].iter().map(|&j| pos[j]).min().unwrap_or(i);
            i - first.min(i)
        })
        .sum()
}

/// The reverse Cuthill–McKee order of `a`'s symmetrized pattern, if its
/// profile is below that of `a`'s own order. None for a pattern of more
/// than half the n² entries without looking (the BEM-only cantilever's
/// dense one: no order leaves much outside a dense matrix's profile, and
/// sorting its pattern took 6 % of the run).
fn banded_order(a: &CsMat<f64>) -> Option<Vec<usize>> {
    let n = a.rows();
    if 2 * a.nnz() > n * n {
        return None;
    }
    // the pattern of A + Aᵀ with the diagonal, by rows: marked in an n × n
    // table (n is at most `MAX_N`), read back in order
    let (cptr, cidx) = (a.indptr().into_raw_storage(), a.indices());
    let mut mark = vec![false; n * n];
    for j in 0..n {
        mark[j * n + j] = true;
        for &i in &cidx[cptr[j]..cptr[j + 1]] {
            mark[i * n + j] = true;
            mark[j * n + i] = true;
        }
    }
    let mut ptr = Vec::with_capacity(n + 1);
    let mut idx = Vec::new();
    ptr.push(0);
    for row in mark.chunks_exact(n) {
        idx.extend(row.iter().enumerate().filter(|(_, &m)| m).map(|(c, _)| c));
        ptr.push(idx.len());
    }
    let data = vec![1.0; idx.len()];
    let s = CsMat::new((n, n), ptr, idx, data);
    let rcm = sprs::linalg::reverse_cuthill_mckee(s.view()).perm.vec();
    let natural: Vec<usize> = (0..n).collect();
    let (ptr, idx) = (s.indptr().into_raw_storage(), s.indices());
    (profile(ptr, idx, &rcm) < profile(ptr, idx, &natural)).then_some(rcm)
}

impl LinearSolver for FaerDense {
    fn name(&self) -> &'static str {
        "faer-dense"
    }

    fn analyze(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        self.order = banded_order(a);
        self.analysed = Some(a.rows());
        self.stats.symbolic_analyses += 1;
        Ok(())
    }

    fn factorize(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        if self.analysed != Some(a.rows()) {
            self.analyze(a)?;
        }
        let t0 = std::time::Instant::now();
        let n = a.rows();
        let mut m = Mat::zeros(n, n);
        let mut pos: Vec<usize> = (0..n).collect();
        if let Some(q) = &self.order {
            for (k, &v) in q.iter().enumerate() {
                pos[v] = k;
            }
        }
        for (j, col) in a.outer_iterator().enumerate() {
            for (i, &v) in col.iter() {
                m[(pos[i], pos[j])] = v;
            }
        }
        let mut lu = DenseLu::with_order(self.order.clone().unwrap_or_default());
        let ok = lu.factor(m, &mut self.mem);
        self.stats.factor_s += t0.elapsed().as_secs_f64();
        if !ok {
            self.lu = None;
            return Err(Error::Solver(
                "faer dense LU: zero or non-finite pivot (matrix singular?)".into(),
            ));
        }
        self.lu = Some(lu);
        self.stats.factorizations += 1;
        self.stats.factor_nnz = Some(n * n);
        self.stats.solve_bytes = Some(8 * self.lu.as_ref().expect("set above").packed_len());
        let omega = super::probe_backward_error(a, |x| self.solve_in_place(x))?;
        self.stats.solves -= 1;
        self.stats.probe_backward_error = self.stats.probe_backward_error.max(omega);
        Ok(())
    }

    fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        self.solve_many_in_place(rhs, 1)
    }

    fn solve_many_in_place(&mut self, rhs: &mut [f64], ncols: usize) -> Result<(), Error> {
        if !super::solve_needed(self.lu.is_some(), ncols)? {
            return Ok(());
        }
        let t0 = (!self.untimed_solves).then(std::time::Instant::now);
        let n = rhs.len() / ncols;
        let lu = self.lu.as_ref().expect("factored");
        lu.solve(MatMut::from_column_major_slice_mut(rhs, n, ncols), &mut self.mem);
        self.stats.solves += ncols;
        if let Some(t0) = t0 {
            self.stats.solve_s += t0.elapsed().as_secs_f64();
        }
        Ok(())
    }

    fn time_solves(&mut self, on: bool) {
        self.untimed_solves = !on;
    }

    fn stats(&self) -> &SolverStats {
        &self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linsolve::faer::FaerLu;
    use crate::linsolve::lowrank::tests::{broken, grid_system, rel_diff, rhs};
    use crate::linsolve::lowrank::LowRankSolver;

    /// `d` (factored from `a`) solves as faer's sparse LU of `a`, one and
    /// two right-hand sides: both backward stable on these well-conditioned
    /// matrices, so they agree to ~1e-15 (1e-13 allowed). Three solves.
    fn solves_as_the_sparse_lu(d: &mut FaerDense, a: &CsMat<f64>) {
        let n = a.rows();
        let mut lu = FaerLu::default();
        lu.factorize(a).unwrap();
        let b = rhs(n);
        let (mut x, mut y) = (b.clone(), b.clone());
        d.solve_in_place(&mut x).unwrap();
        lu.solve_in_place(&mut y).unwrap();
        assert!(rel_diff(&x, &y) < 1e-13, "{:e}", rel_diff(&x, &y));
        let mut two: Vec<f64> = b.iter().chain(&b).copied().collect();
        d.solve_many_in_place(&mut two, 2).unwrap();
        assert!(rel_diff(&two[..n], &y) < 1e-13);
        assert!(rel_diff(&two[n..], &y) < 1e-13);
    }

    /// On a small unsymmetric grid system the dense LU solves as faer's
    /// sparse LU: both backward stable on this well-conditioned matrix, so
    /// they agree to ~1e-15 (1e-13 allowed), with one and two right-hand
    /// sides; its probe's backward error is round-off.
    #[test]
    fn the_dense_lu_solves_as_the_sparse_lu() {
        let (n, bonds, a) = grid_system(6, 5, 0.1);
        let a = a(&vec![true; bonds.len()]);
        let mut d = FaerDense::default();
        d.factorize(&a).unwrap();
        solves_as_the_sparse_lu(&mut d, &a);
        assert_eq!(d.stats().solves, 3);
        assert_eq!(d.stats().factor_nnz, Some(n * n));
        assert!(d.stats().probe_backward_error < 1e-14);
    }

    /// With its solves untimed (through the low-rank layer and the block
    /// solver that hand the setting down) the dense LU solves the same and
    /// counts its solves, with no time booked; timed again, it books some.
    #[test]
    fn untimed_solves_solve_the_same_and_book_no_time() {
        let (n, bonds, a) = grid_system(6, 5, 0.1);
        let a = a(&vec![true; bonds.len()]);
        let mut timed = FaerDense::default();
        timed.factorize(&a).unwrap();
        let mut s = LowRankSolver::new(Box::new(super::super::schur::FaerSchur::default()), n, 1000);
        s.time_solves(false);
        s.factorize(&a).unwrap();
        assert_eq!(s.name(), "faer-dense");
        let b = rhs(n);
        let (mut x, mut y) = (b.clone(), b.clone());
        for _ in 0..3 {
            x.copy_from_slice(&b);
            y.copy_from_slice(&b);
            s.solve_in_place(&mut x).unwrap();
            timed.solve_in_place(&mut y).unwrap();
            assert_eq!(x, y, "the same operations: the same bits");
        }
        assert_eq!((s.stats().solves, s.stats().solve_s), (3, 0.0));
        s.time_solves(true);
        for _ in 0..100 {
            s.solve_in_place(&mut x).unwrap();
        }
        assert!(s.stats().solve_s > 0.0, "100 timed solves of 60 DOFs take some time");
    }

    /// Woodbury corrections on top of the dense LU (k = 1, 10 and 100
    /// broken bonds of the 300-DOF grid system) equal a fresh
    /// factorization of the changed matrix to 1e-10, the bound of the
    /// low-rank tests (both backward stable; the capacitance system of k
    /// columns adds its own round-off).
    #[test]
    fn corrections_of_the_dense_lu_equal_a_fresh_factorization() {
        let (n, bonds, a) = grid_system(15, 10, 0.2);
        assert!(n <= MAX_N);
        let b = rhs(n);
        for k in [1, 10, 100] {
            let mut intact = vec![true; bonds.len()];
            let mut s = LowRankSolver::new(Box::new(FaerDense::default()), n, 1000);
            s.factorize(&a(&intact)).unwrap();
            for &i in &broken(bonds.len(), k) {
                s.add_rank_one(&bonds[i].0, bonds[i].1).unwrap();
                intact[i] = false;
            }
            let mut x = b.clone();
            s.solve_in_place(&mut x).unwrap();
            let mut fresh = FaerLu::default();
            fresh.factorize(&a(&intact)).unwrap();
            let mut want = b.clone();
            fresh.solve_in_place(&mut want).unwrap();
            assert!(rel_diff(&x, &want) <= 1e-10, "k = {k}: {:e}", rel_diff(&x, &want));
        }
    }

    /// A banded matrix given in a scrambled order is factored in its reverse
    /// Cuthill–McKee order: the solve reads a small part of the n² entries
    /// and equals faer's sparse LU's (both backward stable on this
    /// well-conditioned matrix: ~1e-15, 1e-13 allowed), for one and two
    /// right-hand sides. A dense matrix keeps its own order.
    #[test]
    fn a_banded_matrix_is_factored_in_its_banded_order() {
        let n = 200;
        // a band of half-width 4 under the permutation k -> 37 k mod 200
        let scramble = |k: usize| (37 * k) % n;
        let mut tri = sprs::TriMat::new((n, n));
        for i in 0..n {
            for j in i.saturating_sub(4)..(i + 5).min(n) {
                let v = if i == j {
                    6.0
                } else {
                    0.5 * ((i * 7 + j * 3) as f64).sin()
                };
                tri.add_triplet(scramble(i), scramble(j), v);
            }
        }
        let a: CsMat<f64> = tri.to_csc();
        let mut d = FaerDense::default();
        d.factorize(&a).unwrap();
        assert!(d.order.is_some());
        // an LU of bandwidth 4 (with row exchanges at most 8 above) in a
        // band a little wider than RCM's (which need not find the best)
        let read = d.stats().solve_bytes.unwrap() / 8;
        assert!(read < n * n / 8, "{read} of {}", n * n);
        solves_as_the_sparse_lu(&mut d, &a);

        let mut full = sprs::TriMat::new((20, 20));
        for i in 0..20 {
            for j in 0..20 {
                full.add_triplet(i, j, if i == j { 30.0 } else { ((i + 2 * j) as f64).cos() });
            }
        }
        let mut d = FaerDense::default();
        d.factorize(&full.to_csc()).unwrap();
        assert!(d.order.is_none());
    }

    /// A singular matrix is a solver error, not a panic.
    #[test]
    fn a_singular_matrix_is_an_error() {
        let mut tri = sprs::TriMat::new((3, 3));
        for (i, j, v) in [(0, 0, 1.0), (0, 1, 2.0), (1, 0, 2.0), (1, 1, 4.0), (2, 2, 1.0)] {
            tri.add_triplet(i, j, v);
        }
        let mut d = FaerDense::default();
        assert!(matches!(d.factorize(&tri.to_csc()), Err(Error::Solver(_))));
        let mut x = vec![1.0; 3];
        assert!(d.solve_in_place(&mut x).is_err());
    }
}
