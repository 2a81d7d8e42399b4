//! A sparse matrix whose nonzeros fill whole row blocks of each column,
//! held by those blocks: `W = L⁻¹ P B` of the block elimination
//! ([`super::schur`]). A column of W is a forward solve with L from a
//! sparse right-hand side, so its nonzeros are the rows of the supernodes
//! on paths of L's elimination tree, every row of each; stored as one dense
//! panel per supernode (the rows of the supernode × the columns that reach
//! it), W costs 8 bytes per entry to read, against 16 for compressed
//! columns with their row indices, and its products run over contiguous
//! rows.

use super::dot4 as dot;
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatMut, MatRef, Par};

/// One row block: rows `row0..row0 + nrows`, the columns `cols[col0..col0 +
/// ncols]`, their values column-major at `vals[val0..]`.
#[derive(Clone, Copy)]
struct Panel {
    row0: usize,
    nrows: usize,
    col0: usize,
    ncols: usize,
    val0: usize,
}

/// A sparse `nrows × ncols` matrix held by row blocks (module doc).
#[derive(Default)]
pub(super) struct RowPanels {
    ncols: usize,
    panels: Vec<Panel>,
    cols: Vec<usize>,
    vals: Vec<f64>,
    /// The panel holding each row (`usize::MAX`: none).
    panel_of: Vec<usize>,
}

impl RowPanels {
    /// The matrix with the given columns (nonzeros as row indices in
    /// increasing order and values); rows are grouped into the blocks
    /// `block_of[row]`, block `s` spanning rows `begin[s]..end[s]`. A
    /// column's entries in a block are stored over all the block's rows
    /// (zeros where it has none).
    pub fn from_columns(
        block_of: &[usize],
        begin: &[usize],
        end: &[usize],
        columns: &[(Vec<usize>, Vec<f64>)],
    ) -> Self {
        // (block, column, first entry, end of entries) for each run of a
        // column's entries in one block; columns arrive in order, so a
        // stable sort by block keeps each block's columns in order
        let mut runs: Vec<(usize, usize, usize, usize)> = Vec::new();
        for (c, (idx, _)) in columns.iter().enumerate() {
            let mut k = 0;
            while k < idx.len() {
                let s = block_of[idx[k]];
                let first = k;
                while k < idx.len() && block_of[idx[k]] == s {
                    k += 1;
                }
                runs.push((s, c, first, k));
            }
        }
        runs.sort_by_key(|r| r.0);
        let mut w = Self {
            ncols: columns.len(),
            panel_of: vec![usize::MAX; block_of.len()],
            ..Self::default()
        };
        let mut r = 0;
        while r < runs.len() {
            let s = runs[r].0;
            let (row0, nrows) = (begin[s], end[s] - begin[s]);
            let group = runs[r..].iter().take_while(|q| q.0 == s).count();
            let (col0, val0) = (w.cols.len(), w.vals.len());
            w.vals.resize(val0 + nrows * group, 0.0);
            for (k, &(_, c, first, last)) in runs[r..r + group].iter().enumerate() {
                w.cols.push(c);
                let (idx, val) = &columns[c];
                for e in first..last {
                    w.vals[val0 + k * nrows + idx[e] - row0] = val[e];
                }
            }
            w.panel_of[row0..row0 + nrows].fill(w.panels.len());
            w.panels.push(Panel {
                row0,
                nrows,
                col0,
                ncols: group,
                val0,
            });
            r += group;
        }
        w
    }

    /// Stored entries (zeros inside a panel included).
    pub fn nnz(&self) -> usize {
        self.vals.len()
    }

    fn panel(&self, p: &Panel) -> (&[usize], &[f64]) {
        (
            &self.cols[p.col0..p.col0 + p.ncols],
            &self.vals[p.val0..p.val0 + p.nrows * p.ncols],
        )
    }

    /// `y −= W x`.
    pub fn mul_sub(&self, x: &[f64], y: &mut [f64]) {
        debug_assert_eq!(x.len(), self.ncols);
        for p in &self.panels {
            let (cols, vals) = self.panel(p);
            let yb = &mut y[p.row0..p.row0 + p.nrows];
            for (&c, col) in cols.iter().zip(vals.chunks_exact(p.nrows)) {
                let xc = x[c];
                if xc != 0.0 {
                    for (yi, wi) in yb.iter_mut().zip(col) {
                        *yi -= wi * xc;
                    }
                }
            }
        }
    }

    /// `t −= Wᵀ z` over the panels `panels`.
    fn tr_mul_sub_panels(&self, panels: impl Iterator<Item = usize>, z: &[f64], t: &mut [f64]) {
        for q in panels {
            let p = &self.panels[q];
            let (cols, vals) = self.panel(p);
            let zb = &z[p.row0..p.row0 + p.nrows];
            for (&c, col) in cols.iter().zip(vals.chunks_exact(p.nrows)) {
                t[c] -= dot(col, zb);
            }
        }
    }

    /// `t −= Wᵀ z`.
    pub fn tr_mul_sub(&self, z: &[f64], t: &mut [f64]) {
        debug_assert_eq!(t.len(), self.ncols);
        self.tr_mul_sub_panels(0..self.panels.len(), z, t);
    }

    /// `t −= Wᵀ z` for a z whose nonzeros lie in the rows `rows` (in
    /// increasing order): only the panels holding them are read.
    pub fn tr_mul_sub_rows(&self, z: &[f64], rows: &[usize], t: &mut [f64]) {
        let mut last = usize::MAX;
        let panels = rows.iter().filter_map(|&r| {
            let p = self.panel_of[r];
            (p != usize::MAX && p != last).then(|| {
                last = p;
                p
            })
        });
        self.tr_mul_sub_panels(panels, z, t);
    }

    /// `s −= Wᵀ W` (s: ncols × ncols), panel by panel.
    pub fn gram_sub(&self, mut s: MatMut<'_, f64>) {
        let mut g = Mat::<f64>::zeros(0, 0);
        for p in &self.panels {
            let (cols, vals) = self.panel(p);
            let wp = MatRef::from_column_major_slice(vals, p.nrows, p.ncols);
            g.resize_with(p.ncols, p.ncols, |_, _| 0.0);
            matmul(g.as_mut(), Accum::Replace, wp.transpose(), wp, 1.0, Par::Seq);
            for (j, &cj) in cols.iter().enumerate() {
                for (i, &ci) in cols.iter().enumerate() {
                    s[(ci, cj)] -= g[(i, j)];
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 7 × 3 matrix in blocks {0,1}, {2,3,4}, {5,6}, against its dense
    /// form: the products are sums of a few exact binary fractions times
    /// small integers, so they agree to round-off of a handful of terms
    /// (1e-14).
    #[test]
    fn products_by_panels_equal_the_dense_products() {
        let block_of = [0, 0, 1, 1, 1, 2, 2];
        let (begin, end) = ([0, 2, 5], [2, 5, 7]);
        let columns = vec![
            (vec![0, 1, 3], vec![1.0, -2.0, 0.5]),
            (vec![2, 6], vec![3.0, 1.25]),
            (vec![1, 5, 6], vec![-1.5, 2.0, 4.0]),
        ];
        let w = RowPanels::from_columns(&block_of, &begin, &end, &columns);
        // column 0 fills blocks 0 and 1, column 1 blocks 1 and 2, column 2 blocks 0 and 2
        assert_eq!(w.nnz(), 2 * 2 + 3 * 2 + 2 * 2);
        let mut dense = Mat::<f64>::zeros(7, 3);
        for (c, (idx, val)) in columns.iter().enumerate() {
            for (&i, &v) in idx.iter().zip(val) {
                dense[(i, c)] = v;
            }
        }
        let x = [0.7, -1.1, 2.3];
        let z = [1.0, -0.5, 0.25, 2.0, -3.0, 0.125, 1.5];
        let mut y = z;
        w.mul_sub(&x, &mut y);
        for i in 0..7 {
            let want = z[i] - (0..3).map(|c| dense[(i, c)] * x[c]).sum::<f64>();
            assert!((y[i] - want).abs() <= 1e-14, "row {i}");
        }
        let mut t = [0.0; 3];
        w.tr_mul_sub(&z, &mut t);
        for c in 0..3 {
            let want = -(0..7).map(|i| dense[(i, c)] * z[i]).sum::<f64>();
            assert!((t[c] - want).abs() <= 1e-14, "column {c}");
        }
        // z nonzero in rows 3 and 4 only: block 1's panel alone
        let zs = [0.0, 0.0, 0.0, 2.0, -3.0, 0.0, 0.0];
        let mut t = [0.0; 3];
        w.tr_mul_sub_rows(&zs, &[3, 4], &mut t);
        for c in 0..3 {
            let want = -(0..7).map(|i| dense[(i, c)] * zs[i]).sum::<f64>();
            assert!((t[c] - want).abs() <= 1e-14, "column {c}, sparse z");
        }
        let mut s = Mat::<f64>::zeros(3, 3);
        w.gram_sub(s.as_mut());
        for i in 0..3 {
            for j in 0..3 {
                let want = -(0..7).map(|r| dense[(r, i)] * dense[(r, j)]).sum::<f64>();
                assert!((s[(i, j)] - want).abs() <= 1e-14, "({i}, {j})");
            }
        }
    }

    #[test]
    fn dot_sums_every_entry() {
        let a: Vec<f64> = (0..11).map(|i| i as f64).collect();
        let b: Vec<f64> = (0..11).map(|i| (i % 3) as f64).collect();
        let want: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert_eq!(dot(&a, &b), want, "integers below 2^53: exact");
    }
}
