//! The normalised yield stress S of the stress-velocity (primal-dual) Newton
//! ([`super::NewtonLinearisation::StressVelocity`]; Rudi, Shih and Stadler, G-cubed 2020).
//!
//! The yield part of the regularised law is tau_0 S with S = psi(gamma_dot) n, n = 2 eps /
//! gamma_dot (|n| = 1 in the norm |A| = sqrt(A : A / 2), in which gamma_dot = |2 eps|) and
//! psi = 1 - exp(-m gamma_dot), so |S| <= 1. Written as the equation
//!
//! ```text
//! F(S, eps) = gamma_dot S - 2 psi(gamma_dot) eps = 0
//! ```
//!
//! with S an unknown of its own, Newton's linearisation at (eps_k, S_k) gives (with
//! d gamma_dot = n : d eps)
//!
//! ```text
//! dS = (psi_k n_k - S_k) + 2 phi_k d eps + (psi'_k n_k - S_k / gamma_dot_k) (n_k : d eps),
//! ```
//!
//! phi = psi / gamma_dot. Put into the momentum rows, S_k + dS replaces S_k: the right-hand
//! side is that of the primal residual (the yield stress from psi_k n_k, the iterate's), and
//! the yield part of the tangent is tau_0 [2 phi I + psi' n (x) n - (S (x) n) / gamma_dot],
//! symmetrised as Rudi et al. do (the S (x) n term halved into S (x) n + n (x) S). With S_k =
//! psi_k n_k it is the primal tangent tau_0 [2 phi I + (psi' - phi) n (x) n]; where S lags
//! behind the strain rate (an element passing from rigid to yielded within a few
//! iterations, S : n / 2 < psi), the tangent keeps more of its stiffness along n than the
//! primal one, whose stiffness along n on the law's plateau is only that of tau_0 psi' +
//! mu_s (psi' = m exp(-m gamma_dot) vanishing there). The
//! p'_s coupling of the yield stress linearises the product tau_0(p') S as tau_0' S_k dp'.
//!
//! S is per element (P1 velocities: one strain rate an element), condensed element by
//! element, so the global system keeps its size and pattern. After each iteration S moves
//! with the accepted step length along dS and is scaled back to |S| <= 1.

use super::element::{strain_rate, Element};
use super::Problem;
use crate::rheology::shear_rate;
use rayon::prelude::*;

/// S = (S_xx, S_zz, S_xz) of one element \[1\].
pub(super) type Dual = [f64; 3];

/// Below this shear rate n is undefined: the tangent there is the Picard one (as the primal
/// tangent's), and dS = (2 phi(0) eps_k - S_k) + 2 m d eps, the law's linear limit.
const RATE_FLOOR: f64 = 1e-14;

/// |S| = sqrt(S : S / 2), in which |n| = 1.
pub(super) fn norm(s: Dual) -> f64 {
    (0.5 * (s[0] * s[0] + s[1] * s[1] + 2.0 * s[2] * s[2])).sqrt()
}

/// The consistent S = 2 phi(gamma_dot) eps of every element at `velocity` (what the primal
/// law gives; the attempt starts from it, so its first iteration is the primal Newton's).
pub(super) fn consistent(
    problem: &Problem,
    elements: &[Element],
    velocity: &[[f64; 2]],
) -> Vec<Dual> {
    elements
        .par_iter()
        .zip(problem.triangles.par_iter())
        .map(|(el, &tri)| {
            let e = strain_rate(el, tri, velocity);
            let phi = problem
                .rheology
                .regularised_factor(shear_rate(e[0], e[1], e[2]));
            project(e.map(|c| 2.0 * phi * c))
        })
        .collect()
}

/// S scaled back into the unit ball, |S| <= 1.
fn project(s: Dual) -> Dual {
    let n = norm(s);
    if n > 1.0 {
        s.map(|c| c / n)
    } else {
        s
    }
}

/// The linearised dual update dS of one element from its strain rate at the iterate `e` and
/// the strain-rate change `de` of the Newton step (see the module's formula).
pub(super) fn increment(problem: &Problem, s: Dual, e: [f64; 3], de: [f64; 3]) -> Dual {
    let rh = &problem.rheology;
    let gd = shear_rate(e[0], e[1], e[2]);
    let phi = rh.regularised_factor(gd);
    let mut ds = [0.0; 3];
    for c in 0..3 {
        ds[c] = 2.0 * phi * (e[c] + de[c]) - s[c];
    }
    if gd > RATE_FLOOR {
        let n = e.map(|c| 2.0 * c / gd);
        let n_de = n[0] * de[0] + n[1] * de[1] + 2.0 * n[2] * de[2];
        let psi_slope = rh.mobilised_fraction_slope(gd);
        for c in 0..3 {
            ds[c] += (psi_slope * n[c] - s[c] / gd) * n_de;
        }
    }
    ds
}

/// Move every element's S by `length` times its Newton increment from `velocity` (the
/// iterate) towards `new_velocity` (the full Newton step's solution), then scale it back to
/// |S| <= 1.
pub(super) fn update(
    problem: &Problem,
    elements: &[Element],
    velocity: &[[f64; 2]],
    new_velocity: &[[f64; 2]],
    length: f64,
    dual: &mut [Dual],
) {
    dual.par_iter_mut()
        .zip(elements.par_iter())
        .zip(problem.triangles.par_iter())
        .for_each(|((s, el), &tri)| {
            let e = strain_rate(el, tri, velocity);
            let e_new = strain_rate(el, tri, new_velocity);
            let de = [e_new[0] - e[0], e_new[1] - e[1], e_new[2] - e[2]];
            let ds = increment(problem, *s, e, de);
            *s = project([
                s[0] + length * ds[0],
                s[1] + length * ds[1],
                s[2] + length * ds[2],
            ]);
        });
}

/// How far the carried S is from the consistent one at `velocity` (a debugging aid of
/// `tracing`'s trace level): the largest |S - 2 phi eps| and the elements where it exceeds 0.1.
pub(super) fn lag(
    problem: &Problem,
    elements: &[Element],
    velocity: &[[f64; 2]],
    dual: &[Dual],
) -> (f64, usize) {
    let at = consistent(problem, elements, velocity);
    dual.iter().zip(&at).fold((0.0f64, 0), |(top, n), (s, c)| {
        let d = norm([s[0] - c[0], s[1] - c[1], s[2] - c[2]]);
        (top.max(d), n + usize::from(d > 0.1))
    })
}

#[cfg(test)]
mod tests {
    use super::{increment, norm, project};
    use crate::fem::Problem;
    use crate::rheology::{shear_rate, Rheology};

    fn problem_with(rheology: Rheology) -> Problem<'static> {
        Problem {
            nodes: &[],
            triangles: &[],
            fixed: &[],
            pressure_fixed: &[],
            density: 1490.0,
            rheology,
            nodal_force: &[],
            element_force: &[],
        }
    }

    fn bingham() -> Rheology {
        Rheology {
            fluidised_viscosity: 50.0,
            regularisation: 1.0e4,
            tan_friction: 41f64.to_radians().tan(),
            cohesion: 0.0,
            laws: Default::default(),
        }
    }

    /// The consistent S(eps) = 2 phi(gamma_dot) eps of the law.
    fn consistent_at(rh: &Rheology, e: [f64; 3]) -> [f64; 3] {
        let phi = rh.regularised_factor(shear_rate(e[0], e[1], e[2]));
        e.map(|c| 2.0 * phi * c)
    }

    /// From the consistent S_k, S_k + dS is Newton's linearisation of S(eps) at eps_k: it
    /// agrees with S(eps_k + t de) to second order in t. At t = 1e-2 (strain-rate changes of
    /// 0.2-0.7 % of eps_k's components) the misfit must be below 1e-2 of |dS| (measured
    /// 2.0e-3 in the transition, m gamma_dot = 1, and 4.1e-3 on the plateau, m gamma_dot =
    /// 50), and halving t must divide it by four (ratio in [3.5, 4.5]; measured 4.000 and
    /// 4.004): a wrong or missing first-order term would leave a first-order misfit, ratio 2.
    #[test]
    fn the_dual_increment_is_the_linearisation_of_the_law() {
        let rh = bingham();
        let p = problem_with(rh);
        for e in [[3.0e-5, -3.0e-5, 4.0e-5], [1.5e-3, -1.5e-3, 2.0e-3]] {
            let de = [2.0e-1 * e[0], 5.0e-1 * e[1], -7.0e-1 * e[2]];
            let s_k = consistent_at(&rh, e);
            let misfit = |t: f64| {
                let d = de.map(|c| t * c);
                let ds = increment(&p, s_k, e, d);
                let exact = consistent_at(&rh, [e[0] + d[0], e[1] + d[1], e[2] + d[2]]);
                let miss = [
                    s_k[0] + ds[0] - exact[0],
                    s_k[1] + ds[1] - exact[1],
                    s_k[2] + ds[2] - exact[2],
                ];
                (norm(miss), norm(ds))
            };
            let (m1, size) = misfit(1e-2);
            let (m2, _) = misfit(5e-3);
            eprintln!(
                "m gamma_dot {:.2}: misfit {:.3e} of |dS| {size:.3e}, ratio {:.3}",
                rh.regularisation * shear_rate(e[0], e[1], e[2]),
                m1 / size,
                m1 / m2
            );
            assert!(m1 < 1e-2 * size, "misfit {m1:.3e} of {size:.3e}");
            assert!((3.5..4.5).contains(&(m1 / m2)), "ratio {}", m1 / m2);
        }
    }

    /// The projection keeps S in the unit ball and leaves it alone inside.
    #[test]
    fn the_projection_scales_s_back_to_the_unit_ball() {
        let s = project([1.2, -0.4, 0.9]);
        assert!((norm(s) - 1.0).abs() < 1e-15, "{}", norm(s));
        // Direction kept: proportional to the input.
        assert!((s[0] / s[2] - 1.2 / 0.9).abs() < 1e-14);
        assert_eq!(project([0.3, -0.3, 0.2]), [0.3, -0.3, 0.2]);
    }
}
