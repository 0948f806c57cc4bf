//! How far a Newton iteration moves along its direction: a backtracking line search on the
//! scaled residual norm, or the damping of the attempts without one.
//!
//! With the exact Jacobian (the exact attempt, `Numerics::exact_line_search`) the Newton
//! direction d = -J^-1 R is a descent direction of phi = |W R|^2 / 2 for any fixed weights W
//! (grad phi . d = -|W R|^2 < 0), so backtracking finds a step that decreases the residual;
//! the attempt ends when none does down to [`EXACT_MIN_STEP_LENGTH`]. For the lagged attempt
//! the momentum balance is the stationarity of a convex dissipation (the yield stress fixed
//! for the step), where a line search is well founded too; it takes the shortest step
//! [`MIN_STEP_LENGTH`] when none decreases (a damped continuation).

use super::assembly::{residual_norm, StepGeometry};
use super::numerics::{EXACT_MIN_STEP_LENGTH, MIN_STEP_LENGTH};

/// Armijo's sufficient decrease: the residual must fall by this fraction of the step length.
const ARMIJO: f64 = 1e-4;

/// The line search of one attempt: one scaling for the whole attempt, so that residuals of
/// successive iterations compare.
pub(super) struct LineSearch {
    merit_scale: Option<Vec<f64>>,
    /// The residual at the current iterate (accepted at the last iteration).
    merit_last: Option<f64>,
    shortest: f64,
    /// No decrease down to `shortest` ends the attempt (else the shortest step is taken).
    strict: bool,
    /// The residual from the current iterate's yield stress (else the step's start's).
    yield_from_iterate: bool,
}

impl LineSearch {
    /// The line search of the exact attempt (`strict`) or of the lagged one.
    pub fn new(strict: bool, yield_from_iterate: bool) -> Self {
        LineSearch {
            merit_scale: None,
            merit_last: None,
            shortest: if strict {
                EXACT_MIN_STEP_LENGTH
            } else {
                MIN_STEP_LENGTH
            },
            strict,
            yield_from_iterate,
        }
    }

    /// The step length along (new - current): 1, 1/2, ... the first that decreases the
    /// residual sufficiently; None when strict and none does down to the shortest.
    #[allow(clippy::too_many_arguments)]
    pub fn step_length(
        &mut self,
        geo: &StepGeometry,
        velocity: &[[f64; 2]],
        pressure: &[f64],
        new_velocity: &[[f64; 2]],
        new_pressure: &[f64],
        scale: &[f64],
    ) -> Option<f64> {
        let n_nodes = velocity.len();
        let merit: &[f64] = self.merit_scale.get_or_insert_with(|| scale.to_vec());
        let yield_from_iterate = self.yield_from_iterate;
        let at = |lambda: f64| {
            let v: Vec<[f64; 2]> = (0..n_nodes)
                .map(|i| {
                    [
                        velocity[i][0] + lambda * (new_velocity[i][0] - velocity[i][0]),
                        velocity[i][1] + lambda * (new_velocity[i][1] - velocity[i][1]),
                    ]
                })
                .collect();
            let p: Vec<f64> = (0..n_nodes)
                .map(|i| pressure[i] + lambda * (new_pressure[i] - pressure[i]))
                .collect();
            residual_norm(geo, &v, &p, merit, yield_from_iterate)
        };
        let r0 = self.merit_last.unwrap_or_else(|| at(0.0));
        let decreased = |r: f64, lambda: f64| r <= (1.0 - ARMIJO * lambda) * r0;
        let mut length = 1.0;
        let mut r = at(1.0);
        while !decreased(r, length) && length > self.shortest {
            length *= 0.5;
            r = at(length);
        }
        let debug = tracing::enabled!(tracing::Level::DEBUG);
        // No decrease down to the shortest step: the iterate is outside the region where the
        // linearisation holds (near rest, where gamma_dot's kink at zero makes the tangent
        // change over strain rates of 1/m); the partial-tangent attempt takes over.
        if self.strict && !decreased(r, length) {
            if debug {
                tracing::debug!("line search: no decrease of {r0:.3e} down to {length}");
                super::diagnose::line_search_failure(
                    geo,
                    velocity,
                    pressure,
                    new_velocity,
                    new_pressure,
                    merit,
                    length,
                );
            }
            return None;
        }
        self.merit_last = Some(r);
        if debug {
            tracing::debug!("line search: residual {r0:.3e} -> {r:.3e} at {length}");
        }
        Some(length)
    }
}

/// The damping of the attempts without a line search: halve the update (down to 1/8) when
/// the change grows (Newton overshooting far from the solution, e.g. where the yield front
/// jumps), back to full steps as it shrinks. Returns the next update length.
pub(super) fn damped(relaxation: f64, change: f64, previous_change: f64) -> f64 {
    if change > previous_change {
        (0.5 * relaxation).max(0.125)
    } else {
        (2.0 * relaxation).min(1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::damped;
    use crate::fem::assembly::{cached_pattern, residual_norm, StepGeometry};
    use crate::fem::{LinearSolver, Numerics, PatternCache, Previous};

    /// What the line search rests on: along the Newton direction d of the exact Jacobian J,
    /// |D R(x + s d)| falls at the rate |D R(x)| (d/ds |D R| = (D R . D J d) / |D R| = -|D R|,
    /// as J d = -R), for any fixed scaling D. On a 1.5H:1V slope at phi' = 25 degrees (it
    /// slides) taking its first Newton iteration from rest at the rest-state pressure, the
    /// one-sided difference at s = 1e-6 must give -1 within 1e-3 (measured -1.000000; its
    /// truncation error is of order s |d|^2 R''). The partial tangent, without the PSPG time
    /// scale's derivative, gives a slope off by more than 1e-2 (measured -0.797): the test
    /// sees a missing term.
    #[test]
    fn the_exact_newton_direction_decreases_the_residual_at_its_rate() {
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
        let geo = StepGeometry::new(&problem, &prev, &numerics, 0.1).unwrap();
        let entry =
            cached_pattern(&problem, LinearSolver::Lu, &mut PatternCache::default()).unwrap();
        let pressure = body.pressure.clone();
        let rate = |pspg_tangent: bool| {
            let (x, scale) = crate::fem::test_support::newton_iterate(
                &geo,
                &entry.pattern,
                &velocity,
                &pressure,
                pspg_tangent,
            );
            let at = |s: f64| {
                let v: Vec<[f64; 2]> = (0..velocity.len())
                    .map(|i| {
                        [
                            velocity[i][0] + s * (x[3 * i] - velocity[i][0]),
                            velocity[i][1] + s * (x[3 * i + 1] - velocity[i][1]),
                        ]
                    })
                    .collect();
                let p: Vec<f64> = (0..pressure.len())
                    .map(|i| pressure[i] + s * (x[3 * i + 2] - pressure[i]))
                    .collect();
                residual_norm(&geo, &v, &p, &scale, true)
            };
            let (r0, s) = (at(0.0), 1e-6);
            assert!(r0 > 0.0);
            (at(s) - r0) / (s * r0)
        };
        let (exact, partial) = (rate(true), rate(false));
        eprintln!("rate along the Newton direction: exact {exact:.6}, partial {partial:.6}");
        assert!((exact + 1.0).abs() < 1e-3, "exact {exact}");
        // The partial tangent (no PSPG time-scale derivative): measured -0.797.
        assert!((partial + 1.0).abs() > 1e-2, "partial {partial}");
    }

    /// The damping halves on growth down to 1/8 and doubles back to 1 on shrinking.
    #[test]
    fn damping_halves_on_growth_and_recovers() {
        assert_eq!(damped(1.0, 2.0, 1.0), 0.5);
        assert_eq!(damped(0.25, 2.0, 1.0), 0.125);
        assert_eq!(damped(0.125, 2.0, 1.0), 0.125);
        assert_eq!(damped(0.125, 0.5, 1.0), 0.25);
        assert_eq!(damped(1.0, 0.5, 1.0), 1.0);
        // The first iteration (previous change infinite) takes the full step.
        assert_eq!(damped(1.0, 3.0, f64::INFINITY), 1.0);
    }
}
