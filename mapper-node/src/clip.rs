//! Exact clipping of convex polygons by axis-parallel lines.
//!
//! A triangle is cut into grid-cell pieces by sweeping lines: first the vertical cell edges
//! (one split per column), then, in each column, the horizontal edges (one split per cell).
//! A split computes each cut point once and gives it to both halves, with the cut coordinate
//! set exactly to the line, so the pieces tile the triangle: their areas add up to the
//! triangle's area to round-off, which is what makes the porosity conserve the solid area.

use crate::error::MapError;

/// Vertices a piece can have. A triangle cut by two pairs of parallel lines has at most 7;
/// the margin covers nearly degenerate polygons that round-off makes slightly non-convex.
pub const CAPACITY: usize = 16;

/// A convex polygon, counter-clockwise, with inline storage (no allocation per piece).
#[derive(Debug, Clone, Copy)]
pub struct Polygon {
    len: usize,
    pts: [[f64; 2]; CAPACITY],
}

impl Default for Polygon {
    fn default() -> Self {
        Polygon {
            len: 0,
            pts: [[0.0; 2]; CAPACITY],
        }
    }
}

impl Polygon {
    pub fn triangle(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> Self {
        let mut p = Polygon::default();
        p.pts[0] = a;
        p.pts[1] = b;
        p.pts[2] = c;
        p.len = 3;
        p
    }

    /// Make this polygon the triangle (a, b, c).
    pub fn set_triangle(&mut self, a: [f64; 2], b: [f64; 2], c: [f64; 2]) {
        self.pts[0] = a;
        self.pts[1] = b;
        self.pts[2] = c;
        self.len = 3;
    }

    /// The rectangle `[x0, x1] x [z0, z1]`, counter-clockwise.
    pub fn rectangle(x0: f64, x1: f64, z0: f64, z1: f64) -> Self {
        let mut p = Polygon::default();
        p.pts[..4].copy_from_slice(&[[x0, z0], [x1, z0], [x1, z1], [x0, z1]]);
        p.len = 4;
        p
    }

    pub fn vertices(&self) -> &[[f64; 2]] {
        &self.pts[..self.len]
    }

    /// Fewer than three vertices: no area.
    pub fn is_empty(&self) -> bool {
        self.len < 3
    }

    /// Add a vertex; the caller has checked the room (see `split_into`).
    fn push(&mut self, p: [f64; 2]) {
        self.pts[self.len] = p;
        self.len += 1;
    }

    /// Smallest and largest coordinate along `axis` (0: x, 1: z).
    pub fn bounds(&self, axis: usize) -> (f64, f64) {
        self.vertices()
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[axis]), hi.max(p[axis]))
            })
    }

    /// Split by the line `coordinate[axis] = c` into the part with coordinate <= c and the
    /// part with coordinate >= c. Either may be empty.
    pub fn split(&self, axis: usize, c: f64) -> Result<(Polygon, Polygon), MapError> {
        let mut below = Polygon::default();
        let mut above = Polygon::default();
        self.split_into(axis, c, &mut below, &mut above)?;
        Ok((below, above))
    }

    /// Replace the vertices by those of `other`.
    pub fn copy_from(&mut self, other: &Polygon) {
        self.pts[..other.len].copy_from_slice(&other.pts[..other.len]);
        self.len = other.len;
    }

    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// [`Polygon::split`] into caller-owned polygons, so that the sweep over the cells moves
    /// only the vertices it has, never whole buffers.
    pub fn split_into(
        &self,
        axis: usize,
        c: f64,
        below: &mut Polygon,
        above: &mut Polygon,
    ) -> Result<(), MapError> {
        let (lo, hi) = self.bounds(axis);
        if hi <= c {
            below.copy_from(self);
            above.clear();
            return Ok(());
        }
        if lo >= c {
            above.copy_from(self);
            below.clear();
            return Ok(());
        }
        self.split_crossing(axis, c, below, above)
    }

    /// [`Polygon::split_into`] for a line known to cross the polygon (vertices on both sides).
    pub(crate) fn split_crossing(
        &self,
        axis: usize,
        c: f64,
        below: &mut Polygon,
        above: &mut Polygon,
    ) -> Result<(), MapError> {
        below.clear();
        above.clear();
        let n = self.len;
        // A split adds at most one vertex per edge to either half: room for 2 n is enough.
        if 2 * n > CAPACITY {
            return Err(MapError::BadMesh(format!(
                "a clipped piece has {n} vertices, more than a triangle cut by cell edges can \
                 have (a degenerate triangle?)"
            )));
        }
        let other = 1 - axis;
        let mut p = self.pts[n - 1];
        let mut dp = p[axis] - c;
        for k in 0..n {
            // Edge from the previous vertex p to q: emits q and the cut point before it.
            let q = self.pts[k];
            let dq = q[axis] - c;
            if (dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0) {
                // Interpolate from the lower end whichever way the edge runs, so that an edge
                // shared by two neighbouring triangles gets the same cut point in both.
                let (a, b) = if p[axis] < q[axis] { (p, q) } else { (q, p) };
                let t = (c - a[axis]) / (b[axis] - a[axis]);
                let mut x = [0.0; 2];
                x[axis] = c;
                x[other] = a[other] + t * (b[other] - a[other]);
                below.push(x);
                above.push(x);
            }
            if dq <= 0.0 {
                below.push(q);
            }
            if dq >= 0.0 {
                above.push(q);
            }
            p = q;
            dp = dq;
        }
        Ok(())
    }

    /// Signed area \[m2\] (positive counter-clockwise) and centroid \[m\], by a fan from the
    /// first vertex in coordinates relative to it (keeps the cancellation small).
    pub fn area_and_centroid(&self) -> (f64, [f64; 2]) {
        if self.is_empty() {
            return (0.0, self.pts[0]);
        }
        let o = self.pts[0];
        let mut twice_area = 0.0;
        let mut mx = 0.0;
        let mut mz = 0.0;
        for k in 1..self.len - 1 {
            let a = [self.pts[k][0] - o[0], self.pts[k][1] - o[1]];
            let b = [self.pts[k + 1][0] - o[0], self.pts[k + 1][1] - o[1]];
            let w = a[0] * b[1] - a[1] * b[0];
            twice_area += w;
            mx += w * (a[0] + b[0]);
            mz += w * (a[1] + b[1]);
        }
        if twice_area == 0.0 {
            let n = self.len as f64;
            let (sx, sz) = self
                .vertices()
                .iter()
                .fold((0.0, 0.0), |(sx, sz), p| (sx + p[0], sz + p[1]));
            return (0.0, [sx / n, sz / n]);
        }
        // Fan triangle centroid is (o + a + b) / 3; weights w / 2 sum to the area.
        let centroid = [
            o[0] + mx / (3.0 * twice_area),
            o[1] + mz / (3.0 * twice_area),
        ];
        (0.5 * twice_area, centroid)
    }

    pub fn area(&self) -> f64 {
        self.area_and_centroid().0
    }
}

impl crate::sweep::Convex for Polygon {
    fn bounds(&self, axis: usize) -> (f64, f64) {
        Polygon::bounds(self, axis)
    }
    fn split_crossing(
        &self,
        axis: usize,
        c: f64,
        below: &mut Self,
        above: &mut Self,
    ) -> Result<(), MapError> {
        Polygon::split_crossing(self, axis, c, below, above)
    }
    fn clear(&mut self) {
        Polygon::clear(self)
    }
    fn is_empty(&self) -> bool {
        Polygon::is_empty(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_square_area_and_centroid() {
        let (a, c) = Polygon::rectangle(1.0, 3.0, -1.0, 0.0).area_and_centroid();
        // Exact in binary floating point: every quantity is a small dyadic number.
        assert_eq!(a, 2.0);
        assert_eq!(c, [2.0, -0.5]);
    }

    #[test]
    fn split_triangle_keeps_area_and_first_moment() {
        let t = Polygon::triangle([0.1, 0.2], [2.3, 0.5], [0.7, 1.9]);
        let (a, c) = t.area_and_centroid();
        for axis in 0..2 {
            let (lo, hi) = t.split(axis, 0.9).unwrap();
            let (a0, c0) = lo.area_and_centroid();
            let (a1, c1) = hi.area_and_centroid();
            // Round-off only: the two halves share the computed cut points.
            assert!(
                (a0 + a1 - a).abs() < 1e-15 * a,
                "axis {axis}: {a0} + {a1} vs {a}"
            );
            for d in 0..2 {
                let m = a0 * c0[d] + a1 * c1[d];
                assert!(
                    (m - a * c[d]).abs() < 1e-14,
                    "first moment axis {axis} dim {d}"
                );
            }
            assert!(lo.bounds(axis).1 <= 0.9 && hi.bounds(axis).0 >= 0.9);
        }
    }

    #[test]
    fn split_outside_returns_whole_polygon() {
        let t = Polygon::triangle([0.0, 0.0], [1.0, 0.0], [0.0, 1.0]);
        let (lo, hi) = t.split(0, 2.0).unwrap();
        assert_eq!(lo.vertices().len(), 3);
        assert!(hi.is_empty());
        let (lo, hi) = t.split(1, 0.0).unwrap();
        assert!(lo.is_empty());
        assert_eq!(hi.area(), 0.5);
    }

    #[test]
    fn clockwise_area_is_negative() {
        let t = Polygon::triangle([0.0, 0.0], [0.0, 1.0], [1.0, 0.0]);
        assert_eq!(t.area(), -0.5);
    }
}
