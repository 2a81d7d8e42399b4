//! Central difference method (Eqs. 30–31): `u_{n+1} = 2u_n − u_{n−1} + Δt² a_n`
//! with `M a_n = F_n − K u_n`; started with `u_{−1} = u0 − Δt v0 + Δt²/2 a0`.
//! The velocity reported at `t_{n+1}` is the central difference
//! `(u_{n+2} − u_n)/(2Δt) = (u_{n+1} − u_n)/Δt + Δt/2 a_{n+1}`.

use super::{Integrator, State, StepCx};
use crate::error::Error;

/// Central difference with its previous displacement.
pub struct CentralDifference {
    prev: Vec<f64>,
    started: bool,
    /// `(prev, started)` at the last save (for re-taking a step).
    saved: (Vec<f64>, bool),
}

impl CentralDifference {
    /// CDM for n DOFs.
    pub fn new(n: usize) -> Self {
        Self {
            prev: vec![0.0; n],
            started: false,
            saved: (Vec::new(), false),
        }
    }
}

impl Integrator for CentralDifference {
    fn effective_matrix(&self, _dt: f64) -> Option<super::Coefs> {
        None
    }

    fn save(&mut self) {
        self.saved.0.clone_from(&self.prev);
        self.saved.1 = self.started;
    }

    fn restore(&mut self) {
        self.prev.copy_from_slice(&self.saved.0);
        self.started = self.saved.1;
    }

    fn step(&mut self, cx: &mut StepCx<'_>, s: &mut State) -> Result<(), Error> {
        let h = cx.dt;
        if !self.started {
            for i in 0..s.u.len() {
                self.prev[i] = s.u[i] - h * s.v[i] + 0.5 * h * h * s.a[i];
            }
            self.started = true;
        }
        // u_{n+1} = 2u_n − u_{n−1} + Δt² a_n
        for i in 0..s.u.len() {
            let u_new = 2.0 * s.u[i] - self.prev[i] + h * h * s.a[i];
            self.prev[i] = s.u[i];
            s.u[i] = u_new;
        }
        if !cx.damping.is_zero() {
            // the damping force with the predicted velocity
            // v_{n+1/2} + Δt/2 a_n, v_{n+1/2} = (u_{n+1} − u_n)/Δt: explicit,
            // second order, and equal to Verlet's
            for i in 0..s.u.len() {
                cx.ws.damp[i] = (s.u[i] - self.prev[i]) / h + 0.5 * h * s.a[i];
            }
        }
        let f = cx.f_np1;
        cx.acceleration(f, &s.u, &mut s.a)?;
        for i in 0..s.u.len() {
            s.v[i] = (s.u[i] - self.prev[i]) / h + 0.5 * h * s.a[i];
        }
        s.t += h;
        Ok(())
    }
}
