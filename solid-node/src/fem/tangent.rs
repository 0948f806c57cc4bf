//! Newton's tangent of the viscous term: the derivative of mu_app with respect to the strain
//! rate and (through the yield stress) to p'_s, and what the PSPG time scale's derivative needs.

use super::element::{strain_rate, Element};
use super::Problem;
use crate::rheology::shear_rate;

/// Newton's correction of an element: the extra matrix `e` of the viscous term and `ex` = E
/// x_k (what it adds to the right-hand side, so that the solve gives x_{k+1} directly), the
/// derivative `dmu` of the element's apparent viscosity with respect to its nine unknowns
/// (velocity part times the Newton weight; the pressure part only when the yield stress is
/// coupled), and `xk` the unknowns at the iterate.
pub(super) struct Tangent {
    pub e: [[f64; 9]; 9],
    pub ex: [f64; 9],
    pub dmu: [f64; 9],
    pub xk: [f64; 9],
}

/// Newton's correction of the viscous term: with tau = 2 mu(gamma_dot) eps, the tangent is
/// 2 mu I + 4 (mu'(gamma_dot) / gamma_dot) eps (x) eps. `yield_pressure` gives the yield
/// stress (the iterate, or the step's start when lagged), `pressure` the iterate.
#[allow(clippy::too_many_arguments)]
pub(super) fn viscous_tangent(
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

#[cfg(test)]
mod tests {
    use super::viscous_tangent;
    use crate::fem::element::{element, element_residual, element_system, strain_rate};
    use crate::fem::{Previous, Problem};
    use crate::rheology::{shear_rate, Rheology};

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
}
