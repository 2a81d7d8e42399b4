//! The linear solver layer (SPEC §2): a [`LinearSolver`] trait with separate
//! symbolic analysis (once per pattern), numeric factorization (when the
//! values change) and solves, and one factory, [`new_solver`].
//!
//! | backend | SPD (`MatrixKind::Spd`) | general (`MatrixKind::General`) | rank-one changes |
//! |---|---|---|---|
//! | `faer` (always built) | faer sparse LLᵀ | faer sparse LU, block elimination¹, or dense LU² | Woodbury ([`lowrank`]) |
//! | `umfpack` (feature `suitesparse`) | UMFPACK LU | UMFPACK LU | Woodbury |
//! | `cholmod` (feature `suitesparse`) | CHOLMOD supernodal LLᵀ | refused (input error) | CHOLMOD update/downdate |
//! | `auto` (the default) | faer | faer | as faer |
//!
//! ¹ [`schur::FaerSchur`]: where a BEM region's DOFs sit on a large
//! symmetric PD block, Cholesky of that block and dense LUs of the BEM
//! Schur complement, region by region, as a split `L̂ Û` whose halves the
//! Woodbury corrections sit between; the first factorization of a
//! pattern times it against the sparse LU and keeps the faster.
//! ² [`dense::FaerDense`]: a matrix of at most [`dense::MAX_N`] DOFs (the
//! coupled cantilevers) is factored dense.
//! [`SolverChoice::resolve`] makes the choice after the figures measured
//! here (PERFORMANCE.md §2): faer solves fastest on every shipped K* (SPD
//! or not; UMFPACK 2.9–9.9× slower on the coupled ones; on SPD ones
//! CHOLMOD's solves are at most 1.20× faster than faer's LLᵀ) and analyses
//! and factors fastest on every coupled K* but one (Kalthoff–Winkler
//! BEM-PD at 2 mm, UMFPACK 1.09× faster), and whole runs of the coupled
//! cases are faster with faer than with UMFPACK (notched plate BEM-PD 8.4
//! against 15.5 s, Kalthoff–Winkler BEM-PD at 2 mm 7.6 against 15.2 s, the
//! collocation cantilever 1.2 against 2.3 s, before the split);
//! on SPD matrices faer's LLᵀ factors fastest, and over the breaks of the
//! two full-PD fracture benchmarks its split Woodbury corrections stepped
//! as fast as CHOLMOD's downdates (4.40 against 4.53 s on the notched
//! plate, 30.7 against 32.3 s on Kalthoff–Winkler, one process).
//!
//! faer is always built. UMFPACK and CHOLMOD come from the system's
//! SuiteSparse (Debian's `libsuitesparse-dev`, with OpenBLAS) behind the
//! cargo feature `suitesparse`; asking for a backend that is not built in
//! is an [`Error::Input`] on `solver.backend`, never a panic. A backend
//! that can modify its factors in place ([`LinearSolver::supports_updown`],
//! CHOLMOD) takes the rank-one changes of broken bonds directly
//! ([`LinearSolver::updown`]); the others get Woodbury corrections.

pub mod blocks;
mod bordered;
pub mod dense;
pub mod faer;
pub mod lowrank;
mod panels;
mod regions;
mod rows;
pub use rows::{DenseCopy, Rows};
pub mod schur;
#[cfg(feature = "suitesparse")]
pub mod suitesparse;
mod sweep;

use std::time::Instant;

use sprs::CsMat;

use crate::case::Backend;
use crate::error::{Error, InputError};

/// What the solver may assume about the matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MatrixKind {
    /// Symmetric positive definite (PD-only models): Cholesky.
    Spd,
    /// General square (BEM present): LU with partial pivoting.
    General,
}

/// Work counters and times of one solver.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct SolverStats {
    /// Symbolic analyses (fill-reducing ordering + structure).
    pub symbolic_analyses: usize,
    /// Numeric factorizations.
    pub factorizations: usize,
    /// Low-rank corrections applied to existing factors.
    pub low_rank_updates: usize,
    /// Solves with one right-hand side.
    pub solves: usize,
    /// Time in symbolic analysis, s.
    pub analyze_s: f64,
    /// Time in numeric factorization, s.
    pub factor_s: f64,
    /// Time in solves, s (with low-rank corrections: the solves with the
    /// factors only).
    pub solve_s: f64,
    /// Time in low-rank corrections (new columns, capacitance matrices, the
    /// corrections of each solve), s.
    pub update_s: f64,
    /// Stored entries of the factors; None where the backend does not tell:
    /// faer's LU (faer 0.24 keeps the supernodal LU's factors in private
    /// fields and has no accessor for their size).
    pub factor_nnz: Option<usize>,
    /// Bytes of the factors one solve streams, where that is not
    /// `16 × factor_nnz` (a value and an index per entry, or a Cholesky
    /// factor's values twice): 8 per entry of a dense LU, and the sum over
    /// the parts of the block elimination (`schur`).
    pub solve_bytes: Option<usize>,
    /// Iterative-refinement steps per solve after the last factorization
    /// (faer LU refines when its probe solve's backward error is above
    /// 1e-11).
    pub refinement_steps: usize,
    /// Largest componentwise backward error of the probe solves made
    /// after each factorization (faer LU; 0 where not measured).
    pub probe_backward_error: f64,
}

impl SolverStats {
    /// Adds another solver's counters into this one.
    pub fn accumulate(&mut self, o: &SolverStats) {
        self.symbolic_analyses += o.symbolic_analyses;
        self.factorizations += o.factorizations;
        self.low_rank_updates += o.low_rank_updates;
        self.solves += o.solves;
        self.analyze_s += o.analyze_s;
        self.factor_s += o.factor_s;
        self.solve_s += o.solve_s;
        self.update_s += o.update_s;
        // the larger known size (None orders below any Some)
        self.factor_nnz = self.factor_nnz.max(o.factor_nnz);
        self.solve_bytes = self.solve_bytes.max(o.solve_bytes);
        self.refinement_steps = self.refinement_steps.max(o.refinement_steps);
        self.probe_backward_error = self.probe_backward_error.max(o.probe_backward_error);
    }
}

/// A sparse direct solver for a square matrix with a fixed pattern.
pub trait LinearSolver {
    /// Backend name for reports.
    fn name(&self) -> &'static str;
    /// Symbolic analysis of the pattern of `a` (values ignored). Called once
    /// per pattern; `factorize` calls it itself when it has not been done.
    fn analyze(&mut self, a: &CsMat<f64>) -> Result<(), Error>;
    /// Numeric factorization of `a`, whose pattern must be the analysed one.
    fn factorize(&mut self, a: &CsMat<f64>) -> Result<(), Error>;
    /// Solves `A x = b` in place (`rhs` holds b on entry, x on exit).
    fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), Error>;
    /// Solves for `ncols` right-hand sides stored one after the other
    /// (column-major n × ncols) in place. Backends that read their factors
    /// once for all columns override this loop.
    fn solve_many_in_place(&mut self, rhs: &mut [f64], ncols: usize) -> Result<(), Error> {
        if ncols == 0 {
            return Ok(());
        }
        let n = rhs.len() / ncols;
        for col in rhs.chunks_mut(n) {
            self.solve_in_place(col)?;
        }
        Ok(())
    }
    /// Counters and times.
    fn stats(&self) -> &SolverStats;
    /// Whether the solves are timed into `stats().solve_s` (they are unless
    /// this turns it off): a run that never asks for the time of a solve
    /// (one that breaks no bonds) saves a pair of clock reads a step. A
    /// backend may keep timing regardless.
    fn time_solves(&mut self, _on: bool) {}
    /// True when [`updown`](Self::updown) modifies the factors in place.
    fn supports_updown(&self) -> bool {
        false
    }
    /// Changes the factors of A into those of `A − Σ d_k u_k u_kᵀ` (u_k
    /// sparse: (index, value)), without refactoring. Only backends whose
    /// [`supports_updown`](Self::supports_updown) is true implement it.
    fn updown(&mut self, terms: &[(&[(usize, f64)], f64)]) -> Result<(), Error> {
        let _ = terms;
        Err(Error::Solver(format!(
            "{} cannot update its factors in place",
            self.name()
        )))
    }
    /// True when the factors split as `A = L̂ Û` into halves that the
    /// three methods below solve with separately: faer's supernodal LLᵀ
    /// (`L̂ = Pᵀ L`, `Û = Lᵀ P`) and its block elimination
    /// ([`schur::FaerSchur`]). The low-rank layer then keeps its columns as
    /// `L̂⁻¹ u` (and `Û⁻ᵀ u`), which a sparse u reaches cheaply ([`lowrank`]).
    fn supports_split(&self) -> bool {
        false
    }
    /// True when the split's halves are transposes of each other
    /// (`Û = L̂ᵀ`, a Cholesky factorization): a correction's columns for
    /// the two halves are then the same.
    fn split_is_symmetric(&self) -> bool {
        true
    }
    /// `rhs ← L̂⁻¹ rhs` (the forward half of a solve; the result is in the
    /// split's own order of the unknowns).
    fn forward_in_place(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        let _ = rhs;
        Err(no_split(self.name()))
    }
    /// `rhs ← Û⁻¹ rhs` (the backward half; counts as the solve).
    fn backward_in_place(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        let _ = rhs;
        Err(no_split(self.name()))
    }
    /// For each u of `us` (sparse: (index, value)), appends the column
    /// `L̂⁻¹ u` to `p` and, when the split is not symmetric, `Û⁻ᵀ u` to `q`,
    /// visiting only the part of the factors that u reaches.
    fn split_columns(
        &mut self,
        us: &[&[(usize, f64)]],
        p: &mut SparseColumns,
        q: &mut SparseColumns,
    ) -> Result<(), Error> {
        let _ = (us, p, q);
        Err(no_split(self.name()))
    }
}

/// Sparse columns, appended one at a time, held as runs of consecutive
/// rows: column k's runs are `runs[run_ptr[k]..run_ptr[k + 1]]`, each
/// `(first row, rows)`, their values one after the other from
/// `val[val_ptr[k]]`. A column of a sparse forward solve is the block
/// rows of the supernodes on paths of the elimination tree, so its
/// entries come in runs of whole supernodes: read as runs they cost 8
/// bytes an entry (no row index each) and their products run over
/// contiguous rows, where compressed columns cost 16 bytes and a gather
/// per entry (on Kalthoff–Winkler BEM-PD at 2 mm the low-rank layer's
/// products, 0.9 s of a 8.4 s run, PERFORMANCE.md §1). A full stretch of
/// rows is one run.
#[derive(Debug, Clone)]
pub struct SparseColumns {
    /// Column starts in `runs` and in `val` (one more than the columns).
    run_ptr: Vec<usize>,
    val_ptr: Vec<usize>,
    /// `(first row, rows)` of each run.
    runs: Vec<(u32, u32)>,
    /// Values, run after run.
    val: Vec<f64>,
}

impl Default for SparseColumns {
    fn default() -> Self {
        Self {
            run_ptr: vec![0],
            val_ptr: vec![0],
            runs: Vec::new(),
            val: Vec::new(),
        }
    }
}

impl SparseColumns {
    /// Appends entry `(i, x)` to the current column; rows come in
    /// increasing order, and a row next to the last one extends its run.
    pub fn push(&mut self, i: usize, x: f64) {
        let i = u32::try_from(i).expect("row index fits in 32 bits");
        let open = *self.run_ptr.last().expect("a start") < self.runs.len();
        match self.runs.last_mut() {
            Some((first, len)) if open && *first + *len == i => *len += 1,
            _ => self.runs.push((i, 1)),
        }
        self.val.push(x);
    }

    /// Appends the entries `idx`, `val` (rows increasing) to the current
    /// column.
    pub fn extend(&mut self, idx: &[usize], val: &[f64]) {
        for (&i, &x) in idx.iter().zip(val) {
            self.push(i, x);
        }
    }

    /// Ends the column whose entries were pushed since the last.
    pub fn end_column(&mut self) {
        self.run_ptr.push(self.runs.len());
        self.val_ptr.push(self.val.len());
    }

    /// Column k's runs: each one's rows and values.
    fn runs_of(&self, k: usize) -> impl Iterator<Item = (std::ops::Range<usize>, &[f64])> {
        let mut at = self.val_ptr[k];
        self.runs[self.run_ptr[k]..self.run_ptr[k + 1]]
            .iter()
            .map(move |&(first, len)| {
                let (first, len) = (first as usize, len as usize);
                let vals = &self.val[at..at + len];
                at += len;
                (first..first + len, vals)
            })
    }

    /// Stored entries of column k.
    pub fn nnz(&self, k: usize) -> usize {
        self.val_ptr[k + 1] - self.val_ptr[k]
    }

    /// `dense[i] = x` for the entries of column k (dense zero there before).
    pub fn scatter(&self, k: usize, dense: &mut [f64]) {
        for (rows, vals) in self.runs_of(k) {
            dense[rows].copy_from_slice(vals);
        }
    }

    /// Zeroes `dense` again where column k scattered into it.
    pub fn unscatter(&self, k: usize, dense: &mut [f64]) {
        for (rows, _) in self.runs_of(k) {
            dense[rows].fill(0.0);
        }
    }

    /// Number of columns.
    pub fn ncols(&self) -> usize {
        self.run_ptr.len() - 1
    }

    /// Removes every column.
    pub fn clear(&mut self) {
        self.run_ptr.truncate(1);
        self.val_ptr.truncate(1);
        self.runs.clear();
        self.val.clear();
    }

    /// `Σ_i col_k[i] x[i]`.
    pub fn dot(&self, k: usize, x: &[f64]) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features the function is compiled for
            return unsafe { self.dot_avx2(k, x) };
        }
        self.dot_any(k, x)
    }

    /// [`dot`](Self::dot) compiled for AVX2 (the same operations, four
    /// lanes wide: the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn dot_avx2(&self, k: usize, x: &[f64]) -> f64 {
        self.dot_any(k, x)
    }

    /// Four partial sums over the runs together (the entries of each run
    /// four at a time, its last ones into the first lanes): no sum of its
    /// own per run, whose reduction would wait on the last run's (the
    /// runs near the tree's leaves are a few rows each).
    #[inline(always)]
    fn dot_any(&self, k: usize, x: &[f64]) -> f64 {
        let mut s = [0.0; 4];
        for (rows, vals) in self.runs_of(k) {
            let xs = &x[rows];
            let (vc, xc) = (vals.chunks_exact(4), xs.chunks_exact(4));
            for (j, (v, y)) in vc.remainder().iter().zip(xc.remainder()).enumerate() {
                s[j] += v * y;
            }
            for (v, y) in vc.zip(xc) {
                for j in 0..4 {
                    s[j] += v[j] * y[j];
                }
            }
        }
        (s[0] + s[1]) + (s[2] + s[3])
    }

    /// `x += a col_k`.
    pub fn axpy(&self, k: usize, a: f64, x: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features the function is compiled for
            unsafe { self.axpy_avx2(k, a, x) };
            return;
        }
        self.axpy_any(k, a, x)
    }

    /// [`axpy`](Self::axpy) compiled for AVX2 (no fused multiply-adds: the
    /// same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn axpy_avx2(&self, k: usize, a: f64, x: &mut [f64]) {
        self.axpy_any(k, a, x)
    }

    #[inline(always)]
    fn axpy_any(&self, k: usize, a: f64, x: &mut [f64]) {
        for (rows, vals) in self.runs_of(k) {
            for (xi, v) in x[rows].iter_mut().zip(vals) {
                *xi += a * v;
            }
        }
    }
}

/// The error of a split solve asked of a solver without one.
pub(crate) fn no_split(name: &str) -> Error {
    Error::Solver(format!("{name} has no split solves"))
}

/// A backend with its options.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SolverChoice {
    /// Which library.
    pub backend: Backend,
    /// UMFPACK's iterative-refinement steps per solve (0: none).
    pub umfpack_refinement_steps: usize,
}

impl SolverChoice {
    /// The backend that solves a matrix of `kind`: the chosen one, or for
    /// [`Backend::Auto`] the fastest built-in one (module docs).
    pub fn resolve(&self, kind: MatrixKind) -> Backend {
        let _ = kind;
        match self.backend {
            Backend::Auto => Backend::Faer,
            b => b,
        }
    }

    /// This choice with [`resolve`](Self::resolve)'s backend.
    pub fn resolved(self, kind: MatrixKind) -> Self {
        Self {
            backend: self.resolve(kind),
            ..self
        }
    }
}

impl From<Backend> for SolverChoice {
    /// The backend with default options.
    fn from(backend: Backend) -> Self {
        Self {
            backend,
            umfpack_refinement_steps: 0,
        }
    }
}

/// Builds the solver of `backend` (default options) for matrices of `kind`.
pub fn new_solver(backend: Backend, kind: MatrixKind) -> Result<Box<dyn LinearSolver>, Error> {
    new_solver_with(backend.into(), kind)
}

/// Builds the solver of `choice` for matrices of `kind` ([`Backend::Auto`]
/// resolved by [`SolverChoice::resolve`]).
pub fn new_solver_with(choice: SolverChoice, kind: MatrixKind) -> Result<Box<dyn LinearSolver>, Error> {
    match choice.backend {
        Backend::Auto => new_solver_with(choice.resolved(kind), kind),
        Backend::Faer => Ok(match kind {
            MatrixKind::Spd => Box::new(faer::FaerCholesky::default()),
            MatrixKind::General => Box::new(schur::FaerSchur::default()),
        }),
        #[cfg(feature = "suitesparse")]
        Backend::Umfpack => Ok(Box::new(suitesparse::UmfpackLu::new(choice.umfpack_refinement_steps))),
        #[cfg(feature = "suitesparse")]
        Backend::Cholmod => match kind {
            MatrixKind::Spd => Ok(Box::new(suitesparse::CholmodCholesky::new()?)),
            MatrixKind::General => Err(InputError::new(
                "solver.backend",
                "\"cholmod\" is a Cholesky solver and this model's matrices are unsymmetric (a BEM region is present); use \"auto\", \"umfpack\" or \"faer\"",
            )
            .into()),
        },
        #[cfg(not(feature = "suitesparse"))]
        Backend::Umfpack | Backend::Cholmod => Err(InputError::new(
            "solver.backend",
            format!(
                "backend {:?} is not built into this binary: built without the `suitesparse` feature; rebuild with `--features suitesparse`",
                choice.backend.name()
            ),
        )
        .into()),
    }
}

/// The right-hand side of the probe solve a backend makes after a
/// factorization to measure its backward error.
pub(crate) fn probe_rhs(n: usize) -> Vec<f64> {
    (0..n).map(|i| (0.37 * i as f64 + 0.1).sin()).collect()
}

/// The [`backward_error`] of `solve` (a solve with fresh factors of `a`)
/// on the probe right-hand side.
pub(crate) fn probe_backward_error(
    a: &CsMat<f64>,
    solve: impl FnOnce(&mut [f64]) -> Result<(), Error>,
) -> Result<f64, Error> {
    let b = probe_rhs(a.rows());
    let mut x = b.clone();
    solve(&mut x)?;
    Ok(backward_error(a, &x, &b))
}

/// Componentwise backward error `max_i |b − A x|_i / (|A||x| + |b|)_i` of
/// `x` for `A x = b` (CSC `A`): the relative perturbation of A and b that x
/// solves exactly; ~1e-16 for a backward-stable solve.
pub fn backward_error(a: &CsMat<f64>, x: &[f64], b: &[f64]) -> f64 {
    let n = b.len();
    let (mut r, mut s) = (b.to_vec(), b.iter().map(|v| v.abs()).collect::<Vec<_>>());
    for (j, col) in a.outer_iterator().enumerate() {
        for (i, &v) in col.iter() {
            r[i] -= v * x[j];
            s[i] += (v * x[j]).abs();
        }
    }
    (0..n)
        .map(|i| if s[i] > 0.0 { r[i].abs() / s[i] } else { 0.0 })
        .fold(0.0, f64::max)
}

/// Whether a backend's solve has work to do: an error before a successful
/// factorization, false for zero right-hand sides.
pub(crate) fn solve_needed(factored: bool, ncols: usize) -> Result<bool, Error> {
    if !factored {
        return Err(Error::Solver("solve before a successful factorization".into()));
    }
    Ok(ncols > 0)
}

/// `y − c a` (one fused multiply-add where `FMA`: a library call where
/// the target has none), the triangular substitutions' update of one
/// entry (the dense LU's and the PD sweeps'); inlined, so that it is
/// compiled with the caller's features.
#[inline(always)]
pub(crate) fn sub<const FMA: bool>(y: f64, c: f64, a: f64) -> f64 {
    if FMA {
        c.mul_add(-a, y)
    } else {
        y - c * a
    }
}

/// `Σ a_i b_i` (slices of one length) in four partial sums, in the order of
/// [`sum4`] (so the same bits as `sum4(n, |i| a[i] * b[i])`), by chunks of
/// four: the form whose loops the compiler vectorizes, inlined so that it
/// takes the caller's target features.
#[inline(always)]
pub(crate) fn dot4(a: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    let mut s = [0.0; 4];
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            s[k] += x[k] * y[k];
        }
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

/// `Σ term(i)` over `i < n` in four partial sums: lane k takes the `i ≡ k
/// (mod 4)` below the last multiple of four, the remaining terms are summed
/// in order and added last. The lanes' additions do not wait on each other,
/// so the loop vectorizes, where one running sum waits on every addition
/// before it. The order depends on `n` alone.
#[inline(always)]
pub(crate) fn sum4(n: usize, mut term: impl FnMut(usize) -> f64) -> f64 {
    let full = n - n % 4;
    let mut s = [0.0; 4];
    let mut i = 0;
    while i < full {
        for (k, s) in s.iter_mut().enumerate() {
            *s += term(i + k);
        }
        i += 4;
    }
    let tail: f64 = (full..n).map(term).sum();
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

/// [`sum4`] of a `term` that is ±0 off `rows` (increasing, below `n`),
/// from those rows alone: each adds into the lane, or the tail, that
/// `sum4` gives it, in the same order, so the sum has `sum4`'s bits (but
/// for the sign of an all-zero sum: adding a zero changes nothing else).
#[inline(always)]
pub(crate) fn sum4_rows(n: usize, rows: &[usize], mut term: impl FnMut(usize) -> f64) -> f64 {
    let full = n - n % 4;
    let mut s = [0.0; 4];
    let mut tail = 0.0;
    for &i in rows {
        if i < full {
            s[i % 4] += term(i);
        } else {
            tail += term(i);
        }
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

/// Runs `f`, adding its wall time to `*acc`.
pub(crate) fn timed<T>(acc: &mut f64, f: impl FnOnce() -> T) -> T {
    let t0 = Instant::now();
    let r = f();
    *acc += t0.elapsed().as_secs_f64();
    r
}

/// `y = A x` for a CSC matrix.
pub fn csc_mul_into(a: &CsMat<f64>, x: &[f64], y: &mut [f64]) {
    debug_assert!(a.is_csc());
    y.fill(0.0);
    csc_mul_acc(a, 1.0, x, y);
}

/// `y += alpha A x` for a CSC matrix, using `A`'s symmetry when `symmetric`
/// (column j is then row j, so each `y_j` is a contiguous gather — about
/// twice as fast as the scatter of the general product).
pub fn mul_acc(a: &CsMat<f64>, symmetric: bool, alpha: f64, x: &[f64], y: &mut [f64]) {
    if !symmetric {
        return csc_mul_acc(a, alpha, x, y);
    }
    let ptr = a.indptr();
    let ptr = ptr.raw_storage();
    let (idx, val) = (a.indices(), a.data());
    for (j, yj) in y.iter_mut().enumerate() {
        let (lo, hi) = (ptr[j], ptr[j + 1]);
        let s: f64 = idx[lo..hi].iter().zip(&val[lo..hi]).map(|(&i, &v)| v * x[i]).sum();
        *yj += alpha * s;
    }
}

/// `y = A x`, see [`mul_acc`].
pub fn mul_into(a: &CsMat<f64>, symmetric: bool, x: &[f64], y: &mut [f64]) {
    y.fill(0.0);
    mul_acc(a, symmetric, 1.0, x, y);
}

/// `y += alpha A x` for a CSC matrix.
pub fn csc_mul_acc(a: &CsMat<f64>, alpha: f64, x: &[f64], y: &mut [f64]) {
    let ptr = a.indptr();
    let ptr = ptr.raw_storage();
    let (idx, val) = (a.indices(), a.data());
    for j in 0..a.cols() {
        let xj = alpha * x[j];
        if xj == 0.0 {
            continue;
        }
        for p in ptr[j]..ptr[j + 1] {
            y[idx[p]] += val[p] * xj;
        }
    }
}

/// The backends built into this binary that solve matrices of `kind`
/// (tests run every solver test on each).
#[cfg(test)]
pub(crate) fn backends_for(kind: MatrixKind) -> Vec<Backend> {
    let mut all = vec![Backend::Faer];
    if cfg!(feature = "suitesparse") {
        all.push(Backend::Umfpack);
        if kind == MatrixKind::Spd {
            all.push(Backend::Cholmod);
        }
    }
    all
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sum over a term's nonzero rows has the bits of `sum4` over all
    /// rows, for lengths with and without a tail and rows in every lane and
    /// in the tail. The terms are thirds of varied size, so the order of
    /// the additions shows in the last bits: the comparison is exact.
    #[test]
    fn sum4_over_the_nonzero_rows_has_the_bits_of_sum4() {
        for n in [1, 3, 4, 7, 12, 13, 150, 152] {
            let rows: Vec<usize> = (0..n).filter(|i| i % 3 != 1 || *i + 2 >= n).collect();
            let on: Vec<bool> = (0..n).map(|i| rows.contains(&i)).collect();
            let term = |i: usize| {
                if on[i] {
                    (i as f64 + 1.0).powi(3) / 3.0 - 7.0
                } else {
                    0.0
                }
            };
            let all = sum4(n, term);
            assert_eq!(sum4_rows(n, &rows, term).to_bits(), all.to_bits(), "n = {n}");
        }
    }

    /// Columns pushed entry by entry come as runs of consecutive rows (a
    /// new column starts its own run, even where it goes on from the last
    /// column's last row) and multiply and scatter as their dense form:
    /// sums of a few products of binary fractions, exact in any order. The
    /// runs of 1, 2, 5 and 6 rows take every path of the four-lane sums.
    #[test]
    fn sparse_columns_in_runs_act_as_their_dense_form() {
        let mut c = SparseColumns::default();
        let mut dense_cols = [[0.0; 12]; 2];
        // column 0: rows 0, 2–3, 7–11; column 1: rows 0–5 (starting where
        // column 0 ended would not join it)
        for (k, rows) in [vec![0, 2, 3, 7, 8, 9, 10, 11], vec![0, 1, 2, 3, 4, 5]]
            .iter()
            .enumerate()
        {
            for &i in rows {
                let x = 0.25 * (i as f64 + 1.0) * if (i + k) % 3 == 0 { -1.0 } else { 1.0 };
                c.push(i, x);
                dense_cols[k][i] = x;
            }
            c.end_column();
        }
        assert_eq!(c.ncols(), 2);
        assert_eq!(c.runs, [(0, 1), (2, 2), (7, 5), (0, 6)]);
        assert_eq!((c.nnz(0), c.nnz(1)), (8, 6));
        let x: Vec<f64> = (0..12).map(|i| 0.5 * i as f64 - 2.0).collect();
        for (k, col) in dense_cols.iter().enumerate() {
            let want: f64 = col.iter().zip(&x).map(|(a, b)| a * b).sum();
            assert_eq!(c.dot(k, &x), want);
            assert_eq!(c.dot_any(k, &x), want);
            let mut y = x.clone();
            c.axpy(k, 0.5, &mut y);
            for i in 0..12 {
                assert_eq!(y[i], x[i] + 0.5 * col[i]);
            }
            let mut d = [0.0; 12];
            c.scatter(k, &mut d);
            assert_eq!(&d, col);
            c.unscatter(k, &mut d);
            assert_eq!(d, [0.0; 12]);
        }
        c.clear();
        assert_eq!(c.ncols(), 0);
        c.push(3, 1.0);
        c.end_column();
        assert_eq!(c.runs, [(3, 1)]);
    }

    /// 1D Laplacian-like SPD matrix plus an unsymmetric perturbation.
    fn test_matrix(n: usize, skew: f64) -> CsMat<f64> {
        let mut tri = sprs::TriMat::new((n, n));
        for i in 0..n {
            tri.add_triplet(i, i, 4.0);
            if i + 1 < n {
                tri.add_triplet(i, i + 1, -1.0 + skew);
                tri.add_triplet(i + 1, i, -1.0 - skew);
            }
            if i + 7 < n {
                tri.add_triplet(i, i + 7, -0.5);
                tri.add_triplet(i + 7, i, -0.5);
            }
        }
        tri.to_csc()
    }

    fn residual(a: &CsMat<f64>, x: &[f64], b: &[f64]) -> f64 {
        let mut r = vec![0.0; b.len()];
        csc_mul_into(a, x, &mut r);
        r.iter().zip(b).map(|(r, b)| (r - b).abs()).fold(0.0, f64::max)
    }

    #[test]
    fn every_backend_solves_and_counts() {
        for (kind, skew) in [(MatrixKind::Spd, 0.0), (MatrixKind::General, 0.3)] {
            for backend in backends_for(kind) {
                let a = test_matrix(200, skew);
                let b: Vec<f64> = (0..200).map(|i| (i as f64 * 0.37).sin()).collect();
                let mut s = new_solver(backend, kind).unwrap();
                s.factorize(&a).unwrap();
                let mut x = b.clone();
                s.solve_in_place(&mut x).unwrap();
                // Well-conditioned (diagonally dominant) matrix: the residual
                // is at round-off level, ~1e-15 relative to |b| ≤ 1.
                assert!(residual(&a, &x, &b) < 1e-12, "{backend:?} {kind:?}");
                // Refactor new values on the same pattern: no new analysis.
                let mut a2 = a.clone();
                a2.data_mut().iter_mut().for_each(|v| *v *= 2.0);
                s.factorize(&a2).unwrap();
                let mut x2 = b.clone();
                s.solve_in_place(&mut x2).unwrap();
                assert!(residual(&a2, &x2, &b) < 1e-12, "{backend:?} {kind:?}");
                // Three right-hand sides in one call: the same solutions.
                let mut x3: Vec<f64> = [b.clone(), b.clone(), b.clone()].concat();
                s.solve_many_in_place(&mut x3, 3).unwrap();
                for col in x3.chunks(200) {
                    assert!(residual(&a2, col, &b) < 1e-12, "{backend:?} {kind:?}");
                }
                let st = s.stats();
                assert_eq!(
                    (st.symbolic_analyses, st.factorizations, st.solves),
                    (1, 2, 5),
                    "{backend:?}"
                );
                // every factor size is known but faer LU's (module docs of faer.rs)
                assert_eq!(st.factor_nnz.is_none(), s.name() == "faer-lu", "{backend:?}");
                assert!(st.factor_nnz.is_none_or(|nnz| nnz >= 200), "{backend:?}");
            }
        }
    }

    #[test]
    fn symmetric_gather_equals_scatter() {
        let a = test_matrix(60, 0.0);
        let x: Vec<f64> = (0..60).map(|i| (i as f64).cos()).collect();
        let (mut y1, mut y2) = (vec![0.5; 60], vec![0.5; 60]);
        csc_mul_acc(&a, -2.0, &x, &mut y1);
        mul_acc(&a, true, -2.0, &x, &mut y2);
        // Same products summed in another order: round-off only.
        for (a, b) in y1.iter().zip(&y2) {
            assert!((a - b).abs() < 1e-13, "{a} {b}");
        }
    }

    #[test]
    fn row_major_copy_multiplies_as_the_csc_matrix_and_drops_its_zeros() {
        // unsymmetric, with some stored entries set to zero
        let mut a = test_matrix(60, 0.3);
        let stored = a.nnz();
        for (k, v) in a.data_mut().iter_mut().enumerate() {
            if k % 7 == 3 {
                *v = 0.0;
            }
        }
        let zeros = a.data().iter().filter(|v| **v == 0.0).count();
        let rows = Rows::from_csc(&a);
        assert_eq!(rows.nnz(), stored - zeros);
        let x: Vec<f64> = (0..60).map(|i| (i as f64).cos()).collect();
        let (mut y1, mut y2) = (vec![0.5; 60], vec![0.5; 60]);
        csc_mul_acc(&a, -2.0, &x, &mut y1);
        rows.mul_acc(-2.0, &x, &mut y2);
        // the same products summed in another order: round-off only
        for (a, b) in y1.iter().zip(&y2) {
            assert!((a - b).abs() < 1e-13, "{a} {b}");
        }
    }

    #[test]
    fn cholesky_refuses_indefinite() {
        let mut a = test_matrix(50, 0.0);
        a.data_mut().iter_mut().for_each(|v| *v = -*v);
        for backend in backends_for(MatrixKind::Spd)
            .into_iter()
            .filter(|&b| b != Backend::Umfpack)
        {
            let mut s = new_solver(backend, MatrixKind::Spd).unwrap();
            assert!(matches!(s.factorize(&a), Err(Error::Solver(_))), "{backend:?}");
            assert!(
                s.solve_in_place(&mut [0.0; 50]).is_err(),
                "{backend:?}: solve without factors"
            );
        }
    }

    #[test]
    fn only_cholmod_updates_in_place() {
        for kind in [MatrixKind::Spd, MatrixKind::General] {
            for backend in backends_for(kind) {
                let mut s = new_solver(backend, kind).unwrap();
                assert_eq!(s.supports_updown(), backend == Backend::Cholmod, "{backend:?}");
                if !s.supports_updown() {
                    assert!(s.updown(&[(&[(0, 1.0)], 1.0)]).is_err());
                }
            }
        }
    }

    /// `resolve` of `Auto` for (Spd, General).
    fn auto_resolutions() -> [Backend; 2] {
        let auto = SolverChoice::from(Backend::Auto);
        [auto.resolve(MatrixKind::Spd), auto.resolve(MatrixKind::General)]
    }

    /// faer for both kinds, with or without SuiteSparse built in (module
    /// docs: it solves fastest on every shipped K*, and its whole runs beat
    /// UMFPACK's on every coupled case).
    #[test]
    fn auto_is_faer_for_every_kind() {
        assert_eq!(auto_resolutions(), [Backend::Faer; 2]);
    }

    #[test]
    fn a_named_backend_resolves_to_itself() {
        for b in [Backend::Faer, Backend::Umfpack, Backend::Cholmod] {
            for kind in [MatrixKind::Spd, MatrixKind::General] {
                let c = SolverChoice {
                    backend: b,
                    umfpack_refinement_steps: 3,
                };
                assert_eq!(c.resolve(kind), b);
                assert_eq!(c.resolved(kind), c);
            }
        }
        // the options survive the resolution of Auto
        let c = SolverChoice {
            backend: Backend::Auto,
            umfpack_refinement_steps: 3,
        };
        assert_eq!(c.resolved(MatrixKind::General).umfpack_refinement_steps, 3);
    }

    #[test]
    fn auto_builds_the_solver_it_resolves_to() {
        // faer LLᵀ for SPD; faer's general solver (its sparse LU until a
        // factorization finds a symmetric block worth eliminating) otherwise
        let spd = new_solver(Backend::Auto, MatrixKind::Spd).unwrap();
        assert_eq!(spd.name(), "faer-llt");
        let general = new_solver(Backend::Auto, MatrixKind::General).unwrap();
        assert_eq!(general.name(), "faer-lu");
    }

    #[cfg(feature = "suitesparse")]
    #[test]
    fn cholmod_refuses_an_unsymmetric_matrix_kind() {
        let err = new_solver(Backend::Cholmod, MatrixKind::General).err().unwrap();
        assert!(err.is_input(), "{err}");
        assert!(err.to_string().starts_with("solver.backend:"), "{err}");
    }

    #[cfg(not(feature = "suitesparse"))]
    #[test]
    fn unbuilt_backend_is_an_input_error() {
        for b in [Backend::Umfpack, Backend::Cholmod] {
            let err = new_solver(b, MatrixKind::General).err().unwrap();
            assert!(err.is_input(), "{err}");
            assert!(err.to_string().starts_with("solver.backend:"));
            assert!(err.to_string().contains("--features suitesparse"), "{err}");
        }
    }
}
