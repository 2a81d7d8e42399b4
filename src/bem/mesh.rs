//! Boundary discretization of a rectangular BEM region: straight quadratic
//! 3-node elements, counter-clockwise, with a node spacing chosen per edge,
//! and a grid of internal nodes.
//!
//! Displacement is continuous at every boundary node, corners included.
//! Traction is continuous along an edge but not across a corner: a corner
//! node carries one traction value per side ("double traction values",
//! SPEC §1.2), so the traction unknowns are numbered per (edge, node) pair.

/// Shape functions of the quadratic element at ξ ∈ [−1, 1]:
/// `N1 = ξ(ξ − 1)/2`, `N2 = 1 − ξ²`, `N3 = ξ(ξ + 1)/2`.
pub fn shape(xi: f64) -> [f64; 3] {
    [0.5 * xi * (xi - 1.0), 1.0 - xi * xi, 0.5 * xi * (xi + 1.0)]
}

/// Parameter ξ of the element's local node k (−1, 0, 1).
pub const NODE_XI: [f64; 3] = [-1.0, 0.0, 1.0];

/// One straight quadratic element.
#[derive(Debug, Clone, PartialEq)]
pub struct Element {
    /// Boundary node indices (start, middle, end), counter-clockwise.
    pub nodes: [usize; 3],
    /// Traction slot of each local node.
    pub traction: [usize; 3],
    /// Edge of the rectangle: 0 bottom, 1 right, 2 top, 3 left.
    pub edge: usize,
    /// Start and end points, m.
    pub a: [f64; 2],
    /// End point, m.
    pub b: [f64; 2],
}

impl Element {
    /// Length, m.
    pub fn length(&self) -> f64 {
        (self.b[0] - self.a[0]).hypot(self.b[1] - self.a[1])
    }

    /// Jacobian dΓ/dξ = L/2.
    pub fn jacobian(&self) -> f64 {
        0.5 * self.length()
    }

    /// Point at ξ.
    pub fn point(&self, xi: f64) -> [f64; 2] {
        let s = 0.5 * (xi + 1.0);
        [
            self.a[0] + s * (self.b[0] - self.a[0]),
            self.a[1] + s * (self.b[1] - self.a[1]),
        ]
    }

    /// Unit tangent (direction of traversal).
    pub fn tangent(&self) -> [f64; 2] {
        let l = self.length();
        [(self.b[0] - self.a[0]) / l, (self.b[1] - self.a[1]) / l]
    }

    /// Pieces of ξ ∈ [−1, 1] graded toward the source `x` for near-singular
    /// integration (each piece no longer than its distance to x): the foot
    /// of the perpendicular from x as ξ0, the distance to the element's line
    /// in ξ units as d.
    pub fn graded_pieces(&self, x: [f64; 2]) -> super::quadrature::GradedPieces {
        let (a, t, len) = (self.a, self.tangent(), self.length());
        let along = (x[0] - a[0]) * t[0] + (x[1] - a[1]) * t[1];
        let off = ((x[0] - a[0]) * t[1] - (x[1] - a[1]) * t[0]).abs();
        super::quadrature::graded_pieces(
            -1.0,
            1.0,
            2.0 * along / len - 1.0,
            (off / self.jacobian()).max(1e-12),
            super::quadrature::DEFAULT_SUBDIVISION_RATIO,
        )
    }

    /// Outward unit normal (the boundary runs counter-clockwise).
    pub fn normal(&self) -> [f64; 2] {
        let t = self.tangent();
        [t[1], -t[0]]
    }
}

/// The boundary and internal nodes of a rectangle.
#[derive(Debug, Clone)]
pub struct RectangleMesh {
    /// Boundary node positions, counter-clockwise from the lower-left corner, m.
    pub nodes: Vec<[f64; 2]>,
    /// Elements, counter-clockwise.
    pub elements: Vec<Element>,
    /// (edge, boundary node) of each traction slot.
    pub traction_slots: Vec<(usize, usize)>,
    /// Internal node positions, m.
    pub internal: Vec<[f64; 2]>,
    /// Boundary nodes at the four corners (lower-left, lower-right,
    /// upper-right, upper-left).
    pub corners: [usize; 4],
}

/// Why a rectangle cannot be meshed as asked.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshError {
    /// Edge index (0 bottom, 1 right, 2 top, 3 left), if one is at fault.
    pub edge: Option<usize>,
    /// Explanation.
    pub reason: String,
}

impl RectangleMesh {
    /// Meshes `[min, max]` with node spacing `spacing[e]` on edge e
    /// (0 bottom, 1 right, 2 top, 3 left): each edge's length must be an
    /// even number of spacings (elements of length 2·spacing). `internal`
    /// = (nx, ny) internal nodes on a regular grid strictly inside.
    pub fn new(min: [f64; 2], max: [f64; 2], spacing: [f64; 4], internal: (usize, usize)) -> Result<Self, MeshError> {
        let corners_xy = [min, [max[0], min[1]], max, [min[0], max[1]]];
        let mut nodes: Vec<[f64; 2]> = Vec::new();
        let mut elements = Vec::new();
        let mut traction_slots = Vec::new();
        let mut corners = [0; 4];
        for e in 0..4 {
            let (a, b) = (corners_xy[e], corners_xy[(e + 1) % 4]);
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            let h = spacing[e];
            if !(h.is_finite() && h > 0.0) {
                return Err(MeshError {
                    edge: Some(e),
                    reason: format!("spacing must be > 0, got {h}"),
                });
            }
            let n_el = (len / (2.0 * h)).round();
            if n_el < 1.0 || (len / (2.0 * h) - n_el).abs() > 1e-9 * n_el.max(1.0) {
                return Err(MeshError {
                    edge: Some(e),
                    reason: format!(
                        "length {len} is not an even number of spacings {h} (quadratic elements span two spacings)"
                    ),
                });
            }
            let n_el = n_el as usize;
            corners[e] = nodes.len();
            let at = |k: usize| -> [f64; 2] {
                let s = k as f64 / (2 * n_el) as f64;
                [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])]
            };
            // Nodes of this edge except its end corner (the next edge's start).
            let first = nodes.len();
            for k in 0..2 * n_el {
                nodes.push(at(k));
            }
            let slot0 = traction_slots.len();
            for k in 0..=2 * n_el {
                // the end corner's index is fixed below for the last edge
                traction_slots.push((e, first + k));
            }
            for m in 0..n_el {
                let ids = [first + 2 * m, first + 2 * m + 1, first + 2 * m + 2];
                elements.push(Element {
                    nodes: ids,
                    traction: [slot0 + 2 * m, slot0 + 2 * m + 1, slot0 + 2 * m + 2],
                    edge: e,
                    a: at(2 * m),
                    b: at(2 * m + 2),
                });
            }
        }
        // Each edge's last node is the next edge's first; the last edge's
        // wraps around to node 0.
        let n = nodes.len();
        for el in &mut elements {
            if el.nodes[2] == n {
                el.nodes[2] = 0;
            }
        }
        for slot in &mut traction_slots {
            if slot.1 == n {
                slot.1 = 0;
            }
        }
        let (nx, ny) = internal;
        let internal = (0..ny)
            .flat_map(|j| {
                (0..nx).map(move |i| {
                    [
                        min[0] + (i + 1) as f64 * (max[0] - min[0]) / (nx + 1) as f64,
                        min[1] + (j + 1) as f64 * (max[1] - min[1]) / (ny + 1) as f64,
                    ]
                })
            })
            .collect();
        Ok(Self {
            nodes,
            elements,
            traction_slots,
            internal,
            corners,
        })
    }

    /// Total length of the boundary, m.
    pub fn perimeter(&self) -> f64 {
        self.elements.iter().map(Element::length).sum()
    }
}

impl RectangleMesh {
    /// True when this mesh is `other` moved by a translation: the same
    /// elements, slots and corners, and every boundary, element end and
    /// internal point offset from `other`'s by the offset of the first
    /// boundary node, to 1e-12 of the mesh's size. H, G and the RIM inertia
    /// depend on the points only through their differences (the Kelvin
    /// kernels of `x − y`, the rays from each source), so they are then
    /// `other`'s matrices, to the round-off of the coordinates.
    pub fn is_translate_of(&self, other: &RectangleMesh) -> bool {
        if self.nodes.len() != other.nodes.len()
            || self.internal.len() != other.internal.len()
            || self.elements.len() != other.elements.len()
            || self.traction_slots != other.traction_slots
            || self.corners != other.corners
        {
            return false;
        }
        let (Some(p0), Some(q0)) = (self.nodes.first(), other.nodes.first()) else {
            return false;
        };
        let shift = [p0[0] - q0[0], p0[1] - q0[1]];
        let size = self.perimeter();
        let moved = |p: &[f64; 2], q: &[f64; 2]| {
            (p[0] - q[0] - shift[0]).abs() <= 1e-12 * size && (p[1] - q[1] - shift[1]).abs() <= 1e-12 * size
        };
        let points = |m: &RectangleMesh| -> Vec<[f64; 2]> {
            let ends = m.elements.iter().flat_map(|e| [e.a, e.b]);
            m.nodes.iter().chain(&m.internal).copied().chain(ends).collect()
        };
        self.elements
            .iter()
            .zip(&other.elements)
            .all(|(a, b)| a.nodes == b.nodes && a.traction == b.traction && a.edge == b.edge)
            && points(self).iter().zip(&points(other)).all(|(p, q)| moved(p, q))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_two_subdomain_bem_mesh() {
        // Paper §3.1, Fig. 9: BEM 0–24 × 12 with 16 quadratic elements and 9
        // internal nodes; the interface (x = 24) and the edge parallel to it
        // (x = 0) have the PD spacing 3, the top and bottom 6 elements each.
        let m = RectangleMesh::new([0.0, -6.0], [24.0, 6.0], [2.0, 3.0, 2.0, 3.0], (3, 3)).unwrap();
        assert_eq!(m.elements.len(), 16);
        assert_eq!(m.nodes.len(), 32);
        assert_eq!(m.internal.len(), 9);
        // Two traction slots at each corner, one elsewhere: 32 + 4.
        assert_eq!(m.traction_slots.len(), 36);
        assert!((m.perimeter() - 72.0).abs() < 1e-12);
        // Elements chain: each one ends where the next starts, and the loop closes.
        for (k, el) in m.elements.iter().enumerate() {
            let next = &m.elements[(k + 1) % m.elements.len()];
            assert_eq!(el.nodes[2], next.nodes[0], "element {k}");
            assert_eq!(m.nodes[el.nodes[0]], el.a);
            assert_eq!(m.nodes[el.nodes[2]], el.b);
            let mid = el.point(0.0);
            let p = m.nodes[el.nodes[1]];
            assert!((mid[0] - p[0]).abs() < 1e-12 && (mid[1] - p[1]).abs() < 1e-12);
        }
        // Outward normals: bottom (0, −1), right (1, 0), top (0, 1), left (−1, 0).
        let want = [[0.0, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]];
        for el in &m.elements {
            let n = el.normal();
            assert!((n[0] - want[el.edge][0]).abs() < 1e-15 && (n[1] - want[el.edge][1]).abs() < 1e-15);
        }
        assert_eq!(m.nodes[m.corners[2]], [24.0, 6.0]);
        // A corner node has a traction slot on each of its two edges.
        let c = m.corners[1];
        let edges: Vec<usize> = m.traction_slots.iter().filter(|s| s.1 == c).map(|s| s.0).collect();
        assert_eq!(edges, vec![0, 1]);
    }

    #[test]
    fn shape_functions_interpolate_and_sum_to_one() {
        for (k, &xi) in NODE_XI.iter().enumerate() {
            let n = shape(xi);
            for (j, v) in n.iter().enumerate() {
                assert_eq!(*v, if j == k { 1.0 } else { 0.0 });
            }
        }
        let n = shape(0.3);
        assert!((n.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        // Linear reproduction: Σ N_k ξ_k = ξ.
        assert!((-n[0] + n[2] - 0.3).abs() < 1e-15);
    }

    #[test]
    fn spacing_must_fit() {
        let err = RectangleMesh::new([0.0, 0.0], [10.0, 4.0], [1.5, 1.0, 1.0, 1.0], (0, 0)).unwrap_err();
        assert_eq!(err.edge, Some(0));
    }
}
