//! Integrator tests on small oscillators with exact solutions.
//!
//! The harness [`run_oscillator`] drives a scheme exactly as the simulation
//! does (the factory, a factored K*, the mass solver, the loads at both ends
//! of each step), on dense n×n matrices.

use super::*;
use crate::case::{Backend, TimeSettings};
use crate::linsolve::{new_solver, MatrixKind};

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
    let n = m.len();
    let (M, K) = (dense_to_csc(m), dense_to_csc(k));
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
    let mut kstar = integrator.effective_matrix(dt).map(|(cm, ck)| {
        let mut a = K.clone();
        for ((o, &mv), &kv) in a.data_mut().iter_mut().zip(M.data()).zip(K.data()) {
            *o = cm * mv + ck * kv;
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
    acceleration_into(&mut mass, &K, &f0, &s.u, &mut s.a).unwrap();
    let mut ws = Workspace::new(n);
    let mut out = vec![s.clone()];
    for step in 0..n_steps {
        let (f_n, f_np1) = (f(step as f64 * dt), f((step + 1) as f64 * dt));
        let mut cx = StepCx {
            M: &M,
            K: &K,
            kstar: kstar.as_deref_mut(),
            mass: &mut mass,
            dt,
            f_n: &f_n,
            f_np1: &f_np1,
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
        // ωΔt = 0.01 over two periods: first-order newmark-modified errs by
        // ~(γ − ½)ωΔt·ω t/2 · F/k ≈ 6e-3; the others by O((ωΔt)²) ≈ 1e-4.
        let tol = if method == Method::NewmarkModified { 1e-2 } else { 2e-4 };
        assert!(err < tol, "{method}: max error {err:e}");
    }
}
