//! The solid's tetrahedral mesh in 3D, as the mapper would receive it: node positions
//! (x, y, z) and tetrahedra (the 3D sibling of [`crate::mesh::SolidMesh`]).

use crate::error::MapError;

/// A tetrahedron whose signed volume is below `-INVERTED_TOLERANCE` times its longest edge
/// cubed is inverted. Slivers within round-off of zero volume are accepted: they carry no
/// volume and do not disturb the transfer.
pub const INVERTED_TOLERANCE: f64 = 1e-12;

/// A checked tetrahedral mesh: finite positions, indices in range, no inverted tetrahedron.
#[derive(Debug, Clone, PartialEq)]
pub struct TetMesh {
    /// Version of the mesh (bumps when the solid remeshes).
    pub(crate) version: u64,
    /// Node positions \[m\], (x, y, z) interleaved.
    pub(crate) nodes: Vec<f64>,
    /// Node indices, four per tetrahedron, positively oriented:
    /// `(b - a) . ((c - a) x (d - a)) > 0`.
    pub(crate) tets: Vec<u32>,
}

/// Six times the signed volume of the tetrahedron (a, b, c, d) \[m3\].
pub fn six_volume(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> f64 {
    let u = sub(b, a);
    let v = sub(c, a);
    let w = sub(d, a);
    u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
        + u[2] * (v[0] * w[1] - v[1] * w[0])
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

impl TetMesh {
    pub fn new(version: u64, nodes: Vec<f64>, tets: Vec<u32>) -> Result<Self, MapError> {
        validate(&nodes, &tets)?;
        Ok(TetMesh {
            version,
            nodes,
            tets,
        })
    }

    pub fn version(&self) -> u64 {
        self.version
    }

    /// Node positions \[m\], (x, y, z) interleaved.
    pub fn nodes(&self) -> &[f64] {
        &self.nodes
    }

    /// Node indices, four per tetrahedron, positively oriented.
    pub fn tets(&self) -> &[u32] {
        &self.tets
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len() / 3
    }

    pub fn tet_count(&self) -> usize {
        self.tets.len() / 4
    }

    pub fn node(&self, k: usize) -> [f64; 3] {
        [
            self.nodes[3 * k],
            self.nodes[3 * k + 1],
            self.nodes[3 * k + 2],
        ]
    }

    /// Node indices of tetrahedron `t`.
    pub fn tet_nodes(&self, t: usize) -> [usize; 4] {
        let ix = &self.tets[4 * t..4 * t + 4];
        [
            ix[0] as usize,
            ix[1] as usize,
            ix[2] as usize,
            ix[3] as usize,
        ]
    }

    /// Vertex positions of tetrahedron `t` \[m\].
    pub fn tet(&self, t: usize) -> [[f64; 3]; 4] {
        self.tet_nodes(t).map(|k| self.node(k))
    }

    /// Volume of tetrahedron `t` \[m3\].
    pub fn tet_volume(&self, t: usize) -> f64 {
        let [a, b, c, d] = self.tet(t);
        six_volume(a, b, c, d) / 6.0
    }
}

/// Check a mesh before taking it: finite (x, y, z) triples, index quadruples below the node
/// count, no inverted tetrahedron.
pub fn validate(nodes: &[f64], tets: &[u32]) -> Result<(), MapError> {
    if nodes.len() % 3 > 0 {
        return Err(MapError::BadMesh(format!(
            "solid_nodes has {} values, not (x, y, z) triples",
            nodes.len()
        )));
    }
    if let Some(i) = nodes.iter().position(|v| !v.is_finite()) {
        return Err(MapError::BadMesh(format!(
            "solid node {} has a non-finite coordinate",
            i / 3
        )));
    }
    if tets.len() % 4 > 0 {
        return Err(MapError::BadMesh(format!(
            "solid_tetrahedra has {} indices, not quadruples",
            tets.len()
        )));
    }
    let node_count = nodes.len() / 3;
    if let Some(i) = tets.iter().position(|&k| k as usize >= node_count) {
        return Err(MapError::BadMesh(format!(
            "tetrahedron {} refers to node {} but the mesh has {node_count} nodes",
            i / 4,
            tets[i]
        )));
    }
    let node = |k: u32| {
        let k = 3 * k as usize;
        [nodes[k], nodes[k + 1], nodes[k + 2]]
    };
    for (t, ix) in tets.chunks_exact(4).enumerate() {
        let p = [node(ix[0]), node(ix[1]), node(ix[2]), node(ix[3])];
        let six = six_volume(p[0], p[1], p[2], p[3]);
        let mut longest: f64 = 0.0;
        for i in 0..4 {
            for j in i + 1..4 {
                let e = sub(p[j], p[i]);
                longest = longest.max((e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt());
            }
        }
        if six < -6.0 * INVERTED_TOLERANCE * longest.powi(3) {
            return Err(MapError::BadMesh(format!(
                "tetrahedron {t} (nodes {}, {}, {}, {}) is inverted, signed volume {:.3e} m3",
                ix[0],
                ix[1],
                ix[2],
                ix[3],
                six / 6.0
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_meshes_are_errors() {
        let unit = vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let m = TetMesh::new(1, unit.clone(), vec![0, 1, 2, 3]).unwrap();
        assert_eq!(m.tet_volume(0), 1.0 / 6.0);
        // Two vertices swapped: inverted.
        assert!(matches!(
            TetMesh::new(1, unit.clone(), vec![0, 2, 1, 3]),
            Err(MapError::BadMesh(m)) if m.contains("inverted")
        ));
        assert!(TetMesh::new(1, unit.clone(), vec![0, 1, 2, 4]).is_err());
        assert!(TetMesh::new(1, unit.clone(), vec![0, 1, 2]).is_err());
        assert!(TetMesh::new(1, unit[..11].to_vec(), vec![]).is_err());
        let mut nan = unit;
        nan[4] = f64::NAN;
        assert!(TetMesh::new(1, nan, vec![0, 1, 2, 3]).is_err());
    }
}
