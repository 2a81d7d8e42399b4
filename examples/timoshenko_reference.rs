//! The closed-form references of the cantilever benchmark (SPEC §4.1, §5):
//! Timoshenko & Goodier's tip deflection for the three usual end conditions
//! and the cantilever natural frequencies by Euler–Bernoulli and Timoshenko
//! beam theory. `cargo run --release --example timoshenko_reference`

use bempd::reference::*;

fn main() {
    // Paper §3.1: L = 48 m, D = 12 m, unit thickness, E = 3e7 Pa, ν = 0.3,
    // ρ = 1 kg/m³, P = 1000 N, plane stress.
    let (l, d, e, nu, rho, p) = (48.0, 12.0, 3.0e7, 0.3, 1.0, 1000.0);
    let c = Cantilever {
        length: l,
        depth: d,
        young: e,
        poisson: nu,
        load: p,
        plane: Plane::Stress,
    };
    println!(
        "Timoshenko & Goodier cantilever, P = {p} N, I = {} m^4:",
        c.second_moment()
    );
    for (name, end) in [
        ("u = v = 0, dv/dx = 0 at the centroid (axis slope)", FixedEnd::AxisSlope),
        (
            "u = v = 0, du/dy = 0 at the centroid (vertical element)",
            FixedEnd::VerticalElement,
        ),
        (
            "v = 0 on the axis, u = 0 at the end corners (Augarde & Deeks)",
            FixedEnd::EndCorners,
        ),
    ] {
        println!("  uy(L, 0) = {:.6e} m   [{name}]", c.tip_deflection_with(end));
    }
    println!(
        "  Euler-Bernoulli PL^3/(3EI) = {:.6e} m",
        c.euler_bernoulli_tip_deflection()
    );
    let (area, i) = (d, d * d * d / 12.0);
    let g = e / (2.0 * (1.0 + nu));
    let eb = euler_bernoulli_cantilever_omegas(e, i, rho, area, l, 4);
    let t56 = timoshenko_cantilever_omegas(e, g, rho, area, i, 5.0 / 6.0, l, 4);
    let kc = cowper_shear_coefficient_rectangle(nu);
    let tc = timoshenko_cantilever_omegas(e, g, rho, area, i, kc, l, 4);
    println!("Cantilever natural frequencies (rad/s), A = {area} m^2, G = {g:.6e} Pa:");
    println!("  {:<34} {:?}", "Euler-Bernoulli", round(&eb));
    println!("  {:<34} {:?}", "Timoshenko, kappa = 5/6", round(&t56));
    println!(
        "  {:<34} {:?}",
        format!("Timoshenko, Cowper kappa = {kc:.4}"),
        round(&tc)
    );
}

fn round(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| (x * 1e4).round() / 1e4).collect()
}
