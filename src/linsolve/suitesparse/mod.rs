//! SuiteSparse backends (SPEC §2), built with the cargo feature
//! `suitesparse` against the system's SuiteSparse 5 (Debian's
//! `libsuitesparse-dev`; install OpenBLAS too, CHOLMOD is 3–6× slower with
//! the reference BLAS):
//! - [`UmfpackLu`]: UMFPACK's LU, for any square matrix;
//! - [`CholmodCholesky`]: CHOLMOD's supernodal Cholesky for SPD matrices,
//!   with native rank-k update/downdate of the factor
//!   ([`LinearSolver::updown`](crate::linsolve::LinearSolver::updown)).
//!
//! The bindings are written by hand (`ffi.rs`) for the calls used.

mod cholmod;
mod ffi;
mod umfpack;

pub use cholmod::CholmodCholesky;
pub use umfpack::UmfpackLu;

#[cfg(test)]
mod tests;

/// Runs OpenBLAS on one thread, unless the user chose a thread count
/// (`OPENBLAS_NUM_THREADS`, `OMP_NUM_THREADS`). bempd solves one system at
/// a time, and the supernodes of these factors are small: with OpenBLAS's
/// default of one thread per core, Kalthoff–Winkler full PD with CHOLMOD
/// took 39.8–40.0 s of CPU for 34.8–35.1 s wall, on one thread 31.9–34.2 s
/// for 32.0–34.3 s; UMFPACK on Kalthoff–Winkler BEM-PD 43.2 s against
/// 36.7 s of CPU for the same 33 s wall (PERFORMANCE.md §1). The call is
/// looked up at run time, so a BLAS other than OpenBLAS is left alone.
fn single_threaded_blas() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if ["OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"]
            .iter()
            .any(|v| std::env::var_os(v).is_some())
        {
            return;
        }
        ffi::openblas_set_num_threads(1);
    });
}

/// Refuses to factorize a matrix of another size than the analysed one.
fn check_analysed_size(backend: &str, a: &sprs::CsMat<f64>, n: usize) -> Result<(), crate::error::Error> {
    if a.rows() != n || a.cols() != n {
        return Err(crate::error::Error::Solver(format!(
            "{backend}: factorize a {} × {} matrix with an analysis of {n} × {n}",
            a.rows(),
            a.cols()
        )));
    }
    Ok(())
}
