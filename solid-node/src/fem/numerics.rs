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
    Primal,
    /// The stress-velocity (primal-dual) Newton of Rudi, Shih and Stadler (G-cubed 2020):
    /// a normalised yield stress S per element (S = psi(gamma_dot) n at a solution, |S| <= 1)
    /// is carried between the iterations of an attempt and takes the place of psi n in the
    /// tangent (symmetrised), see `fem/stress.rs`. The implicit attempts only; the lagged
    /// ones keep the primal tangent. The default: near rest its exact attempt converges
    /// where the primal one's line search stalls (the recorded A2.1 step at t = 135.5 s:
    /// 12 iterations to a scaled residual of 1.8e-9, where no primal attempt, continuation or
    /// sub-step reaches 1e-6), and the B2a.3 impact step converges in 43 iterations against
    /// 143 (`docs/nonlinear-solver.md`).
    #[default]
    StressVelocity,
}

/// The numerical settings of the solid's step: the `[solid.numerics]` keys of a case, each
/// with its default (`#[serde(default)]`: a missing key takes the value of
/// [`Numerics::default`]), and, not keys, the settings by which `fem::solve_step` makes
/// each attempt of its chain out of them (`#[serde(skip)]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Numerics {
    /// Bossak alpha, in [-1/3, 0] (-0.3, the default, damps the high frequencies; 0 is the
    /// trapezoidal Newmark).
    pub bossak_alpha: f64,
    /// The relative change of velocity and effective pressure between iterations below which
    /// an update is small \[1\] (default 1e-4): with the residual test
    /// ([`Numerics::residual_tolerance`]) the convergence of a step.
    pub picard_tolerance: f64,
    /// Iteration cap of an attempt (default 60); a Newton attempt within a decade of the
    /// tolerance at its cap may take as many again.
    pub picard_max_iterations: u32,
    /// The scaled residual of the step's own discrete equations (the yield stress from the
    /// answer's p'_s, the step's loads and mesh) at or below which an answer whose update is
    /// small is a solution of the step \[1 in the solver's scaling\]: each row's residual
    /// times the system's diagonal scaling (velocity rows by 1/sqrt(K_ii), pressure rows by
    /// sqrt(K_ii)/h, K the secant matrix at the answer), summed in quadrature
    /// (`fem/assembly.rs`, `scaled_residual`). Every attempt's answer is checked against it;
    /// one that fails is refined by the exact Newton, or is no answer. The exact Newton ends
    /// sliding steps at 1e-8 to 1e-11, where the damped attempts' answers stopped on their
    /// update alone at 7e-5 to 3.7e-4; at 1e-6 every recorded hard step is answered (test
    /// `recorded_steps`), but coupled A2.1 fails at t = 35.6 s, a creep step where no
    /// attempt gets below 1.4e-4 (`docs/nonlinear-solver.md`). Default 1e-3, provisional:
    /// the tightest value at which the coupled cases were seen to run, until the measure or
    /// its value near rest is decided.
    pub residual_tolerance: f64,
    /// Velocity below which changes are measured absolutely [m/s] (default 1e-3): the
    /// velocity change is divided by max(rms velocity, this), so a body creeping slower than
    /// it has a small update once its changes are below `picard_tolerance` times it. Near rest
    /// after a slide (rms speed 2e-5 m/s) a relative test could not be met (the iteration
    /// moves by about 1e-7 m/s an iteration).
    pub velocity_floor: f64,
    /// The linear solver (default `"auto"`, [`LinearSolver`]).
    pub linear_solver: LinearSolver,
    /// The tangent of the implicit Newton attempts (default `"stress_velocity"`,
    /// [`NewtonLinearisation`]); both solve the same equations to the same tests.
    pub newton_linearisation: NewtonLinearisation,
    /// Reuse the LU factorisation over the iterations of an attempt (default true): each
    /// iteration solves its own matrix by GMRES preconditioned with the last LU, and
    /// factorises anew only when GMRES needs more than
    /// [`KRYLOV_REFACTOR`](crate::fem::KRYLOV_REFACTOR) iterations or fails. The numeric LU
    /// costs 14-16 times one solve with its factors (18 ms against 1.3 ms at 3,400
    /// triangles). false: a fresh LU every iteration.
    pub reuse_factorisation: bool,
    /// A step that neither the implicit chain nor implicit sub-steps (down to dt /
    /// 2^`max_step_halvings`) converge takes the yield stress lagged to the start of the step:
    /// an answer of other equations, counted in `fallbacks`. false by default: such a step
    /// ends the run with an error that names it, its residual and its probe file.
    pub lagged_fallback: bool,
    /// How many times a step that the implicit chain does not converge is halved (default 4:
    /// sub-steps down to dt / 16).
    pub max_step_halvings: u32,
    /// Alpha-shape factor of the boundary (default 1.4): a triangle belongs to the body when
    /// its circumradius is below this times the initial mean edge length.
    pub alpha_shape: f64,
    /// Remesh when an element's quality (1 equilateral, 0 flat) falls below this (default
    /// 0.2) and below its quality when it was meshed.
    pub remesh_quality: f64,
    /// Let faer factorise with rayon threads (default false: on the 2-core machine shared by
    /// four processes a sequential LU was 2.4 times faster per iteration). Process-wide.
    pub parallel_lu: bool,
    /// Restore the body's area after each step that moved it (default true; the raw loss is
    /// reported as `area_corrected`).
    pub area_correction: bool,

    // The attempt settings: not keys; `fem::solve_step` sets them for each attempt.
    /// Pressure below which changes are measured absolutely \[Pa\].
    #[serde(skip)]
    pub pressure_floor: f64,
    /// The yield stress p'_s tan(phi') from the effective pressure at the start of the step
    /// instead of the current iterate (the lagged attempts).
    #[serde(skip)]
    pub lag_yield_pressure: bool,
    /// Plain Picard iterations before Newton (u32::MAX: Picard only, the lagged Picard).
    #[serde(skip)]
    pub picard_before_newton: u32,
    /// Weight of the strain-rate derivative in the Newton tangent (1: full Newton).
    #[serde(skip)]
    pub newton_weight: f64,
    /// The lagged Picard attempt may take this many times `picard_max_iterations`.
    #[serde(skip)]
    pub picard_fallback_factor: u32,
    /// Iterations of the cheap LDLT attempt of [`LinearSolver::Auto`] before the LU ones.
    #[serde(skip)]
    pub auto_ldlt_iterations: u32,
    /// The LDLT attempt goes on past `auto_ldlt_iterations` (up to `picard_max_iterations`)
    /// while each iteration shrinks the change by at least this factor.
    #[serde(skip)]
    pub auto_ldlt_contraction: f64,
    /// Each time the change grows, multiply the Newton weight by 0.8 (down to half of
    /// `newton_weight`); restore it once the change is below 0.01 (attempt (2)): full Newton
    /// diverges on a flowing body where many elements sit at m gamma_dot ~ 1.
    #[serde(skip)]
    pub adaptive_newton_weight: bool,
    /// End a Picard attempt whose recent convergence rate, extrapolated to its cap, cannot
    /// reach the tolerance (see [`FORECAST_WINDOW`]); off at the last halving.
    #[serde(skip)]
    pub convergence_forecast: bool,
    /// The lagged Newton attempt takes its step length by backtracking on the residual (1,
    /// 1/2, ... 1/16, Armijo), a damped continuation where no step decreases it; false (the
    /// cheap LDLT attempt): the damping (halve the update when the change grows).
    #[serde(skip)]
    pub line_search: bool,
    /// The tangent includes the dependence of the PSPG time scale tau on mu (the exact
    /// Jacobian, non-symmetric, on LU): the exact attempt (1e), globalised by backtracking on
    /// the scaled residual (1, 1/2, ... [`EXACT_MIN_STEP_LENGTH`]); no decrease down to it
    /// ends the attempt.
    #[serde(skip)]
    pub pspg_tangent: bool,
}

/// The iteration cap of the exact refinement of a damped answer: from near the solution it
/// converges in 1-2 iterations (8 at most on the recorded A2.1 slide steps).
pub const REFINEMENT_ITERATIONS: u32 = 12;

/// The shortest step of [`Numerics::line_search`] on the lagged attempt.
pub const MIN_STEP_LENGTH: f64 = 1.0 / 16.0;

/// The shortest step of the exact attempt's line search; an iteration with no decrease down
/// to it ends the attempt. On the recorded A2.1 sliding steps the accepted steps go down to
/// 1/8; at 1/16 without the end rule (a short step taken whether it decreased or not) four of
/// eight hard steps cycled.
pub const EXACT_MIN_STEP_LENGTH: f64 = 1.0 / 64.0;

/// Iterations over which the convergence rate of [`Numerics::convergence_forecast`] is
/// measured (and twice this before it is first applied).
pub const FORECAST_WINDOW: usize = 10;

impl Default for Numerics {
    fn default() -> Self {
        Numerics {
            bossak_alpha: -0.3,
            picard_tolerance: 1e-4,
            picard_max_iterations: 60,
            residual_tolerance: 1e-3,
            velocity_floor: 1e-3,
            linear_solver: LinearSolver::Auto,
            newton_linearisation: NewtonLinearisation::StressVelocity,
            reuse_factorisation: true,
            lagged_fallback: false,
            max_step_halvings: 4,
            alpha_shape: 1.4,
            remesh_quality: 0.2,
            parallel_lu: false,
            area_correction: true,
            pressure_floor: 1.0,
            lag_yield_pressure: false,
            picard_before_newton: 0,
            newton_weight: 1.0,
            picard_fallback_factor: 5,
            auto_ldlt_iterations: 4,
            auto_ldlt_contraction: 0.7,
            adaptive_newton_weight: false,
            convergence_forecast: true,
            line_search: true,
            pspg_tangent: true,
        }
    }
}
