//! Time functions `g(t)` that scale loads and prescribed motions (SPEC §1.4).
//!
//! A load is `F(t) = F̂ g(t)`; a prescribed displacement is `û g(t)`; a
//! prescribed velocity is `v̂ g(t)`, whose displacement is `v̂ ∫₀ᵗ g`.

use serde::{Deserialize, Serialize};

use crate::error::InputError;

/// The shape of a load or motion in time. `t` in s.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum TimeFn {
    /// `g = 1` for all t.
    #[default]
    Constant,
    /// `g = 1` for `t0 ≤ t ≤ t1`, else 0 (`t1` may be omitted: on forever).
    Step {
        /// Switch-on time, s.
        #[serde(default)]
        t0: f64,
        /// Switch-off time, s.
        #[serde(default = "infinity")]
        t1: f64,
    },
    /// 0 before `t0`, linear to 1 at `t1`, 1 after.
    Ramp {
        /// Start of the ramp, s.
        #[serde(default)]
        t0: f64,
        /// End of the ramp, s.
        t1: f64,
    },
    /// `g = sin(ω t + φ)`.
    Harmonic {
        /// Circular frequency ω, rad/s.
        omega: f64,
        /// Phase φ, rad.
        #[serde(default)]
        phase: f64,
    },
    /// Piecewise linear through `[[t, g], ...]`, constant beyond the ends.
    Table {
        /// Points `(t, g)` with strictly increasing t.
        points: Vec<[f64; 2]>,
    },
}

fn infinity() -> f64 {
    f64::INFINITY
}

impl TimeFn {
    /// `g(t)`.
    pub fn value(&self, t: f64) -> f64 {
        match *self {
            Self::Constant => 1.0,
            Self::Step { t0, t1 } => {
                if t >= t0 && t <= t1 {
                    1.0
                } else {
                    0.0
                }
            }
            Self::Ramp { t0, t1 } => ((t - t0) / (t1 - t0)).clamp(0.0, 1.0),
            Self::Harmonic { omega, phase } => (omega * t + phase).sin(),
            Self::Table { ref points } => table_value(points, t),
        }
    }

    /// `∫₀ᵗ g(s) ds` (for prescribed velocities).
    pub fn integral(&self, t: f64) -> f64 {
        match *self {
            Self::Constant => t,
            Self::Step { t0, t1 } => (t.min(t1) - t0.max(0.0)).max(0.0),
            Self::Ramp { t0, t1 } => {
                let lin = |s: f64| {
                    // ∫ of the ramp from -∞ to s (zero before t0).
                    if s <= t0 {
                        0.0
                    } else if s <= t1 {
                        0.5 * (s - t0).powi(2) / (t1 - t0)
                    } else {
                        0.5 * (t1 - t0) + (s - t1)
                    }
                };
                lin(t) - lin(0.0)
            }
            Self::Harmonic { omega, phase } => (phase.cos() - (omega * t + phase).cos()) / omega,
            Self::Table { ref points } => table_integral(points, t),
        }
    }

    /// Checks the parameters; `key` is the path of this function in the case.
    pub fn validate(&self, key: &str) -> Result<(), InputError> {
        let finite = |name: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(InputError::new(
                    format!("{key}.{name}"),
                    format!("must be finite, got {v}"),
                ))
            }
        };
        match *self {
            Self::Constant => Ok(()),
            Self::Step { t0, t1 } => {
                finite("t0", t0)?;
                if t1.is_nan() || t1 < t0 {
                    return Err(InputError::new(
                        format!("{key}.t1"),
                        format!("must be >= t0 = {t0}, got {t1}"),
                    ));
                }
                Ok(())
            }
            Self::Ramp { t0, t1 } => {
                finite("t0", t0)?;
                finite("t1", t1)?;
                if t1 <= t0 {
                    return Err(InputError::new(
                        format!("{key}.t1"),
                        format!("must be > t0 = {t0}, got {t1}"),
                    ));
                }
                Ok(())
            }
            Self::Harmonic { omega, phase } => {
                finite("omega", omega)?;
                finite("phase", phase)?;
                if omega == 0.0 {
                    return Err(InputError::new(
                        format!("{key}.omega"),
                        "must be non-zero (use kind = \"constant\" for a static load)",
                    ));
                }
                Ok(())
            }
            Self::Table { ref points } => {
                if points.is_empty() {
                    return Err(InputError::new(
                        format!("{key}.points"),
                        "needs at least one [t, g] pair",
                    ));
                }
                for (i, p) in points.iter().enumerate() {
                    if !p[0].is_finite() || !p[1].is_finite() {
                        return Err(InputError::new(
                            format!("{key}.points[{i}]"),
                            format!("must be finite, got [{}, {}]", p[0], p[1]),
                        ));
                    }
                    if i > 0 && p[0] <= points[i - 1][0] {
                        return Err(InputError::new(
                            format!("{key}.points[{i}]"),
                            format!("times must increase strictly, got {} after {}", p[0], points[i - 1][0]),
                        ));
                    }
                }
                Ok(())
            }
        }
    }
}

fn table_value(points: &[[f64; 2]], t: f64) -> f64 {
    let (first, last) = (points[0], points[points.len() - 1]);
    if t <= first[0] {
        return first[1];
    }
    if t >= last[0] {
        return last[1];
    }
    let k = points.partition_point(|p| p[0] <= t);
    let (a, b) = (points[k - 1], points[k]);
    a[1] + (b[1] - a[1]) * (t - a[0]) / (b[0] - a[0])
}

/// `∫₀ᵗ` of the piecewise linear table (constant extension beyond the ends).
fn table_integral(points: &[[f64; 2]], t: f64) -> f64 {
    // Integrate from 0 to t by summing the exact trapezoids between breakpoints.
    let (lo, hi, sign) = if t >= 0.0 { (0.0, t, 1.0) } else { (t, 0.0, -1.0) };
    let mut knots: Vec<f64> = vec![lo];
    knots.extend(points.iter().map(|p| p[0]).filter(|&s| s > lo && s < hi));
    knots.push(hi);
    let sum: f64 = knots
        .windows(2)
        .map(|w| 0.5 * (w[1] - w[0]) * (table_value(points, w[0]) + table_value(points, w[1])))
        .sum();
    sign * sum
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Midpoint-rule integral of `g` on [0, t] with n panels (reference).
    fn numeric_integral(g: &TimeFn, t: f64, n: usize) -> f64 {
        let h = t / n as f64;
        (0..n).map(|k| g.value((k as f64 + 0.5) * h) * h).sum()
    }

    #[test]
    fn values() {
        let step = TimeFn::Step { t0: 0.0, t1: 0.5 };
        assert_eq!(step.value(0.0), 1.0);
        assert_eq!(step.value(0.5), 1.0);
        assert_eq!(step.value(0.5000001), 0.0);
        let ramp = TimeFn::Ramp { t0: 1.0, t1: 3.0 };
        assert_eq!(ramp.value(2.0), 0.5);
        assert_eq!(ramp.value(5.0), 1.0);
        let table = TimeFn::Table {
            points: vec![[0.0, 0.0], [1.0, 2.0], [2.0, 0.0]],
        };
        assert_eq!(table.value(0.5), 1.0);
        assert_eq!(table.value(1.5), 1.0);
        assert_eq!(table.value(9.0), 0.0);
    }

    #[test]
    fn integrals_match_quadrature() {
        // The midpoint rule with 2e5 panels is accurate to ~1e-9 here for the
        // smooth functions and exact up to one panel (~1e-5) across a jump.
        let fns = [
            TimeFn::Constant,
            TimeFn::Step { t0: 0.2, t1: 0.5 },
            TimeFn::Ramp { t0: 0.1, t1: 0.4 },
            TimeFn::Harmonic {
                omega: 27.0,
                phase: 0.3,
            },
            TimeFn::Table {
                points: vec![[-1.0, 1.0], [0.3, 2.0], [0.6, -1.0]],
            },
        ];
        for g in &fns {
            let exact = g.integral(0.8);
            let num = numeric_integral(g, 0.8, 200_000);
            assert!((exact - num).abs() < 2e-5, "{g:?}: {exact} vs {num}");
        }
    }

    #[test]
    fn validation_names_the_key() {
        let err = TimeFn::Ramp { t0: 1.0, t1: 1.0 }.validate("load[0].time").unwrap_err();
        assert_eq!(err.key, "load[0].time.t1");
        let err = TimeFn::Table {
            points: vec![[0.0, 0.0], [0.0, 1.0]],
        }
        .validate("x")
        .unwrap_err();
        assert_eq!(err.key, "x.points[1]");
    }
}
