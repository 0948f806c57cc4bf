//! The numerical settings of the step: the linear solver and the nonlinear iteration's
//! options, tolerances and caps.

/// The direct solver of the monolithic system.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LinearSolver {
    /// First a few iterations of [`LinearSolver::Ldlt`] (cheap, and enough for a body far
    /// from yield, which converges in one or two), then, if they have not converged,
    /// [`LinearSolver::Lu`] with the non-symmetric Newton tangents. Default: a resting body costs
    /// what LDLT costs (Case B: 65 ms a step, against 305 ms with LU), a body near yield or
    /// failing what LU costs.
    #[default]
    Auto,
    /// Sparse LU with partial pivoting of the full system, with the Newton tangent including
    /// the derivative of mu_app with respect to p'_s through the yield stress (and, in the
    /// exact attempt, that of the PSPG time scale, [`Numerics::pspg_tangent`]). Near yield,
    /// where the pressure-dependent yield stress couples velocity and pressure strongly,
    /// only that tangent converges in tens of iterations (a seepage-loaded Case A step: 26
    /// iterations, against 272 and a fallback with LDLT).
    Lu,
    /// Sparse LDL^T without pivoting on the symmetric quasi-definite system (velocity block
    /// positive definite, pressure block negative definite). The two non-symmetric terms are
    /// treated so that the matrix is symmetric: the PSPG inertia term goes to the right-hand
    /// side with the current iterate (same converged solution), and the Newton derivative of
    /// mu_app with respect to p'_s is left out (a partial Newton). Falls back to LU if the
    /// factorisation breaks down. Per iteration 2 (Case A) to 4 (Case B) times faster than
    /// LU; near yield the partial Newton converges slowly.
    Ldlt,
}

/// How Newton's method linearises the regularised yield stress (`numerics.newton_linearisation`).
/// Both solve the same discrete equations to the same tolerance: only the tangent, and so
/// the path of the iterates, differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NewtonLinearisation {
    /// The derivative of the residual in (u_s, p'_s): the yield part of the tangent is
    /// tau_0 [2 phi I + (psi' - phi) n (x) n], n = 2 eps / gamma_dot, from the iterate.
    #[default]
    Primal,
    /// The stress-velocity (primal-dual) Newton of Rudi, Shih and Stadler (G-cubed 2020):
    /// a normalised yield stress S per element (S = psi(gamma_dot) n at a solution, |S| <= 1)
    /// is carried between the iterations of an attempt and takes the place of psi n in the
    /// tangent (symmetrised), see `fem/stress.rs`. The implicit attempts only; the lagged
    /// ones keep the primal tangent.
    StressVelocity,
}

/// Numerical settings of the step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Numerics {
    /// Bossak alpha (<= 0; -0.3 damps the high frequencies, 0 is the trapezoidal Newmark).
    pub bossak_alpha: f64,
    /// Relative change of velocity and effective pressure between Picard iterations below
    /// which the iteration has converged \[1\].
    pub picard_tolerance: f64,
    /// Iteration cap; reaching it without convergence is a failure.
    pub picard_max_iterations: u32,
    /// Velocity below which changes are measured absolutely [m/s]: the velocity change is
    /// divided by max(rms velocity, this), so a body creeping slower than it converges once
    /// its changes are below `picard_tolerance` times it (1e-7 m/s rms by default, 1e-8 m in a
    /// step). 1e-3 by default: near rest after a slide (rms speed 2e-5 m/s, the creep of the
    /// regularised law) the implicit Newton iteration moves by about 1e-7 m/s an iteration and
    /// could not reach 1e-4 of the creep speed itself (the old floor, 1e-6); every implicit
    /// attempt then failed and the lagged fallback took over, slower (1-5 s a step against
    /// 0.01-0.05 s) and less exact (a surface node sliding at 9 mm/s on the recorded
    /// t = 135.5 s step, where the implicit solution is at rest).
    pub velocity_floor: f64,
    /// Pressure below which changes are measured absolutely \[Pa\].
    pub pressure_floor: f64,
    /// Take the yield stress p'_s tan(phi') from the effective pressure at the start of the
    /// step instead of the current iterate, from the first attempt on (false: only when the
    /// fully implicit iteration fails, see [`crate::fem::solve_step`]). Lagging from the start lets a
    /// slope that should stand creep at its surface in the first steps (the rest-state
    /// pressure is not the Stokes pressure), so it is off by default.
    pub lag_yield_pressure: bool,
    /// Plain Picard iterations before switching to Newton on the viscous term
    /// (u32::MAX: Picard only).
    pub picard_before_newton: u32,
    /// Weight of the strain-rate derivative in the Newton tangent (1: full Newton, 0:
    /// Picard). Full Newton overshoots where the regularised law saturates (m gamma_dot ~ 1,
    /// tangent nearly mu_s); a weight below 1 sits between Picard and Newton.
    pub newton_weight: f64,
    pub linear_solver: LinearSolver,
    /// The Picard fallback may take this many times `picard_max_iterations`.
    pub picard_fallback_factor: u32,
    /// Iterations of the LDLT attempt of [`LinearSolver::Auto`] before it hands over to LU.
    pub auto_ldlt_iterations: u32,
    /// The LDLT attempt of [`LinearSolver::Auto`] goes on past `auto_ldlt_iterations` (up
    /// to `picard_max_iterations`) while each iteration shrinks the change by at least this
    /// factor: a lagged (symmetric) problem converges there at a twelfth of LU's price per
    /// iteration, instead of being restarted from scratch on LU.
    pub auto_ldlt_contraction: f64,
    /// After a step whose implicit iteration failed and whose lagged one converged, this many
    /// steps put the lagged attempt first (0: always implicit first); doubled while the
    /// implicit retries keep failing (`Body`'s countdown). 0 by default since the line
    /// search: the lagged attempt then converges steps that used to halve, and taken first
    /// it kept the A2.1 slope creeping after the slide (kinetic energy up to 7.5e-4 J/m at
    /// t = 185 s, steady at 197.9 s instead of 166.0 s; implicit first it comes to rest
    /// at 8e-7 J/m as before).
    pub lagged_steps_after_failure: u32,
    /// Each time the change grows, multiply the Newton weight by 0.8 (down to half of
    /// `newton_weight`); restore it once the change is below 0.01. Full Newton diverges on a
    /// flowing body where many elements sit at m gamma_dot ~ 1; the reduced weight converges
    /// there (in 25-60 iterations on recorded A2.1 steps where the plain one diverged), but
    /// slows the near-yield creep step of A1 from 30 iterations to a failure. So
    /// [`crate::fem::solve_step`] sets it only on the attempts after the plain implicit one.
    pub adaptive_newton_weight: bool,
    /// A Newton attempt whose change has not reached a new low in this many iterations
    /// (after its first [`STAGNATION_WARMUP`]) ends as not converged, and the next attempt
    /// starts (0: only the cap ends it). On recorded failing A2.1 steps the plain Newton
    /// attempt sits at a change near 1 for its whole cap; 8 ends it after about 11
    /// iterations (t = 57.0 s: 98 iterations in all become 49, same solution); the zig-zag
    /// of a damped tail makes a new low every second iteration, so it is not cut.
    /// 0 by default: with the exact attempt's line search the attempts it cut are mostly
    /// ones that converge late (the partial Newton's damped walk: 45 iterations moving away,
    /// then full steps to convergence), and with 8 those steps fell back to the lagged yield
    /// stress. Coupled A2.1: 9 fallbacks against 73 and the solid's work 152 s against 164
    /// s; B2a.1: 13 against 39, no halving against 1; B2a.3: 20 against 41, for 1.3 times
    /// the wall time (`docs/nonlinear-solver.md`).
    pub stagnation_window: u32,
    /// Reuse the LU factorisation over the iterations of an attempt: each iteration solves
    /// its own matrix by GMRES preconditioned with the last LU, and factorises anew only
    /// when GMRES needs more than [`KRYLOV_REFACTOR`](crate::fem::KRYLOV_REFACTOR) iterations or fails (see
    /// `solve_reusing`). The LU's numeric factorisation costs 14-16 times one solve with
    /// its factors (18 ms against 1.3 ms at 3,400 triangles, 63 ms against 4 ms at 8,000),
    /// and GMRES needs about 5 of them on a typical step. The LDLT is always factorised
    /// anew: there GMRES costs about what it saves. false: a fresh LU every iteration (the
    /// exact solve of each iteration's linear system).
    pub reuse_factorisation: bool,
    /// End an attempt whose recent convergence rate, extrapolated to its cap, cannot reach
    /// the tolerance (see [`FORECAST_WINDOW`]).
    pub convergence_forecast: bool,
    /// Newton iterations of the lagged attempts (not the cheap first attempt of
    /// [`LinearSolver::Auto`], which keeps the damping) take their step length along the Newton
    /// direction by backtracking on the scaled residual norm: 1, 1/2, ... down to 1/16, the
    /// first that decreases it (Armijo, 1e-4), else 1/16. This replaces the damping
    /// triggered by a growing change.
    ///
    /// The Newton direction is not always a descent direction of this residual, because the
    /// tangent leaves out the dependence of the PSPG time scale on mu. Where it is not, the
    /// 1/16 steps act as a damped continuation until the iteration reaches Newton's basin.
    /// On the recorded A2.1 step at t = 135.5 s this takes 20 short steps, then 3 full ones.
    /// Those attempts are exempt from the stagnation window.
    ///
    /// The implicit attempts keep the damping: with the line search they converged less
    /// often on recorded steps.
    pub line_search: bool,
    /// Newton's tangent includes the dependence of the PSPG time scale tau on mu (non-
    /// symmetric, so only on LU). With it Newton converges quadratically in sliding material:
    /// on recorded A2.1 steps of the slide it takes 3 iterations where the tangent without
    /// it took 9-24, converging linearly by a factor 0.6-0.75 an iteration. Near rest and
    /// near yield its basin is small (the regularised law's derivative is huge at small
    /// strain rates), so `solve_step` makes it an attempt of its own, first after the cheap
    /// LDLT one, globalised by [`Numerics::exact_line_search`]; the attempts after it leave
    /// the term out. false: no such attempt.
    pub pspg_tangent: bool,
    /// The exact-tangent attempt chooses each update's length by backtracking on the scaled
    /// residual with the yield stress of the current iterate (1, 1/2, ... down to
    /// [`EXACT_MIN_STEP_LENGTH`], Armijo): with the exact Jacobian the Newton direction is a
    /// descent direction of it, so a short enough step decreases it. No decrease down to
    /// the shortest step ends the attempt (the iterate is outside the region where the
    /// linearisation holds: near rest), and the partial-tangent attempt takes over. Held to
    /// the stagnation window. On by default: the seven recorded hard steps of `tests/data`
    /// converge implicitly, four of which fell back to the lagged yield stress without it
    /// (`docs/nonlinear-solver.md`). false: the attempt ends as soon as its change grows.
    pub exact_line_search: bool,
    /// The tangent of the implicit Newton attempts ([`NewtonLinearisation`]).
    pub newton_linearisation: NewtonLinearisation,
    /// A step whose implicit attempts all fail is solved by continuation in the residual
    /// (`fem/continuation.rs`) before the lagged yield stress is tried: stages
    /// R(x) = (1 - lambda) R(x_0) from the start of the step x_0 to lambda = 1, the step's
    /// own equations, each by the exact-tangent Newton (so only with
    /// [`Numerics::pspg_tangent`]). Its solution is implicit (not a fallback). Off by
    /// default: it converges the B2a.3 impact step, but not the creep and slide steps that
    /// fell back while the stagnation window was 8, where its failed stages cost (a coupled
    /// B2a.1 then: solid work 783 s against 438 s, 57 fallbacks against 39); with the window
    /// off, B2a.1 with it: 2 fallbacks against 13, solid work 415 s against 323 s
    /// (`docs/nonlinear-solver.md`).
    pub residual_continuation: bool,
    /// The answer of a damped partial-tangent attempt ((1), (2)) is refined by the
    /// exact-tangent Newton from it (at most [`REFINEMENT_ITERATIONS`]; only with
    /// [`Numerics::pspg_tangent`]): those attempts stop when their update is below the
    /// tolerance, which with a damped, inexact tangent can leave a residual a hundred to a
    /// thousand times the exact attempt's (recorded A2.1 slide steps: 3.7e-4 against 1e-6 to
    /// 1e-9, speeds 5-20 % off). Where the refinement converges the answer solves the
    /// step's equations as the exact attempt's does; where it does not, the damped answer
    /// is kept, as without it, and counted (`unrefined`). A damped attempt that reaches its
    /// cap is finished the same way from its iterate of smallest update; if that converges
    /// it is the step's (implicit) answer (recorded A2.1 slide steps: 19 of 19 implicit,
    /// where 6 fell back to the lagged yield stress without it).
    pub exact_refinement: bool,
}

/// The iteration cap of the exact refinement ([`Numerics::exact_refinement`]): from a damped
/// answer near the solution it converges in 1-2 iterations (8 at most on the recorded A2.1
/// slide steps).
pub const REFINEMENT_ITERATIONS: u32 = 12;

/// The shortest step of [`Numerics::line_search`] on the lagged attempt.
pub const MIN_STEP_LENGTH: f64 = 1.0 / 16.0;

/// The shortest step of the exact attempt's line search ([`Numerics::exact_line_search`]);
/// an iteration with no decrease down to it ends the attempt. On the recorded A2.1 sliding
/// steps the accepted steps go down to 1/8; at 1/16 without the end rule (a short step
/// taken whether it decreased or not) four of eight hard steps cycled.
pub const EXACT_MIN_STEP_LENGTH: f64 = 1.0 / 64.0;

/// Iterations at the start of an attempt that [`Numerics::stagnation_window`] ignores.
pub const STAGNATION_WARMUP: u32 = 2;

/// Iterations over which the convergence rate of [`Numerics::convergence_forecast`] is
/// measured (and twice this before it is first applied).
pub const FORECAST_WINDOW: usize = 10;

impl Default for Numerics {
    fn default() -> Self {
        Numerics {
            bossak_alpha: -0.3,
            picard_tolerance: 1e-4,
            picard_max_iterations: 60,
            velocity_floor: 1e-3,
            pressure_floor: 1.0,
            picard_before_newton: 0,
            picard_fallback_factor: 5,
            auto_ldlt_iterations: 4,
            auto_ldlt_contraction: 0.7,
            lagged_steps_after_failure: 0,
            adaptive_newton_weight: false,
            stagnation_window: 0,
            convergence_forecast: true,
            line_search: true,
            reuse_factorisation: true,
            pspg_tangent: true,
            exact_line_search: true,
            newton_weight: 1.0,
            linear_solver: LinearSolver::Auto,
            lag_yield_pressure: false,
            newton_linearisation: NewtonLinearisation::Primal,
            residual_continuation: false,
            exact_refinement: false,
        }
    }
}
