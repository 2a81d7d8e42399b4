//! Generalized-α (Chung & Hulbert, J. Appl. Mech. 60 (1993) 371–375):
//! `M a_{n+1−α_m} + K u_{n+1−α_f} = F_{n+1−α_f}` with the Newmark update,
//! `α_m = (2ρ∞ − 1)/(ρ∞ + 1)`, `α_f = ρ∞/(ρ∞ + 1)`, `γ = ½ − α_m + α_f`,
//! `β = ¼(1 − α_m + α_f)²`: second-order accurate, with the spectral radius
//! ρ∞ at infinite frequency (ρ∞ = 1: no damping, the trapezoidal rule).
//! `K* = (1 − α_m)/(βΔt²) M + (1 − α_f) K`.

use super::{k_mul_acc, Damping, Integrator, State, StepCx};
use crate::error::Error;

/// Generalized-α.
pub struct GeneralizedAlpha {
    am: f64,
    af: f64,
    gamma: f64,
    beta: f64,
    damping: Damping,
}

impl GeneralizedAlpha {
    /// The scheme with spectral radius ρ∞ ∈ [0, 1].
    pub fn new(rho_inf: f64, damping: Damping) -> Self {
        let am = (2.0 * rho_inf - 1.0) / (rho_inf + 1.0);
        let af = rho_inf / (rho_inf + 1.0);
        Self {
            am,
            af,
            gamma: 0.5 - am + af,
            beta: 0.25 * (1.0 - am + af).powi(2),
            damping,
        }
    }
}

impl Integrator for GeneralizedAlpha {
    fn effective_matrix(&self, dt: f64) -> Option<super::Coefs> {
        let (am, af, g, b) = (self.am, self.af, self.gamma, self.beta);
        Some(
            self.damping
                .combine((1.0 - am) / (b * dt * dt), (1.0 - af) * g / (b * dt), 1.0 - af),
        )
    }

    fn step(&mut self, cx: &mut StepCx<'_>, s: &mut State) -> Result<(), Error> {
        let h = cx.dt;
        let (am, af, g, b) = (self.am, self.af, self.gamma, self.beta);
        let cm = (1.0 - am) / (b * h * h);
        // predict: tmp = cm (u + h v + h²(½ − β) a) − α_m a
        for i in 0..s.u.len() {
            let pred = s.u[i] + h * s.v[i] + h * h * (0.5 - b) * s.a[i];
            cx.ws.tmp[i] = cm * pred - am * s.a[i];
        }
        // effective_rhs: F_{n+1−α_f} + M tmp − α_f K u_n
        cx.mass_times_tmp();
        if !self.damping.is_zero() {
            // C [(1 − α_f)(γ/(βΔt) ũ − ṽ) − α_f v_n], ũ, ṽ the Newmark predictors
            for i in 0..s.u.len() {
                let pred_u = s.u[i] + h * s.v[i] + h * h * (0.5 - b) * s.a[i];
                let pred_v = s.v[i] + h * (1.0 - g) * s.a[i];
                cx.ws.damp[i] = (1.0 - af) * (g / (b * h) * pred_u - pred_v) - af * s.v[i];
            }
            cx.add_damping();
        }
        k_mul_acc(cx.K, cx.K_rows, cx.symmetric, -af, &s.u, &mut cx.ws.rhs);
        for i in 0..s.u.len() {
            cx.ws.rhs[i] += (1.0 - af) * cx.f_np1[i] + af * cx.f_n[i];
        }
        cx.solve_rhs()?;
        // correct: Newmark relations
        for i in 0..s.u.len() {
            let u_new = cx.ws.rhs[i];
            let a_new = (u_new - s.u[i] - h * s.v[i] - h * h * (0.5 - b) * s.a[i]) / (b * h * h);
            s.v[i] += h * ((1.0 - g) * s.a[i] + g * a_new);
            s.a[i] = a_new;
            s.u[i] = u_new;
        }
        s.t += h;
        Ok(())
    }
}
