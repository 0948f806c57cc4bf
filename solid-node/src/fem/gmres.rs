//! Right-preconditioned GMRES, for the Newton iterations that reuse an earlier iteration's
//! factorisation as the preconditioner.

use faer::sparse::SparseColMat;

/// out = A v for a compressed sparse column matrix.
pub(super) fn sparse_matvec(a: &SparseColMat<usize, f64>, v: &[f64], out: &mut [f64]) {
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
pub(super) fn gmres(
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

#[cfg(test)]
mod tests {
    use super::{gmres, sparse_matvec};
    use faer::sparse::{SparseColMat, Triplet};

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
