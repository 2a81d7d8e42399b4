//! Benchmark: the paper's PD-only cantilever (3600 nodes, 4000 steps of
//! 5e-4 s; the paper's Fortran code took 13 267 s, Table 1) with every
//! implicit integrator, and one explicit run over the same 0.1 s for the
//! cost per step. Prints setup, assembly, factorization and stepping times
//! and µs per node per step. Outputs are not written (the time loop only).
//!
//! `cargo bench --bench pd_cantilever [-- --quick]`

use std::path::Path;
use std::time::Instant;

use bempd::integrate::Method;
use bempd::run::Prepared;
use bempd::simulation::Simulation;

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/cantilever/pd_only_transient.toml");
    let t0 = Instant::now();
    let prep = Prepared::from_file(&case).expect("case");
    let prepare_s = t0.elapsed().as_secs_f64();
    let n_nodes = prep.model.n_real;
    println!(
        "pd_only_transient: {} nodes, {} free DOFs, {} bonds; setup {:.4} s, assembly {:.4} s (prepare total {:.4} s)",
        n_nodes,
        prep.system.n(),
        prep.model.bonds.len(),
        prep.setup_s,
        prep.assembly_s,
        prepare_s
    );
    println!(
        "{:<18} {:>9} {:>7} {:>10} {:>10} {:>10} {:>12}",
        "integrator", "dt [s]", "steps", "factor [s]", "step [s]", "total [s]", "µs/node/step"
    );
    let methods: Vec<Method> = if quick {
        vec![Method::NewmarkModified, Method::Cdm]
    } else {
        Method::ALL.to_vec()
    };
    for method in methods {
        let t_end = if method.is_explicit() || quick { Some(0.1) } else { None };
        let mut settings = prep.settings(Some(method), None, t_end, None);
        let t_fact = Instant::now();
        if method.is_explicit() {
            // the explicit schemes run at 0.9x their stable step
            let mut mass = bempd::simulation::mass_solver(&prep.system, settings.backend, prep.system.kind(), false)
                .expect("mass");
            let st = bempd::simulation::stable_step(&prep.system, &mut mass).expect("stable step");
            settings.time.dt = 0.9 * st.dt();
        }
        let dt = settings.time.dt;
        let mut sim = Simulation::new(&prep.model, &prep.system, settings).expect("simulation");
        let factor_s = t_fact.elapsed().as_secs_f64();
        let t_step = Instant::now();
        sim.run(None, |_| Ok(())).expect("run");
        let step_s = t_step.elapsed().as_secs_f64();
        println!(
            "{:<18} {:>9.3e} {:>7} {:>10.4} {:>10.3} {:>10.3} {:>12.3}",
            method.name(),
            dt,
            sim.step(),
            factor_s,
            step_s,
            prepare_s + factor_s + step_s,
            1e6 * step_s / (n_nodes as f64 * sim.step() as f64)
        );
    }
}
