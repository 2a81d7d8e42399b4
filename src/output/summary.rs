//! `summary.json` (SPEC §3.2).

use serde::Serialize;

use crate::simulation::{Energy, StableStep};

/// Node counts by kind.
#[derive(Debug, Clone, Default, Serialize)]
pub struct NodeCounts {
    /// PD material points (real ones).
    pub pd: usize,
    /// BEM boundary nodes.
    pub bem_boundary: usize,
    /// BEM internal nodes.
    pub bem_internal: usize,
    /// Nodes shared by a BEM boundary and a PD lattice.
    pub interface: usize,
    /// All real nodes (interface nodes counted once).
    pub total: usize,
    /// Fictitious nodes of PD clamp layers (not part of the body).
    pub fictitious: usize,
}

/// Bond counts.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BondCounts {
    /// Bonds at t = 0.
    pub initial: usize,
    /// Bonds broken during the run.
    pub broken: usize,
    /// Steps taken again because they broke bonds (`fracture.recheck`).
    pub rechecks: usize,
    /// Steps with breaks after which the acceleration was evaluated afresh
    /// (a product with K and a solve with M); in the others (Newmark, bonds
    /// between free PD nodes outside the BEM regions) it was corrected at
    /// the broken bonds' DOFs.
    pub acceleration_evaluations: usize,
}

/// Solver work counters.
#[derive(Debug, Clone, Default, Serialize)]
pub struct SolverSummary {
    /// Backend and factorization kind.
    pub backend: String,
    /// Numeric factorizations.
    pub factorizations: usize,
    /// Low-rank factor updates (one per broken bond on the low-rank path,
    /// except the bonds of `break_refactored_bonds`).
    pub low_rank_updates: usize,
    /// Time in low-rank corrections, s.
    pub low_rank_s: f64,
    /// Refactorizations of K* caused by bond breaks.
    pub break_refactors: usize,
    /// Broken bonds whose change entered K* through one of those
    /// refactorizations (the step's bonds when the low-rank rule refactors
    /// instead of updating; every bond with `solver.low_rank = false`).
    pub break_refactored_bonds: usize,
    /// Symbolic analyses.
    pub symbolic_analyses: usize,
    /// Solves.
    pub solves: usize,
    /// Stored entries of the factors (the larger of K*'s and M's; for
    /// faer's block elimination the Cholesky factor, the dense block and
    /// the coupling); null for faer's LU, whose factor size faer 0.24 does
    /// not expose.
    pub factor_nnz: Option<usize>,
    /// Iterative-refinement steps per K* solve (faer LU refines when a probe
    /// solve after factorizing has a backward error above 1e-11).
    pub refinement_steps: usize,
    /// Largest backward error of those probe solves (0: not measured).
    pub probe_backward_error: f64,
}

/// Wall times, s.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timing {
    /// Reading the case and building the model.
    pub setup: f64,
    /// BEM matrices (0 without BEM regions).
    pub bem_matrices: f64,
    /// BEM matrices by stage: H and G, the inertia M_B (RIM), condensation.
    pub bem_stages: BemStages,
    /// Assembling M, K.
    pub assembly: f64,
    /// Symbolic + numeric factorization.
    pub factorization: f64,
    /// The time loop (solves, outputs excluded).
    pub stepping: f64,
    /// Everything, outputs included.
    pub total: f64,
    /// Stepping time per node per step, µs.
    pub us_per_node_step: f64,
}

/// BEM matrix time by stage, s.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BemStages {
    /// H and G.
    pub h_g: f64,
    /// M_B by the radial integration method.
    pub rim: f64,
    /// Condensation with G_bb (Eqs. 22–24).
    pub condensation: f64,
}

/// A probe in the summary.
#[derive(Debug, Clone, Serialize)]
pub struct ProbeSummary {
    /// Name.
    pub name: String,
    /// Position, m.
    pub at: [f64; 2],
    /// max_t |u(t)|, m.
    pub peak_abs_u: f64,
    /// max_t |uy(t)|, m.
    pub peak_abs_uy: f64,
}

/// Crack metrics (fracture runs, 4/5); all null otherwise.
#[derive(Debug, Clone, Default, Serialize)]
pub struct CrackSummary {
    /// s
    pub first_break_time: Option<f64>,
    /// s
    pub branch_time: Option<f64>,
    /// m
    pub branch_x: Option<f64>,
    /// m/s
    pub tip_speed_max: Option<f64>,
    /// degrees
    pub angle_deg: Option<f64>,
}

/// The whole summary.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Case name.
    pub case: String,
    /// Integrator name.
    pub integrator: String,
    /// `completed`, `diverged` or `interrupted`.
    pub status: String,
    /// What stopped the run early, if anything.
    pub message: Option<String>,
    /// Time step, s.
    pub dt: f64,
    /// Requested end time, s.
    pub t_end: f64,
    /// Steps taken.
    pub steps: usize,
    /// Simulated time reached, s.
    pub t_reached: f64,
    /// Node counts.
    pub nodes: NodeCounts,
    /// Free DOFs.
    pub dofs: usize,
    /// Bond counts.
    pub bonds: BondCounts,
    /// Solver counters.
    pub solver: SolverSummary,
    /// Wall times.
    pub timing_s: Timing,
    /// Probes.
    pub probes: Vec<ProbeSummary>,
    /// Final energies.
    pub energy: Energy,
    /// Explicit stable step estimate, when explicit.
    pub stable_step: Option<StableStep>,
    /// Crack metrics.
    pub crack: CrackSummary,
}
