//! The case file (SPEC §3.3): TOML read with serde, `deny_unknown_fields`
//! everywhere, defaults for what an engineer would expect, and a `validate()`
//! that names the key path of every bad value.
//!
//! Units are SI: lengths in m, stresses in Pa, density in kg/m³, forces per
//! unit thickness in N/m... a 2D body has unit thickness, so a "total force"
//! on an edge is in N (per metre of thickness).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, InputError};
use crate::geometry::{Point, Rect, Segment};
use crate::integrate::Method;
use crate::timefn::TimeFn;

/// A whole case.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    /// Case name; also the default output folder `results/<name>/`.
    pub name: String,
    /// Free text shown by `bempd check`.
    #[serde(default)]
    pub description: String,
    /// Elastic (and fracture) constants.
    pub material: Material,
    /// The regions the body is made of.
    #[serde(rename = "region")]
    pub regions: Vec<RegionSpec>,
    /// Prescribed displacements / velocities.
    #[serde(default, rename = "bc")]
    pub bcs: Vec<BcSpec>,
    /// Edge loads.
    #[serde(default, rename = "load")]
    pub loads: Vec<LoadSpec>,
    /// Initial displacement and velocity (Eq. 40); zero where not given.
    #[serde(default, rename = "initial")]
    pub initial: Vec<InitialSpec>,
    /// Points whose displacement history is recorded.
    #[serde(default, rename = "probe")]
    pub probes: Vec<ProbeSpec>,
    /// Time integration.
    pub time: TimeSettings,
    /// What is written and how often.
    #[serde(default)]
    pub output: OutputSettings,
    /// Linear solver.
    #[serde(default)]
    pub solver: SolverSettings,
    /// BEM-PD coupling.
    #[serde(default)]
    pub coupling: CouplingSettings,
    /// Bond breaking.
    #[serde(default)]
    pub fracture: FractureSettings,
}

/// Plane stress or plane strain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Plane {
    /// σzz = 0.
    Stress,
    /// εzz = 0.
    Strain,
}

/// `[material]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Young's modulus E, Pa.
    pub young: f64,
    /// Poisson's ratio ν (used by BEM regions; bond-based PD implies 1/3 in
    /// plane stress and 1/4 in plane strain whatever is given here).
    pub poisson: f64,
    /// Mass density ρ, kg/m³.
    pub density: f64,
    /// `"stress"` or `"strain"`.
    pub plane: Plane,
    /// Critical energy release rate G0, J/m² (fracture runs only).
    #[serde(default)]
    pub fracture_energy: Option<f64>,
}

/// A lattice edge of a rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// x = min.x
    Left,
    /// x = max.x
    Right,
    /// y = min.y
    Bottom,
    /// y = max.y
    Top,
}

/// `[[region]]`, tagged by `kind`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum RegionSpec {
    /// A bond-based peridynamic lattice.
    Pd(PdRegionSpec),
    /// A meshfree BEM (boundary-domain integral equation) rectangle.
    Bem(BemRegionSpec),
}

/// `[[region]] kind = "bem"`: a rectangle discretized by straight quadratic
/// boundary elements (each two node spacings long) and a grid of internal
/// nodes; its inertia is interpolated by the spline RBF of support
/// `rbf_support` plus linear terms (Eqs. 17–20).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BemRegionSpec {
    /// Optional name, shown in messages.
    #[serde(default)]
    pub name: Option<String>,
    /// Lower-left corner, m.
    pub min: [f64; 2],
    /// Upper-right corner, m.
    pub max: [f64; 2],
    /// Boundary node spacing, m (every edge's length must be an even
    /// number of spacings).
    pub spacing: f64,
    /// Per-edge spacing `[bottom, right, top, left]`, m, overriding `spacing`.
    #[serde(default)]
    pub edge_spacing: Option<[f64; 4]>,
    /// Internal nodes `[nx, ny]` on a regular grid strictly inside.
    #[serde(default)]
    pub internal: [usize; 2],
    /// RBF support d_A, m (default: 4 × the largest node spacing of the
    /// region, boundary or internal grid).
    #[serde(default)]
    pub rbf_support: Option<f64>,
    /// Reference length ℓ of the kernel's `ln(ℓ/r)`, m (default: twice the
    /// region's diagonal, which keeps `ln(ℓ/r) > 0` and the region far from
    /// the degenerate scale).
    #[serde(default)]
    pub ref_length: Option<f64>,
}

impl BemRegionSpec {
    /// Spacing per edge `[bottom, right, top, left]`, m.
    pub fn edge_spacings(&self) -> [f64; 4] {
        self.edge_spacing.unwrap_or([self.spacing; 4])
    }

    /// The RBF support d_A, m.
    pub fn support(&self) -> f64 {
        self.rbf_support.unwrap_or_else(|| {
            let grid = [
                (self.max[0] - self.min[0]) / (self.internal[0] + 1) as f64,
                (self.max[1] - self.min[1]) / (self.internal[1] + 1) as f64,
            ];
            let h = self.edge_spacings().into_iter().chain(grid).fold(0.0, f64::max);
            4.0 * h
        })
    }

    /// The reference length ℓ, m.
    pub fn reference_length(&self) -> f64 {
        self.ref_length
            .unwrap_or_else(|| 2.0 * (self.max[0] - self.min[0]).hypot(self.max[1] - self.min[1]))
    }
}

/// `[[region]] kind = "pd"`: a rectangle filled with a square lattice.
///
/// Volume rule: every node owns the square cell of side `spacing` centred on
/// it, clipped to the rectangle. Nodes sit half a spacing inside an edge
/// (cell-centred, the usual PD practice) unless the edge is listed in
/// `nodes_on_edges`, where a row of nodes lies on the edge and owns half
/// cells. The nodal volumes therefore add up to the rectangle's area.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PdRegionSpec {
    /// Optional name, shown in messages.
    #[serde(default)]
    pub name: Option<String>,
    /// Lower-left corner, m.
    pub min: [f64; 2],
    /// Upper-right corner, m.
    pub max: [f64; 2],
    /// Lattice spacing Δx, m.
    pub spacing: f64,
    /// m = δ/Δx (default 3, the paper's value).
    #[serde(default = "default_horizon_factor")]
    pub horizon_factor: f64,
    /// Edges with a row of nodes on them (for interfaces with BEM regions).
    #[serde(default)]
    pub nodes_on_edges: Vec<Side>,
}

fn default_horizon_factor() -> f64 {
    3.0
}

impl RegionSpec {
    /// The region's bounding rectangle.
    pub fn rect(&self) -> Rect {
        match self {
            Self::Pd(p) => Rect::new(p.min, p.max),
            Self::Bem(b) => Rect::new(b.min, b.max),
        }
    }
}

/// Which components a boundary condition prescribes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Component {
    /// x displacement
    Ux,
    /// y displacement
    Uy,
}

/// Displacement or velocity prescription.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BcKind {
    /// `u = value · g(t)`.
    #[default]
    Displacement,
    /// `v = value · g(t)`, i.e. `u = value · ∫g`.
    Velocity,
}

/// Where a clamp on a PD edge acts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PdLayer {
    /// Fictitious nodes in a layer of width δ outside the edge (default, the
    /// usual PD practice; they add no mass to the body).
    #[default]
    Outside,
    /// The body's own nodes within δ of the edge.
    Inside,
}

/// `[[bc]]`: prescribed motion on an edge segment of the body.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BcSpec {
    /// The segment `[[x0, y0], [x1, y1]]` on the body's boundary, m.
    pub segment: [[f64; 2]; 2],
    /// Prescribed components (default both).
    #[serde(default = "both_components")]
    pub fix: Vec<Component>,
    /// `"displacement"` (default) or `"velocity"`.
    #[serde(default)]
    pub kind: BcKind,
    /// Amplitude `[x, y]` in m (displacement) or m/s (velocity); default 0.
    #[serde(default)]
    pub value: [f64; 2],
    /// Time function (default constant).
    #[serde(default)]
    pub time: TimeFn,
    /// On a PD edge: fictitious layer outside (default) or nodes inside.
    #[serde(default)]
    pub pd_layer: PdLayer,
}

fn both_components() -> Vec<Component> {
    vec![Component::Ux, Component::Uy]
}

/// How a load is spread along its segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Distribution {
    /// Constant traction.
    #[default]
    Uniform,
    /// `τ(s) ∝ 1 − (2s/L − 1)²`, zero at the ends: the end shear of
    /// Timoshenko's cantilever solution.
    Parabolic,
}

/// `[[load]]`: a traction on an edge segment. Exactly one of `traction`
/// (Pa = N/m² on unit thickness) or `total_force` (N) is given.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadSpec {
    /// The segment `[[x0, y0], [x1, y1]]` on the body's boundary, m.
    pub segment: [[f64; 2]; 2],
    /// Mean traction `[tx, ty]`, Pa.
    #[serde(default)]
    pub traction: Option<[f64; 2]>,
    /// Resultant force `[Fx, Fy]`, N.
    #[serde(default)]
    pub total_force: Option<[f64; 2]>,
    /// Shape along the segment.
    #[serde(default)]
    pub distribution: Distribution,
    /// Time function.
    #[serde(default)]
    pub time: TimeFn,
}

/// `[[initial]]`: initial displacement and velocity on the nodes in a box.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// Lower-left corner of the box (default: the whole body).
    #[serde(default)]
    pub min: Option<[f64; 2]>,
    /// Upper-right corner of the box.
    #[serde(default)]
    pub max: Option<[f64; 2]>,
    /// Initial displacement, m.
    #[serde(default)]
    pub displacement: [f64; 2],
    /// Initial velocity, m/s.
    #[serde(default)]
    pub velocity: [f64; 2],
}

/// `[[probe]]`: a point whose displacement is recorded.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeSpec {
    /// Column prefix in `history.csv`.
    pub name: String,
    /// Position, m (inside the body or on its boundary).
    pub at: [f64; 2],
}

/// `[time]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSettings {
    /// Integration scheme (default `newmark-modified`, the paper's choice).
    #[serde(default)]
    pub integrator: Method,
    /// Time step Δt, s.
    pub dt: f64,
    /// End time, s.
    pub t_end: f64,
    /// Newmark γ for `newmark` (default 1/2) and `newmark-modified` (0.7).
    #[serde(default)]
    pub newmark_gamma: Option<f64>,
    /// Newmark β for `newmark` (default 1/4) and `newmark-modified` (0.5).
    #[serde(default)]
    pub newmark_beta: Option<f64>,
    /// Wilson θ (default 1.4).
    #[serde(default = "default_theta")]
    pub wilson_theta: f64,
    /// Generalized-α spectral radius at infinite frequency ρ∞ ∈ [0, 1]
    /// (default 0.8).
    #[serde(default = "default_rho_inf")]
    pub rho_inf: f64,
    /// Run an explicit scheme even above its stable step estimate.
    #[serde(default)]
    pub force: bool,
    /// Rayleigh damping `C = α M + β K`: α in 1/s (default 0).
    #[serde(default)]
    pub rayleigh_alpha: f64,
    /// Rayleigh damping β in s (default 0). The damping ratio of a mode of
    /// frequency ω is `α/(2ω) + βω/2`; a small β damps the top of the
    /// spectrum and hardly touches the low modes.
    #[serde(default)]
    pub rayleigh_beta: f64,
    /// Stiffness damping confined to the BEM regions, `C += β_B K_B` with
    /// `K_B` the BEM blocks of K, in s (default 0). It damps the growing
    /// modes the BEM discretization has (`bempd modes --spectrum`) without
    /// damping the PD region where cracks run.
    #[serde(default)]
    pub bem_rayleigh_beta: f64,
}

fn default_theta() -> f64 {
    1.4
}

fn default_rho_inf() -> f64 {
    0.8
}

/// `[output]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSettings {
    /// Record a history row every this many steps (default 1).
    #[serde(default = "one")]
    pub record_every: usize,
    /// Write a VTU field every this many steps; 0 = initial and final only
    /// (default 0).
    #[serde(default)]
    pub field_every: usize,
    /// Write PNG plots (default true).
    #[serde(default = "yes")]
    pub plots: bool,
}

fn one() -> usize {
    1
}

fn yes() -> bool {
    true
}

impl Default for OutputSettings {
    fn default() -> Self {
        Self {
            record_every: 1,
            field_every: 0,
            plots: true,
        }
    }
}

/// Linear solver backend.
///
/// `Auto` (the default) picks, per matrix, the backend measured fastest for
/// its kind on this machine (PERFORMANCE.md §2, §2b;
/// [`SolverChoice::resolve`](crate::linsolve::SolverChoice::resolve)):
///
/// - built without the `suitesparse` feature: faer, always;
/// - with it, an unsymmetric matrix (a BEM region is present): UMFPACK,
///   which analyses and factors the coupled K* 1.5–2.8× faster than faer's
///   LU on six of the eight shipped ones;
/// - an SPD matrix (PD-only models): faer, whose LLᵀ factors fastest,
///   solves within 1.01–1.23× of CHOLMOD and, with its split Woodbury
///   corrections, took the breaks of the full-PD fracture benchmarks as
///   fast as CHOLMOD's downdates (4.40 against 4.53 s of stepping on the
///   notched plate, 30.7 against 32.3 s on Kalthoff–Winkler).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// The fastest built-in backend for the matrix: faer, in every build
    /// (PERFORMANCE.md §2); the summary names the solver used.
    #[default]
    Auto,
    /// Pure-Rust faer (always built): Cholesky for SPD; otherwise its
    /// general solver, sparse LU or, where a BEM region sits on a large
    /// symmetric PD block, Cholesky of that block with a dense Schur
    /// complement (`linsolve::schur`, the faster of the two by a timed
    /// probe).
    Faer,
    /// SuiteSparse UMFPACK LU, for any model (cargo feature `suitesparse`).
    Umfpack,
    /// SuiteSparse CHOLMOD Cholesky with update/downdate of the factor when
    /// bonds break; PD-only (SPD) models only (cargo feature `suitesparse`).
    Cholmod,
}

impl Backend {
    /// Name as written in case files and summaries.
    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Faer => "faer",
            Self::Umfpack => "umfpack",
            Self::Cholmod => "cholmod",
        }
    }
}

/// How an interface node's traction row becomes a force row (SPEC §1.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TractionWeight {
    /// The consistent weight `∫N_k dΓ` of the quadratic elements (Δx/3 at
    /// element ends on each side, 4Δx/3 at mid nodes), as on every other
    /// BEM edge: the force a node receives is the BEM's own resultant of its
    /// traction, so the force across the interface balances exactly (the
    /// default; validation/cantilever_coupled.md).
    #[default]
    Consistent,
    /// Eq. 27 of the paper taken literally: `t_bc Δx = −b_pc V_c`, each
    /// interface node carrying Δx (Δx/2 at the interface's ends). A uniform
    /// traction then meets equal PD nodal forces, but the elements integrate
    /// the traction differently, so a non-uniform one (the cantilever's
    /// parabolic shear) is not transmitted in full: the clamp of the paper's
    /// two-subdomain cantilever carries 899 N of the 1000 N load.
    Dx,
}

/// `[coupling]`.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CouplingSettings {
    /// `"consistent"` (default) or `"dx"` (Eq. 27 literally).
    #[serde(default)]
    pub traction_weight: TractionWeight,
}

/// `[solver]`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSettings {
    /// Backend (default `auto`: the fastest built-in one for the matrix
    /// kind, see [`Backend`]).
    #[serde(default)]
    pub backend: Backend,
    /// When bonds break, correct the existing factorization of K* by
    /// low-rank (Woodbury) updates (default true); false refactors K* at
    /// every step with a break.
    #[serde(default = "yes")]
    pub low_rank: bool,
    /// Largest rank of the accumulated correction before K* is refactored
    /// (default: 1000, or fewer so that the n × rank correction columns
    /// stay under 400 MB). Below it, K* is refactored instead of corrected
    /// when what a refactor saves (the corrections' extra work in the
    /// solves since the last factorization, and the new bonds' columns)
    /// would cost more time than one factorization.
    #[serde(default)]
    pub max_rank: Option<usize>,
    /// UMFPACK's iterative-refinement steps per solve, wherever UMFPACK
    /// solves (`backend = "umfpack"`);
    /// default 0: UMFPACK's own default of 2 made solves 3.6× slower for no
    /// gain on these systems. At most 10.
    #[serde(default)]
    pub umfpack_refinement_steps: usize,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            backend: Backend::default(),
            low_rank: true,
            max_rank: None,
            umfpack_refinement_steps: 0,
        }
    }
}

impl SolverSettings {
    /// The backend and its options, `backend` (a CLI override) replacing
    /// the case's.
    pub fn choice(&self, backend: Option<Backend>) -> crate::linsolve::SolverChoice {
        crate::linsolve::SolverChoice {
            backend: backend.unwrap_or(self.backend),
            umfpack_refinement_steps: self.umfpack_refinement_steps,
        }
    }
}

/// A rectangle `{ min = [x, y], max = [x, y] }`, m.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RectSpec {
    /// Lower-left corner, m.
    pub min: [f64; 2],
    /// Upper-right corner, m.
    pub max: [f64; 2],
}

/// `[fracture]`: bond breaking in the PD regions (needs
/// `material.fracture_energy`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FractureSettings {
    /// Pre-cracks: segments `[[x0, y0], [x1, y1]]` (m) that no bond crosses.
    #[serde(default)]
    pub precracks: Vec<[[f64; 2]; 2]>,
    /// No-fail zones: a bond with a node inside one never breaks.
    #[serde(default)]
    pub no_fail: Vec<RectSpec>,
    /// Length of crack path, measured from a notch tip, to which the line
    /// of `crack.angle_deg` is fitted, m (default 0.02).
    #[serde(default = "default_angle_length")]
    pub angle_length: f64,
    /// Re-check the breaking within the step: when bonds break, take the
    /// step again from its start without them, until a step breaks no new
    /// bond (at most [`MAX_RECHECKS`] times per step). Default false: bonds
    /// are checked once per step and a bond overloaded by its neighbours'
    /// breaking breaks a step later, which at the Δt a stable crack speed
    /// needs (the crack advances < Δx per step) changes little and costs
    /// one step per break instead of up to several.
    #[serde(default)]
    pub recheck: bool,
}

/// Most re-takes of one step with `fracture.recheck`.
pub const MAX_RECHECKS: usize = 50;

fn default_angle_length() -> f64 {
    0.02
}

impl Default for FractureSettings {
    fn default() -> Self {
        Self {
            precracks: Vec::new(),
            no_fail: Vec::new(),
            angle_length: default_angle_length(),
            recheck: false,
        }
    }
}

impl Case {
    /// Reads, parses and validates a case file.
    pub fn from_toml_file(path: &Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Ok(Self::from_toml_str(&text)?)
    }

    /// Parses and validates a case from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, InputError> {
        let case = parse(text)?;
        case.validate()?;
        Ok(case)
    }

    /// Checks every value that the types alone do not; the first bad one is
    /// reported with its key path.
    pub fn validate(&self) -> Result<(), InputError> {
        if self.name.trim().is_empty() || self.name.contains(['/', '\\']) || self.name == "." || self.name == ".." {
            return Err(InputError::new(
                "name",
                format!("must be a non-empty file name without '/', got {:?}", self.name),
            ));
        }
        self.validate_material()?;
        self.validate_regions()?;
        self.validate_fracture()?;
        let body = self.regions.iter().map(RegionSpec::rect).collect::<Vec<_>>();
        for (i, bc) in self.bcs.iter().enumerate() {
            let key = format!("bc[{i}]");
            check_segment(&format!("{key}.segment"), bc.segment, &body)?;
            if bc.fix.is_empty() {
                return Err(InputError::new(format!("{key}.fix"), "must list ux and/or uy"));
            }
            check_finite2(&format!("{key}.value"), bc.value)?;
            bc.time.validate(&format!("{key}.time"))?;
        }
        for (i, load) in self.loads.iter().enumerate() {
            let key = format!("load[{i}]");
            check_segment(&format!("{key}.segment"), load.segment, &body)?;
            match (load.traction, load.total_force) {
                (Some(t), None) => check_finite2(&format!("{key}.traction"), t)?,
                (None, Some(f)) => check_finite2(&format!("{key}.total_force"), f)?,
                _ => return Err(InputError::new(key, "give exactly one of traction or total_force")),
            }
            load.time.validate(&format!("{key}.time"))?;
        }
        for (i, init) in self.initial.iter().enumerate() {
            let key = format!("initial[{i}]");
            check_finite2(&format!("{key}.displacement"), init.displacement)?;
            check_finite2(&format!("{key}.velocity"), init.velocity)?;
            if let (Some(a), Some(b)) = (init.min, init.max) {
                check_finite2(&format!("{key}.min"), a)?;
                check_finite2(&format!("{key}.max"), b)?;
                if b[0] < a[0] || b[1] < a[1] {
                    return Err(InputError::new(
                        format!("{key}.max"),
                        format!("must be >= min componentwise, got {b:?} < {a:?}"),
                    ));
                }
            } else if init.min.is_some() != init.max.is_some() {
                return Err(InputError::new(key, "give both min and max, or neither"));
            }
        }
        let mut names = std::collections::HashSet::new();
        for (i, probe) in self.probes.iter().enumerate() {
            let key = format!("probe[{i}]");
            if probe.name.is_empty() || probe.name.contains([',', '"', '\n']) {
                return Err(InputError::new(
                    format!("{key}.name"),
                    format!("must be non-empty without commas or quotes, got {:?}", probe.name),
                ));
            }
            if !names.insert(probe.name.as_str()) {
                return Err(InputError::new(
                    format!("{key}.name"),
                    format!("duplicate probe name {:?}", probe.name),
                ));
            }
            check_finite2(&format!("{key}.at"), probe.at)?;
            let p = Point::from(probe.at);
            if !body.iter().any(|r| r.contains(p, 1e-9 * r.diameter())) {
                return Err(InputError::new(
                    format!("{key}.at"),
                    format!("{:?} is outside the body", probe.at),
                ));
            }
        }
        self.validate_time()?;
        if self.output.record_every == 0 {
            return Err(InputError::new("output.record_every", "must be >= 1, got 0"));
        }
        Ok(())
    }

    fn validate_material(&self) -> Result<(), InputError> {
        let m = &self.material;
        positive("material.young", m.young)?;
        positive("material.density", m.density)?;
        if !(m.poisson > -1.0 && m.poisson < 0.5) {
            return Err(InputError::new(
                "material.poisson",
                format!("must be in (-1, 0.5), got {}", m.poisson),
            ));
        }
        if let Some(g0) = m.fracture_energy {
            positive("material.fracture_energy", g0)?;
        }
        Ok(())
    }

    fn validate_regions(&self) -> Result<(), InputError> {
        if self.regions.is_empty() {
            return Err(InputError::new("region", "the case needs at least one [[region]]"));
        }
        for (i, region) in self.regions.iter().enumerate() {
            let key = format!("region[{i}]");
            match region {
                RegionSpec::Pd(pd) => {
                    check_finite2(&format!("{key}.min"), pd.min)?;
                    check_finite2(&format!("{key}.max"), pd.max)?;
                    positive(&format!("{key}.spacing"), pd.spacing)?;
                    if !(pd.horizon_factor.is_finite() && pd.horizon_factor >= 1.0) {
                        return Err(InputError::new(
                            format!("{key}.horizon_factor"),
                            format!("must be >= 1, got {}", pd.horizon_factor),
                        ));
                    }
                    for axis in 0..2 {
                        let (lo, hi) = (pd.min[axis], pd.max[axis]);
                        if hi <= lo {
                            return Err(InputError::new(
                                format!("{key}.max"),
                                format!("must exceed min in every coordinate, got {:?} vs {:?}", pd.max, pd.min),
                            ));
                        }
                    }
                    crate::pd::lattice::LatticeAxis::check_region(pd, &key)?;
                }
                RegionSpec::Bem(bem) => {
                    check_finite2(&format!("{key}.min"), bem.min)?;
                    check_finite2(&format!("{key}.max"), bem.max)?;
                    positive(&format!("{key}.spacing"), bem.spacing)?;
                    if bem.max[0] <= bem.min[0] || bem.max[1] <= bem.min[1] {
                        return Err(InputError::new(
                            format!("{key}.max"),
                            format!(
                                "must exceed min in every coordinate, got {:?} vs {:?}",
                                bem.max, bem.min
                            ),
                        ));
                    }
                    if let Some(d) = bem.rbf_support {
                        positive(&format!("{key}.rbf_support"), d)?;
                    }
                    if let Some(l) = bem.ref_length {
                        positive(&format!("{key}.ref_length"), l)?;
                    }
                    let spacings = bem.edge_spacings();
                    let sub = if bem.edge_spacing.is_some() {
                        "edge_spacing"
                    } else {
                        "spacing"
                    };
                    crate::bem::mesh::RectangleMesh::new(
                        bem.min,
                        bem.max,
                        spacings,
                        (bem.internal[0], bem.internal[1]),
                    )
                    .map_err(|e| {
                        let edge = e.edge.map(|k| ["bottom", "right", "top", "left"][k]).unwrap_or("?");
                        InputError::new(format!("{key}.{sub}"), format!("{} edge: {}", edge, e.reason))
                    })?;
                }
            }
        }
        for i in 0..self.regions.len() {
            for j in 0..i {
                let (a, b) = (self.regions[i].rect(), self.regions[j].rect());
                if a.overlap_area(&b) > 1e-9 * a.area().min(b.area()) {
                    return Err(InputError::new(format!("region[{i}]"), format!("overlaps region[{j}]")));
                }
                if a.touches(&b) {
                    let why = match (&self.regions[i], &self.regions[j]) {
                        (RegionSpec::Pd(_), RegionSpec::Pd(_)) => {
                            "two PD regions must be one region (PD-PD interfaces are not supported)"
                        }
                        // two BEM regions may meet along a notch: a pre-crack
                        // covering their shared edge makes both faces free
                        (RegionSpec::Bem(_), RegionSpec::Bem(_)) if self.notch_between(&a, &b) => continue,
                        (RegionSpec::Bem(_), RegionSpec::Bem(_)) => {
                            "BEM-BEM interfaces (BEM subregions) are not supported; make them one BEM region, or cover the shared edge with a fracture.precracks segment (a notch between them)"
                        }
                        // BEM-PD interfaces: checked against the lattice and mesh by the model
                        _ => continue,
                    };
                    return Err(InputError::new(
                        format!("region[{i}]"),
                        format!("touches region[{j}]: {why}"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// True when a pre-crack covers the whole edge rectangles `a` and `b`
    /// share: they meet along a notch, whose faces are both free.
    fn notch_between(&self, a: &Rect, b: &Rect) -> bool {
        let Some((edge, _)) = a.shared_edge(b) else {
            return false;
        };
        let tol = 1e-9 * a.diameter().max(b.diameter());
        let on = |c: &[[f64; 2]; 2], p: Point| Segment::new(c[0].into(), c[1].into()).contains(p.to_array(), tol);
        self.fracture.precracks.iter().any(|c| on(c, edge.a) && on(c, edge.b))
    }

    fn validate_fracture(&self) -> Result<(), InputError> {
        let f = &self.fracture;
        if (!f.precracks.is_empty() || !f.no_fail.is_empty()) && self.material.fracture_energy.is_none() {
            return Err(InputError::new(
                "fracture",
                "pre-cracks and no-fail zones need material.fracture_energy (bonds only break with it)",
            ));
        }
        for (k, seg) in f.precracks.iter().enumerate() {
            let key = format!("fracture.precracks[{k}]");
            check_finite2(&format!("{key}[0]"), seg[0])?;
            check_finite2(&format!("{key}[1]"), seg[1])?;
            let s = Segment::new(seg[0].into(), seg[1].into());
            if s.length() <= 0.0 {
                return Err(InputError::new(key, "has zero length"));
            }
            for (r, region) in self.regions.iter().enumerate() {
                if let RegionSpec::Bem(_) = region {
                    let rect = region.rect();
                    let tol = 1e-9 * rect.diameter();
                    if segment_enters_rect(&s, &rect, tol) {
                        return Err(InputError::new(
                            key,
                            format!("{seg:?} enters BEM region[{r}]: cracks must stay in PD regions"),
                        ));
                    }
                }
            }
        }
        for (k, z) in f.no_fail.iter().enumerate() {
            let key = format!("fracture.no_fail[{k}]");
            check_finite2(&format!("{key}.min"), z.min)?;
            check_finite2(&format!("{key}.max"), z.max)?;
            if z.max[0] <= z.min[0] || z.max[1] <= z.min[1] {
                return Err(InputError::new(
                    format!("{key}.max"),
                    format!("must exceed min in every coordinate, got {:?} vs {:?}", z.max, z.min),
                ));
            }
        }
        positive("fracture.angle_length", f.angle_length)?;
        if self.solver.max_rank == Some(0) {
            return Err(InputError::new("solver.max_rank", "must be >= 1, got 0"));
        }
        if self.solver.umfpack_refinement_steps > 10 {
            return Err(InputError::new(
                "solver.umfpack_refinement_steps",
                format!("must be <= 10, got {}", self.solver.umfpack_refinement_steps),
            ));
        }
        Ok(())
    }

    fn validate_time(&self) -> Result<(), InputError> {
        let t = &self.time;
        positive("time.dt", t.dt)?;
        positive("time.t_end", t.t_end)?;
        if t.dt > t.t_end {
            return Err(InputError::new(
                "time.dt",
                format!("must be <= t_end = {}, got {}", t.t_end, t.dt),
            ));
        }
        if let Some(g) = t.newmark_gamma {
            if !(g.is_finite() && g >= 0.5) {
                return Err(InputError::new(
                    "time.newmark_gamma",
                    format!("must be >= 0.5 (unconditional stability needs γ ≥ 1/2), got {g}"),
                ));
            }
        }
        if let Some(b) = t.newmark_beta {
            if !(b.is_finite() && b > 0.0) {
                return Err(InputError::new(
                    "time.newmark_beta",
                    format!("must be > 0 (β = 0 is explicit; use cdm), got {b}"),
                ));
            }
        }
        if !(t.wilson_theta.is_finite() && t.wilson_theta >= 1.0) {
            return Err(InputError::new(
                "time.wilson_theta",
                format!(
                    "must be >= 1 (>= 1.37 for unconditional stability), got {}",
                    t.wilson_theta
                ),
            ));
        }
        for (key, v) in [
            ("time.rayleigh_alpha", t.rayleigh_alpha),
            ("time.rayleigh_beta", t.rayleigh_beta),
            ("time.bem_rayleigh_beta", t.bem_rayleigh_beta),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(InputError::new(key, format!("must be >= 0, got {v}")));
            }
        }
        if t.bem_rayleigh_beta > 0.0 && !self.regions.iter().any(|r| matches!(r, RegionSpec::Bem(_))) {
            return Err(InputError::new(
                "time.bem_rayleigh_beta",
                "the case has no BEM region to damp (use time.rayleigh_beta)",
            ));
        }
        if !(0.0..=1.0).contains(&t.rho_inf) {
            return Err(InputError::new(
                "time.rho_inf",
                format!("must be in [0, 1], got {}", t.rho_inf),
            ));
        }
        Ok(())
    }
}

/// Parses TOML into a [`Case`] with the key path of any type error.
fn parse(text: &str) -> Result<Case, InputError> {
    let value: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| InputError::new("toml", one_line(&e.to_string())))?;
    serde_path_to_error::deserialize(toml::Value::Table(value)).map_err(|e| {
        let path = e.path().to_string();
        let key = if path == "." || path.is_empty() {
            "case".to_string()
        } else {
            path
        };
        InputError::new(key, one_line(&e.into_inner().to_string()))
    })
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

fn positive(key: &str, v: f64) -> Result<(), InputError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(InputError::new(key, format!("must be > 0, got {v}")))
    }
}

fn check_finite2(key: &str, v: [f64; 2]) -> Result<(), InputError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(InputError::new(key, format!("must be finite, got {v:?}")))
    }
}

/// True if the open segment passes through the interior of `rect` (shrunk
/// by `tol`): a crack along a BEM region's edge does not enter it.
fn segment_enters_rect(s: &Segment, rect: &Rect, tol: f64) -> bool {
    // Liang–Barsky clipping against the shrunk rectangle
    let (x0, y0, dx, dy) = (s.a.x, s.a.y, s.b.x - s.a.x, s.b.y - s.a.y);
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    let checks = [
        (-dx, x0 - (rect.min.x + tol)),
        (dx, (rect.max.x - tol) - x0),
        (-dy, y0 - (rect.min.y + tol)),
        (dy, (rect.max.y - tol) - y0),
    ];
    for (p, q) in checks {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    t0 < t1
}

/// A BC or load segment must have length and lie on the body's boundary.
fn check_segment(key: &str, seg: [[f64; 2]; 2], body: &[Rect]) -> Result<(), InputError> {
    check_finite2(&format!("{key}[0]"), seg[0])?;
    check_finite2(&format!("{key}[1]"), seg[1])?;
    let s = Segment::new(seg[0].into(), seg[1].into());
    if s.length() <= 0.0 {
        return Err(InputError::new(key, "has zero length"));
    }
    if !body.iter().any(|r| r.edge_containing(&s).is_some()) {
        return Err(InputError::new(
            key,
            format!("{seg:?} does not lie on an edge of the body's boundary"),
        ));
    }
    // An interface between two regions is inside the body: a segment that
    // runs along one (over a positive length) is not on the boundary.
    for (i, a) in body.iter().enumerate() {
        for (j, b) in body.iter().enumerate().skip(i + 1) {
            let Some((shared, _)) = a.shared_edge(b) else { continue };
            let axis = if (shared.a.x - shared.b.x).abs() > (shared.a.y - shared.b.y).abs() {
                0
            } else {
                1
            };
            let tol = 1e-9 * a.diameter().max(b.diameter());
            let collinear = [s.a, s.b].iter().all(|p| {
                let (along_a, along_p) = if axis == 0 {
                    (shared.a.y, p.y)
                } else {
                    (shared.a.x, p.x)
                };
                (along_a - along_p).abs() <= tol
            });
            let (lo, hi) = if axis == 0 {
                (shared.a.x.min(shared.b.x), shared.a.x.max(shared.b.x))
            } else {
                (shared.a.y.min(shared.b.y), shared.a.y.max(shared.b.y))
            };
            if collinear && s.clip_along(axis, lo + tol, hi - tol).is_some() {
                return Err(InputError::new(
                    key,
                    format!("{seg:?} runs along the interface of region[{i}] and region[{j}], inside the body"),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two BEM rectangles meeting along x = 0.05 over a PD strip; `crack`
    /// is the `[fracture]` table.
    fn two_bem(crack: &str) -> Result<Case, InputError> {
        Case::from_toml_str(&format!(
            r#"name = "two_bem"
[material]
young = 1.0e9
poisson = 0.25
density = 1000.0
plane = "strain"
fracture_energy = 100.0

[[region]]
kind = "pd"
min = [0.0, 0.0]
max = [0.1, 0.02]
spacing = 0.0025
nodes_on_edges = ["left", "right", "bottom", "top"]

[[region]]
kind = "bem"
min = [0.0, 0.02]
max = [0.05, 0.04]
spacing = 0.0025

[[region]]
kind = "bem"
min = [0.05, 0.02]
max = [0.1, 0.04]
spacing = 0.0025

[time]
integrator = "newmark"
dt = 1.0e-7
t_end = 1.0e-6

[fracture]
{crack}
"#
        ))
    }

    #[test]
    fn bem_regions_may_meet_only_along_a_notch() {
        // no pre-crack on the shared edge: a BEM-BEM interface, refused
        let e = two_bem("").unwrap_err();
        assert_eq!(e.key, "region[2]", "{e}");
        // a pre-crack covering the whole shared edge (and running on into
        // the PD region): both faces free, accepted
        two_bem("precracks = [[[0.05, 0.04], [0.05, 0.01]]]").unwrap();
        // one covering only half of it: refused
        let e = two_bem("precracks = [[[0.05, 0.03], [0.05, 0.01]]]").unwrap_err();
        assert_eq!(e.key, "region[2]", "{e}");
    }

    #[test]
    fn backend_defaults_to_auto() {
        assert_eq!(SolverSettings::default().backend, Backend::Auto);
        let parse = |text: &str| toml::from_str::<SolverSettings>(text).unwrap().backend;
        assert_eq!(parse(""), Backend::Auto);
        assert_eq!(parse("backend = \"auto\""), Backend::Auto);
        assert_eq!(parse("backend = \"faer\""), Backend::Faer);
        assert_eq!(Backend::Auto.name(), "auto");
    }
}
