//! The active band: the cells that hold water or can receive it within a sub-step, kept as
//! one span along x per line of cells (and per line of faces of each axis). Every stage of
//! a sub-step visits the band alone; outside it every face is at rest, every cell dry and
//! at zero pressure, which is exactly what the sweep over the whole grid leaves there.
//!
//! Why a margin of three cells around the water (W, the cells with f > 0 at the start of
//! the sub-step) is enough, stage by stage:
//! - the predictor sets only the faces of W's cells (the rest are at rest or fixed);
//! - the projection couples the wet cells (a subset of W) and corrects their faces;
//! - the extrapolation fills faces beside the cells within two cells of W (its own
//!   band), so a moving face has both its cells within three cells of W;
//! - the VOF moves water only through moving faces (and the inlet), so the cells it changes
//!   are within three cells of W, and the water reaches at most one cell further per
//!   sub-step (Courant number at most 1/2 per sweep, one sweep per axis).
//!
//! The inlet's and inflow sides' cells are always in the band (water enters there), and so
//! are the cells of the pressure pattern (the solve writes all of them).

use super::multi_index;
use crate::grid::Grid;

/// Cells of margin around the water: see the module text.
pub(super) const BAND_MARGIN: usize = 3;

/// Faces of an axis in the band from which the predictor and the VOF fluxes run on the
/// thread pool: below, a line's work (0.1-0.3 us a face) is less than waking the pool,
/// which on a loaded machine can take a scheduler slice. The bits do not depend on it.
pub(super) const PARALLEL_FACES: usize = 16_384;

/// Entries in the spans.
pub(super) fn total(spans: &[Span]) -> usize {
    spans.iter().map(|s| s.len()).sum()
}

/// A span `[lo, hi)` of indices along x; empty when `lo >= hi`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Span {
    pub lo: u32,
    pub hi: u32,
}

impl Span {
    pub const EMPTY: Span = Span {
        lo: u32::MAX,
        hi: 0,
    };

    #[inline]
    pub fn is_empty(self) -> bool {
        self.lo >= self.hi
    }

    /// The smallest span holding both.
    #[inline]
    pub fn hull(self, o: Span) -> Span {
        Span {
            lo: self.lo.min(o.lo),
            hi: self.hi.max(o.hi),
        }
    }

    #[inline]
    fn len(self) -> usize {
        if self.is_empty() {
            0
        } else {
            (self.hi - self.lo) as usize
        }
    }
}

/// The spans of the band over the cells and the faces of each axis.
#[derive(Clone, Debug)]
pub(super) struct Band<const D: usize> {
    /// Per line of cells along x (storage order), the span of band cells.
    pub cells: Vec<Span>,
    /// Per axis, per line of that axis's faces, the span of faces beside band cells.
    pub faces: [Vec<Span>; D],
    /// Cells in the band.
    pub count: usize,
}

impl<const D: usize> Band<D> {
    /// The whole grid.
    pub fn full(g: &Grid<D>) -> Self {
        let mut b = Band {
            cells: vec![
                Span {
                    lo: 0,
                    hi: g.cells[0] as u32,
                };
                g.cell_count() / g.cells[0]
            ],
            faces: std::array::from_fn(|_| Vec::new()),
            count: 0,
        };
        b.finish(g);
        b
    }

    /// The face spans and the count, from the cell spans: a face belongs to the band when
    /// a cell beside it does (the hull of the spans of the two lines of cells beside a line
    /// of faces across its axis).
    pub fn finish(&mut self, g: &Grid<D>) {
        let nx = g.cells[0];
        self.count = self.cells.iter().map(|s| s.len()).sum();
        // Along x: faces lo..=hi of cells lo..hi.
        let f0 = &mut self.faces[0];
        f0.clear();
        f0.extend(self.cells.iter().map(|s| {
            if s.is_empty() {
                Span::EMPTY
            } else {
                Span {
                    lo: s.lo,
                    hi: s.hi + 1,
                }
            }
        }));
        // Lines of cells: the multi-index without axis 0, strides in lines.
        let mut line_shape = [1usize; D];
        line_shape[..(D - 1)].copy_from_slice(&g.cells[1..D]);
        let mut line_strides = [1usize; D];
        for b in 1..D - 1 {
            line_strides[b] = line_strides[b - 1] * line_shape[b - 1];
        }
        for a in 1..D {
            let shape = g.face_shape(a);
            let lines = g.face_count(a) / nx;
            let out = &mut self.faces[a];
            out.clear();
            out.reserve(lines);
            for l in 0..lines {
                // The face line's multi-index (axis 0 at 0), its two cell lines.
                let idx = multi_index(shape, l * nx);
                let mut cell_line = 0;
                for b in 1..D {
                    if b != a {
                        cell_line += idx[b] * line_strides[b - 1];
                    }
                }
                let step = line_strides[a - 1];
                let mut s = Span::EMPTY;
                if idx[a] > 0 {
                    s = s.hull(self.cells[cell_line + (idx[a] - 1) * step]);
                }
                if idx[a] < g.cells[a] {
                    s = s.hull(self.cells[cell_line + idx[a] * step]);
                }
                out.push(s);
            }
        }
    }
}

/// The non-empty spans over an array of shape `shape` (lines along axis 0): each as the
/// index of the line's first entry, its multi-index (axis 0 at 0) and the span's ends.
#[inline]
pub(super) fn spans<const D: usize>(
    shape: [usize; D],
    spans: &[Span],
) -> impl Iterator<Item = (usize, [usize; D], usize, usize)> + '_ {
    let line = shape[0];
    spans
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.is_empty())
        .map(move |(l, s)| {
            (
                l * line,
                multi_index(shape, l * line),
                s.lo as usize,
                s.hi as usize,
            )
        })
}

/// Set `value` over the entries of the spans (lines of length `line`).
pub(super) fn fill<T: Copy>(buf: &mut [T], spans: &[Span], line: usize, value: T) {
    for (l, s) in spans.iter().enumerate() {
        if !s.is_empty() {
            let start = l * line;
            buf[start + s.lo as usize..start + s.hi as usize].fill(value);
        }
    }
}

/// The band of cells within `margin` cells (along every axis at once) of the cells of
/// `seed` (spans per line of cells), into `out`; `extra` spans are added undilated.
pub(super) fn dilate<const D: usize>(
    g: &Grid<D>,
    seed: &[Span],
    margin: usize,
    extra: &[Span],
    out: &mut Band<D>,
) {
    let nx = g.cells[0] as u32;
    let m = margin as u32;
    let mut cur: Vec<Span> = seed
        .iter()
        .map(|s| {
            if s.is_empty() {
                Span::EMPTY
            } else {
                Span {
                    lo: s.lo.saturating_sub(m),
                    hi: (s.hi + m).min(nx),
                }
            }
        })
        .collect();
    // Across each transverse axis: the hull over the lines within the margin.
    let mut stride = 1usize;
    let mut next = vec![Span::EMPTY; cur.len()];
    for b in 1..D {
        let n = g.cells[b];
        for (l, out) in next.iter_mut().enumerate() {
            let c = (l / stride) % n;
            let first = c.saturating_sub(margin);
            let last = (c + margin).min(n - 1);
            let base = l - c * stride;
            let mut s = Span::EMPTY;
            for q in first..=last {
                s = s.hull(cur[base + q * stride]);
            }
            *out = s;
        }
        std::mem::swap(&mut cur, &mut next);
        stride *= n;
    }
    for (s, e) in cur.iter_mut().zip(extra) {
        *s = s.hull(*e);
    }
    out.cells = cur;
    out.finish(g);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_band_holds_every_cell_within_the_margin_and_its_faces() {
        // A 3D grid, two seed cells: the band must hold every cell within the margin of
        // either along every axis at once (a box around each), and the faces of all of them.
        let g = Grid::new([0.0; 3], [1.0; 3], [9, 7, 8]).expect("grid");
        let (nx, ny) = (9, 7);
        let lines = 7 * 8;
        let mut seed = vec![Span::EMPTY; lines];
        let seeds = [[4usize, 3usize, 4usize], [0, 0, 7]];
        for c in seeds {
            let l = c[1] + ny * c[2];
            seed[l] = seed[l].hull(Span {
                lo: c[0] as u32,
                hi: c[0] as u32 + 1,
            });
        }
        let mut band = Band::full(&g);
        dilate(&g, &seed, 2, &vec![Span::EMPTY; lines], &mut band);
        let inside = |i: usize, j: usize, k: usize| {
            let s = band.cells[j + ny * k];
            !s.is_empty() && i >= s.lo as usize && i < s.hi as usize
        };
        let mut count = 0;
        for k in 0..8 {
            for j in 0..7 {
                for i in 0..nx {
                    let near = seeds.iter().any(|c| {
                        c[0].abs_diff(i) <= 2 && c[1].abs_diff(j) <= 2 && c[2].abs_diff(k) <= 2
                    });
                    if near {
                        assert!(inside(i, j, k), "cell ({i}, {j}, {k}) left out");
                    }
                    count += usize::from(inside(i, j, k));
                }
            }
        }
        assert_eq!(band.count, count);
        // The z-faces above the top band cell of column (4, 3) (k = 6) and below its lowest
        // (k = 2) are in the band; the next ones out are not.
        let zf = |i: usize, j: usize, k: usize| {
            let s = band.faces[2][j + ny * k];
            !s.is_empty() && i >= s.lo as usize && i < s.hi as usize
        };
        assert!(zf(4, 3, 7) && zf(4, 3, 2));
        assert!(!zf(4, 3, 8) && !zf(4, 3, 1));
        // x-faces: the upper face of the last cell of a span is in the band.
        let s = band.cells[3 + ny * 4];
        assert_eq!(band.faces[0][3 + ny * 4].hi, s.hi + 1);
    }
}
