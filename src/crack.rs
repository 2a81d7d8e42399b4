//! Crack metrics (SPEC §4): the crack path is the set of nodes with damage
//! φ ≥ 0.35. The tracked crack is the one grown from the first notch: the
//! damaged zone (φ ≥ [`ZONE_DAMAGE`]) splits into cracks, pieces whose
//! nodes are linked as lattice neighbours (closer than [`LINK_SPACINGS`]
//! spacings), and the tracked one holds a zone node within δ of the notch
//! tip (the interior end of the first pre-crack; without one, the crack of
//! the path node nearest to the first damaged nodes). Its tip is its path
//! node farthest from the notch tip; the tip's distance over time gives the
//! tip speed; a branch is where a vertical lattice line ahead of the notch
//! tip crosses two separate runs of its path nodes. Another notch's crack,
//! or a spall from an edge, is another piece and is never taken for the tip.

use crate::geometry::Point;
use crate::model::Model;
use crate::output::summary::CrackSummary;

/// Damage from which a node belongs to the crack path.
pub const PATH_DAMAGE: f64 = 0.35;

/// Damage from which a node belongs to a crack's zone, through which the
/// crack's path nodes are connected.
///
/// The path alone is not a connected band of nodes. On Kalthoff–Winkler
/// BEM-PD at Δx = 2 mm (δ = 3Δx) the path nodes of each inclined crack step
/// (2, 1)Δx apart in places, the nodes between them at 0.2 ≤ φ < 0.35; at
/// 1.25 mm the crack's first 8Δx from the notch tip are a band of nodes at
/// φ = 0.27–0.34, no path node within 10 mm of the tip. A straight cut
/// through a family of radius δ = 3Δx takes the fraction
/// (acos a − a√(1 − a²))/π of its area (φ weighs bonds by volume) from a
/// node at a distance aδ: 0.39 at 0.5Δx, 0.29 at Δx, 0.20 at 1.5Δx. The
/// nodes at φ ≥ 0.2 are those within about 1.5Δx of the crack, a band 3Δx
/// wide whose lattice neighbours touch in any direction. At every field
/// output of those two runs and of full PD at 1 mm it holds each crack's
/// path nodes in one piece, apart from the other crack's; on the notched
/// plate (one crack, branching) all path nodes are one piece.
pub const ZONE_DAMAGE: f64 = 0.2;

/// Zone nodes closer than this many lattice spacings Δx are connected:
/// more than the √2 Δx of diagonal neighbours (a band of zone nodes in any
/// direction is connected through them), less than 2Δx, so that two zones
/// with a row of intact nodes between them stay apart.
pub const LINK_SPACINGS: f64 = 1.5;

/// One sample of the crack tip.
#[derive(Debug, Clone, Copy)]
pub struct TipSample {
    /// Time, s.
    pub t: f64,
    /// Tip position, m (None while the tracked crack has no path node).
    pub tip: Option<[f64; 2]>,
    /// Distance of the tip from the notch tip, m.
    pub distance: f64,
    /// Bonds broken so far.
    pub broken: usize,
    /// Path nodes (of every crack).
    pub path_nodes: usize,
}

/// The damaged zone of a damage field split into its cracks: zone nodes
/// (φ ≥ [`ZONE_DAMAGE`]) closer than `link` are one crack. The zone nodes
/// are hashed into square cells of side `link` (sorted by cell, so a cell's
/// nodes are one slice), and a node's neighbours are found in the 3 × 3
/// cells around it: marking a crack of z zone nodes costs O(z log z), not
/// O(z²). The buffers are kept between calls, so sampling every few steps
/// does not allocate once they have grown to the zone's size.
#[derive(Debug, Clone, Default)]
pub struct Cracks {
    /// Distance below which two zone nodes are connected, m.
    pub link: f64,
    /// A notch's crack is the cracks holding a zone node within this
    /// distance of its tip (the horizon δ), m.
    pub seed_radius: f64,
    /// The zone nodes (indices into the node list).
    zone: Vec<usize>,
    /// Whether each zone node is a path node.
    on_path: Vec<bool>,
    /// Path nodes among them.
    n_path: usize,
    /// (cell, position in `zone`), sorted.
    cells: Vec<([i64; 2], usize)>,
    /// Whether each zone node is in the marked crack.
    marked: Vec<bool>,
    /// Flood-fill stack of positions in `zone`.
    stack: Vec<usize>,
}

impl Cracks {
    /// Zone nodes linked at `link` (m), a notch's crack seeded within
    /// `seed_radius` (m) of its tip.
    pub fn new(link: f64, seed_radius: f64) -> Self {
        Self {
            link,
            seed_radius,
            ..Self::default()
        }
    }

    /// Takes the zone and path nodes of `damage` (nodes `0..damage.len()`)
    /// and hashes them; nothing is marked.
    pub fn collect(&mut self, nodes: &[Point], damage: &[f64]) {
        self.zone.clear();
        self.zone
            .extend((0..damage.len()).filter(|&k| damage[k] >= ZONE_DAMAGE));
        self.on_path.clear();
        self.on_path.extend(self.zone.iter().map(|&k| damage[k] >= PATH_DAMAGE));
        self.n_path = self.on_path.iter().filter(|&&p| p).count();
        let link = self.link;
        self.cells.clear();
        self.cells.extend(
            self.zone
                .iter()
                .enumerate()
                .map(|(pos, &k)| (cell(nodes[k], link), pos)),
        );
        self.cells.sort_unstable();
        self.marked.clear();
        self.marked.resize(self.zone.len(), false);
    }

    /// The path nodes collected last.
    pub fn path(&self) -> impl Iterator<Item = usize> + '_ {
        self.zone.iter().zip(&self.on_path).filter(|(_, &p)| p).map(|(&k, _)| k)
    }

    /// The number of path nodes collected last.
    pub fn n_path(&self) -> usize {
        self.n_path
    }

    /// Marks the crack at `p`: with `notch`, the cracks holding a zone node
    /// within `seed_radius` of the notch tip `p`, else the crack holding the
    /// path node nearest to `p`. Anything marked before is unmarked.
    /// Returns whether anything is marked.
    pub fn mark_crack_at(&mut self, nodes: &[Point], p: [f64; 2], notch: bool) -> bool {
        self.marked.fill(false);
        self.stack.clear();
        let dist = |k: usize| (nodes[k].x - p[0]).hypot(nodes[k].y - p[1]);
        if notch {
            for (pos, &k) in self.zone.iter().enumerate() {
                if dist(k) <= self.seed_radius {
                    self.marked[pos] = true;
                    self.stack.push(pos);
                }
            }
        } else if let Some(pos) = (0..self.zone.len())
            .filter(|&pos| self.on_path[pos])
            .min_by(|&a, &b| dist(self.zone[a]).total_cmp(&dist(self.zone[b])))
        {
            self.marked[pos] = true;
            self.stack.push(pos);
        }
        let any = !self.stack.is_empty();
        self.flood(nodes);
        any
    }

    /// Marks every zone node connected to a node on the stack.
    fn flood(&mut self, nodes: &[Point]) {
        let link2 = self.link * self.link;
        while let Some(pos) = self.stack.pop() {
            let a = nodes[self.zone[pos]];
            let [cx, cy] = cell(a, self.link);
            for ix in cx - 1..=cx + 1 {
                // cells (ix, cy − 1 ..= cy + 1) are one slice of the sorted list
                let lo = self.cells.partition_point(|e| e.0 < [ix, cy - 1]);
                let hi = self.cells.partition_point(|e| e.0 <= [ix, cy + 1]);
                for &(_, q) in &self.cells[lo..hi] {
                    let b = nodes[self.zone[q]];
                    if !self.marked[q] && (b.x - a.x).powi(2) + (b.y - a.y).powi(2) < link2 {
                        self.marked[q] = true;
                        self.stack.push(q);
                    }
                }
            }
        }
    }

    /// The path nodes of the marked crack.
    pub fn marked_path(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.zone.len())
            .filter(|&pos| self.marked[pos] && self.on_path[pos])
            .map(|pos| self.zone[pos])
    }
}

/// The cell of side `link` holding `p`.
fn cell(p: Point, link: f64) -> [i64; 2] {
    [(p.x / link).floor() as i64, (p.y / link).floor() as i64]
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
    /// The cracks (the link and seed distances, and the buffers).
    pub cracks: Cracks,
}

impl CrackTracker {
    /// A tracker for `model`: the reference point is the interior end of
    /// the first pre-crack (an end on the body's boundary is the notch
    /// mouth); `spacing` is the lattice spacing (speeds are measured over
    /// 5 spacings of tip travel, which smooths the lattice's steps). Zone
    /// nodes are linked at [`LINK_SPACINGS`] times the PD lattice spacing
    /// (the largest, with several PD regions: a crack is never cut into
    /// pieces) and a notch's crack is seeded within the largest horizon of
    /// its tip.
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
        // the PD lattice (BEM regions have no horizon)
        let pd = || model.regions.iter().filter(|r| r.horizon > 0.0);
        let lattice = pd().map(|r| r.spacing).fold(0.0, f64::max);
        let lattice = if lattice > 0.0 { lattice } else { spacing };
        let horizon = pd().map(|r| r.horizon).fold(0.0, f64::max);
        let horizon = if horizon > 0.0 { horizon } else { 3.0 * lattice };
        let mut tracker = Self::for_notches(notches, lattice, horizon, angle_length);
        tracker.speed_window = 5.0 * spacing;
        tracker
    }

    /// A tracker for the notches `(tip, unit direction)` (the first is the
    /// tracked one; none: the reference is set by the first damaged
    /// nodes) on a lattice of `spacing` (m) with horizon `horizon` (m).
    pub fn for_notches(notches: Vec<([f64; 2], [f64; 2])>, spacing: f64, horizon: f64, angle_length: f64) -> Self {
        Self {
            reference: notches.first().map(|n| n.0),
            samples: Vec::new(),
            speed_window: 5.0 * spacing,
            notches,
            angle_length,
            cracks: Cracks::new(LINK_SPACINGS * spacing, horizon),
        }
    }

    /// The angle between each notch's direction and the straight line
    /// through its tip fitted (least squares, perpendicular distances) to
    /// the nodes of that notch's crack within `angle_length` of the tip, in
    /// degrees, averaged over the notches that have a crack; None without
    /// one. A node of another crack (another notch's, a spall) does not
    /// count, however near.
    pub fn angle_deg(&self, nodes: &[Point], damage: &[f64]) -> Option<f64> {
        let mut cracks = self.cracks.clone();
        cracks.collect(nodes, damage);
        self.angle_deg_of(&mut cracks, nodes)
    }

    /// [`Self::angle_deg`] over the damage `cracks` has collected.
    fn angle_deg_of(&self, cracks: &mut Cracks, nodes: &[Point]) -> Option<f64> {
        let mut angles = Vec::with_capacity(self.notches.len());
        for &(tip, dir) in &self.notches {
            if cracks.mark_crack_at(nodes, tip, true) {
                let points = cracks.marked_path().map(|k| nodes[k].to_array());
                angles.extend(fit_angle(points, tip, dir, self.angle_length));
            }
        }
        (!angles.is_empty()).then(|| angles.iter().sum::<f64>() / angles.len() as f64)
    }

    /// Marks the tracked crack in `cracks` (collected); the reference
    /// point if anything is marked.
    fn mark_tracked(&self, cracks: &mut Cracks, nodes: &[Point]) -> Option<[f64; 2]> {
        self.reference
            .filter(|&r| cracks.mark_crack_at(nodes, r, !self.notches.is_empty()))
    }

    /// Records the tip at time t from the damage of the real nodes
    /// (`damage[k]` of `nodes[k]`).
    pub fn sample(&mut self, nodes: &[Point], t: f64, damage: &[f64], broken: usize) {
        let mut cracks = std::mem::take(&mut self.cracks);
        cracks.collect(nodes, damage);
        if self.reference.is_none() && cracks.n_path() > 0 {
            // no pre-crack: the first damaged nodes' centroid
            let n = cracks.n_path() as f64;
            let c = cracks
                .path()
                .fold([0.0, 0.0], |a, k| [a[0] + nodes[k].x, a[1] + nodes[k].y]);
            self.reference = Some([c[0] / n, c[1] / n]);
        }
        let mut best: Option<([f64; 2], f64)> = None;
        if let Some(r) = self.mark_tracked(&mut cracks, nodes) {
            for k in cracks.marked_path() {
                let p = nodes[k].to_array();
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
            path_nodes: cracks.n_path(),
        });
        self.cracks = cracks;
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

    /// The metrics of the run, with `damage` the final damage: the branch
    /// is looked for on the tracked crack only, the angle on each notch's
    /// own crack.
    pub fn summary(&self, nodes: &[Point], damage: &[f64], first_break_time: Option<f64>) -> CrackSummary {
        let mut cracks = self.cracks.clone();
        cracks.collect(nodes, damage);
        let branch_x = self.reference.and_then(|r| {
            let mut on = vec![false; damage.len()];
            if self.mark_tracked(&mut cracks, nodes).is_some() {
                cracks.marked_path().for_each(|k| on[k] = true);
            }
            branch_x_where(nodes, &on, r)
        });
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
            angle_deg: self.angle_deg_of(&mut cracks, nodes),
        }
    }
}

/// The smallest x ahead of `reference` (in +x) at which the column of
/// lattice nodes holds two separate runs of path nodes (at least one node
/// off the path between them).
pub fn branch_x(nodes: &[Point], damage: &[f64], reference: [f64; 2]) -> Option<f64> {
    let on: Vec<bool> = damage.iter().map(|&d| d >= PATH_DAMAGE).collect();
    branch_x_where(nodes, &on, reference)
}

/// [`branch_x`] with the path given node by node: `on[k]` for nodes
/// `0..on.len()` (the nodes of one crack, for a branch of that crack).
pub fn branch_x_where(nodes: &[Point], on: &[bool], reference: [f64; 2]) -> Option<f64> {
    let mut columns: Vec<(f64, Vec<(f64, bool)>)> = Vec::new();
    let mut keyed: Vec<(f64, f64, bool)> = (0..on.len())
        .filter(|&k| nodes[k].x > reference[0])
        .map(|k| (nodes[k].x, nodes[k].y, on[k]))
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
pub fn crack_angle(nodes: &[Point], damage: &[f64], tip: [f64; 2], dir: [f64; 2], length: f64) -> Option<f64> {
    let points = (0..damage.len())
        .filter(|&k| damage[k] >= PATH_DAMAGE)
        .map(|k| nodes[k].to_array());
    fit_angle(points, tip, dir, length)
}

/// [`crack_angle`] of the path nodes at `points` (those within `length` of
/// `tip` count).
pub fn fit_angle(points: impl Iterator<Item = [f64; 2]>, tip: [f64; 2], dir: [f64; 2], length: f64) -> Option<f64> {
    let (mut sxx, mut sxy, mut syy, mut mean, mut n) = (0.0, 0.0, 0.0, [0.0, 0.0], 0usize);
    for q in points {
        let p = [q[0] - tip[0], q[1] - tip[1]];
        if p[0].hypot(p[1]) <= length {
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
            cracks: Cracks::default(),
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

    /// A square lattice of spacing 1 mm, `nx` × `ny` nodes; node (i, j) is
    /// `nodes[j * nx + i]`.
    fn lattice_mm(nx: usize, ny: usize) -> Vec<Point> {
        (0..ny)
            .flat_map(|j| (0..nx).map(move |i| Point::new(1e-3 * i as f64, 1e-3 * j as f64)))
            .collect()
    }

    #[test]
    fn the_tip_follows_the_first_notchs_crack_when_the_second_one_is_ahead() {
        // 60 × 30 nodes, Δx = 1 mm, δ = 3 mm; two notches pointing down (0, −1)
        // with their tips at (20, 20) and (40, 20) mm. The first notch's crack
        // runs down-left along a line of slope 1/2 as at Kalthoff–Winkler at
        // 2 mm: from t = 6 µs, the notch-tip node at φ = 0.3 (the zone, not the
        // path, as at 1.25 mm), then every µs one more path node (−2, −1) mm
        // further (√5 Δx apart, linked through a zone node at φ = 0.25 between
        // them): √5 mm/µs = 2236.07 m/s. The second crack starts at t = 0, runs
        // straight down at 2 mm/µs and ends longer (19 mm against 17.9 mm),
        // always farther from the first notch tip. Sampled every 0.5 µs;
        // windows of 5 mm: the speed is the first crack's, and the tip is on it
        // (none before its first path node).
        let (nx, ny) = (60, 30);
        let nodes = lattice_mm(nx, ny);
        let mut tr = CrackTracker::for_notches(
            vec![([0.02, 0.02], [0.0, -1.0]), ([0.04, 0.02], [0.0, -1.0])],
            1e-3,
            3e-3,
            0.02,
        );
        for s in 0..60 {
            let t = 0.5e-6 * s as f64;
            let mut damage = vec![0.1; nx * ny];
            // first crack: node k from t = (k + 6) µs, i.e. s ≥ 2k + 12
            for k in (0..=8).filter(|&k| s >= 2 * k + 12) {
                if k == 0 {
                    damage[20 * nx + 20] = 0.3;
                } else {
                    damage[(20 - k) * nx + 20 - 2 * k] = 0.5;
                    damage[(20 - k) * nx + 21 - 2 * k] = 0.25;
                }
            }
            // second crack: node k from t = k/2 µs, i.e. s ≥ k
            for k in (0..=19).filter(|&k| s >= k) {
                damage[(20 - k) * nx + 40] = 0.5;
            }
            tr.sample(&nodes, t, &damage, s);
            let last = tr.samples.last().unwrap();
            match s.checked_sub(14).map(|ds| (ds / 2 + 1).min(8)) {
                None => assert!(last.tip.is_none() && last.distance == 0.0, "{s}: {last:?}"),
                Some(k) => {
                    let want = [1e-3 * (20 - 2 * k) as f64, 1e-3 * (20 - k) as f64];
                    let got = last.tip.unwrap();
                    assert!(
                        (got[0] - want[0]).abs() < 1e-12 && (got[1] - want[1]).abs() < 1e-12,
                        "{s}: {got:?}"
                    );
                }
            }
        }
        let v = tr.tip_speed_max().unwrap();
        assert!((v - 5f64.sqrt() * 1e3).abs() < 1e-6, "{v}");
    }

    #[test]
    fn a_spall_far_from_the_notch_never_becomes_the_tip() {
        // 60 × 30 nodes, Δx = 1 mm; a notch from the left edge with its tip at
        // (20, 15) mm pointing +x; its crack runs along y = 15 mm, one node per
        // µs from t = 0 to 20 µs: 1000 m/s. From t = 3 µs a spall crack grows
        // up from the bottom edge at x = 50 mm, a 3-node-wide band one row per
        // µs: 34 mm and more from the notch tip, beyond the crack's 20 mm.
        // The same without the pre-crack (the reference is the first damaged
        // node, the notch tip): the tip stays on the crack, the speed is
        // 1000 m/s.
        let (nx, ny) = (60, 30);
        let nodes = lattice_mm(nx, ny);
        let notched = CrackTracker::for_notches(vec![([0.02, 0.015], [1.0, 0.0])], 1e-3, 3e-3, 0.02);
        let plain = CrackTracker::for_notches(Vec::new(), 1e-3, 3e-3, 0.02);
        for mut tr in [notched, plain] {
            for s in 0..50 {
                let t = 0.5e-6 * s as f64;
                let mut damage = vec![0.0; nx * ny];
                for k in (0..=20).filter(|&k| s >= 2 * k) {
                    damage[15 * nx + 20 + k] = 0.4;
                }
                for j in (0..=12).filter(|&j| s >= 2 * j + 6) {
                    for i in 49..=51 {
                        damage[j * nx + i] = 0.9;
                    }
                }
                tr.sample(&nodes, t, &damage, s);
                let (k, last) = ((s / 2).min(20), tr.samples.last().unwrap());
                let got = last.tip.unwrap();
                assert!(
                    (got[0] - 1e-3 * (20 + k) as f64).abs() < 1e-12 && (got[1] - 0.015).abs() < 1e-12,
                    "{s}: {got:?}"
                );
                assert!((last.distance - 1e-3 * k as f64).abs() < 1e-12, "{s}: {last:?}");
            }
            assert_eq!(tr.reference, Some([0.02, 0.015]));
            let v = tr.tip_speed_max().unwrap();
            assert!((v - 1000.0).abs() < 1e-6, "{v}");
        }
    }

    #[test]
    fn branch_and_angle_only_from_the_notchs_own_crack() {
        // the 10 × 9 lattice of the branch test, spacing 1, δ = 3, notch tip
        // (2, 4) pointing +x, with a spall of path nodes at x = 4, y = 0..=1
        // (3 spacings below the crack and √10 from the branch's (7, 2), more
        // than the 1.5 of the link: not part of the crack). Straight crack
        // along y = 4: no branch (column x = 4 crosses the crack and the
        // spall: two runs, which branch_x of all path nodes takes for a
        // branch) and an angle of 0° (exact: the fitted nodes are collinear
        // with the tip). Branched crack (split at x = 6): the branch at 6, not
        // the spall's 4.
        let nodes: Vec<Point> = (0..9)
            .flat_map(|j| (0..10).map(move |i| Point::new(i as f64, j as f64)))
            .collect();
        let spall = |i: usize, j: usize| i == 4 && j <= 1;
        let field = |on: &dyn Fn(usize, usize) -> bool| -> Vec<f64> {
            (0..90)
                .map(|k| {
                    if on(k % 10, k / 10) || spall(k % 10, k / 10) {
                        0.5
                    } else {
                        0.1
                    }
                })
                .collect()
        };
        let tr = CrackTracker::for_notches(vec![([2.0, 4.0], [1.0, 0.0])], 1.0, 3.0, 20.0);
        let straight = field(&|i, j| (3..=9).contains(&i) && j == 4);
        assert_eq!(branch_x(&nodes, &straight, [2.0, 4.0]), Some(4.0));
        let s = tr.summary(&nodes, &straight, None);
        assert_eq!(s.branch_x, None);
        assert!(s.angle_deg.unwrap().abs() < 1e-9, "{:?}", s.angle_deg);
        assert!(crack_angle(&nodes, &straight, [2.0, 4.0], [1.0, 0.0], 20.0).unwrap() > 1.0);
        let branched = field(&|i, j| matches!((i, j), (3..=5, 4) | (6, 3) | (6, 5) | (7, 2) | (7, 6)));
        assert_eq!(tr.summary(&nodes, &branched, None).branch_x, Some(6.0));
    }
}
