//! Wilson-θ (Eqs. 38–39): solve at `t + θΔt` with the load linearly
//! extrapolated there, `F_{n+θ} = F_n + θ(F_{n+1} − F_n)`, then interpolate
//! the acceleration back to `t + Δt`. `K* = 6M/(θΔt)² + K`.

use super::{Damping, Integrator, State, StepCx};
use crate::error::Error;

/// Wilson-θ.
pub struct WilsonTheta {
    /// θ ≥ 1.37 for unconditional stability; 1.4 by default.
    pub theta: f64,
    /// Rayleigh damping.
    pub damping: Damping,
}

impl Integrator for WilsonTheta {
    fn effective_matrix(&self, dt: f64) -> Option<super::Coefs> {
        let tau = self.theta * dt;
        Some(self.damping.combine(6.0 / (tau * tau), 3.0 / tau, 1.0))
    }

    fn step(&mut self, cx: &mut StepCx<'_>, s: &mut State) -> Result<(), Error> {
        let (h, th) = (cx.dt, self.theta);
        let tau = th * h;
        let (c0, c1) = (6.0 / (tau * tau), 6.0 / tau);
        // predict: tmp = 6/τ² u + 6/τ v + 2a
        for i in 0..s.u.len() {
            cx.ws.tmp[i] = c0 * s.u[i] + c1 * s.v[i] + 2.0 * s.a[i];
        }
        // effective_rhs: F_{n+θ} + M tmp
        cx.mass_times_tmp();
        if !self.damping.is_zero() {
            // C (3/τ u + 2 v + τ/2 a)
            for i in 0..s.u.len() {
                cx.ws.damp[i] = 3.0 / tau * s.u[i] + 2.0 * s.v[i] + 0.5 * tau * s.a[i];
            }
            cx.add_damping();
        }
        for i in 0..s.u.len() {
            cx.ws.rhs[i] += cx.f_n[i] + th * (cx.f_np1[i] - cx.f_n[i]);
        }
        cx.solve_rhs()?;
        // correct: a at t+θΔt, interpolated back to t+Δt (Eq. 38)
        for i in 0..s.u.len() {
            let a_theta = c0 * (cx.ws.rhs[i] - s.u[i]) - c1 * s.v[i] - 2.0 * s.a[i];
            let a_new = s.a[i] + (a_theta - s.a[i]) / th;
            s.u[i] += h * s.v[i] + h * h / 6.0 * (a_new + 2.0 * s.a[i]);
            s.v[i] += 0.5 * h * (s.a[i] + a_new);
            s.a[i] = a_new;
        }
        s.t += h;
        Ok(())
    }
}
