//! The 3D alpha shape of a node cloud, PFEM's remeshing in 3D: of the Delaunay tetrahedra,
//! keep those whose circumradius is at most `alpha * h` (h the mesh size, as the 2D
//! [`crate::mesh::alpha_shape`]), which removes the tetrahedra spanning the body's
//! concavities and free surface, and drop the flat ones (zero volume in floating point:
//! the slivers of a flat hull face, which the Delaunay mesh keeps with exact orientation).

use super::delaunay::{Delaunay3d, DelaunayError, FACE_OPPOSITE};
use super::{signed_volume, TetMesh};

/// The kept tetrahedra and the surface that bounds them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AlphaShape3d {
    /// Node-index quadruples of positive volume, in the Delaunay mesh's order.
    pub tets: Vec<[usize; 4]>,
    /// The faces of a kept tetrahedron not shared with another kept one, ordered so that the
    /// normal (second - first) x (third - first) points out of the body.
    pub boundary_faces: Vec<[usize; 3]>,
}

/// The alpha shape of `nodes` \[m\] with mesh size `h` \[m\]: the Delaunay tetrahedralisation
/// (errors as [`Delaunay3d::new`]) trimmed by [`alpha_shape_of`].
pub fn alpha_shape(nodes: &[[f64; 3]], alpha: f64, h: f64) -> Result<AlphaShape3d, DelaunayError> {
    let delaunay = Delaunay3d::new(nodes)?;
    Ok(alpha_shape_of(&delaunay, nodes, alpha, h))
}

/// The alpha shape of an existing Delaunay tetrahedralisation of `nodes`: the tetrahedra of
/// circumradius at most `alpha * h` and of positive floating-point volume.
pub fn alpha_shape_of(
    delaunay: &Delaunay3d,
    nodes: &[[f64; 3]],
    alpha: f64,
    h: f64,
) -> AlphaShape3d {
    let r_max = alpha * h;
    let kept: Vec<bool> = delaunay
        .tets
        .iter()
        .zip(&delaunay.circumradii)
        .map(|(t, &r)| {
            let [a, b, c, d] = t.map(|k| nodes[k]);
            r <= r_max && signed_volume(a, b, c, d) > 0.0
        })
        .collect();
    let mut shape = AlphaShape3d::default();
    for (t, tet) in delaunay.tets.iter().enumerate() {
        if !kept[t] {
            continue;
        }
        shape.tets.push(*tet);
        for (i, n) in delaunay.neighbours[t].iter().enumerate() {
            if !n.is_some_and(|n| kept[n]) {
                shape.boundary_faces.push(FACE_OPPOSITE[i].map(|k| tet[k]));
            }
        }
    }
    shape
}

impl AlphaShape3d {
    /// The nodes on the boundary faces (the body's surface, free or on a wall), sorted.
    pub fn boundary_nodes(&self) -> Vec<usize> {
        let mut nodes: Vec<usize> = self.boundary_faces.iter().flatten().copied().collect();
        nodes.sort_unstable();
        nodes.dedup();
        nodes
    }

    /// The kept tetrahedra as a [`TetMesh`] of `nodes`.
    pub fn to_mesh(&self, nodes: &[[f64; 3]]) -> TetMesh {
        TetMesh {
            nodes: nodes.to_vec(),
            tets: self.tets.clone(),
        }
    }
}

/// Mean edge length \[m\] of the tetrahedra (each edge counted once per tetrahedron holding
/// it): the mesh size h of the alpha shape, as [`crate::mesh::Mesh::mean_edge_length`] in 2D.
pub fn mean_edge_length(nodes: &[[f64; 3]], tets: &[[usize; 4]]) -> f64 {
    let mut sum = 0.0;
    for t in tets {
        for (i, j) in [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)] {
            let (p, q) = (nodes[t[i]], nodes[t[j]]);
            sum += ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
        }
    }
    sum / (6 * tets.len()).max(1) as f64
}
