//! The discrete model built from a validated case: nodes (real ones first,
//! then the fictitious nodes of PD clamp layers), nodal volumes, bonds, the
//! DOF map with the prescribed (eliminated) DOFs, load vectors, initial
//! conditions and probe stencils.
//!
//! DOFs are node-major: `[ux0, uy0, ux1, uy1, ...]` over all nodes; the
//! solved system runs over the free DOFs only.

use crate::bem::condense::SlotSplit;
use crate::bem::kernels::Kelvin;
use crate::bem::mesh::RectangleMesh;
use crate::case::{BcKind, Case, Component, Distribution, PdLayer, RegionSpec, Side};
use crate::error::InputError;
use crate::geometry::{Point, Rect, Segment};
use crate::material::micro_modulus_c0;
use crate::pd::{Bonds, PdLattice};
use crate::probe::Probe;
use crate::timefn::TimeFn;

/// Marker in [`DofMap::free_of`] for a prescribed DOF.
pub const PRESCRIBED: usize = usize::MAX;

/// A prescribed DOF: `u = value · g(t)` (displacement) or `u = value · ∫g`
/// (velocity).
#[derive(Debug, Clone)]
pub struct Prescribed {
    /// Global DOF.
    pub dof: usize,
    /// Amplitude, m or m/s.
    pub value: f64,
    /// Displacement or velocity.
    pub kind: BcKind,
    /// Index into [`Model::time_fns`].
    pub time: usize,
    /// The `[[bc]]` that prescribes it.
    pub bc: usize,
}

/// Which global DOFs are solved for.
#[derive(Debug, Clone)]
pub struct DofMap {
    /// Free index of each global DOF, or [`PRESCRIBED`].
    pub free_of: Vec<usize>,
    /// Global DOF of each free index.
    pub global_of: Vec<usize>,
    /// The prescribed DOFs.
    pub prescribed: Vec<Prescribed>,
}

impl DofMap {
    /// Number of free DOFs.
    pub fn n_free(&self) -> usize {
        self.global_of.len()
    }
}

/// A load on the free DOFs: `F(t) = g(t) · f`.
#[derive(Debug, Clone)]
pub struct LoadVector {
    /// Index into [`Model::time_fns`].
    pub time: usize,
    /// (free DOF, force in N) pairs.
    pub entries: Vec<(usize, f64)>,
}

/// One region's summary for reports.
#[derive(Debug, Clone, Default)]
pub struct RegionInfo {
    /// Display name.
    pub name: String,
    /// Lattice spacing, m.
    pub spacing: f64,
    /// Horizon δ, m.
    pub horizon: f64,
    /// Real nodes the region created (a BEM region's interface nodes are
    /// the PD region's).
    pub nodes: std::ops::Range<usize>,
}

/// The discrete model.
#[derive(Debug, Clone)]
pub struct Model {
    /// Node positions, m (real nodes `0..n_real`, then fictitious).
    pub nodes: Vec<Point>,
    /// Nodal volumes (areas × unit thickness), m³.
    pub volume: Vec<f64>,
    /// Region index of each node; −1 for fictitious nodes.
    pub region_of: Vec<i32>,
    /// Number of real (body) nodes.
    pub n_real: usize,
    /// The regions.
    pub regions: Vec<RegionInfo>,
    /// All bonds.
    pub bonds: Bonds,
    /// DOF numbering.
    pub dofs: DofMap,
    /// Lumped nodal mass ρV of every node, kg.
    pub mass: Vec<f64>,
    /// Time functions used by loads and prescribed DOFs.
    pub time_fns: Vec<TimeFn>,
    /// Loads.
    pub loads: Vec<LoadVector>,
    /// Initial displacement over global DOFs, m.
    pub u0: Vec<f64>,
    /// Initial velocity over global DOFs, m/s.
    pub v0: Vec<f64>,
    /// Probe stencils.
    pub probes: Vec<Probe>,
    /// Smallest lattice spacing, m.
    pub min_spacing: f64,
    /// The BEM regions.
    pub bem: Vec<BemRegionModel>,
}

/// A known traction on a BEM traction slot: `t(t) = value · g(t)`.
#[derive(Debug, Clone)]
pub struct SlotLoad {
    /// Slot index in the region's mesh.
    pub slot: usize,
    /// Amplitude `[tx, ty]`, Pa.
    pub value: [f64; 2],
    /// Index into [`Model::time_fns`].
    pub time: usize,
}

/// An edge of a BEM region that is an interface with a PD region
/// (SPEC §1.3): its boundary nodes are the PD region's edge nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct InterfaceEdge {
    /// Mesh edge (0 bottom, 1 right, 2 top, 3 left).
    pub edge: usize,
    /// The PD region on the other side (index in the case's regions).
    pub pd_region: usize,
    /// Its lattice spacing Δx, m.
    pub spacing: f64,
}

/// A BEM region of the model: its mesh, kernel constants, loads and
/// interfaces. Its application points (boundary nodes, then internal
/// nodes) are the model nodes `nodes[k]`; on an interface these are PD
/// nodes.
#[derive(Debug, Clone)]
pub struct BemRegionModel {
    /// Index in the case's regions.
    pub region: usize,
    /// Boundary elements, traction slots and internal nodes.
    pub mesh: RectangleMesh,
    /// Model node of each application point.
    pub nodes: Vec<usize>,
    /// Smallest edge spacing, m (the weight of the internal rows).
    pub spacing: f64,
    /// Edges coupled to PD regions.
    pub interfaces: Vec<InterfaceEdge>,
    /// Per boundary node: the interface length it carries (Eq. 27's Δx,
    /// half of it at the ends of an interface), m; 0 off interfaces.
    pub interface_weight: Vec<f64>,
    /// How interface rows are weighted.
    pub traction_weight: crate::case::TractionWeight,
    /// Kernel constants (plane stress uses ν̄).
    pub kelvin: Kelvin,
    /// Density ρ, kg/m³.
    pub density: f64,
    /// RBF support d_A, m.
    pub support: f64,
    /// Primary and secondary traction slots.
    pub split: SlotSplit,
    /// Known tractions on slots (loads); all other known slots are free.
    pub slot_loads: Vec<SlotLoad>,
}

impl BemRegionModel {
    /// Number of nodes (boundary + internal).
    pub fn n_nodes(&self) -> usize {
        self.mesh.nodes.len() + self.mesh.internal.len()
    }
}

impl Model {
    /// Builds the model of a validated case.
    pub fn build(case: &Case) -> Result<Self, InputError> {
        let mut b = Builder::default();
        let n = case.regions.len();
        b.regions = vec![RegionInfo::default(); n];
        b.lattices = vec![None; n];
        b.bem = vec![None; n];
        b.bem_corner_dirichlet = vec![Default::default(); n];
        b.fictitious = vec![Vec::new(); n];
        b.twins = vec![Vec::new(); n];
        // PD regions first: the interface nodes of a BEM region are theirs.
        for (r, region) in case.regions.iter().enumerate() {
            if let RegionSpec::Pd(pd) = region {
                b.add_pd_region(r, pd);
            }
        }
        for (r, region) in case.regions.iter().enumerate() {
            if let RegionSpec::Bem(bem) = region {
                b.add_bem_region(r, bem, case)?;
            }
        }
        let n_real = b.nodes.len();
        b.fictitious_start = n_real;
        for (k, bc) in case.bcs.iter().enumerate() {
            b.add_bc(k, bc, case)?;
        }
        b.split_bem_slots()?;
        b.make_bonds(case);
        let dofs = b.dof_map();
        let loads = b.loads(case, &dofs)?;
        let (u0, v0) = b.initial(case);
        let real: Vec<Point> = b.nodes[..n_real].to_vec();
        let bem: Vec<BemRegionModel> = b.bem.iter().flatten().cloned().collect();
        let probes = case
            .probes
            .iter()
            .map(|p| {
                bem_probe(&bem, &p.name, p.at).unwrap_or_else(|| Probe::new(&p.name, p.at.into(), &real, b.min_spacing))
            })
            .collect();
        let mass = b.volume.iter().map(|v| v * case.material.density).collect();
        Ok(Model {
            nodes: b.nodes,
            volume: b.volume,
            region_of: b.region_of,
            n_real,
            regions: b.regions,
            bonds: b.bonds,
            dofs,
            mass,
            time_fns: b.time_fns,
            loads,
            u0,
            v0,
            probes,
            min_spacing: b.min_spacing,
            bem,
        })
    }

    /// Number of global DOFs.
    pub fn n_dofs(&self) -> usize {
        2 * self.nodes.len()
    }

    /// Prescribed displacement of `p` at time `t`.
    pub fn prescribed_value(&self, p: &Prescribed, t: f64) -> f64 {
        let g = &self.time_fns[p.time];
        match p.kind {
            BcKind::Displacement => p.value * g.value(t),
            BcKind::Velocity => p.value * g.integral(t),
        }
    }

    /// Prescribed velocity of `p` at time `t` (by the exact derivative for
    /// velocity BCs, by a central difference of the time function otherwise).
    pub fn prescribed_velocity(&self, p: &Prescribed, t: f64) -> f64 {
        let g = &self.time_fns[p.time];
        match p.kind {
            BcKind::Velocity => p.value * g.value(t),
            BcKind::Displacement => {
                let h = 1e-7 * t.abs().max(1e-3);
                p.value * (g.value(t + h) - g.value(t - h)) / (2.0 * h)
            }
        }
    }

    /// True when every prescribed displacement is zero at all times.
    pub fn homogeneous_dirichlet(&self) -> bool {
        self.dofs.prescribed.iter().all(|p| p.value == 0.0)
    }

    /// Fills the global displacement vector from the free one at time `t`.
    pub fn expand_into(&self, u_free: &[f64], t: f64, u_all: &mut [f64]) {
        for (k, &g) in self.dofs.global_of.iter().enumerate() {
            u_all[g] = u_free[k];
        }
        for p in &self.dofs.prescribed {
            u_all[p.dof] = self.prescribed_value(p, t);
        }
    }

    /// Total mass of the body, kg (PD nodal masses plus ρ × area of the
    /// BEM regions).
    pub fn total_mass(&self) -> f64 {
        let bem: f64 = self
            .bem
            .iter()
            .map(|b| {
                let c = b.mesh.corners.map(|k| b.mesh.nodes[k]);
                b.density * (c[2][0] - c[0][0]) * (c[2][1] - c[0][1])
            })
            .sum();
        self.mass[..self.n_real].iter().sum::<f64>() + bem
    }

    /// Number of PD nodes, BEM boundary nodes and BEM internal nodes
    /// (interface nodes count as PD and as BEM boundary nodes).
    pub fn node_kinds(&self) -> (usize, usize, usize) {
        let (nb, ni) = self
            .bem
            .iter()
            .fold((0, 0), |(b, i), r| (b + r.mesh.nodes.len(), i + r.mesh.internal.len()));
        let own: usize = self.bem.iter().map(|r| self.regions[r.region].nodes.len()).sum();
        (self.n_real - own, nb, ni)
    }
}

#[derive(Default)]
struct Builder {
    nodes: Vec<Point>,
    volume: Vec<f64>,
    region_of: Vec<i32>,
    regions: Vec<RegionInfo>,
    /// Per region: the PD lattice (None for BEM regions).
    lattices: Vec<Option<PdLattice>>,
    /// Per region: the BEM region (None for PD regions).
    bem: Vec<Option<BemRegionModel>>,
    /// Per BEM region and corner: the edge whose Dirichlet BC covers the
    /// corner node, with the BC index.
    bem_corner_dirichlet: Vec<[Vec<(usize, usize)>; 4]>,
    /// Fictitious nodes per region (indices into `nodes`).
    fictitious: Vec<Vec<usize>>,
    /// Per PD region: the twins of its nodes where two BEM regions meet
    /// along a notch at their interface with it (see
    /// [`Builder::share_interface_nodes`]).
    twins: Vec<Vec<usize>>,
    /// The BEM region each PD interface node was first shared with.
    interface_owner: std::collections::HashMap<usize, usize>,
    /// Nodes on a pre-crack line that belong to a given face: the point,
    /// just off the line on that face, at which the pre-crack test of their
    /// bonds sees them (every other node is seen at its own position).
    face_point: std::collections::HashMap<usize, [f64; 2]>,
    fictitious_start: usize,
    /// Prescription per global DOF: (bc index, kind, value, time fn).
    prescription: Vec<Option<(usize, BcKind, f64, usize)>>,
    time_fns: Vec<TimeFn>,
    bonds: Bonds,
    min_spacing: f64,
}

impl Builder {
    fn add_pd_region(&mut self, r: usize, pd: &crate::case::PdRegionSpec) {
        let lat = PdLattice::new(pd);
        let start = self.nodes.len();
        for (p, v) in lat.nodes() {
            self.nodes.push(p.into());
            self.volume.push(v);
            self.region_of.push(r as i32);
        }
        self.regions[r] = RegionInfo {
            name: pd.name.clone().unwrap_or_else(|| format!("region[{r}]")),
            spacing: pd.spacing,
            horizon: lat.horizon,
            nodes: start..self.nodes.len(),
        };
        self.min_spacing = if self.min_spacing == 0.0 {
            pd.spacing
        } else {
            self.min_spacing.min(pd.spacing)
        };
        self.lattices[r] = Some(lat);
    }

    fn add_bem_region(&mut self, r: usize, spec: &crate::case::BemRegionSpec, case: &Case) -> Result<(), InputError> {
        let mesh = RectangleMesh::new(
            spec.min,
            spec.max,
            spec.edge_spacings(),
            (spec.internal[0], spec.internal[1]),
        )
        .expect("validated BEM mesh");
        let n_app = mesh.nodes.len() + mesh.internal.len();
        let mut nodes = vec![usize::MAX; n_app];
        let mut interface_weight = vec![0.0; mesh.nodes.len()];
        let interfaces = self.bem_interfaces(r, spec, case)?;
        for itf in &interfaces {
            self.share_interface_nodes(r, &mesh, itf, &mut nodes, &mut interface_weight, case)?;
        }
        let first = self.nodes.len();
        for (k, p) in mesh.nodes.iter().chain(&mesh.internal).enumerate() {
            if nodes[k] == usize::MAX {
                nodes[k] = self.nodes.len();
                self.nodes.push(Point::new(p[0], p[1]));
                self.volume.push(0.0);
                self.region_of.push(r as i32);
            }
        }
        let m = &case.material;
        let g = m.shear_modulus();
        let kelvin = match m.plane {
            crate::case::Plane::Stress => Kelvin::plane_stress(g, m.poisson, spec.reference_length()),
            crate::case::Plane::Strain => Kelvin::plane_strain(g, m.poisson, spec.reference_length()),
        };
        let spacing = spec.edge_spacings().into_iter().fold(f64::INFINITY, f64::min);
        self.regions[r] = RegionInfo {
            name: spec.name.clone().unwrap_or_else(|| format!("region[{r}]")),
            spacing,
            horizon: 0.0,
            nodes: first..self.nodes.len(),
        };
        self.min_spacing = if self.min_spacing == 0.0 {
            spacing
        } else {
            self.min_spacing.min(spacing)
        };
        let split = SlotSplit::new(&mesh, [0, 1, 2, 3]).expect("default split");
        self.bem[r] = Some(BemRegionModel {
            region: r,
            mesh,
            nodes,
            spacing,
            interfaces,
            interface_weight,
            traction_weight: case.coupling.traction_weight,
            kelvin,
            density: m.density,
            support: spec.support(),
            split,
            slot_loads: Vec::new(),
        });
        Ok(())
    }

    /// The edges of BEM region `r` shared with PD regions, checked against
    /// SPEC §1.3: the whole BEM edge lies on the PD region's edge, that edge
    /// carries a node row, and the BEM node spacing along the interface and
    /// along the edge parallel to it equals the lattice spacing Δx.
    fn bem_interfaces(
        &self,
        r: usize,
        spec: &crate::case::BemRegionSpec,
        case: &Case,
    ) -> Result<Vec<InterfaceEdge>, InputError> {
        let rect = Rect::new(spec.min, spec.max);
        let names = ["bottom", "right", "top", "left"];
        let sub = if spec.edge_spacing.is_some() {
            "edge_spacing"
        } else {
            "spacing"
        };
        let mut out = Vec::new();
        for (p, other) in case.regions.iter().enumerate() {
            let RegionSpec::Pd(pd) = other else { continue };
            let Some((seg, side)) = rect.shared_edge(&other.rect()) else {
                continue;
            };
            let edge = side_index(side);
            let (axis, _) = side_axis(side);
            let along = 1 - axis;
            let edge_len = spec.max[along] - spec.min[along];
            if (seg.length() - edge_len).abs() > 1e-9 * edge_len {
                return Err(InputError::new(
                    format!("region[{r}]"),
                    format!(
                        "its {} edge meets PD region[{p}] over only part of its length: an interface must cover the whole BEM edge",
                        names[edge]
                    ),
                ));
            }
            let pd_side = opposite(side);
            if !pd.nodes_on_edges.contains(&pd_side) {
                return Err(InputError::new(
                    format!("region[{p}].nodes_on_edges"),
                    format!(
                        "must list \"{}\": that edge meets BEM region[{r}], whose interface nodes are PD nodes on the edge",
                        names[side_index(pd_side)]
                    ),
                ));
            }
            let spacings = spec.edge_spacings();
            for e in [edge, (edge + 2) % 4] {
                if (spacings[e] - pd.spacing).abs() > 1e-9 * pd.spacing {
                    let role = if e == edge {
                        "an interface with PD region"
                    } else {
                        "parallel to its interface with PD region"
                    };
                    return Err(InputError::new(
                        format!("region[{r}].{sub}"),
                        format!(
                            "the {} edge ({role}[{p}]) has node spacing {} m; it must equal that region's Δx = {} m (SPEC §1.3)",
                            names[e], spacings[e], pd.spacing
                        ),
                    ));
                }
            }
            out.push(InterfaceEdge {
                edge,
                pd_region: p,
                spacing: pd.spacing,
            });
        }
        Ok(out)
    }

    /// Maps the boundary nodes of interface edge `itf` of BEM region `r` to
    /// the PD nodes at the same points, and sets their interface weights.
    ///
    /// Two BEM regions that meet along a notch (a pre-crack covering their
    /// shared edge, [`Case`]'s check) both end on the PD node where the
    /// notch reaches the interface. That node is not shared: it would weld
    /// the notch's faces together at its root. The second region gets a
    /// twin of it instead, at the same point, and the two split the node's
    /// volume. Each belongs to its region's face of the notch: the
    /// pre-crack test of their bonds sees them just off the line, on that
    /// face (`face_point`), so the twin bonds only to its own side and the
    /// original only to the other.
    fn share_interface_nodes(
        &mut self,
        r: usize,
        mesh: &RectangleMesh,
        itf: &InterfaceEdge,
        nodes: &mut [usize],
        weight: &mut [f64],
        case: &Case,
    ) -> Result<(), InputError> {
        let lat = self.lattices[itf.pd_region].as_ref().expect("PD region");
        let start = self.regions[itf.pd_region].nodes.start;
        let tol = 1e-6 * itf.spacing;
        let index = |coords: &[f64], v: f64| coords.iter().position(|&c| (c - v).abs() <= tol);
        let on_edge: Vec<usize> = {
            let mut v: Vec<usize> = mesh
                .traction_slots
                .iter()
                .filter(|&&(e, _)| e == itf.edge)
                .map(|&(_, n)| n)
                .collect();
            v.dedup();
            v
        };
        let (a, b) = (mesh.nodes[on_edge[0]], mesh.nodes[*on_edge.last().unwrap()]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let mut ids = Vec::with_capacity(on_edge.len());
        for &k in &on_edge {
            let p = mesh.nodes[k];
            let (Some(ix), Some(iy)) = (index(&lat.x.coords, p[0]), index(&lat.y.coords, p[1])) else {
                return Err(InputError::new(
                    format!("region[{r}]"),
                    format!(
                        "its interface node ({}, {}) is not a node of PD region[{}]: the lattice and the BEM nodes do not line up",
                        p[0], p[1], itf.pd_region
                    ),
                ));
            };
            ids.push(start + ix + lat.x.coords.len() * iy);
        }
        for (&k, mut id) in on_edge.iter().zip(ids) {
            let p = mesh.nodes[k];
            match self.interface_owner.get(&id) {
                Some(&r0) if r0 != r => id = self.notch_twin(id, r0, r, itf.pd_region, case)?,
                Some(_) => {}
                None => {
                    self.interface_owner.insert(id, r);
                }
            }
            if nodes[k] != usize::MAX && nodes[k] != id {
                return Err(InputError::new(
                    format!("region[{r}]"),
                    format!("its node ({}, {}) lies on two interfaces", p[0], p[1]),
                ));
            }
            nodes[k] = id;
            // Eq. 27: t_bc · Δx = −b_pc V_c — the node carries Δx of the
            // interface, half of it at the interface's ends.
            let s = (p[0] - a[0]).hypot(p[1] - a[1]);
            let h = 0.5 * itf.spacing;
            weight[k] = s.min(h) + (len - s).min(h);
        }
        Ok(())
    }

    /// The twin of PD node `id` (of PD region `pd`) for BEM region `r`,
    /// where `r` and BEM region `r0`, which already shares `id`, meet along
    /// a notch (see [`Self::share_interface_nodes`]).
    fn notch_twin(&mut self, id: usize, r0: usize, r: usize, pd: usize, case: &Case) -> Result<usize, InputError> {
        let p = self.nodes[id];
        let centre = |q: usize| {
            let c = case.regions[q].rect();
            [0.5 * (c.min.x + c.max.x), 0.5 * (c.min.y + c.max.y)]
        };
        let (c0, c) = (centre(r0), centre(r));
        let spacing = self.regions[pd].spacing;
        let orient = crate::pd::fracture::orient;
        // the pre-crack through p that separates the two regions
        let crack = case.fracture.precracks.iter().find(|s| {
            Segment::new(s[0].into(), s[1].into()).contains(p.to_array(), 1e-9 * spacing)
                && orient(s[0], s[1], c0) * orient(s[0], s[1], c) < 0.0
        });
        let Some(s) = crack else {
            return Err(InputError::new(
                format!("region[{r}]"),
                format!(
                    "its interface node ({}, {}) is also an interface node of region[{r0}], and no pre-crack separates the two there",
                    p.x, p.y
                ),
            ));
        };
        // just off the line, on the side of the region centred at c
        let d = [s[1][0] - s[0][0], s[1][1] - s[0][1]];
        let l = d[0].hypot(d[1]);
        let off = |c: [f64; 2]| {
            let e = 1e-6 * spacing * orient(s[0], s[1], c).signum() / l;
            [p.x - e * d[1], p.y + e * d[0]]
        };
        let twin = self.nodes.len();
        self.nodes.push(p);
        self.volume[id] *= 0.5;
        self.volume.push(self.volume[id]);
        self.region_of.push(pd as i32);
        self.twins[pd].push(twin);
        self.face_point.insert(id, off(c0));
        self.face_point.insert(twin, off(c));
        Ok(twin)
    }

    /// Prescribes the BEM boundary nodes on the segment of `bc`.
    fn add_bem_bc(
        &mut self,
        k: usize,
        bc: &crate::case::BcSpec,
        r: usize,
        side: Side,
        seg: &Segment,
    ) -> Result<(), InputError> {
        let edge = side_index(side);
        let bem = self.bem[r].as_ref().expect("BEM region");
        let tol = 1e-9 * self.regions[r].spacing;
        let mut targets = Vec::new();
        for &(e, node) in &bem.mesh.traction_slots {
            let p = bem.mesh.nodes[node];
            if e == edge && seg.contains(p, tol) && !targets.contains(&node) {
                targets.push(node);
            }
        }
        for (c, &corner) in bem.mesh.corners.iter().enumerate() {
            // corner c joins edges c − 1 and c
            if targets.contains(&corner) && (edge == c || edge == (c + 3) % 4) {
                self.bem_corner_dirichlet[r][c].push((edge, k));
            }
        }
        let global: Vec<usize> = targets.iter().map(|&n| bem.nodes[n]).collect();
        self.prescribe(k, bc, &global)
    }

    /// Chooses each BEM corner's primary traction slot: the edge whose
    /// Dirichlet BC covers the corner (its traction is unknown there); a
    /// corner whose displacement is prescribed from both edges would have
    /// two unknown tractions and is refused.
    fn split_bem_slots(&mut self) -> Result<(), InputError> {
        for r in 0..self.bem.len() {
            let Some(bem) = self.bem[r].as_mut() else { continue };
            let mut primary = [0, 1, 2, 3];
            for (c, list) in self.bem_corner_dirichlet[r].iter().enumerate() {
                let mut edges: Vec<usize> = list.iter().map(|&(e, _)| e).collect();
                // an interface edge's traction is unknown too
                let at_corner = [(c + 3) % 4, c];
                let interface: Vec<usize> = bem
                    .interfaces
                    .iter()
                    .map(|i| i.edge)
                    .filter(|e| at_corner.contains(e))
                    .collect();
                edges.extend(&interface);
                edges.sort_unstable();
                edges.dedup();
                match edges.as_slice() {
                    [] => {}
                    [e] => primary[c] = *e,
                    _ if !interface.is_empty() => {
                        let p = bem.mesh.nodes[bem.mesh.corners[c]];
                        return Err(InputError::new(
                            format!("region[{r}]"),
                            format!(
                                "the corner ({}, {}) joins an interface edge and another interface or prescribed edge: two unknown tractions meet there (unsupported corner)",
                                p[0], p[1]
                            ),
                        ));
                    }
                    _ => {
                        let p = bem.mesh.nodes[bem.mesh.corners[c]];
                        let k = list.iter().map(|&(_, k)| k).max().unwrap_or(0);
                        return Err(InputError::new(
                            format!("bc[{k}]"),
                            format!(
                                "the corner ({}, {}) of region[{r}] gets prescribed displacements from both its edges: two unknown tractions meet there (unsupported corner)",
                                p[0], p[1]
                            ),
                        ));
                    }
                }
            }
            bem.split = SlotSplit::new(&bem.mesh, primary).expect("corner edges meet their corner");
        }
        Ok(())
    }

    /// Records the prescription of `bc` on the global nodes `targets`.
    fn prescribe(&mut self, k: usize, bc: &crate::case::BcSpec, targets: &[usize]) -> Result<(), InputError> {
        let key = format!("bc[{k}]");
        if targets.is_empty() {
            return Err(InputError::new(
                format!("{key}.segment"),
                "selects no nodes (is it shorter than the node spacing?)",
            ));
        }
        let time = self.time_fn(&bc.time);
        self.prescription.resize(2 * self.nodes.len(), None);
        for &n in targets {
            for comp in &bc.fix {
                let c = match comp {
                    Component::Ux => 0,
                    Component::Uy => 1,
                };
                let dof = 2 * n + c;
                let new = (k, bc.kind, bc.value[c], time);
                match self.prescription[dof] {
                    None => self.prescription[dof] = Some(new),
                    Some((k0, kind0, v0, t0)) => {
                        if (kind0, v0, t0) != (bc.kind, bc.value[c], time) {
                            return Err(InputError::new(
                                key,
                                format!("prescribes a different motion on nodes already prescribed by bc[{k0}]"),
                            ));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn time_fn(&mut self, g: &TimeFn) -> usize {
        if let Some(k) = self.time_fns.iter().position(|h| h == g) {
            return k;
        }
        self.time_fns.push(g.clone());
        self.time_fns.len() - 1
    }

    /// The region and side whose edge holds `seg` (validated to exist).
    fn edge_of(case: &Case, seg: &Segment) -> (usize, Side) {
        case.regions
            .iter()
            .enumerate()
            .find_map(|(r, reg)| reg.rect().edge_containing(seg).map(|s| (r, s)))
            .expect("validated segment lies on a region edge")
    }

    fn add_bc(&mut self, k: usize, bc: &crate::case::BcSpec, case: &Case) -> Result<(), InputError> {
        let key = format!("bc[{k}]");
        let seg = Segment::new(bc.segment[0].into(), bc.segment[1].into());
        let (r, side) = Self::edge_of(case, &seg);
        if self.bem[r].is_some() {
            return self.add_bem_bc(k, bc, r, side, &seg);
        }
        let lat = self.lattices[r].clone().expect("PD region");
        let (normal_axis, high) = side_axis(side);
        let tangential = 1 - normal_axis;
        let (axis_n, axis_t) = if normal_axis == 0 {
            (&lat.x, &lat.y)
        } else {
            (&lat.y, &lat.x)
        };
        let edge = if high { axis_n.hi } else { axis_n.lo };
        let (t_lo, t_hi) = {
            let (a, b) = if tangential == 0 {
                (seg.a.x, seg.b.x)
            } else {
                (seg.a.y, seg.b.y)
            };
            (a.min(b), a.max(b))
        };
        let tol = 1e-9 * lat.x.spacing;
        let in_seg = |t: f64| t >= t_lo - tol && t <= t_hi + tol;
        let mut targets: Vec<usize> = Vec::new();
        let region_nodes = self.regions[r].nodes.clone();
        match bc.pd_layer {
            PdLayer::Outside => {
                if bc.fix.len() != 2 {
                    return Err(InputError::new(
                        format!("{key}.fix"),
                        "a PD clamp layer outside the body (pd_layer = \"outside\") must fix both ux and uy; use pd_layer = \"inside\" for a roller",
                    ));
                }
                // The body's own row on the edge, if the lattice has one.
                for n in region_nodes {
                    let p = self.nodes[n];
                    let (pn, pt) = if normal_axis == 0 { (p.x, p.y) } else { (p.y, p.x) };
                    if (pn - edge).abs() <= tol && in_seg(pt) {
                        targets.push(n);
                    }
                }
                for c in axis_n.outside(high, lat.horizon) {
                    let tangential_cells = axis_t.coords.iter().zip(&axis_t.widths);
                    for (&t, &width) in tangential_cells.filter(|(&t, _)| in_seg(t)) {
                        let p = if normal_axis == 0 {
                            Point::new(c, t)
                        } else {
                            Point::new(t, c)
                        };
                        let id = self.nodes.len();
                        self.nodes.push(p);
                        // a full cell across the edge, the lattice's own
                        // (possibly half) width along it
                        self.volume.push(axis_n.spacing * width);
                        self.region_of.push(-1);
                        self.fictitious[r].push(id);
                        targets.push(id);
                    }
                }
            }
            PdLayer::Inside => {
                for n in region_nodes {
                    let p = self.nodes[n];
                    let (pn, pt) = if normal_axis == 0 { (p.x, p.y) } else { (p.y, p.x) };
                    // strictly within δ, like the bonds
                    if (pn - edge).abs() < lat.horizon - tol && in_seg(pt) {
                        targets.push(n);
                    }
                }
            }
        }
        self.prescribe(k, bc, &targets)
    }

    fn make_bonds(&mut self, case: &Case) {
        let n_fict = self.fictitious_start;
        for (r, lat) in self.lattices.iter().enumerate() {
            let Some(lat) = lat else { continue };
            let mut ids: Vec<u32> = self.regions[r].nodes.clone().map(|n| n as u32).collect();
            ids.extend(self.twins[r].iter().chain(&self.fictitious[r]).map(|&n| n as u32));
            let pts: Vec<[f64; 2]> = ids.iter().map(|&n| self.nodes[n as usize].to_array()).collect();
            let vol: Vec<f64> = ids.iter().map(|&n| self.volume[n as usize]).collect();
            let c0 = micro_modulus_c0(case.material.young, lat.horizon, case.material.plane);
            let first = self.bonds.len();
            let (nodes, face) = (&self.nodes, &self.face_point);
            let at = |n: u32| face.get(&(n as usize)).copied().unwrap_or(nodes[n as usize].to_array());
            let cracks = &case.fracture.precracks;
            // Bonds between two fictitious nodes join two fixed points: none;
            // bonds across a pre-crack are never created; a node and its
            // twin (the same point) share no bond.
            self.bonds
                .add_lattice(&pts, &ids, &vol, lat.horizon, lat.x.spacing, c0, |a, b| {
                    let (p, q) = (at(a), at(b));
                    ((a as usize) < n_fict || (b as usize) < n_fict)
                        && nodes[a as usize] != nodes[b as usize]
                        && !cracks.iter().any(|c| crate::pd::fracture::crosses(p, q, c[0], c[1]))
                });
            if let Some(g0) = case.material.fracture_energy {
                let s0 = crate::material::critical_stretch(g0, case.material.young, lat.horizon);
                let zones: Vec<Rect> = case.fracture.no_fail.iter().map(|z| Rect::new(z.min, z.max)).collect();
                for b in first..self.bonds.len() {
                    let (i, j) = (self.bonds.i[b] as usize, self.bonds.j[b] as usize);
                    let in_zone = |n: usize| zones.iter().any(|z| z.contains(self.nodes[n], 0.0));
                    if !in_zone(i) && !in_zone(j) {
                        self.bonds.critical_stretch[b] = s0;
                    }
                }
            }
        }
    }

    fn dof_map(&mut self) -> DofMap {
        let n = 2 * self.nodes.len();
        self.prescription.resize(n, None);
        let mut free_of = vec![PRESCRIBED; n];
        let mut global_of = Vec::with_capacity(n);
        let mut prescribed = Vec::new();
        for (dof, p) in self.prescription.iter().enumerate() {
            match p {
                None => {
                    free_of[dof] = global_of.len();
                    global_of.push(dof);
                }
                Some((bc, kind, value, time)) => prescribed.push(Prescribed {
                    dof,
                    value: *value,
                    kind: *kind,
                    time: *time,
                    bc: *bc,
                }),
            }
        }
        DofMap {
            free_of,
            global_of,
            prescribed,
        }
    }

    fn loads(&mut self, case: &Case, dofs: &DofMap) -> Result<Vec<LoadVector>, InputError> {
        let mut out = Vec::new();
        for (k, load) in case.loads.iter().enumerate() {
            let seg = Segment::new(load.segment[0].into(), load.segment[1].into());
            let (r, side) = Self::edge_of(case, &seg);
            let len = seg.length();
            let mean = match (load.traction, load.total_force) {
                (Some(t), _) => t,
                (None, Some(f)) => [f[0] / len, f[1] / len],
                _ => unreachable!("validated"),
            };
            if self.bem[r].is_some() {
                self.bem_load(k, load, r, side, &seg, mean, dofs)?;
                out.push(LoadVector {
                    time: self.time_fn(&load.time),
                    entries: Vec::new(),
                });
                continue;
            }
            let lat = self.lattices[r].as_ref().expect("PD region");
            let (normal_axis, high) = side_axis(side);
            let tangential = 1 - normal_axis;
            let axis_n = if normal_axis == 0 { &lat.x } else { &lat.y };
            // The outermost node layer next to the edge.
            let layer = if high {
                *axis_n.coords.last().unwrap()
            } else {
                axis_n.coords[0]
            };
            let half = 0.5 * lat.x.spacing;
            let mut entries = Vec::new();
            for n in self.regions[r].nodes.clone() {
                let p = self.nodes[n];
                let (pn, pt) = if normal_axis == 0 { (p.x, p.y) } else { (p.y, p.x) };
                if (pn - layer).abs() > 1e-9 * half {
                    continue;
                }
                let axis_t = if tangential == 0 { &lat.x } else { &lat.y };
                let (lo, hi) = ((pt - half).max(axis_t.lo), (pt + half).min(axis_t.hi));
                let Some((s0, s1)) = seg.clip_along(tangential, lo, hi) else {
                    continue;
                };
                let w = shape_integral(load.distribution, s0 / len, s1 / len) * len;
                for (c, &m) in mean.iter().enumerate() {
                    let f = m * w;
                    if f != 0.0 {
                        let free = dofs.free_of[2 * n + c];
                        if free == PRESCRIBED {
                            return Err(InputError::new(
                                format!("load[{k}].segment"),
                                format!(
                                    "loads node ({}, {}), whose {} is prescribed by a [[bc]]: that part of the load would be lost",
                                    p.x,
                                    p.y,
                                    ["ux", "uy"][c]
                                ),
                            ));
                        }
                        entries.push((free, f));
                    }
                }
            }
            if entries.is_empty() && (mean[0] != 0.0 || mean[1] != 0.0) {
                return Err(InputError::new(
                    format!("load[{k}].segment"),
                    "loads no free node (all nodes there are prescribed, or the segment is too short)",
                ));
            }
            let time = self.time_fn(&load.time);
            out.push(LoadVector { time, entries });
        }
        Ok(out)
    }

    /// A load on a BEM edge: the traction at every slot of that edge whose
    /// node lies on the segment (quadratic elements interpolate it).
    #[allow(clippy::too_many_arguments)]
    fn bem_load(
        &mut self,
        k: usize,
        load: &crate::case::LoadSpec,
        r: usize,
        side: Side,
        seg: &Segment,
        mean: [f64; 2],
        dofs: &DofMap,
    ) -> Result<(), InputError> {
        let time = self.time_fn(&load.time);
        let edge = side_index(side);
        let tol = 1e-9 * self.regions[r].spacing;
        let bem = self.bem[r].as_mut().expect("BEM region");
        let len = seg.length();
        let mut loaded = 0;
        for (q, &(e, node)) in bem.mesh.traction_slots.iter().enumerate() {
            let p = bem.mesh.nodes[node];
            if e != edge || !seg.contains(p, tol) {
                continue;
            }
            let s = Point::new(p[0], p[1]).dist(seg.a) / len;
            let phi = match load.distribution {
                Distribution::Uniform => 1.0,
                Distribution::Parabolic => 6.0 * s * (1.0 - s),
            };
            let value = [mean[0] * phi, mean[1] * phi];
            let primary = bem.split.primary[node] == q;
            for (c, &v) in value.iter().enumerate() {
                if v != 0.0 && primary && dofs.free_of[2 * bem.nodes[node] + c] == PRESCRIBED {
                    return Err(InputError::new(
                        format!("load[{k}].segment"),
                        format!(
                            "loads node ({}, {}), whose {} is prescribed by a [[bc]]: that part of the load would be lost",
                            p[0],
                            p[1],
                            ["ux", "uy"][c]
                        ),
                    ));
                }
            }
            bem.slot_loads.push(SlotLoad { slot: q, value, time });
            loaded += 1;
        }
        if loaded == 0 {
            return Err(InputError::new(format!("load[{k}].segment"), "loads no boundary node"));
        }
        Ok(())
    }

    fn initial(&self, case: &Case) -> (Vec<f64>, Vec<f64>) {
        let n = 2 * self.nodes.len();
        let (mut u0, mut v0) = (vec![0.0; n], vec![0.0; n]);
        for init in &case.initial {
            let rect = match (init.min, init.max) {
                (Some(a), Some(b)) => Some(Rect::new(a, b)),
                _ => None,
            };
            for (k, p) in self.nodes[..self.fictitious_start].iter().enumerate() {
                if rect.is_none_or(|r| r.contains(*p, 1e-9 * r.diameter().max(1e-30))) {
                    for c in 0..2 {
                        u0[2 * k + c] = init.displacement[c];
                        v0[2 * k + c] = init.velocity[c];
                    }
                }
            }
        }
        (u0, v0)
    }
}

/// A probe inside (or on the boundary of) a BEM region: the node it sits
/// on, else the region's RBF + linear interpolation of its nodal values.
fn bem_probe(bem: &[BemRegionModel], name: &str, at: [f64; 2]) -> Option<Probe> {
    let r = bem.iter().find(|r| {
        let (lo, hi) = (r.mesh.nodes[r.mesh.corners[0]], r.mesh.nodes[r.mesh.corners[2]]);
        let tol = 1e-9 * (hi[0] - lo[0]).hypot(hi[1] - lo[1]);
        at[0] >= lo[0] - tol && at[0] <= hi[0] + tol && at[1] >= lo[1] - tol && at[1] <= hi[1] + tol
    })?;
    let pts = crate::bem::inertia::application_points(&r.mesh);
    let h = r.mesh.elements.iter().map(|e| e.length()).fold(f64::INFINITY, f64::min);
    if let Some(k) = pts.iter().position(|p| (p[0] - at[0]).hypot(p[1] - at[1]) <= 1e-9 * h) {
        return Some(Probe::with_weights(name, at.into(), vec![r.nodes[k]], vec![1.0]));
    }
    let e = crate::bem::inertia::interpolation_map(&pts, r.support)?;
    let w = crate::bem::inertia::interpolation_weights(&pts, &e, r.support, at);
    Some(Probe::with_weights(name, at.into(), r.nodes.clone(), w))
}

/// Mesh edge index of a side: 0 bottom, 1 right, 2 top, 3 left.
fn side_index(side: Side) -> usize {
    match side {
        Side::Bottom => 0,
        Side::Right => 1,
        Side::Top => 2,
        Side::Left => 3,
    }
}

/// True if `p` lies on the segment (within `tol`).
/// The side across an edge.
fn opposite(side: Side) -> Side {
    match side {
        Side::Left => Side::Right,
        Side::Right => Side::Left,
        Side::Bottom => Side::Top,
        Side::Top => Side::Bottom,
    }
}

/// (normal axis, is the high edge) of a side.
fn side_axis(side: Side) -> (usize, bool) {
    match side {
        Side::Left => (0, false),
        Side::Right => (0, true),
        Side::Bottom => (1, false),
        Side::Top => (1, true),
    }
}

/// `∫_{a}^{b} φ(x) dx` of the normalised load shape on [0, 1] (mean 1).
fn shape_integral(d: Distribution, a: f64, b: f64) -> f64 {
    match d {
        Distribution::Uniform => b - a,
        // φ = 6x(1 − x): ∫ = 3x² − 2x³
        Distribution::Parabolic => {
            let f = |x: f64| 3.0 * x * x - 2.0 * x * x * x;
            f(b) - f(a)
        }
    }
}
