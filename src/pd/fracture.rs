//! Bond breaking (SPEC §1.1): a bond breaks, irreversibly, when its
//! linearized stretch reaches the critical stretch s0 of Eq. 8; pre-cracks
//! are segments that no bond crosses; damage is the lost share of a node's
//! bonds, weighted by `v V_j` (Eq. 10).

use super::Bonds;

/// Orientation of `c` relative to the line a → b (twice the signed area;
/// positive on its left).
pub(crate) fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// True if the bond p–q crosses the crack segment a–b: p and q lie on
/// opposite sides of the crack's line, and the crack reaches the bond (its
/// end on the bond counts: the bond through a crack tip is cut). A node on
/// the line itself belongs to its left side (seen from a to b): the crack's
/// faces are taken an infinitesimal distance apart, so a row of nodes on
/// the crack line (a lattice with nodes on its edges, whose middle row a
/// notch follows) is cut from the other side instead of bridging it.
pub fn crosses(p: [f64; 2], q: [f64; 2], a: [f64; 2], b: [f64; 2]) -> bool {
    let (o1, o2) = (orient(a, b, p), orient(a, b, q));
    let (o3, o4) = (orient(p, q, a), orient(p, q, b));
    (o1 >= 0.0) != (o2 >= 0.0) && o3 * o4 <= 0.0
}

/// The intact, breakable bonds whose stretch (for the node-major
/// displacement `u` over all nodes) has reached their critical stretch.
pub fn newly_broken(bonds: &Bonds, intact: &[bool], u: &[f64], out: &mut Vec<usize>) {
    out.clear();
    for (b, (&s0, &ok)) in bonds.critical_stretch.iter().zip(intact).enumerate() {
        // the flags first: broken and unbreakable bonds (no-fail zones)
        // skip the stretch
        if ok && s0.is_finite() && bonds.stretch(b, u) >= s0 {
            out.push(b);
        }
    }
}

/// Relative margin of [`BreakCheck`]'s bounds below `s0 |ξ|`: far above the
/// few units in the last place by which the division of the stretch and
/// the product `s0 |ξ|` can move a bond at its critical stretch.
const BOUND_MARGIN: f64 = 1e-12;

/// [`newly_broken`] without a division per bond: each intact, breakable
/// bond has a bound a little below `s0 |ξ|`, which the stretch's numerator
/// `e · (u_j − u_i)` reaches before the bond can break; only the bonds that
/// reach it take the exact test, so the same bonds break (the bound of a
/// broken or unbreakable bond is ∞). On Kalthoff–Winkler at 2 mm the check
/// of 35 462 bonds a step was 3 % of the run's samples.
pub struct BreakCheck {
    bound: Vec<f64>,
}

impl BreakCheck {
    /// The bounds of `bonds` with `intact` as it stands.
    pub fn new(bonds: &Bonds, intact: &[bool]) -> Self {
        let bound = bonds
            .critical_stretch
            .iter()
            .zip(&bonds.length)
            .zip(intact)
            .map(|((&s0, &l), &ok)| {
                let at = s0 * l;
                if ok && at.is_finite() {
                    at - BOUND_MARGIN * at.abs()
                } else {
                    f64::INFINITY
                }
            })
            .collect();
        Self { bound }
    }

    /// Bond b broke: it is not checked again.
    pub fn broken(&mut self, b: usize) {
        self.bound[b] = f64::INFINITY;
    }

    /// The bonds [`newly_broken`] finds, with the same `intact` as these
    /// bounds (broken bonds marked by [`broken`](Self::broken)).
    pub fn newly_broken(&self, bonds: &Bonds, intact: &[bool], u: &[f64], out: &mut Vec<usize>) {
        out.clear();
        // u by nodes: one bounds check and one load a node
        let (nodes, _) = u.as_chunks::<2>();
        let ends = bonds.i.iter().zip(&bonds.j);
        for (b, ((&i, &j), (e, &bound))) in ends.zip(bonds.e.iter().zip(&self.bound)).enumerate() {
            let (ui, uj) = (nodes[i as usize], nodes[j as usize]);
            // the numerator of `Bonds::stretch`, the same operations
            let p = e[0] * (uj[0] - ui[0]) + e[1] * (uj[1] - ui[1]);
            if p >= bound && intact[b] && bonds.stretch(b, u) >= bonds.critical_stretch[b] {
                out.push(b);
            }
        }
    }
}

/// Damage `φ_i = 1 − Σ_intact v V_j / Σ_all v V_j` of nodes `0..n` (0 for
/// a node without bonds); `volume` are the nodal volumes.
pub fn damage(bonds: &Bonds, intact: &[bool], volume: &[f64], n: usize) -> Vec<f64> {
    let (mut kept, mut all) = (vec![0.0; n], vec![0.0; n]);
    for (b, &ok) in intact.iter().enumerate().take(bonds.len()) {
        let (i, j) = (bonds.i[b] as usize, bonds.j[b] as usize);
        let v = bonds.volume_factor[b];
        for (node, other) in [(i, j), (j, i)] {
            if node < n {
                all[node] += v * volume[other];
                if ok {
                    kept[node] += v * volume[other];
                }
            }
        }
    }
    kept.iter()
        .zip(&all)
        .map(|(k, a)| if *a > 0.0 { 1.0 - k / a } else { 0.0 })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{critical_stretch, huang_kernel, micro_modulus_c0};

    /// Two nodes (0, 0) and (1, 0), δ = 3, unit volumes: one bond.
    fn pair(s0: f64) -> Bonds {
        let mut b = Bonds::default();
        b.add_lattice(
            &[[0.0, 0.0], [1.0, 0.0]],
            &[0, 1],
            &[1.0, 1.0],
            3.0,
            1.0,
            1.0,
            |_, _| true,
        );
        b.critical_stretch[0] = s0;
        b
    }

    #[test]
    fn a_bond_breaks_exactly_at_its_critical_stretch_and_stays_broken() {
        let s0 = 1e-3;
        let bonds = pair(s0);
        let mut intact = vec![true];
        let mut out = Vec::new();
        // stretch just below s0 (one ulp of the displacement): intact
        let below = [0.0, 0.0, s0 * (1.0 - 1e-12), 0.0];
        newly_broken(&bonds, &intact, &below, &mut out);
        assert!(out.is_empty());
        // exactly s0 (|ξ| = 1): breaks
        newly_broken(&bonds, &intact, &[0.0, 0.0, s0, 0.0], &mut out);
        assert_eq!(out, vec![0]);
        intact[0] = false;
        // compression or a return to zero does not heal it
        for u in [[0.0; 4], [0.0, 0.0, -1.0, 0.0], [0.0, 0.0, 2.0 * s0, 0.0]] {
            newly_broken(&bonds, &intact, &u, &mut out);
            assert!(out.is_empty());
        }
        // a transverse displacement has no linearized stretch
        let intact = vec![true];
        newly_broken(&bonds, &intact, &[0.0, 0.0, 0.0, 1.0], &mut out);
        assert!(out.is_empty());
        // a bond of infinite s0 (no-fail) never breaks
        newly_broken(&pair(f64::INFINITY), &intact, &[0.0, 0.0, 1.0, 0.0], &mut out);
        assert!(out.is_empty());
    }

    /// The bounded check breaks the bonds the exact one does: on a lattice
    /// stretched to within 1e-15 of the critical stretch, to it, and above
    /// it (the displacements that put bonds exactly at s0, where a bound
    /// without margin would have to be exact), with some bonds broken and
    /// some unbreakable.
    #[test]
    fn the_bounded_check_breaks_the_bonds_the_exact_one_does() {
        let n = 6;
        let pts: Vec<[f64; 2]> = (0..n * n).map(|k| [(k % n) as f64, (k / n) as f64]).collect();
        let ids: Vec<u32> = (0..pts.len() as u32).collect();
        let mut bonds = Bonds::default();
        bonds.add_lattice(&pts, &ids, &vec![1.0; pts.len()], 3.0, 1.0, 1.0, |_, _| true);
        let s0 = 1e-3;
        bonds.critical_stretch.iter_mut().enumerate().for_each(|(b, c)| {
            *c = if b % 7 == 3 { f64::INFINITY } else { s0 };
        });
        let mut intact = vec![true; bonds.len()];
        let mut check = BreakCheck::new(&bonds, &intact);
        for b in (0..bonds.len()).step_by(5) {
            intact[b] = false;
            check.broken(b);
        }
        let (mut want, mut got) = (Vec::new(), Vec::new());
        let mut any = 0;
        for scale in [1.0 - 1e-15, 1.0, 1.0 + 1e-15, 1.5] {
            // a uniform stretch s0·scale along x (bonds along x at exactly
            // that stretch), with a shear that spreads the others' stretches
            for shear in [0.0, 0.3e-3] {
                let u: Vec<f64> = pts
                    .iter()
                    .flat_map(|p| [s0 * scale * p[0], shear * p[0] + 0.1 * s0 * p[1]])
                    .collect();
                newly_broken(&bonds, &intact, &u, &mut want);
                check.newly_broken(&bonds, &intact, &u, &mut got);
                assert_eq!(got, want, "scale {scale}, shear {shear}");
                any += want.len();
            }
        }
        assert!(any > 0, "some bonds reach s0");
    }

    #[test]
    fn damage_of_a_hand_made_node_set() {
        // Node 0 at the origin with neighbours 1 (1, 0), 2 (0, 1), 3 (2, 0),
        // δ = 2.5, Δx = 1: bonds 0-1 and 0-2 (length 1, v = 1) and 0-3
        // (length 2, v = 1 since 2 ≤ δ − Δx/2), volumes 1, 2, 3, 4.
        let pts = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [2.0, 0.0]];
        let vol = [1.0, 2.0, 3.0, 4.0];
        let mut b = Bonds::default();
        b.add_lattice(&pts, &[0, 1, 2, 3], &vol, 2.5, 1.0, 1.0, |_, _| true);
        let find = |i: u32, j: u32| (0..b.len()).find(|&k| b.i[k] == i && b.j[k] == j).unwrap();
        let mut intact = vec![true; b.len()];
        intact[find(0, 3)] = false;
        let d = damage(&b, &intact, &vol, 4);
        // node 0: weights 2 (to 1), 3 (to 2), 4 (to 3); lost 4 of 9
        assert!((d[0] - 4.0 / 9.0).abs() < 1e-15, "{}", d[0]);
        // node 3: bonds to 0 (lost, weight 1), 1 (length 1, weight 2), and 2
        // (length √5 = 2.236 > δ − Δx/2 = 2: v = (δ − |ξ|)/Δx + 1/2 = 0.764,
        // weight 0.764 · 3)
        let v32 = crate::pd::volume_correction(5f64.sqrt(), 2.5, 1.0);
        let want = 1.0 / (1.0 + 2.0 + v32 * 3.0);
        assert!((d[3] - want).abs() < 1e-15, "{} vs {want}", d[3]);
        assert_eq!(d[1], 0.0);
    }

    #[test]
    fn precrack_filter_on_a_hand_made_lattice() {
        // A 6 × 6 lattice of spacing 1 and a crack from (−1, 2.5) to (2.5, 2.5)
        // (ends at x = 2.5, between columns): bonds between rows y ≤ 2 and
        // y ≥ 3 are cut where they pass left of x = 2.5.
        let pts: Vec<[f64; 2]> = (0..6).flat_map(|j| (0..6).map(move |i| [i as f64, j as f64])).collect();
        let ids: Vec<u32> = (0..36).collect();
        let (a, c) = ([-1.0, 2.5], [2.5, 2.5]);
        let mut all = Bonds::default();
        all.add_lattice(&pts, &ids, &[1.0; 36], 1.5, 1.0, 1.0, |_, _| true);
        let mut cut = Bonds::default();
        cut.add_lattice(&pts, &ids, &[1.0; 36], 1.5, 1.0, 1.0, |i, j| {
            !crosses(pts[i as usize], pts[j as usize], a, c)
        });
        // δ = 1.5: each node bonds to its 8 neighbours (lengths 1 and √2).
        // Across y = 2.5 the vertical bonds at x = 0, 1, 2 are cut (3), and
        // the diagonals whose crossing point x < 2.5: (0,2)-(1,3), (1,2)-(0,3),
        // (1,2)-(2,3), (2,2)-(1,3), (2,2)-(3,3) [crossing at 2.5, the tip],
        // (3,2)-(2,3) [at 2.5]: 6. Total 9.
        assert_eq!(all.len() - cut.len(), 9);
        // no kept bond crosses the crack
        for k in 0..cut.len() {
            let (p, q) = (pts[cut.i[k] as usize], pts[cut.j[k] as usize]);
            assert!(!crosses(p, q, a, c));
        }
        // parallel to the crack and touching its line: not cut
        assert!(!crosses([0.0, 2.5], [1.0, 2.5], a, c));
        // A node on the crack line belongs to its left face (above, for a
        // crack running in +x): a bond from it to a node below is cut, one
        // to a node above is kept, so a lattice row on the crack line does
        // not bridge the crack.
        assert!(crosses([0.0, 2.0], [0.0, 2.5], a, c));
        assert!(!crosses([0.0, 3.0], [0.0, 2.5], a, c));
        assert!(crosses([1.0, 2.0], [0.0, 2.5], a, c));
        // the same crack run from right to left: its left face is below
        assert!(!crosses([0.0, 2.0], [0.0, 2.5], c, a));
        assert!(crosses([0.0, 3.0], [0.0, 2.5], c, a));
    }

    #[test]
    fn critical_stretch_against_the_crack_energy_integral() {
        // The energy needed to break every bond across a straight crack, per
        // unit crack length (Silling & Askari 2005, in 2D with unit
        // thickness): G0 = 2 ∫_0^δ ∫_z^δ ∫_0^{acos(z/ξ)} (c(ξ) s0² ξ / 2) ξ dθ dξ dz.
        // Integrated here numerically (Gauss–Legendre in ξ and z, the θ
        // integral is acos(z/ξ)) with the Huang kernel and c0 of plane
        // stress, and solved for s0.
        let (e, g0, delta) = (65e9, 204.0, 3e-3);
        let c0 = micro_modulus_c0(e, delta, crate::case::Plane::Stress);
        let (x, w) = crate::bem::quadrature::gauss_legendre_cached(24);
        let map = |a: f64, b: f64| -> Vec<(f64, f64)> {
            x.iter()
                .zip(w)
                .map(|(&t, &wt)| (0.5 * (a + b) + 0.5 * (b - a) * t, 0.5 * (b - a) * wt))
                .collect()
        };
        let mut unit = 0.0; // G0 / s0²
                            // ξ outermost: ∫_0^δ dξ ∫_0^ξ dz
        for (xi, wxi) in map(0.0, delta) {
            let c = c0 * huang_kernel(xi, delta);
            for (z, wz) in map(0.0, xi) {
                let theta = (z / xi).acos();
                unit += 2.0 * c * xi * xi / 2.0 * theta * wz * wxi;
            }
        }
        let s0_integral = (g0 / unit).sqrt();
        // closed form of the same integral: ∫_0^ξ acos(z/ξ) dz = ξ, so
        // G0/s0² = c0 ∫_0^δ ξ³ (1 − ξ²/δ²)² dξ = c0 δ⁴/24.
        let s0_closed = (24.0 * g0 / (c0 * delta.powi(4))).sqrt();
        let s0_eq8 = critical_stretch(g0, e, delta);
        println!("s0: integral {s0_integral:.6e}, closed form {s0_closed:.6e}, Eq. 8 {s0_eq8:.6e}");
        // the quadrature resolves the acos kink at z = ξ to ~1e-5
        assert!(
            (s0_integral / s0_closed - 1.0).abs() < 1e-4,
            "{s0_integral} vs {s0_closed}"
        );
        // Eq. 8 is 0.82 % below the integral (its 1024π/(7(120π − 133)) =
        // 0.5996π against 192π/315 = 0.6095π for the squared stretch): a
        // disagreement with the paper, reported in validation/fracture.md;
        // bempd uses Eq. 8 as SPEC §1.1 prescribes.
        assert!(
            (s0_closed / s0_eq8 - 1.0 - 0.00828).abs() < 2e-4,
            "{}",
            s0_closed / s0_eq8
        );
    }
}
