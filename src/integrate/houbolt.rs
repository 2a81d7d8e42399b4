//! Houbolt's method (Eqs. 34–35) with the corrected effective matrix
//! `K* = 2M/Δt² + K` (the paper prints `2M/Δt²`, a typo):
//! `K* u_{n+1} = F_{n+1} + M(5u_n − 4u_{n−1} + u_{n−2})/Δt²`; with Rayleigh
//! damping C, `K* += 11C/(6Δt)` and `F* += C(18u_n − 9u_{n−1} + 2u_{n−2})/(6Δt)`.
//!
//! Starting procedure: the first two steps are taken with the Newmark scheme
//! γ = 1/2, β = 1/2. It is second-order accurate and unconditionally stable,
//! and its `K* = M/(βΔt²) + K = 2M/Δt² + K` is exactly Houbolt's, so a
//! linear Houbolt run still factors once (average acceleration, β = 1/4,
//! would need a second factorization for two steps). With damping the
//! starter takes γ = 11/12, so that its `γ/(βΔt) C` matches Houbolt's
//! `11C/(6Δt)` and the factorization is still shared; the starter is then
//! first-order, for two steps, which keeps the run's second order.

use super::newmark::newmark_step;
use super::{Damping, Integrator, State, StepCx};
use crate::error::Error;

/// Houbolt with its two-step starter.
pub struct Houbolt {
    /// u_{n−1}
    prev: Vec<f64>,
    /// u_{n−2}
    prev2: Vec<f64>,
    steps: usize,
    damping: Damping,
    /// `(prev, prev2, steps)` at the last save (for re-taking a step).
    saved: (Vec<f64>, Vec<f64>, usize),
}

impl Houbolt {
    /// Houbolt for n DOFs.
    pub fn new(n: usize, damping: Damping) -> Self {
        Self {
            prev: vec![0.0; n],
            prev2: vec![0.0; n],
            steps: 0,
            damping,
            saved: (Vec::new(), Vec::new(), 0),
        }
    }
}

impl Integrator for Houbolt {
    fn effective_matrix(&self, dt: f64) -> Option<super::Coefs> {
        Some(self.damping.combine(2.0 / (dt * dt), 11.0 / (6.0 * dt), 1.0))
    }

    fn save(&mut self) {
        self.saved.0.clone_from(&self.prev);
        self.saved.1.clone_from(&self.prev2);
        self.saved.2 = self.steps;
    }

    fn restore(&mut self) {
        self.prev.copy_from_slice(&self.saved.0);
        self.prev2.copy_from_slice(&self.saved.1);
        self.steps = self.saved.2;
    }

    fn step(&mut self, cx: &mut StepCx<'_>, s: &mut State) -> Result<(), Error> {
        if self.steps < 2 {
            self.prev2.copy_from_slice(&self.prev);
            self.prev.copy_from_slice(&s.u);
            let gamma = if self.damping.is_zero() { 0.5 } else { 11.0 / 12.0 };
            newmark_step(gamma, 0.5, cx, s)?;
            self.steps += 1;
            return Ok(());
        }
        let h2 = cx.dt * cx.dt;
        // effective_rhs: F_{n+1} + M (5u_n − 4u_{n−1} + u_{n−2}) / Δt²
        for i in 0..s.u.len() {
            cx.ws.tmp[i] = (5.0 * s.u[i] - 4.0 * self.prev[i] + self.prev2[i]) / h2;
        }
        cx.mass_times_tmp();
        if !self.damping.is_zero() {
            for i in 0..s.u.len() {
                cx.ws.damp[i] = (18.0 * s.u[i] - 9.0 * self.prev[i] + 2.0 * self.prev2[i]) / (6.0 * cx.dt);
            }
            cx.add_damping();
        }
        for (r, f) in cx.ws.rhs.iter_mut().zip(cx.f_np1) {
            *r += f;
        }
        cx.solve_rhs()?;
        // correct: Eq. 34 backward differences
        for i in 0..s.u.len() {
            let (u1, u0, um1, um2) = (cx.ws.rhs[i], s.u[i], self.prev[i], self.prev2[i]);
            s.a[i] = (2.0 * u1 - 5.0 * u0 + 4.0 * um1 - um2) / h2;
            s.v[i] = (11.0 * u1 - 18.0 * u0 + 9.0 * um1 - 2.0 * um2) / (6.0 * cx.dt);
            self.prev2[i] = um1;
            self.prev[i] = u0;
            s.u[i] = u1;
        }
        s.t += cx.dt;
        self.steps += 1;
        Ok(())
    }
}
