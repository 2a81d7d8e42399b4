//! Outputs: atomic file writes, probe histories (CSV), the run summary
//! (JSON), VTU fields with a PVD index for ParaView, PNG plots, and the
//! Matrix Market export of M, K and K*.

pub mod atomic;
pub mod history;
pub mod mtx;
pub mod plot;
pub mod summary;
pub mod vtu;
