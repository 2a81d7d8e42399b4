//! Bond-based peridynamics (SPEC §1.1): the lattice of a PD region, the bond
//! list with the linearized dyad stiffness, and the volume correction.

pub mod bonds;
pub mod fracture;
pub mod lattice;

pub use bonds::{volume_correction, Bonds};
pub use lattice::{LatticeAxis, PdLattice};
