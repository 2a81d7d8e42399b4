//! [`Rows`]: the fixed matrices of the time loop (M, and the BEM part of K
//! of a coupled model) laid out for their products.

use std::sync::Mutex;

use faer::Mat;
use sprs::CsMat;

/// A copy of a matrix's nonzero entries for the products of the time loop
/// with matrices that do not change: M, and the BEM part of K of a coupled
/// model.
///
/// The entries go two ways:
/// - **dense blocks** (the BEM regions' blocks, given by their DOFs,
///   [`Rows::with_dense_blocks`]): column-major dense matrices of the
///   columns that are dense (`SPARSE_COLUMN`: the BEM part of K's
///   columns of internal points hold one entry each and go to the rows),
///   multiplied by our own matrix–vector product, 8 bytes read per entry;
/// - **the rest** by rows (CSR, 32-bit column indices, 12 bytes per
///   entry): the product gathers each row into four accumulators and writes
///   y once per row, where a CSC product scatters into y; and it skips the
///   entries the shared pattern holds as zeros (M's off-diagonal PD
///   entries, the BEM part's PD bond entries). On Kalthoff–Winkler BEM-PD's
///   M (2 mm, 1.03e6 stored entries) the gather alone, with the zeros kept,
///   took 0.96 ms against the CSC product's 1.81.
///
/// Both products stream their matrix from memory in the time loop (M and
/// the BEM part of K of the notched plate BEM-PD were 6 MB each with the
/// BEM part's blocks square, with the factors of K* beside them).
/// [`Rows::mul_acc2`] multiplies two vectors in one pass over the entries
/// (the damping matrix's two products of a step, `integrate`).
#[derive(Debug, Clone)]
pub struct Rows {
    ptr: Vec<usize>,
    /// The rows that hold entries (a coupled model's BEM rows are all in
    /// dense blocks: the products skip them).
    active: Vec<u32>,
    /// The active rows of one entry (a lumped mass's), each with its
    /// entry's position, and the other active rows: `mul_acc_rows` takes
    /// the former without a row's set-up (36 instructions a row before).
    single: Vec<(u32, u32)>,
    multi: Vec<u32>,
    col: Vec<u32>,
    val: Vec<f64>,
    dense: Vec<DenseBlock>,
}

/// The DOFs of one region a dense block serves, in the block's order, and
/// their signs (None: all +1): all of them for the block's rows, and those
/// of its dense columns ([`dense_columns`]) for the columns.
#[derive(Debug, Clone)]
struct Instance {
    rows: Vec<u32>,
    signs: Option<Vec<f64>>,
    cols: Vec<u32>,
    col_signs: Option<Vec<f64>>,
}

impl Instance {
    /// The region's DOFs `rows` in the block's order with their signs, and
    /// the positions among them of the block's dense columns.
    fn new(rows: Vec<u32>, signs: Option<Vec<f64>>, dense_cols: &[usize]) -> Self {
        let cols = dense_cols.iter().map(|&k| rows[k]).collect();
        let col_signs = signs.as_ref().map(|s| dense_cols.iter().map(|&k| s[k]).collect());
        Self {
            rows,
            signs,
            cols,
            col_signs,
        }
    }
}

/// A block's columns with at most `m / SPARSE_COLUMN` nonzero entries
/// (m its order) are held by rows instead of in the block, which keeps its
/// other columns (`m × c`): held dense, such a column costs a product 8 m
/// bytes, by rows 12 bytes an entry. The BEM part of K has them on every
/// BEM region's internal points, whose columns hold the identity alone
/// (`K̄_i = H_i − G_ip K̄_b`, `bem::condense`: `H_i`'s columns of internal
/// points are the identity's, `K̄_b`'s are zero): 324 of the 556 columns of
/// Kalthoff–Winkler's outer regions at 2 mm (2.5 MB of the 3.6 MB of its
/// blocks). M's blocks are dense in every column.
const SPARSE_COLUMN: usize = 8;

/// The positions of `mat`'s columns that stay in its dense block (more than
/// `m / SPARSE_COLUMN` nonzero entries), increasing.
fn dense_columns(mat: &Mat<f64>) -> Vec<usize> {
    let m = mat.nrows();
    (0..mat.ncols())
        .filter(|&l| mat.col(l).iter().filter(|v| **v != 0.0).count() > m / SPARSE_COLUMN)
        .collect()
}

/// One dense block and the DOFs it sits on: those of its region and of
/// every region congruent with it ([`DenseCopy`]), which the block's
/// matrix serves as well.
#[derive(Debug)]
struct DenseBlock {
    /// `m × c`, column-major: the region's m DOFs by its c dense columns.
    mat: Mat<f64>,
    /// The regions the block serves; the first is the block's own.
    instances: Vec<Instance>,
    /// Two columns of m each for x and for the product (two regions, or
    /// two vectors, [`Rows::mul_acc2`], at a time); a lock only so that a
    /// `&Rows` product can use it (never contended: one time loop owns a
    /// system).
    scratch: Mutex<(Vec<f64>, Vec<f64>)>,
}

impl DenseBlock {
    fn new(mat: Mat<f64>, instances: Vec<Instance>) -> Self {
        let m = mat.nrows();
        Self {
            mat,
            instances,
            scratch: Mutex::new((vec![0.0; 2 * m], vec![0.0; 2 * m])),
        }
    }

    /// `xs[..c] = S x[cols]` for an instance (its dense columns' DOFs).
    fn gather(xs: &mut [f64], x: &[f64], inst: &Instance) {
        match &inst.col_signs {
            None => xs.iter_mut().zip(&inst.cols).for_each(|(v, &g)| *v = x[g as usize]),
            Some(s) => xs
                .iter_mut()
                .zip(&inst.cols)
                .zip(s)
                .for_each(|((v, &g), s)| *v = s * x[g as usize]),
        }
    }

    /// The block times two gathered vectors, `[A S_a x_a[cols_a], A S_b
    /// x_b[cols_b]]`, in one pass over the matrix (the halves of `ys`).
    fn mul2_gathered<'s>(
        &self,
        (xs, ys): &'s mut (Vec<f64>, Vec<f64>),
        [(xa, a), (xb, b)]: [(&[f64], &Instance); 2],
    ) -> (&'s [f64], &'s [f64]) {
        let (m, c) = (self.mat.nrows(), self.mat.ncols());
        Self::gather(&mut xs[..c], xa, a);
        Self::gather(&mut xs[m..m + c], xb, b);
        let (x0, x1) = xs.split_at(m);
        let (y0, y1) = ys.split_at_mut(m);
        dense_mul_into(&self.mat, [&x0[..c], &x1[..c]], [&mut *y0, &mut *y1]);
        (y0, y1)
    }

    /// `y[rows] += alpha S ys[..m]` for an instance.
    fn scatter(y: &mut [f64], alpha: f64, ys: &[f64], inst: &Instance) {
        let (dofs, signs) = (&inst.rows, &inst.signs);
        match signs {
            None => dofs.iter().zip(ys).for_each(|(&g, v)| y[g as usize] += alpha * v),
            Some(s) => dofs
                .iter()
                .zip(ys)
                .zip(s)
                .for_each(|((&g, v), s)| y[g as usize] += alpha * (s * v)),
        }
    }
}

impl Clone for DenseBlock {
    fn clone(&self) -> Self {
        Self::new(self.mat.clone(), self.instances.clone())
    }
}

/// A region's dense block that is a copy of an earlier one's up to the
/// order and signs of its DOFs: congruent regions (translates, mirror
/// images) with the same edge conditions. Entry k of the earlier block
/// (`of`) is entry `order[k]` of this one, with sign `signs[k]` (−1 for a
/// displacement component that the reflection flips); the matrices must
/// then agree as `A[order[k], order[l]] = signs[k] signs[l] A_of[k, l]`.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseCopy {
    /// The block copied (an earlier index in the blocks).
    pub of: usize,
    /// Position in this block of each DOF of `of`'s, in `of`'s order.
    pub order: Vec<usize>,
    /// ±1 per DOF of `of`'s.
    pub signs: Vec<f64>,
}

/// How far a copy's block may be from the block it copies, relative to
/// the largest entry, and still be served by it. Assembled apart, the
/// blocks of congruent BEM regions differ by round-off: 5.8e-15 (the
/// notched plate's two strips, each the other turned by 180°) and 4.6e-15
/// (Kalthoff–Winkler's left and right regions, translates) of the largest
/// entry; any real difference (another edge condition) is of order 1e-1.
/// 1e-12 leaves the round-off of larger regions room. (The strips' M
/// blocks, through the RIM's rays, differ by 1e-11 and keep their own:
/// a fracture run's time loop multiplies them only after breaks.)
pub const COPY_TOLERANCE: f64 = 1e-12;

impl Rows {
    /// The nonzero entries of the CSC matrix `a`, by rows.
    pub fn from_csc(a: &CsMat<f64>) -> Self {
        Self::with_dense_blocks(a, &[])
    }

    /// The nonzero entries of `a`, those with row and column in one of
    /// `blocks` (sets of DOFs; an entry in several goes to the first) in
    /// dense blocks, the rest by rows.
    pub fn with_dense_blocks(a: &CsMat<f64>, blocks: &[Vec<usize>]) -> Self {
        Self::with_dense_copies(a, blocks, &vec![Vec::new(); blocks.len()])
    }

    /// [`Rows::with_dense_blocks`], with the blocks that are copies of
    /// earlier ones served by those: one matrix for congruent regions,
    /// multiplied for both in one pass. `copies[b]` lists the candidate
    /// copies of block b ([`DenseCopy`]); the first whose entries are
    /// within [`COPY_TOLERANCE`] of its original's (of the same size, and
    /// of a block that keeps its own matrix) is taken; with none, block b
    /// keeps its own.
    pub fn with_dense_copies(a: &CsMat<f64>, blocks: &[Vec<usize>], copies: &[Vec<DenseCopy>]) -> Self {
        assert_eq!(copies.len(), blocks.len());
        assert!(a.cols() <= u32::MAX as usize);
        let n = a.rows();
        // the first block that holds each DOF, and its place there
        let mut place = vec![(usize::MAX, 0usize); n];
        for (b, dofs) in blocks.iter().enumerate().rev() {
            for (k, &d) in dofs.iter().enumerate() {
                place[d] = (b, k);
            }
        }
        let in_block = |i: usize, j: usize| -> Option<(usize, usize, usize)> {
            blocks.iter().enumerate().find_map(|(b, dofs)| {
                let (pi, pj) = (dofs.iter().position(|&d| d == i)?, dofs.iter().position(|&d| d == j)?);
                Some((b, pi, pj))
            })
        };
        let mut mats: Vec<Mat<f64>> = blocks.iter().map(|d| Mat::zeros(d.len(), d.len())).collect();
        let mut rest: Vec<(usize, usize, f64)> = Vec::new();
        for (j, c) in a.outer_iterator().enumerate() {
            for (i, &v) in c.iter() {
                if v == 0.0 {
                    continue;
                }
                // the common case (both DOFs' first block) without a search
                let hit = match (place[i], place[j]) {
                    ((bi, pi), (bj, pj)) if bi == bj && bi != usize::MAX => Some((bi, pi, pj)),
                    ((bi, _), (bj, _)) if bi != usize::MAX && bj != usize::MAX => in_block(i, j),
                    _ => None,
                };
                match hit {
                    Some((b, pi, pj)) => mats[b][(pi, pj)] = v,
                    None => rest.push((i, j, v)),
                }
            }
        }
        // which blocks serve which: a copy joins its original's instances
        let agrees = |b: usize, c: &DenseCopy, own: &[bool]| -> bool {
            let (m, orig) = (blocks[b].len(), &mats[c.of]);
            let fits = c.of < b
                && own[c.of]
                && blocks[c.of].len() == m
                && c.order.len() == m
                && c.signs.len() == m
                && c.order.iter().all(|&k| k < m);
            if !fits {
                return false;
            }
            let (mut diff, mut largest) = (0.0f64, 0.0f64);
            for l in 0..m {
                for k in 0..m {
                    let v = orig[(k, l)];
                    largest = largest.max(v.abs());
                    diff = diff.max((mats[b][(c.order[k], c.order[l])] - c.signs[k] * c.signs[l] * v).abs());
                }
            }
            diff <= COPY_TOLERANCE * largest
        };
        let mut own = vec![true; blocks.len()];
        let mut served: Vec<Option<&DenseCopy>> = vec![None; blocks.len()];
        for b in 0..blocks.len() {
            served[b] = copies[b].iter().find(|c| agrees(b, c, &own));
            own[b] = served[b].is_none();
        }
        // each held block's dense columns, in its DOFs' order; the entries
        // of the others go to the rows, a copy's with its own values
        let dense_cols: Vec<Vec<usize>> = (0..blocks.len())
            .map(|b| if own[b] { dense_columns(&mats[b]) } else { Vec::new() })
            .collect();
        for (b, mat) in mats.iter().enumerate() {
            let m = blocks[b].len();
            let mut dense_here = vec![false; m];
            match served[b] {
                None => dense_cols[b].iter().for_each(|&k| dense_here[k] = true),
                Some(c) => dense_cols[c.of].iter().for_each(|&k| dense_here[c.order[k]] = true),
            }
            for l in (0..m).filter(|&l| !dense_here[l]) {
                for (k, &v) in mat.col(l).iter().enumerate() {
                    if v != 0.0 {
                        rest.push((blocks[b][k], blocks[b][l], v));
                    }
                }
            }
        }
        // by columns (stable: a column's entries stay in row order), so each
        // row's entries land in column order
        rest.sort_by_key(|&(_, j, _)| j);
        let mut ptr = vec![0usize; n + 1];
        for &(i, _, _) in &rest {
            ptr[i + 1] += 1;
        }
        for i in 0..n {
            ptr[i + 1] += ptr[i];
        }
        let nnz = ptr[n];
        let (mut col, mut val) = (vec![0u32; nnz], vec![0.0; nnz]);
        let mut next = ptr[..n].to_vec();
        for (i, j, v) in rest {
            col[next[i]] = j as u32;
            val[next[i]] = v;
            next[i] += 1;
        }
        let mut dense = Vec::new();
        let mut held = vec![usize::MAX; blocks.len()];
        for (b, mat) in mats.into_iter().enumerate() {
            match served[b] {
                None => {
                    held[b] = dense.len();
                    let cols = &dense_cols[b];
                    let kept = Mat::from_fn(mat.nrows(), cols.len(), |i, q| mat[(i, cols[q])]);
                    let dofs = blocks[b].iter().map(|&d| d as u32).collect();
                    dense.push(DenseBlock::new(kept, vec![Instance::new(dofs, None, cols)]));
                }
                Some(c) => {
                    let dofs = c.order.iter().map(|&k| blocks[b][k] as u32).collect();
                    let signs = c.signs.iter().any(|&s| s != 1.0).then(|| c.signs.clone());
                    let inst = Instance::new(dofs, signs, &dense_cols[c.of]);
                    dense[held[c.of]].instances.push(inst);
                }
            }
        }
        let active: Vec<u32> = (0..n).filter(|&i| ptr[i + 1] > ptr[i]).map(|i| i as u32).collect();
        let one = |i: u32| ptr[i as usize + 1] - ptr[i as usize] == 1;
        let single = active
            .iter()
            .filter(|&&i| one(i))
            .map(|&i| (i, ptr[i as usize] as u32))
            .collect();
        let multi = active.iter().copied().filter(|&i| !one(i)).collect();
        Self {
            ptr,
            active,
            single,
            multi,
            col,
            val,
            dense,
        }
    }

    /// Entries held: the nonzero entries outside the dense blocks and every
    /// entry of each block (`m × c`, once for a block that serves copies).
    pub fn nnz(&self) -> usize {
        let dense: usize = self.dense.iter().map(|d| d.mat.nrows() * d.mat.ncols()).sum();
        self.val.len() + dense
    }

    /// The order of each dense block held, and how many regions it serves.
    pub fn dense_blocks(&self) -> Vec<(usize, usize)> {
        self.dense.iter().map(|d| (d.mat.nrows(), d.instances.len())).collect()
    }

    /// `y += alpha A x`.
    pub fn mul_acc(&self, alpha: f64, x: &[f64], y: &mut [f64]) {
        self.mul_acc_rows(alpha, x, y);
        self.mul_acc_dense(alpha, x, y);
    }

    /// The DOFs the dense blocks sit on (rows and columns), block by block.
    pub fn dense_dofs(&self) -> impl Iterator<Item = usize> + '_ {
        self.dense.iter().flat_map(|d| {
            d.instances
                .iter()
                .flat_map(|inst| inst.rows.iter().map(|&g| g as usize))
        })
    }

    /// `y += alpha A_r x` for the part `A_r` of A held by sparse rows
    /// (everything outside the dense blocks).
    pub fn mul_acc_rows(&self, alpha: f64, x: &[f64], y: &mut [f64]) {
        assert_eq!(y.len() + 1, self.ptr.len());
        for &(i, at) in &self.single {
            // the sum below of one term, from 0 (the same bits)
            y[i as usize] += alpha * (0.0 + self.val[at as usize] * x[self.col[at as usize] as usize]);
        }
        for &i in &self.multi {
            let i = i as usize;
            let yi = &mut y[i];
            let (lo, hi) = (self.ptr[i], self.ptr[i + 1]);
            if hi - lo < 4 {
                // the sum below with no chunk of four, without setting the
                // chunks up (the same terms in the same order from 0, so
                // the same bits)
                let mut t = 0.0;
                for (&c, &v) in self.col[lo..hi].iter().zip(&self.val[lo..hi]) {
                    t += v * x[c as usize];
                }
                *yi += alpha * t;
                continue;
            }
            let (cols, vals) = (self.col[lo..hi].chunks_exact(4), self.val[lo..hi].chunks_exact(4));
            let (rc, rv) = (cols.remainder(), vals.remainder());
            let mut s = [0.0f64; 4];
            for (c, v) in cols.zip(vals) {
                for k in 0..4 {
                    s[k] += v[k] * x[c[k] as usize];
                }
            }
            let mut t = (s[0] + s[1]) + (s[2] + s[3]);
            for (&c, &v) in rc.iter().zip(rv) {
                t += v * x[c as usize];
            }
            *yi += alpha * t;
        }
    }

    /// `y += alpha A_d x` for the dense blocks `A_d` of A alone. A block
    /// that serves two regions multiplies both their parts of x in one
    /// pass over its matrix.
    pub fn mul_acc_dense(&self, alpha: f64, x: &[f64], y: &mut [f64]) {
        for d in &self.dense {
            let (m, c) = (d.mat.nrows(), d.mat.ncols());
            let mut guard = d.scratch.lock().unwrap_or_else(|e| e.into_inner());
            for pair in d.instances.chunks(2) {
                if let [p, q] = pair {
                    let (yp, yq) = d.mul2_gathered(&mut guard, [(x, p), (x, q)]);
                    DenseBlock::scatter(y, alpha, yp, p);
                    DenseBlock::scatter(y, alpha, yq, q);
                    continue;
                }
                let (xs, ys) = &mut *guard;
                DenseBlock::gather(&mut xs[..c], x, &pair[0]);
                dense_mul_into(&d.mat, [&xs[..c]], [&mut ys[..m]]);
                DenseBlock::scatter(y, alpha, &ys[..m], &pair[0]);
            }
        }
    }

    /// `y[0] += alpha A x[0]` and `y[1] += alpha A x[1]`, reading A once.
    /// The rows' part sums each product in the order of [`Rows::mul_acc`]
    /// (the same bits); the dense blocks' in another (round-off).
    pub fn mul_acc2(&self, alpha: f64, x: [&[f64]; 2], y: [&mut [f64]; 2]) {
        let [x0, x1] = x;
        let [y0, y1] = y;
        assert!(y0.len() + 1 == self.ptr.len() && y1.len() == y0.len());
        for &i in &self.active {
            let i = i as usize;
            let (y0i, y1i) = (&mut y0[i], &mut y1[i]);
            let (lo, hi) = (self.ptr[i], self.ptr[i + 1]);
            let (cols, vals) = (self.col[lo..hi].chunks_exact(4), self.val[lo..hi].chunks_exact(4));
            let (rc, rv) = (cols.remainder(), vals.remainder());
            let (mut s, mut r) = ([0.0f64; 4], [0.0f64; 4]);
            for (c, v) in cols.zip(vals) {
                for k in 0..4 {
                    let j = c[k] as usize;
                    s[k] += v[k] * x0[j];
                    r[k] += v[k] * x1[j];
                }
            }
            let (mut t0, mut t1) = ((s[0] + s[1]) + (s[2] + s[3]), (r[0] + r[1]) + (r[2] + r[3]));
            for (&c, &v) in rc.iter().zip(rv) {
                t0 += v * x0[c as usize];
                t1 += v * x1[c as usize];
            }
            *y0i += alpha * t0;
            *y1i += alpha * t1;
        }
        for d in &self.dense {
            let mut guard = d.scratch.lock().unwrap_or_else(|e| e.into_inner());
            for inst in &d.instances {
                let (ya, yb) = d.mul2_gathered(&mut guard, [(x0, inst), (x1, inst)]);
                DenseBlock::scatter(y0, alpha, ya, inst);
                DenseBlock::scatter(y1, alpha, yb, inst);
            }
        }
    }

    /// `y = A x`.
    pub fn mul_into(&self, x: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        self.mul_acc(1.0, x, y);
    }
}

/// `y[k] = A x[k]` for a column-major A (m × c) and `K` vectors (one or
/// two), reading A once: where the CPU has AVX2 and FMA by blocks of rows
/// in fused chains over the columns ([`dense_mul_avx2`]), elsewhere eight
/// columns at a time into each product's partial sums, then the last
/// columns one by one. The two builds sum in different orders (round-off
/// apart, the same product).
///
/// Two vectors: faer's `matmul` with two columns packs A for its kernel
/// and took longer than two matrix–vector products (0.81 against 0.69 ms
/// on a 900 × 900 block, against 0.37 for one); this loop 0.37–0.46 ms.
/// One vector: faer's `matmul` spent 1.7 instructions an entry on the
/// coupled cantilever's mass block (callgrind), this loop 0.9; timed side
/// by side on square blocks (Zen 4), it took 0.68–0.78 of faer's time from
/// 68 to 900 rows and 0.96–1.09 at 1238.
fn dense_mul_into<const K: usize>(a: &Mat<f64>, x: [&[f64]; K], y: [&mut [f64]; K]) {
    #[cfg(target_arch = "x86_64")]
    if crate::cpu::has_avx2_fma() {
        // SAFETY: the CPU has the features the function is compiled for.
        return unsafe { dense_mul_avx2(a, x, y) };
    }
    dense_mul_kernel(a, x, y)
}

/// [`dense_mul_into`] by AVX2 fused multiply-adds: each row of y is the
/// chain `fma(a_i,n−1, x_n−1, … fma(a_i0, x_0, 0))` over the columns in
/// order, taken by blocks of eight four-row vectors of rows (`32 / K` rows
/// for K vectors: eight independent chains, as many as keep the FMA units
/// busy at their latency), every column read once per block. The rows
/// past the last whole block go as one more block of as many vectors as
/// they need, the last one's loads and stores masked. The portable loop
/// sums eight products at a time without fusing them: these bits are the
/// AVX2 build's own (round-off apart, the same product). Half the instructions of that loop under AVX2 on the coupled
/// cantilever's 82-DOF mass block (callgrind: 5.5k → 2.6k a product).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn dense_mul_avx2<const K: usize>(a: &Mat<f64>, x: [&[f64]; K], y: [&mut [f64]; K]) {
    use std::arch::x86_64::*;
    /// Four-row vectors per vector of x in a block: eight chains in all.
    const fn vectors(k: usize) -> usize {
        8 / k
    }
    let (m, n) = (a.nrows(), a.ncols());
    assert!(K > 0 && K <= 2, "one or two vectors");
    assert!(x.iter().all(|x| x.len() >= n) && y.iter().all(|y| y.len() >= m));
    let stride = a.col_stride();
    assert!(n == 0 || stride >= m as isize, "columns of m contiguous rows");
    let base = a.as_ptr();
    /// One block of `R` four-row vectors from row `i0` for every vector of
    /// x; `MASKED`: the last vector's rows at and past `m` are neither read
    /// nor written (one mask: the rest of the block is below m).
    ///
    /// # Safety
    /// AVX2 and FMA; the block's rows below `m` (all of them unless
    /// `MASKED`) exist in every column of A and in y.
    #[inline(always)]
    unsafe fn block<const K: usize, const R: usize, const MASKED: bool>(
        base: *const f64,
        stride: isize,
        n: usize,
        m: usize,
        i0: usize,
        x: &[&[f64]; K],
        y: &mut [&mut [f64]; K],
    ) {
        // SAFETY: the caller's rows; masked lanes touch no memory
        unsafe {
            let last = i0 + 4 * (R - 1);
            let row = |l: usize| if last + l < m { -1i64 } else { 0 };
            let mask = _mm256_setr_epi64x(row(0), row(1), row(2), row(3));
            let mut acc = [[_mm256_setzero_pd(); R]; K];
            for j in 0..n {
                let col = base.offset(j as isize * stride).add(i0);
                for (acc, x) in acc.iter_mut().zip(x) {
                    let xb = _mm256_set1_pd(*x.get_unchecked(j));
                    for (r, acc) in acc.iter_mut().enumerate() {
                        let c = if MASKED && r == R - 1 {
                            _mm256_maskload_pd(col.add(4 * r), mask)
                        } else {
                            _mm256_loadu_pd(col.add(4 * r))
                        };
                        *acc = _mm256_fmadd_pd(c, xb, *acc);
                    }
                }
            }
            for (acc, y) in acc.iter().zip(y.iter_mut()) {
                let out = y.as_mut_ptr().add(i0);
                for (r, &acc) in acc.iter().enumerate() {
                    if MASKED && r == R - 1 {
                        _mm256_maskstore_pd(out.add(4 * r), mask, acc);
                    } else {
                        _mm256_storeu_pd(out.add(4 * r), acc);
                    }
                }
            }
        }
    }
    let mut y = y;
    let rows = 4 * vectors(K);
    let mut i0 = 0;
    // SAFETY: the CPU has the features (this function's); whole blocks
    // below m, the last one masked at m; x and y checked long enough
    unsafe {
        while i0 + rows <= m {
            match K {
                1 => block::<K, 8, false>(base, stride, n, m, i0, &x, &mut y),
                _ => block::<K, 4, false>(base, stride, n, m, i0, &x, &mut y),
            }
            i0 += rows;
        }
        // the rest: as many vectors as it needs, the last one masked
        match (m - i0).div_ceil(4) {
            0 => {}
            1 => block::<K, 1, true>(base, stride, n, m, i0, &x, &mut y),
            2 => block::<K, 2, true>(base, stride, n, m, i0, &x, &mut y),
            3 => block::<K, 3, true>(base, stride, n, m, i0, &x, &mut y),
            4 => block::<K, 4, true>(base, stride, n, m, i0, &x, &mut y),
            5 => block::<K, 5, true>(base, stride, n, m, i0, &x, &mut y),
            6 => block::<K, 6, true>(base, stride, n, m, i0, &x, &mut y),
            7 => block::<K, 7, true>(base, stride, n, m, i0, &x, &mut y),
            8 => block::<K, 8, true>(base, stride, n, m, i0, &x, &mut y),
            _ => unreachable!("fewer rows than a whole block"),
        }
    }
}

/// The loop of [`dense_mul_into`].
#[inline(always)]
fn dense_mul_kernel<const K: usize>(a: &Mat<f64>, x: [&[f64]; K], y: [&mut [f64]; K]) {
    const W: usize = 8;
    let m = a.nrows();
    let mut y = y.map(|v| &mut v[..m]);
    for v in y.iter_mut() {
        v.fill(0.0);
    }
    let mut j = 0;
    while j + W <= a.ncols() {
        // plain loops, not `array::from_fn`: where its closures were not
        // inlined (it happened with unrelated changes elsewhere in the
        // crate) the row loop lost the slices' lengths, kept its bounds
        // checks and stayed scalar, 5 times the instructions
        let mut c: [&[f64]; W] = [&[]; W];
        for (k, c) in c.iter_mut().enumerate() {
            *c = &a.col_as_slice(j + k)[..m];
        }
        let mut p = [[0.0; W]; K];
        for (p, x) in p.iter_mut().zip(&x) {
            p.copy_from_slice(&x[j..j + W]);
        }
        for i in 0..m {
            let mut s = [0.0; K];
            for k in 0..W {
                for v in 0..K {
                    s[v] += c[k][i] * p[v][k];
                }
            }
            for v in 0..K {
                y[v][i] += s[v];
            }
        }
        j += W;
    }
    for j in j..a.ncols() {
        let c = &a.col_as_slice(j)[..m];
        for (yv, xv) in y.iter_mut().zip(&x) {
            let p = xv[j];
            for (yi, &ci) in yv.iter_mut().zip(c) {
                *yi += ci * p;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linsolve::csc_mul_acc;

    /// The product with dense blocks equals the CSC product (the same
    /// products summed in another order: round-off, ~1e-16 of entries of
    /// order 1; 1e-13 allowed), and so does a clone's. The matrix: an
    /// unsymmetric sparse one with three dense 6 × 6 blocks on interleaved
    /// DOFs, two of them overlapping in one DOF, and a stored zero.
    #[test]
    fn dense_blocks_multiply_as_the_csc_matrix() {
        let n = 30;
        let blocks = vec![
            (0..6).map(|k| 2 * k).collect::<Vec<_>>(),
            (0..6).map(|k| 2 * k + 13).collect(),
            (23..29).collect(),
        ];
        let mut tri = sprs::TriMat::new((n, n));
        for i in 0..n {
            tri.add_triplet(i, i, 3.0 + i as f64 * 0.01);
            tri.add_triplet(i, (i + 7) % n, -0.3 * (i as f64).sin());
        }
        for (b, dofs) in blocks.iter().enumerate() {
            for (p, &i) in dofs.iter().enumerate() {
                for (q, &j) in dofs.iter().enumerate() {
                    tri.add_triplet(i, j, 0.2 * (1.3 * p as f64 - 0.4 * q as f64 + b as f64).cos());
                }
            }
        }
        tri.add_triplet(5, 20, 0.0);
        let a: CsMat<f64> = tri.to_csc();
        let rows = Rows::with_dense_blocks(&a, &blocks);
        assert_eq!(rows.dense_blocks(), vec![(6, 1); 3]);
        // every nonzero entry is held once: in a block (whose 108 entries
        // all count) or by rows
        let in_blocks = a
            .iter()
            .filter(|(v, (i, j))| **v != 0.0 && blocks.iter().any(|b| b.contains(i) && b.contains(j)))
            .count();
        let nonzero = a.data().iter().filter(|v| **v != 0.0).count();
        assert_eq!(rows.nnz(), nonzero - in_blocks + 3 * 36);
        let x: Vec<f64> = (0..n).map(|i| (i as f64).cos()).collect();
        let (mut y1, mut y2) = (vec![0.5; n], vec![0.5; n]);
        csc_mul_acc(&a, -2.0, &x, &mut y1);
        rows.mul_acc(-2.0, &x, &mut y2);
        for (a, b) in y1.iter().zip(&y2) {
            assert!((a - b).abs() < 1e-13, "{a} {b}");
        }
        let mut y3 = vec![0.0; n];
        rows.clone().mul_into(&x, &mut y3);
        for (c, b) in y3.iter().zip(&y2) {
            assert!((0.5 - 2.0 * c - b).abs() < 1e-13);
        }
        assert!(Rows::from_csc(&a).dense_blocks().is_empty());
    }

    /// Two vectors in one pass give each vector's product: the rows' part
    /// bit for bit, the dense blocks to round-off (1e-13 allowed, as above).
    /// Blocks of 13 (one pass of eight columns and five left over) and 6
    /// DOFs (only the columns left over), sharing a DOF, and rows outside
    /// them.
    /// The dense product sums each row as written out below. The portable
    /// loop: eight columns at a time into a partial sum added to y, then
    /// the last columns one by one (a 13-column block takes one group of
    /// eight and five single columns). The AVX2 build: one fused chain
    /// over the columns in order, by blocks of 32 rows for one vector and
    /// 16 for two, the rows past the last whole block masked. Compared
    /// bit for bit, one vector and two, at 13 rows (a masked block only),
    /// 31 (eight vectors past the whole blocks of one vector), 45 (one or
    /// two whole blocks, then a masked one) and 64 (whole blocks only);
    /// each of two vectors gets the bits it gets alone.
    #[test]
    fn dense_products_sum_in_the_order_of_their_build() {
        let fused = cfg!(target_arch = "x86_64") && crate::cpu::has_avx2_fma();
        for m in [13, 31, 45, 64] {
            let a = Mat::from_fn(m, m, |i, j| {
                ((i * 7 + j * 3) as f64 * 0.37).sin() * 10f64.powi((i % 3) as i32)
            });
            let x: Vec<f64> = (0..m).map(|j| (j as f64 * 1.3).cos()).collect();
            let x2: Vec<f64> = (0..m).map(|j| 1.0 / (1.0 + j as f64)).collect();
            let want = |x: &[f64], i: usize| {
                if fused {
                    (0..m).fold(0.0f64, |s, k| a[(i, k)].mul_add(x[k], s))
                } else {
                    let s = (0..8).fold(0.0, |s, k| s + a[(i, k)] * x[k]);
                    (8..m).fold(0.0 + s, |t, k| t + a[(i, k)] * x[k])
                }
            };
            let mut y = vec![f64::NAN; m + 3];
            dense_mul_into(&a, [&x], [&mut y]);
            let (mut y0, mut y1) = (vec![f64::NAN; m], vec![f64::NAN; m]);
            dense_mul_into(&a, [&x, &x2], [&mut y0, &mut y1]);
            for i in 0..m {
                assert_eq!(y[i].to_bits(), want(&x, i).to_bits(), "{m} rows, row {i}");
                assert_eq!(y0[i].to_bits(), want(&x, i).to_bits(), "{m} rows, two vectors, row {i}");
                assert_eq!(
                    y1[i].to_bits(),
                    want(&x2, i).to_bits(),
                    "{m} rows, second vector, row {i}"
                );
            }
            // the rows past m are the caller's: neither read nor written
            assert!(y[m..].iter().all(|v| v.is_nan()), "{m} rows: y past m untouched");
        }
    }

    #[test]
    fn two_vectors_in_one_pass_multiply_as_one_at_a_time() {
        let n = 40;
        let blocks = vec![
            (0..13).map(|k| 3 * k).collect::<Vec<_>>(),
            (36..40).chain([1, 3]).collect(),
        ];
        let mut tri = sprs::TriMat::new((n, n));
        for i in 0..n {
            tri.add_triplet(i, i, 2.0 + 0.1 * i as f64);
            tri.add_triplet(i, (i + 5) % n, (0.7 * i as f64).cos());
        }
        for dofs in &blocks {
            for (p, &i) in dofs.iter().enumerate() {
                for (q, &j) in dofs.iter().enumerate() {
                    tri.add_triplet(i, j, (0.3 * p as f64 + 1.1 * q as f64).sin());
                }
            }
        }
        let a: CsMat<f64> = tri.to_csc();
        for rows in [Rows::with_dense_blocks(&a, &blocks), Rows::from_csc(&a)] {
            let x0: Vec<f64> = (0..n).map(|i| (i as f64).cos()).collect();
            let x1: Vec<f64> = (0..n).map(|i| 1.0 / (1.0 + i as f64)).collect();
            let (mut y0, mut y1) = (vec![0.5; n], vec![-0.25; n]);
            rows.mul_acc2(-3.0, [&x0, &x1], [&mut y0, &mut y1]);
            for (x, y, start) in [(&x0, &y0, 0.5), (&x1, &y1, -0.25)] {
                let mut one = vec![start; n];
                rows.mul_acc(-3.0, x, &mut one);
                for (a, b) in one.iter().zip(y) {
                    if rows.dense_blocks().is_empty() {
                        assert_eq!(a, b);
                    } else {
                        assert!((a - b).abs() < 1e-13, "{a} {b}");
                    }
                }
            }
        }
    }

    /// A block whose columns are dense on some DOFs and hold only a
    /// diagonal entry on the others (the BEM part of K on a region's
    /// boundary and internal points, `SPARSE_COLUMN`) keeps the dense
    /// columns alone and leaves the diagonal entries to the rows; so does a
    /// reflected copy that the block serves, whose diagonal entries, its
    /// own, differ from the original's by 1e-15 (an assembly's round-off;
    /// within `COPY_TOLERANCE`). Both multiply as the CSC matrix (1e-13, as
    /// above), one vector and two. A column of a single zero-valued entry
    /// is held nowhere.
    #[test]
    fn sparse_columns_of_a_block_go_to_the_rows() {
        let (n, m, dense) = (24, 9, 4);
        let blocks: Vec<Vec<usize>> = vec![(0..m).collect(), (12..12 + m).collect()];
        // columns 0..dense dense, the others the diagonal alone (column m − 1
        // a stored zero)
        let entry = |p: usize, q: usize| -> f64 {
            match (p, q) {
                (_, q) if q < dense => (0.9 * p as f64 + 0.4 * q as f64).cos() + 2.0,
                (p, q) if p == q && q < m - 1 => 1.5 + 0.1 * q as f64,
                _ => 0.0,
            }
        };
        let order: Vec<usize> = (0..m).rev().collect();
        let signs: Vec<f64> = (0..m).map(|k| if k % 3 == 0 { -1.0 } else { 1.0 }).collect();
        // off the blocks: every row's entry in a column outside both (DOFs
        // 9..12 and 21..24), which the rows hold
        let outside = [9, 10, 11, 21, 22, 23];
        let mut tri = sprs::TriMat::new((n, n));
        for i in 0..n {
            tri.add_triplet(i, outside[i % outside.len()], 0.2 * (i as f64).sin() + 0.3);
        }
        for p in 0..m {
            for q in 0..m {
                let v = entry(p, q);
                tri.add_triplet(blocks[0][p], blocks[0][q], v);
                let own = if p == q { 1e-15 * v } else { 0.0 };
                tri.add_triplet(blocks[1][order[p]], blocks[1][order[q]], signs[p] * signs[q] * v + own);
            }
        }
        let a: CsMat<f64> = tri.to_csc();
        let copies = vec![
            Vec::new(),
            vec![DenseCopy {
                of: 0,
                order: order.clone(),
                signs: signs.clone(),
            }],
        ];
        let rows = Rows::with_dense_copies(&a, &blocks, &copies);
        assert_eq!(rows.dense_blocks(), vec![(m, 2)]);
        // the block holds m × dense entries; the rows the n off-block
        // entries and the diagonal entries of columns dense..m − 1 of both
        // regions
        let off_block = a
            .iter()
            .filter(|(v, (i, j))| **v != 0.0 && !blocks.iter().any(|b| b.contains(i) && b.contains(j)))
            .count();
        assert_eq!(off_block, n);
        assert_eq!(rows.nnz(), m * dense + n + 2 * (m - 1 - dense));
        let x0: Vec<f64> = (0..n).map(|i| (0.3 * i as f64).sin() + 0.5).collect();
        let x1: Vec<f64> = (0..n).map(|i| 1.0 / (1.0 + i as f64)).collect();
        multiplies_as_the_csc_matrix(&rows, &a, -1.5, 0.25, [&x0, &x1]);
    }

    /// `y = start + alpha A x` by `mul_acc` (x0) and by `mul_acc2` (both)
    /// against the CSC product: the same products summed in another order
    /// (round-off, ~1e-16 of entries of order 1; 1e-13 allowed).
    fn multiplies_as_the_csc_matrix(rows: &Rows, a: &CsMat<f64>, alpha: f64, start: f64, [x0, x1]: [&[f64]; 2]) {
        let n = a.rows();
        let (mut want0, mut want1) = (vec![start; n], vec![start; n]);
        csc_mul_acc(a, alpha, x0, &mut want0);
        csc_mul_acc(a, alpha, x1, &mut want1);
        let mut got = vec![start; n];
        rows.mul_acc(alpha, x0, &mut got);
        let (mut got0, mut got1) = (vec![start; n], vec![start; n]);
        rows.mul_acc2(alpha, [x0, x1], [&mut got0, &mut got1]);
        for (want, got) in [(&want0, &got), (&want0, &got0), (&want1, &got1)] {
            for (a, b) in want.iter().zip(got.iter()) {
                assert!((a - b).abs() < 1e-13, "{a} {b}");
            }
        }
    }

    /// Blocks that are signed, reordered copies of an earlier one share its
    /// matrix and multiply as the CSC matrix (1e-13, as above: the copies
    /// differ from the original by 1e-15 of the largest entry, round-off of
    /// an assembly). The matrix: three 7-DOF blocks, the second a copy of
    /// the first with its DOFs reversed and every other one's sign flipped
    /// (a reflection), the third a copy whose entries differ by 1e-6
    /// (another edge condition), which keeps its own matrix; a candidate of
    /// the wrong size is passed over.
    #[test]
    fn congruent_blocks_share_one_matrix() {
        let (n, m) = (30, 7);
        let blocks: Vec<Vec<usize>> = vec![(0..m).collect(), (10..10 + m).collect(), (20..20 + m).collect()];
        let entry = |p: usize, q: usize| (0.7 * p as f64 - 0.3 * q as f64 + 0.1).sin() + if p == q { 3.0 } else { 0.0 };
        // block 1's DOF order[k] is block 0's k-th, with sign signs[k]
        let order: Vec<usize> = (0..m).rev().collect();
        let signs: Vec<f64> = (0..m).map(|k| if k % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let mut tri = sprs::TriMat::new((n, n));
        for i in 0..n {
            tri.add_triplet(i, (i + 11) % n, 0.1 * (i as f64).cos());
        }
        for p in 0..m {
            for q in 0..m {
                let v = entry(p, q);
                tri.add_triplet(blocks[0][p], blocks[0][q], v);
                let v1 = signs[p] * signs[q] * v * (1.0 + 1e-15 * ((p + q) % 3) as f64);
                tri.add_triplet(blocks[1][order[p]], blocks[1][order[q]], v1);
                tri.add_triplet(blocks[2][p], blocks[2][q], v + if p == q { 1e-6 } else { 0.0 });
            }
        }
        let a: CsMat<f64> = tri.to_csc();
        let copy = |of: usize, order: &[usize], signs: &[f64]| DenseCopy {
            of,
            order: order.to_vec(),
            signs: signs.to_vec(),
        };
        let plus = vec![1.0; m];
        let identity: Vec<usize> = (0..m).collect();
        let copies = vec![
            Vec::new(),
            vec![copy(0, &identity, &plus), copy(0, &order, &signs)],
            vec![copy(0, &identity[..m - 1], &plus[..m - 1]), copy(0, &identity, &plus)],
        ];
        let rows = Rows::with_dense_copies(&a, &blocks, &copies);
        // block 0 serves block 1 (the second candidate); block 2 holds its own
        assert_eq!(rows.dense_blocks(), vec![(m, 2), (m, 1)]);
        let mut dofs: Vec<usize> = rows.dense_dofs().collect();
        dofs.sort_unstable();
        assert_eq!(dofs, blocks.concat());
        let x0: Vec<f64> = (0..n).map(|i| (0.4 * i as f64).cos()).collect();
        let x1: Vec<f64> = (0..n).map(|i| 1.0 / (2.0 + i as f64)).collect();
        multiplies_as_the_csc_matrix(&rows, &a, -2.0, 0.5, [&x0, &x1]);
    }
}
