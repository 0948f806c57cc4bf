//! Node clouds of Case A2.2's dam body and an independent check of a tetrahedralisation,
//! shared by tests/delaunay3d.rs and examples/bench_delaunay3d.rs.
//!
//! The section, the trapezoid (0,0) (3.4,0) (1.9,1) (1.5,1) in x-z, is extruded over y in
//! [0, 2.46]: nz = round(1/h) rows in z, ny = round(2.46/h) columns in y, each row with
//! ceil(width/h) equal intervals from the upstream to the downstream face, so that the hull is
//! the prism (4.674 m3) and the boundary nodes lie exactly on its flat faces.
#![allow(dead_code)]

use robust::{insphere, orient3d, Coord3D};
use solid_node::mesh3d::delaunay::Delaunay3d;
use std::collections::HashMap;

pub const FLUME_WIDTH: f64 = 2.46;
pub const PRISM_VOLUME: f64 = 0.5 * (3.4 + 0.4) * 1.0 * FLUME_WIDTH;

/// splitmix64: reproducible clouds without a random-number dependency.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [-1, 1).
    pub fn sym(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Kind {
    /// The lattice with its interior nodes jittered by 1e-3 h, the hull nodes on the faces.
    TrapJitter,
    /// The lattice unjittered: cospherical groups of 8, coplanar hull faces.
    TrapLattice,
    /// Every node jittered by 1e-3 h: general position, the Delaunay mesh is unique.
    TrapJitterAll,
    /// A cubic lattice of the prism's bounding box.
    BoxLattice,
}

/// The cloud of `kind` at spacing `h` \[m\] (the jitter from splitmix64 seeded with `seed`).
pub fn generate(kind: Kind, h: f64, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = Rng(seed);
    let ny = (FLUME_WIDTH / h).round().max(1.0) as usize;
    let nz = (1.0 / h).round().max(1.0) as usize;
    let mut pts = Vec::new();
    if kind == Kind::BoxLattice {
        let nx = (3.4 / h).round() as usize;
        for k in 0..=ny {
            for j in 0..=nz {
                for i in 0..=nx {
                    pts.push([i as f64 * h, k as f64 * h, j as f64 * h]);
                }
            }
        }
        return pts;
    }
    let amp = 1e-3 * h;
    for k in 0..=ny {
        let y = FLUME_WIDTH * k as f64 / ny as f64;
        for j in 0..=nz {
            let z = j as f64 / nz as f64;
            let (xl, xr) = (1.5 * z, 3.4 - 1.5 * z);
            let nx = ((xr - xl) / h).ceil().max(1.0) as usize;
            for i in 0..=nx {
                let x = xl + (xr - xl) * i as f64 / nx as f64;
                let interior = k > 0 && k < ny && j > 0 && j < nz && i > 0 && i < nx;
                let jitter = match kind {
                    Kind::TrapJitter => interior,
                    Kind::TrapJitterAll => true,
                    _ => false,
                };
                if jitter {
                    pts.push([
                        x + amp * rng.sym(),
                        y + amp * rng.sym(),
                        z + amp * rng.sym(),
                    ]);
                } else {
                    pts.push([x, y, z]);
                }
            }
        }
    }
    pts
}

/// The box that bounds `pts`, and its volume.
pub fn bounding_box_volume(pts: &[[f64; 3]]) -> f64 {
    (0..3)
        .map(|d| {
            let lo = pts.iter().map(|p| p[d]).fold(f64::INFINITY, f64::min);
            let hi = pts.iter().map(|p| p[d]).fold(f64::NEG_INFINITY, f64::max);
            hi - lo
        })
        .product()
}

fn c3(p: [f64; 3]) -> Coord3D<f64> {
    Coord3D {
        x: p[0],
        y: p[1],
        z: p[2],
    }
}

/// What [`check`] counted.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Report {
    pub tets: usize,
    pub volume: f64,
    pub boundary_faces: usize,
    /// Interior faces whose opposite node lies exactly on the neighbour's circumsphere.
    pub cospherical_faces: usize,
}

/// Check a Delaunay mesh apart from the mesher, with `robust` called directly: every
/// tetrahedron positive (`(b - a) . ((c - a) x (d - a)) > 0`, i.e. Shewchuk's orient3d < 0);
/// no face in more than two tetrahedra, the neighbour lists the same faces both ways and None
/// exactly on the faces held once; every node used; the opposite node across every interior
/// face not strictly inside the circumsphere; the volume `hull_volume` within 1e-12 relative
/// when given. Panics with the defect.
pub fn check(pts: &[[f64; 3]], dt: &Delaunay3d, hull_volume: Option<f64>) -> Report {
    let mut r = Report {
        tets: dt.tets.len(),
        ..Report::default()
    };
    assert_eq!(dt.neighbours.len(), dt.tets.len());
    assert_eq!(dt.circumradii.len(), dt.tets.len());
    let mut used = vec![false; pts.len()];
    let mut volume = Sum::default();
    let mut faces: HashMap<[usize; 3], Vec<(usize, usize)>> = HashMap::new();
    for (t, tet) in dt.tets.iter().enumerate() {
        let [a, b, c, d] = tet.map(|k| pts[k]);
        let o = orient3d(c3(a), c3(b), c3(c), c3(d));
        assert!(
            o < 0.0,
            "tetrahedron {t} {tet:?} is not positive: orient3d {o:e}"
        );
        let (u, v, w) = (sub(b, a), sub(c, a), sub(d, a));
        volume.add(dot(u, cross(v, w)) / 6.0);
        for i in 0..4 {
            used[tet[i]] = true;
            let mut f: Vec<usize> = (0..4).filter(|&k| k != i).map(|k| tet[k]).collect();
            f.sort_unstable();
            faces.entry([f[0], f[1], f[2]]).or_default().push((t, i));
        }
    }
    r.volume = volume.value();
    if let Some(k) = used.iter().position(|u| !u) {
        panic!("node {k} is in no tetrahedron");
    }
    for (f, held) in &faces {
        match held[..] {
            [(t, i)] => {
                r.boundary_faces += 1;
                assert_eq!(dt.neighbours[t][i], None, "hull face {f:?} has a neighbour");
            }
            [(t, i), (n, j)] => {
                assert_eq!(dt.neighbours[t][i], Some(n), "face {f:?}");
                assert_eq!(dt.neighbours[n][j], Some(t), "face {f:?}");
                for (t, n, j) in [(t, n, j), (n, t, i)] {
                    let [a, b, c, d] = dt.tets[t].map(|k| pts[k]);
                    let e = pts[dt.tets[n][j]];
                    // Shewchuk's insphere wants his positive orientation: b, a swapped.
                    let s = insphere(c3(b), c3(a), c3(c), c3(d), c3(e));
                    assert!(
                        s <= 0.0,
                        "face {f:?}: node {} inside the sphere of {t}",
                        dt.tets[n][j]
                    );
                    if s == 0.0 {
                        r.cospherical_faces += 1;
                    }
                }
            }
            _ => panic!("face {f:?} held by {} tetrahedra", held.len()),
        }
    }
    r.cospherical_faces /= 2;
    if let Some(v) = hull_volume {
        assert!(
            (r.volume - v).abs() <= 1e-12 * v,
            "volume {} vs the hull's {v}: {:.1e} relative",
            r.volume,
            (r.volume - v).abs() / v
        );
    }
    r
}

pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Neumaier's compensated sum: the volume check's round-off is then that of the terms, not
/// of adding some 10^5 of them.
#[derive(Default)]
pub struct Sum {
    sum: f64,
    compensation: f64,
}

impl Sum {
    pub fn add(&mut self, x: f64) {
        let t = self.sum + x;
        self.compensation += if self.sum.abs() >= x.abs() {
            (self.sum - t) + x
        } else {
            (x - t) + self.sum
        };
        self.sum = t;
    }
    pub fn value(&self) -> f64 {
        self.sum + self.compensation
    }
}
