//! The table of pieces that both overlaps build, generic in the nodes per element (`N` = 3
//! for triangles, 4 for tetrahedra): every piece of every element inside every grid cell,
//! with its cell, its measure (area in 2D, volume in 3D) and the integrals of the element's
//! linear shape functions over it. Everything after the clipping is the same in 2D and 3D:
//! the parallel build in fixed chunks, the per-cell covered measure and the conservative
//! nodal totals.

use crate::error::MapError;
use crate::sum::Sum;
use rayon::prelude::*;

/// The pieces of a run of consecutive elements.
#[derive(Debug, Clone, Default)]
pub(crate) struct Chunk<const N: usize> {
    /// Pieces of the chunk's element t are `start[t]..start[t + 1]`.
    pub start: Vec<usize>,
    /// Cell-field index of each piece.
    pub cell: Vec<u32>,
    /// Area \[m2\] or volume \[m3\] of each piece.
    pub measure: Vec<f64>,
    /// Each piece's measure times the linear shape function of each of the element's nodes
    /// at the piece's centroid: the exact integral of the shape functions over the piece,
    /// since they are linear. They add up to the piece's measure.
    pub share: Vec<[f64; N]>,
    /// Node indices of each element.
    pub element_nodes: Vec<[u32; N]>,
    /// Compensated sums of: the element measures, those of the elements inside the grid,
    /// and their pieces.
    pub sums: [Sum; 3],
}

impl<const N: usize> Chunk<N> {
    /// Empty the buffers for `elements` elements of about `pieces_each` pieces, keeping
    /// their memory (a moving mesh is clipped every step).
    pub fn reset(&mut self, elements: usize, pieces_each: usize) {
        self.start.clear();
        self.cell.clear();
        self.measure.clear();
        self.share.clear();
        self.element_nodes.clear();
        self.sums = Default::default();
        self.start.reserve(elements + 1);
        self.element_nodes.reserve(elements);
        self.cell.reserve(pieces_each * elements);
        self.measure.reserve(pieces_each * elements);
        self.share.reserve(pieces_each * elements);
        self.start.push(0);
    }
}

/// The pieces of a mesh on a grid, grouped by element in mesh order.
#[derive(Debug, Clone, Default)]
pub(crate) struct Pieces<const N: usize> {
    /// The pieces of consecutive chunks of elements, in mesh order. Kept as built by the
    /// parallel tasks: joining them into one array would copy megabytes per rebuild.
    chunks: Vec<Chunk<N>>,
    /// Nodes of the mesh and cells of the grid the pieces were built on.
    nodes: usize,
    cells: usize,
}

impl<const N: usize> Pieces<N> {
    /// Fill the table for `elements` elements in chunks of `chunk` (fixed, not derived from
    /// the thread count, so that the sums combine in the same order on any machine), in
    /// parallel; `fill(chunk, first, end)` clips elements `first..end`. Returns the three
    /// sums of [`Chunk::sums`], combined in mesh order.
    pub fn rebuild(
        &mut self,
        elements: usize,
        nodes: usize,
        cells: usize,
        chunk: usize,
        fill: impl Fn(&mut Chunk<N>, usize, usize) -> Result<(), MapError> + Sync,
    ) -> Result<[f64; 3], MapError> {
        self.nodes = nodes;
        self.cells = cells;
        self.chunks
            .resize_with(elements.div_ceil(chunk), Chunk::default);
        let results: Vec<Result<(), MapError>> = self
            .chunks
            .par_iter_mut()
            .enumerate()
            .map(|(c, ch)| fill(ch, c * chunk, ((c + 1) * chunk).min(elements)))
            .collect();
        // The first failing chunk in mesh order, whichever thread finished first.
        results.into_iter().collect::<Result<(), _>>()?;
        let mut sums = [Sum::default(); 3];
        for ch in &self.chunks {
            for (s, cs) in sums.iter_mut().zip(&ch.sums) {
                s.merge(cs);
            }
        }
        Ok(sums.map(|s| s.value()))
    }

    pub fn count(&self) -> usize {
        self.chunks.iter().map(|c| c.cell.len()).sum()
    }

    /// The raw sum of the pieces' measures in each cell, into a caller's buffer.
    pub fn measure_into(&self, covered: &mut Vec<f64>) {
        covered.clear();
        covered.resize(self.cells, 0.0);
        // Sequential in mesh order: the sums are the same bytes on every run.
        for chunk in &self.chunks {
            for (&c, &a) in chunk.cell.iter().zip(&chunk.measure) {
                covered[c as usize] += a;
            }
        }
    }

    /// Conservative nodal totals of a piecewise-constant cell density with `components`
    /// values per cell: F_k = sum over the pieces of density(cell) times the integral of
    /// node k's shape function over the piece.
    pub fn nodal_totals(&self, density: &[f64], components: usize) -> Result<Vec<f64>, MapError> {
        self.check_cell_field("force density", density, components)?;
        let mut total = vec![0.0; self.nodes * components];
        for chunk in &self.chunks {
            for (t, element) in chunk.element_nodes.iter().enumerate() {
                for p in chunk.start[t]..chunk.start[t + 1] {
                    let cell = chunk.cell[p] as usize;
                    let d = &density[cell * components..(cell + 1) * components];
                    for (&node, &w) in element.iter().zip(&chunk.share[p]) {
                        let n = node as usize * components;
                        for (fi, di) in total[n..n + components].iter_mut().zip(d) {
                            *fi += w * di;
                        }
                    }
                }
            }
        }
        Ok(total)
    }

    /// A cell field must have `components` values for each cell of the grid built on.
    pub fn check_cell_field(
        &self,
        what: &str,
        field: &[f64],
        components: usize,
    ) -> Result<(), MapError> {
        if components == 0 || field.len() != self.cells * components {
            return Err(MapError::BadField(format!(
                "{what} has {} values, the grid {} cells x {components} components",
                field.len(),
                self.cells
            )));
        }
        Ok(())
    }

    /// Sum over cells of density(cell) times the solid measure in the cell (`covered`,
    /// named `what` in errors), compensated.
    pub fn covered_integral(
        &self,
        what: &str,
        covered: &[f64],
        density: &[f64],
        components: usize,
    ) -> Result<Vec<f64>, MapError> {
        self.check_cell_field("force density", density, components)?;
        if covered.len() != self.cells {
            return Err(MapError::BadField(format!(
                "{what} have {} values, the grid {} cells",
                covered.len(),
                self.cells
            )));
        }
        let mut total = vec![Sum::default(); components];
        for (c, &a) in covered.iter().enumerate() {
            if a != 0.0 {
                for (k, t) in total.iter_mut().enumerate() {
                    t.add(a * density[c * components + k]);
                }
            }
        }
        Ok(total.iter().map(Sum::value).collect())
    }
}
