//! The linear solve of a Newton iteration: a direct factorisation (faer's pivoting sparse LU,
//! or the LDL^T of the symmetric quasi-definite form), or GMRES preconditioned with an earlier
//! iteration's LU while the matrix has moved little from it.

use super::assembly::{Pattern, StepGeometry, System};
use super::gmres::{gmres, sparse_matvec};
use super::{Cost, FemError};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::cholesky::LdltRef;
use faer::sparse::linalg::solvers::Lu;
use faer::sparse::SparseColMat;
use std::time::Instant;

/// Solve an iteration's scaled system for the new iterate x (unscaled: velocities and p'_s,
/// 3 per node). With `reuse` and an LU pattern, by [`solve_reusing`] from the current iterate
/// (`velocity`, `pressure`); `moved` is the relative move of the iterate in the last
/// iteration (change times update length), past [`KRYLOV_MOVE_LIMIT`] the reused factors are
/// dropped.
#[allow(clippy::too_many_arguments)]
pub(super) fn solve_iteration(
    geo: &StepGeometry,
    pat: &Pattern,
    system: System,
    velocity: &[[f64; 2]],
    pressure: &[f64],
    reuse: bool,
    moved: f64,
    reused: &mut Option<ReusedFactor>,
    cost: &mut Cost,
) -> Result<Vec<f64>, FemError> {
    let ts = Instant::now();
    let System {
        matrix,
        rhs: mut x,
        scale,
    } = system;
    let n = x.len();
    // Only the LU is reused: the LDLT's numeric factorisation costs about what the GMRES
    // iterations with an older one cost (9 ms against 10 of 0.8 ms at 3,400 triangles on
    // recorded A2.1 steps), the LU's two to ten times more.
    if reuse && pat.lu.is_some() {
        // GMRES starts from the current iterate (scaled): near convergence its residual is
        // small already.
        let guess: Vec<f64> = (0..n)
            .map(|d| {
                if geo.is_fixed(d) {
                    0.0
                } else if d % 3 == 2 {
                    pressure[d / 3] / scale[d]
                } else {
                    velocity[d / 3][d % 3] / scale[d]
                }
            })
            .collect();
        // An iterate that moved far since the factorisation has a matrix far from it.
        if moved > KRYLOV_MOVE_LIMIT {
            *reused = None;
        }
        let solved = solve_reusing(reused, pat, &matrix, &scale, &x, guess)?;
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
    Ok(x)
}

/// GMRES iterations beyond which the factorisation reused by `solve_reusing` is made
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
pub(super) enum Factor {
    Lu(Box<Lu<usize, f64>>),
    Ldlt(Vec<f64>),
}

impl Factor {
    pub(super) fn new(pat: &Pattern, matrix: &SparseColMat<usize, f64>) -> Result<Self, FemError> {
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
    pub(super) fn solve_in_place(&self, pat: &Pattern, v: &mut [f64]) {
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
pub(super) struct ReusedFactor {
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
        tracing::trace!("GMRES: {its} iterations, converged {converged}");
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
