//! The boundary matrices H and G of the displacement integral equation
//! (Eq. 15 without the inertia term), collocated at the boundary nodes and
//! at the internal nodes, and the static mixed boundary value problem
//! `H u = G t`.
//!
//! Rows: `2 s + i` for source s (boundary nodes first, then internal nodes)
//! and the direction i of the unit point force. H columns: `2 n + j` for the
//! displacement DOFs (boundary nodes, then internal nodes); G columns:
//! `2 q + j` for the traction slots q of the mesh (two slots at a corner).
//!
//! Integration on an element:
//! - source not on the element: Gauss–Legendre (10 points) on pieces graded
//!   toward the point of the element nearest to the source, so that every
//!   piece is no longer than its distance to the source (near-singular
//!   integrals by subdivision);
//! - source at a node of the (straight) element: for G the `ln|ξ − ξ_s|` part
//!   by the split log-weighted rule and the rest by Gauss; for H, `∂r/∂n = 0`
//!   on the element and `T*_ij N_k J ∝ N_k(ξ)/(ξ − ξ_s)`, a polynomial for the
//!   other two nodes (`N_k(ξ_s) = 0`), integrated exactly by 4-point Gauss;
//!   the source's own block is not integrated:
//! - the 2×2 diagonal block of H at a boundary source, free term `c_ij`
//!   included, is `−Σ` of the row's other boundary blocks (a rigid
//!   translation gives no traction); at an internal source `c_ij = δ_ij`.

#![allow(non_snake_case)]

use nalgebra::DMatrix;

use super::kernels::Kelvin;
use super::mesh::{shape, Element, RectangleMesh, NODE_XI};
use super::quadrature::{for_each_log_singular_point, for_each_point_on_pieces, gauss_legendre_cached};

/// Gauss points per piece for regular and near-singular element integrals.
const N_GAUSS: usize = 10;
/// Log-weighted and Gauss points per side for the singular G integrals
/// (exact for the quadratic shape functions times ln|ξ − ξ_s|).
const N_LOG: usize = 8;

/// H and G of one BEM region.
#[derive(Debug, Clone)]
pub struct BoundaryMatrices {
    /// `2(n_b + n_i) × 2(n_b + n_i)`.
    pub H: DMatrix<f64>,
    /// `2(n_b + n_i) × 2 n_slots`.
    pub G: DMatrix<f64>,
    /// Boundary nodes.
    pub n_boundary: usize,
    /// Internal nodes.
    pub n_internal: usize,
}

/// Assembles H and G for the mesh with kernel constants `k`.
pub fn boundary_matrices(mesh: &RectangleMesh, k: &Kelvin) -> BoundaryMatrices {
    let (nb, ni, ns) = (mesh.nodes.len(), mesh.internal.len(), mesh.traction_slots.len());
    let n_src = nb + ni;
    let mut H = DMatrix::<f64>::zeros(2 * n_src, 2 * n_src);
    let mut G = DMatrix::<f64>::zeros(2 * n_src, 2 * ns);
    for s in 0..n_src {
        let x = if s < nb { mesh.nodes[s] } else { mesh.internal[s - nb] };
        for el in &mesh.elements {
            let local = if s < nb {
                el.nodes.iter().position(|&n| n == s)
            } else {
                None
            };
            match local {
                Some(ks) => singular_element(k, x, el, ks, s, &mut H, &mut G),
                None => regular_element(k, x, el, s, &mut H, &mut G),
            }
        }
        if s < nb {
            // Rigid translation: Σ_n H(s, n) = 0 over the boundary nodes.
            for i in 0..2 {
                for j in 0..2 {
                    let others: f64 = (0..nb).filter(|&n| n != s).map(|n| H[(2 * s + i, 2 * n + j)]).sum();
                    H[(2 * s + i, 2 * s + j)] = -others;
                }
            }
        } else {
            for i in 0..2 {
                H[(2 * s + i, 2 * s + i)] = 1.0;
            }
        }
    }
    BoundaryMatrices {
        H,
        G,
        n_boundary: nb,
        n_internal: ni,
    }
}

/// Adds `N_k J w · U*` to G and `N_k J w · T*` to H at one point.
#[allow(clippy::too_many_arguments)]
fn add_point(
    k: &Kelvin,
    x: [f64; 2],
    el: &Element,
    xi: f64,
    w: f64,
    s: usize,
    H: &mut DMatrix<f64>,
    G: &mut DMatrix<f64>,
) {
    let y = el.point(xi);
    let d = [y[0] - x[0], y[1] - x[1]];
    let (u, t) = (k.u(d), k.t(d, el.normal()));
    let u = [[u[0], u[1]], [u[1], u[2]]];
    let wj = w * el.jacobian();
    for (kk, nk) in shape(xi).iter().enumerate() {
        let (node, slot) = (el.nodes[kk], el.traction[kk]);
        for i in 0..2 {
            for j in 0..2 {
                G[(2 * s + i, 2 * slot + j)] += u[i][j] * nk * wj;
                H[(2 * s + i, 2 * node + j)] += t[i][j] * nk * wj;
            }
        }
    }
}

/// Source away from the element: Gauss on pieces graded toward the nearest point.
fn regular_element(k: &Kelvin, x: [f64; 2], el: &Element, s: usize, H: &mut DMatrix<f64>, G: &mut DMatrix<f64>) {
    let pieces = el.graded_pieces(x);
    for_each_point_on_pieces(pieces, N_GAUSS, |xi, w| add_point(k, x, el, xi, w, s, H, G));
}

/// Source at local node `ks` of the (straight) element.
fn singular_element(
    k: &Kelvin,
    x: [f64; 2],
    el: &Element,
    ks: usize,
    s: usize,
    H: &mut DMatrix<f64>,
    G: &mut DMatrix<f64>,
) {
    let xi_s = NODE_XI[ks];
    let (jac, tgt, nrm) = (el.jacobian(), el.tangent(), el.normal());
    // H: the two other nodes, exact by 4-point Gauss (no point at ξ_s).
    let (gx, gw) = gauss_legendre_cached(4);
    for (&xi, &w) in gx.iter().zip(gw) {
        let y = el.point(xi);
        let t = k.t([y[0] - x[0], y[1] - x[1]], nrm);
        let n = shape(xi);
        for kk in (0..3).filter(|&kk| kk != ks) {
            let node = el.nodes[kk];
            for i in 0..2 {
                for j in 0..2 {
                    H[(2 * s + i, 2 * node + j)] += t[i][j] * n[kk] * jac * w;
                }
            }
        }
    }
    // G: U* = C[(3 − 4ν) δ_ij (ln(ℓ/J) − ln|ξ − ξ_s|) + t_i t_j] on the element.
    let c = k.c_u();
    let a = 3.0 - 4.0 * k.nu;
    let ln_lj = (k.ref_length / jac).ln();
    for_each_log_singular_point(xi_s, N_LOG, N_LOG, |xi, w_log, w_reg| {
        let n = shape(xi);
        for (kk, nk) in n.iter().enumerate() {
            let slot = el.traction[kk];
            let f = nk * jac;
            for i in 0..2 {
                for j in 0..2 {
                    let delta = if i == j { 1.0 } else { 0.0 };
                    let v = c * (a * delta * (w_reg * ln_lj - w_log) + w_reg * tgt[i] * tgt[j]);
                    G[(2 * s + i, 2 * slot + j)] += v * f;
                }
            }
        }
    });
}

/// What is known at a boundary node component or traction slot component.
#[derive(Debug, Clone, PartialEq)]
pub struct MixedBc {
    /// Prescribed displacement per boundary node and component, m.
    pub displacement: Vec<[Option<f64>; 2]>,
    /// Prescribed traction per traction slot and component, Pa.
    pub traction: Vec<[Option<f64>; 2]>,
}

/// Solution of the static problem.
#[derive(Debug, Clone)]
pub struct StaticBem {
    /// Displacement of the boundary nodes, m.
    pub u_boundary: Vec<[f64; 2]>,
    /// Traction of every slot, Pa.
    pub traction: Vec<[f64; 2]>,
    /// Displacement of the internal nodes, m.
    pub u_internal: Vec<[f64; 2]>,
}

/// Solves `H u = G t` with the given mixed conditions: every boundary node
/// component with a prescribed displacement has exactly one unknown
/// traction slot, every other has known tractions. Internal displacements
/// follow from the internal rows, `u_i = G_i t − H_ib u_b`.
pub fn solve_static(m: &BoundaryMatrices, bc: &MixedBc) -> Result<StaticBem, String> {
    let nb = m.n_boundary;
    let ns = bc.traction.len();
    let mut cols: Vec<(bool, usize)> = Vec::new(); // (is displacement, index) of each unknown
    for (n, d) in bc.displacement.iter().enumerate() {
        for (c, v) in d.iter().enumerate() {
            if v.is_none() {
                cols.push((true, 2 * n + c));
            }
        }
    }
    for (q, t) in bc.traction.iter().enumerate() {
        for (c, v) in t.iter().enumerate() {
            if v.is_none() {
                cols.push((false, 2 * q + c));
            }
        }
    }
    if cols.len() != 2 * nb {
        return Err(format!(
            "{} unknowns for {} equations: a corner joins two edges with unknown tractions",
            cols.len(),
            2 * nb
        ));
    }
    let mut A = DMatrix::<f64>::zeros(2 * nb, 2 * nb);
    let mut b = nalgebra::DVector::<f64>::zeros(2 * nb);
    for r in 0..2 * nb {
        for (n, d) in bc.displacement.iter().enumerate() {
            for (c, v) in d.iter().enumerate() {
                if let Some(v) = v {
                    b[r] -= m.H[(r, 2 * n + c)] * v;
                }
            }
        }
        for (q, t) in bc.traction.iter().enumerate() {
            for (c, v) in t.iter().enumerate() {
                if let Some(v) = v {
                    b[r] += m.G[(r, 2 * q + c)] * v;
                }
            }
        }
        for (k, &(is_u, idx)) in cols.iter().enumerate() {
            A[(r, k)] = if is_u { m.H[(r, idx)] } else { -m.G[(r, idx)] };
        }
    }
    let x = A.lu().solve(&b).ok_or("singular static BEM system")?;
    let mut u_boundary: Vec<[f64; 2]> = bc
        .displacement
        .iter()
        .map(|d| [d[0].unwrap_or(0.0), d[1].unwrap_or(0.0)])
        .collect();
    let mut traction: Vec<[f64; 2]> = bc
        .traction
        .iter()
        .map(|t| [t[0].unwrap_or(0.0), t[1].unwrap_or(0.0)])
        .collect();
    for (k, &(is_u, idx)) in cols.iter().enumerate() {
        if is_u {
            u_boundary[idx / 2][idx % 2] = x[k];
        } else {
            traction[idx / 2][idx % 2] = x[k];
        }
    }
    let mut u_internal = vec![[0.0; 2]; m.n_internal];
    for (p, ui) in u_internal.iter_mut().enumerate() {
        for (i, uic) in ui.iter_mut().enumerate() {
            let r = 2 * (nb + p) + i;
            let mut v = 0.0;
            for (q, t) in traction.iter().enumerate().take(ns) {
                v += m.G[(r, 2 * q)] * t[0] + m.G[(r, 2 * q + 1)] * t[1];
            }
            for (n, u) in u_boundary.iter().enumerate() {
                v -= m.H[(r, 2 * n)] * u[0] + m.H[(r, 2 * n + 1)] * u[1];
            }
            *uic = v;
        }
    }
    Ok(StaticBem {
        u_boundary,
        traction,
        u_internal,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mesh() -> RectangleMesh {
        // [0, 4] × [0, 2] with different spacings per edge and a 3 × 2 grid
        // of internal nodes, one of them close to the boundary.
        RectangleMesh::new([0.0, 0.0], [4.0, 2.0], [0.5, 0.25, 1.0, 0.5], (3, 2)).unwrap()
    }

    fn kelvin() -> Kelvin {
        // Plane stress, G = 1, ν = 0.25; ℓ = twice the diagonal keeps
        // ln(ℓ/r) > 0 and the region away from the degenerate scale.
        Kelvin::plane_stress(1.0, 0.25, 2.0 * 20f64.sqrt())
    }

    #[test]
    fn rigid_translation_gives_zero_and_internal_rows_reproduce_it() {
        let (m, k) = (mesh(), kelvin());
        let bm = boundary_matrices(&m, &k);
        let n = m.nodes.len() + m.internal.len();
        for c in 0..2 {
            let mut u = nalgebra::DVector::<f64>::zeros(2 * n);
            for p in 0..n {
                u[2 * p + c] = 1.0;
            }
            let r = &bm.H * &u;
            // Boundary rows: zero by construction of the diagonal blocks
            // (round-off of the row sums, ~1e-15 of |H| ~ 1). Internal rows:
            // u_i + ∫T* u = 0 holds only if the regular and near-singular
            // integrals of T* are accurate (∮T* = −I): 1e-10.
            let worst = r.iter().map(|v| v.abs()).fold(0.0, f64::max);
            assert!(worst < 1e-10, "component {c}: |H u| = {worst:e}");
        }
    }

    /// Solves the patch test with the exact linear field `u(x)` prescribed on
    /// the left edge and its exact tractions `t(n)` elsewhere.
    fn patch(u_exact: impl Fn([f64; 2]) -> [f64; 2], sigma: [[f64; 2]; 2]) {
        let (m, k) = (mesh(), kelvin());
        let bm = boundary_matrices(&m, &k);
        let on_left = |p: [f64; 2]| p[0].abs() < 1e-12;
        let displacement: Vec<[Option<f64>; 2]> = m
            .nodes
            .iter()
            .map(|&p| if on_left(p) { u_exact(p).map(Some) } else { [None, None] })
            .collect();
        let normals = [[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]];
        let traction: Vec<[Option<f64>; 2]> = m
            .traction_slots
            .iter()
            .map(|&(edge, _)| {
                if edge == 3 {
                    [None, None]
                } else {
                    let n = normals[edge];
                    [
                        Some(sigma[0][0] * n[0] + sigma[0][1] * n[1]),
                        Some(sigma[1][0] * n[0] + sigma[1][1] * n[1]),
                    ]
                }
            })
            .collect();
        let sol = solve_static(&bm, &MixedBc { displacement, traction }).unwrap();
        let scale = m
            .nodes
            .iter()
            .map(|&p| u_exact(p)[0].hypot(u_exact(p)[1]))
            .fold(0.0, f64::max);
        // The target: the exact linear field to 1e-6 relative.
        for (p, u) in m
            .nodes
            .iter()
            .zip(&sol.u_boundary)
            .chain(m.internal.iter().zip(&sol.u_internal))
        {
            let e = u_exact(*p);
            assert!(
                (u[0] - e[0]).abs() < 1e-6 * scale && (u[1] - e[1]).abs() < 1e-6 * scale,
                "at {p:?}: {u:?} vs {e:?}"
            );
        }
        let t_scale = sigma.iter().flatten().map(|v| v.abs()).fold(0.0, f64::max);
        for (&(edge, _), t) in m.traction_slots.iter().zip(&sol.traction) {
            if edge == 3 {
                let want = [-sigma[0][0], -sigma[1][0]];
                assert!(
                    (t[0] - want[0]).abs() < 1e-6 * t_scale && (t[1] - want[1]).abs() < 1e-6 * t_scale,
                    "left traction {t:?} vs {want:?}"
                );
            }
        }
    }

    #[test]
    fn uniform_tension_patch_test() {
        // Plane stress, G = 1, ν = 0.25 → E = 2.5; σxx = 1: εxx = 1/E,
        // εyy = −ν/E, u = (x/E, −ν y/E) (rigid motion fixed by the left edge).
        let e = 2.5;
        patch(|p| [p[0] / e, -0.25 * p[1] / e], [[1.0, 0.0], [0.0, 0.0]]);
    }

    #[test]
    fn pure_shear_patch_test() {
        // σxy = 1, G = 1: γ = 1, u = (y/2, x/2).
        patch(|p| [0.5 * p[1], 0.5 * p[0]], [[0.0, 1.0], [1.0, 0.0]]);
    }

    #[test]
    fn static_cantilever_against_timoshenko() {
        // SPEC §4.1 cantilever, BEM only: 48 × 12 m, spacing 1.5 m on every
        // edge, E = 3e7 Pa, ν = 0.3, plane stress, parabolic end shear of
        // P = 1000 N downward on x = 48, the edge x = 0 fully clamped.
        let (len, depth, e, nu, p) = (48.0, 12.0, 3.0e7, 0.3, 1000.0);
        let m = RectangleMesh::new([0.0, -6.0], [len, 6.0], [1.5; 4], (15, 3)).unwrap();
        let k = Kelvin::plane_stress(e / (2.0 * (1.0 + nu)), nu, 2.0 * len.hypot(depth));
        let bm = boundary_matrices(&m, &k);
        let displacement: Vec<[Option<f64>; 2]> = m
            .nodes
            .iter()
            .map(|q| {
                if q[0].abs() < 1e-12 {
                    [Some(0.0), Some(0.0)]
                } else {
                    [None, None]
                }
            })
            .collect();
        let traction: Vec<[Option<f64>; 2]> = m
            .traction_slots
            .iter()
            .map(|&(edge, node)| match edge {
                3 => [None, None],
                // τ(y) = 3P/(2D) (1 − 4y²/D²), downward; quadratic elements
                // interpolate the parabola exactly.
                1 => {
                    let y = m.nodes[node][1];
                    [
                        Some(0.0),
                        Some(-1.5 * p / depth * (1.0 - 4.0 * y * y / (depth * depth))),
                    ]
                }
                _ => [Some(0.0), Some(0.0)],
            })
            .collect();
        let sol = solve_static(&bm, &MixedBc { displacement, traction }).unwrap();
        let a = m
            .nodes
            .iter()
            .position(|q| (q[0] - len).abs() < 1e-12 && q[1].abs() < 1e-12)
            .unwrap();
        let uy = sol.u_boundary[a][1];
        let beam = crate::reference::Cantilever {
            length: len,
            depth,
            young: e,
            poisson: nu,
            load: p,
            plane: crate::reference::Plane::Stress,
        };
        let timoshenko = beam.tip_deflection_with(crate::reference::FixedEnd::EndCorners);
        // The whole displacement field away from the clamp: boundary and
        // internal nodes with x ≥ L/4, against Timoshenko & Goodier's field.
        let mut worst: f64 = 0.0;
        let nodes = m
            .nodes
            .iter()
            .zip(&sol.u_boundary)
            .chain(m.internal.iter().zip(&sol.u_internal));
        for (q, u) in nodes.filter(|(q, _)| q[0] >= 0.25 * len) {
            let exact = beam.displacement_with(q[0], q[1], crate::reference::FixedEnd::EndCorners);
            worst = worst.max((u[0] - exact[0]).hypot(u[1] - exact[1]));
        }
        // Measured: 1.4e-5 m, 0.16 % of the tip deflection. What remains is
        // the fully clamped edge against the end-corner idealization, which
        // decays away from the clamp (Saint-Venant), plus discretization;
        // 0.5 % bounds it.
        assert!(worst < 5e-3 * timoshenko.abs(), "field error {worst:e} m");
        // Issue 2/5: within 1 % of Timoshenko's −8.90e-3 m (measured:
        // −8.8933e-3 m, −0.08 %). The fully clamped
        // edge is stiffer than the end-corner idealization and softer than
        // the axis-slope one (−8.533e-3 m): it must fall between the two.
        let axis = beam.tip_deflection_with(crate::reference::FixedEnd::AxisSlope);
        assert!((uy / timoshenko - 1.0).abs() < 0.01, "uy(A) = {uy:e} vs {timoshenko:e}");
        assert!(
            uy > timoshenko && uy < axis,
            "{uy:e} not between {timoshenko:e} and {axis:e}"
        );
        // Equilibrium: the clamp's tractions carry the end load. Collocation
        // does not enforce global equilibrium exactly, and the clamped
        // corners are stress singularities that quadratic tractions resolve
        // only approximately: 0.21 % is missing at spacing 1.5 m (measured);
        // 0.5 % bounds it.
        let reaction: f64 = m
            .elements
            .iter()
            .filter(|el| el.edge == 3)
            .map(|el| {
                let (x, w) = gauss_legendre_cached(3);
                x.iter()
                    .zip(w)
                    .map(|(&xi, &wi)| {
                        let n = shape(xi);
                        (0..3).map(|kk| n[kk] * sol.traction[el.traction[kk]][1]).sum::<f64>() * wi * el.jacobian()
                    })
                    .sum::<f64>()
            })
            .sum();
        assert!((reaction - p).abs() < 5e-3 * p, "reaction {reaction} vs {p}");
    }
}
