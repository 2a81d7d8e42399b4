//! An LU factorization that grows by bordering: the capacitance matrix of
//! the low-rank corrections ([`super::lowrank`]) gains rows and columns as
//! bonds break, and refactoring it from scratch at every step with a break
//! costs `(2/3) k³` where bordering the new block costs `O(k² m)` for m new
//! rows and columns.
//!
//! With `P₁ S₁₁ = L₁₁ U₁₁` the factors so far, the grown matrix
//! `S = [S₁₁ S₁₂; S₂₁ S₂₂]` factors as
//!
//! `P S = [L₁₁ 0; L₂₁ L₂₂] [U₁₁ U₁₂; 0 U₂₂]`, `U₁₂ = L₁₁⁻¹ P₁ S₁₂`,
//! `L₂₁ = P₂ S₂₁ U₁₁⁻¹`, `P₂ (S₂₂ − S₂₁ S₁₁⁻¹ S₁₂) = L₂₂ U₂₂`,
//!
//! `P = diag(P₁, P₂)`: rows are exchanged within the new block only (partial
//! pivoting on its Schur complement). The pivots are those of a block
//! elimination in the order the blocks came; for a capacitance matrix the
//! Schur complement of the old block is the capacitance of the new terms
//! against the matrix already corrected by the old ones, so it is as well
//! conditioned as that corrected matrix (for an SPD one it is SPD and the
//! elimination is Cholesky's, which needs no pivoting).
//!
//! Storage is by shells, one per index c: column c of U (rows 0..=c), then
//! row c of L (columns 0..c, its unit diagonal implied), so a new block
//! appends shells and a solve reads each shell once in each direction.

use super::dot4 as dot;
use crate::error::Error;

/// `P S = L U`, grown block by block.
#[derive(Default, Clone)]
pub struct BorderedLu {
    /// Shell c starts at `c * c` (so it holds `2c + 1` values).
    shells: Vec<f64>,
    /// Row i of the factors is row `perm[i]` of S.
    perm: Vec<usize>,
    /// Scratch for the new block.
    u12: Vec<f64>,
    l21: Vec<f64>,
    sigma: Vec<f64>,
}

impl BorderedLu {
    /// Order of the factored matrix.
    pub fn order(&self) -> usize {
        self.perm.len()
    }

    pub fn clear(&mut self) {
        self.shells.clear();
        self.perm.clear();
    }

    #[inline(always)]
    fn u(&self, r: usize, c: usize) -> f64 {
        self.shells[c * c + r]
    }

    /// Grows the factors to order `k_new`: `s(r, c)` gives the entries of
    /// S (any of the new rows or columns). An error when a pivot of the
    /// new block is zero or not finite (S is singular).
    pub fn extend(&mut self, k_new: usize, s: impl Fn(usize, usize) -> f64) -> Result<(), Error> {
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features the function is compiled for
            return unsafe { self.extend_avx2(k_new, s) };
        }
        self.extend_any(k_new, s)
    }

    /// [`extend`](Self::extend) compiled for AVX2: its dot products and
    /// updates four lanes to a vector instead of two (the same operations,
    /// so the same bits). On Kalthoff–Winkler at 2 mm the capacitance
    /// matrix's growth and solves were 9 % of the run's instructions.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn extend_avx2(&mut self, k_new: usize, s: impl Fn(usize, usize) -> f64) -> Result<(), Error> {
        self.extend_any(k_new, s)
    }

    #[inline(always)]
    fn extend_any(&mut self, k_new: usize, s: impl Fn(usize, usize) -> f64) -> Result<(), Error> {
        let k = self.order();
        assert!(k_new >= k, "the factors only grow");
        let m = k_new - k;
        if m == 0 {
            return Ok(());
        }
        // U₁₂ = L₁₁⁻¹ P₁ S₁₂ (k × m, column-major): forward substitution
        // with L's rows (each a run of its shell)
        self.u12.clear();
        for q in 0..m {
            let c = k + q;
            let start = self.u12.len();
            for i in 0..k {
                let row = &self.shells[i * i + i + 1..i * i + 2 * i + 1];
                let d = dot(row, &self.u12[start..start + i]);
                self.u12.push(s(self.perm[i], c) - d);
            }
        }
        // S₂₁ U₁₁⁻¹ (m × k, row-major): l U₁₁ = s, column j of U a run
        // (columns are never exchanged: factor column j is S's column j)
        self.l21.clear();
        for q in 0..m {
            let r = k + q;
            let start = self.l21.len();
            for j in 0..k {
                let col = &self.shells[j * j..j * j + j];
                let d = dot(col, &self.l21[start..start + j]);
                self.l21.push((s(r, j) - d) / self.u(j, j));
            }
        }
        // Σ = S₂₂ − L₂₁ U₁₂ (m × m, row-major)
        self.sigma.clear();
        for q in 0..m {
            for p in 0..m {
                let l = &self.l21[q * k..(q + 1) * k];
                let u = &self.u12[p * k..(p + 1) * k];
                self.sigma.push(s(k + q, k + p) - dot(l, u));
            }
        }
        // P₂ Σ = L₂₂ U₂₂ in place (partial pivoting), P₂ applied to L₂₁
        let mut rows: Vec<usize> = (0..m).collect();
        for j in 0..m {
            let piv = (j..m)
                .max_by(|&a, &b| self.sigma[a * m + j].abs().total_cmp(&self.sigma[b * m + j].abs()))
                .expect("j < m");
            if piv != j {
                for c in 0..m {
                    self.sigma.swap(j * m + c, piv * m + c);
                }
                rows.swap(j, piv);
            }
            let d = self.sigma[j * m + j];
            if d == 0.0 || !d.is_finite() {
                return Err(Error::Solver(
                    "low-rank update: the capacitance matrix is singular (the changed matrix is singular)".into(),
                ));
            }
            for i in j + 1..m {
                let f = self.sigma[i * m + j] / d;
                self.sigma[i * m + j] = f;
                for c in j + 1..m {
                    self.sigma[i * m + c] -= f * self.sigma[j * m + c];
                }
            }
        }
        // the new shells
        self.shells.reserve(k_new * k_new - k * k);
        for (q, &src) in rows.iter().enumerate() {
            self.shells.extend_from_slice(&self.u12[q * k..(q + 1) * k]);
            self.shells.extend((0..=q).map(|i| self.sigma[i * m + q]));
            self.shells.extend_from_slice(&self.l21[src * k..(src + 1) * k]);
            self.shells.extend((0..q).map(|c| self.sigma[q * m + c]));
        }
        self.perm.extend(rows.iter().map(|&q| k + q));
        Ok(())
    }

    /// `x ← S⁻¹ x`, with `y` scratch of the same length.
    pub fn solve(&self, x: &mut [f64], y: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features the function is compiled for
            return unsafe { self.solve_avx2(x, y) };
        }
        self.solve_any(x, y)
    }

    /// [`solve`](Self::solve) compiled for AVX2 (as [`extend_avx2`](Self::extend_avx2)).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn solve_avx2(&self, x: &mut [f64], y: &mut [f64]) {
        self.solve_any(x, y)
    }

    #[inline(always)]
    fn solve_any(&self, x: &mut [f64], y: &mut [f64]) {
        let k = self.order();
        debug_assert_eq!(x.len(), k);
        // L y = P x
        for i in 0..k {
            let row = &self.shells[i * i + i + 1..i * i + 2 * i + 1];
            y[i] = x[self.perm[i]] - dot(row, &y[..i]);
        }
        // U x = y, by columns
        for j in (0..k).rev() {
            let xj = y[j] / self.u(j, j);
            x[j] = xj;
            for (yi, u) in y[..j].iter_mut().zip(&self.shells[j * j..j * j + j]) {
                *yi -= u * xj;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// A matrix that needs row exchanges (small diagonal) but is regular.
    fn matrix(n: usize) -> DMatrix<f64> {
        DMatrix::from_fn(n, n, |r, c| {
            let x = ((r * 7 + c * 13) % 17) as f64 / 17.0 - 0.4;
            if r == c {
                x + 0.05 * (r % 3) as f64
            } else {
                x + if (r + c) % 5 == 0 { 1.5 } else { 0.0 }
            }
        })
    }

    #[test]
    fn a_bordered_lu_solves_as_a_fresh_one() {
        let n = 23;
        let a = matrix(n);
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let lu = a.clone().lu();
        let reference = lu.solve(&nalgebra::DVector::from_column_slice(&b)).expect("regular");
        // grown in blocks of 1, 3, 4, 1, 6, 8 (as bonds break by steps)
        let mut f = BorderedLu::default();
        for k in [1, 4, 8, 9, 15, 23] {
            f.extend(k, |r, c| a[(r, c)]).expect("regular");
            // each order solves its own leading block
            let lead = a.view((0, 0), (k, k)).into_owned();
            let want = lead
                .lu()
                .solve(&nalgebra::DVector::from_column_slice(&b[..k]))
                .expect("regular");
            let (mut x, mut y) = (b[..k].to_vec(), vec![0.0; k]);
            f.solve(&mut x, &mut y);
            let err = (0..k).map(|i| (x[i] - want[i]).abs()).fold(0.0, f64::max);
            let scale = want.amax();
            // two backward-stable LUs of a matrix with κ ~1e2–1e3: their
            // solutions agree to a few hundred ε of the largest entry
            assert!(err <= 1e-12 * scale, "order {k}: {err:e} of {scale:e}");
        }
        // the blocks did exchange rows
        assert!(f.perm.iter().enumerate().any(|(i, &p)| i != p));
        let (mut x, mut y) = (b.clone(), vec![0.0; n]);
        f.solve(&mut x, &mut y);
        let r = &a * nalgebra::DVector::from_column_slice(&x) - nalgebra::DVector::from_column_slice(&b);
        assert!(
            r.amax() <= 1e-13 * a.amax() * reference.amax() * n as f64,
            "residual {:e}",
            r.amax()
        );
    }

    #[test]
    fn a_singular_new_block_is_an_error() {
        let mut f = BorderedLu::default();
        f.extend(2, |r, c| [[2.0, 1.0], [1.0, 3.0]][r][c]).expect("regular");
        // row 2 = row 0 + row 1 and column 2 = column 0 + column 1
        let s = [[2.0, 1.0, 3.0], [1.0, 3.0, 4.0], [3.0, 4.0, 7.0]];
        assert!(f.extend(3, |r, c| s[r][c]).is_err());
    }
}
