//! Outputs: atomic file writes, probe histories (CSV), the run summary
//! (JSON), VTU fields with a PVD index for ParaView, and PNG plots.

pub mod atomic;
pub mod history;
pub mod plot;
pub mod summary;
pub mod vtu;
