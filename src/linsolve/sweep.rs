//! One right-hand side through a supernodal Cholesky factor `L` (faer's
//! storage), by our own loops: `x ← L⁻¹ x` and `x ← L⁻ᵀ x`.
//!
//! A supernode of width `w` holds its columns dense over the `w` rows of
//! its diagonal block and the `m` rows of its pattern below, one
//! contiguous column each. The forward sweep reads every column once, as
//! one contiguous axpy over the block and the pattern together, and
//! scatters the pattern's part from a buffer beside the block's; the
//! backward sweep gathers the pattern's entries of `x` into that buffer,
//! takes every column's dot product with them (independent of each
//! other), then solves the block's triangle four columns at a time.
//! faer's own single-column solve makes a recursive dense triangular solve
//! and a matrix–vector product per supernode, whose set-up costs more than
//! the arithmetic on the small supernodes of the PD lattices (PERFORMANCE.md
//! §1). The loops are compiled for AVX2 and FMA where the CPU has them.
//! Each column multiplies by the reciprocal of its diagonal entry, which
//! does not wait for the sweep, where a division would sit on the chain
//! from one column to the next (3 % of the PD-only runs' stepping).

use faer::sparse::linalg::cholesky::supernodal::SupernodalLltRef;

use super::sub;

/// Scratch for the sweeps: the block's and the pattern's entries of `x`.
#[derive(Default)]
pub(super) struct Sweep {
    buf: Vec<f64>,
}

impl Sweep {
    /// `x ← L⁻¹ x` (x in the factor's order).
    pub(super) fn forward(&mut self, llt: SupernodalLltRef<'_, usize, f64>, x: &mut [f64]) {
        self.forward_nodes(llt, None, x)
    }

    /// `x ← L⁻¹ x` through the supernodes `nodes` only (ascending; None:
    /// all), for an x that is zero on the others' block rows and stays
    /// so (a sparse right-hand side and the supernodes it reaches).
    pub(super) fn forward_nodes(
        &mut self,
        llt: SupernodalLltRef<'_, usize, f64>,
        nodes: Option<&[usize]>,
        x: &mut [f64],
    ) {
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features the function is compiled for
            unsafe { forward_avx2(llt, nodes, x, &mut self.buf) };
            return;
        }
        forward::<false>(llt, nodes, x, &mut self.buf);
    }

    /// `x ← L⁻ᵀ x` (x in the factor's order).
    pub(super) fn backward(&mut self, llt: SupernodalLltRef<'_, usize, f64>, x: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features the function is compiled for
            unsafe { backward_avx2(llt, x, &mut self.buf) };
            return;
        }
        backward::<false>(llt, x, &mut self.buf);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn forward_avx2(llt: SupernodalLltRef<'_, usize, f64>, nodes: Option<&[usize]>, x: &mut [f64], buf: &mut Vec<f64>) {
    forward::<true>(llt, nodes, x, buf)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn backward_avx2(llt: SupernodalLltRef<'_, usize, f64>, x: &mut [f64], buf: &mut Vec<f64>) {
    backward::<true>(llt, x, buf)
}

/// Column `j` of a supernode's values (its block and pattern rows).
#[inline(always)]
fn column<'a>(v: faer::MatRef<'a, f64>, j: usize) -> &'a [f64] {
    v.col(j)
        .try_as_col_major()
        .expect("a supernode's columns are contiguous")
        .as_slice()
}

/// Supernodes in ascending order (children before parents): with
/// `b = [x_block; 0]`, column j divides `b_j` by `L_jj` and takes
/// `b_j L_(j+1.., j)` from the rest; then the pattern's part of b (minus
/// the products) is added to x.
#[inline(always)]
fn forward<const FMA: bool>(
    llt: SupernodalLltRef<'_, usize, f64>,
    nodes: Option<&[usize]>,
    x: &mut [f64],
    buf: &mut Vec<f64>,
) {
    // plain loops: a closure here would not inherit the caller's AVX2 and
    // FMA (its mul_add would be a library call)
    match nodes {
        Some(nodes) => {
            for &s in nodes {
                forward_node::<FMA>(llt, s, x, buf);
            }
        }
        None => {
            for s in 0..llt.symbolic().n_supernodes() {
                forward_node::<FMA>(llt, s, x, buf);
            }
        }
    }
}

/// Supernode `s` of [`forward`].
#[inline(always)]
fn forward_node<const FMA: bool>(llt: SupernodalLltRef<'_, usize, f64>, s: usize, x: &mut [f64], buf: &mut Vec<f64>) {
    let node = llt.supernode(s);
    let (start, pattern, v) = (node.start(), node.pattern(), node.val());
    let w = v.ncols();
    buf.clear();
    buf.extend_from_slice(&x[start..start + w]);
    buf.resize(w + pattern.len(), 0.0);
    // two columns a pass over the rows below them: each entry takes column
    // j's update, then column j + 1's, as one column at a time would (plain
    // loops and functions: closures here might not inherit AVX2 and FMA)
    let mut j = 0;
    while j + 2 <= w {
        let (c0, c1) = (column(v, j), column(v, j + 1));
        let b0 = buf[j] * c0[j].recip();
        buf[j] = b0;
        let t = if b0 != 0.0 {
            sub::<FMA>(buf[j + 1], c0[j + 1], b0)
        } else {
            buf[j + 1]
        };
        let b1 = t * c1[j + 1].recip();
        buf[j + 1] = b1;
        let (below, p, q) = (&mut buf[j + 2..], &c0[j + 2..], &c1[j + 2..]);
        match (b0 != 0.0, b1 != 0.0) {
            (true, true) => {
                for ((b, &p), &q) in below.iter_mut().zip(p).zip(q) {
                    *b = sub::<FMA>(sub::<FMA>(*b, p, b0), q, b1);
                }
            }
            (true, false) => {
                for (b, &p) in below.iter_mut().zip(p) {
                    *b = sub::<FMA>(*b, p, b0);
                }
            }
            (false, true) => {
                for (b, &q) in below.iter_mut().zip(q) {
                    *b = sub::<FMA>(*b, q, b1);
                }
            }
            (false, false) => {}
        }
        j += 2;
    }
    if j < w {
        let col = column(v, j);
        let bj = buf[j] * col[j].recip();
        buf[j] = bj;
        if bj != 0.0 {
            for (b, &c) in buf[j + 1..].iter_mut().zip(&col[j + 1..]) {
                *b = sub::<FMA>(*b, c, bj);
            }
        }
    }
    x[start..start + w].copy_from_slice(&buf[..w]);
    for (&r, b) in pattern.iter().zip(&buf[w..]) {
        x[r] += b;
    }
}

/// Supernodes in descending order: with `b = [y_block; x_pattern]` (the
/// pattern's rows already solved), first `b_j −= L_(pattern, j) · x_pattern`
/// for every column (independent dot products), then the block's
/// triangle, last column first: `b_j = (b_j − L_(j+1..w, j) · b_(j+1..w)) / L_jj`.
#[inline(always)]
fn backward<const FMA: bool>(llt: SupernodalLltRef<'_, usize, f64>, x: &mut [f64], buf: &mut Vec<f64>) {
    let sym = llt.symbolic();
    for s in (0..sym.n_supernodes()).rev() {
        let node = llt.supernode(s);
        let (start, pattern, v) = (node.start(), node.pattern(), node.val());
        let w = v.ncols();
        buf.clear();
        buf.extend_from_slice(&x[start..start + w]);
        buf.extend(pattern.iter().map(|&r| x[r]));
        let (top, below) = buf.split_at_mut(w);
        if !pattern.is_empty() {
            for (j, t) in top.iter_mut().enumerate() {
                *t -= dot::<FMA>(&column(v, j)[w..], below);
            }
        }
        // the triangle, last columns first, four at a time: their dot
        // products with the rows already solved are independent of each
        // other (one chain per four columns instead of one per column),
        // then their own 4 × 4 triangle
        let mut end = w;
        while end >= 4 {
            let j0 = end - 4;
            if end < w {
                // (listed: an array `map` was once left a call per block)
                let c = [
                    &column(v, j0)[end..w],
                    &column(v, j0 + 1)[end..w],
                    &column(v, j0 + 2)[end..w],
                    &column(v, j0 + 3)[end..w],
                ];
                let d = dot4::<FMA>(c, &top[end..w]);
                for k in 0..4 {
                    top[j0 + k] -= d[k];
                }
            }
            for j in (j0..end).rev() {
                let col = column(v, j);
                let mut t = top[j];
                for i in j + 1..end {
                    t -= col[i] * top[i];
                }
                top[j] = t * col[j].recip();
            }
            end = j0;
        }
        for j in (0..end).rev() {
            let col = column(v, j);
            let d = dot::<FMA>(&col[j + 1..w], &top[j + 1..]);
            top[j] = (top[j] - d) * col[j].recip();
        }
        x[start..start + w].copy_from_slice(top);
    }
}

/// `[c_k · x]_k` for four columns `c` of x's length (x read once).
#[inline(always)]
fn dot4<const FMA: bool>(c: [&[f64]; 4], x: &[f64]) -> [f64; 4] {
    assert!(c.iter().all(|ck| ck.len() == x.len()));
    #[cfg(target_arch = "x86_64")]
    if FMA {
        // SAFETY: FMA is set only in functions compiled for AVX2 and FMA,
        // called where the CPU has them; the lengths are equal
        return unsafe { dot4_fma(c, x) };
    }
    c.map(|ck| dot::<false>(ck, x))
}

/// [`dot4`] by AVX2 intrinsics: four independent sums, one register each.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn dot4_fma(c: [&[f64]; 4], x: &[f64]) -> [f64; 4] {
    use std::arch::x86_64::*;
    let n = x.len();
    let mut acc = [_mm256_setzero_pd(); 4];
    let mut i = 0;
    while i + 4 <= n {
        // SAFETY: i + 4 <= n, the length of x and of every column
        unsafe {
            let xv = _mm256_loadu_pd(x.as_ptr().add(i));
            for k in 0..4 {
                acc[k] = _mm256_fmadd_pd(_mm256_loadu_pd(c[k].as_ptr().add(i)), xv, acc[k]);
            }
        }
        i += 4;
    }
    let mut out = [0.0; 4];
    for k in 0..4 {
        let tail: f64 = x[i..].iter().zip(&c[k][i..]).map(|(a, b)| a * b).sum();
        out[k] = lanes_sum(acc[k]) + tail;
    }
    out
}

/// `Σ a_i b_i` with eight partial sums (two four-lane registers), in an
/// order fixed by the length; `FMA`: with AVX2 fused multiply-adds (the
/// caller is compiled for them).
#[inline(always)]
fn dot<const FMA: bool>(a: &[f64], b: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if FMA {
        // SAFETY: FMA is set only in functions compiled for AVX2 and FMA,
        // called where the CPU has them
        return unsafe { dot_fma(a, b) };
    }
    let n = a.len().min(b.len());
    let (ac, bc) = (a[..n].chunks_exact(8), b[..n].chunks_exact(8));
    let tail: f64 = ac.remainder().iter().zip(bc.remainder()).map(|(x, y)| x * y).sum();
    let mut s = [0.0; 8];
    for (x, y) in ac.zip(bc) {
        for k in 0..8 {
            s[k] += x[k] * y[k];
        }
    }
    (((s[0] + s[4]) + (s[1] + s[5])) + ((s[2] + s[6]) + (s[3] + s[7]))) + tail
}

/// [`dot`] by AVX2 intrinsics: the compiler's own vectorization of the
/// eight sums shuffled two-lane halves.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn dot_fma(a: &[f64], b: &[f64]) -> f64 {
    use std::arch::x86_64::*;
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut s0 = _mm256_setzero_pd();
    let mut s1 = _mm256_setzero_pd();
    let mut i = 0;
    while i + 8 <= n {
        // SAFETY: i + 8 <= n, the length of both slices
        unsafe {
            let (pa, pb) = (a.as_ptr().add(i), b.as_ptr().add(i));
            s0 = _mm256_fmadd_pd(_mm256_loadu_pd(pa), _mm256_loadu_pd(pb), s0);
            s1 = _mm256_fmadd_pd(_mm256_loadu_pd(pa.add(4)), _mm256_loadu_pd(pb.add(4)), s1);
        }
        i += 8;
    }
    let tail: f64 = a[i..].iter().zip(&b[i..]).map(|(x, y)| x * y).sum();
    lanes_sum(_mm256_add_pd(s0, s1)) + tail
}

/// `(v0 + v1) + (v2 + v3)` of a register's four lanes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn lanes_sum(v: std::arch::x86_64::__m256d) -> f64 {
    let mut lanes = [0.0; 4];
    // SAFETY: four f64 lanes into a four-element array
    unsafe { std::arch::x86_64::_mm256_storeu_pd(lanes.as_mut_ptr(), v) };
    (lanes[0] + lanes[1]) + (lanes[2] + lanes[3])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linsolve::faer::FaerCholesky;
    use crate::linsolve::LinearSolver;
    use sprs::TriMat;

    /// An SPD lattice matrix: 2 DOFs per node of an `nx × ny` grid, bonds
    /// to every node within two spacings (supernodes of many widths), and
    /// a diagonal.
    fn lattice(nx: isize, ny: isize) -> sprs::CsMat<f64> {
        let n = (2 * nx * ny) as usize;
        let mut t = TriMat::new((n, n));
        let node = |i: isize, j: isize| (i * ny + j) as usize;
        for (i, j) in (0..nx).flat_map(|i| (0..ny).map(move |j| (i, j))) {
            for (di, dj) in (-2..=2).flat_map(|di| (-2..=2).map(move |dj| (di, dj))) {
                let (i2, j2) = (i + di, j + dj);
                let r2 = di * di + dj * dj;
                if r2 == 0 || r2 > 4 || i2 < 0 || j2 < 0 || i2 >= nx || j2 >= ny || node(i2, j2) < node(i, j) {
                    continue;
                }
                let k = 1.0 / r2 as f64;
                for c in 0..2 {
                    let (p, q) = (2 * node(i, j) + c, 2 * node(i2, j2) + c);
                    t.add_triplet(p, p, k);
                    t.add_triplet(q, q, k);
                    t.add_triplet(p, q, -k);
                    t.add_triplet(q, p, -k);
                }
            }
        }
        for d in 0..n {
            t.add_triplet(d, d, 0.5 + (d % 7) as f64 * 0.1);
        }
        t.to_csc()
    }

    #[test]
    fn sweeps_solve_as_faers_split_solve() {
        let a = lattice(14, 9);
        let n = a.rows();
        let mut chol = FaerCholesky::supernodal();
        chol.factorize(&a).unwrap();
        let b: Vec<f64> = (0..n).map(|i| ((i * 37 % 11) as f64 - 5.0) * 0.3).collect();
        // faer's own solve: one column would take the sweeps too, two do not
        let mut want = [b.clone(), b.clone()].concat();
        chol.solve_many_in_place(&mut want, 2).unwrap();
        want.truncate(n);
        let mut x = b.clone();
        chol.forward_in_place(&mut x).unwrap();
        chol.backward_in_place(&mut x).unwrap();
        // the same arithmetic in another order: a few ulps of the solution
        // (|x| ~ 1, κ of this lattice ~ 1e2)
        let err = x.iter().zip(&want).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
        assert!(err < 1e-12, "split sweeps against faer's solve: {err:e}");
        // and A x = b
        let mut r = b.clone();
        for (c, col) in a.outer_iterator().enumerate() {
            for (i, &v) in col.iter() {
                r[i] -= v * x[c];
            }
        }
        let res = r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(res < 1e-12, "residual {res:e}");
    }

    #[test]
    fn both_builds_of_the_sweeps_match_faers_triangular_solves() {
        let a = lattice(17, 11);
        let n = a.rows();
        let mut chol = FaerCholesky::supernodal();
        chol.factorize(&a).unwrap();
        let llt = chol.supernodal_factor().unwrap();
        // a dense right-hand side, and one zero up to the second column of a
        // supernode past the first (as a load on a few nodes gives): the
        // forward sweep skips the pairs of columns whose values are both
        // zero, then meets a pair with only its second one nonzero
        let second = (1..llt.symbolic().n_supernodes())
            .map(|s| llt.supernode(s))
            .find(|node| node.val().ncols() >= 3)
            .map(|node| node.start() + 1)
            .expect("a supernode of three columns or more");
        for zeros in [0, second] {
            let y: Vec<f64> = (0..n)
                .map(|i| {
                    if i < zeros {
                        0.0
                    } else {
                        ((i * 53 % 17) as f64 - 8.0) * 0.1
                    }
                })
                .collect();
            sweeps_match_faers(llt, &y);
        }
        // supernodes wider than the eight sums of a dot product took part,
        // and odd ones, whose last column the forward sweep takes alone
        let widths: Vec<usize> = (0..llt.symbolic().n_supernodes())
            .map(|s| llt.supernode(s).val().ncols())
            .collect();
        assert!(widths.iter().any(|&w| w > 8), "widths {widths:?}");
        assert!(widths.iter().any(|&w| w % 2 == 1), "widths {widths:?}");
    }

    fn sweeps_match_faers(llt: SupernodalLltRef<'_, usize, f64>, y: &[f64]) {
        use faer::dyn_stack::{MemBuffer, MemStack};
        use faer::{Conj, MatMut, Par};
        let n = y.len();
        let faers = |backward: bool| {
            let mut x = y.to_vec();
            let mut mem = MemBuffer::new(llt.symbolic().solve_in_place_scratch::<f64>(1, Par::Seq));
            let (xm, stack) = (
                MatMut::from_column_major_slice_mut(&mut x, n, 1),
                MemStack::new(&mut mem),
            );
            if backward {
                llt.l_transpose_solve_with_conj(Conj::No, xm, Par::Seq, stack);
            } else {
                llt.l_solve_with_conj(Conj::No, xm, Par::Seq, stack);
            }
            x
        };
        let (want_f, want_b) = (faers(false), faers(true));
        let mut buf = Vec::new();
        let check = |got: &[f64], want: &[f64], what: &str| {
            // the same products summed in another order: ulps of |x| ~ 1
            let err = got.iter().zip(want).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
            assert!(err < 1e-13, "{what}: {err:e}");
        };
        let mut x = y.to_vec();
        forward::<false>(llt, None, &mut x, &mut buf);
        check(&x, &want_f, "portable forward");
        let mut x = y.to_vec();
        backward::<false>(llt, &mut x, &mut buf);
        check(&x, &want_b, "portable backward");
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::has_avx2_fma() {
            let mut x = y.to_vec();
            // SAFETY: the CPU has the features
            unsafe { forward_avx2(llt, None, &mut x, &mut buf) };
            check(&x, &want_f, "AVX2 forward");
            let mut x = y.to_vec();
            // SAFETY: the CPU has the features
            unsafe { backward_avx2(llt, &mut x, &mut buf) };
            check(&x, &want_b, "AVX2 backward");
        }
    }

    #[test]
    fn dot_sums_every_entry() {
        for n in [0, 3, 8, 13, 29] {
            let a: Vec<f64> = (0..n).map(|i| i as f64).collect();
            let b: Vec<f64> = (0..n).map(|i| (i % 3) as f64).collect();
            let want: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert_eq!(dot::<false>(&a, &b), want, "integers below 2^53: exact");
            #[cfg(target_arch = "x86_64")]
            if crate::cpu::has_avx2_fma() {
                // SAFETY: the CPU has the features
                assert_eq!(unsafe { dot_fma(&a, &b) }, want, "integers below 2^53: exact");
            }
        }
    }
}
