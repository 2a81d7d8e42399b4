//! faer backend: supernodal/simplicial sparse Cholesky (LLᵀ, AMD ordering)
//! for SPD matrices and sparse LU (COLAMD, partial pivoting) otherwise.
//! The symbolic factorization is computed once per pattern; numeric
//! factorizations write into buffers that are reused; solves use a
//! preallocated workspace and do not allocate.
//!
//! The LU reports no factor size (`SolverStats::factor_nnz` is None): faer
//! 0.24's `NumericLu` keeps its supernodal or simplicial factors in private
//! fields, and `SupernodalLu` has no accessor for their entries
//! (`SimplicialLu::l_factor_unsorted` exists but is unreachable through
//! `NumericLu`, and the supernodal path is the one large matrices take).

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering};
use faer::sparse::linalg::lu::{factorize_symbolic_lu, LuRef, NumericLu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use sprs::CsMat;

use super::{timed, LinearSolver, SolverStats};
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
    stats: SolverStats,
}

impl LinearSolver for FaerCholesky {
    fn name(&self) -> &'static str {
        "faer-llt"
    }

    fn analyze(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        let sym = timed(&mut self.stats.analyze_s, || {
            factorize_symbolic_cholesky(symbolic_ref(a), Side::Lower, SymmetricOrdering::Amd, Default::default())
        })
        .map_err(|e| solver_err("symbolic Cholesky", e))?;
        self.l_values = vec![0.0; sym.len_val()];
        self.stats.factor_nnz = Some(sym.len_val());
        self.factor_mem = Some(MemBuffer::new(
            sym.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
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
/// probe solve above which every solve is refined. Partial pivoting leaves
/// ~1e-16 on well-scaled matrices and the coupled cantilevers (measured
/// 2e-13); the BEM-PD glass plate, whose rows span 1e0 (internal BEM rows)
/// to 1e14 (traction rows times 1/(βΔt²)), leaves 1e-5, enough to make its
/// response drift unsymmetric and grow.
const REFINE_ABOVE: f64 = 1e-11;
/// Refinement steps when refining (two take the glass plate's probe from
/// 1e-5 to round-off; each costs one product with A and one solve).
const REFINE_STEPS: usize = 2;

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
        let result = timed(&mut self.stats.factor_s, || {
            sym.factorize_numeric_lu::<f64>(numeric, matrix_ref(a), Par::Seq, MemStack::new(mem), Default::default())
                .map(|_| ())
        });
        self.factored = result.is_ok();
        result.map_err(|e| solver_err("LU (matrix singular?)", e))?;
        self.stats.factorizations += 1;
        // A probe solve decides whether this factorization needs refining;
        // the matrix is kept (for the residuals) only when it does.
        let n = a.rows();
        let b: Vec<f64> = (0..n).map(|i| (0.37 * i as f64 + 0.1).sin()).collect();
        let mut x = b.clone();
        self.solve_factors(&mut x, 1)?;
        self.stats.solves -= 1;
        let omega = super::backward_error(a, &x, &b);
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
        timed(&mut self.stats.solve_s, || {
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
