//! Factor and solve times of every built backend on the K* of real cases,
//! and the cost of CHOLMOD's rank-one downdate against a refactor and
//! against a Woodbury column (one faer solve). Numbers for the README and
//! SPEC §2.1; the benchmark suite proper is `benches/`.
//!
//! `cargo run --release --features suitesparse --example backend_timings -- [CASE.toml ...]`
//! (default: the notched plate at Δx = 1 mm and the collocation cantilever
//! at Δx = 1 m). K* is Newmark's `M/(β Δt²) + K` with the case's β and Δt
//! (these cases have no damping). Each time is the best of `REPEAT` runs.

use std::path::Path;
use std::time::Instant;

use bempd::case::Backend;
use bempd::integrate::newmark_parameters;
use bempd::linsolve::lowrank::LowRankSolver;
use bempd::linsolve::{new_solver, LinearSolver, MatrixKind};
use bempd::run::Prepared;

const REPEAT: usize = 3;
const SOLVES: usize = 20;

/// A bond's free-DOF update vector, its length and the bond stiffness.
type BondTerm = ([(usize, f64); 4], usize, f64);

fn best<T>(mut f: impl FnMut() -> T) -> (f64, T) {
    let mut t_best = f64::INFINITY;
    let mut out = None;
    for _ in 0..REPEAT {
        let t0 = Instant::now();
        let r = f();
        t_best = t_best.min(t0.elapsed().as_secs_f64());
        out = Some(r);
    }
    (t_best, out.expect("REPEAT > 0"))
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let args: Vec<String> = std::env::args().skip(1).collect();
    let cases = if args.is_empty() {
        vec![
            "cases/notched_plate/pd_12mpa.toml".to_string(),
            "cases/cantilever/collocation_dx1.toml".to_string(),
        ]
    } else {
        args
    };
    println!(
        "{:<22} {:>6} {:>8} {:<12} {:>10} {:>10} {:>10} {:>10}",
        "case", "n", "nnz(K*)", "backend", "analyze s", "factor s", "solve ms", "nnz(L+U)"
    );
    for case in &cases {
        let prep = Prepared::from_file(&root.join(case)).expect("case");
        let sys = &prep.system;
        let (_, beta) = newmark_parameters(prep.case.time.integrator, &prep.case.time);
        let dt = prep.case.time.dt;
        // the undamped Newmark K* (these cases have no damping)
        let kstar = sys.combination(bempd::integrate::Coefs {
            m: 1.0 / (beta * dt * dt),
            k: 1.0,
            kb: 0.0,
        });
        let kind = sys.kind();
        let n = sys.n();
        let b: Vec<f64> = (0..n).map(|i| (0.37 * i as f64).sin()).collect();
        let backends: &[Backend] = match kind {
            MatrixKind::Spd => &[Backend::Faer, Backend::Cholmod, Backend::Umfpack],
            MatrixKind::General => &[Backend::Faer, Backend::Umfpack],
        };
        for &backend in backends {
            let mut s = new_solver(backend, kind).expect("solver");
            let t0 = Instant::now();
            s.analyze(&kstar).expect("analyze");
            let t_an = t0.elapsed().as_secs_f64();
            let (t_f, _) = best(|| s.factorize(&kstar).expect("factorize"));
            let (t_s, _) = best(|| {
                let mut x = b.clone();
                for _ in 0..SOLVES {
                    x.copy_from_slice(&b);
                    s.solve_in_place(&mut x).expect("solve");
                }
            });
            println!(
                "{:<22} {:>6} {:>8} {:<12} {:>10.4} {:>10.4} {:>10.3} {:>10}",
                Path::new(case).file_stem().unwrap().to_string_lossy(),
                n,
                kstar.nnz(),
                s.name(),
                t_an,
                t_f,
                1e3 * t_s / SOLVES as f64,
                s.stats().factor_nnz.map_or("-".to_string(), |nnz| nnz.to_string())
            );
        }
        if kind == MatrixKind::Spd {
            updown_costs(&prep, &kstar, &b);
        }
    }
}

/// CHOLMOD: the first rank-1 downdate (which also turns the supernodal
/// factor into a simplicial one), the mean of the next 50, the same 50 as
/// one rank-50 call, the solve after downdates (simplicial LDLᵀ) and a
/// refactor; faer: one Woodbury column.
fn updown_costs(prep: &Prepared, kstar: &sprs::CsMat<f64>, b: &[f64]) {
    let (model, sys) = (&prep.model, &prep.system);
    // (update vector, its length, stiffness) of the first 51 intact bonds
    let terms: Vec<BondTerm> = (0..model.bonds.len())
        .filter(|&k| model.bonds.intact[k])
        .map(|k| {
            let (w, m) = sys.bond_update_vector(model, k);
            (w, m, model.bonds.stiffness[k])
        })
        .filter(|t| t.1 > 0)
        .take(51)
        .collect();
    let (first, terms) = terms.split_first().expect("bonds");
    let mut s = new_solver(Backend::Cholmod, MatrixKind::Spd).expect("cholmod");
    s.factorize(kstar).expect("factorize");
    let t0 = Instant::now();
    s.updown(&[(&first.0[..first.1], first.2)]).expect("updown");
    let t_first = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    for (w, m, d) in terms {
        s.updown(&[(&w[..*m], *d)]).expect("updown");
    }
    let t_rank1 = t0.elapsed().as_secs_f64() / terms.len() as f64;
    let (t_solve_simplicial, _) = best(|| {
        let mut x = b.to_vec();
        for _ in 0..SOLVES {
            x.copy_from_slice(b);
            s.solve_in_place(&mut x).expect("solve");
        }
    });
    // the same 50 bonds as one rank-50 call
    let mut s50 = new_solver(Backend::Cholmod, MatrixKind::Spd).expect("cholmod");
    s50.factorize(kstar).expect("factorize");
    s50.updown(&[(&first.0[..first.1], first.2)]).expect("updown");
    let all: Vec<(&[(usize, f64)], f64)> = terms.iter().map(|(w, m, d)| (&w[..*m], *d)).collect();
    let t0 = Instant::now();
    s50.updown(&all).expect("updown");
    let t_rank50 = t0.elapsed().as_secs_f64();
    let (t_refactor, _) = best(|| s.factorize(kstar).expect("refactor"));
    let mut w = LowRankSolver::new(new_solver(Backend::Faer, MatrixKind::Spd).expect("faer"), sys.n(), 1000);
    w.factorize(kstar).expect("factorize");
    let t0 = Instant::now();
    for (wv, m, d) in terms {
        w.add_rank_one(&wv[..*m], *d).expect("woodbury");
    }
    let t_woodbury = t0.elapsed().as_secs_f64() / terms.len() as f64;
    println!(
        "  cholmod: first downdate (to simplicial) {:.3} ms; rank-1 downdate {:.3} ms (mean of {}), rank-{} in one call {:.3} ms; refactor {:.4} s = {:.0} rank-1 downdates",
        1e3 * t_first,
        1e3 * t_rank1,
        terms.len(),
        terms.len(),
        1e3 * t_rank50,
        t_refactor,
        t_refactor / t_rank1
    );
    println!(
        "  cholmod: solve after downdates (simplicial LDLᵀ) {:.3} ms; faer Woodbury column {:.3} ms",
        1e3 * t_solve_simplicial / SOLVES as f64,
        1e3 * t_woodbury
    );
}
