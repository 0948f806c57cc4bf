//! The PFEM step: the implicit solve at the start-of-step geometry, the node motion, contact,
//! remeshing and the area correction; a step whose every attempt fails is halved.

use super::{Body, BodyError, StepStats};
use crate::fem::{self, Previous, Problem};
use std::time::Instant;

impl Body {
    /// Advance the PFEM body by dt. The resorts, in order (`fem::solve_step`): the implicit
    /// chain at the whole step; the same at implicit sub-steps, halving down to dt /
    /// 2^`max_step_halvings` (a sub-step's answer is a solution: counted in `substeps`, not
    /// a failure); then, only with `numerics.lagged_fallback`, the yield stress lagged to the
    /// start of the step, at the whole step (counted in `fallbacks`). A step that none of them
    /// converges is an error, the body left at the start of the step.
    pub fn advance(&mut self, dt: f64) -> Result<StepStats, BodyError> {
        let saved = self.clone();
        let mut discarded = 0u32;
        let mut pieces = 1u32;
        let mut resort = fem::Resort::Implicit;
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
                match self.advance_once(dt / pieces as f64, last_resort, resort) {
                    Ok(s) => stats.add(&s),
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
                    if let BodyError::Fem(fem) = &e {
                        discarded += fem.iterations_spent();
                    }
                    *self = saved.clone();
                    if resort == fem::Resort::Lagged {
                        return Err(e);
                    }
                    if pieces.trailing_zeros() < self.config.max_step_halvings {
                        pieces *= 2;
                    } else if self.config.numerics.lagged_fallback {
                        pieces = 1;
                        resort = fem::Resort::Lagged;
                    } else {
                        return Err(e);
                    }
                }
            }
        }
    }

    fn advance_once(
        &mut self,
        dt: f64,
        last_resort: bool,
        resort: fem::Resort,
    ) -> Result<StepStats, BodyError> {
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
        let mut numerics = self.config.numerics;
        if last_resort {
            numerics.convergence_forecast = false;
        }
        let start = fem::StepStart {
            resort,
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
        self.skip_ldlt_attempt = fem::skips_ldlt_next(&sol.attempts);
        let mut stats = StepStats {
            picard_iterations: sol.iterations,
            substeps: 1,
            remeshed: false,
            fallbacks: u32::from(sol.fallback > 0),
            discarded_iterations: 0,
            assembly_seconds: sol.assembly_seconds,
            solve_seconds: sol.solve_seconds,
            remesh_seconds: 0.0,
            attempt_iterations: fem::attempt_iterations(&sol.attempts),
            converged_by: sol.attempts.last().map(|a| a.kind),
            residual: sol.residual,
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
}
