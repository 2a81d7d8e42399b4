//! Elastic constants and the peridynamic constants derived from them.

use std::f64::consts::PI;

use crate::case::{Material, Plane};

/// Micro-modulus constant `c0` of the Huang kernel (Eq. 7), N/m⁶ per unit
/// thickness: `315E/(8πδ³)` in plane stress, `210E/(5πδ³)` in plane strain.
///
/// With `g = (1 − (ξ/δ)²)²` these make the PD strain energy of a uniform
/// dilatation equal the classical one with ν = 1/3 (stress) or 1/4 (strain).
pub fn micro_modulus_c0(young: f64, horizon: f64, plane: Plane) -> f64 {
    match plane {
        Plane::Stress => 315.0 * young / (8.0 * PI * horizon.powi(3)),
        Plane::Strain => 210.0 * young / (5.0 * PI * horizon.powi(3)),
    }
}

/// The kernel `g(ξ) = (1 − (ξ/δ)²)²` for `ξ ≤ δ`, else 0 (Eq. 7).
pub fn huang_kernel(xi: f64, horizon: f64) -> f64 {
    if xi > horizon {
        0.0
    } else {
        let q = 1.0 - (xi / horizon).powi(2);
        q * q
    }
}

/// Critical stretch `s0 = sqrt(1024πG0 / (7(120π − 133)Eδ))` (Eq. 8).
pub fn critical_stretch(fracture_energy: f64, young: f64, horizon: f64) -> f64 {
    (1024.0 * PI * fracture_energy / (7.0 * (120.0 * PI - 133.0) * young * horizon)).sqrt()
}

/// The Poisson's ratio that bond-based PD implies: 1/3 in plane stress,
/// 1/4 in plane strain.
pub fn pd_poisson(plane: Plane) -> f64 {
    match plane {
        Plane::Stress => 1.0 / 3.0,
        Plane::Strain => 0.25,
    }
}

impl Material {
    /// Shear modulus G = E / (2(1 + ν)), Pa.
    pub fn shear_modulus(&self) -> f64 {
        self.young / (2.0 * (1.0 + self.poisson))
    }

    /// Dilatational and shear wave speeds (c_d, c_s) of the in-plane
    /// problem, m/s.
    pub fn wave_speeds(&self) -> (f64, f64) {
        let (e, nu, rho) = (self.young, self.poisson, self.density);
        let g = self.shear_modulus();
        let m = match self.plane {
            Plane::Stress => e / (1.0 - nu * nu),
            Plane::Strain => e * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu)),
        };
        ((m / rho).sqrt(), (g / rho).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Strain energy density of a homogeneous deformation at a point deep
    /// inside the body: `W = ½ ∫_H ½ c(ξ) s² ξ dA`, integrated in polar
    /// coordinates with a high-order rule (exact value: a polynomial in ξ).
    fn pd_energy(c0: f64, delta: f64, strain: [[f64; 2]; 2]) -> f64 {
        let (nr, nt) = (400, 720);
        let mut w = 0.0;
        for ir in 0..nr {
            let r = (ir as f64 + 0.5) / nr as f64 * delta;
            let dr = delta / nr as f64;
            for it in 0..nt {
                let th = (it as f64 + 0.5) / nt as f64 * 2.0 * PI;
                let dth = 2.0 * PI / nt as f64;
                let e = [th.cos(), th.sin()];
                let mut s = 0.0;
                for i in 0..2 {
                    for j in 0..2 {
                        s += e[i] * strain[i][j] * e[j];
                    }
                }
                let c = c0 * huang_kernel(r, delta);
                w += 0.5 * 0.5 * c * s * s * r * r * dr * dth;
            }
        }
        w
    }

    /// Classical energy density ½ ε:C:ε of an isotropic 2D solid.
    fn classical_energy(e: f64, nu: f64, plane: Plane, strain: [[f64; 2]; 2]) -> f64 {
        let (lam, mu) = match plane {
            Plane::Stress => (e * nu / (1.0 - nu * nu), e / (2.0 * (1.0 + nu))),
            Plane::Strain => (e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)), e / (2.0 * (1.0 + nu))),
        };
        let tr = strain[0][0] + strain[1][1];
        let mut ee = 0.0;
        for row in &strain {
            for v in row {
                ee += v * v;
            }
        }
        0.5 * lam * tr * tr + mu * ee
    }

    #[test]
    fn c0_reproduces_classical_energy() {
        // Midpoint rule with 400 × 720 cells on a smooth polynomial integrand:
        // relative error ~1e-6, so 1e-5 is the test's resolution.
        let (e, delta) = (3.0e7, 1.2);
        let dil = [[1e-3, 0.0], [0.0, 1e-3]];
        let shear = [[0.0, 1e-3], [1e-3, 0.0]];
        for (plane, nu) in [(Plane::Stress, 1.0 / 3.0), (Plane::Strain, 0.25)] {
            let c0 = micro_modulus_c0(e, delta, plane);
            for strain in [dil, shear] {
                let pd = pd_energy(c0, delta, strain);
                let cl = classical_energy(e, nu, plane, strain);
                assert!((pd / cl - 1.0).abs() < 1e-5, "{plane:?}: {pd} vs {cl}");
            }
        }
    }

    #[test]
    fn critical_stretch_value() {
        // Eq. 8 for Duran glass (G0 = 204 J/m², E = 65 GPa) with δ = 3 mm,
        // evaluated by hand: 1024π·204 = 6.562661e5,
        // 7(120π − 133)·65e9·3e-3 = 3.330479e11, ratio 1.970493e-6,
        // s0 = 1.403740e-3. Tolerance: the 7 digits written here.
        let s0 = critical_stretch(204.0, 65e9, 3e-3);
        assert!((s0 / 1.403740e-3 - 1.0).abs() < 1e-6, "{s0}");
    }
}
