//! The effective pressure of a body held at rest (the rigid rockfill, the initial state).

use super::element::element;
use super::FemError;
use faer::linalg::solvers::Solve;
use faer::sparse::SparseColMat;
use faer::Mat;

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
            rhs[tri[i]] += el.measure * (el.grad[i][0] * f[0] + el.grad[i][1] * f[1]);
            for j in 0..3 {
                if fixed(tri[j], &has_element) {
                    continue;
                }
                let v =
                    el.measure * (el.grad[i][0] * el.grad[j][0] + el.grad[i][1] * el.grad[j][1]);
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
