//! The dense block of faer's block elimination ([`super::schur`]),
//! eliminated region by region.
//!
//! After the symmetric part is eliminated, the BEM DOFs carry
//! `S = D − Bᵀ A⁻¹ B`. `Bᵀ A⁻¹ B` fills only the rows and columns of the
//! interface DOFs `F` (the BEM DOFs bonded to PD nodes: B's columns with
//! entries), and D couples a region's other DOFs `I` only to its own
//! region. With `I` first,
//!
//! `S = [D_II D_IF; D_FI S_FF]`, `D_II` block diagonal (one block per
//! connected component of D's pattern on I: a BEM region's DOFs off the
//! interface),
//!
//! so `S x = g` is
//!
//! `z = D_II⁻¹ g_I`, `x_F = S_F⁻¹ (g_F − D_FI z)`, `x_I = z − W x_F`,
//! with `W = D_II⁻¹ D_IF` and `S_F = S_FF − D_FI W`:
//!
//! one dense LU per region (`n_I²` entries each) and one of the interface
//! (`n_F²`) in place of one LU of all BEM DOFs (`(Σ n_I + n_F)²`).
//! `D_II`, `W` and `D_FI W` do not change when only `S_FF` does (a bond
//! break changes A and, at the interface, `D_FF`), so a factorization then
//! refactors `S_F` alone.
//!
//! Every LU has its rows scaled by powers of two (exact) and partial
//! pivoting, as faer's sparse LU does.

#![allow(non_snake_case)]

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::lu::partial_pivoting::{factor as lu_factor, solve as lu_solve};
use faer::linalg::matmul::matmul;
use faer::perm::PermRef;
use faer::{Accum, Conj, Mat, MatMut, MatRef, Par};

use super::faer::power_of_two_scale;
use super::sub;

/// Columns of the factors substituted together, where the factors fit in
/// the caches: their updates of the rows below (L) or above (U) them share
/// one pass over those rows of y, where one column at a time waits on the
/// last column's update of the next pivot and reads and writes y once per
/// column (the coupled cantilever's 152-DOF K*: 2.8 against 3.1 µs; the
/// BEM-only cantilever's dense 232-DOF one: 6.3 against 10.1 µs). Factors
/// that stream from memory go one column at a time: four streams at once
/// read slower than one (the notched plate's 418-DOF region LUs: 888
/// against 605 samples of the run).
const BLOCK: usize = 4;

/// Largest factors (bytes of `n²` entries) substituted [`BLOCK`] columns
/// at a time: the 512 KiB L2 of the machine measured on.
const BLOCKED_BYTES: usize = 512 << 10;

/// The rows of `cols` (columns over the same rows) from the first to the
/// last on which one of them is nonzero, as a range of row offsets.
fn nonzero_span(cols: &[&[f64]]) -> std::ops::Range<usize> {
    let first = cols.iter().filter_map(|c| c.iter().position(|&v| v != 0.0)).min();
    let last = cols.iter().filter_map(|c| c.iter().rposition(|&v| v != 0.0)).max();
    match (first, last) {
        (Some(a), Some(b)) => a..b + 1,
        _ => 0..0,
    }
}

/// `span` widened, within `0..rows`, to a multiple of four rows where
/// there is room: its update then runs four lanes wide to its end, with no
/// row left to a scalar loop. The rows added hold zeros, whose updates
/// leave y as it is (`y − 0·a = y`), as a substitution over whole columns
/// computes them.
fn padded(span: std::ops::Range<usize>, rows: usize) -> std::ops::Range<usize> {
    if span.is_empty() {
        return span;
    }
    let short = (4 - span.len() % 4) % 4;
    let end = (span.end + short).min(rows);
    let start = span.start.saturating_sub(short - (end - span.end));
    start..end
}

/// The root of k's set in the union–find forest `parent` (halving the
/// path on the way).
pub(super) fn root(parent: &mut [usize], mut k: usize) -> usize {
    while parent[k] != k {
        parent[k] = parent[parent[k]];
        k = parent[k];
    }
    k
}

/// Joins the sets of i and j under the smaller root.
pub(super) fn join(parent: &mut [usize], i: usize, j: usize) {
    let (ri, rj) = (root(parent, i), root(parent, j));
    if ri != rj {
        parent[ri.max(rj)] = ri.min(rj);
    }
}

/// `y −= Σ_k c_k a_k` over four columns, the columns in order on each row
/// (`sub::<true>`'s fused operations, so the same bits), four rows to a
/// vector. The compiler's own vector loop over the zipped columns took
/// eight or sixteen rows an iteration and left the rest of a span (about
/// 28 rows on the coupled cantilever's LU) to a scalar loop: the
/// substitution took 19 000 instructions a solve there.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn update4_avx2(y: &mut [f64], c: [&[f64]; 4], a: [f64; 4]) {
    use std::arch::x86_64::*;
    let len = y.len();
    assert!(c.iter().all(|c| c.len() >= len), "four columns of the span's length");
    let na = a.map(|v| _mm256_set1_pd(-v));
    let (yp, cp) = (y.as_mut_ptr(), c.map(<[f64]>::as_ptr));
    let mut i = 0;
    // SAFETY: i + 4 <= len, and every column holds len entries
    unsafe {
        while i + 4 <= len {
            let mut v = _mm256_loadu_pd(yp.add(i));
            for k in 0..4 {
                v = _mm256_fmadd_pd(_mm256_loadu_pd(cp[k].add(i)), na[k], v);
            }
            _mm256_storeu_pd(yp.add(i), v);
            i += 4;
        }
    }
    for (i, yi) in y.iter_mut().enumerate().skip(i) {
        *yi = (0..4).fold(*yi, |v, k| c[k][i].mul_add(-a[k], v));
    }
}

/// A dense LU of `R M` (R the power-of-two row scales): `R M = Pᵀ L U`.
pub(super) struct DenseLu {
    lu: Mat<f64>,
    /// The factors again in the order one-column substitution reads them,
    /// one sequential stream, by blocks of `width` columns: L's blocks
    /// first block first, then U's last block first. A block holds its
    /// columns' part inside the block (the triangle, U's with its
    /// diagonal) and then each column's part on the rows of the block's
    /// span: the rows outside the block from the first to the last on
    /// which one of its columns has a nonzero entry. The zeros outside
    /// that span are skipped; skipping them is exact (an axpy with a zero
    /// entry leaves y as it is), and every entry of y gets its updates in
    /// the order of one column at a time, so the result has the bits of
    /// the column-by-column substitution over whole columns. A matrix
    /// ordered for a small profile ([`super::dense::FaerDense`]) leaves
    /// most of its factors outside the spans.
    packed: Vec<f64>,
    /// Each packed block's span: its first row and its number of rows. (U's
    /// diagonal entries are packed as their reciprocals.)
    spans: Vec<(u32, u32)>,
    /// Columns per block: [`BLOCK`], or 1 for factors of more than
    /// [`BLOCKED_BYTES`].
    width: usize,
    /// Whether `packed` and `spans` hold whole blocks of four columns
    /// only, every span inside y: checked by `pack` for
    /// [`substitute4_avx2`](Self::substitute4_avx2), which then reads
    /// them unchecked.
    whole_blocks: bool,
    row_scale: Vec<f64>,
    perm: Vec<usize>,
    perm_inv: Vec<usize>,
    /// The DOF of each row and column of the factored matrix: a symmetric
    /// permutation of the caller's order (the identity unless given,
    /// [`DenseLu::with_order`]).
    order: Vec<usize>,
    /// The caller's entry of x that each row of `P R M` takes, and the
    /// scale of that row.
    gather: Vec<usize>,
    gather_scale: Vec<f64>,
}

impl DenseLu {
    pub(super) fn empty() -> Self {
        Self {
            lu: Mat::zeros(0, 0),
            packed: Vec::new(),
            spans: Vec::new(),
            width: BLOCK,
            whole_blocks: false,
            row_scale: Vec::new(),
            perm: Vec::new(),
            perm_inv: Vec::new(),
            order: Vec::new(),
            gather: Vec::new(),
            gather_scale: Vec::new(),
        }
    }

    /// An LU of a matrix given in the order `order` (the DOF of each of its
    /// rows and columns): its solves take and return x in the DOFs' order.
    pub(super) fn with_order(order: Vec<usize>) -> Self {
        Self { order, ..Self::empty() }
    }

    /// Factors `m` in place; false if a pivot is zero or not finite.
    pub(super) fn factor(&mut self, mut m: Mat<f64>, mem: &mut Scratch) -> bool {
        let n = m.nrows();
        self.row_scale.resize(n, 1.0);
        for i in 0..n {
            let big = (0..n).fold(0.0f64, |b, j| b.max(m[(i, j)].abs()));
            let s = power_of_two_scale(big);
            self.row_scale[i] = s;
            for j in 0..n {
                m[(i, j)] *= s;
            }
        }
        self.perm.resize(n, 0);
        self.perm_inv.resize(n, 0);
        let req = lu_factor::lu_in_place_scratch::<usize, f64>(n, n, Par::Seq, Default::default());
        lu_factor::lu_in_place(
            m.as_mut(),
            &mut self.perm,
            &mut self.perm_inv,
            Par::Seq,
            mem.stack(req),
            Default::default(),
        );
        self.lu = m;
        if self.order.len() != n {
            self.order = (0..n).collect();
        }
        // `solve_column` indexes by order and gather unchecked
        let mut seen = vec![false; n];
        for &o in &self.order {
            assert!(
                o < n && !std::mem::replace(&mut seen[o], true),
                "the order is a permutation"
            );
        }
        self.gather = self.perm.iter().map(|&p| self.order[p]).collect();
        self.gather_scale = self.perm.iter().map(|&p| self.row_scale[p]).collect();
        self.pack();
        (0..n).all(|i| self.lu[(i, i)] != 0.0 && self.lu[(i, i)].is_finite())
    }

    /// `x ← M⁻¹ x`, every column.
    pub(super) fn solve(&self, mut x: MatMut<'_, f64>, mem: &mut Scratch) {
        let n = self.lu.nrows();
        if n == 0 {
            return;
        }
        if x.ncols() == 1 {
            // (a strided column, which no caller passes, takes the general path)
            if let Some(c) = x.as_mut().col_mut(0).try_as_col_major_mut() {
                self.solve_column(c.as_slice_mut(), &mut mem.column);
                return;
            }
        }
        let t = &mut mem.column;
        for c in 0..x.ncols() {
            t.clear();
            t.extend(self.order.iter().map(|&o| x[(o, c)]));
            for (i, (&s, &v)) in self.row_scale.iter().zip(t.iter()).enumerate() {
                x[(i, c)] = s * v;
            }
        }
        let req = lu_solve::solve_in_place_scratch::<usize, f64>(n, x.ncols(), Par::Seq);
        lu_solve::solve_in_place_with_conj(
            self.lu.as_ref(),
            self.lu.as_ref(),
            PermRef::new_checked(&self.perm, &self.perm_inv, n),
            Conj::No,
            x.as_mut(),
            Par::Seq,
            mem.stack(req),
        );
        let t = &mut mem.column;
        for c in 0..x.ncols() {
            t.clear();
            t.extend((0..n).map(|i| x[(i, c)]));
            for (&o, &v) in self.order.iter().zip(t.iter()) {
                x[(o, c)] = v;
            }
        }
    }
}

impl DenseLu {
    /// `x ← M⁻¹ x` for one column by substitution, the packed factors read
    /// once, in order (an update of y per block of columns): `y = P R x`,
    /// then `L y' = y`, `U x = y'`. For one right-hand side faer's blocked
    /// triangular solves spend more on their recursion than on the
    /// arithmetic at these orders (PERFORMANCE.md §2).
    fn solve_column(&self, x: &mut [f64], y: &mut Vec<f64>) {
        assert_eq!(x.len(), self.order.len(), "a column of the factored order");
        y.clear();
        // SAFETY (here and in the scatter below): gather and order are
        // permutations of 0..n (checked in `factor`; faer's pivoting
        // permutation composed with the order), and x holds n entries. The
        // bounds checks were a fifth of the gather and scatter.
        y.extend(
            self.gather
                .iter()
                .zip(&self.gather_scale)
                .map(|(&g, &s)| s * unsafe { *x.get_unchecked(g) }),
        );
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::has_avx2_fma() {
            if self.whole_blocks {
                // SAFETY: the CPU has the features the function is compiled
                // for, and `pack` checked the blocks (`whole_blocks`)
                unsafe { self.substitute4_avx2(y) };
            } else {
                // SAFETY: the CPU has the features the function is compiled for
                unsafe { self.substitute_avx2(y) };
            }
        } else {
            self.substitute::<false>(y);
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.substitute::<false>(y);
        for (&o, &v) in self.order.iter().zip(y.iter()) {
            unsafe { *x.get_unchecked_mut(o) = v };
        }
    }

    /// [`substitute`](Self::substitute) compiled for AVX2 and FMA (the
    /// default target has neither: its loops would run two lanes wide
    /// without fused multiply-adds; faer dispatches the same way).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn substitute_avx2(&self, y: &mut [f64]) {
        self.substitute::<true>(y)
    }

    /// [`substitute_avx2`](Self::substitute_avx2) for factors of whole
    /// blocks of four columns (`whole_blocks`): the same operations in the
    /// same order on every entry, so the same bits, with the blocks'
    /// bookkeeping cut to a pointer and two span fields. The general loop
    /// spent about 130 instructions a block outside its vector loops
    /// (slices split and checked, the partial block's cases), as many as
    /// the coupled cantilever's 152-DOF substitution spends in them.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA, `whole_blocks` must hold, and y
    /// must have the factors' order.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn substitute4_avx2(&self, y: &mut [f64]) {
        use std::arch::x86_64::*;
        let n = y.len();
        assert!(self.whole_blocks && n == self.lu.nrows(), "whole blocks of this order");
        let blocks = n / 4;
        let (l_spans, u_spans) = self.spans.split_at(blocks);
        let yp = y.as_mut_ptr();
        let mut p = self.packed.as_ptr();
        let sub = sub::<true>;
        /// `y[first..first + len] −= Σ_k c_k a_k`, column k at `c + k len`,
        /// as `update4_avx2`; skipped where every `a_k` is zero.
        ///
        /// # Safety
        /// AVX2 and FMA; len a multiple of four; the rows and the 4 len
        /// entries at c exist.
        #[inline(always)]
        unsafe fn update(y: *mut f64, c: *const f64, len: usize, a: [f64; 4]) {
            if a == [0.0; 4] {
                return;
            }
            // SAFETY: the caller's rows and columns
            unsafe {
                let na = a.map(|v| _mm256_set1_pd(-v));
                let cols = [c, c.add(len), c.add(2 * len), c.add(3 * len)];
                let mut i = 0;
                while i < len {
                    let mut v = _mm256_loadu_pd(y.add(i));
                    for k in 0..4 {
                        v = _mm256_fmadd_pd(_mm256_loadu_pd(cols[k].add(i)), na[k], v);
                    }
                    _mm256_storeu_pd(y.add(i), v);
                    i += 4;
                }
            }
        }
        // SAFETY: `whole_blocks`: `packed` holds, in order, every L block's
        // 6 triangle entries and 4 columns of its span's length, then every
        // U block's 10 and 4 columns, and every span lies inside 0..n, its
        // length a multiple of four
        unsafe {
            for (j, &(first, len)) in l_spans.iter().enumerate() {
                let (w, len) = (yp.add(4 * j), len as usize);
                // `substitute`'s written-out triangle
                let y0 = *w;
                let y1 = sub(*w.add(1), *p, y0);
                let y2 = sub(sub(*w.add(2), *p.add(1), y0), *p.add(3), y1);
                let y3 = sub(sub(sub(*w.add(3), *p.add(2), y0), *p.add(4), y1), *p.add(5), y2);
                (*w.add(1), *w.add(2), *w.add(3)) = (y1, y2, y3);
                update(yp.add(first as usize), p.add(6), len, [y0, y1, y2, y3]);
                p = p.add(6 + 4 * len);
            }
            for (j, &(first, len)) in u_spans.iter().enumerate() {
                let (w, len) = (yp.add(n - 4 * (j + 1)), len as usize);
                let x3 = *w.add(3) * *p;
                let (w0, w1, w2) = (
                    sub(*w, *p.add(1), x3),
                    sub(*w.add(1), *p.add(2), x3),
                    sub(*w.add(2), *p.add(3), x3),
                );
                let x2 = w2 * *p.add(4);
                let (w0, w1) = (sub(w0, *p.add(5), x2), sub(w1, *p.add(6), x2));
                let x1 = w1 * *p.add(7);
                let x0 = sub(w0, *p.add(8), x1) * *p.add(9);
                (*w, *w.add(1), *w.add(2), *w.add(3)) = (x0, x1, x2, x3);
                update(yp.add(first as usize), p.add(10), len, [x3, x2, x1, x0]);
                p = p.add(10 + 4 * len);
            }
        }
    }

    /// `x1 ← M⁻¹ x1` and `x2 ← M⁻¹ x2` with one pass over the factors,
    /// each with the bits of its own [`solve`](Self::solve) (the same
    /// operations in the same order per vector), for the congruent
    /// regions that share this LU. Factors substituted more than one
    /// column at a time (those that fit the caches) are read once per
    /// vector instead.
    pub(super) fn solve_pair(&self, x1: &mut [f64], x2: &mut [f64], mem: &mut Scratch) {
        if self.width != 1 || self.lu.nrows() == 0 {
            self.solve_column(x1, &mut mem.column);
            self.solve_column(x2, &mut mem.column);
            return;
        }
        let gather = |x: &[f64], y: &mut Vec<f64>| {
            y.clear();
            y.extend(self.gather.iter().zip(&self.gather_scale).map(|(&g, &s)| s * x[g]));
        };
        let (y1, y2) = (&mut mem.column, &mut mem.column2);
        gather(x1, y1);
        gather(x2, y2);
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features the function is compiled for
            unsafe { self.substitute_pair_avx2(y1, y2) };
        } else {
            self.substitute_pair::<false>(y1, y2);
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.substitute_pair::<false>(y1, y2);
        for ((&o, &v1), &v2) in self.order.iter().zip(y1.iter()).zip(y2.iter()) {
            x1[o] = v1;
            x2[o] = v2;
        }
    }

    /// [`substitute_pair`](Self::substitute_pair) compiled for AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn substitute_pair_avx2(&self, y1: &mut [f64], y2: &mut [f64]) {
        self.substitute_pair::<true>(y1, y2)
    }

    /// [`substitute`](Self::substitute) of two vectors by factors packed
    /// one column per block (`width` 1): each column's entries are read
    /// once for both, and each vector gets the updates `substitute` gives
    /// it (an update with a zero multiplier is skipped per vector, as
    /// there).
    #[inline(always)]
    fn substitute_pair<const FMA: bool>(&self, y1: &mut [f64], y2: &mut [f64]) {
        #[inline(always)]
        fn update<const FMA: bool>(y1: &mut [f64], y2: &mut [f64], col: &[f64], a1: f64, a2: f64) {
            match (a1 != 0.0, a2 != 0.0) {
                (true, true) => {
                    for ((v1, v2), &c) in y1.iter_mut().zip(y2.iter_mut()).zip(col) {
                        *v1 = sub::<FMA>(*v1, c, a1);
                        *v2 = sub::<FMA>(*v2, c, a2);
                    }
                }
                (true, false) => y1.iter_mut().zip(col).for_each(|(v, &c)| *v = sub::<FMA>(*v, c, a1)),
                (false, true) => y2.iter_mut().zip(col).for_each(|(v, &c)| *v = sub::<FMA>(*v, c, a2)),
                (false, false) => {}
            }
        }
        debug_assert_eq!(self.width, 1);
        let n = y1.len();
        let (l_spans, u_spans) = self.spans.split_at(n);
        let p = &self.packed[..];
        let mut at = 0;
        for (j, &(first, len)) in l_spans.iter().enumerate() {
            let (first, len) = (first as usize, len as usize);
            let (a1, a2) = (y1[j], y2[j]);
            update::<FMA>(
                &mut y1[first..first + len],
                &mut y2[first..first + len],
                &p[at..at + len],
                a1,
                a2,
            );
            at += len;
        }
        for (j, &(first, len)) in (0..n).rev().zip(u_spans) {
            let (first, len) = (first as usize, len as usize);
            let (a1, a2) = (y1[j] * p[at], y2[j] * p[at]);
            (y1[j], y2[j]) = (a1, a2);
            at += 1;
            update::<FMA>(
                &mut y1[first..first + len],
                &mut y2[first..first + len],
                &p[at..at + len],
                a1,
                a2,
            );
            at += len;
        }
    }

    /// Fills `packed` and `spans` from the factors (field doc).
    fn pack(&mut self) {
        let n = self.lu.nrows();
        self.width = if 8 * n * n <= BLOCKED_BYTES { BLOCK } else { 1 };
        let width = self.width;
        let (mut packed, mut spans) = (std::mem::take(&mut self.packed), std::mem::take(&mut self.spans));
        packed.clear();
        spans.clear();
        for j0 in (0..n).step_by(width) {
            let b = width.min(n - j0);
            for c in 0..b {
                packed.extend_from_slice(&self.column(j0 + c)[j0 + c + 1..j0 + b]);
            }
            let below: Vec<&[f64]> = (0..b).map(|c| &self.column(j0 + c)[j0 + b..]).collect();
            let span = padded(nonzero_span(&below), n - j0 - b);
            for col in &below {
                packed.extend_from_slice(&col[span.clone()]);
            }
            spans.push(((j0 + b + span.start) as u32, span.len() as u32));
        }
        for j1 in (0..n).rev().step_by(width) {
            let b = width.min(j1 + 1);
            let lo = j1 + 1 - b;
            for c in (lo..=j1).rev() {
                packed.push(self.column(c)[c].recip());
                packed.extend_from_slice(&self.column(c)[lo..c]);
            }
            let above: Vec<&[f64]> = (lo..=j1).rev().map(|c| &self.column(c)[..lo]).collect();
            let span = padded(nonzero_span(&above), lo);
            for col in &above {
                packed.extend_from_slice(&col[span.clone()]);
            }
            spans.push((span.start as u32, span.len() as u32));
        }
        // what `substitute4_avx2` reads unchecked: whole blocks of four,
        // each block's entries where it looks for them, every span in y
        // and of whole vectors (`padded` makes them so wherever the rows
        // on the span's side are, as here, a multiple of four)
        let blocks = n / 4;
        let l_len: usize = spans[..blocks.min(spans.len())]
            .iter()
            .map(|&(_, l)| 6 + 4 * l as usize)
            .sum();
        let u_len: usize = spans[blocks.min(spans.len())..]
            .iter()
            .map(|&(_, l)| 10 + 4 * l as usize)
            .sum();
        self.whole_blocks = width == 4
            && n.is_multiple_of(4)
            && spans.len() == 2 * blocks
            && l_len + u_len == packed.len()
            && spans
                .iter()
                .all(|&(first, len)| first as usize + len as usize <= n && len.is_multiple_of(4));
        self.packed = packed;
        self.spans = spans;
    }

    /// `y ← U⁻¹ L⁻¹ y` by the blocks of `packed`; `FMA`: with fused
    /// multiply-adds (a library call where the target has none).
    #[inline(always)]
    fn substitute<const FMA: bool>(&self, y: &mut [f64]) {
        /// `y[rows] −= cols · a`, each row taking the columns in order
        /// (inlined, so that it is compiled with the caller's features).
        #[inline(always)]
        fn update<const FMA: bool>(y: &mut [f64], cols: &[f64], a: &[f64]) {
            let len = y.len();
            if let ([a0, a1, a2, a3], true) = (a, len > 0) {
                let (c0, rest) = cols.split_at(len);
                let (c1, rest) = rest.split_at(len);
                let (c2, c3) = rest.split_at(len);
                #[cfg(target_arch = "x86_64")]
                if FMA {
                    // SAFETY: only `substitute_avx2` substitutes with FMA,
                    // where the CPU has AVX2 and FMA
                    unsafe { update4_avx2(y, [c0, c1, c2, c3], [*a0, *a1, *a2, *a3]) };
                    return;
                }
                for ((((yi, &l0), &l1), &l2), &l3) in y.iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
                    *yi = sub::<FMA>(
                        sub::<FMA>(sub::<FMA>(sub::<FMA>(*yi, l0, *a0), l1, *a1), l2, *a2),
                        l3,
                        *a3,
                    );
                }
            } else {
                for (col, &ac) in cols.chunks_exact(len.max(1)).zip(a) {
                    for (yi, &c) in y.iter_mut().zip(col) {
                        *yi = sub::<FMA>(*yi, c, ac);
                    }
                }
            }
        }
        let n = y.len();
        let width = self.width;
        let blocks = n.div_ceil(width);
        let (l_spans, u_spans) = self.spans.split_at(blocks);
        let mut at = 0;
        let mut a = [0.0; BLOCK];
        let p = &self.packed[..];
        for (j0, &(first, len)) in (0..n).step_by(width).zip(l_spans) {
            let (b, first, len) = (width.min(n - j0), first as usize, len as usize);
            if b == 4 {
                let t: &[f64; 6] = p[at..at + 6].try_into().expect("six entries");
                let w: &mut [f64; 4] = (&mut y[j0..j0 + 4]).try_into().expect("four rows");
                // the block's triangle written out: the same operations in
                // the same order as the loop below, without its bookkeeping
                let y0 = w[0];
                let y1 = sub::<FMA>(w[1], t[0], y0);
                let y2 = sub::<FMA>(sub::<FMA>(w[2], t[1], y0), t[3], y1);
                let y3 = sub::<FMA>(sub::<FMA>(sub::<FMA>(w[3], t[2], y0), t[4], y1), t[5], y2);
                (w[1], w[2], w[3]) = (y1, y2, y3);
                a = [y0, y1, y2, y3];
                at += 6;
            } else {
                for c in 0..b {
                    let yc = y[j0 + c];
                    a[c] = yc;
                    for (r, &v) in (j0 + c + 1..j0 + b).zip(&self.packed[at..]) {
                        y[r] = sub::<FMA>(y[r], v, yc);
                    }
                    at += b - c - 1;
                }
            }
            if a[..b].iter().any(|&v| v != 0.0) {
                update::<FMA>(&mut y[first..first + len], &self.packed[at..at + b * len], &a[..b]);
            }
            at += b * len;
        }
        for (j1, &(first, len)) in (0..n).rev().step_by(width).zip(u_spans) {
            let (b, first, len) = (width.min(j1 + 1), first as usize, len as usize);
            let lo = j1 + 1 - b;
            if b == 4 {
                let t: &[f64; 10] = p[at..at + 10].try_into().expect("ten entries");
                let w: &mut [f64; 4] = (&mut y[lo..lo + 4]).try_into().expect("four rows");
                // written out as L's triangle above (U's reciprocal pivots
                // at 0, 4, 7 and 9)
                let x3 = w[3] * t[0];
                let (w0, w1, w2) = (
                    sub::<FMA>(w[0], t[1], x3),
                    sub::<FMA>(w[1], t[2], x3),
                    sub::<FMA>(w[2], t[3], x3),
                );
                let x2 = w2 * t[4];
                let (w0, w1) = (sub::<FMA>(w0, t[5], x2), sub::<FMA>(w1, t[6], x2));
                let x1 = w1 * t[7];
                let x0 = sub::<FMA>(w0, t[8], x1) * t[9];
                w.copy_from_slice(&[x0, x1, x2, x3]);
                a = [x3, x2, x1, x0];
                at += 10;
            } else {
                for (k, c) in (lo..=j1).rev().enumerate() {
                    let yc = y[c] * self.packed[at];
                    y[c] = yc;
                    a[k] = yc;
                    for (r, &v) in (lo..c).zip(&self.packed[at + 1..]) {
                        y[r] = sub::<FMA>(y[r], v, yc);
                    }
                    at += 1 + c - lo;
                }
            }
            if a[..b].iter().any(|&v| v != 0.0) {
                update::<FMA>(&mut y[first..first + len], &self.packed[at..at + b * len], &a[..b]);
            }
            at += b * len;
        }
    }

    /// Entries of the factors a one-column solve reads (the packed ones).
    pub(super) fn packed_len(&self) -> usize {
        self.packed.len()
    }

    /// Column j of the factors (L below the diagonal, U on and above).
    fn column(&self, j: usize) -> &[f64] {
        self.lu
            .col(j)
            .try_as_col_major()
            .expect("a Mat's columns are contiguous")
            .as_slice()
    }
}

/// faer's workspace, grown to the largest request (no allocation once
/// every shape has been seen), and a vector for one-column solves.
pub(super) struct Scratch {
    buf: MemBuffer,
    bytes: usize,
    column: Vec<f64>,
    /// A second vector, for [`DenseLu::solve_pair`].
    column2: Vec<f64>,
}

impl Default for Scratch {
    fn default() -> Self {
        Self {
            buf: MemBuffer::new(StackReq::empty()),
            bytes: 0,
            column: Vec::new(),
            column2: Vec::new(),
        }
    }
}

impl Scratch {
    fn stack(&mut self, req: StackReq) -> &mut MemStack {
        let need = req.unaligned_bytes_required();
        if need > self.bytes {
            self.buf = MemBuffer::new(req);
            self.bytes = need;
        }
        MemStack::new(&mut self.buf)
    }
}

/// One connected component of D's pattern on I (a BEM region's DOFs off
/// the interface).
struct Region {
    /// Its DOFs (indices into S), increasing.
    i: Vec<usize>,
    /// The positions in F of the interface DOFs its rows or columns of D
    /// touch, increasing.
    fc: Vec<usize>,
    /// The LU of its `D_II`.
    lu: DenseLu,
    /// `W = D_II⁻¹ D_IF` (`n_I × |fc|`) and `D_FI` (`|fc| × n_I`).
    W: Mat<f64>,
    DFI: Mat<f64>,
    /// Scratch: `D_II⁻¹ g_I`, one column per right-hand side.
    z: Mat<f64>,
    /// True when the last solve's right-hand sides were zero on this
    /// region (its z is zero then, without its LU or D_FI).
    zero: bool,
    /// An earlier region whose `D_II`, `D_IF` and `D_FI` (in the two
    /// regions' own orders) equal this one's bit for bit: its LU, W and
    /// D_FI serve both, and this one's are left empty (congruent BEM
    /// regions whose condensed blocks the assembly made equal:
    /// Kalthoff–Winkler's outer rectangles).
    twin_of: Option<usize>,
    /// The first later region that is this one's twin: their one-column
    /// solves take the LU together ([`DenseLu::solve_pair`]).
    pair: Option<usize>,
}

impl Region {
    /// `z ← x` on the region's rows for the first `ncols` columns (z grown
    /// to them, once per width); true when they are all zero.
    fn gather(&mut self, x: MatRef<'_, f64>, ncols: usize) -> bool {
        if self.z.ncols() < ncols {
            self.z = Mat::zeros(self.i.len(), ncols);
        }
        let mut zero = true;
        for c in 0..ncols {
            for (r, &i) in self.i.iter().enumerate() {
                self.z[(r, c)] = x[(i, c)];
                zero &= x[(i, c)] == 0.0;
            }
        }
        zero
    }

    /// `x ← z` on the region's rows for the first `ncols` columns.
    fn scatter(&self, mut x: MatMut<'_, f64>, ncols: usize) {
        for c in 0..ncols {
            for (r, &i) in self.i.iter().enumerate() {
                x[(i, c)] = self.z[(r, c)];
            }
        }
    }
}

/// The first column of a column-major matrix, as a slice.
fn first_column(z: &mut Mat<f64>) -> &mut [f64] {
    z.as_mut()
        .col_mut(0)
        .try_as_col_major_mut()
        .expect("a Mat's columns are contiguous")
        .as_slice_mut()
}

/// When region `o`'s blocks of `d` equal, bit for bit, those of the
/// region with DOFs `ii` and interface DOFs `fd` (indices into S) — `D_II`
/// with both regions' DOFs in their increasing orders, `D_IF` and `D_FI`
/// with the interface DOFs matched column by column — the position in
/// `fd` of the DOF matched to each of `o`'s interface columns. (Congruent
/// regions number their own DOFs alike, but not the PD nodes of their
/// interfaces: a notch's twin node is numbered after the lattice.)
fn twin_columns(d: MatRef<'_, f64>, f: &[usize], o: &Region, ii: &[usize], fd: &[usize]) -> Option<Vec<usize>> {
    if o.i.len() != ii.len() || o.fc.len() != fd.len() {
        return None;
    }
    let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
    let n = ii.len();
    if !(0..n).all(|c| (0..n).all(|r| same(d[(o.i[r], o.i[c])], d[(ii[r], ii[c])]))) {
        return None;
    }
    // D_IF's columns of the candidate, by their bits
    let column = |rows: &[usize], c: usize| -> Vec<u64> { rows.iter().map(|&r| d[(r, c)].to_bits()).collect() };
    let mut by_bits: std::collections::HashMap<Vec<u64>, usize> =
        fd.iter().enumerate().map(|(k, &c)| (column(ii, c), k)).collect();
    let cols: Vec<usize> =
        o.fc.iter()
            .map(|&q| by_bits.remove(&column(&o.i, f[q])))
            .collect::<Option<_>>()?;
    let od: Vec<usize> = o.fc.iter().map(|&q| f[q]).collect();
    let rows_match = (0..od.len()).all(|r| (0..n).all(|c| same(d[(od[r], o.i[c])], d[(fd[cols[r]], ii[c])])));
    rows_match.then_some(cols)
}

/// `S⁻¹` by the two levels of the module doc.
pub(super) struct RegionElimination {
    /// Rows of S.
    n: usize,
    /// The interface DOFs (indices into S), increasing.
    f: Vec<usize>,
    regions: Vec<Region>,
    s_f: DenseLu,
    /// `Σ D_FI W` scattered into F × F.
    T: Mat<f64>,
    /// D at the last factorization of the regions (None before the first).
    d_prev: Option<Mat<f64>>,
    /// Scratch: the interface part of the right-hand sides, and one
    /// region's interface columns and product.
    g: Mat<f64>,
    gf: Mat<f64>,
    prod: Mat<f64>,
    mem: Scratch,
}

impl RegionElimination {
    /// The structure of an `n × n` S whose interface DOFs are `f`
    /// (increasing) and whose stored entries of D are `pattern`.
    pub fn new(n: usize, f: &[usize], pattern: impl Iterator<Item = (usize, usize)>) -> Self {
        let mut is_f = vec![false; n];
        for &k in f {
            is_f[k] = true;
        }
        // components of the pattern on I (union–find), and the F DOFs each
        // I DOF's row or column touches
        let mut parent: Vec<usize> = (0..n).collect();
        let mut touches: Vec<(usize, usize)> = Vec::new();
        for (i, j) in pattern {
            match (is_f[i], is_f[j]) {
                (false, false) => join(&mut parent, i, j),
                (false, true) => touches.push((i, j)),
                (true, false) => touches.push((j, i)),
                (true, true) => {}
            }
        }
        let f_pos = {
            let mut pos = vec![usize::MAX; n];
            for (q, &k) in f.iter().enumerate() {
                pos[k] = q;
            }
            pos
        };
        let mut region_of = vec![usize::MAX; n];
        let mut regions: Vec<Region> = Vec::new();
        for k in (0..n).filter(|&k| !is_f[k]) {
            let r = root(&mut parent, k);
            if region_of[r] == usize::MAX {
                region_of[r] = regions.len();
                regions.push(Region {
                    i: Vec::new(),
                    fc: Vec::new(),
                    lu: DenseLu::empty(),
                    W: Mat::zeros(0, 0),
                    DFI: Mat::zeros(0, 0),
                    z: Mat::zeros(0, 0),
                    zero: false,
                    twin_of: None,
                    pair: None,
                });
            }
            region_of[k] = region_of[r];
            regions[region_of[k]].i.push(k);
        }
        for (i, j) in touches {
            regions[region_of[i]].fc.push(f_pos[j]);
        }
        for r in &mut regions {
            r.fc.sort_unstable();
            r.fc.dedup();
        }
        Self {
            n,
            f: f.to_vec(),
            regions,
            s_f: DenseLu::empty(),
            T: Mat::zeros(f.len(), f.len()),
            d_prev: None,
            g: Mat::zeros(f.len(), 1),
            gf: Mat::zeros(0, 0),
            prod: Mat::zeros(0, 0),
            mem: Scratch::default(),
        }
    }

    /// The order of the largest dense LU (a region's or the interface's).
    pub fn largest_dense(&self) -> usize {
        self.regions.iter().map(|r| r.i.len()).fold(self.f.len(), usize::max)
    }

    /// The number of regions (components of D off the interface).
    #[cfg(test)]
    pub fn regions(&self) -> usize {
        self.regions.len()
    }

    /// Entries a solve reads: every region's LU, W and D_FI, and the
    /// interface LU.
    pub fn factor_nnz(&self) -> usize {
        let regions: usize = self
            .regions
            .iter()
            .filter(|r| r.twin_of.is_none())
            .map(|r| r.i.len() * (r.i.len() + 2 * r.fc.len()))
            .sum();
        regions + self.f.len().pow(2)
    }

    /// True where the regions' parts of `d` equal those of the last
    /// factorization (every entry but F × F).
    fn regions_unchanged(&self, d: MatRef<'_, f64>) -> bool {
        let Some(prev) = &self.d_prev else {
            return false;
        };
        let mut is_f = vec![false; self.n];
        for &k in &self.f {
            is_f[k] = true;
        }
        (0..self.n).all(|j| (0..self.n).all(|i| (is_f[i] && is_f[j]) || prev[(i, j)] == d[(i, j)]))
    }

    /// Factors `S` given D (`n × n`) and `s_ff = S_FF` (its F × F block,
    /// `D_FF − Bᵀ A⁻¹ B`); false where an LU has a zero or non-finite pivot.
    pub fn factor(&mut self, d: MatRef<'_, f64>, s_ff: MatRef<'_, f64>) -> bool {
        if !self.regions_unchanged(d) && !self.factor_regions(d) {
            self.d_prev = None;
            return false;
        }
        let nf = self.f.len();
        let s = Mat::from_fn(nf, nf, |i, j| s_ff[(i, j)] - self.T[(i, j)]);
        self.s_f.factor(s, &mut self.mem)
    }

    /// The region LUs, W, D_FI and T; a region whose blocks equal an
    /// earlier one's ([`Region::twin_of`]) takes that one's.
    fn factor_regions(&mut self, d: MatRef<'_, f64>) -> bool {
        self.T.fill(0.0);
        let f = &self.f;
        let mut products: Vec<Mat<f64>> = Vec::with_capacity(self.regions.len());
        for r in 0..self.regions.len() {
            let (earlier, rest) = self.regions.split_at_mut(r);
            let reg = &mut rest[0];
            let (ii, fc) = (&reg.i, &reg.fc);
            let fd: Vec<usize> = fc.iter().map(|&q| f[q]).collect();
            let twin = earlier
                .iter()
                .enumerate()
                .filter(|(_, o)| o.twin_of.is_none())
                .find_map(|(k, o)| twin_columns(d, f, o, ii, &fd).map(|cols| (k, cols)));
            reg.twin_of = twin.as_ref().map(|(k, _)| *k);
            reg.pair = None;
            if let Some((o, cols)) = twin {
                earlier[o].pair = earlier[o].pair.or(Some(r));
                // the interface DOFs in the order of the twin's W and D_FI
                reg.fc = cols.iter().map(|&k| reg.fc[k]).collect();
            }
            let (ii, fc) = (&reg.i, &reg.fc);
            let t = match reg.twin_of {
                Some(o) => {
                    (reg.lu, reg.W, reg.DFI) = (DenseLu::empty(), Mat::zeros(0, 0), Mat::zeros(0, 0));
                    products[o].clone()
                }
                None => {
                    if !reg.lu.factor(
                        Mat::from_fn(ii.len(), ii.len(), |r, c| d[(ii[r], ii[c])]),
                        &mut self.mem,
                    ) {
                        return false;
                    }
                    reg.W = Mat::from_fn(ii.len(), fc.len(), |r, c| d[(ii[r], fd[c])]);
                    reg.lu.solve(reg.W.as_mut(), &mut self.mem);
                    reg.DFI = Mat::from_fn(fc.len(), ii.len(), |r, c| d[(fd[r], ii[c])]);
                    let mut t = Mat::zeros(fc.len(), fc.len());
                    matmul(
                        t.as_mut(),
                        Accum::Replace,
                        reg.DFI.as_ref(),
                        reg.W.as_ref(),
                        1.0,
                        Par::Seq,
                    );
                    t
                }
            };
            for (c, &qc) in fc.iter().enumerate() {
                for (r, &qr) in fc.iter().enumerate() {
                    self.T[(qr, qc)] += t[(r, c)];
                }
            }
            products.push(t);
        }
        self.d_prev = Some(d.to_owned());
        true
    }

    /// `x ← S⁻¹ x` for the columns of `x` (`n × ncols`): its two
    /// triangular halves, [`solve_lower`](Self::solve_lower) and
    /// [`solve_upper`](Self::solve_upper).
    #[cfg(test)]
    pub fn solve(&mut self, mut x: MatMut<'_, f64>) {
        self.solve_lower(x.as_mut());
        self.solve_upper(x);
    }

    /// `x ← S_L⁻¹ x` for the factors `S = S_L S_U`, `S_L = [D_II 0; D_FI
    /// S_F]`, `S_U = [I W; 0 I]`: `z_I = D_II⁻¹ g_I` on every region's
    /// DOFs and `x_F = S_F⁻¹ (g_F − D_FI z_I)` on the interface. The
    /// scratch grows to the widest block seen (none after the first solve
    /// of a width). A region where every column is zero (a broken bond's
    /// column of the split, nonzero on the interface alone: `schur`) has
    /// `z = 0`: its LU and D_FI are not read.
    pub fn solve_lower(&mut self, mut x: MatMut<'_, f64>) {
        let ncols = x.ncols();
        let nf = self.f.len();
        // z = D_II⁻¹ g_I, region by region (a region and its twin together)
        for reg in &mut self.regions {
            reg.zero = reg.gather(x.as_ref(), ncols);
        }
        for r in 0..self.regions.len() {
            let (earlier, rest) = self.regions.split_at_mut(r);
            let (reg, later) = rest.split_first_mut().expect("region r");
            if reg.zero {
                continue;
            }
            match (reg.twin_of, reg.pair) {
                (Some(o), _) if ncols == 1 && earlier[o].pair == Some(r) && !earlier[o].zero => {
                    // solved with its pair below
                }
                (Some(o), _) => earlier[o].lu.solve(reg.z.as_mut().subcols_mut(0, ncols), &mut self.mem),
                (None, Some(t)) if ncols == 1 && !later[t - r - 1].zero => {
                    let twin = &mut later[t - r - 1];
                    reg.lu
                        .solve_pair(first_column(&mut reg.z), first_column(&mut twin.z), &mut self.mem);
                    twin.scatter(x.as_mut(), ncols);
                }
                (None, _) => reg.lu.solve(reg.z.as_mut().subcols_mut(0, ncols), &mut self.mem),
            }
            reg.scatter(x.as_mut(), ncols);
        }
        // x_F = S_F⁻¹ (g_F − Σ D_FI z)
        if self.g.ncols() < ncols {
            self.g = Mat::zeros(nf, ncols);
        }
        for c in 0..ncols {
            for (q, &k) in self.f.iter().enumerate() {
                self.g[(q, c)] = x[(k, c)];
            }
        }
        self.grow_border_scratch(ncols);
        for reg in self.regions.iter().filter(|r| !r.zero) {
            let dfi = reg.twin_of.map_or(&reg.DFI, |o| &self.regions[o].DFI);
            let mut prod = self.prod.as_mut().submatrix_mut(0, 0, reg.fc.len(), ncols);
            let z = reg.z.as_ref().subcols(0, ncols);
            matmul(prod.as_mut(), Accum::Replace, dfi.as_ref(), z, 1.0, Par::Seq);
            for c in 0..ncols {
                for (r, &q) in reg.fc.iter().enumerate() {
                    self.g[(q, c)] -= prod[(r, c)];
                }
            }
        }
        self.s_f.solve(self.g.as_mut().subcols_mut(0, ncols), &mut self.mem);
        for c in 0..ncols {
            for (q, &k) in self.f.iter().enumerate() {
                x[(k, c)] = self.g[(q, c)];
            }
        }
    }

    /// `x ← S_U⁻¹ x` ([`solve_lower`](Self::solve_lower)'s factors):
    /// `x_I = z_I − W x_F`, the interface's part as it is.
    pub fn solve_upper(&mut self, mut x: MatMut<'_, f64>) {
        let ncols = x.ncols();
        self.grow_border_scratch(ncols);
        for r in 0..self.regions.len() {
            let (earlier, rest) = self.regions.split_at_mut(r);
            let reg = &mut rest[0];
            reg.gather(x.as_ref(), ncols);
            let mut gf = self.gf.as_mut().submatrix_mut(0, 0, reg.fc.len(), ncols);
            for c in 0..ncols {
                for (r, &q) in reg.fc.iter().enumerate() {
                    gf[(r, c)] = x[(self.f[q], c)];
                }
            }
            let w = reg.twin_of.map_or(&reg.W, |o| &earlier[o].W);
            let z = reg.z.as_mut().subcols_mut(0, ncols);
            matmul(z, Accum::Add, w.as_ref(), gf.as_ref(), -1.0, Par::Seq);
            reg.scatter(x.as_mut(), ncols);
        }
    }

    /// `x ← S_U⁻ᵀ x`: `x_F ← x_F − Wᵀ x_I`, the regions' parts as they
    /// are; a region where x is zero adds nothing.
    pub fn solve_upper_transpose(&mut self, mut x: MatMut<'_, f64>) {
        let ncols = x.ncols();
        self.grow_border_scratch(ncols);
        for r in 0..self.regions.len() {
            let (earlier, rest) = self.regions.split_at_mut(r);
            let reg = &mut rest[0];
            if reg.gather(x.as_ref(), ncols) {
                continue;
            }
            let w = reg.twin_of.map_or(&reg.W, |o| &earlier[o].W);
            let z = reg.z.as_ref().subcols(0, ncols);
            let mut prod = self.prod.as_mut().submatrix_mut(0, 0, reg.fc.len(), ncols);
            matmul(prod.as_mut(), Accum::Replace, w.transpose(), z, 1.0, Par::Seq);
            for c in 0..ncols {
                for (r, &q) in reg.fc.iter().enumerate() {
                    x[(self.f[q], c)] -= prod[(r, c)];
                }
            }
        }
    }

    /// The scratch of the borders' products, for `ncols` columns.
    fn grow_border_scratch(&mut self, ncols: usize) {
        let widest = self.regions.iter().map(|r| r.fc.len()).max().unwrap_or(0);
        if self.prod.nrows() < widest || self.prod.ncols() < ncols {
            self.prod = Mat::zeros(widest, ncols);
            self.gf = Mat::zeros(widest, ncols);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::linalg::solvers::Solve;

    /// A dense S of three regions and an interface, with couplings only through the interface,
    /// as a BEM-PD model's dense block has; `shift` makes the interface
    /// block differ (a refactor after a break).
    fn bordered(shift: f64) -> (Mat<f64>, Vec<usize>) {
        // regions of 7, 7 and 5 DOFs, interleaved with 6 interface DOFs
        let region = [
            0, 1, 0, 2, 1, 0, 3, 1, 2, 0, 3, 1, 0, 2, 1, 0, 3, 1, 2, 0, 1, 3, 2, 3, 3,
        ];
        let n = region.len();
        let f: Vec<usize> = (0..n).filter(|&k| region[k] == 3).collect();
        let order = |k: usize| (0..k).filter(|&j| region[j] == region[k]).count() as f64;
        let s = Mat::from_fn(n, n, |i, j| {
            let (ri, rj) = (region[i], region[j]);
            let (oi, oj) = (order(i), order(j));
            if ri == 3 && rj == 3 {
                // interface block: diagonally strong, unsymmetric
                if i == j {
                    9.0 + shift
                } else {
                    0.4 * (1.1 * oi - 0.7 * oj).sin() + shift * 0.1
                }
            } else if ri == rj || ri == 3 || rj == 3 {
                // a region's block (regions 0 and 1 of equal values) and
                // its rows and columns of the interface (region 2 couples
                // to the first three interface DOFs only)
                let reg = if ri == 3 { rj } else { ri };
                if (ri == 3 && reg == 2 && oi >= 3.0) || (rj == 3 && reg == 2 && oj >= 3.0) {
                    return 0.0;
                }
                let base = if reg == 2 { 0.3 } else { 0.0 };
                if i == j {
                    6.0 + base
                } else {
                    0.5 * (0.9 * oi + 1.7 * oj + base + if ri == 3 { 2.0 } else { 0.0 }).cos()
                }
            } else {
                0.0
            }
        });
        (s, f)
    }

    /// The substitution that skips the zeros at the ends of the factors'
    /// columns gives the same bits as one over the whole columns (an axpy
    /// with a zero leaves y alone), on a banded matrix whose LU keeps most
    /// of its zeros there: the packed factors hold fewer than a third of
    /// the n² entries. At 42 DOFs by blocks of `BLOCK` columns (42 is not a
    /// multiple: the last blocks are narrower), at 44 by whole blocks
    /// (`substitute4_avx2` where the CPU has AVX2), at 300
    /// (720 KB of n² entries) one column at a time. Each with a right-hand
    /// side zero on its first rows, whose first blocks update nothing.
    #[test]
    fn trimmed_substitution_has_the_bits_of_the_whole_one() {
        for (n, width) in [(42, BLOCK), (44, BLOCK), (300, 1)] {
            trimmed_substitution_at(n, width);
        }
    }

    /// The four-column update in AVX2 vectors has the bits of the fused
    /// scalar one (`sub::<true>`, the columns in order on each row), at
    /// every length from 0 to 13 (whole vectors and tails of 1–3 rows).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_vector_update_has_the_bits_of_the_fused_scalar_one() {
        if !crate::cpu::has_avx2_fma() {
            return;
        }
        for len in 0..14 {
            let col = |k: usize| -> Vec<f64> { (0..len).map(|i| ((3 * i + 7 * k) as f64).sin()).collect() };
            let c = [col(0), col(1), col(2), col(3)];
            let a = [0.3, -1.7, 2.9e-3, 41.0];
            let y0: Vec<f64> = (0..len).map(|i| (i as f64 + 0.5).cos()).collect();
            let mut y = y0.clone();
            // SAFETY: the CPU has AVX2 and FMA (checked above)
            unsafe { update4_avx2(&mut y, [&c[0], &c[1], &c[2], &c[3]], a) };
            for i in 0..len {
                let want = (0..4).fold(y0[i], |v, k| sub::<true>(v, c[k][i], a[k]));
                assert_eq!(y[i].to_bits(), want.to_bits(), "len {len}, row {i}");
            }
        }
    }

    /// A span grows to a multiple of four rows, first past its end, then
    /// before its start, never out of the rows there are; an empty one
    /// stays empty (its block updates nothing).
    #[test]
    fn spans_are_padded_to_whole_vectors_within_their_rows() {
        assert_eq!(padded(3..8, 20), 3..11);
        assert_eq!(padded(3..8, 9), 1..9);
        assert_eq!(padded(0..3, 3), 0..3);
        assert_eq!(padded(4..8, 20), 4..8);
        assert_eq!(padded(5..5, 20), 5..5);
    }

    fn trimmed_substitution_at(n: usize, width: usize) {
        // bandwidth 3, unsymmetric, rows of very different scales (as the
        // BEM traction rows): the row scaling and the pivoting both act
        let m = Mat::from_fn(n, n, |i, j| {
            let d = i.abs_diff(j);
            let scale = if i % 7 == 0 { 1e12 } else { 1.0 };
            scale
                * match d {
                    0 => 4.0 + (i as f64 * 0.3).sin(),
                    1..=3 => 0.7 * ((i * 3 + j) as f64).cos(),
                    _ => 0.0,
                }
        });
        let mut lu = DenseLu::empty();
        let mut mem = Scratch::default();
        assert!(lu.factor(m.clone(), &mut mem));
        assert_eq!(lu.width, width);
        assert_eq!(lu.whole_blocks, width == BLOCK && n.is_multiple_of(BLOCK));
        assert!(lu.packed_len() * 3 < n * n, "{} of {}", lu.packed_len(), n * n);
        for zeros in [0, 9] {
            substitution_of(&m, &lu, &mut mem, zeros);
        }
    }

    /// [`trimmed_substitution_at`] for the right-hand side `sin(0.77 i)`,
    /// zero on its first `zeros` rows.
    fn substitution_of(m: &Mat<f64>, lu: &DenseLu, mem: &mut Scratch, zeros: usize) {
        let n = m.nrows();
        let b: Vec<f64> = (0..n)
            .map(|i| if i < zeros { 0.0 } else { (i as f64 * 0.77).sin() })
            .collect();
        let mut x = Mat::from_fn(n, 1, |i, _| b[i]);
        lu.solve(x.as_mut(), mem);
        // the whole columns of L and U, in the same order and with the same
        // operations as `substitute` (which multiplies by the reciprocals of
        // U's diagonal: a division sat on the chain from column to column)
        let mut y: Vec<f64> = lu.perm.iter().map(|&p| lu.row_scale[p] * b[p]).collect();
        let fma = cfg!(target_arch = "x86_64") && crate::cpu::has_avx2_fma();
        let axpy = |yi: f64, c: f64, a: f64| if fma { c.mul_add(-a, yi) } else { yi - c * a };
        for j in 0..n {
            let yj = y[j];
            if yj != 0.0 {
                for (i, yi) in y.iter_mut().enumerate().skip(j + 1) {
                    *yi = axpy(*yi, lu.lu[(i, j)], yj);
                }
            }
        }
        for j in (0..n).rev() {
            let yj = y[j] * lu.lu[(j, j)].recip();
            y[j] = yj;
            if yj != 0.0 {
                for (i, yi) in y[..j].iter_mut().enumerate() {
                    *yi = axpy(*yi, lu.lu[(i, j)], yj);
                }
            }
        }
        for i in 0..n {
            assert_eq!(x[(i, 0)].to_bits(), y[i].to_bits(), "row {i}");
        }
        // and it solves: M x = b to round-off of the scaled rows
        let r = m * &x;
        for i in 0..n {
            let scale = if i % 7 == 0 { 1e12 } else { 1.0 };
            assert!((r[(i, 0)] - b[i]).abs() <= 1e-13 * scale, "row {i}");
        }
    }

    fn pattern(s: &Mat<f64>) -> Vec<(usize, usize)> {
        let n = s.nrows();
        (0..n)
            .flat_map(|j| (0..n).map(move |i| (i, j)))
            .filter(|&(i, j)| s[(i, j)] != 0.0)
            .collect()
    }

    /// `S⁻¹ b` by a dense LU of the whole S.
    fn dense_solve(s: &Mat<f64>, b: &Mat<f64>) -> Mat<f64> {
        s.partial_piv_lu().solve(b)
    }

    fn rel_diff(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
        (a - b).norm_max() / b.norm_max()
    }

    /// The two levels find the regions and solve as one LU of the whole block: both are backward stable on
    /// this well-conditioned matrix (condition ~10), so they agree to
    /// ~1e-15 (1e-13 allowed); one and two right-hand sides, and after a
    /// change of the interface block alone (a refactor that keeps the
    /// regions' factors).
    /// True when every column of `x` is zero off the interface.
    fn on_interface(e: &RegionElimination, x: MatRef<'_, f64>) -> bool {
        e.regions
            .iter()
            .all(|reg| (0..x.ncols()).all(|c| reg.i.iter().all(|&i| x[(i, c)] == 0.0)))
    }

    #[test]
    fn right_hand_sides_on_the_interface_skip_the_regions_lus() {
        // the same well-conditioned system as below: both ways backward
        // stable, so they agree to round-off (1e-13 allowed)
        let (s, f) = bordered(0.0);
        let n = s.nrows();
        let mut e = RegionElimination::new(n, &f, pattern(&s).into_iter());
        let s_ff = Mat::from_fn(f.len(), f.len(), |i, j| s[(f[i], f[j])]);
        assert!(e.factor(s.as_ref(), s_ff.as_ref()));
        let mut b = Mat::<f64>::zeros(n, 3);
        for (q, &k) in f.iter().enumerate() {
            for c in 0..3 {
                b[(k, c)] = (q as f64 * 0.61 + c as f64).cos();
            }
        }
        assert!(on_interface(&e, b.as_ref()));
        let want = dense_solve(&s, &b);
        let mut x = b.clone();
        e.solve(x.as_mut());
        assert!(e.regions.iter().all(|r| r.zero), "no region's LU was read");
        assert!(rel_diff(&x, &want) < 1e-13, "{:e}", rel_diff(&x, &want));
        let mut x1 = b.subcols(1, 1).to_owned();
        e.solve(x1.as_mut());
        assert!(rel_diff(&x1, &want.subcols(1, 1).to_owned()) < 1e-13);
        b[(e.regions[0].i[0], 2)] = 1.0;
        assert!(!on_interface(&e, b.as_ref()), "an entry off the interface");
    }

    #[test]
    fn two_levels_solve_as_one_lu_of_the_block() {
        let (s, f) = bordered(0.0);
        let n = s.nrows();
        let mut e = RegionElimination::new(n, &f, pattern(&s).into_iter());
        assert_eq!(e.regions(), 3);
        let s_ff = Mat::from_fn(f.len(), f.len(), |i, j| s[(f[i], f[j])]);
        assert!(e.factor(s.as_ref(), s_ff.as_ref()));
        let b = Mat::from_fn(n, 2, |i, c| (i as f64 * 0.37 + c as f64).sin() + 0.1);
        let want = dense_solve(&s, &b);
        let mut x = b.clone();
        e.solve(x.as_mut());
        assert!(rel_diff(&x, &want) < 1e-13, "{:e}", rel_diff(&x, &want));
        let mut x1 = b.subcols(0, 1).to_owned();
        e.solve(x1.as_mut());
        assert!(rel_diff(&x1, &want.subcols(0, 1).to_owned()) < 1e-13);
        // the interface block changes: the regions' part of D did not
        let (s2, _) = bordered(0.5);
        let region_lu = e.regions[0].lu.lu.clone();
        let s_ff = Mat::from_fn(f.len(), f.len(), |i, j| s2[(f[i], f[j])]);
        assert!(e.factor(s2.as_ref(), s_ff.as_ref()));
        assert!(e.regions[0].lu.lu == region_lu, "the regions' LUs are kept");
        let want = dense_solve(&s2, &b);
        let mut x = b.clone();
        e.solve(x.as_mut());
        assert!(rel_diff(&x, &want) < 1e-13, "{:e}", rel_diff(&x, &want));
    }

    /// Two regions whose blocks are equal, the second one's interface
    /// DOFs coupled in another order (as Kalthoff–Winkler's outer
    /// rectangles, whose notch twin nodes are numbered last), and a third
    /// region of other values: the second takes the first's LU, W and D_FI
    /// (the solve reads two region LUs, not three), its one-column solves
    /// take the LU together with the first's (260 DOFs: factors of 540 KB,
    /// substituted one column at a time), and the solves, of one and of
    /// two columns, agree with a dense LU of the whole block to round-off
    /// (well conditioned, diagonally dominant: ~1e-15, 1e-13 allowed).
    #[test]
    fn congruent_regions_share_one_lu_and_solve_as_the_whole_block() {
        let (m, nf) = (260, 8);
        let perm = [3, 0, 6, 1, 7, 2, 5, 4];
        let n = 2 * m + 40 + nf;
        let f: Vec<usize> = (n - nf..n).collect();
        // (region, local index) of a DOF; region 3 is the interface
        let place = |k: usize| match k {
            k if k < m => (0, k),
            k if k < 2 * m => (1, k - m),
            k if k < 2 * m + 40 => (2, k - 2 * m),
            k => (3, k - (n - nf)),
        };
        // the second region meets interface DOF q as the first meets perm[q]
        let seen_as = |reg: usize, q: usize| if reg == 1 { perm[q] } else { q };
        let s = Mat::from_fn(n, n, |i, j| {
            let ((ri, a), (rj, b)) = (place(i), place(j));
            let base = if ri == 2 || rj == 2 { 0.7 } else { 0.0 };
            match (ri, rj) {
                (3, 3) if a == b => 9.0,
                (3, 3) => 0.3 * ((a * 5 + b) as f64).sin(),
                (r, 3) if r < 3 => 0.4 * ((a * 3 + seen_as(r, b)) as f64 * 0.37 + base).cos() / 16.0,
                (3, r) if r < 3 => 0.4 * ((b * 7 + seen_as(r, a)) as f64 * 0.29 + base).sin() / 16.0,
                (r, q) if r == q && a == b => 6.0 + base,
                (r, q) if r == q => ((a * 13 + b * 7) as f64 * 0.011 + base).cos() / m as f64,
                _ => 0.0,
            }
        });
        let mut e = RegionElimination::new(n, &f, pattern(&s).into_iter());
        assert_eq!(e.regions(), 3);
        let s_ff = Mat::from_fn(nf, nf, |i, j| s[(f[i], f[j])]);
        assert!(e.factor(s.as_ref(), s_ff.as_ref()));
        let twins: Vec<Option<usize>> = e.regions.iter().map(|r| r.twin_of).collect();
        assert_eq!(twins, [None, Some(0), None]);
        assert_eq!(e.regions[0].pair, Some(1));
        assert_eq!(e.regions[0].lu.width, 1);
        assert_eq!(e.factor_nnz(), m * (m + 2 * nf) + 40 * (40 + 2 * nf) + nf * nf);
        let b = Mat::from_fn(n, 2, |i, c| (i as f64 * 0.37 + c as f64).sin() + 0.1);
        let want = dense_solve(&s, &b);
        let mut x = b.clone();
        e.solve(x.as_mut());
        assert!(rel_diff(&x, &want) < 1e-13, "{:e}", rel_diff(&x, &want));
        for c in 0..2 {
            let mut x1 = b.subcols(c, 1).to_owned();
            e.solve(x1.as_mut());
            let d = rel_diff(&x1, &want.subcols(c, 1).to_owned());
            assert!(d < 1e-13, "column {c}: {d:e}");
        }
        // the pair's substitution has the bits of two single ones
        let lu = &e.regions[0].lu;
        let mut mem = Scratch::default();
        let (mut y1, mut y2): (Vec<f64>, Vec<f64>) = (
            (0..m).map(|i| (i as f64).cos()).collect(),
            (0..m).map(|i| (i % 5) as f64).collect(),
        );
        let (mut z1, mut z2) = (y1.clone(), y2.clone());
        lu.solve_pair(&mut y1, &mut y2, &mut mem);
        lu.solve_column(&mut z1, &mut mem.column);
        lu.solve_column(&mut z2, &mut mem.column);
        assert!(y1
            .iter()
            .zip(&z1)
            .chain(y2.iter().zip(&z2))
            .all(|(p, q)| p.to_bits() == q.to_bits()));
    }

    /// The halves of the solve are the factors `S_L = [D_II 0; D_FI S_F]`
    /// and `S_U = [I W; 0 I]`: the lower one solves `D_II z_I = g_I` on the
    /// regions, the upper one leaves the interface's part as it is, the
    /// transposed upper one the regions' parts, and `yᵀ S_U⁻¹ x = (S_U⁻ᵀ
    /// y)ᵀ x`. Tolerances: round-off of solves of this well-conditioned
    /// block (1e-13, as the test above).
    #[test]
    fn the_halves_are_the_block_triangular_factors() {
        let (s, f) = bordered(0.0);
        let n = s.nrows();
        let mut e = RegionElimination::new(n, &f, pattern(&s).into_iter());
        let s_ff = Mat::from_fn(f.len(), f.len(), |i, j| s[(f[i], f[j])]);
        assert!(e.factor(s.as_ref(), s_ff.as_ref()));
        let b = Mat::from_fn(n, 1, |i, _| (i as f64 * 0.37).sin() + 0.1);
        let mut y = b.clone();
        e.solve_lower(y.as_mut());
        for reg in &e.regions {
            for (r, &i) in reg.i.iter().enumerate() {
                let dz: f64 = reg.i.iter().map(|&j| s[(i, j)] * y[(j, 0)]).sum();
                assert!((dz - b[(i, 0)]).abs() < 1e-13, "row {r} of D_II z = g_I");
            }
        }
        let mut x = y.clone();
        e.solve_upper(x.as_mut());
        for &k in &f {
            assert_eq!(x[(k, 0)], y[(k, 0)], "S_U⁻¹ leaves F");
        }
        assert!(rel_diff(&x, &dense_solve(&s, &b)) < 1e-13);
        let w = Mat::from_fn(n, 1, |i, _| (i as f64 * 0.91).cos());
        let mut wt = w.clone();
        e.solve_upper_transpose(wt.as_mut());
        let is_f = |k: usize| f.contains(&k);
        for k in (0..n).filter(|&k| !is_f(k)) {
            assert_eq!(wt[(k, 0)], w[(k, 0)], "S_U⁻ᵀ leaves the regions");
        }
        let mut ux = b.clone();
        e.solve_upper(ux.as_mut());
        let lhs: f64 = (0..n).map(|i| w[(i, 0)] * ux[(i, 0)]).sum();
        let rhs: f64 = (0..n).map(|i| wt[(i, 0)] * b[(i, 0)]).sum();
        assert!((lhs - rhs).abs() < 1e-13 * lhs.abs().max(1.0), "{lhs} against {rhs}");
    }

    /// A singular region block is reported (the caller falls back to the
    /// sparse LU).
    #[test]
    fn a_singular_region_fails_the_factorization() {
        let (mut s, f) = bordered(0.0);
        let n = s.nrows();
        let first: Vec<usize> = (0..n).filter(|k| !f.contains(k)).take(2).collect();
        // two equal rows in the first region's block and its border
        for j in 0..n {
            s[(first[1], j)] = s[(first[0], j)];
        }
        let mut e = RegionElimination::new(n, &f, pattern(&s).into_iter());
        let s_ff = Mat::from_fn(f.len(), f.len(), |i, j| s[(f[i], f[j])]);
        assert!(!e.factor(s.as_ref(), s_ff.as_ref()));
    }
}
