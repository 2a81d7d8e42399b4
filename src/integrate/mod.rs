//! Time integration of `M ü + K u = F(t)` (paper §2.4, with the errata of
//! SPEC §1.5).
//!
//! The user's choice is the serializable [`Method`]; each scheme implements
//! the crate-private `Integrator` trait in its own file, and `build` is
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

/// A step's mass product `M tmp`, carried by the time loop.
#[derive(Clone, Copy)]
pub enum MassProduct<'a> {
    /// `M_d tmp` on the rows of M's dense blocks (the BEM regions' inertia);
    /// the step multiplies M's sparse rows itself.
    Blocks(&'a [f64]),
    /// `M tmp` on every row.
    Whole(&'a [f64]),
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
    /// `C damp` for this step, multiplied at the end of the last one
    /// together with its damping work (`Integrator::damp_coefficients`);
    /// None: the step multiplies C itself. Only a scheme with damp
    /// coefficients is handed one.
    pub damping_product: Option<&'a [f64]>,
    /// Products with C this step took (set to 0 by the caller).
    pub n_damping_products: usize,
    /// This step's mass product, carried from the last step by the time
    /// loop instead of multiplied (`Simulation`'s tracked products); None:
    /// the step multiplies M itself. Only a Newmark step is handed one.
    pub mass_product: Option<MassProduct<'a>>,
    /// Where the step leaves a copy of the right-hand side it solves K*
    /// with (None: no copy).
    pub kept_rhs: Option<&'a mut [f64]>,
    /// Scratch vectors of length n.
    pub ws: &'a mut Workspace,
}

impl StepCx<'_> {
    /// True when [`StepCx::mass_times_tmp`] takes all of `M tmp` from the
    /// time loop and does not read `ws.tmp` (the predictor need not be
    /// formed).
    #[inline(always)]
    fn carries_mass_product(&self) -> bool {
        matches!(
            (&*self.mass, self.mass_product),
            (MassSolver::Factored(_), Some(MassProduct::Whole(_)))
        )
    }

    /// `ws.rhs ← M ws.tmp` (elementwise for a diagonal M).
    #[inline(always)]
    fn mass_times_tmp(&mut self) {
        match &*self.mass {
            MassSolver::Diagonal(inv) => {
                for ((r, x), mi) in self.ws.rhs.iter_mut().zip(&self.ws.tmp).zip(inv) {
                    *r = x / mi;
                }
            }
            MassSolver::Factored(_) => match self.mass_product {
                Some(MassProduct::Blocks(md)) => {
                    self.ws.rhs.copy_from_slice(md);
                    self.M.mul_acc_rows(1.0, &self.ws.tmp, &mut self.ws.rhs);
                }
                Some(MassProduct::Whole(m)) => self.ws.rhs.copy_from_slice(m),
                None => self.M.mul_into(&self.ws.tmp, &mut self.ws.rhs),
            },
        }
    }

    /// `ws.rhs += C ws.damp` (nothing when C = 0).
    fn add_damping(&mut self) {
        debug_assert!(self.damping_product.is_none(), "C damp is multiplied once");
        let c = DampingMatrices {
            M: self.M,
            mass: &*self.mass,
            K: self.K,
            K_rows: self.K_rows,
            K_bem: self.K_bem,
            symmetric: self.symmetric,
            damping: self.damping,
        };
        c.mul_acc(&self.ws.damp, &mut self.ws.rhs);
        self.n_damping_products += 1;
    }

    /// `ws.rhs += C damp` with the damp vector of `coefs` at the state `s`:
    /// the product handed over from the last step where there is one, else
    /// multiplied here (nothing when C = 0).
    #[inline(always)]
    fn add_damping_of(&mut self, coefs: [f64; 3], s: &State) {
        if self.damping.is_zero() {
            return;
        }
        match self.damping_product {
            Some(cd) => {
                for (r, c) in self.ws.rhs.iter_mut().zip(cd) {
                    *r += c;
                }
            }
            None => {
                damp_vector_into(coefs, s, &mut self.ws.damp);
                self.add_damping();
            }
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

    /// `ws.rhs ← K*⁻¹ ws.rhs` (first copied to `kept_rhs` if there is one).
    #[inline(always)]
    fn solve_rhs(&mut self) -> Result<(), Error> {
        if let Some(k) = self.kept_rhs.as_deref_mut() {
            k.copy_from_slice(&self.ws.rhs);
        }
        self.solve_kept_rhs()
    }

    /// `ws.rhs ← K*⁻¹ ws.rhs`, its copy (if one is kept) already made.
    #[inline(always)]
    fn solve_kept_rhs(&mut self) -> Result<(), Error> {
        self.kstar
            .as_deref_mut()
            .expect("implicit scheme is given its factored K*")
            .solve_in_place(&mut self.ws.rhs)
    }

    /// Where the time loop carries both `M tmp` and `C damp` (a Newmark
    /// step of the tracked products with damping): `ws.rhs ← (M tmp +
    /// C damp) + F_{n+1}` and its copy into `kept_rhs` in one pass, and
    /// true. The sums go in the order of
    /// [`mass_times_tmp`](Self::mass_times_tmp),
    /// [`add_damping_of`](Self::add_damping_of) and the load's addition,
    /// so the bits are theirs (where those took a copy and two more
    /// passes). False, and nothing done, elsewhere.
    #[inline(always)]
    fn carried_rhs(&mut self) -> bool {
        let (MassSolver::Factored(_), Some(MassProduct::Whole(m)), Some(cd), Some(kept)) = (
            &*self.mass,
            self.mass_product,
            self.damping_product,
            self.kept_rhs.as_deref_mut(),
        ) else {
            return false;
        };
        if self.damping.is_zero() {
            return false;
        }
        let n = self.ws.rhs.len();
        let (m, cd, f, kept) = (&m[..n], &cd[..n], &self.f_np1[..n], &mut kept[..n]);
        for (i, r) in self.ws.rhs.iter_mut().enumerate() {
            let v = (m[i] + cd[i]) + f[i];
            *r = v;
            kept[i] = v;
        }
        true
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
    /// `[d0, d1, d2]` when the vector the scheme's step multiplies by C is
    /// `damp = d0 u_n + d1 v_n + d2 a_n` of the step's start state alone
    /// (Newmark: [`damp_vector_into`]), and the step takes that product
    /// from [`StepCx::damping_product`] when it is given one. The time loop
    /// then multiplies C by it at the end of the step before, together with
    /// that step's mean velocity (its damping work): one pass over C's
    /// matrices a step instead of two. None (the default) for the other
    /// schemes: Houbolt's and Wilson-θ's damp vectors take the scheme's
    /// history or its θ-extrapolated load, generalized-α multiplies C at an
    /// intermediate state, and the explicit schemes fold C v into their
    /// K u.
    fn damp_coefficients(&self, _dt: f64) -> Option<[f64; 3]> {
        None
    }
    /// `(γ, β)` of a Newmark scheme, whose step is `a_{n+1} = c0 (u_{n+1} − u_n)
    /// − c1 v_n − c2 a_n`, `v_{n+1} = v_n + Δt ((1 − γ) a_n + γ a_{n+1})` from
    /// the solved `u_{n+1}` and whose mass term is `M (c0 u_n + c1 v_n + c2 a_n)`
    /// ([`newmark_coefficients`]), taking [`StepCx::mass_product`] when it is
    /// given one. None (the default) for the other schemes.
    fn newmark_parameters(&self) -> Option<(f64, f64)> {
        None
    }
}

/// Newmark's `[c0, c1, c2] = [1/(βΔt²), 1/(βΔt), 1/(2β) − 1]`.
pub(crate) fn newmark_coefficients(beta: f64, h: f64) -> [f64; 3] {
    [1.0 / (beta * h * h), 1.0 / (beta * h), 0.5 / beta - 1.0]
}

/// `damp ← d0 s.u + d1 s.v + d2 s.a` with `[d0, d1, d2] = coefs`.
pub(crate) fn damp_vector_into(coefs: [f64; 3], s: &State, damp: &mut [f64]) {
    let [d0, d1, d2] = coefs;
    for (((d, u), v), a) in damp.iter_mut().zip(&s.u).zip(&s.v).zip(&s.a) {
        *d = d0 * u + d1 * v + d2 * a;
    }
}

/// The matrices of the Rayleigh damping `C = α M + β K + β_B K_B` as the
/// time loop holds them, for products with C.
#[derive(Clone, Copy)]
pub(crate) struct DampingMatrices<'a> {
    /// Mass matrix (row-major; not read when M is diagonal).
    pub M: &'a Rows,
    /// The mass solver (its `1/m_i` when M is diagonal).
    pub mass: &'a MassSolver,
    /// Stiffness matrix.
    pub K: &'a CsMat<f64>,
    /// Its row-major copy where there is one ([`StepCx::K_rows`]).
    pub K_rows: Option<&'a Rows>,
    /// The BEM regions' blocks of K.
    pub K_bem: Option<&'a Rows>,
    /// True when M and K are symmetric.
    pub symmetric: bool,
    /// α, β, β_B.
    pub damping: Damping,
}

impl DampingMatrices<'_> {
    /// `y += C x`: `α M x`, then `β K x`, then `β_B K_B x` added to y.
    pub fn mul_acc(&self, x: &[f64], y: &mut [f64]) {
        let Damping { alpha, beta, beta_bem } = self.damping;
        if alpha != 0.0 {
            match self.mass {
                MassSolver::Diagonal(inv) => {
                    for ((r, x), mi) in y.iter_mut().zip(x).zip(inv) {
                        *r += alpha * x / mi;
                    }
                }
                MassSolver::Factored(_) => self.M.mul_acc(alpha, x, y),
            }
        }
        if beta != 0.0 {
            k_mul_acc(self.K, self.K_rows, self.symmetric, beta, x, y);
        }
        if let (Some(kb), true) = (self.K_bem, beta_bem != 0.0) {
            kb.mul_acc(beta_bem, x, y);
        }
    }

    /// `y[k] += C x[k]` for two vectors, reading each of C's matrices once
    /// (the same terms as [`DampingMatrices::mul_acc`], in the same order).
    pub fn mul_acc2(&self, x: [&[f64]; 2], y: [&mut [f64]; 2]) {
        let Damping { alpha, beta, beta_bem } = self.damping;
        let ([x0, x1], [y0, y1]) = (x, y);
        if alpha != 0.0 {
            match self.mass {
                MassSolver::Diagonal(inv) => {
                    for i in 0..inv.len() {
                        y0[i] += alpha * x0[i] / inv[i];
                        y1[i] += alpha * x1[i] / inv[i];
                    }
                }
                MassSolver::Factored(_) => self.M.mul_acc2(alpha, [x0, x1], [&mut *y0, &mut *y1]),
            }
        }
        if beta != 0.0 {
            match self.K_rows {
                Some(r) => r.mul_acc2(beta, [x0, x1], [&mut *y0, &mut *y1]),
                None => csc_mul_acc2(self.K, self.symmetric, beta, [x0, x1], [&mut *y0, &mut *y1]),
            }
        }
        if let (Some(kb), true) = (self.K_bem, beta_bem != 0.0) {
            kb.mul_acc2(beta_bem, [x0, x1], [y0, y1]);
        }
    }
}

/// `y[k] += alpha A x[k]` for a CSC matrix and two vectors in one pass
/// over A: by columns read as rows when A is symmetric, else scattered by
/// columns (each vector summed as `linsolve::mul_acc` sums it).
fn csc_mul_acc2(a: &CsMat<f64>, symmetric: bool, alpha: f64, x: [&[f64]; 2], y: [&mut [f64]; 2]) {
    let ptr = a.indptr();
    let ptr = ptr.raw_storage();
    let (idx, val) = (a.indices(), a.data());
    let ([x0, x1], [y0, y1]) = (x, y);
    for j in 0..a.cols() {
        let (lo, hi) = (ptr[j], ptr[j + 1]);
        if symmetric {
            let (mut s0, mut s1) = (0.0, 0.0);
            for (&i, &v) in idx[lo..hi].iter().zip(&val[lo..hi]) {
                s0 += v * x0[i];
                s1 += v * x1[i];
            }
            y0[j] += alpha * s0;
            y1[j] += alpha * s1;
        } else {
            let (p0, p1) = (alpha * x0[j], alpha * x1[j]);
            if p0 == 0.0 && p1 == 0.0 {
                continue;
            }
            for (&i, &v) in idx[lo..hi].iter().zip(&val[lo..hi]) {
                y0[i] += v * p0;
                y1[i] += v * p1;
            }
        }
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
