//! The fluid's uniform Cartesian grid, as the shared `grid` parameter describes it
//! (docs/VARIABLES.md): cell (i, j) spans `[x_min + i dx, x_min + (i+1) dx] x
//! [z_min + j dz, z_min + (j+1) dz]`, cell-field index `i + nx * j`.

use crate::error::MapError;
use serde::{Deserialize, Serialize};

/// The shared `grid` parameter [m].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    pub x_min: f64,
    pub x_max: f64,
    pub z_min: f64,
    pub z_max: f64,
    pub nx: usize,
    pub nz: usize,
}

impl Grid {
    /// A checked grid: finite bounds, `x_max > x_min`, `z_max > z_min`, at least one cell
    /// each way, and a cell count that fits the u32 cell indices of the overlap tables.
    pub fn new(
        x_min: f64,
        x_max: f64,
        z_min: f64,
        z_max: f64,
        nx: usize,
        nz: usize,
    ) -> Result<Self, MapError> {
        let g = Grid {
            x_min,
            x_max,
            z_min,
            z_max,
            nx,
            nz,
        };
        g.validate()?;
        Ok(g)
    }

    pub fn validate(&self) -> Result<(), MapError> {
        let finite = [self.x_min, self.x_max, self.z_min, self.z_max]
            .iter()
            .all(|v| v.is_finite());
        if !finite || self.x_max <= self.x_min || self.z_max <= self.z_min {
            return Err(MapError::BadGrid(format!(
                "bounds x {}..{} m, z {}..{} m must be finite and increasing",
                self.x_min, self.x_max, self.z_min, self.z_max
            )));
        }
        if self.nx == 0 || self.nz == 0 {
            return Err(MapError::BadGrid(format!(
                "nx = {} and nz = {} must be at least 1",
                self.nx, self.nz
            )));
        }
        match self.nx.checked_mul(self.nz) {
            Some(n) if n < u32::MAX as usize => Ok(()),
            _ => Err(MapError::BadGrid(format!(
                "{} x {} cells is more than the mapper's u32 cell index allows",
                self.nx, self.nz
            ))),
        }
    }

    /// Cell width [m].
    pub fn dx(&self) -> f64 {
        (self.x_max - self.x_min) / self.nx as f64
    }

    /// Cell height [m].
    pub fn dz(&self) -> f64 {
        (self.z_max - self.z_min) / self.nz as f64
    }

    /// Cell area [m2].
    pub fn cell_area(&self) -> f64 {
        self.dx() * self.dz()
    }

    pub fn cells(&self) -> usize {
        self.nx * self.nz
    }

    /// Cell-field index of cell (i, j).
    pub fn index(&self, i: usize, j: usize) -> usize {
        i + self.nx * j
    }

    /// Centre of cell (i, j) [m].
    pub fn centre(&self, i: usize, j: usize) -> [f64; 2] {
        [
            self.x_min + (i as f64 + 0.5) * self.dx(),
            self.z_min + (j as f64 + 0.5) * self.dz(),
        ]
    }

    /// Lower-left corner of cell (i, j) [m].
    pub fn corner(&self, i: usize, j: usize) -> [f64; 2] {
        [
            self.x_min + i as f64 * self.dx(),
            self.z_min + j as f64 * self.dz(),
        ]
    }
}
