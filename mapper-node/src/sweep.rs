//! The sweep that cuts one convex element (a triangle in 2D, a tetrahedron in 3D) into its
//! grid-cell pieces, shared by both dimensions: along axis 0 it cuts off one slab per cell
//! face, each slab along axis 1 one column per face, and so on down to the cells. The
//! element's coordinates are relative to the corner of the first cell it touches.

use crate::error::MapError;
use crate::overlap::floor;
use schemas::grid::Grid;

/// A convex shape that can be cut by axis-aligned lines or planes ([`crate::clip::Polygon`],
/// [`crate::clip3::Polyhedron`]).
pub(crate) trait Convex: Default {
    /// Smallest and largest coordinate along `axis`.
    fn bounds(&self, axis: usize) -> (f64, f64);
    /// Split by `coordinate[axis] = c`, which crosses the shape, into the parts below and
    /// above.
    fn split_crossing(
        &self,
        axis: usize,
        c: f64,
        below: &mut Self,
        above: &mut Self,
    ) -> Result<(), MapError>;
    fn clear(&mut self);
    fn is_empty(&self) -> bool;
}

/// Most axes (3D).
const MAX_D: usize = 3;
/// Positions of the buffers: the shape at each level (0: the element, D: a cell piece),
/// then one rest buffer per level.
const REST: usize = MAX_D + 1;

/// The buffers of a sweep, reused from element to element. They are addressed through a
/// table of positions, so that a cut that leaves the shape on one side swaps two entries of
/// the table instead of copying vertices.
pub(crate) struct Sweep<P> {
    bufs: [P; 2 * MAX_D + 1],
    at: [usize; 2 * MAX_D + 1],
}

impl<P: Convex> Default for Sweep<P> {
    fn default() -> Self {
        Sweep {
            bufs: std::array::from_fn(|_| P::default()),
            at: std::array::from_fn(|k| k),
        }
    }
}

impl<P: Convex> Sweep<P> {
    /// The element to cut (level 0).
    pub fn element(&mut self) -> &mut P {
        &mut self.bufs[self.at[0]]
    }

    fn get(&self, position: usize) -> &P {
        &self.bufs[self.at[position]]
    }

    fn clear(&mut self, position: usize) {
        self.bufs[self.at[position]].clear();
    }

    /// Split the shape at `from` by `coordinate[axis] = c` into the part below, to `below`,
    /// and the rest, which stays at `from` (using `rest` as the spare buffer).
    fn cut(
        &mut self,
        axis: usize,
        c: f64,
        from: usize,
        below: usize,
        rest: usize,
    ) -> Result<(), MapError> {
        let (lo, hi) = self.get(from).bounds(axis);
        if hi <= c {
            self.at.swap(below, from);
            self.clear(from);
        } else if lo >= c {
            self.clear(below);
        } else {
            let [f, b, r] = [self.at[from], self.at[below], self.at[rest]];
            let (shape, below_buf, rest_buf) = three(&mut self.bufs, f, b, r)?;
            shape.split_crossing(axis, c, below_buf, rest_buf)?;
            self.at.swap(from, rest);
        }
        Ok(())
    }

    /// Cut the element (already in [`Sweep::element`], relative to the corner of cell
    /// `first`) into the cells `first..=last`; `c_lo[a] < 0` when it starts before the
    /// grid along axis a, whose part there is dropped. `emit(piece, cell)` gets each
    /// non-empty piece, in the order of the sweep.
    pub fn run<const D: usize>(
        &mut self,
        grid: &Grid<D>,
        first: [usize; D],
        last: [usize; D],
        c_lo: [f64; D],
        emit: &mut impl FnMut(&P, [usize; D]) -> Result<(), MapError>,
    ) -> Result<(), MapError> {
        debug_assert!(D <= MAX_D);
        // Parts of the element before the grid's lower faces are not on the grid.
        for (a, &c) in c_lo.iter().enumerate() {
            if c < 0.0 {
                self.cut(a, 0.0, 0, D, REST)?;
            }
        }
        let mut cell = first;
        self.level(0, grid, first, last, &mut cell, emit)
    }

    fn level<const D: usize>(
        &mut self,
        a: usize,
        grid: &Grid<D>,
        first: [usize; D],
        last: [usize; D],
        cell: &mut [usize; D],
        emit: &mut impl FnMut(&P, [usize; D]) -> Result<(), MapError>,
    ) -> Result<(), MapError> {
        let h = grid.spacing[a];
        // Below axis 0, start at the shape's lowest cell: cells below it hold nothing.
        let start = if a == 0 {
            first[0]
        } else {
            (floor(self.get(a).bounds(a).0 / h).max(0.0) as usize + first[a]).min(last[a])
        };
        for i in start..=last[a] {
            if self.get(a).is_empty() {
                break;
            }
            // The last cell inside the grid takes all that is left, so that a vertex on a
            // cell face that round-off puts a hair beyond it is not lost.
            if i == last[a] && last[a] + 1 < grid.cells[a] {
                self.at.swap(a + 1, a);
                self.clear(a);
            } else {
                self.cut(a, (i + 1 - first[a]) as f64 * h, a, a + 1, REST + a)?;
            }
            if self.get(a + 1).is_empty() {
                continue;
            }
            cell[a] = i;
            if a + 1 == D {
                emit(self.get(D), *cell)?;
            } else {
                self.level(a + 1, grid, first, last, cell, emit)?;
            }
        }
        // What is left at this level lies beyond the grid along axis a.
        Ok(())
    }
}

/// Three distinct elements of a slice: the first shared, the other two mutable.
fn three<T>(s: &mut [T], a: usize, b: usize, c: usize) -> Result<(&T, &mut T, &mut T), MapError> {
    let mut out: [Option<&mut T>; 3] = [None, None, None];
    for (k, x) in s.iter_mut().enumerate() {
        if k == a {
            out[0] = Some(x);
        } else if k == b {
            out[1] = Some(x);
        } else if k == c {
            out[2] = Some(x);
        }
    }
    match out {
        [Some(x), Some(y), Some(z)] => Ok((x, y, z)),
        _ => Err(MapError::BadMesh(
            "internal: the sweep's buffers overlap".to_string(),
        )),
    }
}
