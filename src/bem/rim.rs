//! Radial integration method (RIM) for the inertia domain integral of the meshfree BDIEM.
//!
//! The displacement integral equation (paper Eq. 15) contains the domain integral
//! `∫_Ω ρ_m U*_ij(x, y) ü_j(y) dΩ(y)` (ρ_m the mass density). Following the paper (Eqs. 17–20)
//! and Gao (2002), it is turned into a boundary integral in two steps.
//!
//! 1. **Interpolation** (Eq. 17): `ü_j(y) = Σ_A α^A_j φ^A(|y − y_A|) + a^k_j y_k + a^0_j`, with the
//!    4th-order compactly supported spline RBF of Eq. 18 ([`spline_rbf`]),
//!    `φ^A(R) = 1 − 6(R/d_A)² + 8(R/d_A)³ − 3(R/d_A)⁴` for `R < d_A`, else 0.
//!    The domain integral then only needs `∫_Ω U*_ij w dΩ` for the weights `w ∈ {φ^A, y_k, 1}`.
//! 2. **Radial integration** (Gao 2002, paper Eq. 19): for a domain that is star-shaped with respect
//!    to the source point `x` (a rectangle always is, for `x` inside it or on its boundary),
//!
//!    ```text
//!    ∫_Ω f(y) dΩ(y) = ∫_Γ (1/r) (∂r/∂n) F(x, y) dΓ(y),      F(x, y) = ∫_0^r ρ f(x + ρ r̂) dρ,
//!    ```
//!
//!    with `r = |y − x|` for `y ∈ Γ`, `r̂ = (y − x)/r`, `n` the outward unit normal and
//!    `∂r/∂n = r̂·n`. This is the domain integral in polar coordinates centred at `x`
//!    (`dθ = (r̂·n)/r dΓ`), so it is exact for any integrable `f`, including the `ln ρ`
//!    singularity of `U*` at `ρ = 0`.
//!
//! Along a ray only `ρ` varies; `r,i = r̂_i` is constant. With the plane-strain Kelvin kernel
//! (Eq. 16) `U*_ij = C[(3 − 4ν) ln(1/ρ) δ_ij + r,i r,j]`, `C = 1/(8πG(1 − ν))`, the radial integral
//! `P_ij = ∫_0^r ρ U*_ij w dρ` of Eq. 19 is
//!
//! ```text
//! P_ij = C [ −(3 − 4ν) δ_ij ∫_0^r ρ ln ρ w dρ  +  r̂_i r̂_j ∫_0^r ρ w dρ ],
//! ```
//!
//! so two scalar integrals per ray and weight suffice ([`RayIntegrals`]): they are computed in
//! closed form for the polynomial weights ([`ray_polynomial`]) and by a split, substituted
//! Gauss–Legendre rule for the RBF weight ([`ray_rbf`], [`RayQuadrature`]); [`kelvin_radial`]
//! assembles `P_ij`. For plane stress pass `ν̄ = ν/(1 + ν)` with the same shear modulus.
//!
//! The caller (the real BEM) integrates `(1/r)(∂r/∂n) P_ij` over its quadratic elements itself.
//! [`rim_integral_rectangle`] (and the generic [`rim_boundary_integral_rectangle`]) is a
//! reference driver for axis-aligned rectangles, used by the tests against direct domain
//! quadrature and the reference values of SPEC.md §1.2.
//!
//! **Units.** Lengths in m, `G` in Pa. `ln ρ` is the logarithm of the length in m (no reference
//! length): a kernel `ln(ℓ/ρ)` adds `(3 − 4ν) C ln ℓ δ_ij` to `U*`, i.e. `(3 − 4ν) C ln ℓ δ_ij · rho`
//! to `P_ij`, which the caller adds from [`RayIntegrals::rho`]. `rho_ln_rho` and `rho` carry
//! m² times the unit of `w` (m³ for the linear columns); `P_ij` carries m²/Pa times the unit of `w`;
//! the boundary integral carries m²/Pa times the unit of `w` (the area element m² times `U*` in 1/Pa).
//!
//! References:
//! - X.-W. Gao (2002), "The radial integration method for evaluation of domain integrals with
//!   boundary-only discretization", Engineering Analysis with Boundary Elements 26, 905–916.
//! - Yang & Liu (2022), CMAME, the paper of SPEC.md: Eqs. 15–20.

use std::f64::consts::PI;

/// The two scalar radial integrals of one weight `w` along one ray from the source point:
/// `rho_ln_rho = ∫_0^r ρ ln ρ w(x + ρ e) dρ` and `rho = ∫_0^r ρ w(x + ρ e) dρ`.
///
/// Units: m² times the unit of `w` (`ln ρ` of ρ in m).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RayIntegrals {
    /// `∫_0^r ρ ln ρ w dρ`.
    pub rho_ln_rho: f64,
    /// `∫_0^r ρ w dρ`.
    pub rho: f64,
}

impl RayIntegrals {
    /// Both integrals zero (an empty ray, or a ray that misses the RBF support).
    pub const ZERO: RayIntegrals = RayIntegrals {
        rho_ln_rho: 0.0,
        rho: 0.0,
    };
}

impl std::ops::Add for RayIntegrals {
    type Output = RayIntegrals;
    fn add(self, other: RayIntegrals) -> RayIntegrals {
        RayIntegrals {
            rho_ln_rho: self.rho_ln_rho + other.rho_ln_rho,
            rho: self.rho + other.rho,
        }
    }
}

/// A polynomial column of the interpolation of Eq. 17: `w = 1` or `w = y_k` (`k = 0` for `y_1`,
/// `k = 1` for `y_2`, global Cartesian coordinates in m).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Column {
    /// `w(y) = 1`.
    Constant,
    /// `w(y) = y_k`, `k ∈ {0, 1}`.
    Linear(usize),
}

/// The 4th-order spline RBF of the paper's Eq. 18:
/// `φ(R) = 1 − 6s² + 8s³ − 3s⁴`, `s = R/d`, for `0 ≤ R < d`, and 0 for `R ≥ d`.
///
/// `φ(0) = 1`; `φ`, `φ'` and `φ''` vanish at `R = d` (the function is C² across the support
/// boundary). `r` and `d` in the same length unit; `d > 0`.
pub fn spline_rbf(r: f64, d: f64) -> f64 {
    debug_assert!(d > 0.0, "spline_rbf: support must be positive, got {d}");
    let s = r / d;
    if s >= 1.0 {
        return 0.0;
    }
    let s2 = s * s;
    1.0 - 6.0 * s2 + 8.0 * s2 * s - 3.0 * s2 * s2
}

/// [`spline_rbf`] from `s² = (R/d)²`: `1 − 6s² + 8s³ − 3s⁴ = (1 − s)³(1 + 3s)` for `s² < 1`, else 0.
///
/// Along a ray `R²` is a polynomial in ρ, so the ray quadrature passes `s²` and only the odd power
/// needs a square root (a `hypot` per point cost more than the rest of the point's work).
#[inline(always)]
fn spline_rbf_squared(s2: f64) -> f64 {
    // a select rather than an early return, so that loops over points stay branch-free; the
    // factored form (1 − s)³(1 + 3s) takes fewer operations and does not cancel near s = 1
    let s = s2.sqrt();
    let q = 1.0 - s;
    let phi = q * q * q * (1.0 + 3.0 * s);
    if s2 < 1.0 {
        phi
    } else {
        0.0
    }
}

/// `∫_0^r ρⁿ ln ρ dρ = r^{n+1}/(n+1) (ln r − 1/(n+1))` and `∫_0^r ρⁿ dρ = r^{n+1}/(n+1)`, `n ≥ 1`.
fn power_moments(r: f64, n: i32) -> RayIntegrals {
    let m = f64::from(n + 1);
    let p = r.powi(n + 1) / m;
    RayIntegrals {
        rho_ln_rho: p * (r.ln() - 1.0 / m),
        rho: p,
    }
}

/// Radial integrals of a polynomial column in closed form, along the ray `x + ρ e`, `0 ≤ ρ ≤ r`.
///
/// - `Constant`: `∫ρ ln ρ dρ = r²/2 (ln r − 1/2)`, `∫ρ dρ = r²/2`;
/// - `Linear(k)`, `w = x_k + ρ e_k`: `x_k` times the above plus `e_k` times
///   `∫ρ² ln ρ dρ = r³/3 (ln r − 1/3)`, `∫ρ² dρ = r³/3`.
///
/// `x` the source point (m), `e` a unit direction, `r ≥ 0` (m); `r = 0` gives zero.
/// Panics if `k > 1`.
pub fn ray_polynomial(x: [f64; 2], e: [f64; 2], r: f64, column: Column) -> RayIntegrals {
    if r <= 0.0 {
        return RayIntegrals::ZERO;
    }
    let m1 = power_moments(r, 1);
    match column {
        Column::Constant => m1,
        Column::Linear(k) => {
            assert!(k < 2, "ray_polynomial: Linear({k}) is not a 2D coordinate");
            let m2 = power_moments(r, 2);
            RayIntegrals {
                rho_ln_rho: x[k] * m1.rho_ln_rho + e[k] * m2.rho_ln_rho,
                rho: x[k] * m1.rho + e[k] * m2.rho,
            }
        }
    }
}

/// Gauss–Legendre nodes and weights on [−1, 1] (Newton iteration on the three-term recurrence;
/// nodes accurate to machine precision for the orders used here).
fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    assert!(n >= 1, "gauss_legendre: need at least one point");
    let mut nodes = vec![0.0; n];
    let mut weights = vec![0.0; n];
    let nf = n as f64;
    for i in 0..n.div_ceil(2) {
        // Initial guess for the (i+1)-th largest root (standard asymptotic estimate).
        let mut z = (PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p_prev, mut p) = (1.0, z);
            for k in 2..=n {
                let kf = k as f64;
                let p_next = ((2.0 * kf - 1.0) * z * p - (kf - 1.0) * p_prev) / kf;
                p_prev = p;
                p = p_next;
            }
            dp = nf * (z * p - p_prev) / (z * z - 1.0);
            let dz = p / dp;
            z -= dz;
            if dz.abs() <= 1e-16 {
                break;
            }
        }
        nodes[i] = -z;
        nodes[n - 1 - i] = z;
        let w = 2.0 / ((1.0 - z * z) * dp * dp);
        weights[i] = w;
        weights[n - 1 - i] = w;
    }
    (nodes, weights)
}

/// How the Gauss points of a ray piece `[a, b]` are placed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Grading {
    /// Affine map `ρ = a + (b − a) u` (only for the tests' comparison with the naive rules).
    #[cfg(test)]
    Plain,
    /// `ρ = a + (b − a) u²`: points clustered at the start `a`.
    TowardStart,
    /// `ρ = b − (b − a)(1 − u)²`: points clustered at the end `b`.
    TowardEnd,
}

/// A Gauss–Legendre rule mapped to [0, 1], reused for every ray (the RBF column of Eq. 19).
///
/// The RBF column along a ray is integrated as follows (SPEC.md §1.2, refined as below):
/// 1. clip the ray `x + ρ e`, `0 ≤ ρ ≤ r`, to the open support disc `|x + ρe − y_A| < d`
///    (roots of `ρ² + 2(p·e)ρ + |p|² − d² = 0`, `p = x − y_A`); an empty chord gives zero;
/// 2. split the clipped interval at the point of closest approach to `y_A`,
///    `ρ* = (y_A − x)·e` (the chord midpoint, clipped into the interval): there
///    `R(ρ) = ((ρ − ρ*)² + h²)^{1/2}`, `h` the distance of `y_A` from the ray, has its branch points
///    `ρ* ± ih`, and `φ` (odd powers of `R`) is least smooth;
/// 3. on the piece `[0, b]` that starts at the source point substitute `ρ = b u²`, `u ∈ [0, 1]`
///    (SPEC's rule), which turns `ρ ln ρ dρ` into `2b² u³ ln(b u²) du`;
/// 4. **refinement:** the other pieces are graded towards `ρ*` by the same quadratic map
///    (`ρ = ρ* + L u²` for the piece after `ρ*`; `ρ = ρ* − L(1 − u)²` for the piece before it when
///    the chord starts away from the source, `L` the piece length).
///
/// Why step 4: SPEC's rule leaves the other pieces to plain Gauss–Legendre. When the source lies
/// inside the support and the ray is nearly perpendicular to `y_A − x`, `ρ*` is small but positive
/// and the plain piece `[ρ*, b]` starts right next to the `ln ρ` singularity at `ρ = 0`: with 8
/// points the worst ray of the first SPEC test case is then off by 3e-4 (relative), against 2e-6
/// with the grading (same number of points, same cost). The quadratic map also moves the branch
/// points `ρ* ± ih` away from the Gauss points when `h` is small. Measured numbers: see the test
/// `eight_point_split_rule_beats_plain_gauss`.
///
/// Accuracy: the `ρ = b u²` piece integrates `u³ ln u`, so the error falls like `n⁻⁸`; measured worst
/// relative errors of single rays: 4e-6, 6e-9, 2.5e-10 for 8, 16, 24 points per piece; of the domain
/// integrals of the SPEC test cases with 8 points: 7e-9 to 1.0e-6.
#[derive(Clone, Debug)]
pub struct RayQuadrature {
    /// Gauss–Legendre nodes `t` on [0, 1].
    nodes: Vec<f64>,
    /// `ρ = a + L t`, `dρ/dt = L`.
    #[cfg(test)]
    plain: GradedTable,
    /// `ρ = a + L t²`, `dρ/dt = 2Lt`.
    toward_start: GradedTable,
    /// `ρ = b − L(1 − t)²`, `dρ/dt = 2L(1 − t)`.
    toward_end: GradedTable,
}

impl RayQuadrature {
    /// An `n_gauss`-point rule per ray piece (`n_gauss ≥ 1`; 8 is a good default).
    pub fn new(n_gauss: usize) -> RayQuadrature {
        let (xi, w) = gauss_legendre(n_gauss);
        let nodes: Vec<f64> = xi.iter().map(|&t| 0.5 * (1.0 + t)).collect();
        let weights: Vec<f64> = w.iter().map(|&wi| 0.5 * wi).collect();
        RayQuadrature {
            #[cfg(test)]
            plain: GradedTable::new(&nodes, &weights, |t, w| (t, w)),
            toward_start: GradedTable::new(&nodes, &weights, |t, w| (t * t, 2.0 * t * w)),
            toward_end: GradedTable::new(&nodes, &weights, |t, w| ((1.0 - t) * (1.0 - t), 2.0 * (1.0 - t) * w)),
            nodes,
        }
    }

    /// The number of Gauss points per ray piece.
    pub fn n_points(&self) -> usize {
        self.nodes.len()
    }

    /// Radial integrals of the RBF column `w = φ(|y − y_A|; d)` along `x + ρ e`, `0 ≤ ρ ≤ r`.
    ///
    /// `x` the source point (m), `e` a unit direction, `r ≥ 0` (m), `x_a` the RBF centre `y_A` (m),
    /// `d > 0` its support (m). At most two pieces of `n_points()` points each (see the type's
    /// documentation for the rule).
    pub fn rbf(&self, x: [f64; 2], e: [f64; 2], r: f64, x_a: [f64; 2], d: f64) -> RayIntegrals {
        let Some((lo, split, hi)) = support_chord(x, e, r, x_a, d) else {
            return RayIntegrals::ZERO;
        };
        let ray = ScaledRay::new(x, e, x_a, d);
        let mut total = RayIntegrals::ZERO;
        if split > lo {
            let grading = if lo == 0.0 {
                Grading::TowardStart
            } else {
                Grading::TowardEnd
            };
            total = total + self.scaled_piece(&ray, lo, split, grading);
        }
        if hi > split {
            total = total + self.scaled_piece(&ray, split, hi, Grading::TowardStart);
        }
        total
    }

    /// [`rbf`](Self::rbf) for every centre of `centres` (one support `d`) along the same ray,
    /// into `out` (resized to one entry per centre), with the same bits.
    ///
    /// The pieces of all centres are integrated side by side, [`BLOCK`] at a time and one lane
    /// each (`piece_lanes`), where [`rbf`](Self::rbf) takes the points of one piece in vector
    /// lanes: each lane then adds its own piece's points in their order, as the single piece does,
    /// so no sum runs across lanes. The inertia matrix's rays meet about 160 supports each
    /// (d = 4h); its RIM on one thread took 0.86–1.11 s against 1.05–1.20 s on the notched plate
    /// BEM-PD (14.8M pieces, three runs of each alternating).
    #[allow(clippy::too_many_arguments)]
    pub fn rbf_many(
        &self,
        x: [f64; 2],
        e: [f64; 2],
        r: f64,
        centres: impl ExactSizeIterator<Item = [f64; 2]>,
        d: f64,
        batch: &mut RayBatch,
        out: &mut Vec<RayIntegrals>,
    ) {
        let n = centres.len();
        batch.toward_start.clear();
        batch.toward_end.clear();
        batch.from_source.clear();
        batch.halves.clear();
        batch.halves.resize(2 * n, RayIntegrals::ZERO);
        let inv_d = 1.0 / d;
        let e_d = [e[0] * inv_d, e[1] * inv_d];
        for (c, x_a) in centres.enumerate() {
            let Some((lo, split, hi)) = support_chord(x, e, r, x_a, d) else {
                continue;
            };
            // as ScaledRay::new
            let p = [(x[0] - x_a[0]) * inv_d, (x[1] - x_a[1]) * inv_d];
            // the pieces of `rbf`, with the start and step of `scaled_piece_on` (`±1 × len`)
            let mut push = |a: f64, b: f64, grading: Grading, slot: usize| {
                let len = b - a;
                let (list, start, step) = match grading {
                    Grading::TowardStart if a == 0.0 => (&mut batch.from_source, a, len),
                    Grading::TowardStart => (&mut batch.toward_start, a, len),
                    Grading::TowardEnd => (&mut batch.toward_end, b, -len),
                    #[cfg(test)]
                    Grading::Plain => unreachable!("rbf does not use the plain rule"),
                };
                list.push(Piece {
                    p,
                    start,
                    step,
                    len,
                    slot,
                });
            };
            if split > lo {
                let grading = if lo == 0.0 {
                    Grading::TowardStart
                } else {
                    Grading::TowardEnd
                };
                push(lo, split, grading, 2 * c);
            }
            if hi > split {
                push(split, hi, Grading::TowardStart, 2 * c + 1);
            }
        }
        self.pieces(e_d, batch);
        // `ZERO + first + second`, as `rbf` adds them (a missing piece adds an exact zero)
        out.clear();
        out.extend(batch.halves.chunks_exact(2).map(|h| RayIntegrals::ZERO + h[0] + h[1]));
    }

    /// The batch's pieces into their slots of `batch.halves`: their lanes
    /// by AVX2 intrinsics where the CPU has them (the compiler left the
    /// portable lane loops of `piece_lanes` mostly scalar, and no faster
    /// than one piece at a time), else by the portable loops.
    fn pieces(&self, e_d: [f64; 2], batch: &mut RayBatch) {
        #[cfg(target_arch = "x86_64")]
        let avx2 = crate::cpu::has_avx2_fma();
        let lanes = |chunk: &[Piece], table, source| {
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                // SAFETY: the CPU has the features the function is compiled for
                return unsafe { piece_lanes_avx2(e_d, chunk, table, source) };
            }
            piece_lanes(e_d, chunk, table, source)
        };
        let RayBatch {
            toward_start,
            toward_end,
            from_source,
            halves,
        } = batch;
        for (list, table, source) in [
            (&*toward_start, &self.toward_start, false),
            (&*toward_end, &self.toward_end, false),
            (&*from_source, &self.toward_start, true),
        ] {
            for chunk in list.chunks(BLOCK) {
                let done = lanes(chunk, table, source);
                for (piece, value) in chunk.iter().zip(done) {
                    halves[piece.slot] = value;
                }
            }
        }
    }

    /// One piece `[a, b]` of the clipped ray with the given placement of the points.
    #[cfg(test)]
    #[allow(clippy::too_many_arguments)]
    fn rbf_piece(
        &self,
        x: [f64; 2],
        e: [f64; 2],
        x_a: [f64; 2],
        d: f64,
        a: f64,
        b: f64,
        grading: Grading,
    ) -> RayIntegrals {
        self.scaled_piece(&ScaledRay::new(x, e, x_a, d), a, b, grading)
    }

    /// One piece `[a, b]` of the ray with the given placement of the points.
    ///
    /// This is the innermost loop of the inertia matrix (5·10⁸ points for 377 nodes, the 0.75 m
    /// cantilever), so the per-point work is kept small: `R²` is a polynomial in ρ and only the odd
    /// power of `φ` needs `R` itself ([`spline_rbf_squared`]); the node-dependent factors of the
    /// maps are tabulated ([`GradedTable`]); the points are taken in blocks of [`BLOCK`], first
    /// all `ρ φ dρ` of the block (branch-free, so the compiler vectorizes it), then the
    /// logarithms (a library call, which would otherwise spill the registers of every point);
    /// and on a piece from the source point `ln ρ = ln L + ln u²` takes `ln u²` from the table.
    /// The sums run over the points in their order, as a plain loop would.
    fn scaled_piece(&self, ray: &ScaledRay, a: f64, b: f64, grading: Grading) -> RayIntegrals {
        #[cfg(target_arch = "x86_64")]
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features the function is compiled for
            return unsafe { self.scaled_piece_avx2(ray, a, b, grading) };
        }
        self.scaled_piece_on(ray, a, b, grading)
    }

    /// [`scaled_piece`](Self::scaled_piece) compiled for AVX2 and FMA: its
    /// blocks of points run four lanes wide instead of the default target's
    /// two. The same operations in the same order, so the same bits (the
    /// sums are not reassociated; `sqrt` is exact either way).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn scaled_piece_avx2(&self, ray: &ScaledRay, a: f64, b: f64, grading: Grading) -> RayIntegrals {
        self.scaled_piece_on(ray, a, b, grading)
    }

    #[inline(always)]
    fn scaled_piece_on(&self, ray: &ScaledRay, a: f64, b: f64, grading: Grading) -> RayIntegrals {
        let len = b - a;
        let (p, e_d) = (ray.p, ray.e_d);
        // ρ φ(|x + ρe − y_A|) times the Jacobian-weight `jw` of the point (the factor L of the
        // Jacobian is applied to the sums)
        let g = |rho: f64, jw: f64| {
            let y = [p[0] + rho * e_d[0], p[1] + rho * e_d[1]];
            rho * spline_rbf_squared(y[0] * y[0] + y[1] * y[1]) * jw
        };
        let (table, start, sign) = match grading {
            #[cfg(test)]
            Grading::Plain => (&self.plain, a, 1.0),
            Grading::TowardStart => (&self.toward_start, a, 1.0),
            Grading::TowardEnd => (&self.toward_end, b, -1.0),
        };
        let step = sign * len;
        let from_source = a == 0.0 && grading == Grading::TowardStart;
        let mut acc = RayIntegrals::ZERO;
        // Σ g ln u² on a piece from the source point
        let mut g_ln_u = 0.0;
        for ((s, jw), ln_s) in table.s.iter().zip(&table.jw).zip(&table.ln_s) {
            let (mut rho, mut gk) = ([0.0; BLOCK], [0.0; BLOCK]);
            for k in 0..BLOCK {
                rho[k] = start + step * s[k];
                gk[k] = g(rho[k], jw[k]);
            }
            if from_source {
                for k in 0..BLOCK {
                    acc.rho += gk[k];
                    g_ln_u += gk[k] * ln_s[k];
                }
            } else {
                let ln_rho = ln_block(&rho);
                for k in 0..BLOCK {
                    acc.rho += gk[k];
                    acc.rho_ln_rho += gk[k] * ln_rho[k];
                }
            }
        }
        if from_source {
            // ρ = L u², so ln ρ = ln L + ln u²: one logarithm for the piece
            acc.rho_ln_rho = len.ln() * acc.rho + g_ln_u;
        }
        RayIntegrals {
            rho_ln_rho: len * acc.rho_ln_rho,
            rho: len * acc.rho,
        }
    }
}

/// One piece of a clipped ray in a batch of [`RayQuadrature::rbf_many`]: the
/// ray seen from its RBF centre (`p`, as [`ScaledRay`]), the points
/// `ρ = start + step s` of its grading's table, its length, and the slot of
/// the result.
#[derive(Clone, Copy, Debug)]
struct Piece {
    p: [f64; 2],
    start: f64,
    step: f64,
    len: f64,
    slot: usize,
}

/// Scratch of [`RayQuadrature::rbf_many`], kept across rays so that the
/// batches allocate once: the pieces by their rule, and each centre's two
/// pieces' integrals.
#[derive(Clone, Debug, Default)]
pub struct RayBatch {
    /// Graded toward their start, away from the source point.
    toward_start: Vec<Piece>,
    /// Graded toward their end.
    toward_end: Vec<Piece>,
    /// Graded toward their start at the source point (`ln ρ` from the table).
    from_source: Vec<Piece>,
    /// Centre c's pieces before and after its closest approach, at `2c` and `2c + 1`.
    halves: Vec<RayIntegrals>,
}

/// A ray `x + ρe` seen from an RBF centre `y_A` in units of the support `d`:
/// `(x + ρe − y_A)/d = p + ρ e_d`.
struct ScaledRay {
    p: [f64; 2],
    e_d: [f64; 2],
}

impl ScaledRay {
    fn new(x: [f64; 2], e: [f64; 2], x_a: [f64; 2], d: f64) -> ScaledRay {
        let inv_d = 1.0 / d;
        ScaledRay {
            p: [(x[0] - x_a[0]) * inv_d, (x[1] - x_a[1]) * inv_d],
            e_d: [e[0] * inv_d, e[1] * inv_d],
        }
    }
}

/// The lanes' `p`, `start` and `step` of a chunk of pieces; lanes past
/// its end get a dummy piece (`start` 1, `step` 0: finite values).
#[inline(always)]
fn lane_inputs(chunk: &[Piece]) -> [[f64; BLOCK]; 4] {
    let (mut p0, mut p1, mut start, mut step) = ([0.0; BLOCK], [0.0; BLOCK], [1.0; BLOCK], [0.0; BLOCK]);
    for (l, piece) in chunk.iter().enumerate() {
        (p0[l], p1[l], start[l], step[l]) = (piece.p[0], piece.p[1], piece.start, piece.step);
    }
    [p0, p1, start, step]
}

/// The chunk's integrals from each lane's sums `Σ g` and `Σ g ln ρ` (for
/// `from_source` pieces `Σ g ln u²`, to which `ln L Σ g` is added), times
/// the piece length, as `scaled_piece_on` finishes one piece.
#[inline(always)]
fn finish_lanes(
    chunk: &[Piece],
    sum_rho: [f64; BLOCK],
    mut sum_ln: [f64; BLOCK],
    from_source: bool,
) -> [RayIntegrals; BLOCK] {
    let mut out = [RayIntegrals::ZERO; BLOCK];
    for (l, piece) in chunk.iter().enumerate() {
        let len = piece.len;
        if from_source {
            sum_ln[l] += len.ln() * sum_rho[l];
        }
        out[l] = RayIntegrals {
            rho_ln_rho: len * sum_ln[l],
            rho: len * sum_rho[l],
        };
    }
    out
}

/// Up to [`BLOCK`] pieces of one grading (`table`), one per lane, with the arithmetic of
/// [`RayQuadrature::scaled_piece_on`] in each lane: `from_source` pieces take `ln ρ = ln L + ln u²`
/// from the table, the others `ln ρ` of each point. Lanes past the chunk's end integrate a dummy
/// piece (finite values, not returned).
#[inline(always)]
fn piece_lanes(e_d: [f64; 2], chunk: &[Piece], table: &GradedTable, from_source: bool) -> [RayIntegrals; BLOCK] {
    let [p0, p1, start, step] = lane_inputs(chunk);
    let (mut acc_rho, mut acc_ln) = ([0.0; BLOCK], [0.0; BLOCK]);
    for ((s, jw), ln_s) in table.s.iter().zip(&table.jw).zip(&table.ln_s) {
        for k in 0..BLOCK {
            let (mut rho, mut g) = ([0.0; BLOCK], [0.0; BLOCK]);
            for l in 0..BLOCK {
                rho[l] = start[l] + step[l] * s[k];
                let y = [p0[l] + rho[l] * e_d[0], p1[l] + rho[l] * e_d[1]];
                g[l] = rho[l] * spline_rbf_squared(y[0] * y[0] + y[1] * y[1]) * jw[k];
            }
            if from_source {
                for l in 0..BLOCK {
                    acc_rho[l] += g[l];
                    acc_ln[l] += g[l] * ln_s[k];
                }
            } else {
                let ln_rho = ln_block(&rho);
                for l in 0..BLOCK {
                    acc_rho[l] += g[l];
                    acc_ln[l] += g[l] * ln_rho[l];
                }
            }
        }
    }
    finish_lanes(chunk, acc_rho, acc_ln, from_source)
}

/// [`piece_lanes`] by AVX2 intrinsics, two vectors of four lanes: the same IEEE operations in
/// the same order in every lane (products and sums apart, no fused multiply-adds; `sqrt` and the
/// division are exact), so the same bits.
///
/// # Safety
/// The CPU must have AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn piece_lanes_avx2(
    e_d: [f64; 2],
    chunk: &[Piece],
    table: &GradedTable,
    from_source: bool,
) -> [RayIntegrals; BLOCK] {
    use std::arch::x86_64::*;
    const H: usize = BLOCK / 4;
    let [p0, p1, start, step] = lane_inputs(chunk);
    let load = |a: &[f64; BLOCK], h: usize| _mm256_loadu_pd(a[4 * h..].as_ptr());
    let (vp0, vp1, vstart, vstep) = (
        [load(&p0, 0), load(&p0, 1)],
        [load(&p1, 0), load(&p1, 1)],
        [load(&start, 0), load(&start, 1)],
        [load(&step, 0), load(&step, 1)],
    );
    let (ed0, ed1) = (_mm256_set1_pd(e_d[0]), _mm256_set1_pd(e_d[1]));
    let (zero, one, three) = (_mm256_setzero_pd(), _mm256_set1_pd(1.0), _mm256_set1_pd(3.0));
    let (mut acc_rho, mut acc_ln) = ([zero; H], [zero; H]);
    for ((s, jw), ln_s) in table.s.iter().zip(&table.jw).zip(&table.ln_s) {
        for k in 0..BLOCK {
            let (sk, jwk, ln_sk) = (_mm256_set1_pd(s[k]), _mm256_set1_pd(jw[k]), _mm256_set1_pd(ln_s[k]));
            for h in 0..H {
                // ρ = start + step s, y = p + ρ e_d, g = ρ φ(|y|²) jw (`spline_rbf_squared`)
                let rho = _mm256_add_pd(vstart[h], _mm256_mul_pd(vstep[h], sk));
                let y0 = _mm256_add_pd(vp0[h], _mm256_mul_pd(rho, ed0));
                let y1 = _mm256_add_pd(vp1[h], _mm256_mul_pd(rho, ed1));
                let s2 = _mm256_add_pd(_mm256_mul_pd(y0, y0), _mm256_mul_pd(y1, y1));
                let sq = _mm256_sqrt_pd(s2);
                let q = _mm256_sub_pd(one, sq);
                let phi = _mm256_mul_pd(
                    _mm256_mul_pd(_mm256_mul_pd(q, q), q),
                    _mm256_add_pd(one, _mm256_mul_pd(three, sq)),
                );
                let inside = _mm256_cmp_pd::<_CMP_LT_OQ>(s2, one);
                let phi = _mm256_blendv_pd(zero, phi, inside);
                let g = _mm256_mul_pd(_mm256_mul_pd(rho, phi), jwk);
                acc_rho[h] = _mm256_add_pd(acc_rho[h], g);
                let ln = if from_source { ln_sk } else { ln4(rho) };
                acc_ln[h] = _mm256_add_pd(acc_ln[h], _mm256_mul_pd(g, ln));
            }
        }
    }
    let (mut sum_rho, mut sum_ln) = ([0.0; BLOCK], [0.0; BLOCK]);
    for h in 0..H {
        _mm256_storeu_pd(sum_rho[4 * h..].as_mut_ptr(), acc_rho[h]);
        _mm256_storeu_pd(sum_ln[4 * h..].as_mut_ptr(), acc_ln[h]);
    }
    finish_lanes(chunk, sum_rho, sum_ln, from_source)
}

/// [`ln_block`] of four lanes by AVX2 intrinsics: the same operations, so the same bits.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn ln4(x: std::arch::x86_64::__m256d) -> std::arch::x86_64::__m256d {
    use std::arch::x86_64::*;
    const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76);
    let one = _mm256_set1_pd(1.0);
    let bits = _mm256_castpd_si256(x);
    let biased = _mm256_or_si256(_mm256_srli_epi64::<52>(bits), _mm256_set1_epi64x(0x4330_0000_0000_0000));
    let e = _mm256_sub_pd(
        _mm256_castsi256_pd(biased),
        _mm256_set1_pd(4_503_599_627_370_496.0 + 1023.0),
    );
    let m = _mm256_castsi256_pd(_mm256_or_si256(
        _mm256_and_si256(bits, _mm256_set1_epi64x(0x000F_FFFF_FFFF_FFFF)),
        _mm256_set1_epi64x(0x3FF0_0000_0000_0000),
    ));
    let high = _mm256_cmp_pd::<_CMP_GT_OQ>(_mm256_mul_pd(m, _mm256_set1_pd(std::f64::consts::FRAC_1_SQRT_2)), one);
    let m = _mm256_blendv_pd(m, _mm256_mul_pd(_mm256_set1_pd(0.5), m), high);
    let k = _mm256_blendv_pd(e, _mm256_add_pd(e, one), high);
    let f = _mm256_sub_pd(m, one);
    let s = _mm256_div_pd(f, _mm256_add_pd(_mm256_set1_pd(2.0), f));
    let z = _mm256_mul_pd(s, s);
    let mut p = _mm256_set1_pd(1.0 / 23.0);
    for c in [21.0, 19.0, 17.0, 15.0, 13.0, 11.0, 9.0, 7.0, 5.0, 3.0] {
        p = _mm256_add_pd(_mm256_mul_pd(p, z), _mm256_set1_pd(1.0 / c));
    }
    let two_s = _mm256_mul_pd(_mm256_set1_pd(2.0), s);
    let log1p = _mm256_add_pd(two_s, _mm256_mul_pd(two_s, _mm256_mul_pd(z, p)));
    _mm256_add_pd(
        _mm256_mul_pd(k, _mm256_set1_pd(LN2_HI)),
        _mm256_add_pd(log1p, _mm256_mul_pd(k, _mm256_set1_pd(LN2_LO))),
    )
}

/// Points per block of [`GradedTable`].
const BLOCK: usize = 8;

/// `ln x` of a block of positive, normal `x` (see below for 0), branch-free so that the
/// compiler takes the block in vector lanes (libm's `ln`, one call per
/// point, was a fifth of the RIM's time). With `x = 2^k m`, `m ∈ [√½, √2)`
/// and `f = m − 1`: `ln x = k ln 2 + ln(1 + f)`, `ln(1 + f) = 2 atanh(s)`
/// with `s = f / (2 + f)`, `|s| < 0.172`, by its series `2 Σ s^(2j+1) /
/// (2j + 1)` to j = 11 (the next term is below 2⁻⁶⁰ of the sum). `k ln 2`
/// is split into a part exact in k (ln 2 to 32 bits) and a correction. Within 2 ulp of the
/// correctly rounded value (test `block_logarithm_is_within_two_ulp`). Only
/// plain additions and products, so the AVX2 build and the default one
/// give the same bits.
#[inline(always)]
fn ln_block(x: &[f64; BLOCK]) -> [f64; BLOCK] {
    // ln 2 to 32 bits (k LN2_HI is exact), and ln 2 − LN2_HI
    const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76);
    const SQRT_HALF: f64 = std::f64::consts::FRAC_1_SQRT_2;
    let mut out = [0.0; BLOCK];
    for i in 0..BLOCK {
        // (0 and subnormals, the points of a zero-length piece, whose
        // weights are 0, give a finite value ≤ −709 where ln gives −∞: their
        // terms add 0, not NaN)
        debug_assert!(x[i] >= 0.0, "ln_block of {}", x[i]);
        let bits = x[i].to_bits();
        // the biased exponent as a float, without an integer conversion
        let e = f64::from_bits((bits >> 52) | 0x4330_0000_0000_0000) - (4_503_599_627_370_496.0 + 1023.0);
        let m = f64::from_bits((bits & 0x000F_FFFF_FFFF_FFFF) | 0x3FF0_0000_0000_0000);
        // m ∈ [1, 2) → [√½, √2)
        let high = m * SQRT_HALF > 1.0;
        let (m, k) = if high { (0.5 * m, e + 1.0) } else { (m, e) };
        let f = m - 1.0;
        let s = f / (2.0 + f);
        let z = s * s;
        let mut p = 1.0 / 23.0;
        for c in [21.0, 19.0, 17.0, 15.0, 13.0, 11.0, 9.0, 7.0, 5.0, 3.0] {
            p = p * z + 1.0 / c;
        }
        // ln(1 + f) = 2s (1 + z p)
        let log1p = 2.0 * s + 2.0 * s * (z * p);
        out[i] = k * LN2_HI + (log1p + k * LN2_LO);
    }
    out
}

/// The Gauss points of one [`Grading`] as `ρ = start ± L s`, in blocks of [`BLOCK`]: `s`, the
/// Jacobian-weight `jw` (`|dρ/du| w / L`) and `ln s`. The last block is padded with points of
/// weight 0 (and `s = 1/2`, so that ρ stays inside the piece and its logarithm finite), which add
/// exact zeros to the sums.
#[derive(Clone, Debug)]
struct GradedTable {
    s: Vec<[f64; BLOCK]>,
    jw: Vec<[f64; BLOCK]>,
    ln_s: Vec<[f64; BLOCK]>,
}

impl GradedTable {
    /// From the nodes `t` and weights `w` on [0, 1] and the map `t ↦ (s, jw)`.
    fn new(nodes: &[f64], weights: &[f64], map: impl Fn(f64, f64) -> (f64, f64)) -> GradedTable {
        let n_blocks = nodes.len().div_ceil(BLOCK);
        let mut table = GradedTable {
            s: vec![[0.5; BLOCK]; n_blocks],
            jw: vec![[0.0; BLOCK]; n_blocks],
            ln_s: vec![[0.5f64.ln(); BLOCK]; n_blocks],
        };
        for (i, (&t, &w)) in nodes.iter().zip(weights).enumerate() {
            let (s, jw) = map(t, w);
            table.s[i / BLOCK][i % BLOCK] = s;
            table.jw[i / BLOCK][i % BLOCK] = jw;
            table.ln_s[i / BLOCK][i % BLOCK] = s.ln();
        }
        table
    }
}

/// The part `[lo, hi]` of the ray `x + ρe`, `0 ≤ ρ ≤ r`, inside the open disc `|y − x_a| < d`,
/// and the closest approach `ρ* = (x_a − x)·e` clipped into it: `Some((lo, ρ*, hi))`, `lo < hi`,
/// or `None` if the ray misses the disc.
fn support_chord(x: [f64; 2], e: [f64; 2], r: f64, x_a: [f64; 2], d: f64) -> Option<(f64, f64, f64)> {
    if r <= 0.0 {
        return None;
    }
    let p = [x[0] - x_a[0], x[1] - x_a[1]];
    let pe = p[0] * e[0] + p[1] * e[1];
    let disc = pe * pe - (p[0] * p[0] + p[1] * p[1] - d * d);
    if disc <= 0.0 {
        return None;
    }
    let sq = disc.sqrt();
    let mut lo = (-pe - sq).max(0.0);
    let hi = (-pe + sq).min(r);
    if lo <= 1e-12 * d {
        // A source on the support circle (a common case when supports are multiples of the node
        // spacing): the piece then starts at the source point, where the ln ρ singularity is.
        lo = 0.0;
    }
    (lo < hi).then(|| (lo, (-pe).clamp(lo, hi), hi))
}

/// Radial integrals of the RBF column `w = φ(|y − y_A|; d)` of Eq. 19 along `x + ρ e`,
/// `0 ≤ ρ ≤ r`, with an `n_gauss`-point rule per piece (see [`RayQuadrature`]; build one
/// [`RayQuadrature`] and call [`RayQuadrature::rbf`] when integrating many rays).
pub fn ray_rbf(x: [f64; 2], e: [f64; 2], r: f64, x_a: [f64; 2], d: f64, n_gauss: usize) -> RayIntegrals {
    RayQuadrature::new(n_gauss).rbf(x, e, r, x_a, d)
}

/// The radial integral `P_ij = ∫_0^r ρ U*_ij w dρ` of Eq. 19 for the plane-strain Kelvin kernel
/// (Eq. 16), from the two scalar ray integrals:
///
/// `P_ij = C[−(3 − 4ν) δ_ij rho_ln_rho + e_i e_j rho]`, `C = 1/(8πG(1 − ν))`,
///
/// returned as `[P11, P12, P22]` (`P21 = P12`). `e` the unit ray direction, `shear_modulus` G in Pa,
/// `nu` the Poisson ratio (pass `ν̄ = ν/(1 + ν)` for plane stress). No reference length: see the
/// module documentation for adding `ln ℓ`.
pub fn kelvin_radial(rays: RayIntegrals, e: [f64; 2], shear_modulus: f64, nu: f64) -> [f64; 3] {
    KelvinRadial::new(shear_modulus, nu).eval(rays, e)
}

/// [`kelvin_radial`] with the constants of the kernel computed once, for loops over many rays
/// (the division in `C` would otherwise be paid per ray and column). Same arithmetic.
#[derive(Clone, Copy, Debug)]
pub struct KelvinRadial {
    /// `C = 1/(8πG(1 − ν))`.
    c: f64,
    /// `−(3 − 4ν)`.
    log_factor: f64,
}

impl KelvinRadial {
    /// For the shear modulus `G` (Pa) and Poisson ratio `ν` (ν̄ for plane stress).
    pub fn new(shear_modulus: f64, nu: f64) -> KelvinRadial {
        KelvinRadial {
            c: 1.0 / (8.0 * PI * shear_modulus * (1.0 - nu)),
            log_factor: -(3.0 - 4.0 * nu),
        }
    }

    /// `[P11, P12, P22]` as [`kelvin_radial`].
    pub fn eval(&self, rays: RayIntegrals, e: [f64; 2]) -> [f64; 3] {
        let (c, diag) = (self.c, self.log_factor * rays.rho_ln_rho);
        [
            c * (diag + e[0] * e[0] * rays.rho),
            c * e[0] * e[1] * rays.rho,
            c * (diag + e[1] * e[1] * rays.rho),
        ]
    }
}

/// The weight `w` of a domain integral `∫_Ω U*_ij w dΩ` (one column of Eq. 19).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Weight {
    /// A polynomial column: `w = 1` or `w = y_k`.
    Polynomial(Column),
    /// The RBF column `w = φ(|y − centre|; support)` of Eq. 18 (lengths in m).
    Rbf {
        /// The application point `y_A`.
        centre: [f64; 2],
        /// The support `d_A > 0`.
        support: f64,
    },
}

/// Quadrature settings of the reference rectangle driver.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RimOptions {
    /// Gauss panels per edge (distributed over the sub-intervals between break points by length).
    pub n_panels: usize,
    /// Gauss–Legendre points per boundary panel.
    pub n_gauss_edge: usize,
    /// Gauss–Legendre points per ray piece of the RBF column ([`RayQuadrature`]).
    pub n_gauss_ray: usize,
}

impl Default for RimOptions {
    /// 16 panels of 16 points per edge, 8 points per ray piece: about 1e-6 relative accuracy
    /// for the reference cases of SPEC.md §1.2.
    fn default() -> RimOptions {
        RimOptions {
            n_panels: 16,
            n_gauss_edge: 16,
            n_gauss_ray: 8,
        }
    }
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// The four edges of an axis-aligned rectangle, counter-clockwise: (start, end, outward normal).
fn rectangle_edges(min: [f64; 2], max: [f64; 2]) -> [([f64; 2], [f64; 2], [f64; 2]); 4] {
    [
        ([min[0], min[1]], [max[0], min[1]], [0.0, -1.0]),
        ([max[0], min[1]], [max[0], max[1]], [1.0, 0.0]),
        ([max[0], max[1]], [min[0], max[1]], [0.0, 1.0]),
        ([min[0], max[1]], [min[0], min[1]], [-1.0, 0.0]),
    ]
}

/// Generic RIM boundary integral over an axis-aligned rectangle `[min, max]`:
///
/// `∫_Γ (1/r)(∂r/∂n) F(e, r) dΓ(y)`, `r = |y − x|`, `e = (y − x)/r`,
///
/// where `radial(e, r)` returns the radial integrals `F = ∫_0^r ρ f(x + ρe) dρ` of `N` integrands
/// (so the result is `∫_Ω f dΩ` for each). `x` must lie in the closed rectangle. Edges whose line
/// passes through `x` are skipped (`∂r/∂n = 0` on them). Each edge is integrated with composite
/// Gauss–Legendre (`options.n_panels`, `options.n_gauss_edge`), split at the foot of the
/// perpendicular from `x`, at geometrically spaced points around it (for sources close to an edge),
/// and at every point of `break_points` that lies on the edge (where `F` is not smooth).
pub fn rim_boundary_integral_rectangle<const N: usize>(
    x: [f64; 2],
    min: [f64; 2],
    max: [f64; 2],
    break_points: &[[f64; 2]],
    options: &RimOptions,
    mut radial: impl FnMut([f64; 2], f64) -> [f64; N],
) -> [f64; N] {
    let (xi, wi) = gauss_legendre(options.n_gauss_edge.max(1));
    let size = (max[0] - min[0]).hypot(max[1] - min[1]);
    let tol = 1e-12 * size;
    debug_assert!(
        (0..2).all(|k| x[k] >= min[k] - tol && x[k] <= max[k] + tol),
        "rim_boundary_integral_rectangle: source {x:?} outside [{min:?}, {max:?}]"
    );
    let mut total = [0.0; N];
    for (a, b, n) in rectangle_edges(min, max) {
        let h = dot(sub(a, x), n); // distance of x from the edge line (≥ 0 inside)
        if h.abs() <= tol {
            continue;
        }
        let ab = sub(b, a);
        let len = ab[0].hypot(ab[1]);
        let tangent = [ab[0] / len, ab[1] / len];
        // Edge parameters (arc length from a) of the break points.
        let mut cuts = vec![0.0, len];
        let foot = dot(sub(x, a), tangent);
        let mut step = h;
        while step < 2.0 * len {
            cuts.push(foot - step);
            cuts.push(foot + step);
            step *= 2.0;
        }
        cuts.push(foot);
        for &q in break_points {
            if dot(sub(q, a), n).abs() <= tol {
                cuts.push(dot(sub(q, a), tangent));
            }
        }
        cuts.retain(|&s| (0.0..=len).contains(&s));
        cuts.sort_by(f64::total_cmp);
        cuts.dedup_by(|s, t| (*s - *t).abs() <= tol);
        for pair in cuts.windows(2) {
            let (s0, s1) = (pair[0], pair[1]);
            let n_sub = ((options.n_panels as f64) * (s1 - s0) / len).ceil().max(1.0) as usize;
            let ds = (s1 - s0) / n_sub as f64;
            for k in 0..n_sub {
                let c0 = s0 + k as f64 * ds;
                for (&t, &w) in xi.iter().zip(&wi) {
                    let s = c0 + 0.5 * ds * (1.0 + t);
                    let d = [a[0] + s * tangent[0] - x[0], a[1] + s * tangent[1] - x[1]];
                    let r = d[0].hypot(d[1]);
                    if r <= tol {
                        continue;
                    }
                    let e = [d[0] / r, d[1] / r];
                    let factor = dot(e, n) / r * 0.5 * ds * w;
                    let f = radial(e, r);
                    for (acc, fi) in total.iter_mut().zip(f) {
                        *acc += factor * fi;
                    }
                }
            }
        }
    }
    total
}

/// Points of the rectangle's boundary where the RIM integrand of the RBF column is not smooth:
/// where the boundary crosses the support circle, where the rays from `x` tangent to the circle
/// (if `x` is outside it) meet the boundary, and where the ray through the centre meets it.
fn rbf_break_points(x: [f64; 2], min: [f64; 2], max: [f64; 2], centre: [f64; 2], d: f64) -> Vec<[f64; 2]> {
    let mut points = Vec::new();
    let pc = sub(centre, x);
    let dist = pc[0].hypot(pc[1]);
    let mut directions = Vec::new();
    if dist > 0.0 {
        let u = [pc[0] / dist, pc[1] / dist];
        directions.push(u);
        if dist > d {
            let alpha = (d / dist).asin();
            for s in [-1.0, 1.0] {
                let (sn, cs) = (s * alpha).sin_cos();
                directions.push([cs * u[0] - sn * u[1], sn * u[0] + cs * u[1]]);
            }
        }
    }
    for (a, b, _) in rectangle_edges(min, max) {
        let ab = sub(b, a);
        // Edge ∩ circle: |a + t ab − centre|² = d².
        let q = sub(a, centre);
        let (qa, qb, qc) = (dot(ab, ab), 2.0 * dot(q, ab), dot(q, q) - d * d);
        let disc = qb * qb - 4.0 * qa * qc;
        if disc > 0.0 {
            for s in [-1.0, 1.0] {
                let t = (-qb + s * disc.sqrt()) / (2.0 * qa);
                if (0.0..=1.0).contains(&t) {
                    points.push([a[0] + t * ab[0], a[1] + t * ab[1]]);
                }
            }
        }
        // Edge ∩ rays x + s e, s > 0.
        for &e in &directions {
            let denom = cross(ab, e);
            if denom.abs() <= f64::EPSILON * dot(ab, ab).sqrt() {
                continue;
            }
            let xa = sub(x, a);
            let t = cross(xa, e) / denom;
            let s = cross(xa, ab) / denom;
            if s > 0.0 && (0.0..=1.0).contains(&t) {
                points.push([a[0] + t * ab[0], a[1] + t * ab[1]]);
            }
        }
    }
    points
}

/// Reference RIM driver: `I_ij = ∫_Ω U*_ij(x, y) w(y) dΩ(y)` over the axis-aligned rectangle
/// `Ω = [min, max]` as the boundary integral `∫_Γ (1/r)(∂r/∂n) P_ij dΓ` of Eq. 19, with the
/// plane-strain Kelvin kernel of Eq. 16 (no reference length) and the weight `w` of Eq. 17.
///
/// Returns `[I11, I12, I22]` in m²/Pa times the unit of `w`. `x` the source point (m) inside the
/// rectangle or on its boundary; `shear_modulus` G (Pa), `nu` the Poisson ratio (ν̄ for plane stress).
pub fn rim_integral_rectangle(
    x: [f64; 2],
    min: [f64; 2],
    max: [f64; 2],
    weight: Weight,
    shear_modulus: f64,
    nu: f64,
    options: &RimOptions,
) -> [f64; 3] {
    match weight {
        Weight::Polynomial(column) => rim_boundary_integral_rectangle(x, min, max, &[], options, |e, r| {
            kelvin_radial(ray_polynomial(x, e, r, column), e, shear_modulus, nu)
        }),
        Weight::Rbf { centre, support } => {
            let rule = RayQuadrature::new(options.n_gauss_ray);
            let breaks = rbf_break_points(x, min, max, centre, support);
            rim_boundary_integral_rectangle(x, min, max, &breaks, options, |e, r| {
                kelvin_radial(rule.rbf(x, e, r, centre, support), e, shear_modulus, nu)
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place.
    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    /// [`ln_block`] against libm's `ln` (correctly rounded to well within
    /// an ulp) over 2·10⁵ points from 1e-12 to 1e8 (the lengths a ray
    /// takes, in m, and far beyond), around 1 (where `ln x` is small and a
    /// relative error shows most), around √2 and ½√2 (where the mantissa
    /// switches) and at powers of two. 2 ulp: the series' truncation is
    /// far below an ulp; the division for s, the sum and `k ln 2` each
    /// round once.
    #[test]
    fn block_logarithm_is_within_two_ulp() {
        let mut xs: Vec<f64> = (0..200_000)
            .map(|i| 1e-12 * 1e20f64.powf(i as f64 / 200_000.0))
            .collect();
        for c in [1.0, std::f64::consts::SQRT_2, std::f64::consts::FRAC_1_SQRT_2] {
            xs.extend((1..2000).flat_map(|i| [c * (1.0 + i as f64 * 1e-7), c * (1.0 - i as f64 * 1e-7)]));
        }
        xs.extend((-40..40).map(|k| 2f64.powi(k)));
        let mut worst = 0;
        for chunk in xs.chunks(BLOCK) {
            let mut x = [1.0; BLOCK];
            x[..chunk.len()].copy_from_slice(chunk);
            let y = ln_block(&x);
            for k in 0..chunk.len() {
                worst = worst.max(ulps(y[k], x[k].ln()));
            }
        }
        println!("ln_block: {worst} ulp at most");
        assert!(worst <= 2, "{worst} ulp");
    }

    /// A ray: source x, unit direction e, length r.
    type Ray = ([f64; 2], [f64; 2], f64);

    /// Rays from sources inside a rectangle, on its edge and at its corner
    /// toward a grid of RBF centres, for the batch tests: every kind of
    /// piece occurs (from the source, toward the start and the end), and
    /// misses, rays ending inside a support and sources on a support circle
    /// (the centre (1, 0.9) at d = 0.5 from the source (1.5, 0.9)).
    fn batch_rays() -> (Vec<Ray>, Vec<[f64; 2]>, f64) {
        let d = 0.5;
        let centres: Vec<[f64; 2]> = (0..9)
            .flat_map(|i| (0..5).map(move |j| [0.25 * i as f64, 0.225 * j as f64]))
            .collect();
        let mut rays = Vec::new();
        for x in [[1.5, 0.9], [0.0, 0.45], [2.0, 0.0], [0.7, 0.3]] {
            for t in 0..23 {
                let angle = 0.273 * t as f64;
                for r in [0.05, 0.6, 3.0] {
                    rays.push((x, [angle.cos(), angle.sin()], r));
                }
            }
        }
        (rays, centres, d)
    }

    /// A batch of centres along one ray gives each centre the bits of its
    /// own [`RayQuadrature::rbf`], on every kind of piece (`batch_rays`),
    /// for the inertia matrix's 8 points per piece and for 10 (two blocks
    /// of the table, the second padded). The counts check that the rays
    /// meet supports in each way.
    #[test]
    fn a_batch_of_centres_gives_the_bits_of_one_ray_each() {
        let (rays, centres, d) = batch_rays();
        let (mut hits, mut misses, mut from_source) = (0, 0, 0);
        for n_gauss in [8, 10] {
            let q = RayQuadrature::new(n_gauss);
            let (mut batch, mut out) = (RayBatch::default(), Vec::new());
            for &(x, e, r) in &rays {
                q.rbf_many(x, e, r, centres.iter().copied(), d, &mut batch, &mut out);
                assert_eq!(out.len(), centres.len());
                for (c, got) in centres.iter().zip(&out) {
                    let want = q.rbf(x, e, r, *c, d);
                    assert_eq!(
                        got.rho.to_bits(),
                        want.rho.to_bits(),
                        "x {x:?} e {e:?} r {r} centre {c:?}"
                    );
                    assert_eq!(got.rho_ln_rho.to_bits(), want.rho_ln_rho.to_bits());
                    match support_chord(x, e, r, *c, d) {
                        None => misses += 1,
                        Some((lo, _, _)) => {
                            hits += 1;
                            from_source += usize::from(lo == 0.0);
                        }
                    }
                }
            }
        }
        assert!(
            hits > 1000 && misses > 1000 && from_source > 100,
            "{hits} {misses} {from_source}"
        );
    }

    /// The AVX2 lanes of a batch and the portable ones give the same bits,
    /// in every grading and from the source, on full and partial chunks.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn both_builds_of_a_batch_give_the_same_bits() {
        if !crate::cpu::has_avx2_fma() {
            return;
        }
        let q = RayQuadrature::new(8);
        let (rays, centres, d) = batch_rays();
        let mut batch = RayBatch::default();
        let mut compared = 0;
        for &(x, e, r) in &rays {
            q.rbf_many(x, e, r, centres.iter().copied(), d, &mut batch, &mut Vec::new());
            let e_d = [e[0] / d, e[1] / d];
            for (list, table, source) in [
                (&batch.toward_start, &q.toward_start, false),
                (&batch.toward_end, &q.toward_end, false),
                (&batch.from_source, &q.toward_start, true),
            ] {
                for chunk in list.chunks(BLOCK) {
                    // SAFETY: the CPU has the features (checked above)
                    let fast = unsafe { piece_lanes_avx2(e_d, chunk, table, source) };
                    let plain = piece_lanes(e_d, chunk, table, source);
                    for (f, p) in fast.iter().zip(&plain).take(chunk.len()) {
                        assert_eq!(f.rho.to_bits(), p.rho.to_bits());
                        assert_eq!(f.rho_ln_rho.to_bits(), p.rho_ln_rho.to_bits());
                        compared += 1;
                    }
                }
            }
        }
        assert!(compared > 1000, "{compared}");
    }

    /// The AVX2 build of a ray piece and the default one give the same
    /// bits (their doc): pieces from the source point and away from it, in
    /// both gradings, on rays through and past an RBF's centre.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn both_builds_of_a_ray_piece_give_the_same_bits() {
        if !crate::cpu::has_avx2_fma() {
            return;
        }
        let q = RayQuadrature::new(10);
        let mut pieces = 0;
        for (x, x_a) in [
            ([0.3, 0.2], [1.0, 0.7]),
            ([2.0, 1.0], [2.1, 0.9]),
            ([3.5, 0.1], [0.5, 1.9]),
        ] {
            for t in 0..7 {
                let angle = 0.9 * t as f64;
                let ray = ScaledRay::new(x, [angle.cos(), angle.sin()], x_a, 1.3);
                for (a, b, grading) in [
                    (0.0, 0.8, Grading::TowardStart),
                    (0.2, 1.1, Grading::TowardStart),
                    (0.4, 1.7, Grading::TowardEnd),
                ] {
                    // SAFETY: the CPU has the features (checked above)
                    let fast = unsafe { q.scaled_piece_avx2(&ray, a, b, grading) };
                    let plain = q.scaled_piece_on(&ray, a, b, grading);
                    assert_eq!(fast.rho.to_bits(), plain.rho.to_bits());
                    assert_eq!(fast.rho_ln_rho.to_bits(), plain.rho_ln_rho.to_bits());
                    pieces += 1;
                }
            }
        }
        assert_eq!(pieces, 63);
    }

    const MIN: [f64; 2] = [0.0, 0.0];
    const MAX: [f64; 2] = [4.0, 2.0];
    const G: f64 = 1.0;
    const NU: f64 = 0.3;

    /// Reference values of SPEC.md §1.2 (Ω = [0,4]×[0,2], plane strain, G = 1, ν = 0.3):
    /// (x, y_A, d, [I11, I12, I22]).
    type RbfCase = ([f64; 2], [f64; 2], f64, [f64; 3]);
    const RBF_TABLE: [RbfCase; 4] = [
        ([1.0, 0.7], [1.5, 1.0], 1.2, [7.497847e-2, 9.507690e-3, 6.481169e-2]),
        ([2.0, 0.0], [1.5, 1.0], 1.2, [3.102184e-3, -1.633618e-2, 2.761405e-2]),
        ([0.0, 0.0], [0.6, 0.4], 1.0, [3.526973e-2, 1.173708e-2, 2.836291e-2]),
        ([1.0, 0.7], [3.8, 0.1], 1.0, [-1.342145e-2, -2.481615e-3, -2.894434e-2]),
    ];
    /// SPEC.md §1.2: ∫U* dΩ and ∫U* y1 dΩ at x = (1, 0.7).
    const X_POLY: [f64; 2] = [1.0, 0.7];
    const CONSTANT_REF: [f64; 3] = [1.611344e-1, 2.707704e-2, -1.334300e-2];
    const LINEAR1_REF: [f64; 3] = [-6.801579e-2, 9.337374e-2, -6.165356e-1];

    /// High-accuracy settings for the reference comparisons.
    const FINE: RimOptions = RimOptions {
        n_panels: 48,
        n_gauss_edge: 24,
        n_gauss_ray: 32,
    };

    /// Relative error measured against the largest component (I12 can be small).
    fn rel_err(a: [f64; 3], b: [f64; 3]) -> f64 {
        let scale = b.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        a.iter().zip(&b).fold(0.0_f64, |m, (p, q)| m.max((p - q).abs())) / scale
    }

    fn fmt3(v: [f64; 3], prec: usize) -> String {
        format!("[{:.p$e}, {:.p$e}, {:.p$e}]", v[0], v[1], v[2], p = prec)
    }

    /// Component-wise relative error.
    fn rel_err_componentwise(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|i| ((a[i] - b[i]) / b[i]).abs())
    }

    /// The plane-strain Kelvin kernel of Eq. 16, evaluated directly: [U11, U12, U22].
    fn kelvin_u(x: [f64; 2], y: [f64; 2]) -> [f64; 3] {
        let d = sub(y, x);
        let r = d[0].hypot(d[1]);
        let (r1, r2) = (d[0] / r, d[1] / r);
        let c = 1.0 / (8.0 * PI * G * (1.0 - NU));
        let l = (3.0 - 4.0 * NU) * (1.0 / r).ln();
        [c * (l + r1 * r1), c * r1 * r2, c * (l + r2 * r2)]
    }

    /// Composite Gauss–Legendre of `f` on [a, b] with `n_panels` panels.
    fn composite(a: f64, b: f64, n_panels: usize, rule: &(Vec<f64>, Vec<f64>), mut f: impl FnMut(f64) -> f64) -> f64 {
        let h = (b - a) / n_panels as f64;
        let mut s = 0.0;
        for k in 0..n_panels {
            let c = a + (k as f64 + 0.5) * h;
            for (t, w) in rule.0.iter().zip(&rule.1) {
                s += 0.5 * h * w * f(c + 0.5 * h * t);
            }
        }
        s
    }

    /// Exit distance of the ray x + ρe from the rectangle (0 if it leaves at once).
    fn exit_distance(x: [f64; 2], e: [f64; 2]) -> f64 {
        let mut t = f64::INFINITY;
        for k in 0..2 {
            if e[k] > 1e-15 {
                t = t.min((MAX[k] - x[k]) / e[k]);
            } else if e[k] < -1e-15 {
                t = t.min((MIN[k] - x[k]) / e[k]);
            }
        }
        t.max(0.0)
    }

    /// Independent check: direct 2D domain quadrature in polar coordinates centred at x,
    /// `∫_θ ∫_0^{R(θ)} f(x + ρe) ρ dρ dθ`, with the kernel evaluated directly (not through the
    /// ray integrals). Angles are split at the corner directions (and, with a support circle, at
    /// the tangent directions, the direction of the centre and the directions to the points where
    /// the circle crosses the boundary); radii at the circle crossings and the closest approach to
    /// the centre; each radial piece is graded geometrically towards both ends (no substitution).
    fn direct_polar(x: [f64; 2], circle: Option<([f64; 2], f64)>, f: impl Fn([f64; 2]) -> [f64; 3]) -> [f64; 3] {
        let rule = gauss_legendre(20);
        let mut angles: Vec<f64> = [[MIN[0], MIN[1]], [MAX[0], MIN[1]], [MAX[0], MAX[1]], [MIN[0], MAX[1]]]
            .iter()
            .map(|&c| sub(c, x))
            .filter(|d| d[0].hypot(d[1]) > 1e-12)
            .map(|d| d[1].atan2(d[0]))
            .collect();
        if let Some((c, d)) = circle {
            for q in rbf_break_points(x, MIN, MAX, c, d) {
                let v = sub(q, x);
                if v[0].hypot(v[1]) > 1e-12 {
                    angles.push(v[1].atan2(v[0]));
                }
            }
        }
        angles.sort_by(f64::total_cmp);
        angles.dedup_by(|a, b| (*a - *b).abs() < 1e-13);
        let first = angles[0];
        angles.push(first + 2.0 * PI);
        let mut total = [0.0; 3];
        for pair in angles.windows(2) {
            let sector = composite3(pair[0], pair[1], 4, &rule, |theta| {
                let e = [theta.cos(), theta.sin()];
                let big_r = exit_distance(x, e);
                if big_r <= 1e-14 {
                    return [0.0; 3];
                }
                let mut cuts = vec![0.0, big_r];
                if let Some((c, d)) = circle {
                    let p = sub(x, c);
                    let pe = dot(p, e);
                    let disc = pe * pe - (dot(p, p) - d * d);
                    cuts.push(-pe);
                    if disc > 0.0 {
                        cuts.push(-pe - disc.sqrt());
                        cuts.push(-pe + disc.sqrt());
                    }
                }
                cuts.retain(|&s| (0.0..=big_r).contains(&s));
                cuts.sort_by(f64::total_cmp);
                cuts.dedup();
                let radial = |rho: f64| f([x[0] + rho * e[0], x[1] + rho * e[1]]).map(|v| rho * v);
                let mut s = [0.0; 3];
                // Every radial piece is graded geometrically towards both ends: towards the
                // ln-singular end ρ = 0 and towards ρ*, near which R(ρ) has its branch points ρ* ± ih.
                for w in cuts.windows(2) {
                    let (a, b) = (w[0], w[1]);
                    let half = 0.5 * (b - a);
                    let mut step = half;
                    for _ in 0..16 {
                        add3(&mut s, composite3(a + 0.25 * step, a + step, 1, &rule, radial));
                        add3(&mut s, composite3(b - step, b - 0.25 * step, 1, &rule, radial));
                        step *= 0.25;
                    }
                    add3(&mut s, composite3(a, a + step, 1, &rule, radial));
                    add3(&mut s, composite3(b - step, b, 1, &rule, radial));
                }
                s
            });
            add3(&mut total, sector);
        }
        total
    }

    fn add3(acc: &mut [f64; 3], v: [f64; 3]) {
        for (a, b) in acc.iter_mut().zip(v) {
            *a += b;
        }
    }

    /// Composite Gauss–Legendre of a 3-vector integrand on [a, b] with `n_panels` panels.
    fn composite3(
        a: f64,
        b: f64,
        n_panels: usize,
        rule: &(Vec<f64>, Vec<f64>),
        mut f: impl FnMut(f64) -> [f64; 3],
    ) -> [f64; 3] {
        let h = (b - a) / n_panels as f64;
        let mut s = [0.0; 3];
        for k in 0..n_panels {
            let c = a + (k as f64 + 0.5) * h;
            for (t, w) in rule.0.iter().zip(&rule.1) {
                add3(&mut s, f(c + 0.5 * h * t).map(|v| 0.5 * h * w * v));
            }
        }
        s
    }

    fn direct_rbf(x: [f64; 2], c: [f64; 2], d: f64) -> [f64; 3] {
        direct_polar(x, Some((c, d)), |y| {
            let phi = spline_rbf(sub(y, c)[0].hypot(sub(y, c)[1]), d);
            kelvin_u(x, y).map(|u| u * phi)
        })
    }

    /// Analytic `∫_Ω U*_ij dΩ` over the rectangle, from the sub-rectangles with a corner at x:
    /// on `[0,a]×[0,b]`, `∫∫ ln(s²+t²) = ab ln(a²+b²) − 3ab + a² atan(b/a) + b² atan(a/b)`,
    /// `∫∫ s²/(s²+t²) = a²/2 atan(b/a) + ab/2 − b²/2 atan(a/b)`,
    /// `∫∫ st/(s²+t²) = [(a²+b²) ln(a²+b²) − a² ln a² − b² ln b²]/4`.
    fn analytic_constant_column(x: [f64; 2], min: [f64; 2], max: [f64; 2]) -> [f64; 3] {
        let c = 1.0 / (8.0 * PI * G * (1.0 - NU));
        let mut out = [0.0; 3];
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                let a: f64 = if sx > 0.0 { max[0] - x[0] } else { x[0] - min[0] };
                let b: f64 = if sy > 0.0 { max[1] - x[1] } else { x[1] - min[1] };
                if a <= 0.0 || b <= 0.0 {
                    continue;
                }
                let (a2, b2) = (a * a, b * b);
                let ln_int = a * b * (a2 + b2).ln() - 3.0 * a * b + a2 * (b / a).atan() + b2 * (a / b).atan();
                let j = 0.5 * a2 * (b / a).atan() + 0.5 * a * b - 0.5 * b2 * (a / b).atan();
                let k = 0.25 * ((a2 + b2) * (a2 + b2).ln() - a2 * a2.ln() - b2 * b2.ln());
                let diag = -(3.0 - 4.0 * NU) * 0.5 * ln_int;
                out[0] += c * (diag + j);
                out[1] += c * sx * sy * k;
                out[2] += c * (diag + a * b - j);
            }
        }
        out
    }

    #[test]
    fn gauss_legendre_is_exact_to_degree_2n_minus_1() {
        for n in 1..=40 {
            let (x, w) = gauss_legendre(n);
            for k in 0..2 * n {
                let q: f64 = x.iter().zip(&w).map(|(xi, wi)| wi * xi.powi(k as i32)).sum();
                let exact = if k % 2 == 0 { 2.0 / (k as f64 + 1.0) } else { 0.0 };
                assert!((q - exact).abs() < 1e-13, "n = {n}, k = {k}: {q} vs {exact}");
            }
            assert!(x.windows(2).all(|p| p[0] < p[1]), "nodes of n = {n} not increasing");
        }
    }

    #[test]
    fn spline_rbf_values_and_c2_contact_at_support() {
        let d = 1.7;
        assert_eq!(spline_rbf(0.0, d), 1.0);
        assert_eq!(spline_rbf(d, d), 0.0);
        assert_eq!(spline_rbf(2.0 * d, d), 0.0);
        // s = 1/2: 1 − 6/4 + 8/8 − 3/16 = 5/16.
        assert!((spline_rbf(0.5 * d, d) - 5.0 / 16.0).abs() < 1e-15);
        // φ(d − h) = O(h³): φ(1 − ε) = 4ε³ − 3ε⁴ in s.
        let eps = 1e-3;
        let v = spline_rbf((1.0 - eps) * d, d);
        assert!((v - (4.0 * eps.powi(3) - 3.0 * eps.powi(4))).abs() < 1e-15, "{v}");
    }

    #[test]
    fn ray_polynomial_matches_numerical_radial_integrals() {
        let rule = gauss_legendre(20);
        let x = [0.3, -1.1];
        for &(theta, r) in &[(0.4, 2.5), (2.9, 0.3), (-1.3, 1.0), (4.0, 7.0)] {
            let e = [f64::cos(theta), f64::sin(theta)];
            for column in [Column::Constant, Column::Linear(0), Column::Linear(1)] {
                let w = |rho: f64| match column {
                    Column::Constant => 1.0,
                    Column::Linear(k) => x[k] + rho * e[k],
                };
                // Geometric grading towards ρ = 0 for the ρ ln ρ integrand.
                let (mut a, mut b) = (0.0, 0.0);
                let mut hi = r;
                for _ in 0..30 {
                    a += composite(0.3 * hi, hi, 1, &rule, |p| p * p.ln() * w(p));
                    b += composite(0.3 * hi, hi, 1, &rule, |p| p * w(p));
                    hi *= 0.3;
                }
                let got = ray_polynomial(x, e, r, column);
                assert!(
                    (got.rho_ln_rho - a).abs() < 1e-12 * (1.0 + a.abs()),
                    "{column:?}: {got:?} vs {a}"
                );
                assert!(
                    (got.rho - b).abs() < 1e-12 * (1.0 + b.abs()),
                    "{column:?}: {got:?} vs {b}"
                );
            }
        }
        assert_eq!(ray_polynomial(x, [1.0, 0.0], 0.0, Column::Constant), RayIntegrals::ZERO);
    }

    /// Reference ray integral of the RBF column: composite Gauss with many panels on the clipped
    /// chord, graded towards ρ = 0.
    fn ray_rbf_reference(x: [f64; 2], e: [f64; 2], r: f64, c: [f64; 2], d: f64) -> RayIntegrals {
        let rule = gauss_legendre(20);
        let f = |p: f64| {
            let q = sub([x[0] + p * e[0], x[1] + p * e[1]], c);
            p * spline_rbf(q[0].hypot(q[1]), d)
        };
        let mut cuts = vec![0.0, r];
        let pcx = sub(x, c);
        let pe = dot(pcx, e);
        let disc = pe * pe - (dot(pcx, pcx) - d * d);
        cuts.push(-pe);
        if disc > 0.0 {
            cuts.push(-pe - disc.sqrt());
            cuts.push(-pe + disc.sqrt());
        }
        cuts.retain(|&s| (0.0..=r).contains(&s));
        cuts.sort_by(f64::total_cmp);
        let (mut a, mut b) = (0.0, 0.0);
        let mut hi = cuts[1];
        for _ in 0..30 {
            a += composite(0.3 * hi, hi, 1, &rule, |p| f(p) * p.ln());
            b += composite(0.3 * hi, hi, 1, &rule, f);
            hi *= 0.3;
        }
        for w in cuts[1..].windows(2) {
            a += composite(w[0], w[1], 8, &rule, |p| f(p) * p.ln());
            b += composite(w[0], w[1], 8, &rule, f);
        }
        RayIntegrals { rho_ln_rho: a, rho: b }
    }

    #[test]
    fn ray_rbf_matches_reference_on_typical_rays() {
        let c = [1.5, 1.0];
        let d = 1.2;
        // Source inside the support, outside, ray through the centre, ray ending inside the support,
        // source on the support circle, source at the centre.
        let cases: [([f64; 2], f64, f64); 8] = [
            ([1.0, 0.7], 0.3, 3.0),
            ([1.0, 0.7], 2.2, 1.0),
            ([1.0, 0.7], (0.3_f64).atan2(0.5), 2.0),
            ([-1.0, -0.5], 0.55, 6.0),
            ([-1.0, -0.5], 0.55, 2.5),
            ([2.0, 0.0], 1.9, 2.0),
            ([2.7, 1.0], PI - 0.2, 3.0),
            ([1.5, 1.0], 1.0, 2.0),
        ];
        // The ρ = b u² piece turns ρ ln ρ into u³ ln u: Gauss–Legendre converges like n⁻⁸ there
        // (observed worst: 4.0e-6, 5.9e-9, 2.5e-10 for n = 8, 16, 24).
        for (n, tol) in [(8, 1e-5), (16, 1e-8), (24, 1e-9)] {
            let rule = RayQuadrature::new(n);
            let mut worst = 0.0_f64;
            for (x, theta, r) in cases {
                let e = [theta.cos(), theta.sin()];
                let got = rule.rbf(x, e, r, c, d);
                let want = ray_rbf_reference(x, e, r, c, d);
                let scale = want.rho.abs().max(want.rho_ln_rho.abs());
                let err = (got.rho - want.rho).abs().max((got.rho_ln_rho - want.rho_ln_rho).abs()) / scale;
                assert!(err < tol, "n = {n}, {x:?}, θ = {theta}: {got:?} vs {want:?}");
                worst = worst.max(err);
            }
            eprintln!("ray_rbf with {n} points per piece: worst rel. err {worst:.2e}");
        }
        let rule = RayQuadrature::new(16);
        // A ray that misses the support, and one that stops before it.
        assert_eq!(rule.rbf([-1.0, -0.5], [-1.0, 0.0], 5.0, c, d), RayIntegrals::ZERO);
        assert_eq!(rule.rbf([-1.0, -0.5], [0.91, 0.41], 0.5, c, d), RayIntegrals::ZERO);
        assert_eq!(
            ray_rbf([1.0, 0.7], [1.0, 0.0], 2.0, c, d, 16),
            rule.rbf([1.0, 0.7], [1.0, 0.0], 2.0, c, d)
        );
    }

    #[test]
    fn kelvin_radial_equals_line_integral_of_the_kernel() {
        let x = [1.0, 0.7];
        let theta = 0.8_f64;
        let e = [theta.cos(), theta.sin()];
        let r = 1.4;
        let rule = gauss_legendre(20);
        let want: [f64; 3] = [0, 1, 2].map(|i| {
            let mut hi = r;
            let mut s = 0.0;
            for _ in 0..30 {
                s += composite(0.3 * hi, hi, 1, &rule, |p| {
                    p * (x[0] + p * e[0]) * kelvin_u(x, [x[0] + p * e[0], x[1] + p * e[1]])[i]
                });
                hi *= 0.3;
            }
            s
        });
        let got = kelvin_radial(ray_polynomial(x, e, r, Column::Linear(0)), e, G, NU);
        assert!(rel_err(got, want) < 1e-12, "{got:?} vs {want:?}");
    }

    /// The rectangles and source points of the exactness tests: SPEC's Ω with interior, boundary,
    /// corner and near-boundary sources, and a shifted rectangle away from the origin.
    const EXACTNESS_CASES: [([f64; 2], [f64; 2], [f64; 2]); 9] = [
        (MIN, MAX, [1.0, 0.7]),
        (MIN, MAX, [2.0, 0.0]),
        (MIN, MAX, [0.0, 0.0]),
        (MIN, MAX, [4.0, 2.0]),
        (MIN, MAX, [3.99, 1.0]),
        (MIN, MAX, [0.0, 1.3]),
        (MIN, MAX, [0.05, 1.0]),
        ([-3.0, 1.5], [-0.5, 2.25], [-1.2, 1.6]),
        ([-3.0, 1.5], [-0.5, 2.25], [-3.0, 2.0]),
    ];

    #[test]
    fn rim_area_of_rectangle_is_exact() {
        // f = 1: F = ∫_0^r ρ dρ = r²/2, and ∫_Γ (1/r)(∂r/∂n) r²/2 dΓ = area.
        for (min, max, x) in EXACTNESS_CASES {
            let [area] =
                rim_boundary_integral_rectangle(x, min, max, &[], &RimOptions::default(), |_, r| [0.5 * r * r]);
            let want = (max[0] - min[0]) * (max[1] - min[1]);
            assert!((area - want).abs() < 1e-13 * want, "x = {x:?}: area {area} vs {want}");
        }
    }

    #[test]
    fn rim_constant_column_equals_analytic_domain_integral() {
        // w = 1: the RIM result (closed-form ray integrals) equals the analytic ∫_Ω U* dΩ.
        for (min, max, x) in EXACTNESS_CASES {
            let weight = Weight::Polynomial(Column::Constant);
            let got = rim_integral_rectangle(x, min, max, weight, G, NU, &RimOptions::default());
            let want = analytic_constant_column(x, min, max);
            let err = rel_err(got, want);
            assert!(
                err < 1e-10,
                "x = {x:?}: RIM {got:?} vs analytic {want:?} (rel. err {err:e})"
            );
        }
        // The analytic formula itself against SPEC's ∫U* dΩ at (1, 0.7).
        let err = rel_err_componentwise(analytic_constant_column(X_POLY, MIN, MAX), CONSTANT_REF);
        assert!(err.iter().all(|&e| e < 1e-6), "analytic vs SPEC: {err:?}");
    }

    #[test]
    fn rim_matches_spec_reference_table() {
        for (x, c, d, want) in RBF_TABLE {
            let weight = Weight::Rbf { centre: c, support: d };
            let got = rim_integral_rectangle(x, MIN, MAX, weight, G, NU, &FINE);
            let err = rel_err_componentwise(got, want);
            eprintln!(
                "RBF x = {x:?}, y_A = {c:?}, d = {d}: RIM {}, rel. err {}",
                fmt3(got, 9),
                fmt3(err, 2)
            );
            assert!(err.iter().all(|&e| e < 1e-5), "x = {x:?}: {got:?} vs {want:?}");
        }
        for (column, want) in [(Column::Constant, CONSTANT_REF), (Column::Linear(0), LINEAR1_REF)] {
            let got = rim_integral_rectangle(X_POLY, MIN, MAX, Weight::Polynomial(column), G, NU, &FINE);
            let err = rel_err_componentwise(got, want);
            eprintln!("{column:?}: RIM {}, rel. err {}", fmt3(got, 9), fmt3(err, 2));
            assert!(err.iter().all(|&e| e < 1e-5), "{column:?}: {got:?} vs {want:?}");
        }
    }

    #[test]
    fn default_options_reach_3e6_on_reference_table() {
        for (x, c, d, _) in RBF_TABLE {
            let weight = Weight::Rbf { centre: c, support: d };
            let fine = rim_integral_rectangle(x, MIN, MAX, weight, G, NU, &FINE);
            let default = rim_integral_rectangle(x, MIN, MAX, weight, G, NU, &RimOptions::default());
            let err = rel_err(default, fine);
            eprintln!("default options, x = {x:?}, y_A = {c:?}: rel. err {err:.2e} vs fine");
            assert!(err < 3e-6, "x = {x:?}: {default:?} vs {fine:?}");
        }
    }

    #[test]
    fn direct_quadrature_confirms_spec_reference_table() {
        for (x, c, d, want) in RBF_TABLE {
            let direct = direct_rbf(x, c, d);
            let err = rel_err_componentwise(direct, want);
            eprintln!(
                "direct x = {x:?}, y_A = {c:?}, d = {d}: {}, rel. err {}",
                fmt3(direct, 9),
                fmt3(err, 2)
            );
            assert!(err.iter().all(|&e| e < 1e-5), "x = {x:?}: {direct:?} vs {want:?}");
            let rim = rim_integral_rectangle(x, MIN, MAX, Weight::Rbf { centre: c, support: d }, G, NU, &FINE);
            let agree = rel_err(rim, direct);
            eprintln!("    RIM vs direct: {agree:.2e}");
            assert!(agree < 1e-10, "x = {x:?}: RIM {rim:?} vs direct {direct:?}");
        }
        let constant = direct_polar(X_POLY, None, |y| kelvin_u(X_POLY, y));
        let linear1 = direct_polar(X_POLY, None, |y| kelvin_u(X_POLY, y).map(|u| u * y[0]));
        for (name, direct, want) in [("constant", constant, CONSTANT_REF), ("y1", linear1, LINEAR1_REF)] {
            let err = rel_err_componentwise(direct, want);
            eprintln!("direct {name}: {}, rel. err {}", fmt3(direct, 9), fmt3(err, 2));
            assert!(err.iter().all(|&e| e < 1e-5), "{name}: {direct:?} vs {want:?}");
        }
        assert!(rel_err(constant, analytic_constant_column(X_POLY, MIN, MAX)) < 1e-11);
    }

    #[test]
    fn rim_linear_columns_match_direct_quadrature() {
        for x in [X_POLY, [2.0, 0.0], [0.0, 0.0], [3.7, 1.2]] {
            for k in 0..2 {
                let rim = rim_integral_rectangle(
                    x,
                    MIN,
                    MAX,
                    Weight::Polynomial(Column::Linear(k)),
                    G,
                    NU,
                    &RimOptions::default(),
                );
                let direct = direct_polar(x, None, |y| kelvin_u(x, y).map(|u| u * y[k]));
                let err = rel_err(rim, direct);
                eprintln!(
                    "y{} at x = {x:?}: RIM {}, rel. err vs direct {err:.2e}",
                    k + 1,
                    fmt3(rim, 9)
                );
                assert!(err < 1e-10, "y{} at {x:?}: {rim:?} vs {direct:?}", k + 1);
            }
        }
    }

    /// SPEC.md's rule as printed: split at ρ*, `ρ = b u²` on the piece from the source point,
    /// plain Gauss–Legendre on the other pieces (no grading towards ρ*).
    fn ray_rbf_spec_rule(rule: &RayQuadrature, x: [f64; 2], e: [f64; 2], r: f64, c: [f64; 2], d: f64) -> RayIntegrals {
        let Some((lo, split, hi)) = support_chord(x, e, r, c, d) else {
            return RayIntegrals::ZERO;
        };
        let mut total = RayIntegrals::ZERO;
        for (a, b) in [(lo, split), (split, hi)] {
            if b > a {
                let grading = if a == 0.0 { Grading::TowardStart } else { Grading::Plain };
                total = total + rule.rbf_piece(x, e, c, d, a, b, grading);
            }
        }
        total
    }

    /// Plain Gauss–Legendre on the whole ray [0, r] (no clipping, no split, no substitution).
    fn ray_rbf_plain(rule: &RayQuadrature, x: [f64; 2], e: [f64; 2], r: f64, c: [f64; 2], d: f64) -> RayIntegrals {
        rule.rbf_piece(x, e, c, d, 0.0, r, Grading::Plain)
    }

    type RayRule = fn(&RayQuadrature, [f64; 2], [f64; 2], f64, [f64; 2], f64) -> RayIntegrals;

    /// For one table case and one 8-point ray rule: the relative error of the domain integral
    /// `[I11, I12, I22]` (boundary integration converged, FINE) against the converged RIM value, and
    /// the worst relative error of a ray's scalar integrals over 1604 boundary rays whose integrals
    /// exceed 1 % of the largest (grazing rays through the rim of the support are left out: their
    /// values are tiny and do not matter).
    fn rule_errors(case: usize, ray_rule: RayRule) -> (f64, f64) {
        let (x, c, d, _) = RBF_TABLE[case];
        let exact = rim_integral_rectangle(x, MIN, MAX, Weight::Rbf { centre: c, support: d }, G, NU, &FINE);
        let rule = RayQuadrature::new(8);
        let breaks = rbf_break_points(x, MIN, MAX, c, d);
        let got = rim_boundary_integral_rectangle(x, MIN, MAX, &breaks, &FINE, |e, r| {
            kelvin_radial(ray_rule(&rule, x, e, r, c, d), e, G, NU)
        });
        let fine = RayQuadrature::new(48);
        let mut rays = Vec::new();
        for (a, b, _) in rectangle_edges(MIN, MAX) {
            for k in 0..=400 {
                let t = (k as f64 + 0.5) / 401.0;
                let v = sub([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])], x);
                let r = v[0].hypot(v[1]);
                let e = [v[0] / r, v[1] / r];
                rays.push((fine.rbf(x, e, r, c, d), ray_rule(&rule, x, e, r, c, d)));
            }
        }
        let size = |q: &RayIntegrals| q.rho.abs().max(q.rho_ln_rho.abs());
        let largest = rays.iter().fold(0.0_f64, |m, (w, _)| m.max(size(w)));
        let worst = rays
            .iter()
            .filter(|(w, _)| size(w) >= 1e-2 * largest)
            .map(|(w, g)| (g.rho - w.rho).abs().max((g.rho_ln_rho - w.rho_ln_rho).abs()) / size(w))
            .fold(0.0_f64, f64::max);
        (rel_err(got, exact), worst)
    }

    #[test]
    fn eight_point_split_rule_beats_plain_gauss() {
        let rules: [(&str, RayRule); 3] = [
            ("graded split (RayQuadrature)", |q, x, e, r, c, d| q.rbf(x, e, r, c, d)),
            ("SPEC split rule", ray_rbf_spec_rule),
            ("plain Gauss on [0, r]", ray_rbf_plain),
        ];
        let mut first = [(0.0, 0.0); 3];
        for case in 0..RBF_TABLE.len() {
            for (k, (name, rule)) in rules.iter().enumerate() {
                let (domain, ray) = rule_errors(case, *rule);
                eprintln!("case {case}, 8 points, {name}: domain integral {domain:.2e}, worst ray {ray:.2e}");
                if case == 0 {
                    first[k] = (domain, ray);
                }
            }
        }
        let [graded, spec, plain] = first;
        // Observed (domain / worst ray), case 0: graded 1.4e-7 / 1.6e-6, SPEC rule 7.5e-7 / 3.4e-4,
        // plain 1.0e-3 / 8.4e-3; over the four cases the plain rule is off by 4e-4 to 1.1e-2.
        assert!(graded.0 < 1e-6 && graded.1 < 1e-5, "graded rule: {graded:?}");
        assert!(spec.0 < 2e-6, "SPEC rule: {spec:?}");
        assert!(
            plain.0 > 300.0 * graded.0 && plain.1 > 300.0 * graded.1,
            "plain {plain:?} vs graded {graded:?}"
        );
        assert!(
            spec.1 > 30.0 * graded.1,
            "the SPEC rule's worst ray {spec:?} vs graded {graded:?}"
        );
    }
}
