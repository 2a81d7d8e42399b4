//! Probes: the displacement at an exact point, by linear moving least
//! squares (MLS) over the nearby real nodes.
//!
//! With basis `p = [1, x − x_P, y − y_P]` and weights `w_k = (1 − (r_k/R)²)²`
//! the MLS value at the probe is `u(x_P) = Σ_k φ_k u_k` with
//! `φ_k = w_k [A⁻¹ p_k]_0`, `A = Σ_k w_k p_k p_kᵀ`. The stencil reproduces any
//! linear field exactly, so a probe on the boundary (between a node row and
//! the edge) is extrapolated consistently. A probe that coincides with a
//! node reads that node's value. Inside a BEM region the probe uses the
//! region's own RBF + linear interpolation instead (see `model.rs`).

use nalgebra::{Matrix3, Vector3};

use crate::geometry::Point;

/// A probe with its precomputed MLS stencil.
#[derive(Debug, Clone)]
pub struct Probe {
    /// Name (column prefix in `history.csv`).
    pub name: String,
    /// Position, m.
    pub at: Point,
    /// Node indices of the stencil.
    pub nodes: Vec<usize>,
    /// MLS shape function values φ_k at the probe.
    pub weights: Vec<f64>,
}

impl Probe {
    /// Builds the stencil from the real nodes; the support radius starts at
    /// 2.1 spacings (3×3 to 5×5 nodes) and grows until the moment matrix is
    /// well conditioned.
    pub fn new(name: &str, at: Point, nodes: &[Point], spacing: f64) -> Self {
        // A probe on a node reads that node (MLS does not interpolate: it
        // would return a weighted average there).
        if let Some(k) = nodes.iter().position(|p| p.dist(at) <= 1e-9 * spacing) {
            return Self {
                name: name.to_string(),
                at,
                nodes: vec![k],
                weights: vec![1.0],
            };
        }
        let mut radius = 2.1 * spacing;
        loop {
            if let Some((ids, w)) = stencil(at, nodes, radius) {
                return Self {
                    name: name.to_string(),
                    at,
                    nodes: ids,
                    weights: w,
                };
            }
            radius *= 1.5;
            assert!(
                radius < 1e6 * spacing.max(1e-300),
                "probe {name}: no nodes to interpolate from"
            );
        }
    }

    /// A probe with a given stencil.
    pub fn with_weights(name: &str, at: Point, nodes: Vec<usize>, weights: Vec<f64>) -> Self {
        Self {
            name: name.to_string(),
            at,
            nodes,
            weights,
        }
    }

    /// Interpolated displacement `[ux, uy]` from a node-major vector.
    pub fn displacement(&self, u_all: &[f64]) -> [f64; 2] {
        let mut out = [0.0; 2];
        for (&n, &w) in self.nodes.iter().zip(&self.weights) {
            out[0] += w * u_all[2 * n];
            out[1] += w * u_all[2 * n + 1];
        }
        out
    }
}

fn stencil(at: Point, nodes: &[Point], radius: f64) -> Option<(Vec<usize>, Vec<f64>)> {
    let mut ids = Vec::new();
    let mut a = Matrix3::zeros();
    let mut rows = Vec::new();
    for (k, p) in nodes.iter().enumerate() {
        let r = p.dist(at);
        if r >= radius {
            continue;
        }
        let q = 1.0 - (r / radius).powi(2);
        let w = q * q;
        // Scaled basis keeps A well conditioned whatever the units.
        let b = Vector3::new(1.0, (p.x - at.x) / radius, (p.y - at.y) / radius);
        a += w * b * b.transpose();
        ids.push(k);
        rows.push((w, b));
    }
    if ids.len() < 3 {
        return None;
    }
    let eig = a.symmetric_eigen();
    let (min, max) = eig
        .eigenvalues
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    if min <= 1e-8 * max {
        return None;
    }
    let ainv = a.try_inverse()?;
    let e0 = ainv.row(0).transpose();
    let weights = rows.iter().map(|(w, b)| w * e0.dot(b)).collect();
    Some((ids, weights))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_probe_on_a_node_reads_it() {
        let nodes = [
            Point::new(0.0, 0.0),
            Point::new(1.0, 0.0),
            Point::new(0.0, 1.0),
            Point::new(1.0, 1.0),
        ];
        let p = Probe::new("A", Point::new(1.0, 0.0), &nodes, 1.0);
        assert_eq!((p.nodes.clone(), p.weights.clone()), (vec![1], vec![1.0]));
        assert_eq!(p.displacement(&[0.0, 0.0, 3.0, -2.0, 0.0, 0.0, 0.0, 0.0]), [3.0, -2.0]);
    }

    #[test]
    fn reproduces_linear_fields_on_the_boundary() {
        let nodes: Vec<Point> = (0..100)
            .map(|k| Point::new(0.2 + 0.4 * (k % 10) as f64, 0.2 + 0.4 * (k / 10) as f64))
            .collect();
        for at in [Point::new(4.0, 2.0), Point::new(0.0, 0.0), Point::new(1.3, 2.9)] {
            let p = Probe::new("A", at, &nodes, 0.4);
            let u: Vec<f64> = nodes
                .iter()
                .flat_map(|q| [1.0 + 2.0 * q.x - 3.0 * q.y, -0.5 + 0.25 * q.x + q.y])
                .collect();
            let d = p.displacement(&u);
            // Exact up to round-off for a linear field (partition of unity
            // and linear consistency of MLS).
            assert!((d[0] - (1.0 + 2.0 * at.x - 3.0 * at.y)).abs() < 1e-12);
            assert!((d[1] - (-0.5 + 0.25 * at.x + at.y)).abs() < 1e-12);
        }
    }
}
