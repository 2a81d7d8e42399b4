//! The meshfree boundary-domain integral equation method (SPEC §1.2,
//! paper §2.2) for the uncracked regions — issue 2/5, in progress.
//!
//! Parts:
//! - [`kernels`]: the Kelvin solutions U*, T* (Eq. 16) with a reference length;
//! - [`mesh`]: rectangles discretized with straight quadratic elements,
//!   per-edge spacing, double traction slots at corners, internal nodes;
//! - [`quadrature`]: Gauss–Legendre, log-weighted Gauss, split singular
//!   rules, Telles, graded subdivision for near-singular integrals;
//! - [`matrices`]: H and G collocated at boundary and internal nodes, and
//!   the static mixed problem (patch tests);
//! - [`rim`]: the radial integration method for the inertia term (Eqs. 17–20),
//!   checked against SPEC's reference values;
//! - [`inertia`]: the inertia matrix M_B (RBF + linear interpolation of ü at
//!   all nodes, RIM over the boundary elements);
//! - [`condense`]: the condensed super-element M̄, K̄ of Eqs. 22–24, with one
//!   primary traction slot per node and the corners' secondary slots on the
//!   right-hand side.
//!
//! Wired into cases as `kind = "bem"` (rectangles; assembly in
//! [`crate::assembly`]). Still to come (issue 2/5): probes inside a region
//! by the internal-point equation or the RBF interpolation (MLS for now),
//! polygons, and the validation report.

pub mod condense;
pub mod inertia;
pub mod kernels;
pub mod matrices;
pub mod mesh;
pub mod quadrature;
pub mod rim;
