//! The rockfill body: Lagrangian nodes and their state, boundary conditions from the flume
//! geometry, the PFEM step (implicit FEM solve, node motion, conditional remeshing) and the
//! rest-state effective pressure used by the rigid rockfill and the initial state.
//!
//! - `boundary`: the constraints from the geometry, the free surface, contact;
//! - `loads`: the body forces and the rest-state pressure;
//! - `step`: the PFEM step and its halving;
//! - `remesh`: distortion, remeshing, node removal, the area correction;
//! - `failure`: displacements, B, kinetic energy, area.

mod boundary;
mod failure;
mod loads;
mod remesh;
mod step;

use crate::fem::{self, FemError, Numerics};
use crate::mesh::{self, Mesh};
use crate::rheology::Rheology;
use serde::{Deserialize, Serialize};

/// An axis-aligned rectangle \[m\] (an obstacle, or the bounding box).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rect {
    pub x_min: f64,
    pub x_max: f64,
    pub z_min: f64,
    pub z_max: f64,
}

impl Rect {
    pub fn contains(&self, p: [f64; 2]) -> bool {
        p[0] >= self.x_min && p[0] <= self.x_max && p[1] >= self.z_min && p[1] <= self.z_max
    }
    pub(super) fn strictly_contains(&self, p: [f64; 2], tol: f64) -> bool {
        p[0] > self.x_min + tol
            && p[0] < self.x_max - tol
            && p[1] > self.z_min + tol
            && p[1] < self.z_max - tol
    }
}

/// Which exchange of the Darcy force the solid receives (docs/MODEL.md section 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DragExchange {
    /// The source's printed form: the solid receives D per unit volume (the fluid loses n D).
    Source,
    /// Momentum-consistent (the default, decided in docs/MODEL.md): the solid receives n D.
    #[default]
    MomentumConsistent,
}

/// Physical and numerical configuration of a body.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyConfig {
    /// Dry bulk density rho_s [kg/m3].
    pub density: f64,
    /// Porosity n of the rockfill \[1\].
    pub porosity: f64,
    pub rheology: Rheology,
    /// Water density rho_f [kg/m3] (only the buoyancy of the rest state uses it directly).
    pub fluid_density: f64,
    /// Gravitational acceleration g [m/s2], acting along -z.
    pub gravity: f64,
    pub drag_exchange: DragExchange,
    /// Height of the flume bottom \[m\]: nodes on it are fixed.
    pub bottom_z: f64,
    /// Fixed impermeable obstacles: slip on their faces (normal velocity zero).
    pub obstacles: Vec<Rect>,
    /// Nodes leaving it are removed.
    pub bounding_box: Rect,
    /// Alpha-shape factor: a triangle belongs to the body when its circumradius is below
    /// alpha h, h the initial mean edge length \[1\].
    pub alpha: f64,
    /// Remesh when an element's quality (1 equilateral, 0 flat) falls below this and below
    /// its quality when it was meshed \[1\].
    pub remesh_quality: f64,
    pub numerics: Numerics,
    /// How many times a failing step may be halved before it is an error.
    pub max_step_halvings: u32,
    /// Displacement beyond which a node counts as failed \[m\] (docs/MODEL.md section 4).
    pub failure_threshold: f64,
    /// B's failed region starts within this distance of the initial toe \[m\]; None: a
    /// third of the body's initial height.
    pub failure_toe_radius: Option<f64>,
    /// x of the initial, undeformed downstream toe \[m\].
    pub x_toe: f64,
    /// Restore the body's area after each step that moved it (see `Body::correct_area`).
    pub area_correction: bool,
}

/// Timings and counts of the last step (for the benchmark and the step note).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepStats {
    pub picard_iterations: u32,
    pub substeps: u32,
    pub remeshed: bool,
    /// Steps (or substeps) that needed a fallback iteration (see `fem::solve_step`).
    pub fallbacks: u32,
    /// Iterations of tries thrown away before the step succeeded with `substeps` pieces:
    /// the attempts at a longer substep that did not converge (the work `picard_iterations`
    /// does not count).
    pub discarded_iterations: u32,
    pub assembly_seconds: f64,
    pub solve_seconds: f64,
    pub remesh_seconds: f64,
    /// Iterations spent in each kind of attempt (indexed by `fem::AttemptKind as usize`),
    /// over the substeps that made the step.
    pub attempt_iterations: [u32; fem::ATTEMPT_KINDS],
    /// The attempt that converged the last substep.
    pub converged_by: Option<fem::AttemptKind>,
    /// The largest scaled residual of the step's equations over its substeps' answers (NaN
    /// for a lagged answer; see `fem::Numerics::residual_tolerance`).
    pub residual: f64,
    /// GMRES iterations with a reused factorisation, and numeric factorisations
    /// (`fem::Numerics::reuse_factorisation`).
    pub krylov_iterations: u32,
    pub factorisations: u32,
}

impl StepStats {
    /// Add a substep's counts and times to the step's.
    pub(crate) fn add(&mut self, s: &StepStats) {
        self.picard_iterations += s.picard_iterations;
        self.remeshed |= s.remeshed;
        self.fallbacks += s.fallbacks;
        self.assembly_seconds += s.assembly_seconds;
        self.solve_seconds += s.solve_seconds;
        self.remesh_seconds += s.remesh_seconds;
        for (total, n) in self.attempt_iterations.iter_mut().zip(s.attempt_iterations) {
            *total += n;
        }
        self.converged_by = s.converged_by;
        // The largest over the substeps; a lagged answer's NaN (no residual of the step's
        // equations) stays NaN (f64::max would drop it).
        self.residual = if self.residual.is_nan() || s.residual.is_nan() {
            f64::NAN
        } else {
            self.residual.max(s.residual)
        };
        self.krylov_iterations += s.krylov_iterations;
        self.factorisations += s.factorisations;
    }
}

/// The body's state. Nodes carry everything; triangles only connect them.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    pub config: BodyConfig,
    /// Current positions \[m\].
    pub nodes: Vec<[f64; 2]>,
    /// Positions at the start of the run \[m\] (B uses them).
    pub initial: Vec<[f64; 2]>,
    pub velocity: Vec<[f64; 2]>,
    pub acceleration: Vec<[f64; 2]>,
    /// Effective pressure p'_s \[Pa\].
    pub pressure: Vec<f64>,
    pub triangles: Vec<[usize; 3]>,
    /// Quality of each triangle when it was created: remeshing compares against it.
    pub quality_at_mesh: Vec<f64>,
    /// Apparent viscosity per triangle [Pa s].
    pub viscosity: Vec<f64>,
    /// Equivalent shear rate per triangle [1/s].
    pub shear_rate: Vec<f64>,
    pub fixed: Vec<[bool; 2]>,
    pub pressure_fixed: Vec<bool>,
    /// Water pressure at the nodes \[Pa\] (input).
    pub water_pressure: Vec<f64>,
    /// Darcy force D at the nodes [N/m3] (input).
    pub darcy_force: Vec<[f64; 2]>,
    /// Bumps whenever the node set or the triangles change.
    pub mesh_version: u64,
    /// Mesh size h: mean edge length of the initial mesh \[m\].
    pub mesh_size: f64,
    pub remesh_count: u64,
    pub step_count: u64,
    /// The next step leaves out the cheap LDLT attempt: the last one did not converge there
    /// and needed more than [`NEAR_REST_ITERATIONS`](crate::fem::NEAR_REST_ITERATIONS) in the one that did (see
    /// `fem::StepStart::skip_ldlt`).
    pub skip_ldlt_attempt: bool,
    pub last: StepStats,
    /// The area the body must keep \[m2\] (its initial area, less what left the bounding box).
    pub target_area: f64,
    /// Net area restored by the area correction so far \[m2\] (the raw numerical loss).
    pub area_corrected: f64,
    /// Sparsity pattern and symbolic factorisation of the current mesh (not state).
    pub solver_cache: fem::PatternCache,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BodyError {
    #[error(transparent)]
    Fem(#[from] FemError),
    #[error(transparent)]
    Mesh(#[from] mesh::MeshError),
    #[error("{0}")]
    Invalid(String),
}

const GEOMETRY_TOL: f64 = 1e-9;

impl Body {
    pub fn new(mesh: Mesh, config: BodyConfig) -> Result<Self, BodyError> {
        let n = mesh.nodes.len();
        if mesh.triangles.is_empty() {
            return Err(BodyError::Invalid("the body has no triangles".into()));
        }
        let mesh_size = mesh.mean_edge_length();
        let quality_at_mesh = mesh.qualities();
        let mut body = Body {
            config,
            initial: mesh.nodes.clone(),
            nodes: mesh.nodes,
            velocity: vec![[0.0; 2]; n],
            acceleration: vec![[0.0; 2]; n],
            pressure: vec![0.0; n],
            viscosity: vec![0.0; mesh.triangles.len()],
            shear_rate: vec![0.0; mesh.triangles.len()],
            triangles: mesh.triangles,
            quality_at_mesh,
            fixed: vec![[false; 2]; n],
            pressure_fixed: vec![false; n],
            water_pressure: vec![0.0; n],
            darcy_force: vec![[0.0; 2]; n],
            mesh_version: 0,
            mesh_size,
            remesh_count: 0,
            step_count: 0,
            skip_ldlt_attempt: false,
            last: StepStats::default(),
            target_area: 0.0,
            area_corrected: 0.0,
            solver_cache: fem::PatternCache::default(),
        };
        body.update_constraints();
        body.update_free_surface();
        body.target_area = body.area();
        body.viscosity = vec![body.config.rheology.fluidised_viscosity; body.triangles.len()];
        Ok(body)
    }

    pub fn mesh(&self) -> Mesh {
        Mesh {
            nodes: self.nodes.clone(),
            triangles: self.triangles.clone(),
        }
    }
}

impl BodyConfig {
    /// The reference rockfill of docs/MODEL.md section 5 (dry density 1490 kg/m3, n = 0.41,
    /// phi' = 41 degrees) with the documented defaults mu_s = 50 Pa s and m = 1e4 s, water
    /// 1000 kg/m3, g = 9.81 m/s2, the flume bottom at z = 0, no obstacle, a bounding box the
    /// caller should narrow.
    pub fn reference() -> Self {
        BodyConfig {
            density: 1490.0,
            porosity: 0.41,
            rheology: Rheology {
                fluidised_viscosity: 50.0,
                regularisation: 1.0e4,
                tan_friction: 41f64.to_radians().tan(),
                cohesion: 0.0,
                laws: Default::default(),
            },
            fluid_density: 1000.0,
            gravity: 9.81,
            drag_exchange: DragExchange::Source,
            bottom_z: 0.0,
            obstacles: Vec::new(),
            bounding_box: Rect {
                x_min: -1.0e3,
                x_max: 1.0e3,
                z_min: -1.0e3,
                z_max: 1.0e3,
            },
            alpha: 1.4,
            remesh_quality: 0.2,
            numerics: Numerics::default(),
            max_step_halvings: 4,
            failure_threshold: schemas::DEFAULT_FAILURE_THRESHOLD_M,
            failure_toe_radius: None,
            x_toe: 0.0,
            area_correction: true,
        }
    }
}
