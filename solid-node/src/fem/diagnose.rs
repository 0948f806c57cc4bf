//! A debugging aid (`tracing`'s debug level): where an exact line search found no decrease,
//! the rows whose scaled residual grew most over the shortest step, and, for the elements
//! of their nodes, the shear rate at the iterate, at the shortest step, at the full Newton
//! step and its least value between (a strain rate the step sends through zero), with
//! p'_s; and the rate of the scaled residual along the direction at steps 1e-8 to 1e-2
//! (-1 where the Jacobian is exact and the linearisation holds). This is what located the
//! B2a.3 impact step's failure (docs/nonlinear-solver.md).

use super::assembly::StepGeometry;

/// Print the diagnosis of a line search that found no decrease down to `length`.
pub(super) fn line_search_failure(
    geo: &StepGeometry,
    velocity: &[[f64; 2]],
    pressure: &[f64],
    new_velocity: &[[f64; 2]],
    new_pressure: &[f64],
    merit: &[f64],
    length: f64,
) {
    use super::assembly::residual_vector;
    use super::element::strain_rate;
    use crate::rheology::shear_rate;
    let n = velocity.len();
    let at = |l: f64| {
        let v: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                [
                    velocity[i][0] + l * (new_velocity[i][0] - velocity[i][0]),
                    velocity[i][1] + l * (new_velocity[i][1] - velocity[i][1]),
                ]
            })
            .collect();
        let p: Vec<f64> = (0..n)
            .map(|i| pressure[i] + l * (new_pressure[i] - pressure[i]))
            .collect();
        (v, p)
    };
    let (v0, p0) = at(0.0);
    let (v1, p1) = at(length);
    let r0 = residual_vector(geo, &v0, &p0, true);
    let r1 = residual_vector(geo, &v1, &p1, true);
    let mut inc: Vec<(f64, usize)> = (0..3 * n)
        .filter(|&d| !geo.is_fixed(d))
        .map(|d| ((r1[d] * merit[d]).powi(2) - (r0[d] * merit[d]).powi(2), d))
        .collect();
    inc.sort_by(|a, b| b.0.total_cmp(&a.0));
    let tot0: f64 = (0..3 * n)
        .filter(|&d| !geo.is_fixed(d))
        .map(|d| (r0[d] * merit[d]).powi(2))
        .sum();
    tracing::debug!("   merit^2 at 0 {tot0:.3e}; largest increases:");
    // The rate of the merit along the direction, by one-sided differences: -1 for the
    // exact Jacobian (d/ds |D R| = -|D R|); another value is a missing tangent term.
    for s in [1e-8, 1e-6, 1e-4, 1e-2] {
        let (vs, ps) = at(s);
        let rs = residual_vector(geo, &vs, &ps, true);
        let tot: f64 = (0..3 * n)
            .filter(|&d| !geo.is_fixed(d))
            .map(|d| (rs[d] * merit[d]).powi(2))
            .sum();
        tracing::debug!(
            "   rate at s = {s:.0e}: {:.4}",
            (tot.sqrt() - tot0.sqrt()) / (s * tot0.sqrt())
        );
    }
    for &(x, d) in inc.iter().take(8) {
        let node = d / 3;
        tracing::debug!(
            "    dof {d} (node {node} comp {}) at {:?}: +{x:.3e} (r0 {:.3e} r1 {:.3e}) pfixed {}",
            d % 3,
            geo.problem.nodes[node],
            r0[d] * merit[d],
            r1[d] * merit[d],
            geo.problem.pressure_fixed[node]
        );
        for (e, t) in geo
            .problem
            .triangles
            .iter()
            .enumerate()
            .filter(|(_, t)| t.contains(&node))
        {
            let el = &geo.elements[e];
            let g = |v: &[[f64; 2]]| {
                let [a, b, c] = strain_rate(el, *t, v);
                shear_rate(a, b, c)
            };
            let (vf, _) = at(1.0);
            let mut gmin = f64::INFINITY;
            let mut smin = 0.0;
            for k in 0..=64 {
                let (vk, _) = at(k as f64 / 64.0 * length);
                let gk = g(&vk);
                if gk < gmin {
                    gmin = gk;
                    smin = k as f64 / 64.0 * length;
                }
            }
            let pm = |p: &[f64]| (p[t[0]] + p[t[1]] + p[t[2]]) / 3.0;
            tracing::debug!("      el {e}: gd {:.2e} -> {:.2e} (full {:.2e}), min {:.2e} at {smin:.4}; p'mean {:.1} -> {:.1}", g(&v0), g(&v1), g(&vf), gmin, pm(&p0), pm(&p1));
        }
    }
}
