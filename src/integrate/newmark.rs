//! Newmark's method (Eqs. 36–37, parameters γ = the paper's δ and β = the
//! paper's α). `K* = M/(βΔt²) + γ/(βΔt) C + K`,
//! `F* = F_{n+1} + M[u_n/(βΔt²) + v_n/(βΔt) + (1/(2β) − 1) a_n]
//!      + C[γ/(βΔt) u_n + (γ/β − 1) v_n + Δt(γ/(2β) − 1) a_n]`
//! (Bathe, *Finite Element Procedures*, Table 9.3), C the Rayleigh damping.

use super::{Damping, Integrator, State, StepCx};
use crate::error::Error;

/// Newmark with parameters (γ, β).
pub struct Newmark {
    /// γ (the paper's δ).
    pub gamma: f64,
    /// β (the paper's α).
    pub beta: f64,
    /// Rayleigh damping.
    pub damping: Damping,
}

impl Integrator for Newmark {
    fn effective_matrix(&self, dt: f64) -> Option<super::Coefs> {
        let b = self.beta;
        Some(self.damping.combine(1.0 / (b * dt * dt), self.gamma / (b * dt), 1.0))
    }

    fn step(&mut self, cx: &mut StepCx<'_>, s: &mut State) -> Result<(), Error> {
        newmark_step(self.gamma, self.beta, cx, s)
    }

    fn balanced_at_step_end(&self) -> bool {
        true
    }

    fn damp_coefficients(&self, dt: f64) -> Option<[f64; 3]> {
        Some(damp_coefficients(self.gamma, self.beta, dt))
    }

    fn newmark_parameters(&self) -> Option<(f64, f64)> {
        Some((self.gamma, self.beta))
    }
}

/// The coefficients of Newmark's damp vector
/// `d0 u_n + d1 v_n + d2 a_n = γ/(βΔt) u_n + (γ/β − 1) v_n + Δt(γ/(2β) − 1) a_n`.
fn damp_coefficients(gamma: f64, beta: f64, h: f64) -> [f64; 3] {
    [gamma / (beta * h), gamma / beta - 1.0, h * (0.5 * gamma / beta - 1.0)]
}

/// One Newmark step (shared with Houbolt's starter), compiled for AVX2
/// where the CPU has it (as the time loop's own part of the step,
/// `Simulation::advance`; the same bits).
pub(crate) fn newmark_step(gamma: f64, beta: f64, cx: &mut StepCx<'_>, s: &mut State) -> Result<(), Error> {
    #[cfg(target_arch = "x86_64")]
    if crate::cpu::has_avx2_fma() {
        // SAFETY: the CPU has the features the function is compiled for
        return unsafe { newmark_step_avx2(gamma, beta, cx, s) };
    }
    newmark_step_any(gamma, beta, cx, s)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn newmark_step_avx2(gamma: f64, beta: f64, cx: &mut StepCx<'_>, s: &mut State) -> Result<(), Error> {
    newmark_step_any(gamma, beta, cx, s)
}

#[inline(always)]
fn newmark_step_any(gamma: f64, beta: f64, cx: &mut StepCx<'_>, s: &mut State) -> Result<(), Error> {
    let h = cx.dt;
    let [c0, c1, c2] = super::newmark_coefficients(beta, h);
    // predict: tmp = c0 u + c1 v + c2 a, unless the time loop carries all
    // of M tmp (zipped slices, not indices: without bounds checks the
    // loops vectorize)
    if !cx.carries_mass_product() {
        for (((t, u), v), a) in cx.ws.tmp.iter_mut().zip(&s.u).zip(&s.v).zip(&s.a) {
            *t = c0 * u + c1 * v + c2 * a;
        }
    }
    // effective_rhs: F_{n+1} + M tmp + C damp, and solve
    if cx.carried_rhs() {
        cx.solve_kept_rhs()?;
    } else {
        cx.mass_times_tmp();
        cx.add_damping_of(damp_coefficients(gamma, beta, h), s);
        for (r, f) in cx.ws.rhs.iter_mut().zip(cx.f_np1) {
            *r += f;
        }
        cx.solve_rhs()?;
    }
    // correct
    for (((&u_new, u), v), a) in cx.ws.rhs.iter().zip(&mut s.u).zip(&mut s.v).zip(&mut s.a) {
        let a_new = c0 * (u_new - *u) - c1 * *v - c2 * *a;
        *v += h * ((1.0 - gamma) * *a + gamma * a_new);
        *a = a_new;
        *u = u_new;
    }
    s.t += h;
    Ok(())
}
