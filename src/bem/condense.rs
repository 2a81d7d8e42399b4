//! Condensation of a BEM region into a dense "super-element" (Eqs. 22–24):
//! `H u + M_B ü = G t` becomes `M̄ ü + K̄ u = [t_p; 0] + S t_s`.
//!
//! Traction slots are split into one *primary* slot per boundary node
//! (`t_p`, the nodal traction that the condensed rows carry) and the
//! *secondary* slots of the corners (`t_s`, the traction on the other side
//! of a corner, which must be known: free or loaded; SPEC §1.2). With
//! `G = [G_p G_s]` split accordingly and rows split into boundary (b) and
//! internal (i) collocation points:
//!
//! - `K̄_b = G_bp⁻¹ H_b`, `M̄_b = G_bp⁻¹ M_b` (Eq. 24, left);
//! - `K̄_i = H_i − G_ip K̄_b`, `M̄_i = M_i − G_ip M̄_b` (Eq. 24, right);
//! - `S = [G_bp⁻¹ G_bs; G_is − G_ip G_bp⁻¹ G_bs]` carries the known
//!   secondary tractions to the right-hand side.
//!
//! `G_bp⁻¹` is applied by one LU factorization of `G_bp` and solves, never
//! formed.

#![allow(non_snake_case)]

use nalgebra::DMatrix;

use super::matrices::BoundaryMatrices;
use super::mesh::RectangleMesh;

/// Which traction slot of a corner carries the node's traction unknown.
///
/// `primary_edge[c]` for corner c (lower-left, lower-right, upper-right,
/// upper-left) is the edge whose slot is primary there; the other edge's
/// slot at that corner is secondary and must have a known traction.
#[derive(Debug, Clone, PartialEq)]
pub struct SlotSplit {
    /// Primary slot of each boundary node.
    pub primary: Vec<usize>,
    /// Secondary slots (one per corner), in corner order.
    pub secondary: Vec<usize>,
}

impl SlotSplit {
    /// Splits the slots of `mesh`, choosing at each corner the slot on
    /// `primary_edge[c]` (which must be one of the corner's two edges).
    pub fn new(mesh: &RectangleMesh, primary_edge: [usize; 4]) -> Result<Self, String> {
        let mut primary = vec![usize::MAX; mesh.nodes.len()];
        let mut secondary = Vec::new();
        for (q, &(edge, node)) in mesh.traction_slots.iter().enumerate() {
            match mesh.corners.iter().position(|&c| c == node) {
                Some(c) => {
                    // corner c joins edge c−1 (ending) and edge c (starting)
                    let edges = [(c + 3) % 4, c];
                    if !edges.contains(&primary_edge[c]) {
                        return Err(format!("corner {c}: edge {} does not meet it", primary_edge[c]));
                    }
                    if edge == primary_edge[c] {
                        primary[node] = q;
                    } else {
                        secondary.push((c, q));
                    }
                }
                None => primary[node] = q,
            }
        }
        secondary.sort_unstable();
        Ok(Self {
            primary,
            secondary: secondary.into_iter().map(|(_, q)| q).collect(),
        })
    }
}

/// The condensed region.
#[derive(Debug, Clone)]
pub struct Condensed {
    /// `M̄`, rows: boundary then internal collocation DOFs; columns: all nodal DOFs.
    pub M: DMatrix<f64>,
    /// `K̄`.
    pub K: DMatrix<f64>,
    /// `S`: rows as K̄, columns `2 × secondary slots`.
    pub S: DMatrix<f64>,
}

/// A faer view of a (column-major) nalgebra matrix.
fn view(a: &DMatrix<f64>) -> faer::MatRef<'_, f64> {
    faer::MatRef::from_column_major_slice(a.as_slice(), a.nrows(), a.ncols())
}

/// Condenses H, G and M_B (Eqs. 22–24).
pub fn condense(bm: &BoundaryMatrices, M_B: &DMatrix<f64>, split: &SlotSplit) -> Result<Condensed, String> {
    let (nb, ni) = (bm.n_boundary, bm.n_internal);
    let n = nb + ni;
    let take_cols = |slots: &[usize]| {
        let mut out = DMatrix::<f64>::zeros(2 * n, 2 * slots.len());
        for (c, &q) in slots.iter().enumerate() {
            for j in 0..2 {
                out.set_column(2 * c + j, &bm.G.column(2 * q + j));
            }
        }
        out
    };
    let (Gp, Gs) = (take_cols(&split.primary), take_cols(&split.secondary));
    // faer's blocked LU, solves and products (nalgebra's unblocked LU and
    // solves took most of the notched plate BEM-PD's 0.19 s here)
    use faer::linalg::solvers::SolveCore;
    let Gbp = Gp.rows(0, 2 * nb).into_owned();
    let lu = view(&Gbp).partial_piv_lu();
    if lu
        .U()
        .diagonal()
        .column_vector()
        .iter()
        .any(|&d| d == 0.0 || !d.is_finite())
    {
        return Err("G_bb is singular (degenerate scale? change the reference length)".into());
    }
    let solve = |mut B: DMatrix<f64>| {
        let (r, c) = B.shape();
        lu.solve_in_place_with_conj(
            faer::Conj::No,
            faer::MatMut::from_column_major_slice_mut(B.as_mut_slice(), r, c),
        );
        B
    };
    let Kb = solve(bm.H.rows(0, 2 * nb).into_owned());
    let Mb = solve(M_B.rows(0, 2 * nb).into_owned());
    let Sb = solve(Gs.rows(0, 2 * nb).into_owned());
    let Gip = Gp.rows(2 * nb, 2 * ni).into_owned();
    // X_i − G_ip X_b
    let below = |Xi: DMatrix<f64>, Xb: &DMatrix<f64>| {
        let mut out = Xi;
        let (r, c) = out.shape();
        faer::linalg::matmul::matmul(
            faer::MatMut::from_column_major_slice_mut(out.as_mut_slice(), r, c),
            faer::Accum::Add,
            view(&Gip),
            view(Xb),
            -1.0,
            faer::Par::Seq,
        );
        out
    };
    let Ki = below(bm.H.rows(2 * nb, 2 * ni).into_owned(), &Kb);
    let Mi = below(M_B.rows(2 * nb, 2 * ni).into_owned(), &Mb);
    let Si = below(Gs.rows(2 * nb, 2 * ni).into_owned(), &Sb);
    let stack = |top: DMatrix<f64>, bottom: DMatrix<f64>| {
        let mut out = DMatrix::<f64>::zeros(top.nrows() + bottom.nrows(), top.ncols());
        out.rows_mut(0, top.nrows()).copy_from(&top);
        out.rows_mut(top.nrows(), bottom.nrows()).copy_from(&bottom);
        out
    };
    Ok(Condensed {
        M: stack(Mb, Mi),
        K: stack(Kb, Ki),
        S: stack(Sb, Si),
    })
}

#[cfg(test)]
mod tests {
    use super::super::inertia::{application_points, inertia_matrix};
    use super::super::kernels::Kelvin;
    use super::super::matrices::boundary_matrices;
    use super::super::mesh::shape;
    use super::super::quadrature::gauss_legendre_cached;
    use super::*;

    fn setup() -> (RectangleMesh, Kelvin) {
        let mesh = RectangleMesh::new([0.0, 0.0], [4.0, 2.0], [0.5, 0.25, 0.5, 0.5], (3, 2)).unwrap();
        (mesh, Kelvin::plane_stress(1.0, 0.25, 2.0 * 20f64.sqrt()))
    }

    #[test]
    fn rigid_motions_give_no_condensed_traction() {
        let (mesh, k) = setup();
        let bm = boundary_matrices(&mesh, &k);
        let M_B = DMatrix::<f64>::zeros(bm.H.nrows(), bm.H.ncols());
        let split = SlotSplit::new(&mesh, [0, 1, 2, 3]).unwrap();
        let c = condense(&bm, &M_B, &split).unwrap();
        let pts = application_points(&mesh);
        for motion in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1e-2]] {
            let u: Vec<f64> = pts
                .iter()
                .flat_map(|p| [motion[0] - motion[2] * p[1], motion[1] + motion[2] * p[0]])
                .collect();
            let r = &c.K * nalgebra::DVector::from_vec(u);
            // Translations: exact by the rigid-body rows (round-off ~1e-13);
            // the rotation is a linear field, integrated exactly by the
            // quadratic elements (patch test level, ~1e-12).
            assert!(r.amax() < 1e-10, "{motion:?}: {}", r.amax());
        }
    }

    /// `∫_Γ t dΓ` of slot tractions interpolated by the element shape
    /// functions (4-point Gauss: exact for the quadratic traction × linear
    /// Jacobian of straight elements).
    fn boundary_resultant(mesh: &RectangleMesh, slot_t: &[[f64; 2]]) -> [f64; 2] {
        let (x, w) = gauss_legendre_cached(4);
        let mut resultant = [0.0; 2];
        for el in &mesh.elements {
            for (&xi, &wi) in x.iter().zip(w) {
                let nf = shape(xi);
                for kk in 0..3 {
                    for comp in 0..2 {
                        resultant[comp] += nf[kk] * slot_t[el.traction[kk]][comp] * wi * el.jacobian();
                    }
                }
            }
        }
        resultant
    }

    /// Relative error of the boundary resultant of `t_p = M̄_b a` against
    /// mass × a, per component, on `[0,4]×[0,2]` with spacing h.
    fn momentum_error(h: f64) -> [f64; 2] {
        let (_, k) = setup();
        let mesh = RectangleMesh::new([0.0, 0.0], [4.0, 2.0], [h; 4], (3, 2)).unwrap();
        let rho = 2.0;
        let bm = boundary_matrices(&mesh, &k);
        let M_B = inertia_matrix(&mesh, &k, rho, 1.2).unwrap();
        let split = SlotSplit::new(&mesh, [0, 1, 2, 3]).unwrap();
        let c = condense(&bm, &M_B, &split).unwrap();
        let n = application_points(&mesh).len();
        let a = [0.3, -0.7];
        let acc: Vec<f64> = (0..n).flat_map(|_| a).collect();
        let t = &c.M * nalgebra::DVector::from_vec(acc);
        let mut slot_t = vec![[0.0; 2]; mesh.traction_slots.len()];
        for (node, &q) in split.primary.iter().enumerate() {
            slot_t[q] = [t[2 * node], t[2 * node + 1]];
        }
        let resultant = boundary_resultant(&mesh, &slot_t);
        let mass = rho * 8.0;
        [resultant[0] / (mass * a[0]) - 1.0, resultant[1] / (mass * a[1]) - 1.0]
    }

    /// Dynamic patch test: uniform acceleration `a` with the displacement
    /// that balances it, `σ_xx = ρ a_x x`, `σ_yy = ρ a_y y`, `σ_xy = 0`
    /// (so `div σ = ρ a`), i.e. in plane stress (E, ν)
    /// `u_x = ρ/E (a_x (x² + ν y²)/2 − ν a_y x y)`,
    /// `u_y = ρ/E (a_y (y² + ν x²)/2 − ν a_x x y)`.
    /// The boundary trace of u is quadratic and the tractions are linear
    /// along each straight edge, so both lie in the quadratic element space;
    /// the RBF + linear interpolant reproduces the uniform acceleration, so
    /// the discrete equations hold up to quadrature error. Returns the
    /// largest traction error relative to the largest traction, the
    /// largest internal-row residual relative to the same scale, and the
    /// relative error of the boundary resultant against mass × a.
    fn dynamic_patch(h: f64) -> (f64, f64, [f64; 2]) {
        let (_, k) = setup();
        let (mu, nu, rho) = (1.0, 0.25, 2.0);
        let e = 2.0 * mu * (1.0 + nu);
        let mesh = RectangleMesh::new([0.0, 0.0], [4.0, 2.0], [h; 4], (3, 2)).unwrap();
        let bm = boundary_matrices(&mesh, &k);
        let M_B = inertia_matrix(&mesh, &k, rho, 1.2).unwrap();
        let split = SlotSplit::new(&mesh, [0, 1, 2, 3]).unwrap();
        let c = condense(&bm, &M_B, &split).unwrap();
        let a = [0.3, -0.7];
        let pts = application_points(&mesh);
        let u: Vec<f64> = pts
            .iter()
            .flat_map(|&[x, y]| {
                [
                    rho / e * (a[0] * (x * x + nu * y * y) / 2.0 - nu * a[1] * x * y),
                    rho / e * (a[1] * (y * y + nu * x * x) / 2.0 - nu * a[0] * x * y),
                ]
            })
            .collect();
        let acc: Vec<f64> = (0..pts.len()).flat_map(|_| a).collect();
        let normals = [[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]];
        let traction = |q: usize| {
            let (edge, node) = mesh.traction_slots[q];
            let [x, y] = mesh.nodes[node];
            let n = normals[edge];
            [rho * a[0] * x * n[0], rho * a[1] * y * n[1]]
        };
        let ts: Vec<f64> = split.secondary.iter().flat_map(|&q| traction(q)).collect();
        let r = &c.K * nalgebra::DVector::from_vec(u) + &c.M * nalgebra::DVector::from_vec(acc)
            - &c.S * nalgebra::DVector::from_vec(ts);
        let scale = (0..mesh.traction_slots.len())
            .flat_map(traction)
            .fold(0.0_f64, |m, t| m.max(t.abs()));
        let nb = mesh.nodes.len();
        let mut t_err = 0.0_f64;
        let mut slot_t = vec![[0.0; 2]; mesh.traction_slots.len()];
        for (node, &q) in split.primary.iter().enumerate() {
            let exact = traction(q);
            for comp in 0..2 {
                t_err = t_err.max((r[2 * node + comp] - exact[comp]).abs() / scale);
            }
            slot_t[q] = [r[2 * node], r[2 * node + 1]];
        }
        for &q in &split.secondary {
            slot_t[q] = traction(q);
        }
        let internal = r.rows(2 * nb, r.len() - 2 * nb).amax() / scale;
        let resultant = boundary_resultant(&mesh, &slot_t);
        let mass = rho * 8.0;
        (
            t_err,
            internal,
            [resultant[0] / (mass * a[0]) - 1.0, resultant[1] / (mass * a[1]) - 1.0],
        )
    }

    #[test]
    fn uniform_acceleration_with_its_balancing_field_is_exact() {
        // Measured: traction 7e-12 (h = 1) and 1e-12 (h = 0.5), internal rows
        // 7e-13, resultant 4e-14. Asserted to 1e-9: round-off of the dense LU
        // of G_bp (condition ~1e4 here) times the 1e-13 of the H, G and
        // closed-form polynomial ray integrals, with room to spare.
        for h in [1.0, 0.5] {
            let (t_err, internal, momentum) = dynamic_patch(h);
            eprintln!("h = {h}: traction {t_err:.2e}, internal rows {internal:.2e}, momentum {momentum:?}");
            assert!(t_err < 1e-9 && internal < 1e-9, "h = {h}: {t_err:e}, {internal:e}");
            assert!(momentum.iter().all(|m| m.abs() < 1e-9), "h = {h}: {momentum:?}");
        }
    }

    #[test]
    fn uniform_acceleration_tractions_carry_the_mass() {
        // u = 0, ü = a: the condensed rows give the nodal tractions
        // t_p = M̄_b a (secondary corner slots zero). Their resultant over the
        // boundary should be mass × a. M_B a itself is exact here (the
        // interpolation reproduces a uniform field, checked in `inertia`),
        // but recovering t from G t = M_B a is a discretization with corner
        // singularities: measured relative errors, component (x, y),
        // h = 1: (4.7e-4, 1.5e-3); 0.5: (1.5e-4, 3.1e-4); 0.25: (3.9e-5, 6.6e-5);
        // 0.125: (9.9e-6, 1.4e-5) — second order in h: u = 0 with ü = a is
        // not an elastic state the elements represent exactly. The exact
        // form of the momentum check is the dynamic patch test above (the
        // balancing displacement included), which holds to ~1e-11.
        // Asserted here: the h = 0.25 level and the second-order decrease.
        let (coarse, fine) = (momentum_error(0.5), momentum_error(0.25));
        for comp in 0..2 {
            assert!(fine[comp].abs() < 1e-4, "h = 0.25: {fine:?}");
            assert!(
                coarse[comp].abs() / fine[comp].abs() > 3.0,
                "not second order: {coarse:?} -> {fine:?}"
            );
        }
    }
}
