//! Global assembly (SPEC §2): the sparsity pattern over the free DOFs is
//! built once from the local contributions (bonds, the mass diagonal, the
//! dense condensed blocks of BEM regions); M and K are sprs CSC matrices on
//! that one shared pattern, so `K* = a M + b K` is a linear combination of
//! value arrays. Each bond keeps the positions of its 16 entries, so a
//! changed bond refills values in place (4/5).
//!
//! BEM rows are traction equations (`M̄ ü + K̄ u = t`, N/m² on unit
//! thickness). Each is multiplied by a length so that every row of the
//! global system is a force balance (N): a boundary node's row by the
//! consistent weight `∫N_k dΓ` of the node on the edge of its primary
//! traction slot, an internal node's row (`0 = ...`) by the region's
//! smallest spacing (any length would do; this one keeps the rows' scale
//! alike). The scaling does not change the solution. Rows of prescribed
//! DOFs are the reaction equations: they are left out of the solved system
//! and kept in `K_p` to report reactions.

#![allow(non_snake_case)]

use std::time::Instant;

use nalgebra::DMatrix;
use sprs::CsMat;

use crate::bem::condense::condense;
use crate::bem::inertia::inertia_matrix;
use crate::bem::matrices::{boundary_matrices, BoundaryMatrices};
use crate::case::TractionWeight;
use crate::model::{BemRegionModel, Model, PRESCRIBED};

/// The condensed, row-scaled block of one BEM region.
struct BemBlock {
    /// Global DOFs of the region's nodes (boundary, then internal).
    dofs: Vec<usize>,
    /// Row-scaled M̄ and K̄ (N·s²/m and N/m).
    M: DMatrix<f64>,
    K: DMatrix<f64>,
    /// Row-scaled S (maps secondary corner tractions to row forces).
    S: DMatrix<f64>,
    /// Row weights (m).
    weight: Vec<f64>,
    /// Wall time of H and G, of M_B (RIM), and of the condensation, s.
    stages_s: [f64; 3],
    /// The earlier region whose H, G and M_B this one took, being its
    /// translate (None: computed).
    copy_of: Option<usize>,
}

/// H, G and M_B of one region, with the time each took, s.
type RegionMatrices = (BoundaryMatrices, DMatrix<f64>, [f64; 2]);

fn region_matrices(r: &BemRegionModel) -> Result<RegionMatrices, String> {
    let t0 = Instant::now();
    let bm = boundary_matrices(&r.mesh, &r.kelvin);
    let t1 = Instant::now();
    let m_b = inertia_matrix(&r.mesh, &r.kelvin, r.density, r.support)
        .ok_or("the RBF interpolation system of the region is singular (change rbf_support)")?;
    Ok((bm, m_b, [(t1 - t0).as_secs_f64(), t1.elapsed().as_secs_f64()]))
}

/// The blocks of all BEM regions. A region that is a translate of an
/// earlier one with the same material and RBF support
/// ([`RectangleMesh::is_translate_of`](crate::bem::mesh::RectangleMesh::is_translate_of))
/// takes that region's H, G and M_B instead of computing them again (the
/// notched plate's two strips, Kalthoff–Winkler's outer rectangles); each
/// condenses them with its own loads and interfaces.
fn bem_blocks(regions: &[BemRegionModel]) -> Result<Vec<BemBlock>, String> {
    let mut computed: Vec<(usize, RegionMatrices)> = Vec::new();
    let mut blocks = Vec::with_capacity(regions.len());
    for (i, r) in regions.iter().enumerate() {
        // the reference length ℓ of ln(ℓ/r) (by default twice the region's
        // diagonal) and the RBF support (from the spacings) come from the
        // corners: equal for translates up to their round-off
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs());
        let same = |q: &BemRegionModel| {
            let (a, b) = (&q.kelvin, &r.kelvin);
            a.shear_modulus == b.shear_modulus
                && a.nu == b.nu
                && close(a.ref_length, b.ref_length)
                && q.density == r.density
                && close(q.support, r.support)
                && r.mesh.is_translate_of(&q.mesh)
        };
        let block = match computed.iter().find(|(j, _)| same(&regions[*j])) {
            Some((j, m)) => {
                let mut block = bem_block(r, m, Some(*j))?;
                take_equal_block(&mut block, &blocks[*j]);
                block
            }
            None => {
                let m = region_matrices(r)?;
                let block = bem_block(r, &m, None)?;
                computed.push((i, m));
                block
            }
        };
        blocks.push(block);
    }
    Ok(blocks)
}

/// A translate's block takes the values of the block it was copied from
/// where they agree to [`EQUAL_BLOCKS`] of each matrix's largest entry
/// (the same condensation of the same H, G and M_B under the same edge
/// conditions; the row weights, from each region's own coordinates, leave
/// them some 1e-15 apart): the two regions' blocks of K* are then equal
/// bit for bit, and the block elimination factors them once
/// (`linsolve::regions`). Blocks that differ more (other edge conditions)
/// keep their own values.
fn take_equal_block(block: &mut BemBlock, of: &BemBlock) {
    let agree = |a: &DMatrix<f64>, b: &DMatrix<f64>| {
        let big = b.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        a.shape() == b.shape() && a.iter().zip(b.iter()).all(|(x, y)| (x - y).abs() <= EQUAL_BLOCKS * big)
    };
    let weights = block.weight.len() == of.weight.len()
        && block
            .weight
            .iter()
            .zip(&of.weight)
            .all(|(x, y)| (x - y).abs() <= EQUAL_BLOCKS * y.abs());
    if weights && agree(&block.M, &of.M) && agree(&block.K, &of.K) && agree(&block.S, &of.S) {
        block.M.clone_from(&of.M);
        block.K.clone_from(&of.K);
        block.S.clone_from(&of.S);
        block.weight.clone_from(&of.weight);
    }
}

/// Relative agreement under which a translate's condensed block takes its
/// original's values ([`take_equal_block`]): two orders above the
/// measured 5e-15, far below any difference of edge conditions (1e-1).
const EQUAL_BLOCKS: f64 = 1e-12;

/// For each BEM block (its free DOFs), the earlier blocks whose DOFs'
/// nodes it repeats under a translation, a reflection about either axis or
/// a half turn (about the blocks' centroids), with the same component at
/// each DOF: the candidates for sharing one matrix (the notched plate's
/// strips are translates and each other turned by 180°, and only the turn
/// carries their edge conditions over; Kalthoff–Winkler's left and right
/// regions are translates). Whether their entries agree is for
/// [`Rows::with_dense_copies`](crate::linsolve::Rows::with_dense_copies)
/// to check.
fn congruent_copies(model: &Model, dense: &[Vec<usize>]) -> Vec<Vec<crate::linsolve::DenseCopy>> {
    let place = |f: usize| {
        let g = model.dofs.global_of[f];
        (model.nodes[g / 2].to_array(), g % 2)
    };
    let places: Vec<Vec<([f64; 2], usize)>> = dense.iter().map(|b| b.iter().map(|&f| place(f)).collect()).collect();
    let centroid = |p: &[([f64; 2], usize)]| {
        let n = p.len().max(1) as f64;
        let s = p.iter().fold([0.0, 0.0], |s, (q, _)| [s[0] + q[0], s[1] + q[1]]);
        [s[0] / n, s[1] / n]
    };
    // positions agree to 1e-9 of the model's extent
    let (lo, hi) = model
        .nodes
        .iter()
        .fold(([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]), |(lo, hi), p| {
            let q = p.to_array();
            ([lo[0].min(q[0]), lo[1].min(q[1])], [hi[0].max(q[0]), hi[1].max(q[1])])
        });
    let tol = 1e-9 * (hi[0] - lo[0]).max(hi[1] - lo[1]);
    let matched = |of: usize, b: usize, flip: [bool; 2]| -> Option<crate::linsolve::DenseCopy> {
        let (c0, c1) = (centroid(&places[of]), centroid(&places[b]));
        let mut order = Vec::with_capacity(places[of].len());
        let mut signs = Vec::with_capacity(places[of].len());
        for (q, c) in &places[of] {
            let d = [q[0] - c0[0], q[1] - c0[1]];
            let t = [
                c1[0] + if flip[0] { -d[0] } else { d[0] },
                c1[1] + if flip[1] { -d[1] } else { d[1] },
            ];
            let k = places[b]
                .iter()
                .position(|(p, cp)| cp == c && (p[0] - t[0]).abs() <= tol && (p[1] - t[1]).abs() <= tol)?;
            order.push(k);
            signs.push(if flip[*c] { -1.0 } else { 1.0 });
        }
        Some(crate::linsolve::DenseCopy { of, order, signs })
    };
    let flips = [[false, false], [true, false], [false, true], [true, true]];
    (0..dense.len())
        .map(|b| {
            (0..b)
                .filter(|&of| !dense[b].is_empty() && dense[of].len() == dense[b].len())
                .flat_map(|of| flips.iter().filter_map(move |&flip| matched(of, b, flip)))
                .collect()
        })
        .collect()
}

fn bem_block(r: &BemRegionModel, matrices: &RegionMatrices, copy_of: Option<usize>) -> Result<BemBlock, String> {
    let (bm, m_b, times) = matrices;
    let t2 = Instant::now();
    let c = condense(bm, m_b, &r.split)?;
    let stages_s = match copy_of {
        None => [times[0], times[1], t2.elapsed().as_secs_f64()],
        Some(_) => [0.0, 0.0, t2.elapsed().as_secs_f64()],
    };
    let nb = r.mesh.nodes.len();
    let n = r.n_nodes();
    let h = r.spacing;
    // Boundary rows: the consistent weight ∫N_k dΓ of the node on the edge
    // of its primary traction slot (L/6 at element ends, 2L/3 at the middle),
    // so that a row's force is the resultant of its traction share and the
    // reactions of Dirichlet rows add up to the integrated traction.
    // Interface nodes keep the consistent weight by default (the BEM row is
    // then the node's share of the interface force, and adds to the PD
    // node's force row b_pc V_c as Eq. 28 does); `traction_weight = "dx"`
    // uses Eq. 27's length Δx instead (half at an interface's ends).
    let mut node_w = vec![h; n];
    for w in node_w.iter_mut().take(nb) {
        *w = 0.0;
    }
    for el in &r.mesh.elements {
        for (k, &node) in el.nodes.iter().enumerate() {
            let primary_edge = r.mesh.traction_slots[r.split.primary[node]].0;
            if el.edge == primary_edge {
                node_w[node] += el.length() * if k == 1 { 2.0 / 3.0 } else { 1.0 / 6.0 };
            }
        }
    }
    for (w, &wi) in node_w.iter_mut().zip(&r.interface_weight) {
        if wi > 0.0 && r.traction_weight == TractionWeight::Dx {
            *w = wi;
        }
    }
    let weight: Vec<f64> = (0..2 * n).map(|row| node_w[row / 2]).collect();
    let scale = |mut a: DMatrix<f64>| {
        for (row, w) in weight.iter().enumerate() {
            a.row_mut(row).scale_mut(*w);
        }
        a
    };
    Ok(BemBlock {
        dofs: r.nodes.iter().flat_map(|&g| [2 * g, 2 * g + 1]).collect(),
        M: scale(c.M),
        K: scale(c.K),
        S: scale(c.S),
        weight,
        stages_s,
        copy_of,
    })
}

/// Marker for a bond entry that touches a prescribed DOF.
const NONE: u32 = u32::MAX;

/// The semi-discrete system `M ü + K u = F(t)` on the free DOFs.
#[derive(Debug, Clone)]
pub struct System {
    /// Mass matrix (pattern shared with K).
    pub M: CsMat<f64>,
    /// Stiffness matrix.
    pub K: CsMat<f64>,
    /// The BEM regions' part of K on the same pattern (None without BEM
    /// regions), for damping confined to them (`time.bem_rayleigh_beta`).
    pub K_bem: Option<CsMat<f64>>,
    /// Row-major copies of M and of K_bem, for the products of the time
    /// loop and of the energies (neither matrix changes after assembly).
    pub M_rows: crate::linsolve::Rows,
    pub K_bem_rows: Option<crate::linsolve::Rows>,
    /// A row-major copy of K for the time loop's products (damping, the
    /// explicit schemes' K u) where K is unsymmetric and cannot change: a
    /// coupled model whose bonds cannot break (`break_bond` drops it).
    pub K_rows: Option<crate::linsolve::Rows>,
    /// True when M and K are symmetric (PD-only models).
    pub symmetric: bool,
    /// The diagonal of M when M is diagonal (lumped PD mass), else None.
    pub mass_diagonal: Option<Vec<f64>>,
    /// `1/M_jj` for each free DOF j whose column of M holds only its
    /// diagonal (a PD node outside every BEM region), 0 elsewhere: there
    /// `M⁻¹ e_j = e_j / M_jj`, so a force change on such DOFs changes the
    /// acceleration there alone.
    pub mass_inverse_columns: Vec<f64>,
    /// Positions in the value arrays of each bond's 4×4 block entries
    /// (`NONE` where a DOF is prescribed), order `[ix, iy, jx, jy]²`.
    pub bond_slots: Vec<[u32; 16]>,
    /// Each bond's entries in `K_fp` and in `K_p` (index ranges).
    pub bond_prescribed: Vec<[std::ops::Range<u32>; 2]>,
    /// `K_fp`: coupling of free rows to prescribed DOFs, (free row,
    /// prescribed index, value), for non-zero prescribed motion.
    pub K_fp: Vec<(usize, usize, f64)>,
    /// The rows of the prescribed DOFs (reaction equations), as (prescribed
    /// index, global DOF, value): `R_p = Σ K_pg u_g − F_p`.
    pub K_p: Vec<(usize, usize, f64)>,
    /// Known loads on the prescribed rows, (prescribed index, value, time
    /// function), e.g. BEM corner tractions carried by S.
    pub loads_p: Vec<(usize, f64, usize)>,
    /// Load vectors as dense arrays over the free DOFs, one per time
    /// function (with its index).
    pub loads: Vec<(usize, Vec<f64>)>,
    /// Time spent building the BEM matrices (H, G, M_B, condensation), s.
    pub bem_matrices_s: f64,
    /// The same split into H and G, M_B (RIM) and condensation, s.
    pub bem_stages_s: [f64; 3],
    /// Per BEM region: the earlier region whose H, G and M_B it took, being
    /// a translate of it (None: computed from its own points).
    pub bem_copy_of: Vec<Option<usize>>,
}

impl System {
    /// Assembles M and K of `model`; fails only when a BEM region's
    /// matrices are singular.
    pub fn assemble(model: &Model) -> Result<Self, String> {
        let n = model.dofs.n_free();
        let free = &model.dofs.free_of;
        let t_bem = Instant::now();
        let blocks = bem_blocks(&model.bem)?;
        let bem_matrices_s = t_bem.elapsed().as_secs_f64();
        // 1. the pattern: every free diagonal, each bond's entries, and the
        //    free rows × free columns of every BEM block.
        // the BEM blocks' free DOFs: the dense part of the pattern and of
        // the row-major copies
        let dense: Vec<Vec<usize>> = blocks
            .iter()
            .map(|b| {
                b.dofs
                    .iter()
                    .filter(|&&d| free[d] != PRESCRIBED)
                    .map(|&d| free[d])
                    .collect()
            })
            .collect();
        let (indptr, indices) = pattern(model, &dense);
        let slot = |r: usize, c: usize| -> u32 {
            let col = &indices[indptr[c]..indptr[c + 1]];
            (indptr[c] + col.binary_search(&r).expect("entry in pattern")) as u32
        };
        // 2. bond slots and values.
        let nnz = indices.len();
        let mut k_vals = vec![0.0; nnz];
        let mut bond_slots = Vec::with_capacity(model.bonds.len());
        let mut bond_prescribed = Vec::with_capacity(model.bonds.len());
        let mut K_fp = Vec::new();
        let (mut K_p, mut loads_p) = (Vec::new(), Vec::new());
        let prescribed_index: std::collections::HashMap<usize, usize> = model
            .dofs
            .prescribed
            .iter()
            .enumerate()
            .map(|(k, p)| (p.dof, k))
            .collect();
        for b in 0..model.bonds.len() {
            let d = bond_dofs(model, b);
            let w = bond_w(model, b);
            let kb = if model.bonds.intact[b] {
                model.bonds.stiffness[b]
            } else {
                0.0
            };
            let mut slots = [NONE; 16];
            let (fp0, p0) = (K_fp.len() as u32, K_p.len() as u32);
            for (a, &c) in d.iter().enumerate() {
                for (r_, &r) in d.iter().enumerate() {
                    let v = kb * w[r_] * w[a];
                    match (free[r] != PRESCRIBED, free[c] != PRESCRIBED) {
                        (true, true) => {
                            let s = slot(free[r], free[c]);
                            slots[4 * a + r_] = s;
                            k_vals[s as usize] += v;
                        }
                        (true, false) if v != 0.0 => {
                            K_fp.push((free[r], prescribed_index[&c], v));
                        }
                        (false, _) if v != 0.0 => K_p.push((prescribed_index[&r], c, v)),
                        _ => {}
                    }
                }
            }
            bond_slots.push(slots);
            bond_prescribed.push([fp0..K_fp.len() as u32, p0..K_p.len() as u32]);
        }
        let mut m_vals = vec![0.0; nnz];
        let mut diag = vec![0.0; n];
        for (k, &g) in model.dofs.global_of.iter().enumerate() {
            let m = model.mass[g / 2];
            m_vals[slot(k, k) as usize] = m;
            diag[k] = m;
        }
        let mut loads: Vec<(usize, Vec<f64>)> = model
            .loads
            .iter()
            .filter(|l| !l.entries.is_empty())
            .map(|l| {
                let mut f = vec![0.0; n];
                for &(d, v) in &l.entries {
                    f[d] += v;
                }
                (l.time, f)
            })
            .collect();
        // 3. BEM blocks: values, prescribed columns, slot loads.
        let mut kb_vals = vec![0.0; if blocks.is_empty() { 0 } else { nnz }];
        // the slot of each row of the column at hand (a lookup where a
        // binary search per entry of the dense blocks missed the cache)
        let mut slot_of_row = vec![NONE; n];
        for (blk, r) in blocks.iter().zip(&model.bem) {
            for (a, &c) in blk.dofs.iter().enumerate() {
                let column = (free[c] != PRESCRIBED).then(|| indptr[free[c]]..indptr[free[c] + 1]);
                for k in column.clone().unwrap_or_default() {
                    slot_of_row[indices[k]] = k as u32;
                }
                let slot = |row: usize| {
                    debug_assert_ne!(slot_of_row[row], NONE, "entry in pattern");
                    slot_of_row[row] as usize
                };
                for (b, &row) in blk.dofs.iter().enumerate() {
                    if free[row] == PRESCRIBED {
                        if blk.K[(b, a)] != 0.0 {
                            K_p.push((prescribed_index[&row], c, blk.K[(b, a)]));
                        }
                        continue;
                    }
                    if free[c] != PRESCRIBED {
                        let s = slot(free[row]);
                        k_vals[s] += blk.K[(b, a)];
                        kb_vals[s] += blk.K[(b, a)];
                        m_vals[s] += blk.M[(b, a)];
                    } else if blk.K[(b, a)] != 0.0 {
                        K_fp.push((free[row], prescribed_index[&c], blk.K[(b, a)]));
                    }
                }
                for k in column.unwrap_or_default() {
                    slot_of_row[indices[k]] = NONE;
                }
            }
            for sl in &r.slot_loads {
                let mut f = vec![0.0; n];
                let node = r.mesh.traction_slots[sl.slot].1;
                match r.split.secondary.iter().position(|&q| q == sl.slot) {
                    None => {
                        for c in 0..2 {
                            let row = 2 * node + c;
                            let d = free[blk.dofs[row]];
                            if d != PRESCRIBED {
                                f[d] += blk.weight[row] * sl.value[c];
                            }
                        }
                    }
                    Some(j) => {
                        for (row, &g) in blk.dofs.iter().enumerate() {
                            let v = blk.S[(row, 2 * j)] * sl.value[0] + blk.S[(row, 2 * j + 1)] * sl.value[1];
                            if free[g] != PRESCRIBED {
                                f[free[g]] += v;
                            } else {
                                loads_p.push((prescribed_index[&g], v, sl.time));
                            }
                        }
                    }
                }
                loads.push((sl.time, f));
            }
        }
        let loads = merge_by_time(loads);
        let has_bem = !blocks.is_empty();
        let bem_copy_of = blocks.iter().map(|b| b.copy_of).collect();
        let bem_stages_s = blocks.iter().fold([0.0; 3], |acc, b| {
            [acc[0] + b.stages_s[0], acc[1] + b.stages_s[1], acc[2] + b.stages_s[2]]
        });
        let M = CsMat::new_csc((n, n), indptr.clone(), indices.clone(), m_vals);
        let K_bem = has_bem.then(|| CsMat::new_csc((n, n), indptr.clone(), indices.clone(), kb_vals));
        let K = CsMat::new_csc((n, n), indptr, indices, k_vals);
        let mass_inverse_columns = inverse_diagonal_columns(&M);
        // congruent regions' blocks are multiplied as one matrix
        let copies = congruent_copies(model, &dense);
        let rows = |a: &CsMat<f64>| crate::linsolve::Rows::with_dense_copies(a, &dense, &copies);
        let M_rows = rows(&M);
        let K_bem_rows = K_bem.as_ref().map(rows);
        let K_rows = (has_bem && !model.bonds.breakable()).then(|| rows(&K));
        Ok(Self {
            M,
            K,
            K_bem,
            M_rows,
            K_bem_rows,
            K_rows,
            symmetric: !has_bem,
            mass_diagonal: (!has_bem).then_some(diag),
            mass_inverse_columns,
            bond_slots,
            bond_prescribed,
            K_fp,
            K_p,
            loads_p,
            loads,
            bem_matrices_s,
            bem_stages_s,
            bem_copy_of,
        })
    }

    /// Takes the stiffness of bond `b`, which has just broken, out of K and
    /// out of its couplings to prescribed DOFs (`K_fp`, `K_p`).
    pub fn break_bond(&mut self, model: &Model, b: usize) {
        // the row-major copy of K no longer holds
        self.K_rows = None;
        let (kb, w) = (model.bonds.stiffness[b], bond_w(model, b));
        let slots = self.bond_slots[b];
        let data = self.K.data_mut();
        for a in 0..4 {
            for r in 0..4 {
                let s = slots[4 * a + r];
                if s != NONE {
                    data[s as usize] -= kb * w[r] * w[a];
                }
            }
        }
        let [fp, p] = self.bond_prescribed[b].clone();
        for e in &mut self.K_fp[fp.start as usize..fp.end as usize] {
            e.2 = 0.0;
        }
        for e in &mut self.K_p[p.start as usize..p.end as usize] {
            e.2 = 0.0;
        }
    }

    /// The free-DOF update vector `w_f` of bond `b` (its `[−e; e]` on the
    /// free DOFs of its two nodes): the bond's stiffness in the free block
    /// is `k_b w_f w_fᵀ`.
    pub fn bond_update_vector(&self, model: &Model, b: usize) -> ([(usize, f64); 4], usize) {
        let (d, w) = (bond_dofs(model, b), bond_w(model, b));
        let mut out = [(0, 0.0); 4];
        let mut n = 0;
        for (g, v) in d.iter().zip(w) {
            let f = model.dofs.free_of[*g];
            if f != PRESCRIBED {
                out[n] = (f, v);
                n += 1;
            }
        }
        (out, n)
    }

    /// The factorization M, K and their combinations need.
    pub fn kind(&self) -> crate::linsolve::MatrixKind {
        if self.symmetric {
            crate::linsolve::MatrixKind::Spd
        } else {
            crate::linsolve::MatrixKind::General
        }
    }

    /// Number of free DOFs.
    pub fn n(&self) -> usize {
        self.K.rows()
    }

    /// `c.m M + c.k K + c.kb K_B` on the shared pattern.
    pub fn combination(&self, c: crate::integrate::Coefs) -> CsMat<f64> {
        let mut out = self.K.clone();
        for ((o, &m), &k) in out.data_mut().iter_mut().zip(self.M.data()).zip(self.K.data()) {
            *o = c.m * m + c.k * k;
        }
        if let (Some(kb), true) = (&self.K_bem, c.kb != 0.0) {
            for (o, &v) in out.data_mut().iter_mut().zip(kb.data()) {
                *o += c.kb * v;
            }
        }
        out
    }

    /// The free rows where `F(t)` can be nonzero at some time: those of a
    /// nonzero entry of a load vector, and with prescribed motion
    /// (`prescribed`) those of `K_fp`; increasing. Off them
    /// [`System::load_into`] writes zeros.
    pub fn load_rows(&self, prescribed: bool) -> Vec<usize> {
        let mut on = vec![false; self.n()];
        for (_, vec) in &self.loads {
            for (o, &v) in on.iter_mut().zip(vec) {
                *o |= v != 0.0;
            }
        }
        if prescribed {
            for &(r, _, _) in &self.K_fp {
                on[r] = true;
            }
        }
        (0..on.len()).filter(|&i| on[i]).collect()
    }

    /// `F(t)` on the free DOFs from the loads (`g` evaluates time function
    /// k at t) and the prescribed displacements `u_p`: `F = Σ g_l f_l − K_fp u_p`.
    pub fn load_into(&self, g: impl Fn(usize) -> f64, u_p: Option<&[f64]>, f: &mut [f64]) {
        f.fill(0.0);
        for (time, vec) in &self.loads {
            let s = g(*time);
            if s != 0.0 {
                for (fi, vi) in f.iter_mut().zip(vec) {
                    *fi += s * vi;
                }
            }
        }
        if let Some(u_p) = u_p {
            for &(r, p, v) in &self.K_fp {
                f[r] -= v * u_p[p];
            }
        }
    }
}

/// `1/A_jj` where column j of `a` holds no nonzero but its diagonal (and
/// that is positive), 0 elsewhere.
fn inverse_diagonal_columns(a: &CsMat<f64>) -> Vec<f64> {
    a.outer_iterator()
        .enumerate()
        .map(|(j, col)| {
            let mut d = 0.0;
            for (i, &v) in col.iter() {
                if i == j {
                    d = v;
                } else if v != 0.0 {
                    return 0.0;
                }
            }
            if d > 0.0 {
                1.0 / d
            } else {
                0.0
            }
        })
        .collect()
}

/// One load vector per time function: `F(t)` is then a pass over the DOFs
/// per function, not per load (a BEM edge load is one vector per traction
/// slot — the notched plate's strips made 1.4 s of its 31 s in `load_into`).
fn merge_by_time(loads: Vec<(usize, Vec<f64>)>) -> Vec<(usize, Vec<f64>)> {
    let mut merged: Vec<(usize, Vec<f64>)> = Vec::new();
    for (time, f) in loads {
        match merged.iter_mut().find(|(t, _)| *t == time) {
            Some((_, acc)) => acc.iter_mut().zip(&f).for_each(|(a, v)| *a += v),
            None => merged.push((time, f)),
        }
    }
    merged
}

/// Global DOFs `[ix, iy, jx, jy]` of bond b.
/// The CSC pattern of the free system, `(indptr, indices)` with each
/// column's rows increasing: every free diagonal, the free rows × free
/// columns of each BEM block and of each bond's four DOFs. The entries are
/// counted per column, then placed in their column's bucket, which is
/// sorted and deduplicated on its own: a sort of all (column, row) pairs
/// at once was a tenth of a one-step BEM-PD run (2M pairs on the notched
/// plate).
fn pattern(model: &Model, block_dofs: &[Vec<usize>]) -> (Vec<usize>, Vec<usize>) {
    let n = model.dofs.n_free();
    let free = &model.dofs.free_of;
    let each = |visit: &mut dyn FnMut(usize, usize)| {
        for d in 0..n {
            visit(d, d);
        }
        for dofs in block_dofs {
            for &c in dofs {
                for &r in dofs {
                    visit(c, r);
                }
            }
        }
        for b in 0..model.bonds.len() {
            let d = bond_dofs(model, b).map(|g| free[g]);
            for &c in d.iter().filter(|&&c| c != PRESCRIBED) {
                for &r in d.iter().filter(|&&r| r != PRESCRIBED) {
                    visit(c, r);
                }
            }
        }
    };
    let mut start = vec![0usize; n + 1];
    each(&mut |c, _| start[c + 1] += 1);
    for j in 0..n {
        start[j + 1] += start[j];
    }
    let mut bucket = vec![0u32; start[n]];
    let mut fill = start[..n].to_vec();
    each(&mut |c, r| {
        bucket[fill[c]] = r as u32;
        fill[c] += 1;
    });
    let (mut indptr, mut indices) = (vec![0usize; n + 1], Vec::with_capacity(start[n]));
    for c in 0..n {
        let rows = &mut bucket[start[c]..start[c + 1]];
        rows.sort_unstable();
        let mut last = None;
        for &r in rows.iter() {
            if last != Some(r) {
                indices.push(r as usize);
                last = Some(r);
            }
        }
        indptr[c + 1] = indices.len();
    }
    (indptr, indices)
}

fn bond_dofs(model: &Model, b: usize) -> [usize; 4] {
    let (i, j) = (model.bonds.i[b] as usize, model.bonds.j[b] as usize);
    [2 * i, 2 * i + 1, 2 * j, 2 * j + 1]
}

/// `w = [−e; e]` of bond b.
fn bond_w(model: &Model, b: usize) -> [f64; 4] {
    let e = model.bonds.e[b];
    [-e[0], -e[1], e[0], e[1]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::Case;

    /// A glass plate 20 × 16 mm: BEM strips of `bottom` and `top` height
    /// (mm) with 9 × 2 internal nodes, a PD core between them (Δx = 1 mm).
    fn strips(bottom: f64, top: f64) -> Model {
        let (b, t) = (bottom * 1e-3, 0.016 - top * 1e-3);
        let text = format!(
            r#"name = "strips"
[material]
young = 65.0e9
poisson = 0.3333333333333333
density = 2235.0
plane = "stress"

[[region]]
kind = "bem"
min = [0.0, 0.0]
max = [0.02, {b}]
spacing = 0.001
internal = [9, 2]

[[region]]
kind = "pd"
min = [0.0, {b}]
max = [0.02, {t}]
spacing = 0.001
nodes_on_edges = ["left", "right", "bottom", "top"]

[[region]]
kind = "bem"
min = [0.0, {t}]
max = [0.02, 0.016]
spacing = 0.001
internal = [9, 2]

[[load]]
segment = [[0.0, 0.016], [0.02, 0.016]]
traction = [0.0, 1.0e6]

[time]
dt = 4e-8
t_end = 4e-7
"#
        );
        Model::build(&Case::from_toml_str(&text).unwrap()).unwrap()
    }

    fn max_abs(a: &DMatrix<f64>) -> f64 {
        a.iter().fold(0.0, |m, v| m.max(v.abs()))
    }

    /// The top strip is the bottom one moved up: it takes the bottom
    /// strip's H, G and M_B, and its condensed block (with its own
    /// interface on the other edge and its own load) equals the one
    /// computed from its own points, to the round-off of the points'
    /// coordinates (~1e-16 of the offsets). H and G move by that alone
    /// (measured 4e-16 of their largest entry; 1e-14 allowed). The RIM's
    /// rays and support tests are more sensitive (M_B measured 4.4e-13,
    /// the condensed M 2.6e-12, K 1.3e-15); 1e-10 allowed, four orders
    /// below the RIM's own quadrature error (7e-9 to 1e-6, `bem::rim`).
    #[test]
    fn a_translated_bem_region_takes_the_matrices_of_the_first() {
        let model = strips(4.0, 4.0);
        let blocks = bem_blocks(&model.bem).unwrap();
        assert_eq!(blocks[0].copy_of, None);
        assert_eq!(blocks[1].copy_of, Some(0));
        assert_eq!(blocks[1].stages_s[..2], [0.0, 0.0]);
        let rel = |a: &DMatrix<f64>, b: &DMatrix<f64>| max_abs(&(a - b)) / max_abs(b);
        let (bm0, mb0, _) = region_matrices(&model.bem[0]).unwrap();
        let mine = region_matrices(&model.bem[1]).unwrap();
        assert!(rel(&bm0.H, &mine.0.H) <= 1e-14, "H {:e}", rel(&bm0.H, &mine.0.H));
        assert!(rel(&bm0.G, &mine.0.G) <= 1e-14, "G {:e}", rel(&bm0.G, &mine.0.G));
        assert!(rel(&mb0, &mine.1) <= 1e-10, "M_B {:e}", rel(&mb0, &mine.1));
        let own = bem_block(&model.bem[1], &mine, None).unwrap();
        for (reused, fresh, name) in [
            (&blocks[1].K, &own.K, "K"),
            (&blocks[1].M, &own.M, "M"),
            (&blocks[1].S, &own.S, "S"),
        ] {
            assert!(rel(reused, fresh) <= 1e-10, "{name}: {:e}", rel(reused, fresh));
        }
        // the copy condensed with its own split: its interface is its
        // bottom edge, the first strip's its top edge, so the blocks differ
        assert!(rel(&blocks[1].K, &blocks[0].K) > 1e-3);
    }

    /// The strips are also each other turned by 180° (interface and all):
    /// the products of the time loop multiply one K_B block for both
    /// (`congruent_copies`). M's blocks stay two: the RIM's round-off
    /// leaves them 1e-11 apart (measured on the notched plate), above
    /// `COPY_TOLERANCE`. Strips of different heights share nothing.
    #[test]
    fn the_strips_share_one_stiffness_block_in_the_products() {
        let sys = System::assemble(&strips(4.0, 4.0)).unwrap();
        let kb = sys.K_bem_rows.as_ref().unwrap().dense_blocks();
        assert_eq!(kb.len(), 1);
        assert_eq!(kb[0].1, 2);
        let other = System::assemble(&strips(4.0, 6.0)).unwrap();
        assert!(other.K_bem_rows.unwrap().dense_blocks().iter().all(|b| b.1 == 1));
    }

    /// Kalthoff–Winkler's outer rectangles at 2 mm are translates under
    /// the same edge conditions (their bottoms on the PD region, the rest
    /// free): the right one's condensed block, computed from its own row
    /// weights, is within round-off of the left one's (measured ≤ 5e-15
    /// of the largest entry, `EQUAL_BLOCKS` = 1e-12), so it takes the left
    /// one's values bit for bit, for the block elimination to find them
    /// equal. The notched plate's strips, whose interfaces lie on opposite
    /// edges, keep their own.
    #[test]
    fn a_translate_under_the_same_edge_conditions_takes_the_first_block() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(root.join("cases/kalthoff_winkler/bem_pd_2mm.toml")).unwrap();
        let case = Case::from_toml_str(&text).unwrap();
        let model = Model::build(&case).unwrap();
        let blocks = bem_blocks(&model.bem).unwrap();
        assert_eq!(
            blocks.iter().map(|b| b.copy_of).collect::<Vec<_>>(),
            [None, None, Some(0)]
        );
        let bits = |a: &DMatrix<f64>| a.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        for (mine, first) in [
            (&blocks[2].K, &blocks[0].K),
            (&blocks[2].M, &blocks[0].M),
            (&blocks[2].S, &blocks[0].S),
        ] {
            assert_eq!(bits(mine), bits(first));
        }
        assert_eq!(blocks[2].weight, blocks[0].weight);
        assert_ne!(blocks[2].dofs, blocks[0].dofs);
        // its own condensation differs, by round-off only
        let matrices = region_matrices(&model.bem[0]).unwrap();
        let own = bem_block(&model.bem[2], &matrices, Some(0)).unwrap();
        let diff = max_abs(&(&own.K - &blocks[0].K)) / max_abs(&blocks[0].K);
        assert!(diff > 0.0 && diff <= 1e-13, "{diff:e}");
        let strips = bem_blocks(&strips(4.0, 4.0).bem).unwrap();
        assert!(max_abs(&(&strips[1].K - &strips[0].K)) > 1e-3 * max_abs(&strips[0].K));
    }

    /// Strips of different heights are not translates: each computes its own.
    #[test]
    fn bem_regions_of_different_shape_compute_their_own_matrices() {
        let model = strips(4.0, 6.0);
        let blocks = bem_blocks(&model.bem).unwrap();
        assert_eq!(blocks.iter().map(|b| b.copy_of).collect::<Vec<_>>(), [None, None]);
        assert!(!model.bem[1].mesh.is_translate_of(&model.bem[0].mesh));
    }
}
