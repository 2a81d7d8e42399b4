//! Benchmark: the full-PD notched glass plate (SPEC §4.2, 12 MPa, Δx = 1 mm,
//! 1600 steps of 40 ns; the paper's full-PD run took 37 680 s, Table 2) with
//! the low-rank path (Woodbury corrections of K*, refactored by the
//! rent-or-buy rule) and with a refactorization at every step with a break,
//! side by side in one process. Prints factorizations, rank-one updates and
//! the time in each. Outputs are not written. Built with the `suitesparse`
//! feature, it adds the same two paths with CHOLMOD, whose "low-rank" path
//! is its rank-k downdate of the factor.
//!
//! `cargo bench --bench fracture [--features suitesparse]`

use std::path::Path;
use std::time::Instant;

use bempd::case::Backend;
use bempd::run::Prepared;
use bempd::simulation::Simulation;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    println!(
        "{:<10} {:>6} {:>7} {:>8} {:>8} {:>9} {:>10} {:>10} {:>10} {:>10}",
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
    let mut variants = vec![("low-rank", true, Backend::Faer), ("refactor", false, Backend::Faer)];
    if cfg!(feature = "suitesparse") {
        variants.extend([
            ("ch-updown", true, Backend::Cholmod),
            ("ch-refact", false, Backend::Cholmod),
        ]);
    }
    let mut times = Vec::new();
    for &(label, low_rank, backend) in &variants {
        let t0 = Instant::now();
        let mut prep = Prepared::from_file(&root.join("cases/notched_plate/pd_12mpa.toml")).expect("case");
        prep.case.solver.low_rank = low_rank;
        let settings = prep.settings(None, None, None, Some(backend));
        let mut sim = Simulation::new(&prep.model, &prep.system, settings).expect("simulation");
        let t_step = Instant::now();
        sim.run(None, |_| Ok(())).expect("run");
        let step = t_step.elapsed().as_secs_f64();
        let st = sim.solver_stats();
        println!(
            "{:<10} {:>6} {:>7} {:>8} {:>8} {:>9} {:>10.3} {:>10.3} {:>10.3} {:>10.3}",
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
        times.push(step);
    }
    println!("stepping, refactor / low-rank: {:.2}×", times[1] / times[0]);
    if times.len() == 4 {
        println!(
            "stepping, CHOLMOD refactor / CHOLMOD updown: {:.2}×",
            times[3] / times[2]
        );
        println!("stepping, faer low-rank / CHOLMOD updown: {:.2}×", times[0] / times[2]);
    }
}
