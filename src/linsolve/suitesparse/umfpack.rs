//! UMFPACK backend: sparse LU `P R A Q = L U` (multifrontal, COLAMD or AMD
//! ordering chosen by UMFPACK's strategy, row scaling R) for any square
//! matrix. The symbolic object is computed once per pattern and reused by
//! every numeric factorization.
//!
//! UMFPACK's default of two iterative-refinement steps per solve
//! (`Control[UMFPACK_IRSTEP] = 2`) made solves 3.6× slower here (SPEC
//! §2.1) for no gain on these well-conditioned systems, so the default is
//! 0; `[solver] umfpack_refinement_steps` turns it back on. Refinement
//! needs A in every solve, so the solver then keeps a copy of the factored
//! matrix.

use std::os::raw::c_void;
use std::ptr;

use sprs::CsMat;

use super::ffi::{self, SsLong};
use crate::error::Error;
use crate::linsolve::{timed, LinearSolver, SolverStats};

fn status_err(what: &str, status: SsLong) -> Error {
    let why = match status {
        ffi::UMFPACK_WARNING_SINGULAR_MATRIX => " (matrix singular)",
        -1 => " (out of memory)",
        _ => "",
    };
    Error::Solver(format!("UMFPACK {what} failed, status {status}{why}"))
}

/// Sparse LU by UMFPACK.
pub struct UmfpackLu {
    control: [f64; ffi::UMFPACK_CONTROL],
    info: [f64; ffi::UMFPACK_INFO],
    symbolic: *mut c_void,
    numeric: *mut c_void,
    n: usize,
    /// The factored matrix, kept only with iterative refinement.
    a: Option<CsMat<f64>>,
    /// Solve workspaces (`Wi`: n, `W`: 5n) and a copy of the right-hand side.
    wi: Vec<SsLong>,
    w: Vec<f64>,
    b: Vec<f64>,
    factored: bool,
    stats: SolverStats,
}

// SAFETY: the Symbolic and Numeric objects are owned by this value alone
// and used through `&mut self`; UMFPACK has no global state.
unsafe impl Send for UmfpackLu {}

impl UmfpackLu {
    /// UMFPACK with its default parameters except for `refinement_steps`
    /// iterative-refinement steps per solve (0: none).
    pub fn new(refinement_steps: usize) -> Self {
        super::single_threaded_blas();
        let mut control = [0.0; ffi::UMFPACK_CONTROL];
        // SAFETY: writes UMFPACK_CONTROL doubles.
        unsafe { ffi::umfpack_dl_defaults(control.as_mut_ptr()) };
        control[ffi::UMFPACK_IRSTEP] = refinement_steps as f64;
        control[ffi::UMFPACK_PRL] = 0.0;
        Self {
            control,
            info: [0.0; ffi::UMFPACK_INFO],
            symbolic: ptr::null_mut(),
            numeric: ptr::null_mut(),
            n: 0,
            a: None,
            wi: Vec::new(),
            w: Vec::new(),
            b: Vec::new(),
            factored: false,
            stats: SolverStats::default(),
        }
    }

    fn refines(&self) -> bool {
        self.control[ffi::UMFPACK_IRSTEP] > 0.0
    }

    fn free_numeric(&mut self) {
        if !self.numeric.is_null() {
            // SAFETY: created by umfpack_dl_numeric; set to null.
            unsafe { ffi::umfpack_dl_free_numeric(&mut self.numeric) };
        }
        self.factored = false;
    }
}

/// The CSC arrays of `a` as UMFPACK reads them.
fn arrays(a: &CsMat<f64>) -> (*const SsLong, *const SsLong, *const f64) {
    let ptr = a.indptr();
    let ptr = ptr.raw_storage();
    debug_assert!(a.is_csc() && ptr[0] == 0);
    (ffi::as_long(ptr), ffi::as_long(a.indices()), a.data().as_ptr())
}

impl LinearSolver for UmfpackLu {
    fn name(&self) -> &'static str {
        "umfpack-lu"
    }

    fn analyze(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        if a.rows() != a.cols() {
            return Err(Error::Solver(format!("UMFPACK: matrix is {} × {}", a.rows(), a.cols())));
        }
        self.free_numeric();
        if !self.symbolic.is_null() {
            // SAFETY: created by umfpack_dl_symbolic; set to null.
            unsafe { ffi::umfpack_dl_free_symbolic(&mut self.symbolic) };
        }
        let n = a.rows();
        let (ap, ai, ax) = arrays(a);
        let (sym, control, info) = (&mut self.symbolic, &self.control, &mut self.info);
        // SAFETY: the arrays view `a` (n + 1, nnz, nnz entries), alive and
        // only read during the call.
        let status = timed(&mut self.stats.analyze_s, || unsafe {
            ffi::umfpack_dl_symbolic(
                n as SsLong,
                n as SsLong,
                ap,
                ai,
                ax,
                sym,
                control.as_ptr(),
                info.as_mut_ptr(),
            )
        });
        if status != ffi::UMFPACK_OK {
            return Err(status_err("symbolic analysis", status));
        }
        self.n = n;
        self.wi = vec![0; n];
        self.w = vec![0.0; 5 * n];
        self.b = vec![0.0; n];
        self.stats.symbolic_analyses += 1;
        Ok(())
    }

    fn factorize(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        if self.symbolic.is_null() {
            self.analyze(a)?;
        }
        super::check_analysed_size("UMFPACK", a, self.n)?;
        self.free_numeric();
        let (ap, ai, ax) = arrays(a);
        let (sym, num, control, info) = (self.symbolic, &mut self.numeric, &self.control, &mut self.info);
        // SAFETY: as in `analyze`; `sym` is a live Symbolic object.
        let status = timed(&mut self.stats.factor_s, || unsafe {
            ffi::umfpack_dl_numeric(ap, ai, ax, sym, num, control.as_ptr(), info.as_mut_ptr())
        });
        if status != ffi::UMFPACK_OK {
            self.free_numeric();
            return Err(status_err("LU factorization", status));
        }
        let (mut lnz, mut unz, mut nr, mut nc, mut nzd) = (0, 0, 0, 0, 0);
        // SAFETY: `numeric` is a live Numeric object.
        unsafe { ffi::umfpack_dl_get_lunz(&mut lnz, &mut unz, &mut nr, &mut nc, &mut nzd, self.numeric) };
        self.stats.factor_nnz = Some((lnz + unz) as usize);
        self.a = self.refines().then(|| a.clone());
        self.stats.factorizations += 1;
        self.factored = true;
        Ok(())
    }

    fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        crate::linsolve::solve_needed(self.factored, 1)?;
        assert_eq!(rhs.len(), self.n, "UMFPACK solve: right-hand side length");
        self.b.copy_from_slice(rhs);
        // A is read only with refinement
        let (ap, ai, ax) = match &self.a {
            Some(a) => arrays(a),
            None => (ptr::null(), ptr::null(), ptr::null()),
        };
        let (num, control, info) = (self.numeric, &self.control, &mut self.info);
        let (b, wi, w) = (&self.b, &mut self.wi, &mut self.w);
        // SAFETY: x and b hold n doubles, wi n longs, w 5n doubles; `num`
        // is a live Numeric object; A's arrays are null or view `self.a`.
        let status = timed(&mut self.stats.solve_s, || unsafe {
            ffi::umfpack_dl_wsolve(
                ffi::UMFPACK_A,
                ap,
                ai,
                ax,
                rhs.as_mut_ptr(),
                b.as_ptr(),
                num,
                control.as_ptr(),
                info.as_mut_ptr(),
                wi.as_mut_ptr(),
                w.as_mut_ptr(),
            )
        });
        if status != ffi::UMFPACK_OK {
            return Err(status_err("solve", status));
        }
        self.stats.solves += 1;
        Ok(())
    }

    fn stats(&self) -> &SolverStats {
        &self.stats
    }
}

impl Drop for UmfpackLu {
    fn drop(&mut self) {
        self.free_numeric();
        if !self.symbolic.is_null() {
            // SAFETY: created by umfpack_dl_symbolic.
            unsafe { ffi::umfpack_dl_free_symbolic(&mut self.symbolic) };
        }
    }
}
