//! Time integration of `M ü + K u = F(t)` (paper §2.4, with the errata of
//! SPEC §1.5).
//!
//! The user's choice is the serializable [`Method`]; each scheme implements
//! the crate-private [`Integrator`] trait in its own file, and [`build`] is
//! the one factory. A step reads `predict → effective_rhs → solve → correct`.
//!
//! | method | kind | K* | order | numerical damping |
//! |---|---|---|---|---|
//! | `cdm` | explicit | M | 2 | none |
//! | `verlet` | explicit | M | 2 | none |
//! | `houbolt` | implicit | 2M/Δt² + K | 2 | strong (ρ∞ = 0) |
//! | `newmark` (γ=½, β=¼) | implicit | M/(βΔt²) + K | 2 | none |
//! | `newmark-modified` (γ=0.7, β=0.5) | implicit | M/(βΔt²) + K | 1 | ρ∞ ≈ 0.775 |
//! | `wilson` (θ=1.4) | implicit | 6M/(θΔt)² + K | 2 | yes |
//! | `generalized-alpha` (ρ∞) | implicit | (1−α_m)M/(βΔt²) + (1−α_f)K | 2 | ρ∞ |

#![allow(non_snake_case)]

mod cdm;
mod galpha;
mod houbolt;
mod newmark;
mod verlet;
mod wilson;

use serde::{Deserialize, Serialize};
use sprs::CsMat;

use crate::case::TimeSettings;
use crate::error::Error;
use crate::linsolve::{mul_acc, LinearSolver, Rows};

/// The integration schemes a case or the CLI can ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Central difference method (explicit).
    Cdm,
    /// Velocity Verlet (explicit).
    Verlet,
    /// Houbolt's backward-difference scheme.
    Houbolt,
    /// Newmark average acceleration (γ = 1/2, β = 1/4) unless overridden.
    Newmark,
    /// The paper's modified Newmark (γ = 0.7, β = 0.5), dissipative.
    #[default]
    NewmarkModified,
    /// Wilson-θ (θ = 1.4).
    Wilson,
    /// Chung–Hulbert generalized-α with spectral radius ρ∞.
    GeneralizedAlpha,
}

impl Method {
    /// All methods, in the order of the paper and then generalized-α.
    pub const ALL: [Method; 7] = [
        Method::Cdm,
        Method::Verlet,
        Method::Houbolt,
        Method::Newmark,
        Method::NewmarkModified,
        Method::Wilson,
        Method::GeneralizedAlpha,
    ];

    /// The name used in case files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Cdm => "cdm",
            Method::Verlet => "verlet",
            Method::Houbolt => "houbolt",
            Method::Newmark => "newmark",
            Method::NewmarkModified => "newmark-modified",
            Method::Wilson => "wilson",
            Method::GeneralizedAlpha => "generalized-alpha",
        }
    }

    /// True for the explicit schemes (they factor only M, and have a stable
    /// step limit).
    pub fn is_explicit(self) -> bool {
        matches!(self, Method::Cdm | Method::Verlet)
    }

    /// Parses a name as written on the command line.
    pub fn from_name(s: &str) -> Option<Method> {
        Self::ALL.into_iter().find(|m| m.name() == s)
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Solves with the mass matrix: elementwise when M is diagonal (lumped PD
/// mass, no factorization at all), else with a factorization of M.
pub enum MassSolver {
    /// `1/m_i`.
    Diagonal(Vec<f64>),
    /// A factored M.
    Factored(Box<dyn LinearSolver>),
}

impl MassSolver {
    /// `x ← M⁻¹ x`.
    pub fn solve_in_place(&mut self, x: &mut [f64]) -> Result<(), Error> {
        match self {
            MassSolver::Diagonal(inv) => {
                for (xi, mi) in x.iter_mut().zip(inv.iter()) {
                    *xi *= mi;
                }
                Ok(())
            }
            MassSolver::Factored(s) => s.solve_in_place(x),
        }
    }
}

/// Rayleigh damping `C = α M + β K + β_B K_B`, where `K_B` holds the BEM
/// regions' blocks of K only (stiffness damping confined to the BEM
/// regions, `time.bem_rayleigh_beta`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Damping {
    /// α, 1/s.
    pub alpha: f64,
    /// β, s.
    pub beta: f64,
    /// β_B, s (BEM regions only).
    pub beta_bem: f64,
}

/// The effective matrix `K* = m M + k K + kb K_B` of an implicit scheme.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Coefs {
    /// Coefficient of M.
    pub m: f64,
    /// Coefficient of K.
    pub k: f64,
    /// Coefficient of the BEM blocks K_B.
    pub kb: f64,
}

impl Damping {
    /// The case's damping.
    pub fn of(t: &TimeSettings) -> Self {
        Self {
            alpha: t.rayleigh_alpha,
            beta: t.rayleigh_beta,
            beta_bem: t.bem_rayleigh_beta,
        }
    }

    /// True when C = 0.
    pub fn is_zero(&self) -> bool {
        self.alpha == 0.0 && self.beta == 0.0 && self.beta_bem == 0.0
    }

    /// `a M + b C + c K` as a combination of M, K and K_B.
    pub fn combine(&self, a: f64, b: f64, c: f64) -> Coefs {
        Coefs {
            m: a + b * self.alpha,
            k: c + b * self.beta,
            kb: b * self.beta_bem,
        }
    }
}

/// Displacement, velocity and acceleration on the free DOFs at time `t`.
#[derive(Debug, Clone)]
pub struct State {
    /// Time, s.
    pub t: f64,
    /// Displacement, m.
    pub u: Vec<f64>,
    /// Velocity, m/s.
    pub v: Vec<f64>,
    /// Acceleration, m/s².
    pub a: Vec<f64>,
}

/// What a step needs besides the state: the matrices, the factored K* (for
/// implicit schemes) or mass solver, the loads at both ends of the step and
/// scratch vectors. Nothing in a step allocates.
pub struct StepCx<'a> {
    /// Mass matrix (row-major, for its products).
    pub M: &'a Rows,
    /// Stiffness matrix.
    pub K: &'a CsMat<f64>,
    /// A row-major copy of K with its BEM blocks dense, for its products
    /// (None: K changes with breaks, or is symmetric; the CSC is used).
    pub K_rows: Option<&'a Rows>,
    /// The BEM regions' blocks of K (None without BEM regions; row-major).
    pub K_bem: Option<&'a Rows>,
    /// True when M and K are symmetric (faster products).
    pub symmetric: bool,
    /// The factored effective matrix of an implicit scheme.
    pub kstar: Option<&'a mut (dyn LinearSolver + 'static)>,
    /// Solves with M (explicit schemes, initial acceleration).
    pub mass: &'a mut MassSolver,
    /// Time step Δt, s.
    pub dt: f64,
    /// Rayleigh damping.
    pub damping: Damping,
    /// F(t_n).
    pub f_n: &'a [f64],
    /// F(t_{n+1}).
    pub f_np1: &'a [f64],
    /// Scratch vectors of length n.
    pub ws: &'a mut Workspace,
}

impl StepCx<'_> {
    /// `ws.rhs ← M ws.tmp` (elementwise for a diagonal M).
    fn mass_times_tmp(&mut self) {
        match &*self.mass {
            MassSolver::Diagonal(inv) => {
                for ((r, x), mi) in self.ws.rhs.iter_mut().zip(&self.ws.tmp).zip(inv) {
                    *r = x / mi;
                }
            }
            MassSolver::Factored(_) => self.M.mul_into(&self.ws.tmp, &mut self.ws.rhs),
        }
    }

    /// `ws.rhs += C ws.damp` (nothing when C = 0).
    fn add_damping(&mut self) {
        let Damping { alpha, beta, beta_bem } = self.damping;
        if alpha != 0.0 {
            match &*self.mass {
                MassSolver::Diagonal(inv) => {
                    for ((r, x), mi) in self.ws.rhs.iter_mut().zip(&self.ws.damp).zip(inv) {
                        *r += alpha * x / mi;
                    }
                }
                MassSolver::Factored(_) => self.M.mul_acc(alpha, &self.ws.damp, &mut self.ws.rhs),
            }
        }
        if beta != 0.0 {
            k_mul_acc(
                self.K,
                self.K_rows,
                self.symmetric,
                beta,
                &self.ws.damp,
                &mut self.ws.rhs,
            );
        }
        if let (Some(kb), true) = (self.K_bem, beta_bem != 0.0) {
            kb.mul_acc(beta_bem, &self.ws.damp, &mut self.ws.rhs);
        }
    }

    /// `a ← M⁻¹ (f − K u − C v)` with `v = ws.damp`, for the explicit
    /// schemes (uses `ws.tmp`; `ws.damp` is not read when C = 0).
    fn acceleration(&mut self, f: &[f64], u: &[f64], a: &mut [f64]) -> Result<(), Error> {
        damped_acceleration_into(
            self.mass,
            self.K,
            self.K_rows,
            self.K_bem,
            self.symmetric,
            self.damping,
            f,
            u,
            &self.ws.damp,
            &mut self.ws.tmp,
            a,
        )
    }

    /// `ws.rhs ← K*⁻¹ ws.rhs`.
    fn solve_rhs(&mut self) -> Result<(), Error> {
        self.kstar
            .as_deref_mut()
            .expect("implicit scheme is given its factored K*")
            .solve_in_place(&mut self.ws.rhs)
    }
}

/// Scratch vectors reused by every step.
pub struct Workspace {
    /// Right-hand side / solution.
    pub rhs: Vec<f64>,
    /// Temporary.
    pub tmp: Vec<f64>,
    /// Temporary.
    pub tmp2: Vec<f64>,
    /// The vector C multiplies (damping terms).
    pub damp: Vec<f64>,
}

impl Workspace {
    /// Scratch for n DOFs.
    pub fn new(n: usize) -> Self {
        Self {
            rhs: vec![0.0; n],
            tmp: vec![0.0; n],
            tmp2: vec![0.0; n],
            damp: vec![0.0; n],
        }
    }
}

/// One time-stepping scheme.
pub(crate) trait Integrator {
    /// The effective matrix `K* = c_M M + c_K K + c_B K_B` that the scheme
    /// factors once; None for explicit schemes.
    fn effective_matrix(&self, dt: f64) -> Option<Coefs>;
    /// Advances the state by one step.
    fn step(&mut self, cx: &mut StepCx<'_>, s: &mut State) -> Result<(), Error>;
    /// Remembers the scheme's own history (previous displacements) so that
    /// the next step can be taken again after [`Integrator::restore`].
    fn save(&mut self) {}
    /// Returns the history to the last [`Integrator::save`].
    fn restore(&mut self) {}
    /// True when the state a step ends in satisfies the equation of motion
    /// at the step's end, `M a + C v + K u = F(t_{n+1})` (Newmark: it is the
    /// equation K* solves). A change of K after the step then changes `a` by
    /// `M⁻¹ ΔK u` alone, which the time loop may add locally instead of
    /// solving with M again. False (the default) for the other schemes,
    /// whose acceleration is evaluated afresh after a break: Wilson-θ's end
    /// state is interpolated from t + θΔt, generalized-α balances at an
    /// intermediate time, and Houbolt and the explicit schemes keep the
    /// full evaluation they had.
    fn balanced_at_step_end(&self) -> bool {
        false
    }
}

/// Newmark parameters (γ, β) of a Newmark-family method, with the case's
/// overrides.
pub fn newmark_parameters(method: Method, t: &TimeSettings) -> (f64, f64) {
    let (g, b) = match method {
        Method::NewmarkModified => (0.7, 0.5),
        _ => (0.5, 0.25),
    };
    (t.newmark_gamma.unwrap_or(g), t.newmark_beta.unwrap_or(b))
}

/// The factory.
pub(crate) fn build(method: Method, t: &TimeSettings, n: usize) -> Box<dyn Integrator> {
    let damping = Damping::of(t);
    match method {
        Method::Cdm => Box::new(cdm::CentralDifference::new(n)),
        Method::Verlet => Box::new(verlet::VelocityVerlet),
        Method::Houbolt => Box::new(houbolt::Houbolt::new(n, damping)),
        Method::Newmark | Method::NewmarkModified => {
            let (gamma, beta) = newmark_parameters(method, t);
            Box::new(newmark::Newmark { gamma, beta, damping })
        }
        Method::Wilson => Box::new(wilson::WilsonTheta {
            theta: t.wilson_theta,
            damping,
        }),
        Method::GeneralizedAlpha => Box::new(galpha::GeneralizedAlpha::new(t.rho_inf, damping)),
    }
}

/// The effective matrix `K* = c_M M + c_K K + c_B K_B` that `method`
/// factors with the time settings `t` (its Δt, parameters and damping);
/// None for an explicit scheme.
pub fn effective_matrix(method: Method, t: &TimeSettings) -> Option<Coefs> {
    build(method, t, 0).effective_matrix(t.dt)
}

/// The largest `Ω = ωΔt` at which the explicit schemes (central difference
/// and Verlet, identical here) are stable for a mode of damping ratio ξ.
/// They take the damping force with the predicted velocity
/// `v_{n+1/2} + Δt/2 a_n`, which keeps them second order; one step maps
/// `(u, v, a)` by
/// `u' = u + Δt v + Δt²/2 a`, `a' = −ω² u' − 2ξω (v + Δt a)`,
/// `v' = v + Δt/2 (a + a')`, and the limit is where the spectral radius of
/// that 3×3 map reaches 1 (bisection; 2 at ξ = 0, 1.354 at ξ = 0.2).
pub fn explicit_stability_limit(xi: f64) -> f64 {
    let radius = |om: f64| {
        // ω = 1, Δt = Ω
        let h = om;
        let u = [1.0, h, 0.5 * h * h];
        let a = [-u[0], -u[1] - 2.0 * xi, -u[2] - 2.0 * xi * h];
        let v = [0.5 * h * a[0], 1.0 + 0.5 * h * a[1], 0.5 * h + 0.5 * h * a[2]];
        let m = nalgebra::Matrix3::new(u[0], u[1], u[2], v[0], v[1], v[2], a[0], a[1], a[2]);
        m.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max)
    };
    let (mut lo, mut hi) = (0.0, 2.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if radius(mid) <= 1.0 + 1e-12 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// `y += alpha K x`, by the row-major copy `K_rows` where there is one.
pub(crate) fn k_mul_acc(K: &CsMat<f64>, K_rows: Option<&Rows>, symmetric: bool, alpha: f64, x: &[f64], y: &mut [f64]) {
    match K_rows {
        Some(r) => r.mul_acc(alpha, x, y),
        None => mul_acc(K, symmetric, alpha, x, y),
    }
}

/// `a ← M⁻¹ (f − K u − C v)`; `tmp` is scratch.
#[allow(clippy::too_many_arguments)]
pub(crate) fn damped_acceleration_into(
    M_solver: &mut MassSolver,
    K: &CsMat<f64>,
    K_rows: Option<&Rows>,
    K_bem: Option<&Rows>,
    symmetric: bool,
    damping: Damping,
    f: &[f64],
    u: &[f64],
    v: &[f64],
    tmp: &mut [f64],
    a: &mut [f64],
) -> Result<(), Error> {
    let Damping { alpha, beta, beta_bem } = damping;
    a.copy_from_slice(f);
    if beta == 0.0 {
        k_mul_acc(K, K_rows, symmetric, -1.0, u, a);
    } else {
        for ((t, ui), vi) in tmp.iter_mut().zip(u).zip(v) {
            *t = ui + beta * vi;
        }
        k_mul_acc(K, K_rows, symmetric, -1.0, tmp, a);
    }
    if let (Some(kb), true) = (K_bem, beta_bem != 0.0) {
        kb.mul_acc(-beta_bem, v, a);
    }
    M_solver.solve_in_place(a)?;
    if alpha != 0.0 {
        for (ai, vi) in a.iter_mut().zip(v) {
            *ai -= alpha * vi;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
