//! Bond breaking during a run (issue 4/5): a PD glass bar under a step
//! traction breaks; the low-rank path and refactoring at every break give
//! the same history; bonds break exactly when their stretch reaches s0; the
//! energy balance holds with the broken bonds' energy.
//!
//! The bar: 20 mm × 5 mm of Duran glass (E = 65 GPa, ρ = 2235 kg/m³,
//! G0 = 204 J/m², plane stress), Δx = 0.5 mm, δ = 1.5 mm, clamped at x = 0,
//! a traction of 90 MPa on x = 20 mm from t = 0; no-fail zones 2 mm wide at
//! both ends (the usual practice next to loaded and clamped edges).

use bempd::case::Case;
use bempd::integrate::Method;
use bempd::run::{run, run_once, Prepared, RunOptions};
use bempd::simulation::Simulation;

fn bar(extra: &str) -> Prepared {
    bar_with(extra, "")
}

/// The bar with `fracture_extra` added to its `[fracture]` table.
fn bar_with(extra: &str, fracture_extra: &str) -> Prepared {
    let text = format!(
        r#"name = "fracture_bar"
[material]
young = 65.0e9
poisson = 0.3333333333333333
density = 2235.0
plane = "stress"
fracture_energy = 204.0

[[region]]
kind = "pd"
min = [0.0, 0.0]
max = [0.02, 0.005]
spacing = 0.0005

[[bc]]
segment = [[0.0, 0.0], [0.0, 0.005]]

[[load]]
segment = [[0.02, 0.0], [0.02, 0.005]]
traction = [90.0e6, 0.0]

[[probe]]
name = "mid"
at = [0.01, 0.0025]

[fracture]
no_fail = [{{ min = [0.0, 0.0], max = [0.002, 0.005] }}, {{ min = [0.018, 0.0], max = [0.02, 0.005] }}]
{fracture_extra}

[time]
integrator = "newmark"
dt = 2.0e-8
t_end = 4.0e-6

[output]
field_every = 0
plots = false
{extra}
"#
    );
    Prepared::new(Case::from_toml_str(&text).unwrap()).unwrap()
}

/// Quiet options writing into a scratch folder named after `name`.
fn options(name: &str) -> RunOptions<'static> {
    RunOptions {
        out: std::env::temp_dir().join(format!("bempd-fracture-{name}-{}", std::process::id())),
        quiet: true,
        stop: None,
        dump_matrices: None,
    }
}

fn run_bar(prep: &Prepared, name: &str) -> bempd::run::RunReport {
    let opts = options(name);
    let report = run(prep, prep.settings(None, None, None, None), &opts).unwrap();
    std::fs::remove_dir_all(&opts.out).ok();
    assert!(report.error.is_none(), "{name}: {:?}", report.error);
    report
}

#[test]
fn low_rank_updates_and_refactoring_give_the_same_run() {
    let low = run_bar(&bar(""), "low-rank");
    let refactor = run_bar(&bar("[solver]\nlow_rank = false"), "refactor");
    let (sl, sr) = (&low.summary, &refactor.summary);
    let broken = sl.bonds.broken;
    println!(
        "broken {broken}; low-rank: {} factorizations, {} updates, {} refactors; refactor path: {} factorizations",
        sl.solver.factorizations, sl.solver.low_rank_updates, sl.solver.break_refactors, sr.solver.factorizations
    );
    assert!(broken > 20, "the bar must break: {broken}");
    assert_eq!(sr.bonds.broken, broken);
    // One rank-one correction per broken bond (every bond here joins two
    // free nodes), except the bonds of a step that refactors instead (the
    // new factors include them); the refactor path factors once plus once
    // per step with a break, the low-rank path far less often.
    assert!(sl.solver.low_rank_updates > 0);
    assert_eq!(sl.solver.low_rank_updates + sl.solver.break_refactored_bonds, broken);
    assert_eq!(sl.solver.factorizations, 1 + sl.solver.break_refactors);
    assert_eq!(sr.solver.low_rank_updates, 0);
    assert_eq!(sr.solver.break_refactored_bonds, broken);
    assert_eq!(sr.solver.factorizations, 1 + sr.solver.break_refactors);
    assert!(
        sl.solver.factorizations < sr.solver.factorizations,
        "{} vs {}",
        sl.solver.factorizations,
        sr.solver.factorizations
    );
    // Same equations, solved by Woodbury corrections or fresh factors: the
    // histories agree to the solves' round-off (each ~1e-14 relative,
    // accumulated over 200 steps and fed back through the breaking test),
    // and every bond breaks at the same step, so the broken counts match
    // row by row.
    let (hl, hr) = (&low.history, &refactor.history);
    assert_eq!(hl.t.len(), hr.t.len());
    let ux = hl.column_index("mid.ux").unwrap();
    let nb = hl.column_index("broken_bonds").unwrap();
    let peak = hr.column(ux).iter().map(|v| v.abs()).fold(0.0, f64::max);
    let diff = hl
        .column(ux)
        .iter()
        .zip(hr.column(ux))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(diff <= 1e-10 * peak, "{diff:e} vs peak {peak:e}");
    assert_eq!(hl.column(nb), hr.column(nb));
}

/// `run_once` hands the system to the simulation, which breaks bonds in it
/// where `run` works on a copy: the same run. The histories agree to
/// round-off, not bit for bit: when to refactor is decided on measured
/// times (`LowRankSolver::wants_refactor`), so two runs may refactor at
/// different steps, and the test above bounds what that moves (1e-10 of
/// the peak); every bond breaks at the same step. `run` leaves the
/// prepared system intact: its K is the one assembled.
#[test]
fn a_run_given_its_system_breaks_as_a_run_that_copies_it() {
    let prep = bar("");
    let assembled = prep.system.K.clone();
    let copied = run_bar(&prep, "copied");
    assert_eq!(prep.system.K, assembled);
    let (opts, settings) = (options("given"), prep.settings(None, None, None, None));
    let given = run_once(prep, settings, &opts).unwrap();
    std::fs::remove_dir_all(&opts.out).ok();
    assert!(given.error.is_none(), "{:?}", given.error);
    assert!(copied.summary.bonds.broken > 20);
    assert_eq!(given.summary.bonds.broken, copied.summary.bonds.broken);
    let (hg, hc) = (&given.history, &copied.history);
    let (ux, nb) = (
        hc.column_index("mid.ux").unwrap(),
        hc.column_index("broken_bonds").unwrap(),
    );
    assert_eq!(hg.column(nb), hc.column(nb));
    let peak = hc.column(ux).iter().map(|v| v.abs()).fold(0.0, f64::max);
    let diff = hg
        .column(ux)
        .iter()
        .zip(hc.column(ux))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(diff <= 1e-10 * peak, "{diff:e} vs peak {peak:e}");
}

#[test]
fn bonds_break_at_the_first_step_their_stretch_reaches_s0() {
    let prep = bar("");
    let model = &prep.model;
    let settings = prep.settings(Some(Method::Newmark), None, None, None);
    let mut sim = Simulation::new(model, &prep.system, settings).unwrap();
    let mut u_all = vec![0.0; model.n_dofs()];
    let mut intact = model.bonds.intact.clone();
    let mut checked = 0;
    while sim.step() < sim.n_steps {
        sim.advance().unwrap();
        model.expand_into(&sim.state().u, sim.state().t, &mut u_all);
        // the bonds that must break now: intact, breakable, s ≥ s0
        let due: Vec<usize> = (0..model.bonds.len())
            .filter(|&b| intact[b] && model.bonds.stretch(b, &u_all) >= model.bonds.critical_stretch[b])
            .collect();
        let before = intact.iter().filter(|&&x| !x).count();
        assert_eq!(sim.broken_bonds(), before + due.len(), "step {}", sim.step());
        for b in due {
            intact[b] = false;
            checked += 1;
        }
        // and none of the others has reached its s0
        for (b, _) in intact.iter().enumerate().filter(|(_, &ok)| ok) {
            assert!(model.bonds.stretch(b, &u_all) < model.bonds.critical_stretch[b]);
        }
    }
    assert!(checked > 20, "{checked}");
    // the no-fail zones kept their bonds
    for (b, _) in intact.iter().enumerate().filter(|(_, &ok)| !ok) {
        for n in [model.bonds.i[b] as usize, model.bonds.j[b] as usize] {
            let x = model.nodes[n].x;
            assert!(x > 0.002 && x < 0.018, "bond {b} broke in a no-fail zone");
        }
    }
}

#[test]
fn energy_balance_with_broken_bonds() {
    // Average acceleration conserves ½vᵀMv + ½uᵀKu against the external work
    // while K is fixed; a break takes ½k_b(w·u)² out of the strain energy,
    // which the run books as `broken_bonds`, and restarts from the same
    // (u, v) with the acceleration of the new K. The identity
    // W = KE + SE + broken then holds exactly, to round-off (measured
    // 4e-15 of the work with 164 breaks); 1e-9 as for the unbroken bar
    // (tests/energy.rs).
    let report = run_bar(&bar(""), "energy");
    let e = &report.summary.energy;
    let balance = (e.kinetic + e.strain + e.broken_bonds) / e.external_work - 1.0;
    println!(
        "W = {:e}, KE {:e}, SE {:e}, broken {:e}: balance {balance:e}",
        e.external_work, e.kinetic, e.strain, e.broken_bonds
    );
    assert!(e.broken_bonds > 0.0);
    assert!(balance.abs() < 1e-9, "{balance:e}");
}

#[test]
fn rechecked_steps_break_until_no_bond_is_due_and_keep_the_energy_balance() {
    // fracture.recheck: a step that breaks bonds is taken again from its
    // start without them until it breaks none. After every step no intact
    // bond may be at or beyond s0, and the undo (state, work counters, the
    // broken bonds' energy re-booked at the step's start, the acceleration
    // of the new K) must keep W = KE + SE + broken exact (1e-9, as for the
    // run without re-checks above).
    let prep = bar_with("", "recheck = true");
    let model = &prep.model;
    let settings = prep.settings(Some(Method::Newmark), None, None, None);
    assert!(settings.recheck);
    let mut sim = Simulation::new(model, &prep.system, settings).unwrap();
    let mut u_all = vec![0.0; model.n_dofs()];
    while sim.step() < sim.n_steps {
        sim.advance().unwrap();
        model.expand_into(&sim.state().u, sim.state().t, &mut u_all);
        let broken = sim.broken_bonds();
        let due = (0..model.bonds.len())
            .filter(|&b| model.bonds.critical_stretch[b].is_finite())
            .filter(|&b| model.bonds.stretch(b, &u_all) >= model.bonds.critical_stretch[b])
            .filter(|&b| sim.bond_intact(b))
            .count();
        assert_eq!(
            due,
            0,
            "step {}: {due} intact bonds at s0 ({broken} broken)",
            sim.step()
        );
    }
    let e = sim.energy();
    let balance = (e.kinetic + e.strain + e.broken_bonds) / e.external_work - 1.0;
    println!(
        "broken {}, steps re-taken {}: balance {balance:e}",
        sim.broken_bonds(),
        sim.rechecks()
    );
    assert!(sim.broken_bonds() > 20 && sim.rechecks() > 0);
    assert!(balance.abs() < 1e-9, "{balance:e}");
}

/// After a step with breaks the acceleration must be that of the new K.
/// Newmark's end state satisfies the equation of motion, and the bar's
/// breakable bonds join free nodes of diagonal mass, so the run adds each
/// broken bond's force `k_b w (wᵀ u)` to `a` at its four DOFs instead of
/// evaluating `M⁻¹ (F − K u)` afresh: it must take that path at every step
/// with a break (no fresh evaluation), give the state of the run that
/// evaluates afresh at every step, and leave Wilson-θ, whose end state is
/// not balanced, on the fresh evaluation.
#[test]
fn breaks_correct_the_acceleration_locally_as_a_fresh_evaluation_would() {
    let prep = bar("");
    let model = &prep.model;
    let simulation = |method: Method, local: bool| {
        let mut settings = prep.settings(Some(method), None, None, None);
        settings.local_acceleration = local;
        Simulation::new(model, &prep.system, settings).unwrap()
    };
    let (mut local, mut fresh) = (simulation(Method::Newmark, true), simulation(Method::Newmark, false));
    let (mut steps_with_breaks, mut worst) = (0, 0.0f64);
    while local.step() < local.n_steps {
        let before = local.broken_bonds();
        local.advance().unwrap();
        fresh.advance().unwrap();
        assert_eq!(local.broken_bonds(), fresh.broken_bonds(), "step {}", local.step());
        steps_with_breaks += usize::from(local.broken_bonds() > before);
        let peak = fresh.state().a.iter().map(|v| v.abs()).fold(0.0, f64::max);
        for (x, y) in local.state().a.iter().zip(&fresh.state().a) {
            worst = worst.max((x - y).abs() / peak);
        }
    }
    println!("{steps_with_breaks} steps with breaks; largest difference in a: {worst:e} of its peak");
    assert!(steps_with_breaks > 5, "{steps_with_breaks}");
    assert_eq!(local.acceleration_evaluations(), 0);
    assert_eq!(fresh.acceleration_evaluations(), steps_with_breaks);
    // The same equations: the two differ by the round-off of K u against
    // the sum of the bond forces (each ~1e-16 of the peak), accumulated
    // over the 200 steps and fed back through the breaking test, as for the
    // low-rank and refactoring paths above (1e-10).
    assert!(worst <= 1e-10, "{worst:e}");
    let mut wilson = simulation(Method::Wilson, true);
    while wilson.step() < wilson.n_steps {
        wilson.advance().unwrap();
    }
    assert!(wilson.broken_bonds() > 0);
    assert!(wilson.acceleration_evaluations() > 0);
}

/// The fused damping product (one product with C a step, made at a step's
/// end from its final state and K) under the pitfalls of fracture: the bar
/// with `C = α M + β K` and `fracture.recheck`. Breaks take `β k_b w wᵀ` out
/// of C and correct the acceleration after the step; a recheck takes the
/// step again from its start with the changed K, and must not use the
/// product made at the end of the undone attempt. The run must break the
/// same bonds at the same steps as the run that multiplies twice a step,
/// with the same displacements and damping work, and its energy balance
/// `W = KE + SE + broken + damping` (exact for average acceleration) must
/// hold. Products: one per attempt at a step, and one more in the first
/// step and in each attempt taken again (they find none handed to them),
/// against two per attempt.
///
/// α = 2e3/s and β = 1e-9 s damp the bar's first mode (ω ≈ 4e5 rad/s) by
/// ξ ≈ 0.3 % and its highest (ω ≈ 2e7) by 1 %: a visible share of the work,
/// and the bar still breaks (with α = 2e4/s and β = 5e-9 s none breaks).
/// Tolerances: 1e-10 of the peak, as the low-rank against refactor
/// comparison above (round-off fed back through the breaking test), and
/// the balance's 1e-9 of the recheck test above.
#[test]
fn one_damping_product_a_step_survives_breaks_and_retaken_steps() {
    let mut prep = bar_with("", "recheck = true");
    prep.case.time.rayleigh_alpha = 2e3;
    prep.case.time.rayleigh_beta = 1e-9;
    let simulation = |fused: bool| {
        let mut settings = prep.settings(None, None, None, None);
        settings.fused_damping = fused;
        Simulation::new(&prep.model, &prep.system, settings).unwrap()
    };
    let (mut one, mut two) = (simulation(true), simulation(false));
    let (mut worst, mut peak) = (0.0f64, 0.0f64);
    while one.step() < one.n_steps {
        one.advance().unwrap();
        two.advance().unwrap();
        assert_eq!(one.broken_bonds(), two.broken_bonds(), "step {}", one.step());
        for (x, y) in one.state().u.iter().zip(&two.state().u) {
            worst = worst.max((x - y).abs());
            peak = peak.max(y.abs());
        }
    }
    let (e1, e2) = (one.energy(), two.energy());
    let (n, rechecks) = (one.n_steps, one.rechecks());
    let balance = (e1.kinetic + e1.strain + e1.broken_bonds + e1.damping) / e1.external_work - 1.0;
    println!(
        "broken {}, re-taken {rechecks}: |du| {:e} of the peak, damping work {:e} against {:e}, balance {balance:e}",
        one.broken_bonds(),
        worst / peak,
        e1.damping,
        e2.damping
    );
    assert!(one.broken_bonds() > 20 && rechecks > 0);
    assert_eq!(two.rechecks(), rechecks);
    assert!(e1.damping > 1e-3 * e1.external_work, "{e1:?}");
    assert_eq!(one.damping_products(), n + 1 + 2 * rechecks);
    assert_eq!(two.damping_products(), 2 * (n + rechecks));
    assert!(worst <= 1e-10 * peak, "{:e}", worst / peak);
    assert!((e1.damping - e2.damping).abs() <= 1e-10 * e2.damping, "{e1:?} {e2:?}");
    assert!(balance.abs() < 1e-9, "{balance:e}");
}

/// A bar of 8 PD nodes (4 mm × 2 mm, Δx = 1 mm, 36 bonds) with `C = β K`
/// under a step traction breaks 8 bonds, each a large share of `v̄ᵀ K v̄`.
/// The step's damping work is that of the K the step was taken with: the
/// fused product, made after the breaks, adds back the broken bonds' share
/// `β k_b (wᵀ v̄)²`, and the average-acceleration balance
/// `W = KE + SE + broken + damping` holds to round-off at every step
/// (without that share it missed 2e-3 of W; with it 2e-12; 1e-9 allowed as
/// above), as in the run that multiplies C before the breaks.
#[test]
fn damping_work_of_a_step_with_breaks_is_that_of_the_stiffness_before_them() {
    let text = r#"name = "tiny_bar"
[material]
young = 65.0e9
poisson = 0.3333333333333333
density = 2235.0
plane = "stress"
fracture_energy = 204.0

[[region]]
kind = "pd"
min = [0.0, 0.0]
max = [0.004, 0.002]
spacing = 0.001

[[bc]]
segment = [[0.0, 0.0], [0.0, 0.002]]

[[load]]
segment = [[0.004, 0.0], [0.004, 0.002]]
traction = [90.0e6, 0.0]

[fracture]

[time]
integrator = "newmark"
dt = 2.0e-8
t_end = 4.0e-6
rayleigh_beta = 1.0e-8
"#;
    let prep = Prepared::new(Case::from_toml_str(text).unwrap()).unwrap();
    for fused in [true, false] {
        let mut settings = prep.settings(None, None, None, None);
        settings.fused_damping = fused;
        let mut sim = Simulation::new(&prep.model, &prep.system, settings).unwrap();
        let mut worst = 0.0f64;
        while sim.step() < sim.n_steps {
            sim.advance().unwrap();
            let e = sim.energy();
            worst = worst.max(((e.kinetic + e.strain + e.broken_bonds + e.damping) / e.external_work - 1.0).abs());
        }
        let e = sim.energy();
        println!(
            "fused {fused}: {} of {} bonds broken, damping {:e} of W {:e}, balance {worst:e}",
            sim.broken_bonds(),
            prep.model.bonds.intact.len(),
            e.damping,
            e.external_work
        );
        assert!(sim.broken_bonds() > 4);
        assert!(e.damping > 1e-4 * e.external_work, "{e:?}");
        assert!(worst < 1e-9, "fused {fused}: {worst:e}");
    }
}
