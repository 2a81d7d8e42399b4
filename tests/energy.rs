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
    while sim.step < sim.n_steps {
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
    while sim.step < sim.n_steps {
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
