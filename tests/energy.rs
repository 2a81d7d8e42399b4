//! Energy bookkeeping of a run on the short PD cantilever.
//!
//! Newmark's average acceleration rule (γ = ½, β = ¼) conserves the discrete
//! energy of a linear undamped system exactly: with the external work
//! accumulated as `ΔW = ½(F_n + F_{n+1})·(u_{n+1} − u_n)`, the identity
//! `½vᵀMv + ½uᵀKu = W` holds at every step up to round-off (Hughes, *The
//! Finite Element Method*, §9.3). The dissipative schemes lose energy:
//! `W − (kinetic + strain)` is positive and grows.

use std::path::Path;

use bempd::integrate::Method;
use bempd::run::Prepared;
use bempd::simulation::Simulation;

fn prepared() -> Prepared {
    Prepared::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/cantilever/pd_only_harmonic_short.toml"))
        .unwrap()
}

#[test]
fn average_acceleration_conserves_energy_and_dissipative_schemes_do_not() {
    let prep = prepared();
    let settings = prep.settings(Some(Method::Newmark), None, Some(0.3), None);
    let mut sim = Simulation::new(&prep.model, &prep.system, settings).unwrap();
    let mut worst: f64 = 0.0;
    let mut peak_work: f64 = 0.0;
    while sim.step() < sim.n_steps {
        sim.advance().unwrap();
        let e = sim.energy();
        peak_work = peak_work.max(e.external_work.abs());
        worst = worst.max((e.kinetic + e.strain - e.external_work).abs());
    }
    assert!(peak_work > 1e-3, "the load does work: {peak_work}");
    // Exact identity; round-off of ~1e4 steps of O(1) sums: 1e-9 relative.
    assert!(worst < 1e-9 * peak_work, "energy error {worst:e} vs work {peak_work:e}");

    for method in [
        Method::NewmarkModified,
        Method::Houbolt,
        Method::Wilson,
        Method::GeneralizedAlpha,
    ] {
        let settings = prep.settings(Some(method), None, Some(0.3), None);
        let mut sim = Simulation::new(&prep.model, &prep.system, settings).unwrap();
        sim.run(None, |_| Ok(())).unwrap();
        let e = sim.energy();
        let lost = e.external_work - e.kinetic - e.strain;
        // Numerical dissipation removes energy: a positive, visible loss
        // (well above the 1e-9 round-off level of the conserving scheme).
        assert!(
            lost > 1e-6 * e.external_work.abs(),
            "{method}: lost {lost:e} of {:e}",
            e.external_work
        );
    }
}

#[test]
fn rayleigh_damping_dissipates_what_the_balance_misses() {
    // With C = αM + βK the average-acceleration identity becomes
    // ΔE = ΔW − Δt v̄ᵀ C v̄ (v̄ the step's mean velocity), which the
    // simulation accumulates as `damping`: exact again, to round-off.
    let mut prep = prepared();
    prep.case.time.rayleigh_alpha = 0.5;
    prep.case.time.rayleigh_beta = 1e-3;
    let settings = prep.settings(Some(Method::Newmark), None, Some(0.3), None);
    let mut sim = Simulation::new(&prep.model, &prep.system, settings).unwrap();
    let (mut worst, mut peak_work): (f64, f64) = (0.0, 0.0);
    while sim.step() < sim.n_steps {
        sim.advance().unwrap();
        let e = sim.energy();
        peak_work = peak_work.max(e.external_work.abs());
        worst = worst.max((e.kinetic + e.strain + e.damping - e.external_work).abs());
    }
    let e = sim.energy();
    // the damping takes a visible share (measured below), and the rest adds up
    println!(
        "damped: W = {:e}, dissipated {:e}, balance error {worst:e}",
        e.external_work, e.damping
    );
    assert!(e.damping > 1e-3 * e.external_work, "{e:?}");
    assert!(worst < 1e-9 * peak_work, "energy error {worst:e} vs work {peak_work:e}");
}

/// A steel plate 0.2 m × 0.05 m (Δx = 2.5 mm, plane strain, ν = 1/4)
/// whose left edge layer is driven at `v` m/s along x from t = 0.
fn driven_plate(v: f64, t_end: f64) -> Prepared {
    let text = format!(
        r#"name = "driven_plate"
[material]
young = 191.0e9
poisson = 0.25
density = 8000.0
plane = "strain"

[[region]]
kind = "pd"
min = [0.0, 0.0]
max = [0.2, 0.05]
spacing = 0.0025

[[bc]]
segment = [[0.0, 0.0], [0.0, 0.05]]
fix = ["ux"]
kind = "velocity"
value = [{v}, 0.0]
pd_layer = "inside"

[time]
integrator = "newmark"
dt = 8.7e-8
t_end = {t_end:e}
"#
    );
    let case = bempd::case::Case::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    Prepared::new(case).unwrap()
}

/// Prescribed motion: the energies are the body's, over all DOFs. The
/// prescribed layer's share (its work, strain and kinetic energy) closes
/// the balance `W = KE + SE − E(0)` of the average-acceleration scheme to
/// round-off, and the work is that of the plane wave the edge sends into
/// the plate, `W = ρ c_p v² h t` (the impedance ρ c_p times v is the stress
/// behind the front, times the edge's height h, times the edge's speed).
/// The free DOFs alone, held by the load −K_fp u_p(t), see a body held by
/// springs to the moving layer: their balance closes too, but their
/// "work" grows with u_p² instead of t.
#[test]
fn prescribed_motion_does_the_work_of_the_plane_wave_it_sends() {
    let (v, t_end) = (16.0, 2.0e-5);
    let prep = driven_plate(v, t_end);
    let settings = prep.settings(None, None, None, None);
    let mut sim = Simulation::new(&prep.model, &prep.system, settings).unwrap();
    let mut worst: f64 = 0.0;
    while sim.step() < sim.n_steps {
        sim.advance().unwrap();
        let e = sim.energy();
        worst = worst.max((e.kinetic + e.strain - e.initial - e.external_work).abs());
    }
    let e = sim.energy();
    // the driven layer (3 columns, δ wide) at v from t = 0
    let layer_mass: f64 = prep
        .model
        .dofs
        .prescribed
        .iter()
        .map(|p| prep.model.mass[p.dof / 2])
        .sum();
    assert!((e.initial - 0.5 * layer_mass * v * v).abs() < 1e-12 * e.initial);
    // round-off of 230 steps of sums over 6.4e4 bonds
    assert!(
        worst < 1e-10 * e.external_work,
        "balance error {worst:e} of {:e}",
        e.external_work
    );
    let (young, nu, rho, h): (f64, f64, f64, f64) = (191.0e9, 0.25, 8000.0, 0.05);
    let c_p = (young * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu) * rho)).sqrt();
    let plane_wave = rho * c_p * v * v * h * t_end;
    // The front has run 0.107 m of the 0.2 m plate, the free top and bottom
    // edges are PD's softer surface layer (a few % of the height each), and
    // the front spreads over a few Δx: 10 % covers these.
    let rel = e.external_work / plane_wave - 1.0;
    assert!(
        rel.abs() < 0.1,
        "W = {:e} J, plane wave {plane_wave:e} J ({rel:+.3})",
        e.external_work
    );
    // half kinetic, half strain behind the front
    let split = e.kinetic / (e.kinetic + e.strain);
    assert!((split - 0.5).abs() < 0.1, "kinetic share {split}");
}
