//! The bond list and the linearized bond stiffness.
//!
//! **Erratum of Eq. 6** (SPEC §1.1): the linearization of Eqs. 3–5 is
//! `f_ij = c(ξ)/|ξ| (e ⊗ e)(u_j − u_i) v_j V_j` with `e = ξ/|ξ|`, not the
//! isotropic spring printed as Eq. 6. Multiplying node i's equation by its
//! volume V_i gives a symmetric stiffness: each bond contributes the rank-one
//! term `k_b w wᵀ`, `w = [−e; e]` on the DOFs of (i, j), with
//! `k_b = c0 g(|ξ|) / |ξ| · v(|ξ|) · V_i V_j` (N/m per unit thickness).
//!
//! Bonds are stored as a structure of arrays; breaking one (4/5) flips
//! `intact[b]` and changes only values, never the matrix pattern.

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use crate::material::huang_kernel;

/// Volume correction `v(ξ)` (paper, after Eq. 12): 1 when the neighbour's
/// cell lies inside the horizon, `(δ + Δx/2 − ξ)/Δx` when the horizon cuts it
/// (`δ − Δx/2 < ξ ≤ δ`), 0 beyond δ.
pub fn volume_correction(xi: f64, horizon: f64, spacing: f64) -> f64 {
    if xi <= horizon - 0.5 * spacing {
        1.0
    } else if xi <= horizon {
        (horizon + 0.5 * spacing - xi) / spacing
    } else {
        0.0
    }
}

/// All bonds of the model, one entry per pair (i < j).
#[derive(Debug, Clone, Default)]
pub struct Bonds {
    /// First node.
    pub i: Vec<u32>,
    /// Second node.
    pub j: Vec<u32>,
    /// Unit vector from i to j in the reference configuration.
    pub e: Vec<[f64; 2]>,
    /// Reference length |ξ|, m.
    pub length: Vec<f64>,
    /// Bond stiffness k_b, N/m.
    pub stiffness: Vec<f64>,
    /// False once broken (irreversible).
    pub intact: Vec<bool>,
    /// Volume correction factor v of the pair (for the damage weights
    /// `v V_j`).
    pub volume_factor: Vec<f64>,
    /// Critical stretch s0 (Eq. 8); infinite for bonds that never break
    /// (no fracture energy given, or a no-fail zone).
    pub critical_stretch: Vec<f64>,
}

impl Bonds {
    /// Number of bonds.
    pub fn len(&self) -> usize {
        self.i.len()
    }

    /// True if there are none.
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }

    /// True if any bond can break (a finite critical stretch).
    pub fn breakable(&self) -> bool {
        self.critical_stretch.iter().any(|s| s.is_finite())
    }

    /// Finds the bonds among `points` (all of one lattice, with volumes
    /// `volume`): pairs closer than the horizon δ (the kernel vanishes at δ,
    /// so pairs at exactly δ carry nothing and are left out), skipping pairs
    /// where `keep(i, j)` is false (e.g. two fixed fictitious nodes).
    #[allow(clippy::too_many_arguments)]
    pub fn add_lattice(
        &mut self,
        points: &[[f64; 2]],
        ids: &[u32],
        volume: &[f64],
        horizon: f64,
        spacing: f64,
        c0: f64,
        keep: impl Fn(u32, u32) -> bool,
    ) {
        if points.is_empty() {
            return;
        }
        let tree = ImmutableKdTree::new_from_slice(points).expect("lattice points are finite");
        let cut = horizon * (1.0 - 1e-10);
        let mut found = Vec::new();
        for (a, p) in points.iter().enumerate() {
            found.clear();
            found.extend(
                tree.query(p)
                    .within::<SquaredEuclidean<f64>>(cut * cut)
                    .unsorted()
                    .execute()
                    .into_iter()
                    .map(|r| r.item as usize)
                    .filter(|&b| b > a),
            );
            found.sort_unstable();
            for &b in &found {
                let (ia, ib) = (ids[a], ids[b]);
                if !keep(ia, ib) {
                    continue;
                }
                let q = points[b];
                let xi = [q[0] - p[0], q[1] - p[1]];
                let len = xi[0].hypot(xi[1]);
                let v = volume_correction(len, horizon, spacing);
                let k = c0 * huang_kernel(len, horizon) / len * v * volume[a] * volume[b];
                self.i.push(ia);
                self.j.push(ib);
                self.e.push([xi[0] / len, xi[1] / len]);
                self.length.push(len);
                self.stiffness.push(k);
                self.intact.push(true);
                self.volume_factor.push(v);
                self.critical_stretch.push(f64::INFINITY);
            }
        }
    }

    /// Linearized stretch `s = e·(u_j − u_i)/|ξ|` of bond `b` (Eq. 5) for a
    /// node-major displacement vector over all nodes. Always inlined: the
    /// bond check of every step calls it for every bond, and a call each
    /// (`#[inline]` was not taken there) made the check of
    /// Kalthoff–Winkler's 234 030 bonds 0.74–1.24 ms against 0.56–0.58.
    #[inline(always)]
    pub fn stretch(&self, b: usize, u: &[f64]) -> f64 {
        let (i, j) = (self.i[b] as usize, self.j[b] as usize);
        let e = self.e[b];
        (e[0] * (u[2 * j] - u[2 * i]) + e[1] * (u[2 * j + 1] - u[2 * i + 1])) / self.length[b]
    }

    /// Energy bond b holds at displacement u, `½ k_b (s |ξ|)²`, J.
    pub fn energy(&self, b: usize, u: &[f64]) -> f64 {
        let d = self.stretch(b, u) * self.length[b];
        0.5 * self.stiffness[b] * d * d
    }

    /// Force on node i from bond b (the force on j is its opposite), N.
    pub fn force_on_i(&self, b: usize, u: &[f64]) -> [f64; 2] {
        if !self.intact[b] {
            return [0.0, 0.0];
        }
        let e = self.e[b];
        let f = self.stiffness[b] * self.stretch(b, u) * self.length[b];
        [f * e[0], f * e[1]]
    }

    /// Strain energy `Σ ½ k_b (e·(u_j − u_i))²`, J per unit thickness.
    pub fn strain_energy(&self, u: &[f64]) -> f64 {
        (0..self.len())
            .filter(|&b| self.intact[b])
            .map(|b| {
                let d = self.stretch(b, u) * self.length[b];
                0.5 * self.stiffness[b] * d * d
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn volume_correction_values() {
        // Paper, after Eq. 12, with δ = 3, Δx = 1: full inside 2.5, linear
        // from 1 at 2.5 to 1/2 at δ, zero beyond.
        assert_eq!(volume_correction(1.0, 3.0, 1.0), 1.0);
        assert_eq!(volume_correction(2.5, 3.0, 1.0), 1.0);
        assert_eq!(volume_correction(2.75, 3.0, 1.0), 0.75);
        assert!((volume_correction(8f64.sqrt(), 3.0, 1.0) - (3.5 - 8f64.sqrt())).abs() < 1e-15);
        assert_eq!(volume_correction(3.0, 3.0, 1.0), 0.5);
        assert_eq!(volume_correction(3.01, 3.0, 1.0), 0.0);
    }

    fn lattice(n: usize, dx: f64) -> (Vec<[f64; 2]>, Vec<u32>, Vec<f64>) {
        let pts: Vec<[f64; 2]> = (0..n * n).map(|k| [(k % n) as f64 * dx, (k / n) as f64 * dx]).collect();
        let ids = (0..pts.len() as u32).collect();
        (pts, ids, vec![dx * dx; n * n])
    }

    #[test]
    fn neighbour_count_for_m3() {
        // With m = 3 an interior node has the 24 lattice neighbours with
        // di² + dj² < 9 (the 4 at distance exactly δ carry g = 0).
        let (pts, ids, vol) = lattice(9, 0.5);
        let mut bonds = Bonds::default();
        bonds.add_lattice(&pts, &ids, &vol, 1.5, 0.5, 1.0, |_, _| true);
        let centre = 4 * 9 + 4;
        let n = (0..bonds.len())
            .filter(|&b| bonds.i[b] == centre || bonds.j[b] == centre)
            .count();
        assert_eq!(n, 24);
    }

    #[test]
    fn rigid_motions_give_no_bond_force() {
        let (pts, ids, vol) = lattice(6, 0.5);
        let mut bonds = Bonds::default();
        bonds.add_lattice(&pts, &ids, &vol, 1.5, 0.5, 1e6, |_, _| true);
        let (theta, t) = (1e-3, [0.3, -0.2]);
        let mut u = vec![0.0; 2 * pts.len()];
        for (k, p) in pts.iter().enumerate() {
            u[2 * k] = t[0] - theta * p[1];
            u[2 * k + 1] = t[1] + theta * p[0];
        }
        for b in 0..bonds.len() {
            let f = bonds.force_on_i(b, &u);
            // Linearized rotation: e·(θ × ξ) = 0 exactly; round-off of the
            // translation difference is ~1e-17, times k ~ 1e6 · 0.25² / 0.5.
            assert!(f[0].abs() < 1e-9 && f[1].abs() < 1e-9, "bond {b}: {f:?}");
        }
    }
}
