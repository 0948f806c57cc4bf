//! One attempt of a step's nonlinear solve: Newton (or Picard) iterations on the discrete
//! equations with the attempt's tangent, each moved along by the line search or the damping
//! (`globalisation`), until the change between iterates is below the tolerance and (for the
//! exact Newton) the step's residual below its tolerance, or the cap, the line search or the
//! convergence forecast ends the attempt. Its iterations are logged at `tracing`'s debug
//! level (`RUST_LOG=solid_node=debug`).

use super::assembly::{assemble, cached_pattern, scaled_residual, Linearisation, StepGeometry};
use super::attempts::Extension;
use super::element::element_viscosities;
use super::globalisation::{damped, LineSearch};
use super::linear::{solve_iteration, ReusedFactor};
use super::numerics::{NewtonLinearisation, FORECAST_WINDOW};
use super::stress;
use super::{Cost, FemError, LinearSolver, Numerics, PatternCache, Previous, Problem, Solution};
use std::time::Instant;

/// The size of an iteration's update, relative to the iterate.
pub(super) struct Change {
    /// max(velocity change, pressure change), each relative (see [`Change::measure`]).
    pub change: f64,
    pub velocity: f64,
    pub pressure: f64,
    /// The velocity change of each node [m/s].
    pub node_velocity: Vec<f64>,
    /// The norm of the new pressure [Pa].
    pub pressure_norm: f64,
}

impl Change {
    /// The change from (velocity, pressure) to the new iterate: the norms of the velocity and
    /// the pressure changes over the new fields' norms, or over `velocity_floor` and
    /// `pressure_floor` (times sqrt(n), i.e. as rms values) when those are smaller.
    pub fn measure(
        numerics: &Numerics,
        velocity: &[[f64; 2]],
        pressure: &[f64],
        new_velocity: &[[f64; 2]],
        new_pressure: &[f64],
    ) -> Self {
        let n_nodes = velocity.len();
        let du: Vec<f64> = (0..n_nodes)
            .map(|i| {
                ((new_velocity[i][0] - velocity[i][0]).powi(2)
                    + (new_velocity[i][1] - velocity[i][1]).powi(2))
                .sqrt()
            })
            .collect();
        let du_norm = du.iter().map(|d| d * d).sum::<f64>().sqrt();
        let dp_norm = (0..n_nodes)
            .map(|i| (new_pressure[i] - pressure[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        let p_norm = new_pressure.iter().map(|p| p * p).sum::<f64>().sqrt();
        let scale_n = (n_nodes as f64).sqrt();
        let change_u = du_norm / velocity_norm(new_velocity).max(numerics.velocity_floor * scale_n);
        let change_p = dp_norm / p_norm.max(numerics.pressure_floor * scale_n);
        Change {
            change: change_u.max(change_p),
            velocity: change_u,
            pressure: change_p,
            node_velocity: du,
            pressure_norm: p_norm,
        }
    }
}

fn velocity_norm(v: &[[f64; 2]]) -> f64 {
    v.iter()
        .map(|u| u[0] * u[0] + u[1] * u[1])
        .sum::<f64>()
        .sqrt()
}

/// The ten nodes with the largest share of the change (velocity and pressure, each scaled),
/// for the error of an attempt that did not converge.
fn worst_nodes(
    numerics: &Numerics,
    velocity: &[[f64; 2]],
    step: &Change,
    new_pressure: &[f64],
    old_pressure: &[f64],
) -> Vec<usize> {
    let n_nodes = velocity.len();
    let scale_n = (n_nodes as f64).sqrt();
    let u_scale = velocity_norm(velocity).max(numerics.velocity_floor * scale_n) / scale_n;
    let p_scale = step.pressure_norm.max(numerics.pressure_floor * scale_n) / scale_n;
    let score: Vec<f64> = (0..n_nodes)
        .map(|i| {
            (step.node_velocity[i] / u_scale)
                .max((new_pressure[i] - old_pressure[i]).abs() / p_scale)
        })
        .collect();
    let mut order: Vec<usize> = (0..n_nodes).collect();
    order.sort_by(|&a, &b| score[b].total_cmp(&score[a]));
    order.into_iter().take(10).collect()
}

/// Where an attempt stands: its iterations, cap, last change and best changes.
struct Progress {
    iterations: u32,
    cap: u32,
    change: f64,
    /// The length of the last update along its Newton direction.
    relaxation: f64,
    /// The Newton weight (`Numerics::adaptive_newton_weight`).
    weight: f64,
    best_change: f64,
    best_history: Vec<f64>,
}

impl Progress {
    /// Records the change's new lows (the convergence forecast's history).
    fn record_best(&mut self) {
        if self.change < self.best_change {
            self.best_change = self.change;
        }
    }

    /// Whether a Picard attempt converges too slowly to reach the tolerance by its cap (in
    /// flowing material its contraction is 0.97-0.99 per iteration, and slowing): the rate of
    /// its best change over the last [`FORECAST_WINDOW`] iterations, extrapolated to the cap,
    /// leaves it above the tolerance. Not for Newton, whose rate improves late.
    fn forecast_fails(&mut self, tolerance: f64, applies: bool) -> bool {
        self.best_history.push(self.best_change);
        if !(applies && self.iterations as usize >= 2 * FORECAST_WINDOW) {
            return false;
        }
        let k = self.best_history.len() - 1;
        let ratio = self.best_history[k] / self.best_history[k - FORECAST_WINDOW];
        let rate = ratio.powf(1.0 / FORECAST_WINDOW as f64);
        let remaining = f64::from(self.cap.saturating_sub(self.iterations));
        self.best_change * rate.powf(remaining) > tolerance
    }

    /// At the cap, the extension grows it (see `Extension`).
    fn extend(&mut self, extension: Option<Extension>, previous_change: f64) {
        if let Some(x) = extension {
            if self.iterations == self.cap && self.cap < x.max_iterations {
                if self.change < x.near_converged {
                    self.cap = x.max_iterations;
                } else if self.change < x.contraction * previous_change {
                    self.cap += 1;
                }
            }
        }
    }
}

/// The velocities and pressures of a solved iterate, or the nodes where it is not finite.
fn split(x: &[f64]) -> Result<(Vec<[f64; 2]>, Vec<f64>), FemError> {
    let n_nodes = x.len() / 3;
    let velocity: Vec<[f64; 2]> = (0..n_nodes).map(|i| [x[3 * i], x[3 * i + 1]]).collect();
    let pressure: Vec<f64> = (0..n_nodes).map(|i| x[3 * i + 2]).collect();
    let bad: Vec<usize> = (0..n_nodes)
        .filter(|&i| {
            !(velocity[i][0].is_finite() && velocity[i][1].is_finite() && pressure[i].is_finite())
        })
        .take(10)
        .collect();
    if bad.is_empty() {
        Ok((velocity, pressure))
    } else {
        Err(FemError::NonFinite { nodes: bad })
    }
}

/// A continuation stage's equations and start (`fem::continuation`): solve R(x) = `shift`
/// from the iterate (`velocity`, `pressure`) instead of from the start of the step.
pub(super) struct Stage<'a> {
    pub shift: Option<Vec<f64>>,
    pub velocity: &'a [[f64; 2]],
    pub pressure: &'a [f64],
}

/// The iterate of an attempt after its smallest update (`change`): where a failed damped
/// attempt came nearest to converging.
pub(super) struct Iterate {
    pub velocity: Vec<[f64; 2]>,
    pub pressure: Vec<f64>,
    pub change: f64,
}

/// Iterate one attempt (its tangent, solver and globalisation given by `numerics`) from the
/// start of the step (or of the continuation `stage`) to convergence, or fail with
/// `NotConverged`; with `nearest`, keep there the iterate after the attempt's smallest
/// update (for the exact refinement of a damped attempt that did not converge).
#[allow(clippy::too_many_arguments)]
pub(super) fn solve_attempt(
    problem: &Problem,
    prev: &Previous,
    numerics: &Numerics,
    dt: f64,
    extension: Option<Extension>,
    cache: &mut PatternCache,
    cost: &mut Cost,
    stage: Option<Stage>,
    mut nearest: Option<&mut Option<Iterate>>,
) -> Result<Solution, FemError> {
    let mut geo = StepGeometry::new(problem, prev, numerics, dt)?;
    let t0 = Instant::now();
    let entry = cached_pattern(problem, numerics.linear_solver, cache)?;
    let pat = &entry.pattern;
    cost.assembly_seconds += t0.elapsed().as_secs_f64();

    let symmetric = numerics.linear_solver == LinearSolver::Ldlt;
    // The exact-tangent attempt (see `Numerics::pspg_tangent`).
    let exact = numerics.pspg_tangent && !symmetric;
    let line_searched = exact || (numerics.line_search && numerics.lag_yield_pressure);
    let mut search = LineSearch::new(exact, !numerics.lag_yield_pressure);
    let (mut velocity, mut pressure) = match stage {
        Some(stage) => {
            geo.shift = stage.shift;
            (stage.velocity.to_vec(), stage.pressure.to_vec())
        }
        None => (prev.velocity.to_vec(), prev.pressure.to_vec()),
    };
    // The stress-velocity Newton's S, from the start of the attempt's velocity (so that its
    // first iteration is the primal Newton's); the lagged attempts keep the primal tangent.
    let mut dual = (numerics.newton_linearisation == NewtonLinearisation::StressVelocity
        && !numerics.lag_yield_pressure)
        .then(|| stress::consistent(problem, &geo.elements, &velocity));
    let mut worst = Vec::new();
    // The scaled residual of the step's equations where it was last measured (NaN: not yet).
    let mut residual = f64::NAN;
    let mut reused: Option<ReusedFactor> = None;
    let mut p = Progress {
        iterations: 0,
        cap: numerics.picard_max_iterations,
        change: f64::INFINITY,
        relaxation: 1.0,
        weight: numerics.newton_weight,
        best_change: f64::INFINITY,
        best_history: Vec::new(),
    };
    while p.iterations < p.cap {
        p.iterations += 1;
        let ta = Instant::now();
        // A few Picard iterations bring the yield front near its place; then Newton on the
        // viscous term (the derivatives of mu_app with respect to the strain rate and p'_s)
        // removes the slow linear convergence of Picard, which needs hundreds of iterations
        // for large m.
        let use_newton = p.iterations > numerics.picard_before_newton;
        let lin = Linearisation {
            yield_pressure: if numerics.lag_yield_pressure {
                prev.pressure
            } else {
                &pressure
            },
            newton: use_newton,
            weight: p.weight,
            symmetric,
            pressure_coupled: !numerics.lag_yield_pressure,
            pspg_tangent: numerics.pspg_tangent,
            dual: dual.as_deref(),
        };
        let system = assemble(&geo, pat, &velocity, &pressure, &lin);
        let scale = system.scale.clone();
        cost.assembly_seconds += ta.elapsed().as_secs_f64();
        let x = solve_iteration(
            &geo,
            pat,
            system,
            &velocity,
            &pressure,
            numerics.reuse_factorisation,
            p.change * p.relaxation,
            &mut reused,
            cost,
        )?;
        let (new_velocity, new_pressure) = split(&x)?;
        let step = Change::measure(numerics, &velocity, &pressure, &new_velocity, &new_pressure);
        let previous_change = p.change;
        p.change = step.change;
        tracing::debug!(
            "iteration {}: du {:.3e} dp {:.3e} relaxation {} ({:?}, solve {:.3} s, assembly {:.3} s)",
            p.iterations,
            step.velocity,
            step.pressure,
            p.relaxation,
            numerics.linear_solver,
            cost.solve_seconds,
            cost.assembly_seconds
        );
        if use_newton && line_searched {
            match search.step_length(
                &geo,
                &velocity,
                &pressure,
                &new_velocity,
                &new_pressure,
                &scale,
            ) {
                Some(length) => p.relaxation = length,
                None => break,
            }
        } else if use_newton {
            let grew = p.change > previous_change;
            p.relaxation = damped(p.relaxation, p.change, previous_change);
            // With `adaptive_newton_weight` the growth also takes the tangent a fifth of the
            // way towards Picard (down to half the weight), and it is whole again near
            // convergence.
            if numerics.adaptive_newton_weight {
                if grew {
                    p.weight = (0.8 * p.weight).max(0.5 * numerics.newton_weight);
                } else if p.change < 0.01 {
                    p.weight = numerics.newton_weight;
                }
            }
        } else {
            p.relaxation = (2.0 * p.relaxation).min(1.0);
            if numerics.adaptive_newton_weight && p.change < 0.01 {
                p.weight = numerics.newton_weight;
            }
        }
        if let Some(d) = dual.as_mut() {
            stress::update(
                problem,
                &geo.elements,
                &velocity,
                &new_velocity,
                p.relaxation,
                d,
            );
        }
        let old_pressure = pressure.clone();
        for i in 0..velocity.len() {
            for c in 0..2 {
                velocity[i][c] += p.relaxation * (new_velocity[i][c] - velocity[i][c]);
            }
            pressure[i] += p.relaxation * (new_pressure[i] - pressure[i]);
        }
        if let Some(d) = dual.as_ref() {
            if tracing::enabled!(tracing::Level::TRACE) {
                let (top, count) = stress::lag(problem, &geo.elements, &velocity, d);
                tracing::trace!(
                    "dual: |S - S(eps)| largest {top:.3e}, above 0.1 in {count} elements"
                );
            }
        }
        if let Some(kept) = nearest.as_deref_mut() {
            if kept.as_ref().is_none_or(|k| p.change < k.change) {
                *kept = Some(Iterate {
                    velocity: velocity.clone(),
                    pressure: pressure.clone(),
                    change: p.change,
                });
            }
        }
        if p.change < numerics.picard_tolerance {
            // The update is small; the answer is a solution when the step's own equations
            // hold too (`Numerics::residual_tolerance`). An intermediate continuation stage
            // solves shifted equations and is not an answer: its change alone ends it. The
            // lagged attempts solve other equations (the yield stress of the step's start)
            // and stop on their update, labelled as fallbacks.
            if geo.shift.is_some() || numerics.lag_yield_pressure {
                break;
            }
            residual = scaled_residual(&geo, &velocity, &pressure, true);
            tracing::debug!(
                iteration = p.iterations,
                change = p.change,
                residual,
                "update below the tolerance"
            );
            // The exact Newton iterates on (its line search lowers the residual, quadratically
            // near the solution); a damped or partial-tangent attempt hands its answer to the
            // caller, which refines it when it is not yet a solution.
            if residual <= numerics.residual_tolerance || !exact {
                break;
            }
        }
        p.record_best();
        if p.forecast_fails(
            numerics.picard_tolerance,
            numerics.convergence_forecast && !use_newton,
        ) {
            break;
        }
        p.extend(extension, previous_change);
        worst = worst_nodes(numerics, &velocity, &step, &new_pressure, &old_pressure);
    }
    let solved = p.change < numerics.picard_tolerance
        && (!exact || geo.shift.is_some() || residual <= numerics.residual_tolerance);
    if !solved {
        if residual.is_nan() && geo.shift.is_none() {
            residual = scaled_residual(&geo, &velocity, &pressure, !numerics.lag_yield_pressure);
        }
        return Err(FemError::NotConverged {
            iterations: p.iterations,
            change: p.change,
            residual,
            nodes: worst,
        });
    }
    let mut solution = finish(
        &geo,
        numerics,
        velocity,
        pressure,
        p.iterations,
        p.change,
        cost,
    );
    solution.residual = residual;
    Ok(solution)
}

/// The solution from the converged iterate: nodes outside every element moved ballistically,
/// the accelerations, and the viscosities and shear rates of the converged fields.
fn finish(
    geo: &StepGeometry,
    numerics: &Numerics,
    mut velocity: Vec<[f64; 2]>,
    mut pressure: Vec<f64>,
    iterations: u32,
    change: f64,
    cost: &Cost,
) -> Solution {
    let (problem, prev) = (geo.problem, geo.prev);
    let (gamma, dt) = (geo.gamma, geo.dt);
    let rho = problem.density;
    // Nodes outside every element move freely under their nodal force (a grain in flight).
    for i in 0..velocity.len() {
        if !geo.has_element[i] {
            for c in 0..2 {
                velocity[i][c] = if problem.fixed[i][c] {
                    0.0
                } else {
                    prev.velocity[i][c] + dt * problem.nodal_force[i][c] / rho
                };
            }
            pressure[i] = 0.0;
        }
    }
    let acceleration = (0..velocity.len())
        .map(|i| {
            let mut a = [0.0; 2];
            for c in 0..2 {
                a[c] = (velocity[i][c] - prev.velocity[i][c]) / (gamma * dt)
                    - (1.0 - gamma) / gamma * prev.acceleration[i][c];
            }
            a
        })
        .collect();
    let yield_pressure: &[f64] = if numerics.lag_yield_pressure {
        prev.pressure
    } else {
        &pressure
    };
    let (viscosity, rates) = element_viscosities(problem, &geo.elements, &velocity, yield_pressure);
    Solution {
        velocity,
        acceleration,
        pressure,
        viscosity,
        shear_rate: rates,
        iterations,
        fallback: 0,
        change,
        residual: f64::NAN,
        assembly_seconds: cost.assembly_seconds,
        solve_seconds: cost.solve_seconds,
        attempts: Vec::new(),
        krylov_iterations: cost.krylov_iterations,
        factorisations: cost.factorisations,
    }
}
