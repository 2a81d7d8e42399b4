//! Low-rank corrections of a factored matrix (SPEC §2): when bonds break,
//! `K*` changes by `−Σ_b d_b w_b w_bᵀ` (one rank-one term per bond). Instead
//! of refactoring, [`LowRankSolver`] keeps the factors of the matrix `A` it
//! last factored and solves with `A − U D Uᵀ` by the Woodbury identity
//!
//! `(A − U D Uᵀ)⁻¹ b = y + Z S⁻¹ Uᵀ y`, `y = A⁻¹ b`, `Z = A⁻¹ U`,
//! `S = D⁻¹ − Uᵀ Z` (the capacitance matrix, k × k, a dense LU grown by
//! bordering as terms are added, `linsolve::bordered`).
//!
//! Adding a term costs one solve with A (its column of Z), made with the
//! next right-hand side in one block solve that reads the factors once (on
//! the notched plate BEM-PD, faer LU, the columns of 1266 breaks cost
//! 6.1 s as solves of their own, 0.8 s so); each later solve costs one solve
//! with A plus `O(k)` for `Uᵀ y` (the update vectors are sparse), `O(k²)`
//! for the capacitance solve and `O(nk)` for `Z c`. It works with any
//! backend's factors, LU or Cholesky.
//!
//! With factors whose halves can be solved separately, `A = L̂ Û`
//! ([`LinearSolver::supports_split`]: faer's supernodal LLᵀ, `L̂ = Pᵀ L`,
//! `Û = Lᵀ P`, and its block elimination of the coupled K*,
//! [`super::schur`]), the correction sits between them:
//!
//! `(A − U D Uᵀ)⁻¹ b = Û⁻¹ (z + W S⁻¹ Vᵀ z)`, `z = L̂⁻¹ b`,
//! `W = L̂⁻¹ U`, `V = Û⁻ᵀ U`, `S = D⁻¹ − Vᵀ W`
//!
//! (for a Cholesky factor V = W). A column of W is a forward solve with a
//! right-hand side of four nonzeros, which reads only the supernodes on
//! their paths to the root of the elimination tree, and it stays sparse
//! (stored so); measured on the notched plate, full PD (8000 DOFs, 1426
//! breaks), the corrections took 0.45 s against 2.39 s with the columns
//! of Z (one full solve each), the same run to 1e-10.
//!
//! When to refactor instead ([`LowRankSolver::wants_refactor`], asked by the
//! owner before it adds a step's terms): a column of Z is paid for once,
//! whether the factors are old or new (after a refactor the next break needs
//! its own column just the same), so what a refactor saves is the carrying
//! cost, the extra work of every later solve with k columns, and the columns
//! of the breaks at hand, which the new factors include. The rule is rent or
//! buy on that: refactor when the carrying cost since the last factorization
//! plus the estimated cost of the new columns exceeds that factorization's
//! own time (never more than twice the better of "always correct" and
//! "refactor at once"), or when the rank would pass a cap. Charging the
//! columns' solves as rent as well (the rule before) refactored 3× as
//! often for nothing: 19 factorizations against 6 on Kalthoff–Winkler
//! BEM-PD at 2 mm (faer LU, rows scaled), the same 1116 breaks.
//!
//! A backend that modifies its factors in place
//! ([`LinearSolver::supports_updown`]: CHOLMOD's update/downdate) takes the
//! changes itself instead: no columns of Z, the rank stays 0, the solves
//! are plain solves, and no refactor is ever asked for; the changes still
//! count as `low_rank_updates`, their time as `update_s`. (Measured on the
//! notched plate, 1426 breaks: applying the rent-or-buy rule to the
//! updates' time, or also to the slower solves of CHOLMOD's simplicial
//! factor after an update, refactored 3–31 times and made the stepping
//! 5–25 % slower than never refactoring.)

#![allow(non_snake_case)]

use std::time::Instant;

use sprs::CsMat;

use super::bordered::BorderedLu;
use super::{LinearSolver, SolverStats, SparseColumns};
use crate::error::Error;

/// The refactor rule: the rank after the new terms would exceed the cap,
/// or the cost a refactor saves (`avoidable_s`: carrying cost so far plus
/// the new columns) exceeds a factorization (`factor_s`).
fn refactor_pays(rank_after: usize, max_rank: usize, avoidable_s: f64, factor_s: f64) -> bool {
    rank_after > max_rank || avoidable_s > factor_s
}

/// A factored matrix with accumulated rank-one changes.
pub struct LowRankSolver {
    base: Box<dyn LinearSolver>,
    n: usize,
    /// Update vectors `u_k` (sparse: index, value).
    u: Vec<Vec<(usize, f64)>>,
    /// Their coefficients `d_k` (the change is `−d_k u_k u_kᵀ`).
    d: Vec<f64>,
    /// `Z = A⁻¹ U`, column-major, n × k (general factors). Its last
    /// `pending` columns still hold `U`'s columns: they are solved with the
    /// next right-hand side, in one solve that reads the factors once.
    z: Vec<f64>,
    pending: usize,
    /// With a split base (`A = L̂ Û`, [`LinearSolver::supports_split`]):
    /// `W = L̂⁻¹ U` instead of Z and, unless the split is symmetric,
    /// `V = Û⁻ᵀ U` (for a Cholesky factor V = W), both sparse by columns,
    /// and `Vᵀ W` by shells: shell c holds `(Vᵀ W)_rc` for r = 0..=c, then
    /// `(Vᵀ W)_cr` for r = 0..c, so a new column appends one shell.
    split: bool,
    split_symmetric: bool,
    w: SparseColumns,
    v: SparseColumns,
    cross: Vec<f64>,
    /// A zeroed scratch vector of length n.
    dense: Vec<f64>,
    /// LU of the capacitance matrix, grown by bordering when terms were
    /// added ([`BorderedLu`]: `O(k² m)` for m new terms, where a fresh LU
    /// at every step with a break cost `O(k³)`).
    capacitance: BorderedLu,
    /// Scratch of length k.
    small: Vec<f64>,
    small_y: Vec<f64>,
    /// Time of the last factorization, s.
    last_factor_s: f64,
    /// Carrying cost since then: time of the corrections in the solves and
    /// of the capacitance matrices, s.
    overhead_s: f64,
    /// Time of one column of Z in the last block added, s (an estimate of
    /// the next block's cost per column).
    column_s: f64,
    /// Time of the last solve without pending columns, s (what a block
    /// with them costs beyond it is the columns' cost).
    plain_solve_s: f64,
    /// Largest rank before a refactor is asked for.
    max_rank: usize,
    stats: SolverStats,
}

impl LowRankSolver {
    /// Wraps an (unfactored) backend solver for n × n matrices; `max_rank`
    /// caps the rank (memory: n × max_rank values).
    pub fn new(base: Box<dyn LinearSolver>, n: usize, max_rank: usize) -> Self {
        Self {
            base,
            n,
            u: Vec::new(),
            d: Vec::new(),
            z: Vec::new(),
            pending: 0,
            split: false,
            split_symmetric: true,
            w: SparseColumns::default(),
            v: SparseColumns::default(),
            cross: Vec::new(),
            dense: Vec::new(),
            capacitance: BorderedLu::default(),
            small: Vec::new(),
            small_y: Vec::new(),
            last_factor_s: 0.0,
            overhead_s: 0.0,
            column_s: 0.0,
            plain_solve_s: 0.0,
            max_rank: max_rank.max(1),
            stats: SolverStats::default(),
        }
    }

    /// True when the corrections sit between the halves of a split solve
    /// (module doc), as columns of W (and V).
    pub fn uses_split(&self) -> bool {
        self.split
    }

    /// Current rank of the correction.
    pub fn rank(&self) -> usize {
        self.d.len()
    }

    /// True when the backend takes the changes into its factors itself
    /// (the rank then stays 0).
    pub fn updates_in_place(&self) -> bool {
        self.base.supports_updown()
    }

    /// Adds the change `−d u uᵀ` (u sparse, entries (index, value)).
    pub fn add_rank_one(&mut self, u: &[(usize, f64)], d: f64) -> Result<(), Error> {
        self.add_rank_ones(&[(u, d)])
    }

    /// Adds several changes `−d_k u_k u_kᵀ` at once: their columns of Z come
    /// from one solve with all of them as right-hand sides, which reads the
    /// factors once.
    pub fn add_rank_ones(&mut self, terms: &[(&[(usize, f64)], f64)]) -> Result<(), Error> {
        if terms.is_empty() {
            return Ok(());
        }
        let t0 = Instant::now();
        if self.base.supports_updown() {
            self.base.updown(terms)?;
            self.count_update(terms.len(), t0);
            return Ok(());
        }
        if self.split {
            let us: Vec<&[(usize, f64)]> = terms.iter().map(|(u, _)| *u).collect();
            self.base.split_columns(&us, &mut self.w, &mut self.v)?;
            for (u, d) in terms {
                self.u.push(u.to_vec());
                self.d.push(*d);
                self.extend_cross();
            }
            self.count_update(terms.len(), t0);
            return Ok(());
        }
        // the columns of U now, their solve with the next right-hand side
        let start = self.z.len();
        self.z.resize(start + terms.len() * self.n, 0.0);
        for (k, (u, _)) in terms.iter().enumerate() {
            let col = &mut self.z[start + k * self.n..start + (k + 1) * self.n];
            for &(i, v) in *u {
                col[i] += v;
            }
        }
        for (u, d) in terms {
            self.u.push(u.to_vec());
            self.d.push(*d);
        }
        self.pending += terms.len();
        self.stats.low_rank_updates += terms.len();
        self.stats.update_s += t0.elapsed().as_secs_f64();
        self.sync();
        Ok(())
    }

    /// Solves `rhs` and the pending columns of Z together: `rhs` is copied
    /// behind them, so the base reads its factors once for all (a supernodal
    /// LU solves a block of columns at little more than the cost of one).
    /// The time beyond one plain solve is the columns' cost
    /// (`column_s`, `update_s`).
    fn solve_with_pending(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        let (n, k) = (self.n, self.pending);
        let start = self.z.len() - k * n;
        let single_s = self.plain_solve_s;
        self.z.extend_from_slice(rhs);
        let before = self.base.stats().solve_s;
        let solved = self.base.solve_many_in_place(&mut self.z[start..], k + 1);
        let dt = self.base.stats().solve_s - before;
        rhs.copy_from_slice(&self.z[start + k * n..]);
        self.z.truncate(start + k * n);
        solved?;
        self.pending = 0;
        let columns_s = if single_s > 0.0 {
            (dt - single_s).max(0.0)
        } else {
            dt * k as f64 / (k + 1) as f64
        };
        self.column_s = columns_s / k as f64;
        self.stats.update_s += columns_s;
        Ok(())
    }

    /// Counts `count` changes that took the time since `t0` (the column
    /// solves: not carrying cost, see the module doc).
    fn count_update(&mut self, count: usize, t0: Instant) {
        self.stats.low_rank_updates += count;
        let dt = t0.elapsed().as_secs_f64();
        self.column_s = dt / count as f64;
        self.stats.update_s += dt;
        self.sync();
    }

    /// True when the owner should refactor the changed matrix instead of
    /// adding the `count` changes of a step (the rule of the module doc).
    /// Never for a backend that updates its factors in place.
    pub fn wants_refactor(&self, count: usize) -> bool {
        if self.base.supports_updown() || count == 0 {
            return false;
        }
        let column_s = if self.column_s > 0.0 {
            self.column_s
        } else {
            let s = self.base.stats();
            s.solve_s / s.solves.max(1) as f64
        };
        refactor_pays(
            self.rank() + count,
            self.max_rank,
            self.overhead_s + count as f64 * column_s,
            self.last_factor_s,
        )
    }

    /// The columns of V (those of W for a symmetric split).
    fn v_cols(&self) -> &SparseColumns {
        if self.split_symmetric {
            &self.w
        } else {
            &self.v
        }
    }

    /// Appends the shell of the last column to `Vᵀ W`: one scatter of each
    /// new column, one sparse dot per earlier column.
    fn extend_cross(&mut self) {
        let c = self.rank() - 1;
        let Self {
            w, v, dense, cross, n, ..
        } = self;
        let v = if self.split_symmetric { &*w } else { &*v };
        dense.resize(*n, 0.0);
        // (Vᵀ W)_rc = v_r · w_c, r ≤ c
        w.scatter(c, dense);
        cross.extend((0..=c).map(|r| v.dot(r, dense)));
        w.unscatter(c, dense);
        // (Vᵀ W)_cr = v_c · w_r, r < c (the same as above when V = W)
        if self.split_symmetric {
            let start = c * c;
            cross.extend_from_within(start..start + c);
            return;
        }
        v.scatter(c, dense);
        cross.extend((0..c).map(|r| w.dot(r, dense)));
        v.unscatter(c, dense);
    }

    /// `(Vᵀ W)_rc` from the shells.
    fn cross_at(&self, r: usize, c: usize) -> f64 {
        if r <= c {
            self.cross[c * c + r]
        } else {
            self.cross[r * r + r + 1 + c]
        }
    }

    /// Grows the capacitance matrix's LU to the current rank: `S = D⁻¹ −
    /// Uᵀ Z`, or with a split base `D⁻¹ − Vᵀ W`.
    fn extend_capacitance(&mut self) -> Result<(), Error> {
        let k = self.rank();
        if self.capacitance.order() == k {
            return Ok(());
        }
        let mut lu = std::mem::take(&mut self.capacitance);
        let Self { u, z, d, n, split, .. } = &*self;
        let s = |r: usize, c: usize| -> f64 {
            let cross = if *split {
                self.cross_at(r, c)
            } else {
                let zc = &z[c * n..(c + 1) * n];
                u[r].iter().map(|&(i, v)| v * zc[i]).sum::<f64>()
            };
            if r == c {
                1.0 / d[r] - cross
            } else {
                -cross
            }
        };
        let grown = lu.extend(k, s);
        self.capacitance = lu;
        grown?;
        self.small.resize(k, 0.0);
        self.small_y.resize(k, 0.0);
        Ok(())
    }
}

impl LinearSolver for LowRankSolver {
    fn name(&self) -> &'static str {
        self.base.name()
    }

    fn analyze(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        self.base.analyze(a)?;
        self.sync();
        Ok(())
    }

    /// Factors `a` afresh and drops the accumulated corrections.
    fn factorize(&mut self, a: &CsMat<f64>) -> Result<(), Error> {
        let before = self.base.stats().factor_s + self.base.stats().analyze_s;
        self.base.factorize(a)?;
        self.last_factor_s = self.base.stats().factor_s + self.base.stats().analyze_s - before;
        self.u.clear();
        self.d.clear();
        self.z.clear();
        self.pending = 0;
        self.split = self.base.supports_split();
        self.split_symmetric = self.base.split_is_symmetric();
        self.w.clear();
        self.v.clear();
        self.cross.clear();
        self.capacitance.clear();
        self.overhead_s = 0.0;
        self.sync();
        Ok(())
    }

    fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        if self.split && !self.d.is_empty() {
            return self.split_solve(rhs);
        }
        if self.pending > 0 {
            self.solve_with_pending(rhs)?;
        } else {
            // the base times its own solve (a second pair of clock reads
            // here was 1 % of a small run)
            let before = self.base.stats().solve_s;
            self.base.solve_in_place(rhs)?;
            self.plain_solve_s = self.base.stats().solve_s - before;
        }
        if self.d.is_empty() {
            self.sync();
            return Ok(());
        }
        let t0 = Instant::now();
        self.extend_capacitance()?;
        // c = S⁻¹ Uᵀ y, then y += Z c
        for (rk, uk) in self.small.iter_mut().zip(&self.u) {
            *rk = uk.iter().map(|&(i, v)| v * rhs[i]).sum::<f64>();
        }
        self.capacitance.solve(&mut self.small, &mut self.small_y);
        for (k, ck) in self.small.iter().enumerate() {
            let zk = &self.z[k * self.n..(k + 1) * self.n];
            for (x, z) in rhs.iter_mut().zip(zk) {
                *x += ck * z;
            }
        }
        let dt = t0.elapsed().as_secs_f64();
        self.overhead_s += dt;
        self.stats.update_s += dt;
        self.sync();
        Ok(())
    }

    fn stats(&self) -> &SolverStats {
        &self.stats
    }

    fn time_solves(&mut self, on: bool) {
        self.base.time_solves(on);
    }
}

impl LowRankSolver {
    /// `x = Û⁻¹ (z + W S⁻¹ Vᵀ z)`, `z = L̂⁻¹ b`, `S = D⁻¹ − Vᵀ W`: the
    /// Woodbury identity for `L̂ (I − W D Vᵀ) Û`, the changed matrix.
    fn split_solve(&mut self, rhs: &mut [f64]) -> Result<(), Error> {
        self.base.forward_in_place(rhs)?;
        let t0 = Instant::now();
        self.extend_capacitance()?;
        for k in 0..self.rank() {
            self.small[k] = self.v_cols().dot(k, rhs);
        }
        self.capacitance.solve(&mut self.small, &mut self.small_y);
        for k in 0..self.rank() {
            self.w.axpy(k, self.small[k], rhs);
        }
        let dt = t0.elapsed().as_secs_f64();
        self.overhead_s += dt;
        self.stats.update_s += dt;
        self.base.backward_in_place(rhs)?;
        self.sync();
        Ok(())
    }

    /// Copies the base solver's counters into `stats`, keeping this layer's.
    fn sync(&mut self) {
        let (updates, update_s) = (self.stats.low_rank_updates, self.stats.update_s);
        self.stats = self.base.stats().clone();
        self.stats.low_rank_updates = updates;
        self.stats.update_s = update_s;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::case::Backend;
    use crate::linsolve::{backends_for, new_solver, MatrixKind};

    /// Bonds of a test system: update vector and stiffness.
    pub(crate) type Bonds = Vec<(Vec<(usize, f64)>, f64)>;

    /// A PD-like test system on a 16 × 10 grid of nodes (2 DOFs each; 320,
    /// above [`crate::linsolve::dense::MAX_N`], so that faer's general solver
    /// takes its sparse LU, as on the benchmarks' K*):
    /// `A = I + Σ_b k_b w_b w_bᵀ` over bonds to neighbours closer than 2.5,
    /// `k_b = 1/|ξ|`, plus (for `skew ≠ 0`) an antisymmetric part that leaves
    /// the symmetric part, hence invertibility, unchanged. Returns the
    /// bonds' update vectors and coefficients too.
    pub(crate) fn system(skew: f64) -> (usize, Bonds, impl Fn(&[bool]) -> CsMat<f64>) {
        grid_system(16, 10, skew)
    }

    /// [`system`] on an nx × ny grid.
    pub(crate) fn grid_system(nx: usize, ny: usize, skew: f64) -> (usize, Bonds, impl Fn(&[bool]) -> CsMat<f64>) {
        let pts: Vec<[f64; 2]> = (0..ny)
            .flat_map(|j| (0..nx).map(move |i| [i as f64, j as f64]))
            .collect();
        let mut bonds = Vec::new();
        for a in 0..pts.len() {
            for b in a + 1..pts.len() {
                let d = [pts[b][0] - pts[a][0], pts[b][1] - pts[a][1]];
                let r = d[0].hypot(d[1]);
                if r < 2.5 {
                    let e = [d[0] / r, d[1] / r];
                    let w = vec![(2 * a, -e[0]), (2 * a + 1, -e[1]), (2 * b, e[0]), (2 * b + 1, e[1])];
                    bonds.push((w, 1.0 / r));
                }
            }
        }
        let n = 2 * pts.len();
        let all = bonds.clone();
        let assemble = move |intact: &[bool]| {
            let mut tri = sprs::TriMat::new((n, n));
            for i in 0..n {
                tri.add_triplet(i, i, 1.0);
                if i + 1 < n {
                    tri.add_triplet(i, i + 1, skew);
                    tri.add_triplet(i + 1, i, -skew);
                }
            }
            for ((w, k), &on) in all.iter().zip(intact) {
                // every bond's entries stay in the pattern, broken ones as 0
                let k = if on { *k } else { 0.0 };
                for &(r, vr) in w {
                    for &(c, vc) in w {
                        tri.add_triplet(r, c, k * vr * vc);
                    }
                }
            }
            tri.to_csc()
        };
        (n, bonds, assemble)
    }

    pub(crate) fn rhs(n: usize) -> Vec<f64> {
        (0..n).map(|i| (0.37 * i as f64).sin() + 0.1).collect()
    }

    /// The solution of `a x = b` by a fresh faer factorization: the
    /// reference for every backend.
    pub(crate) fn fresh_solve(kind: MatrixKind, a: &CsMat<f64>, b: &[f64]) -> Vec<f64> {
        let mut s = new_solver(Backend::Faer, kind).unwrap();
        s.factorize(a).unwrap();
        let mut x = b.to_vec();
        s.solve_in_place(&mut x).unwrap();
        x
    }

    pub(crate) fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
        let scale = b.iter().map(|v| v.abs()).fold(0.0, f64::max);
        a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) / scale
    }

    /// Which bonds to break: every `stride`-th, `count` of them.
    pub(crate) fn broken(n_bonds: usize, count: usize) -> Vec<usize> {
        let stride = n_bonds / count;
        (0..count).map(|k| k * stride).collect()
    }

    /// Every backend built in, with the kinds of matrix it solves.
    fn cases() -> Vec<(Backend, MatrixKind, f64)> {
        let mut all = Vec::new();
        for (kind, skew) in [(MatrixKind::Spd, 0.0), (MatrixKind::General, 0.2)] {
            all.extend(backends_for(kind).into_iter().map(|b| (b, kind, skew)));
        }
        all
    }

    #[test]
    fn corrected_solve_equals_a_fresh_factorization() {
        for (backend, kind, skew) in cases() {
            let (n, bonds, assemble) = system(skew);
            let b = rhs(n);
            for count in [1, 10, 100] {
                let mut intact = vec![true; bonds.len()];
                let mut s = LowRankSolver::new(new_solver(backend, kind).unwrap(), n, 1000);
                s.factorize(&assemble(&intact)).unwrap();
                for &k in &broken(bonds.len(), count) {
                    s.add_rank_one(&bonds[k].0, bonds[k].1).unwrap();
                    intact[k] = false;
                }
                let mut x = b.clone();
                s.solve_in_place(&mut x).unwrap();
                let want = fresh_solve(kind, &assemble(&intact), &b);
                let d = rel_diff(&x, &want);
                // Both are backward-stable solves of the same well-conditioned
                // matrix (cond ~1e2): they agree to ~1e-14; the bound
                // is 1e-10.
                assert!(d < 1e-10, "{backend:?} {kind:?}, {count} bonds: {d:e}");
                assert_eq!(s.rank(), if s.updates_in_place() { 0 } else { count });
                assert_eq!(s.stats().low_rank_updates, count);
                assert_eq!(s.stats().factorizations, 1);
            }
        }
    }

    #[test]
    fn split_cholesky_corrections_equal_a_fresh_factorization() {
        // faer factors this grid's matrix (2400 DOFs) supernodally, so the
        // corrections take the split form (W = L⁻¹ P U from sparse forward
        // solves); the 15 × 10 grid of the tests above is simplicial
        let (n, bonds, assemble) = grid_system(40, 30, 0.0);
        let b = rhs(n);
        for count in [1, 10, 100] {
            let mut intact = vec![true; bonds.len()];
            let mut s = LowRankSolver::new(new_solver(Backend::Faer, MatrixKind::Spd).unwrap(), n, 1000);
            s.factorize(&assemble(&intact)).unwrap();
            assert!(s.split, "supernodal factors");
            // first one at a time, then the rest in one block
            let picked = broken(bonds.len(), count);
            let (one, block) = picked.split_at(count / 2);
            for &k in one {
                s.add_rank_one(&bonds[k].0, bonds[k].1).unwrap();
                intact[k] = false;
            }
            let terms: Vec<(&[(usize, f64)], f64)> =
                block.iter().map(|&k| (bonds[k].0.as_slice(), bonds[k].1)).collect();
            s.add_rank_ones(&terms).unwrap();
            for &k in block {
                intact[k] = false;
            }
            let mut x = b.clone();
            s.solve_in_place(&mut x).unwrap();
            let d = rel_diff(&x, &fresh_solve(MatrixKind::Spd, &assemble(&intact), &b));
            // as above: two backward-stable solves of one matrix (~1e-14)
            assert!(d < 1e-10, "{count} bonds: {d:e}");
            assert_eq!(
                (s.rank(), s.stats().low_rank_updates, s.stats().factorizations),
                (count, count, 1)
            );
            // a refactor drops the columns and solves plainly again
            s.factorize(&assemble(&intact)).unwrap();
            assert_eq!(s.rank(), 0);
            let mut y = b.clone();
            s.solve_in_place(&mut y).unwrap();
            assert!(rel_diff(&x, &y) < 1e-10);
        }
    }

    #[test]
    fn refactoring_at_the_rank_cap_keeps_the_solution() {
        for (backend, kind, skew) in cases() {
            let (n, bonds, assemble) = system(skew);
            let b = rhs(n);
            let mut intact = vec![true; bonds.len()];
            let mut s = LowRankSolver::new(new_solver(backend, kind).unwrap(), n, 8);
            s.factorize(&assemble(&intact)).unwrap();
            let mut refactors = 0;
            for &k in &broken(bonds.len(), 20) {
                intact[k] = false;
                // the owner's loop: refactor the changed matrix when asked
                // (at the cap, or earlier when the measured times say so),
                // else add the bond's term
                if s.wants_refactor(1) {
                    s.factorize(&assemble(&intact)).unwrap();
                    refactors += 1;
                } else {
                    s.add_rank_one(&bonds[k].0, bonds[k].1).unwrap();
                }
                assert!(s.rank() <= 8, "{backend:?}: the cap holds");
                let mut x = b.clone();
                s.solve_in_place(&mut x).unwrap();
                let d = rel_diff(&x, &fresh_solve(kind, &assemble(&intact), &b));
                assert!(d < 1e-10, "{backend:?} {kind:?} after bond {k}: {d:e}");
            }
            assert_eq!(s.stats().factorizations, refactors + 1);
            assert_eq!(s.stats().symbolic_analyses, 1);
            assert_eq!(s.stats().low_rank_updates + refactors, 20);
            if s.updates_in_place() {
                assert_eq!((refactors, s.rank()), (0, 0), "{backend:?} never asks");
            } else {
                // 20 breaks with a cap of 8: at least the 9th and 18th refactor
                assert!(refactors >= 2, "{backend:?}: {refactors} refactors");
            }
        }
    }

    #[test]
    fn the_refactor_rule_is_rent_or_buy_on_the_avoidable_cost() {
        // below the cap, refactor once what a refactor saves exceeds it
        assert!(!refactor_pays(5, 8, 0.9, 1.0));
        assert!(refactor_pays(5, 8, 1.1, 1.0));
        // the cap: a rank of 8 is allowed, 9 is not, whatever the times
        assert!(!refactor_pays(8, 8, 0.0, 1.0));
        assert!(refactor_pays(9, 8, 0.0, 1.0));
    }

    #[test]
    fn adding_columns_together_equals_adding_them_one_by_one() {
        for (backend, kind, skew) in cases() {
            let (n, bonds, assemble) = system(skew);
            let b = rhs(n);
            let picked = broken(bonds.len(), 12);
            let intact = vec![true; bonds.len()];
            let solve = |batched: bool| {
                let mut s = LowRankSolver::new(new_solver(backend, kind).unwrap(), n, 1000);
                s.factorize(&assemble(&intact)).unwrap();
                if batched {
                    let terms: Vec<(&[(usize, f64)], f64)> =
                        picked.iter().map(|&k| (bonds[k].0.as_slice(), bonds[k].1)).collect();
                    s.add_rank_ones(&terms).unwrap();
                } else {
                    for &k in &picked {
                        s.add_rank_one(&bonds[k].0, bonds[k].1).unwrap();
                    }
                }
                let mut x = b.clone();
                s.solve_in_place(&mut x).unwrap();
                (x, s.stats().solves)
            };
            let ((xa, na), (xb, nb)) = (solve(true), solve(false));
            // the same columns, solved in one block or one at a time: equal
            // to round-off of the triangular solves (~1e-15)
            assert!(
                rel_diff(&xa, &xb) < 1e-12,
                "{backend:?} {kind:?}: {:e}",
                rel_diff(&xa, &xb)
            );
            assert_eq!(na, nb, "both count one solve per column");
        }
    }
}
