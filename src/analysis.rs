//! Static solution and natural frequencies of the discrete model.
//!
//! - `static`: `K u = F` with every load at its amplitude (time function
//!   replaced by 1) and prescribed displacements at their amplitude
//!   (prescribed velocities contribute nothing).
//! - `modes`: the lowest eigenpairs of `K φ = ω² M φ` on the free DOFs by
//!   subspace iteration with Rayleigh–Ritz (Bathe, *Finite Element
//!   Procedures*, §11.6): K is factored once, each iteration applies K⁻¹M to
//!   a block of vectors and solves the small projected problem.

#![allow(non_snake_case)]

use nalgebra::{DMatrix, SymmetricEigen};

use crate::assembly::System;
use crate::case::BcKind;
use crate::error::Error;
use crate::linsolve::{mul_into, new_solver_with, MatrixKind, SolverChoice, SolverStats};
use crate::model::{Model, PRESCRIBED};

/// A static solution.
pub struct StaticSolution {
    /// Displacement over all global DOFs, m.
    pub u_all: Vec<f64>,
    /// Reaction force of each prescribed DOF (same order as
    /// `model.dofs.prescribed`), N: `R_p = (K u)_p − F_p`.
    pub reactions: Vec<f64>,
    /// Solver counters.
    pub stats: SolverStats,
}

/// Solves `K u = F` with all time functions set to 1.
pub fn static_solve(model: &Model, sys: &System, solver: impl Into<SolverChoice>) -> Result<StaticSolution, Error> {
    let n = sys.n();
    let u_p: Vec<f64> = model
        .dofs
        .prescribed
        .iter()
        .map(|p| match p.kind {
            BcKind::Displacement => p.value,
            BcKind::Velocity => 0.0,
        })
        .collect();
    let mut f = vec![0.0; n];
    sys.load_into(|_| 1.0, Some(&u_p), &mut f);
    let mut solver = new_solver_with(solver.into(), sys.kind())?;
    solver.factorize(&sys.K)?;
    solver.solve_in_place(&mut f)?;
    let mut u_all = vec![0.0; model.n_dofs()];
    for (g, slot) in u_all.iter_mut().enumerate() {
        let k = model.dofs.free_of[g];
        if k != PRESCRIBED {
            *slot = f[k];
        }
    }
    for (p, v) in model.dofs.prescribed.iter().zip(&u_p) {
        u_all[p.dof] = *v;
    }
    let mut reactions = vec![0.0; u_p.len()];
    for &(p, g, v) in &sys.K_p {
        reactions[p] += v * u_all[g];
    }
    for &(p, v, _) in &sys.loads_p {
        reactions[p] -= v;
    }
    Ok(StaticSolution {
        u_all,
        reactions,
        stats: solver.stats().clone(),
    })
}

/// Natural frequencies with their convergence record.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Modes {
    /// Lowest circular frequencies ω, rad/s, ascending (for a complex
    /// eigenvalue ω² = 1/λ, the real part of ω).
    pub omega: Vec<f64>,
    /// Imaginary part of each ω, rad/s (zero for a symmetric system; for
    /// the unsymmetric BEM system a non-zero value flags a complex pair).
    pub omega_imag: Vec<f64>,
    /// Subspace iterations used.
    pub iterations: usize,
    /// Largest relative change of the requested ω² in the last iteration.
    pub converged_to: f64,
}

/// The `count` lowest natural frequencies (rad/s). Needs a free body that
/// is restrained against rigid motion (K positive definite).
pub fn natural_frequencies(sys: &System, count: usize, solver: impl Into<SolverChoice>) -> Result<Modes, Error> {
    let choice = solver.into();
    let n = sys.n();
    let count = count.min(n);
    let p = (2 * count).max(count + 8).min(n);
    if !sys.symmetric {
        return unsymmetric_frequencies(sys, count, p, choice);
    }
    let mut solver = new_solver_with(choice, MatrixKind::Spd)?;
    solver.factorize(&sys.K)?;
    let mut X = start_block(n, p);
    let (mut col, mut tmp) = (vec![0.0; n], vec![0.0; n]);
    let mut prev = vec![f64::INFINITY; count];
    let mut change = f64::INFINITY;
    let mut omega2 = Vec::new();
    let mut iterations = 0;
    for it in 0..500 {
        iterations = it + 1;
        // Y = K⁻¹ M X
        let mut Y = DMatrix::<f64>::zeros(n, p);
        for j in 0..p {
            col.copy_from_slice(X.column(j).as_slice());
            mul_into(&sys.M, sys.symmetric, &col, &mut tmp);
            solver.solve_in_place(&mut tmp)?;
            Y.column_mut(j).copy_from_slice(&tmp);
        }
        // Rayleigh–Ritz: Kr = Yᵀ K Y, Mr = Yᵀ M Y
        let (mut KY, mut MY) = (DMatrix::<f64>::zeros(n, p), DMatrix::<f64>::zeros(n, p));
        for j in 0..p {
            col.copy_from_slice(Y.column(j).as_slice());
            mul_into(&sys.K, sys.symmetric, &col, &mut tmp);
            KY.column_mut(j).copy_from_slice(&tmp);
            mul_into(&sys.M, sys.symmetric, &col, &mut tmp);
            MY.column_mut(j).copy_from_slice(&tmp);
        }
        let Kr = symmetrize(Y.transpose() * &KY);
        let Mr = symmetrize(Y.transpose() * &MY);
        let L = Mr
            .clone()
            .cholesky()
            .ok_or_else(|| Error::Solver("modes: projected mass matrix is not positive definite".into()))?
            .l();
        let Linv = L
            .clone()
            .try_inverse()
            .ok_or_else(|| Error::Solver("modes: singular projected mass".into()))?;
        let C = symmetrize(&Linv * Kr * Linv.transpose());
        let eig = SymmetricEigen::new(C);
        let mut order: Vec<usize> = (0..p).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let Q = Linv.transpose() * &eig.eigenvectors;
        let mut Xn = DMatrix::<f64>::zeros(n, p);
        for (k, &j) in order.iter().enumerate() {
            let v = &Y * Q.column(j);
            Xn.column_mut(k).copy_from(&v);
        }
        X = Xn;
        omega2 = order.iter().map(|&j| eig.eigenvalues[j]).collect();
        change = (0..count)
            .map(|k| ((omega2[k] - prev[k]) / omega2[k]).abs())
            .fold(0.0, f64::max);
        prev.copy_from_slice(&omega2[..count]);
        if change < 1e-12 {
            break;
        }
    }
    if change > 1e-8 {
        return Err(Error::Solver(format!(
            "modes: subspace iteration did not converge (relative change {change:.1e} after {iterations} iterations)"
        )));
    }
    Ok(Modes {
        omega: omega2[..count].iter().map(|w2| w2.max(0.0).sqrt()).collect(),
        omega_imag: vec![0.0; count],
        iterations,
        converged_to: change,
    })
}

/// Start block of the subspace iterations: smooth and rough deterministic vectors.
fn start_block(n: usize, p: usize) -> DMatrix<f64> {
    DMatrix::<f64>::from_fn(n, p, |i, j| {
        let x = (i + 1) as f64 / n as f64;
        ((j + 1) as f64 * std::f64::consts::PI * x).sin() + 0.01 * ((i * 7 + j * 13) % 17) as f64
    })
}

/// Subspace iteration on `A = K⁻¹M` for the unsymmetric (BEM) system:
/// `Q ← orth(A Q)`, Ritz values from the eigenvalues of the small `Qᵀ A Q`
/// (real Schur form, complex pairs allowed). `λ = 1/ω²`, so the largest |λ|
/// are the lowest frequencies.
fn unsymmetric_frequencies(sys: &System, count: usize, p: usize, choice: SolverChoice) -> Result<Modes, Error> {
    let n = sys.n();
    let mut solver = new_solver_with(choice, MatrixKind::General)?;
    solver.factorize(&sys.K)?;
    let (mut col, mut tmp) = (vec![0.0; n], vec![0.0; n]);
    let mut apply = |X: &DMatrix<f64>| -> Result<DMatrix<f64>, Error> {
        let mut Y = DMatrix::<f64>::zeros(n, X.ncols());
        for j in 0..X.ncols() {
            col.copy_from_slice(X.column(j).as_slice());
            mul_into(&sys.M, false, &col, &mut tmp);
            solver.solve_in_place(&mut tmp)?;
            Y.column_mut(j).copy_from_slice(&tmp);
        }
        Ok(Y)
    };
    let mut Q = start_block(n, p).qr().q();
    let mut prev = vec![f64::INFINITY; count];
    let (mut change, mut iterations) = (f64::INFINITY, 0);
    let mut ritz: Vec<nalgebra::Complex<f64>> = Vec::new();
    for it in 0..500 {
        iterations = it + 1;
        let AQ = apply(&Q)?;
        let Hm = Q.transpose() * &AQ;
        let schur = nalgebra::linalg::Schur::try_new(Hm, 1e-14, 10_000)
            .ok_or_else(|| Error::Solver("modes: the projected eigenproblem did not converge".into()))?;
        ritz = schur.complex_eigenvalues().iter().copied().collect();
        ritz.sort_by(|a, b| b.norm().total_cmp(&a.norm()));
        change = (0..count)
            .map(|k| ((ritz[k].norm() - prev[k]) / ritz[k].norm()).abs())
            .fold(0.0, f64::max);
        for k in 0..count {
            prev[k] = ritz[k].norm();
        }
        Q = AQ.qr().q();
        if change < 1e-12 {
            break;
        }
    }
    if change > 1e-8 {
        return Err(Error::Solver(format!(
            "modes: subspace iteration did not converge (relative change {change:.1e} after {iterations} iterations)"
        )));
    }
    // ω = sqrt(1/λ) on the principal branch
    let omega: Vec<nalgebra::Complex<f64>> = ritz[..count]
        .iter()
        .map(|l| (nalgebra::Complex::new(1.0, 0.0) / l).sqrt())
        .collect();
    Ok(Modes {
        omega: omega.iter().map(|w| w.re).collect(),
        omega_imag: omega.iter().map(|w| w.im).collect(),
        iterations,
        converged_to: change,
    })
}

/// Largest system the dense spectrum is computed for (DOFs): the real
/// Schur form costs ~25 n³ flops, a few seconds at 3000.
pub const SPECTRUM_MAX_DOFS: usize = 3000;

/// The whole spectrum `λ = ω²` of `K φ = λ M φ` (dense), and what it means
/// for time stepping. An eigenvalue off the positive real axis is a mode
/// the semi-discrete system itself lets grow: `e^{i√λ t}` with
/// `Im √λ ≠ 0`. The central difference and Verlet schemes amplify such a
/// mode at any Δt (their roots have product 1, so one leaves the unit
/// circle), dissipative implicit schemes survive it only if their numerical
/// damping at `√λ Δt` exceeds the growth rate.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Spectrum {
    /// Number of eigenvalues (free DOFs).
    pub n: usize,
    /// Eigenvalues that are complex (|Im λ| > 1e-9 |λ|).
    pub n_complex: usize,
    /// Real or complex eigenvalues with negative real part.
    pub n_negative_real: usize,
    /// Largest |λ|, rad²/s²; `2/√` of it is the explicit step limit when the
    /// spectrum is real and positive.
    pub max_abs: f64,
    /// Largest growth rate `|Im √λ|` over all modes, 1/s.
    pub max_growth_rate: f64,
    /// `√|λ|` of the mode with that growth rate, rad/s.
    pub fastest_growing_omega: f64,
    /// The smallest stiffness-proportional Rayleigh damping β (s) under
    /// which every mode decays: a mode `e^{st}` of `s² + βλ s + λ = 0` has
    /// `Re s ≈ |Im √λ| − β Re λ / 2`, so `β > 2 |Im √λ| / Re λ` for all λ
    /// (0 when the spectrum is real and positive; infinite when some
    /// `Re λ ≤ 0`, which no β fixes).
    pub min_stiffness_damping: f64,
    /// All eigenvalues `[Re λ, Im λ]`, by increasing |λ|.
    pub eigenvalues: Vec<[f64; 2]>,
}

/// The dense spectrum of `M⁻¹K` (systems up to [`SPECTRUM_MAX_DOFS`]).
pub fn spectrum(sys: &System) -> Result<Spectrum, Error> {
    let n = sys.n();
    if n > SPECTRUM_MAX_DOFS {
        return Err(Error::Solver(format!(
            "modes --spectrum: {n} free DOFs; the dense spectrum is limited to {SPECTRUM_MAX_DOFS}"
        )));
    }
    // The shared pattern stores both triangles, symmetric system or not.
    let dense = |a: &sprs::CsMat<f64>| {
        let mut d = DMatrix::<f64>::zeros(n, n);
        for (j, col) in a.outer_iterator().enumerate() {
            for (i, &v) in col.iter() {
                d[(i, j)] += v;
            }
        }
        d
    };
    let (K, M) = (dense(&sys.K), dense(&sys.M));
    let A = M
        .lu()
        .solve(&K)
        .ok_or_else(|| Error::Solver("modes --spectrum: M is singular".into()))?;
    let schur = nalgebra::linalg::Schur::try_new(A, 1e-14, 100_000)
        .ok_or_else(|| Error::Solver("modes --spectrum: the eigenvalue iteration did not converge".into()))?;
    let mut lam: Vec<nalgebra::Complex<f64>> = schur.complex_eigenvalues().iter().copied().collect();
    lam.sort_by(|a, b| a.norm().total_cmp(&b.norm()));
    let max_abs = lam.last().map_or(0.0, |l| l.norm());
    let (mut max_growth_rate, mut fastest_growing_omega, mut min_beta) = (0.0_f64, 0.0, 0.0_f64);
    for l in &lam {
        let g = l.sqrt().im.abs();
        if g > max_growth_rate {
            max_growth_rate = g;
            fastest_growing_omega = l.norm().sqrt();
        }
        if g > 1e-9 * l.norm().sqrt() {
            min_beta = min_beta.max(if l.re > 0.0 { 2.0 * g / l.re } else { f64::INFINITY });
        }
    }
    Ok(Spectrum {
        n,
        n_complex: lam.iter().filter(|l| l.im.abs() > 1e-9 * l.norm()).count(),
        n_negative_real: lam.iter().filter(|l| l.re < 0.0).count(),
        max_abs,
        max_growth_rate,
        fastest_growing_omega,
        min_stiffness_damping: min_beta,
        eigenvalues: lam.iter().map(|l| [l.re, l.im]).collect(),
    })
}

fn symmetrize(a: DMatrix<f64>) -> DMatrix<f64> {
    (&a + a.transpose()) * 0.5
}
