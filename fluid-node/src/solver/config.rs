//! What fixes a solver instance: boundary conditions, physical constants, numerical
//! controls, obstacles, and the errors a step can end in.

use crate::grid::Grid;
use crate::pressure::PressureMethod;
use crate::resistance::{Hydrograph, ResistanceLaw};
use serde::{Deserialize, Serialize};

/// A wall's condition on the tangential velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallKind {
    Slip,
    NoSlip,
}

/// The condition on one side of the box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SideCondition {
    Wall(WallKind),
    /// Zero pressure; water leaves freely, air may enter.
    Outflow,
    /// A prescribed Darcy velocity into the box, normal to the side [m/s] (>= 0), carrying
    /// water (f = 1); no tangential velocity on it. Used by the verification columns.
    Inflow(f64),
}

/// An impermeable fixed rectangle in the x-z plane (the shared `obstacles` parameter),
/// extruded across the whole width y in 3D \[m\].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rect {
    pub x_min: f64,
    pub x_max: f64,
    pub z_min: f64,
    pub z_max: f64,
}

impl Rect {
    /// `p` = (x, z).
    pub(super) fn contains(&self, p: [f64; 2]) -> bool {
        p[0] >= self.x_min && p[0] <= self.x_max && p[1] >= self.z_min && p[1] <= self.z_max
    }
}

/// Boundary conditions of the box: left and right are the x sides (upstream, downstream),
/// bottom and top the z sides, front and back the y sides (3D only; a 2D solver ignores
/// them).
#[derive(Debug, Clone, PartialEq)]
pub struct Boundaries {
    pub left: SideCondition,
    pub right: SideCondition,
    pub bottom: SideCondition,
    pub top: SideCondition,
    /// The side y = y_min (3D).
    pub front: SideCondition,
    /// The side y = y_max (3D).
    pub back: SideCondition,
    /// Inlet on the left side, z from .0 to .1 \[m\] (in 3D across the whole width y),
    /// carrying the hydrograph.
    pub inlet: Option<(f64, f64)>,
    /// The left side is a zero-pressure outflow above this height \[m\] (Case B).
    pub left_outflow_above: Option<f64>,
}

impl Boundaries {
    /// The flume of docs/CASES.md: inlet on the upstream wall, slip bottom and walls (the
    /// side walls too, in 3D), zero pressure on the top and the downstream end.
    pub fn flume(inlet: (f64, f64), left_outflow_above: Option<f64>) -> Self {
        let slip = SideCondition::Wall(WallKind::Slip);
        Boundaries {
            left: slip,
            right: SideCondition::Outflow,
            bottom: slip,
            top: SideCondition::Outflow,
            front: slip,
            back: slip,
            inlet: Some(inlet),
            left_outflow_above,
        }
    }

    /// The condition on the lower (`upper = false`) or upper side of `axis` in a
    /// `D`-dimensional box (axis 0 = x, D - 1 = z, 1 = y in 3D).
    pub fn side<const D: usize>(&self, axis: usize, upper: bool) -> SideCondition {
        match (axis, upper) {
            (0, false) => self.left,
            (0, true) => self.right,
            (a, false) if a == D - 1 => self.bottom,
            (a, true) if a == D - 1 => self.top,
            (_, false) => self.front,
            (_, true) => self.back,
        }
    }
}

/// Physical constants of the water and the rockfill law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Physics {
    /// rho_f [kg/m^3].
    pub density: f64,
    /// mu [Pa s].
    pub viscosity: f64,
    /// Gravity vector (x, z) [m/s^2]; it has no y component in 3D (the flume's section
    /// holds it).
    pub gravity: [f64; 2],
    pub resistance: ResistanceLaw,
    /// Flume width W \[m\]: q = Q / W (the inlet's velocity q / (its height) in 2D and 3D;
    /// a 3D box of width L_y takes in q L_y).
    pub flume_width: f64,
}

impl Default for Physics {
    fn default() -> Self {
        Physics {
            density: 1000.0,
            viscosity: 1.0e-3,
            gravity: [0.0, -9.81],
            resistance: ResistanceLaw::default(),
            flume_width: 2.46,
        }
    }
}

/// Numerical controls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Numerics {
    /// Courant number on the pore velocity plus the gravity-wave speed sqrt(g dx) (< 0.5 for
    /// the split VOF to stay bounded).
    pub cfl: f64,
    /// Largest internal sub-step \[s\].
    pub max_substep: f64,
    /// A pore velocity above this is a diverging step [m/s].
    pub max_velocity: f64,
    /// Smallest interface distance of the ghost-fluid pressure condition, in cells.
    pub theta_min: f64,
    /// The pressure solver. [`Numerics::default`] is the Cholesky (the 2D reference);
    /// [`Numerics::default_for`] chooses the multigrid in 3D, where the Cholesky's fill
    /// grows as N^(4/3) and its time as N^2 (docs/decisions/0011: 3 times slower than the
    /// multigrid at 32^3, 56 times at 64^3, out of memory beyond).
    pub pressure_solver: PressureMethod,
}

impl Default for Numerics {
    fn default() -> Self {
        Numerics {
            cfl: 0.4,
            max_substep: 0.05,
            max_velocity: 20.0,
            theta_min: 0.05,
            pressure_solver: PressureMethod::Cholesky,
        }
    }
}

impl Numerics {
    /// The defaults for a `D`-dimensional grid: the Cholesky in 2D, the multigrid in 3D.
    pub fn default_for<const D: usize>() -> Self {
        Numerics {
            pressure_solver: if D >= 3 {
                PressureMethod::Multigrid
            } else {
                PressureMethod::Cholesky
            },
            ..Numerics::default()
        }
    }
}

/// Everything that fixes a solver instance on a `D`-dimensional grid.
#[derive(Debug, Clone)]
pub struct FluidConfig<const D: usize = 2> {
    pub grid: Grid<D>,
    pub physics: Physics,
    pub numerics: Numerics,
    pub boundaries: Boundaries,
    pub obstacles: Vec<Rect>,
    pub hydrograph: Hydrograph,
}

/// A cell's multi-index, shown as `(i = .., j = ..)` in 2D (x, z) and `(i = .., j = ..,
/// k = ..)` in 3D (x, y, z).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CellIndex(pub Vec<usize>);

impl std::fmt::Display for CellIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names = ["i", "j", "k"];
        write!(f, "(")?;
        for (a, v) in self.0.iter().enumerate() {
            if a > 0 {
                write!(f, ", ")?;
            }
            write!(f, "{} = {v}", names.get(a).copied().unwrap_or("?"))?;
        }
        write!(f, ")")
    }
}

/// A point, shown as `x = .. m, z = .. m` in 2D and `x = .. m, y = .. m, z = .. m` in 3D.
#[derive(Debug, Clone, PartialEq)]
pub struct Position(pub Vec<f64>);

impl std::fmt::Display for Position {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: &[&str] = if self.0.len() == 3 {
            &["x", "y", "z"]
        } else {
            &["x", "z"]
        };
        for (a, v) in self.0.iter().enumerate() {
            if a > 0 {
                write!(f, ", ")?;
            }
            write!(f, "{} = {v:.4} m", names.get(a).copied().unwrap_or("?"))?;
        }
        Ok(())
    }
}

/// Why a step failed: the time, the place and the quantity.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FluidError {
    #[error("diverging step at t = {t:.6} s: {quantity} = {value:e} at cell {cell}, {centre}")]
    Diverged {
        t: f64,
        cell: CellIndex,
        centre: Position,
        quantity: &'static str,
        value: f64,
    },
    #[error("pressure solve failed at t = {t:.6} s over {wet_cells} wet cells (first at cell {cell}): {reason}")]
    PressureSolve {
        t: f64,
        wet_cells: usize,
        cell: CellIndex,
        reason: String,
    },
    #[error("{0}")]
    Input(String),
}
