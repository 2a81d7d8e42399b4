//! Velocity Verlet (SPEC §1.5; Eq. 33 of the paper is not a usable statement
//! of it): `u_{n+1} = u_n + Δt v_n + Δt²/2 a_n`, `M a_{n+1} = F_{n+1} − K u_{n+1}`,
//! `v_{n+1} = v_n + Δt/2 (a_n + a_{n+1})`.

use super::{Integrator, State, StepCx};
use crate::error::Error;

/// Velocity Verlet.
pub struct VelocityVerlet;

impl Integrator for VelocityVerlet {
    fn effective_matrix(&self, _dt: f64) -> Option<super::Coefs> {
        None
    }

    fn step(&mut self, cx: &mut StepCx<'_>, s: &mut State) -> Result<(), Error> {
        let h = cx.dt;
        for i in 0..s.u.len() {
            s.u[i] += h * s.v[i] + 0.5 * h * h * s.a[i];
            s.v[i] += 0.5 * h * s.a[i];
        }
        if !cx.damping.is_zero() {
            // the damping force with the predicted velocity v_{n+1/2} + Δt/2 a_n
            for i in 0..s.u.len() {
                cx.ws.damp[i] = s.v[i] + 0.5 * h * s.a[i];
            }
        }
        let f = cx.f_np1;
        cx.acceleration(f, &s.u, &mut s.a)?;
        for i in 0..s.u.len() {
            s.v[i] += 0.5 * h * s.a[i];
        }
        s.t += h;
        Ok(())
    }
}
