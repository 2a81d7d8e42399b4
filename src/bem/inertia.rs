//! The inertia matrix `M_B` of a BEM region (Eqs. 17–21): the domain
//! integral `∫_Ω ρ U*_ij(x, y) ü_j(y) dΩ` collocated at every boundary and
//! internal node x, with the acceleration interpolated from its values at
//! the application points (all boundary and internal nodes) by the
//! 4th-order spline RBF plus a linear polynomial, and each domain integral
//! turned into a boundary integral by the radial integration method
//! ([`super::rim`]).
//!
//! Interpolation (one scalar system serves both components): with
//! `Φ_BA = φ(|x_B − x_A|; d)` and `P_B = [1, x_B, y_B]`,
//! `[Φ P; Pᵀ 0] [α; a] = [ü_t; 0]`; the first block column of the inverse,
//! `[E_α; E_a]`, maps nodal accelerations to the coefficients. It is formed
//! by an LU solve with the identity block, not by an explicit inverse.
//!
//! Then `M_B[2s+i, 2B+j] = ρ (Σ_A Q^A_ij(s) E_α[A, B] + Σ_m Q^m_ij(s) E_a[m, B])`
//! with `Q^w_ij(s) = ∫_Γ (1/r)(∂r/∂n) P^w_ij dΓ` and `P^w_ij = ∫_0^r ρ U*_ij w dρ`.
//! The reference length of the kernel adds `C(3 − 4ν) ln ℓ δ_ij ∫ρ w dρ`, the
//! same constant as in G. On a straight element through the source
//! `∂r/∂n = 0`, so such elements contribute nothing.

#![allow(non_snake_case)]

use nalgebra::DMatrix;
use rayon::prelude::*;

use super::kernels::Kelvin;
use super::mesh::RectangleMesh;
use super::quadrature::for_each_point_on_pieces;
use super::rim::{ray_polynomial, spline_rbf, Column, KelvinRadial, RayBatch, RayIntegrals, RayQuadrature};

/// Gauss points per boundary piece.
const N_GAUSS: usize = 10;
/// Gauss points per ray piece of the RBF columns (SPEC §1.2: 8 give ~1e-6).
const N_RAY: usize = 8;

/// Application points of a mesh: boundary nodes, then internal nodes.
pub fn application_points(mesh: &RectangleMesh) -> Vec<[f64; 2]> {
    mesh.nodes.iter().chain(&mesh.internal).copied().collect()
}

/// `[E_α; E_a]`: (N + 3) × N, the map from nodal values to the RBF and
/// polynomial coefficients of the interpolant. None if the interpolation
/// system is singular.
pub fn interpolation_map(points: &[[f64; 2]], support: f64) -> Option<DMatrix<f64>> {
    use faer::linalg::solvers::SolveCore;
    let n = points.len();
    let mut A = faer::Mat::<f64>::zeros(n + 3, n + 3);
    for (b, pb) in points.iter().enumerate() {
        for (a, pa) in points.iter().enumerate() {
            A[(b, a)] = spline_rbf((pb[0] - pa[0]).hypot(pb[1] - pa[1]), support);
        }
        let p = [1.0, pb[0], pb[1]];
        for m in 0..3 {
            A[(b, n + m)] = p[m];
            A[(n + m, b)] = p[m];
        }
    }
    // faer's blocked LU and solve: nalgebra's unblocked ones took 2 % of
    // the notched plate BEM-PD run for its regions of ~600 nodes
    let mut E = faer::Mat::<f64>::from_fn(n + 3, n, |r, c| if r == c { 1.0 } else { 0.0 });
    A.partial_piv_lu().solve_in_place_with_conj(faer::Conj::No, E.as_mut());
    // a singular system leaves a zero pivot: infinities or NaNs in E
    let finite = E.col_iter().all(|c| c.iter().all(|x| x.is_finite()));
    finite.then(|| DMatrix::from_fn(n + 3, n, |r, c| E[(r, c)]))
}

/// Weights `w_B` of the RBF + linear interpolant at `p`: `f(p) = Σ_B w_B f_B`
/// for nodal values `f_B` (`E` from [`interpolation_map`]). Exact for
/// linear fields; used for probes inside a BEM region.
pub fn interpolation_weights(points: &[[f64; 2]], E: &DMatrix<f64>, support: f64, p: [f64; 2]) -> Vec<f64> {
    let n = points.len();
    (0..n)
        .map(|b| {
            let rbf: f64 = points
                .iter()
                .enumerate()
                .map(|(a, pa)| spline_rbf((p[0] - pa[0]).hypot(p[1] - pa[1]), support) * E[(a, b)])
                .sum();
            rbf + E[(n, b)] + p[0] * E[(n + 1, b)] + p[1] * E[(n + 2, b)]
        })
        .collect()
}

/// Sources integrated × elements × nodes below which the RIM runs on one
/// thread (about a microsecond each). Measured on one-step runs: the
/// two-subdomain cantilever (8 528) took 2–4 ms less CPU of its 12–16 ms on
/// one thread than on two; the BEM-only cantilever at 3.0 m (23 180) the
/// same CPU either way, and less wall time on two; the notched plate has
/// 2.6 million.
const PARALLEL_WORK: usize = 20_000;

/// The inertia matrix `M_B` (2N × 2N over the application points, rows the
/// same points as sources) for density `rho` (kg/m³) and RBF support `d` (m).
///
/// Cost: for each of the N sources, each ray to a boundary Gauss point (10 per
/// graded piece, about 10 per element when the element is far) is integrated
/// against each candidate RBF, those whose support meets the triangle (x, a, b)
/// of the element; almost all of them meet the ray itself (97 % for the 0.75 m
/// cantilever). A hit costs 1–2 ray pieces of `N_RAY` points. So the work is
/// `N × (rays per source) × (candidates per ray) × ~1.8 N_RAY` point
/// evaluations, plus `N × elements × N` triangle tests and the `3N × (N+3) × N`
/// product with E. With the support a fixed multiple of the spacing h, rays per
/// source and candidates per ray both grow like 1/h, so the first term grows
/// like h⁻⁴ (N² in the node count): 0.75 m has 377 nodes, 2.6·10⁵ rays,
/// 3.5·10⁷ hits and 5·10⁸ points, 12 times the 1.5 m case. The triangle filter
/// (1.1·10⁷ tests) and the product (1.6·10⁸ multiply-adds) are minor terms.
///
/// Where the points are symmetric about the centre lines of their bounding
/// box (every rectangle with equal opposite edge spacings and a regular
/// internal grid), only one source of each mirror-image orbit is
/// integrated and the others' rows are its row reflected
/// (`mirrored_row`): a quarter of the work.
pub fn inertia_matrix(mesh: &RectangleMesh, k: &Kelvin, rho: f64, support: f64) -> Option<DMatrix<f64>> {
    inertia_matrix_with(mesh, k, rho, support, true)
}

/// [`inertia_matrix`], integrating every source when `use_mirrors` is
/// false (the tests compare the two).
fn inertia_matrix_with(
    mesh: &RectangleMesh,
    k: &Kelvin,
    rho: f64,
    support: f64,
    use_mirrors: bool,
) -> Option<DMatrix<f64>> {
    let pts = application_points(mesh);
    let n = pts.len();
    let E = interpolation_map(&pts, support)?;
    let ray = RayQuadrature::new(N_RAY);
    let kelvin = KelvinRadial::new(k.shear_modulus, k.nu);
    let c_ln = k.c_u() * (3.0 - 4.0 * k.nu) * k.ref_length.ln();
    // Q[col] = [Q11, Q12, Q22] of one source for the columns: n RBFs, then
    // 1, y1, y2. Sources are independent: computed in parallel, each with
    // the same arithmetic as a sequential loop (results do not depend on
    // the number of threads).
    let source_row = |s: usize| -> Vec<[f64; 3]> {
        let x = pts[s];
        let mut Q = vec![[0.0f64; 3]; n + 3];
        let mut candidates: Vec<usize> = Vec::with_capacity(n);
        let (mut batch, mut along) = (RayBatch::default(), Vec::with_capacity(n));
        let boundary_node = (s < mesh.nodes.len()).then_some(s);
        for el in &mesh.elements {
            if boundary_node.is_some_and(|b| el.nodes.contains(&b)) {
                continue; // ∂r/∂n = 0 on a straight element through x
            }
            let (nrm, jac) = (el.normal(), el.jacobian());
            let pieces = el.graded_pieces(x);
            // The rays to this element sweep the triangle (x, a, b): only the
            // RBFs whose support disc meets it contribute.
            candidates.clear();
            candidates.extend((0..n).filter(|&c| distance_to_triangle(pts[c], x, el.a, el.b) < support));
            for_each_point_on_pieces(pieces, N_GAUSS, |xi, w| {
                let y = el.point(xi);
                let d = [y[0] - x[0], y[1] - x[1]];
                let r = d[0].hypot(d[1]);
                let e = [d[0] / r, d[1] / r];
                let factor = (e[0] * nrm[0] + e[1] * nrm[1]) / r * w * jac;
                if factor == 0.0 {
                    return;
                }
                let mut add = |col: usize, rays: RayIntegrals| {
                    let mut p = kelvin.eval(rays, e);
                    p[0] += c_ln * rays.rho;
                    p[2] += c_ln * rays.rho;
                    for c in 0..3 {
                        Q[col][c] += factor * p[c];
                    }
                };
                // every candidate's integrals along this ray at once (the same bits as one
                // `ray.rbf` each)
                let centres = candidates.iter().map(|&col| pts[col]);
                ray.rbf_many(x, e, r, centres, support, &mut batch, &mut along);
                for (&col, &rays) in candidates.iter().zip(&along) {
                    // rays that miss the support circle contribute nothing
                    if rays.rho != 0.0 || rays.rho_ln_rho != 0.0 {
                        add(col, rays);
                    }
                }
                add(n, ray_polynomial(x, e, r, Column::Constant));
                add(n + 1, ray_polynomial(x, e, r, Column::Linear(0)));
                add(n + 2, ray_polynomial(x, e, r, Column::Linear(1)));
            });
        }
        Q
    };
    // Sources that are mirror images of one another (the rectangle's node
    // layout is symmetric about its centre lines) have mirrored rows: only
    // one source of each orbit is integrated.
    let mirrors = if use_mirrors { mirror_maps(&pts) } else { Vec::new() };
    let orbits = orbits(n, &mirrors);
    let computed: Vec<usize> = orbits.iter().map(|o| o[0].0).collect();
    // on two threads where that pays: on a small region rayon's pool costs
    // more CPU than the wall time it saves (`PARALLEL_WORK`)
    let work = computed.len() * mesh.elements.len() * n;
    let integrated: Vec<Vec<[f64; 3]>> = if work < PARALLEL_WORK {
        computed.iter().map(|&s| source_row(s)).collect()
    } else {
        computed.par_iter().map(|&s| source_row(s)).collect()
    };
    let mut rows: Vec<Vec<[f64; 3]>> = vec![Vec::new(); n];
    for (orbit, row) in orbits.iter().zip(integrated) {
        for &(t, flips) in &orbit[1..] {
            rows[t] = mirrored_row(&row, flips, &mirrors, n);
        }
        rows[orbit[0].0] = row;
    }
    // M_B[2s+i, 2B+j] = ρ Σ_col Q_ij(s, col) E[col, B]: one dense product (3N × (N+3)) · E with
    // the rows 3s, 3s+1, 3s+2 holding Q11, Q12, Q22 of source s.
    let mut Q = DMatrix::<f64>::zeros(3 * n, n + 3);
    for (s, row) in rows.iter().enumerate() {
        for (col, q) in row.iter().enumerate() {
            for c in 0..3 {
                Q[(3 * s + c, col)] = q[c];
            }
        }
    }
    let QE = Q * E;
    let mut M = DMatrix::<f64>::zeros(2 * n, 2 * n);
    for s in 0..n {
        for b in 0..n {
            let m = [QE[(3 * s, b)], QE[(3 * s + 1, b)], QE[(3 * s + 2, b)]];
            M[(2 * s, 2 * b)] = rho * m[0];
            M[(2 * s, 2 * b + 1)] = rho * m[1];
            M[(2 * s + 1, 2 * b)] = rho * m[1];
            M[(2 * s + 1, 2 * b + 1)] = rho * m[2];
        }
    }
    Some(M)
}

/// A reflection of the application points about one of the bounding box's
/// centre lines (`axis` 0: x ↦ 2c − x; 1: y ↦ 2c − y): the image of each
/// point and the line's coordinate c.
#[derive(Debug, Clone)]
struct Mirror {
    axis: usize,
    c: f64,
    image: Vec<usize>,
}

/// The reflections about the centre lines that map the points onto
/// themselves (to 1e-9 of the box's size: the nodes are laid out by equal
/// spacings from the corners, so a symmetric layout matches to round-off).
fn mirror_maps(pts: &[[f64; 2]]) -> Vec<Mirror> {
    let lo = [0, 1].map(|k| pts.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min));
    let hi = [0, 1].map(|k| pts.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max));
    let tol = 1e-9 * (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let mut out = Vec::new();
    for axis in 0..2 {
        let c = 0.5 * (lo[axis] + hi[axis]);
        // points by rounded coordinates: the image is found by a lookup
        let key = |p: [f64; 2]| ((p[0] / tol).round() as i64, (p[1] / tol).round() as i64);
        let index: std::collections::HashMap<(i64, i64), usize> =
            pts.iter().enumerate().map(|(i, &p)| (key(p), i)).collect();
        let image: Option<Vec<usize>> = pts
            .iter()
            .map(|&p| {
                let mut q = p;
                q[axis] = 2.0 * c - p[axis];
                // the lookup by rounded keys (and their neighbours, for a
                // coordinate that rounds the other way), confirmed by the distance
                let (kx, ky) = key(q);
                (-1..=1)
                    .flat_map(|dx| (-1..=1).map(move |dy| (kx + dx, ky + dy)))
                    .filter_map(|k| index.get(&k).copied())
                    .find(|&j| {
                        let d = [pts[j][0] - q[0], pts[j][1] - q[1]];
                        d[0].hypot(d[1]) <= tol
                    })
            })
            .collect();
        if let Some(image) = image {
            out.push(Mirror { axis, c, image });
        }
    }
    out
}

/// The sources grouped by the mirror images of one another: each orbit
/// starts with the source that is integrated (flips 0) and lists the
/// others with the reflections (bit k: `mirrors[k]`) that take it there.
fn orbits(n: usize, mirrors: &[Mirror]) -> Vec<Vec<(usize, u8)>> {
    let mut seen = vec![false; n];
    let mut out = Vec::new();
    for s in 0..n {
        if seen[s] {
            continue;
        }
        let mut orbit = vec![(s, 0u8)];
        seen[s] = true;
        for flips in 1u8..(1 << mirrors.len()) {
            let t = (0..mirrors.len())
                .filter(|k| flips & (1 << k) != 0)
                .fold(s, |t, k| mirrors[k].image[t]);
            if !seen[t] {
                seen[t] = true;
                orbit.push((t, flips));
            }
        }
        out.push(orbit);
    }
    out
}

/// The row `Q(σ(s), ·)` of the mirror image σ(s) of a source from its own
/// row `Q(s, ·)` (columns: n RBFs, then 1, y1, y2), for the reflections
/// `flips` (bits into `mirrors`). A reflection σ about x_k = c maps the
/// domain onto itself, and with `R = diag(±1)` (−1 in component k)
/// `U*(σx, σy) = R U*(x, y) R`, so `Q(σs, w) = R Q(s, w∘σ) R`: the RBF
/// column of centre A takes that of σ(A), the column y_k becomes
/// `2c Q(s, 1) − Q(s, y_k)`, the others stay, and `R · R` negates Q12.
fn mirrored_row(row: &[[f64; 3]], flips: u8, mirrors: &[Mirror], n: usize) -> Vec<[f64; 3]> {
    let mut out = row.to_vec();
    for (k, m) in mirrors.iter().enumerate() {
        if flips & (1 << k) == 0 {
            continue;
        }
        let prev = out.clone();
        for a in 0..n {
            out[a] = prev[m.image[a]];
        }
        for c in 0..3 {
            out[n + 1 + m.axis][c] = 2.0 * m.c * prev[n][c] - prev[n + 1 + m.axis][c];
        }
        for q in out.iter_mut() {
            q[1] = -q[1];
        }
    }
    out
}

/// Euclidean distance from `p` to the triangle (a, b, c) (0 inside).
fn distance_to_triangle(p: [f64; 2], a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let cross = |o: [f64; 2], u: [f64; 2], v: [f64; 2]| (u[0] - o[0]) * (v[1] - o[1]) - (u[1] - o[1]) * (v[0] - o[0]);
    let (d1, d2, d3) = (cross(a, b, p), cross(b, c, p), cross(c, a, p));
    let has_neg = d1 < 0.0 || d2 < 0.0 || d3 < 0.0;
    let has_pos = d1 > 0.0 || d2 > 0.0 || d3 > 0.0;
    if !(has_neg && has_pos) {
        return 0.0;
    }
    // squared distances to the sides, one square root at the end (this runs for every
    // (source, element, RBF) triple)
    let seg = |u: [f64; 2], v: [f64; 2]| {
        let (dx, dy) = (v[0] - u[0], v[1] - u[1]);
        let l2 = dx * dx + dy * dy;
        let t = if l2 > 0.0 {
            (((p[0] - u[0]) * dx + (p[1] - u[1]) * dy) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (ex, ey) = (p[0] - u[0] - t * dx, p[1] - u[1] - t * dy);
        ex * ex + ey * ey
    };
    seg(a, b).min(seg(b, c)).min(seg(c, a)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::super::rim::{rim_integral_rectangle, RimOptions, Weight};
    use super::*;

    /// ρ ∫_Ω U*_ij w dΩ by the rectangle RIM driver (independent of the
    /// element-wise assembly and of the interpolation), with the ℓ term.
    fn domain_integral(k: &Kelvin, x: [f64; 2], column: Column, min: [f64; 2], max: [f64; 2]) -> [f64; 3] {
        let mut v = rim_integral_rectangle(
            x,
            min,
            max,
            Weight::Polynomial(column),
            k.shear_modulus,
            k.nu,
            &RimOptions::default(),
        );
        // ∫_Ω w dΩ for the ℓ term: area, or area × centroid coordinate.
        let area = (max[0] - min[0]) * (max[1] - min[1]);
        let moment = match column {
            Column::Constant => area,
            Column::Linear(c) => area * 0.5 * (min[c] + max[c]),
        };
        let c_ln = k.c_u() * (3.0 - 4.0 * k.nu) * k.ref_length.ln();
        v[0] += c_ln * moment;
        v[2] += c_ln * moment;
        v
    }

    /// The condition number of the interpolation system `[Φ P; Pᵀ 0]`.
    fn interpolation_condition(pts: &[[f64; 2]], support: f64) -> f64 {
        let n = pts.len();
        let mut A = DMatrix::<f64>::zeros(n + 3, n + 3);
        for (b, pb) in pts.iter().enumerate() {
            for (a, pa) in pts.iter().enumerate() {
                A[(b, a)] = spline_rbf((pb[0] - pa[0]).hypot(pb[1] - pa[1]), support);
            }
            for (m, v) in [1.0, pb[0], pb[1]].into_iter().enumerate() {
                A[(b, n + m)] = v;
                A[(n + m, b)] = v;
            }
        }
        let sv = A.singular_values();
        sv.max() / sv.min()
    }

    /// The rows of mirror-image sources taken from one integrated source
    /// equal the rows integrated directly: the quadrature points of a
    /// mirrored source are the mirror images of the original's, so the
    /// integrals differ by the round-off of their sums, which the
    /// interpolation map E passes on amplified by its system's condition
    /// number κ: allowed `κ ε N` of the largest entry (N application
    /// points, ε = 1.1e-16; 6e-13 seen on the strip, whose κ is 1.4e5). A
    /// strip like the notched plate's (both centre lines: a quarter of the
    /// sources integrated), a rectangle off the origin, one with unequal
    /// edge spacings (symmetric about one centre line only), one without
    /// internal nodes, and one whose internal node breaks both symmetries.
    #[test]
    fn mirror_image_sources_have_the_mirrored_rows() {
        let k = Kelvin::plane_stress(65e9 / 2.6667, 1.0 / 3.0, 0.05);
        let cases = [
            // (min, max, edge spacings, internal grid, support, mirrors found)
            ([0.0, 0.0], [0.02, 0.006], [0.001; 4], (9, 2), 0.008, 2),
            ([1.0, 2.0], [1.8, 2.4], [0.1, 0.05, 0.1, 0.05], (3, 1), 0.3, 2),
            ([0.0, 0.0], [0.8, 0.4], [0.1, 0.05, 0.1, 0.1], (3, 1), 0.3, 1),
            ([0.0, 0.0], [0.8, 0.4], [0.1, 0.1, 0.1, 0.1], (0, 0), 0.3, 2),
        ];
        for (min, max, h, grid, d, want) in cases {
            let mesh = RectangleMesh::new(min, max, h, grid).unwrap();
            assert_eq!(
                mirror_maps(&application_points(&mesh)).len(),
                want,
                "{min:?} {max:?} {h:?}"
            );
            let fast = inertia_matrix_with(&mesh, &k, 2235.0, d, true).unwrap();
            let slow = inertia_matrix_with(&mesh, &k, 2235.0, d, false).unwrap();
            let pts = application_points(&mesh);
            let bound = interpolation_condition(&pts, d) * f64::EPSILON / 2.0 * pts.len() as f64;
            let (big, diff) = (slow.amax(), (&fast - &slow).amax());
            assert!(
                diff <= bound * big,
                "{min:?} {max:?}: {diff:e} of {big:e} (bound {bound:e})"
            );
        }
        // a layout without either symmetry (internal nodes off the centre)
        let mut mesh = RectangleMesh::new([0.0, 0.0], [0.8, 0.4], [0.1; 4], (3, 1)).unwrap();
        mesh.internal[0][0] += 0.01;
        mesh.internal[0][1] += 0.01;
        assert!(mirror_maps(&application_points(&mesh)).is_empty());
    }

    #[test]
    fn triangle_distance() {
        let (a, b, c) = ([0.0, 0.0], [2.0, 0.0], [0.0, 2.0]);
        assert_eq!(distance_to_triangle([0.5, 0.5], a, b, c), 0.0);
        // nearest to the hypotenuse x + y = 2, to a vertex, and to a leg
        assert!((distance_to_triangle([2.0, 2.0], a, b, c) - 2f64.sqrt()).abs() < 1e-15);
        assert!((distance_to_triangle([3.0, -1.0], a, b, c) - 2f64.sqrt()).abs() < 1e-15);
        assert!((distance_to_triangle([-1.0, 1.0], a, b, c) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn interpolation_weights_reproduce_linear_fields_and_nodal_values() {
        let mesh = RectangleMesh::new([0.0, 0.0], [4.0, 2.0], [0.5, 0.5, 0.5, 0.5], (3, 1)).unwrap();
        let pts = application_points(&mesh);
        let E = interpolation_map(&pts, 1.5).unwrap();
        let f: Vec<f64> = pts.iter().map(|p| 2.0 - 0.5 * p[0] + 3.0 * p[1]).collect();
        for p in [[1.3, 0.7], [0.0, 0.25], [3.9, 1.95]] {
            let w = interpolation_weights(&pts, &E, 1.5, p);
            let v: f64 = w.iter().zip(&f).map(|(w, f)| w * f).sum();
            // exact for a linear field, to the LU round-off
            assert!((v - (2.0 - 0.5 * p[0] + 3.0 * p[1])).abs() < 1e-10, "{p:?}: {v}");
        }
        // the interpolant passes through the nodal values
        let w = interpolation_weights(&pts, &E, 1.5, pts[5]);
        for (b, wb) in w.iter().enumerate() {
            assert!((wb - if b == 5 { 1.0 } else { 0.0 }).abs() < 1e-10);
        }
    }

    #[test]
    fn interpolation_reproduces_linear_fields() {
        let mesh = RectangleMesh::new([0.0, 0.0], [4.0, 2.0], [0.5, 0.5, 0.5, 0.5], (3, 1)).unwrap();
        let pts = application_points(&mesh);
        let E = interpolation_map(&pts, 1.5).unwrap();
        let f: Vec<f64> = pts.iter().map(|p| 2.0 - 0.5 * p[0] + 3.0 * p[1]).collect();
        let coef = &E * nalgebra::DVector::from_vec(f);
        let n = pts.len();
        // A linear field is reproduced by the polynomial part alone: α = 0
        // and a = (2, −0.5, 3), to round-off of the LU solve.
        assert!(coef.rows(0, n).amax() < 1e-10, "{}", coef.rows(0, n).amax());
        assert!(
            (coef[n] - 2.0).abs() < 1e-10 && (coef[n + 1] + 0.5).abs() < 1e-10 && (coef[n + 2] - 3.0).abs() < 1e-10
        );
    }

    #[test]
    fn uniform_and_linear_accelerations_match_the_domain_integral() {
        // For ü = a (uniform) and ü = y1 a (linear) the interpolation is
        // exact, so M_B ü_t must equal ρ ∫_Ω U* ü dΩ computed independently.
        let (min, max) = ([0.0, 0.0], [4.0, 2.0]);
        let mesh = RectangleMesh::new(min, max, [0.5, 0.25, 0.5, 0.5], (3, 2)).unwrap();
        let k = Kelvin::plane_stress(1.0, 0.25, 2.0 * 20f64.sqrt());
        let rho = 2.0;
        let M = inertia_matrix(&mesh, &k, rho, 1.2).unwrap();
        let pts = application_points(&mesh);
        let acc = [0.3, -0.7];
        for column in [Column::Constant, Column::Linear(0)] {
            let w = |p: [f64; 2]| match column {
                Column::Constant => 1.0,
                Column::Linear(c) => p[c],
            };
            let u: Vec<f64> = pts.iter().flat_map(|&p| [acc[0] * w(p), acc[1] * w(p)]).collect();
            let mu = &M * nalgebra::DVector::from_vec(u);
            for (s, &x) in pts.iter().enumerate() {
                let d = domain_integral(&k, x, column, min, max);
                let want = [
                    rho * (d[0] * acc[0] + d[1] * acc[1]),
                    rho * (d[1] * acc[0] + d[2] * acc[1]),
                ];
                let scale = want[0].abs().max(want[1].abs()).max(1e-3);
                // Both sides resolve the same smooth radial integrals with
                // graded Gauss rules (~1e-10); the interpolation is exact for
                // linear fields up to its LU round-off.
                for c in 0..2 {
                    assert!(
                        (mu[2 * s + c] - want[c]).abs() < 1e-8 * scale,
                        "{column:?} at {x:?}: {} vs {}",
                        mu[2 * s + c],
                        want[c]
                    );
                }
            }
        }
    }
}
