//! The implicit FEM step of the viscoplastic body (docs/MODEL.md section 2): monolithic P1-P1
//! (u_s, p'_s) with PSPG pressure stabilisation, Bossak time integration and Picard iterations
//! on the apparent viscosity, solved by faer's sparse LDL^T (symmetric quasi-definite form)
//! or sparse LU.

use crate::rheology::{shear_rate, Rheology};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LdltRef, SymbolicCholesky,
    SymmetricOrdering,
};
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{Pair, SparseColMat, SymbolicSparseColMat};
use faer::Mat;
use rayon::prelude::*;
use std::time::Instant;

/// Why a FEM step failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FemError {
    #[error("Picard iterations did not converge in {iterations} iterations (last relative change {change:.3e}); worst nodes {nodes:?}")]
    NotConverged {
        iterations: u32,
        change: f64,
        nodes: Vec<usize>,
    },
    #[error("non-finite value in the solution at nodes {nodes:?}")]
    NonFinite { nodes: Vec<usize> },
    #[error("degenerate or inverted element {0}")]
    BadElement(usize),
    #[error("linear solver: {0}")]
    Linear(String),
}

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

/// Numerical settings of the step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Numerics {
    /// Bossak alpha (<= 0; -0.3 damps the high frequencies, 0 is the trapezoidal Newmark).
    pub bossak_alpha: f64,
    /// Relative change of velocity and effective pressure between Picard iterations below
    /// which the iteration has converged [1].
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
    /// Pressure below which changes are measured absolutely [Pa].
    pub pressure_floor: f64,
    /// Take the yield stress p'_s tan(phi') from the effective pressure at the start of the
    /// step instead of the current iterate, from the first attempt on (false: only when the
    /// fully implicit iteration fails, see [`solve_step`]). Lagging from the start lets a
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
    /// [`solve_step`] sets it only on the attempts after the plain implicit one.
    pub adaptive_newton_weight: bool,
    /// A Newton attempt whose change has not reached a new low in this many iterations
    /// (after its first [`STAGNATION_WARMUP`]) ends as not converged, and the next attempt
    /// starts (0: only the cap ends it). On recorded failing A2.1 steps the plain Newton
    /// attempt sits at a change near 1 for its whole cap; 8 ends it after about 11
    /// iterations (t = 57.0 s: 98 iterations in all become 49, same solution); the zig-zag
    /// of a damped tail makes a new low every second iteration, so it is not cut.
    pub stagnation_window: u32,
    /// Reuse the LU factorisation over the iterations of an attempt: each iteration solves
    /// its own matrix by GMRES preconditioned with the last LU, and factorises anew only
    /// when GMRES needs more than [`KRYLOV_REFACTOR`] iterations or fails (see
    /// [`solve_reusing`]). The LU's numeric factorisation costs 14-16 times one solve with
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
    /// strain rates), so [`solve_step`] makes it an attempt of its own, first after the
    /// cheap LDLT one, that ends as soon as its change grows; the attempts after it leave
    /// the term out. false: no such attempt.
    pub pspg_tangent: bool,
    /// The exact-tangent attempt takes the line search of the lagged attempts (on the
    /// residual with the yield stress of the current iterate; with the exact Jacobian the
    /// Newton direction is a descent direction of it) instead of ending when its change
    /// grows, and is held to the stagnation window. Off by default. On 308 recorded A2.1
    /// steps: 17 % fewer iterations in all and half the lagged fallbacks (4 of 8 hard steps
    /// converge implicitly in it, e.g. t = 80.5 s in 19 iterations against 90 and the lagged
    /// fallback), but the other hard steps cycle at the shortest step and cost 10-25 more
    /// iterations. On 50 recorded steps of the B2a.1 slide (t = 20-30 s): 1,226 iterations
    /// against 1,574, 7 lagged fallbacks against 11, 51 s against 70 s.
    pub exact_line_search: bool,
}

/// The shortest step of [`Numerics::line_search`].
pub const MIN_STEP_LENGTH: f64 = 1.0 / 16.0;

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
            stagnation_window: 8,
            convergence_forecast: true,
            line_search: true,
            reuse_factorisation: true,
            pspg_tangent: true,
            exact_line_search: false,
            newton_weight: 1.0,
            linear_solver: LinearSolver::Auto,
            lag_yield_pressure: false,
        }
    }
}

/// The discrete problem of one step (geometry and loads frozen at the start of the step).
pub struct Problem<'a> {
    pub nodes: &'a [[f64; 2]],
    pub triangles: &'a [[usize; 3]],
    /// Velocity components held at zero (bottom: both; an obstacle face: its normal).
    pub fixed: &'a [[bool; 2]],
    /// Nodes where p'_s = 0 (the free surface).
    pub pressure_fixed: &'a [bool],
    /// Bulk density rho_s [kg/m3].
    pub density: f64,
    pub rheology: Rheology,
    /// Body force per unit volume at the nodes [N/m3] (gravity and drag).
    pub nodal_force: &'a [[f64; 2]],
    /// Body force per unit volume constant per element [N/m3] (the pore-pressure gradient term).
    pub element_force: &'a [[f64; 2]],
}

/// The state at the start of the step.
pub struct Previous<'a> {
    pub velocity: &'a [[f64; 2]],
    pub acceleration: &'a [[f64; 2]],
    /// Effective pressure: the Picard iteration starts from it [Pa].
    pub pressure: &'a [f64],
}

/// The solution of one step.
#[derive(Debug, Clone, Default)]
pub struct Solution {
    pub velocity: Vec<[f64; 2]>,
    pub acceleration: Vec<[f64; 2]>,
    pub pressure: Vec<f64>,
    /// Apparent viscosity per element [Pa s].
    pub viscosity: Vec<f64>,
    /// Equivalent shear rate per element [1/s].
    pub shear_rate: Vec<f64>,
    pub iterations: u32,
    /// Which attempt converged (see [`solve_step`]): 0 implicit Newton, 1 lagged yield
    /// pressure, 2 lagged Picard.
    pub fallback: u32,
    /// Last relative change of the Picard iteration.
    pub change: f64,
    /// Time in assembly and in the linear solves, over all the attempts of the step [s].
    pub assembly_seconds: f64,
    pub solve_seconds: f64,
    /// The attempts of the step in order: what each was, its iterations, whether it
    /// converged (the last one did, in a solution).
    pub attempts: Vec<AttemptRecord>,
    /// GMRES iterations with a reused factorisation, and numeric factorisations, over all
    /// the attempts (see [`Numerics::reuse_factorisation`]).
    pub krylov_iterations: u32,
    pub factorisations: u32,
}

/// The work of a step's attempts, all of them (the converged one and those before it).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Cost {
    assembly_seconds: f64,
    solve_seconds: f64,
    krylov_iterations: u32,
    factorisations: u32,
}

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
}

/// The number of [`AttemptKind`]s.
pub const ATTEMPT_KINDS: usize = 6;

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

/// Element geometry: area and the gradients of the three linear shape functions.
#[derive(Debug, Clone, Copy)]
pub struct Element {
    pub area: f64,
    pub grad: [[f64; 2]; 3],
}

pub fn element(nodes: &[[f64; 2]], tri: [usize; 3]) -> Option<Element> {
    let [a, b, c] = tri.map(|i| nodes[i]);
    let two_area = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
    if !(two_area > 0.0) {
        return None;
    }
    let p = [a, b, c];
    let mut grad = [[0.0; 2]; 3];
    for i in 0..3 {
        let (j, k) = (p[(i + 1) % 3], p[(i + 2) % 3]);
        grad[i] = [(j[1] - k[1]) / two_area, (k[0] - j[0]) / two_area];
    }
    Some(Element {
        area: 0.5 * two_area,
        grad,
    })
}

/// Strain rate (eps_xx, eps_zz, eps_xz) of a P1 velocity field on one element [1/s].
pub fn strain_rate(el: &Element, tri: [usize; 3], velocity: &[[f64; 2]]) -> [f64; 3] {
    let mut g = [[0.0; 2]; 2]; // g[a][b] = d u_a / d x_b
    for k in 0..3 {
        let u = velocity[tri[k]];
        for a in 0..2 {
            for b in 0..2 {
                g[a][b] += u[a] * el.grad[k][b];
            }
        }
    }
    [g[0][0], g[1][1], 0.5 * (g[0][1] + g[1][0])]
}

/// Element apparent viscosities and shear rates from a velocity and pressure iterate.
pub fn element_viscosities(
    problem: &Problem,
    elements: &[Element],
    velocity: &[[f64; 2]],
    pressure: &[f64],
) -> (Vec<f64>, Vec<f64>) {
    elements
        .par_iter()
        .zip(problem.triangles.par_iter())
        .map(|(el, &tri)| {
            let [exx, ezz, exz] = strain_rate(el, tri, velocity);
            let gd = shear_rate(exx, ezz, exz);
            let p_mean = (pressure[tri[0]] + pressure[tri[1]] + pressure[tri[2]]) / 3.0;
            (problem.rheology.apparent_viscosity(p_mean, gd), gd)
        })
        .unzip()
}

/// Index of the unknowns: 3 per node (u_x, u_z, p'_s).
fn dof(node: usize, comp: usize) -> usize {
    3 * node + comp
}

/// The sparsity pattern of the monolithic matrix on a mesh and its symbolic LU, reused by
/// every Picard iteration of a step (the pattern depends on the mesh only).
struct Pattern {
    symbolic: SymbolicSparseColMat<usize>,
    /// Where each entry of the assembly (the 81 of every element in turn, then one diagonal
    /// entry per unknown) goes in the matrix's values: assembly adds into them directly.
    slots: Vec<usize>,
    lu: Option<SymbolicLu<usize>>,
    cholesky: Option<SymbolicCholesky<usize>>,
}

/// The last pattern built, with the mesh it was built for. Not part of the physical state:
/// it compares equal to any other cache and clones cheaply.
#[derive(Clone, Default)]
pub struct PatternCache([Option<std::sync::Arc<PatternEntry>>; 2]);

/// A pattern with the mesh (triangles, node count) it belongs to.
pub struct PatternEntry {
    triangles: Vec<[usize; 3]>,
    n_nodes: usize,
    solver: LinearSolver,
    pattern: Pattern,
}

impl PartialEq for PatternCache {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for PatternCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "PatternCache({})",
            if self.0.iter().any(Option::is_some) {
                "built"
            } else {
                "empty"
            }
        )
    }
}

fn pattern(
    n_nodes: usize,
    triangles: &[[usize; 3]],
    solver: LinearSolver,
) -> Result<Pattern, FemError> {
    let n = 3 * n_nodes;
    let mut pairs = Vec::with_capacity(81 * triangles.len() + n);
    for tri in triangles {
        for &i in tri {
            for ci in 0..3 {
                for &j in tri {
                    for cj in 0..3 {
                        pairs.push(Pair::new(dof(i, ci), dof(j, cj)));
                    }
                }
            }
        }
    }
    for d in 0..n {
        pairs.push(Pair::new(d, d));
    }
    let (symbolic, _) = SymbolicSparseColMat::try_new_from_indices(n, n, &pairs)
        .map_err(|e| FemError::Linear(format!("{e:?}")))?;
    let slots = {
        let col_ptr = symbolic.col_ptr();
        let row_idx = symbolic.row_idx();
        pairs
            .iter()
            .map(|p| {
                let start = col_ptr[p.col];
                let rows = &row_idx[start..col_ptr[p.col + 1]];
                rows.binary_search(&p.row)
                    .map(|k| start + k)
                    .map_err(|_| FemError::Linear("entry missing from its pattern".into()))
            })
            .collect::<Result<Vec<usize>, FemError>>()?
    };
    let (lu, cholesky) = match solver {
        LinearSolver::Lu | LinearSolver::Auto => (
            Some(
                SymbolicLu::try_new(symbolic.as_ref())
                    .map_err(|e| FemError::Linear(format!("{e:?}")))?,
            ),
            None,
        ),
        LinearSolver::Ldlt => (
            None,
            Some(
                factorize_symbolic_cholesky(
                    symbolic.as_ref(),
                    faer::Side::Lower,
                    SymmetricOrdering::Amd,
                    // faer's automatic choice is the simplicial factorisation at Case A's
                    // size (5,400 unknowns); the supernodal one is twice as fast there (3.7 ms
                    // against 7.6-8.0 ms numeric, `examples/solver_probe` with SUPERNODAL=1),
                    // and is what it chooses at Case B's.
                    CholeskySymbolicParams {
                        supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
                        ..Default::default()
                    },
                )
                .map_err(|e| FemError::Linear(format!("{e:?}")))?,
            ),
        ),
    };
    Ok(Pattern {
        symbolic,
        slots,
        lu,
        cholesky,
    })
}

/// Solve one implicit step of length `dt`. Attempts, in order, until one converges:
/// 0. with [`LinearSolver::Auto`] only: `auto_ldlt_iterations` of the LDLT partial Newton,
///    more while each shrinks the change by `auto_ldlt_contraction` (a body far from yield
///    converges here in one or two, a lagged failing body in about eight);
/// 1. Newton with the yield stress from the current iterate of p'_s (fully implicit), with
///    the configured solver (LU for `Auto`);
/// 2. the same with the adaptive Newton weight ([`Numerics::adaptive_newton_weight`]);
/// 3. the same with the yield stress lagged to p'_s at the start of the step (lagged, the
///    velocity problem is that of a Bingham fluid with a given yield stress; O(dt) error in
///    tau_0, which overestimates the creep of near-yield material);
/// 4. lagged plain Picard (globally convergent, slow) with `picard_fallback_factor` times
///    the cap.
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
    for (k, attempt) in attempts.iter().enumerate() {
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
        let mut result = solve_step_with(problem, prev, attempt, dt, extension, cache, &mut cost);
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
            result = solve_step_with(problem, prev, &on_lu, dt, extension, cache, &mut cost);
        }
        match result {
            Ok(mut s) => {
                records.push(AttemptRecord {
                    kind,
                    iterations: s.iterations,
                    converged: true,
                });
                s.iterations += spent;
                s.fallback = u32::from(attempt.lag_yield_pressure && !numerics.lag_yield_pressure);
                s.attempts = records;
                s.assembly_seconds = cost.assembly_seconds;
                s.solve_seconds = cost.solve_seconds;
                s.krylov_iterations = cost.krylov_iterations;
                s.factorisations = cost.factorisations;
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

/// An iteration cap that grows while each iteration shrinks the change by `contraction`, or
/// becomes `max_iterations` when the change at the cap is below `near_converged`.
#[derive(Clone, Copy)]
struct Extension {
    max_iterations: u32,
    contraction: f64,
    near_converged: f64,
}

fn solve_step_with(
    problem: &Problem,
    prev: &Previous,
    numerics: &Numerics,
    dt: f64,
    extension: Option<Extension>,
    cache: &mut PatternCache,
    cost: &mut Cost,
) -> Result<Solution, FemError> {
    let n_nodes = problem.nodes.len();
    let elements: Vec<Element> = problem
        .triangles
        .iter()
        .enumerate()
        .map(|(e, &t)| element(problem.nodes, t).ok_or(FemError::BadElement(e)))
        .collect::<Result<_, _>>()?;
    let mut has_element = vec![false; n_nodes];
    for t in problem.triangles {
        for &i in t {
            has_element[i] = true;
        }
    }
    let t0 = Instant::now();
    let slot = usize::from(numerics.linear_solver == LinearSolver::Ldlt);
    let pat = match &cache.0[slot] {
        Some(c)
            if c.triangles == problem.triangles
                && c.n_nodes == n_nodes
                && c.solver == numerics.linear_solver =>
        {
            c.clone()
        }
        _ => {
            let p = std::sync::Arc::new(PatternEntry {
                triangles: problem.triangles.to_vec(),
                n_nodes,
                solver: numerics.linear_solver,
                pattern: pattern(n_nodes, problem.triangles, numerics.linear_solver)?,
            });
            cache.0[slot] = Some(p.clone());
            p
        }
    };
    let pat = &pat.pattern;
    cost.assembly_seconds += t0.elapsed().as_secs_f64();

    // Bossak-Newmark for a first-order (velocity) system: a^{n+1} = (u^{n+1} - u^n)/(gamma dt)
    // - (1 - gamma)/gamma a^n, inertia rho [(1 - alpha) a^{n+1} + alpha a^n].
    let alpha = numerics.bossak_alpha;
    let gamma = 0.5 - alpha;
    let c_mass = (1.0 - alpha) / (gamma * dt);
    let c_acc = (1.0 - alpha) * (1.0 - gamma) / gamma - alpha;
    let rho = problem.density;

    // Lumped mass and the known part of the inertia, per node.
    let mut lumped = vec![0.0; n_nodes];
    for (el, tri) in elements.iter().zip(problem.triangles) {
        for &i in tri {
            lumped[i] += rho * el.area / 3.0;
        }
    }

    let mut velocity = prev.velocity.to_vec();
    let mut pressure = prev.pressure.to_vec();
    let mut change = f64::INFINITY;
    let mut iterations = 0;
    let mut worst_nodes = Vec::new();
    let mut relaxation: f64 = 1.0;
    let mut cap = numerics.picard_max_iterations;
    let mut weight = numerics.newton_weight;
    let mut best_change = f64::INFINITY;
    let mut best_at = 0;
    let mut best_history: Vec<f64> = Vec::new();
    // With the yield stress fixed for the step (lagged), the momentum balance is the
    // stationarity of a convex dissipation: a line search is well founded there.
    // The exact-tangent attempt (see `Numerics::pspg_tangent`).
    let exact = numerics.pspg_tangent && numerics.linear_solver != LinearSolver::Ldlt;
    let exact_search = exact && numerics.exact_line_search;
    let line_searched = numerics.line_search && (numerics.lag_yield_pressure || exact_search);
    let mut reused: Option<ReusedFactor> = None;
    let mut merit_scale: Option<Vec<f64>> = None;
    let mut merit_last: Option<f64> = None;
    while iterations < cap {
        iterations += 1;
        let ta = Instant::now();
        // A few Picard iterations bring the yield front near its place; then Newton on the
        // viscous term (the derivatives of mu_app with respect to the strain rate and p'_s)
        // removes the slow linear convergence of Picard,
        // which needs hundreds of iterations for large m.
        let use_newton = iterations > numerics.picard_before_newton;
        let symmetric = numerics.linear_solver == LinearSolver::Ldlt;
        let yield_pressure: &[f64] = if numerics.lag_yield_pressure {
            prev.pressure
        } else {
            &pressure
        };
        let (viscosity, _) = element_viscosities(problem, &elements, &velocity, yield_pressure);
        // Element matrices (9x9, rows/cols ordered node-major: ux, uz, p) and right-hand sides.
        let blocks: Vec<([[f64; 9]; 9], [f64; 9])> = elements
            .par_iter()
            .zip(problem.triangles.par_iter())
            .zip(viscosity.par_iter())
            .enumerate()
            .map(|(e, ((el, tri), &mu))| {
                let tangent = use_newton.then(|| {
                    let mut t = viscous_tangent(
                        problem,
                        el,
                        *tri,
                        &velocity,
                        yield_pressure,
                        &pressure,
                        !numerics.lag_yield_pressure && !symmetric,
                        weight,
                    );
                    if !numerics.pspg_tangent {
                        t.dmu = [0.0; 9];
                    }
                    t
                });
                element_system(
                    problem,
                    prev,
                    el,
                    *tri,
                    mu,
                    problem.element_force[e],
                    c_mass,
                    c_acc,
                    dt,
                    tangent,
                    symmetric,
                    Some(&velocity),
                )
            })
            .collect();
        let mut values = vec![0.0; pat.symbolic.row_idx().len()];
        // The entries come in the order of `Pattern::slots`.
        let mut entry = 0;
        let mut rhs = vec![0.0; 3 * n_nodes];
        let is_fixed = |d: usize| {
            let node = d / 3;
            match d % 3 {
                2 => problem.pressure_fixed[node] || !has_element[node],
                c => problem.fixed[node][c] || !has_element[node],
            }
        };
        // Diagonal scaling D A D y = D b, x = D y: velocity unknowns by 1/sqrt(K_ii), the
        // pressure of a node by sqrt(K)/h. The viscosity spans many decades between yielded
        // and rigid material; scaled, every block is of order one, so the LU's pivoting keeps
        // to the fill-reducing order and the solve keeps its accuracy.
        let mut diag_u = vec![0.0; n_nodes];
        let mut node_area = vec![0.0; n_nodes];
        for ((mat, _), (tri, el)) in blocks.iter().zip(problem.triangles.iter().zip(&elements)) {
            for (li, &i) in tri.iter().enumerate() {
                diag_u[i] += 0.5 * (mat[3 * li][3 * li] + mat[3 * li + 1][3 * li + 1]);
                node_area[i] += el.area / 3.0;
            }
        }
        let scale: Vec<f64> = (0..3 * n_nodes)
            .map(|d| {
                let node = d / 3;
                let k = diag_u[node];
                if !(k > 0.0) || is_fixed(d) {
                    1.0
                } else if d % 3 == 2 {
                    // h^2 ~ the area around the node (about 2 triangles' worth).
                    k.sqrt() / (2.0 * node_area[node]).sqrt()
                } else {
                    1.0 / k.sqrt()
                }
            })
            .collect();
        for ((mat, vec), tri) in blocks.iter().zip(problem.triangles) {
            for (li, &i) in tri.iter().enumerate() {
                for ci in 0..3 {
                    let row = dof(i, ci);
                    let r = 3 * li + ci;
                    if !is_fixed(row) {
                        rhs[row] += vec[r];
                    }
                    for (lj, &j) in tri.iter().enumerate() {
                        for cj in 0..3 {
                            let col = dof(j, cj);
                            // Prescribed values are all zero: drop fixed rows and columns.
                            let v = if is_fixed(row) || is_fixed(col) {
                                0.0
                            } else {
                                mat[r][3 * lj + cj] * scale[row] * scale[col]
                            };
                            values[pat.slots[entry]] += v;
                            entry += 1;
                        }
                    }
                }
            }
        }
        for d in 0..3 * n_nodes {
            values[pat.slots[entry]] += if is_fixed(d) { 1.0 } else { 0.0 };
            entry += 1;
        }
        let matrix = SparseColMat::new(pat.symbolic.clone(), values);
        cost.assembly_seconds += ta.elapsed().as_secs_f64();
        let ts = Instant::now();
        // The scaled right-hand side, solved in place into the scaled unknowns.
        let mut x: Vec<f64> = (0..3 * n_nodes).map(|i| rhs[i] * scale[i]).collect();
        // Only the LU is reused: the LDLT's numeric factorisation costs about what the
        // GMRES iterations with an older one cost (9 ms against 10 of 0.8 ms at 3,400
        // triangles on recorded A2.1 steps), the LU's two to ten times more.
        if numerics.reuse_factorisation && pat.lu.is_some() {
            // GMRES starts from the current iterate (scaled): near convergence its residual
            // is small already.
            let guess: Vec<f64> = (0..3 * n_nodes)
                .map(|d| {
                    if is_fixed(d) {
                        0.0
                    } else if d % 3 == 2 {
                        pressure[d / 3] / scale[d]
                    } else {
                        velocity[d / 3][d % 3] / scale[d]
                    }
                })
                .collect();
            // An iterate that moved far since the factorisation has a matrix far from it.
            if change * relaxation > KRYLOV_MOVE_LIMIT {
                reused = None;
            }
            let solved = solve_reusing(&mut reused, pat, &matrix, &scale, &x, guess)?;
            cost.krylov_iterations += solved.krylov_iterations;
            cost.factorisations += u32::from(solved.factorised);
            x = solved.x;
        } else {
            Factor::new(pat, &matrix)?.solve_in_place(pat, &mut x);
            cost.factorisations += 1;
        }
        for (xi, d) in x.iter_mut().zip(&scale) {
            *xi *= d;
        }
        cost.solve_seconds += ts.elapsed().as_secs_f64();

        let new_velocity: Vec<[f64; 2]> =
            (0..n_nodes).map(|i| [x[dof(i, 0)], x[dof(i, 1)]]).collect();
        let new_pressure: Vec<f64> = (0..n_nodes).map(|i| x[dof(i, 2)]).collect();
        let bad: Vec<usize> = (0..n_nodes)
            .filter(|&i| {
                !(new_velocity[i][0].is_finite()
                    && new_velocity[i][1].is_finite()
                    && new_pressure[i].is_finite())
            })
            .take(10)
            .collect();
        if !bad.is_empty() {
            return Err(FemError::NonFinite { nodes: bad });
        }
        let norm = |v: &[[f64; 2]]| {
            v.iter()
                .map(|u| u[0] * u[0] + u[1] * u[1])
                .sum::<f64>()
                .sqrt()
        };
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
        let change_u = du_norm / norm(&new_velocity).max(numerics.velocity_floor * scale_n);
        let change_p = dp_norm / p_norm.max(numerics.pressure_floor * scale_n);
        let previous_change = change;
        let old_pressure = pressure.clone();
        let new_pressure_snapshot = new_pressure.clone();
        change = change_u.max(change_p);
        if std::env::var_os("SOLID_DEBUG_PICARD").is_some() {
            eprintln!(
                "picard {iterations}: du {change_u:.3e} dp {change_p:.3e} relaxation {relaxation} ({:?}, solve {:.3} s, assembly {:.3} s)",
                numerics.linear_solver, cost.solve_seconds, cost.assembly_seconds
            );
        }
        // The lagged attempts take a line search (`Numerics::line_search`); the others
        // damped updates when the change grows (Newton overshooting far from the solution,
        // e.g. where the yield front jumps); back to full steps once it shrinks again.
        // With `adaptive_newton_weight` the growth also takes the tangent a fifth of the way
        // towards Picard (down to half the weight), and it is whole again near convergence.
        if use_newton && line_searched {
            // One scaling for the whole attempt, so that residuals of successive iterations
            // compare.
            let merit: &[f64] = merit_scale.get_or_insert_with(|| scale.clone());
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
                residual_norm(
                    problem,
                    prev,
                    &elements,
                    &v,
                    &p,
                    c_mass,
                    c_acc,
                    dt,
                    merit,
                    &is_fixed,
                    !numerics.lag_yield_pressure,
                )
            };
            // The residual at the iterate is the one accepted last iteration (same scaling).
            let r0 = merit_last.unwrap_or_else(|| at(0.0));
            let decreased = |r: f64, lambda: f64| r <= (1.0 - 1e-4 * lambda) * r0;
            relaxation = 1.0;
            let mut r = at(1.0);
            while !decreased(r, relaxation) && relaxation > MIN_STEP_LENGTH {
                relaxation *= 0.5;
                r = at(relaxation);
            }
            merit_last = Some(r);
            if std::env::var_os("SOLID_DEBUG_PICARD").is_some() {
                eprintln!("  line search: residual {r0:.3e} -> {r:.3e} at {relaxation}");
            }
        } else if use_newton && change > previous_change && exact && !line_searched {
            // Outside the exact Newton's basin (near rest, where the derivative of the
            // regularised law is huge at small strain rates, it grows from the first
            // iteration on): the next attempt, with the partial tangent, takes over.
            break;
        } else if use_newton && change > previous_change {
            relaxation = (0.5 * relaxation).max(0.125);
            if numerics.adaptive_newton_weight {
                weight = (0.8 * weight).max(0.5 * numerics.newton_weight);
            }
        } else {
            relaxation = (2.0 * relaxation).min(1.0);
            if numerics.adaptive_newton_weight && change < 0.01 {
                weight = numerics.newton_weight;
            }
        }
        for i in 0..n_nodes {
            for c in 0..2 {
                velocity[i][c] += relaxation * (new_velocity[i][c] - velocity[i][c]);
            }
            pressure[i] += relaxation * (new_pressure[i] - pressure[i]);
        }
        if change < numerics.picard_tolerance {
            break;
        }
        // A Newton attempt that has not bettered its best change in `stagnation_window`
        // iterations is diverging or cycling (full Newton in flowing material, where the
        // change stays near 1): hand over to the next attempt now rather than at the cap.
        // The first iterations do not count: Newton from the last step's solution often
        // moves away from it before it converges (a recorded A2.1 step: 0.31, then 1-2 for
        // eight iterations, then converged at 44).
        if iterations > STAGNATION_WARMUP {
            if change < best_change {
                best_change = change;
                best_at = iterations;
            } else if use_newton
                && (!line_searched || exact_search)
                && numerics.stagnation_window > 0
                && iterations - best_at.max(STAGNATION_WARMUP) >= numerics.stagnation_window
            {
                break;
            }
        }
        // A Picard attempt converging too slowly to reach the tolerance by its cap (in
        // flowing material its contraction is 0.97-0.99 per iteration, and slowing) ends as
        // soon as that is clear: the rate of its best change over the last
        // `FORECAST_WINDOW` iterations, extrapolated to the cap, leaves it above the
        // tolerance. Not for Newton, whose rate improves late.
        best_history.push(best_change);
        if numerics.convergence_forecast
            && !use_newton
            && iterations as usize >= 2 * FORECAST_WINDOW
        {
            let k = best_history.len() - 1;
            let ratio = best_history[k] / best_history[k - FORECAST_WINDOW];
            let rate = ratio.powf(1.0 / FORECAST_WINDOW as f64);
            let remaining = f64::from(cap.saturating_sub(iterations));
            if best_change * rate.powf(remaining) > numerics.picard_tolerance {
                break;
            }
        }
        if let Some(x) = extension {
            if iterations == cap && cap < x.max_iterations {
                if change < x.near_converged {
                    cap = x.max_iterations;
                } else if change < x.contraction * previous_change {
                    cap += 1;
                }
            }
        }
        // Rank nodes by their share of the change (velocity and pressure, each scaled).
        let u_scale = norm(&velocity).max(numerics.velocity_floor * scale_n) / scale_n;
        let p_scale = p_norm.max(numerics.pressure_floor * scale_n) / scale_n;
        let score: Vec<f64> = (0..n_nodes)
            .map(|i| {
                (du[i] / u_scale).max((new_pressure_snapshot[i] - old_pressure[i]).abs() / p_scale)
            })
            .collect();
        let mut order: Vec<usize> = (0..n_nodes).collect();
        order.sort_by(|&a, &b| score[b].total_cmp(&score[a]));
        worst_nodes = order.into_iter().take(10).collect();
    }
    if !(change < numerics.picard_tolerance) {
        return Err(FemError::NotConverged {
            iterations,
            change,
            nodes: worst_nodes,
        });
    }
    // Nodes outside every element move freely under their nodal force (a grain in flight).
    for i in 0..n_nodes {
        if !has_element[i] {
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
    let acceleration = (0..n_nodes)
        .map(|i| {
            let mut a = [0.0; 2];
            for c in 0..2 {
                a[c] = (velocity[i][c] - prev.velocity[i][c]) / (gamma * dt)
                    - (1.0 - gamma) / gamma * prev.acceleration[i][c];
            }
            a
        })
        .collect();
    // Viscosity and shear rate consistent with the converged fields.
    let yield_pressure: &[f64] = if numerics.lag_yield_pressure {
        prev.pressure
    } else {
        &pressure
    };
    let (viscosity, rates) = element_viscosities(problem, &elements, &velocity, yield_pressure);
    Ok(Solution {
        velocity,
        acceleration,
        pressure,
        viscosity,
        shear_rate: rates,
        iterations,
        fallback: 0,
        change,
        assembly_seconds: cost.assembly_seconds,
        solve_seconds: cost.solve_seconds,
        attempts: Vec::new(),
        krylov_iterations: cost.krylov_iterations,
        factorisations: cost.factorisations,
    })
}

/// GMRES iterations beyond which the factorisation reused by [`solve_reusing`] is made
/// anew at the next Newton iteration (the matrix has moved away from it).
pub const KRYLOV_REFACTOR: u32 = 12;
/// GMRES iterations after which a solve with the reused factorisation gives up and
/// factorises the current matrix instead (20 solves with the factors cost about one LU
/// factorisation at 3,400 triangles).
const KRYLOV_MAX: usize = 20;
/// GMRES ends when the residual is this fraction of the residual of its starting guess
/// (the current Newton iterate). The step it gives is then accurate to this fraction of
/// its own size, far inside the convergence test on the change (1e-4 by default).
const KRYLOV_REDUCTION: f64 = 1e-6;
/// Past this relative move of the iterate in the last iteration (its change times the
/// update length) the next iteration factorises instead of trying GMRES: on recorded A2.1
/// steps GMRES with the last iteration's LU converged in 5-8 iterations after moves of
/// 3e-2 and below, and failed after moves of 0.1-1 (diverging or zig-zagging attempts).
const KRYLOV_MOVE_LIMIT: f64 = 0.1;
/// The longest run of Newton iterations that factorise directly after failed GMRES solves.
const KRYLOV_BACKOFF_MAX: u32 = 8;

/// A numeric factorisation of a scaled system matrix: the pivoting LU, or the values of
/// the LDL^T factor (its symbolic part is the pattern's).
enum Factor {
    Lu(Box<Lu<usize, f64>>),
    Ldlt(Vec<f64>),
}

impl Factor {
    fn new(pat: &Pattern, matrix: &SparseColMat<usize, f64>) -> Result<Self, FemError> {
        match (&pat.lu, &pat.cholesky) {
            (Some(symbolic_lu), _) => {
                Lu::try_new_with_symbolic(symbolic_lu.clone(), matrix.as_ref())
                    .map(|lu| Factor::Lu(Box::new(lu)))
                    .map_err(|e| FemError::Linear(format!("{e:?}")))
            }
            (None, Some(chol)) => {
                let par = faer::get_global_parallelism();
                let mut values = vec![0.0f64; chol.len_val()];
                let mut mem = MemBuffer::new(
                    chol.factorize_numeric_ldlt_scratch::<f64>(par, Default::default()),
                );
                chol.factorize_numeric_ldlt::<f64>(
                    &mut values,
                    matrix.as_ref(),
                    faer::Side::Lower,
                    LdltRegularization::default(),
                    par,
                    MemStack::new(&mut mem),
                    Default::default(),
                )
                .map_err(|e| FemError::Linear(format!("LDLT: {e:?}")))?;
                Ok(Factor::Ldlt(values))
            }
            (None, None) => Err(FemError::Linear("no factorisation prepared".into())),
        }
    }

    /// v <- A^-1 v.
    fn solve_in_place(&self, pat: &Pattern, v: &mut [f64]) {
        let n = v.len();
        let rhs = faer::MatMut::from_column_major_slice_mut(v, n, 1);
        match (self, &pat.cholesky) {
            (Factor::Lu(lu), _) => lu.solve_in_place(rhs),
            (Factor::Ldlt(values), Some(chol)) => {
                let par = faer::get_global_parallelism();
                let mut mem = MemBuffer::new(chol.solve_in_place_scratch::<f64>(1, par));
                LdltRef::new(chol, values).solve_in_place_with_conj(
                    faer::Conj::No,
                    rhs,
                    par,
                    MemStack::new(&mut mem),
                );
            }
            // Not reached: an LDLT factor is only made from a pattern with a Cholesky
            // symbolic factorisation, and a pattern is not swapped within an attempt.
            (Factor::Ldlt(_), None) => v.fill(f64::NAN),
        }
    }
}

/// A factorisation of an earlier Newton iteration's scaled matrix, with its diagonal
/// scaling. After a GMRES solve fails (the matrix changes fast, as in a diverging attempt)
/// the next `skip` iterations factorise directly instead of trying GMRES first; `backoff`
/// doubles that count at each failure in a row (up to [`KRYLOV_BACKOFF_MAX`]) and a GMRES
/// success resets it.
struct ReusedFactor {
    factor: Factor,
    scale: Vec<f64>,
    skip: u32,
    backoff: u32,
}

/// What [`solve_reusing`] did.
struct ReusedSolve {
    x: Vec<f64>,
    krylov_iterations: u32,
    factorised: bool,
}

/// Solve the scaled system `matrix x = rhs`, by GMRES preconditioned with the factorisation
/// of an earlier iteration if there is one, else (or if GMRES does not converge within
/// [`KRYLOV_MAX`] iterations) with a fresh factorisation, which is kept for the next
/// iterations.
///
/// The reused factors are those of S_o = D_o A_o D_o; the current matrix is S = D A D with
/// another scaling D. With A near A_o, S ~ E S_o E, E = D D_o^-1, so the preconditioner is
/// E^-1 S_o^-1 E^-1.
fn solve_reusing(
    reused: &mut Option<ReusedFactor>,
    pat: &Pattern,
    matrix: &SparseColMat<usize, f64>,
    scale: &[f64],
    rhs: &[f64],
    guess: Vec<f64>,
) -> Result<ReusedSolve, FemError> {
    let mut krylov_iterations = 0;
    let mut backoff = 0;
    if let Some(f) = reused.as_mut().filter(|f| f.skip > 0) {
        f.skip -= 1;
        backoff = f.backoff;
    } else if let Some(f) = reused.as_ref() {
        let ratio: Vec<f64> = scale.iter().zip(&f.scale).map(|(d, d0)| d / d0).collect();
        let precondition = |v: &mut [f64]| {
            for (vi, e) in v.iter_mut().zip(&ratio) {
                *vi /= e;
            }
            f.factor.solve_in_place(pat, v);
            for (vi, e) in v.iter_mut().zip(&ratio) {
                *vi /= e;
            }
        };
        let (x, its, converged) = gmres(
            |v, out| sparse_matvec(matrix, v, out),
            precondition,
            rhs,
            guess,
            KRYLOV_REDUCTION,
            KRYLOV_MAX,
        );
        krylov_iterations = its;
        backoff = f.backoff;
        if std::env::var_os("SOLID_DEBUG_PICARD").is_some() {
            eprintln!("  GMRES: {its} iterations, converged {converged}");
        }
        if converged && x.iter().all(|v| v.is_finite()) {
            if its > KRYLOV_REFACTOR {
                *reused = None;
            } else if let Some(f) = reused.as_mut() {
                f.backoff = 0;
            }
            return Ok(ReusedSolve {
                x,
                krylov_iterations,
                factorised: false,
            });
        }
    }
    let factor = Factor::new(pat, matrix)?;
    let mut x = rhs.to_vec();
    factor.solve_in_place(pat, &mut x);
    // A direct solve after a failed GMRES one starts (or lengthens) the backoff.
    let failed = krylov_iterations > 0;
    let (skip, backoff) = match (failed, reused.as_ref()) {
        (true, _) => {
            let b = (2 * backoff).clamp(1, KRYLOV_BACKOFF_MAX);
            (b, b)
        }
        (false, Some(f)) => (f.skip, f.backoff),
        (false, None) => (0, 0),
    };
    *reused = Some(ReusedFactor {
        factor,
        scale: scale.to_vec(),
        skip,
        backoff,
    });
    Ok(ReusedSolve {
        x,
        krylov_iterations,
        factorised: true,
    })
}

/// out = A v for a compressed sparse column matrix.
fn sparse_matvec(a: &SparseColMat<usize, f64>, v: &[f64], out: &mut [f64]) {
    out.fill(0.0);
    let a = a.as_ref();
    let col_ptr = a.symbolic().col_ptr();
    let row_idx = a.symbolic().row_idx();
    let val = a.val();
    for (j, &vj) in v.iter().enumerate() {
        if vj != 0.0 {
            for k in col_ptr[j]..col_ptr[j + 1] {
                out[row_idx[k]] += val[k] * vj;
            }
        }
    }
}

/// Right-preconditioned GMRES (no restart) for A x = b from the guess x0: minimises the
/// residual over x0 + M^-1 K_k(A M^-1, r0), modified Gram-Schmidt, Givens rotations.
/// Ends when |r| <= reduction |r0| (or |r| <= 1e-14 |b|), or after `max_iterations`.
/// Returns (x, iterations, converged).
fn gmres(
    apply: impl Fn(&[f64], &mut [f64]),
    precondition: impl Fn(&mut [f64]),
    b: &[f64],
    mut x: Vec<f64>,
    reduction: f64,
    max_iterations: usize,
) -> (Vec<f64>, u32, bool) {
    let n = b.len();
    let dot = |a: &[f64], c: &[f64]| a.iter().zip(c).map(|(p, q)| p * q).sum::<f64>();
    let mut r = vec![0.0; n];
    apply(&x, &mut r);
    for (ri, bi) in r.iter_mut().zip(b) {
        *ri = bi - *ri;
    }
    let beta = dot(&r, &r).sqrt();
    let b_norm = dot(b, b).sqrt();
    let target = (reduction * beta).max(1e-14 * b_norm);
    if !(beta > target) {
        return (x, 0, beta.is_finite());
    }
    let mut basis: Vec<Vec<f64>> = vec![r.iter().map(|v| v / beta).collect()];
    // Hessenberg columns (rotated), the rotations and the rotated right-hand side.
    let mut h: Vec<Vec<f64>> = Vec::new();
    let mut rotations: Vec<(f64, f64)> = Vec::new();
    let mut g = vec![beta];
    let mut converged = false;
    let mut z = vec![0.0; n];
    let mut w = vec![0.0; n];
    for k in 0..max_iterations {
        z.copy_from_slice(&basis[k]);
        precondition(&mut z);
        apply(&z, &mut w);
        let mut col = vec![0.0; k + 2];
        for (i, v) in basis.iter().enumerate() {
            let hik = dot(&w, v);
            col[i] = hik;
            for (wj, vj) in w.iter_mut().zip(v) {
                *wj -= hik * vj;
            }
        }
        let norm = dot(&w, &w).sqrt();
        col[k + 1] = norm;
        for (i, &(c, s)) in rotations.iter().enumerate() {
            let (a, d) = (col[i], col[i + 1]);
            col[i] = c * a + s * d;
            col[i + 1] = -s * a + c * d;
        }
        let (a, d) = (col[k], col[k + 1]);
        let rho = a.hypot(d);
        let (c, s) = if rho > 0.0 {
            (a / rho, d / rho)
        } else {
            (1.0, 0.0)
        };
        col[k] = rho;
        col[k + 1] = 0.0;
        rotations.push((c, s));
        g.push(-s * g[k]);
        g[k] *= c;
        h.push(col);
        let residual = g[k + 1].abs();
        if !residual.is_finite() {
            return (x, k as u32 + 1, false);
        }
        if residual <= target || !(norm > 0.0) {
            converged = true;
            break;
        }
        basis.push(w.iter().map(|v| v / norm).collect());
    }
    // Back substitution for the coefficients, then x += M^-1 (V y).
    let m = h.len();
    let mut y = vec![0.0; m];
    for i in (0..m).rev() {
        let mut sum = g[i];
        for (j, yj) in y.iter().enumerate().skip(i + 1) {
            sum -= h[j][i] * yj;
        }
        y[i] = sum / h[i][i];
    }
    let mut update = vec![0.0; n];
    for (v, yj) in basis.iter().zip(&y) {
        for (u, vi) in update.iter_mut().zip(v) {
            *u += yj * vi;
        }
    }
    precondition(&mut update);
    for (xi, u) in x.iter_mut().zip(&update) {
        *xi += u;
    }
    (x, m as u32, converged)
}

/// The scaled residual norm |D (K(x) x - f(x))| of the Picard form of the discrete equations
/// at the iterate x = (velocity, pressure), with the yield stress lagged (from the pressure
/// at the start of the step, as in the attempts that use it). Fixed rows do not count.
#[allow(clippy::too_many_arguments)]
fn residual_norm(
    problem: &Problem,
    prev: &Previous,
    elements: &[Element],
    velocity: &[[f64; 2]],
    pressure: &[f64],
    c_mass: f64,
    c_acc: f64,
    dt: f64,
    scale: &[f64],
    fixed_row: &(dyn Fn(usize) -> bool + Sync),
    yield_from_iterate: bool,
) -> f64 {
    let yield_pressure = if yield_from_iterate {
        pressure
    } else {
        prev.pressure
    };
    let (viscosity, _) = element_viscosities(problem, elements, velocity, yield_pressure);
    let element_residuals: Vec<[f64; 9]> = elements
        .par_iter()
        .zip(problem.triangles.par_iter())
        .zip(viscosity.par_iter())
        .enumerate()
        .map(|(e, ((el, tri), &mu))| {
            let (k, f) = element_system(
                problem,
                prev,
                el,
                *tri,
                mu,
                problem.element_force[e],
                c_mass,
                c_acc,
                dt,
                None,
                false,
                None,
            );
            let mut x = [0.0; 9];
            for (li, &i) in tri.iter().enumerate() {
                x[3 * li] = velocity[i][0];
                x[3 * li + 1] = velocity[i][1];
                x[3 * li + 2] = pressure[i];
            }
            element_residual(&k, &f, x)
        })
        .collect();
    let mut residual = vec![0.0; 3 * problem.nodes.len()];
    for (r, tri) in element_residuals.iter().zip(problem.triangles) {
        for (li, &i) in tri.iter().enumerate() {
            for c in 0..3 {
                residual[dof(i, c)] += r[3 * li + c];
            }
        }
    }
    residual
        .iter()
        .enumerate()
        .filter(|&(d, _)| !fixed_row(d))
        .map(|(d, r)| (r * scale[d]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The element residual K x - f of an element system at its unknowns x.
fn element_residual(k: &[[f64; 9]; 9], f: &[f64; 9], x: [f64; 9]) -> [f64; 9] {
    let mut r = [0.0; 9];
    for a in 0..9 {
        r[a] = (0..9).map(|b| k[a][b] * x[b]).sum::<f64>() - f[a];
    }
    r
}

/// The 9x9 element matrix and right-hand side. Momentum rows: lumped Bossak inertia, viscous
/// 2 mu eps:eps, -p div v, body forces. Continuity rows, multiplied by -1 so that the system
/// is symmetric apart from the PSPG inertia coupling: -q div u - tau grad q.(rho a + grad p - f).
#[allow(clippy::too_many_arguments)]
fn element_system(
    problem: &Problem,
    prev: &Previous,
    el: &Element,
    tri: [usize; 3],
    mu: f64,
    element_force: [f64; 2],
    c_mass: f64,
    c_acc: f64,
    dt: f64,
    tangent: Option<Tangent>,
    symmetric: bool,
    iterate: Option<&[[f64; 2]]>,
) -> ([[f64; 9]; 9], [f64; 9]) {
    let rho = problem.density;
    let a = el.area;
    let b = &el.grad;
    // PSPG time scale from the local apparent viscosity, which spans orders of magnitude:
    // tau = (rho / dt + 4 mu / h^2)^-1, h the side of the equilateral triangle of this area.
    let h2 = 4.0 * a / 3f64.sqrt();
    let tau = 1.0 / (rho / dt + 4.0 * mu / h2);
    let mut k = [[0.0; 9]; 9];
    let mut f = [0.0; 9];
    let mut f_mean = element_force;
    for &n in &tri {
        for c in 0..2 {
            f_mean[c] += problem.nodal_force[n][c] / 3.0;
        }
    }
    // f + rho (c_mass u^n + c_acc a^n): the known part of the element's momentum residual.
    let mut known = f_mean;
    for &n in &tri {
        for c in 0..2 {
            known[c] +=
                rho * (c_mass * prev.velocity[n][c] + c_acc * prev.acceleration[n][c]) / 3.0;
        }
    }
    for i in 0..3 {
        let m_i = rho * a / 3.0;
        let node = tri[i];
        for c in 0..2 {
            let r = 3 * i + c;
            k[r][r] += m_i * c_mass;
            f[r] += a / 3.0 * (problem.nodal_force[node][c] + element_force[c])
                + m_i * (c_mass * prev.velocity[node][c] + c_acc * prev.acceleration[node][c]);
        }
        for j in 0..3 {
            let bij = b[i][0] * b[j][0] + b[i][1] * b[j][1];
            for ca in 0..2 {
                for cb in 0..2 {
                    let delta = if ca == cb { bij } else { 0.0 };
                    k[3 * i + ca][3 * j + cb] += mu * a * (delta + b[i][cb] * b[j][ca]);
                }
                // -int p div v and its transpose -int q div u.
                k[3 * i + ca][3 * j + 2] += -a / 3.0 * b[i][ca];
                k[3 * j + 2][3 * i + ca] += -a / 3.0 * b[i][ca];
                // PSPG inertia: -tau int grad q_i . rho c_mass N_j u_j (lumped: N_j -> 1/3).
                // The symmetric (LDLT) system takes it to the right-hand side with the current
                // iterate: the converged solution is the same, the matrix stays symmetric.
                let coupling = -tau * rho * c_mass * a / 3.0 * b[i][ca];
                match iterate {
                    Some(u) if symmetric => f[3 * i + 2] -= coupling * u[tri[j]][ca],
                    _ => k[3 * i + 2][3 * j + ca] += coupling,
                }
            }
            k[3 * i + 2][3 * j + 2] += -tau * a * bij;
        }
        f[3 * i + 2] += -tau * a * (b[i][0] * known[0] + b[i][1] * known[1]);
    }
    if let Some(t) = tangent {
        for r in 0..9 {
            f[r] += t.ex[r];
            for c in 0..9 {
                k[r][c] += t.e[r][c];
            }
        }
        // The PSPG rows depend on mu through tau: R_i = -tau a grad q_i . r, with r = grad p +
        // rho c_mass u_mean - known the element's momentum residual (the viscous term of P1
        // vanishes). Their Newton derivative -a (grad q_i . r) dtau/dmu dmu/dx is not
        // symmetric, so the symmetric system leaves it out. Without it Newton converges only
        // linearly (by a factor 0.6-0.75 an iteration on recorded A2.1 sliding steps) where
        // yielded and rigid elements meet, mu spanning five decades.
        if !symmetric {
            let mut r = [0.0; 2];
            for (j, bj) in b.iter().enumerate() {
                for c in 0..2 {
                    r[c] += bj[c] * t.xk[3 * j + 2] + rho * c_mass * t.xk[3 * j + c] / 3.0;
                }
            }
            let r = [r[0] - known[0], r[1] - known[1]];
            let dtau_dmu = -tau * tau * 4.0 / h2;
            let dmu_x: f64 = (0..9).map(|c| t.dmu[c] * t.xk[c]).sum();
            for (i, bi) in b.iter().enumerate() {
                let s_i = -a * (bi[0] * r[0] + bi[1] * r[1]) * dtau_dmu;
                for c in 0..9 {
                    k[3 * i + 2][c] += s_i * t.dmu[c];
                }
                f[3 * i + 2] += s_i * dmu_x;
            }
        }
    }
    (k, f)
}

/// Newton's correction of an element: the extra matrix `e` of the viscous term and `ex` = E
/// x_k (what it adds to the right-hand side, so that the solve gives x_{k+1} directly), the
/// derivative `dmu` of the element's apparent viscosity with respect to its nine unknowns
/// (velocity part times the Newton weight; the pressure part only when the yield stress is
/// coupled), and `xk` the unknowns at the iterate.
struct Tangent {
    e: [[f64; 9]; 9],
    ex: [f64; 9],
    dmu: [f64; 9],
    xk: [f64; 9],
}

/// Newton's correction of the viscous term: with tau = 2 mu(gamma_dot) eps, the tangent is
/// 2 mu I + 4 (mu'(gamma_dot) / gamma_dot) eps (x) eps. `yield_pressure` gives the yield
/// stress (the iterate, or the step's start when lagged), `pressure` the iterate.
#[allow(clippy::too_many_arguments)]
fn viscous_tangent(
    problem: &Problem,
    el: &Element,
    tri: [usize; 3],
    velocity: &[[f64; 2]],
    yield_pressure: &[f64],
    pressure: &[f64],
    pressure_coupled: bool,
    newton_weight: f64,
) -> Tangent {
    let mut xk = [0.0; 9];
    for i in 0..3 {
        xk[3 * i] = velocity[tri[i]][0];
        xk[3 * i + 1] = velocity[tri[i]][1];
        xk[3 * i + 2] = pressure[tri[i]];
    }
    let mut t = Tangent {
        e: [[0.0; 9]; 9],
        ex: [0.0; 9],
        dmu: [0.0; 9],
        xk,
    };
    let [exx, ezz, exz] = strain_rate(el, tri, velocity);
    let gd = shear_rate(exx, ezz, exz);
    if !(gd > 1e-14) {
        return t;
    }
    let p_mean = (yield_pressure[tri[0]] + yield_pressure[tri[1]] + yield_pressure[tri[2]]) / 3.0;
    let tau0 = problem.rheology.yield_stress(p_mean);
    let x = problem.rheology.regularisation * gd;
    // d/dg [(1 - e^-mg)/g] = (x e^-x - (1 - e^-x)) / g^2, x = m g; the series -x^2/2 + x^3/3
    // avoids cancellation for small x.
    let num = if x < 1e-4 {
        -0.5 * x * x + x * x * x / 3.0
    } else {
        x * (-x).exp() + (-x).exp_m1()
    };
    let dmu = tau0 * num / (gd * gd);
    let coef = newton_weight * 4.0 * dmu / gd * el.area;
    let eps = [[exx, exz], [exz, ezz]];
    // w_(i,a) = eps(N_i e_a) : eps = sum_d b_i[d] eps[a][d].
    let mut w = [0.0; 9];
    for i in 0..3 {
        for a in 0..2 {
            w[3 * i + a] = el.grad[i][0] * eps[a][0] + el.grad[i][1] * eps[a][1];
        }
    }
    // d mu / d p'_j = tan(phi') (1 - e^-x) / g / 3 for each node j (the yield stress uses the
    // element mean of p'_s), zero in tension where the yield stress is clipped.
    let dmu_dp = if pressure_coupled && p_mean > 0.0 {
        problem.rheology.tan_friction * -(-x).exp_m1() / gd / 3.0
    } else {
        0.0
    };
    for r in 0..9 {
        if r % 3 == 2 {
            continue;
        }
        for c in 0..9 {
            t.e[r][c] = if c % 3 == 2 {
                2.0 * el.area * w[r] * dmu_dp
            } else {
                coef * w[r] * w[c]
            };
        }
    }
    for r in 0..9 {
        t.ex[r] = (0..9).map(|c| t.e[r][c] * t.xk[c]).sum();
    }
    // d gamma_dot / d u_(i,a) = 2 w_(i,a) / gamma_dot.
    for c in 0..9 {
        t.dmu[c] = if c % 3 == 2 {
            dmu_dp
        } else {
            newton_weight * dmu * 2.0 * w[c] / gd
        };
    }
    t
}

/// Effective pressure of a body at rest: the least-squares solution of grad p' = f, i.e.
/// int grad q . grad p' = int grad q . f with p' = 0 on the free surface. Exact (the
/// lithostatic/buoyant pressure) when f is a gradient, as gravity and hydrostatic water are.
pub fn rest_pressure(
    nodes: &[[f64; 2]],
    triangles: &[[usize; 3]],
    pressure_fixed: &[bool],
    nodal_force: &[[f64; 2]],
    element_force: &[[f64; 2]],
) -> Result<Vec<f64>, FemError> {
    let n = nodes.len();
    let mut has_element = vec![false; n];
    let mut triplets = Vec::with_capacity(9 * triangles.len() + n);
    let mut rhs = vec![0.0; n];
    let fixed = |i: usize, has: &[bool]| pressure_fixed[i] || !has[i];
    for t in triangles {
        for &i in t {
            has_element[i] = true;
        }
    }
    for (e, &tri) in triangles.iter().enumerate() {
        let el = element(nodes, tri).ok_or(FemError::BadElement(e))?;
        let mut f = element_force[e];
        for &nd in &tri {
            for c in 0..2 {
                f[c] += nodal_force[nd][c] / 3.0;
            }
        }
        for i in 0..3 {
            if fixed(tri[i], &has_element) {
                continue;
            }
            rhs[tri[i]] += el.area * (el.grad[i][0] * f[0] + el.grad[i][1] * f[1]);
            for j in 0..3 {
                if fixed(tri[j], &has_element) {
                    continue;
                }
                let v = el.area * (el.grad[i][0] * el.grad[j][0] + el.grad[i][1] * el.grad[j][1]);
                triplets.push(faer::sparse::Triplet::new(tri[i], tri[j], v));
            }
        }
    }
    for i in 0..n {
        if fixed(i, &has_element) {
            triplets.push(faer::sparse::Triplet::new(i, i, 1.0));
        }
    }
    let matrix = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
        .map_err(|e| FemError::Linear(format!("{e:?}")))?;
    let lu = matrix
        .sp_lu()
        .map_err(|e| FemError::Linear(format!("{e:?}")))?;
    let mut x = Mat::<f64>::from_fn(n, 1, |i, _| rhs[i]);
    lu.solve_in_place(x.as_mut());
    let p: Vec<f64> = (0..n).map(|i| x[(i, 0)]).collect();
    let bad: Vec<usize> = (0..n).filter(|&i| !p[i].is_finite()).take(10).collect();
    if bad.is_empty() {
        Ok(p)
    } else {
        Err(FemError::NonFinite { nodes: bad })
    }
}

#[cfg(test)]
mod tests {
    use super::{
        element, element_residual, element_system, gmres, sparse_matvec, strain_rate,
        viscous_tangent, Previous, Problem,
    };
    use crate::rheology::{shear_rate, Rheology};
    use faer::sparse::{SparseColMat, Triplet};

    /// Newton's element matrix K + E is the derivative of the element residual R(x) =
    /// K(mu(x)) x - f(mu(x)), mu the regularised law at the iterate x (strain rate and mean
    /// p'_s). Central differences (steps of 1e-4 of each unknown's scale) agree with every
    /// entry to 5e-6 of the largest entry of its block (momentum or continuity rows,
    /// velocity or pressure columns), on an element in the yield transition (m gamma_dot
    /// about 1). Measured 8.6e-7, which is the differences' own error: 8.6e-6 at steps ten
    /// times smaller (round-off), 4.6e-6 at ten times larger (truncation). Without the PSPG
    /// time scale's derivative the continuity rows miss by 0.45 of theirs: the test sees
    /// that term.
    #[test]
    fn the_exact_tangent_is_the_derivative_of_the_element_residual() {
        let nodes = [[0.0, 0.0], [0.03, 0.004], [0.011, 0.027]];
        let tri = [0, 1, 2];
        let rheology = Rheology {
            fluidised_viscosity: 50.0,
            regularisation: 1.0e4,
            tan_friction: 41f64.to_radians().tan(),
            cohesion: 0.0,
        };
        let problem = Problem {
            nodes: &nodes,
            triangles: &[tri],
            fixed: &[[false; 2]; 3],
            pressure_fixed: &[false; 3],
            density: 1490.0,
            rheology,
            nodal_force: &[[1.0e3, -1.46e4], [1.2e3, -1.46e4], [0.9e3, -1.46e4]],
            element_force: &[[2.0e3, 4.0e3]],
        };
        let prev = Previous {
            velocity: &[[1.0e-3, -2.0e-4], [1.2e-3, -1.0e-4], [0.9e-3, -3.0e-4]],
            acceleration: &[[1.0e-3, 0.0], [2.0e-3, -1.0e-3], [0.0, 5.0e-4]],
            pressure: &[600.0, 450.0, 700.0],
        };
        let el = element(&nodes, tri).unwrap();
        let (c_mass, c_acc, dt) = (15.0, -0.4, 0.1);
        let x0 = [
            1.0e-3, -2.0e-4, 620.0, 1.00043e-3, -2.008e-4, 470.0, 1.00083e-3, -1.983e-4, 690.0,
        ];
        let split = |x: &[f64; 9]| {
            let u: Vec<[f64; 2]> = (0..3).map(|i| [x[3 * i], x[3 * i + 1]]).collect();
            let p: Vec<f64> = (0..3).map(|i| x[3 * i + 2]).collect();
            (u, p)
        };
        let mu_at = |u: &[[f64; 2]], p: &[f64]| {
            let [exx, ezz, exz] = strain_rate(&el, tri, u);
            let gd = shear_rate(exx, ezz, exz);
            (
                rheology.apparent_viscosity((p[0] + p[1] + p[2]) / 3.0, gd),
                gd,
            )
        };
        let residual = |x: &[f64; 9]| {
            let (u, p) = split(x);
            let (mu, _) = mu_at(&u, &p);
            let (k, f) = element_system(
                &problem,
                &prev,
                &el,
                tri,
                mu,
                [2.0e3, 4.0e3],
                c_mass,
                c_acc,
                dt,
                None,
                false,
                None,
            );
            element_residual(&k, &f, *x)
        };
        let (u0, p0) = split(&x0);
        let (mu0, gd0) = mu_at(&u0, &p0);
        let m_gd = rheology.regularisation * gd0;
        assert!((0.5..3.0).contains(&m_gd), "m gamma_dot {m_gd}");
        let jacobian = |with_pspg: bool| {
            let mut t = viscous_tangent(&problem, &el, tri, &u0, &p0, &p0, true, 1.0);
            if !with_pspg {
                t.dmu = [0.0; 9];
            }
            element_system(
                &problem,
                &prev,
                &el,
                tri,
                mu0,
                [2.0e3, 4.0e3],
                c_mass,
                c_acc,
                dt,
                Some(t),
                false,
                None,
            )
            .0
        };
        let scale = |c: usize| if c % 3 == 2 { 1.0 } else { 1.0e-5 };
        // Central differences of R, column by column.
        let mut fd = [[0.0; 9]; 9];
        for c in 0..9 {
            let h = 1e-4 * scale(c);
            let (mut xp, mut xm) = (x0, x0);
            xp[c] += h;
            xm[c] -= h;
            let (rp, rm) = (residual(&xp), residual(&xm));
            for r in 0..9 {
                fd[r][c] = (rp[r] - rm[r]) / (2.0 * h);
            }
        }
        // The largest entry of each row block (momentum rows, continuity rows) in each
        // column block (velocity, pressure), times that column's scale.
        let block_max = |m: &[[f64; 9]; 9], rows: usize, cols: usize| {
            let mut top: f64 = 0.0;
            for r in (0..9).filter(|r| (r % 3 == 2) == (rows == 2)) {
                for c in (0..9).filter(|c| (c % 3 == 2) == (cols == 2)) {
                    top = top.max(m[r][c].abs());
                }
            }
            top
        };
        let worst = |j: &[[f64; 9]; 9]| {
            let mut worst: f64 = 0.0;
            for rows in [0, 2] {
                for cols in [0, 2] {
                    let top = block_max(&fd, rows, cols);
                    for r in (0..9).filter(|r| (r % 3 == 2) == (rows == 2)) {
                        for c in (0..9).filter(|c| (c % 3 == 2) == (cols == 2)) {
                            worst = worst.max((j[r][c] - fd[r][c]).abs() / top);
                        }
                    }
                }
            }
            worst
        };
        let (exact, partial) = (worst(&jacobian(true)), worst(&jacobian(false)));
        eprintln!(
            "largest relative misfit: exact {exact:.2e}, without the PSPG term {partial:.2e}"
        );
        assert!(exact < 5e-6, "exact tangent misfit {exact:.3e}");
        assert!(partial > 1e-3, "partial tangent misfit {partial:.3e}");
    }

    /// A non-symmetric, diagonally dominant tridiagonal matrix with a convection-like skew
    /// part, and its dense form.
    fn skew_tridiagonal(n: usize) -> (SparseColMat<usize, f64>, Vec<Vec<f64>>) {
        let mut dense = vec![vec![0.0; n]; n];
        let mut triplets = Vec::new();
        for i in 0..n {
            let mut put = |j: usize, v: f64| {
                dense[i][j] = v;
                triplets.push(Triplet::new(i, j, v));
            };
            put(i, 4.0 + (i % 3) as f64);
            if i > 0 {
                put(i - 1, -1.5);
            }
            if i + 1 < n {
                put(i + 1, -0.5);
            }
        }
        let a = SparseColMat::try_new_from_triplets(n, n, &triplets).unwrap();
        (a, dense)
    }

    fn residual(dense: &[Vec<f64>], x: &[f64], b: &[f64]) -> f64 {
        dense
            .iter()
            .zip(b)
            .map(|(row, bi)| {
                let ax: f64 = row.iter().zip(x).map(|(a, xj)| a * xj).sum();
                (ax - bi).powi(2)
            })
            .sum::<f64>()
            .sqrt()
    }

    /// Unpreconditioned GMRES on n = 40 reaches the requested reduction of the residual of
    /// its guess; with n iterations allowed it is a direct method (Krylov space = R^n).
    #[test]
    fn gmres_reduces_the_residual_as_asked() {
        let n = 40;
        let (a, dense) = skew_tridiagonal(n);
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let guess = vec![0.0; n];
        let r0 = residual(&dense, &guess, &b);
        let (x, its, converged) = gmres(
            |v, out| sparse_matvec(&a, v, out),
            |_| {},
            &b,
            guess,
            1e-10,
            n,
        );
        let r = residual(&dense, &x, &b);
        assert!(converged, "after {its} iterations");
        assert!(r <= 1.01e-10 * r0, "residual {r:.3e} of {r0:.3e}");
        assert!(its < n as u32, "{its}");
    }

    /// With the exact inverse as preconditioner (here: the matrix is diagonal, and so is
    /// its inverse) GMRES converges in one iteration; a guess that solves the system takes
    /// none.
    #[test]
    fn gmres_with_the_exact_preconditioner_takes_one_iteration() {
        let n = 25;
        let diag: Vec<f64> = (0..n).map(|i| 1.0 + i as f64).collect();
        let triplets: Vec<Triplet<usize, usize, f64>> =
            (0..n).map(|i| Triplet::new(i, i, diag[i])).collect();
        let a = SparseColMat::try_new_from_triplets(n, n, &triplets).unwrap();
        let b: Vec<f64> = (0..n).map(|i| 1.0 - 0.1 * i as f64).collect();
        let precondition = |v: &mut [f64]| {
            for (vi, d) in v.iter_mut().zip(&diag) {
                *vi /= d;
            }
        };
        let (x, its, converged) = gmres(
            |v, out| sparse_matvec(&a, v, out),
            precondition,
            &b,
            vec![0.0; n],
            1e-12,
            10,
        );
        assert!(converged);
        assert_eq!(its, 1);
        for i in 0..n {
            assert!((x[i] - b[i] / diag[i]).abs() < 1e-14, "{i}");
        }
        let exact: Vec<f64> = (0..n).map(|i| b[i] / diag[i]).collect();
        let (_, its, converged) = gmres(
            |v, out| sparse_matvec(&a, v, out),
            precondition,
            &b,
            exact,
            1e-12,
            10,
        );
        assert!(converged);
        assert_eq!(its, 0);
    }

    /// A budget too small for the reduction reports no convergence (the caller then
    /// factorises), and still returns the best iterate of that space.
    #[test]
    fn gmres_reports_a_budget_too_small() {
        let n = 40;
        let (a, dense) = skew_tridiagonal(n);
        let b = vec![1.0; n];
        let r0 = residual(&dense, &vec![0.0; n], &b);
        let (x, its, converged) = gmres(
            |v, out| sparse_matvec(&a, v, out),
            |_| {},
            &b,
            vec![0.0; n],
            1e-14,
            3,
        );
        assert!(!converged);
        assert_eq!(its, 3);
        assert!(residual(&dense, &x, &b) < r0);
    }
}
