//! Benchmark: the paper's BEM-only cantilever (SPEC §4.1; the paper's code
//! took 500.8 s, Table 1) at boundary spacing 1.5 m (the case) and 0.75 m,
//! 2.0 s with newmark-modified at Δt = 5e-3 s. Prints the BEM matrix time by
//! stage (H and G, the inertia M_B by RIM, condensation), assembly,
//! factorization and stepping. Outputs are not written.
//!
//! `cargo bench --bench bem_cantilever [-- --quick]` (quick: 1.5 m only)

use std::path::Path;
use std::time::Instant;

use bempd::case::Case;
use bempd::run::Prepared;
use bempd::simulation::Simulation;

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/cantilever/bem_only_transient.toml");
    let text = std::fs::read_to_string(&path).expect("case file");
    println!(
        "{:<8} {:>5} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "spacing", "dofs", "H,G [s]", "RIM [s]", "cond [s]", "asm [s]", "fact [s]", "step [s]", "total [s]", "steps"
    );
    let variants: &[(&str, &str)] = if quick {
        &[("1.5", "[15, 3]")]
    } else {
        &[("1.5", "[15, 3]"), ("0.75", "[31, 7]")]
    };
    for (spacing, internal) in variants {
        let t = text
            .replace("spacing = 1.5", &format!("spacing = {spacing}"))
            .replace("internal = [15, 3]", &format!("internal = {internal}"));
        let t0 = Instant::now();
        let prep = Prepared::new(Case::from_toml_str(&t).expect("case")).expect("model");
        let settings = prep.settings(None, None, None, None);
        let t_fact = Instant::now();
        let mut sim = Simulation::new(&prep.model, &prep.system, settings).expect("simulation");
        let fact = t_fact.elapsed().as_secs_f64();
        let t_step = Instant::now();
        sim.run(None, |_| Ok(())).expect("run");
        let step = t_step.elapsed().as_secs_f64();
        let st = prep.system.bem_stages_s;
        println!(
            "{:<8} {:>5} {:>9.3} {:>9.3} {:>9.3} {:>9.4} {:>9.4} {:>9.3} {:>9.3} {:>9}",
            spacing,
            prep.system.n(),
            st[0],
            st[1],
            st[2],
            prep.assembly_s,
            fact,
            step,
            t0.elapsed().as_secs_f64(),
            sim.step()
        );
    }
}
