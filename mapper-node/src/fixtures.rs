//! Meshes for the tests and the benchmarks: a jittered structured triangulation of a
//! rectangle and the trapezoidal section of the Case A dam. Deterministic (own generator).

use crate::error::MapError;
use crate::mesh::SolidMesh;

/// splitmix64: a small deterministic generator, enough for test geometry.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [a, b).
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }

    /// Uniform in a..b (b > a); the modulo bias is below 1e-15 for the small ranges of the
    /// tests.
    pub fn int(&mut self, a: usize, b: usize) -> usize {
        a + (self.next_u64() % (b - a) as u64) as usize
    }
}

/// Triangulation of the quadrilateral grid of `(mx + 1) x (mz + 1)` nodes at `position(s, r)`,
/// s, r in [0, 1]; each quad split by a diagonal chosen at random, counter-clockwise when the
/// mapping preserves orientation.
fn mapped_mesh(
    version: u64,
    mx: usize,
    mz: usize,
    rng: &mut Rng,
    mut position: impl FnMut(usize, usize) -> [f64; 2],
) -> Result<SolidMesh, MapError> {
    let mut nodes = Vec::with_capacity(2 * (mx + 1) * (mz + 1));
    for r in 0..=mz {
        for s in 0..=mx {
            nodes.extend(position(s, r));
        }
    }
    let id = |s: usize, r: usize| (s + (mx + 1) * r) as u32;
    let mut triangles = Vec::with_capacity(6 * mx * mz);
    for r in 0..mz {
        for s in 0..mx {
            let (a, b, c, d) = (id(s, r), id(s + 1, r), id(s + 1, r + 1), id(s, r + 1));
            if rng.uniform() < 0.5 {
                triangles.extend([a, b, c, a, c, d]);
            } else {
                triangles.extend([a, b, d, b, c, d]);
            }
        }
    }
    SolidMesh::new(version, nodes, triangles)
}

/// The rectangle `[x0, x1] x [z0, z1]` in `2 mx mz` triangles; interior nodes moved at random
/// by up to `jitter` (< 0.25) of the spacing, boundary nodes along the boundary only, so the
/// region stays exactly the rectangle.
#[allow(clippy::too_many_arguments)]
pub fn jittered_rectangle(
    version: u64,
    x0: f64,
    x1: f64,
    z0: f64,
    z1: f64,
    mx: usize,
    mz: usize,
    jitter: f64,
    seed: u64,
) -> Result<SolidMesh, MapError> {
    let mut rng = Rng::new(seed);
    let (hx, hz) = ((x1 - x0) / mx as f64, (z1 - z0) / mz as f64);
    let mut jr = rng.clone();
    mapped_mesh(version, mx, mz, &mut rng, move |s, r| {
        let mut p = [x0 + s as f64 * hx, z0 + r as f64 * hz];
        if s > 0 && s < mx {
            p[0] += jitter * hx * jr.range(-1.0, 1.0);
        }
        if r > 0 && r < mz {
            p[1] += jitter * hz * jr.range(-1.0, 1.0);
        }
        if s == mx {
            p[0] = x1;
        }
        if r == mz {
            p[1] = z1;
        }
        p
    })
}

/// The Case A dam section: a trapezoid with its base from `toe_up` to `toe_down` at z = 0 and
/// its crest from `crest_up` to `crest_down` at z = `height` \[m\], in `2 mx mz` triangles of
/// `(mx + 1) (mz + 1)` nodes. Its area is `height (toe_down - toe_up + crest_down - crest_up) / 2`.
#[allow(clippy::too_many_arguments)]
pub fn dam_section(
    version: u64,
    toe_up: f64,
    crest_up: f64,
    crest_down: f64,
    toe_down: f64,
    height: f64,
    mx: usize,
    mz: usize,
) -> Result<SolidMesh, MapError> {
    let mut rng = Rng::new(version ^ 0xDA);
    mapped_mesh(version, mx, mz, &mut rng, |s, r| {
        let t = r as f64 / mz as f64;
        let left = toe_up + t * (crest_up - toe_up);
        let right = toe_down + t * (crest_down - toe_down);
        let u = s as f64 / mx as f64;
        [left + u * (right - left), t * height]
    })
}

/// The reference Case A section (docs/MODEL.md / docs/CASES.md: toes at 0 and 3.40 m, crest 1.50 to
/// 1.90 m at 1.00 m): 60 x 30 nodes, 3,422 triangles, area 1.90 m2.
pub fn case_a_dam(version: u64) -> Result<SolidMesh, MapError> {
    dam_section(version, 0.0, 1.5, 1.9, 3.4, 1.0, 59, 29)
}
