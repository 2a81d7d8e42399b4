//! Quadrature on the parameter interval of a boundary element (ξ ∈ [−1, 1]).
//!
//! The 2D elastodynamic BEM (SPEC §1.2) integrates the Kelvin kernels
//! `U* ~ ln(1/r)` (weakly singular) and `T* ~ 1/r` (strongly singular) times the
//! quadratic shape functions `N_k(ξ)` and the Jacobian `J(ξ)` over 3-node elements.
//! Three situations need three tools:
//!
//! | situation | tool |
//! |---|---|
//! | source far from the element | [`gauss_legendre_cached`] (plain Gauss–Legendre) |
//! | source on the element, `ln r` kernel (G matrix) | [`integrate_log_singular`], [`integrate_ln_r`] (split at ξ_s, log-weighted Gauss); [`telles_split`] or [`telles`] when the log is not separated |
//! | source close to the element (T* and U*) | [`graded_pieces`] + [`integrate_pieces`], or [`integrate_near_singular`] |
//!
//! # Gauss–Legendre
//! `∫_{−1}^{1} f(ξ) dξ ≈ Σ w_i f(ξ_i)`, exact for degree ≤ 2n − 1. The nodes are the
//! roots of `P_n`, found by Newton's method from Tricomi's estimate
//! `ξ_i ≈ (1 − (n−1)/(8n³)) cos(π(4i − 1)/(4n + 2))`, with `P_n` and `P_n'` from the
//! three-term recurrences `(k+1)P_{k+1} = (2k+1)ξP_k − kP_{k−1}`,
//! `P'_{k+1} = ξP'_k + (k+1)P_k`; the weights are `w_i = 2 / ((1 − ξ_i²) P_n'(ξ_i)²)`
//! (Davis & Rabinowitz, *Methods of Numerical Integration*, 2nd ed., 1984).
//!
//! # Log-weighted Gauss
//! `∫_0^1 f(t) ln(1/t) dt ≈ Σ w_k f(t_k)`, exact for degree ≤ 2n − 1 (the rule tabulated by
//! Stroud & Secrest, *Gaussian Quadrature Formulas*, 1966, and used for 2D BEM since
//! Brebbia, Telles & Wrobel, *Boundary Element Techniques*, 1984). Computed here, not tabulated:
//!
//! 1. **Modified moments** with respect to the monic shifted Legendre polynomials
//!    `π̂_l(t) = P_l(2t − 1) / C(2l, l)`:
//!    `∫_0^1 P_l(2t−1) ln(1/t) dt = 1` for `l = 0` and `(−1)^l / (l(l+1))` for `l ≥ 1`.
//!    Derivation: write `ln(1/t) = ∫_t^1 ds/s` and swap the integrals, so the moment is
//!    `∫_0^1 s⁻¹ ∫_0^s P_l(2t−1) dt ds`; with `∫_{−1}^{x} P_l = (P_{l+1} − P_{l−1})/(2l+1)` and the
//!    classical `∫_{−1}^{1} (P_k(1) − P_k(x))/(1 − x) dx = 2H_k` (`H_k` the harmonic number,
//!    reflected to the end x = −1 by `P_k(−x) = (−1)^k P_k(x)`) the moment is
//!    `(−1)^l (H_{l+1} − H_{l−1}) / (2l + 1) = (−1)^l / (l(l+1))`. A unit test checks it against
//!    the power expansion of `P_l` and `∫_0^1 t^k ln(1/t) dt = 1/(k+1)²`.
//! 2. **Modified Chebyshev algorithm** (Sack & Donovan 1971, Wheeler 1974; Gautschi,
//!    *Orthogonal Polynomials: Computation and Approximation*, OUP 2004, §2.1): from the 2n
//!    modified moments and the known recurrence `π̂_{l+1} = (t − ½)π̂_l − b_l π̂_{l−1}`,
//!    `b_l = l²/(4(4l² − 1))`, it gives the recurrence coefficients `α_k, β_k` of the monic
//!    polynomials orthogonal for `ln(1/t)` on [0, 1]. Modified moments with respect to a
//!    Legendre basis are well conditioned for this weight (Gautschi 1970, Math. Comp. 24,
//!    245–260), unlike the ordinary moments `1/(k+1)²` (a Hilbert-like, exponentially
//!    ill-conditioned map).
//! 3. **Golub–Welsch** (Math. Comp. 23, 1969, 221–230): the nodes are the eigenvalues of the
//!    Jacobi matrix `tridiag(√β_k; α_k; √β_k)` and `w_k = β_0 v_{0k}²` from the first
//!    components of its normalized eigenvectors, by an implicit QL iteration with Wilkinson
//!    shifts (Bowdler, Martin, Reinsch & Wilkinson, Numer. Math. 11, 1968, 293–306) that carries
//!    only the first row of the eigenvector matrix ([`symmetric_tridiagonal_eigen`]). Each node
//!    is then polished by Newton's method on the orthonormal recurrence and its weight
//!    recomputed as the Christoffel number `w = 1 / Σ_{k<n} p_k(t)²`. Checked against a
//!    300-digit computation (mpmath, ordinary moments): for n ≤ 64 the recurrence coefficients
//!    agree to ≤ 1.1e−15 relative, the nodes to ≤ 3e−17 absolute and the weights to ≤ 6e−14
//!    relative; the rules integrate `t^k`, k ≤ 2n − 1, to ≤ 1e−15.
//!
//! # Singular integrals on the element that holds the source
//! For `F(ξ) = a(ξ) ln|ξ − ξ_s| + b(ξ)` with smooth `a`, `b` and `ξ_s ∈ [−1, 1]`, each side of
//! ξ_s of length `L` (`L = 1 − ξ_s` to the right, `1 + ξ_s` to the left) is mapped to
//! `ξ = ξ_s ± L t`, `t ∈ [0, 1]`, where `ln|ξ − ξ_s| = ln L − ln(1/t)`:
//!
//! `∫ a ln|ξ − ξ_s| dξ = L ln L ∫_0^1 a dt − L ∫_0^1 a ln(1/t) dt`,
//!
//! the first and the `b` part by Gauss–Legendre, the second by the log-weighted rule
//! ([`for_each_log_singular_point`]). Both are exact for polynomial `a`, `b` of degree ≤ 2n − 1.
//! For a kernel `ln r(ξ)` with `r = |x(ξ) − x(ξ_s)|` on a curved element,
//! `ln r = ln|ξ − ξ_s| + ln(r/|ξ − ξ_s|)` and the second term is smooth ([`integrate_ln_r`]).
//!
//! The Telles cubic transformation (Telles 1987, IJNME 24, 959–973) is the
//! general-purpose alternative when the log is not separated: Gauss points are clustered at ξ_s
//! by `ξ(γ) = ((γ − γ̄)³ + γ̄(γ̄² + 3)) / (1 + 3γ̄²)`, whose Jacobian `3(γ − γ̄)²/(1 + 3γ̄²)`
//! vanishes at the image `γ̄` of ξ_s. It does not remove the singularity exactly: the integrand
//! becomes `~ (γ − γ̄)² ln|γ − γ̄|` and the error decays algebraically in n: like `n⁻⁶` when
//! ξ_s is an end point (the singularity sits at the end of the Gauss interval), only like `n⁻³`
//! when ξ_s is inside. Observed for `∫_{−1}^{1} ln|ξ − ξ_s| dξ` (unit tests
//! `telles_integrates_ln_abs`, `telles_split_integrates_ln_abs`), absolute errors:
//!
//! | rule | ξ_s = ±1 | ξ_s = 0 | ξ_s = 0.37 |
//! |---|---|---|---|
//! | [`telles`], n = 10 | 4.6e−6 | 1.1e−2 | 1.1e−2 |
//! | [`telles`], n = 20 | 8.1e−8 | 1.5e−3 | 8.6e−4 |
//! | [`telles_split`], n = 10 per side | 4.6e−6 | 4.6e−6 | 4.6e−6 |
//! | [`telles_split`], n = 16 per side | 3.0e−7 | 3.0e−7 | 3.0e−7 |
//! | [`integrate_log_singular`], 4 + 4 points per side | 2e−16 | 0 | 7e−16 |
//!
//! So the cubic map is good at the end nodes, poor at the mid node; [`telles_split`] (the map
//! applied on each side of ξ_s, where it is the substitution `t = s³`) gives the end-node
//! accuracy everywhere. The split log rule is exact to rounding and is the one to use for the G
//! matrix; Telles is for integrands whose log part is not available in closed form.
//!
//! # Near-singular integrals: graded subdivision
//! Gauss–Legendre with n points on an interval of length `L` converges like `ρ^{−2n}`, where
//! `ρ` is the sum of the semi-axes of the largest ellipse with foci at the interval ends (scaled
//! to ±1) inside which the integrand is analytic (Bernstein ellipse; Trefethen, *Approximation
//! Theory and Approximation Practice*, SIAM 2013, ch. 19). A source at parameter distance
//! `d` from the point ξ0 puts singularities of `1/r` and `ln r` at `ξ0 ± i d`; if the source is
//! at distance `D` from the interval, `ρ ≥ 2D/L + √((2D/L)² + 1)` (every point of the ellipse
//! with semi-minor axis `b` lies within distance `b` of the interval, so the worst place is
//! opposite the midpoint). Plain Gauss on the whole element is therefore poor once `d ≪ 1`.
//!
//! **Criterion** (the element subdivision of Lachat & Watson, IJNME 10, 1976, 991–1005, in the
//! form of Gao & Davies, *Boundary Element Programming in Mechanics*, CUP 2002): each
//! sub-interval `[ξ_k, ξ_{k+1}]` has length `L_k ≤ c · D_k`, where
//! `D_k = √(h_k² + d²)` is the parameter distance from the source to the sub-interval
//! (`h_k` the distance from ξ0 to the sub-interval along ξ). Then `ρ ≥ 2/c + √(4/c² + 1)`
//! on every piece, `= 4.24` for the default `c = 1` ([`DEFAULT_SUBDIVISION_RATIO`]), so each
//! piece's relative error is about `4.24^{−2n}`: 3e−13 for n = 10. [`graded_pieces`] builds the
//! pieces outward from the nearest element point `clamp(ξ0, −1, 1)`, each as long as the
//! criterion allows, `ξ_{k+1} = ξ_k ± c D_k`; their lengths grow geometrically (by a factor
//! that tends to `1 + c` once `h_k ≫ d`), so the count is about `log(2/d) / log(1 + c)` per
//! side: 11 per side for
//! `d = 10⁻³`, against `2/(c d) = 2000` equal pieces ([`n_uniform_pieces`]). Observed (unit
//! tests `near_singular_*`) with n = 10, c = 1 over d ∈ {1e−1, 1e−2, 1e−3} and
//! ξ0 ∈ {0, 0.9, 1.05}, relative errors:
//!
//! | integrand | plain 10-point Gauss | graded, n = 10, c = 1 | pieces |
//! |---|---|---|---|
//! | `d/((ξ−ξ0)² + d²)` (like `T*`) | 1.1e−3 … 0.99 | ≤ 5.6e−14 | 5 … 22 |
//! | `ln((ξ−ξ0)² + d²)` (like `U*`) | 1.4e−5 … 0.10 | ≤ 1.2e−15 | 5 … 22 |
//!
//! Lengths are in parameter units: for an element with Jacobian `J(ξ) = |x'(ξ)|` and a source
//! `x_s`, take ξ0 as the parameter of the nearest element point (a few Newton steps on
//! `(x(ξ) − x_s)·x'(ξ) = 0`, or the projection on the chord) and `d = |x(ξ0) − x_s| / J(ξ0)`.
//!
//! The functions meant for inner loops ([`gauss_legendre_cached`], [`gauss_log_cached`],
//! the `for_each_*` visitors, the `integrate_*` functions, [`telles_into`], [`GradedPieces`])
//! do not allocate after the first use of a rule size; rules are cached for
//! `1 ≤ n ≤` [`MAX_CACHED_POINTS`].

use std::f64::consts::PI;
use std::fmt;
use std::sync::OnceLock;

/// A quadrature rule: `(nodes, weights)`, nodes in increasing order.
pub type Rule = (Vec<f64>, Vec<f64>);

/// Largest number of points served by [`gauss_legendre_cached`] and [`gauss_log_cached`].
pub const MAX_CACHED_POINTS: usize = 64;

/// Default ratio `c` of the subdivision criterion `L_k ≤ c · D_k` (see the module docs):
/// with 10 Gauss points per piece the relative error is about 1e−13 or better.
pub const DEFAULT_SUBDIVISION_RATIO: f64 = 1.0;

/// Default number of Gauss points per piece used by [`integrate_near_singular`].
pub const DEFAULT_NEAR_SINGULAR_POINTS: usize = 10;

/// Newton iterations allowed for one Gauss–Legendre node (3–6 are used in practice).
const MAX_NEWTON_ITERATIONS: usize = 100;

/// QL iterations allowed for one eigenvalue (about 2 are used on average).
const MAX_QL_ITERATIONS: usize = 60;

/// Smallest piece built by [`GradedPieces`], as a fraction of the interval length; it only
/// matters for `d < 1e−14 (b − a) / c`, where it guarantees progress in floating point.
const MIN_PIECE_FRACTION: f64 = 1e-14;

// ---------------------------------------------------------------------------------------------
// Gauss–Legendre
// ---------------------------------------------------------------------------------------------

/// Legendre polynomial `P_n(x)` and its derivative, by the three-term recurrences
/// `(k+1)P_{k+1} = (2k+1)xP_k − kP_{k−1}` and `P'_{k+1} = xP'_k + (k+1)P_k`.
fn legendre_with_derivative(n: usize, x: f64) -> (f64, f64) {
    if n == 0 {
        return (1.0, 0.0);
    }
    let (mut p_prev, mut p, mut dp) = (1.0, x, 1.0);
    for k in 1..n {
        let kf = k as f64;
        let p_next = ((2.0 * kf + 1.0) * x * p - kf * p_prev) / (kf + 1.0);
        dp = x * dp + (kf + 1.0) * p;
        p_prev = p;
        p = p_next;
    }
    (p, dp)
}

/// Gauss–Legendre nodes (increasing) and weights on [−1, 1] for `n ≥ 1` points.
///
/// Exact for polynomials of degree ≤ 2n − 1 (Newton on `P_n` from Tricomi's initial estimate,
/// see the module docs). Checked against a 50-digit computation for n = 10 and 64: nodes to
/// ≤ 9e−17 absolute, weights to ≤ 4e−14 relative (the smallest weights, next to ±1, inherit
/// the relative error of `1 − ξ_i` stored in ξ_i; absolute errors are ≤ 1e−16).
/// Allocates; use [`gauss_legendre_cached`] in loops.
///
/// # Panics
/// If `n == 0`.
pub fn gauss_legendre(n: usize) -> Rule {
    assert!(n >= 1, "gauss_legendre: need at least one point, got n = 0");
    let mut nodes = vec![0.0; n];
    let mut weights = vec![0.0; n];
    let nf = n as f64;
    // The roots come in pairs ±x; compute the non-negative ones, largest (i = 0) first.
    for i in 0..n.div_ceil(2) {
        let x = if 2 * i + 1 == n {
            0.0
        } else {
            let theta = PI * (4.0 * i as f64 + 3.0) / (4.0 * nf + 2.0);
            let mut x = (1.0 - (nf - 1.0) / (8.0 * nf * nf * nf)) * theta.cos();
            for _ in 0..MAX_NEWTON_ITERATIONS {
                let (p, dp) = legendre_with_derivative(n, x);
                let dx = p / dp;
                x -= dx;
                if dx.abs() <= 2.0 * f64::EPSILON {
                    break;
                }
            }
            x
        };
        let (_, dp) = legendre_with_derivative(n, x);
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        nodes[n - 1 - i] = x;
        nodes[i] = -x;
        weights[n - 1 - i] = w;
        weights[i] = w;
    }
    (nodes, weights)
}

static GAUSS_LEGENDRE_CACHE: [OnceLock<Rule>; MAX_CACHED_POINTS + 1] =
    [const { OnceLock::new() }; MAX_CACHED_POINTS + 1];

/// Cached [`gauss_legendre`] rule for `1 ≤ n ≤` [`MAX_CACHED_POINTS`]: computed on first
/// use (thread-safe, `OnceLock`), then returned by reference without allocation.
///
/// # Panics
/// If `n == 0` or `n > MAX_CACHED_POINTS`.
pub fn gauss_legendre_cached(n: usize) -> &'static Rule {
    assert!(
        (1..=MAX_CACHED_POINTS).contains(&n),
        "gauss_legendre_cached: n = {n} outside 1..={MAX_CACHED_POINTS}"
    );
    GAUSS_LEGENDRE_CACHE[n].get_or_init(|| gauss_legendre(n))
}

/// `∫_a^b f(x) dx` by `n`-point Gauss–Legendre (cached rule, no allocation).
///
/// # Panics
/// If `n` is outside `1..=MAX_CACHED_POINTS`.
pub fn integrate_gauss(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let (x, w) = gauss_legendre_cached(n);
    let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
    half * x.iter().zip(w).map(|(&xi, &wi)| wi * f(mid + half * xi)).sum::<f64>()
}

// ---------------------------------------------------------------------------------------------
// Symmetric tridiagonal eigenproblem and Golub–Welsch
// ---------------------------------------------------------------------------------------------

/// The QL iteration did not converge for the eigenvalue with this index (only for non-finite
/// input in practice).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NoConvergence {
    /// Index of the diagonal entry whose eigenvalue did not converge.
    pub index: usize,
    /// Iterations spent on it.
    pub iterations: usize,
}

impl fmt::Display for NoConvergence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "tridiagonal QL iteration: eigenvalue {} did not converge in {} iterations",
            self.index, self.iterations
        )
    }
}

impl std::error::Error for NoConvergence {}

/// Eigenvalues (increasing) and first eigenvector components of the symmetric tridiagonal
/// matrix `T` with diagonal `diag` (length n) and off-diagonal `off` (length n − 1,
/// `off[i] = T[i][i+1]`).
///
/// Implicit QL with Wilkinson shifts (Bowdler, Martin, Reinsch & Wilkinson 1968): on the
/// unreduced block `l..=m` (the first `m ≥ l` with `|e_m| ≤ ε(|d_m| + |d_{m+1}|)` ends it),
/// the shift `μ` is the eigenvalue of the leading 2×2 block closer to `d_l`; plane rotations
/// `P_{m−1}, …, P_l` chase the bulge from the bottom up, which is one step
/// `T − μI = QL → LQ + μI` done implicitly. Only the first row of the accumulated rotation
/// product is kept: that is all Golub–Welsch needs (`w_k = β_0 v_{0k}²`), so the cost is
/// O(n²). Returned first components have unit 2-norm (up to rounding); their signs are arbitrary.
///
/// # Errors
/// [`NoConvergence`] if an eigenvalue needs more than 60 iterations.
///
/// # Panics
/// If `off.len() + 1 != diag.len()` (for `diag` non-empty).
pub fn symmetric_tridiagonal_eigen(diag: &[f64], off: &[f64]) -> Result<(Vec<f64>, Vec<f64>), NoConvergence> {
    let n = diag.len();
    if n == 0 {
        return Ok((Vec::new(), Vec::new()));
    }
    assert_eq!(
        off.len() + 1,
        n,
        "symmetric_tridiagonal_eigen: off-diagonal must have n − 1 entries"
    );
    let mut d = diag.to_vec();
    let mut e = Vec::with_capacity(n);
    e.extend_from_slice(off);
    e.push(0.0);
    let mut z = vec![0.0; n];
    z[0] = 1.0;

    for l in 0..n {
        let mut iterations = 0;
        loop {
            let mut m = l;
            while m + 1 < n && e[m].abs() > f64::EPSILON * (d[m].abs() + d[m + 1].abs()) {
                m += 1;
            }
            if m == l {
                break;
            }
            iterations += 1;
            if iterations > MAX_QL_ITERATIONS {
                return Err(NoConvergence { index: l, iterations });
            }
            // Wilkinson shift from the leading 2×2 block [d_l e_l; e_l d_{l+1}].
            let theta = (d[l + 1] - d[l]) / (2.0 * e[l]);
            let root = theta.hypot(1.0);
            let shift = d[l] - e[l] / (theta + root.copysign(theta));
            // First rotation from the last column of T − μI, then chase the bulge upward.
            let mut g = d[m] - shift;
            let (mut s, mut c, mut p) = (1.0_f64, 1.0_f64, 0.0_f64);
            let mut split = false;
            for i in (l..m).rev() {
                let f = s * e[i];
                let b = c * e[i];
                let r = f.hypot(g);
                e[i + 1] = r;
                if r == 0.0 {
                    // The bulge vanished (underflow): T splits at i + 1; restart on the block.
                    d[i + 1] -= p;
                    e[m] = 0.0;
                    split = true;
                    break;
                }
                s = f / r;
                c = g / r;
                let h = d[i + 1] - p;
                let t = (d[i] - h) * s + 2.0 * c * b;
                p = s * t;
                d[i + 1] = h + p;
                g = c * t - b;
                let z_next = z[i + 1];
                z[i + 1] = s * z[i] + c * z_next;
                z[i] = c * z[i] - s * z_next;
            }
            if split {
                continue;
            }
            d[l] -= p;
            e[l] = g;
            e[m] = 0.0;
        }
    }

    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&i, &j| d[i].total_cmp(&d[j]));
    Ok((
        order.iter().map(|&i| d[i]).collect(),
        order.iter().map(|&i| z[i]).collect(),
    ))
}

/// Values at `t` of the orthonormal recurrence built from monic coefficients `α_k, β_k`
/// (`k < n`, `β_0` the total mass): returns `(q_n, q_n', Σ_{k<n} p_k²)` where
/// `p_k = π_k / √(β_0⋯β_k)` are orthonormal and `q_n = √β_n p_n` (zero at the Gauss nodes;
/// `β_n` is not needed).
fn orthonormal_recurrence(alpha: &[f64], beta: &[f64], t: f64) -> (f64, f64, f64) {
    let n = alpha.len();
    let (mut p_prev, mut p) = (0.0, 1.0 / beta[0].sqrt());
    let (mut dp_prev, mut dp) = (0.0, 0.0);
    let mut sum_sq = p * p;
    for k in 0..n {
        let sb = if k == 0 { 0.0 } else { beta[k].sqrt() };
        let q = (t - alpha[k]) * p - sb * p_prev;
        let dq = p + (t - alpha[k]) * dp - sb * dp_prev;
        if k + 1 == n {
            return (q, dq, sum_sq);
        }
        let norm = beta[k + 1].sqrt();
        p_prev = p;
        p = q / norm;
        dp_prev = dp;
        dp = dq / norm;
        sum_sq += p * p;
    }
    unreachable!("orthonormal_recurrence: alpha must not be empty")
}

/// Gauss rule of the measure with monic recurrence coefficients `α_k, β_k`, `k = 0..n−1`
/// (`β_0 = ∫ dλ`), by Golub–Welsch: nodes = eigenvalues of the Jacobi matrix
/// `tridiag(√β_k; α_k; √β_k)`, weights `β_0 v_{0k}²`; then each node gets two Newton steps on
/// the orthonormal recurrence and its weight is recomputed as the Christoffel number
/// `1 / Σ_{k<n} p_k(t)²`. The nodes are then as accurate as the Jacobi matrix determines them:
/// a few ulps of its norm in absolute terms (for the log rule, checked against a 300-digit
/// computation: ≤ 3e−17 absolute, i.e. ≤ 3e−14 relative for the smallest node, and weights to
/// ≤ 6e−14 relative, for n ≤ 64).
///
/// # Errors
/// [`NoConvergence`] from the QL iteration (only for non-finite input in practice).
///
/// # Panics
/// If `alpha` is empty or `alpha.len() != beta.len()`.
pub fn golub_welsch(alpha: &[f64], beta: &[f64]) -> Result<Rule, NoConvergence> {
    assert!(
        !alpha.is_empty() && alpha.len() == beta.len(),
        "golub_welsch: need n ≥ 1 coefficients of each kind"
    );
    let off: Vec<f64> = beta[1..].iter().map(|b| b.sqrt()).collect();
    let (mut nodes, first) = symmetric_tridiagonal_eigen(alpha, &off)?;
    let mut weights: Vec<f64> = first.iter().map(|v| beta[0] * v * v).collect();
    for (t, w) in nodes.iter_mut().zip(weights.iter_mut()) {
        for _ in 0..2 {
            let (q, dq, _) = orthonormal_recurrence(alpha, beta, *t);
            if dq != 0.0 && q.is_finite() {
                *t -= q / dq;
            }
        }
        let (_, _, sum_sq) = orthonormal_recurrence(alpha, beta, *t);
        *w = 1.0 / sum_sq;
    }
    Ok((nodes, weights))
}

// ---------------------------------------------------------------------------------------------
// Log-weighted Gauss rule on [0, 1]
// ---------------------------------------------------------------------------------------------

/// Modified Chebyshev algorithm: recurrence coefficients `(α_k, β_k)`, `k = 0..n−1`, of the
/// monic polynomials orthogonal for a measure `λ`, from its modified moments
/// `ν_l = ∫ p_l dλ`, `l = 0..2n−1`, with respect to monic polynomials `p_l` that satisfy
/// `p_{l+1} = (t − a_l)p_l − b_l p_{l−1}` (Gautschi 2004, Algorithm 2.1). With
/// `σ_{k,l} = ∫ π_k p_l dλ` (zero for `l < k`):
/// `σ_{k,l} = σ_{k−1,l+1} − (α_{k−1} − a_l)σ_{k−1,l} − β_{k−1}σ_{k−2,l} + b_l σ_{k−1,l−1}`,
/// `α_k = a_k + σ_{k,k+1}/σ_{k,k} − σ_{k−1,k}/σ_{k−1,k−1}`, `β_k = σ_{k,k}/σ_{k−1,k−1}`,
/// starting from `α_0 = a_0 + ν_1/ν_0`, `β_0 = ν_0`.
fn modified_chebyshev(nu: &[f64], a: &[f64], b: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = nu.len() / 2;
    assert!(n >= 1 && nu.len() == 2 * n && a.len() + 1 >= 2 * n && b.len() + 1 >= 2 * n);
    let mut alpha = vec![0.0; n];
    let mut beta = vec![0.0; n];
    alpha[0] = a[0] + nu[1] / nu[0];
    beta[0] = nu[0];
    let mut sig_older = vec![0.0; 2 * n]; // σ_{k−2, ·}
    let mut sig_old = nu.to_vec(); // σ_{k−1, ·}
    let mut sig = vec![0.0; 2 * n]; // σ_{k, ·}
    for k in 1..n {
        for l in k..(2 * n - k) {
            sig[l] = sig_old[l + 1] - (alpha[k - 1] - a[l]) * sig_old[l] - beta[k - 1] * sig_older[l]
                + b[l] * sig_old[l - 1];
        }
        alpha[k] = a[k] + sig[k + 1] / sig[k] - sig_old[k] / sig_old[k - 1];
        beta[k] = sig[k] / sig_old[k - 1];
        std::mem::swap(&mut sig_older, &mut sig_old);
        std::mem::swap(&mut sig_old, &mut sig);
    }
    (alpha, beta)
}

/// Modified moments `ν_l = ∫_0^1 π̂_l(t) ln(1/t) dt`, `l < m`, of the monic shifted Legendre
/// polynomials `π̂_l = P_l(2t − 1)/C(2l, l)`: `ν_0 = 1`, `ν_l = (−1)^l / (l(l+1) C(2l, l))`
/// (derivation in the module docs).
fn log_modified_moments(m: usize) -> Vec<f64> {
    let mut nu = Vec::with_capacity(m);
    let mut central_binomial = 1.0_f64; // C(2l, l)
    for l in 0..m {
        if l == 0 {
            nu.push(1.0);
        } else {
            let lf = l as f64;
            central_binomial *= 2.0 * (2.0 * lf - 1.0) / lf;
            let sign = if l % 2 == 0 { 1.0 } else { -1.0 };
            nu.push(sign / (lf * (lf + 1.0) * central_binomial));
        }
    }
    nu
}

/// Recurrence coefficients `(α_k, β_k)`, `k = 0..n−1`, of the monic polynomials orthogonal
/// for the weight `ln(1/t)` on [0, 1] (`β_0 = ∫_0^1 ln(1/t) dt = 1`), by the modified
/// Chebyshev algorithm on shifted Legendre modified moments (see the module docs). Closed
/// forms for checking: `α_0 = 1/4`, `β_1 = 7/144`, `α_1 = 13/28`.
///
/// # Panics
/// If `n == 0`.
pub fn log_weight_recurrence(n: usize) -> (Vec<f64>, Vec<f64>) {
    assert!(n >= 1, "log_weight_recurrence: need n ≥ 1");
    let nu = log_modified_moments(2 * n);
    let a = vec![0.5; 2 * n];
    let b: Vec<f64> = (0..2 * n)
        .map(|l| {
            let lf = l as f64;
            lf * lf / (4.0 * (4.0 * lf * lf - 1.0))
        })
        .collect();
    modified_chebyshev(&nu, &a, &b)
}

/// Gauss rule for `∫_0^1 f(t) ln(1/t) dt ≈ Σ w_k f(t_k)`, exact for degree ≤ 2n − 1; nodes
/// in (0, 1) increasing, weights positive with `Σ w_k = 1`. Two points:
/// `t = (15 ∓ √106)/42`, `w = 1/2 ± 9/(4√106)`. Allocates; use [`gauss_log_cached`] in loops.
///
/// # Panics
/// If `n == 0` (the QL iteration always converges for these finite Jacobi matrices).
pub fn gauss_log(n: usize) -> Rule {
    let (alpha, beta) = log_weight_recurrence(n);
    golub_welsch(&alpha, &beta).expect("gauss_log: Jacobi matrix of the ln(1/t) weight is finite")
}

static GAUSS_LOG_CACHE: [OnceLock<Rule>; MAX_CACHED_POINTS + 1] = [const { OnceLock::new() }; MAX_CACHED_POINTS + 1];

/// Cached [`gauss_log`] rule for `1 ≤ n ≤` [`MAX_CACHED_POINTS`], returned by reference.
///
/// # Panics
/// If `n == 0` or `n > MAX_CACHED_POINTS`.
pub fn gauss_log_cached(n: usize) -> &'static Rule {
    assert!(
        (1..=MAX_CACHED_POINTS).contains(&n),
        "gauss_log_cached: n = {n} outside 1..={MAX_CACHED_POINTS}"
    );
    GAUSS_LOG_CACHE[n].get_or_init(|| gauss_log(n))
}

// ---------------------------------------------------------------------------------------------
// Singular integrals on the element: split at the source point
// ---------------------------------------------------------------------------------------------

/// Visits the points of the split rule for `∫_{−1}^{1} [a(ξ) ln|ξ − ξ_s| + b(ξ)] dξ`:
/// `visit(ξ, w_a, w_b)` means "add `w_a a(ξ) + w_b b(ξ)`".
///
/// On each side of ξ_s of length `L > 0` (a side of length 0 is skipped, so ξ_s = ±1 is an
/// end-point singularity): `n_log` log-weighted points `ξ = ξ_s ± L t_k` with
/// `(w_a, w_b) = (−L w_k, 0)`, and `n_gauss` Gauss–Legendre points with
/// `(w_a, w_b) = (L ln L · w_j/2, L w_j/2)`. Exact when `a` and `b` are polynomials of degree
/// ≤ `2 min(n_log, n_gauss) − 1`; no point lies on ξ_s. Use it directly for vector- or
/// matrix-valued kernels (evaluate the kernel once per point); no allocation.
///
/// # Panics
/// If `ξ_s ∉ [−1, 1]` or a rule size is outside `1..=MAX_CACHED_POINTS`.
pub fn for_each_log_singular_point(xi_s: f64, n_log: usize, n_gauss: usize, mut visit: impl FnMut(f64, f64, f64)) {
    assert!(
        (-1.0..=1.0).contains(&xi_s),
        "for_each_log_singular_point: ξ_s = {xi_s} outside [−1, 1]"
    );
    let (tl, wl) = gauss_log_cached(n_log);
    let (xg, wg) = gauss_legendre_cached(n_gauss);
    for (direction, len) in [(1.0, 1.0 - xi_s), (-1.0, 1.0 + xi_s)] {
        if len <= 0.0 {
            continue;
        }
        let step = direction * len;
        for (&t, &w) in tl.iter().zip(wl) {
            visit(xi_s + step * t, -len * w, 0.0);
        }
        let ln_len = len.ln();
        for (&x, &w) in xg.iter().zip(wg) {
            let half_w = 0.5 * len * w;
            visit(xi_s + step * 0.5 * (1.0 + x), half_w * ln_len, half_w);
        }
    }
}

/// `∫_{−1}^{1} [a(ξ) ln|ξ − ξ_s| + b(ξ)] dξ` for smooth `a`, `b` and `ξ_s ∈ [−1, 1]`, split at
/// ξ_s: log-weighted Gauss (`n_log` points per side) for the log part, Gauss–Legendre
/// (`n_gauss` per side) for the rest; see [`for_each_log_singular_point`]. With
/// `n_log = n_gauss = 8` the result is exact to rounding for polynomials up to degree 15 and
/// for the shape-function integrals of quadratic elements.
///
/// # Panics
/// As [`for_each_log_singular_point`].
pub fn integrate_log_singular(
    a: impl Fn(f64) -> f64,
    b: impl Fn(f64) -> f64,
    xi_s: f64,
    n_log: usize,
    n_gauss: usize,
) -> f64 {
    let mut sum = 0.0;
    for_each_log_singular_point(xi_s, n_log, n_gauss, |xi, wa, wb| {
        sum += wa * a(xi);
        if wb != 0.0 {
            sum += wb * b(xi);
        }
    });
    sum
}

/// `∫_{−1}^{1} f(ξ) ln r(ξ) dξ` where `r(ξ) ≥ 0` vanishes only at ξ_s, linearly (on a boundary
/// element `r = |x(ξ) − x(ξ_s)|`, and `f = N_k J` for the G matrix): with
/// `ln r = ln|ξ − ξ_s| + ln(r/|ξ − ξ_s|)` the second term is smooth and this is
/// [`integrate_log_singular`] with `a = f`, `b = f ln(r/|ξ − ξ_s|)`. `r` is only evaluated at
/// Gauss–Legendre points, never at ξ_s.
///
/// # Panics
/// As [`for_each_log_singular_point`].
pub fn integrate_ln_r(f: impl Fn(f64) -> f64, r: impl Fn(f64) -> f64, xi_s: f64, n_log: usize, n_gauss: usize) -> f64 {
    let mut sum = 0.0;
    for_each_log_singular_point(xi_s, n_log, n_gauss, |xi, wa, wb| {
        let fx = f(xi);
        sum += wa * fx;
        if wb != 0.0 {
            sum += wb * fx * (r(xi) / (xi - xi_s).abs()).ln();
        }
    });
    sum
}

// ---------------------------------------------------------------------------------------------
// Telles cubic transformation
// ---------------------------------------------------------------------------------------------

/// Image `γ̄` of the singular point under Telles' cubic transformation (Telles 1987):
/// `γ̄ = ∛(ξ_s ξ* + |ξ*|) + ∛(ξ_s ξ* − |ξ*|) + ξ_s` with `ξ* = ξ_s² − 1`, the real root of
/// `γ̄³ − 3ξ_s γ̄² + 3γ̄ − ξ_s = 0` (Cardano on the depressed cubic), so that `ξ(γ̄) = ξ_s`.
pub fn telles_image_point(xi_s: f64) -> f64 {
    let xs = xi_s * xi_s - 1.0;
    (xi_s * xs + xs.abs()).cbrt() + (xi_s * xs - xs.abs()).cbrt() + xi_s
}

/// Fills `nodes`, `weights` with the Telles-transformed version of the rule `(x, w)` on
/// [−1, 1] for a singularity at `ξ_s ∈ [−1, 1]`: `ξ_i = ξ(x_i)`, `W_i = w_i ξ'(x_i)` with
/// `ξ(γ) = ((γ − γ̄)³ + γ̄(γ̄² + 3)) / (1 + 3γ̄²)`, `ξ'(γ) = 3(γ − γ̄)² / (1 + 3γ̄²)`.
/// The map fixes ±1 and has `ξ' = ξ'' = 0` at `γ̄` ([`telles_image_point`]). No allocation.
///
/// With an odd number of points and ξ_s = 0 (then γ̄ = 0) a node lands on ξ_s with zero
/// weight: use an even n, or skip zero-weight nodes, for a `ln|ξ − ξ_s|` integrand.
///
/// # Panics
/// If the slice lengths differ or `ξ_s ∉ [−1, 1]`.
pub fn telles_into(xi_s: f64, x: &[f64], w: &[f64], nodes: &mut [f64], weights: &mut [f64]) {
    assert!(
        (-1.0..=1.0).contains(&xi_s),
        "telles_into: ξ_s = {xi_s} outside [−1, 1]"
    );
    assert!(
        x.len() == w.len() && x.len() == nodes.len() && x.len() == weights.len(),
        "telles_into: slice lengths differ"
    );
    let g = telles_image_point(xi_s);
    let denom = 1.0 + 3.0 * g * g;
    let offset = g * (g * g + 3.0);
    for (((&xi, &wi), node), weight) in x.iter().zip(w).zip(nodes.iter_mut()).zip(weights.iter_mut()) {
        let u = xi - g;
        *node = (u * u * u + offset) / denom;
        *weight = wi * 3.0 * u * u / denom;
    }
}

/// `n`-point Gauss–Legendre rule on [−1, 1] transformed by Telles' cubic map so that its points
/// cluster at ξ_s (see [`telles_into`]). Accuracy for `∫_{−1}^{1} ln|ξ − ξ_s| dξ` with n = 10:
/// 4.6e−6 absolute at the end nodes ξ_s = ±1, but only 1.1e−2 at ξ_s = 0 or 0.37 (module docs);
/// for a source inside the element prefer [`telles_split`]. Allocates.
///
/// # Panics
/// If `n` is outside `1..=MAX_CACHED_POINTS` or `ξ_s ∉ [−1, 1]`.
pub fn telles(n: usize, xi_s: f64) -> Rule {
    let (x, w) = gauss_legendre_cached(n);
    let mut nodes = vec![0.0; n];
    let mut weights = vec![0.0; n];
    telles_into(xi_s, x, w, &mut nodes, &mut weights);
    (nodes, weights)
}

/// Fills `nodes`, `weights` with the Telles rule applied on each side of ξ_s separately and
/// returns the number of points written (`2 x.len()`, or `x.len()` when ξ_s = ±1).
///
/// At an end point Telles' map is the plain cubic substitution: with γ̄ = 1,
/// `1 − ξ(γ) = (1 − γ)³/4`, i.e. `t = s³` for `t, s ∈ [0, 1]` measured from the singular
/// end. So on the side of length `L` the points are `ξ = ξ_s ± L s_j³` with weights
/// `3 L s_j² w_j/2`, `s_j ∈ (0, 1)` the Gauss nodes mapped to [0, 1] (listed so that the
/// nodes increase). The transformed
/// integrand `~ s² ln s` is singular only at the end of the interval, where Gauss–Legendre
/// converges much faster (`~ n⁻⁶`) than at an interior point (`~ n⁻³`). `nodes` and `weights`
/// need room for `2 x.len()` points. No allocation.
///
/// # Panics
/// If `x.len() != w.len()`, the outputs are too short, or `ξ_s ∉ [−1, 1]`.
pub fn telles_split_into(xi_s: f64, x: &[f64], w: &[f64], nodes: &mut [f64], weights: &mut [f64]) -> usize {
    assert!(
        (-1.0..=1.0).contains(&xi_s),
        "telles_split_into: ξ_s = {xi_s} outside [−1, 1]"
    );
    let n = x.len();
    assert!(
        w.len() == n && nodes.len() >= 2 * n && weights.len() >= 2 * n,
        "telles_split_into: need x.len() == w.len() and outputs of length ≥ 2 x.len()"
    );
    let mut count = 0;
    // Left side [−1, ξ_s], listed from ξ = −1 (s = 1) toward ξ_s (s → 0): increasing ξ.
    let left = 1.0 + xi_s;
    if left > 0.0 {
        for (&xi, &wi) in x.iter().zip(w) {
            let s = 0.5 * (1.0 - xi);
            nodes[count] = xi_s - left * s * s * s;
            weights[count] = 1.5 * left * s * s * wi;
            count += 1;
        }
    }
    let right = 1.0 - xi_s;
    if right > 0.0 {
        for (&xi, &wi) in x.iter().zip(w) {
            let s = 0.5 * (1.0 + xi);
            nodes[count] = xi_s + right * s * s * s;
            weights[count] = 1.5 * right * s * s * wi;
            count += 1;
        }
    }
    count
}

/// Telles' rule applied on each side of ξ_s ([`telles_split_into`]): `n` points per side
/// (`2n` in all, `n` when ξ_s = ±1). Accuracy for `∫_{−1}^{1} ln|ξ − ξ_s| dξ` with n = 10 per
/// side: 4.6e−6 absolute for any ξ_s, 3.0e−7 with n = 16 (module docs). Allocates.
///
/// # Panics
/// If `n` is outside `1..=MAX_CACHED_POINTS` or `ξ_s ∉ [−1, 1]`.
pub fn telles_split(n: usize, xi_s: f64) -> Rule {
    let (x, w) = gauss_legendre_cached(n);
    let mut nodes = vec![0.0; 2 * n];
    let mut weights = vec![0.0; 2 * n];
    let count = telles_split_into(xi_s, x, w, &mut nodes, &mut weights);
    nodes.truncate(count);
    weights.truncate(count);
    (nodes, weights)
}

// ---------------------------------------------------------------------------------------------
// Near-singular integrals: element subdivision
// ---------------------------------------------------------------------------------------------

/// Sub-intervals of `[a, b]` graded toward the point nearest to a source at parameter
/// distance `d` from ξ0, built by [`graded_pieces`]. Yields `(start, end)` pairs, first the
/// pieces from `clamp(ξ0, a, b)` toward `b`, then those toward `a`; together they tile
/// `[a, b]`. No allocation.
#[derive(Debug, Clone)]
pub struct GradedPieces {
    a: f64,
    b: f64,
    xi0: f64,
    d: f64,
    ratio: f64,
    min_len: f64,
    lo: f64,
    hi: f64,
    whole: bool,
}

impl GradedPieces {
    /// Length allowed for a piece whose nearest point to ξ0 along ξ is at distance `h`.
    fn allowed(&self, h: f64) -> f64 {
        (self.ratio * h.hypot(self.d)).max(self.min_len)
    }
}

impl Iterator for GradedPieces {
    type Item = (f64, f64);

    fn next(&mut self) -> Option<(f64, f64)> {
        if self.whole {
            self.whole = false;
            return Some((self.a, self.b));
        }
        if self.hi < self.b {
            let start = self.hi;
            let end = (start + self.allowed((start - self.xi0).max(0.0))).min(self.b);
            self.hi = end;
            return Some((start, end));
        }
        if self.lo > self.a {
            let end = self.lo;
            let start = (end - self.allowed((self.xi0 - end).max(0.0))).max(self.a);
            self.lo = start;
            return Some((start, end));
        }
        None
    }
}

/// Graded subdivision of `[a, b]` for a source at parameter distance `d > 0` from the point
/// `ξ0` (ξ0 may lie outside `[a, b]`, e.g. beyond an element end): every piece satisfies
/// `L_k ≤ ratio · D_k`, `D_k = √(h_k² + d²)`, `h_k` the distance from ξ0 to the piece along ξ
/// (module docs: criterion and error estimate). Each piece is as long as allowed, measured
/// outward from `clamp(ξ0, a, b)`, so the lengths grow geometrically and the count is
/// `O(log((b − a)/d))`. When the whole interval already meets the criterion it is returned as
/// the single piece (no subdivision needed).
///
/// # Panics
/// If `d` or `ratio` is not positive and finite, or `a ≥ b`.
pub fn graded_pieces(a: f64, b: f64, xi0: f64, d: f64, ratio: f64) -> GradedPieces {
    assert!(a < b, "graded_pieces: need a < b, got [{a}, {b}]");
    assert!(
        d > 0.0 && d.is_finite(),
        "graded_pieces: distance d must be positive and finite, got {d}"
    );
    assert!(
        ratio > 0.0 && ratio.is_finite(),
        "graded_pieces: ratio must be positive and finite, got {ratio}"
    );
    // A source far enough that the whole interval meets the criterion: one piece, no split.
    let h = (a - xi0).max(xi0 - b).max(0.0);
    if b - a <= ratio * h.hypot(d) {
        return GradedPieces {
            a,
            b,
            xi0,
            d,
            ratio,
            min_len: 0.0,
            lo: a,
            hi: b,
            whole: true,
        };
    }
    let start = xi0.clamp(a, b);
    GradedPieces {
        a,
        b,
        xi0,
        d,
        ratio,
        min_len: MIN_PIECE_FRACTION * (b - a),
        lo: start,
        hi: start,
        whole: false,
    }
}

/// Smallest number of equal pieces of `[a, b]` that meets the criterion `L ≤ ratio · D` of
/// [`graded_pieces`] on every piece: `⌈(b − a) / (ratio √(h² + d²))⌉` with `h` the distance
/// from ξ0 to `[a, b]` (the piece nearest the source is the binding one). Grows like `1/d`,
/// so prefer [`graded_pieces`] for `d ≪ b − a`.
///
/// # Panics
/// If `d` or `ratio` is not positive and finite, or `a ≥ b`.
pub fn n_uniform_pieces(a: f64, b: f64, xi0: f64, d: f64, ratio: f64) -> usize {
    assert!(a < b, "n_uniform_pieces: need a < b, got [{a}, {b}]");
    assert!(
        d > 0.0 && d.is_finite(),
        "n_uniform_pieces: distance d must be positive and finite, got {d}"
    );
    assert!(
        ratio > 0.0 && ratio.is_finite(),
        "n_uniform_pieces: ratio must be positive and finite, got {ratio}"
    );
    let h = (a - xi0).max(xi0 - b).max(0.0);
    ((b - a) / (ratio * h.hypot(d))).ceil().max(1.0) as usize
}

/// `n_pieces` equal sub-intervals of `[a, b]` as `(start, end)` pairs (no allocation).
pub fn uniform_pieces(a: f64, b: f64, n_pieces: usize) -> impl Iterator<Item = (f64, f64)> + Clone {
    let len = (b - a) / n_pieces as f64;
    (0..n_pieces).map(move |k| {
        let start = a + k as f64 * len;
        let end = if k + 1 == n_pieces { b } else { a + (k + 1) as f64 * len };
        (start, end)
    })
}

/// Visits `n_gauss` Gauss–Legendre points on every piece: `visit(ξ, w)` means "add `w f(ξ)`".
/// For vector- or matrix-valued kernels; no allocation.
///
/// # Panics
/// If `n_gauss` is outside `1..=MAX_CACHED_POINTS`.
pub fn for_each_point_on_pieces(
    pieces: impl IntoIterator<Item = (f64, f64)>,
    n_gauss: usize,
    mut visit: impl FnMut(f64, f64),
) {
    let (x, w) = gauss_legendre_cached(n_gauss);
    for (start, end) in pieces {
        let (mid, half) = (0.5 * (start + end), 0.5 * (end - start));
        for (&xi, &wi) in x.iter().zip(w) {
            visit(mid + half * xi, half * wi);
        }
    }
}

/// `Σ_pieces ∫ f` by `n_gauss`-point Gauss–Legendre on each piece (e.g. the pieces of
/// [`graded_pieces`] or [`uniform_pieces`]).
///
/// # Panics
/// If `n_gauss` is outside `1..=MAX_CACHED_POINTS`.
pub fn integrate_pieces(f: impl Fn(f64) -> f64, pieces: impl IntoIterator<Item = (f64, f64)>, n_gauss: usize) -> f64 {
    let mut sum = 0.0;
    for_each_point_on_pieces(pieces, n_gauss, |xi, w| sum += w * f(xi));
    sum
}

/// `∫_a^b f` with `[a, b]` cut into `n_pieces` equal sub-intervals and `n_gauss` points on
/// each (take `n_pieces` from [`n_uniform_pieces`]).
///
/// # Panics
/// If `n_gauss` is outside `1..=MAX_CACHED_POINTS`.
pub fn integrate_subdivided(f: impl Fn(f64) -> f64, a: f64, b: f64, n_gauss: usize, n_pieces: usize) -> f64 {
    integrate_pieces(f, uniform_pieces(a, b, n_pieces), n_gauss)
}

/// `∫_a^b f` for an integrand with a near singularity at `ξ0 ± i d` (source at parameter
/// distance `d` from ξ0): [`graded_pieces`] with [`DEFAULT_SUBDIVISION_RATIO`] and
/// [`DEFAULT_NEAR_SINGULAR_POINTS`] Gauss points per piece; relative error ≤ 6e−14 on the
/// Lorentzian and log test integrals for `d ≥ 1e−3` (module docs).
///
/// # Panics
/// As [`graded_pieces`].
pub fn integrate_near_singular(f: impl Fn(f64) -> f64, a: f64, b: f64, xi0: f64, d: f64) -> f64 {
    integrate_pieces(
        f,
        graded_pieces(a, b, xi0, d, DEFAULT_SUBDIVISION_RATIO),
        DEFAULT_NEAR_SINGULAR_POINTS,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::LN_2;

    fn rel_err(value: f64, reference: f64) -> f64 {
        (value - reference).abs() / reference.abs()
    }

    /// `x ln x` with the limit 0 at x = 0.
    fn x_ln_x(x: f64) -> f64 {
        if x == 0.0 {
            0.0
        } else {
            x * x.ln()
        }
    }

    /// Quadratic shape functions of the 3-node element (nodes at ξ = −1, 0, 1).
    fn shape(k: usize, xi: f64) -> f64 {
        match k {
            0 => 0.5 * xi * (xi - 1.0),
            1 => 1.0 - xi * xi,
            _ => 0.5 * xi * (xi + 1.0),
        }
    }

    fn shape_derivative(k: usize, xi: f64) -> f64 {
        match k {
            0 => xi - 0.5,
            1 => -2.0 * xi,
            _ => xi + 0.5,
        }
    }

    // ------------------------------------------------------------------ Gauss–Legendre

    #[test]
    fn gauss_legendre_is_exact_for_polynomials_up_to_degree_2n_minus_1() {
        // ∫_{−1}^{1} x^k dx = 2/(k+1) for even k, 0 for odd k. Tolerance 1e−14: each sum has
        // n ≤ 64 terms bounded by w_i ≤ 1, so rounding stays near n·ε·max|term| ≈ 1e−14.
        let mut worst = 0.0_f64;
        for n in 1..=MAX_CACHED_POINTS {
            let (x, w) = gauss_legendre(n);
            assert!(x.windows(2).all(|p| p[0] < p[1]), "nodes not increasing for n = {n}");
            for k in 0..2 * n {
                let exact = if k % 2 == 0 { 2.0 / (k as f64 + 1.0) } else { 0.0 };
                let sum: f64 = x.iter().zip(&w).map(|(&xi, &wi)| wi * xi.powi(k as i32)).sum();
                worst = worst.max((sum - exact).abs());
            }
        }
        println!("Gauss–Legendre, worst monomial error over n ≤ 64: {worst:.1e}");
        assert!(worst < 1e-14, "worst monomial error {worst:e}");
    }

    #[test]
    fn gauss_legendre_matches_closed_forms_for_two_and_three_points() {
        // P_2 = (3x² − 1)/2: x = ±1/√3, w = 1. P_3 = (5x³ − 3x)/2: x = 0, ±√(3/5), and
        // w = 2/((1 − x²)P_3'(x)²) gives 8/9 and 5/9. Tolerance 2 ulp-scale (4e−16).
        let (x, w) = gauss_legendre(2);
        assert!((x[1] - 1.0 / 3.0_f64.sqrt()).abs() < 4e-16 && (x[0] + x[1]).abs() < 4e-16);
        assert!((w[0] - 1.0).abs() < 4e-16 && (w[1] - 1.0).abs() < 4e-16);
        let (x, w) = gauss_legendre(3);
        assert!(x[1] == 0.0 && (x[2] - 0.6_f64.sqrt()).abs() < 4e-16 && (x[0] + x[2]).abs() < 4e-16);
        assert!((w[1] - 8.0 / 9.0).abs() < 4e-16 && (w[0] - 5.0 / 9.0).abs() < 4e-16);
    }

    #[test]
    fn gauss_legendre_integrates_cos_to_machine_precision() {
        // ∫_{−1}^{1} cos x dx = 2 sin 1. The 10-point error term is
        // 2^21 (10!)^4 / (21 (20!)^3) max|cos^(20)| ≈ 1e−26, so only rounding is left: 1e−15.
        let (x, w) = gauss_legendre(10);
        let sum: f64 = x.iter().zip(&w).map(|(&xi, &wi)| wi * xi.cos()).sum();
        assert!(
            (sum - 2.0 * 1.0_f64.sin()).abs() < 1e-15,
            "error {:e}",
            sum - 2.0 * 1.0_f64.sin()
        );
        assert!((integrate_gauss(f64::cos, -1.0, 1.0, 10) - 2.0 * 1.0_f64.sin()).abs() < 1e-15);
    }

    #[test]
    fn gauss_legendre_cached_matches_direct_and_is_shared() {
        for n in [1, 2, 7, 10, 33, MAX_CACHED_POINTS] {
            let cached = gauss_legendre_cached(n);
            assert_eq!(cached, &gauss_legendre(n));
            assert!(
                std::ptr::eq(cached, gauss_legendre_cached(n)),
                "cache returned a new rule"
            );
        }
    }

    #[test]
    fn gauss_legendre_newton_agrees_with_golub_welsch() {
        // Two independent constructions of the same rule: Newton on P_n and the eigenvalues of
        // the Legendre Jacobi matrix (monic α_k = 0, β_0 = 2, β_k = k²/(4k² − 1)). They agree to
        // a few ulps of the largest node/weight: 1e−14 absolute.
        for n in [1, 2, 5, 16, 40, 64] {
            let alpha = vec![0.0; n];
            let beta: Vec<f64> = (0..n)
                .map(|k| {
                    let k = k as f64;
                    if k == 0.0 {
                        2.0
                    } else {
                        k * k / (4.0 * k * k - 1.0)
                    }
                })
                .collect();
            let (xg, wg) = golub_welsch(&alpha, &beta).unwrap();
            let (xn, wn) = gauss_legendre(n);
            for i in 0..n {
                assert!(
                    (xg[i] - xn[i]).abs() < 1e-14,
                    "n = {n}, node {i}: {} vs {}",
                    xg[i],
                    xn[i]
                );
                assert!(
                    (wg[i] - wn[i]).abs() < 1e-14,
                    "n = {n}, weight {i}: {} vs {}",
                    wg[i],
                    wn[i]
                );
            }
        }
    }

    // ------------------------------------------------------------------ tridiagonal eigen

    #[test]
    fn tridiagonal_eigen_matches_toeplitz_closed_form() {
        // tridiag(−1, 2, −1) of order n: λ_k = 2 − 2cos(kπ/(n+1)), eigenvector components
        // v_j = √(2/(n+1)) sin(jkπ/(n+1)), so the first component squared is
        // (2/(n+1)) sin²(kπ/(n+1)). Tolerance 1e−13 (ε·‖T‖·n for n = 50).
        let n = 50;
        let (lambda, first) = symmetric_tridiagonal_eigen(&vec![2.0; n], &vec![-1.0; n - 1]).unwrap();
        let h = PI / (n as f64 + 1.0);
        for k in 1..=n {
            let exact = 2.0 - 2.0 * (k as f64 * h).cos();
            assert!(
                (lambda[k - 1] - exact).abs() < 1e-13,
                "λ_{k}: {} vs {exact}",
                lambda[k - 1]
            );
            let v2 = 2.0 / (n as f64 + 1.0) * (k as f64 * h).sin().powi(2);
            assert!((first[k - 1].powi(2) - v2).abs() < 1e-13, "v_{k}²");
        }
    }

    #[test]
    fn tridiagonal_eigen_preserves_spectral_invariants() {
        // For any symmetric T with eigenpairs (λ_k, v_k): Σλ = tr T, Σλ² = ‖T‖_F²,
        // Σ v_{0k}² = 1, Σ λ_k v_{0k}² = T_00, Σ λ_k² v_{0k}² = (T²)_00 = d_0² + e_0².
        // Entries from a fixed linear congruential sequence in [−1, 1); tolerance 1e−12
        // (sums of 40 terms of size ≤ 9).
        let mut state: u64 = 12345;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let n = 40;
        let d: Vec<f64> = (0..n).map(|_| next()).collect();
        let e: Vec<f64> = (0..n - 1).map(|_| next()).collect();
        let (lambda, v) = symmetric_tridiagonal_eigen(&d, &e).unwrap();
        let trace: f64 = d.iter().sum();
        let frob: f64 = d.iter().map(|x| x * x).sum::<f64>() + 2.0 * e.iter().map(|x| x * x).sum::<f64>();
        assert!((lambda.iter().sum::<f64>() - trace).abs() < 1e-12);
        assert!((lambda.iter().map(|l| l * l).sum::<f64>() - frob).abs() < 1e-12);
        assert!((v.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((lambda.iter().zip(&v).map(|(l, x)| l * x * x).sum::<f64>() - d[0]).abs() < 1e-12);
        let t2 = d[0] * d[0] + e[0] * e[0];
        assert!((lambda.iter().zip(&v).map(|(l, x)| l * l * x * x).sum::<f64>() - t2).abs() < 1e-12);
        assert!(lambda.windows(2).all(|p| p[0] <= p[1]));
        // A 1×1 matrix and a diagonal matrix are handled without iterating.
        assert_eq!(
            symmetric_tridiagonal_eigen(&[3.0], &[]).unwrap(),
            (vec![3.0], vec![1.0])
        );
        let (l, v) = symmetric_tridiagonal_eigen(&[2.0, -1.0], &[0.0]).unwrap();
        assert_eq!(l, vec![-1.0, 2.0]);
        assert_eq!(v, vec![0.0, 1.0]);
    }

    // ------------------------------------------------------------------ log-weighted rule

    #[test]
    fn modified_chebyshev_returns_shifted_legendre_for_the_unit_weight() {
        // For dλ = dt on [0, 1] the modified moments of the shifted Legendre basis are
        // (1, 0, 0, …) and the algorithm must return the basis' own coefficients
        // α_k = 1/2, β_0 = 1, β_k = k²/(4(4k² − 1)).
        let n = 12;
        let mut nu = vec![0.0; 2 * n];
        nu[0] = 1.0;
        let a = vec![0.5; 2 * n];
        let b: Vec<f64> = (0..2 * n)
            .map(|l| (l * l) as f64 / (4.0 * (4.0 * (l * l) as f64 - 1.0)))
            .collect();
        let (alpha, beta) = modified_chebyshev(&nu, &a, &b);
        assert!((beta[0] - 1.0).abs() < 1e-16);
        for k in 0..n {
            assert!((alpha[k] - 0.5).abs() < 1e-15);
            if k > 0 {
                assert!((beta[k] - b[k]).abs() < 1e-16);
            }
        }
    }

    #[test]
    fn log_modified_moments_match_power_expansion() {
        // Independent check of ∫_0^1 P_l(2t−1) ln(1/t) dt = (−1)^l/(l(l+1)): expand
        // P_l(2t − 1) = Σ_j (−1)^{l+j} C(l,j) C(l+j,j) t^j and use ∫ t^j ln(1/t) = 1/(j+1)².
        // The expansion cancels terms of size up to C(2l,l)·C(l,l/2) ≈ 2e5 for l ≤ 9, so the
        // tolerance is 1e−10 relative.
        let nu = log_modified_moments(10);
        let binom = |n: u64, k: u64| -> f64 { (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64) };
        for l in 0..10u64 {
            let expansion: f64 = (0..=l)
                .map(|j| {
                    let sign = if (l + j) % 2 == 0 { 1.0 } else { -1.0 };
                    sign * binom(l, j) * binom(l + j, j) / ((j + 1) * (j + 1)) as f64
                })
                .sum();
            let moment = nu[l as usize] * binom(2 * l, l);
            assert!(
                (moment - expansion).abs() <= 1e-10 * expansion.abs(),
                "l = {l}: {moment} vs {expansion}"
            );
        }
    }

    #[test]
    fn log_recurrence_first_coefficients_match_closed_form() {
        // With μ_k = ∫ t^k ln(1/t) = 1/(k+1)²: α_0 = μ_1/μ_0 = 1/4, β_1 = μ_2 − μ_1² = 7/144;
        // π_2 = t² − (5/7)t + 17/252 (orthogonal to 1 and t: μ_2 + aμ_1 + bμ_0 = 0,
        // μ_3 + aμ_2 + bμ_1 = 0), and π_2 = (t − α_1)(t − α_0) − β_1 gives α_1 = 5/7 − 1/4 = 13/28.
        let (alpha, beta) = log_weight_recurrence(6);
        assert!((beta[0] - 1.0).abs() < 1e-16);
        assert!((alpha[0] - 0.25).abs() < 1e-16);
        assert!((beta[1] - 7.0 / 144.0).abs() < 1e-16);
        assert!((alpha[1] - 13.0 / 28.0).abs() < 1e-15);
    }

    #[test]
    fn gauss_log_two_point_rule_matches_closed_form() {
        // Roots of π_2 = t² − (5/7)t + 17/252 (previous test): t = (15 ∓ √106)/42; from
        // w_1 + w_2 = μ_0 = 1 and w_1 t_1 + w_2 t_2 = μ_1 = 1/4: w = 1/2 ± 9/(4√106)
        // (0.112009, 0.718539; 0.602277, 0.281461).
        // Tolerance 1e−15: a few ulps.
        let s = 106.0_f64.sqrt();
        let (t, w) = gauss_log(2);
        assert!((t[0] - (15.0 - s) / 42.0).abs() < 1e-15 && (t[1] - (15.0 + s) / 42.0).abs() < 1e-15);
        assert!((w[0] - (0.5 + 9.0 / (4.0 * s))).abs() < 1e-15 && (w[1] - (0.5 - 9.0 / (4.0 * s))).abs() < 1e-15);
        // One point: t = μ_1/μ_0 = 1/4, w = 1.
        assert_eq!(gauss_log(1), (vec![0.25], vec![1.0]));
    }

    #[test]
    fn gauss_log_is_exact_for_monomials_up_to_degree_2n_minus_1() {
        // ∫_0^1 t^k ln(1/t) dt = 1/(k+1)² (integrate by parts, or Γ(2)/(k+1)²). Tolerance
        // 1e−13 absolute (as asked; the observed worst case over n ≤ 64 is printed and is near
        // 1e−15). Also: nodes increasing in (0, 1), weights positive.
        let mut worst = 0.0_f64;
        for n in 1..=MAX_CACHED_POINTS {
            let (t, w) = gauss_log(n);
            assert!(
                t[0] > 0.0 && t[n - 1] < 1.0 && t.windows(2).all(|p| p[0] < p[1]),
                "n = {n}"
            );
            assert!(w.iter().all(|&x| x > 0.0), "n = {n}");
            for k in 0..2 * n {
                let exact = 1.0 / ((k + 1) * (k + 1)) as f64;
                let sum: f64 = t.iter().zip(&w).map(|(&ti, &wi)| wi * ti.powi(k as i32)).sum();
                worst = worst.max((sum - exact).abs());
            }
        }
        println!("log-weighted Gauss, worst monomial error over n ≤ 64: {worst:.1e}");
        assert!(worst < 1e-13, "worst monomial error {worst:e}");
    }

    #[test]
    fn gauss_log_integrates_cos_to_sine_integral() {
        // ∫_0^1 cos t ln(1/t) dt = Σ_k (−1)^k/((2k)! (2k+1)²) (termwise with the monomial
        // moments) = Σ_k (−1)^k/((2k+1)(2k+1)!) = Si(1) = 0.946083070367183 (the sine integral;
        // Abramowitz & Stegun Table 5.1). The series is summed here; the 8-point error term
        // (∝ max|cos^(16)|/16!) is below 1e−14, so 1e−12 is a loose bound that leaves room.
        let mut si1 = 0.0;
        let mut factorial = 1.0; // (2k+1)!
        for k in 0..12 {
            if k > 0 {
                factorial *= (2 * k) as f64 * (2 * k + 1) as f64;
            }
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            si1 += sign / ((2 * k + 1) as f64 * factorial);
        }
        assert!((si1 - 0.946083070367183).abs() < 1e-15);
        let (t, w) = gauss_log_cached(8);
        let sum: f64 = t.iter().zip(w).map(|(&ti, &wi)| wi * ti.cos()).sum();
        println!("∫ cos t ln(1/t) dt, 8 points: error {:.1e}", sum - si1);
        assert!((sum - si1).abs() < 1e-12);
    }

    #[test]
    fn gauss_log_matches_high_precision_reference() {
        // The 8-point rule computed independently with mpmath at 160 digits: the classical
        // Chebyshev algorithm on the ordinary moments 1/(k+1)² (ill-conditioned, hence the
        // digits), then the Jacobi matrix eigendecomposition (mp.eigsy); rounded to the nearest f64.
        // Tolerance 4e−16 absolute for nodes (2 ulps at 1) and 1e−15 for weights (observed
        // 1.1e−16 and 3.1e−16).
        let reference = [
            (0.013320244160892464, 0.16441660472800287),
            (0.07975042901389494, 0.23752561002330602),
            (0.19787102932618805, 0.22684198443191914),
            (0.3541539943519094, 0.17575407900607024),
            (0.5294585752349172, 0.11292403024675905),
            (0.7018145299391, 0.05787221071778207),
            (0.8493793204411066, 0.020979073742132977),
            (0.9533264500563597, 0.003686407104027619),
        ];
        let (t, w) = gauss_log_cached(8);
        let (mut node_err, mut weight_err) = (0.0_f64, 0.0_f64);
        for (k, &(tr, wr)) in reference.iter().enumerate() {
            node_err = node_err.max((t[k] - tr).abs());
            weight_err = weight_err.max((w[k] - wr).abs());
        }
        println!("8-point log rule vs 160-digit reference: nodes {node_err:.1e}, weights {weight_err:.1e}");
        assert!(
            node_err < 4e-16 && weight_err < 1e-15,
            "nodes {node_err:e}, weights {weight_err:e}"
        );
    }

    #[test]
    fn gauss_log_cached_matches_direct() {
        for n in [1, 3, 8, 20, MAX_CACHED_POINTS] {
            assert_eq!(gauss_log_cached(n), &gauss_log(n));
        }
    }

    // ------------------------------------------------------------------ split log rule

    /// `∫_{−1}^{1} ln|ξ − s| dξ = (1 − s) ln(1 − s) + (1 + s) ln(1 + s) − 2`
    /// (antiderivative `u ln|u| − u` of `ln|u|`, `u = ξ − s`, with `0 ln 0 = 0`).
    fn ln_abs_integral(s: f64) -> f64 {
        x_ln_x(1.0 - s) + x_ln_x(1.0 + s) - 2.0
    }

    /// `∫_{−1}^{1} ξ ln|ξ − s| dξ = ½(1 − s²) ln(1 − s) − ½(1 − s²) ln(1 + s) − s`: by parts,
    /// `[ξ²/2 ln|ξ − s|] − ½ PV∫ ξ²/(ξ − s)` with `ξ²/(ξ − s) = ξ + s + s²/(ξ − s)` and
    /// `PV∫_{−1}^{1} dξ/(ξ − s) = ln((1 − s)/(1 + s))`.
    fn xi_ln_abs_integral(s: f64) -> f64 {
        0.5 * (1.0 + s) * x_ln_x(1.0 - s) - 0.5 * (1.0 - s) * x_ln_x(1.0 + s) - s
    }

    /// `∫_{−1}^{1} ξ² ln|ξ − s| dξ = ⅓[(1 − s³) ln(1 − s) + (1 + s³) ln(1 + s)] − 2/9 − 2s²/3`:
    /// by parts, `[ξ³/3 ln|ξ − s|] − ⅓ PV∫ ξ³/(ξ − s)` with
    /// `ξ³/(ξ − s) = ξ² + sξ + s² + s³/(ξ − s)`, whose integral is `2/3 + 2s² + s³ ln((1−s)/(1+s))`.
    fn xi2_ln_abs_integral(s: f64) -> f64 {
        ((1.0 + s + s * s) * x_ln_x(1.0 - s) + (1.0 - s + s * s) * x_ln_x(1.0 + s)) / 3.0
            - 2.0 / 9.0
            - 2.0 * s * s / 3.0
    }

    #[test]
    fn closed_forms_agree_with_the_antiderivative_sum() {
        // Cross-check of the by-parts closed forms above: with u = ξ − s,
        // ∫ u^k ln|u| du = u^{k+1}/(k+1) (ln|u| − 1/(k+1)), continuous through u = 0, and
        // ξ² = u² + 2su + s², ξ = u + s. Tolerance 1e−14 (sums of O(1) terms).
        let prim = |k: i32, u: f64| -> f64 {
            if u == 0.0 {
                0.0
            } else {
                let k1 = (k + 1) as f64;
                u.powi(k + 1) / k1 * (u.abs().ln() - 1.0 / k1)
            }
        };
        let def = |k: i32, s: f64| prim(k, 1.0 - s) - prim(k, -1.0 - s);
        for s in [-1.0, -0.6, 0.0, 0.37, 1.0] {
            assert!((ln_abs_integral(s) - def(0, s)).abs() < 1e-14);
            assert!((xi_ln_abs_integral(s) - (def(1, s) + s * def(0, s))).abs() < 1e-14);
            assert!((xi2_ln_abs_integral(s) - (def(2, s) + 2.0 * s * def(1, s) + s * s * def(0, s))).abs() < 1e-14);
        }
    }

    #[test]
    fn log_split_integrates_ln_abs() {
        // Reference: ln_abs_integral (closed form above): 2 ln 2 − 2 at ξ_s = ±1, −2 at 0.
        // a = 1, b = 0 is a polynomial, so the rule is exact and only rounding remains: 1e−15.
        assert!((ln_abs_integral(1.0) - (2.0 * LN_2 - 2.0)).abs() < 1e-15);
        for s in [-1.0, 0.0, 1.0, 0.37] {
            let value = integrate_log_singular(|_| 1.0, |_| 0.0, s, 4, 4);
            println!("∫ ln|ξ − {s}| dξ: split error {:.1e}", value - ln_abs_integral(s));
            assert!((value - ln_abs_integral(s)).abs() < 1e-15, "ξ_s = {s}: {value}");
        }
    }

    #[test]
    fn log_split_integrates_xi2_ln_abs_plus_regular_part() {
        // Reference: xi2_ln_abs_integral (derived above) plus ∫_{−1}^{1} (1 + ξ³) dξ = 2 for the
        // regular part b. Polynomial a and b: exact up to rounding, tolerance 1e−14.
        for s in [-1.0, -0.5, 0.0, 0.37, 1.0] {
            let value = integrate_log_singular(|x| x * x, |x| 1.0 + x * x * x, s, 4, 4);
            let exact = xi2_ln_abs_integral(s) + 2.0;
            assert!((value - exact).abs() < 1e-14, "ξ_s = {s}: {value} vs {exact}");
        }
    }

    /// `∫_{−1}^{1} N_k(ξ) ln|ξ − s| dξ` for the three quadratic shape functions, from
    /// `N_0 = (ξ² − ξ)/2`, `N_1 = 1 − ξ²`, `N_2 = (ξ² + ξ)/2` and the closed forms
    /// I_0 = ∫ ln|ξ−s|, I_1 = ∫ ξ ln|ξ−s|, I_2 = ∫ ξ² ln|ξ−s| above.
    fn shape_ln_abs_integrals(s: f64) -> [f64; 3] {
        let (i0, i1, i2) = (ln_abs_integral(s), xi_ln_abs_integral(s), xi2_ln_abs_integral(s));
        [0.5 * (i2 - i1), i0 - i2, 0.5 * (i2 + i1)]
    }

    #[test]
    fn log_split_gives_g_diagonal_block_of_a_straight_quadratic_element() {
        // Straight element of length 2 (J = 1), rotated by 0.7 rad and shifted, nodes at
        // ξ = −1, 0, 1; source at each node; r(ξ) from the coordinates. Reference by hand:
        // source at ξ = 1 (I_0 = 2 ln 2 − 2, I_1 = −1, I_2 = (2/3) ln 2 − 8/9):
        //   ∫N_0 ln r = (1/3) ln 2 + 1/18, ∫N_1 ln r = (4/3) ln 2 − 10/9, ∫N_2 ln r = (1/3) ln 2 − 17/18;
        // source at ξ = −1: the same with N_0 ↔ N_2 (reflection ξ → −ξ);
        // source at ξ = 0 (I_0 = −2, I_1 = 0, I_2 = −2/9): −1/9, −16/9, −1/9.
        // Tolerance 5e−15: a = N_k J is a polynomial and ln(r/|ξ − ξ_s|) = ln 1 = 0, so the rule is
        // exact; what is left is rounding in sums of 32 terms of size up to 2 (L = 2 sides).
        let by_hand = [
            [
                LN_2 / 3.0 - 17.0 / 18.0,
                4.0 * LN_2 / 3.0 - 10.0 / 9.0,
                LN_2 / 3.0 + 1.0 / 18.0,
            ],
            [-1.0 / 9.0, -16.0 / 9.0, -1.0 / 9.0],
            [
                LN_2 / 3.0 + 1.0 / 18.0,
                4.0 * LN_2 / 3.0 - 10.0 / 9.0,
                LN_2 / 3.0 - 17.0 / 18.0,
            ],
        ];
        let (c, s) = (0.7_f64.cos(), 0.7_f64.sin());
        let nodes = [[3.0 - c, 1.0 - s], [3.0, 1.0], [3.0 + c, 1.0 + s]];
        let point = |xi: f64| -> [f64; 2] {
            let mut p = [0.0; 2];
            for (k, node) in nodes.iter().enumerate() {
                p[0] += shape(k, xi) * node[0];
                p[1] += shape(k, xi) * node[1];
            }
            p
        };
        let jacobian = |xi: f64| -> f64 {
            let (mut dx, mut dy) = (0.0, 0.0);
            for (k, node) in nodes.iter().enumerate() {
                dx += shape_derivative(k, xi) * node[0];
                dy += shape_derivative(k, xi) * node[1];
            }
            dx.hypot(dy)
        };
        let mut worst = 0.0_f64;
        for (xi_s, by_hand) in [-1.0, 0.0, 1.0].into_iter().zip(&by_hand) {
            // The hand values agree with the general closed forms (1e−15: a few ulps).
            assert!(shape_ln_abs_integrals(xi_s)
                .iter()
                .zip(by_hand)
                .all(|(a, b)| (a - b).abs() < 1e-15));
            let xs = point(xi_s);
            let r = |xi: f64| {
                let p = point(xi);
                (p[0] - xs[0]).hypot(p[1] - xs[1])
            };
            for (k, exact) in by_hand.iter().enumerate() {
                let value = integrate_ln_r(|xi| shape(k, xi) * jacobian(xi), r, xi_s, 8, 8);
                worst = worst.max((value - exact).abs());
            }
        }
        println!("G diagonal block, straight element: worst error {worst:.1e}");
        assert!(worst < 5e-15, "worst error {worst:e}");
    }

    #[test]
    fn log_split_gives_g_diagonal_block_of_an_element_of_length_3() {
        // Straight element of length L = 3 along x: r = (L/2)|ξ − ξ_s|, J = L/2, so
        // ∫ N_k ln r J dξ = (L/2)[∫ N_k ln|ξ − ξ_s| dξ + ln(L/2) ∫ N_k dξ] with ∫N = 1/3, 4/3, 1/3.
        // Tolerance 1e−14 (values near 2).
        let half = 1.5_f64;
        for xi_s in [-1.0, 0.0, 1.0] {
            let reference = shape_ln_abs_integrals(xi_s);
            for (k, (reference, mass)) in reference.iter().zip([1.0 / 3.0, 4.0 / 3.0, 1.0 / 3.0]).enumerate() {
                let exact = half * (reference + half.ln() * mass);
                let value = integrate_ln_r(|xi| shape(k, xi) * half, |xi| half * (xi - xi_s).abs(), xi_s, 6, 6);
                assert!((value - exact).abs() < 1e-14, "ξ_s = {xi_s}, N_{k}: {value} vs {exact}");
            }
        }
    }

    #[test]
    fn log_split_matches_geometric_grading_on_a_curved_element() {
        // Curved (parabolic) element with nodes (0,0), (1,0.3), (2,0). Reference without the
        // log rule: on each side of ξ_s, Gauss–Legendre with 30 points on the geometric pieces
        // [ξ_s ± Lσ^{j+1}, ξ_s ± Lσ^j], σ = 0.2, j < 25 (each piece sees the singularity at
        // distance 1/4 of its length beyond its end: ρ = 2.6, error ≈ 2.6^{−60}; the omitted
        // [0, L·0.2^25] piece contributes < 1e−16). On a curved element J = √(1 + 0.36ξ²) and
        // ln(r/|ξ − ξ_s|) are smooth but not polynomial: J has branch points at ξ = ±i/0.6, so on a
        // side of length 2 Gauss converges like 3.6^{−2n} (observed, printed: ~1e−8 with n = 6,
        // ~2e−13 with n = 10). With n = 16 that is ~1e−18; tolerance 1e−14 for the rounding of
        // both sums.
        let nodes = [[0.0, 0.0], [1.0, 0.3], [2.0, 0.0]];
        let point = |xi: f64| -> [f64; 2] {
            let mut p = [0.0; 2];
            for (k, node) in nodes.iter().enumerate() {
                p[0] += shape(k, xi) * node[0];
                p[1] += shape(k, xi) * node[1];
            }
            p
        };
        let jacobian = |xi: f64| -> f64 {
            let (mut dx, mut dy) = (0.0, 0.0);
            for (k, node) in nodes.iter().enumerate() {
                dx += shape_derivative(k, xi) * node[0];
                dy += shape_derivative(k, xi) * node[1];
            }
            dx.hypot(dy)
        };
        for xi_s in [-1.0, 0.0, 1.0, 0.37] {
            let xs = point(xi_s);
            let r = |xi: f64| {
                let p = point(xi);
                (p[0] - xs[0]).hypot(p[1] - xs[1])
            };
            for k in 0..3 {
                // Along the side, h = ±t: x(ξ_s + h) − x(ξ_s) = x'(ξ_s) h + x'' h²/2 exactly
                // (quadratic element), so ln r = ln t + ln|x'(ξ_s) ± x'' t/2| without cancellation.
                let second = [
                    nodes[0][0] - 2.0 * nodes[1][0] + nodes[2][0],
                    nodes[0][1] - 2.0 * nodes[1][1] + nodes[2][1],
                ];
                let first: [f64; 2] =
                    std::array::from_fn(|i| (0..3).map(|m| shape_derivative(m, xi_s) * nodes[m][i]).sum::<f64>());
                let mut reference = 0.0;
                for (dir, len) in [(1.0, 1.0 - xi_s), (-1.0, 1.0 + xi_s)] {
                    if len > 0.0 {
                        let g = |t: f64| {
                            let h = dir * t;
                            let ln_r = t.ln()
                                + (first[0] + 0.5 * second[0] * h)
                                    .hypot(first[1] + 0.5 * second[1] * h)
                                    .ln();
                            shape(k, xi_s + h) * jacobian(xi_s + h) * ln_r
                        };
                        for j in 0..25 {
                            let (near, far) = (len * 0.2_f64.powi(j + 1), len * 0.2_f64.powi(j));
                            reference += integrate_gauss(g, near, far, 30);
                        }
                    }
                }
                let errors: Vec<String> = [6, 8, 10, 16]
                    .iter()
                    .map(|&n| {
                        let value = integrate_ln_r(|xi| shape(k, xi) * jacobian(xi), r, xi_s, n, n);
                        format!("n={n}: {:.1e}", (value - reference).abs())
                    })
                    .collect();
                println!("curved element, ξ_s = {xi_s}, N_{k}: {}", errors.join(", "));
                let value = integrate_ln_r(|xi| shape(k, xi) * jacobian(xi), r, xi_s, 16, 16);
                assert!(
                    (value - reference).abs() < 1e-14,
                    "ξ_s = {xi_s}, N_{k}: {value} vs {reference}"
                );
            }
        }
    }

    // ------------------------------------------------------------------ Telles

    #[test]
    fn telles_image_point_maps_back_to_the_source() {
        // γ̄ solves ξ(γ̄) = γ̄(γ̄² + 3)/(1 + 3γ̄²) = ξ_s; γ̄ = ξ_s at 0 and ±1. Tolerance 1e−15.
        for s in [-1.0, -0.8, -0.2, 0.0, 0.37, 0.9, 1.0] {
            let g = telles_image_point(s);
            assert!((g * (g * g + 3.0) / (1.0 + 3.0 * g * g) - s).abs() < 1e-15, "ξ_s = {s}");
        }
        assert_eq!(telles_image_point(0.0), 0.0);
        assert!((telles_image_point(1.0) - 1.0).abs() < 1e-15 && (telles_image_point(-1.0) + 1.0).abs() < 1e-15);
    }

    /// `Σ w ln|ξ − s|` for a rule.
    fn ln_abs_sum(rule: &Rule, s: f64) -> f64 {
        rule.0
            .iter()
            .zip(&rule.1)
            .map(|(&xi, &wi)| wi * (xi - s).abs().ln())
            .sum()
    }

    #[test]
    fn telles_integrates_ln_abs() {
        // Reference: ln_abs_integral (closed form). Observed with n = 10 (printed with the
        // convergence in n): 4.6e−6 at the end points ξ_s = ±1, but 1.1e−2 at ξ_s = 0 and ~5e−3
        // at 0.37: inside the element the transformed integrand ~ (γ − γ̄)² ln|γ − γ̄| limits
        // Gauss to ~ n⁻³. Tolerances: the observations rounded up (1e−5 at the ends, 2e−2
        // inside); the split variant below is the one that reaches ~1e−6 everywhere.
        for s in [-1.0, 0.0, 1.0, 0.37] {
            let err = (ln_abs_sum(&telles(10, s), s) - ln_abs_integral(s)).abs();
            let errors: Vec<String> = [4, 6, 8, 10, 16, 20, 32]
                .iter()
                .map(|&n| {
                    format!(
                        "n={n}: {:.1e}",
                        (ln_abs_sum(&telles(n, s), s) - ln_abs_integral(s)).abs()
                    )
                })
                .collect();
            println!("Telles ∫ ln|ξ − {s}|: {}", errors.join(", "));
            let tol = if s.abs() == 1.0 { 1e-5 } else { 2e-2 };
            assert!(err < tol, "ξ_s = {s}: error {err:e}");
        }
    }

    #[test]
    fn telles_split_integrates_ln_abs() {
        // Reference: ln_abs_integral. Telles' map on each side of ξ_s (10 points per side) turns
        // every case into the end-point case. Observed (printed): at most 4.6e−6 absolute;
        // tolerance 1e−5, the end-point observation rounded up.
        for s in [-1.0, 0.0, 1.0, 0.37, -0.6] {
            let rule = telles_split(10, s);
            assert_eq!(rule.0.len(), if s.abs() == 1.0 { 10 } else { 20 });
            assert!(rule.0.windows(2).all(|p| p[0] < p[1]) && rule.1.iter().all(|&w| w > 0.0));
            let err = (ln_abs_sum(&rule, s) - ln_abs_integral(s)).abs();
            let errors: Vec<String> = [4, 8, 10, 16, 32]
                .iter()
                .map(|&n| {
                    format!(
                        "n={n}: {:.1e}",
                        (ln_abs_sum(&telles_split(n, s), s) - ln_abs_integral(s)).abs()
                    )
                })
                .collect();
            println!("split Telles ∫ ln|ξ − {s}|: {}", errors.join(", "));
            assert!(err < 1e-5, "ξ_s = {s}: error {err:e}");
        }
    }

    #[test]
    fn telles_rule_keeps_smooth_integrals_accurate() {
        // The cubic map is smooth, so a smooth integrand stays smooth: ∫_{−1}^{1} cos ξ dξ =
        // 2 sin 1 with 10 transformed points. Tolerance 1e−8 (the transformed integrand is a
        // degree-6-stretched cos; observed error printed).
        for s in [-1.0, 0.0, 0.37, 1.0] {
            let (x, w) = telles(10, s);
            let value: f64 = x.iter().zip(&w).map(|(&xi, &wi)| wi * xi.cos()).sum();
            println!("Telles ∫ cos, ξ_s = {s}: error {:.1e}", value - 2.0 * 1.0_f64.sin());
            assert!((value - 2.0 * 1.0_f64.sin()).abs() < 1e-8);
        }
    }

    // ------------------------------------------------------------------ subdivision

    #[test]
    fn graded_pieces_tile_the_element_and_meet_the_criterion() {
        // Each piece [p, q] must satisfy q − p ≤ c √(h² + d²) (h = distance from ξ0 to [p, q]),
        // the pieces must tile [−1, 1], and their number must grow like log(1/d).
        for (xi0, d) in [
            (0.0, 1e-1),
            (0.0, 1e-3),
            (0.9, 1e-2),
            (1.05, 1e-3),
            (-3.0, 0.5),
            (0.3, 10.0),
        ] {
            for c in [0.5, 1.0, 2.0] {
                let mut pieces: Vec<(f64, f64)> = graded_pieces(-1.0, 1.0, xi0, d, c).collect();
                for &(p, q) in &pieces {
                    let h = (p - xi0).max(xi0 - q).max(0.0);
                    // q − p is rounded at the scale of |q| ≤ 1: allow 4 ulps of 1.
                    let slack = 4.0 * f64::EPSILON;
                    assert!(
                        q > p && q - p <= c * h.hypot(d) + slack,
                        "[{p}, {q}] for ξ0 = {xi0}, d = {d}"
                    );
                }
                pieces.sort_by(|a, b| a.0.total_cmp(&b.0));
                assert_eq!(pieces[0].0, -1.0);
                assert_eq!(pieces.last().unwrap().1, 1.0);
                assert!(pieces.windows(2).all(|w| w[0].1 == w[1].0), "gap or overlap");
                let bound = 2.0 * ((2.0 / d).ln() / (1.0 + c).ln()).max(0.0) + 4.0;
                assert!((pieces.len() as f64) <= bound, "{} pieces", pieces.len());
            }
        }
        assert_eq!(
            graded_pieces(-1.0, 1.0, 0.3, 10.0, 1.0).count(),
            1,
            "far source: no subdivision"
        );
    }

    #[test]
    fn n_uniform_pieces_is_the_smallest_count_meeting_the_criterion() {
        for (xi0, d) in [(0.0, 1e-1), (0.9, 1e-2), (1.05, 1e-3), (5.0, 1.0)] {
            let m = n_uniform_pieces(-1.0, 1.0, xi0, d, 1.0);
            let meets = |m: usize| {
                uniform_pieces(-1.0, 1.0, m)
                    .all(|(p, q)| q - p <= (p - xi0).max(xi0 - q).max(0.0).hypot(d) * (1.0 + 1e-12))
            };
            assert!(meets(m), "ξ0 = {xi0}, d = {d}: {m} pieces fail");
            assert!(
                m == 1 || !meets(m - 1),
                "ξ0 = {xi0}, d = {d}: {} pieces would do",
                m - 1
            );
        }
    }

    /// The nine near-singular cases of the brief.
    fn near_singular_cases() -> Vec<(f64, f64)> {
        let mut cases = Vec::new();
        for d in [1e-1, 1e-2, 1e-3] {
            for xi0 in [0.0, 0.9, 1.05] {
                cases.push((xi0, d));
            }
        }
        cases
    }

    #[test]
    fn near_singular_lorentzian_needs_subdivision() {
        // ∫_{−1}^{1} d/((ξ − ξ0)² + d²) dξ = atan((1 − ξ0)/d) + atan((1 + ξ0)/d)
        // (antiderivative atan((ξ − ξ0)/d)); for ξ0 = 1.05 the two terms cancel to ~0.02,
        // which costs 2 digits: the reference is good to ~1e−14 relative. Required (brief):
        // ≤ 1e−10 relative with graded subdivision, n = 10, c = 1; plain 10-point Gauss must be
        // visibly wrong (> 1e−3 relative for every case).
        let mut worst = 0.0_f64;
        for (xi0, d) in near_singular_cases() {
            let f = |x: f64| d / ((x - xi0) * (x - xi0) + d * d);
            let exact = ((1.0 - xi0) / d).atan() + ((1.0 + xi0) / d).atan();
            let plain = rel_err(integrate_gauss(f, -1.0, 1.0, 10), exact);
            let pieces = graded_pieces(-1.0, 1.0, xi0, d, DEFAULT_SUBDIVISION_RATIO);
            let n_pieces = pieces.clone().count();
            let graded = rel_err(integrate_pieces(f, pieces, 10), exact);
            assert_eq!(
                integrate_near_singular(f, -1.0, 1.0, xi0, d),
                integrate_pieces(f, graded_pieces(-1.0, 1.0, xi0, d, 1.0), 10)
            );
            println!("Lorentzian d = {d:.0e}, ξ0 = {xi0}: plain {plain:.1e}, graded {graded:.1e} ({n_pieces} pieces)");
            assert!(plain > 1e-3, "plain Gauss unexpectedly accurate: {plain:e}");
            assert!(graded <= 1e-10, "graded subdivision: relative error {graded:e}");
            worst = worst.max(graded);
        }
        println!("Lorentzian: worst graded relative error {worst:.1e}");
    }

    #[test]
    fn near_singular_log_needs_subdivision() {
        // ∫_{−1}^{1} ln((ξ − ξ0)² + d²) dξ = F(1 − ξ0) − F(−1 − ξ0), with
        // F(x) = x ln(x² + d²) − 2x + 2d atan(x/d) (differentiate: ln(x² + d²) + 2x²/(x² + d²)
        // − 2 + 2d²/(x² + d²)). The values are O(1), the reference good to ~1e−15. Required:
        // ≤ 1e−10 relative with graded subdivision (n = 10, c = 1); plain 10-point Gauss
        // shows > 1e−5 relative error in every case.
        let prim = |x: f64, d: f64| x * (x * x + d * d).ln() - 2.0 * x + 2.0 * d * (x / d).atan();
        let mut worst = 0.0_f64;
        for (xi0, d) in near_singular_cases() {
            let f = |x: f64| ((x - xi0) * (x - xi0) + d * d).ln();
            let exact = prim(1.0 - xi0, d) - prim(-1.0 - xi0, d);
            let plain = rel_err(integrate_gauss(f, -1.0, 1.0, 10), exact);
            let graded = rel_err(integrate_near_singular(f, -1.0, 1.0, xi0, d), exact);
            println!("log d = {d:.0e}, ξ0 = {xi0}: plain {plain:.1e}, graded {graded:.1e}");
            assert!(plain > 1e-5, "plain Gauss unexpectedly accurate: {plain:e}");
            assert!(graded <= 1e-10, "graded subdivision: relative error {graded:e}");
            worst = worst.max(graded);
        }
        println!("log: worst graded relative error {worst:.1e}");
    }

    #[test]
    fn uniform_subdivision_meets_the_tolerance_at_a_higher_cost() {
        // Same Lorentzian reference as above; equal pieces from n_uniform_pieces (c = 1) also
        // reach 1e−10 relative, but need ~2/d pieces instead of ~2 log2(2/d).
        for (xi0, d) in near_singular_cases() {
            let f = |x: f64| d / ((x - xi0) * (x - xi0) + d * d);
            let exact = ((1.0 - xi0) / d).atan() + ((1.0 + xi0) / d).atan();
            let m = n_uniform_pieces(-1.0, 1.0, xi0, d, 1.0);
            let err = rel_err(integrate_subdivided(f, -1.0, 1.0, 10, m), exact);
            assert!(err <= 1e-10, "d = {d}, ξ0 = {xi0}: {m} pieces, error {err:e}");
            assert!(m >= graded_pieces(-1.0, 1.0, xi0, d, 1.0).count());
        }
    }

    #[test]
    fn visitors_match_the_scalar_integrators() {
        // The point visitors are what matrix-valued kernels use; they must reproduce the
        // scalar results bit for bit.
        let f = |x: f64| (3.0 * x).sin() + 2.0;
        let mut sum = 0.0;
        for_each_point_on_pieces(graded_pieces(-1.0, 1.0, 0.2, 1e-2, 1.0), 8, |x, w| sum += w * f(x));
        assert_eq!(sum, integrate_pieces(f, graded_pieces(-1.0, 1.0, 0.2, 1e-2, 1.0), 8));
        let mut sum = 0.0;
        for_each_log_singular_point(0.37, 6, 6, |x, wa, wb| sum += wa * x.cos() + wb * f(x));
        assert_eq!(sum, integrate_log_singular(f64::cos, f, 0.37, 6, 6));
    }
}
