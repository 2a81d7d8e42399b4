//! Benchmark: fracture runs with the low-rank path (Woodbury corrections of
//! K*, in the split form with faer's supernodal LLᵀ, refactored by the
//! rent-or-buy rule; CHOLMOD's rank-k downdate of the factor) and with a refactorization at every step with a break, side
//! by side in one process. Prints factorizations, rank-one updates and the
//! time in each. Outputs are not written.
//!
//! The default case is the full-PD notched glass plate (SPEC §4.2, 12 MPa,
//! Δx = 1 mm, 1600 steps of 40 ns; the paper's full-PD run took 37 680 s,
//! Table 2). `BEMPD_BENCH_CASES` (comma-separated case files, relative to
//! the repository) runs others, e.g. the BEM-PD fracture benchmarks
//! `cases/kalthoff_winkler/bem_pd_2mm.toml,cases/notched_plate/bem_pd_12mpa.toml`
//! (their refactor-every-break runs take many minutes). A PD-only (SPD)
//! case runs faer LLᵀ and, with the `suitesparse` feature, CHOLMOD; a
//! BEM-PD case runs faer's general solver (sparse LU or block elimination,
//! the faster by its own timed probe) and UMFPACK.
//!
//! `cargo bench --bench fracture [--features suitesparse]`

use std::path::Path;
use std::time::Instant;

use bempd::case::Backend;
use bempd::linsolve::MatrixKind;
use bempd::run::Prepared;
use bempd::simulation::Simulation;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cases = std::env::var("BEMPD_BENCH_CASES").unwrap_or_else(|_| "cases/notched_plate/pd_12mpa.toml".into());
    for case in cases.split(',').map(str::trim).filter(|c| !c.is_empty()) {
        bench_case(root, case);
    }
}

fn bench_case(root: &Path, case: &str) {
    let path = root.join(case);
    let kind = Prepared::from_file(&path).expect("case").system.kind();
    let other = match kind {
        MatrixKind::Spd => ("cholmod", Backend::Cholmod),
        MatrixKind::General => ("umfpack", Backend::Umfpack),
    };
    let mut variants = vec![("faer", Backend::Faer)];
    if cfg!(feature = "suitesparse") {
        variants.push(other);
    }
    println!("{case}");
    println!(
        "{:<20} {:>6} {:>7} {:>8} {:>8} {:>9} {:>10} {:>10} {:>10} {:>10}",
        "path",
        "dofs",
        "broken",
        "factors",
        "updates",
        "refactors",
        "factor [s]",
        "update [s]",
        "step [s]",
        "total [s]"
    );
    for &(name, backend) in &variants {
        let (mut times, mut breaks) = ([0.0; 2], [0.0; 2]);
        for (k, low_rank) in [true, false].into_iter().enumerate() {
            let t0 = Instant::now();
            let mut prep = Prepared::from_file(&path).expect("case");
            prep.case.solver.low_rank = low_rank;
            let settings = prep.settings(None, None, None, Some(backend));
            let mut sim = Simulation::new(&prep.model, &prep.system, settings).expect("simulation");
            let t_step = Instant::now();
            sim.run(None, |_| Ok(())).expect("run");
            let step = t_step.elapsed().as_secs_f64();
            let st = sim.solver_stats();
            let label = format!("{name} {}", if low_rank { "low-rank" } else { "refactor" });
            println!(
                "{:<20} {:>6} {:>7} {:>8} {:>8} {:>9} {:>10.3} {:>10.3} {:>10.3} {:>10.3}",
                label,
                prep.system.n(),
                sim.broken_bonds(),
                st.factorizations,
                st.low_rank_updates,
                sim.break_refactors(),
                st.factor_s + st.analyze_s,
                st.update_s,
                step,
                t0.elapsed().as_secs_f64()
            );
            times[k] = step;
            // the cost of handling the breaks: every factorization (the
            // first included) and every correction
            breaks[k] = st.factor_s + st.analyze_s + st.update_s;
        }
        println!(
            "  {name}: refactor / low-rank: stepping {:.2}×, break handling (factorizations + updates) {:.1}×",
            times[1] / times[0],
            breaks[1] / breaks[0]
        );
    }
}
