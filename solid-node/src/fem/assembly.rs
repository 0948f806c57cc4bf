//! Assembly of the monolithic system of one Newton iteration: the sparsity pattern of a
//! mesh and its symbolic factorisations (cached while the mesh is unchanged), the element
//! systems computed in parallel and scattered in element order (so the sums, and the bytes,
//! do not depend on the thread count), the diagonal scaling, and the scaled residual norm
//! that the line searches measure.

use super::element::{element_system, element_viscosities, Element};
use super::simplex::element_residual;
use super::tangent::viscous_tangent;
use super::{FemError, LinearSolver, Numerics, Previous, Problem};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::linalg::solvers::SymbolicLu;
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::{Pair, SparseColMat, SymbolicSparseColMat};
use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;
use std::sync::Arc;

/// Index of the unknowns: 3 per node (u_x, u_z, p'_s).
pub(super) fn dof(node: usize, comp: usize) -> usize {
    3 * node + comp
}

/// The sparsity pattern of the monolithic matrix on a mesh and its symbolic LU, reused by
/// every Picard iteration of a step (the pattern depends on the mesh only).
pub(super) struct Pattern {
    pub(super) symbolic: SymbolicSparseColMat<usize>,
    /// Where each entry of the assembly (the 81 of every element in turn, then one diagonal
    /// entry per unknown) goes in the matrix's values: assembly adds into them directly.
    pub(super) slots: Vec<usize>,
    pub(super) lu: Option<SymbolicLu<usize>>,
    pub(super) cholesky: Option<SymbolicCholesky<usize>>,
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
    pub(super) pattern: Pattern,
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

pub(super) fn pattern(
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

/// The pattern of `problem`'s mesh for `solver`, from the cache when the mesh is the one it
/// was built for (most steps: a body remeshes only when it has distorted).
pub(super) fn cached_pattern(
    problem: &Problem,
    solver: LinearSolver,
    cache: &mut PatternCache,
) -> Result<Arc<PatternEntry>, FemError> {
    let n_nodes = problem.nodes.len();
    let slot = usize::from(solver == LinearSolver::Ldlt);
    Ok(match &cache.0[slot] {
        Some(c)
            if c.triangles == problem.triangles && c.n_nodes == n_nodes && c.solver == solver =>
        {
            c.clone()
        }
        _ => {
            let p = Arc::new(PatternEntry {
                triangles: problem.triangles.to_vec(),
                n_nodes,
                solver,
                pattern: pattern(n_nodes, problem.triangles, solver)?,
            });
            cache.0[slot] = Some(p.clone());
            p
        }
    })
}

/// What an iteration's matrix is made of.
pub(super) struct Linearisation<'a> {
    /// The yield stress's p'_s: the iterate's, or the step's start when lagged.
    pub yield_pressure: &'a [f64],
    /// Newton (the viscous tangent added) rather than Picard.
    pub newton: bool,
    /// Weight of the strain-rate derivative in the tangent.
    pub weight: f64,
    /// The symmetric (LDLT) form: no d mu / d p' term, the PSPG inertia on the right-hand side.
    pub symmetric: bool,
    /// The yield stress from the iterate (d mu / d p' in the tangent, if not symmetric).
    pub pressure_coupled: bool,
    /// The PSPG time scale's derivative in the tangent (the exact Jacobian).
    pub pspg_tangent: bool,
    /// The stress-velocity Newton's normalised yield stress per element (`super::stress`),
    /// or None for the primal tangent.
    pub dual: Option<&'a [super::stress::Dual]>,
}

/// The scaled system D A D y = D b of one iteration (x = D y).
pub(super) struct System {
    pub matrix: SparseColMat<usize, f64>,
    /// D b.
    pub rhs: Vec<f64>,
    /// D.
    pub scale: Vec<f64>,
}

/// The geometry and the time integration of a step, shared by its iterations.
pub(super) struct StepGeometry<'a> {
    pub problem: &'a Problem<'a>,
    pub prev: &'a Previous<'a>,
    pub elements: Vec<Element>,
    /// Nodes that belong to a triangle (the others move ballistically).
    pub has_element: Vec<bool>,
    /// Bossak-Newmark for a first-order (velocity) system: a^{n+1} = (u^{n+1} - u^n)/(gamma
    /// dt) - (1 - gamma)/gamma a^n, inertia rho [(1 - alpha) a^{n+1} + alpha a^n].
    pub gamma: f64,
    pub c_mass: f64,
    pub c_acc: f64,
    pub dt: f64,
    /// The residual shift s of a continuation stage (`fem::continuation`): the stage solves
    /// R(x) = s, 3 rows per node, unscaled. None: the step's own equations R(x) = 0.
    pub shift: Option<Vec<f64>>,
}

impl<'a> StepGeometry<'a> {
    pub fn new(
        problem: &'a Problem<'a>,
        prev: &'a Previous<'a>,
        numerics: &Numerics,
        dt: f64,
    ) -> Result<Self, FemError> {
        let n_nodes = problem.nodes.len();
        let elements: Vec<Element> = problem
            .triangles
            .iter()
            .enumerate()
            .map(|(e, &t)| super::element::element(problem.nodes, t).ok_or(FemError::BadElement(e)))
            .collect::<Result<_, _>>()?;
        let mut has_element = vec![false; n_nodes];
        for t in problem.triangles {
            for &i in t {
                has_element[i] = true;
            }
        }
        let alpha = numerics.bossak_alpha;
        let gamma = 0.5 - alpha;
        Ok(StepGeometry {
            problem,
            prev,
            elements,
            has_element,
            gamma,
            c_mass: (1.0 - alpha) / (gamma * dt),
            c_acc: (1.0 - alpha) * (1.0 - gamma) / gamma - alpha,
            dt,
            shift: None,
        })
    }

    /// Whether unknown `d` is prescribed (zero): a fixed velocity component, a free-surface
    /// p'_s, or a node outside every element.
    pub fn is_fixed(&self, d: usize) -> bool {
        let node = d / 3;
        match d % 3 {
            2 => self.problem.pressure_fixed[node] || !self.has_element[node],
            c => self.problem.fixed[node][c] || !self.has_element[node],
        }
    }
}

/// Assemble and scale the system of one iteration at the iterate (velocity, pressure).
pub(super) fn assemble(
    geo: &StepGeometry,
    pat: &Pattern,
    velocity: &[[f64; 2]],
    pressure: &[f64],
    lin: &Linearisation,
) -> System {
    let problem = geo.problem;
    let n_nodes = problem.nodes.len();
    let elements = &geo.elements;
    let (viscosity, _) = element_viscosities(problem, elements, velocity, lin.yield_pressure);
    // Element matrices (9x9, rows/cols ordered node-major: ux, uz, p) and right-hand sides,
    // computed in parallel and collected in element order.
    let blocks: Vec<(SMatrix<f64, 9, 9>, SVector<f64, 9>)> = elements
        .par_iter()
        .zip(problem.triangles.par_iter())
        .zip(viscosity.par_iter())
        .enumerate()
        .map(|(e, ((el, tri), &mu))| {
            let tangent = lin.newton.then(|| {
                let mut t = viscous_tangent(
                    problem,
                    el,
                    *tri,
                    velocity,
                    lin.yield_pressure,
                    pressure,
                    lin.pressure_coupled && !lin.symmetric,
                    lin.weight,
                    lin.dual.map(|d| d[e]),
                );
                if !lin.pspg_tangent {
                    t.dmu = SVector::zeros();
                }
                t
            });
            element_system(
                problem,
                geo.prev,
                el,
                *tri,
                mu,
                problem.element_force[e],
                geo.c_mass,
                geo.c_acc,
                geo.dt,
                tangent,
                lin.symmetric,
                Some(velocity),
            )
        })
        .collect();
    let mut values = vec![0.0; pat.symbolic.row_idx().len()];
    let mut rhs = vec![0.0; 3 * n_nodes];
    // Diagonal scaling D A D y = D b, x = D y: velocity unknowns by 1/sqrt(K_ii), the
    // pressure of a node by sqrt(K)/h. The viscosity spans many decades between yielded
    // and rigid material; scaled, every block is of order one, so the LU's pivoting keeps
    // to the fill-reducing order and the solve keeps its accuracy.
    let mut diag_u = vec![0.0; n_nodes];
    let mut node_area = vec![0.0; n_nodes];
    for ((mat, _), (tri, el)) in blocks.iter().zip(problem.triangles.iter().zip(elements)) {
        for (li, &i) in tri.iter().enumerate() {
            diag_u[i] += 0.5 * (mat[(3 * li, 3 * li)] + mat[(3 * li + 1, 3 * li + 1)]);
            node_area[i] += el.measure / 3.0;
        }
    }
    let scale: Vec<f64> = (0..3 * n_nodes)
        .map(|d| {
            let node = d / 3;
            let k = diag_u[node];
            if !(k > 0.0) || geo.is_fixed(d) {
                1.0
            } else if d % 3 == 2 {
                // h^2 ~ the area around the node (about 2 triangles' worth).
                k.sqrt() / (2.0 * node_area[node]).sqrt()
            } else {
                1.0 / k.sqrt()
            }
        })
        .collect();
    // The entries come in the order of `Pattern::slots`.
    let mut entry = 0;
    for ((mat, vec), tri) in blocks.iter().zip(problem.triangles) {
        for (li, &i) in tri.iter().enumerate() {
            for ci in 0..3 {
                let row = dof(i, ci);
                let r = 3 * li + ci;
                if !geo.is_fixed(row) {
                    rhs[row] += vec[r];
                }
                for (lj, &j) in tri.iter().enumerate() {
                    for cj in 0..3 {
                        let col = dof(j, cj);
                        // Prescribed values are all zero: drop fixed rows and columns.
                        let v = if geo.is_fixed(row) || geo.is_fixed(col) {
                            0.0
                        } else {
                            mat[(r, 3 * lj + cj)] * scale[row] * scale[col]
                        };
                        values[pat.slots[entry]] += v;
                        entry += 1;
                    }
                }
            }
        }
    }
    for d in 0..3 * n_nodes {
        values[pat.slots[entry]] += if geo.is_fixed(d) { 1.0 } else { 0.0 };
        entry += 1;
    }
    let matrix = SparseColMat::new(pat.symbolic.clone(), values);
    // A continuation stage solves R(x) = s: its Newton system is the step's, with s added to
    // the right-hand side (J x_new = J x - R(x) + s).
    if let Some(shift) = &geo.shift {
        for (d, s) in shift.iter().enumerate() {
            if !geo.is_fixed(d) {
                rhs[d] += s;
            }
        }
    }
    // The scaled right-hand side.
    let rhs: Vec<f64> = (0..3 * n_nodes).map(|i| rhs[i] * scale[i]).collect();
    System { matrix, rhs, scale }
}

/// The scaled residual norm |D (K(x) x - f(x))| of the discrete equations at the iterate x =
/// (velocity, pressure), with the yield stress from the iterate (`yield_from_iterate`, the
/// residual whose Jacobian is the exact tangent) or from the start of the step (lagged).
/// Fixed rows do not count.
pub(super) fn residual_norm(
    geo: &StepGeometry,
    velocity: &[[f64; 2]],
    pressure: &[f64],
    scale: &[f64],
    yield_from_iterate: bool,
) -> f64 {
    residual_vector(geo, velocity, pressure, yield_from_iterate)
        .iter()
        .enumerate()
        .filter(|&(d, _)| !geo.is_fixed(d))
        .map(|(d, r)| (r * scale[d]).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The step's convergence measure: the scaled residual |D R(x)| of the step's own discrete
/// equations at x = (velocity, pressure), the yield stress from the iterate's p'_s (or from
/// the start of the step for a lagged attempt), D the diagonal scaling of [`assemble`] taken
/// from the secant (Picard) matrix at x, so that the measure is the same whichever tangent an
/// attempt iterates with. Fixed rows do not count. One pass over the elements, as
/// [`residual_norm`].
pub(super) fn scaled_residual(
    geo: &StepGeometry,
    velocity: &[[f64; 2]],
    pressure: &[f64],
    yield_from_iterate: bool,
) -> f64 {
    let (residual, diag_u, node_area) =
        residual_and_diagonal(geo, velocity, pressure, yield_from_iterate);
    residual
        .iter()
        .enumerate()
        .filter(|&(d, _)| !geo.is_fixed(d))
        .map(|(d, r)| {
            let node = d / 3;
            let k = diag_u[node];
            let scale = if !(k > 0.0) {
                1.0
            } else if d % 3 == 2 {
                k.sqrt() / (2.0 * node_area[node]).sqrt()
            } else {
                1.0 / k.sqrt()
            };
            (r * scale).powi(2)
        })
        .sum::<f64>()
        .sqrt()
}

/// The residual K(x) x - f(x) of the discrete equations at the iterate x, 3 rows per node
/// (see [`residual_norm`]), less the continuation stage's shift when there is one.
pub(super) fn residual_vector(
    geo: &StepGeometry,
    velocity: &[[f64; 2]],
    pressure: &[f64],
    yield_from_iterate: bool,
) -> Vec<f64> {
    residual_and_diagonal(geo, velocity, pressure, yield_from_iterate).0
}

/// [`residual_vector`], with the nodes' velocity diagonal of the secant matrix (the mean of
/// its two velocity entries, as [`assemble`] scales by) and the nodes' areas.
fn residual_and_diagonal(
    geo: &StepGeometry,
    velocity: &[[f64; 2]],
    pressure: &[f64],
    yield_from_iterate: bool,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (problem, prev, elements) = (geo.problem, geo.prev, &geo.elements);
    let yield_pressure = if yield_from_iterate {
        pressure
    } else {
        prev.pressure
    };
    let (viscosity, _) = element_viscosities(problem, elements, velocity, yield_pressure);
    let element_residuals: Vec<(SVector<f64, 9>, [f64; 3])> = elements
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
                geo.c_mass,
                geo.c_acc,
                geo.dt,
                None,
                false,
                None,
            );
            let mut x = SVector::<f64, 9>::zeros();
            for (li, &i) in tri.iter().enumerate() {
                x[3 * li] = velocity[i][0];
                x[3 * li + 1] = velocity[i][1];
                x[3 * li + 2] = pressure[i];
            }
            let diag =
                [0, 1, 2].map(|li| 0.5 * (k[(3 * li, 3 * li)] + k[(3 * li + 1, 3 * li + 1)]));
            (element_residual(&k, &f, &x), diag)
        })
        .collect();
    let n_nodes = problem.nodes.len();
    let mut residual = vec![0.0; 3 * n_nodes];
    let mut diag_u = vec![0.0; n_nodes];
    let mut node_area = vec![0.0; n_nodes];
    for (((r, diag), tri), el) in element_residuals
        .iter()
        .zip(problem.triangles)
        .zip(elements.iter())
    {
        for (li, &i) in tri.iter().enumerate() {
            for c in 0..3 {
                residual[dof(i, c)] += r[3 * li + c];
            }
            diag_u[i] += diag[li];
            node_area[i] += el.measure / 3.0;
        }
    }
    if let Some(shift) = &geo.shift {
        for (r, s) in residual.iter_mut().zip(shift) {
            *r -= s;
        }
    }
    (residual, diag_u, node_area)
}
