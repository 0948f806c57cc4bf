//! The solid's current mesh as the mapper receives it: node positions and triangles.

use crate::error::MapError;

/// A triangle whose signed area is below `-INVERTED_TOLERANCE` times its longest edge
/// squared is inverted (clockwise). Slivers within round-off of zero area are accepted: they
/// carry no area and do not disturb the transfer.
pub const INVERTED_TOLERANCE: f64 = 1e-12;

/// A checked solid mesh: finite positions, indices in range, no inverted triangle.
#[derive(Debug, Clone, PartialEq)]
pub struct SolidMesh {
    /// Version of the mesh (bumps when the solid remeshes).
    pub(crate) version: u64,
    /// Node positions [m], (x, z) interleaved.
    pub(crate) nodes: Vec<f64>,
    /// Node indices, three per triangle, counter-clockwise.
    pub(crate) triangles: Vec<u32>,
}

impl SolidMesh {
    pub fn new(version: u64, nodes: Vec<f64>, triangles: Vec<u32>) -> Result<Self, MapError> {
        validate(&nodes, &triangles)?;
        Ok(SolidMesh {
            version,
            nodes,
            triangles,
        })
    }

    /// Version of the mesh (bumps when the solid remeshes).
    pub fn version(&self) -> u64 {
        self.version
    }

    /// Node positions \[m\], (x, z) interleaved.
    pub fn nodes(&self) -> &[f64] {
        &self.nodes
    }

    /// Node indices, three per triangle, counter-clockwise.
    pub fn triangles(&self) -> &[u32] {
        &self.triangles
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len() / 2
    }

    pub fn triangle_count(&self) -> usize {
        self.triangles.len() / 3
    }

    pub fn node(&self, k: usize) -> [f64; 2] {
        [self.nodes[2 * k], self.nodes[2 * k + 1]]
    }

    /// Node indices of triangle `t`.
    pub fn triangle_nodes(&self, t: usize) -> [usize; 3] {
        let ix = &self.triangles[3 * t..3 * t + 3];
        [ix[0] as usize, ix[1] as usize, ix[2] as usize]
    }

    /// Vertex positions of triangle `t` \[m\].
    pub fn triangle(&self, t: usize) -> [[f64; 2]; 3] {
        let [a, b, c] = self.triangle_nodes(t);
        [self.node(a), self.node(b), self.node(c)]
    }
}

/// Check a mesh before taking it: finite (x, z) pairs, index triples below the node count,
/// no inverted triangle.
pub fn validate(nodes: &[f64], triangles: &[u32]) -> Result<(), MapError> {
    check_nodes(nodes)?;
    check_triangles(triangles, nodes.len() / 2)?;
    let node = |k: u32| [nodes[2 * k as usize], nodes[2 * k as usize + 1]];
    for (t, ix) in triangles.chunks_exact(3).enumerate() {
        let [a, b, c] = [node(ix[0]), node(ix[1]), node(ix[2])];
        let twice_area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        let longest = [(a, b), (b, c), (c, a)]
            .iter()
            .map(|(p, q)| (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2))
            .fold(0.0, f64::max);
        if twice_area < -2.0 * INVERTED_TOLERANCE * longest {
            return Err(MapError::BadMesh(format!(
                "triangle {t} (nodes {}, {}, {}) is clockwise, signed area {:.3e} m2: \
                 the mesh is inverted there (triangles must be counter-clockwise)",
                ix[0],
                ix[1],
                ix[2],
                0.5 * twice_area
            )));
        }
    }
    Ok(())
}

/// Positions come as (x, z) pairs of finite numbers.
pub fn check_nodes(nodes: &[f64]) -> Result<(), MapError> {
    if nodes.len() % 2 > 0 {
        return Err(MapError::BadMesh(format!(
            "solid_nodes has {} values, not (x, z) pairs",
            nodes.len()
        )));
    }
    if let Some(i) = nodes.iter().position(|v| !v.is_finite()) {
        return Err(MapError::BadMesh(format!(
            "solid node {} has a non-finite coordinate",
            i / 2
        )));
    }
    Ok(())
}

/// Triangles come as index triples, each below the node count.
pub fn check_triangles(triangles: &[u32], node_count: usize) -> Result<(), MapError> {
    if triangles.len() % 3 > 0 {
        return Err(MapError::BadMesh(format!(
            "solid_triangles has {} indices, not triples",
            triangles.len()
        )));
    }
    if let Some(i) = triangles.iter().position(|&k| k as usize >= node_count) {
        return Err(MapError::BadMesh(format!(
            "triangle {} refers to node {} but the mesh has {node_count} nodes",
            i / 3,
            triangles[i]
        )));
    }
    Ok(())
}
