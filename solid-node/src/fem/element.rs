//! One element of the P1-P1 (u_s, p'_s) discretisation: its geometry, strain rate, apparent
//! viscosity and its 9x9 system (lumped Bossak inertia, viscous term, PSPG), and the
//! element residual that the line search measures.

use super::tangent::Tangent;
use super::{Previous, Problem};
use crate::rheology::shear_rate;
use rayon::prelude::*;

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

/// The element residual K x - f of an element system at its unknowns x.
pub(super) fn element_residual(k: &[[f64; 9]; 9], f: &[f64; 9], x: [f64; 9]) -> [f64; 9] {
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
pub(super) fn element_system(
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
