//! The attempt strategy of a step, in one place: which nonlinear attempts a step makes and
//! in what order (`solve_step_cached`: the implicit chain, or the lagged last resort), what
//! each is (`AttemptKind`), what counts as an answer (a solution of the step's equations:
//! the update small and the scaled residual at most `Numerics::residual_tolerance`), and
//! what the step after it takes from the attempts it needed (the cheap LDLT attempt left out
//! while the body flows, `skips_ldlt_next`). `Body::advance` walks the resorts: the chain at
//! the whole step, at implicit sub-steps down to a sixteenth, then the lagged yield stress
//! if the case allows it.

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
    /// after the implicit attempts.
    Continuation,
}

/// The number of [`AttemptKind`]s.
pub const ATTEMPT_KINDS: usize = 7;

/// Each kind's name in the step notes and in the run's summary (the contract's list, so
/// that the orchestrator names the index the solid reports).
use schemas::vars::solid::ANSWER_NAMES;
const _: () = assert!(ANSWER_NAMES.len() == ATTEMPT_KINDS);

impl AttemptKind {
    /// The kind's name ("exact", "newton", ...).
    pub fn name(self) -> &'static str {
        ANSWER_NAMES[self as usize]
    }
}

/// Solve one step of length `dt` (`start.resort` says which resort, see [`Resort`]).
///
/// The implicit chain, in order, until an attempt gives a solution, that is an answer whose
/// update is below `picard_tolerance` and whose scaled residual of the step's own equations
/// (the yield stress from the answer's p'_s) is at most `residual_tolerance`:
/// - (0), with [`LinearSolver::Auto`] only: `auto_ldlt_iterations` of the LDLT partial
///   Newton, more while each shrinks the change by `auto_ldlt_contraction` (a body at rest
///   converges here in one or two);
/// - (1e) Newton with the exact Jacobian and a backtracking line search on the residual, on
///   LU ([`Numerics::pspg_tangent`]): it iterates until the residual test holds;
/// - (1) Newton with the partial tangent and the damping, from the start of the step;
/// - (2) the same with the adaptive Newton weight;
/// - (2c) the residual continuation (`super::continuation`), whose last stage is (1e) on
///   the step's own equations.
///
/// The answer of (0), (1) or (2) whose update is small but whose residual is not is refined
/// by the exact Newton from it (at most [`REFINEMENT_ITERATIONS`]); (1) or (2) at its cap is
/// finished the same way from its iterate of smallest update. A refinement that does not
/// reach the residual test leaves the attempt failed: its answer is not a solution.
///
/// With `start.resort = Lagged` (the opt-in last resort, [`Numerics::lagged_fallback`]): the
/// yield stress lagged to p'_s at the start of the step, Newton then plain Picard, on LDLT for
/// `Auto`. Its answer solves other equations (O(dt) error in tau_0, which overestimates the
/// creep of near-yield material) and is counted in `fallback`.
///
/// The iteration count reported is the total over the attempts.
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

/// Which resort of a step's solve: `Body::advance` tries the implicit chain at the whole
/// step, then at implicit sub-steps, and only then, if allowed, the lagged yield stress.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Resort {
    /// The implicit chain: its answers solve the step's equations.
    #[default]
    Implicit,
    /// The lagged yield stress ([`Numerics::lagged_fallback`]).
    Lagged,
}

/// How a step starts its attempts, from what the steps before it needed (`Body` keeps it in
/// the state, so a restored run continues identically).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepStart {
    /// The implicit chain or the lagged last resort.
    pub resort: Resort,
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
    let solve = |numerics: &Numerics, cache: &mut PatternCache| match start.resort {
        Resort::Implicit => solve_implicit(problem, prev, numerics, dt, start, cache),
        Resort::Lagged => solve_lagged(problem, prev, numerics, dt, cache),
    };
    match solve(numerics, cache) {
        Err(FemError::Linear(_) | FemError::NonFinite { .. })
            if numerics.linear_solver == LinearSolver::Ldlt =>
        {
            let lu = Numerics {
                linear_solver: LinearSolver::Lu,
                ..*numerics
            };
            solve(&lu, cache)
        }
        other => other,
    }
}

/// The settings of the chain's attempts: (1) `implicit`, (1e) `exact`, the lagged ones.
fn attempt_settings(numerics: &Numerics) -> (Numerics, Numerics, Numerics) {
    let auto = numerics.linear_solver == LinearSolver::Auto;
    let implicit = Numerics {
        linear_solver: if auto {
            LinearSolver::Lu
        } else {
            numerics.linear_solver
        },
        pspg_tangent: false,
        lag_yield_pressure: false,
        ..*numerics
    };
    // The exact Jacobian is not symmetric: its attempt and the refinements are on LU
    // whatever the damped attempts use.
    let exact = Numerics {
        pspg_tangent: true,
        linear_solver: LinearSolver::Lu,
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
    (implicit, exact, lagged)
}

/// The attempts' work and records of one step, gathered as they fail or succeed.
struct Tally {
    records: Vec<AttemptRecord>,
    spent: u32,
    cost: Cost,
    last_error: Option<FemError>,
}

impl Tally {
    fn new() -> Self {
        Tally {
            records: Vec::with_capacity(6),
            spent: 0,
            cost: Cost::default(),
            last_error: None,
        }
    }

    /// An attempt of `kind` that gave no solution (`NotConverged`); any other error is
    /// returned.
    fn failed(&mut self, kind: AttemptKind, e: FemError) -> Result<(), FemError> {
        match e {
            FemError::NotConverged {
                iterations,
                change,
                residual,
                nodes,
            } => {
                self.records.push(AttemptRecord {
                    kind,
                    iterations,
                    converged: false,
                });
                self.spent += iterations;
                // The smallest residual any attempt reached (NaN where none was measured).
                let best = match self.last_error {
                    Some(FemError::NotConverged { residual: r, .. })
                        if r.is_finite() && !(residual < r) =>
                    {
                        r
                    }
                    _ => residual,
                };
                self.last_error = Some(FemError::NotConverged {
                    iterations: self.spent,
                    change,
                    residual: best,
                    nodes,
                });
                Ok(())
            }
            other => Err(other),
        }
    }

    fn converged(self, s: Solution, kind: AttemptKind) -> Solution {
        converged(s, kind, self.records, self.spent, &self.cost)
    }

    fn error(self) -> FemError {
        self.last_error
            .unwrap_or(FemError::Linear("no attempt made".into()))
    }
}

/// The implicit chain of [`solve_step`].
fn solve_implicit(
    problem: &Problem,
    prev: &Previous,
    numerics: &Numerics,
    dt: f64,
    start: StepStart,
    cache: &mut PatternCache,
) -> Result<Solution, FemError> {
    let (implicit, exact, _) = attempt_settings(numerics);
    let auto = numerics.linear_solver == LinearSolver::Auto;
    let can_refine = numerics.pspg_tangent;
    let mut tally = Tally::new();
    let near_cap = Extension::near_cap(numerics);
    let mut chain: Vec<(AttemptKind, Numerics, Extension)> = Vec::with_capacity(4);
    if auto && !start.skip_ldlt {
        // The cheap attempt keeps the damping: a step that plain Newton converges in 5
        // iterations takes about 20 with the line search.
        chain.push((
            AttemptKind::Ldlt,
            Numerics {
                linear_solver: LinearSolver::Ldlt,
                picard_max_iterations: numerics.auto_ldlt_iterations,
                line_search: false,
                ..implicit
            },
            Extension {
                max_iterations: numerics.picard_max_iterations,
                contraction: numerics.auto_ldlt_contraction,
                near_converged: 0.0,
            },
        ));
    }
    if can_refine {
        chain.push((AttemptKind::ExactNewton, exact, near_cap));
    }
    chain.push((AttemptKind::Newton, implicit, near_cap));
    chain.push((
        AttemptKind::AdaptiveNewton,
        Numerics {
            adaptive_newton_weight: true,
            ..implicit
        },
        near_cap,
    ));
    for (kind, attempt, extension) in chain {
        let damped = kind != AttemptKind::ExactNewton;
        let mut nearest = None;
        let keep_nearest = damped && kind != AttemptKind::Ldlt && can_refine;
        let result = solve_attempt(
            problem,
            prev,
            &attempt,
            dt,
            Some(extension),
            cache,
            &mut tally.cost,
            None,
            keep_nearest.then_some(&mut nearest),
        );
        let result = match result {
            // An answer of the step's equations.
            Ok(s) if s.residual <= numerics.residual_tolerance => Ok(s),
            // A small update that is not a solution: refined by the exact Newton, or not an
            // answer at all.
            Ok(s) => {
                let not_a_solution = FemError::NotConverged {
                    iterations: s.iterations,
                    change: s.change,
                    residual: s.residual,
                    nodes: Vec::new(),
                };
                if can_refine {
                    exact_from(
                        problem,
                        prev,
                        &exact,
                        dt,
                        cache,
                        &mut tally.cost,
                        &s.velocity,
                        &s.pressure,
                    )
                    .map(|mut refined| {
                        refined.iterations += s.iterations;
                        refined
                    })
                    .map_err(|e| spent_more(e, s.iterations))
                } else {
                    Err(not_a_solution)
                }
            }
            // A damped attempt at its cap finished by the exact Newton from where it came
            // nearest to converging.
            Err(e @ FemError::NotConverged { .. }) if nearest.is_some() => {
                let from: Iterate = nearest.take().expect("checked");
                let spent = e.iterations_spent();
                match exact_from(
                    problem,
                    prev,
                    &exact,
                    dt,
                    cache,
                    &mut tally.cost,
                    &from.velocity,
                    &from.pressure,
                ) {
                    Ok(mut s) => {
                        s.iterations += spent;
                        Ok(s)
                    }
                    Err(finish) => Err(spent_more(finish, spent)),
                }
            }
            other => other,
        };
        match result {
            Ok(s) => return Ok(tally.converged(s, kind)),
            // The cheap LDLT attempt of `Auto` breaking down is no reason to stop.
            Err(e @ (FemError::Linear(_) | FemError::NonFinite { .. }))
                if kind == AttemptKind::Ldlt =>
            {
                tracing::debug!("LDLT attempt: {e}");
            }
            Err(e) => tally.failed(kind, e)?,
        }
    }
    // The continuation's stages are the exact attempt's, so not without it.
    if can_refine {
        match super::continuation::solve_continuation(
            problem,
            prev,
            &exact,
            dt,
            cache,
            &mut tally.cost,
        ) {
            Ok(s) => return Ok(tally.converged(s, AttemptKind::Continuation)),
            // A breakdown of the continuation's LU is a failure of the chain as any other.
            Err(FemError::Linear(_) | FemError::NonFinite { .. }) => {}
            Err(e) => tally.failed(AttemptKind::Continuation, e)?,
        }
    }
    Err(tally.error())
}

/// `e` with `more` iterations added to those it spent (a refinement's failure counts the
/// damped attempt's iterations before it).
fn spent_more(e: FemError, more: u32) -> FemError {
    match e {
        FemError::NotConverged {
            iterations,
            change,
            residual,
            nodes,
        } => FemError::NotConverged {
            iterations: iterations + more,
            change,
            residual,
            nodes,
        },
        other => other,
    }
}

/// The lagged last resort of [`solve_step`]: (3) Newton with the yield stress lagged and the
/// adaptive weight, then (4) lagged plain Picard with `picard_fallback_factor` times the cap.
fn solve_lagged(
    problem: &Problem,
    prev: &Previous,
    numerics: &Numerics,
    dt: f64,
    cache: &mut PatternCache,
) -> Result<Solution, FemError> {
    let (_, _, lagged) = attempt_settings(numerics);
    let mut tally = Tally::new();
    let newton = Numerics {
        adaptive_newton_weight: true,
        ..lagged
    };
    let picard = Numerics {
        picard_before_newton: u32::MAX,
        picard_max_iterations: numerics
            .picard_max_iterations
            .saturating_mul(numerics.picard_fallback_factor),
        ..lagged
    };
    for (kind, attempt, extension) in [
        (
            AttemptKind::Lagged,
            newton,
            Some(Extension::near_cap(numerics)),
        ),
        (AttemptKind::LaggedPicard, picard, None),
    ] {
        let mut result = solve_attempt(
            problem,
            prev,
            &attempt,
            dt,
            extension,
            cache,
            &mut tally.cost,
            None,
            None,
        );
        if attempt.linear_solver == LinearSolver::Ldlt
            && matches!(
                result,
                Err(FemError::Linear(_) | FemError::NonFinite { .. })
            )
        {
            let on_lu = Numerics {
                linear_solver: LinearSolver::Lu,
                ..attempt
            };
            result = solve_attempt(
                problem,
                prev,
                &on_lu,
                dt,
                extension,
                cache,
                &mut tally.cost,
                None,
                None,
            );
        }
        match result {
            Ok(s) => {
                let mut s = tally.converged(s, kind);
                s.fallback = 1;
                return Ok(s);
            }
            Err(e) => tally.failed(kind, e)?,
        }
    }
    Err(tally.error())
}

/// The exact-tangent Newton (`exact`, within [`REFINEMENT_ITERATIONS`]) from the iterate
/// (`velocity`, `pressure`) of a damped attempt (the refinement of its answer).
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

impl Extension {
    /// A Newton attempt within a decade of the tolerance at its cap is worth as many
    /// iterations again rather than the next attempt from scratch.
    pub(super) fn near_cap(numerics: &Numerics) -> Self {
        Extension {
            max_iterations: numerics.picard_max_iterations.saturating_mul(2),
            contraction: 0.0,
            near_converged: 10.0 * numerics.picard_tolerance,
        }
    }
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
    let parts: Vec<String> = ANSWER_NAMES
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

#[cfg(test)]
mod tests {
    use super::{skips_ldlt_next, AttemptKind, AttemptRecord, NEAR_REST_ITERATIONS};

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
}
