//! The rockfill body: Lagrangian nodes and their state, boundary conditions from the flume
//! geometry, the PFEM step (implicit FEM solve, node motion, conditional remeshing) and the
//! rest-state effective pressure used by the rigid rockfill and the initial state.

use crate::fem::{self, FemError, Numerics, Previous, Problem};
use crate::mesh::{self, Mesh};
use crate::rheology::Rheology;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// An axis-aligned rectangle [m] (an obstacle, or the bounding box).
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
    fn strictly_contains(&self, p: [f64; 2], tol: f64) -> bool {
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
    /// Porosity n of the rockfill [1].
    pub porosity: f64,
    pub rheology: Rheology,
    /// Water density rho_f [kg/m3] (only the buoyancy of the rest state uses it directly).
    pub fluid_density: f64,
    /// Gravitational acceleration g [m/s2], acting along -z.
    pub gravity: f64,
    pub drag_exchange: DragExchange,
    /// Height of the flume bottom [m]: nodes on it are fixed.
    pub bottom_z: f64,
    /// Fixed impermeable obstacles: slip on their faces (normal velocity zero).
    pub obstacles: Vec<Rect>,
    /// Nodes leaving it are removed.
    pub bounding_box: Rect,
    /// Alpha-shape factor: a triangle belongs to the body when its circumradius is below
    /// alpha h, h the initial mean edge length [1].
    pub alpha: f64,
    /// Remesh when an element's quality (1 equilateral, 0 flat) falls below this and below
    /// its quality when it was meshed [1].
    pub remesh_quality: f64,
    pub numerics: Numerics,
    /// How many times a failing step may be halved before it is an error.
    pub max_step_halvings: u32,
    /// Displacement beyond which a node counts as failed [m] (docs/MODEL.md section 4).
    pub failure_threshold: f64,
    /// B's failed region starts within this distance of the initial toe [m]; None: a
    /// third of the body's initial height.
    pub failure_toe_radius: Option<f64>,
    /// x of the initial, undeformed downstream toe [m].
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
    /// GMRES iterations with a reused factorisation, and numeric factorisations
    /// (`fem::Numerics::reuse_factorisation`).
    pub krylov_iterations: u32,
    pub factorisations: u32,
}

/// The body's state. Nodes carry everything; triangles only connect them.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    pub config: BodyConfig,
    /// Current positions [m].
    pub nodes: Vec<[f64; 2]>,
    /// Positions at the start of the run [m] (B uses them).
    pub initial: Vec<[f64; 2]>,
    pub velocity: Vec<[f64; 2]>,
    pub acceleration: Vec<[f64; 2]>,
    /// Effective pressure p'_s [Pa].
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
    /// Water pressure at the nodes [Pa] (input).
    pub water_pressure: Vec<f64>,
    /// Darcy force D at the nodes [N/m3] (input).
    pub darcy_force: Vec<[f64; 2]>,
    /// Bumps whenever the node set or the triangles change.
    pub mesh_version: u64,
    /// Mesh size h: mean edge length of the initial mesh [m].
    pub mesh_size: f64,
    pub remesh_count: u64,
    pub step_count: u64,
    /// Steps still to start from the lagged yield stress (see `advance_once`): set after a
    /// step in which the implicit iteration failed and the lagged one converged.
    pub lagged_steps_left: u32,
    /// Length of the current lagged period: `lagged_steps_after_failure` after a first
    /// implicit failure, doubled (up to 8 times that) each time the implicit retry at its end
    /// fails again; 0 once an implicit step converges.
    pub lagged_period: u32,
    /// The next step leaves out the cheap LDLT attempt: the last one did not converge there
    /// and needed more than [`NEAR_REST_ITERATIONS`] in the one that did (see
    /// `fem::StepStart::skip_ldlt`).
    pub skip_ldlt_attempt: bool,
    pub last: StepStats,
    /// The area the body must keep [m2] (its initial area, less what left the bounding box).
    pub target_area: f64,
    /// Net area restored by the area correction so far [m2] (the raw numerical loss).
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
            lagged_steps_left: 0,
            skip_ldlt_attempt: false,
            lagged_period: 0,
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

    /// Velocity constraints from the positions: the flume bottom holds a node (no slip);
    /// an obstacle face holds its normal component (slip).
    fn update_constraints(&mut self) {
        let tol = GEOMETRY_TOL.max(1e-9 * self.mesh_size);
        for (i, p) in self.nodes.iter().enumerate() {
            let mut f = [false; 2];
            if p[1] <= self.config.bottom_z + tol {
                f = [true, true];
            }
            for r in &self.config.obstacles {
                let within_z = p[1] >= r.z_min - tol && p[1] <= r.z_max + tol;
                let within_x = p[0] >= r.x_min - tol && p[0] <= r.x_max + tol;
                if within_z && ((p[0] - r.x_min).abs() <= tol || (p[0] - r.x_max).abs() <= tol) {
                    f[0] = true;
                }
                if within_x && ((p[1] - r.z_min).abs() <= tol || (p[1] - r.z_max).abs() <= tol) {
                    f[1] = true;
                }
            }
            self.fixed[i] = f;
        }
    }

    fn on_wall(&self, p: [f64; 2]) -> bool {
        let tol = GEOMETRY_TOL.max(1e-9 * self.mesh_size);
        if p[1] <= self.config.bottom_z + tol {
            return true;
        }
        self.config.obstacles.iter().any(|r| {
            let within_z = p[1] >= r.z_min - tol && p[1] <= r.z_max + tol;
            let within_x = p[0] >= r.x_min - tol && p[0] <= r.x_max + tol;
            (within_z && ((p[0] - r.x_min).abs() <= tol || (p[0] - r.x_max).abs() <= tol))
                || (within_x && ((p[1] - r.z_min).abs() <= tol || (p[1] - r.z_max).abs() <= tol))
        })
    }

    /// The free surface: nodes on a boundary edge that does not lie on the bottom or an
    /// obstacle. p'_s = 0 there (the grain skeleton carries no pressure at its surface).
    fn update_free_surface(&mut self) {
        self.pressure_fixed = vec![false; self.nodes.len()];
        let mesh = Mesh {
            nodes: Vec::new(),
            triangles: self.triangles.clone(),
        };
        for [a, b] in mesh.boundary_edges() {
            let (pa, pb) = (self.nodes[a], self.nodes[b]);
            let mid = [0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1])];
            if !self.on_wall(mid) {
                self.pressure_fixed[a] = true;
                self.pressure_fixed[b] = true;
            }
        }
    }

    /// Body forces: gravity and drag at the nodes, the pore-pressure gradient per element.
    pub fn forces(&self) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
        let c = &self.config;
        let drag_factor = match c.drag_exchange {
            DragExchange::Source => 1.0,
            DragExchange::MomentumConsistent => c.porosity,
        };
        let nodal: Vec<[f64; 2]> = self
            .darcy_force
            .iter()
            .map(|d| {
                [
                    drag_factor * d[0],
                    -c.density * c.gravity + drag_factor * d[1],
                ]
            })
            .collect();
        let element: Vec<[f64; 2]> = self
            .triangles
            .iter()
            .map(|&tri| match fem::element(&self.nodes, tri) {
                Some(el) => {
                    let mut g = [0.0; 2];
                    for k in 0..3 {
                        for d in 0..2 {
                            g[d] += self.water_pressure[tri[k]] * el.grad[k][d];
                        }
                    }
                    [-(1.0 - c.porosity) * g[0], -(1.0 - c.porosity) * g[1]]
                }
                None => [0.0; 2],
            })
            .collect();
        (nodal, element)
    }

    /// Effective pressure of the body held at rest under its current loads (the rigid
    /// rockfill's pressure and the initial state of the PFEM body).
    pub fn compute_rest_pressure(&mut self) -> Result<(), BodyError> {
        let (nodal, element) = self.forces();
        self.pressure = fem::rest_pressure(
            &self.nodes,
            &self.triangles,
            &self.pressure_fixed,
            &nodal,
            &element,
        )?;
        let rest_mu: Vec<f64> = self
            .triangles
            .iter()
            .map(|t| {
                let p = (self.pressure[t[0]] + self.pressure[t[1]] + self.pressure[t[2]]) / 3.0;
                self.config.rheology.apparent_viscosity(p, 0.0)
            })
            .collect();
        self.viscosity = rest_mu;
        self.shear_rate = vec![0.0; self.triangles.len()];
        Ok(())
    }

    /// Advance the PFEM body by dt, halving the step on failure up to `max_step_halvings`.
    pub fn advance(&mut self, dt: f64) -> Result<StepStats, BodyError> {
        let saved = self.clone();
        let mut pieces = 1u32;
        let mut discarded = 0u32;
        loop {
            let mut stats = StepStats {
                substeps: pieces,
                discarded_iterations: discarded,
                ..Default::default()
            };
            let mut result = Ok(());
            // At the last halving every attempt gets its whole cap: the early exits save work
            // on the way down, but must not be what fails a step.
            let last_resort = pieces.trailing_zeros() >= self.config.max_step_halvings;
            for _ in 0..pieces {
                match self.advance_once(dt / pieces as f64, last_resort) {
                    Ok(s) => {
                        stats.picard_iterations += s.picard_iterations;
                        stats.remeshed |= s.remeshed;
                        stats.fallbacks += s.fallbacks;
                        stats.assembly_seconds += s.assembly_seconds;
                        stats.solve_seconds += s.solve_seconds;
                        stats.remesh_seconds += s.remesh_seconds;
                        for (total, n) in stats
                            .attempt_iterations
                            .iter_mut()
                            .zip(s.attempt_iterations)
                        {
                            *total += n;
                        }
                        stats.converged_by = s.converged_by;
                        stats.krylov_iterations += s.krylov_iterations;
                        stats.factorisations += s.factorisations;
                    }
                    Err(e) => {
                        result = Err(e);
                        break;
                    }
                }
            }
            match result {
                Ok(()) => {
                    self.step_count += 1;
                    self.last = stats;
                    return Ok(stats);
                }
                Err(e) => {
                    discarded += stats.picard_iterations;
                    if let BodyError::Fem(FemError::NotConverged { iterations, .. }) = &e {
                        discarded += iterations;
                    }
                    let halvings = pieces.trailing_zeros();
                    *self = saved.clone();
                    if halvings >= self.config.max_step_halvings {
                        return Err(e);
                    }
                    pieces *= 2;
                }
            }
        }
    }

    fn advance_once(&mut self, dt: f64, last_resort: bool) -> Result<StepStats, BodyError> {
        let (nodal, element) = self.forces();
        let problem = Problem {
            nodes: &self.nodes,
            triangles: &self.triangles,
            fixed: &self.fixed,
            pressure_fixed: &self.pressure_fixed,
            density: self.config.density,
            rheology: self.config.rheology,
            nodal_force: &nodal,
            element_force: &element,
        };
        let prev = Previous {
            velocity: &self.velocity,
            acceleration: &self.acceleration,
            pressure: &self.pressure,
        };
        // The first step starts from the rest-state pressure, the least-squares balance of
        // the loads, not the pressure of the viscoplastic solution (which also carries load
        // in the deviatoric stress): a yield stress lagged to it is wrong at the free surface
        // and makes a standing slope creep. So the first step takes the yield stress from the
        // current iterate (fully implicit); later steps lag it to the solved pressure of the
        // step before, see `fem::Numerics::lag_yield_pressure`.
        let mut numerics = if self.step_count == 0 {
            fem::Numerics {
                lag_yield_pressure: false,
                ..self.config.numerics
            }
        } else {
            self.config.numerics
        };
        if last_resort {
            numerics.stagnation_window = 0;
            numerics.convergence_forecast = false;
        }
        // A failing body (flowing material) can defeat every implicit attempt step after
        // step, while the lagged one converges in a few iterations (at the price of speeds
        // 12-33 % too high on recorded failing A2.1 steps): after an implicit failure the
        // next steps start lagged, then the implicit one is tried again
        // (`next_lagged_countdown`).
        let start_lagged = self.lagged_steps_left > 0 && !numerics.lag_yield_pressure;
        let start = fem::StepStart {
            lagged: start_lagged,
            skip_ldlt: self.skip_ldlt_attempt,
        };
        let sol = fem::solve_step_cached(
            &problem,
            &prev,
            &numerics,
            dt,
            start,
            &mut self.solver_cache,
        )?;
        self.skip_ldlt_attempt = skips_ldlt_next(&sol.attempts);
        (self.lagged_period, self.lagged_steps_left) = next_lagged_countdown(
            self.lagged_period,
            self.lagged_steps_left,
            start_lagged,
            sol.fallback > 0,
            numerics.lagged_steps_after_failure,
        );
        let mut stats = StepStats {
            picard_iterations: sol.iterations,
            substeps: 1,
            remeshed: false,
            fallbacks: u32::from(sol.fallback > 0),
            discarded_iterations: 0,
            assembly_seconds: sol.assembly_seconds,
            solve_seconds: sol.solve_seconds,
            remesh_seconds: 0.0,
            attempt_iterations: attempt_iterations(&sol.attempts),
            converged_by: sol.attempts.last().map(|a| a.kind),
            krylov_iterations: sol.krylov_iterations,
            factorisations: sol.factorisations,
        };
        // Newmark-Bossak position update, beta = (1 - alpha)^2 / 4.
        let alpha = self.config.numerics.bossak_alpha;
        let beta = 0.25 * (1.0 - alpha) * (1.0 - alpha);
        let mut moved = false;
        for i in 0..self.nodes.len() {
            for c in 0..2 {
                let dx = dt * self.velocity[i][c]
                    + dt * dt
                        * ((0.5 - beta) * self.acceleration[i][c] + beta * sol.acceleration[i][c]);
                if dx != 0.0 {
                    moved = true;
                }
                self.nodes[i][c] += dx;
            }
        }
        self.velocity = sol.velocity;
        self.acceleration = sol.acceleration;
        self.pressure = sol.pressure;
        self.viscosity = sol.viscosity;
        self.shear_rate = sol.shear_rate;
        if moved {
            self.enforce_contacts();
        }
        let t0 = Instant::now();
        let removed = self.remove_escaped_nodes();
        let distorted = moved && self.is_distorted();
        if removed || distorted {
            self.remesh()?;
            stats.remeshed = true;
        }
        if moved {
            self.update_constraints();
            self.update_free_surface();
            if self.config.area_correction {
                self.correct_area();
                // The correction moves the surface nodes (and puts back on the bottom or an
                // obstacle those it pushed in) after the distortion test: a sliver at the
                // surface can turn inside out, and the mesh handed on must hold none (the
                // mapper rejects it: an a_hydrograph run failed so at t = 493.6 s).
                if self.has_inverted_element() {
                    self.remesh()?;
                    stats.remeshed = true;
                    self.update_constraints();
                    self.update_free_surface();
                }
            }
        }
        stats.remesh_seconds = t0.elapsed().as_secs_f64();
        Ok(stats)
    }

    /// Nodes that crossed the bottom or entered an obstacle are put back on its surface and
    /// lose the velocity component into it.
    fn enforce_contacts(&mut self) {
        let bottom = self.config.bottom_z;
        let tol = GEOMETRY_TOL.max(1e-9 * self.mesh_size);
        for i in 0..self.nodes.len() {
            let p = &mut self.nodes[i];
            if p[1] < bottom {
                p[1] = bottom;
                self.velocity[i] = [0.0; 2];
                self.acceleration[i] = [0.0; 2];
            }
            for r in &self.config.obstacles {
                if r.strictly_contains(*p, tol) {
                    // Project onto the nearest face.
                    let d = [
                        p[0] - r.x_min,
                        r.x_max - p[0],
                        p[1] - r.z_min,
                        r.z_max - p[1],
                    ];
                    let k = (0..4).min_by(|&a, &b| d[a].total_cmp(&d[b])).unwrap_or(0);
                    match k {
                        0 => p[0] = r.x_min,
                        1 => p[0] = r.x_max,
                        2 => p[1] = r.z_min,
                        _ => p[1] = r.z_max,
                    }
                    let c = if k < 2 { 0 } else { 1 };
                    self.velocity[i][c] = 0.0;
                    self.acceleration[i][c] = 0.0;
                }
            }
        }
    }

    /// Whether a triangle has a zero or negative (clockwise) area.
    pub fn has_inverted_element(&self) -> bool {
        self.triangles.iter().any(|t| {
            !(mesh::signed_area(self.nodes[t[0]], self.nodes[t[1]], self.nodes[t[2]]) > 0.0)
        })
    }

    fn is_distorted(&self) -> bool {
        self.triangles
            .iter()
            .zip(&self.quality_at_mesh)
            .any(|(&[a, b, c], &q0)| {
                let q = mesh::quality(self.nodes[a], self.nodes[b], self.nodes[c]);
                q <= 0.0 || (q < self.config.remesh_quality && q < q0)
            })
    }

    /// Remove the nodes outside the bounding box; true if any was removed.
    /// Restore the body's area (the material is incompressible) by moving the free-surface
    /// nodes along their outward normal by the same distance. The discrete motion of a P1
    /// field and the alpha shape lose area; a loss below 1e-9 of the area (a creeping body)
    /// is left alone so that a resting body stays exactly where it is.
    fn correct_area(&mut self) {
        let deficit = self.target_area - self.area();
        if !(deficit.abs() > 1e-9 * self.target_area) {
            return;
        }
        let mesh = Mesh {
            nodes: Vec::new(),
            triangles: self.triangles.clone(),
        };
        let mut normal = vec![[0.0; 2]; self.nodes.len()];
        for [a, b] in mesh.boundary_edges() {
            if !(self.pressure_fixed[a] && self.pressure_fixed[b]) {
                continue;
            }
            let (pa, pb) = (self.nodes[a], self.nodes[b]);
            // Body on the left of a -> b: the outward normal (length = edge length) is (dz, -dx).
            let n = [pb[1] - pa[1], -(pb[0] - pa[0])];
            for i in [a, b] {
                normal[i][0] += 0.5 * n[0];
                normal[i][1] += 0.5 * n[1];
            }
        }
        // Moving node i by delta * unit normal sweeps about delta * |normal_i| of area.
        let movable = |i: usize, f: &[[bool; 2]]| !f[i][0] && !f[i][1];
        let sweep: f64 = (0..self.nodes.len())
            .filter(|&i| movable(i, &self.fixed))
            .map(|i| normal[i][0].hypot(normal[i][1]))
            .sum();
        if !(sweep > 0.0) {
            return;
        }
        let delta = deficit / sweep;
        for i in 0..self.nodes.len() {
            let len = normal[i][0].hypot(normal[i][1]);
            if movable(i, &self.fixed) && len > 0.0 {
                self.nodes[i][0] += delta * normal[i][0] / len;
                self.nodes[i][1] += delta * normal[i][1] / len;
            }
        }
        self.area_corrected += deficit;
        self.enforce_contacts();
    }

    fn remove_escaped_nodes(&mut self) -> bool {
        let keep: Vec<bool> = self
            .nodes
            .iter()
            .map(|&p| self.config.bounding_box.contains(p))
            .collect();
        if keep.iter().all(|&k| k) {
            return false;
        }
        // The material that left takes its area with it: the triangles touching a removed node.
        let lost: f64 = self
            .triangles
            .iter()
            .filter(|t| t.iter().any(|&i| !keep[i]))
            .map(|t| mesh::signed_area(self.nodes[t[0]], self.nodes[t[1]], self.nodes[t[2]]))
            .sum();
        self.target_area = (self.target_area - lost).max(0.0);
        let filter = |v: &mut Vec<[f64; 2]>| {
            let mut k = keep.iter();
            v.retain(|_| *k.next().unwrap_or(&true));
        };
        filter(&mut self.nodes);
        filter(&mut self.initial);
        filter(&mut self.velocity);
        filter(&mut self.acceleration);
        filter(&mut self.darcy_force);
        let mut k = keep.iter();
        self.pressure.retain(|_| *k.next().unwrap_or(&true));
        let mut k = keep.iter();
        self.water_pressure.retain(|_| *k.next().unwrap_or(&true));
        let mut k = keep.iter();
        self.fixed.retain(|_| *k.next().unwrap_or(&true));
        let mut k = keep.iter();
        self.pressure_fixed.retain(|_| *k.next().unwrap_or(&true));
        true
    }

    /// PFEM remeshing: Delaunay of the node cloud trimmed by the alpha shape. The nodes keep
    /// their state (the node set is unchanged), so no interpolation is needed; element
    /// quantities are recomputed from the nodal fields.
    pub fn remesh(&mut self) -> Result<(), BodyError> {
        self.triangles = mesh::alpha_shape(&self.nodes, self.config.alpha, self.mesh_size)?;
        if self.triangles.is_empty() {
            return Err(BodyError::Invalid(
                "the alpha shape left no triangle".into(),
            ));
        }
        self.quality_at_mesh = self
            .triangles
            .iter()
            .map(|&[a, b, c]| mesh::quality(self.nodes[a], self.nodes[b], self.nodes[c]))
            .collect();
        let elements: Vec<fem::Element> = self
            .triangles
            .iter()
            .filter_map(|&t| fem::element(&self.nodes, t))
            .collect();
        let rheology = self.config.rheology;
        self.shear_rate = elements
            .iter()
            .zip(&self.triangles)
            .map(|(el, &t)| {
                let [exx, ezz, exz] = fem::strain_rate(el, t, &self.velocity);
                crate::rheology::shear_rate(exx, ezz, exz)
            })
            .collect();
        self.viscosity = self
            .triangles
            .iter()
            .zip(&self.shear_rate)
            .map(|(t, &g)| {
                rheology.apparent_viscosity(
                    (self.pressure[t[0]] + self.pressure[t[1]] + self.pressure[t[2]]) / 3.0,
                    g,
                )
            })
            .collect();
        self.mesh_version += 1;
        self.remesh_count += 1;
        Ok(())
    }

    pub fn displacement(&self) -> Vec<[f64; 2]> {
        self.nodes
            .iter()
            .zip(&self.initial)
            .map(|(p, q)| [p[0] - q[0], p[1] - q[1]])
            .collect()
    }

    /// Largest nodal displacement [m].
    pub fn max_displacement(&self) -> f64 {
        self.displacement()
            .iter()
            .map(|d| d[0].hypot(d[1]))
            .fold(0.0, f64::max)
    }

    /// Advance of failure B [m] (docs/MODEL.md section 4): x_toe minus the initial x of the
    /// highest (by initial z) node of the failed region; 0 when no node has failed.
    ///
    /// The failed region is the set of failed nodes (displacement above the threshold)
    /// connected, through edges of the current mesh between failed nodes, to a failed node
    /// of the mesh that started within `failure_toe_radius` (default a third of the body's
    /// initial height) of the initial toe
    /// (x_toe, bottom_z): the slide of the downstream slope, which starts at the toe. A
    /// failed patch elsewhere (the crest nodes pushed by the overflowing jet's impact in
    /// Case B, a second slip) does not move B until the failure joins it; nodes outside
    /// every element (grains in flight) join no region. [`Body::failed_anywhere`] is the
    /// highest failed node wherever it is.
    pub fn advance_of_failure(&self) -> f64 {
        self.failed_region_top()
            .map_or(0.0, |p| self.config.x_toe - p[0])
    }

    /// x_toe minus the initial x of the highest failed node, connected to the toe or not
    /// [m]; 0 when no node has failed.
    pub fn failed_anywhere(&self) -> f64 {
        let failed = self.failed_nodes();
        self.initial
            .iter()
            .zip(&failed)
            .filter(|(_, &f)| f)
            .map(|(p, _)| *p)
            .max_by(|a, b| a[1].total_cmp(&b[1]).then(b[0].total_cmp(&a[0])))
            .map_or(0.0, |p| self.config.x_toe - p[0])
    }

    fn failed_nodes(&self) -> Vec<bool> {
        let thr = self.config.failure_threshold;
        self.displacement()
            .iter()
            .map(|d| d[0].hypot(d[1]) > thr)
            .collect()
    }

    /// Initial position of the highest node of the toe-connected failed region.
    fn failed_region_top(&self) -> Option<[f64; 2]> {
        let failed = self.failed_nodes();
        let n = self.nodes.len();
        let mut neighbours: Vec<Vec<usize>> = vec![Vec::new(); n];
        let mut in_mesh = vec![false; n];
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                in_mesh[a] = true;
                if failed[a] && failed[b] {
                    neighbours[a].push(b);
                    neighbours[b].push(a);
                }
            }
        }
        let toe = [self.config.x_toe, self.config.bottom_z];
        // The bottom nodes are held (no slip), so a slide of the face starts some way up
        // from the toe: in a dry 1.5H:1V slope that slides, the lowest failed node is 0.14 m
        // up, 0.25 m from the toe, of 1 m (`slope::slope_slides_at_25_degrees`).
        let radius = self.config.failure_toe_radius.unwrap_or_else(|| {
            let top = self.initial.iter().map(|p| p[1]).fold(f64::MIN, f64::max);
            (top - self.config.bottom_z) / 3.0
        });
        let near_toe = |p: [f64; 2]| (p[0] - toe[0]).hypot(p[1] - toe[1]) <= radius;
        let mut stack: Vec<usize> = (0..n)
            .filter(|&i| failed[i] && in_mesh[i] && near_toe(self.initial[i]))
            .collect();
        let mut seen = vec![false; n];
        for &i in &stack {
            seen[i] = true;
        }
        let mut top = self.initial[*stack.first()?];
        while let Some(i) = stack.pop() {
            let p = self.initial[i];
            if p[1] > top[1] || (p[1] == top[1] && p[0] < top[0]) {
                top = p;
            }
            for &j in &neighbours[i] {
                if !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        Some(top)
    }

    /// Yielded flag per triangle: the regularised stress has mobilised 99 % of the yield
    /// stress (m gamma_dot > ln 100) and the material is in compression.
    pub fn yielded(&self) -> Vec<bool> {
        self.shear_rate
            .iter()
            .map(|&g| self.config.rheology.mobilised_fraction(g) > 0.99)
            .collect()
    }

    /// Kinetic energy per metre of width [J/m], with the lumped mass.
    pub fn kinetic_energy(&self) -> f64 {
        let mut mass = vec![0.0; self.nodes.len()];
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.nodes[i]);
            let m = self.config.density * mesh::signed_area(a, b, c).abs() / 3.0;
            for &i in t {
                mass[i] += m;
            }
        }
        mass.iter()
            .zip(&self.velocity)
            .map(|(m, u)| 0.5 * m * (u[0] * u[0] + u[1] * u[1]))
            .sum()
    }

    /// Area of the body [m2].
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| mesh::signed_area(self.nodes[t[0]], self.nodes[t[1]], self.nodes[t[2]]))
            .sum()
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
            failure_threshold: 0.03,
            failure_toe_radius: None,
            x_toe: 0.0,
            area_correction: true,
        }
    }
}

/// A step converged by implicit Newton in this many iterations or fewer, without the LDLT
/// attempt, is a body near rest, where the cheap LDLT attempt converges again. With the
/// exact tangent (`fem::Numerics::pspg_tangent`) a sliding A2.1 step converges in 3
/// iterations, one at rest in 1.
pub const NEAR_REST_ITERATIONS: u32 = 2;

/// Whether the step after one with these attempts leaves out the cheap LDLT attempt: yes
/// when the LDLT attempt was made and did not converge (a flowing body: its symmetric
/// tangent lacks d mu_app / d p'_s and dtau / dmu), or was left out and the attempt that
/// converged needed more than [`NEAR_REST_ITERATIONS`]; no after an LDLT success or a quick
/// Newton one without it (a body coming to rest).
fn skips_ldlt_next(attempts: &[fem::AttemptRecord]) -> bool {
    let ldlt_failed = attempts
        .first()
        .is_some_and(|a| a.kind == fem::AttemptKind::Ldlt && !a.converged);
    match attempts.last() {
        Some(a) if a.kind == fem::AttemptKind::Ldlt => false,
        _ if ldlt_failed => true,
        Some(a)
            if matches!(
                a.kind,
                fem::AttemptKind::Newton
                    | fem::AttemptKind::AdaptiveNewton
                    | fem::AttemptKind::ExactNewton
            ) && a.iterations <= NEAR_REST_ITERATIONS =>
        {
            false
        }
        Some(_) => true,
        None => false,
    }
}

/// The iterations of a step by kind of attempt, for the step notes:
/// "ldlt 4, newton 11, adaptive 29, lagged 6" (kinds with no iteration left out).
pub fn attempt_summary(stats: &StepStats) -> String {
    const NAMES: [&str; fem::ATTEMPT_KINDS] =
        ["ldlt", "newton", "adaptive", "lagged", "picard", "exact"];
    let parts: Vec<String> = NAMES
        .iter()
        .zip(stats.attempt_iterations)
        .filter(|(_, n)| *n > 0)
        .map(|(name, n)| format!("{name} {n}"))
        .collect();
    parts.join(", ")
}

/// Iterations per kind of attempt.
fn attempt_iterations(attempts: &[fem::AttemptRecord]) -> [u32; fem::ATTEMPT_KINDS] {
    let mut n = [0; fem::ATTEMPT_KINDS];
    for a in attempts {
        n[a.kind as usize] += a.iterations;
    }
    n
}

/// The lagged countdown after a step: returns (period, steps left). A step that started
/// lagged counts down; an implicit failure starts a period of `base` steps, and a retry of
/// the implicit iteration that fails again (it costs its whole iteration cap, ~60 LU
/// iterations, as much as ten lagged steps) doubles it, up to 8 `base`; an implicit success
/// ends it.
fn next_lagged_countdown(
    period: u32,
    left: u32,
    started_lagged: bool,
    fell_back: bool,
    base: u32,
) -> (u32, u32) {
    if started_lagged {
        (period, left.saturating_sub(1))
    } else if fell_back {
        let period = if period == 0 {
            base
        } else {
            period.saturating_mul(2).min(base.saturating_mul(8))
        };
        (period, period)
    } else {
        (0, 0)
    }
}

#[cfg(test)]
mod tests {
    use super::{next_lagged_countdown, skips_ldlt_next, NEAR_REST_ITERATIONS};
    use crate::fem::{AttemptKind, AttemptRecord};

    fn attempt(kind: AttemptKind, iterations: u32, converged: bool) -> AttemptRecord {
        AttemptRecord {
            kind,
            iterations,
            converged,
        }
    }

    #[test]
    fn the_step_note_names_the_iterations_of_each_attempt() {
        let stats = super::StepStats {
            attempt_iterations: [4, 11, 0, 6, 0, 0],
            ..Default::default()
        };
        assert_eq!(
            super::attempt_summary(&stats),
            "ldlt 4, newton 11, lagged 6"
        );
        assert_eq!(super::attempt_summary(&super::StepStats::default()), "");
    }

    #[test]
    fn the_ldlt_attempt_is_left_out_while_the_body_flows() {
        use AttemptKind::*;
        // Converged in the LDLT attempt: keep it.
        assert!(!skips_ldlt_next(&[attempt(Ldlt, 2, true)]));
        // LDLT failed, Newton needed many iterations: a flowing body, leave it out.
        assert!(skips_ldlt_next(&[
            attempt(Ldlt, 4, false),
            attempt(Newton, 12, true)
        ]));
        // Left out, and Newton still needs many: still out.
        assert!(skips_ldlt_next(&[attempt(Newton, 12, true)]));
        assert!(skips_ldlt_next(&[
            attempt(Newton, 11, false),
            attempt(AdaptiveNewton, 30, true)
        ]));
        // Lagged solutions come from a body the implicit attempts could not converge.
        assert!(skips_ldlt_next(&[
            attempt(Newton, 11, false),
            attempt(AdaptiveNewton, 20, false),
            attempt(Lagged, 14, true)
        ]));
        // LDLT failed and Newton converged quickly: a flowing body all the same.
        assert!(skips_ldlt_next(&[
            attempt(Ldlt, 4, false),
            attempt(Newton, 1, true)
        ]));
        // A quick Newton success without LDLT: the body comes to rest, try LDLT again.
        assert!(!skips_ldlt_next(&[attempt(
            Newton,
            NEAR_REST_ITERATIONS,
            true
        )]));
        assert!(skips_ldlt_next(&[attempt(
            Newton,
            NEAR_REST_ITERATIONS + 1,
            true
        )]));
        assert!(!skips_ldlt_next(&[]));
    }

    #[test]
    fn lagged_period_backs_off_and_ends_on_an_implicit_success() {
        // First implicit failure: 10 lagged steps.
        assert_eq!(next_lagged_countdown(0, 0, false, true, 10), (10, 10));
        // Lagged steps count down and keep the period.
        assert_eq!(next_lagged_countdown(10, 10, true, true, 10), (10, 9));
        assert_eq!(next_lagged_countdown(10, 1, true, true, 10), (10, 0));
        // The retry fails again: 20, then 40, 80, and no more than 80.
        assert_eq!(next_lagged_countdown(10, 0, false, true, 10), (20, 20));
        assert_eq!(next_lagged_countdown(40, 0, false, true, 10), (80, 80));
        assert_eq!(next_lagged_countdown(80, 0, false, true, 10), (80, 80));
        // The retry converges implicitly: back to implicit steps, period forgotten.
        assert_eq!(next_lagged_countdown(80, 0, false, false, 10), (0, 0));
        // Base 0 (always implicit first) never starts a period.
        assert_eq!(next_lagged_countdown(0, 0, false, true, 0), (0, 0));
    }
}
