//! The time loop: owns the state, the factored effective matrix, the
//! workspace and the work counters. Built once per run; `run` steps to the
//! end, calling an observer after every step.

#![allow(non_snake_case)]

use std::borrow::Cow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::assembly::System;
use crate::case::{Backend, TimeSettings};
use crate::error::{Error, InputError};
use crate::integrate::{self, Damping, DampingMatrices, Integrator, MassSolver, Method, State, StepCx, Workspace};
use crate::linsolve::lowrank::LowRankSolver;
use crate::linsolve::{
    dot4 as dot, mul_into, new_solver_with, sum4, sum4_rows, LinearSolver, MatrixKind, SolverChoice, SolverStats,
};
use crate::model::Model;

/// The explicit stable step estimate `Δt < 2/ω_max`.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct StableStep {
    /// ω_max from power iteration on M⁻¹K (converges from below), rad/s.
    pub omega_max: f64,
    /// `2/ω_max` with ω_max from power iteration, s.
    pub dt_power: f64,
    /// `2/ω_bound` with the Gershgorin bound `ω² ≤ max_i Σ_j |K_ij| / m_i`
    /// (diagonal M only): a guaranteed lower bound on the stable step, s.
    pub dt_gershgorin: Option<f64>,
}

impl StableStep {
    /// The estimate used to accept or refuse a step: the power-iteration
    /// value, reduced by 1 % for the iteration's convergence from below.
    pub fn dt(&self) -> f64 {
        0.99 * self.dt_power
    }

    /// The same with Rayleigh damping: `Ω_crit(ξ)/ω_max`
    /// ([`integrate::explicit_stability_limit`]) with the damping ratio ξ of
    /// the top mode, reduced by the same 1 %. (Stiffness-proportional
    /// damping is largest there; a mass-proportional α alone barely moves
    /// the limit of the top mode.)
    pub fn dt_damped(&self, d: Damping) -> f64 {
        if d.is_zero() {
            return self.dt();
        }
        let w = self.omega_max;
        // the top mode may live in a BEM region: its β_B counts fully
        let xi = 0.5 * (d.alpha / w + (d.beta + d.beta_bem) * w);
        0.99 * integrate::explicit_stability_limit(xi) / w
    }
}

/// Estimates the stable step of the explicit schemes.
pub fn stable_step(sys: &System, mass: &mut MassSolver) -> Result<StableStep, Error> {
    let n = sys.n();
    // Start from the alternating-sign vector, close to the highest mode.
    let mut x: Vec<f64> = (0..n).map(|i| if (i / 2 + i) % 2 == 0 { 1.0 } else { -0.7 }).collect();
    let mut y = vec![0.0; n];
    let mut lambda = 0.0;
    for _ in 0..300 {
        mul_into(&sys.K, sys.symmetric, &x, &mut y);
        mass.solve_in_place(&mut y)?;
        let norm = y.iter().map(|v| v * v).sum::<f64>().sqrt();
        let xn = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm == 0.0 {
            break;
        }
        let next = norm / xn;
        let converged = (next - lambda).abs() <= 1e-6 * next;
        lambda = next;
        for (xi, yi) in x.iter_mut().zip(&y) {
            *xi = yi / norm;
        }
        if converged {
            break;
        }
    }
    let omega_max = lambda.sqrt();
    let dt_gershgorin = sys.mass_diagonal.as_ref().map(|m| {
        let mut row_sum = vec![0.0; n];
        let ptr = sys.K.indptr();
        let ptr = ptr.raw_storage();
        for j in 0..n {
            for p in ptr[j]..ptr[j + 1] {
                row_sum[sys.K.indices()[p]] += sys.K.data()[p].abs();
            }
        }
        let w2 = row_sum.iter().zip(m).map(|(s, m)| s / m).fold(0.0, f64::max);
        2.0 / w2.sqrt()
    });
    Ok(StableStep {
        omega_max,
        dt_power: 2.0 / omega_max,
        dt_gershgorin,
    })
}

/// Builds the mass solver: elementwise for a diagonal M. `few_solves`:
/// the caller solves with M a few times only (an implicit run's initial
/// acceleration), so faer's general solver takes its first applicable path
/// without timing its solves against the sparse LU's (which costs an extra
/// factorization: 0.3 s on the notched plate BEM-PD's M).
pub fn mass_solver(
    sys: &System,
    solver: impl Into<SolverChoice>,
    kind: MatrixKind,
    few_solves: bool,
) -> Result<MassSolver, Error> {
    let mut m = unfactored_mass_solver(sys, solver, kind, few_solves)?;
    if let MassSolver::Factored(s) = &mut m {
        s.factorize(&sys.M)?;
    }
    Ok(m)
}

/// [`mass_solver`] before its factorization: a `Factored` solver must be
/// factored with `sys.M` before its first solve.
fn unfactored_mass_solver(
    sys: &System,
    solver: impl Into<SolverChoice>,
    kind: MatrixKind,
    few_solves: bool,
) -> Result<MassSolver, Error> {
    let choice = solver.into();
    match &sys.mass_diagonal {
        Some(d) => {
            if let Some(i) = d.iter().position(|&m| m <= 0.0) {
                return Err(Error::Solver(format!("free DOF {i} has no mass")));
            }
            Ok(MassSolver::Diagonal(d.iter().map(|m| 1.0 / m).collect()))
        }
        None => {
            use crate::linsolve::blocks::BlockDiagonal;
            let faer = kind == MatrixKind::General && choice.resolve(kind) == Backend::Faer;
            let s: Box<dyn crate::linsolve::LinearSolver> = if faer && BlockDiagonal::fits(&sys.M) {
                // the BEM regions' blocks apart (`linsolve::blocks`)
                Box::new(BlockDiagonal::default())
            } else if faer && few_solves {
                Box::new(crate::linsolve::schur::FaerSchur::without_race())
            } else {
                new_solver_with(choice, kind)?
            };
            Ok(MassSolver::Factored(s))
        }
    }
}

/// Energies at the end of a run (J per unit thickness).
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Energy {
    /// ½ vᵀ M v, J (over all DOFs: prescribed ones with their lumped PD
    /// mass; a BEM region's mass is not lumped, and its prescribed DOFs'
    /// share is left out)
    pub kinetic: f64,
    /// ½ uᵀ K u over all DOFs, J
    pub strain: f64,
    /// ∫ Fᵀ du over all DOFs (trapezoidal in time), J: the loads' work on
    /// the free DOFs and the work done on the prescribed ones (their
    /// reactions and loads, `(K u)_p`)
    pub external_work: f64,
    /// Energy dissipated by the Rayleigh damping, ∫ vᵀ C v dt (the step's
    /// mean velocity, step by step).
    pub damping: f64,
    /// Energy the broken bonds held when they broke, `½ k_b (w·u)²`.
    pub broken_bonds: f64,
    /// Kinetic + strain energy at t = 0 (initial fields, prescribed
    /// velocities), J. The balance is `external_work = kinetic + strain +
    /// broken_bonds + damping − initial`.
    pub initial: f64,
}

/// A run's settings after CLI overrides.
#[derive(Debug, Clone)]
pub struct RunSettings {
    /// Scheme.
    pub method: Method,
    /// Time settings (dt, t_end and scheme parameters).
    pub time: TimeSettings,
    /// Linear solver backend (`Auto` is resolved per matrix when the
    /// solvers are built; [`Simulation::backend_name`] names the one used).
    pub backend: Backend,
    /// UMFPACK's iterative-refinement steps per solve.
    pub umfpack_refinement_steps: usize,
    /// Correct K* by low-rank updates when bonds break (else refactor).
    pub low_rank: bool,
    /// Rank cap of those corrections (None: the default of
    /// [`default_max_rank`]).
    pub max_rank: Option<usize>,
    /// Take a step again while it breaks new bonds (`fracture.recheck`).
    pub recheck: bool,
    /// After a step with breaks, correct the acceleration at the broken
    /// bonds' DOFs where that is exact (Newmark; bonds between free nodes
    /// whose mass is diagonal) instead of evaluating it afresh with a solve
    /// with M. On by default; off only to compare the two.
    pub local_acceleration: bool,
    /// With damping and a Newmark scheme, multiply C once a step: at the
    /// end of a step, by its mean velocity (its damping work) and the next
    /// step's damp vector together ([`Simulation::damping_products`]). On
    /// by default; off only to compare the two.
    pub fused_damping: bool,
    /// With a fused damping product and a factored M, carry products with
    /// u, v and a from step to step instead of multiplying M and C
    /// (`Tracked`): with damping confined to the BEM regions (β_B only),
    /// those of M's and K_B's dense blocks, one pass over K_B's blocks a
    /// step in place of one over M's and one over K_B's; with `C = β K`
    /// and no breakable bond, those of all of M and K, one pass over M a
    /// step in place of one over M and one over K. On by default; off only
    /// to compare.
    pub tracked_products: bool,
}

impl RunSettings {
    /// The backend with its options.
    pub fn solver(&self) -> SolverChoice {
        SolverChoice {
            backend: self.backend,
            umfpack_refinement_steps: self.umfpack_refinement_steps,
        }
    }
}

/// The default rank cap for n free DOFs: 1000, or fewer so that the n × rank
/// correction columns stay under 400 MB.
pub fn default_max_rank(n: usize) -> usize {
    (50_000_000 / n.max(1)).clamp(1, 1000)
}

/// A broken bond's free-DOF update vector (entries, count) and its K*
/// coefficient.
type BondUpdate = ([(usize, f64); 4], usize, f64);

/// Bond breaking during a run.
struct FractureState {
    /// Intact flags (the model's are the initial state).
    intact: Vec<bool>,
    /// The break check's bounds, with `intact`.
    check: crate::pd::fracture::BreakCheck,
    /// Bonds broken so far.
    broken: usize,
    /// Time of the first break, s.
    first_break: Option<f64>,
    /// Energy the broken bonds held when they broke, J.
    broken_energy: f64,
    /// Refactorizations of K* caused by breaks.
    refactors: usize,
    /// Broken bonds whose change went into one of those refactorizations
    /// instead of a rank-one update.
    refactored_bonds: usize,
    /// Displacement over all DOFs (scratch).
    u_all: Vec<f64>,
    /// Bonds broken in the last step (scratch).
    new: Vec<usize>,
    /// Steps taken again because they broke bonds (`fracture.recheck`).
    rechecks: usize,
    /// Steps with breaks whose acceleration was evaluated afresh (a product
    /// with K and a solve with M) rather than corrected at the broken bonds'
    /// DOFs ([`Simulation::break_bonds`]).
    acceleration_evaluations: usize,
    /// The step's start for re-taking it: u, v, a, external, damping and
    /// prescribed-motion work.
    saved: (Vec<f64>, Vec<f64>, Vec<f64>, f64, f64, f64),
}

/// The time loop.
pub struct Simulation<'a> {
    model: &'a Model,
    sys: Cow<'a, System>,
    settings: RunSettings,
    integrator: Box<dyn Integrator>,
    /// K* with its low-rank corrections, and its (c_M, c_K).
    kstar: Option<LowRankSolver>,
    kstar_coef: integrate::Coefs,
    fracture: Option<FractureState>,
    mass: MassSolver,
    /// False until a non-diagonal M is factored: an implicit scheme solves
    /// with M only for an acceleration evaluated afresh (at the start,
    /// unless the body starts at rest and unloaded, and after breaks away
    /// from the M-diagonal DOFs), so its M is factored at the first such
    /// solve, if any (0.1 s on the BEM-PD plates, whose runs need none).
    mass_factored: bool,
    /// Current state (read through [`Simulation::state`]: only the time
    /// loop changes it).
    state: State,
    f_n: Vec<f64>,
    f_np1: Vec<f64>,
    u_p: Vec<f64>,
    ws: Workspace,
    /// Steps taken (read through [`Simulation::step`]).
    step: usize,
    /// Total number of steps.
    pub n_steps: usize,
    external_work: f64,
    /// The rows where F can be nonzero, where they are under half of
    /// them: the work increment `Δuᵀ F̄` is summed over them alone (the
    /// cantilevers' end load is on 10 of 152 rows; `sum4_rows`, the bits
    /// of the sum over all).
    load_rows: Option<Vec<usize>>,
    /// Time spent factorizing K* (and M), s.
    pub factor_s: f64,
    /// The explicit stable step, when the scheme is explicit.
    pub stable: Option<StableStep>,
    /// Displacements beyond this bound (10 body sizes) count as divergence, m.
    divergence_limit: f64,
    /// Every prescribed displacement is zero at all times (no `K_fp u_p` term).
    homogeneous_dirichlet: bool,
    /// Rayleigh damping of the run.
    damping: Damping,
    /// ∫ vᵀ C v dt so far (midpoint velocity per step), J.
    damping_work: f64,
    /// v_n during a step with damping.
    v_prev: Vec<f64>,
    /// The damping product handed from one step to the next (None: each
    /// step multiplies C itself, and its damping work separately).
    fused: Option<FusedDamping>,
    /// Products with C so far ([`Simulation::damping_products`]).
    n_damping_products: usize,
    /// The dense blocks' products carried from step to step (None: the
    /// steps multiply M and C).
    tracked: Option<Tracked>,
    /// Bookkeeping of prescribed motion (None when homogeneous).
    driven: Option<Driven>,
    /// Kinetic + strain energy at t = 0, J.
    initial_energy: f64,
}

/// The product `C damp` of the next step, multiplied at the end of the last
/// one together with its damping work ([`Simulation::fused_damping_products`]).
struct FusedDamping {
    /// The scheme's damp coefficients ([`Integrator::damp_coefficients`]).
    coefs: [f64; 3],
    /// The next step's damp vector (scratch).
    damp: Vec<f64>,
    /// `C damp`.
    product: Vec<f64>,
    /// The step count at which the product was made from the state and K
    /// then (after that step's breaks). It serves the step that starts at
    /// that count, once: each step takes it at its start, so a step taken
    /// again (`fracture.recheck`: state and count set back, K changed)
    /// finds none and multiplies C itself.
    made_at: Option<usize>,
}

/// `M_d u`, `M_d v`, `M_d a` and `K_B u`, `K_B v`, `K_B a` of the state,
/// `M_d` the dense blocks of M (the BEM regions' inertia), carried from
/// step to step of a Newmark run whose damping is `C = β_B K_B`; or, where
/// the damping is `C = β K` and K cannot change (no breakable bonds, its
/// row-major copy `K_rows` in place), `M u`, `M v`, `M a`, `K u`, `K v`,
/// `K a` over all DOFs (`whole`: the coupled cantilevers), where a step
/// makes one pass over M and takes `K u` from `c_K K u = r − c_M M u` on
/// every row (M's dense BEM block and diagonal are fewer entries than K's
/// BEM block and bond rows; the other way round, `M u` from a pass over K,
/// the two-subdomain cantilever drifted from the multiplied run 2.5× as
/// fast: 3.9e-11 against 1.6e-11 of the peak over its 10 000 steps).
///
/// Newmark's `a_{n+1}` and `v_{n+1}` are linear in `u_{n+1}` and the step's
/// start (`Integrator::newmark_parameters`), so any product `X a_{n+1}`,
/// `X v_{n+1}` follows from `X u_{n+1}` and the products at the start, by
/// the same formulas. `K_B u_{n+1}` is one pass over K_B's blocks. `M_d
/// u_{n+1}` needs none: the step solved `K* u_{n+1} = r` with `K* = c_M M +
/// c_K K + c_B K_B`, so on M_d's rows `c_M M_d u = r − c_M M_r u − c_K (K_B
/// u + K_x u) − c_B K_B u`, where `M_r` is the rest of M (sparse) and `K_x
/// = K − K_B` on those rows (the bonds of the interface nodes, a few
/// entries). With them a step's mass term `M_d (c0 u + c1 v + c2 a)`, its
/// `C damp` and its damping work `v̄ᵀ C v̄` take no other product: one pass
/// over K_B's blocks a step in place of one over M's and one over K_B's.
/// The identity holds to the solve's backward error, which the componentwise
/// probe bounds (~1e-15 of `|K*| |u|`); the products drift from direct ones
/// by round-off only (test `carried_block_products_give_the_history_of_multiplied_ones`).
struct Tracked {
    /// Newmark's γ, β and Δt, and K*'s coefficients.
    gamma: f64,
    beta: f64,
    h: f64,
    coef: integrate::Coefs,
    /// The products are of all of M and K (`C = β K`), not of their dense
    /// blocks (`C = β_B K_B`).
    whole: bool,
    /// The damping's factor: C is this times the carried products' matrix.
    damping_factor: f64,
    /// True on M_d's rows (on every row when `whole`).
    on_block: Vec<bool>,
    /// `[M_d u, M_d v, M_d a, K_B u, K_B v, K_B a]` over all DOFs (zero off
    /// the blocks' rows).
    x: [Vec<f64>; 6],
    /// `K_B v` at the start of the step (for its mean velocity's product).
    kv_start: Vec<f64>,
    /// The entries of `K − K_B` in M_d's rows: (row, column, value), and
    /// their positions in the values of K and K_B (which share one
    /// pattern), increasing: a break refreshes the values it changed
    /// ([`Tracked::bond_broken`]). Held apart, a step reads them as one
    /// stream where reading them out of K's values was a cache miss each.
    rest: Vec<(u32, u32, f64)>,
    rest_pos: Vec<usize>,
    /// The right-hand side of the step's solve.
    rhs: Vec<f64>,
    /// The step's `M_d (c0 u + c1 v + c2 a)`.
    mass_product: Vec<f64>,
    /// Scratch.
    scratch: [Vec<f64>; 2],
    /// The products at the start of a step, for `fracture.recheck`.
    saved: [Vec<f64>; 6],
}

impl Tracked {
    /// Where the run qualifies: a Newmark scheme with a fused damping
    /// product and a factored M, with damping `β_B K_B` alone and dense
    /// blocks in M, or `β K` alone and a K that no break can change
    /// (`breakable` false) with a row-major copy.
    fn new(
        sys: &System,
        integrator: &dyn Integrator,
        coef: integrate::Coefs,
        damping: Damping,
        h: f64,
        breakable: bool,
    ) -> Option<Self> {
        let (gamma, beta) = integrator.newmark_parameters()?;
        if damping.alpha != 0.0 || sys.mass_diagonal.is_some() {
            return None;
        }
        let n = sys.n();
        let zeros = || vec![0.0; n];
        let carried = |whole, damping_factor, on_block, rest, rest_pos| Self {
            gamma,
            beta,
            h,
            coef,
            whole,
            damping_factor,
            on_block,
            x: std::array::from_fn(|_| zeros()),
            kv_start: zeros(),
            rest,
            rest_pos,
            rhs: zeros(),
            mass_product: zeros(),
            scratch: std::array::from_fn(|_| zeros()),
            saved: std::array::from_fn(|_| zeros()),
        };
        if damping.beta != 0.0 && damping.beta_bem == 0.0 && !breakable && sys.K_rows.is_some() {
            return Some(carried(true, damping.beta, vec![true; n], Vec::new(), Vec::new()));
        }
        let kbem = sys.K_bem.as_ref()?;
        sys.K_bem_rows.as_ref()?;
        if damping.beta != 0.0 || damping.beta_bem == 0.0 {
            return None;
        }
        let mut on_block = vec![false; n];
        for d in sys.M_rows.dense_dofs() {
            on_block[d] = true;
        }
        let (k, b) = (sys.K.data(), kbem.data());
        let same_pattern = sys.K.indptr() == kbem.indptr() && sys.K.indices() == kbem.indices();
        if !on_block.contains(&true) || !same_pattern || sys.K.storage() != kbem.storage() {
            return None;
        }
        let (rest, rest_pos) = sys
            .K
            .iter()
            .enumerate()
            .filter(|&(pos, (_, (r, _)))| on_block[r] && k[pos] != b[pos])
            .map(|(pos, (_, (r, c)))| ((r as u32, c as u32, k[pos] - b[pos]), pos))
            .unzip();
        Some(carried(false, damping.beta_bem, on_block, rest, rest_pos))
    }

    /// The stiffness rows the products are of: K's or K_B's.
    fn rows<'s>(&self, sys: &'s System) -> &'s crate::linsolve::Rows {
        let rows = if self.whole { &sys.K_rows } else { &sys.K_bem_rows };
        rows.as_ref().expect("Tracked::new checked")
    }

    /// The products of the state by multiplication: all six (`all`), or
    /// those of a alone (after an acceleration evaluated afresh).
    fn multiply(&mut self, sys: &System, s: &State, all: bool) {
        let kb = self.rows(sys);
        for (k, v) in [&s.u, &s.v, &s.a].into_iter().enumerate() {
            if all || k == 2 {
                if self.whole {
                    sys.M_rows.mul_into(v, &mut self.x[k]);
                } else {
                    self.x[k].fill(0.0);
                    sys.M_rows.mul_acc_dense(1.0, v, &mut self.x[k]);
                }
                self.x[3 + k].fill(0.0);
                kb.mul_acc(1.0, v, &mut self.x[3 + k]);
            }
        }
    }

    /// The step's `M_d (c0 u + c1 v + c2 a)` into `mass_product`.
    fn prepare(&mut self) {
        let [c0, c1, c2] = integrate::newmark_coefficients(self.beta, self.h);
        let [mu, mv, ma, ..] = &self.x;
        for (((p, u), v), a) in self.mass_product.iter_mut().zip(mu).zip(mv).zip(ma) {
            *p = c0 * u + c1 * v + c2 * a;
        }
    }

    /// After the step solved `K* u = rhs` (with K as it was then, before the
    /// step's breaks): the products of the new state.
    #[inline(always)]
    fn advance(&mut self, sys: &System, u: &[f64]) {
        let integrate::Coefs { m, k, kb: cb } = self.coef;
        self.kv_start.copy_from_slice(&self.x[4]);
        let kb = self.rows(sys);
        let [ku, mr] = &mut self.scratch;
        let t = &mut self.rhs;
        if self.whole {
            // c_K K u = r − c_M M u on every row (no K_B term: β_B = 0)
            debug_assert!(cb == 0.0 && self.rest.is_empty());
            sys.M_rows.mul_into(u, mr);
            for ((t, ku), mu) in t.iter_mut().zip(ku.iter_mut()).zip(mr.iter()) {
                *ku = (*t - m * mu) / k;
                *t = *mu;
            }
        } else {
            ku.fill(0.0);
            kb.mul_acc(1.0, u, ku);
            mr.fill(0.0);
            sys.M_rows.mul_acc_rows(1.0, u, mr);
            // c_M M_d u = r − c_M M_r u − c_K K_x u − (c_K + c_B) K_B u on M_d's rows
            for &(row, col, v) in &self.rest {
                t[row as usize] -= k * v * u[col as usize];
            }
            for (((t, &on), mr), ku) in t.iter_mut().zip(&self.on_block).zip(mr.iter()).zip(ku.iter()) {
                *t = if on { (*t - m * mr - (k + cb) * ku) / m } else { 0.0 };
            }
        }
        let c = integrate::newmark_coefficients(self.beta, self.h);
        let (g, h) = (self.gamma, self.h);
        let [mu, mv, ma, kuu, kv, ka] = &mut self.x;
        newmark_products([mu, mv, ma], t, c, g, h);
        newmark_products([kuu, kv, ka], ku, c, g, h);
    }

    /// After bond b left K: the entries of `K − K_B` it changed (its
    /// slots in K, `System::bond_slots`), read again.
    fn bond_broken(&mut self, sys: &System, b: usize) {
        let (kval, kbem) = (sys.K.data(), sys.K_bem.as_ref().expect("Tracked::new checked").data());
        for &s in &sys.bond_slots[b] {
            if let Ok(e) = self.rest_pos.binary_search(&(s as usize)) {
                self.rest[e].2 = kval[s as usize] - kbem[s as usize];
            }
        }
    }

    fn save(&mut self) {
        for (s, x) in self.saved.iter_mut().zip(&self.x) {
            s.copy_from_slice(x);
        }
    }

    fn restore(&mut self) {
        for (x, s) in self.x.iter_mut().zip(&self.saved) {
            x.copy_from_slice(s);
        }
    }
}

/// `[X u, X v, X a]` of the state after a Newmark step that solved `u_new`,
/// from those at its start, by the step's own formulas
/// (`Integrator::newmark_parameters`): `X a' = c0 (X u_new − X u) − c1 X v −
/// c2 X a`, `X v' = X v + Δt ((1 − γ) X a + γ X a')`.
#[inline(always)]
fn newmark_products(x: [&mut Vec<f64>; 3], xu_new: &[f64], [c0, c1, c2]: [f64; 3], gamma: f64, h: f64) {
    let [xu, xv, xa] = x;
    // zipped slices, so that the loop vectorizes
    for (((&un, u), v), a) in xu_new.iter().zip(xu.iter_mut()).zip(xv.iter_mut()).zip(xa.iter_mut()) {
        let a_new = c0 * (un - *u) - c1 * *v - c2 * *a;
        *v += h * ((1.0 - gamma) * *a + gamma * a_new);
        *a = a_new;
        *u = un;
    }
}

/// The energy of prescribed motion. The solved free system sees the
/// prescribed DOFs only through the load `−K_fp u_p(t)`: its work and the
/// free block's `½ u_fᵀ K_ff u_f` are those of a body held by springs to
/// the prescribed points, not the body's (on Kalthoff–Winkler they were 5–30
/// times its kinetic energy). This adds the prescribed DOFs' share: the work
/// `∫ (K u)_p · du_p` done on them, `∫ (K_fp u_p) · du_f` (the load term
/// taken out again), both trapezoidal like the loads' work, and their
/// strain and kinetic energy.
struct Driven {
    /// `u_p` and `(K u)_p` at the step's start and end.
    up: [Vec<f64>; 2],
    force: [Vec<f64>; 2],
    /// Displacement over all DOFs (scratch).
    u_all: Vec<f64>,
    /// Work done so far, J.
    work: f64,
}

impl Driven {
    /// `u_p(t)` into `up[k]` and `(K u)_p` at (`u_free`, t) into `force[k]`.
    fn evaluate(&mut self, model: &Model, sys: &System, u_free: &[f64], t: f64, k: usize) {
        model.expand_into(u_free, t, &mut self.u_all);
        for (slot, p) in self.up[k].iter_mut().zip(&model.dofs.prescribed) {
            *slot = self.u_all[p.dof];
        }
        let f = &mut self.force[k];
        f.fill(0.0);
        for &(p, g, v) in &sys.K_p {
            f[p] += v * self.u_all[g];
        }
    }

    /// The step's work from the states at its start (`up[0]`, `force[0]`,
    /// `u0`) and end (`[1]`, `u1`).
    fn step_work(&self, sys: &System, u0: &[f64], u1: &[f64]) -> f64 {
        let mut w = 0.0;
        for k in 0..self.up[0].len() {
            w += 0.5 * (self.force[0][k] + self.force[1][k]) * (self.up[1][k] - self.up[0][k]);
        }
        for &(r, p, v) in &sys.K_fp {
            w += v * 0.5 * (self.up[0][p] + self.up[1][p]) * (u1[r] - u0[r]);
        }
        w
    }
}

impl<'a> Simulation<'a> {
    /// Prepares a run: checks the explicit step, factors K* once, computes
    /// the initial acceleration `a0 = M⁻¹(F0 − K u0)`.
    pub fn new(model: &'a Model, sys: &'a System, settings: RunSettings) -> Result<Self, Error> {
        Self::with_system(model, Cow::Borrowed(sys), settings)
    }

    /// [`new`](Self::new) with the system borrowed or handed over: a run
    /// that breaks bonds changes K, so it copies a borrowed system and
    /// works on an owned one in place (the copy was 57 MB, 15 % of the
    /// page faults, on Kalthoff–Winkler at 2 mm).
    pub fn with_system(model: &'a Model, system: Cow<'a, System>, settings: RunSettings) -> Result<Self, Error> {
        let t0 = Instant::now();
        let sys: &System = &system;
        let n = sys.n();
        let dt = settings.time.dt;
        let n_steps = (settings.time.t_end / dt - 1e-9).ceil() as usize;
        let kind = sys.kind();
        let explicit = settings.method.is_explicit();
        // an explicit scheme solves with M every step: factored now
        let mut mass = if explicit {
            mass_solver(sys, settings.solver(), kind, false)?
        } else {
            unfactored_mass_solver(sys, settings.solver(), kind, true)?
        };
        let integrator = integrate::build(settings.method, &settings.time, n);
        let damping = Damping::of(&settings.time);
        let mut stable = None;
        if settings.method.is_explicit() {
            let st = stable_step(sys, &mut mass)?;
            if dt > st.dt_damped(damping) && !settings.time.force {
                return Err(InputError::new(
                    "time.dt",
                    format!(
                        "{dt:e} s exceeds the stable step {:.4e} s of {} (2/ω_max, ω_max = {:.4e} rad/s); use a smaller dt or --force",
                        st.dt_damped(damping),
                        settings.method,
                        st.omega_max
                    ),
                )
                .into());
            }
            stable = Some(st);
        }
        let breakable = model.bonds.breakable();
        let kstar_coef = integrator.effective_matrix(dt).unwrap_or_default();
        let kstar = match integrator.effective_matrix(dt) {
            Some(c) => {
                let max_rank = settings.max_rank.unwrap_or_else(|| default_max_rank(n));
                let choice = settings.solver().resolved(kind);
                let mut s = LowRankSolver::new(new_solver_with(choice, kind)?, n, max_rank);
                // only breaks ask what a solve costs (the refactor rule)
                s.time_solves(breakable);
                s.factorize(&sys.combination(c))?;
                Some(s)
            }
            None => None,
        };
        let fracture = breakable.then(|| FractureState {
            intact: model.bonds.intact.clone(),
            check: crate::pd::fracture::BreakCheck::new(&model.bonds, &model.bonds.intact),
            broken: 0,
            first_break: None,
            broken_energy: 0.0,
            refactors: 0,
            refactored_bonds: 0,
            u_all: vec![0.0; model.n_dofs()],
            new: Vec::new(),
            rechecks: 0,
            acceleration_evaluations: 0,
            saved: Default::default(),
        });
        // a run that breaks bonds changes K: it works on its own copy
        let sys = if breakable {
            Cow::Owned(system.into_owned())
        } else {
            system
        };
        let u: Vec<f64> = model.dofs.global_of.iter().map(|&g| model.u0[g]).collect();
        let v: Vec<f64> = model.dofs.global_of.iter().map(|&g| model.v0[g]).collect();
        let load_rows = Some(sys.load_rows(!model.homogeneous_dirichlet())).filter(|r| 2 * r.len() < n);
        let mut sim = Self {
            model,
            sys,
            integrator,
            kstar,
            kstar_coef,
            fracture,
            mass,
            mass_factored: explicit,
            state: State {
                t: 0.0,
                u,
                v,
                a: vec![0.0; n],
            },
            f_n: vec![0.0; n],
            f_np1: vec![0.0; n],
            u_p: vec![0.0; model.dofs.prescribed.len()],
            ws: Workspace::new(n),
            step: 0,
            n_steps,
            external_work: 0.0,
            load_rows,
            factor_s: 0.0,
            stable,
            settings,
            divergence_limit: 10.0 * body_diameter(model),
            homogeneous_dirichlet: model.homogeneous_dirichlet(),
            damping,
            damping_work: 0.0,
            v_prev: if damping.is_zero() { Vec::new() } else { vec![0.0; n] },
            fused: None,
            n_damping_products: 0,
            tracked: None,
            driven: (!model.homogeneous_dirichlet()).then(|| {
                let np = model.dofs.prescribed.len();
                Driven {
                    up: [vec![0.0; np], vec![0.0; np]],
                    force: [vec![0.0; np], vec![0.0; np]],
                    u_all: vec![0.0; model.n_dofs()],
                    work: 0.0,
                }
            }),
            initial_energy: 0.0,
        };
        if sim.settings.fused_damping && !damping.is_zero() {
            sim.fused = sim.integrator.damp_coefficients(dt).map(|coefs| FusedDamping {
                coefs,
                damp: vec![0.0; n],
                product: vec![0.0; n],
                made_at: None,
            });
        }
        if sim.settings.tracked_products && sim.fused.is_some() {
            let breakable = sim.fracture.is_some();
            sim.tracked = Tracked::new(&sim.sys, &*sim.integrator, kstar_coef, damping, dt, breakable);
        }
        sim.load_at(0.0, true);
        sim.update_acceleration()?;
        if let Some(t) = &mut sim.tracked {
            t.multiply(&sim.sys, &sim.state, true);
        }
        let e = sim.energy();
        sim.initial_energy = e.kinetic + e.strain;
        sim.factor_s = t0.elapsed().as_secs_f64();
        Ok(sim)
    }

    /// Fills `f_n` (`current`) or `f_np1` with F(t).
    #[inline(always)]
    fn load_at(&mut self, t: f64, current: bool) {
        let model = self.model;
        let u_p = if self.homogeneous_dirichlet {
            None
        } else {
            for (k, p) in model.dofs.prescribed.iter().enumerate() {
                self.u_p[k] = model.prescribed_value(p, t);
            }
            Some(self.u_p.as_slice())
        };
        let out = if current { &mut self.f_n } else { &mut self.f_np1 };
        self.sys.load_into(|k| model.time_fns[k].value(t), u_p, out);
    }

    /// The current state: displacement, velocity and acceleration on the
    /// free DOFs at the time reached.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Steps taken.
    pub fn step(&self) -> usize {
        self.step
    }

    /// Time of step k.
    pub fn time_of(&self, k: usize) -> f64 {
        k as f64 * self.settings.time.dt
    }

    /// Advances one step. With `fracture.recheck`, a step that breaks bonds
    /// is taken again from its start without them, until it breaks none
    /// (at most [`crate::case::MAX_RECHECKS`] times).
    pub fn advance(&mut self) -> Result<(), Error> {
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features the function is compiled for
            return unsafe { self.advance_avx2() };
        }
        self.advance_any()
    }

    /// [`advance`](Self::advance) compiled for AVX2 and FMA, with the
    /// step's vector loops inlined into it (Rust fuses no multiply-add, so
    /// both builds give the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn advance_avx2(&mut self) -> Result<(), Error> {
        self.advance_any()
    }

    #[inline(always)]
    fn advance_any(&mut self) -> Result<(), Error> {
        let recheck = self.settings.recheck && self.fracture.is_some();
        if recheck {
            self.save_step_start();
        }
        for retake in 0..=crate::case::MAX_RECHECKS {
            let broke = self.advance_once()?;
            if !recheck || !broke || retake == crate::case::MAX_RECHECKS {
                break;
            }
            self.retake_step()?;
        }
        Ok(())
    }

    /// Remembers the step's start (state, work counters, the scheme's
    /// history).
    fn save_step_start(&mut self) {
        let fr = self.fracture.as_mut().expect("recheck runs with fracture");
        let s = &self.state;
        fr.saved.0.clone_from(&s.u);
        fr.saved.1.clone_from(&s.v);
        fr.saved.2.clone_from(&s.a);
        fr.saved.3 = self.external_work;
        fr.saved.4 = self.damping_work;
        fr.saved.5 = self.driven.as_ref().map_or(0.0, |d| d.work);
        self.integrator.save();
        if let Some(t) = &mut self.tracked {
            t.save();
        }
    }

    /// Undoes the step just taken, keeping the bonds it broke broken: back
    /// to the saved start, whose strain energy loses those bonds' share at
    /// that state (booked as broken-bond energy instead of the share at the
    /// end of the step) and whose acceleration is re-evaluated without
    /// them, as after any break.
    fn retake_step(&mut self) -> Result<(), Error> {
        let model = self.model;
        let fr = self.fracture.as_mut().expect("recheck runs with fracture");
        fr.rechecks += 1;
        let energy =
            |u_all: &[f64], bonds: &[usize]| -> f64 { bonds.iter().map(|&b| model.bonds.energy(b, u_all)).sum() };
        fr.broken_energy -= energy(&fr.u_all, &fr.new);
        let s = &mut self.state;
        s.u.copy_from_slice(&fr.saved.0);
        s.v.copy_from_slice(&fr.saved.1);
        s.a.copy_from_slice(&fr.saved.2);
        self.external_work = fr.saved.3;
        self.damping_work = fr.saved.4;
        if let Some(d) = &mut self.driven {
            d.work = fr.saved.5;
        }
        self.integrator.restore();
        if let Some(t) = &mut self.tracked {
            t.restore();
        }
        self.step -= 1;
        s.t = self.step as f64 * self.settings.time.dt;
        std::mem::swap(&mut self.f_n, &mut self.f_np1);
        model.expand_into(&s.u, s.t, &mut fr.u_all);
        fr.broken_energy += energy(&fr.u_all, &fr.new);
        self.update_acceleration()
    }

    /// `a ← M⁻¹ (f_n − K u − C v)` for the current state: after K changed
    /// (broken bonds) or at the start, so that (u, v, a) are consistent.
    /// The carried products of a follow it.
    fn update_acceleration(&mut self) -> Result<(), Error> {
        let zero = |x: &[f64]| x.iter().all(|&v| v == 0.0);
        if zero(&self.f_n) && zero(&self.state.u) && zero(&self.state.v) {
            // at rest and unloaded: M⁻¹ 0, without factoring M (the solve
            // gives these zeros, some of them −0)
            self.state.a.fill(0.0);
        } else {
            if !self.mass_factored {
                if let MassSolver::Factored(m) = &mut self.mass {
                    m.factorize(&self.sys.M)?;
                }
                self.mass_factored = true;
            }
            let s = &mut self.state;
            integrate::damped_acceleration_into(
                &mut self.mass,
                &self.sys.K,
                self.sys.K_rows.as_ref(),
                self.sys.K_bem_rows.as_ref(),
                self.sys.symmetric,
                self.damping,
                &self.f_n,
                &s.u,
                &s.v,
                &mut self.ws.tmp,
                &mut s.a,
            )?;
        }
        if let Some(t) = &mut self.tracked {
            t.multiply(&self.sys, &self.state, false);
        }
        Ok(())
    }

    /// One step and its bond check; true when bonds broke.
    #[inline(always)]
    fn advance_once(&mut self) -> Result<bool, Error> {
        let t_next = self.time_of(self.step + 1);
        self.load_at(t_next, false);
        // u_n for the work increment, v_n for the damping's
        self.ws.tmp2.copy_from_slice(&self.state.u);
        if !self.damping.is_zero() {
            self.v_prev.copy_from_slice(&self.state.v);
        }
        if let Some(d) = &mut self.driven {
            d.evaluate(self.model, &self.sys, &self.state.u, self.state.t, 0);
        }
        let step = self.step;
        let product = self
            .fused
            .as_mut()
            .and_then(|f| (f.made_at.take() == Some(step)).then_some(&f.product[..]));
        let (mass_product, kept_rhs) = match self.tracked.as_mut() {
            Some(t) => {
                t.prepare();
                let p = &t.mass_product[..];
                let p = if t.whole {
                    integrate::MassProduct::Whole(p)
                } else {
                    integrate::MassProduct::Blocks(p)
                };
                (Some(p), Some(&mut t.rhs[..]))
            }
            None => (None, None),
        };
        {
            let mut cx = StepCx {
                M: &self.sys.M_rows,
                K: &self.sys.K,
                K_rows: self.sys.K_rows.as_ref(),
                K_bem: self.sys.K_bem_rows.as_ref(),
                symmetric: self.sys.symmetric,
                kstar: self.kstar.as_mut().map(|k| k as &mut (dyn LinearSolver + 'static)),
                mass: &mut self.mass,
                dt: self.settings.time.dt,
                damping: self.damping,
                f_n: &self.f_n,
                f_np1: &self.f_np1,
                damping_product: product,
                n_damping_products: 0,
                mass_product,
                kept_rhs,
                ws: &mut self.ws,
            };
            self.integrator.step(&mut cx, &mut self.state)?;
            self.n_damping_products += cx.n_damping_products;
        }
        if let Some(t) = &mut self.tracked {
            // with K as the step solved with it, before its breaks
            t.advance(&self.sys, &self.state.u);
        }
        self.state.t = t_next;
        let n = self.state.u.len();
        let (f0, f1, u1, u0) = (&self.f_n[..n], &self.f_np1[..n], &self.state.u[..n], &self.ws.tmp2[..n]);
        let work = |i: usize| 0.5 * (f0[i] + f1[i]) * (u1[i] - u0[i]);
        self.external_work += match &self.load_rows {
            Some(rows) => sum4_rows(n, rows, work),
            None => sum4(n, work),
        };
        if let Some(d) = &mut self.driven {
            d.evaluate(self.model, &self.sys, &self.state.u, t_next, 1);
            d.work += d.step_work(&self.sys, &self.ws.tmp2, &self.state.u);
        }
        if !self.damping.is_zero() && self.fused.is_none() {
            self.damping_work += self.settings.time.dt * self.damping_power_mid();
        }
        std::mem::swap(&mut self.f_n, &mut self.f_np1);
        self.step += 1;
        self.check_divergence()?;
        let broke = self.break_bonds()?;
        self.fused_damping_products();
        Ok(broke)
    }

    /// The end of a step with a fused damping product, after the step's
    /// breaks (the state and K are final): one pass over C's matrices gives
    /// `C v̄` with the step's mean velocity `v̄ = (v_n + v_{n+1})/2`, for its
    /// damping work `Δt v̄ᵀ C v̄`, and `C damp` with the next step's damp
    /// vector, which that step adds instead of multiplying (uses `ws.tmp`
    /// and `ws.damp`). The breaks left v alone but took `β k_b w wᵀ` out of
    /// C (β K); the step was taken with those bonds, so their share
    /// `β k_b (wᵀ v̄)²` is added back: the work is that of the unfused order,
    /// which multiplies before the breaks.
    #[inline(always)]
    fn fused_damping_products(&mut self) {
        let Some(fd) = self.fused.as_mut() else {
            return;
        };
        let mut power = if let Some(t) = &self.tracked {
            // C = β_B K_B (or β K): both products from the carried ones, in
            // one pass with v̄ and the power v̄ᵀ C v̄ (summed in the order of
            // `dot`)
            let bb = t.damping_factor;
            let [d0, d1, d2] = fd.coefs;
            let [_, _, _, ku, kv, ka] = &t.x;
            let v = self.ws.damp.iter_mut().zip(self.v_prev.iter().zip(&self.state.v));
            let carried = ku.iter().zip(kv).zip(ka);
            for ((m, (a, b)), (p, ((ku, kv), ka))) in v.zip(fd.product.iter_mut().zip(carried)) {
                *m = 0.5 * (a + b);
                *p = bb * (d0 * ku + d1 * kv + d2 * ka);
            }
            let n = kv.len();
            let (ks, kv, m) = (&t.kv_start[..n], &kv[..n], &self.ws.damp[..n]);
            sum4(n, |i| 0.5 * bb * (ks[i] + kv[i]) * m[i])
        } else {
            for ((m, a), b) in self.ws.damp.iter_mut().zip(&self.v_prev).zip(&self.state.v) {
                *m = 0.5 * (a + b);
            }
            integrate::damp_vector_into(fd.coefs, &self.state, &mut fd.damp);
            self.ws.tmp.fill(0.0);
            fd.product.fill(0.0);
            damping_matrices(&self.sys, &self.mass, self.damping)
                .mul_acc2([&self.ws.damp, &fd.damp], [&mut self.ws.tmp, &mut fd.product]);
            dot(&self.ws.tmp, &self.ws.damp)
        };
        fd.made_at = Some(self.step);
        self.n_damping_products += 1;
        if let (Some(fr), true) = (&self.fracture, self.damping.beta != 0.0) {
            let v = &self.ws.damp;
            for &b in &fr.new {
                let (w, n) = self.sys.bond_update_vector(self.model, b);
                let wv: f64 = w[..n].iter().map(|&(d, e)| e * v[d]).sum();
                power += self.damping.beta * self.model.bonds.stiffness[b] * wv * wv;
            }
        }
        self.damping_work += self.settings.time.dt * power;
    }

    /// Breaks the bonds whose stretch has reached s0 in the new state (SPEC
    /// §1.1): their stiffness leaves K, and K* gets one rank-one correction
    /// each (or is refactored instead, with `low_rank = false` or when the
    /// corrections would cost more than a factorization,
    /// `LowRankSolver::wants_refactor`). The new
    /// stiffness acts from the next step on: the state's acceleration is
    /// re-evaluated with it (one mass solve per step with a break). Bonds
    /// are checked once per step; a bond that reaches s0 only through the
    /// redistribution of the broken ones' forces breaks at a later step.
    fn break_bonds(&mut self) -> Result<bool, Error> {
        let Some(fr) = self.fracture.as_mut() else {
            return Ok(false);
        };
        let model = self.model;
        model.expand_into(&self.state.u, self.state.t, &mut fr.u_all);
        fr.check.newly_broken(&model.bonds, &fr.intact, &fr.u_all, &mut fr.new);
        if fr.new.is_empty() {
            return Ok(false);
        }
        fr.first_break.get_or_insert(self.state.t);
        let sys = self.sys.to_mut();
        let ck = self.kstar_coef.k;
        let mut updates: Vec<BondUpdate> = Vec::with_capacity(fr.new.len());
        // Bond b leaves K as `K − k_b w wᵀ`, so `M a = F − K u − C v` gains
        // `k_b w (wᵀ (u + β v))` (β the Rayleigh factor of K; K_B keeps its
        // bonds). Where every DOF of w is free and M-diagonal and the end
        // state is balanced, that is the whole change of a.
        let mut local = self.settings.local_acceleration && self.integrator.balanced_at_step_end();
        for &b in &fr.new {
            fr.intact[b] = false;
            fr.check.broken(b);
            fr.broken += 1;
            fr.broken_energy += model.bonds.energy(b, &fr.u_all);
            sys.break_bond(model, b);
            if let Some(t) = &mut self.tracked {
                t.bond_broken(sys, b);
            }
            let (w, n) = sys.bond_update_vector(model, b);
            if n > 0 {
                updates.push((w, n, ck * model.bonds.stiffness[b]));
            }
            local &= n == 4 && w.iter().all(|&(d, _)| sys.mass_inverse_columns[d] != 0.0);
        }
        if let Some(k) = self.kstar.as_mut() {
            if !self.settings.low_rank || k.wants_refactor(updates.len()) {
                k.factorize(&sys.combination(self.kstar_coef))?;
                fr.refactors += 1;
                fr.refactored_bonds += updates.len();
            } else {
                // the step's bonds together: one solve with all their columns
                let terms: Vec<(&[(usize, f64)], f64)> = updates.iter().map(|(w, n, d)| (&w[..*n], *d)).collect();
                k.add_rank_ones(&terms)?;
            }
        }
        // A broken bond carries no force from now on: the acceleration of
        // the current state is corrected (or re-evaluated) with the new K,
        // so the next step starts from a consistent (u, v, a) (f_n holds the
        // current load).
        if local {
            debug_assert_eq!(updates.len(), fr.new.len());
            let (s, beta) = (&mut self.state, self.damping.beta);
            for (&b, (w, _, _)) in fr.new.iter().zip(&updates) {
                let ext: f64 = w.iter().map(|&(d, e)| e * (s.u[d] + beta * s.v[d])).sum();
                let force = model.bonds.stiffness[b] * ext;
                for &(d, e) in w {
                    s.a[d] += force * e * self.sys.mass_inverse_columns[d];
                    // off M_d's and K_B's blocks: their products of a stay
                    debug_assert!(self.tracked.as_ref().is_none_or(|t| !t.on_block[d]));
                }
            }
        } else {
            fr.acceleration_evaluations += 1;
            self.update_acceleration()?;
        }
        Ok(true)
    }

    /// Steps with breaks whose acceleration was evaluated afresh, with a
    /// product with K and a solve with M (0 without fracture); the other
    /// steps with breaks corrected it at the broken bonds' DOFs.
    pub fn acceleration_evaluations(&self) -> usize {
        self.fracture.as_ref().map_or(0, |f| f.acceleration_evaluations)
    }

    /// Steps taken again because they broke bonds (`fracture.recheck`).
    pub fn rechecks(&self) -> usize {
        self.fracture.as_ref().map_or(0, |f| f.rechecks)
    }

    /// True while bond b holds (always, without fracture).
    pub fn bond_intact(&self, b: usize) -> bool {
        self.fracture.as_ref().is_none_or(|f| f.intact[b])
    }

    /// Bonds broken so far (0 without fracture).
    pub fn broken_bonds(&self) -> usize {
        self.fracture.as_ref().map_or(0, |f| f.broken)
    }

    /// Time of the first bond break, s.
    pub fn first_break_time(&self) -> Option<f64> {
        self.fracture.as_ref().and_then(|f| f.first_break)
    }

    /// Damage of the real nodes (zeros without fracture).
    pub fn damage(&self) -> Vec<f64> {
        let n = self.model.n_real;
        match &self.fracture {
            Some(f) => crate::pd::fracture::damage(&self.model.bonds, &f.intact, &self.model.volume, n),
            None => vec![0.0; n],
        }
    }

    /// K* refactorizations caused by bond breaks.
    pub fn break_refactors(&self) -> usize {
        self.fracture.as_ref().map_or(0, |f| f.refactors)
    }

    /// Broken bonds taken into K* by a refactorization rather than a
    /// rank-one update.
    pub fn break_refactored_bonds(&self) -> usize {
        self.fracture.as_ref().map_or(0, |f| f.refactored_bonds)
    }

    #[inline(always)]
    fn check_divergence(&self) -> Result<(), Error> {
        let limit = self.divergence_limit;
        let u = &self.state.u[..];
        // a NaN, an infinity or a too-large x, in one pass of four lanes
        // with no branch an entry (it vectorizes); the reason is looked for
        // only once one is found
        let out_of_bounds = |x: &f64| (x.abs() > limit) | x.is_nan();
        let mut out = [false; 4];
        let chunks = u.chunks_exact(4);
        let tail = chunks.remainder().iter().any(out_of_bounds);
        for c in chunks {
            for (o, x) in out.iter_mut().zip(c) {
                *o |= out_of_bounds(x);
            }
        }
        if !(tail || out.iter().any(|&o| o)) {
            return Ok(());
        }
        let reason = if u.iter().any(|x| !x.is_finite()) {
            "non-finite displacement".to_string()
        } else {
            let worst = u.iter().fold(0.0f64, |w, x| w.max(x.abs()));
            format!("|u| = {worst:.3e} m exceeds 10 body sizes ({limit:.3e} m)")
        };
        Err(Error::Diverged {
            step: self.step,
            time: self.state.t,
            reason,
        })
    }

    /// Steps to the end, calling `observe` after every step; stops early
    /// (with [`Error::Interrupted`]) when `stop` is raised.
    pub fn run(
        &mut self,
        stop: Option<&AtomicBool>,
        mut observe: impl FnMut(&Simulation<'_>) -> Result<(), Error>,
    ) -> Result<(), Error> {
        while self.step < self.n_steps {
            if stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
                return Err(Error::Interrupted {
                    step: self.step,
                    time: self.state.t,
                });
            }
            self.advance()?;
            observe(self)?;
        }
        Ok(())
    }

    /// `v̄ᵀ C v̄` with the step's mean velocity `v̄ = (v_n + v_{n+1})/2`
    /// (uses `ws.tmp` and `ws.damp`). With it the average-acceleration
    /// scheme's energy identity `ΔE = ΔW − Δt v̄ᵀ C v̄` is exact. (A run with
    /// a fused damping product computes it in
    /// [`Simulation::fused_damping_products`].)
    fn damping_power_mid(&mut self) -> f64 {
        self.n_damping_products += 1;
        let Damping { alpha, beta, beta_bem } = self.damping;
        for ((m, a), b) in self.ws.damp.iter_mut().zip(&self.v_prev).zip(&self.state.v) {
            *m = 0.5 * (a + b);
        }
        let v = &self.ws.damp;
        let mut p = 0.0;
        if alpha != 0.0 {
            self.sys.M_rows.mul_into(v, &mut self.ws.tmp);
            p += alpha * dot(&self.ws.tmp, v);
        }
        if beta != 0.0 {
            self.ws.tmp.fill(0.0);
            integrate::k_mul_acc(
                &self.sys.K,
                self.sys.K_rows.as_ref(),
                self.sys.symmetric,
                1.0,
                v,
                &mut self.ws.tmp,
            );
            p += beta * dot(&self.ws.tmp, v);
        }
        if let (Some(kb), true) = (&self.sys.K_bem_rows, beta_bem != 0.0) {
            kb.mul_into(v, &mut self.ws.tmp);
            p += beta_bem * dot(&self.ws.tmp, v);
        }
        p
    }

    /// Energies now.
    pub fn energy(&mut self) -> Energy {
        let s = &self.state;
        self.sys.M_rows.mul_into(&s.v, &mut self.ws.tmp);
        let mut kinetic = 0.5 * dot(&self.ws.tmp, &s.v);
        mul_into(&self.sys.K, self.sys.symmetric, &s.u, &mut self.ws.tmp);
        let mut strain = 0.5 * dot(&self.ws.tmp, &s.u);
        let mut external_work = self.external_work;
        if let Some(d) = &mut self.driven {
            // ½ u_allᵀ K u_all = ½ u_fᵀ K_ff u_f + ½ u_fᵀ K_fp u_p + ½ u_pᵀ (K u)_p
            let model = self.model;
            d.evaluate(model, &self.sys, &s.u, s.t, 1);
            strain += 0.5
                * self
                    .sys
                    .K_fp
                    .iter()
                    .map(|&(r, p, v)| s.u[r] * v * d.up[1][p])
                    .sum::<f64>();
            strain += 0.5 * dot(&d.up[1], &d.force[1]);
            kinetic += 0.5
                * model
                    .dofs
                    .prescribed
                    .iter()
                    .map(|p| model.mass[p.dof / 2] * model.prescribed_velocity(p, s.t).powi(2))
                    .sum::<f64>();
            external_work += d.work;
        }
        Energy {
            kinetic,
            strain,
            external_work,
            damping: self.damping_work,
            broken_bonds: self.fracture.as_ref().map_or(0.0, |f| f.broken_energy),
            initial: self.initial_energy,
        }
    }

    /// True when the run carries products of M and K (or of their dense
    /// blocks) from step to step ([`RunSettings::tracked_products`]).
    pub fn tracks_products(&self) -> bool {
        self.tracked.is_some()
    }

    /// Products with the damping matrix C so far, one with one or two
    /// vectors counting once: two a step (the step's right-hand side and
    /// its damping work), or one with a fused damping product
    /// ([`RunSettings::fused_damping`]; the first step, and a step taken
    /// again, multiply twice). The explicit schemes' `C v`, folded into
    /// their `K u`, and the acceleration evaluated after breaks do not
    /// count.
    pub fn damping_products(&self) -> usize {
        self.n_damping_products
    }

    /// Counters of the K* solver (and the mass solver, when factored).
    pub fn solver_stats(&self) -> SolverStats {
        let mut st = SolverStats::default();
        if let Some(k) = &self.kstar {
            st.accumulate(k.stats());
        }
        if let MassSolver::Factored(m) = &self.mass {
            st.accumulate(m.stats());
        }
        st
    }

    /// The system stepped (with K as the bonds broken so far leave it).
    pub fn system(&self) -> &System {
        &self.sys
    }

    /// The coefficients of the factored `K* = c_M M + c_K K + c_B K_B`;
    /// None for an explicit scheme (it factors no K*).
    pub fn kstar_coefficients(&self) -> Option<integrate::Coefs> {
        self.kstar.as_ref().map(|_| self.kstar_coef)
    }

    /// Name of the K* solver.
    pub fn backend_name(&self) -> &'static str {
        match (&self.kstar, &self.mass) {
            (Some(k), _) => k.name(),
            (None, MassSolver::Factored(m)) => m.name(),
            (None, MassSolver::Diagonal(_)) => "diagonal-mass",
        }
    }

    /// The model.
    pub fn model(&self) -> &Model {
        self.model
    }

    /// The run settings.
    pub fn settings(&self) -> &RunSettings {
        &self.settings
    }
}

/// Diagonal of the bounding box of the real nodes, m.
fn body_diameter(model: &Model) -> f64 {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in &model.nodes[..model.n_real] {
        lo = [lo[0].min(p.x), lo[1].min(p.y)];
        hi = [hi[0].max(p.x), hi[1].max(p.y)];
    }
    (hi[0] - lo[0]).hypot(hi[1] - lo[1])
}

/// C's matrices as the system holds them.
fn damping_matrices<'s>(sys: &'s System, mass: &'s MassSolver, damping: Damping) -> DampingMatrices<'s> {
    DampingMatrices {
        M: &sys.M_rows,
        mass,
        K: &sys.K,
        K_rows: sys.K_rows.as_ref(),
        K_bem: sys.K_bem_rows.as_ref(),
        symmetric: sys.symmetric,
        damping,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::Case;
    use crate::run::Prepared;

    /// A small PD plate clamped on one edge.
    fn small() -> Prepared {
        let text = r#"name = "small"
[material]
young = 1.0e9
poisson = 0.25
density = 1000.0
plane = "stress"

[[region]]
kind = "pd"
min = [0.0, 0.0]
max = [3.0, 2.0]
spacing = 0.5

[[bc]]
segment = [[0.0, 0.0], [0.0, 2.0]]

[time]
integrator = "newmark"
dt = 1.0e-4
t_end = 1.0e-3
"#;
        Prepared::new(Case::from_toml_str(text).unwrap()).unwrap()
    }

    /// The divergence check finds a NaN or an infinity anywhere in u (the
    /// lanes of its branch-free sum: each position of four, and the tail),
    /// and a finite |u| above the limit, and passes a state within it.
    #[test]
    fn the_divergence_check_finds_non_finite_and_too_large_displacements() {
        let prep = small();
        let mut sim = Simulation::new(&prep.model, &prep.system, prep.settings(None, None, None, None)).unwrap();
        let n = sim.state.u.len();
        assert!(n >= 5, "a tail past the lanes: {n} DOFs");
        assert!(sim.check_divergence().is_ok());
        let reason = |sim: &Simulation<'_>| match sim.check_divergence() {
            Err(Error::Diverged { reason, .. }) => reason,
            other => panic!("not diverged: {other:?}"),
        };
        for k in 0..n {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                sim.state.u[k] = bad;
                assert_eq!(reason(&sim), "non-finite displacement", "u[{k}] = {bad}");
            }
            sim.state.u[k] = -2.0 * sim.divergence_limit;
            assert!(reason(&sim).contains("exceeds 10 body sizes"), "u[{k}]");
            sim.state.u[k] = 0.5 * sim.divergence_limit;
            assert!(sim.check_divergence().is_ok());
            sim.state.u[k] = 0.0;
        }
    }
}
