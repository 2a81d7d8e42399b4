//! Points, axis-aligned rectangles and segments.

use crate::case::Side;

/// A point in the plane, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// x, m
    pub x: f64,
    /// y, m
    pub y: f64,
}

impl From<[f64; 2]> for Point {
    fn from(p: [f64; 2]) -> Self {
        Self { x: p[0], y: p[1] }
    }
}

impl Point {
    /// Builds a point.
    pub fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    /// Euclidean distance.
    pub fn dist(self, o: Point) -> f64 {
        (self.x - o.x).hypot(self.y - o.y)
    }

    /// As an array.
    pub fn to_array(self) -> [f64; 2] {
        [self.x, self.y]
    }
}

/// An axis-aligned rectangle `[min.x, max.x] × [min.y, max.y]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Lower-left corner.
    pub min: Point,
    /// Upper-right corner.
    pub max: Point,
}

impl Rect {
    /// Builds a rectangle from two corners.
    pub fn new(min: [f64; 2], max: [f64; 2]) -> Self {
        Self {
            min: min.into(),
            max: max.into(),
        }
    }

    /// Width × height, m².
    pub fn area(&self) -> f64 {
        (self.max.x - self.min.x) * (self.max.y - self.min.y)
    }

    /// Length of the diagonal, m.
    pub fn diameter(&self) -> f64 {
        self.min.dist(self.max)
    }

    /// True if `p` is inside or within `tol` of the rectangle.
    pub fn contains(&self, p: Point, tol: f64) -> bool {
        p.x >= self.min.x - tol && p.x <= self.max.x + tol && p.y >= self.min.y - tol && p.y <= self.max.y + tol
    }

    /// Area of the intersection.
    pub fn overlap_area(&self, o: &Rect) -> f64 {
        let w = self.max.x.min(o.max.x) - self.min.x.max(o.min.x);
        let h = self.max.y.min(o.max.y) - self.min.y.max(o.min.y);
        w.max(0.0) * h.max(0.0)
    }

    /// True if the rectangles share a piece of edge of positive length.
    pub fn touches(&self, o: &Rect) -> bool {
        let tol = 1e-9 * self.diameter().max(o.diameter());
        let w = self.max.x.min(o.max.x) - self.min.x.max(o.min.x);
        let h = self.max.y.min(o.max.y) - self.min.y.max(o.min.y);
        (w.abs() <= tol && h > tol) || (h.abs() <= tol && w > tol)
    }

    /// The piece of edge this rectangle shares with `o` (positive length),
    /// as a segment and the side of `self` it lies on.
    pub fn shared_edge(&self, o: &Rect) -> Option<(Segment, Side)> {
        if !self.touches(o) {
            return None;
        }
        let (x0, x1) = (self.min.x.max(o.min.x), self.max.x.min(o.max.x));
        let (y0, y1) = (self.min.y.max(o.min.y), self.max.y.min(o.max.y));
        let seg = Segment::new(Point::new(x0, y0), Point::new(x1, y1));
        self.edge_containing(&seg).map(|side| (seg, side))
    }

    /// Bounding box of both.
    pub fn union(&self, o: &Rect) -> Rect {
        Rect {
            min: Point::new(self.min.x.min(o.min.x), self.min.y.min(o.min.y)),
            max: Point::new(self.max.x.max(o.max.x), self.max.y.max(o.max.y)),
        }
    }

    /// The edge of this rectangle that contains the whole segment, if any.
    pub fn edge_containing(&self, s: &Segment) -> Option<Side> {
        let tol = 1e-9 * self.diameter();
        let (a, b) = (s.a, s.b);
        let within = |lo: f64, hi: f64, v: f64| v >= lo - tol && v <= hi + tol;
        let on_x = |x: f64| {
            (a.x - x).abs() <= tol
                && (b.x - x).abs() <= tol
                && within(self.min.y, self.max.y, a.y)
                && within(self.min.y, self.max.y, b.y)
        };
        let on_y = |y: f64| {
            (a.y - y).abs() <= tol
                && (b.y - y).abs() <= tol
                && within(self.min.x, self.max.x, a.x)
                && within(self.min.x, self.max.x, b.x)
        };
        if on_x(self.min.x) {
            Some(Side::Left)
        } else if on_x(self.max.x) {
            Some(Side::Right)
        } else if on_y(self.min.y) {
            Some(Side::Bottom)
        } else if on_y(self.max.y) {
            Some(Side::Top)
        } else {
            None
        }
    }
}

/// A straight segment from `a` to `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Start.
    pub a: Point,
    /// End.
    pub b: Point,
}

impl Segment {
    /// Builds a segment.
    pub fn new(a: Point, b: Point) -> Self {
        Self { a, b }
    }

    /// Length, m.
    pub fn length(&self) -> f64 {
        self.a.dist(self.b)
    }

    /// True when `p` lies on the segment: within `tol` (m) of its line and
    /// of its extent.
    pub fn contains(&self, p: [f64; 2], tol: f64) -> bool {
        let (a, b) = (self.a, self.b);
        let len = self.length();
        let t = [(b.x - a.x) / len, (b.y - a.y) / len];
        let along = (p[0] - a.x) * t[0] + (p[1] - a.y) * t[1];
        let off = ((p[0] - a.x) * t[1] - (p[1] - a.y) * t[0]).abs();
        off <= tol && along >= -tol && along <= len + tol
    }

    /// The parameter interval `[s0, s1]` (s along the segment from `a`, m)
    /// that the axis-aligned interval `[lo, hi]` of the coordinate `axis`
    /// covers; the segment must be parallel to that axis.
    pub fn clip_along(&self, axis: usize, lo: f64, hi: f64) -> Option<(f64, f64)> {
        let (a, b) = if axis == 0 {
            (self.a.x, self.b.x)
        } else {
            (self.a.y, self.b.y)
        };
        let (s_lo, s_hi) = (a.min(b), a.max(b));
        let (c0, c1) = (lo.max(s_lo), hi.min(s_hi));
        if c1 <= c0 {
            return None;
        }
        // distance from the segment's start a
        let d = |v: f64| (v - a).abs();
        let (u0, u1) = (d(c0), d(c1));
        Some((u0.min(u1), u0.max(u1)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rect_relations() {
        let a = Rect::new([0.0, 0.0], [2.0, 1.0]);
        let b = Rect::new([2.0, 0.0], [3.0, 1.0]);
        let c = Rect::new([1.0, 0.5], [3.0, 2.0]);
        assert!(a.touches(&b));
        assert_eq!(a.overlap_area(&b), 0.0);
        assert!((a.overlap_area(&c) - 0.5).abs() < 1e-15);
        let s = Segment::new(Point::new(2.0, 0.2), Point::new(2.0, 0.8));
        assert_eq!(a.edge_containing(&s), Some(Side::Right));
        assert_eq!(b.edge_containing(&s), Some(Side::Left));
        let inner = Segment::new(Point::new(1.0, 0.2), Point::new(1.0, 0.8));
        assert_eq!(a.edge_containing(&inner), None);
        let (shared, side) = a.shared_edge(&b).unwrap();
        assert_eq!(side, Side::Right);
        assert_eq!((shared.a, shared.b), (Point::new(2.0, 0.0), Point::new(2.0, 1.0)));
        assert_eq!(b.shared_edge(&a).unwrap().1, Side::Left);
        assert!(a.shared_edge(&c).is_none());
        let (s0, s1) = s.clip_along(1, 0.0, 0.5).unwrap();
        assert!(s0 == 0.0 && (s1 - 0.3).abs() < 1e-15);
    }
}
