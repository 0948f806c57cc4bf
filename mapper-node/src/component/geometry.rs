//! The geometry cache: the solid's mesh as it arrives (nodes of a new version wait for the
//! elements of that version), and the overlaps and node stencils built from it, rebuilt
//! only when the mesh changes.

use super::*;

/// The solid's current mesh: triangles (2D) or tetrahedra (3D).
#[derive(Debug, Clone)]
pub(super) enum Mesh {
    Two(SolidMesh),
    Three(TetMesh),
}

impl Mesh {
    pub(super) fn version(&self) -> u64 {
        match self {
            Mesh::Two(m) => m.version,
            Mesh::Three(m) => m.version,
        }
    }

    pub(super) fn nodes(&self) -> &[f64] {
        match self {
            Mesh::Two(m) => &m.nodes,
            Mesh::Three(m) => &m.nodes,
        }
    }

    /// Node indices, 3 or 4 per element.
    pub(super) fn elements(&self) -> &[u32] {
        match self {
            Mesh::Two(m) => &m.triangles,
            Mesh::Three(m) => &m.tets,
        }
    }
}

/// The dimension's overlaps and node stencils.
#[derive(Debug, Clone)]
pub(super) enum Kernels {
    Two(Overlaps, NodeWeights),
    Three(Overlaps3, NodeWeights3),
}

impl Default for Kernels {
    fn default() -> Self {
        Kernels::Two(Overlaps::default(), NodeWeights::default())
    }
}

impl Kernels {
    /// Clip the mesh and place its nodes, into the previous buffers when they are of the
    /// same dimension.
    pub(super) fn rebuild(
        &mut self,
        grid: &MapperGrid,
        mesh: &Mesh,
        blocked: &[bool],
    ) -> Result<(), ModelError> {
        match (grid, mesh) {
            (MapperGrid::Two(g), Mesh::Two(m)) => {
                if !matches!(self, Kernels::Two(..)) {
                    *self = Kernels::default();
                }
                if let Kernels::Two(o, w) = self {
                    o.rebuild(g, m)?;
                    w.rebuild(g, m, blocked);
                }
            }
            (MapperGrid::Three(g), Mesh::Three(m)) => {
                if !matches!(self, Kernels::Three(..)) {
                    *self = Kernels::Three(Overlaps3::default(), NodeWeights3::default());
                }
                if let Kernels::Three(o, w) = self {
                    o.rebuild(g, m)?;
                    w.rebuild(g, m, blocked);
                }
            }
            _ => {
                return Err(ModelError::Other(
                    "the mesh and the grid differ in dimension".into(),
                ))
            }
        }
        Ok(())
    }

    pub(super) fn pieces(&self) -> usize {
        match self {
            Kernels::Two(o, _) => o.pieces(),
            Kernels::Three(o, _) => o.pieces(),
        }
    }

    /// Solid area (2D) or volume (3D) in each cell, the raw sum of pieces.
    pub(super) fn covered_into(&self, cells: usize, covered: &mut Vec<f64>) {
        match self {
            Kernels::Two(o, _) => o.covered_area_into(cells, covered),
            Kernels::Three(o, _) => o.covered_volume_into(covered),
        }
    }

    /// Measure of all the elements, of those wholly inside the grid, and of their pieces.
    pub(super) fn measures(&self) -> [f64; 3] {
        match self {
            Kernels::Two(o, _) => [o.solid_area, o.inside_area, o.inside_piece_area],
            Kernels::Three(o, _) => [o.solid_volume, o.inside_volume, o.inside_piece_volume],
        }
    }

    pub(super) fn nodal_totals(
        &self,
        density: &[f64],
        components: usize,
    ) -> Result<Vec<f64>, MapError> {
        match self {
            Kernels::Two(o, _) => o.nodal_totals(density, components),
            Kernels::Three(o, _) => o.nodal_totals(density, components),
        }
    }

    pub(super) fn covered_integral(
        &self,
        covered: &[f64],
        density: &[f64],
        components: usize,
    ) -> Result<Vec<f64>, MapError> {
        match self {
            Kernels::Two(o, _) => o.covered_integral(covered, density, components),
            Kernels::Three(o, _) => o.covered_integral(covered, density, components),
        }
    }

    pub(super) fn interpolate(
        &self,
        field: &[f64],
        components: usize,
    ) -> Result<Vec<f64>, MapError> {
        match self {
            Kernels::Two(_, w) => w.interpolate(field, components),
            Kernels::Three(_, w) => w.interpolate(field, components),
        }
    }

    /// Nodes placed, outside the grid, and with all their cells blocked.
    pub(super) fn node_counts(&self) -> [usize; 3] {
        match self {
            Kernels::Two(_, w) => [w.nodes(), w.outside_nodes, w.blocked_nodes],
            Kernels::Three(_, w) => [w.nodes(), w.outside_nodes, w.blocked_nodes],
        }
    }
}

/// The solid-to-fluid transfer of the current mesh.
#[derive(Debug, Clone, Default)]
pub(super) struct Geometry {
    pub(super) kernels: Kernels,
    /// Solid area [m2] (2D) or volume [m3] (3D) in each cell, before clamping.
    pub(super) covered: Vec<f64>,
    pub(super) porosity: Vec<f64>,
    /// Integral of the clamped covered fraction over the grid [m2 or m3].
    pub(super) covered_area: f64,
    /// Area (volume) removed by clamping the covered fraction to [0, 1].
    pub(super) clamped_area: f64,
}

impl Mapper {
    /// The committed mesh, or why there is none to use.
    pub(super) fn current_mesh(&self) -> Result<&Mesh, ModelError> {
        let elements = self.elements_name();
        if self.pending_nodes.is_some() || self.pending_triangles.is_some() {
            let committed = self.mesh.as_ref().map(|m| m.version());
            let nodes = self.pending_nodes.as_ref().map(|p| p.0).or(committed);
            let triangles = self.pending_triangles.as_ref().map(|p| p.0).or(committed);
            let show = |v: Option<u64>| v.map_or("none".to_string(), |v| v.to_string());
            return Err(ModelError::BadValue(format!(
                "`solid_nodes` is at mesh version {} but `{elements}` at {}: set both for \
                 the same version before reading the transfer",
                show(nodes),
                show(triangles)
            )));
        }
        self.mesh.as_ref().ok_or_else(|| {
            ModelError::OutOfOrder(format!("no solid mesh: set `solid_nodes` and `{elements}`"))
        })
    }

    /// Drop everything that depends on the mesh.
    pub(super) fn mesh_changed(&mut self) {
        if let Some(g) = self.geometry.take() {
            self.spare = g;
        }
        // The next rebuild is for the new mesh, not the restored geometry: it counts.
        self.rebuild_after_restore = false;
        self.node_pressure = None;
        self.node_darcy_force = None;
        self.totals = None;
    }

    pub(super) fn commit(&mut self, mesh: Mesh) {
        if self.mesh.as_ref().map(|m| m.version()) != Some(mesh.version()) {
            self.remeshes += 1;
        }
        self.mesh = Some(mesh);
        self.mesh_changed();
    }

    pub(super) fn set_nodes(&mut self, f: Field) -> Result<(), ModelError> {
        let grid = self.setup()?.grid.clone();
        grid.check_nodes(&f.data)?;
        let d = grid.dimension();
        let v = f.mesh_version;
        if let Some(mesh) = &self.mesh {
            if v < mesh.version() {
                return Err(stale("solid_nodes", v, mesh.version()));
            }
            if v == mesh.version() {
                if f.data.len() != mesh.nodes().len() {
                    return Err(ModelError::BadValue(format!(
                        "`solid_nodes` has {} nodes at mesh version {v}, which has {}: a mesh \
                         whose nodes change in number must bump its version",
                        f.data.len() / d,
                        mesh.nodes().len() / d
                    )));
                }
                // A rigid solid sends the same positions every step: equal values keep the
                // caches (the clipping is the expensive part); any moved node rebuilds them.
                if f.data != mesh.nodes() {
                    grid.check_mesh("solid_nodes", &f.data, mesh.elements())?;
                    let moved = grid.mesh(v, f.data, mesh.elements().to_vec());
                    self.mesh = Some(moved);
                    self.mesh_changed();
                }
                self.pending_nodes = None;
                return Ok(());
            }
        }
        // Checked before anything is taken, so that a rejected field leaves the pending one.
        match &self.pending_triangles {
            Some((tv, elements)) if *tv == v => {
                grid.check_mesh("solid_nodes", &f.data, elements)?;
                let elements = self
                    .pending_triangles
                    .take()
                    .map(|p| p.1)
                    .unwrap_or_default();
                self.commit(grid.mesh(v, f.data, elements));
                self.pending_nodes = None;
            }
            _ => self.pending_nodes = Some((v, f.data)),
        }
        Ok(())
    }

    /// `solid_triangles` (2D) or `solid_tetrahedra` (3D).
    pub(super) fn set_elements(&mut self, f: IndexField) -> Result<(), ModelError> {
        let grid = self.setup()?.grid.clone();
        let name = grid.elements_name();
        if f.data.len() % grid.arity() > 0 {
            return Err(MapError::BadMesh(format!(
                "`{name}` has {} indices, not {}",
                f.data.len(),
                if grid.arity() == 3 {
                    "triples"
                } else {
                    "quadruples"
                }
            ))
            .into());
        }
        let v = f.mesh_version;
        if let Some(mesh) = &self.mesh {
            if v < mesh.version() {
                return Err(stale(name, v, mesh.version()));
            }
            if v == mesh.version() {
                if f.data != mesh.elements() {
                    return Err(ModelError::BadValue(format!(
                        "`{name}` changed at mesh version {v}: a new mesh must bump its version"
                    )));
                }
                self.pending_triangles = None;
                return Ok(());
            }
        }
        match &self.pending_nodes {
            Some((nv, nodes)) if *nv == v => {
                grid.check_mesh(name, nodes, &f.data)?;
                let nodes = self.pending_nodes.take().map(|p| p.1).unwrap_or_default();
                self.commit(grid.mesh(v, nodes, f.data));
                self.pending_triangles = None;
            }
            _ => self.pending_triangles = Some((v, f.data)),
        }
        Ok(())
    }

    /// The overlaps and stencils of the current mesh, rebuilt if the mesh changed.
    pub(super) fn geometry(&mut self) -> Result<&Geometry, ModelError> {
        if self.geometry.is_none() {
            // Fail before the spare buffers are taken.
            self.setup()?;
            self.current_mesh()?;
            let mut g = std::mem::take(&mut self.spare);
            let setup = self
                .setup
                .as_ref()
                .ok_or_else(|| ModelError::OutOfOrder("the mapper is not instantiated".into()))?;
            let mesh = self.current_mesh()?;
            let grid = &setup.grid;
            g.kernels.rebuild(grid, mesh, &setup.blocked)?;
            tracing::debug!(
                mesh_version = mesh.version(),
                dimension = grid.dimension(),
                pieces = g.kernels.pieces(),
                outside_nodes = g.kernels.node_counts()[1],
                "rebuilt the cell-element overlaps and node stencils"
            );
            g.kernels.covered_into(grid.cell_count(), &mut g.covered);
            let cell_area = grid.cell_volume();
            let solid_fraction = 1.0 - setup.params.solid_porosity;
            g.porosity.clear();
            let mut covered_area = Sum::default();
            let mut clamped_area = Sum::default();
            for &a in &g.covered {
                let f = a / cell_area;
                let fc = f.clamp(0.0, 1.0);
                // Most cells hold no solid: skip their zero terms.
                if fc != 0.0 {
                    covered_area.add(fc * cell_area);
                }
                if f != fc {
                    clamped_area.add((f - fc).abs() * cell_area);
                }
                // docs/MODEL.md section 1: n = 1 - f (1 - n_r).
                g.porosity.push(1.0 - fc * solid_fraction);
            }
            g.covered_area = covered_area.value();
            g.clamped_area = clamped_area.value();
            self.geometry = Some(g);
            if self.rebuild_after_restore {
                self.rebuild_after_restore = false;
            } else {
                self.rebuilds += 1;
            }
        }
        self.geometry
            .as_ref()
            .ok_or_else(|| ModelError::Other("geometry cache missing".into()))
    }
}
