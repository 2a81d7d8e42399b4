//! faer backend: supernodal/simplicial sparse Cholesky (LLᵀ, AMD ordering)
//! for SPD matrices and sparse LU (COLAMD, partial pivoting) otherwise.
//! The symbolic factorization is computed once per pattern; numeric
//! factorizations write into buffers that are reused; solves use a
//! preallocated workspace and do not allocate. A single right-hand side
//! through a supernodal Cholesky factor (the time loop's solves, their
//! split halves, the sparse forward solves of correction columns) takes
//! our own sweeps over faer's factor storage (`linsolve::sweep`), the rest
//! faer's own solves.
//!
//! The LU reports no factor size (`SolverStats::factor_nnz` is None): faer
//! 0.24's `NumericLu` keeps its supernodal or simplicial factors in private
//! fields, and `SupernodalLu` has no accessor for their entries
//! (`SimplicialLu::l_factor_unsorted` exists but is unreachable through
//! `NumericLu`, and the supernodal path is the one large matrices take).

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::supernodal::SupernodalLltRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky, SymbolicCholeskyRaw,
    SymmetricOrdering,
};
use faer::sparse::linalg::lu::{factorize_symbolic_lu, LuRef, NumericLu, SymbolicLu};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use sprs::CsMat;

use super::panels::RowPanels;
use super::sweep::Sweep;
use super::{timed, LinearSolver, SolverStats, SparseColumns};
use crate::error::Error;

fn symbolic_ref(a: &CsMat<f64>) -> SymbolicSparseColMatRef<'_, usize> {
    assert!(a.is_csc(), "faer backend expects CSC storage");
    SymbolicSparseColMatRef::new_checked(a.rows(), a.cols(), a.indptr().into_raw_storage(), None, a.indices())
}

fn matrix_ref(a: &CsMat<f64>) -> SparseColMatRef<'_, usize, f64> {
    SparseColMatRef::new(symbolic_ref(a), a.data())
}

/// The solve scratch, grown (never shrunk) to room for `ncols` right-hand
/// sides: one-column solves in the time loop never allocate, and a block of
/// correction columns allocates only when it is the widest so far.
fn grow_scratch<'a>(
    mem: &'a mut Option<MemBuffer>,
    cols: &mut usize,
    ncols: usize,
    req: impl Fn(usize) -> StackReq,
) -> &'a mut MemBuffer {
    if ncols > *cols || mem.is_none() {
        *mem = Some(MemBuffer::new(req(ncols)));
        *cols = ncols;
    }
    mem.as_mut().expect("allocated above")
}

fn solver_err(what: &str, e: impl std::fmt::Debug) -> Error {
    Error::Solver(format!("faer {what}: {e:?}"))
}

/// Sparse Cholesky `A = L Lᵀ` (reads the lower triangle of A).
#[derive(Default)]
pub struct FaerCholesky {
    symbolic: Option<SymbolicCholesky<usize>>,
    l_values: Vec<f64>,
    factor_mem: Option<MemBuffer>,
    solve_mem: Option<MemBuffer>,
    /// Right-hand sides `solve_mem` has room for.
    solve_cols: usize,
    factored: bool,
    /// For the split solves (supernodal factors only): the supernode of
    /// each row of L, a scratch vector of length n, a zeroed one for the
    /// sparse forward solves, and their visited marks and reach.
    super_of: Vec<usize>,
    tmp: Vec<f64>,
    work: Vec<f64>,
    mark: Vec<bool>,
    reach: Vec<usize>,
    /// Scratch of the one-column sweeps over L ([`Sweep`]).
    sweep: Sweep,
    /// Always a supernodal factor, however small the matrix (the block
    /// elimination needs its split solves: `schur`).
    force_supernodal: bool,
    stats: SolverStats,
}

impl LinearSolver for FaerCholesky {
    fn name(&self) -> &'static str {
        "faer-llt"
    }

    fn analyze(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        let mut params = CholeskySymbolicParams::default();
        if self.force_supernodal {
            params.supernodal_flop_ratio_threshold = SupernodalThreshold::FORCE_SUPERNODAL;
        }
        let sym = timed(&mut self.stats.analyze_s, || {
            factorize_symbolic_cholesky(symbolic_ref(a), Side::Lower, SymmetricOrdering::Amd, params)
        })
        .map_err(|e| solver_err("symbolic Cholesky", e))?;
        self.l_values = vec![0.0; sym.len_val()];
        self.stats.factor_nnz = Some(sym.len_val());
        self.factor_mem = Some(MemBuffer::new(
            sym.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        ));
        self.solve_mem = Some(MemBuffer::new(sym.solve_in_place_scratch::<f64>(1, Par::Seq)));
        self.solve_cols = 1;
        let n = a.rows();
        self.super_of.clear();
        if let SymbolicCholeskyRaw::Supernodal(sn) = sym.raw() {
            let (begin, end) = (sn.supernode_begin(), sn.supernode_end());
            self.super_of.resize(n, 0);
            for s in 0..sn.n_supernodes() {
                self.super_of[begin[s]..end[s]].fill(s);
            }
            self.mark = vec![false; sn.n_supernodes()];
        }
        self.tmp = vec![0.0; n];
        self.work = vec![0.0; n];
        self.symbolic = Some(sym);
        self.factored = false;
        self.stats.symbolic_analyses += 1;
        Ok(())
    }

    fn factorize(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        if self.symbolic.is_none() {
            self.analyze(a)?;
        }
        let (sym, mem) = (self.symbolic.as_ref().unwrap(), self.factor_mem.as_mut().unwrap());
        let l_values = &mut self.l_values;
        let result = timed(&mut self.stats.factor_s, || {
            sym.factorize_numeric_llt::<f64>(
                l_values,
                matrix_ref(a),
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(mem),
                Default::default(),
            )
            .map(|_| ())
        });
        self.factored = result.is_ok();
        result.map_err(|e| solver_err("Cholesky (matrix not positive definite?)", e))?;
        self.stats.factorizations += 1;
        Ok(())
    }

    fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        self.solve_many_in_place(rhs, 1)
    }

    fn solve_many_in_place(&mut self, rhs: &mut [f64], ncols: usize) -> Result<(), Error> {
        if !super::solve_needed(self.factored, ncols)? {
            return Ok(());
        }
        if ncols == 1 && split_parts(&self.symbolic, self.factored).is_some() {
            // one column of a supernodal factor: our own sweeps
            self.half_solve(rhs, false)?;
            return self.backward_in_place(rhs);
        }
        let sym = self.symbolic.as_ref().unwrap();
        let mem = grow_scratch(&mut self.solve_mem, &mut self.solve_cols, ncols, |k| {
            sym.solve_in_place_scratch::<f64>(k, Par::Seq)
        });
        let llt = LltRef::new(sym, &self.l_values);
        let n = rhs.len() / ncols;
        timed(&mut self.stats.solve_s, || {
            llt.solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(rhs, n, ncols),
                Par::Seq,
                MemStack::new(mem),
            )
        });
        self.stats.solves += ncols;
        Ok(())
    }

    fn stats(&self) -> &SolverStats {
        &self.stats
    }

    fn supports_split(&self) -> bool {
        self.factored && !self.super_of.is_empty()
    }

    fn forward_in_place(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        self.half_solve(rhs, false)
    }

    fn backward_in_place(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        self.half_solve(rhs, true)?;
        self.stats.solves += 1;
        Ok(())
    }

    fn split_columns(
        &mut self,
        us: &[&[(usize, f64)]],
        p: &mut SparseColumns,
        _q: &mut SparseColumns,
    ) -> Result<(), Error> {
        let (mut idx, mut val) = (Vec::new(), Vec::new());
        for u in us {
            idx.clear();
            val.clear();
            self.forward_sparse(u, &mut idx, &mut val)?;
            p.extend(&idx, &val);
            p.end_column();
        }
        Ok(())
    }
}

impl FaerCholesky {
    /// A Cholesky solver whose factors are supernodal even where faer
    /// would pick the simplicial ones (small or very sparse matrices), so
    /// that the split solves always apply.
    pub fn supernodal() -> Self {
        Self {
            force_supernodal: true,
            ..Self::default()
        }
    }

    /// Appends the entries of `L⁻¹ P u` (u sparse: (index, value)) on the
    /// block rows of the supernodes it reaches (zeros among them) to `idx`
    /// and `val`, in increasing order. The supernodes u reaches are
    /// those on the paths from the supernodes of its rows (permuted) to the
    /// root of the supernodal elimination tree, whose parent is the
    /// supernode of the first row below the diagonal block; only their
    /// blocks of L are read, in ascending order (a parent comes after its
    /// children).
    pub(super) fn forward_sparse(
        &mut self,
        u: &[(usize, f64)],
        idx: &mut Vec<usize>,
        val: &mut Vec<f64>,
    ) -> Result<(), Error> {
        let (sym, sn) = split_parts(&self.symbolic, self.factored).ok_or_else(|| super::no_split(self.name()))?;
        let llt = SupernodalLltRef::new(sn, &self.l_values);
        let inv = sym.perm().map(|p| p.arrays().1);
        let (w, mark, reach) = (&mut self.work, &mut self.mark, &mut self.reach);
        reach.clear();
        for &(i, v) in u {
            let p = inv.map_or(i, |inv| inv[i]);
            w[p] += v;
            let mut s = self.super_of[p];
            while !mark[s] {
                mark[s] = true;
                reach.push(s);
                match llt.supernode(s).pattern().first() {
                    Some(&r) => s = self.super_of[r],
                    None => break,
                }
            }
        }
        reach.sort_unstable();
        self.sweep.forward_nodes(llt, Some(reach), w);
        for &s in reach.iter() {
            let node = llt.supernode(s);
            let start = node.start();
            // every block row, zeros too: the column then comes in runs of
            // whole supernodes (`SparseColumns`)
            for (r, x) in w.iter_mut().enumerate().skip(start).take(node.val().ncols()) {
                idx.push(r);
                val.push(*x);
                *x = 0.0;
            }
            mark[s] = false;
        }
        Ok(())
    }

    /// `L⁻¹ P U` for sparse columns `U` (entries (row, value)), by
    /// supernodes ([`RowPanels`]): one sparse forward solve per column
    /// ([`LinearSolver::forward_sparse`]).
    pub(super) fn forward_panels(&mut self, columns: &[Vec<(usize, f64)>]) -> Result<RowPanels, Error> {
        let mut solved = Vec::with_capacity(columns.len());
        for u in columns {
            let (mut idx, mut val) = (Vec::new(), Vec::new());
            self.forward_sparse(u, &mut idx, &mut val)?;
            solved.push((idx, val));
        }
        let (_, sn) = split_parts(&self.symbolic, self.factored).ok_or_else(|| super::no_split(self.name()))?;
        Ok(RowPanels::from_columns(
            &self.super_of,
            sn.supernode_begin(),
            sn.supernode_end(),
            &solved,
        ))
    }

    /// The supernodal factor, for tests of the sweeps over it.
    #[cfg(test)]
    pub(super) fn supernodal_factor(&self) -> Option<SupernodalLltRef<'_, usize, f64>> {
        let (_, sn) = split_parts(&self.symbolic, self.factored)?;
        Some(SupernodalLltRef::new(sn, &self.l_values))
    }

    /// `rhs ← L⁻¹ P rhs`, or with `backward` `rhs ← Pᵀ L⁻ᵀ rhs`.
    fn half_solve(&mut self, rhs: &mut [f64], backward: bool) -> Result<(), Error> {
        let (sym, sn) = split_parts(&self.symbolic, self.factored).ok_or_else(|| super::no_split(self.name()))?;
        let (fwd, inv) = match sym.perm() {
            Some(p) => (Some(p.arrays().0), Some(p.arrays().1)),
            None => (None, None),
        };
        let tmp = &mut self.tmp;
        if backward {
            tmp.copy_from_slice(rhs);
        } else {
            gather(tmp, rhs, fwd);
        }
        let llt = SupernodalLltRef::new(sn, &self.l_values);
        let sweep = &mut self.sweep;
        timed(&mut self.stats.solve_s, || {
            if backward {
                sweep.backward(llt, tmp)
            } else {
                sweep.forward(llt, tmp)
            }
        });
        if backward {
            gather(rhs, tmp, inv);
        } else {
            rhs.copy_from_slice(tmp);
        }
        Ok(())
    }
}

/// `dst[i] = src[idx[i]]` (a copy without `idx`): the rows of a vector
/// permuted into or out of the factor's order.
fn gather(dst: &mut [f64], src: &[f64], idx: Option<&[usize]>) {
    match idx {
        Some(idx) => {
            for (d, &i) in dst.iter_mut().zip(idx) {
                *d = src[i];
            }
        }
        None => dst.copy_from_slice(src),
    }
}

/// The symbolic factorization and its supernodal part, for the split
/// solves (None before a factorization or for simplicial factors).
type Supernodal = faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky<usize>;
fn split_parts(
    sym: &Option<SymbolicCholesky<usize>>,
    factored: bool,
) -> Option<(&SymbolicCholesky<usize>, &Supernodal)> {
    let sym = sym.as_ref().filter(|_| factored)?;
    match sym.raw() {
        SymbolicCholeskyRaw::Supernodal(sn) => Some((sym, sn)),
        SymbolicCholeskyRaw::Simplicial(_) => None,
    }
}

/// Sparse LU with partial pivoting `P A Q = L U`.
#[derive(Default)]
pub struct FaerLu {
    symbolic: Option<SymbolicLu<usize>>,
    numeric: NumericLu<usize, f64>,
    factor_mem: Option<MemBuffer>,
    solve_mem: Option<MemBuffer>,
    /// Right-hand sides `solve_mem` has room for.
    solve_cols: usize,
    factored: bool,
    /// Row scales `R` (powers of two): faer factors `R A`, whose rows all
    /// have their largest entry in [1/√2, √2) (empty: unscaled).
    row_scale: Vec<f64>,
    /// `R A`, the matrix handed to faer.
    scaled: Option<CsMat<f64>>,
    /// False to factor A itself ([`FaerLu::without_row_scaling`]).
    unscaled: bool,
    /// The factored matrix, kept when its solves are refined: after each
    /// factorization, when a probe solve's backward error exceeds
    /// [`REFINE_ABOVE`].
    a: Option<CsMat<f64>>,
    /// Scratch for refinement: the right-hand sides and the residuals.
    rhs0: Vec<f64>,
    res: Vec<f64>,
    stats: SolverStats,
}

/// Componentwise backward error `max_i |b − A x|_i / (|A||x| + |b|)_i` of a
/// probe solve above which every solve is refined. Without the row
/// scaling, partial pivoting left ~1e-16 on well-scaled matrices, 2e-13 to
/// 1.1e-11 on the coupled cantilevers and 1e-5 on the BEM-PD glass plate,
/// whose rows span 1e0 (internal BEM rows) to 1e14 (traction rows times
/// 1/(βΔt²)): enough to make its response drift unsymmetric and grow. With
/// it, every shipped case's probe is 4e-16 to 1.3e-14 and nothing is
/// refined; the refinement stays for matrices the scaling does not cure.
const REFINE_ABOVE: f64 = 1e-11;
/// Refinement steps when refining (two take the glass plate's probe from
/// 1e-5 to round-off; each costs one product with A and one solve).
const REFINE_STEPS: usize = 2;

/// Scales every row of `a` by a power of two that brings its largest entry
/// into [1/√2, √2) (exact: only exponents change), into `scaled` (allocated
/// on the first call, its values overwritten after), and the scales into
/// `scale`. Partial pivoting compares the entries of a column: without the
/// scaling, the BEM-PD K*'s traction rows (entries ~1e14, times 1/(βΔt²))
/// win every pivot against its internal BEM rows (~1e0), and the probe's
/// backward error is 6e-6 (Kalthoff–Winkler at 2 mm); UMFPACK scales its
/// rows by default for the same reason.
/// The power of two that brings `largest` (a row's largest magnitude)
/// into [1/√2, √2); 1 for a zero or non-finite row.
pub(crate) fn power_of_two_scale(largest: f64) -> f64 {
    if largest > 0.0 && largest.is_finite() {
        (-largest.log2().round()).exp2()
    } else {
        1.0
    }
}

fn equilibrate_rows<'a>(a: &CsMat<f64>, scale: &mut Vec<f64>, scaled: &'a mut Option<CsMat<f64>>) -> &'a CsMat<f64> {
    scale.clear();
    scale.resize(a.rows(), 0.0);
    for (&i, &v) in a.indices().iter().zip(a.data()) {
        scale[i] = scale[i].max(v.abs());
    }
    for s in scale.iter_mut() {
        *s = power_of_two_scale(*s);
    }
    let same = scaled
        .as_ref()
        .is_some_and(|m| m.indptr() == a.indptr() && m.indices() == a.indices());
    if !same {
        *scaled = Some(a.clone());
    }
    let m = scaled.as_mut().expect("set above");
    for ((d, &v), &i) in m.data_mut().iter_mut().zip(a.data()).zip(a.indices()) {
        *d = v * scale[i];
    }
    m
}

impl LinearSolver for FaerLu {
    fn name(&self) -> &'static str {
        "faer-lu"
    }

    fn analyze(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        let sym = timed(&mut self.stats.analyze_s, || {
            factorize_symbolic_lu(symbolic_ref(a), Default::default())
        })
        .map_err(|e| solver_err("symbolic LU", e))?;
        self.factor_mem = Some(MemBuffer::new(
            sym.factorize_numeric_lu_scratch::<f64>(Par::Seq, Default::default()),
        ));
        self.solve_mem = Some(MemBuffer::new(sym.solve_in_place_scratch::<f64>(1, Par::Seq)));
        self.solve_cols = 1;
        self.symbolic = Some(sym);
        self.factored = false;
        self.stats.symbolic_analyses += 1;
        Ok(())
    }

    fn factorize(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        if self.symbolic.is_none() {
            self.analyze(a)?;
        }
        let (sym, mem) = (self.symbolic.as_ref().unwrap(), self.factor_mem.as_mut().unwrap());
        let numeric = &mut self.numeric;
        let (row_scale, scaled) = (&mut self.row_scale, &mut self.scaled);
        let unscaled = self.unscaled;
        let result = timed(&mut self.stats.factor_s, || {
            // no scales: the solves multiply by none
            let scaled = if unscaled {
                row_scale.clear();
                a
            } else {
                equilibrate_rows(a, row_scale, scaled)
            };
            sym.factorize_numeric_lu::<f64>(
                numeric,
                matrix_ref(scaled),
                Par::Seq,
                MemStack::new(mem),
                Default::default(),
            )
            .map(|_| ())
        });
        self.factored = result.is_ok();
        result.map_err(|e| solver_err("LU (matrix singular?)", e))?;
        self.stats.factorizations += 1;
        // A probe solve decides whether this factorization needs refining;
        // the matrix is kept (for the residuals) only when it does.
        let omega = super::probe_backward_error(a, |x| self.solve_factors(x, 1))?;
        self.stats.solves -= 1;
        if omega > REFINE_ABOVE {
            match &mut self.a {
                Some(kept) => kept.data_mut().copy_from_slice(a.data()),
                None => self.a = Some(a.clone()),
            }
        } else {
            self.a = None;
        }
        self.stats.refinement_steps = self.refine_steps();
        self.stats.probe_backward_error = self.stats.probe_backward_error.max(omega);
        Ok(())
    }

    fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        self.solve_many_in_place(rhs, 1)
    }

    fn solve_many_in_place(&mut self, rhs: &mut [f64], ncols: usize) -> Result<(), Error> {
        let steps = self.refine_steps();
        if steps == 0 || ncols == 0 {
            return self.solve_factors(rhs, ncols);
        }
        // x = (LU)⁻¹ b, then `refine` times x += (LU)⁻¹ (b − A x)
        self.rhs0.clear();
        self.rhs0.extend_from_slice(rhs);
        self.solve_factors(rhs, ncols)?;
        let n = rhs.len() / ncols;
        for _ in 0..steps {
            self.res.clear();
            self.res.extend_from_slice(&self.rhs0);
            let a = self.a.as_ref().expect("kept at factorization");
            for c in 0..ncols {
                super::csc_mul_acc(a, -1.0, &rhs[c * n..(c + 1) * n], &mut self.res[c * n..(c + 1) * n]);
            }
            let mut res = std::mem::take(&mut self.res);
            let r = self.solve_factors(&mut res, ncols);
            for (x, d) in rhs.iter_mut().zip(&res) {
                *x += d;
            }
            self.res = res;
            r?;
        }
        self.stats.solves -= steps * ncols;
        Ok(())
    }

    fn stats(&self) -> &SolverStats {
        &self.stats
    }
}

impl FaerLu {
    /// An LU that factors A as it is, without the row scaling (to measure
    /// what the scaling does; the refinement then has to make up for it).
    pub fn without_row_scaling() -> Self {
        Self {
            unscaled: true,
            ..Self::default()
        }
    }

    /// Refinement steps per solve: [`REFINE_STEPS`] while the matrix is
    /// kept for refining, else 0.
    fn refine_steps(&self) -> usize {
        if self.a.is_some() {
            REFINE_STEPS
        } else {
            0
        }
    }

    /// Solves with the factors only.
    fn solve_factors(&mut self, rhs: &mut [f64], ncols: usize) -> Result<(), Error> {
        if !super::solve_needed(self.factored, ncols)? {
            return Ok(());
        }
        let sym = self.symbolic.as_ref().unwrap();
        let mem = grow_scratch(&mut self.solve_mem, &mut self.solve_cols, ncols, |k| {
            sym.solve_in_place_scratch::<f64>(k, Par::Seq)
        });
        let lu = LuRef::new_unchecked(sym, &self.numeric);
        let n = rhs.len() / ncols;
        let row_scale = &self.row_scale;
        timed(&mut self.stats.solve_s, || {
            for col in rhs.chunks_exact_mut(n) {
                for (b, r) in col.iter_mut().zip(row_scale) {
                    *b *= r;
                }
            }
            lu.solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(rhs, n, ncols),
                Par::Seq,
                MemStack::new(mem),
            )
        });
        self.stats.solves += ncols;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sprs::TriMat;

    #[test]
    fn row_scaling_is_exact_and_leaves_the_solution_alone() {
        // rows scaled by 1e14, 1 and 3e-5: the scales are powers of two,
        // so R A holds A's mantissas, and solves return A⁻¹ b
        let mut t = TriMat::new((3, 3));
        for (i, j, v) in [
            (0, 0, 4.0e14),
            (0, 1, 1.0e14),
            (1, 0, 1.0),
            (1, 1, 3.0),
            (1, 2, 1.0),
            (2, 1, 3.0e-5),
            (2, 2, 6.0e-5),
        ] {
            t.add_triplet(i, j, v);
        }
        let a: CsMat<f64> = t.to_csc();
        let (mut scale, mut scaled) = (Vec::new(), None);
        let m = equilibrate_rows(&a, &mut scale, &mut scaled).clone();
        for (&i, (&s, &v)) in a.indices().iter().zip(m.data().iter().zip(a.data())) {
            assert_eq!(s / scale[i], v, "exact");
        }
        for i in 0..3 {
            let big = m
                .outer_iterator()
                .flat_map(|c| c.iter().filter(|e| e.0 == i).map(|e| e.1.abs()).collect::<Vec<_>>())
                .fold(0.0, f64::max);
            assert!((0.5f64.sqrt()..2f64.sqrt()).contains(&big), "row {i}: {big}");
        }
        let mut lu = FaerLu::default();
        lu.factorize(&a).unwrap();
        let x_true = [1.0, -2.0, 0.5];
        let mut b = vec![0.0; 3];
        super::super::csc_mul_acc(&a, 1.0, &x_true, &mut b);
        lu.solve_in_place(&mut b).unwrap();
        for (x, e) in b.iter().zip(x_true) {
            assert!((x - e).abs() < 1e-14, "{x} against {e}");
        }
    }
}
