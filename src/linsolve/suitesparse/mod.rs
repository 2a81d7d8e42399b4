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
