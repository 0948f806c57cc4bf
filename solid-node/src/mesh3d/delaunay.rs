//! Delaunay tetrahedralisation of a node cloud: incremental Bowyer-Watson on Shewchuk's exact
//! orient3d and insphere (the `robust` crate), as decided in docs/decisions/0022.
//!
//! - The hull is closed by ghost tetrahedra: one per hull face, its fourth node the point at
//!   infinity ([`GHOST`], always in the last slot). A ghost is in conflict with a new node
//!   strictly beyond its face, or on the face's plane and strictly inside the face's
//!   circumcircle (decided exactly as the insphere test of the real tetrahedron beneath). So a
//!   node outside the current hull, or exactly on a flat hull face or its plane (the PFEM
//!   body's boundary nodes), inserts like any other.
//! - insphere = 0 is not a conflict: for cospherical nodes (lattices) the cavity is the set of
//!   tetrahedra whose open circumball holds the node, which is star-shaped from it, so every
//!   new tetrahedron has an exactly positive orientation and the result is deterministic.
//! - Insertion order: biased randomised rounds (BRIO) of a 3D Hilbert order, with a hash of the
//!   node index in place of a random generator; point location by a visibility walk from the
//!   last tetrahedron made.

use super::{cross, dot, sub};
use robust::{insphere, orient2d, orient3d, Coord, Coord3D};

/// The node at infinity of a ghost tetrahedron (internal numbering).
pub const GHOST: u32 = u32::MAX;

/// The face opposite node i of a tetrahedron (a, b, c, d) of positive volume, ordered so that
/// its normal (second - first) x (third - first) points out of the tetrahedron (the faces of
/// [`super::faces_outward`], indexed by the node they leave out).
pub const FACE_OPPOSITE: [[usize; 3]; 4] = [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]];

/// Coordinates beyond this size [m] would overflow the exact predicates (degree 5 in them).
const COORDINATE_LIMIT: f64 = 1e50;

/// Nodes and tetrahedra the mesher numbers: a neighbour is stored as slot * 4 + face in a u32.
const MAX_NODES: usize = 1 << 28;
const MAX_SLOTS: usize = 1 << 30;

/// Why a node cloud could not be tetrahedralised.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DelaunayError {
    #[error("node {node} has a coordinate {value} that is not finite or beyond 1e50 m")]
    BadCoordinate { node: usize, value: f64 },
    #[error("nodes {first} and {second} are at the same point {point:?} ({count} duplicate node(s) in all)")]
    Duplicate {
        first: usize,
        second: usize,
        point: [f64; 3],
        count: usize,
    },
    #[error(
        "the {count} node(s) lie on one plane: a tetrahedralisation needs 4 nodes not on one plane"
    )]
    Flat { count: usize },
    #[error("the cloud has {0} nodes, more than the 2^28 the mesher numbers")]
    TooManyNodes(usize),
    #[error("inserting node {node}: {reason} (a bug of the mesher)")]
    Topology { node: usize, reason: String },
}

/// A Delaunay tetrahedralisation of a node cloud, every node used.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Delaunay3d {
    /// Node-index quadruples of exactly positive orientation,
    /// `(b - a) . ((c - a) x (d - a)) > 0` (as [`super::TetMesh`]).
    pub tets: Vec<[usize; 4]>,
    /// `neighbours[t][i]`: the tetrahedron across the face opposite node i of t (that face is
    /// [`FACE_OPPOSITE`]`[i]`), None on the hull.
    pub neighbours: Vec<[Option<usize>; 4]>,
    /// Circumradius of each tetrahedron \[m\] (floating point; infinite if it rounds to flat).
    pub circumradii: Vec<f64>,
}

fn c3(p: [f64; 3]) -> Coord3D<f64> {
    Coord3D {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

/// Exact sign of `(b - a) . ((c - a) x (d - a))` (the value is Shewchuk's adaptive estimate,
/// its sign exact): positive when d lies on the side of the normal (b - a) x (c - a).
#[inline]
pub fn orientation(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> f64 {
    // Shewchuk's orient3d is det[a - d, b - d, c - d], the opposite sign.
    -orient3d(c3(a), c3(b), c3(c), c3(d))
}

/// Exact sign: positive when e lies strictly inside the sphere through a, b, c, d (a
/// tetrahedron of positive [`orientation`]), zero on it.
#[inline]
pub fn in_sphere(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3], e: [f64; 3]) -> f64 {
    // Shewchuk's insphere wants his positive orientation: swapping two nodes gives it.
    insphere(c3(b), c3(a), c3(c), c3(d), c3(e))
}

/// Whether three points lie on one line, exactly (every projection's orientation is zero).
fn collinear(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> bool {
    [(0, 1), (1, 2), (2, 0)].iter().all(|&(i, j)| {
        let p = |q: [f64; 3]| Coord { x: q[i], y: q[j] };
        orient2d(p(a), p(b), p(c)) == 0.0
    })
}

/// Circumradius \[m\] of the tetrahedron (a, b, c, d), infinite when its volume rounds to 0.
pub fn circumradius(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> f64 {
    let (u, v, w) = (sub(b, a), sub(c, a), sub(d, a));
    let det = dot(u, cross(v, w));
    if !(det.abs() > 0.0) {
        return f64::INFINITY;
    }
    // The centre relative to a: (|u|^2 v x w + |v|^2 w x u + |w|^2 u x v) / (2 u . (v x w)).
    let (vw, wu, uv) = (cross(v, w), cross(w, u), cross(u, v));
    let (uu, vv, ww) = (dot(u, u), dot(v, v), dot(w, w));
    let n: [f64; 3] = std::array::from_fn(|k| uu * vw[k] + vv * wu[k] + ww * uv[k]);
    dot(n, n).sqrt() / (2.0 * det.abs())
}

impl Delaunay3d {
    /// The Delaunay tetrahedralisation of `nodes` \[m\]. Errors: a non-finite or huge
    /// coordinate, two nodes at the same point, all nodes on one plane.
    pub fn new(nodes: &[[f64; 3]]) -> Result<Delaunay3d, DelaunayError> {
        check_nodes(nodes)?;
        build(nodes, insertion_order(nodes))
    }

    /// The tetrahedra as a [`super::TetMesh`] of `nodes`.
    pub fn to_mesh(&self, nodes: &[[f64; 3]]) -> super::TetMesh {
        super::TetMesh {
            nodes: nodes.to_vec(),
            tets: self.tets.clone(),
        }
    }
}

/// Insert checked nodes in `order` (a permutation of the node indices), after four of them
/// not on one plane.
fn build(nodes: &[[f64; 3]], mut order: Vec<u32>) -> Result<Delaunay3d, DelaunayError> {
    let pts = initial_first(nodes, &mut order)?;
    let mut builder = Builder::new(&pts);
    for k in 4..pts.len() {
        builder
            .insert(k as u32)
            .map_err(|reason| DelaunayError::Topology {
                node: order[k] as usize,
                reason,
            })?;
    }
    Ok(builder.finish(nodes, &order))
}

/// Refuse what the exact predicates cannot take and duplicate nodes (the smallest index that
/// repeats an earlier node is named, with that earlier node).
fn check_nodes(nodes: &[[f64; 3]]) -> Result<(), DelaunayError> {
    if nodes.len() >= MAX_NODES {
        return Err(DelaunayError::TooManyNodes(nodes.len()));
    }
    for (node, p) in nodes.iter().enumerate() {
        if let Some(&value) = p.iter().find(|v| !(v.abs() <= COORDINATE_LIMIT)) {
            return Err(DelaunayError::BadCoordinate { node, value });
        }
    }
    // + 0.0 makes -0.0 and 0.0 one key: the same point to the predicates.
    let key = |i: usize| nodes[i].map(|v| v + 0.0);
    let mut by_position: Vec<usize> = (0..nodes.len()).collect();
    by_position.sort_unstable_by(|&i, &j| {
        let (a, b) = (key(i), key(j));
        (a[0].total_cmp(&b[0]))
            .then(a[1].total_cmp(&b[1]))
            .then(a[2].total_cmp(&b[2]))
            .then(i.cmp(&j))
    });
    // Runs of equal points, each sorted by index: its first two are the pair to name.
    let mut found: Option<(usize, usize)> = None;
    let mut count = 0;
    let mut run_start = 0;
    for k in 1..=by_position.len() {
        if k < by_position.len() && key(by_position[k]) == key(by_position[run_start]) {
            count += 1;
            continue;
        }
        if k - run_start > 1 {
            let (first, second) = (by_position[run_start], by_position[run_start + 1]);
            if found.is_none_or(|(_, s)| second < s) {
                found = Some((first, second));
            }
        }
        run_start = k;
    }
    match found {
        Some((first, second)) => Err(DelaunayError::Duplicate {
            first,
            second,
            point: nodes[first],
            count,
        }),
        None => Ok(()),
    }
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Position along the 3D Hilbert curve of a point of the 2^bits grid (Skilling's transform).
fn hilbert_index(mut x: [u32; 3], bits: u32) -> u64 {
    let m = 1u32 << (bits - 1);
    let mut q = m;
    while q > 1 {
        let p = q - 1;
        for i in 0..3 {
            if x[i] & q != 0 {
                x[0] ^= p;
            } else {
                let t = (x[0] ^ x[i]) & p;
                x[0] ^= t;
                x[i] ^= t;
            }
        }
        q >>= 1;
    }
    for i in 1..3 {
        x[i] ^= x[i - 1];
    }
    let mut t = 0;
    let mut q = m;
    while q > 1 {
        if x[2] & q != 0 {
            t ^= q - 1;
        }
        q >>= 1;
    }
    for v in &mut x {
        *v ^= t;
    }
    let mut h = 0u64;
    for b in (0..bits).rev() {
        for v in x {
            h = (h << 1) | ((v >> b) & 1) as u64;
        }
    }
    h
}

/// BRIO: node i goes to round r with probability 2^-(r+1) (from a hash of i), the rounds of
/// few nodes first, each in Hilbert order, so that the early nodes span the cloud and each
/// insertion starts its walk next to the last.
fn insertion_order(nodes: &[[f64; 3]]) -> Vec<u32> {
    const BITS: u32 = 21;
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in nodes {
        for d in 0..3 {
            lo[d] = lo[d].min(p[d]);
            hi[d] = hi[d].max(p[d]);
        }
    }
    let extent = (0..3).map(|d| hi[d] - lo[d]).fold(0.0, f64::max);
    let scale = if extent > 0.0 {
        ((1u32 << BITS) - 1) as f64 / extent
    } else {
        0.0
    };
    // The first round holds about 1,000 nodes or all of them.
    let last_round = ((nodes.len() / 1000).max(1) as f64).log2().floor() as u32;
    let mut keys: Vec<(u32, u64, u32)> = nodes
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let cell = std::array::from_fn(|d| ((p[d] - lo[d]) * scale) as u32);
            let round = splitmix(i as u64).trailing_zeros().min(last_round);
            (last_round - round, hilbert_index(cell, BITS), i as u32)
        })
        .collect();
    keys.sort_unstable();
    keys.into_iter().map(|(_, _, i)| i).collect()
}

/// Bring to the front of `order` four nodes not on one plane (the first, the second, the first
/// not on their line, the first not on their plane) and return the nodes in that order.
fn initial_first(nodes: &[[f64; 3]], order: &mut [u32]) -> Result<Vec<[f64; 3]>, DelaunayError> {
    let flat = DelaunayError::Flat { count: nodes.len() };
    if nodes.len() < 4 {
        return Err(flat);
    }
    let p = |order: &[u32], k: usize| nodes[order[k] as usize];
    let third = (2..order.len())
        .find(|&k| !collinear(p(order, 0), p(order, 1), p(order, k)))
        .ok_or(flat.clone())?;
    order.swap(2, third);
    // The nodes skipped so far are on the line, so on every plane through it.
    let fourth = (3..order.len())
        .find(|&k| orientation(p(order, 0), p(order, 1), p(order, 2), p(order, k)) != 0.0)
        .ok_or(flat)?;
    order.swap(3, fourth);
    Ok(order.iter().map(|&i| nodes[i as usize]).collect())
}

/// The triangulation being built, in insertion numbering, with ghosts.
struct Builder<'a> {
    pts: &'a [[f64; 3]],
    /// Nodes of each slot's tetrahedron; a ghost has [`GHOST`] last; `DEAD` in a free slot.
    verts: Vec<[u32; 4]>,
    /// Across the face opposite node i: neighbour slot * 4 + its face index.
    adj: Vec<[u32; 4]>,
    /// Per slot: 2 e when in the cavity of insertion e, 2 e + 1 when tested and kept.
    stamp: Vec<u32>,
    epoch: u32,
    free: Vec<u32>,
    last: u32,
    walk_state: u64,
    stack: Vec<u32>,
    cavity: Vec<u32>,
    boundary: Vec<(u32, usize, u32)>,
    edges: Vec<(u64, u32)>,
}

const DEAD: u32 = u32::MAX - 1;

impl<'a> Builder<'a> {
    /// The first tetrahedron (nodes 0-3, not on one plane) and its four ghosts.
    fn new(pts: &'a [[f64; 3]]) -> Builder<'a> {
        let mut t0 = [0, 1, 2, 3];
        if orientation(pts[0], pts[1], pts[2], pts[3]) < 0.0 {
            t0.swap(0, 1);
        }
        let cap = 7 * pts.len() + 16;
        let mut b = Builder {
            pts,
            verts: Vec::with_capacity(cap),
            adj: Vec::with_capacity(cap),
            stamp: Vec::with_capacity(cap),
            epoch: 0,
            free: Vec::new(),
            last: 0,
            walk_state: 0x2545_F491_4F6C_DD1D,
            stack: Vec::new(),
            cavity: Vec::new(),
            boundary: Vec::new(),
            edges: Vec::new(),
        };
        b.alloc(t0);
        for i in 0..4 {
            let [p, q, r] = FACE_OPPOSITE[i].map(|k| t0[k]);
            let g = b.alloc([p, q, r, GHOST]);
            b.adj[0][i] = g * 4 + 3;
            b.adj[g as usize][3] = i as u32;
        }
        // Ghost to ghost across the faces through the point at infinity: by their hull edge.
        for g in 1..5u32 {
            for j in 0..3 {
                let e = edge_key(b.verts[g as usize], 3, j);
                for h in 1..5u32 {
                    for k in 0..3 {
                        if h != g && edge_key(b.verts[h as usize], 3, k) == e {
                            b.adj[g as usize][j] = h * 4 + k as u32;
                        }
                    }
                }
            }
        }
        b
    }

    fn alloc(&mut self, v: [u32; 4]) -> u32 {
        if let Some(t) = self.free.pop() {
            self.verts[t as usize] = v;
            t
        } else {
            self.verts.push(v);
            self.adj.push([u32::MAX; 4]);
            self.stamp.push(0);
            (self.verts.len() - 1) as u32
        }
    }

    fn point(&self, k: u32) -> [f64; 3] {
        self.pts[k as usize]
    }

    fn is_ghost(&self, t: u32) -> bool {
        self.verts[t as usize][3] == GHOST
    }

    fn real_conflict(&self, t: u32, x: [f64; 3]) -> bool {
        let [a, b, c, d] = self.verts[t as usize].map(|k| self.point(k));
        in_sphere(a, b, c, d, x) > 0.0
    }

    /// Whether node x lies strictly inside the circumsphere of slot t (for a ghost: strictly
    /// beyond its face, or on its plane and strictly inside its circumcircle, which is where
    /// the plane cuts the sphere of the real tetrahedron beneath).
    fn conflict(&self, t: u32, x: [f64; 3]) -> bool {
        let v = self.verts[t as usize];
        if v[3] != GHOST {
            return self.real_conflict(t, x);
        }
        let o = orientation(self.point(v[0]), self.point(v[1]), self.point(v[2]), x);
        if o != 0.0 {
            return o > 0.0;
        }
        self.real_conflict(self.adj[t as usize][3] >> 2, x)
    }

    fn next_random(&mut self) -> u32 {
        // xorshift64: a fixed sequence, so the walk and the result are reproducible.
        let mut s = self.walk_state;
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        self.walk_state = s;
        (s >> 32) as u32
    }

    /// A slot in conflict with x: the real tetrahedron that holds x, or the ghost whose face
    /// the walk crossed to leave the hull (x strictly beyond it). The visibility walk starts
    /// at a random face of each tetrahedron, which keeps it from cycling.
    fn locate(&mut self, x: [f64; 3]) -> u32 {
        let mut t = self.last;
        if self.is_ghost(t) {
            t = self.adj[t as usize][3] >> 2;
        }
        let mut came_from = u32::MAX;
        let limit = 4 * self.verts.len() + 64;
        'walk: for _ in 0..limit {
            let v = self.verts[t as usize];
            let start = self.next_random() as usize;
            for k in 0..4 {
                let i = (start + k) & 3;
                let n = self.adj[t as usize][i] >> 2;
                if n == came_from {
                    continue;
                }
                let mut q = v.map(|k| self.point(k));
                q[i] = x;
                if orientation(q[0], q[1], q[2], q[3]) < 0.0 {
                    came_from = t;
                    t = n;
                    if self.is_ghost(t) {
                        return t;
                    }
                    continue 'walk;
                }
            }
            return t;
        }
        // Not expected: any slot in conflict starts the cavity as well.
        (0..self.verts.len() as u32)
            .find(|&t| self.verts[t as usize][0] != DEAD && self.conflict(t, x))
            .unwrap_or(t)
    }

    /// Bowyer-Watson: remove the tetrahedra in conflict with node xi, join xi to the faces of
    /// the cavity they leave.
    fn insert(&mut self, xi: u32) -> Result<(), String> {
        let x = self.point(xi);
        let start = self.locate(x);
        if !self.conflict(start, x) {
            return Err("no tetrahedron holds the node".into());
        }
        self.epoch += 1;
        let (inside, kept) = (2 * self.epoch, 2 * self.epoch + 1);
        self.stack.clear();
        self.cavity.clear();
        self.boundary.clear();
        self.stamp[start as usize] = inside;
        self.stack.push(start);
        while let Some(t) = self.stack.pop() {
            self.cavity.push(t);
            for i in 0..4 {
                let a = self.adj[t as usize][i];
                let n = a >> 2;
                let s = self.stamp[n as usize];
                if s == inside {
                    continue;
                }
                if s != kept {
                    if self.conflict(n, x) {
                        self.stamp[n as usize] = inside;
                        self.stack.push(n);
                        continue;
                    }
                    self.stamp[n as usize] = kept;
                }
                self.boundary.push((t, i, a));
            }
        }
        if self.verts.len() + self.boundary.len() >= MAX_SLOTS {
            return Err("more than 2^30 tetrahedra".into());
        }
        // New tetrahedra: each cavity face with xi in place of the node across it, which keeps
        // the orientation; the cavity's own slots are reused only after this.
        self.edges.clear();
        let mut real = None;
        for b in 0..self.boundary.len() {
            let (c, i, a) = self.boundary[b];
            let mut v = self.verts[c as usize];
            v[i] = xi;
            let t = self.alloc(v);
            self.stamp[t as usize] = 0;
            self.adj[t as usize][i] = a;
            self.adj[(a >> 2) as usize][(a & 3) as usize] = t * 4 + i as u32;
            if v[3] != GHOST {
                real = Some(t);
            }
            for j in (0..4).filter(|&j| j != i) {
                self.edges.push((edge_key(v, i, j), t * 4 + j as u32));
            }
        }
        // The faces through xi, paired by their other edge.
        self.edges.sort_unstable();
        if self.edges.len() & 1 == 1 {
            return Err("the cavity is not closed".into());
        }
        let pairs = self.edges.len() / 2;
        for p in 0..pairs {
            let ((e, f), (e2, g)) = (self.edges[2 * p], self.edges[2 * p + 1]);
            let repeated = p + 1 < pairs && self.edges[2 * p + 2].0 == e;
            if e != e2 || repeated {
                return Err("the cavity is not a ball".into());
            }
            self.adj[(f >> 2) as usize][(f & 3) as usize] = g;
            self.adj[(g >> 2) as usize][(g & 3) as usize] = f;
        }
        for k in 0..self.cavity.len() {
            let t = self.cavity[k];
            self.verts[t as usize][0] = DEAD;
            self.free.push(t);
        }
        self.last = real.ok_or("the cavity left no real tetrahedron")?;
        Ok(())
    }

    /// The real tetrahedra in slot order, numbered in the input's node indices.
    fn finish(self, nodes: &[[f64; 3]], order: &[u32]) -> Delaunay3d {
        let mut index = vec![usize::MAX; self.verts.len()];
        let mut out = Delaunay3d::default();
        for (t, v) in self.verts.iter().enumerate() {
            if v[0] != DEAD && v[3] != GHOST {
                index[t] = out.tets.len();
                let tet = v.map(|k| order[k as usize] as usize);
                let [a, b, c, d] = tet.map(|k| nodes[k]);
                out.tets.push(tet);
                out.circumradii.push(circumradius(a, b, c, d));
            }
        }
        for (t, v) in self.verts.iter().enumerate() {
            if v[0] != DEAD && v[3] != GHOST {
                out.neighbours.push(self.adj[t].map(|a| {
                    let n = index[(a >> 2) as usize];
                    (n != usize::MAX).then_some(n)
                }));
            }
        }
        out
    }
}

/// The edge of the face opposite node j of v that leaves out node i as well, as one key.
fn edge_key(v: [u32; 4], i: usize, j: usize) -> u64 {
    let mut e = (0..4).filter(|&k| k != i && k != j).map(|k| v[k]);
    let (p, q) = (e.next().unwrap_or(0), e.next().unwrap_or(0));
    ((p.min(q) as u64) << 32) | p.max(q) as u64
}

#[cfg(test)]
#[path = "delaunay_tests.rs"]
mod tests;
