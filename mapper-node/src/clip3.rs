//! Exact clipping of convex polyhedra by axis-aligned planes: the 3D sibling of [`crate::clip`].
//!
//! A polyhedron is stored as the graph of its vertices, each with exactly three neighbours in
//! a fixed cyclic order (the representation of Powell and Abel's r3d, J. Comput. Phys. 297,
//! 2015). A tetrahedron has it, and a plane cut keeps it: each new vertex on a cut edge has
//! the kept end of the edge and its two neighbours around the new face. So a cut needs no
//! face lists and no sorting of the new face's vertices, and degenerate cuts (a vertex on the
//! plane) give zero-length edges, not broken topology. As in 2D, a cut point is computed
//! from the edge's lower end along the cut axis with its cut coordinate set exactly to the
//! plane, so both halves of a split get the same point and the pieces tile the polyhedron.

// Loops over the three axes and the vertex slots index several arrays with one index;
// iterators would hide that.
#![allow(clippy::needless_range_loop)]

use crate::error::MapError;

/// Vertices a piece can have. A tetrahedron cut by the six planes of a cell box has at most
/// 10 faces, so at most 16 vertices (V = 2F - 4 for three neighbours per vertex); the margin
/// covers the extra zero-length edges of vertices lying on a plane.
pub const CAPACITY: usize = 48;

/// Marks a neighbour slot not yet linked during a cut.
const UNSET: u8 = u8::MAX;

/// A convex polyhedron, inline storage (no allocation per piece).
#[derive(Debug, Clone, Copy)]
pub struct Polyhedron {
    len: usize,
    pos: [[f64; 3]; CAPACITY],
    /// The three neighbours of each vertex, clockwise seen from outside.
    nbr: [[u8; 3]; CAPACITY],
}

impl Default for Polyhedron {
    fn default() -> Self {
        Polyhedron {
            len: 0,
            pos: [[0.0; 3]; CAPACITY],
            nbr: [[UNSET; 3]; CAPACITY],
        }
    }
}

/// The point where the edge (p, q) crosses `coordinate[axis] = c`, computed from the lower
/// end along `axis` whichever way the edge runs, so that every polyhedron holding the edge
/// gets the same bits.
fn cut_point(p: [f64; 3], q: [f64; 3], axis: usize, c: f64) -> [f64; 3] {
    let (a, b) = if p[axis] < q[axis] { (p, q) } else { (q, p) };
    if b[axis] == c {
        return b;
    }
    let t = (c - a[axis]) / (b[axis] - a[axis]);
    let mut x = [0.0; 3];
    for k in 0..3 {
        x[k] = a[k] + t * (b[k] - a[k]);
    }
    x[axis] = c;
    x
}

impl Polyhedron {
    pub fn tetrahedron(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> Self {
        let mut p = Polyhedron::default();
        p.set_tetrahedron(a, b, c, d);
        p
    }

    /// Make this polyhedron the tetrahedron (a, b, c, d). A negatively oriented one is
    /// stored with two vertices swapped, so the polyhedron is the same point set.
    pub fn set_tetrahedron(&mut self, a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) {
        let (b, c) = if crate::tet_mesh::six_volume(a, b, c, d) < 0.0 {
            (c, b)
        } else {
            (b, c)
        };
        self.pos[..4].copy_from_slice(&[a, b, c, d]);
        // Each vertex's three neighbours in one cyclic sense seen from outside: the face
        // walks of `moments` then run the same way round every face.
        self.nbr[..4].copy_from_slice(&[[1, 3, 2], [2, 3, 0], [0, 3, 1], [1, 2, 0]]);
        self.len = 4;
    }

    /// The box `[lo, hi]` (each axis), as a tetrahedron-free test shape: eight vertices.
    pub fn cuboid(lo: [f64; 3], hi: [f64; 3]) -> Self {
        let mut p = Polyhedron::default();
        // Vertex k has coordinate bits (x: k & 1, y: k & 2, z: k & 4).
        for k in 0..8 {
            p.pos[k] = [
                if k & 1 == 0 { lo[0] } else { hi[0] },
                if k & 2 == 0 { lo[1] } else { hi[1] },
                if k & 4 == 0 { lo[2] } else { hi[2] },
            ];
        }
        // Neighbours in the same cyclic sense as the tetrahedron's (checked by the volume
        // tests: a wrong sense gives a negative volume).
        p.nbr[..8].copy_from_slice(&[
            [1, 4, 2],
            [0, 3, 5],
            [0, 6, 3],
            [1, 2, 7],
            [0, 5, 6],
            [1, 7, 4],
            [2, 4, 7],
            [3, 6, 5],
        ]);
        p.len = 8;
        p
    }

    pub fn vertices(&self) -> &[[f64; 3]] {
        &self.pos[..self.len]
    }

    /// Fewer than four vertices: no volume.
    pub fn is_empty(&self) -> bool {
        self.len < 4
    }

    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Replace the vertices and their links by those of `other`.
    pub fn copy_from(&mut self, other: &Polyhedron) {
        self.pos[..other.len].copy_from_slice(&other.pos[..other.len]);
        self.nbr[..other.len].copy_from_slice(&other.nbr[..other.len]);
        self.len = other.len;
    }

    /// Smallest and largest coordinate along `axis`.
    pub fn bounds(&self, axis: usize) -> (f64, f64) {
        self.vertices()
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[axis]), hi.max(p[axis]))
            })
    }

    /// Split by the plane `coordinate[axis] = c` into the part with coordinate <= c and the
    /// part with coordinate >= c. Either may be empty.
    pub fn split(&self, axis: usize, c: f64) -> Result<(Polyhedron, Polyhedron), MapError> {
        let mut below = Polyhedron::default();
        let mut above = Polyhedron::default();
        let (lo, hi) = self.bounds(axis);
        if hi <= c {
            below.copy_from(self);
        } else if lo >= c {
            above.copy_from(self);
        } else {
            self.split_crossing(axis, c, &mut below, &mut above)?;
        }
        Ok((below, above))
    }

    /// [`Polyhedron::split`] into caller-owned polyhedra, for a plane known to cross the
    /// polyhedron (vertices strictly on both sides).
    pub(crate) fn split_crossing(
        &self,
        axis: usize,
        c: f64,
        below: &mut Polyhedron,
        above: &mut Polyhedron,
    ) -> Result<(), MapError> {
        self.clip_into(axis, c, true, below)?;
        self.clip_into(axis, c, false, above)
    }

    /// The part of this polyhedron with `coordinate[axis] <= c` (`keep_below`) or `>= c`,
    /// into `out`. The plane crosses the polyhedron.
    fn clip_into(
        &self,
        axis: usize,
        c: f64,
        keep_below: bool,
        out: &mut Polyhedron,
    ) -> Result<(), MapError> {
        let n = self.len;
        let mut clipped = [false; CAPACITY];
        for v in 0..n {
            let s = self.pos[v][axis] - c;
            clipped[v] = if keep_below { s > 0.0 } else { s < 0.0 };
        }
        out.copy_from(self);
        // A new vertex on every edge from a kept vertex to a clipped one; its first
        // neighbour is the kept vertex, which points to it instead of the clipped one.
        let mut m = n;
        for v in 0..n {
            if clipped[v] {
                continue;
            }
            for k in 0..3 {
                let w = out.nbr[v][k] as usize;
                if !clipped[w] {
                    continue;
                }
                if m >= CAPACITY {
                    return Err(too_many());
                }
                out.pos[m] = cut_point(self.pos[v], self.pos[w], axis, c);
                out.nbr[m] = [v as u8, UNSET, UNSET];
                out.nbr[v][k] = m as u8;
                m += 1;
            }
        }
        // Link the new vertices into the new face: from each, walk round the kept face on
        // one side of its edge until the next new vertex.
        for start in n..m {
            let mut cur = start;
            let mut next = out.nbr[cur][0] as usize;
            let mut steps = 0;
            loop {
                let back = out.nbr[next]
                    .iter()
                    .position(|&x| x as usize == cur)
                    .ok_or_else(broken)?;
                cur = next;
                if cur >= n {
                    break;
                }
                next = out.nbr[cur][(back + 1) % 3] as usize;
                steps += 1;
                if steps > 3 * CAPACITY || next >= m {
                    return Err(broken());
                }
            }
            out.nbr[start][2] = cur as u8;
            out.nbr[cur][1] = start as u8;
        }
        // Drop the clipped vertices and renumber (new indices never exceed old ones, so the
        // compaction runs in place).
        let mut index = [UNSET; CAPACITY];
        let mut kept = 0;
        for v in 0..m {
            if v < n && clipped[v] {
                continue;
            }
            index[v] = kept as u8;
            out.pos[kept] = out.pos[v];
            out.nbr[kept] = out.nbr[v];
            kept += 1;
        }
        for v in 0..kept {
            for k in 0..3 {
                let w = out.nbr[v][k];
                if w == UNSET || index[w as usize] == UNSET {
                    return Err(broken());
                }
                out.nbr[v][k] = index[w as usize];
            }
        }
        out.len = kept;
        Ok(())
    }

    /// Volume \[m3\] and centroid \[m\]: each face fanned from its first vertex, each fan
    /// triangle closing a tetrahedron with the polyhedron's first vertex (coordinates relative
    /// to it keep the cancellation small). Zero volume gives the vertex mean as centroid.
    pub fn volume_and_centroid(&self) -> (f64, [f64; 3]) {
        if self.is_empty() {
            return (0.0, self.pos[0]);
        }
        let o = self.pos[0];
        let rel = |v: usize| crate::tet_mesh::sub(self.pos[v], o);
        let mut seen = [[false; 3]; CAPACITY];
        let mut six = 0.0;
        let mut m = [0.0; 3];
        // Next edge round a face: arrived at `next` from `cur`, leave by the slot after the
        // one pointing back.
        let step = |cur: usize, next: usize| -> (usize, usize) {
            let back = self.nbr[next]
                .iter()
                .position(|&x| x as usize == cur)
                .unwrap_or(0);
            (next, (back + 1) % 3)
        };
        for vstart in 0..self.len {
            for pstart in 0..3 {
                if seen[vstart][pstart] {
                    continue;
                }
                seen[vstart][pstart] = true;
                let v0 = rel(vstart);
                let (mut cur, mut slot) = step(vstart, self.nbr[vstart][pstart] as usize);
                seen[cur][slot] = true;
                let mut next = self.nbr[cur][slot] as usize;
                let mut guard = 0;
                while next != vstart && guard < 3 * CAPACITY {
                    let (v1, v2) = (rel(next), rel(cur));
                    let w = v0[0] * (v1[1] * v2[2] - v1[2] * v2[1])
                        - v0[1] * (v1[0] * v2[2] - v1[2] * v2[0])
                        + v0[2] * (v1[0] * v2[1] - v1[1] * v2[0]);
                    six += w;
                    for k in 0..3 {
                        m[k] += w * (v0[k] + v1[k] + v2[k]);
                    }
                    (cur, slot) = step(cur, next);
                    seen[cur][slot] = true;
                    next = self.nbr[cur][slot] as usize;
                    guard += 1;
                }
            }
        }
        if six == 0.0 {
            let n = self.len as f64;
            let mut c = [0.0; 3];
            for p in self.vertices() {
                for k in 0..3 {
                    c[k] += p[k] / n;
                }
            }
            return (0.0, c);
        }
        // Each fan tetrahedron (o, v0, v1, v2) has volume w / 6 and centroid
        // o + (v0 + v1 + v2) / 4.
        let centroid = [
            o[0] + m[0] / (4.0 * six),
            o[1] + m[1] / (4.0 * six),
            o[2] + m[2] / (4.0 * six),
        ];
        (six / 6.0, centroid)
    }

    pub fn volume(&self) -> f64 {
        self.volume_and_centroid().0
    }
}

fn too_many() -> MapError {
    MapError::BadMesh(format!(
        "a clipped piece has more than {CAPACITY} vertices, more than a tetrahedron cut by \
         cell faces can have (a degenerate tetrahedron?)"
    ))
}

fn broken() -> MapError {
    MapError::BadMesh(
        "a clipped piece lost its vertex links (a degenerate tetrahedron?)".to_string(),
    )
}

impl crate::sweep::Convex for Polyhedron {
    fn bounds(&self, axis: usize) -> (f64, f64) {
        Polyhedron::bounds(self, axis)
    }
    fn split_crossing(
        &self,
        axis: usize,
        c: f64,
        below: &mut Self,
        above: &mut Self,
    ) -> Result<(), MapError> {
        Polyhedron::split_crossing(self, axis, c, below, above)
    }
    fn clear(&mut self) {
        Polyhedron::clear(self)
    }
    fn is_empty(&self) -> bool {
        Polyhedron::is_empty(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: [f64; 3] = [0.1, 0.2, 0.05];
    const B: [f64; 3] = [2.3, 0.5, 0.4];
    const C: [f64; 3] = [0.7, 1.9, -0.2];
    const D: [f64; 3] = [0.6, 0.8, 1.7];

    #[test]
    fn tetrahedron_volume_and_centroid() {
        let t = Polyhedron::tetrahedron(A, B, C, D);
        let exact = crate::tet_mesh::six_volume(A, B, C, D) / 6.0;
        let (v, c) = t.volume_and_centroid();
        assert!((v - exact).abs() < 1e-15 * exact, "{v} vs {exact}");
        for k in 0..3 {
            let want = (A[k] + B[k] + C[k] + D[k]) / 4.0;
            assert!((c[k] - want).abs() < 1e-15, "centroid {k}");
        }
        // The other orientation is the same solid.
        let (v2, _) = Polyhedron::tetrahedron(A, C, B, D).volume_and_centroid();
        assert!((v2 - exact).abs() < 1e-15 * exact);
    }

    #[test]
    fn cuboid_volume_and_centroid() {
        let (v, c) = Polyhedron::cuboid([1.0, -1.0, 0.0], [3.0, 0.0, 0.5]).volume_and_centroid();
        // Dyadic numbers: exact.
        assert_eq!(v, 1.0);
        assert_eq!(c, [2.0, -0.5, 0.25]);
    }

    #[test]
    fn split_keeps_volume_and_first_moment() {
        let t = Polyhedron::tetrahedron(A, B, C, D);
        let (v, c) = t.volume_and_centroid();
        for axis in 0..3 {
            for cut in [0.3, 0.55, 0.9, 1.2] {
                let (lo, hi) = t.split(axis, cut).unwrap();
                let (v0, c0) = lo.volume_and_centroid();
                let (v1, c1) = hi.volume_and_centroid();
                assert!(v0 >= 0.0 && v1 >= 0.0);
                // Round-off only: the two halves share the computed cut points.
                assert!(
                    (v0 + v1 - v).abs() < 1e-15 * v,
                    "axis {axis} at {cut}: {v0} + {v1} vs {v}"
                );
                for d in 0..3 {
                    let m = v0 * c0[d] + v1 * c1[d];
                    assert!((m - v * c[d]).abs() < 1e-14, "moment {d}");
                }
                assert!(lo.bounds(axis).1 <= cut && hi.bounds(axis).0 >= cut);
            }
        }
    }

    #[test]
    fn corner_cut_is_the_small_tetrahedron() {
        // The unit corner tetrahedron cut at x = 1/2: the part beyond is the corner
        // tetrahedron scaled by 1/2, volume 1/48.
        let t = Polyhedron::tetrahedron(
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        );
        let (lo, hi) = t.split(0, 0.5).unwrap();
        assert_eq!(hi.vertices().len(), 4);
        assert!((hi.volume() - 1.0 / 48.0).abs() < 1e-17);
        assert!((lo.volume() - 7.0 / 48.0).abs() < 1e-16);
        // A cut along a face: everything on one side.
        let (lo, hi) = t.split(1, 0.0).unwrap();
        assert!(lo.is_empty() || lo.volume() == 0.0);
        assert!((hi.volume() - 1.0 / 6.0).abs() < 1e-16);
    }

    #[test]
    fn repeated_cuts_through_vertices_keep_the_volume() {
        // Cuts through vertices and along faces, where vertices lie on the plane: the
        // topology must survive zero-length edges.
        let t = Polyhedron::tetrahedron(
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 1.0],
        );
        let v = t.volume();
        let mut pieces = vec![t];
        for (axis, c) in [(0, 0.5), (1, 0.5), (2, 0.5), (0, 1.0), (1, 0.0), (2, 0.25)] {
            let mut next = Vec::new();
            for p in &pieces {
                let (lo, hi) = p.split(axis, c).unwrap();
                next.extend([lo, hi].into_iter().filter(|q| !q.is_empty()));
            }
            pieces = next;
        }
        let total: f64 = pieces.iter().map(Polyhedron::volume).sum();
        assert!((total - v).abs() < 1e-15, "{total} vs {v}");
        assert!(pieces.iter().all(|p| p.volume() >= 0.0));
    }
}
