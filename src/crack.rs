//! Crack metrics (SPEC §4): the crack path is the set of nodes with damage
//! φ ≥ 0.35; its tip is the path node farthest from the notch tip (the
//! interior end of the first pre-crack, else the first broken bond); the
//! tip's distance over time gives the tip speed; a branch is where a
//! vertical lattice line ahead of the notch tip crosses two separate runs of
//! path nodes.

use crate::model::Model;
use crate::output::summary::CrackSummary;

/// Damage from which a node belongs to the crack path.
pub const PATH_DAMAGE: f64 = 0.35;

/// One sample of the crack tip.
#[derive(Debug, Clone, Copy)]
pub struct TipSample {
    /// Time, s.
    pub t: f64,
    /// Tip position, m (None before the first path node).
    pub tip: Option<[f64; 2]>,
    /// Distance of the tip from the notch tip, m.
    pub distance: f64,
    /// Bonds broken so far.
    pub broken: usize,
    /// Path nodes.
    pub path_nodes: usize,
}

/// Follows the crack tip through a run.
#[derive(Debug, Clone)]
pub struct CrackTracker {
    /// The notch tip (reference point), m; None until known.
    pub reference: Option<[f64; 2]>,
    /// Samples, in time order.
    pub samples: Vec<TipSample>,
    /// Window of tip travel over which a speed is measured, m.
    pub speed_window: f64,
    /// Each pre-crack's notch tip and unit direction (mouth → tip).
    pub notches: Vec<([f64; 2], [f64; 2])>,
    /// Path length fitted for the crack angle, m.
    pub angle_length: f64,
}

impl CrackTracker {
    /// A tracker for `model`: the reference point is the interior end of
    /// the first pre-crack (an end on the body's boundary is the notch
    /// mouth); `spacing` is the lattice spacing (speeds are measured over
    /// 5 spacings of tip travel, which smooths the lattice's steps).
    pub fn new(model: &Model, precracks: &[[[f64; 2]; 2]], spacing: f64, angle_length: f64) -> Self {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for q in &model.nodes[..model.n_real] {
            lo = [lo[0].min(q.x), lo[1].min(q.y)];
            hi = [hi[0].max(q.x), hi[1].max(q.y)];
        }
        let tip_and_mouth = |c: &[[f64; 2]; 2]| {
            let on_boundary = |p: [f64; 2]| {
                (p[0] - lo[0]).abs() < spacing
                    || (p[0] - hi[0]).abs() < spacing
                    || (p[1] - lo[1]).abs() < spacing
                    || (p[1] - hi[1]).abs() < spacing
            };
            if on_boundary(c[0]) {
                (c[1], c[0])
            } else {
                (c[0], c[1])
            }
        };
        let notches: Vec<([f64; 2], [f64; 2])> = precracks
            .iter()
            .map(|c| {
                let (tip, mouth) = tip_and_mouth(c);
                let (dx, dy) = (tip[0] - mouth[0], tip[1] - mouth[1]);
                let l = dx.hypot(dy);
                (tip, [dx / l, dy / l])
            })
            .collect();
        // the reference point: the first notch's tip
        let reference = notches.first().map(|n: &([f64; 2], [f64; 2])| n.0);
        Self {
            reference,
            samples: Vec::new(),
            speed_window: 5.0 * spacing,
            notches,
            angle_length,
        }
    }

    /// The angle between each notch's direction and the straight line
    /// through its tip fitted (least squares, perpendicular distances) to
    /// the path nodes within `angle_length` of the tip, in degrees, averaged
    /// over the notches that have a crack; None without one.
    pub fn angle_deg(&self, nodes: &[crate::geometry::Point], damage: &[f64]) -> Option<f64> {
        let angles: Vec<f64> = self
            .notches
            .iter()
            .filter_map(|&(tip, dir)| crack_angle(nodes, damage, tip, dir, self.angle_length))
            .collect();
        (!angles.is_empty()).then(|| angles.iter().sum::<f64>() / angles.len() as f64)
    }

    /// Records the tip at time t from the damage of the real nodes.
    pub fn sample(&mut self, model: &Model, t: f64, damage: &[f64], broken: usize) {
        let path: Vec<usize> = (0..damage.len()).filter(|&k| damage[k] >= PATH_DAMAGE).collect();
        if self.reference.is_none() && !path.is_empty() {
            // no pre-crack: the first damaged nodes' centroid
            let n = path.len() as f64;
            let c = path
                .iter()
                .fold([0.0, 0.0], |a, &k| [a[0] + model.nodes[k].x, a[1] + model.nodes[k].y]);
            self.reference = Some([c[0] / n, c[1] / n]);
        }
        let mut best: Option<([f64; 2], f64)> = None;
        if let Some(r) = self.reference {
            for &k in &path {
                let p = [model.nodes[k].x, model.nodes[k].y];
                let d = (p[0] - r[0]).hypot(p[1] - r[1]);
                if best.is_none_or(|(_, bd)| d > bd) {
                    best = Some((p, d));
                }
            }
        }
        self.samples.push(TipSample {
            t,
            tip: best.map(|b| b.0),
            distance: best.map_or(0.0, |b| b.1),
            broken,
            path_nodes: path.len(),
        });
    }

    /// Largest tip speed, m/s: tip travel of one window divided by the time
    /// it took, over successive windows (the distance only grows here: the
    /// running maximum of the samples is used).
    pub fn tip_speed_max(&self) -> Option<f64> {
        let mut reach: Vec<(f64, f64)> = Vec::new(); // (running max distance, t)
        let mut m = 0.0;
        for s in &self.samples {
            if s.distance > m {
                m = s.distance;
                reach.push((m, s.t));
            }
        }
        let mut best: Option<f64> = None;
        for (i, &(d0, t0)) in reach.iter().enumerate() {
            if let Some(&(d1, t1)) = reach[i..].iter().find(|(d, _)| *d >= d0 + self.speed_window) {
                if t1 > t0 {
                    let v = (d1 - d0) / (t1 - t0);
                    best = Some(best.map_or(v, |b: f64| b.max(v)));
                }
            }
        }
        best
    }

    /// The metrics of the run, with `damage` the final damage.
    pub fn summary(&self, model: &Model, damage: &[f64], first_break_time: Option<f64>) -> CrackSummary {
        let branch_x = self.reference.and_then(|r| branch_x(&model.nodes, damage, r));
        let branch_time = branch_x.and_then(|bx| {
            self.samples
                .iter()
                .find(|s| s.tip.is_some_and(|p| p[0] >= bx - 1e-12))
                .map(|s| s.t)
        });
        CrackSummary {
            first_break_time,
            branch_time,
            branch_x,
            tip_speed_max: self.tip_speed_max(),
            angle_deg: self.angle_deg(&model.nodes, damage),
        }
    }
}

/// The smallest x ahead of `reference` (in +x) at which the column of
/// lattice nodes holds two separate runs of path nodes (at least one node
/// off the path between them).
pub fn branch_x(nodes: &[crate::geometry::Point], damage: &[f64], reference: [f64; 2]) -> Option<f64> {
    let mut columns: Vec<(f64, Vec<(f64, bool)>)> = Vec::new();
    let mut keyed: Vec<(f64, f64, bool)> = (0..damage.len())
        .filter(|&k| nodes[k].x > reference[0])
        .map(|k| (nodes[k].x, nodes[k].y, damage[k] >= PATH_DAMAGE))
        .collect();
    keyed.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    for (x, y, on) in keyed {
        match columns.last_mut() {
            Some((cx, col)) if (x - *cx).abs() <= 1e-9 * x.abs().max(1e-9) => col.push((y, on)),
            _ => columns.push((x, vec![(y, on)])),
        }
    }
    columns.into_iter().find_map(|(x, col)| {
        // runs of path nodes along the column
        let mut runs = 0;
        let mut inside = false;
        for &(_, on) in &col {
            if on && !inside {
                runs += 1;
            }
            inside = on;
        }
        (runs >= 2).then_some(x)
    })
}

/// The angle (degrees) between the notch direction `dir` and the line
/// through `tip` fitted to the path nodes within `length` of it: the
/// principal axis of `Σ (p − tip)(p − tip)ᵀ`, oriented towards the nodes.
pub fn crack_angle(
    nodes: &[crate::geometry::Point],
    damage: &[f64],
    tip: [f64; 2],
    dir: [f64; 2],
    length: f64,
) -> Option<f64> {
    let (mut sxx, mut sxy, mut syy, mut mean, mut n) = (0.0, 0.0, 0.0, [0.0, 0.0], 0usize);
    for (k, &d) in damage.iter().enumerate() {
        let p = [nodes[k].x - tip[0], nodes[k].y - tip[1]];
        if d >= PATH_DAMAGE && p[0].hypot(p[1]) <= length {
            sxx += p[0] * p[0];
            sxy += p[0] * p[1];
            syy += p[1] * p[1];
            mean = [mean[0] + p[0], mean[1] + p[1]];
            n += 1;
        }
    }
    if n < 3 {
        return None;
    }
    // principal eigenvector of [[sxx, sxy], [sxy, syy]]
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let mut a = [theta.cos(), theta.sin()];
    if a[0] * mean[0] + a[1] * mean[1] < 0.0 {
        a = [-a[0], -a[1]];
    }
    Some((a[0] * dir[0] + a[1] * dir[1]).clamp(-1.0, 1.0).acos().to_degrees())
}

/// `crack.csv`: the tip over time.
pub fn write_csv(path: &std::path::Path, tracker: &CrackTracker) -> std::io::Result<()> {
    crate::output::atomic::write_atomic_with(path, |w| {
        writeln!(w, "t,tip_x,tip_y,tip_distance,broken_bonds,path_nodes")?;
        for s in &tracker.samples {
            let (x, y) = s.tip.map_or((f64::NAN, f64::NAN), |p| (p[0], p[1]));
            writeln!(
                w,
                "{:e},{:e},{:e},{:e},{},{}",
                s.t, x, y, s.distance, s.broken, s.path_nodes
            )?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Point;

    #[test]
    fn branch_position_on_a_hand_made_damage_field() {
        // 10 × 9 lattice, spacing 1, notch tip at (2, 4): a crack along y = 4
        // from x = 3 to 5, splitting at x = 6 into y = 3 and y = 5, and at
        // x = 7 into y = 2 and y = 6.
        let nodes: Vec<Point> = (0..9)
            .flat_map(|j| (0..10).map(move |i| Point::new(i as f64, j as f64)))
            .collect();
        let on = |i: usize, j: usize| matches!((i, j), (3..=5, 4) | (6, 3) | (6, 5) | (7, 2) | (7, 6));
        let damage: Vec<f64> = (0..90).map(|k| if on(k % 10, k / 10) { 0.5 } else { 0.1 }).collect();
        assert_eq!(branch_x(&nodes, &damage, [2.0, 4.0]), Some(6.0));
        // two adjacent path nodes in a column are one run, not a branch
        let thick = |i: usize, j: usize| (3..=8).contains(&i) && (j == 4 || j == 5);
        let damage: Vec<f64> = (0..90).map(|k| if thick(k % 10, k / 10) { 0.5 } else { 0.0 }).collect();
        assert_eq!(branch_x(&nodes, &damage, [2.0, 4.0]), None);
    }

    #[test]
    fn crack_angle_of_a_straight_line_of_path_nodes() {
        // notch pointing down (0, −1) with its tip at the origin; path nodes
        // along a line at 70° from it, towards −x, every 1 mm for 30 mm, plus
        // undamaged nodes: the fitted angle is 70° (exact for collinear
        // points), and only the nodes within 20 mm count
        let (a, n) = (70f64.to_radians(), 30);
        let dir = [-(a.sin()), -(a.cos())];
        let mut nodes: Vec<Point> = (1..=n)
            .map(|k| Point::new(1e-3 * k as f64 * dir[0], 1e-3 * k as f64 * dir[1]))
            .collect();
        nodes.push(Point::new(0.01, 0.01));
        let mut damage = vec![0.5; n];
        damage.push(0.0);
        let got = crack_angle(&nodes, &damage, [0.0, 0.0], [0.0, -1.0], 0.02).unwrap();
        assert!((got - 70.0).abs() < 1e-9, "{got}");
        // fewer than three path nodes: no angle
        assert!(crack_angle(&nodes[..2], &damage[..2], [0.0, 0.0], [0.0, -1.0], 0.02).is_none());
    }

    #[test]
    fn tip_speed_over_windows_of_travel() {
        // a tip moving 1 mm per µs, then 2 mm per µs, sampled every 0.5 µs;
        // windows of 5 mm: the fastest full window measures 2 mm/µs = 2000 m/s
        let mut tr = CrackTracker {
            reference: Some([0.0, 0.0]),
            samples: Vec::new(),
            speed_window: 5e-3,
            notches: Vec::new(),
            angle_length: 0.02,
        };
        let mut d = 0.0;
        for k in 0..40 {
            let t = 0.5e-6 * k as f64;
            d += if k < 20 { 0.5e-3 } else { 1.0e-3 };
            tr.samples.push(TipSample {
                t,
                tip: Some([d, 0.0]),
                distance: d,
                broken: k,
                path_nodes: k,
            });
        }
        let v = tr.tip_speed_max().unwrap();
        assert!((v - 2000.0).abs() < 1e-6, "{v}");
    }
}
