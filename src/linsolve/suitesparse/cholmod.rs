//! CHOLMOD backend: supernodal sparse Cholesky `P A Pᵀ = L Lᵀ` (AMD, or
//! METIS when CHOLMOD judges AMD's fill too high) for SPD matrices, with
//! native rank-k update/downdate of the factor (`cholmod_l_updown`).
//!
//! Two measured pitfalls (SPEC §2.1) shape this file:
//! - `cholmod_l_updown` works on the *permuted* matrix `P A Pᵀ`: the update
//!   vectors must be permuted by `L->Perm` first, or it returns success
//!   with a wrong factor ([`CholmodCholesky::updown`]).
//! - `cholmod_l_updown` turns a supernodal factor into a simplicial LDLᵀ
//!   one, and `cholmod_l_factorize` into that factor stays simplicial (20×
//!   slower). So the result of `cholmod_l_analyze` is kept untouched and
//!   every factorization after an update starts from a
//!   `cholmod_l_copy_factor` of it.

use std::os::raw::c_int;
use std::ptr;

use sprs::CsMat;

use super::ffi::{self, cholmod_common, cholmod_dense, cholmod_factor, cholmod_sparse};
use crate::error::Error;
use crate::linsolve::{timed, LinearSolver, SolverStats};

fn err(what: &str, status: c_int) -> Error {
    Error::Solver(format!("CHOLMOD {what} failed (status {status})"))
}

/// Sparse Cholesky by CHOLMOD (reads the lower triangle of A, as the faer
/// Cholesky does).
pub struct CholmodCholesky {
    /// CHOLMOD's parameters, statistics and workspace; boxed so its address
    /// stays fixed.
    common: Box<cholmod_common>,
    /// The symbolic factor of `cholmod_l_analyze`, never factorized.
    symbolic: *mut cholmod_factor,
    /// The numeric factor: a copy of `symbolic`, factorized.
    numeric: *mut cholmod_factor,
    /// `numeric` was modified by an update/downdate (it is simplicial now).
    modified: bool,
    /// Inverse of the fill-reducing permutation: A's row i is row
    /// `inv_perm[i]` of L.
    inv_perm: Vec<usize>,
    /// Workspaces of `cholmod_l_solve2`, reused between solves.
    x: *mut cholmod_dense,
    y: *mut cholmod_dense,
    e: *mut cholmod_dense,
    n: usize,
    factored: bool,
    stats: SolverStats,
}

// SAFETY: every pointer is owned by this value alone and used through
// `&mut self`; CHOLMOD keeps no global state between calls on different
// `cholmod_common` objects.
unsafe impl Send for CholmodCholesky {}

/// A read-only `cholmod_sparse` view of a CSC matrix (CHOLMOD does not
/// write through it). `stype < 0`: only the lower triangle is read.
fn view(a: &CsMat<f64>, stype: c_int) -> cholmod_sparse {
    let ptr = a.indptr();
    let ptr = ptr.raw_storage();
    debug_assert!(a.is_csc() && ptr[0] == 0);
    cholmod_sparse {
        nrow: a.rows(),
        ncol: a.cols(),
        nzmax: a.nnz(),
        p: ffi::as_long(ptr) as *mut _,
        i: ffi::as_long(a.indices()) as *mut _,
        nz: ptr::null_mut(),
        x: a.data().as_ptr() as *mut _,
        z: ptr::null_mut(),
        stype,
        itype: ffi::CHOLMOD_LONG,
        xtype: ffi::CHOLMOD_REAL,
        dtype: ffi::CHOLMOD_DOUBLE,
        sorted: 1,
        packed: 1,
    }
}

impl CholmodCholesky {
    /// Starts CHOLMOD with its default parameters, printing nothing (errors
    /// come back as [`Error::Solver`]).
    pub fn new() -> Result<Self, Error> {
        ffi::check_version().map_err(Error::Solver)?;
        super::single_threaded_blas();
        // SAFETY: every field of cholmod_common is an integer, a float, a
        // raw pointer or an Option of a function pointer: all-zero is valid.
        let mut common: Box<cholmod_common> = unsafe { Box::new_zeroed().assume_init() };
        // SAFETY: `common` is a live cholmod_common of the mirrored layout.
        if unsafe { ffi::cholmod_l_start(&mut *common) } == 0 {
            return Err(err("start", common.status));
        }
        // Layout guard: CHOLMOD's documented defaults must be where the
        // mirror expects them.
        if common.itype != ffi::CHOLMOD_LONG || common.supernodal != ffi::CHOLMOD_AUTO || common.maxrank != 8 {
            return Err(Error::Solver(
                "CHOLMOD's cholmod_common does not have the layout these bindings expect".into(),
            ));
        }
        common.print = 0;
        Ok(Self {
            common,
            symbolic: ptr::null_mut(),
            numeric: ptr::null_mut(),
            modified: false,
            inv_perm: Vec::new(),
            x: ptr::null_mut(),
            y: ptr::null_mut(),
            e: ptr::null_mut(),
            n: 0,
            factored: false,
            stats: SolverStats::default(),
        })
    }

    /// True when the current numeric factor is supernodal.
    pub fn is_supernodal(&self) -> bool {
        // SAFETY: a non-null factor pointer is live (owned by self).
        !self.numeric.is_null() && unsafe { (*self.numeric).is_super != 0 }
    }

    /// The inverse fill-reducing permutation (tests).
    #[cfg(test)]
    pub(crate) fn inverse_permutation(&self) -> &[usize] {
        &self.inv_perm
    }

    /// True when the symbolic analysis chose a supernodal factor.
    pub fn analysed_supernodal(&self) -> bool {
        // SAFETY: as above.
        !self.symbolic.is_null() && unsafe { (*self.symbolic).is_super != 0 }
    }

    /// A simplicial factor is LDLᵀ (CHOLMOD's default), which does not
    /// fail on an indefinite matrix: the first pivot `D_kk ≤ 0`, if any.
    /// (A supernodal LLᵀ factorization reports it through `minor`.)
    fn first_nonpositive_pivot(&self) -> Option<usize> {
        // SAFETY: `numeric` is a live numeric factor of dimension n.
        let l = unsafe { &*self.numeric };
        if l.is_super != 0 {
            return None;
        }
        // SAFETY: a simplicial numeric factor has n + 1 column pointers
        // into `x`, whose first entry in each column is the diagonal.
        let (p, x) = unsafe {
            (
                std::slice::from_raw_parts(l.p as *const i64, self.n + 1),
                std::slice::from_raw_parts(l.x as *const f64, l.nzmax),
            )
        };
        (0..self.n).find(|&k| x[p[k] as usize].is_nan() || x[p[k] as usize] <= 0.0)
    }

    fn free_factor(common: &mut cholmod_common, l: &mut *mut cholmod_factor) {
        if !l.is_null() {
            // SAFETY: `*l` was returned by CHOLMOD for this `common`; it is
            // set to null.
            unsafe { ffi::cholmod_l_free_factor(l, common) };
        }
    }

    /// Makes `numeric` a fresh copy of the symbolic factor when it has been
    /// modified by an update (or does not exist yet).
    fn fresh_numeric(&mut self) -> Result<(), Error> {
        if !self.numeric.is_null() && !self.modified {
            return Ok(());
        }
        Self::free_factor(&mut self.common, &mut self.numeric);
        // SAFETY: `symbolic` is a live factor of this `common`.
        self.numeric = unsafe { ffi::cholmod_l_copy_factor(self.symbolic, &mut *self.common) };
        if self.numeric.is_null() {
            return Err(err("copy_factor", self.common.status));
        }
        self.modified = false;
        Ok(())
    }

    /// One update (`L Lᵀ + C Cᵀ`) or downdate (`L Lᵀ − C Cᵀ`) with the
    /// columns `sqrt|d| u` of `terms`, permuted into L's row order.
    fn updown_group(&mut self, terms: &[(&[(usize, f64)], f64)], update: bool) -> Result<(), Error> {
        let mut colptr = Vec::with_capacity(terms.len() + 1);
        let mut rows = Vec::new();
        let mut vals = Vec::new();
        let mut col: Vec<(usize, f64)> = Vec::new();
        colptr.push(0usize);
        for (u, d) in terms {
            let s = d.abs().sqrt();
            col.clear();
            col.extend(u.iter().map(|&(i, v)| (self.inv_perm[i], s * v)));
            col.sort_unstable_by_key(|&(i, _)| i);
            for &(i, v) in &col {
                // duplicates of an index add up (CHOLMOD needs unique rows)
                if rows.len() > colptr[colptr.len() - 1] && rows.last() == Some(&i) {
                    *vals.last_mut().expect("pushed with rows") += v;
                } else {
                    rows.push(i);
                    vals.push(v);
                }
            }
            colptr.push(rows.len());
        }
        let mut c = cholmod_sparse {
            nrow: self.n,
            ncol: terms.len(),
            nzmax: rows.len(),
            p: colptr.as_mut_ptr().cast(),
            i: rows.as_mut_ptr().cast(),
            nz: ptr::null_mut(),
            x: vals.as_mut_ptr().cast(),
            z: ptr::null_mut(),
            stype: 0,
            itype: ffi::CHOLMOD_LONG,
            xtype: ffi::CHOLMOD_REAL,
            dtype: ffi::CHOLMOD_DOUBLE,
            sorted: 1,
            packed: 1,
        };
        self.modified = true;
        // SAFETY: `c` views the three vectors above, alive for the call;
        // `numeric` is a live numeric factor of this `common`.
        let ok = unsafe { ffi::cholmod_l_updown(c_int::from(update), &mut c, self.numeric, &mut *self.common) };
        if ok == 0 || self.common.status < 0 {
            self.factored = false;
            return Err(err("updown", self.common.status));
        }
        Ok(())
    }
}

impl LinearSolver for CholmodCholesky {
    fn name(&self) -> &'static str {
        "cholmod-llt"
    }

    fn analyze(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        if a.rows() != a.cols() {
            return Err(Error::Solver(format!("CHOLMOD: matrix is {} × {}", a.rows(), a.cols())));
        }
        Self::free_factor(&mut self.common, &mut self.numeric);
        Self::free_factor(&mut self.common, &mut self.symbolic);
        self.factored = false;
        let mut v = view(a, -1);
        let common = &mut *self.common;
        // SAFETY: `v` views `a`, alive for the call; CHOLMOD only reads it.
        let sym = timed(&mut self.stats.analyze_s, || unsafe {
            ffi::cholmod_l_analyze(&mut v, common)
        });
        if sym.is_null() {
            return Err(err("analyze", self.common.status));
        }
        self.symbolic = sym;
        self.n = a.rows();
        // SAFETY: `sym` is a live factor of dimension n; Perm holds n longs.
        let perm = unsafe { std::slice::from_raw_parts((*sym).Perm as *const i64, self.n) };
        self.inv_perm = vec![0; self.n];
        for (k, &i) in perm.iter().enumerate() {
            self.inv_perm[i as usize] = k;
        }
        self.stats.symbolic_analyses += 1;
        Ok(())
    }

    fn factorize(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        if self.symbolic.is_null() {
            self.analyze(a)?;
        }
        super::check_analysed_size("CHOLMOD", a, self.n)?;
        self.factored = false;
        self.fresh_numeric()?;
        let mut v = view(a, -1);
        let (common, l) = (&mut *self.common, self.numeric);
        // SAFETY: `v` views `a`, alive for the call; `l` is a live factor
        // of this `common` with a's dimension.
        let ok = timed(&mut self.stats.factor_s, || unsafe {
            ffi::cholmod_l_factorize(&mut v, l, common)
        });
        if ok == 0 || self.common.status < 0 {
            return Err(err("factorize", self.common.status));
        }
        // SAFETY: `l` is live.
        let (minor, is_super, xsize, nzmax) = unsafe { ((*l).minor, (*l).is_super, (*l).xsize, (*l).nzmax) };
        let bad_pivot = if self.common.status == ffi::CHOLMOD_NOT_POSDEF || minor < self.n {
            Some(minor)
        } else {
            self.first_nonpositive_pivot()
        };
        if let Some(k) = bad_pivot {
            return Err(Error::Solver(format!(
                "CHOLMOD Cholesky: matrix not positive definite (pivot {k} of {})",
                self.n
            )));
        }
        self.stats.factor_nnz = Some(if is_super != 0 { xsize } else { nzmax });
        self.stats.factorizations += 1;
        self.factored = true;
        Ok(())
    }

    fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        self.solve_many_in_place(rhs, 1)
    }

    fn solve_many_in_place(&mut self, rhs: &mut [f64], ncols: usize) -> Result<(), Error> {
        if !crate::linsolve::solve_needed(self.factored, ncols)? {
            return Ok(());
        }
        let n = self.n;
        assert_eq!(rhs.len(), n * ncols, "CHOLMOD solve: right-hand side length");
        let mut b = cholmod_dense {
            nrow: n,
            ncol: ncols,
            nzmax: n * ncols,
            d: n,
            x: rhs.as_mut_ptr().cast(),
            z: ptr::null_mut(),
            xtype: ffi::CHOLMOD_REAL,
            dtype: ffi::CHOLMOD_DOUBLE,
        };
        let (common, l) = (&mut *self.common, self.numeric);
        let (x, y, e) = (&mut self.x, &mut self.y, &mut self.e);
        let ok = timed(&mut self.stats.solve_s, || {
            // SAFETY: `b` views `rhs` (read only by CHOLMOD); x, y, e are
            // null or CHOLMOD's own dense matrices of this `common`, which
            // it reuses or reallocates; `l` is a live numeric factor.
            let ok = unsafe {
                ffi::cholmod_l_solve2(
                    ffi::CHOLMOD_A,
                    l,
                    &mut b,
                    ptr::null_mut(),
                    x,
                    ptr::null_mut(),
                    y,
                    e,
                    common,
                )
            };
            if ok != 0 {
                // SAFETY: on success *x is an n × ncols dense matrix with
                // leading dimension n.
                let sol = unsafe { std::slice::from_raw_parts((**x).x as *const f64, n * ncols) };
                rhs.copy_from_slice(sol);
            }
            ok
        });
        if ok == 0 {
            return Err(err("solve", self.common.status));
        }
        self.stats.solves += ncols;
        Ok(())
    }

    fn supports_updown(&self) -> bool {
        true
    }

    /// Changes the factor of A into one of `A − Σ d_k u_k u_kᵀ`: a downdate
    /// with the columns `sqrt(d_k) u_k` for `d_k > 0`, an update with
    /// `sqrt(−d_k) u_k` for `d_k < 0`, each a single rank-k call.
    fn updown(&mut self, terms: &[(&[(usize, f64)], f64)]) -> Result<(), Error> {
        if !self.factored {
            return Err(Error::Solver("CHOLMOD update before a successful factorization".into()));
        }
        let (down, up): (Vec<_>, Vec<_>) = terms
            .iter()
            .copied()
            .filter(|(_, d)| *d != 0.0)
            .partition(|(_, d)| *d > 0.0);
        if !down.is_empty() {
            self.updown_group(&down, false)?;
        }
        if !up.is_empty() {
            self.updown_group(&up, true)?;
        }
        Ok(())
    }

    fn stats(&self) -> &SolverStats {
        &self.stats
    }
}

impl Drop for CholmodCholesky {
    fn drop(&mut self) {
        let common = &mut *self.common;
        Self::free_factor(common, &mut self.numeric);
        Self::free_factor(common, &mut self.symbolic);
        for d in [&mut self.x, &mut self.y, &mut self.e] {
            if !d.is_null() {
                // SAFETY: allocated by cholmod_l_solve2 for this `common`.
                unsafe { ffi::cholmod_l_free_dense(d, common) };
            }
        }
        // SAFETY: frees CHOLMOD's workspace; nothing uses `common` after.
        unsafe { ffi::cholmod_l_finish(common) };
    }
}
