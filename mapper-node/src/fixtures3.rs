//! Tetrahedral meshes for the 3D tests and benchmarks: a cube in five or six tetrahedra, a
//! jittered box, the dam section extruded across the flume, and a soup of random tetrahedra.
//! Deterministic (the generator of [`crate::fixtures`]).

use crate::error::MapError;
use crate::fixtures::Rng;
use crate::mesh::SolidMesh;
use crate::tet_mesh::{six_volume, TetMesh};

/// The tetrahedron `t` of `nodes` ordered to positive volume (two vertices swapped if not).
fn oriented(nodes: &[[f64; 3]], t: [u32; 4]) -> [u32; 4] {
    let p = t.map(|k| nodes[k as usize]);
    if six_volume(p[0], p[1], p[2], p[3]) < 0.0 {
        [t[0], t[2], t[1], t[3]]
    } else {
        t
    }
}

fn to_mesh(version: u64, nodes: &[[f64; 3]], tets: &[[u32; 4]]) -> Result<TetMesh, MapError> {
    let flat: Vec<f64> = nodes.iter().flatten().copied().collect();
    let ix: Vec<u32> = tets.iter().flat_map(|&t| oriented(nodes, t)).collect();
    TetMesh::new(version, flat, ix)
}

/// Corner `k` of the box `[lo, hi]`: bit 0 of k picks x, bit 1 y, bit 2 z.
fn corner(lo: [f64; 3], hi: [f64; 3], k: usize) -> [f64; 3] {
    std::array::from_fn(|a| if k >> a & 1 == 0 { lo[a] } else { hi[a] })
}

/// The six tetrahedra of a cube around its main diagonal (corner 0 to corner 7), one per
/// order in which the path from 0 to 7 steps along x, y and z. Neighbouring cubes split this
/// way share their face diagonals (the Freudenthal-Kuhn triangulation).
pub const KUHN: [[usize; 4]; 6] = [
    [0, 1, 3, 7],
    [0, 1, 5, 7],
    [0, 2, 3, 7],
    [0, 2, 6, 7],
    [0, 4, 5, 7],
    [0, 4, 6, 7],
];

/// The four corner tetrahedra and the central one of the five-tetrahedron split.
pub const FIVE: [[usize; 4]; 5] = [
    [1, 0, 3, 5],
    [2, 0, 3, 6],
    [4, 0, 5, 6],
    [7, 3, 5, 6],
    [0, 3, 5, 6],
];

/// The box `[lo, hi]` in five (`six == false`) or six tetrahedra.
pub fn cube(version: u64, lo: [f64; 3], hi: [f64; 3], six: bool) -> Result<TetMesh, MapError> {
    let nodes: Vec<[f64; 3]> = (0..8).map(|k| corner(lo, hi, k)).collect();
    let tets: Vec<[u32; 4]> = if six {
        KUHN.iter().map(|t| t.map(|k| k as u32)).collect()
    } else {
        FIVE.iter().map(|t| t.map(|k| k as u32)).collect()
    };
    to_mesh(version, &nodes, &tets)
}

/// The box `[lo, hi]` as `m[0] x m[1] x m[2]` cubes of six tetrahedra each; interior nodes
/// moved at random by up to `jitter` (< 0.15) of the spacing, boundary nodes only along the
/// boundary, so the region stays exactly the box. Volume `prod(hi - lo)`.
pub fn jittered_box(
    version: u64,
    lo: [f64; 3],
    hi: [f64; 3],
    m: [usize; 3],
    jitter: f64,
    seed: u64,
) -> Result<TetMesh, MapError> {
    let mut rng = Rng::new(seed);
    let h: [f64; 3] = std::array::from_fn(|a| (hi[a] - lo[a]) / m[a] as f64);
    let id = |s: [usize; 3]| (s[0] + (m[0] + 1) * (s[1] + (m[1] + 1) * s[2])) as u32;
    let mut nodes = Vec::with_capacity((m[0] + 1) * (m[1] + 1) * (m[2] + 1));
    for r in 0..=m[2] {
        for q in 0..=m[1] {
            for s in 0..=m[0] {
                let idx = [s, q, r];
                nodes.push(std::array::from_fn(|a| {
                    if idx[a] == m[a] {
                        hi[a]
                    } else if idx[a] == 0 {
                        lo[a]
                    } else {
                        lo[a] + idx[a] as f64 * h[a] + jitter * h[a] * rng.range(-1.0, 1.0)
                    }
                }));
            }
        }
    }
    let mut tets = Vec::with_capacity(6 * m[0] * m[1] * m[2]);
    for r in 0..m[2] {
        for q in 0..m[1] {
            for s in 0..m[0] {
                let c = |k: usize| id([s + (k & 1), q + (k >> 1 & 1), r + (k >> 2 & 1)]);
                tets.extend(KUHN.iter().map(|t| t.map(c)));
            }
        }
    }
    to_mesh(version, &nodes, &tets)
}

/// A 2D section (x, z) extruded across `[0, width]` in y in `layers` layers, each prism split
/// into three tetrahedra by the global order of its triangle's nodes, so neighbouring prisms
/// share their face diagonals (the same split as `solid_node::mesh3d`; repeated here because
/// the mapper does not depend on the solid). Volume: section area times width.
pub fn extruded(
    version: u64,
    section: &SolidMesh,
    width: f64,
    layers: usize,
) -> Result<TetMesh, MapError> {
    let n = section.node_count();
    let mut nodes = Vec::with_capacity(n * (layers + 1));
    for l in 0..=layers {
        let y = width * l as f64 / layers as f64;
        for k in 0..n {
            let [x, z] = section.node(k);
            nodes.push([x, y, z]);
        }
    }
    let mut tets = Vec::with_capacity(3 * layers * section.triangle_count());
    for l in 0..layers {
        for t in 0..section.triangle_count() {
            let mut v = section.triangle_nodes(t);
            v.sort_unstable();
            let [a, b, c] = v.map(|k| k as u32);
            let (lo, hi) = ((l * n) as u32, ((l + 1) * n) as u32);
            tets.extend([
                [a + lo, b + lo, c + lo, a + hi],
                [b + lo, c + lo, a + hi, b + hi],
                [c + lo, a + hi, b + hi, c + hi],
            ]);
        }
    }
    to_mesh(version, &nodes, &tets)
}

/// `count` random tetrahedra (each its own four nodes) with vertices in the box `[lo, hi]`,
/// of any shape; they overlap each other.
pub fn soup(
    version: u64,
    lo: [f64; 3],
    hi: [f64; 3],
    count: usize,
    seed: u64,
) -> Result<TetMesh, MapError> {
    let mut rng = Rng::new(seed);
    let mut nodes = Vec::with_capacity(4 * count);
    let mut tets = Vec::with_capacity(count);
    for t in 0..count {
        // Sizes from a hundredth of the box to all of it.
        let size = 10f64.powf(rng.range(-2.0, 0.0));
        let centre: [f64; 3] = std::array::from_fn(|a| rng.range(lo[a], hi[a]));
        for _ in 0..4 {
            nodes.push(std::array::from_fn(|a| {
                (centre[a] + size * (hi[a] - lo[a]) * rng.range(-0.5, 0.5)).clamp(lo[a], hi[a])
            }));
        }
        let k = 4 * t as u32;
        tets.push([k, k + 1, k + 2, k + 3]);
    }
    to_mesh(version, &nodes, &tets)
}
