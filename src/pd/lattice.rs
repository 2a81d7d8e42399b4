//! The square lattice of a PD region.
//!
//! Along each axis the nodes sit either half a spacing inside an edge
//! (cell-centred, default) or on it (`nodes_on_edges`, for interfaces). Each
//! node owns the cell of side Δx centred on it, clipped to the region, so the
//! nodal volumes add up to the region's area exactly.

use crate::case::{PdRegionSpec, Side};
use crate::error::InputError;

/// Relative tolerance for "the region length is a whole number of spacings".
const FIT_TOL: f64 = 1e-9;

/// Node coordinates and cell widths along one axis of a region.
#[derive(Debug, Clone, PartialEq)]
pub struct LatticeAxis {
    /// Node coordinates, increasing, m.
    pub coords: Vec<f64>,
    /// Width of each node's cell inside the region, m.
    pub widths: Vec<f64>,
    /// Lattice spacing Δx, m.
    pub spacing: f64,
    /// Region bounds along this axis, m.
    pub lo: f64,
    /// Region bounds along this axis, m.
    pub hi: f64,
    /// Whether the low / high edges carry a row of nodes.
    pub on_edge: [bool; 2],
}

impl LatticeAxis {
    /// Lays out the nodes on `[lo, hi]`; `None` if the length does not fit
    /// the lattice (a whole number of spacings, or a whole number plus one
    /// half when exactly one edge carries nodes).
    pub fn new(lo: f64, hi: f64, spacing: f64, on_edge: [bool; 2]) -> Option<Self> {
        let cells = (hi - lo) / spacing;
        let offset = match on_edge {
            [false, false] | [true, true] => 0.0,
            _ => 0.5,
        };
        let k = (cells - offset).round();
        if k < 1.0 || ((cells - offset) - k).abs() > FIT_TOL * cells.max(1.0) {
            return None;
        }
        let k = k as usize;
        let first = if on_edge[0] { lo } else { lo + 0.5 * spacing };
        let n = match on_edge {
            [false, false] => k,
            [true, true] => k + 1,
            _ => k + 1,
        };
        let coords: Vec<f64> = (0..n).map(|i| first + i as f64 * spacing).collect();
        let widths = coords
            .iter()
            .map(|&c| (c + 0.5 * spacing).min(hi) - (c - 0.5 * spacing).max(lo))
            .collect();
        Some(Self {
            coords,
            widths,
            spacing,
            lo,
            hi,
            on_edge,
        })
    }

    /// Checks that a region's rectangle fits its lattice; `key` is the
    /// region's key path.
    pub fn check_region(pd: &PdRegionSpec, key: &str) -> Result<(), InputError> {
        for (axis, (a, b)) in [(Side::Left, Side::Right), (Side::Bottom, Side::Top)]
            .into_iter()
            .enumerate()
        {
            let on = [pd.nodes_on_edges.contains(&a), pd.nodes_on_edges.contains(&b)];
            if Self::new(pd.min[axis], pd.max[axis], pd.spacing, on).is_none() {
                let len = pd.max[axis] - pd.min[axis];
                let want = match on {
                    [false, false] | [true, true] => "a whole number of spacings",
                    _ => "a whole number of spacings plus one half",
                };
                return Err(InputError::new(
                    format!("{key}.spacing"),
                    format!(
                        "the region's {} extent {len} is not {want} ({} = {len}/{})",
                        ["x", "y"][axis],
                        len / pd.spacing,
                        pd.spacing
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Coordinates of the fictitious nodes that continue the lattice past
    /// the low (`high = false`) or high edge, nearest first: every layer
    /// closer than δ to the first *free* node row (a row on the edge is
    /// clamped with the layer), so each one carries bonds.
    pub fn outside(&self, high: bool, horizon: f64) -> Vec<f64> {
        let (edge, dir, on) = if high {
            (self.hi, 1.0, self.on_edge[1])
        } else {
            (self.lo, -1.0, self.on_edge[0])
        };
        let (start, first_free) = if on {
            (1.0, edge - dir * self.spacing)
        } else {
            (0.5, edge - dir * 0.5 * self.spacing)
        };
        (0..)
            .map(|i| edge + dir * (start + i as f64) * self.spacing)
            .take_while(|c| (c - first_free).abs() < horizon * (1.0 - FIT_TOL))
            .collect()
    }
}

/// The nodes of one PD region.
#[derive(Debug, Clone)]
pub struct PdLattice {
    /// Along x.
    pub x: LatticeAxis,
    /// Along y.
    pub y: LatticeAxis,
    /// Horizon δ = m Δx, m.
    pub horizon: f64,
}

impl PdLattice {
    /// Lattice of a validated region.
    pub fn new(pd: &PdRegionSpec) -> Self {
        let on = |s: Side| pd.nodes_on_edges.contains(&s);
        let x = LatticeAxis::new(pd.min[0], pd.max[0], pd.spacing, [on(Side::Left), on(Side::Right)])
            .expect("validated region fits its lattice");
        let y = LatticeAxis::new(pd.min[1], pd.max[1], pd.spacing, [on(Side::Bottom), on(Side::Top)])
            .expect("validated region fits its lattice");
        Self {
            x,
            y,
            horizon: pd.horizon_factor * pd.spacing,
        }
    }

    /// Node positions and volumes, x fastest.
    pub fn nodes(&self) -> impl Iterator<Item = ([f64; 2], f64)> + '_ {
        self.y.coords.iter().zip(&self.y.widths).flat_map(move |(&y, &wy)| {
            self.x
                .coords
                .iter()
                .zip(&self.x.widths)
                .map(move |(&x, &wx)| ([x, y], wx * wy))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_centred_and_on_edge_layouts() {
        let a = LatticeAxis::new(0.0, 48.0, 0.4, [false, false]).unwrap();
        assert_eq!(a.coords.len(), 120);
        assert!((a.coords[0] - 0.2).abs() < 1e-12 && (a.coords[119] - 47.8).abs() < 1e-12);
        let b = LatticeAxis::new(24.0, 48.0, 3.0, [true, true]).unwrap();
        assert_eq!(b.coords.len(), 9);
        assert_eq!(b.widths[0], 1.5);
        assert_eq!(b.widths[4], 3.0);
        let c = LatticeAxis::new(0.0, 3.5, 1.0, [true, false]).unwrap();
        assert_eq!(c.coords, vec![0.0, 1.0, 2.0, 3.0]);
        assert!(LatticeAxis::new(0.0, 3.5, 1.0, [false, false]).is_none());
        // Volumes add up to the length in every layout.
        for ax in [a, b, c] {
            let total: f64 = ax.widths.iter().sum();
            assert!((total - (ax.hi - ax.lo)).abs() < 1e-12 * (ax.hi - ax.lo));
        }
    }

    #[test]
    fn fictitious_layers() {
        let a = LatticeAxis::new(0.0, 12.0, 0.4, [false, false]).unwrap();
        // First free row at 0.2: layers at -0.2 and -0.6 are closer than
        // δ = 1.2 to it; -1.0 is at exactly δ (g = 0, no bond), so left out.
        let out = a.outside(false, 1.2);
        assert_eq!(out.len(), 2);
        assert!((out[1] + 0.6).abs() < 1e-12);
        // Row on the edge (clamped itself), first free row at 11.6: only
        // 12.4 is closer than δ to it.
        let b = LatticeAxis::new(0.0, 12.0, 0.4, [true, true]).unwrap();
        assert_eq!(b.outside(true, 1.2), vec![12.4]);
    }
}
