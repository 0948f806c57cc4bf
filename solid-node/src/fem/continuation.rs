//! Continuation in the residual (a Newton homotopy) for a step whose implicit attempts all
//! failed from the start of the step.
//!
//! The step's equations are R(x) = 0. The start of the step x_0 (the last step's velocity
//! and effective pressure) solves R(x) = R(x_0) exactly, so the stages solve
//! R(x) = (1 - lambda) R(x_0) for lambda rising from 0 to 1, each from the last stage's
//! solution with the exact-tangent Newton and its line search. The last stage (lambda = 1)
//! is the step's own equations to the step's tolerance: the answer is the implicit one, the
//! yield stress from the current p'_s, not an approximation of it. A stage that does not
//! converge halves the increment of lambda; one that converges doubles it.
//!
//! Why: a jet that lands on the crest (B2a) changes the loads of a step so much that Newton
//! from the last step's solution leaves its basin, and its line search stalls (the
//! recorded B2a.3 step at t = 0.2 s: scaled residual 2.4e-2 to 6.8e-3, then no decrease);
//! along the path each stage starts close to its solution.

use super::assembly::{residual_vector, StepGeometry};
use super::attempts::Extension;
use super::nonlinear::{solve_attempt, Stage};
use super::{Cost, FemError, Numerics, PatternCache, Previous, Problem, Solution};

/// The first stage's increment of lambda.
const FIRST_INCREMENT: f64 = 0.25;
/// Below this increment the continuation gives up (six halvings of the first).
const SMALLEST_INCREMENT: f64 = FIRST_INCREMENT / 64.0;
/// The continuation gives up when no first stage up to this lambda converges (two halvings
/// of the first increment). A load jump (B2a.3's impact) converges its first stage at 1/4;
/// a body near rest whose exact Newton stalls from the start (recorded A2.1 creep steps at
/// t = 36.1 and 36.2 s, speeds 5e-5 m/s) converges none before 1/32 and then stalls
/// again: no increment carries it, so the lagged attempts take over at once.
const FIRST_STAGE_LIMIT: f64 = FIRST_INCREMENT / 4.0;
/// Iterations of one intermediate stage: a stage that starts near its solution converges
/// in a few; one that does not is better halved.
const STAGE_ITERATIONS: u32 = 12;
/// The change at which an intermediate stage counts as converged. Looser stages do not
/// carry the path: on the recorded B2a.3 impact step stages at 1e-2 or 1e-3 end at a
/// scaled residual of 4-7e-3 (where plain Newton stalls) and the continuation fails; at
/// 1e-4 it converges (12-iteration stages, first increment 1/4: 176 iterations in all).
const STAGE_TOLERANCE: f64 = 1e-4;

/// Solve the step by continuation with the attempt settings `numerics` (the exact-tangent
/// Newton on LU). Returns the solution of the step's own equations, its iterations the
/// total over the stages, or `NotConverged` with the iterations spent.
pub(super) fn solve_continuation(
    problem: &Problem,
    prev: &Previous,
    numerics: &Numerics,
    dt: f64,
    cache: &mut PatternCache,
    cost: &mut Cost,
) -> Result<Solution, FemError> {
    let geo = StepGeometry::new(problem, prev, numerics, dt)?;
    let start_residual = residual_vector(&geo, prev.velocity, prev.pressure, true);
    drop(geo);
    let budget = numerics.picard_max_iterations.saturating_mul(4);
    let mut velocity = prev.velocity.to_vec();
    let mut pressure = prev.pressure.to_vec();
    let (mut lambda, mut increment) = (0.0_f64, FIRST_INCREMENT);
    let mut spent = 0;
    let mut started = false;
    loop {
        let target = (lambda + increment).min(1.0);
        let last = target >= 1.0;
        let shift = (!last).then(|| start_residual.iter().map(|r| (1.0 - target) * r).collect());
        let stage_numerics = if last {
            *numerics
        } else {
            Numerics {
                picard_tolerance: STAGE_TOLERANCE.max(numerics.picard_tolerance),
                picard_max_iterations: STAGE_ITERATIONS,
                ..*numerics
            }
        };
        // The last stage may take a few more iterations near its tolerance, as the plain
        // attempts do.
        let extension = last.then(|| Extension::near_cap(numerics));
        let stage = Stage {
            shift,
            velocity: &velocity,
            pressure: &pressure,
        };
        let result = solve_attempt(
            problem,
            prev,
            &stage_numerics,
            dt,
            extension,
            cache,
            cost,
            Some(stage),
            None,
        );
        tracing::debug!(
            "continuation: lambda {lambda:.4} -> {target:.4}: {}",
            match &result {
                Ok(s) => format!("converged in {}", s.iterations),
                Err(e) => e.to_string(),
            }
        );
        match result {
            Ok(mut s) => {
                spent += s.iterations;
                if last {
                    s.iterations = spent;
                    return Ok(s);
                }
                velocity = s.velocity;
                pressure = s.pressure;
                lambda = target;
                started = true;
                increment = (2.0 * increment).min(1.0 - lambda);
            }
            Err(FemError::NotConverged {
                iterations,
                change,
                residual,
                nodes,
            }) => {
                spent += iterations;
                increment *= 0.5;
                let hopeless = !started && increment < FIRST_STAGE_LIMIT;
                if hopeless || increment < SMALLEST_INCREMENT || spent >= budget {
                    return Err(FemError::NotConverged {
                        iterations: spent,
                        change,
                        residual,
                        nodes,
                    });
                }
            }
            Err(e) => return Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::fem::assembly::{cached_pattern, residual_norm, residual_vector, StepGeometry};
    use crate::fem::{LinearSolver, Numerics, PatternCache, Previous};

    /// What a stage rests on: the shifted equations R(x) = (1 - lambda) R(x_0) are the step's
    /// own Newton system with the shift on the right-hand side, with the same sign in the
    /// assembly and in the residual. On a sliding 1.5H:1V slope at phi' = 25 degrees, from a
    /// small velocity field x_0 (strain rates in the yield transition): the scaled residual
    /// of the lambda = 0 stage at x_0 is zero to round-off, and one Newton iteration of
    /// a stage lands at x_0 - lambda J^-1 R(x_0), that is lambda of the way to the unshifted
    /// Newton iterate, to 1e-9 of its length for lambda = 0 and 1/2 (a wrong sign of the
    /// shift gives 2 - lambda of the way, a missing shift 1).
    #[test]
    fn a_stage_moves_lambda_of_the_way_to_the_newton_iterate() {
        let (body, velocity) = crate::fem::test_support::sliding_slope();
        let (nodal, element) = body.forces();
        let problem = crate::fem::test_support::problem_of(&body, &nodal, &element);
        let acceleration = vec![[0.0; 2]; body.nodes.len()];
        let prev = Previous {
            velocity: &velocity,
            acceleration: &acceleration,
            pressure: &body.pressure,
        };
        let numerics = Numerics {
            linear_solver: LinearSolver::Lu,
            ..Numerics::default()
        };
        let entry =
            cached_pattern(&problem, LinearSolver::Lu, &mut PatternCache::default()).unwrap();
        let pressure = body.pressure.clone();
        let mut geo = StepGeometry::new(&problem, &prev, &numerics, 0.1).unwrap();
        let start_residual = residual_vector(&geo, &velocity, &pressure, true);
        // One exact Newton iteration from x_0 with the shift (1 - lambda) R(x_0).
        let mut newton_from_start = |lambda: Option<f64>| {
            geo.shift = lambda.map(|l| start_residual.iter().map(|r| (1.0 - l) * r).collect());
            let (x, scale) = crate::fem::test_support::newton_iterate(
                &geo,
                &entry.pattern,
                &velocity,
                &pressure,
                true,
            );
            let at_start = residual_norm(&geo, &velocity, &pressure, &scale, true);
            (x, at_start)
        };
        let (full, unshifted_residual) = newton_from_start(None);
        let start: Vec<f64> = (0..velocity.len())
            .flat_map(|i| [velocity[i][0], velocity[i][1], pressure[i]])
            .collect();
        let length = full
            .iter()
            .zip(&start)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(length > 0.0 && unshifted_residual > 0.0);
        for lambda in [0.0, 0.5] {
            let (x, at_start) = newton_from_start(Some(lambda));
            if lambda == 0.0 {
                assert!(
                    at_start < 1e-12 * unshifted_residual,
                    "{at_start:e} against {unshifted_residual:e}"
                );
            }
            let misfit = x
                .iter()
                .zip(&start)
                .zip(&full)
                .map(|((x, s), f)| (x - (s + lambda * (f - s))).powi(2))
                .sum::<f64>()
                .sqrt();
            eprintln!(
                "lambda {lambda}: misfit {:.3e} of the length",
                misfit / length
            );
            assert!(
                misfit < 1e-9 * length,
                "lambda {lambda}: {misfit:e} of {length:e}"
            );
        }
    }
}
