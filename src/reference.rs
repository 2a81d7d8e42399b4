//! Independent closed-form (and semi-analytical) reference solutions that the
//! solver is validated against. Everything here is plain `std`; nothing in
//! this module calls into the rest of the crate, so a bug in the solver
//! cannot leak into its own yardstick.
//!
//! Units are SI throughout: lengths in m, forces in N, moduli and stresses
//! in Pa, density in kg/m³, areas in m², second moments in m⁴, angular
//! frequencies in rad/s. The 2D bodies have unit thickness (1 m), so an end
//! "force" `P` is really N per metre of thickness, and a stress integrated
//! over the depth gives N/m.
//!
//! Contents:
//!
//! 1. [`Cantilever`]: Timoshenko & Goodier's exact plane-elasticity solution
//!    for an end-loaded cantilever (Theory of Elasticity, 3rd ed., 1970,
//!    §21), re-derived for the solver's coordinates (support at `x = 0`,
//!    load at `x = L`).
//! 2. Clamped–free beam natural frequencies: Euler–Bernoulli
//!    ([`euler_bernoulli_cantilever_omegas`]) and Timoshenko
//!    ([`timoshenko_cantilever_omegas`]), the latter from the exact
//!    frequency equation of the Timoshenko beam, solved numerically.

use std::f64::consts::PI;

// ---------------------------------------------------------------------------
// 1. Timoshenko & Goodier end-loaded cantilever
// ---------------------------------------------------------------------------

/// In-plane idealisation of the 2D body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Plane {
    /// Plane stress: σzz = 0. The formulas use E and ν as given.
    #[default]
    Stress,
    /// Plane strain: εzz = 0. The plane-stress formulas hold with
    /// E → E/(1 − ν²) and ν → ν/(1 − ν) (the standard substitution, which
    /// follows from Hooke's law with εzz = 0; the shear modulus
    /// E/(2(1 + ν)) is unchanged by it). The unit test
    /// `displacement_field_obeys_hooke_law` checks it against the 3D Lamé
    /// law written with the original E, ν.
    Strain,
}

/// Which rigid-body motion is removed at the fixed end `x = 0`.
///
/// The elasticity solution cannot satisfy "u = v = 0 on the whole fixed
/// end"; it fixes the centroid `(0, 0)` (u = v = 0 there) and one further
/// rotation, and the choices differ by a rigid rotation `a·x` of the whole
/// beam (with `∂v/∂x = a`, `∂u/∂y = b`, `a + b = −P c²/(2 I G)`, see
/// [`Cantilever`]). The tip deflection therefore depends on the choice:
///
/// | variant | extra condition | `−uy(L, 0)` |
/// |---|---|---|
/// | [`FixedEnd::AxisSlope`] | `∂v/∂x = 0` at (0, 0) | `P L³/(3 E I)` |
/// | [`FixedEnd::VerticalElement`] | `∂u/∂y = 0` at (0, 0) | `P L³/(3 E I) + P c² L/(2 I G)` |
/// | [`FixedEnd::EndCorners`] | `u = 0` at (0, ±D/2) | `P L³/(3 E I) + (4 + 5ν) P D² L/(24 E I)` |
///
/// (c = D/2; E, ν, G are the plane-strain-adjusted values under
/// [`Plane::Strain`].)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FixedEnd {
    /// T&G §21, first choice: the axis element at the centroid of the fixed
    /// end is horizontal, `∂v/∂x(0, 0) = 0`. This is what
    /// [`Cantilever::displacement`] and [`Cantilever::tip_deflection`] use.
    #[default]
    AxisSlope,
    /// T&G §21, second choice: the vertical element at the centroid of the
    /// fixed end stays vertical, `∂u/∂y(0, 0) = 0`; the tip deflection gains
    /// the shear term `P c² L/(2 I G) = 3 P L/(4 c G)` (T&G §21).
    VerticalElement,
    /// `u = v = 0` at (0, 0) and `ux = 0` at the corners (0, ±D/2), i.e. the
    /// chord of the fixed end stays vertical. This is the form usually
    /// quoted in the FE/meshfree literature (e.g. C. E. Augarde and A. J.
    /// Deeks, "The use of Timoshenko's exact solution for a cantilever beam
    /// in adaptive analysis", Finite Elem. Anal. Des. 44 (2008) 595–601),
    /// `ux = −P y/(6EI)·[(6L − 3x) x + (2 + ν)(y² − D²/4)]`,
    /// `uy = P/(6EI)·[3ν y²(L − x) + (4 + 5ν) D² x/4 + (3L − x) x²]`,
    /// which is exactly −1 times this variant (the literature takes P with
    /// the opposite sign; checked by a unit test). For L = 48, D = 12,
    /// E = 3·10⁷, ν = 0.3, P = 1000 it gives the much-quoted tip deflection
    /// 8.900·10⁻³ m in magnitude.
    EndCorners,
}

/// Timoshenko & Goodier's cantilever of length `L`, depth `D` (unit
/// thickness), loaded at its free end by a total shear force `P` with a
/// parabolic distribution (T&G, Theory of Elasticity, 3rd ed., §21).
///
/// Coordinates (the solver's, not the book's): the fixed end is `x = 0`,
/// the loaded free end `x = L`, the axis `y = 0`, the faces `y = ±c`,
/// `c = D/2`. For `P > 0` the load acts in −y, so the tip moves down
/// (`uy(L, 0) < 0`). T&G put the load at their `x' = 0`, the support at
/// `x' = L`, with `y'` along the load; the map is `x' = L − x`, `y' = −y`,
/// `(u', v') = (−u, −v)`, under which the AxisSlope field below becomes
/// T&G's `u' = −Px'²y'/(2EI) − νPy'³/(6EI) + Py'³/(6IG) + (PL²/(2EI) −
/// Pc²/(2IG))y'`, `v' = νPx'y'²/(2EI) + Px'³/(6EI) − PL²x'/(2EI) +
/// PL³/(3EI)`. The fields below were re-derived directly in
/// these coordinates from Hooke's law (see the derivation in the source
/// comments and the unit tests, which check every step numerically).
///
/// With `I = D³/12`, `G = E/(2(1 + ν))` (E and ν replaced as in
/// [`Plane::Strain`] for plane strain):
///
/// * stresses (Pa), T&G §21 transformed:
///   `σxx = P (L − x) y / I`, `σyy = 0`, `σxy = −P (c² − y²)/(2 I)`;
/// * displacements (m):
///   `ux = P/(E I)·[(L x − x²/2) y − ν y³/6] + P y³/(6 I G) + b y`,
///   `uy = −P/(E I)·[ν (L − x) y²/2 + L x²/2 − x³/6] + a x`,
///   with `a + b = −P c²/(2 I G)` and `a` fixed by [`FixedEnd`]:
///   `a = 0` (AxisSlope), `a = −P c²/(2 I G)` (VerticalElement),
///   `a = −(4 + 5ν) P c²/(6 E I)` (EndCorners).
///
/// Sign convention of the end load: on the face `x = L` (outward normal
/// +x) the traction is `(σxx, σxy)`, so `∫ σxy dy = −P` (the applied
/// resultant, downward for `P > 0`) and `∫ σxx y dy = 0` there. At `x = 0`
/// the bending moment `∫ σxx y dy = P L` (top fibres in tension).
///
/// Units: `length`, `depth` in m; `young` in Pa; `poisson` dimensionless;
/// `load` in N per metre of thickness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cantilever {
    /// Length L, m.
    pub length: f64,
    /// Depth D, m (the body spans y ∈ [−D/2, D/2]).
    pub depth: f64,
    /// Young's modulus E, Pa.
    pub young: f64,
    /// Poisson's ratio ν.
    pub poisson: f64,
    /// Total end shear P, N (per unit thickness); acts in −y when positive.
    pub load: f64,
    /// Plane stress or plane strain.
    pub plane: Plane,
}

impl Cantilever {
    /// Second moment of area of the unit-thickness section, `I = D³/12`, m⁴.
    pub fn second_moment(&self) -> f64 {
        self.depth.powi(3) / 12.0
    }

    /// The (E, ν) that enter the plane-stress formulas: `(E, ν)` for plane
    /// stress, `(E/(1 − ν²), ν/(1 − ν))` for plane strain (T&G §21). Pa, –.
    pub fn effective_moduli(&self) -> (f64, f64) {
        let (e, nu) = (self.young, self.poisson);
        match self.plane {
            Plane::Stress => (e, nu),
            Plane::Strain => (e / (1.0 - nu * nu), nu / (1.0 - nu)),
        }
    }

    /// Shear modulus `G = E/(2(1 + ν))`, Pa (identical for plane stress and
    /// plane strain).
    pub fn shear_modulus(&self) -> f64 {
        self.young / (2.0 * (1.0 + self.poisson))
    }

    /// In-plane stresses `[σxx, σyy, σxy]` at `(x, y)`, Pa:
    /// `σxx = P (L − x) y/I`, `σyy = 0`, `σxy = −P (c² − y²)/(2I)` (T&G
    /// 3rd ed. §21, transformed to these coordinates). The same for plane
    /// stress and plane strain (the problem is statically determinate); in
    /// plane strain `σzz = ν σxx` is not returned.
    pub fn stress(&self, x: f64, y: f64) -> [f64; 3] {
        let p = self.load;
        let i = self.second_moment();
        let c = 0.5 * self.depth;
        [p * (self.length - x) * y / i, 0.0, -p * (c * c - y * y) / (2.0 * i)]
    }

    /// The rigid-rotation constants `(a, b)` = (∂v/∂x, ∂u/∂y) at (0, 0) for
    /// a fixed-end choice; `a + b = −P c²/(2 I G)` always.
    fn end_constants(&self, end: FixedEnd) -> (f64, f64) {
        let (e, nu) = self.effective_moduli();
        let p = self.load;
        let i = self.second_moment();
        let g = e / (2.0 * (1.0 + nu));
        let c = 0.5 * self.depth;
        let shear = -p * c * c / (2.0 * i * g);
        let a = match end {
            FixedEnd::AxisSlope => 0.0,
            FixedEnd::VerticalElement => shear,
            FixedEnd::EndCorners => -(4.0 + 5.0 * nu) * p * c * c / (6.0 * e * i),
        };
        (a, shear - a)
    }

    /// Displacement `[ux, uy]` at `(x, y)`, m, for the fixed-end condition
    /// `end` (see [`FixedEnd`] and the formulas on [`Cantilever`]).
    pub fn displacement_with(&self, x: f64, y: f64, end: FixedEnd) -> [f64; 2] {
        let (e, nu) = self.effective_moduli();
        let p = self.load;
        let l = self.length;
        let i = self.second_moment();
        let g = e / (2.0 * (1.0 + nu));
        let (a, b) = self.end_constants(end);
        let ux =
            p / (e * i) * ((l * x - 0.5 * x * x) * y - nu * y * y * y / 6.0) + p * y * y * y / (6.0 * i * g) + b * y;
        let uy = -p / (e * i) * (0.5 * nu * (l - x) * y * y + 0.5 * l * x * x - x * x * x / 6.0) + a * x;
        [ux, uy]
    }

    /// Displacement `[ux, uy]` at `(x, y)`, m, with T&G's clamped conditions
    /// `u = v = 0` and `∂v/∂x = 0` at the centroid (0, 0) of the fixed end
    /// ([`FixedEnd::AxisSlope`]):
    /// `ux = P/(E I)·[(L x − x²/2) y − ν y³/6] + P y³/(6 I G) − P c² y/(2 I G)`,
    /// `uy = −P/(E I)·[ν (L − x) y²/2 + L x²/2 − x³/6]`.
    pub fn displacement(&self, x: f64, y: f64) -> [f64; 2] {
        self.displacement_with(x, y, FixedEnd::AxisSlope)
    }

    /// Tip deflection `uy(L, 0)`, m, with T&G's `∂v/∂x = 0` clamp:
    /// `−P L³/(3 E I)` (T&G §21). Negative for `P > 0`.
    ///
    /// Note: the often-quoted 8.900·10⁻³ m for L = 48, D = 12, E = 3·10⁷,
    /// ν = 0.3, P = 1000 belongs to [`FixedEnd::EndCorners`]; use
    /// [`Cantilever::tip_deflection_with`] for it. This one gives 8.533·10⁻³.
    pub fn tip_deflection(&self) -> f64 {
        self.tip_deflection_with(FixedEnd::AxisSlope)
    }

    /// Tip deflection `uy(L, 0)`, m, for the fixed-end condition `end`
    /// (table on [`FixedEnd`]).
    pub fn tip_deflection_with(&self, end: FixedEnd) -> f64 {
        self.displacement_with(self.length, 0.0, end)[1]
    }

    /// Euler–Bernoulli tip deflection `−P L³/(3 E I)`, m (E adjusted for
    /// plane strain), the slender-beam limit of every [`FixedEnd`] variant.
    pub fn euler_bernoulli_tip_deflection(&self) -> f64 {
        let (e, _) = self.effective_moduli();
        -self.load * self.length.powi(3) / (3.0 * e * self.second_moment())
    }
}

// Derivation (in these coordinates) of the fields above, for the record:
// equilibrium with σyy = 0 and traction-free faces y = ±c gives
// σxy = −P(c² − y²)/(2I) from σxx = −M y / I with the sagging moment
// M(x) = −P(L − x). Hooke (plane stress):
//   ∂u/∂x = σxx/E = P(L − x)y/(EI),   ∂v/∂y = −νσxx/E,
//   ∂u/∂y + ∂v/∂x = σxy/G.
// Integrating the first two: u = P(Lx − x²/2)y/(EI) + f(y),
// v = −νP(L − x)y²/(2EI) + g(x). The third separates into
//   P(Lx − x²/2)/(EI) + g'(x) = a,  f'(y) + νPy²/(2EI) − Py²/(2IG) = b,
//   a + b = −Pc²/(2IG),
// so g = a x − P(Lx²/2 − x³/6)/(EI) + d, f = b y − νPy³/(6EI) + Py³/(6IG) + e.
// u = v = 0 at (0, 0) gives d = e = 0; the last condition fixes a.

// ---------------------------------------------------------------------------
// 2. Clamped–free beam natural frequencies
// ---------------------------------------------------------------------------

/// The first `count` roots `βₙL` of the clamped–free Euler–Bernoulli
/// frequency equation `1 + cos βL · cosh βL = 0` (e.g. R. D. Blevins,
/// Formulas for Natural Frequency and Mode Shape, 1979, Table 8-1:
/// 1.87510407, 4.69409113, 7.85475744, …; asymptotically (2n − 1)π/2).
///
/// Solved as `cos z + 1/cosh z = 0` (the same roots, bounded function),
/// which has exactly one root in each interval `((n − 1)π, nπ)`; each is
/// found by bisection to machine precision. Dimensionless.
pub fn cantilever_beta_l_roots(count: usize) -> Vec<f64> {
    let f = |z: f64| z.cos() + 1.0 / z.cosh();
    (1..=count)
        .map(|n| {
            let mut lo = (n - 1) as f64 * PI;
            let mut hi = n as f64 * PI;
            let lo_positive = f(lo) > 0.0;
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    break;
                }
                if (f(mid) > 0.0) == lo_positive {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        })
        .collect()
}

/// Natural angular frequencies (rad/s) of a clamped–free Euler–Bernoulli
/// beam: `ωₙ = (βₙL)²/L² · √(E I/(ρ A))`, with `βₙL` the roots of
/// `1 + cos βL cosh βL = 0` ([`cantilever_beta_l_roots`]; Blevins 1979,
/// Table 8-1).
///
/// Units: `young` Pa, `second_moment` m⁴, `density` kg/m³, `area` m²,
/// `length` m.
pub fn euler_bernoulli_cantilever_omegas(
    young: f64,
    second_moment: f64,
    density: f64,
    area: f64,
    length: f64,
    count: usize,
) -> Vec<f64> {
    let stiffness = (young * second_moment / (density * area)).sqrt();
    cantilever_beta_l_roots(count)
        .into_iter()
        .map(|bl| bl * bl / (length * length) * stiffness)
        .collect()
}

/// Cowper's shear coefficient of a rectangular section,
/// `κ = 10 (1 + ν)/(12 + 11 ν)` (G. R. Cowper, "The shear coefficient in
/// Timoshenko's beam theory", J. Appl. Mech. 33 (1966) 335–340).
/// Dimensionless; 5/6 at ν = 0, 0.8497 at ν = 0.3.
pub fn cowper_shear_coefficient_rectangle(nu: f64) -> f64 {
    10.0 * (1.0 + nu) / (12.0 + 11.0 * nu)
}

/// A uniform Timoshenko beam (SI: EI in N·m², κGA in N, ρA in kg/m,
/// ρI in kg·m, L in m).
#[derive(Debug, Clone, Copy)]
struct TimoshenkoBeam {
    ei: f64,
    kga: f64,
    rho_a: f64,
    rho_i: f64,
    length: f64,
}

/// `(cosh √S, sinh √S/√S)` for `S > 0`, `(cos √−S, sin √−S/√−S)` for
/// `S < 0`; both are entire in S (1 and 1 at S = 0).
fn cosh_sinhc(s: f64) -> (f64, f64) {
    if s > 0.0 {
        let a = s.sqrt();
        (a.cosh(), a.sinh() / a)
    } else if s < 0.0 {
        let b = (-s).sqrt();
        (b.cos(), b.sin() / b)
    } else {
        (1.0, 1.0)
    }
}

impl TimoshenkoBeam {
    /// Cut-off frequency `√(κGA/(ρI))`, rad/s.
    fn cutoff(&self) -> f64 {
        (self.kga / self.rho_i).sqrt()
    }

    /// The clamped–free frequency function at `omega`: `(Δ, scale)` with Δ
    /// the (dimensionless, positively rescaled) boundary determinant and
    /// `scale` the sum of the magnitudes of its three terms, so that
    /// `|Δ|/scale ∈ [0, 1]` measures how much cancellation there is
    /// (tiny at a true root). See [`timoshenko_cantilever_omegas`].
    fn frequency_function(&self, omega: f64) -> (f64, f64) {
        let w2 = omega * omega;
        let l2 = self.length * self.length;
        // r = ρω²/(κG); characteristic equation s² + p s − q = 0 for e^{λx},
        // s = λ², with p = ω²(ρI/EI + ρA/κGA), q = (ρAω²/EI)(1 − ρIω²/κGA).
        let r = self.rho_a * w2 / self.kga;
        let p = w2 * (self.rho_i / self.ei + self.rho_a / self.kga);
        let q = (self.rho_a * w2 / self.ei) * (1.0 - self.rho_i * w2 / self.kga);
        let disc = (p * p + 4.0 * q).sqrt();
        // s1 = (−p + disc)/2 without cancellation; s2 = (−p − disc)/2 < 0.
        let s1 = 2.0 * q / (p + disc) * l2;
        let s2 = -0.5 * (p + disc) * l2;
        let rr = r * l2;
        // s1 + r > 0 > s2 + r for every ω > 0 (the characteristic polynomial
        // equals −ρAω²/EI < 0 at s = −r), so these ratios never blow up.
        let p1 = s1 + rr;
        let p2 = s2 + rr;
        let mix = p1 / p2 + p2 / p1;
        let (c2, g2) = cosh_sinhc(s2);
        // Δ = 2 − mix·C₁C₂ + (s₁ + s₂)S₁S₂, divided by C₁ = cosh αL when
        // s₁ > 0 (a positive factor) so that nothing overflows.
        let (k, c1, g1) = if s1 > 0.0 {
            let a = s1.sqrt();
            (1.0 / a.cosh(), 1.0, a.tanh() / a)
        } else {
            let (c1, g1) = cosh_sinhc(s1);
            (1.0, c1, g1)
        };
        let terms = [2.0 * k, -mix * c1 * c2, (s1 + s2) * g1 * g2];
        (terms.iter().sum(), terms.iter().map(|t| t.abs()).sum())
    }

    /// Bisection of a bracket `[lo, hi]` of a sign change of Δ.
    fn refine(&self, mut lo: f64, mut hi: f64) -> f64 {
        let lo_positive = self.frequency_function(lo).0 > 0.0;
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if (self.frequency_function(mid).0 > 0.0) == lo_positive {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// Scan `(0, upper]` with step `h`, returning the accepted roots (at most
    /// `count`).
    fn scan(&self, h: f64, upper: f64, count: usize) -> Vec<f64> {
        let mut roots = Vec::with_capacity(count);
        let mut lo = 0.5 * h;
        let (d_lo, s_lo) = self.frequency_function(lo);
        let mut lo_positive = d_lo > 0.0;
        let mut lo_rel = d_lo.abs() / s_lo;
        while roots.len() < count && lo < upper {
            let hi = lo + h;
            let (d_hi, s_hi) = self.frequency_function(hi);
            let hi_positive = d_hi > 0.0;
            let hi_rel = d_hi.abs() / s_hi;
            if hi_positive != lo_positive {
                let root = self.refine(lo, hi);
                let (d, s) = self.frequency_function(root);
                let rel = d.abs() / s;
                // Guard: a genuine root leaves only rounding-level residue of
                // the cancelling terms, far below the values a step
                // away. (Δ has no poles in this formulation, so this should
                // never reject anything; it protects against NaN and
                // against rounding noise masquerading as a crossing.)
                if rel.is_finite() && rel <= 1e-8_f64.max(1e-3 * lo_rel.max(hi_rel)) {
                    roots.push(root);
                }
            }
            lo = hi;
            lo_positive = hi_positive;
            lo_rel = hi_rel;
        }
        roots
    }
}

/// Natural angular frequencies (rad/s) of a clamped–free Timoshenko beam
/// (shear deformation and rotary inertia), the first `count` in increasing
/// order.
///
/// Equations of motion (S. P. Timoshenko, Phil. Mag. 41 (1921) 744–746),
/// harmonic in time, deflection `w(x)`, section rotation `ψ(x)`:
///
/// * `κGA (w'' − ψ') + ρA ω² w = 0`,
/// * `EI ψ'' + κGA (w' − ψ) + ρI ω² ψ = 0`,
///
/// with clamped `w = ψ = 0` at `x = 0` and free `EI ψ' = 0`,
/// `κGA (w' − ψ) = 0` at `x = L` (bending moment and shear force; the
/// frequency equation for these conditions is T. C. Huang, "The effect of
/// rotatory inertia and of shear deformation on the frequency and normal
/// mode equations of uniform beams with simple end conditions", J. Appl.
/// Mech. 28 (1961) 579–584).
///
/// Method. Trying `e^{λx}` gives, for `s = λ²`,
/// `s² + ω²(ρI/EI + ρA/κGA) s − (ρAω²/EI)(1 − ρIω²/κGA) = 0`, whose roots
/// are real with `s₂ < 0` always and `s₁ > 0` below the cut-off
/// `ω_c = √(κGA/(ρI))` (so `w` is hyperbolic + trigonometric,
/// `cosh αx, sinh αx, cos βx, sin βx` with `α² = s₁`, `β² = −s₂`), `s₁ < 0`
/// above it (both trigonometric: `cos α'x, sin α'x, cos βx, sin βx` with
/// `α'² = −s₁`). Both regimes are handled by one formula using
/// `C(s, x) = cosh(√s x)` / `cos(√−s x)` and `S(s, x) = sinh(√s x)/√s` /
/// `sin(√−s x)/√−s`, entire in s, so the cut-off itself (s₁ = 0) is not
/// special (C' = sS, S' = C). With `r = ρω²/(κG)` the first equation gives
/// `ψ' = w'' + r w`, and each root `sⱼ` contributes the two solutions
/// `(w, ψ) = (C, (s + r) S)` and `(s S/(s + r), C)`. The
/// clamped conditions eliminate two of the four coefficients exactly and
/// the free-end conditions leave the 2×2 determinant (at `x = L`)
///
/// `[(s₁+r)C₁ − (s₂+r)C₂]·[C₁/(s₁+r) − C₂/(s₂+r)] − [s₁S₁ − s₂S₂]·[S₁ − S₂]`,
///
/// equivalent to the 4×4 boundary determinant up to a nonzero factor.
/// Using `C² − s S² = 1` (cosh² − sinh² = cos² + sin² = 1) it reduces to
///
/// `Δ(ω) = 2 − [(s₁+r)/(s₂+r) + (s₂+r)/(s₁+r)]·C₁C₂ + (s₁ + s₂)·S₁S₂`,
///
/// which has no catastrophic cancellation of the e^{2αL} terms and, in the
/// slender limit (r → 0, s₂ → −s₁), becomes `2(1 + cos βL cosh βL)`, the
/// Euler–Bernoulli equation. It is evaluated in dimensionless form (s·L²,
/// r·L², S(s, L)/L) and divided by `cosh αL` below the cut-off against
/// overflow. Because
/// `s₁ + r > 0 > s₂ + r` for every `ω > 0`, Δ is finite everywhere: it
/// has no poles, hence no spurious sign changes. Its sign changes are
/// located on a uniform scan in ω with step
/// `min(ω₁ᴱᴮ, π√(E/ρ)/L, π√(κG/ρ)/L)/256`, each refined by bisection to
/// machine precision and accepted only if `|Δ|` there is negligible next to
/// the sum of the magnitudes of its three terms (and to its values one
/// step away). The scan stops at the Euler–Bernoulli frequency of the same
/// index: by the Rayleigh quotient / min–max principle, the n-th Timoshenko
/// frequency lies below the n-th Euler–Bernoulli one (restricting to
/// ψ = w' removes the shear energy, and rotary inertia only adds kinetic
/// energy). If fewer than `count` roots are found (two roots closer than a
/// step), the scan is repeated with a 16× finer step, up to three times.
///
/// Units: `young`, `shear_modulus` Pa; `density` kg/m³; `area` m²;
/// `second_moment` m⁴; `kappa` dimensionless; `length` m.
///
/// # Panics
///
/// If an input is not positive and finite, or if the roots cannot be
/// resolved after the refinements described above.
#[allow(clippy::too_many_arguments)]
pub fn timoshenko_cantilever_omegas(
    young: f64,
    shear_modulus: f64,
    density: f64,
    area: f64,
    second_moment: f64,
    kappa: f64,
    length: f64,
    count: usize,
) -> Vec<f64> {
    for (name, v) in [
        ("young", young),
        ("shear_modulus", shear_modulus),
        ("density", density),
        ("area", area),
        ("second_moment", second_moment),
        ("kappa", kappa),
        ("length", length),
    ] {
        assert!(
            v.is_finite() && v > 0.0,
            "timoshenko_cantilever_omegas: {name} must be positive and finite, got {v}"
        );
    }
    if count == 0 {
        return Vec::new();
    }
    let beam = TimoshenkoBeam {
        ei: young * second_moment,
        kga: kappa * shear_modulus * area,
        rho_a: density * area,
        rho_i: density * second_moment,
        length,
    };
    let eb = euler_bernoulli_cantilever_omegas(young, second_moment, density, area, length, count);
    let bending_wave = PI / length * (young / density).sqrt();
    let shear_wave = PI / length * (kappa * shear_modulus / density).sqrt();
    let mut h = eb[0].min(bending_wave).min(shear_wave) / 256.0;
    let upper = eb[count - 1] * (1.0 + 1e-9);
    for _ in 0..4 {
        let roots = beam.scan(h, upper + h, count);
        if roots.len() == count {
            return roots;
        }
        h /= 16.0;
    }
    panic!(
        "timoshenko_cantilever_omegas: could not resolve {count} roots below {upper} rad/s \
         (cut-off {} rad/s)",
        beam.cutoff()
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cantilever of the paper (and of much of the FE/meshfree
    /// literature): L = 48 m, D = 12 m, E = 3·10⁷ Pa, ν = 0.3, P = 1000 N.
    fn paper_cantilever(plane: Plane) -> Cantilever {
        Cantilever {
            length: 48.0,
            depth: 12.0,
            young: 3.0e7,
            poisson: 0.3,
            load: 1000.0,
            plane,
        }
    }

    const ENDS: [FixedEnd; 3] = [FixedEnd::AxisSlope, FixedEnd::VerticalElement, FixedEnd::EndCorners];

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    /// Gauss–Legendre nodes and weights on [−1, 1] (Newton on Pₙ).
    fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
        (0..n)
            .map(|i| {
                let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
                let mut dp = 1.0;
                for _ in 0..100 {
                    let (mut p0, mut p1) = (1.0, x);
                    for k in 2..=n {
                        let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                        p0 = p1;
                        p1 = p2;
                    }
                    dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                    let dx = p1 / dp;
                    x -= dx;
                    if dx.abs() < 1e-16 {
                        break;
                    }
                }
                (x, 2.0 / ((1.0 - x * x) * dp * dp))
            })
            .collect()
    }

    // ---------------------------------------------------------- cantilever

    #[test]
    fn tip_deflection_paper_values() {
        let beam = paper_cantilever(Plane::Stress);
        // PL³/(3EI) = 1000·48³/(3·3e7·144) = 0.0085333… exactly (arithmetic
        // of the closed form; tolerance is rounding only).
        assert!(close(
            beam.tip_deflection(),
            -1000.0 * 48f64.powi(3) / (3.0 * 3.0e7 * 144.0),
            1e-15
        ));
        assert!(close(beam.tip_deflection(), -8.5333e-3, 1e-7));
        // The literature value 8.900e-3 (Augarde & Deeks 2008 and the paper,
        // quoted to 3 digits) is the EndCorners clamp: 8.5333e-3 + (4+5ν)PD²L/(24EI)
        // = 8.5333e-3 + 3.6667e-4 = 8.9000e-3 exactly; tolerance is rounding only.
        assert!(close(beam.tip_deflection_with(FixedEnd::EndCorners), -8.900e-3, 1e-15));
        // T&G §21's ∂u/∂y = 0 clamp adds 3PL/(4cG) = 3·1000·48/(4·6·G) with
        // G = 3e7/2.6: 5.2e-4 exactly, so 9.0533e-3; rounding-only tolerance.
        let g = 3.0e7 / 2.6;
        let extra = 3.0 * 1000.0 * 48.0 / (4.0 * 6.0 * g);
        assert!(close(extra, 5.2e-4, 1e-15));
        assert!(close(
            beam.tip_deflection_with(FixedEnd::VerticalElement),
            -1000.0 * 48f64.powi(3) / (3.0 * 3.0e7 * 144.0) - extra,
            1e-15
        ));
        assert!(close(beam.second_moment(), 144.0, 0.0));
        assert!(close(
            beam.euler_bernoulli_tip_deflection(),
            beam.tip_deflection(),
            1e-17
        ));
        // Plane strain: E → E/(1 − ν²) scales the AxisSlope value by 1 − ν² = 0.91.
        let strain = paper_cantilever(Plane::Strain);
        assert!(close(strain.tip_deflection(), 0.91 * beam.tip_deflection(), 1e-16));
    }

    #[test]
    fn displacement_satisfies_fixed_end_conditions() {
        // Exact conditions of each variant; values are O(1e-3) m and slopes
        // O(1e-4), so 1e-18 / 1e-12 are rounding-level bounds (the slopes use
        // a central difference of a cubic, exact to ~eps·u/h).
        let h = 1e-3;
        for plane in [Plane::Stress, Plane::Strain] {
            let beam = paper_cantilever(plane);
            for end in ENDS {
                let [u, v] = beam.displacement_with(0.0, 0.0, end);
                assert!(u.abs() < 1e-18 && v.abs() < 1e-18, "{end:?} {plane:?}");
                let dvdx =
                    (beam.displacement_with(h, 0.0, end)[1] - beam.displacement_with(-h, 0.0, end)[1]) / (2.0 * h);
                let dudy =
                    (beam.displacement_with(0.0, h, end)[0] - beam.displacement_with(0.0, -h, end)[0]) / (2.0 * h);
                let (a, b) = beam.end_constants(end);
                assert!(close(dvdx, a, 1e-12) && close(dudy, b, 1e-12), "{end:?}");
                match end {
                    FixedEnd::AxisSlope => assert!(dvdx.abs() < 1e-12),
                    FixedEnd::VerticalElement => assert!(dudy.abs() < 1e-12),
                    FixedEnd::EndCorners => {
                        for y in [-6.0, 6.0] {
                            assert!(beam.displacement_with(0.0, y, end)[0].abs() < 1e-18);
                        }
                    }
                }
            }
            // The default methods are the AxisSlope ones.
            assert_eq!(
                beam.displacement(17.0, 3.0),
                beam.displacement_with(17.0, 3.0, FixedEnd::AxisSlope)
            );
        }
    }

    #[test]
    fn end_corners_matches_literature_form() {
        // Augarde & Deeks (2008) / G. R. Liu's meshfree benchmark form, with
        // the opposite sign of P: mine = −theirs. Plane stress, paper beam;
        // the two are algebraically identical, so the tolerance is rounding
        // (1e-14 of the 1e-2 m displacement scale).
        let beam = paper_cantilever(Plane::Stress);
        let (p, l, d, e, nu) = (1000.0, 48.0, 12.0, 3.0e7, 0.3);
        let i = beam.second_moment();
        for &(x, y) in &[(0.0, 6.0), (7.0, -3.0), (24.0, 0.0), (48.0, 6.0), (48.0, 0.0)] {
            let ux = -p * y / (6.0 * e * i) * ((6.0 * l - 3.0 * x) * x + (2.0 + nu) * (y * y - d * d / 4.0));
            let uy = p / (6.0 * e * i)
                * (3.0 * nu * y * y * (l - x) + (4.0 + 5.0 * nu) * d * d * x / 4.0 + (3.0 * l - x) * x * x);
            let mine = beam.displacement_with(x, y, FixedEnd::EndCorners);
            assert!(close(mine[0], -ux, 1e-16) && close(mine[1], -uy, 1e-16), "({x},{y})");
        }
        // And the T&G form in the book's axes (x' = L − x, y' = −y,
        // u' = −u, v' = −v), AxisSlope clamp, T&G 3rd ed. §21.
        let g = e / (2.0 * (1.0 + nu));
        let c2 = d * d / 4.0;
        for &(x, y) in &[(0.0, 6.0), (7.0, -3.0), (24.0, 0.0), (48.0, 6.0)] {
            let (xp, yp) = (l - x, -y);
            let up = -p * xp * xp * yp / (2.0 * e * i) - nu * p * yp.powi(3) / (6.0 * e * i)
                + p * yp.powi(3) / (6.0 * i * g)
                + (p * l * l / (2.0 * e * i) - p * c2 / (2.0 * i * g)) * yp;
            let vp = nu * p * xp * yp * yp / (2.0 * e * i) + p * xp.powi(3) / (6.0 * e * i)
                - p * l * l * xp / (2.0 * e * i)
                + p * l.powi(3) / (3.0 * e * i);
            let mine = beam.displacement(x, y);
            assert!(close(mine[0], -up, 1e-16) && close(mine[1], -vp, 1e-16), "({x},{y})");
        }
    }

    #[test]
    fn displacement_field_obeys_hooke_law() {
        // Strains by central differences of the displacement (a cubic, so the
        // truncation error h²/6·u''' ≈ 1e-4·2e-10 is negligible), stresses by
        // Hooke's law written with the ORIGINAL E, ν (3D Lamé constants for
        // plane strain, the plane-stress law otherwise), so the E/(1−ν²),
        // ν/(1−ν) substitution is checked independently. Stresses are
        // O(1e3) Pa; 1e-6 relative is far above the FD rounding (~1e-10).
        let h = 1e-2;
        for plane in [Plane::Stress, Plane::Strain] {
            let beam = paper_cantilever(plane);
            let (e, nu) = (beam.young, beam.poisson);
            let scale = beam.load * beam.length * 6.0 / beam.second_moment();
            for end in ENDS {
                for &(x, y) in &[(0.0, 0.0), (5.0, 3.0), (24.0, -6.0), (40.0, 5.5), (48.0, -2.0)] {
                    let d = |dx: f64, dy: f64| beam.displacement_with(x + dx, y + dy, end);
                    let exx = (d(h, 0.0)[0] - d(-h, 0.0)[0]) / (2.0 * h);
                    let eyy = (d(0.0, h)[1] - d(0.0, -h)[1]) / (2.0 * h);
                    let gxy = (d(0.0, h)[0] - d(0.0, -h)[0]) / (2.0 * h) + (d(h, 0.0)[1] - d(-h, 0.0)[1]) / (2.0 * h);
                    let mu = e / (2.0 * (1.0 + nu));
                    let (sxx, syy) = match plane {
                        Plane::Stress => {
                            let f = e / (1.0 - nu * nu);
                            (f * (exx + nu * eyy), f * (eyy + nu * exx))
                        }
                        Plane::Strain => {
                            let lambda = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
                            (
                                (lambda + 2.0 * mu) * exx + lambda * eyy,
                                (lambda + 2.0 * mu) * eyy + lambda * exx,
                            )
                        }
                    };
                    let sxy = mu * gxy;
                    let s = beam.stress(x, y);
                    for (got, want) in [(sxx, s[0]), (syy, s[1]), (sxy, s[2])] {
                        assert!(
                            close(got, want, 1e-6 * scale),
                            "{plane:?} {end:?} ({x},{y}): {got} vs {want}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn stress_field_is_in_equilibrium() {
        // Central differences of a quadratic field are exact up to rounding:
        // stresses O(1e3) Pa, h = 1e-2, so residuals ~1e-11 Pa/m; 1e-6·P/D²
        // ≈ 7e-6 Pa/m is a generous rounding bound.
        let beam = paper_cantilever(Plane::Stress);
        let h = 1e-2;
        let tol = 1e-6 * beam.load / 144.0;
        for &(x, y) in &[(1.0, 0.0), (12.0, 4.0), (30.0, -5.9), (47.0, 2.5)] {
            let s = |dx: f64, dy: f64| beam.stress(x + dx, y + dy);
            let dsxx_dx = (s(h, 0.0)[0] - s(-h, 0.0)[0]) / (2.0 * h);
            let dsxy_dy = (s(0.0, h)[2] - s(0.0, -h)[2]) / (2.0 * h);
            let dsxy_dx = (s(h, 0.0)[2] - s(-h, 0.0)[2]) / (2.0 * h);
            let dsyy_dy = (s(0.0, h)[1] - s(0.0, -h)[1]) / (2.0 * h);
            assert!((dsxx_dx + dsxy_dy).abs() < tol);
            assert!((dsxy_dx + dsyy_dy).abs() < tol);
        }
    }

    #[test]
    fn top_and_bottom_edges_are_traction_free() {
        // Traction on y = ±c is (σxy, σyy)·(±1); c² − y² vanishes exactly in
        // floating point at y = ±6, so the bound is essentially zero.
        let beam = paper_cantilever(Plane::Stress);
        for x in [0.0, 10.0, 24.0, 47.5, 48.0] {
            for y in [-6.0, 6.0] {
                let s = beam.stress(x, y);
                assert!(s[1].abs() < 1e-12 && s[2].abs() < 1e-12);
            }
        }
    }

    #[test]
    fn end_resultants() {
        // 3-point Gauss is exact for the quadratic integrands. Reference
        // values are the statics of the problem: ∫σxy dy = −P on x = L (load
        // P in −y), ∫σxx y dy = 0 there, and at the fixed end the reaction
        // moment ∫σxx y dy = P L with zero axial force. Tolerance: rounding
        // (1e-9 relative).
        let beam = paper_cantilever(Plane::Stress);
        let c = 0.5 * beam.depth;
        let integrate = |x: f64, f: &dyn Fn([f64; 3], f64) -> f64| {
            gauss_legendre(3)
                .iter()
                .map(|&(t, w)| w * c * f(beam.stress(x, c * t), c * t))
                .sum::<f64>()
        };
        let p = beam.load;
        assert!(close(integrate(beam.length, &|s, _| s[2]), -p, 1e-9 * p));
        assert!(close(integrate(0.0, &|s, _| s[2]), -p, 1e-9 * p));
        assert!(close(integrate(beam.length, &|s, y| s[0] * y), 0.0, 1e-9 * p));
        assert!(close(
            integrate(0.0, &|s, y| s[0] * y),
            p * beam.length,
            1e-9 * p * beam.length
        ));
        assert!(close(integrate(0.0, &|s, _| s[0]), 0.0, 1e-9 * p));
        // Also check the Gauss rule itself: ∫_{−1}^{1} t⁴ dt = 2/5 (5 points).
        let q: f64 = gauss_legendre(5).iter().map(|&(t, w)| w * t.powi(4)).sum();
        assert!(close(q, 0.4, 1e-14));
    }

    #[test]
    fn slender_limit_is_euler_bernoulli() {
        // Tip/(PL³/(3EI)) − 1 is the shear correction: 0 (AxisSlope),
        // 3(1+ν)c²/L² = 9.75e-5 (VerticalElement), (4+5ν)D²/(8L²) = 6.875e-5
        // (EndCorners) at L/D = 100 with ν = 0.3 (plane strain, ν → 0.4286:
        // 1.071e-4 and 7.68e-5): all below 1.2e-4, and they scale exactly
        // as (D/L)² (ratio 100 between L/D = 10 and 100; 1e-6 relative
        // tolerance is rounding only).
        for plane in [Plane::Stress, Plane::Strain] {
            let ratio = |ld: f64, end: FixedEnd| {
                let beam = Cantilever {
                    length: 12.0 * ld,
                    ..paper_cantilever(plane)
                };
                beam.tip_deflection_with(end) / beam.euler_bernoulli_tip_deflection() - 1.0
            };
            for end in ENDS {
                let r100 = ratio(100.0, end);
                assert!((0.0..1.2e-4).contains(&r100), "{end:?}: {r100}");
                let r10 = ratio(10.0, end);
                if end != FixedEnd::AxisSlope {
                    assert!(close(r10 / r100, 100.0, 1e-6 * 100.0));
                }
            }
            if plane == Plane::Stress {
                assert!(close(ratio(100.0, FixedEnd::EndCorners), 6.875e-5, 1e-12));
                assert!(close(ratio(100.0, FixedEnd::VerticalElement), 9.75e-5, 1e-12));
            }
        }
    }

    // ---------------------------------------------------- Euler–Bernoulli

    #[test]
    fn euler_bernoulli_roots() {
        let r = cantilever_beta_l_roots(6);
        // Tabulated values (Blevins 1979, Table 8-1; 7 significant figures in
        // the brief): tolerance half a unit in the last quoted digit.
        for (got, want) in r.iter().zip([1.875104, 4.694091, 7.854757]) {
            assert!(close(*got, want, 5e-7), "{got} vs {want}");
        }
        // First root to 11 figures, 1.8751040687 (Blevins Table 8-1 gives
        // 1.87510407); tolerance half a unit in the 10th decimal.
        assert!(close(r[0], 1.8751040687, 5e-11));
        // Residual of the equation itself (scaled form), machine precision.
        for z in &r {
            assert!((z.cos() + 1.0 / z.cosh()).abs() < 1e-14);
        }
        // Higher roots approach (2n − 1)π/2; the gap is ≈ 2e^{−βL}·(−1)^n,
        // i.e. < 1e-7 from n = 6 (βL ≈ 17.28).
        assert!(close(r[5], 11.0 * PI / 2.0, 1e-7));
    }

    #[test]
    fn euler_bernoulli_omega_formula() {
        // ω₁ = 1.8751040687²·√(EI/(ρAL⁴)) for the paper's beam: evaluated by
        // hand = 28.9549… rad/s; 1e-3 tolerance covers the 6 digits written.
        let w = euler_bernoulli_cantilever_omegas(3.0e7, 144.0, 1.0, 12.0, 48.0, 3);
        let by_hand = 1.8751040687f64.powi(2) * (3.0e7 * 144.0 / (12.0 * 48f64.powi(4))).sqrt();
        // 1e-10: by_hand uses the root rounded to 11 figures (±5e-11).
        assert!(close(w[0], by_hand, 1e-10 * by_hand));
        assert!(close(w[0], 28.9549, 1e-3));
        assert!(close(w[1] / w[0], (4.694091 / 1.875104f64).powi(2), 1e-5));
    }

    // ----------------------------------------------------------- Timoshenko

    #[test]
    fn cowper_coefficient() {
        // Cowper (1966): κ = 10(1+ν)/(12+11ν); 5/6 at ν = 0 and 13/15.3 at
        // ν = 0.3 (arithmetic; rounding tolerance).
        assert!(close(cowper_shear_coefficient_rectangle(0.0), 5.0 / 6.0, 1e-15));
        assert!(close(cowper_shear_coefficient_rectangle(0.3), 13.0 / 15.3, 1e-15));
    }

    /// Paper's beam as a Timoshenko beam: (E, G, ρ, A, I, L).
    fn paper_beam() -> (f64, f64, f64, f64, f64, f64) {
        let e = 3.0e7;
        (e, e / 2.6, 1.0, 12.0, 144.0, 48.0)
    }

    #[test]
    fn timoshenko_slender_limit() {
        // L/D = 100 (D = 1, A = 1, I = 1/12), ν = 0.3 so E/(κG) = 3.12 for
        // κ = 5/6. The Timoshenko correction is ≈ ½(kₙ r_g)²(1 + E/κG) with
        // kₙ ≈ βₙ, r_g² = I/A: ≈ 1e-5·(βₙL)², i.e. 4e-5, 2e-4, 6e-4 for
        // n = 1, 2, 3 (computed: 0.008 %, 0.056 %, 0.132 %). So ω₁ and ω₂ are
        // within the brief's 0.1 % of Euler–Bernoulli, while ω₃ is not and
        // cannot be (its correction alone is 0.13 % at this slenderness); it
        // is checked against 0.2 %. That the gap is the physical O((D/L)²)
        // correction, not a defect, is checked by the scaling: at L/D = 1000
        // every gap must be 1/100 of the L/D = 100 gap, to within 1 % (the
        // next term is O((D/L)²) relative, ≤ 0.3 % at L/D = 100).
        let (e, g, rho) = (3.0e7, 3.0e7 / 2.6, 1.0);
        let (a, i) = (1.0, 1.0 / 12.0);
        let gaps = |l: f64, kappa: f64| -> Vec<f64> {
            let eb = euler_bernoulli_cantilever_omegas(e, i, rho, a, l, 3);
            let t = timoshenko_cantilever_omegas(e, g, rho, a, i, kappa, l, 3);
            t.iter().zip(&eb).map(|(wt, we)| (we - wt) / we).collect()
        };
        for kappa in [5.0 / 6.0, cowper_shear_coefficient_rectangle(0.3)] {
            let g100 = gaps(100.0, kappa);
            let g1000 = gaps(1000.0, kappa);
            for (n, bound) in [(0, 1e-3), (1, 1e-3), (2, 2e-3)] {
                assert!(g100[n] > 0.0 && g100[n] < bound, "mode {n}: {}", g100[n]);
                assert!(
                    close(g1000[n] / g100[n], 0.01, 1e-4),
                    "mode {n}: {}",
                    g1000[n] / g100[n]
                );
            }
        }
    }

    /// The 2×2 free-end determinant as first written, without the
    /// C² − sS² = 1 simplification (unscaled, moderate ω only).
    fn raw_determinant(beam: &TimoshenkoBeam, omega: f64) -> f64 {
        let (w2, l2) = (omega * omega, beam.length * beam.length);
        let r = beam.rho_a * w2 / beam.kga * l2;
        let p = w2 * (beam.rho_i / beam.ei + beam.rho_a / beam.kga) * l2;
        let q = (beam.rho_a * w2 / beam.ei) * (1.0 - beam.rho_i * w2 / beam.kga) * l2 * l2;
        let disc = (p * p + 4.0 * q).sqrt();
        let (s1, s2) = (0.5 * (disc - p), -0.5 * (p + disc));
        let (c1, g1) = cosh_sinhc(s1);
        let (c2, g2) = cosh_sinhc(s2);
        let (p1, p2) = (s1 + r, s2 + r);
        (p1 * c1 - p2 * c2) * (c1 / p1 - c2 / p2) - (s1 * g1 - s2 * g2) * (g1 - g2)
    }

    #[test]
    fn simplified_determinant_matches_raw_form() {
        // Algebraic identity check, below and above the cut-off (ω_c ≈ 1519
        // rad/s here): Δ·cosh αL (below) or Δ (above) equals the raw
        // determinant; tolerance 1e-9 of the largest term allows for the
        // cancellation in the raw form (e^{2αL} ≲ 1e6 for these ω).
        let (e, g, rho, a, i, l) = paper_beam();
        let beam = TimoshenkoBeam {
            ei: e * i,
            kga: 5.0 / 6.0 * g * a,
            rho_a: rho * a,
            rho_i: rho * i,
            length: l,
        };
        for omega in [1.0, 27.0, 150.0, 600.0, 1500.0, 1600.0, 3000.0, 9000.0] {
            let raw = raw_determinant(&beam, omega);
            let (d, scale) = beam.frequency_function(omega);
            let w2 = omega * omega;
            let p = w2 * (beam.rho_i / beam.ei + beam.rho_a / beam.kga);
            let q = (beam.rho_a * w2 / beam.ei) * (1.0 - beam.rho_i * w2 / beam.kga);
            let s1 = 2.0 * q / (p + (p * p + 4.0 * q).sqrt()) * l * l;
            let factor = if s1 > 0.0 { s1.sqrt().cosh() } else { 1.0 };
            assert!(
                close(d * factor, raw, 1e-9 * scale * factor * factor.max(1.0)),
                "{omega}: {} vs {raw}",
                d * factor
            );
        }
    }

    #[test]
    fn timoshenko_thick_beam_is_below_euler_bernoulli() {
        let (e, g, rho, a, i, l) = paper_beam();
        let eb = euler_bernoulli_cantilever_omegas(e, i, rho, a, l, 4);
        for kappa in [5.0 / 6.0, cowper_shear_coefficient_rectangle(0.3)] {
            let t = timoshenko_cantilever_omegas(e, g, rho, a, i, kappa, l, 4);
            assert_eq!(t.len(), 4);
            for k in 0..4 {
                assert!(t[k] < eb[k]);
                if k > 0 {
                    assert!(t[k] > t[k - 1]);
                }
            }
            // Shear + rotary inertia matter at L/D = 4: a few per cent off.
            assert!(t[0] < 0.99 * eb[0]);
        }
        // Stiffer shear (larger κ) raises the frequency.
        let t56 = timoshenko_cantilever_omegas(e, g, rho, a, i, 5.0 / 6.0, l, 1)[0];
        let tc = timoshenko_cantilever_omegas(e, g, rho, a, i, cowper_shear_coefficient_rectangle(0.3), l, 1)[0];
        assert!(tc > t56);
    }

    #[test]
    fn frequency_function_is_continuous_through_cutoff() {
        // Δ is entire in s₁, so crossing ω_c (s₁ = 0) must not jump: values a
        // relative 1e-9 either side of ω_c differ by O(1e-9) of the scale.
        let (e, g, rho, a, i, l) = paper_beam();
        let beam = TimoshenkoBeam {
            ei: e * i,
            kga: 5.0 / 6.0 * g * a,
            rho_a: rho * a,
            rho_i: rho * i,
            length: l,
        };
        let wc = beam.cutoff();
        let (d0, s0) = beam.frequency_function(wc);
        for f in [1.0 - 1e-9, 1.0 + 1e-9] {
            let (d, _) = beam.frequency_function(wc * f);
            assert!((d - d0).abs() < 1e-6 * s0, "{d} vs {d0}");
        }
    }

    /// Independent Rayleigh–Ritz discretisation of the same Timoshenko
    /// energy, U = ½∫[EIψ'² + κGA(w' − ψ)²]dx, T = ½ω²∫[ρAw² + ρIψ²]dx,
    /// with the essential clamp w = ψ = 0 at x = 0 built into the basis
    /// (integrated Legendre polynomials φₖ(ξ) = ∫₀^ξ Pₖ₋₁(2t − 1)dt, k = 1..n,
    /// for both w/L and ψ) and the free end natural. Returns ω (rad/s),
    /// ascending. Generalised symmetric eigenproblem by Cholesky + cyclic
    /// Jacobi.
    #[allow(clippy::too_many_arguments)]
    fn ritz_omegas(e: f64, g: f64, rho: f64, a: f64, i: f64, kappa: f64, l: f64, n: usize) -> Vec<f64> {
        // Dimensionless: ξ = x/L, w̃ = w/L, λ = ω²ρAL⁴/(EI);
        // K = ∫ψ_ξ² + γ(w̃_ξ − ψ)², γ = κGAL²/(EI); M = ∫w̃² + q ψ², q = I/(AL²).
        let gamma = kappa * g * a * l * l / (e * i);
        let q = i / (a * l * l);
        let m = 2 * n;
        let mut kmat = vec![vec![0.0; m]; m];
        let mut mmat = vec![vec![0.0; m]; m];
        for (t, wt) in gauss_legendre(2 * n + 4) {
            let xi_w = 0.5 * wt; // weight on [0, 1]
                                 // Legendre P_0..P_{n} at t = 2ξ − 1.
            let mut p = vec![1.0, t];
            for k in 2..=n {
                let v = ((2 * k - 1) as f64 * t * p[k - 1] - (k - 1) as f64 * p[k - 2]) / k as f64;
                p.push(v);
            }
            let xi = 0.5 * (t + 1.0);
            let phi: Vec<f64> = (1..=n)
                .map(|k| {
                    if k == 1 {
                        xi
                    } else {
                        (p[k] - p[k - 2]) / (2.0 * (2 * k - 1) as f64)
                    }
                })
                .collect();
            let dphi: Vec<f64> = (1..=n).map(|k| p[k - 1]).collect();
            for r in 0..n {
                for c in 0..n {
                    kmat[r][c] += xi_w * gamma * dphi[r] * dphi[c];
                    kmat[r][n + c] -= xi_w * gamma * dphi[r] * phi[c];
                    kmat[n + c][r] -= xi_w * gamma * dphi[r] * phi[c];
                    kmat[n + r][n + c] += xi_w * (dphi[r] * dphi[c] + gamma * phi[r] * phi[c]);
                    mmat[r][c] += xi_w * phi[r] * phi[c];
                    mmat[n + r][n + c] += xi_w * q * phi[r] * phi[c];
                }
            }
        }
        // Cholesky M = LLᵀ.
        let mut lo = vec![vec![0.0; m]; m];
        for r in 0..m {
            for c in 0..=r {
                let s: f64 = mmat[r][c] - (0..c).map(|k| lo[r][k] * lo[c][k]).sum::<f64>();
                lo[r][c] = if r == c { s.sqrt() } else { s / lo[c][c] };
            }
        }
        // A = L⁻¹ K L⁻ᵀ: Y = L⁻¹K, then A = L⁻¹Yᵀ.
        let forward = |b: &Vec<Vec<f64>>| {
            let mut y = vec![vec![0.0; m]; m];
            for col in 0..m {
                for r in 0..m {
                    let s: f64 = b[r][col] - (0..r).map(|k| lo[r][k] * y[k][col]).sum::<f64>();
                    y[r][col] = s / lo[r][r];
                }
            }
            y
        };
        let y = forward(&kmat);
        let yt: Vec<Vec<f64>> = (0..m).map(|r| (0..m).map(|c| y[c][r]).collect()).collect();
        let a0 = forward(&yt);
        let amat: Vec<Vec<f64>> = (0..m)
            .map(|r| (0..m).map(|c| 0.5 * (a0[r][c] + a0[c][r])).collect())
            .collect();
        let mut lambda = jacobi_eigenvalues(amat);
        lambda.sort_by(f64::total_cmp);
        lambda
            .into_iter()
            .map(|lam| (lam * e * i / (rho * a * l.powi(4))).sqrt())
            .collect()
    }

    /// Eigenvalues of a dense symmetric matrix by cyclic Jacobi rotations.
    fn jacobi_eigenvalues(mut a: Vec<Vec<f64>>) -> Vec<f64> {
        let n = a.len();
        for _sweep in 0..100 {
            let off: f64 = (0..n)
                .flat_map(|r| (0..n).filter(move |&c| c != r).map(move |c| (r, c)))
                .map(|(r, c)| a[r][c] * a[r][c])
                .sum();
            let diag: f64 = (0..n).map(|r| a[r][r] * a[r][r]).sum();
            if off <= 1e-32 * diag {
                break;
            }
            for p in 0..n {
                for q in p + 1..n {
                    if a[p][q] == 0.0 {
                        continue;
                    }
                    let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                    let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                    let c = 1.0 / (t * t + 1.0).sqrt();
                    let s = t * c;
                    // A ← Jᵀ A J with the rotation J in the (p, q) plane:
                    // columns first, then rows.
                    for row in a.iter_mut() {
                        let (akp, akq) = (row[p], row[q]);
                        row[p] = c * akp - s * akq;
                        row[q] = s * akp + c * akq;
                    }
                    let (head, tail) = a.split_at_mut(q);
                    for (x, y) in head[p].iter_mut().zip(tail[0].iter_mut()) {
                        let (apk, aqk) = (*x, *y);
                        *x = c * apk - s * aqk;
                        *y = s * apk + c * aqk;
                    }
                }
            }
        }
        (0..n).map(|r| a[r][r]).collect()
    }

    #[test]
    fn jacobi_on_known_matrix() {
        // Tridiagonal (2, −1) of size 6: eigenvalues 2 − 2cos(kπ/7), a
        // textbook closed form; tolerance is rounding.
        let n: usize = 6;
        let a: Vec<Vec<f64>> = (0..n)
            .map(|r| {
                (0..n)
                    .map(|c| {
                        if r == c {
                            2.0
                        } else if r.abs_diff(c) == 1 {
                            -1.0
                        } else {
                            0.0
                        }
                    })
                    .collect()
            })
            .collect();
        let mut ev = jacobi_eigenvalues(a);
        ev.sort_by(f64::total_cmp);
        for (k, v) in ev.iter().enumerate() {
            let want = 2.0 - 2.0 * ((k + 1) as f64 * PI / 7.0).cos();
            assert!(close(*v, want, 1e-13));
        }
    }

    #[test]
    fn timoshenko_matches_rayleigh_ritz_paper_beam() {
        // Independent numerical method (Rayleigh–Ritz, 22 + 22 terms). The
        // brief asks for 1e-6 relative on ω₁, ω₂; the two methods actually
        // agree to ~1e-14 (Ritz converges spectrally: 16 terms already give
        // ω₁…ω₄ to ~1e-14), so 1e-10 on the first eight modes leaves only
        // room for rounding. The 16-vs-22-term comparison (1e-10) shows the
        // Ritz reference itself is converged.
        let (e, g, rho, a, i, l) = paper_beam();
        for kappa in [5.0 / 6.0, cowper_shear_coefficient_rectangle(0.3)] {
            let exact = timoshenko_cantilever_omegas(e, g, rho, a, i, kappa, l, 8);
            let ritz = ritz_omegas(e, g, rho, a, i, kappa, l, 22);
            let ritz16 = ritz_omegas(e, g, rho, a, i, kappa, l, 16);
            for k in 0..8 {
                if k < 4 {
                    assert!(close(ritz[k], ritz16[k], 1e-10 * ritz[k]), "Ritz not converged");
                }
                assert!(
                    close(exact[k], ritz[k], 1e-10 * ritz[k]),
                    "mode {k}: {} vs {}",
                    exact[k],
                    ritz[k]
                );
            }
        }
    }

    #[test]
    fn timoshenko_matches_rayleigh_ritz_above_cutoff() {
        // Very thick beams (L/D = 1 and 1/2) so that most of the first ten
        // frequencies lie above the cut-off √(κGA/(ρI)) ≈ 895 rad/s and the
        // trigonometric–trigonometric branch (and close pairs such as
        // 7222/7309 rad/s at L = 6) is exercised; same independent Ritz
        // check, observed agreement ~1e-14, tolerance 1e-10.
        let e = 3.0e7;
        let (g, rho, a, i): (f64, f64, f64, f64) = (e / 2.6, 1.0, 12.0, 144.0);
        let kappa = 5.0 / 6.0;
        let cutoff = (kappa * g * a / (rho * i)).sqrt();
        for l in [12.0, 6.0] {
            let exact = timoshenko_cantilever_omegas(e, g, rho, a, i, kappa, l, 10);
            let ritz = ritz_omegas(e, g, rho, a, i, kappa, l, 26);
            assert!(
                exact.iter().filter(|&&w| w > cutoff).count() >= 8,
                "{exact:?} vs cut-off {cutoff}"
            );
            for k in 0..10 {
                assert!(
                    close(exact[k], ritz[k], 1e-10 * ritz[k]),
                    "L {l} mode {k}: {} vs {}",
                    exact[k],
                    ritz[k]
                );
            }
        }
    }

    #[test]
    fn roots_are_genuine() {
        // Every returned root leaves a negligible normalised residual.
        let (e, g, rho, a, i, l) = paper_beam();
        let kappa = 5.0 / 6.0;
        let beam = TimoshenkoBeam {
            ei: e * i,
            kga: kappa * g * a,
            rho_a: rho * a,
            rho_i: rho * i,
            length: l,
        };
        for w in timoshenko_cantilever_omegas(e, g, rho, a, i, kappa, l, 8) {
            let (d, s) = beam.frequency_function(w);
            assert!(d.abs() / s < 1e-8, "{w}: {}", d.abs() / s);
        }
        assert!(timoshenko_cantilever_omegas(e, g, rho, a, i, kappa, l, 0).is_empty());
    }

    #[test]
    fn paper_cantilever_frequencies() {
        // Report values (printed with --nocapture); bounds are the brief's
        // expectation "near 27–29 rad/s".
        let (e, g, rho, a, i, l) = paper_beam();
        let eb = euler_bernoulli_cantilever_omegas(e, i, rho, a, l, 3);
        let t56 = timoshenko_cantilever_omegas(e, g, rho, a, i, 5.0 / 6.0, l, 3);
        let kc = cowper_shear_coefficient_rectangle(0.3);
        let tc = timoshenko_cantilever_omegas(e, g, rho, a, i, kc, l, 3);
        println!("Euler-Bernoulli       : {eb:?}");
        println!("Timoshenko kappa=5/6  : {t56:?}");
        println!("Timoshenko Cowper {kc:.6}: {tc:?}");
        for w in [eb[0], t56[0], tc[0]] {
            assert!((26.0..30.0).contains(&w));
        }
    }
}
