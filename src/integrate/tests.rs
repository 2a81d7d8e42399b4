//! Integrator tests on small oscillators with exact solutions.
//!
//! The harness [`run_oscillator`] drives a scheme exactly as the simulation
//! does (the factory, a factored K*, the mass solver, the loads at both ends
//! of each step), on dense n×n matrices.

use super::*;
use crate::case::{Backend, TimeSettings};
use crate::linsolve::{new_solver, MatrixKind};
use nalgebra::{Complex, Matrix3};

/// Time settings for `method` with step `dt` (defaults for the parameters).
pub(super) fn settings(method: Method, dt: f64) -> TimeSettings {
    TimeSettings {
        integrator: method,
        dt,
        t_end: 1.0,
        newmark_gamma: None,
        newmark_beta: None,
        wilson_theta: 1.4,
        rho_inf: 0.8,
        force: false,
        rayleigh_alpha: 0.0,
        rayleigh_beta: 0.0,
        bem_rayleigh_beta: 0.0,
    }
}

fn dense_to_csc(a: &[Vec<f64>]) -> CsMat<f64> {
    let n = a.len();
    let mut tri = sprs::TriMat::new((n, n));
    for (i, row) in a.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            // keep the full pattern so that M and K share it
            tri.add_triplet(i, j, v);
        }
    }
    tri.to_csc()
}

/// Integrates `M ü + K u = f(t)` from (u0, v0) for `n_steps` steps of `dt`
/// and returns the state after every step (index 0 = initial state).
pub(super) fn run_oscillator(
    t: &TimeSettings,
    m: &[Vec<f64>],
    k: &[Vec<f64>],
    f: impl Fn(f64) -> Vec<f64>,
    u0: &[f64],
    v0: &[f64],
    n_steps: usize,
) -> Vec<State> {
    run_oscillator_with_bem(t, m, k, None, f, u0, v0, n_steps)
}

/// [`run_oscillator`] with a "BEM part" `k_bem` of K (same pattern), which
/// `time.bem_rayleigh_beta` damps.
#[allow(clippy::too_many_arguments)]
pub(super) fn run_oscillator_with_bem(
    t: &TimeSettings,
    m: &[Vec<f64>],
    k: &[Vec<f64>],
    k_bem: Option<&[Vec<f64>]>,
    f: impl Fn(f64) -> Vec<f64>,
    u0: &[f64],
    v0: &[f64],
    n_steps: usize,
) -> Vec<State> {
    let n = m.len();
    let (M, K) = (dense_to_csc(m), dense_to_csc(k));
    let K_bem = k_bem.map(dense_to_csc);
    let (M_rows, K_bem_rows) = (Rows::from_csc(&M), K_bem.as_ref().map(Rows::from_csc));
    let diagonal = (0..n).all(|i| (0..n).all(|j| i == j || m[i][j] == 0.0));
    let mut mass = if diagonal {
        MassSolver::Diagonal((0..n).map(|i| 1.0 / m[i][i]).collect())
    } else {
        let mut s = new_solver(Backend::Faer, MatrixKind::Spd).unwrap();
        s.factorize(&M).unwrap();
        MassSolver::Factored(s)
    };
    let dt = t.dt;
    let mut integrator = build(t.integrator, t, n);
    let mut kstar = integrator.effective_matrix(dt).map(|c| {
        let mut a = K.clone();
        for ((o, &mv), &kv) in a.data_mut().iter_mut().zip(M.data()).zip(K.data()) {
            *o = c.m * mv + c.k * kv;
        }
        if let Some(kb) = &K_bem {
            for (o, &v) in a.data_mut().iter_mut().zip(kb.data()) {
                *o += c.kb * v;
            }
        }
        let mut s = new_solver(Backend::Faer, MatrixKind::Spd).unwrap();
        s.factorize(&a).unwrap();
        s
    });
    let mut s = State {
        t: 0.0,
        u: u0.to_vec(),
        v: v0.to_vec(),
        a: vec![0.0; n],
    };
    let f0 = f(0.0);
    let mut scratch = vec![0.0; n];
    damped_acceleration_into(
        &mut mass,
        &K,
        None,
        K_bem_rows.as_ref(),
        true,
        Damping::of(t),
        &f0,
        &s.u,
        &s.v,
        &mut scratch,
        &mut s.a,
    )
    .unwrap();
    let mut ws = Workspace::new(n);
    let mut out = vec![s.clone()];
    for step in 0..n_steps {
        let (f_n, f_np1) = (f(step as f64 * dt), f((step + 1) as f64 * dt));
        let mut cx = StepCx {
            M: &M_rows,
            K: &K,
            K_rows: None,
            K_bem: K_bem_rows.as_ref(),
            symmetric: true,
            kstar: kstar.as_deref_mut(),
            mass: &mut mass,
            dt,
            damping: Damping::of(t),
            f_n: &f_n,
            f_np1: &f_np1,
            damping_product: None,
            n_damping_products: 0,
            mass_product: None,
            kept_rhs: None,
            ws: &mut ws,
        };
        integrator.step(&mut cx, &mut s).unwrap();
        s.t = (step + 1) as f64 * dt;
        out.push(s.clone());
    }
    if let Some(k) = &kstar {
        // The work counter: every linear run factors K* exactly once.
        assert_eq!(k.stats().factorizations, 1);
    }
    out
}

#[test]
fn every_scheme_follows_a_step_loaded_oscillator() {
    // m ü + k u = F for t ≥ 0, u0 = v0 = 0: u = F/k (1 − cos ωt), ω = 2.
    let (m, k, force) = (1.0f64, 4.0f64, 2.0f64);
    let omega = (k / m).sqrt();
    for method in Method::ALL {
        let dt = 0.005;
        let t = settings(method, dt);
        let hist = run_oscillator(&t, &[vec![m]], &[vec![k]], |_| vec![force], &[0.0], &[0.0], 400);
        let err = hist
            .iter()
            .map(|s| (s.u[0] - force / k * (1.0 - (omega * s.t).cos())).abs())
            .fold(0.0, f64::max);
        // ωΔt = 0.01 over 0.64 periods: first-order newmark-modified errs by
        // ~(γ − ½)ωΔt·ω t/2 · F/k ≈ 6e-3 at most (1.6e-3 measured); the
        // others by O((ωΔt)²) ≈ 1e-4.
        let tol = if method == Method::NewmarkModified { 1e-2 } else { 2e-4 };
        assert!(err < tol, "{method}: max error {err:e}");
    }
}

// ---------------------------------------------------------------------------
// Theory, written out here from the textbooks and never taken from the
// production code: the roots of the characteristic polynomial (the
// eigenvalues of the amplification operator) of each scheme applied to the
// free undamped oscillator ü + ω² u = 0, as functions of Ω = ωΔt.

type C64 = Complex<f64>;

/// Roots of a λ² + b λ + c = 0.
fn quadratic_roots(a: f64, b: f64, c: f64) -> Vec<C64> {
    let sq = C64::new(b * b - 4.0 * a * c, 0.0).sqrt();
    vec![(-b + sq) / (2.0 * a), (-b - sq) / (2.0 * a)]
}

/// The matrix of a linear one-step map of the scaled state (u, Δt v, Δt² a).
fn amplification_matrix(step: impl Fn([f64; 3]) -> [f64; 3]) -> Matrix3<f64> {
    let cols = [step([1.0, 0.0, 0.0]), step([0.0, 1.0, 0.0]), step([0.0, 0.0, 1.0])];
    Matrix3::from_fn(|i, j| cols[j][i])
}

/// Eigenvalues of a real 3×3 (a Schur decomposition that fails loudly
/// instead of iterating forever).
fn eigenvalues3(a: Matrix3<f64>) -> Vec<C64> {
    nalgebra::linalg::Schur::try_new(a, f64::EPSILON, 10_000)
        .expect("the Schur iteration converges")
        .complex_eigenvalues()
        .iter()
        .copied()
        .collect()
}

/// (c₂, c₁, c₀) of det(λI − A) = λ³ + c₂λ² + c₁λ + c₀.
fn char_poly3(a: &Matrix3<f64>) -> [f64; 3] {
    let minor = |i: usize, j: usize| a[(i, i)] * a[(j, j)] - a[(i, j)] * a[(j, i)];
    [-a.trace(), minor(0, 1) + minor(0, 2) + minor(1, 2), -a.determinant()]
}

/// Newmark (γ, β) as the test reads them: the case's overrides, else the
/// module table's defaults (γ = ½, β = ¼ average acceleration; the paper's
/// γ = 0.7, β = 0.5 for `newmark-modified`).
fn textbook_newmark(t: &TimeSettings) -> (f64, f64) {
    let (g, b) = if t.integrator == Method::NewmarkModified {
        (0.7, 0.5)
    } else {
        (0.5, 0.25)
    };
    (t.newmark_gamma.unwrap_or(g), t.newmark_beta.unwrap_or(b))
}

/// The Chung–Hulbert (1993) parameters (α_m, α_f, γ, β) for ρ∞.
fn chung_hulbert(rho_inf: f64) -> (f64, f64, f64, f64) {
    let am = (2.0 * rho_inf - 1.0) / (rho_inf + 1.0);
    let af = rho_inf / (rho_inf + 1.0);
    (am, af, 0.5 - am + af, 0.25 * (1.0 - am + af).powi(2))
}

/// The Wilson-θ and generalized-α amplification matrices of (u, Δt v, Δt² a)
/// at Ω (Ω = ∞ allowed: every equation is multiplied through by s = 1/Ω²).
fn implicit_amplification(t: &TimeSettings, big_omega: f64) -> Matrix3<f64> {
    let s = 1.0 / (big_omega * big_omega);
    match t.integrator {
        Method::Wilson => {
            // Bathe & Wilson (1973); Bathe, Finite Element Procedures, §9.2.3
            // (the scheme) and §9.4 (its amplification matrix):
            // linear acceleration over τ = θΔt, equilibrium at t + τ,
            //   u_τ = u + τ v + τ²/6 (a_τ + 2a),  a_τ + ω² u_τ = 0,
            // then a₁ = a + (a_τ − a)/θ, v₁ = v + Δt/2 (a + a₁),
            //   u₁ = u + Δt v + Δt²/6 (a₁ + 2a).
            let th = t.wilson_theta;
            amplification_matrix(|[u, v, a]| {
                let a_tau = -(u + th * v + th * th / 3.0 * a) / (s + th * th / 6.0);
                let a1 = a + (a_tau - a) / th;
                [u + v + (a1 + 2.0 * a) / 6.0, v + 0.5 * (a + a1), a1]
            })
        }
        Method::GeneralizedAlpha => {
            // Chung & Hulbert (1993): the Newmark update with
            //   (1 − α_m) a₁ + α_m a + ω² ((1 − α_f) u₁ + α_f u) = 0.
            let (am, af, g, b) = chung_hulbert(t.rho_inf);
            amplification_matrix(|[u, v, a]| {
                let pred = u + v + (0.5 - b) * a;
                let a1 = -(s * am * a + (1.0 - af) * pred + af * u) / (s * (1.0 - am) + (1.0 - af) * b);
                [pred + b * a1, v + (1.0 - g) * a + g * a1, a1]
            })
        }
        m => panic!("{m} has a characteristic polynomial, not a matrix, here"),
    }
}

/// The roots for the scheme of `t` at Ω (Ω = ∞ allowed for the implicit
/// schemes).
fn theory_roots(t: &TimeSettings, big_omega: f64) -> Vec<C64> {
    let s = 1.0 / (big_omega * big_omega);
    match t.integrator {
        // The paper's Eq. 30 with a_n = −ω² u_n: λ² − (2 − Ω²) λ + 1 = 0.
        Method::Cdm | Method::Verlet => quadratic_roots(1.0, -(2.0 - big_omega * big_omega), 1.0),
        // Hughes, The Finite Element Method, §9.1:
        // (1 + βΩ²) λ² − (2 − (½ + γ − 2β) Ω²) λ + (1 + (½ − γ + β) Ω²) = 0,
        // divided by Ω² below.
        Method::Newmark | Method::NewmarkModified => {
            let (g, b) = textbook_newmark(t);
            quadratic_roots(s + b, -(2.0 * s - (0.5 + g - 2.0 * b)), s + 0.5 - g + b)
        }
        // The paper's Eqs. 34–35 with M = 1, K = ω²:
        // (2 + Ω²) λ³ − 5 λ² + 4 λ − 1 = 0, divided by Ω² below, as the
        // companion matrix of its monic form.
        // At Ω = ∞ it is λ³ = 0 (the companion matrix is then nilpotent).
        Method::Houbolt if s == 0.0 => vec![C64::new(0.0, 0.0); 3],
        Method::Houbolt => {
            let c = 2.0 * s + 1.0;
            let companion = [5.0 * s / c, -4.0 * s / c, s / c, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
            eigenvalues3(Matrix3::from_row_slice(&companion))
        }
        Method::Wilson | Method::GeneralizedAlpha => eigenvalues3(implicit_amplification(t, big_omega)),
    }
}

fn spectral_radius(roots: &[C64]) -> f64 {
    roots.iter().map(|r| r.norm()).fold(0.0, f64::max)
}

/// The principal root: the one that approximates e^{iΩ} (small Ω).
fn principal_root(roots: &[C64], big_omega: f64) -> C64 {
    let exact = C64::from_polar(1.0, big_omega);
    *roots
        .iter()
        .min_by(|a, b| (*a - exact).norm().total_cmp(&(*b - exact).norm()))
        .unwrap()
}

/// Bound on the relative error a free oscillation of frequency ω accumulates
/// over `n` steps of `dt` in its principal mode: with λ = e^{iΩ + δ},
/// |λⁿ − e^{inΩ}| = |e^{nδ} − 1| ≤ e^{n|δ|} − 1 (δ combines the period error
/// and the numerical damping of the scheme at Ω = ωΔt).
fn drift_bound(t: &TimeSettings, omega: f64, n: usize) -> f64 {
    let big_omega = omega * t.dt;
    let lambda = principal_root(&theory_roots(t, big_omega), big_omega);
    let delta = (lambda.ln() - C64::new(0.0, big_omega)).norm();
    (n as f64 * delta).exp_m1()
}

// ---------------------------------------------------------------------------
// 1. Exact single-DOF solutions, every scheme.

/// Max over the run of |u − exact(t)| (first DOF).
fn max_error(hist: &[State], exact: impl Fn(f64) -> f64) -> f64 {
    hist.iter().map(|s| (s.u[0] - exact(s.t)).abs()).fold(0.0, f64::max)
}

/// Tolerance for a response made of oscillations (amplitude, frequency):
/// twice the sum of their drift bounds. The drift bound is the leading error
/// of a free oscillation; the factor 2 covers what it leaves out, which is
/// of the same order for these runs of a few periods: the O(Ω²) start-up
/// mismatch of the discrete mode's amplitude and phase, and the transients of
/// the spurious roots. A forced component's error does not accumulate (it is
/// the O(Δt²) error of the discrete transfer function), so giving it a drift
/// bound too is conservative. An error of the wrong order (a first-order slip
/// in a second-order scheme) exceeds this by ~1/Ω (≥ 35× in these tests).
fn drift_tolerance(t: &TimeSettings, components: &[(f64, f64)], n: usize) -> f64 {
    2.0 * components
        .iter()
        .map(|&(amp, omega)| amp.abs() * drift_bound(t, omega, n))
        .sum::<f64>()
}

// m ü + k u = F g(t) with ω = 2; Ω = ωΔt = 0.02 over t = 10 (ωt = 20, 3.2
// periods).
const SDOF: (f64, f64, f64) = (1.0, 4.0, 2.0);
const SDOF_DT: f64 = 0.01;
const SDOF_STEPS: usize = 1000;

#[test]
fn every_scheme_follows_step_free_and_harmonic_exact_solutions() {
    let (m, k, force) = SDOF;
    let omega = (k / m).sqrt();
    let (mm, kk) = ([vec![m]], [vec![k]]);
    for method in Method::ALL {
        let t = settings(method, SDOF_DT);
        let n = SDOF_STEPS;

        // Step load from rest: u = F/k (1 − cos ωt), a free oscillation of
        // amplitude F/k about the static state (which every scheme keeps
        // exactly).
        let hist = run_oscillator(&t, &mm, &kk, |_| vec![force], &[0.0], &[0.0], n);
        let err = max_error(&hist, |t| force / k * (1.0 - (omega * t).cos()));
        let tol = drift_tolerance(&t, &[(force / k, omega)], n);
        println!(
            "{method:18} step      err {err:.3e}  tol {tol:.3e}  err/tol {:.2}",
            err / tol
        );
        assert!(err < tol, "{method} step load: max error {err:e} > {tol:e}");

        // Free vibration from u0 ≠ 0, v0 ≠ 0: u = u0 cos ωt + v0/ω sin ωt.
        let (u0, v0) = (0.3, -0.8);
        let hist = run_oscillator(&t, &mm, &kk, |_| vec![0.0], &[u0], &[v0], n);
        let err = max_error(&hist, |t| u0 * (omega * t).cos() + v0 / omega * (omega * t).sin());
        let amp = u0.hypot(v0 / omega);
        let tol = drift_tolerance(&t, &[(amp, omega)], n);
        println!(
            "{method:18} free      err {err:.3e}  tol {tol:.3e}  err/tol {:.2}",
            err / tol
        );
        assert!(err < tol, "{method} free vibration: max error {err:e} > {tol:e}");

        // Harmonic load g = sin Ω_f t from rest, below and above resonance:
        // u = F/(k(1 − r²)) (sin Ω_f t − r sin ωt), r = Ω_f/ω.
        for r in [0.5, 1.5] {
            let wf = r * omega;
            let amp = force / (k * (1.0 - r * r));
            let hist = run_oscillator(&t, &mm, &kk, |t| vec![force * (wf * t).sin()], &[0.0], &[0.0], n);
            let err = max_error(&hist, |t| amp * ((wf * t).sin() - r * (omega * t).sin()));
            let tol = drift_tolerance(&t, &[(amp * r, omega), (amp, wf)], n);
            println!(
                "{method:18} harm r={r} err {err:.3e}  tol {tol:.3e}  err/tol {:.2}",
                err / tol
            );
            assert!(err < tol, "{method} harmonic r = {r}: max error {err:e} > {tol:e}");
        }
    }
}

// ---------------------------------------------------------------------------
// 2. Observed order of accuracy.

/// Max error over t ∈ [0, 25.6] (ω = 1: about four periods), sampled at the
/// coarsest grid's times, at Ω = ωΔt = 0.05, 0.025, 0.0125.
fn refinement_errors(
    method: Method,
    f: impl Fn(f64) -> f64 + Copy,
    u0: f64,
    v0: f64,
    exact: impl Fn(f64) -> f64,
) -> [f64; 3] {
    let (dt0, n0) = (0.05, 512);
    let mut out = [0.0; 3];
    for (level, e) in out.iter_mut().enumerate() {
        let refine = 1 << level;
        let t = settings(method, dt0 / refine as f64);
        let hist = run_oscillator(
            &t,
            &[vec![1.0]],
            &[vec![1.0]],
            |t| vec![f(t)],
            &[u0],
            &[v0],
            n0 * refine,
        );
        *e = (0..=n0)
            .map(|i| (hist[i * refine].u[0] - exact(i as f64 * dt0)).abs())
            .fold(0.0, f64::max);
    }
    out
}

/// Asserts that errors at steps Δt, Δt/2, Δt/4 fall with the scheme's order:
/// ratio 4 per halving (2 for newmark-modified, first order) within ±5 %.
fn assert_refinement_ratios(method: Method, label: &str, e: [f64; 3]) {
    let expected = if method == Method::NewmarkModified { 2.0 } else { 4.0 };
    let ratios = [e[0] / e[1], e[1] / e[2]];
    println!(
        "{method:18} {label:10} errors {:.3e} {:.3e} {:.3e}  ratios {:.3} {:.3}",
        e[0], e[1], e[2], ratios[0], ratios[1]
    );
    for ratio in ratios {
        assert!(
            (ratio / expected - 1.0).abs() < 0.05,
            "{method} {label}: error ratio {ratio:.3}, expected {expected} (errors {e:?})"
        );
    }
}

#[test]
fn observed_order_of_accuracy() {
    // Two smooth problems with ω = 1 (free vibration from u0 ≠ 0, v0 ≠ 0, and
    // a harmonic load from rest, r = 0.6), so that neither a load jump nor the
    // Houbolt starter pollutes the asymptotic rate.
    let r: f64 = 0.6;
    let amp = 1.0 / (1.0 - r * r);
    for method in Method::ALL {
        let free = refinement_errors(method, |_| 0.0, 1.0, 0.5, |t| t.cos() + 0.5 * t.sin());
        let harmonic = refinement_errors(
            method,
            |t| (r * t).sin(),
            0.0,
            0.0,
            |t| amp * ((r * t).sin() - r * t.sin()),
        );
        // Expected ratio e(Δt)/e(Δt/2) = 2^p: p = 2 for all but newmark-modified,
        // whose γ = 0.7 ≠ ½ makes it first order (numerical damping
        // ξ = (γ − ½)Ω/2, Hughes §9.1). In the asymptotic regime
        // e(Δt) = C Δtᵖ (1 + O(Ω)): the next term is at most a few per cent at
        // Ω = 0.05 (for newmark-modified, the saturation of its amplitude decay
        // e^{−ξωt}, ξωt ≈ 0.13 at the coarsest step, lowers the ratio by ~3 %),
        // so a ±5 % band holds; it excludes the neighbouring orders (2^{p±1})
        // by far.
        for (name, e) in [("free", free), ("harmonic", harmonic)] {
            assert_refinement_ratios(method, name, e);
        }
    }
}

#[test]
fn rayleigh_damping_keeps_every_scheme_convergent_to_the_damped_solution() {
    // ü + c u̇ + u = 0 with C = αM + βK, α = 0.05 /s, β = 0.02 s: ξ = (α + β)/2
    // = 0.035 at ω = 1. Exact free vibration from u0 = 1, v0 = 0.5:
    // u = e^{−ξt}(u0 cos ω_d t + (v0 + ξ u0)/ω_d sin ω_d t), ω_d = √(1 − ξ²).
    let (alpha, beta, u0, v0) = (0.05, 0.02, 1.0, 0.5);
    let xi: f64 = 0.5 * (alpha + beta);
    let wd = (1.0 - xi * xi).sqrt();
    let exact = |t: f64| (-xi * t).exp() * (u0 * (wd * t).cos() + (v0 + xi * u0) / wd * (wd * t).sin());
    let errors = |method: Method, damped: bool, exact: &dyn Fn(f64) -> f64| {
        let (dt0, n0) = (0.05, 512);
        let mut e = [0.0; 3];
        for (level, err) in e.iter_mut().enumerate() {
            let refine = 1 << level;
            let mut t = settings(method, dt0 / refine as f64);
            if damped {
                t.rayleigh_alpha = alpha;
                t.rayleigh_beta = beta;
            }
            let hist = run_oscillator(&t, &[vec![1.0]], &[vec![1.0]], |_| vec![0.0], &[u0], &[v0], n0 * refine);
            *err = (0..=n0)
                .map(|i| (hist[i * refine].u[0] - exact(i as f64 * dt0)).abs())
                .fold(0.0, f64::max);
        }
        e
    };
    for method in Method::ALL {
        let e = errors(method, true, &exact);
        let undamped = errors(method, false, &|t: f64| u0 * t.cos() + v0 * t.sin());
        // The same orders as without damping (observed_order_of_accuracy):
        // 2 for all but newmark-modified (1). Houbolt's damped starter (two
        // steps of Newmark γ = 11/12) is first order but only for two steps,
        // an O(Δt²) contribution; the explicit schemes take the damping force
        // with the predicted velocity v_{n+1/2} + Δt/2 a_n, second order. The
        // ±5 % band of the undamped test holds (measured 3.95-4.02, 1.95-1.97).
        println!("{method:18} undamped error at the finest step {:.3e}", undamped[2]);
        assert_refinement_ratios(method, "damped", e);
        // Damping adds no error source of its own: the error stays at the
        // scheme's undamped level (the decay makes it smaller, not larger;
        // 1.5 allows for the different solution it follows).
        assert!(
            e[2] < 1.5 * undamped[2],
            "{method}: damped {:e} vs undamped {:e}",
            e[2],
            undamped[2]
        );
    }
}

#[test]
fn bem_confined_damping_follows_the_non_proportionally_damped_solution() {
    // Two unit masses, a unit spring to the ground and one between them
    // (K = K_g + K_B); the "BEM" spring K_B alone is damped, C = β_B K_B, a
    // non-proportional damping (the modes couple). Exact free vibration:
    // z = exp(A t) z0 for z = (u, v), A = [0 I; −K −C] (nalgebra's matrix
    // exponential, accurate to round-off at these sizes).
    let (beta_b, dt0, n0) = (0.3, 0.05, 256);
    let k = vec![vec![2.0, -1.0], vec![-1.0, 1.0]];
    let kb = vec![vec![1.0, -1.0], vec![-1.0, 1.0]];
    let m = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
    let (u0, v0) = ([1.0, -0.5], [0.2, 0.4]);
    let mut a = nalgebra::DMatrix::<f64>::zeros(4, 4);
    for i in 0..2 {
        a[(i, i + 2)] = 1.0;
        for j in 0..2 {
            a[(i + 2, j)] = -k[i][j];
            a[(i + 2, j + 2)] = -beta_b * kb[i][j];
        }
    }
    let z0 = nalgebra::DVector::from_vec(vec![u0[0], u0[1], v0[0], v0[1]]);
    let exact: Vec<nalgebra::DVector<f64>> = (0..=n0).map(|i| (&a * (i as f64 * dt0)).exp() * &z0).collect();
    for method in Method::ALL {
        let mut e = [0.0; 3];
        for (level, err) in e.iter_mut().enumerate() {
            let refine = 1 << level;
            let mut t = settings(method, dt0 / refine as f64);
            t.bem_rayleigh_beta = beta_b;
            let hist = run_oscillator_with_bem(&t, &m, &k, Some(&kb), |_| vec![0.0; 2], &u0, &v0, n0 * refine);
            *err = (0..=n0)
                .flat_map(|i| (0..2).map(move |c| (i, c)))
                .map(|(i, c)| (hist[i * refine].u[c] - exact[i][c]).abs())
                .fold(0.0, f64::max);
        }
        // The orders of the Rayleigh-damped test above (2, and 1 for
        // newmark-modified) in the same ±5 % band (measured 4.00-4.05,
        // 2.01-2.02).
        assert_refinement_ratios(method, "BEM-damped", e);
        // With K_B = K the confined damping is the Rayleigh β: same history
        // to round-off (the plumbing through K*, the right-hand sides and
        // the explicit accelerations is the same).
        let (mut tb, mut tr) = (settings(method, dt0), settings(method, dt0));
        tb.bem_rayleigh_beta = beta_b;
        tr.rayleigh_beta = beta_b;
        let hb = run_oscillator_with_bem(&tb, &m, &k, Some(&k), |_| vec![0.0; 2], &u0, &v0, 64);
        let hr = run_oscillator(&tr, &m, &k, |_| vec![0.0; 2], &u0, &v0, 64);
        for (x, y) in hb.iter().zip(&hr) {
            for c in 0..2 {
                assert!((x.u[c] - y.u[c]).abs() < 1e-13, "{method}: {} vs {}", x.u[c], y.u[c]);
            }
        }
    }
}

#[test]
fn damped_explicit_limit_is_where_the_free_vibration_starts_to_grow() {
    // 2 at ξ = 0 (the central difference's limit); with damping, runs of the
    // real scheme at 0.99 and 1.02 of the computed limit stay bounded and
    // grow (over 20 000 steps from u = 1: a radius 1 + ε grows by e^{2e4 ε}).
    assert!((explicit_stability_limit(0.0) - 2.0).abs() < 1e-9);
    for xi in [0.05, 0.2, 0.5] {
        let lim = explicit_stability_limit(xi);
        let peak = |om: f64| {
            let mut t = settings(Method::Verlet, om);
            t.rayleigh_beta = 2.0 * xi; // ω = 1: ξ = β/2
            t.force = true;
            run_oscillator(&t, &[vec![1.0]], &[vec![1.0]], |_| vec![0.0], &[1.0], &[0.0], 20_000)
                .iter()
                .map(|s| s.u[0].abs())
                .fold(0.0, f64::max)
        };
        let (below, above) = (peak(0.99 * lim), peak(1.02 * lim));
        println!("ξ = {xi}: Ω_crit = {lim:.4}, peak |u| {below:.3e} below, {above:.3e} above");
        assert!(below <= 1.0 + 1e-9, "ξ = {xi}: grows below the limit: {below}");
        assert!(above > 1e3, "ξ = {xi}: does not grow above the limit: {above}");
    }
}

// ---------------------------------------------------------------------------
// 3. Numerical dissipation: observed decay per step against the spectral
// radius of the theory above.

/// Displacements of the free vibration ü + u = 0 from u = 1, v = 0 with
/// Δt = Ω (ω = 1), steps 0..=n.
fn free_vibration(t: &TimeSettings, n: usize) -> Vec<f64> {
    run_oscillator(t, &[vec![1.0]], &[vec![1.0]], |_| vec![0.0], &[1.0], &[0.0], n)
        .iter()
        .map(|s| s.u[0])
        .collect()
}

/// Observed decay (or growth) of the solution per step over steps n0..n1.
///
/// When a complex pair λ, λ̄ dominates, u_n = |c| ρⁿ cos(nφ + ψ) beats, but
/// D_n = u_n² − u_{n−1} u_{n+1} = |c|² ρ²ⁿ sin²φ does not, so
/// ρ = (D_{n1}/D_{n0})^{1/(2(n1 − n0))}. When a real root dominates,
/// u_n ≈ c λⁿ and ρ = |u_{n1}/u_{n0}|^{1/(n1 − n0)}.
fn observed_radius(u: &[f64], n0: usize, n1: usize, complex: bool) -> f64 {
    let span = (n1 - n0) as f64;
    if complex {
        let d = |n: usize| u[n] * u[n] - u[n - 1] * u[n + 1];
        (d(n1) / d(n0)).abs().powf(0.5 / span)
    } else {
        (u[n1] / u[n0]).abs().powf(1.0 / span)
    }
}

/// Runs the scheme of `t` at Ω and returns (observed, theoretical) ρ.
///
/// The dominant roots are those of modulus ρ; they are a complex pair unless
/// a single real root dominates. (Generalized-α with ρ∞ = 1 adds the real
/// root −1 to its unit-modulus pair, but a consistent start does not excite
/// it: its mode is the residual a + ω²u, which stays zero.) The window
/// starts once the other roots have died out, qⁿ⁰ < 1e-13 with q = |μ|/ρ for
/// the largest of them, lasts up to 400 steps, and stops before ρ²ⁿ leaves
/// [1e-250, 1e250].
fn decay(t: &TimeSettings, big_omega: f64) -> (f64, f64) {
    let mut t = t.clone();
    t.dt = big_omega;
    let roots = theory_roots(&t, big_omega);
    let rho = spectral_radius(&roots);
    let dominant = |r: &C64| r.norm() > rho * (1.0 - 1e-9);
    let complex = roots.iter().any(|r| dominant(r) && r.im.abs() > 1e-9 * rho);
    let q = roots
        .iter()
        .filter(|r| !dominant(r))
        .map(|r| r.norm() / rho)
        .fold(0.0, f64::max);
    let n0 = if q > 0.0 {
        ((1e-13f64).ln() / q.ln()).ceil().max(5.0) as usize
    } else {
        5
    };
    let n1 = (n0 + 400).min((250.0 * 10f64.ln() / (2.0 * rho.ln().abs())) as usize);
    assert!(n1 >= n0 + 50, "window [{n0}, {n1}] too short at Ω = {big_omega}");
    let u = free_vibration(&t, n1 + 1);
    (observed_radius(&u, n0, n1, complex), rho)
}

/// |observed − theoretical ρ| allowed: both measures are exact for the
/// dominant root up to rounding and the 1e-13 left of the subdominant
/// roots; the theoretical ρ carries the eigensolver's error, ≲ 1e-12 even for
/// generalized-α's clustered roots at Ω = 100. Any real discrepancy in a
/// scheme's dissipation is orders of magnitude larger.
const DECAY_TOL: f64 = 1e-10;

/// Runs [`decay`], prints and asserts observed = theory; returns theory's ρ.
fn check_decay(label: &str, t: &TimeSettings, big_omega: f64) -> f64 {
    let (observed, theory) = decay(t, big_omega);
    println!("{label:28} Ω = {big_omega:<6} observed ρ {observed:.12}  theory {theory:.12}");
    assert!(
        (observed - theory).abs() < DECAY_TOL,
        "{label} at Ω = {big_omega}: observed ρ {observed:.12}, theory {theory:.12}"
    );
    theory
}

#[test]
fn newmark_dissipation_matches_its_characteristic_polynomial() {
    // Average acceleration (γ = ½, β = ¼): |λ| = 1 for every Ω, no decay.
    let t = settings(Method::Newmark, 1.0);
    for big_omega in [0.5, 10.0, 100.0] {
        let rho = check_decay("newmark (½, ¼)", &t, big_omega);
        assert!((rho - 1.0).abs() < 1e-14, "average acceleration ρ = {rho}");
    }
    // The paper's γ = 0.7, β = 0.5: ρ < 1, tending to ρ∞ = √((½ − γ + β)/β)
    // = √0.6 (the Ω → ∞ limit of the polynomial: its roots' product).
    let t = settings(Method::NewmarkModified, 1.0);
    for big_omega in [0.5, 10.0, 100.0, 1e4] {
        let rho = check_decay("newmark-modified (0.7, 0.5)", &t, big_omega);
        assert!(rho < 1.0);
    }
    let rho_inf = spectral_radius(&theory_roots(&t, f64::INFINITY));
    assert!((rho_inf - 0.6f64.sqrt()).abs() < 1e-15, "ρ∞ = {rho_inf}");
    // The case's overrides reach the scheme: γ = 0.55, β = 0.3 (2β ≥ γ ≥ ½:
    // unconditionally stable, dissipative), ρ∞ = √(0.25/0.3) ≈ 0.913.
    let mut t = settings(Method::Newmark, 1.0);
    t.newmark_gamma = Some(0.55);
    t.newmark_beta = Some(0.3);
    for big_omega in [0.5, 10.0, 100.0] {
        check_decay("newmark (0.55, 0.3)", &t, big_omega);
    }
    let rho_inf = spectral_radius(&theory_roots(&t, f64::INFINITY));
    assert!((rho_inf - (0.25f64 / 0.3).sqrt()).abs() < 1e-15, "ρ∞ = {rho_inf}");
}

#[test]
fn houbolt_dissipation_matches_its_characteristic_polynomial() {
    // (2 + Ω²) λ³ − 5 λ² + 4 λ − 1 = 0: ρ falls with Ω, to 0 at Ω = ∞
    // (λ³ = 0). The observed ρ at Ω = 10 already is ≈ 0.24.
    let t = settings(Method::Houbolt, 1.0);
    let mut last = 1.0;
    for big_omega in [0.5, 2.0, 10.0] {
        let rho = check_decay("houbolt", &t, big_omega);
        assert!(rho < last, "ρ({big_omega}) = {rho} does not fall");
        last = rho;
    }
    for big_omega in [1e3, 1e6] {
        // All three roots ~ Ω^{−2/3} for large Ω (λ³ ≈ 1/Ω²), the largest
        // by a factor 1 + O(Ω^{−2/3}), so 2 Ω^{−2/3} bounds ρ.
        let rho = spectral_radius(&theory_roots(&t, big_omega));
        println!("houbolt                      Ω = {big_omega:<6} theory ρ {rho:.6}");
        assert!(
            rho < last && rho < 2.0 * big_omega.powf(-2.0 / 3.0),
            "ρ({big_omega}) = {rho}"
        );
        last = rho;
    }
}

#[test]
fn wilson_dissipation_matches_its_amplification_matrix() {
    for theta in [1.4, 2.0] {
        let mut t = settings(Method::Wilson, 1.0);
        t.wilson_theta = theta;
        for big_omega in [0.5, 10.0, 100.0] {
            check_decay(&format!("wilson θ = {theta}"), &t, big_omega);
        }
        // θ ≥ 1.37: unconditionally stable (Bathe §9.4), ρ < 1 up to Ω = ∞.
        for big_omega in [1e3, 1e6, f64::INFINITY] {
            let rho = spectral_radius(&theory_roots(&t, big_omega));
            assert!(rho < 1.0, "θ = {theta}: ρ({big_omega}) = {rho}");
        }
    }
}

/// `u_{k+3} + c₂ u_{k+2} + c₁ u_{k+1} + c₀ u_k = 0` fitted to the sequence at
/// k = n, n+1, n+2: the characteristic polynomial the run obeys (exact
/// when it has three modes).
fn observed_char_poly3(u: &[f64], n: usize) -> [f64; 3] {
    let scale = 1.0 / u[n].abs();
    let hankel = Matrix3::from_fn(|i, j| u[n + i + 2 - j] * scale);
    let rhs = nalgebra::Vector3::from_fn(|i, _| -u[n + i + 3] * scale);
    let c = hankel.lu().solve(&rhs).expect("three modes are excited");
    [c[0], c[1], c[2]]
}

#[test]
fn generalized_alpha_dissipation_matches_chung_hulbert() {
    for rho_inf in [0.8, 0.5] {
        let mut t = settings(Method::GeneralizedAlpha, 1.0);
        t.rho_inf = rho_inf;
        for big_omega in [0.5, 10.0, 100.0] {
            check_decay(&format!("generalized-α ρ∞ = {rho_inf}"), &t, big_omega);
        }
        // Chung & Hulbert choose α_m, α_f so that at Ω = ∞ the amplification
        // has the triple eigenvalue −ρ∞: det(λI − A∞) = (λ + ρ∞)³.
        let expected = [3.0 * rho_inf, 3.0 * rho_inf.powi(2), rho_inf.powi(3)];
        let theory = char_poly3(&implicit_amplification(&t, f64::INFINITY));
        // Exact coefficients of a 3×3 of O(1) entries: rounding only.
        for (c, e) in theory.iter().zip(expected) {
            assert!(
                (c - e).abs() < 1e-14,
                "ρ∞ = {rho_inf}: A∞ polynomial {theory:?}, expected {expected:?}"
            );
        }
        // The run at Ω = 10⁸ (whose polynomial differs from A∞'s by O(1/Ω²)):
        // (a) the three-term recurrence fitted to its first six displacements
        //     (exact for a sequence of three modes) is (λ + ρ∞)³, to the
        //     rounding of the Hankel solve, ≲ 1e-12 at n = 0 (later the n²
        //     mode swamps the others and the fit loses digits);
        t.dt = 1e8;
        let u = free_vibration(&t, 801);
        let fitted = observed_char_poly3(&u, 0);
        println!("generalized-α ρ∞ = {rho_inf}: fitted polynomial {fitted:?}, (λ + ρ∞)³ {expected:?}");
        for (c, e) in fitted.iter().zip(expected) {
            assert!((c - e).abs() < 1e-9, "ρ∞ = {rho_inf}: fitted polynomial {fitted:?}");
        }
        // (b) over many steps, the amplitude decays by ρ∞ per step: with the
        //     triple root, u_n = (−ρ∞)ⁿ p(n), p quadratic, so the ratio over
        //     [n0, n1] divided by (n1/n0)² is ρ∞ up to (α + β)/(n0 n1) of
        //     p(n) = c (n + α)(n + β), α, β = O(1) set by the first steps:
        //     ~1e-5 here, and 1e-3 ≪ the distance to any other ρ∞ tested.
        let (n0, n1) = (400, 800);
        let span = (n1 - n0) as f64;
        let observed = (u[n1] / u[n0]).abs().powf(1.0 / span) / (n1 as f64 / n0 as f64).powf(2.0 / span);
        println!("generalized-α ρ∞ = {rho_inf}: observed decay per step at Ω = 1e8: {observed:.8}");
        assert!((observed - rho_inf).abs() < 1e-3, "ρ∞ = {rho_inf}: observed {observed}");
    }
    // ρ∞ = 1 (α_m = α_f = ½, the trapezoidal rule): no decay.
    let mut t = settings(Method::GeneralizedAlpha, 1.0);
    t.rho_inf = 1.0;
    for big_omega in [0.5, 10.0, 100.0] {
        let rho = check_decay("generalized-α ρ∞ = 1", &t, big_omega);
        // The eigensolver's error for the clustered unit roots, see DECAY_TOL.
        assert!((rho - 1.0).abs() < 1e-11, "ρ = {rho}");
    }
}

#[test]
fn explicit_schemes_conserve_below_and_diverge_above_the_stability_limit() {
    for method in [Method::Cdm, Method::Verlet] {
        let t = settings(method, 1.0);
        // λ² − (2 − Ω²) λ + 1 = 0: a unit-modulus pair for Ω < 2 ...
        for big_omega in [0.5, 1.9] {
            let rho = check_decay(method.name(), &t, big_omega);
            assert!((rho - 1.0).abs() < 1e-15);
        }
        // ... and real roots λ λ' = 1 beyond: |λ| = ((Ω² − 2) + Ω√(Ω² − 4))/2
        // = 1.877 at Ω = 2.1, the observed growth per step.
        let rho = check_decay(method.name(), &t, 2.1);
        let expected = (2.1f64.powi(2) - 2.0 + 2.1 * (2.1f64.powi(2) - 4.0).sqrt()) / 2.0;
        assert!((rho - expected).abs() < 1e-14 && rho > 1.8, "ρ(2.1) = {rho}");
    }
}

#[test]
fn implicit_schemes_are_unconditionally_stable() {
    // Ω = 100, 1000 steps, from u = 1, v = 0: the state never grows. For the
    // energy-like norm E = u² + (v/ω)² (ω = 1) of the last 500 steps, against the
    // largest of the first ten (Wilson-θ overshoots in its first steps,
    // Hilber & Hughes 1978, so step 0 alone is no bound); average
    // acceleration conserves E exactly, so only rounding (1e-9) is allowed.
    let big_omega = 100.0;
    for method in [
        Method::Newmark,
        Method::NewmarkModified,
        Method::Houbolt,
        Method::Wilson,
        Method::GeneralizedAlpha,
    ] {
        let t = settings(method, big_omega);
        let hist = run_oscillator(&t, &[vec![1.0]], &[vec![1.0]], |_| vec![0.0], &[1.0], &[0.0], 1000);
        let energy: Vec<f64> = hist.iter().map(|s| s.u[0].powi(2) + s.v[0].powi(2)).collect();
        assert!(energy.iter().all(|e| e.is_finite()), "{method}: non-finite state");
        let early = energy[..10].iter().copied().fold(0.0, f64::max);
        let late = energy[500..].iter().copied().fold(0.0, f64::max);
        println!("{method:18} Ω = 100: max E over steps 0..10 {early:.3e}, over 500..1000 {late:.3e}");
        assert!(
            late <= early * (1.0 + 1e-9),
            "{method}: E grows from {early:e} to {late:e}"
        );
        // The theory agrees: ρ ≤ 1 at Ω = 100 (= 1 only for average
        // acceleration, up to rounding).
        assert!(spectral_radius(&theory_roots(&t, big_omega)) <= 1.0 + 1e-12);
    }
}

// ---------------------------------------------------------------------------
// 4. Two DOFs with a non-diagonal (consistent-like, SPD) mass matrix.

fn two_dof() -> ([Vec<f64>; 2], [Vec<f64>; 2]) {
    ([vec![2.0, 0.5], vec![0.5, 1.0]], [vec![6.0, -2.0], vec![-2.0, 4.0]])
}

/// Closed-form modes of K φ = λ M φ (2×2): λ from
/// det(K − λM) = det M λ² − (k₁₁m₂₂ + k₂₂m₁₁ − 2k₁₂m₁₂) λ + det K = 0,
/// φ ⟂ the first row of K − λM, scaled to φᵀMφ = 1.
fn modes(m: &[Vec<f64>], k: &[Vec<f64>]) -> [(f64, [f64; 2]); 2] {
    let a = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    let b = -(k[0][0] * m[1][1] + k[1][1] * m[0][0] - 2.0 * k[0][1] * m[0][1]);
    let c = k[0][0] * k[1][1] - k[0][1] * k[1][0];
    let disc = (b * b - 4.0 * a * c).sqrt();
    [(-b - disc) / (2.0 * a), (-b + disc) / (2.0 * a)].map(|lambda| {
        let phi = [-(k[0][1] - lambda * m[0][1]), k[0][0] - lambda * m[0][0]];
        let mass = quad_form(m, &phi, &phi);
        (lambda, phi.map(|x| x / mass.sqrt()))
    })
}

fn quad_form(a: &[Vec<f64>], x: &[f64; 2], y: &[f64; 2]) -> f64 {
    (0..2).map(|i| (0..2).map(|j| x[i] * a[i][j] * y[j]).sum::<f64>()).sum()
}

#[test]
fn every_scheme_follows_a_two_dof_consistent_mass_system() {
    let (m, k) = two_dof();
    let force = [0.0, 1.0];
    let md = modes(&m, &k);
    // The closed form is right: K φ = λ M φ, φᵢᵀ M φⱼ = δᵢⱼ, and the modal
    // static sum Σ φ (φᵀF)/λ equals K⁻¹F (2×2 inverse), all to rounding.
    for (lambda, phi) in md {
        for i in 0..2 {
            let r: f64 = (0..2).map(|j| (k[i][j] - lambda * m[i][j]) * phi[j]).sum();
            assert!(r.abs() < 1e-12, "residual {r}");
        }
    }
    assert!(quad_form(&m, &md[0].1, &md[1].1).abs() < 1e-14);
    let det_k = k[0][0] * k[1][1] - k[0][1] * k[1][0];
    let static_u = [
        (k[1][1] * force[0] - k[0][1] * force[1]) / det_k,
        (k[0][0] * force[1] - k[1][0] * force[0]) / det_k,
    ];
    // q_i = φᵢᵀF/λᵢ: u(t) = Σᵢ φᵢ qᵢ (1 − cos ωᵢ t) for the step load F.
    let q = md.map(|(lambda, phi)| (phi[0] * force[0] + phi[1] * force[1]) / lambda);
    for (d, expected) in static_u.iter().enumerate() {
        let s = md[0].1[d] * q[0] + md[1].1[d] * q[1];
        assert!((s - expected).abs() < 1e-14, "static {s} vs {expected}");
    }
    // Both modes take a real part in the response (mode 2 ~60 % of mode 1).
    let modal = [0, 1].map(|i| md[i].1[0].abs().max(md[i].1[1].abs()) * q[i].abs());
    assert!(modal[1] > 0.2 * modal[0], "modal displacement amplitudes {modal:?}");
    let omegas = md.map(|(lambda, _)| lambda.sqrt());
    println!("2-DOF: ω = {omegas:?}, modal static amplitudes {q:?}");

    // Ω_max = ω₂Δt = 0.028 (the explicit limit is Ω < 2), t = 10: ω₂t = 28.
    let (dt, n) = (0.01, 1000);
    for method in Method::ALL {
        let t = settings(method, dt);
        let hist = run_oscillator(&t, &m, &k, |_| force.to_vec(), &[0.0, 0.0], &[0.0, 0.0], n);
        for d in 0..2 {
            let err = hist
                .iter()
                .map(|s| {
                    let exact: f64 = (0..2)
                        .map(|i| md[i].1[d] * q[i] * (1.0 - (omegas[i] * s.t).cos()))
                        .sum();
                    (s.u[d] - exact).abs()
                })
                .fold(0.0, f64::max);
            // Each mode is a free oscillation about the static state.
            let components = [(md[0].1[d] * q[0], omegas[0]), (md[1].1[d] * q[1], omegas[1])];
            let tol = drift_tolerance(&t, &components, n);
            println!(
                "{method:18} 2-DOF u[{d}] err {err:.3e}  tol {tol:.3e}  err/tol {:.2}",
                err / tol
            );
            assert!(err < tol, "{method} DOF {d}: max error {err:e} > {tol:e}");
        }
    }
}

// ---------------------------------------------------------------------------
// 5. CDM and velocity Verlet are one scheme.

#[test]
fn cdm_and_verlet_produce_the_same_displacements() {
    // Algebraically identical (Verlet's v_n = (u_n − u_{n−1})/Δt + Δt/2 a_n
    // turns its update into 2u_n − u_{n−1} + Δt² a_n, and both start from
    // u₁ = u₀ + Δt v₀ + Δt²/2 a₀): they differ by rounding only, which
    // ~2000 steps of O(1) operations keep near 1e-13 of the response.
    let (m, k) = two_dof();
    type Load = fn(f64) -> Vec<f64>;
    let loads: [(&str, Load, [f64; 2], [f64; 2]); 3] = [
        ("step", |_| vec![1.0, 0.5], [0.0, 0.0], [0.0, 0.0]),
        (
            "harmonic",
            |t| vec![(1.3 * t).sin(), -0.5 * (1.3 * t).sin()],
            [0.0, 0.0],
            [0.0, 0.0],
        ),
        ("free", |_| vec![0.0, 0.0], [0.2, -0.1], [0.5, 0.3]),
    ];
    for (name, f, u0, v0) in loads {
        let run = |method| run_oscillator(&settings(method, 0.01), &m, &k, f, &u0, &v0, 2000);
        let (cdm, verlet) = (run(Method::Cdm), run(Method::Verlet));
        let scale = cdm.iter().flat_map(|s| s.u.iter()).fold(0.0f64, |a, u| a.max(u.abs()));
        let diff = cdm
            .iter()
            .zip(&verlet)
            .flat_map(|(a, b)| a.u.iter().zip(&b.u).map(|(x, y)| (x - y).abs()))
            .fold(0.0, f64::max);
        println!("cdm vs verlet, {name}: max |Δu| / max |u| = {:.2e}", diff / scale);
        assert!(
            diff <= 1e-12 * scale,
            "{name}: cdm and verlet differ by {diff:e} (scale {scale:e})"
        );
    }
}

/// [`DampingMatrices::mul_acc2`] gives each vector's [`DampingMatrices::mul_acc`]
/// bit for bit (the same terms summed in the same order) on every path of
/// the products: a diagonal or factored M, K by its CSC (symmetric or not)
/// or by its row-major copy, and K_B.
#[test]
fn damping_products_of_two_vectors_equal_one_vector_at_a_time() {
    let n = 5;
    let entry = |i: usize, j: usize, sym: bool| {
        let (a, b) = if sym { (i.min(j), i.max(j)) } else { (i, j) };
        if i == j {
            4.0 + a as f64
        } else {
            (0.3 * a as f64 + 0.7 * b as f64).sin()
        }
    };
    let dense = |sym: bool| -> Vec<Vec<f64>> { (0..n).map(|i| (0..n).map(|j| entry(i, j, sym)).collect()).collect() };
    let m_diag: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| if i == j { 1.0 + i as f64 } else { 0.0 }).collect())
        .collect();
    let x0: Vec<f64> = (0..n).map(|i| (i as f64).cos()).collect();
    let x1: Vec<f64> = (0..n).map(|i| 1.0 - 0.4 * i as f64).collect();
    let damping = Damping {
        alpha: 0.5,
        beta: 1e-2,
        beta_bem: 3e-3,
    };
    for symmetric in [true, false] {
        let (M, K) = (dense_to_csc(&dense(true)), dense_to_csc(&dense(symmetric)));
        let (M_rows, K_rows, K_bem) = (Rows::from_csc(&M), Rows::from_csc(&K), Rows::from_csc(&M));
        let mut factored = new_solver(Backend::Faer, MatrixKind::Spd).unwrap();
        factored.factorize(&M).unwrap();
        let masses = [
            MassSolver::Diagonal(m_diag.iter().enumerate().map(|(i, r)| 1.0 / r[i]).collect()),
            MassSolver::Factored(factored),
        ];
        for mass in &masses {
            for k_rows in [None, Some(&K_rows)] {
                let c = DampingMatrices {
                    M: &M_rows,
                    mass,
                    K: &K,
                    K_rows: k_rows,
                    K_bem: Some(&K_bem),
                    symmetric,
                    damping,
                };
                let (mut y0, mut y1) = (vec![0.5; n], vec![-1.0; n]);
                c.mul_acc2([&x0, &x1], [&mut y0, &mut y1]);
                let (mut z0, mut z1) = (vec![0.5; n], vec![-1.0; n]);
                c.mul_acc(&x0, &mut z0);
                c.mul_acc(&x1, &mut z1);
                assert_eq!((y0, y1), (z0, z1), "symmetric {symmetric}, K_rows {}", k_rows.is_some());
            }
        }
    }
}
