//! The attempt strategy of a step, in one place: which nonlinear attempts a step makes and
//! in what order (`solve_step_cached`), what each is (`AttemptKind`), and what the steps after
//! it take from the attempts it needed (the cheap LDLT attempt left out while the body flows,
//! `skips_ldlt_next`; the lagged countdown, `next_lagged_countdown`).
//!
//! The attempts (`solve_step`): (0) a few iterations of the LDLT partial Newton (with
//! `Auto`; a body at rest converges there in one); (1e) Newton with the exact Jacobian and a
//! backtracking line search on the scaled residual, which converges sliding and failing
//! steps; (1) Newton with the partial tangent and damping, which converges the steps near
//! rest and near yield where the exact tangent's linearisation holds only over strain rates
//! of 1/m; (2) adaptive Newton weight; (2c) the residual continuation
//! (`super::continuation`), whose answer is implicit too; then, as safety, counted in
//! `fallbacks` when they give the solution: (3) the yield stress lagged to the start of the
//! step, (4) lagged Picard.
//! The body halves a step that all fail (`Body::advance`), counted in `substeps`.

use super::nonlinear::{solve_attempt, Iterate, Stage};
use super::numerics::REFINEMENT_ITERATIONS;
use super::{Cost, FemError, LinearSolver, Numerics, PatternCache, Previous, Problem, Solution};

/// One attempt of a step's nonlinear solve (see [`solve_step`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttemptRecord {
    pub kind: AttemptKind,
    pub iterations: u32,
    pub converged: bool,
}

/// What an attempt iterates on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(usize)]
pub enum AttemptKind {
    /// The cheap LDLT partial Newton of `Auto`, attempt (0).
    Ldlt,
    /// Implicit Newton with d mu_app / d p'_s but not dtau/dmu in the tangent, attempt (1).
    Newton,
    /// Implicit Newton with the adaptive Newton weight, attempt (2).
    AdaptiveNewton,
    /// Newton with the yield stress lagged, attempt (3).
    Lagged,
    /// Plain Picard with the yield stress lagged, attempt (4).
    LaggedPicard,
    /// Implicit Newton with the exact tangent ([`Numerics::pspg_tangent`]), tried before
    /// (1); last in the numbering so that the older kinds keep theirs.
    ExactNewton,
    /// The exact-tangent Newton along a continuation in the residual
    /// ([`Numerics::residual_continuation`]), after the implicit attempts and before the
    /// lagged ones.
    Continuation,
}

/// The number of [`AttemptKind`]s.
pub const ATTEMPT_KINDS: usize = 7;

impl AttemptKind {
    fn of(numerics: &Numerics, cheap: bool) -> Self {
        if cheap {
            AttemptKind::Ldlt
        } else if numerics.picard_before_newton == u32::MAX {
            AttemptKind::LaggedPicard
        } else if numerics.lag_yield_pressure {
            AttemptKind::Lagged
        } else if numerics.adaptive_newton_weight {
            AttemptKind::AdaptiveNewton
        } else if numerics.pspg_tangent {
            AttemptKind::ExactNewton
        } else {
            AttemptKind::Newton
        }
    }
}

/// Solve one implicit step of length `dt`. Attempts, in order, until one converges:
/// 0. with [`LinearSolver::Auto`] only: `auto_ldlt_iterations` of the LDLT partial Newton,
///    more while each shrinks the change by `auto_ldlt_contraction` (a body far from yield
///    converges here in one or two, a lagged failing body in about eight);
/// 1e. Newton with the exact Jacobian ([`Numerics::pspg_tangent`]) and the line search, the
///    yield stress from the current iterate of p'_s (fully implicit), on LU for `Auto`;
/// 1. Newton with the partial tangent and the damping, from the start of the step;
/// 2. the same with the adaptive Newton weight ([`Numerics::adaptive_newton_weight`]);
/// 3. the same with the yield stress lagged to p'_s at the start of the step (lagged, the
///    velocity problem is that of a Bingham fluid with a given yield stress; O(dt) error in
///    tau_0, which overestimates the creep of near-yield material);
/// 4. lagged plain Picard (globally convergent, slow) with `picard_fallback_factor` times
///    the cap.
///
/// With [`Numerics::residual_continuation`], before the first lagged attempt (2c): the
/// exact attempt along a continuation in the residual (`super::continuation`).
///
/// With [`LinearSolver::Auto`] the lagged attempts 3 and 4 run on LDLT (the lagged system
/// has no d mu_app / d p' term), and on LU if LDLT breaks down. The LU attempts reuse their
/// factorisation over their iterations ([`Numerics::reuse_factorisation`]).
///
/// A body that is failing (`start.lagged`) takes 0 and 3 lagged, then 3, 2, 1, 4.
/// `start.skip_ldlt` leaves out attempt 0 (a flowing body, where it does not converge in its
/// iterations: see [`StepStart`]).
///
/// The iteration count reported is the total over the attempts; `fallback` is 1 when a
/// lagged attempt (3 or 4) gave the solution where the configuration asked for an implicit
/// one.
pub fn solve_step(
    problem: &Problem,
    prev: &Previous,
    numerics: &Numerics,
    dt: f64,
) -> Result<Solution, FemError> {
    solve_step_cached(
        problem,
        prev,
        numerics,
        dt,
        StepStart::default(),
        &mut PatternCache::default(),
    )
}

/// How a step starts its attempts, from what the steps before it needed (`Body` keeps it in
/// the state, so a restored run continues identically).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepStart {
    /// Put the lagged attempt first (see `Numerics::lagged_steps_after_failure`).
    pub lagged: bool,
    /// Leave out the cheap LDLT attempt (0) of `Auto`. A flowing body spends its 4
    /// iterations there without converging, a third of a typical sliding A2.1 step (4 of
    /// 16 iterations, at about LU's price per iteration once the LU is reused), before the
    /// LU attempt that converges.
    pub skip_ldlt: bool,
}

/// [`solve_step`] reusing the sparsity patterns and symbolic factorisations of the last call
/// when the mesh is the same (most steps: a body remeshes only when it has distorted). If the
/// LDLT factorisation (no pivoting) breaks down or gives non-finite values, the step is
/// redone with the pivoting LU. `start` chooses the first attempts from what the steps
/// before needed.
pub fn solve_step_cached(
    problem: &Problem,
    prev: &Previous,
    numerics: &Numerics,
    dt: f64,
    start: StepStart,
    cache: &mut PatternCache,
) -> Result<Solution, FemError> {
    match solve_step_attempts(problem, prev, numerics, dt, start, cache) {
        Err(FemError::Linear(_) | FemError::NonFinite { .. })
            if numerics.linear_solver == LinearSolver::Ldlt =>
        {
            let lu = Numerics {
                linear_solver: LinearSolver::Lu,
                ..*numerics
            };
            solve_step_attempts(problem, prev, &lu, dt, start, cache)
        }
        other => other,
    }
}

fn solve_step_attempts(
    problem: &Problem,
    prev: &Previous,
    numerics: &Numerics,
    dt: f64,
    start: StepStart,
    cache: &mut PatternCache,
) -> Result<Solution, FemError> {
    let auto = numerics.linear_solver == LinearSolver::Auto;
    let implicit = Numerics {
        linear_solver: if auto {
            LinearSolver::Lu
        } else {
            numerics.linear_solver
        },
        pspg_tangent: false,
        ..*numerics
    };
    let exact = Numerics {
        pspg_tangent: true,
        ..implicit
    };
    // With the yield stress lagged, the LDLT system is the complete Newton system but for the
    // PSPG inertia term, which it iterates on the right-hand side: the lagged attempts of
    // `Auto` solve it at LDLT's price (a twelfth of LU's), and on LU if LDLT breaks down.
    let lagged = Numerics {
        lag_yield_pressure: true,
        linear_solver: if auto {
            LinearSolver::Ldlt
        } else {
            implicit.linear_solver
        },
        ..implicit
    };
    let implicit_adaptive = Numerics {
        adaptive_newton_weight: true,
        ..implicit
    };
    let lagged_adaptive = Numerics {
        adaptive_newton_weight: true,
        ..lagged
    };
    let (first, rest) = if start.lagged {
        (
            lagged,
            [lagged_adaptive, exact, implicit_adaptive, implicit],
        )
    } else {
        (
            implicit,
            [exact, implicit, implicit_adaptive, lagged_adaptive],
        )
    };
    let mut attempts = Vec::with_capacity(6);
    // Whether attempts[0] is the cheap LDLT attempt.
    let cheap = auto && !start.skip_ldlt;
    if cheap {
        // The cheap attempt keeps the damping even when it is lagged: a step that plain
        // Newton converges in 5 iterations takes about 20 with the line search, whose
        // residual test holds back full steps that would have converged.
        attempts.push(Numerics {
            linear_solver: LinearSolver::Ldlt,
            picard_max_iterations: numerics.auto_ldlt_iterations,
            line_search: false,
            ..first
        });
    }
    for a in rest {
        let wanted = numerics.pspg_tangent || !a.pspg_tangent;
        // The exact attempt only where it differs: on LU.
        let differs = !a.pspg_tangent || a.linear_solver != LinearSolver::Ldlt;
        if wanted && differs && !attempts.contains(&a) {
            attempts.push(a);
        }
    }
    attempts.push(Numerics {
        picard_before_newton: u32::MAX,
        picard_max_iterations: numerics
            .picard_max_iterations
            .saturating_mul(numerics.picard_fallback_factor),
        ..lagged
    });
    let mut spent = 0;
    let mut last_error = None;
    let mut records = Vec::with_capacity(attempts.len());
    let mut cost = Cost::default();
    // The continuation runs once, where the first lagged attempt would start after the
    // implicit ones (not on a step that starts lagged); its stages are the exact attempt's,
    // so not without it.
    let mut continuation = numerics.residual_continuation
        && numerics.pspg_tangent
        && !numerics.lag_yield_pressure
        && !start.lagged;
    for (k, attempt) in attempts.iter().enumerate() {
        if continuation && attempt.lag_yield_pressure && !(cheap && k == 0) {
            continuation = false;
            match super::continuation::solve_continuation(
                problem, prev, &exact, dt, cache, &mut cost,
            ) {
                Ok(s) => {
                    return Ok(converged(
                        s,
                        AttemptKind::Continuation,
                        records,
                        spent,
                        &cost,
                    ));
                }
                Err(FemError::NotConverged { iterations, .. }) => {
                    records.push(AttemptRecord {
                        kind: AttemptKind::Continuation,
                        iterations,
                        converged: false,
                    });
                    spent += iterations;
                }
                // A breakdown of the continuation's LU leaves the lagged attempts to try.
                Err(FemError::Linear(_) | FemError::NonFinite { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        let kind = AttemptKind::of(attempt, cheap && k == 0);
        let picard = attempt.picard_before_newton == u32::MAX;
        let extension = if cheap && k == 0 {
            Some(Extension {
                max_iterations: numerics.picard_max_iterations,
                contraction: numerics.auto_ldlt_contraction,
                near_converged: 0.0,
            })
        } else if !picard {
            // A Newton attempt within a decade of the tolerance at its cap is worth a few
            // more iterations rather than the next attempt from scratch.
            Some(Extension {
                max_iterations: numerics.picard_max_iterations.saturating_mul(2),
                contraction: 0.0,
                near_converged: 10.0 * numerics.picard_tolerance,
            })
        } else {
            None
        };
        // The damped partial-tangent attempts (implicit, on LU), whose answers the exact
        // Newton refines, and where it may finish a failed one.
        let damped =
            !(picard || attempt.lag_yield_pressure || attempt.pspg_tangent || (cheap && k == 0));
        let refining =
            damped && numerics.exact_refinement && exact.linear_solver != LinearSolver::Ldlt;
        let mut nearest = None;
        let mut result = solve_attempt(
            problem,
            prev,
            attempt,
            dt,
            extension,
            cache,
            &mut cost,
            None,
            refining.then_some(&mut nearest),
        );
        if auto
            && !(cheap && k == 0)
            && attempt.linear_solver == LinearSolver::Ldlt
            && matches!(
                result,
                Err(FemError::Linear(_) | FemError::NonFinite { .. })
            )
        {
            let on_lu = Numerics {
                linear_solver: LinearSolver::Lu,
                ..*attempt
            };
            result = solve_attempt(
                problem, prev, &on_lu, dt, extension, cache, &mut cost, None, None,
            );
        }
        let mut exact_from_iterate = |velocity: &[[f64; 2]], pressure: &[f64], cost: &mut Cost| {
            exact_from(problem, prev, &exact, dt, cache, cost, velocity, pressure)
        };
        let result = match result {
            // A converged damped answer refined by the exact Newton; kept, and marked
            // `unrefined`, when that does not converge.
            Ok(s) if refining => Ok(
                match exact_from_iterate(&s.velocity, &s.pressure, &mut cost) {
                    Ok(mut refined) => {
                        refined.iterations += s.iterations;
                        refined
                    }
                    Err(e) => Solution {
                        iterations: s.iterations + e.iterations_spent(),
                        unrefined: 1,
                        ..s
                    },
                },
            ),
            // A failed damped attempt finished by the exact Newton from where it came
            // nearest to converging; the finish's iterations count to it when that fails.
            Err(FemError::NotConverged {
                iterations,
                change,
                nodes,
            }) if refining && nearest.is_some() => {
                let start: Iterate = nearest.take().expect("checked");
                match exact_from_iterate(&start.velocity, &start.pressure, &mut cost) {
                    Ok(mut s) => {
                        s.iterations += iterations;
                        Ok(s)
                    }
                    Err(e) => Err(FemError::NotConverged {
                        iterations: iterations + e.iterations_spent(),
                        change,
                        nodes,
                    }),
                }
            }
            other => other,
        };
        match result {
            Ok(s) => {
                let mut s = converged(s, kind, records, spent, &cost);
                s.fallback = u32::from(attempt.lag_yield_pressure && !numerics.lag_yield_pressure);
                return Ok(s);
            }
            Err(FemError::NotConverged {
                iterations,
                change,
                nodes,
            }) => {
                records.push(AttemptRecord {
                    kind,
                    iterations,
                    converged: false,
                });
                spent += iterations;
                last_error = Some(FemError::NotConverged {
                    iterations: spent,
                    change,
                    nodes,
                });
            }
            // The cheap LDLT attempt of `Auto` breaking down is no reason to stop.
            Err(e @ (FemError::Linear(_) | FemError::NonFinite { .. })) if cheap && k == 0 => {
                if std::env::var_os("SOLID_DEBUG_PICARD").is_some() {
                    eprintln!("LDLT attempt: {e}");
                }
            }
            Err(e) => return Err(e),
        }
    }
    Err(last_error.unwrap_or(FemError::Linear("no attempt made".into())))
}

/// The exact-tangent Newton (`exact`, within [`REFINEMENT_ITERATIONS`]) from the iterate
/// (`velocity`, `pressure`) of a damped attempt ([`Numerics::exact_refinement`]).
#[allow(clippy::too_many_arguments)]
fn exact_from(
    problem: &Problem,
    prev: &Previous,
    exact: &Numerics,
    dt: f64,
    cache: &mut PatternCache,
    cost: &mut Cost,
    velocity: &[[f64; 2]],
    pressure: &[f64],
) -> Result<Solution, FemError> {
    let capped = Numerics {
        picard_max_iterations: REFINEMENT_ITERATIONS,
        ..*exact
    };
    let stage = Stage {
        shift: None,
        velocity,
        pressure,
    };
    solve_attempt(
        problem,
        prev,
        &capped,
        dt,
        None,
        cache,
        cost,
        Some(stage),
        None,
    )
}

/// The step's solution from the attempt of `kind` that converged: its record after those
/// before it, the iterations and the work of all of them.
fn converged(
    mut s: Solution,
    kind: AttemptKind,
    mut records: Vec<AttemptRecord>,
    spent: u32,
    cost: &Cost,
) -> Solution {
    records.push(AttemptRecord {
        kind,
        iterations: s.iterations,
        converged: true,
    });
    s.iterations += spent;
    s.attempts = records;
    s.assembly_seconds = cost.assembly_seconds;
    s.solve_seconds = cost.solve_seconds;
    s.krylov_iterations = cost.krylov_iterations;
    s.factorisations = cost.factorisations;
    s
}

/// An iteration cap that grows while each iteration shrinks the change by `contraction`, or
/// becomes `max_iterations` when the change at the cap is below `near_converged`.
#[derive(Clone, Copy)]
pub(super) struct Extension {
    pub max_iterations: u32,
    pub contraction: f64,
    pub near_converged: f64,
}

/// A step converged by implicit Newton in this many iterations or fewer, without the LDLT
/// attempt, is a body near rest, where the cheap LDLT attempt converges again. With the
/// exact tangent (`super::Numerics::pspg_tangent`) a sliding A2.1 step converges in 3
/// iterations, one at rest in 1.
pub const NEAR_REST_ITERATIONS: u32 = 2;

/// Whether the step after one with these attempts leaves out the cheap LDLT attempt: yes
/// when the LDLT attempt was made and did not converge (a flowing body: its symmetric
/// tangent lacks d mu_app / d p'_s and dtau / dmu), or was left out and the attempt that
/// converged needed more than [`NEAR_REST_ITERATIONS`]; no after an LDLT success or a quick
/// Newton one without it (a body coming to rest).
pub fn skips_ldlt_next(attempts: &[AttemptRecord]) -> bool {
    let ldlt_failed = attempts
        .first()
        .is_some_and(|a| a.kind == AttemptKind::Ldlt && !a.converged);
    match attempts.last() {
        Some(a) if a.kind == AttemptKind::Ldlt => false,
        _ if ldlt_failed => true,
        Some(a)
            if matches!(
                a.kind,
                AttemptKind::Newton | AttemptKind::AdaptiveNewton | AttemptKind::ExactNewton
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
pub fn attempt_summary(attempt_iterations: &[u32; ATTEMPT_KINDS]) -> String {
    const NAMES: [&str; ATTEMPT_KINDS] = [
        "ldlt",
        "newton",
        "adaptive",
        "lagged",
        "picard",
        "exact",
        "continuation",
    ];
    let parts: Vec<String> = NAMES
        .iter()
        .zip(attempt_iterations.iter().copied())
        .filter(|(_, n)| *n > 0)
        .map(|(name, n)| format!("{name} {n}"))
        .collect();
    parts.join(", ")
}

/// Iterations per kind of attempt.
pub fn attempt_iterations(attempts: &[AttemptRecord]) -> [u32; ATTEMPT_KINDS] {
    let mut n = [0; ATTEMPT_KINDS];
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
pub fn next_lagged_countdown(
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
    use super::{
        next_lagged_countdown, skips_ldlt_next, AttemptKind, AttemptRecord, NEAR_REST_ITERATIONS,
    };

    fn attempt(kind: AttemptKind, iterations: u32, converged: bool) -> AttemptRecord {
        AttemptRecord {
            kind,
            iterations,
            converged,
        }
    }

    #[test]
    fn the_step_note_names_the_iterations_of_each_attempt() {
        assert_eq!(
            super::attempt_summary(&[4, 11, 0, 6, 0, 0, 0]),
            "ldlt 4, newton 11, lagged 6"
        );
        assert_eq!(super::attempt_summary(&[0; super::ATTEMPT_KINDS]), "");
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
