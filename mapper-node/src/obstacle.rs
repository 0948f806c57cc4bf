//! Fixed obstacles (the shared `obstacles` parameter): impermeable rectangles such as the core
//! of Case B. The fluid treats them itself; the mapper reports how much of each cell they
//! cover and keeps cells whose centre they contain out of the interpolation to the nodes.

use crate::error::MapError;
use crate::grid::Grid;
use serde::{Deserialize, Serialize};

/// An impermeable fixed rectangle \[m\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    pub x_min: f64,
    pub x_max: f64,
    pub z_min: f64,
    pub z_max: f64,
}

impl Obstacle {
    pub fn validate(&self, k: usize) -> Result<(), MapError> {
        let finite = [self.x_min, self.x_max, self.z_min, self.z_max]
            .iter()
            .all(|v| v.is_finite());
        if !finite || self.x_max <= self.x_min || self.z_max <= self.z_min {
            return Err(MapError::BadObstacle(format!(
                "obstacle {k}: x {}..{} m, z {}..{} m must be finite and increasing",
                self.x_min, self.x_max, self.z_min, self.z_max
            )));
        }
        Ok(())
    }

    /// Whether the point lies strictly inside.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        p[0] > self.x_min && p[0] < self.x_max && p[1] > self.z_min && p[1] < self.z_max
    }
}

/// Fraction of each cell covered by the obstacles (exact rectangle intersection). Where
/// obstacles overlap each other the fractions add and are clamped at 1.
pub fn obstacle_fraction(grid: &Grid, obstacles: &[Obstacle]) -> Vec<f64> {
    let mut fraction = vec![0.0; grid.cell_count()];
    let (dx, dz) = (grid.spacing[0], grid.spacing[1]);
    for o in obstacles {
        let Some((i0, i1)) = cell_range(o.x_min, o.x_max, grid.origin[0], dx, grid.cells[0]) else {
            continue;
        };
        let Some((j0, j1)) = cell_range(o.z_min, o.z_max, grid.origin[1], dz, grid.cells[1]) else {
            continue;
        };
        for j in j0..=j1 {
            let [_, z0] = grid.cell_corner([0, j]);
            let hz = (o.z_max.min(z0 + dz) - o.z_min.max(z0)).max(0.0);
            for i in i0..=i1 {
                let [x0, _] = grid.cell_corner([i, 0]);
                let hx = (o.x_max.min(x0 + dx) - o.x_min.max(x0)).max(0.0);
                let f = &mut fraction[grid.cell_index([i, j])];
                *f = (*f + hx * hz / (dx * dz)).min(1.0);
            }
        }
    }
    fraction
}

/// Whether each cell's centre is inside an obstacle: those cells' fluid values are not used
/// by the interpolation to the solid nodes.
pub fn blocked_cells(grid: &Grid, obstacles: &[Obstacle]) -> Vec<bool> {
    let mut blocked = vec![false; grid.cell_count()];
    for j in 0..grid.cells[1] {
        for i in 0..grid.cells[0] {
            let c = grid.cell_centre([i, j]);
            blocked[grid.cell_index([i, j])] = obstacles.iter().any(|o| o.contains(c));
        }
    }
    blocked
}

/// Cells i0..=i1 whose span [lo + i h, lo + (i+1) h] meets [a, b], if any.
fn cell_range(a: f64, b: f64, lo: f64, h: f64, n: usize) -> Option<(usize, usize)> {
    let first = ((a - lo) / h).floor();
    let last = ((b - lo) / h).floor();
    if last < 0.0 || first > (n - 1) as f64 {
        return None;
    }
    Some((first.max(0.0) as usize, last.min((n - 1) as f64) as usize))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::flume_grid;

    #[test]
    fn core_of_case_b_on_a_two_centimetre_grid() {
        // Case B: grid x -0.10..4.50, z 0..1.50; core x -0.10..0.00, z 0..1.00.
        let grid = flume_grid(-0.10, 4.50, 0.0, 1.50, 230, 75).unwrap();
        let core = Obstacle {
            x_min: -0.10,
            x_max: 0.0,
            z_min: 0.0,
            z_max: 1.0,
        };
        let f = obstacle_fraction(&grid, &[core]);
        let area: f64 = f.iter().sum::<f64>() * grid.cell_volume();
        // The core is 0.1 m2; the cell edges coincide with its faces up to round-off.
        assert!((area - 0.1).abs() < 1e-12, "core area {area}");
        assert!((f[grid.cell_index([0, 0])] - 1.0).abs() < 1e-12);
        assert!(f[grid.cell_index([5, 0])].abs() < 1e-12);
        let blocked = blocked_cells(&grid, &[core]);
        assert_eq!(blocked.iter().filter(|&&b| b).count(), 5 * 50);
    }

    #[test]
    fn partial_cover() {
        let grid = flume_grid(0.0, 1.0, 0.0, 1.0, 2, 2).unwrap();
        let o = Obstacle {
            x_min: 0.25,
            x_max: 0.75,
            z_min: 0.0,
            z_max: 0.25,
        };
        let f = obstacle_fraction(&grid, &[o]);
        // Each lower cell has a 0.25 x 0.25 piece of its 0.5 x 0.5: exactly 1/4.
        assert_eq!(f, vec![0.25, 0.25, 0.0, 0.0]);
    }
}
