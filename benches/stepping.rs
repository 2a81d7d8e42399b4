//! Benchmark: implicit against explicit stepping on the same models, in one
//! process (SPEC §6), and the explicit PD kernel per node and per bond.
//!
//! 1. The PD-only cantilever (SPEC §4.1, 3600 nodes): newmark-modified at
//!    the case's Δt = 5e-4 s against velocity Verlet and central difference
//!    at 0.9 × their stable step, over 0.1 s of the transient load.
//! 2. The full-PD notched glass plate (SPEC §4.2, 4000 nodes) without
//!    fracture (G0 × 1e9, so no bond reaches s0 but the break check still
//!    runs every step), 400 steps of the paper's Δt = 40 ns: newmark against
//!    central difference at 40 ns and at 0.9 × its stable step.
//! 3. The same plate with fracture, the whole 64 µs: newmark with low-rank
//!    corrections of K* against central difference at 40 ns and at 0.9 ×
//!    its stable step (its K changes in place; it factors nothing). The
//!    schemes break different numbers of bonds: the column says how many.
//! 4. The explicit PD kernel: the product K u with the assembled sparse K
//!    (what bempd's explicit step does, once per step) and, for comparison,
//!    the bond loop `f_i += k_b (e·(u_j − u_i)) e`, `f_j −= ...` over the same
//!    bonds; µs per node and bonds per second, with the bonds per node
//!    (stored once per pair) and the family size (neighbours per node).
//!    The figure to beat: about 1–3 µs per point per step on one core for
//!    2D PD with 12–50 bonds per point.
//!
//! Cost per step is the wall time of the time loop (no output written)
//! divided by the steps, the median of 5 runs (3 for the fracture runs);
//! `setup s` is `Simulation::new` (factorizations, stable step estimate,
//! initial acceleration).
//!
//! `cargo bench --bench stepping`

mod common;

use std::time::Instant;

use bempd::case::Case;
use bempd::integrate::{Damping, Method};
use bempd::linsolve::mul_into;
use bempd::run::Prepared;
use bempd::simulation::{mass_solver, stable_step, Simulation};
use common::{median, pd_lattice, prepared, root, timed};

/// How a run picks its step.
#[derive(Clone, Copy)]
enum Step {
    /// The case's Δt.
    Case,
    /// 0.9 × the explicit stable step (with the case's damping).
    Stable,
}

struct Measured {
    dt: f64,
    steps: usize,
    setup_s: f64,
    step_s: f64,
    broken: usize,
}

fn measure(prep: &Prepared, method: Method, step: Step, t_end: f64) -> Measured {
    let mut settings = prep.settings(Some(method), None, Some(t_end), None);
    if let Step::Stable = step {
        let mut mass = mass_solver(&prep.system, settings.backend, prep.system.kind(), false).expect("mass");
        let st = stable_step(&prep.system, &mut mass).expect("stable step");
        settings.time.dt = 0.9 * st.dt_damped(Damping::of(&settings.time));
    }
    let dt = settings.time.dt;
    let (sim, setup_s) = timed(|| Simulation::new(&prep.model, &prep.system, settings).expect("simulation"));
    let mut sim = sim;
    let t0 = Instant::now();
    sim.run(None, |_| Ok(())).expect("run");
    Measured {
        dt,
        steps: sim.step(),
        setup_s,
        step_s: t0.elapsed().as_secs_f64(),
        broken: sim.broken_bonds(),
    }
}

fn header(unit: &str) {
    println!(
        "{:<28} {:<17} {:>10} {:>7} {:>8} {:>9} {:>9} {:>12} {:>13} {:>7}",
        "case",
        "integrator",
        "dt [s]",
        "steps",
        "setup s",
        "step s",
        "ms/step",
        "µs/node/step",
        format!("s per sim {unit}"),
        "broken"
    );
}

/// Runs and prints a block of runs of one case, each `reps` times (the
/// median stepping and setup times); returns the stepping cost per
/// simulated unit (`unit_s` seconds) of each.
fn block(label: &str, prep: &Prepared, runs: &[(Method, Step)], t_end: f64, unit_s: f64, reps: usize) -> Vec<f64> {
    let nodes = prep.model.n_real as f64;
    let mut per_unit = Vec::new();
    for &(method, step) in runs {
        let ms: Vec<Measured> = (0..reps).map(|_| measure(prep, method, step, t_end)).collect();
        let mut step_s: Vec<f64> = ms.iter().map(|m| m.step_s).collect();
        let mut setup_s: Vec<f64> = ms.iter().map(|m| m.setup_s).collect();
        let m = Measured {
            step_s: median(&mut step_s),
            setup_s: median(&mut setup_s),
            ..ms.into_iter().next().expect("reps >= 1")
        };
        let sim_time = m.steps as f64 * m.dt;
        let cost = m.step_s / (sim_time / unit_s);
        let name = match step {
            Step::Case => method.name().to_string(),
            Step::Stable => format!("{} 0.9 stable", method.name()),
        };
        println!(
            "{:<28} {:<17} {:>10.3e} {:>7} {:>8.3} {:>9.3} {:>9.4} {:>12.3} {:>13.4} {:>7}",
            label,
            name,
            m.dt,
            m.steps,
            m.setup_s,
            m.step_s,
            1e3 * m.step_s / m.steps as f64,
            1e6 * m.step_s / (nodes * m.steps as f64),
            cost,
            m.broken
        );
        per_unit.push(cost);
    }
    per_unit
}

/// Median time per call of `f`, from batches of at least 0.2 s.
fn per_call(mut f: impl FnMut()) -> f64 {
    let mut batch = 1usize;
    loop {
        let (_, t) = timed(|| (0..batch).for_each(|_| f()));
        if t > 0.2 {
            break;
        }
        batch *= 2;
    }
    let mut xs: Vec<f64> = (0..5)
        .map(|_| timed(|| (0..batch).for_each(|_| f())).1 / batch as f64)
        .collect();
    median(&mut xs)
}

/// The explicit PD kernel on one model: K u (assembled) and the bond loop.
fn kernel(label: &str, prep: &Prepared) {
    let (model, sys) = (&prep.model, &prep.system);
    let nodes = model.n_real as f64;
    let bonds = model.bonds.len() as f64;
    let n = sys.n();
    let x: Vec<f64> = (0..n).map(|i| 1e-6 * ((i as f64) * 0.37).sin()).collect();
    let mut y = vec![0.0; n];
    let t_ku = per_call(|| {
        mul_into(&sys.K, sys.symmetric, &x, &mut y);
        std::hint::black_box(&y);
    });
    let n_all = model.n_dofs();
    let u: Vec<f64> = (0..n_all).map(|i| 1e-6 * ((i as f64) * 0.37).sin()).collect();
    let mut f = vec![0.0; n_all];
    let b = &model.bonds;
    let t_bond = per_call(|| {
        f.fill(0.0);
        for k in 0..b.len() {
            let (i, j) = (b.i[k] as usize, b.j[k] as usize);
            let e = b.e[k];
            let d = e[0] * (u[2 * j] - u[2 * i]) + e[1] * (u[2 * j + 1] - u[2 * i + 1]);
            let s = b.stiffness[k] * d;
            f[2 * i] += s * e[0];
            f[2 * i + 1] += s * e[1];
            f[2 * j] -= s * e[0];
            f[2 * j + 1] -= s * e[1];
        }
        std::hint::black_box(&f);
    });
    let family = 2.0 * bonds / model.nodes.len() as f64;
    for (what, t) in [("K u (assembled)", t_ku), ("bond loop", t_bond)] {
        println!(
            "{:<34} {:<16} {:>7} {:>8} {:>7.2} {:>7.2} {:>9} {:>10.3} {:>9.3} {:>10.3e}",
            label,
            what,
            model.n_real,
            model.bonds.len(),
            bonds / nodes,
            family,
            sys.K.nnz(),
            1e3 * t,
            1e6 * t / nodes,
            bonds / t
        );
    }
}

fn main() {
    let explicit_implicit = |label: &str, c: &[f64]| {
        let implicit = c[0];
        let rest: Vec<String> = c[1..].iter().map(|x| format!("{:.2}", x / implicit)).collect();
        println!(
            "{label}: explicit / implicit cost per simulated time = {}",
            rest.join(", ")
        );
    };

    // 1. the PD-only cantilever
    let cant = prepared("cases/cantilever/pd_only_transient.toml");
    println!(
        "pd_only_transient: {} nodes, {} DOFs, {} bonds",
        cant.model.n_real,
        cant.system.n(),
        cant.model.bonds.len()
    );
    header("s");
    let c = block(
        "cantilever pd_only",
        &cant,
        &[
            (Method::NewmarkModified, Step::Case),
            (Method::Verlet, Step::Stable),
            (Method::Cdm, Step::Stable),
        ],
        0.1,
        1.0,
        5,
    );
    explicit_implicit("cantilever (verlet, cdm)", &c);

    // 2. the notched plate without fracture
    let text = std::fs::read_to_string(root().join("cases/notched_plate/pd_12mpa.toml")).expect("case");
    let tough = text.replacen("fracture_energy = 204.0", "fracture_energy = 204.0e9", 1);
    assert_ne!(tough, text, "the case's fracture_energy line moved");
    let plate = Prepared::new(Case::from_toml_str(&tough).expect("case")).expect("model");
    println!();
    println!(
        "notched plate, full PD: {} nodes, {} DOFs, {} bonds",
        plate.model.n_real,
        plate.system.n(),
        plate.model.bonds.len()
    );
    header("µs");
    let c = block(
        "notched plate, no fracture",
        &plate,
        &[
            (Method::Newmark, Step::Case),
            (Method::Cdm, Step::Case),
            (Method::Cdm, Step::Stable),
        ],
        400.0 * 4.0e-8,
        1e-6,
        5,
    );
    explicit_implicit("notched plate, no fracture (cdm 40 ns, cdm 0.9 stable)", &c);
    drop(plate);

    // 3. with fracture, the whole run
    let plate = prepared("cases/notched_plate/pd_12mpa.toml");
    let c = block(
        "notched plate, fracture",
        &plate,
        &[
            (Method::Newmark, Step::Case),
            (Method::Cdm, Step::Case),
            (Method::Cdm, Step::Stable),
        ],
        6.4e-5,
        1e-6,
        3,
    );
    explicit_implicit("notched plate, fracture (cdm 40 ns, cdm 0.9 stable)", &c);

    // 4. the explicit PD kernel
    println!();
    println!(
        "{:<34} {:<16} {:>7} {:>8} {:>7} {:>7} {:>9} {:>10} {:>9} {:>10}",
        "model", "kernel", "nodes", "bonds", "b/node", "family", "nnz(K)", "ms/call", "µs/node", "bonds/s"
    );
    kernel("cantilever pd_only (dx 0.4 m)", &cant);
    kernel("notched plate (dx 1 mm)", &plate);
    drop((cant, plate));
    kernel(
        "kalthoff-winkler pd (dx 1 mm)",
        &prepared("cases/kalthoff_winkler/pd.toml"),
    );
    kernel("lattice 224x224", &pd_lattice(224));
}
