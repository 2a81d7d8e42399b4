//! BEM–PD coupling (SPEC §1.3, issue 3/5) through the public API: the
//! ghost-force patch test, static bars compared with their BEM-only and
//! PD-only twins at the interface, and global momentum.
//!
//! The bar is 24 m × 6 m: BEM on 0 ≤ x ≤ 12, PD on 12 ≤ x ≤ 24 (Δx = 0.25,
//! m = 3, so δ = 0.75 m is an eighth of the height), ν = 1/3 (the value
//! bond-based PD implies in plane stress, so that BEM and PD describe the
//! same material).

#![allow(non_snake_case)]

use bempd::analysis::static_solve;
use bempd::assembly::System;
use bempd::case::{Backend, Case};
use bempd::integrate::Method;
use bempd::model::Model;
use bempd::run::Prepared;
use bempd::simulation::Simulation;

/// Young's modulus, Pa.
const E: f64 = 1.0e9;
/// Lattice spacing, m.
const DX: f64 = 0.25;
/// Horizon δ = 3Δx, m.
const DELTA: f64 = 3.0 * DX;

/// Which discretization of the bar.
#[derive(Clone, Copy, Debug)]
enum Bar {
    Coupled,
    BemOnly,
    PdOnly,
}

fn regions(bar: Bar) -> String {
    let pd = |x0: f64| {
        format!(
            "[[region]]\nkind = \"pd\"\nmin = [{x0}, 0.0]\nmax = [24.0, 6.0]\nspacing = {DX}\n\
             nodes_on_edges = [\"left\", \"right\", \"bottom\", \"top\"]\n"
        )
    };
    // BEM node spacing Δx on the interface and the edge parallel to it
    // (SPEC §1.3), 1 m elsewhere.
    let bem = |x1: f64, nx: usize, h: f64| {
        format!(
            "[[region]]\nkind = \"bem\"\nmin = [0.0, 0.0]\nmax = [{x1}, 6.0]\nspacing = 1.0\n\
             edge_spacing = [1.0, {h}, 1.0, {h}]\ninternal = [{nx}, 2]\n"
        )
    };
    match bar {
        Bar::Coupled => bem(12.0, 5, DX) + &pd(12.0),
        Bar::BemOnly => bem(24.0, 11, 1.0),
        Bar::PdOnly => pd(0.0),
    }
}

/// The bar's case: `extra` adds BCs and loads.
fn case(bar: Bar, extra: &str, coupling: &str) -> Case {
    let text = format!(
        "name = \"coupling_test\"\n[material]\nyoung = {E:e}\npoisson = 0.3333333333333333\ndensity = 2.0\n\
         plane = \"stress\"\n\n{}\n{extra}\n[time]\ndt = 1e-3\nt_end = 1e-2\n{coupling}\n",
        regions(bar)
    );
    Case::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

fn build(bar: Bar, extra: &str, coupling: &str) -> (Model, System) {
    let c = case(bar, extra, coupling);
    let model = Model::build(&c).unwrap_or_else(|e| panic!("{bar:?}: {e}"));
    let sys = System::assemble(&model).unwrap();
    (model, sys)
}

const DX_WEIGHTS: &str = "[coupling]\ntraction_weight = \"dx\"\n";
const CONSISTENT: &str = "";

/// `K u` over all DOFs of a model without prescribed DOFs.
fn residual(model: &Model, sys: &System, u: &[f64]) -> Vec<f64> {
    assert!(model.dofs.prescribed.is_empty());
    let mut r = vec![0.0; u.len()];
    for (col, vec) in sys.K.outer_iterator().enumerate() {
        for (row, &v) in vec.iter() {
            r[model.dofs.global_of[row]] += v * u[model.dofs.global_of[col]];
        }
    }
    r
}

/// Ghost-force patch test: the uniform uniaxial stress field `u_x = ε x`,
/// `u_y = −ν ε y` applied to every node of a free bar. Inside a continuum
/// discretization `K u` vanishes; at loaded edges it is the edge traction.
/// Returns, relative to the nodal force σ Δx of that stress and over the
/// rows farther than δ from the top and bottom edges (PD's own surface
/// effect is there in every model): the largest |K u| on the interface
/// line x = 12, on the PD nodes within δ of it, on the PD nodes farther
/// away, and on the BEM internal rows.
fn ghost_forces(bar: Bar, coupling: &str) -> [f64; 4] {
    let (model, sys) = build(bar, "", coupling);
    let (eps, nu) = (1e-3, 1.0 / 3.0);
    let u: Vec<f64> = model.nodes.iter().flat_map(|p| [eps * p.x, -nu * eps * p.y]).collect();
    let r = residual(&model, &sys, &u);
    let f = E * eps * DX;
    let inside = |k: usize| model.nodes[k].y > DELTA + 1e-9 && model.nodes[k].y < 6.0 - DELTA - 1e-9;
    let norm = |k: usize| r[2 * k].hypot(r[2 * k + 1]) / f;
    let max_over = |pick: &dyn Fn(usize) -> bool| {
        (0..model.n_real)
            .filter(|&k| inside(k) && pick(k))
            .map(norm)
            .fold(0.0, f64::max)
    };
    let x = |k: usize| model.nodes[k].x;
    let is_bem_internal = |k: usize| model.bem.iter().any(|b| b.nodes[b.mesh.nodes.len()..].contains(&k));
    let is_pd = |k: usize| !model.bem.iter().any(|b| b.nodes.contains(&k));
    [
        max_over(&|k| (x(k) - 12.0).abs() < 1e-9),
        max_over(&|k| is_pd(k) && x(k) > 12.0 + 1e-9 && x(k) < 12.0 + DELTA + 1e-9),
        // away from the interface and from the loaded end x = 24
        max_over(&|k| is_pd(k) && x(k) > 12.0 + DELTA + 1e-9 && x(k) < 24.0 - DELTA - 1e-9),
        max_over(&|k| is_bem_internal(k)),
    ]
}

#[test]
fn ghost_forces_stay_within_a_horizon_of_the_interface() {
    // PD only: the nodes on and near x = 12 have full neighbourhoods, so
    // K u vanishes there to round-off (measured 2e-14 σΔx).
    let pd = ghost_forces(Bar::PdOnly, DX_WEIGHTS);
    eprintln!("PD only: x = 12 {:.2e}, near {:.2e}, far {:.2e}", pd[0], pd[1], pd[2]);
    assert!(pd.iter().all(|&g| g < 1e-9), "{pd:?}");
    for (w, name) in [(DX_WEIGHTS, "dx"), (CONSISTENT, "consistent")] {
        let g = ghost_forces(Bar::Coupled, w);
        eprintln!(
            "coupled ({name}): interface {:.3e}, PD within δ {:.3e}, PD beyond δ {:.2e}, BEM internal {:.2e} (× σΔx)",
            g[0], g[1], g[2], g[3]
        );
        // Measured (validation/cantilever_coupled.md): interface 0.62 (dx)
        // and 0.95 (consistent) σΔx; PD nodes within δ 0.51 σΔx — the bonds
        // they lack into the BEM side, as at a PD free surface. The paper's
        // "no ghost forces" holds only beyond δ: there the PD nodes have
        // full neighbourhoods (exact zero, round-off 1e-9 allows for the
        // 1e-13 relative sums of ~30 bonds), and the BEM internal rows are
        // exact for a linear field (patch test, round-off of the dense
        // condensation ~1e-11).
        assert!(g[2] < 1e-9, "{name}: PD nodes beyond δ: {}", g[2]);
        assert!(g[3] < 1e-8, "{name}: BEM internal rows: {}", g[3]);
        assert!(
            g[0] > 0.1 && g[1] > 0.1,
            "{name}: the measured ghost forces vanished: {g:?}"
        );
    }
}

/// Displacements at the interface line x = 12, y = 0, 1, …, 6, of the bar
/// clamped at x = 0 under the load `load`.
fn interface_profile(bar: Bar, load: &str, coupling: &str) -> Vec<[f64; 2]> {
    let probes: String = (0..=6)
        .map(|y| format!("[[probe]]\nname = \"y{y}\"\nat = [12.0, {y}.0]\n"))
        .collect();
    let extra = format!("[[bc]]\nsegment = [[0.0, 0.0], [0.0, 6.0]]\n\n{load}\n{probes}");
    let (model, sys) = build(bar, &extra, coupling);
    let s = static_solve(&model, &sys, Backend::Faer).unwrap();
    model.probes.iter().map(|p| p.displacement(&s.u_all)).collect()
}

const TENSION: &str = "[[load]]\nsegment = [[24.0, 0.0], [24.0, 6.0]]\ntraction = [1.0e6, 0.0]\n";
const SHEAR: &str =
    "[[load]]\nsegment = [[24.0, 0.0], [24.0, 6.0]]\ntotal_force = [0.0, -1.0e5]\ndistribution = \"parabolic\"\n";

#[test]
fn static_bars_match_their_single_method_twins_at_the_interface() {
    for (load, c, name) in [(TENSION, 0, "tension ux"), (SHEAR, 1, "shear uy")] {
        let bem = interface_profile(Bar::BemOnly, load, DX_WEIGHTS);
        let pd = interface_profile(Bar::PdOnly, load, DX_WEIGHTS);
        let scale = bem.iter().map(|u| u[c].abs()).fold(0.0, f64::max);
        let diff = |a: &[[f64; 2]], b: &[[f64; 2]]| {
            a.iter().zip(b).map(|(x, y)| (x[c] - y[c]).abs()).fold(0.0, f64::max) / scale
        };
        eprintln!("{name}: PD-only vs BEM-only {:.3e}", diff(&pd, &bem));
        eprintln!("  BEM-only {:?}", bem.iter().map(|u| u[c]).collect::<Vec<_>>());
        eprintln!("  PD-only  {:?}", pd.iter().map(|u| u[c]).collect::<Vec<_>>());
        for (w, wn) in [(DX_WEIGHTS, "dx"), (CONSISTENT, "consistent")] {
            let cpl = interface_profile(Bar::Coupled, load, w);
            let (d_bem, d_pd) = (diff(&cpl, &bem), diff(&cpl, &pd));
            eprintln!("  coupled ({wn}) {:?}", cpl.iter().map(|u| u[c]).collect::<Vec<_>>());
            eprintln!("  coupled ({wn}): vs BEM-only {d_bem:.3e}, vs PD-only {d_pd:.3e}");
            // The material left of x = 12 is BEM in the coupled bar as in
            // the BEM-only one, and the clamp is there, so the interface
            // displacement follows the BEM-only bar's; what differs is how
            // the PD half (softer within δ of its top and bottom edges:
            // PD-only is 2 % softer in tension, 12 % in shear here) spreads
            // the traction over the interface. Measured 1.1-1.3 %; 2 %
            // bounds it, and the coupled bar must be closer to BEM-only
            // than PD-only is.
            assert!(d_bem < 0.02, "{name} ({wn}): {d_bem}");
            assert!(d_bem < diff(&pd, &bem), "{name} ({wn})");
            // at mid-height, between its two twins
            let (lo, hi) = (bem[3][c].min(pd[3][c]), bem[3][c].max(pd[3][c]));
            assert!(
                cpl[3][c] >= lo && cpl[3][c] <= hi,
                "{name} ({wn}): {} not in [{lo}, {hi}]",
                cpl[3][c]
            );
        }
    }
}

/// `Σ_rows (M a)` for a rigid acceleration `a`, per component, against the
/// total mass × a, on the free bar (no Dirichlet DOFs).
fn momentum_error(coupling: &str) -> [f64; 2] {
    let (model, sys) = build(Bar::Coupled, "", coupling);
    let mut out = [0.0; 2];
    for (c, o) in out.iter_mut().enumerate() {
        let a: Vec<f64> = (0..model.n_dofs())
            .map(|d| if d % 2 == c { 1.0 } else { 0.0 })
            .collect();
        let mut total = 0.0;
        for (col, vec) in sys.M.outer_iterator().enumerate() {
            for (row, &v) in vec.iter() {
                if model.dofs.global_of[row] % 2 == c {
                    total += v * a[model.dofs.global_of[col]];
                }
            }
        }
        *o = total / model.total_mass() - 1.0;
    }
    out
}

#[test]
fn rigid_acceleration_carries_the_total_mass() {
    for (w, name) in [(DX_WEIGHTS, "dx"), (CONSISTENT, "consistent")] {
        let e = momentum_error(w);
        eprintln!("momentum ({name}): {e:?}");
        // The PD nodal masses are exact; the BEM region's condensed inertia
        // conserves momentum to O(h²) (bem::condense: ~1e-4 at these
        // spacings), and the interface rows add the difference between
        // their weights and the elements' integral. Measured: dx (1.0e-4,
        // 2.9e-4), consistent (6e-6, 1.0e-4); 1e-3 is an order above.
        assert!(e.iter().all(|x| x.abs() < 1e-3), "{name}: {e:?}");
    }
}

/// The K* of a BEM-PD glass plate (the notched plate at Δx = 2 mm: BEM
/// strips 8 mm high with 24 × 1 internal nodes, PD core; Newmark at 40 ns).
/// Its rows span ~1 (internal BEM rows) to ~1e14 (BEM traction rows times
/// 1/(βΔt²)), and faer's partially pivoted LU of K* as it is leaves a
/// componentwise backward error of ~1e-6 on it (scipy's SuperLU the same):
/// enough to make the plate's response drift unsymmetric and grow
/// (validation/fracture.md). The faer LU backend scales the rows by powers
/// of two before factoring, which must bring the probe solve to round-off
/// with no refinement; without the scaling it measures the error on its
/// probe solve and refines every solve (two steps), which must bring an
/// arbitrary solve to round-off just the same.
#[test]
fn ill_scaled_coupled_kstar_is_solved_to_round_off_by_row_scaling_or_refinement() {
    use bempd::linsolve::faer::FaerLu;
    use bempd::linsolve::{new_solver, LinearSolver, MatrixKind};
    let text = r#"name = "bem_pd_glass"
[material]
young = 65.0e9
poisson = 0.3333333333333333
density = 2235.0
plane = "stress"

[[region]]
kind = "bem"
min = [0.0, 0.0]
max = [0.1, 0.008]
spacing = 0.002
internal = [24, 1]

[[region]]
kind = "pd"
min = [0.0, 0.008]
max = [0.1, 0.032]
spacing = 0.002
nodes_on_edges = ["left", "right", "bottom", "top"]

[[region]]
kind = "bem"
min = [0.0, 0.032]
max = [0.1, 0.04]
spacing = 0.002
internal = [24, 1]

[[load]]
segment = [[0.0, 0.04], [0.1, 0.04]]
traction = [0.0, 12.0e6]

[time]
integrator = "newmark"
dt = 4.0e-8
t_end = 4.0e-7
"#;
    let case = Case::from_toml_str(text).unwrap();
    let model = Model::build(&case).unwrap();
    let sys = System::assemble(&model).unwrap();
    let c = bempd::integrate::effective_matrix(case.time.integrator, &case.time).unwrap();
    let kstar = sys.combination(c);
    let n = sys.n();
    let b: Vec<f64> = (0..n).map(|i| ((i * 7919) % 1000) as f64 / 500.0 - 1.0).collect();
    // round-off of a sparse product: a few ulps times the row length
    let round_off = 1e-13;
    let solve = |lu: &mut dyn LinearSolver| {
        lu.factorize(&kstar).unwrap();
        let mut x = b.clone();
        lu.solve_in_place(&mut x).unwrap();
        let st = lu.stats().clone();
        let omega = bempd::linsolve::backward_error(&kstar, &x, &b);
        println!(
            "n = {n}: probe backward error {:e}, refinement steps {}, solve's backward error {omega:e}",
            st.probe_backward_error, st.refinement_steps
        );
        (st, omega)
    };
    let (scaled, omega) = solve(new_solver(Backend::Faer, MatrixKind::General).unwrap().as_mut());
    assert!(
        scaled.probe_backward_error < round_off,
        "{:e}",
        scaled.probe_backward_error
    );
    assert_eq!(scaled.refinement_steps, 0);
    assert!(omega < round_off, "{omega:e}");
    let (unscaled, omega) = solve(&mut FaerLu::without_row_scaling());
    assert!(
        unscaled.probe_backward_error > 1e-11,
        "{:e}",
        unscaled.probe_backward_error
    );
    assert_eq!(unscaled.refinement_steps, 2);
    assert!(omega < round_off, "{omega:e}");
}

/// Two BEM regions over a PD strip, meeting along a notch x = 0.05 that
/// runs from their top (y = 0.04) through the interface y = 0.02 to
/// y = 0.01 in the PD strip; the PD bottom is clamped and the BEM regions'
/// outer edges pulled apart (`pull` Pa).
fn notched_pair(pull: f64) -> (Model, System) {
    let text = format!(
        r#"name = "notched_pair"
[material]
young = 1.0e9
poisson = 0.25
density = 1000.0
plane = "strain"
fracture_energy = 100.0

[[region]]
kind = "pd"
min = [0.0, 0.0]
max = [0.1, 0.02]
spacing = 0.0025
nodes_on_edges = ["left", "right", "bottom", "top"]

[[region]]
kind = "bem"
min = [0.0, 0.02]
max = [0.05, 0.04]
spacing = 0.0025

[[region]]
kind = "bem"
min = [0.05, 0.02]
max = [0.1, 0.04]
spacing = 0.0025

[[bc]]
segment = [[0.0, 0.0], [0.1, 0.0]]

[[load]]
segment = [[0.0, 0.02], [0.0, 0.04]]
traction = [{m}, 0.0]

[[load]]
segment = [[0.1, 0.02], [0.1, 0.04]]
traction = [{pull}, 0.0]

[fracture]
precracks = [[[0.05, 0.04], [0.05, 0.01]]]

[time]
integrator = "newmark"
dt = 1.0e-7
t_end = 1.0e-6
"#,
        m = -pull
    );
    let case = Case::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    let model = Model::build(&case).unwrap();
    let sys = System::assemble(&model).unwrap();
    (model, sys)
}

/// Where the notch meets the interface, each BEM region ends on a node of
/// its own: the PD node there and its twin (same point, half the volume
/// each), bonded only to their own face. A shared node would weld the
/// notch's faces together at its root (on the Kalthoff–Winkler plate it
/// kept the notch tips from cracking: validation/fracture.md).
#[test]
fn bem_regions_meeting_along_a_notch_end_on_twin_nodes_at_its_root() {
    let (model, sys) = notched_pair(1.0e6);
    // the model node of BEM region b's boundary node at (x, y)
    let bem_node = |b: usize, x: f64, y: f64| {
        let r = &model.bem[b];
        let k = (0..r.mesh.nodes.len())
            .find(|&k| (r.mesh.nodes[k][0] - x).abs() < 1e-12 && (r.mesh.nodes[k][1] - y).abs() < 1e-12)
            .expect("BEM boundary node");
        r.nodes[k]
    };
    let (left, right) = (bem_node(0, 0.05, 0.02), bem_node(1, 0.05, 0.02));
    assert_ne!(left, right, "the two BEM regions share their node at the notch root");
    assert_eq!(model.nodes[left], model.nodes[right]);
    // an edge node of the lattice (nodes on its edges) has Δx²/2; the
    // twins split it
    let edge_node = model
        .nodes
        .iter()
        .position(|p| (p.x - 0.045).abs() < 1e-12 && (p.y - 0.02).abs() < 1e-12);
    let edge_volume = model.volume[edge_node.unwrap()];
    assert!((model.volume[left] + model.volume[right] - edge_volume).abs() < 1e-15 * edge_volume);
    assert_eq!(model.volume[left], model.volume[right]);
    // bonds: each twin only to its own face. The pre-crack runs downward,
    // so the column of nodes on it (below the root) belongs to its left
    // side, x > 0.05; the left region's twin bonds only to x < 0.05.
    let (mut n_left, mut n_right) = (0, 0);
    for b in 0..model.bonds.len() {
        let (i, j) = (model.bonds.i[b] as usize, model.bonds.j[b] as usize);
        for (a, o) in [(i, j), (j, i)] {
            let x = model.nodes[o].x;
            if a == left {
                assert!(o != right && x < 0.05 - 1e-12, "left twin bonded to x = {x}");
                n_left += 1;
            } else if a == right {
                assert!(x >= 0.05 - 1e-12, "right twin bonded to x = {x}");
                n_right += 1;
            }
        }
    }
    assert!(n_left > 0 && n_right > n_left, "{n_left} {n_right}");
    // Pulled apart, the notch opens at its root. A welded root would not
    // move apart at all (opening 0 to round-off); the opening there, a
    // third of the notch's length from its tip, is a sizable part of the
    // opening at its mouth (an elastic crack opens like √(distance from
    // the tip): about √(1/3) ≈ 0.58 of the mouth's for a crack in an
    // infinite plate; half of that is asked for here, the notch being an
    // edge notch clamped 0.01 m below its tip).
    let s = static_solve(&model, &sys, Backend::Faer).unwrap();
    let ux = |n: usize| s.u_all[2 * n];
    let mouth = |b: usize| ux(bem_node(b, 0.05, 0.04));
    let (root, mouth) = (ux(right) - ux(left), mouth(1) - mouth(0));
    assert!(mouth > 0.0);
    assert!(
        root > 0.29 * mouth && root < mouth,
        "opening at the root {root:e}, at the mouth {mouth:e}"
    );
}

/// The DOFs where a broken bond's force change may be taken into the
/// acceleration locally (`System::mass_inverse_columns`, used after breaks
/// by `Simulation::break_bonds`): exactly the free DOFs of nodes that no
/// BEM region holds, and there `M e_j = M_jj e_j`, so `M⁻¹ e_j = e_j/M_jj`.
/// On the coupled bar the interface nodes are BEM application points as
/// well as PD nodes: they must be excluded (their columns carry M_B).
#[test]
fn mass_columns_of_pd_nodes_outside_the_bem_regions_are_diagonal() {
    let (model, sys) = build(Bar::Coupled, "", CONSISTENT);
    let mut in_bem = vec![false; model.nodes.len()];
    for r in &model.bem {
        for &node in &r.nodes {
            in_bem[node] = true;
        }
    }
    let (mut local, mut bem) = (0, 0);
    for (j, &inv) in sys.mass_inverse_columns.iter().enumerate() {
        let node = model.dofs.global_of[j] / 2;
        if in_bem[node] {
            assert_eq!(inv, 0.0, "free DOF {j} of BEM node {node}");
            bem += 1;
            continue;
        }
        local += 1;
        let mut e = vec![0.0; sys.n()];
        e[j] = 1.0;
        let mut y = vec![0.0; sys.n()];
        bempd::linsolve::csc_mul_into(&sys.M, &e, &mut y);
        // the node's lumped mass ρV, nothing elsewhere (exact: no sums)
        assert_eq!(inv, 1.0 / model.mass[node], "free DOF {j}");
        for (i, &yi) in y.iter().enumerate() {
            assert_eq!(yi, if i == j { model.mass[node] } else { 0.0 }, "M[{i}, {j}]");
        }
    }
    assert!(local > 0 && bem > 0, "{local} local, {bem} BEM DOFs");
}

/// The notched plate BEM-PD's M (a diagonal PD part, two dense BEM strips,
/// no nonzero entry between them) is solved block by block by faer's block
/// solver, factored once, for an implicit run (a few solves: the initial
/// acceleration) and an explicit one alike, without factoring the sparse
/// LU as well to race it. Both solve `M x = M x0` back to x0 (|x0| ≤ 1) to
/// round-off: 9e-15 seen with the block elimination it replaced; 1e-12
/// allowed, two orders above it for another order of sums.
#[test]
fn an_implicit_runs_mass_is_factored_once_without_the_race() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/notched_plate/bem_pd_12mpa_short.toml");
    let prep = bempd::run::Prepared::from_file(&path).expect("case");
    let kind = prep.system.kind();
    let x0: Vec<f64> = (0..prep.system.n()).map(|i| (0.37 * i as f64).sin()).collect();
    let mut b = vec![0.0; x0.len()];
    bempd::linsolve::csc_mul_into(&prep.system.M, &x0, &mut b);
    for few in [true, false] {
        let m = bempd::simulation::mass_solver(&prep.system, Backend::Auto, kind, few).expect("mass");
        let bempd::integrate::MassSolver::Factored(mut s) = m else {
            panic!("a BEM region's mass is not diagonal");
        };
        assert_eq!(s.name(), "faer-blocks", "few solves {few}");
        assert_eq!(s.stats().factorizations, 1, "no sparse LU beside it");
        let mut x = b.clone();
        s.solve_in_place(&mut x).expect("solve");
        let err = x.iter().zip(&x0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(err < 1e-12, "few solves {few}: {err:e}");
    }
}

/// A coupled model whose bonds cannot break keeps a row-major copy of K
/// for the time loop's products, and it multiplies as K does (the same
/// products summed in another order: round-off, ~1e-16 of |K x|; 1e-13
/// allowed); a broken bond drops the copy, which would no longer hold.
#[test]
fn an_unbreakable_coupled_model_multiplies_k_by_its_row_copy() {
    let (model, mut sys) = build(Bar::Coupled, "", CONSISTENT);
    assert!(!model.bonds.breakable());
    let rows = sys.K_rows.as_ref().expect("a row-major copy of K");
    let x: Vec<f64> = (0..sys.n()).map(|i| (0.3 * i as f64).cos()).collect();
    let (mut want, mut got) = (vec![0.0; sys.n()], vec![0.0; sys.n()]);
    bempd::linsolve::csc_mul_into(&sys.K, &x, &mut want);
    rows.mul_into(&x, &mut got);
    let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = want.iter().zip(&got).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(diff <= 1e-13 * scale, "{diff:e} of {scale:e}");
    sys.break_bond(&model, 0);
    assert!(sys.K_rows.is_none());
}

/// Runs two simulations of one case step by step to their end, asserting
/// that they break the same bonds at the same steps; returns the largest
/// difference of their displacements and the largest displacement of the
/// second.
fn lockstep(one: &mut Simulation, two: &mut Simulation, file: &str) -> (f64, f64) {
    let (mut worst, mut peak) = (0.0f64, 0.0f64);
    while one.step() < one.n_steps {
        one.advance().unwrap();
        two.advance().unwrap();
        assert_eq!(one.broken_bonds(), two.broken_bonds(), "{file}: step {}", one.step());
        for (x, y) in one.state().u.iter().zip(&two.state().u) {
            worst = worst.max((x - y).abs());
            peak = peak.max(y.abs());
        }
    }
    (worst, peak)
}

/// Newmark multiplies the damping matrix C once a step
/// (`RunSettings::fused_damping`): at the end of a step, after its breaks,
/// by the step's mean velocity (its damping work) and by the next step's
/// damp vector together. On the coupled runs that use it — the
/// two-subdomain cantilever with `C = α M + β K` (α = 2/s added, so that
/// both M's and K's dense BEM blocks are read) and the BEM-PD notched plate
/// with `C = β_B K_B`, at 0.2 MPa (no break) and at 12 MPa (305 bonds
/// break) — it must give the history and the damping work of the run that
/// multiplies twice, with one product a step (and one more in the first,
/// which has none handed to it) instead of two.
///
/// Tolerance (of the peak displacement over the run, and of the damping
/// work) 1e-11. The products sum the same terms in another order (the
/// dense blocks eight columns at a time, the terms of C into one vector
/// before the right-hand side), ~1e-16 relative per entry, which the
/// ill-scaled K*'s solves carry on from step to step. How far that gets
/// depends on the round-off of the matrices themselves, not only on the
/// products: with the BEM matrices of 01286d2 the cantilever measured
/// 4.4e-13 of the peak and 1.4e-13 of the damping work; after the RBF
/// interpolation map and the condensation took faer's LU (the matrices
/// changed in their last bits, the histories by 1e-12) 7.9e-13 and
/// 1.45e-12, and 1.4e-12 and 2.7e-12 with libm's logarithm in the RIM
/// in place of the block one; the notched plate 5.7e-13 and 8.5e-13
/// without breaks, 1.3e-12 with them. With breaks two runs of the same
/// code already differ by up to 3e-12 (the rent-or-buy choice between
/// rank-one updates and refactoring is timed), and the fused against the
/// unfused did as much in ten runs (3.0e-12). An error in the fused
/// product itself (a term of C missing, the damping work taken at the
/// wrong velocity) changes these by orders of magnitude more.
#[test]
fn one_damping_product_a_step_gives_the_history_of_two() {
    let cases = [
        ("cases/cantilever/two_sub_transient_short.toml", 2.0, 1e-11),
        ("cases/notched_plate/bem_pd_0.2mpa_short.toml", 0.0, 1e-11),
        ("cases/notched_plate/bem_pd_12mpa_short.toml", 0.0, 1e-11),
    ];
    for (file, alpha, tol) in cases {
        let mut prep = Prepared::from_file(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).unwrap();
        prep.case.time.rayleigh_alpha = alpha;
        let simulation = |fused: bool| {
            let mut settings = prep.settings(None, None, None, None);
            settings.fused_damping = fused;
            settings.tracked_products = false;
            Simulation::new(&prep.model, &prep.system, settings).unwrap()
        };
        let (mut one, mut two) = (simulation(true), simulation(false));
        let (worst, peak) = lockstep(&mut one, &mut two, file);
        let (e1, e2) = (one.energy(), two.energy());
        let n = one.n_steps;
        println!(
            "{file}: {n} steps, {} broken; |du| {:e} of the peak; damping work {:e} against {:e}",
            one.broken_bonds(),
            worst / peak,
            e1.damping,
            e2.damping
        );
        assert_eq!(one.damping_products(), n + 1, "{file}");
        assert_eq!(two.damping_products(), 2 * n, "{file}");
        assert!(e2.damping > 0.0);
        assert!(worst <= tol * peak, "{file}: {:e}", worst / peak);
        assert!(
            (e1.damping - e2.damping).abs() <= tol * e2.damping,
            "{file}: {e1:?} {e2:?}"
        );
    }
}

/// The products of M's and K_B's dense blocks carried from step to step
/// (`RunSettings::tracked_products`): one pass over K_B's blocks a step
/// gives K_B u, the solve's own equation M_d u, and Newmark's formulas the
/// products of v and a, where the untracked run multiplies M and (fused)
/// C once each a step. On the BEM-PD notched plate (`C = β_B K_B`) at
/// 0.2 MPa (no break) and at 12 MPa with `fracture.recheck` (breaks, steps
/// taken again from saved products, accelerations corrected locally), the
/// latter also with average acceleration (whose recurrence for `X a` has
/// an eigenvalue −1: its round-off does not decay, it adds up), it must
/// give the history and the damping work of the untracked run, and
/// the same bonds must break at the same steps. The two-subdomain
/// cantilever has `C = β K` and no breakable bond: its products are of all
/// of M and K (`K u` from `c_K K u = r − c_M M u` on every row), and it
/// must give the untracked history too; with `C = α M + β K` it does not
/// qualify.
///
/// Tolerance, of the peak displacement and of the damping work: 1e-11,
/// as the fused test's (whose reordered sums alone reach 1e-12–3e-12). A multiplied product
/// carries ~ε |M_d| |u| of round-off per entry; the carried `M_d u` is the
/// difference `r − c_M M_r u − c_K K_x u − (c_K + c_B) K_B u`, over `c_M`,
/// of terms each up to `|K*| |u|` in size, with the solve's backward error
/// (~1e-15 of `|K*| |u|`) on top: several ε per entry, every step, which the
/// ill-scaled K*'s solves carry on as they carry the products' round-off
/// (3.4e-13–6.3e-13 of the peak for the fused test's reordering). Measured:
/// 7.9e-13–1.7e-12 without breaks (depending on the sweeps' order of
/// summation and on the matrices' round-off, see the fused test),
/// 1.1e-12–1.6e-12 with breaks, 1.9e-12–3.2e-12 with breaks and average
/// acceleration. The cantilever's `K u` is the same kind of difference,
/// over `c_K`, on every row: measured 3.8e-12–3.9e-12 over its 2500
/// steps. Its difference grows with the step count (1.6e-11 over the full
/// case's 10 000 steps, where the reordered sums of the fused test grow
/// from 7.5e-13 to 1.4e-12): the bound is for runs of this length.
#[test]
fn carried_block_products_give_the_history_of_multiplied_ones() {
    let cases = [
        ("cases/notched_plate/bem_pd_0.2mpa_short.toml", None, 1e-11),
        ("cases/notched_plate/bem_pd_12mpa_short.toml", None, 1e-11),
        (
            "cases/notched_plate/bem_pd_12mpa_short.toml",
            Some(Method::Newmark),
            1e-11,
        ),
        ("cases/cantilever/two_sub_transient_short.toml", None, 1e-11),
    ];
    for (file, method, tol) in cases {
        let mut prep = Prepared::from_file(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).unwrap();
        prep.case.fracture.recheck = true;
        let simulation = |tracked: bool| {
            let mut settings = prep.settings(method, None, None, None);
            settings.tracked_products = tracked;
            Simulation::new(&prep.model, &prep.system, settings).unwrap()
        };
        let (mut one, mut two) = (simulation(true), simulation(false));
        assert!(one.tracks_products() && !two.tracks_products(), "{file}");
        let (worst, peak) = lockstep(&mut one, &mut two, file);
        let (e1, e2) = (one.energy(), two.energy());
        println!(
            "{file} ({method:?}): {} steps, {} broken, {} re-taken; |du| {:e} of the peak; damping work {:e} against {:e}",
            one.n_steps,
            one.broken_bonds(),
            one.rechecks(),
            worst / peak,
            e1.damping,
            e2.damping
        );
        assert_eq!(one.damping_products(), two.damping_products(), "{file}");
        assert!(e2.damping > 0.0);
        assert!(worst <= tol * peak, "{file}: {:e}", worst / peak);
        assert!(
            (e1.damping - e2.damping).abs() <= tol * e2.damping,
            "{file}: {e1:?} {e2:?}"
        );
    }
    let mut prep = Prepared::from_file(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/cantilever/two_sub_transient_short.toml"),
    )
    .unwrap();
    prep.case.time.rayleigh_alpha = 2.0;
    let sim = Simulation::new(&prep.model, &prep.system, prep.settings(None, None, None, None)).unwrap();
    assert!(!sim.tracks_products(), "C = α M + β K does not qualify");
}

/// An implicit run factors a coupled model's non-diagonal M only where it
/// evaluates an acceleration afresh: the coupled cantilever under
/// 1000 sin(27 t) starts at rest and unloaded, so a0 = 0 without a solve and
/// K* is its only factorization; under the step load, which acts at t = 0,
/// M is factored for a0 = M⁻¹ F0, and M a0 then reproduces F0 (round-off of
/// a 152-DOF LU solve: ~1e-16 of |F0|, 1e-12 allowed).
#[test]
fn the_mass_is_factored_only_for_an_acceleration_evaluated_afresh() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for (file, loaded) in [
        ("cases/cantilever/two_sub_harmonic_short.toml", false),
        ("cases/cantilever/two_sub_transient_short.toml", true),
    ] {
        let prep = Prepared::from_file(&root.join(file)).unwrap();
        assert!(
            prep.system.mass_diagonal.is_none(),
            "{file}: a BEM region's mass is not diagonal"
        );
        let sim = Simulation::new(&prep.model, &prep.system, prep.settings(None, None, None, None)).unwrap();
        let a = &sim.state().a;
        assert_eq!(sim.solver_stats().factorizations, 1 + usize::from(loaded), "{file}");
        if !loaded {
            assert!(a.iter().all(|&x| x == 0.0), "{file}");
            continue;
        }
        let mut f0 = vec![0.0; a.len()];
        prep.system
            .load_into(|k| prep.model.time_fns[k].value(0.0), None, &mut f0);
        let mut ma = vec![0.0; a.len()];
        bempd::linsolve::csc_mul_into(&prep.system.M, a, &mut ma);
        let scale = f0.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        let err = ma.iter().zip(&f0).fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(
            scale > 0.0 && err <= 1e-12 * scale,
            "{file}: |M a0 − F0| = {err:e} of {scale:e}"
        );
    }
}
