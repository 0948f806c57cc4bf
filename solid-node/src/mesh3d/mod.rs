//! The rockfill in 3D: the dam section extruded across the flume and split into tetrahedra.
//!
//! The section is the 2D mesher's triangulation of the dam polygon ([`crate::mesh`]). It is
//! extruded across the flume, y from 0 to the width W, in n layers of equal thickness, and
//! each triangular prism is split into three tetrahedra. The split is chosen by the global
//! order of the triangle's nodes: with a < b < c, the tetrahedra (a0 b0 c0 a1),
//! (b0 c0 a1 b1), (c0 a1 b1 c1) (0, 1: the layer's two faces). Each quadrilateral side face
//! of edge (p, q), p < q, is then cut along the diagonal q0-p1 whichever prism holds it, so
//! neighbouring prisms share their diagonals and the mesh is conforming.
//!
//! On the contract through the solid's `extrusion` parameter (`component::Rigid3d`, rigid only).
//!
//! The PFEM body in 3D is meshed apart from the extrusion, in two files beside this one:
//! - [`delaunay`]: the Delaunay tetrahedralisation of a node cloud (Bowyer-Watson on exact
//!   predicates, docs/decisions/0022), with face neighbours and circumradii (its unit tests,
//!   degenerate clouds in chosen insertion orders, in delaunay_tests.rs);
//! - [`alpha_shape`]: the 3D alpha shape of the cloud and its outward boundary faces.

pub mod alpha_shape;
pub mod delaunay;

use crate::mesh::{mesh_polygon, Mesh, MeshError};
use std::collections::BTreeMap;

/// Why a 3D mesh could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Mesh3dError {
    #[error("the width across the flume must be finite and positive, got {0} m")]
    BadWidth(f64),
    #[error("the extrusion needs at least one layer across the flume, got 0")]
    NoLayers,
    #[error("the section: {0}")]
    Section(#[from] MeshError),
    #[error("the section mesh is not usable: {0}")]
    BadSection(String),
}

/// A tetrahedral mesh: node positions (x, y, z) \[m\] and node-index quadruples of positive
/// volume, `(b - a) . ((c - a) x (d - a)) > 0`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TetMesh {
    pub nodes: Vec<[f64; 3]>,
    pub tets: Vec<[usize; 4]>,
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(u: [f64; 3], v: [f64; 3]) -> [f64; 3] {
    [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ]
}

fn dot(u: [f64; 3], v: [f64; 3]) -> f64 {
    u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
}

/// Signed volume of the tetrahedron (a, b, c, d) \[m3\].
pub fn signed_volume(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> f64 {
    dot(sub(b, a), cross(sub(c, a), sub(d, a))) / 6.0
}

/// The four faces of a tetrahedron (a, b, c, d) of positive volume, each ordered so that
/// its normal (second - first) x (third - first) points out of the tetrahedron.
pub fn faces_outward(t: [usize; 4]) -> [[usize; 3]; 4] {
    let [a, b, c, d] = t;
    [[a, c, b], [a, b, d], [a, d, c], [b, c, d]]
}

impl TetMesh {
    pub fn tet(&self, t: usize) -> [[f64; 3]; 4] {
        self.tets[t].map(|k| self.nodes[k])
    }

    pub fn tet_volume(&self, t: usize) -> f64 {
        let [a, b, c, d] = self.tet(t);
        signed_volume(a, b, c, d)
    }

    /// Total volume \[m3\].
    pub fn volume(&self) -> f64 {
        (0..self.tets.len()).map(|t| self.tet_volume(t)).sum()
    }

    /// Every triangular face (sorted node indices) with the number of tetrahedra holding it
    /// and the first holder's outward ordering; sorted, so deterministic.
    pub fn faces(&self) -> BTreeMap<[usize; 3], (usize, [usize; 3])> {
        let mut faces: BTreeMap<[usize; 3], (usize, [usize; 3])> = BTreeMap::new();
        for &t in &self.tets {
            for f in faces_outward(t) {
                let mut key = f;
                key.sort_unstable();
                faces.entry(key).or_insert((0, f)).0 += 1;
            }
        }
        faces
    }

    /// The faces held by one tetrahedron only, ordered with their normal pointing out of the
    /// body.
    pub fn boundary_faces(&self) -> Vec<[usize; 3]> {
        self.faces()
            .into_values()
            .filter(|(count, _)| *count == 1)
            .map(|(_, f)| f)
            .collect()
    }

    /// Area vector of a face (outward normal times area) \[m2\].
    pub fn face_area_vector(&self, f: [usize; 3]) -> [f64; 3] {
        let [a, b, c] = f.map(|k| self.nodes[k]);
        cross(sub(b, a), sub(c, a)).map(|v| 0.5 * v)
    }
}

/// The section mesh extruded across y in `[0, width]` in `layers` layers; node `k` of the
/// section in layer `l` is node `k + l N` (N the section's node count), at
/// y = width l / layers (exactly 0 and `width` at the two ends).
pub fn extrude(section: &Mesh, width: f64, layers: usize) -> Result<TetMesh, Mesh3dError> {
    if !(width > 0.0) || !width.is_finite() {
        return Err(Mesh3dError::BadWidth(width));
    }
    if layers == 0 {
        return Err(Mesh3dError::NoLayers);
    }
    let n = section.nodes.len();
    if let Some(k) = section
        .nodes
        .iter()
        .position(|p| !p.iter().all(|v| v.is_finite()))
    {
        return Err(Mesh3dError::BadSection(format!(
            "node {k} has a non-finite coordinate"
        )));
    }
    if section.triangles.is_empty() {
        return Err(Mesh3dError::BadSection("it has no triangles".into()));
    }
    for (t, tri) in section.triangles.iter().enumerate() {
        if let Some(&k) = tri.iter().find(|&&k| k >= n) {
            return Err(Mesh3dError::BadSection(format!(
                "triangle {t} refers to node {k} but the section has {n} nodes"
            )));
        }
        let [a, b, c] = tri.map(|k| section.nodes[k]);
        let area = crate::mesh::signed_area(a, b, c);
        if !(area > 0.0) {
            return Err(Mesh3dError::BadSection(format!(
                "triangle {t} has area {area:e} m2: not counter-clockwise, or flat"
            )));
        }
    }
    let mut nodes = Vec::with_capacity(n * (layers + 1));
    for l in 0..=layers {
        // l / layers first, so that the last layer is at `width` exactly.
        let y = width * (l as f64 / layers as f64);
        nodes.extend(section.nodes.iter().map(|p| [p[0], y, p[1]]));
    }
    let mut tets = Vec::with_capacity(3 * layers * section.triangles.len());
    for l in 0..layers {
        for tri in &section.triangles {
            let mut v = *tri;
            v.sort_unstable();
            let [a, b, c] = v;
            let (lo, hi) = (l * n, (l + 1) * n);
            for t in [
                [a + lo, b + lo, c + lo, a + hi],
                [b + lo, c + lo, a + hi, b + hi],
                [c + lo, a + hi, b + hi, c + hi],
            ] {
                let p = t.map(|k| nodes[k]);
                // Positive volume: the sorted order may run either way round the triangle.
                tets.push(if signed_volume(p[0], p[1], p[2], p[3]) < 0.0 {
                    [t[0], t[2], t[1], t[3]]
                } else {
                    t
                });
            }
        }
    }
    Ok(TetMesh { nodes, tets })
}

/// The dam polygon (x, z) meshed by the 2D mesher with about `target_triangles` triangles,
/// extruded across the flume width in `layers` layers.
pub fn extruded_dam(
    polygon: &[[f64; 2]],
    target_triangles: usize,
    width: f64,
    layers: usize,
) -> Result<TetMesh, Mesh3dError> {
    // The cheap checks first: meshing the section takes time.
    if !(width > 0.0) || !width.is_finite() {
        return Err(Mesh3dError::BadWidth(width));
    }
    if layers == 0 {
        return Err(Mesh3dError::NoLayers);
    }
    let section = mesh_polygon(polygon, target_triangles)?;
    extrude(&section, width, layers)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{polygon_area, Mesh};

    /// Case A's section (docs/CASES.md) and the flume width W = 2.46 m.
    const CASE_A: [[f64; 2]; 4] = [[0.0, 0.0], [3.4, 0.0], [1.9, 1.0], [1.5, 1.0]];
    const W: f64 = 2.46;

    fn case_a(layers: usize) -> (Mesh, TetMesh) {
        let section = mesh_polygon(&CASE_A, 600).unwrap();
        let body = extrude(&section, W, layers).unwrap();
        (section, body)
    }

    /// Volume = section area x W: 1e-13 relative (round-off of some 10^4 terms of order
    /// 1e-4 m3; the prisms tile the slab exactly).
    #[test]
    fn volume_is_the_section_area_times_the_width() {
        for layers in [1, 7, 31] {
            let (section, body) = case_a(layers);
            let exact = polygon_area(&CASE_A) * W;
            let v = body.volume();
            assert!(
                (v - exact).abs() < 1e-13 * exact,
                "{layers} layers: {v} vs {exact}"
            );
            println!(
                "{layers} layers, {} tetrahedra: volume relative error {:.1e}",
                body.tets.len(),
                (v - exact).abs() / exact
            );
            assert_eq!(body.tets.len(), 3 * layers * section.triangles.len());
            assert_eq!(body.nodes.len(), (layers + 1) * section.nodes.len());
        }
    }

    /// Every tetrahedron has positive volume, not only non-negative: at least 1e-3 of the
    /// mean (a sliver would show as ~0). The prism's three have exactly a third of the
    /// prism's volume each (the same base and height), 1e-12 relative.
    #[test]
    fn every_tetrahedron_has_positive_volume() {
        let (section, body) = case_a(7);
        let mean = body.volume() / body.tets.len() as f64;
        let min = (0..body.tets.len())
            .map(|t| body.tet_volume(t))
            .fold(f64::INFINITY, f64::min);
        assert!(min > 1e-3 * mean, "smallest {min}, mean {mean}");
        println!("smallest tetrahedron {:.3} of the mean", min / mean);
        let dy = W / 7.0;
        for (t, tri) in section.triangles.iter().enumerate() {
            let [a, b, c] = tri.map(|k| section.nodes[k]);
            let third = crate::mesh::signed_area(a, b, c) * dy / 3.0;
            for k in 0..3 {
                let v = body.tet_volume(3 * t + k);
                assert!(
                    (v - third).abs() < 1e-12 * third,
                    "prism {t}: {v} vs {third}"
                );
            }
        }
    }

    /// Conforming: every face is held by one or two tetrahedra; an interior face by two,
    /// in opposite orientations (the two lie on either side of it); a boundary face lies on
    /// an end section (y = 0 or W) or on the section's boundary extruded (its nodes are the
    /// ends of one boundary edge of the section, in two neighbouring layers), and there are
    /// exactly 2 T + 2 n E of them (T triangles, E boundary edges, n layers).
    #[test]
    fn the_mesh_is_conforming_and_its_boundary_is_the_hull() {
        let layers = 5;
        let (section, body) = case_a(layers);
        let n = section.nodes.len();
        let boundary_edges: std::collections::BTreeSet<[usize; 2]> = section
            .boundary_edges()
            .iter()
            .map(|&[a, b]| [a.min(b), a.max(b)])
            .collect();
        let mut orientation: BTreeMap<[usize; 3], Vec<[usize; 3]>> = BTreeMap::new();
        for &t in &body.tets {
            for f in faces_outward(t) {
                let mut key = f;
                key.sort_unstable();
                orientation.entry(key).or_default().push(f);
            }
        }
        let mut boundary = 0;
        for (key, held) in &orientation {
            match held.len() {
                2 => {
                    // Opposite orientations: the area vectors cancel exactly (same nodes).
                    let [u, v] = [
                        body.face_area_vector(held[0]),
                        body.face_area_vector(held[1]),
                    ];
                    let sum: f64 = (0..3).map(|k| (u[k] + v[k]).abs()).sum();
                    let size: f64 = (0..3).map(|k| u[k].abs()).sum();
                    assert!(
                        sum < 1e-12 * size,
                        "interior face {key:?} held the same way twice"
                    );
                }
                1 => {
                    boundary += 1;
                    let ys: Vec<f64> = key.iter().map(|&k| body.nodes[k][1]).collect();
                    let end = ys.iter().all(|&y| y == 0.0) || ys.iter().all(|&y| y == W);
                    let mut in_section: Vec<usize> = key.iter().map(|&k| k % n).collect();
                    in_section.sort_unstable();
                    in_section.dedup();
                    let layer: Vec<usize> = key.iter().map(|&k| k / n).collect();
                    let side = in_section.len() == 2
                        && boundary_edges.contains(&[in_section[0], in_section[1]])
                        && layer.iter().max().unwrap() - layer.iter().min().unwrap() == 1;
                    assert!(end || side, "boundary face {key:?} is not on the hull");
                }
                m => panic!("face {key:?} held by {m} tetrahedra"),
            }
        }
        assert_eq!(
            boundary,
            2 * section.triangles.len() + 2 * layers * boundary_edges.len()
        );
        println!(
            "{} faces, {boundary} on the boundary ({} triangles, {} boundary edges, {layers} layers)",
            orientation.len(),
            section.triangles.len(),
            boundary_edges.len()
        );
    }

    /// The outward area vectors of the boundary faces add up to zero (a closed surface),
    /// 1e-13 of the total boundary area; and (1/3) sum of x . n dA is the volume (the
    /// divergence theorem: the normals point out), 1e-12 relative.
    #[test]
    fn the_boundary_normals_integrate_to_zero() {
        let (_, body) = case_a(9);
        let faces = body.boundary_faces();
        let mut total = [0.0; 3];
        let mut area = 0.0;
        let mut flux = 0.0;
        for &f in &faces {
            let s = body.face_area_vector(f);
            for k in 0..3 {
                total[k] += s[k];
            }
            area += dot(s, s).sqrt();
            let x = body.nodes[f[0]];
            flux += dot(x, s) / 3.0;
        }
        for k in 0..3 {
            assert!(total[k].abs() < 1e-13 * area, "component {k}: {}", total[k]);
        }
        let v = body.volume();
        assert!((flux - v).abs() < 1e-12 * v, "{flux} vs {v}");
        println!(
            "boundary normals: sum {:.1e} of the boundary area, divergence theorem {:.1e}",
            total.iter().map(|t| t.abs()).fold(0.0, f64::max) / area,
            (flux - v).abs() / v
        );
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let section = mesh_polygon(&CASE_A, 50).unwrap();
        for w in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(
                matches!(extrude(&section, w, 3), Err(Mesh3dError::BadWidth(_))),
                "width {w}"
            );
            assert!(matches!(
                extruded_dam(&CASE_A, 50, w, 3),
                Err(Mesh3dError::BadWidth(_))
            ));
        }
        assert_eq!(extrude(&section, W, 0), Err(Mesh3dError::NoLayers));
        assert_eq!(extruded_dam(&CASE_A, 50, W, 0), Err(Mesh3dError::NoLayers));
        let mut nan = section.clone();
        nan.nodes[3][1] = f64::NAN;
        assert!(
            matches!(extrude(&nan, W, 3), Err(Mesh3dError::BadSection(m)) if m.contains("node 3"))
        );
        let mut out_of_range = section.clone();
        out_of_range.triangles[0][2] = section.nodes.len();
        assert!(matches!(
            extrude(&out_of_range, W, 3),
            Err(Mesh3dError::BadSection(_))
        ));
        let mut clockwise = section.clone();
        clockwise.triangles[1].swap(0, 1);
        assert!(
            matches!(extrude(&clockwise, W, 3), Err(Mesh3dError::BadSection(m)) if m.contains("triangle 1"))
        );
        assert!(matches!(
            extrude(&Mesh::default(), W, 3),
            Err(Mesh3dError::BadSection(_))
        ));
        assert!(matches!(
            extruded_dam(&[[0.0, 0.0], [1.0, 0.0]], 50, W, 3),
            Err(Mesh3dError::Section(MeshError::TooFewVertices(2)))
        ));
    }
}
