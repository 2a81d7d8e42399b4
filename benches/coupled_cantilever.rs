//! Benchmark: the paper's two-subdomain BEM | PD cantilever (SPEC §4.1; the
//! paper's coupled run took 58.5 s, Table 1), 2.0 s of the transient load
//! with every integrator at the case's Δt = 5e-4 s (explicit schemes at 0.9
//! of their stable step), and the Δx = 1 collocation case with
//! newmark-modified. Prints, per run, the BEM matrices (H and G, RIM,
//! condensation), assembly, factorization (K* and the non-diagonal M) and
//! stepping times; a diverging run is reported with its step. Outputs are
//! not written.
//!
//! `cargo bench --bench coupled_cantilever`

use std::path::Path;
use std::time::Instant;

use bempd::integrate::Method;
use bempd::run::Prepared;
use bempd::simulation::{mass_solver, stable_step, Simulation};

fn main() {
    println!(
        "{:<20} {:<18} {:>5} {:>9} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} {:>9} {:>6}  status",
        "case",
        "integrator",
        "dofs",
        "dt [s]",
        "H,G [s]",
        "RIM [s]",
        "cond [s]",
        "asm [s]",
        "fact [s]",
        "step [s]",
        "total [s]",
        "steps"
    );
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let runs: Vec<(&str, Method)> = Method::ALL
        .iter()
        .map(|&m| ("two_sub_transient", m))
        .chain([("collocation_dx1", Method::NewmarkModified)])
        .collect();
    for (case, method) in runs {
        let t0 = Instant::now();
        let prep = Prepared::from_file(&root.join(format!("cases/cantilever/{case}.toml"))).expect("case");
        let mut settings = prep.settings(Some(method), None, None, None);
        if method.is_explicit() {
            let mut mass = mass_solver(&prep.system, settings.backend, prep.system.kind(), false).expect("mass");
            let st = stable_step(&prep.system, &mut mass).expect("stable step");
            let limit = st.dt_damped(bempd::integrate::Damping::of(&settings.time));
            settings.time.dt = settings.time.dt.min(0.9 * limit);
        }
        let dt = settings.time.dt;
        let t_fact = Instant::now();
        let mut sim = Simulation::new(&prep.model, &prep.system, settings).expect("simulation");
        let fact = t_fact.elapsed().as_secs_f64();
        let t_step = Instant::now();
        let status = match sim.run(None, |_| Ok(())) {
            Ok(()) => "completed".to_string(),
            Err(e) => e.to_string(),
        };
        let step = t_step.elapsed().as_secs_f64();
        let st = prep.system.bem_stages_s;
        println!(
            "{:<20} {:<18} {:>5} {:>9.3e} {:>8.4} {:>8.4} {:>8.4} {:>8.4} {:>8.4} {:>8.4} {:>9.4} {:>6}  {}",
            case,
            method.name(),
            prep.system.n(),
            dt,
            st[0],
            st[1],
            st[2],
            prep.assembly_s,
            fact,
            step,
            t0.elapsed().as_secs_f64(),
            sim.step(),
            status
        );
    }
}
