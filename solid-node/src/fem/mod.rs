//! The implicit FEM step of the viscoplastic body (docs/MODEL.md section 2): monolithic P1-P1
//! (u_s, p'_s) with PSPG pressure stabilisation, Bossak time integration and Newton
//! iterations on the regularised law, solved by faer's sparse LDL^T (symmetric
//! quasi-definite form) or sparse LU.
//!
//! - `numerics`: the settings ([`Numerics`], [`LinearSolver`]);
//! - `simplex`: the P1 simplex in D dimensions (triangle, tetrahedron): its geometry and
//!   element system, one source for both;
//! - `element`: the 2D body's triangles: geometry, strain rate and 9x9 system;
//! - `tangent`: Newton's tangent of the viscous term;
//! - `stress`: the normalised yield stress of the stress-velocity Newton;
//! - `assembly`: the sparsity pattern, the parallel assembly, the scaling, the residual norm;
//! - `linear`: the factorisations and their reuse by GMRES (`gmres`);
//! - `globalisation`: the line search and the damping;
//! - `nonlinear`: the iterations of one attempt;
//! - `attempts`: the attempt strategy of a step;
//! - `continuation`: the residual continuation of a step the implicit attempts failed;
//! - `diagnose`: where an exact line search found no decrease (a debugging aid);
//! - `rest`: the rest-state pressure.

mod assembly;
mod attempts;
mod continuation;
mod diagnose;
mod element;
mod globalisation;
mod gmres;
mod linear;
mod nonlinear;
mod numerics;
mod rest;
mod simplex;
mod stress;
mod tangent;
#[cfg(test)]
mod test_support;

pub use assembly::{PatternCache, PatternEntry};
pub use attempts::{
    attempt_iterations, attempt_summary, skips_ldlt_next, solve_step, solve_step_cached,
    AttemptKind, AttemptRecord, Resort, StepStart, ATTEMPT_KINDS, NEAR_REST_ITERATIONS,
};
pub use element::{element, element_viscosities, strain_rate, Element};
pub use linear::KRYLOV_REFACTOR;
pub use numerics::{
    LinearSolver, NewtonLinearisation, Numerics, EXACT_MIN_STEP_LENGTH, FORECAST_WINDOW,
    MIN_STEP_LENGTH, REFINEMENT_ITERATIONS,
};
pub use rest::rest_pressure;
pub use simplex::{
    element_residual, simplex_system, Simplex, SimplexLoads, StepConstants, Tangent, Tetrahedron,
    Triangle,
};

use crate::rheology::Rheology;

/// Why a FEM step failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FemError {
    #[error("the nonlinear iterations did not converge in {iterations} iterations (last relative change {change:.3e}, scaled residual {residual:.3e}); worst nodes {nodes:?}")]
    NotConverged {
        iterations: u32,
        change: f64,
        /// The scaled residual of the step's equations at the last iterate (NaN where none
        /// was measured), see [`Numerics::residual_tolerance`].
        residual: f64,
        nodes: Vec<usize>,
    },
    #[error("non-finite value in the solution at nodes {nodes:?}")]
    NonFinite { nodes: Vec<usize> },
    #[error("degenerate or inverted element {0}")]
    BadElement(usize),
    #[error("linear solver: {0}")]
    Linear(String),
}

impl FemError {
    /// The iterations spent before this error (none counted for a breakdown).
    pub fn iterations_spent(&self) -> u32 {
        match self {
            FemError::NotConverged { iterations, .. } => *iterations,
            _ => 0,
        }
    }
}

/// The discrete problem of one step (geometry and loads frozen at the start of the step).
pub struct Problem<'a> {
    pub nodes: &'a [[f64; 2]],
    pub triangles: &'a [[usize; 3]],
    /// Velocity components held at zero (bottom: both; an obstacle face: its normal).
    pub fixed: &'a [[bool; 2]],
    /// Nodes where p'_s = 0 (the free surface).
    pub pressure_fixed: &'a [bool],
    /// Bulk density rho_s [kg/m3].
    pub density: f64,
    pub rheology: Rheology,
    /// Body force per unit volume at the nodes [N/m3] (gravity and drag).
    pub nodal_force: &'a [[f64; 2]],
    /// Body force per unit volume constant per element [N/m3] (the pore-pressure gradient term).
    pub element_force: &'a [[f64; 2]],
}

/// The state at the start of the step.
pub struct Previous<'a> {
    pub velocity: &'a [[f64; 2]],
    pub acceleration: &'a [[f64; 2]],
    /// Effective pressure: the Picard iteration starts from it \[Pa\].
    pub pressure: &'a [f64],
}

/// The solution of one step.
#[derive(Debug, Clone, Default)]
pub struct Solution {
    pub velocity: Vec<[f64; 2]>,
    pub acceleration: Vec<[f64; 2]>,
    pub pressure: Vec<f64>,
    /// Apparent viscosity per element [Pa s].
    pub viscosity: Vec<f64>,
    /// Equivalent shear rate per element [1/s].
    pub shear_rate: Vec<f64>,
    pub iterations: u32,
    /// 1 when the answer is the lagged last resort's ([`Numerics::lagged_fallback`]), not a
    /// solution of the step's own equations; else 0.
    pub fallback: u32,
    /// Last relative change of the Picard iteration.
    pub change: f64,
    /// The scaled residual of the step's equations at the answer
    /// ([`Numerics::residual_tolerance`]; NaN for a lagged answer, which solves other
    /// equations).
    pub residual: f64,
    /// Time in assembly and in the linear solves, over all the attempts of the step \[s\].
    pub assembly_seconds: f64,
    pub solve_seconds: f64,
    /// The attempts of the step in order: what each was, its iterations, whether it
    /// converged (the last one did, in a solution).
    pub attempts: Vec<AttemptRecord>,
    /// GMRES iterations with a reused factorisation, and numeric factorisations, over all
    /// the attempts (see [`Numerics::reuse_factorisation`]).
    pub krylov_iterations: u32,
    pub factorisations: u32,
}

/// The work of a step's attempts, all of them (the converged one and those before it).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Cost {
    pub assembly_seconds: f64,
    pub solve_seconds: f64,
    pub krylov_iterations: u32,
    pub factorisations: u32,
}
