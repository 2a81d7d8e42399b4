//! Block elimination for coupled K*: a matrix whose unsymmetric part sits
//! on a few DOFs (the BEM regions' application points) around a large
//! symmetric positive definite part (the PD nodes outside them). It is
//! faer's general solver: `new_solver(Backend::Faer, MatrixKind::General)`.
//!
//! The DOFs split into `p`, those whose row equals their column (every PD
//! node not held by a BEM region: its entries are bond stiffnesses and its
//! lumped mass; equal to round-off, `SYMMETRIC_TO`), and `b`, the rest.
//! With that order
//!
//! `K* = [A B; Bᵀ D]`, `A` SPD and sparse, `D` dense (the BEM blocks),
//!
//! because a `p` row equals its column, the lower-left block is `Bᵀ`.
//! faer factors `A = Pᵀ L Lᵀ P` (sparse supernodal Cholesky), forms
//! `W = L⁻¹ P B` and the Schur complement `S = D − Bᵀ A⁻¹ B = D − Wᵀ W`,
//! dense, and factors S region by region: one dense LU per BEM region's
//! DOFs off the interface and one of the interface DOFs
//! (`linsolve::regions`). Then
//!
//! `K* = [Pᵀ L 0; Wᵀ I] [I 0; 0 S] [Lᵀ P W; 0 I]`,
//!
//! and a solve is
//!
//! `z_p = L⁻¹ P b_p`, `x_b = S⁻¹ (b_b − Wᵀ z_p)`,
//! `x_p = Pᵀ L⁻ᵀ (z_p − W x_b)`:
//!
//! one forward and one backward sweep over L, two products with W and the
//! dense LU solves, where the sparse LU of the whole K* reads a factor 5×
//! the size of UMFPACK's (faer's LU bounds its fill by the pattern of
//! K*ᵀK*, whose dense BEM rows fill it). Only the columns of B that hold
//! entries (the bonds from `p` nodes to the interface nodes) enter W; a
//! column of W is a forward solve from a few nonzeros, which reaches only
//! the supernodes on their paths to the root of L's elimination tree, so
//! W is sparse and is held by supernodes (`linsolve::panels`: on the
//! notched plate 0.39M entries against the 2.2M of a dense `n_p × n_F`,
//! and 0.58M in L).
//!
//! The low-rank layer corrects between two halves of the solve
//! ([`LinearSolver::supports_split`], [`super::lowrank`]), split inside
//! S's own elimination (`linsolve::regions`): `S = S_L S_U`, `S_L = [D_II
//! 0; D_FI S_F]`, `S_U = [I W_I; 0 I]` over the regions' DOFs I and the
//! interface F, and `K* = L̂ Û`,
//!
//! `L̂ = [Pᵀ L 0; Wᵀ S_L]`, `Û = [Lᵀ P W; 0 S_U]`
//!
//! (forward: `z_p`, then `S_L⁻¹ (b_b − Wᵀ z_p)`; backward: `S_U⁻¹` of
//! that, then `x_p`). A broken bond's columns `L̂⁻¹ u = [q_p; S_L⁻¹ t_b]`
//! and `Û⁻ᵀ u = [q_p; S_U⁻ᵀ t_b]`, `q_p = L⁻¹ P u_p`, `t_b = u_b − Wᵀ q_p`,
//! are a sparse forward solve and the panels of W it reaches; t_b is
//! nonzero on the interface alone (where bonds reach), so both parts on
//! b are too: `S_F⁻¹ t_F` and `t_F`, where with the split after all of
//! `S⁻¹` the first was `S⁻¹ t_b`, full on every region's DOFs (on
//! Kalthoff–Winkler BEM-PD at 2 mm 1461 entries a column, read by every
//! later solve, against 206).
//!
//! [`FaerSchur`] can take this path when `b` is non-empty and small (at
//! most [`MAX_BLOCK`] DOFs and a third of the matrix, no dense LU of more
//! than [`MAX_DENSE`]), A factors, and a
//! probe solve's componentwise backward error is below [`PROBE_LIMIT`];
//! otherwise it is faer's sparse LU ([`super::faer::FaerLu`]) and says so
//! in its name. Where both apply, the first factorization of a pattern
//! makes both and keeps the one whose solve is faster: the block path on
//! the BEM-PD benchmarks (notched plate 0.78 against 3.9 ms,
//! Kalthoff–Winkler at 2 mm 0.84 against 3.1 ms, at 1.25 mm 6.7 against
//! 14.0 ms) and on the collocation cantilevers over 300 DOFs (0.020
//! against 0.026 ms on `collocation_dx1.5`, 0.038 against 0.047 ms on
//! `collocation_dx1`; PERFORMANCE.md §2). The race is skipped, and the
//! block path taken, when a block solve reads at most
//! [`SURE_BYTES_RATIO`] times the bytes of K* itself: every LU of K* holds
//! at least K*'s entries, and faer's held 8–11 times them on the BEM-PD
//! benchmarks, whose block solves read 1.6–1.9 times K*'s bytes. The
//! race's sparse LU cost 0.3 s of a 7 s run there.
//! A matrix of at most [`dense::MAX_N`] DOFs is factored dense instead
//! ([`FaerDense`]), where that is accurate.

#![allow(non_snake_case)]

use faer::Mat;
use sprs::CsMat;

use super::dense::{self, FaerDense};
use super::faer::{FaerCholesky, FaerLu};
use super::panels::RowPanels;
use super::regions::RegionElimination;
use super::{LinearSolver, SolverStats, SparseColumns};
use crate::error::Error;

/// Largest dense LU (a region's, or the interface's: `linsolve::regions`):
/// it takes `(2/3) n³` flops (0.1 s at 1240; 2 s at 3000) and `8 n²`
/// bytes, read by every solve.
pub const MAX_DENSE: usize = 2500;

/// Most unsymmetric DOFs: their block D is held dense (`8 n²` bytes, 290 MB
/// at this bound).
pub const MAX_BLOCK: usize = 6000;

/// The block path is taken without timing the sparse LU against it when
/// its solve reads at most this many times the 12 bytes per entry (value
/// and index) of K* (module doc): no LU of K* holds fewer entries than K*
/// (the pattern of `P K*` lies in that of `L + U`), so even at that least
/// fill its solve would need twice the block solve's speed per byte to
/// win; faer's LU, bounded by the pattern of `K*ᵀ K*`, held 8–11 times
/// K*'s entries on the BEM-PD benchmarks (PERFORMANCE.md §2).
pub const SURE_BYTES_RATIO: f64 = 2.0;

/// Largest componentwise backward error of the probe solve (as faer's LU's
/// refinement threshold): above it the sparse LU is used instead.
pub const PROBE_LIMIT: f64 = 1e-11;

/// Where each entry of K* goes (12 bytes: one per entry of K*, whose dense
/// BEM blocks make it 1.5–2M entries on the BEM-PD plates).
#[derive(Clone, Copy)]
enum Slot {
    /// Position in A's values.
    A(u32),
    /// Position in B's values.
    B(u32),
    /// (row, column) of D.
    D(u32, u32),
    /// The lower-left block (Bᵀ): not stored.
    Skip,
}

/// The partition of one pattern and the blocks' storage.
struct Blocks {
    /// `p` and `b` DOFs in increasing order.
    p: Vec<usize>,
    b: Vec<usize>,
    /// Where each stored entry of K* goes.
    slots: Vec<Slot>,
    A: CsMat<f64>,
    /// `B`, n_p × n_b (CSC), and its columns that hold entries.
    B: CsMat<f64>,
    b_cols: Vec<usize>,
    /// `D` (n_b × n_b) and `S_FF = D_FF − Bᵀ A⁻¹ B` on B's columns with
    /// entries (the interface DOFs F, in the order of `b_cols`).
    D: Mat<f64>,
    S_ff: Mat<f64>,
    /// `S⁻¹`, region by region ([`super::regions`]).
    elim: RegionElimination,
    /// Each DOF's index among the p or the b DOFs.
    local: Vec<usize>,
    /// `W = L⁻¹ P B` on B's columns with entries (by supernodes).
    w: RowPanels,
    /// Scratch: the p and b parts of a right-hand side, one value per
    /// interface DOF, and a zeroed p vector.
    xp: Vec<f64>,
    xb: Mat<f64>,
    xf: Vec<f64>,
    zp: Vec<f64>,
}

/// Difference, relative to the column's largest entry, below which a row
/// and a column count as equal. A PD row agrees with its column to the
/// round-off of the bond sums, not bit for bit: the x–y entries of a
/// node's own block cancel to ~1e-7 against bond entries of ~1e8 and keep
/// different round-off. Taking one for the other perturbs K* by that much,
/// which the probe solve's backward error covers.
const SYMMETRIC_TO: f64 = 1e-13;

/// Where each stored entry's transpose sits in the values of one pattern
/// (`u32::MAX` where the pattern has none), and each row's count: made
/// once per pattern, so that [`SymmetryMap::symmetric_dofs`] of a
/// refactorization (every few steps with breaks) compares values in
/// place instead of transposing the matrix (12 ms on the notched plate's
/// K* of 1.0M entries).
struct SymmetryMap {
    indptr: Vec<usize>,
    /// The pattern's row indices (as u32: half the memory of a copy).
    indices: Vec<u32>,
    transpose: Vec<u32>,
    row_count: Vec<usize>,
}

impl SymmetryMap {
    fn new(a: &CsMat<f64>) -> Self {
        let (ptr, idx) = (a.indptr().raw_storage().to_vec(), a.indices());
        assert!(idx.len() < u32::MAX as usize, "K* has fewer than 2³² entries");
        let n = a.rows();
        // the entries by rows (column and position, columns increasing): a
        // counting sort
        let mut row_ptr = vec![0usize; n + 1];
        for &i in idx {
            row_ptr[i + 1] += 1;
        }
        for i in 0..n {
            row_ptr[i + 1] += row_ptr[i];
        }
        let mut next = row_ptr[..n].to_vec();
        let (mut row_col, mut row_pos) = (vec![0u32; idx.len()], vec![0u32; idx.len()]);
        for j in 0..a.cols() {
            for (k, &i) in idx.iter().enumerate().take(ptr[j + 1]).skip(ptr[j]) {
                row_col[next[i]] = j as u32;
                row_pos[next[i]] = k as u32;
                next[i] += 1;
            }
        }
        // the transpose of entry (i, j) is row j of column i: one merge of
        // column i's rows with row i's columns (both increasing) per i,
        // where a binary search per entry missed the cache on the dense
        // BEM blocks (22 ms a map on Kalthoff–Winkler BEM-PD at 2 mm)
        let mut transpose = vec![u32::MAX; idx.len()];
        for i in 0..n {
            let (mut p, end) = (ptr[i], ptr[i + 1]);
            for t in row_ptr[i]..row_ptr[i + 1] {
                let j = row_col[t] as usize;
                while p < end && idx[p] < j {
                    p += 1;
                }
                if p < end && idx[p] == j {
                    transpose[row_pos[t] as usize] = p as u32;
                }
            }
        }
        Self {
            indptr: ptr,
            indices: idx.iter().map(|&i| i as u32).collect(),
            transpose,
            row_count: (0..n).map(|i| row_ptr[i + 1] - row_ptr[i]).collect(),
        }
    }

    fn is_for(&self, a: &CsMat<f64>) -> bool {
        a.indptr().raw_storage() == &self.indptr[..]
            && a.indices().len() == self.indices.len()
            && a.indices().iter().zip(&self.indices).all(|(&i, &j)| i == j as usize)
    }

    /// True for each DOF whose row of `a` equals its column (to
    /// [`SYMMETRIC_TO`] of the column's largest entry): the same entries
    /// (every one of the column's has its transpose, and the row holds no
    /// more) and the same values.
    fn symmetric_dofs(&self, a: &CsMat<f64>) -> Vec<bool> {
        let (ptr, v) = (&self.indptr, a.data());
        (0..a.cols())
            .map(|j| {
                let col = ptr[j]..ptr[j + 1];
                let big = v[col.clone()].iter().fold(0.0f64, |m, x| m.max(x.abs()));
                self.row_count[j] == col.len()
                    && col.into_iter().all(|k| {
                        let t = self.transpose[k];
                        t != u32::MAX && (v[k] - v[t as usize]).abs() <= SYMMETRIC_TO * big
                    })
            })
            .collect()
    }
}

impl Blocks {
    /// The partition of `a` by [`SymmetryMap::symmetric_dofs`] and the blocks' patterns.
    fn new(a: &CsMat<f64>, sym: &[bool]) -> Self {
        let n = a.rows();
        let (mut p, mut b, mut local) = (Vec::new(), Vec::new(), vec![0; n]);
        for (j, &s) in sym.iter().enumerate() {
            local[j] = if s { p.len() } else { b.len() };
            if s {
                p.push(j)
            } else {
                b.push(j)
            }
        }
        let (np, nb) = (p.len(), b.len());
        // patterns of A and B by columns, in increasing row order
        let (mut a_ptr, mut a_idx, mut b_ptr, mut b_idx) = (vec![0], Vec::new(), vec![0; nb + 1], Vec::new());
        let mut b_entries: Vec<Vec<usize>> = vec![Vec::new(); nb];
        // (positions and D's indices fit the slots' u32: the block path
        // holds at most MAX_BLOCK DOFs in D, and A's entries are K*'s)
        debug_assert!(a.nnz() <= u32::MAX as usize);
        let mut slots = Vec::with_capacity(a.nnz());
        for (j, col) in a.outer_iterator().enumerate() {
            for (i, _) in col.iter() {
                let q = slots.len();
                slots.push(match (sym[i], sym[j]) {
                    (true, true) => {
                        a_idx.push(local[i]);
                        Slot::A((a_idx.len() - 1) as u32)
                    }
                    (true, false) => {
                        b_entries[local[j]].push(q);
                        b_idx.push(local[i]);
                        Slot::B(0) // numbered below, by B's columns
                    }
                    (false, false) => Slot::D(local[i] as u32, local[j] as u32),
                    (false, true) => Slot::Skip,
                });
            }
            if sym[j] {
                a_ptr.push(a_idx.len());
            }
        }
        // B's entries arrive in A's column order, which is B's column order
        // too (b is increasing): number them so
        let mut next = 0;
        for (c, entries) in b_entries.iter().enumerate() {
            for &q in entries {
                slots[q] = Slot::B(next as u32);
                next += 1;
            }
            b_ptr[c + 1] = next;
        }
        let b_cols: Vec<usize> = (0..nb).filter(|&c| b_ptr[c + 1] > b_ptr[c]).collect();
        let d_pattern = slots.iter().filter_map(|s| match *s {
            Slot::D(i, j) => Some((i as usize, j as usize)),
            _ => None,
        });
        let elim = RegionElimination::new(nb, &b_cols, d_pattern);
        let xf = vec![0.0; b_cols.len()];
        Self {
            A: CsMat::new_csc((np, np), a_ptr, a_idx.clone(), vec![0.0; a_idx.len()]),
            B: CsMat::new_csc((np, nb), b_ptr, b_idx.clone(), vec![0.0; b_idx.len()]),
            S_ff: Mat::zeros(b_cols.len(), b_cols.len()),
            b_cols,
            D: Mat::zeros(nb, nb),
            elim,
            xf,
            local,
            w: RowPanels::default(),
            xp: vec![0.0; np],
            xb: Mat::zeros(nb, 1),
            zp: vec![0.0; np],
            p,
            b,
            slots,
        }
    }
}

/// The shortest of three timed runs of `solve` on copies of `probe` (in
/// `x`), s.
fn fastest_of_three(
    probe: &[f64],
    x: &mut [f64],
    mut solve: impl FnMut(&mut [f64]) -> Result<(), Error>,
) -> Result<f64, Error> {
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        x.copy_from_slice(probe);
        let t = std::time::Instant::now();
        solve(x)?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok(best)
}

/// faer's Cholesky of the symmetric part with a dense Schur complement
/// for the rest (module doc), or faer's sparse LU where that does not
/// apply.
#[derive(Default)]
pub struct FaerSchur {
    /// The symmetric DOFs of the analysed matrix.
    partition: Vec<bool>,
    /// The transposes of the analysed pattern's entries.
    symmetry: Option<SymmetryMap>,
    blocks: Option<Blocks>,
    chol: FaerCholesky,
    /// The sparse LU, when it is the one in use.
    lu: Option<FaerLu>,
    /// The path chosen for this partition (None: not yet raced).
    chose_blocks: Option<bool>,
    /// Time spent on the block path before the LU was chosen, s (kept in
    /// the counters of the LU).
    blocks_s: f64,
    /// Take the block path wherever it applies, without the race (tests).
    no_race: bool,
    /// In place of [`SURE_BYTES_RATIO`] (tests).
    sure_ratio: Option<f64>,
    /// True once the race has been run.
    raced: bool,
    factored: bool,
    stats: SolverStats,
    /// The dense LU of the whole matrix, when it is the one in use (small
    /// matrices, [`dense::MAX_N`]).
    dense: Option<FaerDense>,
    /// Not to try the dense LU (its probe was not accurate on this matrix,
    /// or a test wants the other paths).
    skip_dense: bool,
    /// The solves are not timed ([`LinearSolver::time_solves`]; the dense
    /// LU's, the one that skips its clock reads).
    untimed_solves: bool,
}

impl FaerSchur {
    /// A solver that takes the dense LU of a small matrix, else the block
    /// path wherever it applies and is accurate, without timing it against
    /// the sparse LU: for a matrix solved with a few times only.
    pub fn without_race() -> Self {
        Self {
            no_race: true,
            ..Self::default()
        }
    }

    /// [`without_race`](Self::without_race), and not the dense LU either
    /// (tests and benchmarks of the block path).
    pub fn blocks_where_they_apply() -> Self {
        Self {
            skip_dense: true,
            ..Self::without_race()
        }
    }

    /// True when the block elimination is in use (else faer's LU).
    pub fn uses_blocks(&self) -> bool {
        self.blocks.is_some()
    }

    /// [`SymmetryMap::symmetric_dofs`], with the map of `a`'s pattern (made
    /// when the pattern is new).
    fn symmetric_dofs(&mut self, a: &CsMat<f64>) -> Vec<bool> {
        if !self.symmetry.as_ref().is_some_and(|m| m.is_for(a)) {
            self.symmetry = Some(SymmetryMap::new(a));
        }
        self.symmetry.as_ref().expect("made above").symmetric_dofs(a)
    }

    fn use_lu(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        self.blocks = None;
        let lu = self.lu.get_or_insert_with(FaerLu::default);
        lu.factorize(a)?;
        self.factored = true;
        Ok(())
    }

    /// Fills the blocks from `a`, factors A and S; false when A is not
    /// positive definite or S is singular.
    fn factor_blocks(&mut self, a: &CsMat<f64>) -> Result<bool, Error> {
        let bl = self.blocks.as_mut().expect("partitioned");
        bl.D.fill(0.0);
        {
            let Blocks { slots, A, B, D, .. } = &mut *bl;
            let (a_vals, b_vals) = (A.data_mut(), B.data_mut());
            for (slot, &v) in slots.iter().zip(a.data()) {
                match *slot {
                    Slot::A(k) => a_vals[k as usize] = v,
                    Slot::B(k) => b_vals[k as usize] = v,
                    Slot::D(i, j) => D[(i as usize, j as usize)] = v,
                    Slot::Skip => {}
                }
            }
        }
        if self.chol.factorize(&bl.A).is_err() {
            return Ok(false);
        }
        // W = L⁻¹ P B over the columns of B that hold entries (a sparse
        // forward solve each), and S_FF = D_FF − Bᵀ A⁻¹ B = D_FF − Wᵀ W
        for (q, &c) in bl.b_cols.iter().enumerate() {
            for (r, &rr) in bl.b_cols.iter().enumerate() {
                bl.S_ff[(r, q)] = bl.D[(rr, c)];
            }
        }
        let columns: Vec<Vec<(usize, f64)>> = bl
            .b_cols
            .iter()
            .map(|&c| {
                bl.B.outer_view(c)
                    .expect("column")
                    .iter()
                    .map(|(i, &v)| (i, v))
                    .collect()
            })
            .collect();
        bl.w = self.chol.forward_panels(&columns)?;
        bl.w.gram_sub(bl.S_ff.as_mut());
        let ok = bl.elim.factor(bl.D.as_ref(), bl.S_ff.as_ref());
        let l_nnz = self.chol.stats().factor_nnz.unwrap_or(0);
        self.stats.factor_nnz = Some(l_nnz + bl.elim.factor_nnz() + bl.w.nnz());
        // L and W twice (forward and backward), the dense LUs once
        self.stats.solve_bytes = Some(16 * (l_nnz + bl.w.nnz()) + 8 * bl.elim.factor_nnz());
        Ok(ok)
    }

    /// `ncols` right-hand sides (column-major) by the block elimination:
    /// the two halves of the split (module doc) for each.
    fn solve_blocks(&mut self, rhs: &mut [f64], ncols: usize) -> Result<(), Error> {
        let n = rhs.len() / ncols;
        for col in rhs.chunks_mut(n) {
            self.forward_blocks(col)?;
            self.backward_blocks(col)?;
        }
        Ok(())
    }

    /// `rhs ← L̂⁻¹ rhs`: `z_p = L⁻¹ P b_p`, `z_b = S_L⁻¹ (b_b − Wᵀ z_p)`,
    /// stored as `[z_p; z_b]` (z_p in the order of L).
    fn forward_blocks(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        let bl = self.blocks.as_mut().expect("partitioned");
        let np = bl.p.len();
        for (x, &g) in bl.xp.iter_mut().zip(&bl.p) {
            *x = rhs[g];
        }
        self.chol.forward_in_place(&mut bl.xp)?;
        let mut xb = bl.xb.as_mut().col_mut(0);
        for (k, &g) in bl.b.iter().enumerate() {
            xb[k] = rhs[g];
        }
        bl.xf.fill(0.0);
        bl.w.tr_mul_sub(&bl.xp, &mut bl.xf);
        for (&k, &t) in bl.b_cols.iter().zip(&bl.xf) {
            xb[k] += t;
        }
        bl.elim.solve_lower(bl.xb.as_mut().subcols_mut(0, 1));
        rhs[..np].copy_from_slice(&bl.xp);
        for (r, &x) in rhs[np..].iter_mut().zip(bl.xb.col(0).iter()) {
            *r = x;
        }
        Ok(())
    }

    /// `rhs ← Û⁻¹ rhs` for `rhs = [z_p; z_b]`: `x_b = S_U⁻¹ z_b`,
    /// `x_p = Pᵀ L⁻ᵀ (z_p − W x_b)`, in the DOFs' order.
    fn backward_blocks(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        let bl = self.blocks.as_mut().expect("partitioned");
        let np = bl.p.len();
        bl.xp.copy_from_slice(&rhs[..np]);
        let zb = &rhs[np..];
        for (x, &k) in bl.xf.iter_mut().zip(&bl.b_cols) {
            *x = zb[k];
        }
        // (W reads x_b on F, where S_U⁻¹ leaves z_b as it is)
        bl.w.mul_sub(&bl.xf, &mut bl.xp);
        self.chol.backward_in_place(&mut bl.xp)?;
        let mut xb = bl.xb.as_mut().col_mut(0);
        for (k, x) in zb.iter().enumerate() {
            xb[k] = *x;
        }
        bl.elim.solve_upper(bl.xb.as_mut().subcols_mut(0, 1));
        let xb = bl.xb.as_ref().col(0);
        for (x, &g) in bl.xp.iter().zip(&bl.p) {
            rhs[g] = *x;
        }
        for (k, &g) in bl.b.iter().enumerate() {
            rhs[g] = xb[k];
        }
        Ok(())
    }

    /// Analyses `a` with its symmetric DOFs `partition` (from
    /// [`SymmetryMap::symmetric_dofs`]): the blocks and the Cholesky symbolic of A, or
    /// the sparse LU's where the block path does not apply.
    fn analyze_partition(&mut self, a: &CsMat<f64>, partition: Vec<bool>) -> Result<(), Error> {
        let t0 = std::time::Instant::now();
        self.partition = partition;
        self.chose_blocks = None;
        self.factored = false;
        let nb = self.partition.iter().filter(|&&s| !s).count();
        let bl = (nb > 0 && nb <= MAX_BLOCK && 3 * nb <= a.rows())
            .then(|| Blocks::new(a, &self.partition))
            .filter(|bl| bl.elim.largest_dense() <= MAX_DENSE);
        let Some(bl) = bl else {
            self.blocks = None;
            self.chose_blocks = Some(false);
            let r = self.lu.get_or_insert_with(FaerLu::default).analyze(a);
            self.sync();
            return r;
        };
        self.chol = FaerCholesky::supernodal();
        self.chol.analyze(&bl.A)?;
        self.stats.factor_nnz = None;
        self.stats.solve_bytes = None;
        self.blocks = Some(bl);
        self.stats.symbolic_analyses += 1;
        self.stats.analyze_s += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// The counters of the solver in use.
    /// The dense LU of a small matrix, made where there is none yet.
    fn dense_lu(&mut self) -> &mut FaerDense {
        let on = !self.untimed_solves;
        let d = self.dense.get_or_insert_with(FaerDense::default);
        d.time_solves(on);
        d
    }

    fn sync(&mut self) {
        if let Some(d) = &self.dense {
            self.stats = d.stats().clone();
        } else if let (None, Some(lu)) = (&self.blocks, &self.lu) {
            let blocks_s = self.blocks_s;
            self.stats = lu.stats().clone();
            self.stats.factor_s += blocks_s;
        }
    }
}

impl LinearSolver for FaerSchur {
    fn name(&self) -> &'static str {
        if self.dense.is_some() {
            "faer-dense"
        } else if self.blocks.is_some() {
            "faer-schur"
        } else {
            "faer-lu"
        }
    }

    fn analyze(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        if a.rows() <= dense::MAX_N && !self.skip_dense {
            let r = self.dense_lu().analyze(a);
            self.sync();
            return r;
        }
        let partition = self.symmetric_dofs(a);
        self.analyze_partition(a, partition)
    }

    /// Factors `a` by the path chosen for its partition. The first time,
    /// both: the block elimination (if its probe solve is accurate) and
    /// the sparse LU, and keeps the one whose solve is faster (the better
    /// of three timed probe solves each): which wins depends on the sizes
    /// of the dense block and of the LU's fill (module doc).
    fn factorize(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        // a small matrix: its dense LU, where that is accurate
        if a.rows() <= dense::MAX_N && !self.skip_dense {
            let d = self.dense_lu();
            let ok = d.factorize(a).is_ok() && d.stats().probe_backward_error <= PROBE_LIMIT;
            self.sync();
            if ok {
                return Ok(());
            }
            self.dense = None;
            self.skip_dense = true;
        }
        // the partition follows the values: analyse again when it moved
        let partition = self.symmetric_dofs(a);
        if partition != self.partition {
            self.analyze_partition(a, partition)?;
        }
        self.factored = false;
        if self.chose_blocks == Some(false) {
            let r = self.use_lu(a);
            self.sync();
            return r;
        }
        let t0 = std::time::Instant::now();
        let probe = super::probe_rhs(a.rows());
        let mut x = probe.clone();
        let mut omega = f64::INFINITY;
        if self.factor_blocks(a)? {
            self.solve_blocks(&mut x, 1)?;
            omega = super::backward_error(a, &x, &probe);
        }
        self.stats.factor_s += t0.elapsed().as_secs_f64();
        // NaN (a failed factorization) counts as too large
        if omega.is_nan() || omega > PROBE_LIMIT {
            self.blocks_s += t0.elapsed().as_secs_f64();
            self.chose_blocks = Some(false);
            self.blocks = None;
            let r = self.use_lu(a);
            self.sync();
            return r;
        }
        let ratio = self.sure_ratio.unwrap_or(SURE_BYTES_RATIO);
        let sure = self
            .stats
            .solve_bytes
            .is_some_and(|b| b as f64 <= ratio * 12.0 * a.nnz() as f64);
        if self.chose_blocks.is_none() && (self.no_race || sure) {
            self.chose_blocks = Some(true);
        }
        if self.chose_blocks.is_none() {
            self.raced = true;
            let blocks_s = fastest_of_three(&probe, &mut x, |x| self.solve_blocks(x, 1))?;
            let lu = self.lu.get_or_insert_with(FaerLu::default);
            let lu_s = match lu.factorize(a) {
                Ok(()) => fastest_of_three(&probe, &mut x, |x| lu.solve_in_place(x))?,
                Err(_) => f64::INFINITY,
            };
            self.chose_blocks = Some(blocks_s <= lu_s);
            if lu_s < blocks_s {
                self.blocks_s += t0.elapsed().as_secs_f64();
                self.blocks = None;
                self.factored = true;
                self.sync();
                return Ok(());
            }
            self.lu = None;
        }
        self.factored = true;
        self.stats.factorizations += 1;
        self.stats.probe_backward_error = self.stats.probe_backward_error.max(omega);
        Ok(())
    }

    fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        self.solve_many_in_place(rhs, 1)
    }

    fn solve_many_in_place(&mut self, rhs: &mut [f64], ncols: usize) -> Result<(), Error> {
        if let Some(d) = &mut self.dense {
            let r = d.solve_many_in_place(rhs, ncols);
            self.sync();
            return r;
        }
        if !super::solve_needed(self.factored, ncols)? {
            return Ok(());
        }
        if self.blocks.is_none() {
            let r = self.lu.as_mut().expect("factored").solve_many_in_place(rhs, ncols);
            self.sync();
            return r;
        }
        let t0 = std::time::Instant::now();
        self.solve_blocks(rhs, ncols)?;
        self.stats.solves += ncols;
        self.stats.solve_s += t0.elapsed().as_secs_f64();
        Ok(())
    }

    fn stats(&self) -> &SolverStats {
        &self.stats
    }

    fn time_solves(&mut self, on: bool) {
        self.untimed_solves = !on;
        if let Some(d) = &mut self.dense {
            d.time_solves(on);
        }
    }

    fn supports_split(&self) -> bool {
        self.dense.is_none() && self.blocks.is_some() && self.factored
    }

    fn split_is_symmetric(&self) -> bool {
        false
    }

    fn forward_in_place(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        if !self.supports_split() {
            return Err(super::no_split(self.name()));
        }
        let t0 = std::time::Instant::now();
        self.forward_blocks(rhs)?;
        self.stats.solve_s += t0.elapsed().as_secs_f64();
        Ok(())
    }

    fn backward_in_place(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        if !self.supports_split() {
            return Err(super::no_split(self.name()));
        }
        let t0 = std::time::Instant::now();
        self.backward_blocks(rhs)?;
        self.stats.solves += 1;
        self.stats.solve_s += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// `p = L̂⁻¹ u = [q_p; S⁻¹ t_b]` and `q = Û⁻ᵀ u = [q_p; t_b]` with
    /// `q_p = L⁻¹ P u_p` (a sparse forward solve) and `t_b = u_b − Wᵀ q_p`
    /// (the panels of W that q_p reaches); the S⁻¹ solves of all of `us`
    /// together.
    fn split_columns(
        &mut self,
        us: &[&[(usize, f64)]],
        p: &mut SparseColumns,
        q: &mut SparseColumns,
    ) -> Result<(), Error> {
        if !self.supports_split() {
            return Err(super::no_split(self.name()));
        }
        let bl = self.blocks.as_mut().expect("partitioned");
        let (np, nb) = (bl.p.len(), bl.b.len());
        let mut t = Mat::<f64>::zeros(nb, us.len());
        let mut qp = Vec::with_capacity(us.len());
        for (j, u) in us.iter().enumerate() {
            let mut up = Vec::with_capacity(u.len());
            for &(d, v) in *u {
                if self.partition[d] {
                    up.push((bl.local[d], v));
                } else {
                    t[(bl.local[d], j)] += v;
                }
            }
            let (mut idx, mut val) = (Vec::new(), Vec::new());
            self.chol.forward_sparse(&up, &mut idx, &mut val)?;
            for (&i, &v) in idx.iter().zip(&val) {
                bl.zp[i] = v;
            }
            bl.xf.fill(0.0);
            bl.w.tr_mul_sub_rows(&bl.zp, &idx, &mut bl.xf);
            for &i in &idx {
                bl.zp[i] = 0.0;
            }
            for (&k, &x) in bl.b_cols.iter().zip(&bl.xf) {
                t[(k, j)] += x;
            }
            qp.push((idx, val));
        }
        // q's b part is S_U⁻ᵀ t_b, p's S_L⁻¹ t_b: on F alone where t_b is
        // (unless a bond reaches a BEM DOF off F, whose region they then
        // fill), and the regions' LUs are skipped
        let mut tq = t.clone();
        bl.elim.solve_upper_transpose(tq.as_mut());
        bl.elim.solve_lower(t.as_mut());
        for (j, (idx, val)) in qp.iter().enumerate() {
            for (cols, b_part) in [(&mut *q, &tq), (&mut *p, &t)] {
                cols.extend(idx, val);
                for (k, &x) in b_part.col(j).iter().enumerate() {
                    if x != 0.0 {
                        cols.push(np + k, x);
                    }
                }
                cols.end_column();
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linsolve::lowrank::tests::{broken, grid_system, rel_diff, rhs, Bonds};
    use crate::linsolve::lowrank::LowRankSolver;

    /// DOFs of the dense block (the first 12 nodes of the grid's bottom rows).
    const NB: usize = 24;

    /// The 15 × 10 grid system of the low-rank tests (`I + Σ k_b w_b w_bᵀ`)
    /// plus a dense unsymmetric block on its first [`NB`] DOFs, as a BEM
    /// region adds to K*; `scale` multiplies the symmetric part (−1 makes
    /// it negative definite).
    /// The symmetric DOFs by transposing the matrix (the definition).
    fn symmetric_dofs_by_transpose(a: &CsMat<f64>) -> Vec<bool> {
        let t = a.transpose_view().to_csc();
        (0..a.cols())
            .map(|j| {
                let (c, r) = (a.outer_view(j).expect("column"), t.outer_view(j).expect("row"));
                let big = c.data().iter().fold(0.0f64, |m, v| m.max(v.abs()));
                c.indices() == r.indices()
                    && c.data()
                        .iter()
                        .zip(r.data())
                        .all(|(x, y)| (x - y).abs() <= SYMMETRIC_TO * big)
            })
            .collect()
    }

    /// The transpose map finds the DOFs the transpose does: on the coupled
    /// matrices (an unsymmetric dense block on a symmetric lattice, and
    /// the regions' version), after bonds broke (same pattern, new values:
    /// the map is reused), and with entries whose transpose the pattern
    /// lacks or holds with another value.
    #[test]
    fn the_transpose_map_finds_the_symmetric_dofs_of_the_transpose() {
        let (_, bonds, assemble) = coupled(1.0);
        let mut intact = vec![true; bonds.len()];
        let a = assemble(&intact);
        let mut solver = FaerSchur::default();
        let got = solver.symmetric_dofs(&a);
        assert_eq!(got, symmetric_dofs_by_transpose(&a));
        assert!(got.contains(&true) && got.contains(&false));
        for b in (0..bonds.len()).step_by(7) {
            intact[b] = false;
        }
        let broken = assemble(&intact);
        assert!(solver.symmetry.as_ref().expect("made").is_for(&broken));
        assert_eq!(solver.symmetric_dofs(&broken), symmetric_dofs_by_transpose(&broken));
        let (_, regions) = coupled_with_regions();
        assert_eq!(solver.symmetric_dofs(&regions), symmetric_dofs_by_transpose(&regions));
        // one entry without its transpose, one whose transpose differs
        let mut tri = sprs::TriMat::new((4, 4));
        for (i, j, v) in [
            (0, 0, 2.0),
            (1, 1, 2.0),
            (2, 2, 2.0),
            (3, 3, 2.0),
            (1, 0, 1.0),
            (0, 1, 1.0),
            (3, 2, 1.0),
        ] {
            tri.add_triplet(i, j, v);
        }
        tri.add_triplet(2, 1, 0.5);
        tri.add_triplet(1, 2, 0.5 + 1e-9);
        let odd: CsMat<f64> = tri.to_csc();
        let want = symmetric_dofs_by_transpose(&odd);
        assert_eq!(want, [true, false, false, false]);
        assert_eq!(solver.symmetric_dofs(&odd), want);
    }

    fn coupled(scale: f64) -> (usize, Bonds, impl Fn(&[bool]) -> CsMat<f64>) {
        let (n, bonds, grid) = grid_system(15, 10, 0.0);
        let assemble = move |intact: &[bool]| {
            let g = grid(intact);
            let mut tri = sprs::TriMat::new((n, n));
            for (j, col) in g.outer_iterator().enumerate() {
                for (i, &v) in col.iter() {
                    tri.add_triplet(i, j, scale * v);
                }
            }
            for i in 0..NB {
                for j in 0..NB {
                    let d = if i == j {
                        4.0
                    } else {
                        0.3 * (1.3 * i as f64 + 0.7 * j as f64).sin()
                    };
                    tri.add_triplet(i, j, d);
                }
            }
            tri.to_csc()
        };
        (n, bonds, assemble)
    }

    fn lu_solve(a: &CsMat<f64>, b: &[f64]) -> Vec<f64> {
        let mut lu = FaerLu::default();
        lu.factorize(a).unwrap();
        let mut x = b.to_vec();
        lu.solve_in_place(&mut x).unwrap();
        x
    }

    /// The block DOFs are found from the values alone, and the block
    /// elimination solves as the sparse LU does: both are backward stable
    /// on this well-conditioned matrix, so they agree to ~1e-15 (1e-12
    /// allowed); one and several right-hand sides alike.
    #[test]
    fn block_elimination_finds_the_dense_block_and_solves_as_the_lu() {
        let (n, bonds, a) = coupled(1.0);
        let a = a(&vec![true; bonds.len()]);
        let mut s = FaerSchur::blocks_where_they_apply();
        s.factorize(&a).unwrap();
        assert!(s.uses_blocks());
        assert_eq!(s.name(), "faer-schur");
        let bl = s.blocks.as_ref().unwrap();
        assert_eq!(bl.b, (0..NB).collect::<Vec<_>>());
        // every block DOF is bonded to a PD node outside the block
        assert_eq!(bl.b_cols.len(), NB);
        let b = rhs(n);
        let mut x = b.clone();
        s.solve_in_place(&mut x).unwrap();
        assert!(
            rel_diff(&x, &lu_solve(&a, &b)) <= 1e-12,
            "{:e}",
            rel_diff(&x, &lu_solve(&a, &b))
        );
        let mut many: Vec<f64> = (0..3).flat_map(|c| b.iter().map(move |v| v * (c + 1) as f64)).collect();
        s.solve_many_in_place(&mut many, 3).unwrap();
        for c in 0..3 {
            let want: Vec<f64> = x.iter().map(|v| v * (c + 1) as f64).collect();
            assert!(rel_diff(&many[c * n..(c + 1) * n], &want) <= 1e-12);
        }
        assert_eq!(s.stats().solves, 4);
        assert_eq!(s.stats().factorizations, 1);
        assert!(s.stats().probe_backward_error < 1e-14);
        // the halves of the split, one after the other, are the solve: the
        // same operations in the same order, so bit for bit
        assert!(s.supports_split() && !s.split_is_symmetric());
        let mut halves = b.clone();
        s.forward_in_place(&mut halves).unwrap();
        s.backward_in_place(&mut halves).unwrap();
        assert_eq!(halves, x);
    }

    /// The race against the sparse LU is run where the block solve reads
    /// more than `SURE_BYTES_RATIO` times K*'s bytes (the coupled test
    /// system: 2.4 times, its PD block's factor being large against its
    /// few entries): the LU is made and timed, and the faster path kept.
    /// With the ratio at this matrix's, the race is skipped and the block
    /// path taken.
    #[test]
    fn the_race_is_skipped_where_the_block_solve_reads_little() {
        let (_, bonds, a) = coupled(1.0);
        let a = a(&vec![true; bonds.len()]);
        let mut raced = FaerSchur {
            skip_dense: true,
            ..FaerSchur::default()
        };
        raced.factorize(&a).unwrap();
        let ratio = raced.stats().solve_bytes.unwrap() as f64 / (12.0 * a.nnz() as f64);
        assert!(ratio > SURE_BYTES_RATIO, "{ratio}");
        assert!(raced.raced);
        assert_eq!(raced.chose_blocks, Some(raced.uses_blocks()));
        assert_eq!(raced.lu.is_some(), !raced.uses_blocks());
        let mut sure = FaerSchur {
            skip_dense: true,
            sure_ratio: Some(ratio * (1.0 + 1e-9)),
            ..FaerSchur::default()
        };
        sure.factorize(&a).unwrap();
        assert!(sure.uses_blocks() && sure.lu.is_none() && !sure.raced);
        assert_eq!(sure.chose_blocks, Some(true));
    }

    const EXTRA: usize = 9;

    /// The coupled system of [`coupled`] with two more dense regions of
    /// [`EXTRA`] DOFs each, appended after the grid and coupled (unsymmetric)
    /// to the first block's DOFs only, as a BEM region's DOFs off the
    /// interface are: not bonded to any PD node.
    fn coupled_with_regions() -> (usize, CsMat<f64>) {
        let (n, bonds, a) = coupled(1.0);
        let a = a(&vec![true; bonds.len()]);
        let m = n + 2 * EXTRA;
        let mut tri = sprs::TriMat::new((m, m));
        for (j, col) in a.outer_iterator().enumerate() {
            for (i, &v) in col.iter() {
                tri.add_triplet(i, j, v);
            }
        }
        for r in 0..2 {
            let base = n + r * EXTRA;
            for i in 0..EXTRA {
                for j in 0..EXTRA {
                    let d = if i == j {
                        5.0
                    } else {
                        0.4 * (0.8 * i as f64 - 1.9 * j as f64).cos()
                    };
                    tri.add_triplet(base + i, base + j, d);
                }
                // border to three of the block's DOFs (different ones per region)
                for k in 0..3 {
                    let f = 3 * r + 5 * k;
                    tri.add_triplet(base + i, f, 0.2 * (i + k + 1) as f64 / EXTRA as f64);
                    tri.add_triplet(f, base + i, -0.15 * (2 * i + k) as f64 / EXTRA as f64);
                }
            }
        }
        (m, tri.to_csc())
    }

    /// Changes `−d u uᵀ` whose u reaches a region's DOFs off the interface
    /// (which no bond of a model does: there `S_L⁻¹ t_b` and `S_U⁻ᵀ t_b`
    /// are on F alone), as well as the interface and the PD block, solve as
    /// a fresh LU of the changed matrix: the split's columns then fill that
    /// region. Tolerance: the fresh solve's round-off on this system
    /// (conditioned ~1e2) grown by the capacitance solve, 1e-10 as in the
    /// other correction tests.
    #[test]
    fn corrections_reaching_a_region_off_the_interface_equal_a_fresh_lu() {
        let (n, a) = coupled_with_regions();
        let off = n - 2 * EXTRA + 4; // a DOF of the first region, off F
        let us: Vec<(Vec<(usize, f64)>, f64)> = vec![
            (vec![(off, 1.0), (off + 1, -0.5)], 0.3),
            (vec![(2, 0.7), (off + 2, 1.0), (NB + 5, -0.4)], 0.2),
            (vec![(NB + 9, 1.0), (NB + 10, -1.0)], 0.1),
        ];
        let mut tri = sprs::TriMat::new((n, n));
        for (j, col) in a.outer_iterator().enumerate() {
            for (i, &v) in col.iter() {
                tri.add_triplet(i, j, v);
            }
        }
        for (u, d) in &us {
            for &(r, vr) in u {
                for &(c, vc) in u {
                    tri.add_triplet(r, c, -d * vr * vc);
                }
            }
        }
        let changed: CsMat<f64> = tri.to_csc();
        let b = rhs(n);
        let want = lu_solve(&changed, &b);
        let mut s = LowRankSolver::new(Box::new(FaerSchur::blocks_where_they_apply()), n, 100);
        s.factorize(&a).unwrap();
        let terms: Vec<(&[(usize, f64)], f64)> = us.iter().map(|(u, d)| (&u[..], *d)).collect();
        s.add_rank_ones(&terms).unwrap();
        assert!(s.uses_split());
        let mut x = b.clone();
        s.solve_in_place(&mut x).unwrap();
        assert!(rel_diff(&x, &want) <= 1e-10, "{:e}", rel_diff(&x, &want));
    }

    /// The block solver finds the appended regions (the DOFs of the block
    /// not bonded to PD nodes) and solves as
    /// the sparse LU: both backward stable on this well-conditioned matrix,
    /// so they agree to ~1e-15 (1e-12 allowed).
    #[test]
    fn regions_off_the_interface_are_eliminated_apart_and_solve_as_the_lu() {
        let (n, a) = coupled_with_regions();
        let mut s = FaerSchur::blocks_where_they_apply();
        s.factorize(&a).unwrap();
        assert!(s.uses_blocks());
        let bl = s.blocks.as_ref().unwrap();
        assert_eq!(bl.b.len(), NB + 2 * EXTRA);
        assert_eq!(bl.b_cols.len(), NB, "the interface: the block DOFs bonded to the grid");
        assert_eq!(bl.elim.regions(), 2);
        let b = rhs(n);
        let want = lu_solve(&a, &b);
        let mut x = b.clone();
        s.solve_in_place(&mut x).unwrap();
        assert!(rel_diff(&x, &want) <= 1e-12, "{:e}", rel_diff(&x, &want));
        let mut two: Vec<f64> = b.iter().chain(&b).copied().collect();
        s.solve_many_in_place(&mut two, 2).unwrap();
        assert!(rel_diff(&two[n..], &want) <= 1e-12);
        assert!(s.stats().probe_backward_error < 1e-14);
    }

    /// Broken bonds on top of the block factorization (Woodbury columns,
    /// then a refactor of the changed matrix): the solves equal a fresh LU
    /// of the changed matrix to 1e-10, the bound of the low-rank tests, for
    /// k = 1, 10 and 100 breaks, among them bonds of the block's nodes.
    #[test]
    fn corrections_of_the_block_factorization_equal_a_fresh_lu() {
        let (n, bonds, a) = coupled(1.0);
        let b = rhs(n);
        for k in [1, 10, 100] {
            let mut intact = vec![true; bonds.len()];
            let mut s = LowRankSolver::new(Box::new(FaerSchur::blocks_where_they_apply()), n, 1000);
            s.factorize(&a(&intact)).unwrap();
            let gone = broken(bonds.len(), k);
            let terms: Vec<(&[(usize, f64)], f64)> = gone.iter().map(|&i| (&bonds[i].0[..], bonds[i].1)).collect();
            for &i in &gone {
                intact[i] = false;
            }
            if k == 100 {
                assert!(gone.iter().any(|&i| bonds[i].0.iter().any(|&(d, _)| d < NB)));
            }
            s.add_rank_ones(&terms).unwrap();
            assert!(s.uses_split(), "the block path splits its solves");
            let changed = a(&intact);
            let want = lu_solve(&changed, &b);
            let mut x = b.clone();
            s.solve_in_place(&mut x).unwrap();
            assert!(rel_diff(&x, &want) <= 1e-10, "k = {k}: {:e}", rel_diff(&x, &want));
            s.factorize(&changed).unwrap();
            let mut x = b.clone();
            s.solve_in_place(&mut x).unwrap();
            assert!(
                rel_diff(&x, &want) <= 1e-10,
                "k = {k}, refactored: {:e}",
                rel_diff(&x, &want)
            );
            assert_eq!(s.name(), "faer-schur");
        }
    }

    /// Where the symmetric part is not positive definite the Cholesky fails
    /// and the sparse LU takes over; where nearly every DOF is unsymmetric
    /// (no small block) the LU is used from the start.
    #[test]
    fn without_an_spd_part_or_a_small_block_the_lu_solves() {
        let (n, bonds, a) = coupled(-1.0);
        let a = a(&vec![true; bonds.len()]);
        let b = rhs(n);
        let mut s = FaerSchur::blocks_where_they_apply();
        s.factorize(&a).unwrap();
        assert!(!s.uses_blocks());
        assert_eq!(s.name(), "faer-lu");
        let mut x = b.clone();
        s.solve_in_place(&mut x).unwrap();
        assert!(rel_diff(&x, &lu_solve(&a, &b)) <= 1e-14);
        let (n, bonds, skewed) = grid_system(15, 10, 0.1);
        let skewed = skewed(&vec![true; bonds.len()]);
        let mut s = FaerSchur::blocks_where_they_apply();
        s.factorize(&skewed).unwrap();
        assert!(!s.uses_blocks());
        let b = rhs(n);
        let mut x = b.clone();
        s.solve_in_place(&mut x).unwrap();
        assert!(rel_diff(&x, &lu_solve(&skewed, &b)) <= 1e-14);
    }
}
