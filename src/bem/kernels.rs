//! Kelvin fundamental solutions of 2D elastostatics (paper Eq. 16).
//!
//! Plane strain, source x, field point y, `r = |y − x|`, `r,i = (y_i − x_i)/r`,
//! n the outward unit normal at y, `∂r/∂n = r,l n_l`:
//!
//! - `U*_ij = C [(3 − 4ν) δ_ij ln(ℓ/r) + r,i r,j]`, `C = 1/(8πG(1 − ν))`;
//! - `T*_ij = −1/(4π(1 − ν) r) {[(1 − 2ν) δ_ij + 2 r,i r,j] ∂r/∂n
//!   − (1 − 2ν)(r,i n_j − r,j n_i)}`.
//!
//! `U*_ij` is the displacement in direction j at y due to a unit point force
//! in direction i at x, and `T*_ij` the traction `σ_jk n_k` of that field on
//! the surface with normal n (Eq. 16 of the paper prints the antisymmetric
//! term as `n_i r,j − n_j r,i` outside the braces with the opposite overall
//! sign, which is the same thing). Plane stress uses the same formulas with
//! `ν̄ = ν/(1 + ν)` and the same shear modulus G.
//!
//! The reference length ℓ (`ln(ℓ/r)` instead of `ln(1/r)`) moves the
//! degenerate scale of the 2D logarithmic kernel away from the body's size;
//! it adds `C(3 − 4ν) ln ℓ δ_ij` to U*, a constant that must be added
//! identically in the boundary (G) and in the inertia (RIM) integrals.

use std::f64::consts::PI;

/// Elastic constants as the kernels use them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kelvin {
    /// Shear modulus G, Pa.
    pub shear_modulus: f64,
    /// The kernels' Poisson's ratio: ν (plane strain) or ν/(1 + ν) (plane stress).
    pub nu: f64,
    /// Reference length ℓ of `ln(ℓ/r)`, m.
    pub ref_length: f64,
}

impl Kelvin {
    /// Plane strain constants.
    pub fn plane_strain(shear_modulus: f64, nu: f64, ref_length: f64) -> Self {
        Self {
            shear_modulus,
            nu,
            ref_length,
        }
    }

    /// Plane stress: the plane strain kernels with ν̄ = ν/(1 + ν).
    pub fn plane_stress(shear_modulus: f64, nu: f64, ref_length: f64) -> Self {
        Self {
            shear_modulus,
            nu: nu / (1.0 + nu),
            ref_length,
        }
    }

    /// `C = 1/(8πG(1 − ν))`.
    pub fn c_u(&self) -> f64 {
        1.0 / (8.0 * PI * self.shear_modulus * (1.0 - self.nu))
    }

    /// `U*` as `[U11, U12, U22]` (symmetric) at the offset `d = y − x`.
    pub fn u(&self, d: [f64; 2]) -> [f64; 3] {
        let r = d[0].hypot(d[1]);
        let (r1, r2) = (d[0] / r, d[1] / r);
        let c = self.c_u();
        let diag = (3.0 - 4.0 * self.nu) * (self.ref_length / r).ln();
        [c * (diag + r1 * r1), c * r1 * r2, c * (diag + r2 * r2)]
    }

    /// `T*` as `[[T11, T12], [T21, T22]]` at the offset `d = y − x` for the
    /// outward unit normal `n` at y.
    pub fn t(&self, d: [f64; 2], n: [f64; 2]) -> [[f64; 2]; 2] {
        let r = d[0].hypot(d[1]);
        let rr = [d[0] / r, d[1] / r];
        let drdn = rr[0] * n[0] + rr[1] * n[1];
        let a = 1.0 - 2.0 * self.nu;
        let c = -1.0 / (4.0 * PI * (1.0 - self.nu) * r);
        let mut t = [[0.0; 2]; 2];
        for (i, row) in t.iter_mut().enumerate() {
            for (j, tij) in row.iter_mut().enumerate() {
                let delta = if i == j { 1.0 } else { 0.0 };
                *tij = c * ((a * delta + 2.0 * rr[i] * rr[j]) * drdn - a * (rr[i] * n[j] - rr[j] * n[i]));
            }
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Stress at y of the Kelvin solution for a unit force in direction i at
    /// the origin, from central differences of U*_ij and Hooke's law (plane
    /// strain, λ = 2Gν/(1 − 2ν)).
    fn stress_fd(k: &Kelvin, i: usize, y: [f64; 2], h: f64) -> [[f64; 2]; 2] {
        let u = |p: [f64; 2]| -> [f64; 2] {
            let v = k.u(p);
            if i == 0 {
                [v[0], v[1]]
            } else {
                [v[1], v[2]]
            }
        };
        let mut grad = [[0.0; 2]; 2]; // grad[j][l] = ∂u_j/∂y_l
        for l in 0..2 {
            let (mut p, mut m) = (y, y);
            p[l] += h;
            m[l] -= h;
            let (up, um) = (u(p), u(m));
            for j in 0..2 {
                grad[j][l] = (up[j] - um[j]) / (2.0 * h);
            }
        }
        let g = k.shear_modulus;
        let lam = 2.0 * g * k.nu / (1.0 - 2.0 * k.nu);
        let div = grad[0][0] + grad[1][1];
        let mut s = [[0.0; 2]; 2];
        for j in 0..2 {
            for l in 0..2 {
                s[j][l] = g * (grad[j][l] + grad[l][j]) + if j == l { lam * div } else { 0.0 };
            }
        }
        s
    }

    #[test]
    fn traction_kernel_is_the_traction_of_the_displacement_kernel() {
        let k = Kelvin::plane_strain(1.3, 0.3, 2.0);
        for (y, n) in [
            ([0.7, -0.4], [0.6, 0.8]),
            ([-1.5, 0.2], [0.0, -1.0]),
            ([0.1, 2.3], [-0.8, 0.6]),
        ] {
            let t = k.t(y, n);
            for (i, ti) in t.iter().enumerate() {
                let s = stress_fd(&k, i, y, 1e-5);
                for (j, &tij) in ti.iter().enumerate() {
                    let fd = s[j][0] * n[0] + s[j][1] * n[1];
                    // Central differences with h = 1e-5 at |y| ~ 1: truncation
                    // ~1e-10 relative, round-off ~1e-16/h ~ 1e-11 of |U| ~ 0.1;
                    // 1e-7 absolute leaves room for both.
                    assert!((tij - fd).abs() < 1e-7, "T{i}{j}: {tij} vs {fd}");
                }
            }
        }
    }

    #[test]
    fn displacement_kernel_solves_navier_away_from_the_source() {
        // No body force away from the source: the divergence of the stress
        // (nested central differences) vanishes.
        let k = Kelvin::plane_strain(1.0, 0.25, 1.0);
        let h = 1e-3;
        for i in 0..2 {
            let y = [0.8, 0.5];
            let mut div = [0.0; 2];
            for l in 0..2 {
                let (mut p, mut m) = (y, y);
                p[l] += h;
                m[l] -= h;
                let (sp, sm) = (stress_fd(&k, i, p, 1e-5), stress_fd(&k, i, m, 1e-5));
                for j in 0..2 {
                    div[j] += (sp[j][l] - sm[j][l]) / (2.0 * h);
                }
            }
            // Nested differences: truncation ~h² |∂³σ| ~ 1e-6, round-off of
            // the inner 1e-5 steps ~1e-11/1e-3 = 1e-8; the stress itself is ~0.1.
            assert!(div[0].abs() < 1e-5 && div[1].abs() < 1e-5, "{div:?}");
        }
    }

    /// ∮ T*_ij dΓ over a circle of radius a centred at `c` (source at the
    /// origin), outward normal, midpoint rule with 4000 points.
    fn traction_circle(k: &Kelvin, a: f64, c: [f64; 2]) -> [[f64; 2]; 2] {
        let n = 4000;
        let mut s = [[0.0; 2]; 2];
        for q in 0..n {
            let th = (q as f64 + 0.5) / n as f64 * 2.0 * PI;
            let nrm = [th.cos(), th.sin()];
            let y = [c[0] + a * nrm[0], c[1] + a * nrm[1]];
            let t = k.t(y, nrm);
            for i in 0..2 {
                for j in 0..2 {
                    s[i][j] += t[i][j] * a * 2.0 * PI / n as f64;
                }
            }
        }
        s
    }

    #[test]
    fn traction_kernel_integrates_to_minus_identity_around_the_source() {
        // Equilibrium of the Kelvin solution: the tractions on a closed
        // contour around the unit point force balance it, ∮ T*_ij = −δ_ij
        // (source inside), and vanish for a source outside. The midpoint
        // rule on a smooth periodic integrand is exponentially accurate;
        // 1e-10 is round-off of 4000 terms.
        let k = Kelvin::plane_stress(2.0, 0.3, 5.0);
        let inside = traction_circle(&k, 1.0, [0.2, -0.1]);
        let outside = traction_circle(&k, 1.0, [3.0, 0.5]);
        for i in 0..2 {
            for j in 0..2 {
                let want = if i == j { -1.0 } else { 0.0 };
                assert!((inside[i][j] - want).abs() < 1e-10, "{inside:?}");
                assert!(outside[i][j].abs() < 1e-10, "{outside:?}");
            }
        }
    }

    #[test]
    fn symmetry_and_reference_length() {
        let k = Kelvin::plane_strain(1.0, 0.3, 1.0);
        let k2 = Kelvin { ref_length: 3.0, ..k };
        let d = [0.3, -1.1];
        let (u, u2) = (k.u(d), k2.u(d));
        // ln(ℓ/r) = ln ℓ − ln r: the diagonal shifts by C(3 − 4ν) ln 3 only.
        let shift = k.c_u() * (3.0 - 4.0 * 0.3) * 3f64.ln();
        assert!((u2[0] - u[0] - shift).abs() < 1e-15 && (u2[2] - u[2] - shift).abs() < 1e-15);
        assert_eq!(u2[1], u[1]);
        // U*(d) = U*(−d): the kernel is even.
        assert_eq!(k.u([-d[0], -d[1]]), u);
        // Plane stress: ν̄ = ν/(1 + ν).
        assert!((Kelvin::plane_stress(1.0, 0.3, 1.0).nu - 0.3 / 1.3).abs() < 1e-16);
    }
}
