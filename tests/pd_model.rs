//! Integration tests of the peridynamic model through the public API:
//! `Case::from_toml_str → Model::build → System::assemble`, the bond list,
//! the DOF elimination of clamps, edge loads and a static bar.
//!
//! All models are small lattices built from TOML text here; the whole file
//! runs in well under a second in the dev profile.

#![allow(non_snake_case)]

use std::collections::HashSet;

use bempd::analysis::static_solve;
use bempd::assembly::System;
use bempd::case::{Backend, Case, Plane};
use bempd::linsolve::csc_mul_into;
use bempd::material::micro_modulus_c0;
use bempd::model::{Model, PRESCRIBED};
use bempd::pd::Bonds;
use nalgebra::{DMatrix, SymmetricEigen};
use sprs::CsMat;

/// Young's modulus of every test model, Pa (steel-like; only ratios matter).
const E: f64 = 2.0e11;
/// Density, kg/m³ (not 1, so that M = ρV is distinguishable from V).
const RHO: f64 = 7850.0;

/// A plane-stress case with `body` (regions, bcs, loads) and a dummy time
/// block, parsed, validated and built.
fn model(body: &str) -> Model {
    let text = format!(
        r#"name = "pd_model_test"
[material]
young = {E:e}
poisson = 0.3
density = {RHO:e}
plane = "stress"

{body}

[time]
dt = 1e-3
t_end = 1e-2
"#
    );
    let case = Case::from_toml_str(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    Model::build(&case).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

/// A `[[region]]` table of a PD rectangle.
fn region(min: [f64; 2], max: [f64; 2], spacing: f64, m: f64, on_edges: &str) -> String {
    format!(
        "[[region]]\nkind = \"pd\"\nmin = [{}, {}]\nmax = [{}, {}]\nspacing = {spacing}\n\
         horizon_factor = {m}\nnodes_on_edges = [{on_edges}]\n",
        min[0], min[1], max[0], max[1]
    )
}

/// A sparse matrix as a dense one (duplicates, if any, are summed).
fn dense(a: &CsMat<f64>) -> DMatrix<f64> {
    let mut d = DMatrix::zeros(a.rows(), a.cols());
    for (&v, (r, c)) in a.iter() {
        d[(r, c)] += v;
    }
    d
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Homogeneous displacement `u = ε x` at `points`, node-major.
fn homogeneous(points: impl Iterator<Item = [f64; 2]>, eps: [[f64; 2]; 2]) -> Vec<f64> {
    points
        .flat_map(|p| [eps[0][0] * p[0] + eps[0][1] * p[1], eps[1][0] * p[0] + eps[1][1] * p[1]])
        .collect()
}

/// Net bond force on `node` (sum over its bonds), N.
fn net_force(bonds: &Bonds, node: usize, u: &[f64]) -> ([f64; 2], f64) {
    let (mut f, mut scale) = ([0.0; 2], 0.0);
    for b in 0..bonds.len() {
        let sign = if bonds.i[b] as usize == node {
            1.0
        } else if bonds.j[b] as usize == node {
            -1.0
        } else {
            continue;
        };
        let fb = bonds.force_on_i(b, u);
        f[0] += sign * fb[0];
        f[1] += sign * fb[1];
        scale += fb[0].hypot(fb[1]);
    }
    (f, scale)
}

/// Strain energy density `W_i` at the central node of a large square lattice
/// with m = δ/Δx under the homogeneous strain `eps`, J/m³: only the bonds of
/// the central node are built (the `keep` filter of `Bonds::add_lattice`),
/// each bond's energy `½ k_b (e·Δu)²` is split equally between its two
/// nodes, so `W_i = ½ Σ_j ½ k_b (e·Δu)² / V_i = ½ strain_energy / V_i`.
fn central_energy(m: f64, plane: Plane, eps: [[f64; 2]; 2]) -> f64 {
    let dx = 1e-3;
    let n = m.ceil() as usize + 1; // lattice half-width > δ: a full horizon
    let side = 2 * n + 1;
    let pts: Vec<[f64; 2]> = (0..side * side)
        .map(|k| [(k % side) as f64 * dx, (k / side) as f64 * dx])
        .collect();
    let ids: Vec<u32> = (0..pts.len() as u32).collect();
    let vol = vec![dx * dx; pts.len()];
    let centre = (n * side + n) as u32;
    let delta = m * dx;
    let c0 = micro_modulus_c0(E, delta, plane);
    let mut bonds = Bonds::default();
    bonds.add_lattice(&pts, &ids, &vol, delta, dx, c0, |a, b| a == centre || b == centre);
    assert!(bonds.i.iter().zip(&bonds.j).all(|(&a, &b)| a == centre || b == centre));
    let u = homogeneous(pts.iter().copied(), eps);
    0.5 * bonds.strain_energy(&u) / (dx * dx)
}

/// Test plan item 1: K over the free DOFs of a clamped plate is symmetric; M
/// is diagonal with the lumped masses ρ·V_i.
#[test]
fn stiffness_is_symmetric_and_mass_is_diagonal_rho_v() {
    // 12 × 8 cell-centred nodes, Δx = 0.25, m = 3, clamp layer outside x = 0.
    let md = model(&format!(
        "{}[[bc]]\nsegment = [[0.0, 0.0], [0.0, 2.0]]\n",
        region([0.0, 0.0], [3.0, 2.0], 0.25, 3.0, "")
    ));
    let sys = System::assemble(&md).unwrap();
    let n = md.dofs.n_free();
    assert_eq!((sys.K.rows(), sys.K.cols()), (n, n));
    assert_eq!((sys.M.rows(), sys.M.cols()), (n, n));

    // Pattern: every stored (r, c) has a stored (c, r).
    let pattern: HashSet<(usize, usize)> = sys.K.iter().map(|(_, rc)| rc).collect();
    assert!(pattern.iter().all(|&(r, c)| pattern.contains(&(c, r))));
    // Values: each bond adds k_b w_r w_c to (r, c) and k_b w_c w_r to (c, r)
    // in the same bond order, so the assembly is in fact bitwise symmetric;
    // 1e-12 · max|K| would still admit a reordered summation (a few tens of
    // bond terms per entry, each rounding at 1e-16 relative).
    let k = dense(&sys.K);
    let kmax = k.amax();
    let asym = (&k - k.transpose()).amax();
    assert!(asym <= 1e-12 * kmax, "asymmetry {asym:e} vs max |K| {kmax:e}");
    // Positive diagonal (every free node has bonds).
    assert!((0..n).all(|d| k[(d, d)] > 0.0));

    // M: the same pattern as K, but only the diagonal is non-zero, and it is
    // ρ V_i with V_i = Δx² for every node of a cell-centred lattice (the
    // spec's volume rule: full cells, none clipped). Relative 1e-12: V_i is
    // computed as a difference of coordinates, exact only to round-off.
    let cell = 0.25 * 0.25;
    for (&v, (r, c)) in sys.M.iter() {
        if r != c {
            assert_eq!(v, 0.0, "M[{r},{c}]");
        } else {
            let node = md.dofs.global_of[r] / 2;
            assert!(node < md.n_real, "free DOF on a fictitious node");
            assert!((v - RHO * cell).abs() <= 1e-12 * RHO * cell, "M[{r},{r}] = {v}");
            assert!((v - RHO * md.volume[node]).abs() <= 1e-12 * v);
        }
    }
    let diag = sys.mass_diagonal.as_ref().expect("PD mass is lumped");
    assert!(diag.iter().all(|&m| (m - RHO * cell).abs() <= 1e-12 * RHO * cell));
    // The linear combination a M + b K keeps the shared pattern.
    let c = sys.combination(bempd::integrate::Coefs {
        m: 2.0,
        k: 3.0,
        kb: 0.0,
    });
    let cd = dense(&c);
    assert!((&cd - (dense(&sys.M) * 2.0 + &k * 3.0)).amax() <= 1e-12 * 3.0 * kmax);
}

/// Test plan item 2: in a free plate K annihilates the three linearized
/// rigid-body modes, and its null space has dimension exactly 3.
#[test]
fn free_body_null_space_is_exactly_the_three_rigid_modes() {
    // 6 × 5 cell-centred nodes, Δx = 1, m = 3: 60 DOFs, no [[bc]].
    let md = model(&region([0.0, 0.0], [6.0, 5.0], 1.0, 3.0, ""));
    assert_eq!(md.n_real, 30);
    let sys = System::assemble(&md).unwrap();
    assert_eq!(sys.n(), md.n_dofs());
    assert!(md.dofs.global_of.iter().enumerate().all(|(k, &g)| k == g));

    // Frobenius norm, an upper bound of the spectral norm.
    let k_norm = dense(&sys.K).norm();
    // Displacement [ux, uy] of a rigid mode at (x, y).
    type Mode = fn(f64, f64) -> [f64; 2];
    let modes: [(&str, Mode); 3] = [
        ("x translation", |_, _| [1.0, 0.0]),
        ("y translation", |_, _| [0.0, 1.0]),
        // Linearized rotation θ(−y, x), θ = 1e-3, about the origin (a corner).
        ("rotation", |x, y| [-1e-3 * y, 1e-3 * x]),
    ];
    let mut ku = vec![0.0; sys.n()];
    for (name, mode) in &modes {
        let u: Vec<f64> = md.nodes.iter().flat_map(|p| mode(p.x, p.y)).collect();
        csc_mul_into(&sys.K, &u, &mut ku);
        // e·Δu vanishes analytically for each mode; what remains is round-off
        // of sums of ~50 terms per row, ~1e-15 of |K|·|u|.
        let rel = norm(&ku) / (k_norm * norm(&u));
        assert!(rel < 1e-12, "{name}: |K u| / (|K| |u|) = {rel:e}");
    }

    // Spectrum of the dense K: exactly three zero eigenvalues. Round-off in
    // the eigenvalues is ~n ε λ_max ≈ 1e-14 λ_max (observed |λ_1..3| ≤
    // 3e-16 λ_max), hence the 1e-10 bound; the lowest deformation mode of
    // this small plate is observed at λ_4 = 0.058 λ_max, far above the 1e-6
    // floor.
    let mut lam: Vec<f64> = SymmetricEigen::new(dense(&sys.K)).eigenvalues.iter().copied().collect();
    lam.sort_by(f64::total_cmp);
    let lmax = *lam.last().unwrap();
    let zeros = lam.iter().filter(|l| l.abs() < 1e-10 * lmax).count();
    assert_eq!(
        zeros,
        3,
        "eigenvalues / λ_max: {:?}",
        &lam[..6].iter().map(|l| l / lmax).collect::<Vec<_>>()
    );
    assert!(lam[..3].iter().all(|l| l.abs() < 1e-10 * lmax));
    assert!(lam[3] > 1e-6 * lmax, "λ_4 / λ_max = {:e}", lam[3] / lmax);
}

/// Test plan item 3: nodal volumes add up to the region's area in every
/// layout; the total mass is ρ·area (fictitious clamp nodes add none).
#[test]
fn nodal_volumes_add_up_to_region_area() {
    // (nodes_on_edges, min, max, spacing, nodes along x, along y, area)
    let layouts = [
        // cell-centred: 3/0.25 = 12 and 2/0.25 = 8 cells, one node each
        ("", [0.0, 0.0], [3.0, 2.0], 0.25, 12, 8, 6.0),
        // nodes on all four edges: 8 × 6 cells -> 9 × 7 nodes with half
        // cells along the edges and quarter cells at the corners
        (
            r#""left", "right", "bottom", "top""#,
            [0.0, 0.0],
            [4.0, 3.0],
            0.5,
            9,
            7,
            12.0,
        ),
        // mixed: nodes on the left edge only, x length (6 + ½) Δx ->
        // nodes at 0, 0.5, ..., 3.0 (first cell half, last cell full);
        // y cell-centred with 4 cells
        (r#""left""#, [0.0, -1.0], [3.25, 1.0], 0.5, 7, 4, 6.5),
    ];
    for (on, min, max, dx, nx, ny, area) in layouts {
        let md = model(&region(min, max, dx, 3.0, on));
        assert_eq!(md.n_real, nx * ny, "[{on}]");
        let total: f64 = md.volume[..md.n_real].iter().sum();
        // A sum of ≤ 100 exact-to-round-off products: 1e-12 relative.
        assert!((total - area).abs() <= 1e-12 * area, "[{on}]: Σ V = {total} vs {area}");
        assert!((md.total_mass() - RHO * area).abs() <= 1e-12 * RHO * area, "[{on}]");
        let vmin = md.volume.iter().copied().fold(f64::INFINITY, f64::min);
        let expect_min = match on {
            "" => dx * dx,
            r#""left""# => 0.5 * dx * dx,
            _ => 0.25 * dx * dx,
        };
        assert!(
            (vmin - expect_min).abs() <= 1e-12 * expect_min,
            "[{on}]: min V = {vmin}"
        );
    }
    let mixed = model(&region([0.0, -1.0], [3.25, 1.0], 0.5, 3.0, r#""left""#));
    let xs: Vec<f64> = mixed.nodes[..7].iter().map(|p| p.x).collect();
    assert!(xs[0].abs() < 1e-12 && (xs[6] - 3.0).abs() < 1e-12, "{xs:?}");

    // With a clamp layer outside x = 0, the fictitious nodes carry volume
    // (for their bonds) but the body's mass is unchanged.
    let clamped = model(&format!(
        "{}[[bc]]\nsegment = [[0.0, 0.0], [0.0, 2.0]]\n",
        region([0.0, 0.0], [3.0, 2.0], 0.25, 3.0, "")
    ));
    assert!(clamped.nodes.len() > clamped.n_real);
    assert!((clamped.total_mass() - RHO * 6.0).abs() <= 1e-12 * RHO * 6.0);
}

/// Test plan item 4: a homogeneous deformation u = ε x is in equilibrium at
/// interior nodes (the bonds of a full horizon cancel in ± ξ pairs) but not
/// at the free surface, where half the horizon is missing (the PD surface
/// effect).
#[test]
fn uniform_strain_is_in_equilibrium_inside_and_not_at_the_surface() {
    // Free 16 × 16 plate, Δx = 0.25, δ = 0.75.
    let (l, dx, delta) = (4.0, 0.25, 0.75);
    let md = model(&region([0.0, 0.0], [l, l], dx, 3.0, ""));
    let sys = System::assemble(&md).unwrap();
    let strains = [
        ("dilatation", [[1e-3, 0.0], [0.0, 1e-3]]),
        ("pure shear", [[0.0, 1e-3], [1e-3, 0.0]]),
    ];
    let node_at = |x: f64, y: f64| {
        md.nodes[..md.n_real]
            .iter()
            .position(|p| (p.x - x).abs() < 1e-9 && (p.y - y).abs() < 1e-9)
            .unwrap()
    };
    let interior = node_at(2.125, 2.125);
    let surface = node_at(0.125, 2.125); // outermost column, mid-height
    let mut ku = vec![0.0; sys.n()];
    for (name, eps) in strains {
        let u = homogeneous(md.nodes.iter().map(|p| p.to_array()), eps);
        csc_mul_into(&sys.K, &u, &mut ku);
        let mut checked = 0;
        for (n, p) in md.nodes[..md.n_real].iter().enumerate() {
            let (f, scale) = net_force(&md.bonds, n, &u);
            // K u is the internal force: minus the bond forces on the node.
            // Both add the same ≤ 24 bond terms: round-off 1e-12 of Σ|f_b|.
            for c in 0..2 {
                assert!(
                    (ku[2 * n + c] + f[c]).abs() <= 1e-12 * scale,
                    "{name}: K u vs bonds at {n}"
                );
            }
            let depth = p.x.min(p.y).min(l - p.x).min(l - p.y);
            if depth >= delta {
                // Full horizon inside: exact cancellation up to round-off of
                // 24 terms, 1e-12 relative to their magnitudes.
                assert!(f[0].hypot(f[1]) <= 1e-12 * scale, "{name}: node {n} at {p:?}: {f:?}");
                checked += 1;
            }
        }
        assert_eq!(checked, 10 * 10, "nodes with depth >= δ: columns 3..=12");
        let (fi, si) = net_force(&md.bonds, interior, &u);
        assert!(fi[0].hypot(fi[1]) <= 1e-12 * si);
        // The surface node's bonds all point into the body; their resultant
        // is an O(1) fraction of Σ|f_b| (observed 0.47 for the dilatation,
        // 0.69 for the shear); 0.1 is a safe floor for "clearly non-zero".
        let (fs, ss) = net_force(&md.bonds, surface, &u);
        let ratio = fs[0].hypot(fs[1]) / ss;
        assert!(ratio > 0.1, "{name}: surface resultant / Σ|f_b| = {ratio}");
        if name == "dilatation" {
            // Tension pulls the left-edge node into the body (+x), no y part
            // at mid-height by symmetry.
            assert!(fs[0] > 0.0 && fs[1].abs() <= 1e-12 * ss, "{fs:?}");
        } else {
            // Shear: the y resultant (Σ 2γ k ξ e_x e_y² > 0), no x part.
            assert!(fs[1] > 0.0 && fs[0].abs() <= 1e-12 * ss, "{fs:?}");
        }
    }
}

/// Test plan item 5: the discrete lattice energy density of a uniform strain
/// at an interior node converges to the classical value as m = δ/Δx grows.
///
/// Reference values: with c0 of Eq. 7 the continuum PD energy of a
/// dilatation ε equals the classical one, `E ε²/(1 − ν)` = 1.5 E ε² in plane
/// stress (ν = 1/3) and `E ε²/((1 + ν)(1 − 2ν))` = 1.6 E ε² in plane strain
/// (ν = 1/4); for the pure shear ε_xy = γ it is 2 μ γ² = 0.75 E γ² (plane
/// stress). The lattice sum differs by the quadrature error of the
/// partial-volume rule. Observed relative errors (identical in plane stress
/// and strain: only c0 differs), confirmed by an independent Python sum:
///
/// | m  | dilatation | pure shear (45°) |
/// |----|------------|------------------|
/// | 3  | −1.906e-2  | −1.061e-1        |
/// | 5  | −2.664e-3  | −2.131e-2        |
/// | 8  | −1.165e-3  | −6.041e-3        |
/// | 12 | −2.874e-4  | −1.653e-3        |
///
/// i.e. ~m⁻³ (|err|·m³ = 0.51, 0.33, 0.60, 0.50 for the dilatation and
/// 2.9, 2.7, 3.1, 2.9 for the shear), not strictly monotone between
/// neighbouring m (m = 6 gives −2.72e-3, slightly worse than m = 5). The
/// shear error at m = 3 (−10.6 %) is the square lattice's anisotropy:
/// C11 is +1.0 % and C12 = C66 −10.6 % off the isotropic values.
#[test]
fn lattice_strain_energy_converges_to_classical_values() {
    let eps = 1e-3;
    let dil = [[eps, 0.0], [0.0, eps]];
    let shear = [[0.0, eps], [eps, 0.0]];
    let ms = [3.0, 5.0, 8.0, 12.0];
    let mut prev = (f64::INFINITY, f64::INFINITY);
    for m in ms {
        let stress = central_energy(m, Plane::Stress, dil) / (1.5 * E * eps * eps) - 1.0;
        let strain = central_energy(m, Plane::Strain, dil) / (1.6 * E * eps * eps) - 1.0;
        let sh = central_energy(m, Plane::Stress, shear) / (0.75 * E * eps * eps) - 1.0;
        println!("m = {m:>2}: dilatation {stress:+.4e} (strain {strain:+.4e}), shear {sh:+.4e}");
        // Plane strain differs only by the constant c0 (210/5 vs 315/8), so
        // the relative errors agree to round-off.
        assert!((stress - strain).abs() < 1e-12, "m = {m}");
        // Convergence along this sequence of m ...
        assert!(
            stress.abs() < prev.0 && sh.abs() < prev.1,
            "m = {m}: {stress:e}, {sh:e}"
        );
        prev = (stress.abs(), sh.abs());
        // ... at the observed rate: |err| m³ stays below 1 (dilatation) and
        // 4 (shear), about 1.6× and 1.3× the largest observed constants.
        assert!(stress.abs() * m.powi(3) < 1.0, "m = {m}: {stress:e}");
        assert!(sh.abs() * m.powi(3) < 4.0, "m = {m}: {sh:e}");
    }
    // At m = 12 the dilatation energy is within 1e-3 (observed 2.9e-4; the
    // m⁻³ bound above gives 5.8e-4), far inside the 2 % one might accept.
    let err12 = central_energy(12.0, Plane::Stress, dil) / (1.5 * E * eps * eps) - 1.0;
    assert!(err12.abs() < 1e-3, "{err12:e}");
    // At the paper's m = 3 the dilatation is 1.9 % low: within 2 % but not
    // by much, which is worth knowing when comparing with classical results.
    let err3 = central_energy(3.0, Plane::Stress, dil) / (1.5 * E * eps * eps) - 1.0;
    assert!(err3 < 0.0 && err3.abs() < 0.02, "{err3:e}");
}

/// Test plan item 6: clamps: a fictitious layer outside the edge adds nodes
/// that are all prescribed and leaves every real DOF free; an inside layer
/// prescribes the body's nodes within δ of the edge.
#[test]
fn clamp_layers_prescribe_the_right_dofs() {
    // 12 × 8 cell-centred nodes (x = 0.125, 0.375, ...), Δx = 0.25, δ = 0.75.
    let plate = region([0.0, 0.0], [3.0, 2.0], 0.25, 3.0, "");
    let (ny, delta) = (8, 0.75);

    // Outside: layers at x = −0.125, −0.375, closer than δ to the first
    // real column (x = 0.125); −0.625 would be exactly δ from it, where the
    // kernel vanishes, and is not made.
    let out = model(&format!(
        "{plate}[[bc]]\nsegment = [[0.0, 0.0], [0.0, 2.0]]\npd_layer = \"outside\"\n"
    ));
    let n_fict = out.nodes.len() - out.n_real;
    assert_eq!(out.n_real, 96);
    assert_eq!(n_fict, 2 * ny);
    assert_eq!(out.dofs.n_free(), 2 * out.n_real);
    assert_eq!(out.dofs.prescribed.len(), 2 * n_fict);
    let prescribed: HashSet<usize> = out.dofs.prescribed.iter().map(|p| p.dof).collect();
    for n in out.n_real..out.nodes.len() {
        let p = out.nodes[n];
        assert!(p.x < 0.0 && p.x > -delta, "fictitious node at {p:?}");
        assert_eq!(out.region_of[n], -1);
        assert!(prescribed.contains(&(2 * n)) && prescribed.contains(&(2 * n + 1)));
        assert_eq!(out.dofs.free_of[2 * n], PRESCRIBED);
    }
    assert!(out.dofs.prescribed.iter().all(|p| p.value == 0.0) && out.homogeneous_dirichlet());
    // Bonds join a fictitious node only to real ones, and every fictitious
    // node carries at least one bond.
    let fict = |n: u32| n as usize >= out.n_real;
    assert!((0..out.bonds.len()).all(|b| !(fict(out.bonds.i[b]) && fict(out.bonds.j[b]))));
    let bonded: HashSet<u32> = out
        .bonds
        .i
        .iter()
        .chain(&out.bonds.j)
        .copied()
        .filter(|&n| fict(n))
        .collect();
    assert_eq!(bonded.len(), n_fict);

    // Inside: the columns x = 0.125, 0.375, 0.625 (< δ) are prescribed,
    // no fictitious nodes.
    let ins = model(&format!(
        "{plate}[[bc]]\nsegment = [[0.0, 0.0], [0.0, 2.0]]\npd_layer = \"inside\"\n"
    ));
    assert_eq!(ins.nodes.len(), ins.n_real);
    let expect: HashSet<usize> = ins
        .nodes
        .iter()
        .enumerate()
        .filter(|(_, p)| p.x < delta)
        .flat_map(|(n, _)| [2 * n, 2 * n + 1])
        .collect();
    assert_eq!(expect.len(), 2 * 3 * ny);
    let got: HashSet<usize> = ins.dofs.prescribed.iter().map(|p| p.dof).collect();
    assert_eq!(got, expect);
    assert_eq!(ins.dofs.n_free(), 2 * (ins.n_real - 3 * ny));

    // Inside with fix = ["ux"] only (a roller): only the x DOFs.
    let roller = model(&format!(
        "{plate}[[bc]]\nsegment = [[0.0, 0.0], [0.0, 2.0]]\nfix = [\"ux\"]\npd_layer = \"inside\"\n"
    ));
    assert!(roller.dofs.prescribed.iter().all(|p| p.dof.is_multiple_of(2)));
    assert_eq!(roller.dofs.prescribed.len(), 3 * ny);

    // Outside on an edge that carries a node row (nodes_on_edges): the row
    // on the edge is prescribed too; the first free row is x = 0.25, so only
    // the layer x = −0.25 is closer than δ to it (−0.5 is at δ: no node).
    let on = model(&format!(
        "{}[[bc]]\nsegment = [[0.0, 0.0], [0.0, 2.0]]\n",
        region([0.0, 0.0], [2.875, 2.0], 0.25, 3.0, r#""left""#)
    ));
    assert_eq!(on.nodes.len() - on.n_real, ny);
    assert_eq!(on.dofs.n_free(), 2 * (on.n_real - ny));
    let edge_row = (0..on.n_real).filter(|&n| on.nodes[n].x.abs() < 1e-12);
    assert!(edge_row.into_iter().all(|n| on.dofs.free_of[2 * n] == PRESCRIBED));
}

/// Test plan item 7: `total_force` on an edge: the load vector sums to the
/// resultant and sits on the outermost node column only.
#[test]
fn edge_loads_sum_to_total_force_on_outermost_column() {
    for (on_edges, max_x, outer_x, ny) in [("", 3.0, 2.875, 8), (r#""right", "bottom", "top""#, 2.875, 2.875, 9)] {
        for dist in ["uniform", "parabolic"] {
            let md = model(&format!(
                "{}[[bc]]\nsegment = [[0.0, 0.0], [0.0, 2.0]]\n[[load]]\nsegment = [[{max_x}, 0.0], [{max_x}, 2.0]]\n\
                 total_force = [0.0, -1000.0]\ndistribution = \"{dist}\"\n",
                region([0.0, 0.0], [max_x, 2.0], 0.25, 3.0, on_edges)
            ));
            let sys = System::assemble(&md).unwrap();
            assert_eq!(sys.loads.len(), 1);
            let f = &sys.loads[0].1;
            let (mut fx, mut fy, mut loaded) = (0.0, 0.0, Vec::new());
            for (k, &v) in f.iter().enumerate() {
                let g = md.dofs.global_of[k];
                if g.is_multiple_of(2) {
                    fx += v;
                } else {
                    fy += v;
                }
                if v != 0.0 {
                    let p = md.nodes[g / 2];
                    assert!((p.x - outer_x).abs() < 1e-9, "[{on_edges}] {dist}: load at {p:?}");
                    assert_eq!(g % 2, 1, "x load at {p:?}");
                    loaded.push((p.y, v));
                }
            }
            // The shares are integrals of the shape over the nodes' cells,
            // which tile the segment: the sum telescopes to the resultant up
            // to round-off (1e-9 relative is generous).
            assert!((fy + 1000.0).abs() <= 1e-9 * 1000.0, "[{on_edges}] {dist}: Σ fy = {fy}");
            assert_eq!(fx, 0.0);
            if dist == "parabolic" && on_edges.is_empty() {
                // Parabolic shape φ(s) = 6 s(1 − s), s = y/2 along the
                // segment: the top cell [1.75, 2] gets ∫ φ over s in
                // [0.875, 1] = 1 − (3s² − 2s³)|_0.875 = 0.04296875 of the
                // force (hand value); every cell's share is positive.
                assert_eq!(loaded.len(), ny);
                let top = loaded.iter().find(|(y, _)| (y - 1.875).abs() < 1e-9).unwrap().1;
                assert!((top + 1000.0 * 0.04296875).abs() <= 1e-9 * 1000.0, "{top}");
            }
            if dist == "uniform" {
                // Uniform: −1000/2 N/m times each cell's width: 0.25 m inside,
                // 0.125 m for the corner half cells of the on-edge layout.
                assert_eq!(loaded.len(), ny);
                for (y, v) in &loaded {
                    let w = if on_edges.is_empty() || (y.abs() > 1e-9 && (y - 2.0).abs() > 1e-9) {
                        0.25
                    } else {
                        0.125
                    };
                    assert!((v + 500.0 * w).abs() <= 1e-9 * 1000.0, "[{on_edges}] y = {y}: {v}");
                }
            }
        }
    }
}

/// Test plan item 8: a PD bar under end tension, clamped with an inside
/// layer: the tip displacement is within a few % of F L/(E A).
///
/// Observed (L = 20, H = 2, Δx = 0.1, m = 3): tip / (F L/(E A)) = 0.9704,
/// i.e. 3.0 % *stiffer* than the bar formula, made of
/// - the clamp layer: the nodes in 0 ≤ x ≤ δ do not stretch, so the free
///   length is about L − δ (−1.5 %); the observed effective length
///   tip / mid-bar strain is 19.72 = L − 0.28;
/// - the lattice at m = 3 is anisotropic: its axial modulus along a lattice
///   axis is C11 − C12²/C11 = 1.037 E (from the energies of test 5), which
///   alone would give a strain 3.6 % low;
/// - the PD surface effect softens the δ-thick layers at y = 0 and y = H:
///   the mid-bar strain is 2.1 % above the interior lattice prediction
///   (0.984 σ/E against σ/1.037E). A wider bar (H = 4, same Δx) shows
///   half of it (+1.0 %, 0.974 σ/E): the surface layers are a smaller
///   fraction of the section.
///
/// A roller clamp (ux only) instead of the full clamp changed the tip by
/// 0.07 % in an exploratory run: restraining the Poisson contraction at the
/// clamp hardly matters.
#[test]
fn bar_tension_tip_displacement_matches_fl_over_ea() {
    let (l, h, dx, m, f) = (20.0, 2.0, 0.1, 3.0, 1.0e6);
    let delta = m * dx;
    let md = model(&format!(
        "{}[[bc]]\nsegment = [[0.0, 0.0], [0.0, {h}]]\npd_layer = \"inside\"\n\
         [[load]]\nsegment = [[{l}, 0.0], [{l}, {h}]]\ntotal_force = [{f:e}, 0.0]\n",
        region([0.0, 0.0], [l, h], dx, m, "")
    ));
    let sys = System::assemble(&md).unwrap();
    let sol = static_solve(&md, &sys, Backend::Faer).unwrap();
    let column_mean = |x: f64| {
        let (mut s, mut c) = (0.0, 0);
        for (n, p) in md.nodes[..md.n_real].iter().enumerate() {
            if (p.x - x).abs() < 1e-6 * dx {
                s += sol.u_all[2 * n];
                c += 1;
            }
        }
        assert_eq!(c, 20);
        s / c as f64
    };
    // Clamped nodes do not move.
    assert!(md.dofs.prescribed.iter().all(|p| sol.u_all[p.dof] == 0.0));
    let bar = f * l / (E * h); // F L/(E A), A = H × unit thickness
    let tip = column_mean(l - 0.5 * dx);
    let ratio = tip / bar;
    println!("tip / (F L/(E A)) = {ratio:.5}");
    // "Within a few %": observed −3.0 %; 5 % leaves room for the three
    // effects listed above without hiding a factor error.
    assert!((ratio - 1.0).abs() < 0.05, "tip / (F L/(E A)) = {ratio}");

    // Away from both ends the strain is uniform; compare it with the
    // interior lattice modulus E_lat = C11 − C12²/C11, with C11 from the
    // energy ½ C11 ε² of a uniaxial strain and C11 + C12 from that of the
    // dilatation (W = (C11 + C12) ε²).
    let eps = 1e-3;
    let c11 = 2.0 * central_energy(m, Plane::Stress, [[eps, 0.0], [0.0, 0.0]]) / (eps * eps);
    let c12 = central_energy(m, Plane::Stress, [[eps, 0.0], [0.0, eps]]) / (eps * eps) - c11;
    let e_lat = c11 - c12 * c12 / c11;
    let (x1, x2) = (0.25 * l + 0.5 * dx, 0.75 * l + 0.5 * dx);
    let strain = (column_mean(x2) - column_mean(x1)) / (x2 - x1);
    let sigma = f / h;
    println!(
        "E_lat / E = {:.4}, mid strain · E / σ = {:.4}, · E_lat / σ = {:.4}, effective length {:.3}",
        e_lat / E,
        strain * E / sigma,
        strain * e_lat / sigma,
        tip / strain
    );
    // The surface effect only softens: the strain exceeds the interior
    // lattice prediction, by a fraction of the boundary layers' share
    // 2δ/H = 30 % (observed +2.1 %; 5 % is the bound).
    let soft = strain * e_lat / sigma - 1.0;
    assert!(soft > 0.0 && soft < 0.05, "surface softening {soft}");
    // The clamp layer removes about δ of the stretched length; end effects
    // at the clamp and the loaded edge are each of order Δx (observed
    // L − 0.28 against L − δ = L − 0.3), so ± δ/2.
    let l_eff = tip / strain;
    assert!((l_eff - (l - delta)).abs() < 0.5 * delta, "effective length {l_eff}");
}

/// The unsymmetric modes path (Schur of the projected K⁻¹M, used for BEM
/// systems) agrees with the symmetric Rayleigh–Ritz path on a symmetric
/// system: same lowest frequencies, no imaginary parts.
#[test]
fn unsymmetric_modes_path_matches_the_symmetric_one() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let prep = bempd::run::Prepared::from_file(&root.join("cases/cantilever/pd_only_transient_short.toml")).unwrap();
    let backend = bempd::case::Backend::Faer;
    let sym = bempd::analysis::natural_frequencies(&prep.system, 4, backend).unwrap();
    let mut unsym_sys = prep.system.clone();
    unsym_sys.symmetric = false;
    let uns = bempd::analysis::natural_frequencies(&unsym_sys, 4, backend).unwrap();
    for k in 0..4 {
        // Both converge to 1e-12 in the eigenvalues; 1e-9 relative in ω.
        assert!(
            (uns.omega[k] / sym.omega[k] - 1.0).abs() < 1e-9,
            "{k}: {} vs {}",
            uns.omega[k],
            sym.omega[k]
        );
        assert_eq!(uns.omega_imag[k], 0.0);
    }
}
