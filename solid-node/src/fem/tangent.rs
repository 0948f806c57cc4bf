//! Newton's tangent of the viscous term: the derivative of mu_app with respect to the strain
//! rate and (through the yield stress) to p'_s, and what the PSPG time scale's derivative needs.

use super::element::{strain_rate, Element};
pub(super) use super::simplex::Tangent;
use super::stress::Dual;
use super::Problem;
use crate::rheology::shear_rate;
use nalgebra::SVector;

/// Newton's correction of the viscous term: with tau = 2 mu(gamma_dot) eps, the tangent is
/// 2 mu I + 4 (mu'(gamma_dot) / gamma_dot) eps (x) eps. `yield_pressure` gives the yield
/// stress (the iterate, or the step's start when lagged), `pressure` the iterate. With
/// `dual` (the element's normalised yield stress S of the stress-velocity Newton, see
/// `super::stress`) the yield part of the correction is tau_0 [psi' n (x) n - (S (x) n + n
/// (x) S) / (2 gamma_dot)] and its p'_s column tau_0' S instead; the mu(I) part and the
/// derivative of mu_app that the PSPG time scale needs stay the primal ones.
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
    dual: Option<Dual>,
) -> Tangent<9> {
    let mut xk = SVector::<f64, 9>::zeros();
    for i in 0..3 {
        xk[3 * i] = velocity[tri[i]][0];
        xk[3 * i + 1] = velocity[tri[i]][1];
        xk[3 * i + 2] = pressure[tri[i]];
    }
    let mut t = Tangent::zero(xk);
    let [exx, ezz, exz] = strain_rate(el, tri, velocity);
    let gd = shear_rate(exx, ezz, exz);
    if !(gd > 1e-14) {
        return t;
    }
    let p_mean = (yield_pressure[tri[0]] + yield_pressure[tri[1]] + yield_pressure[tri[2]]) / 3.0;
    let dmu = problem.rheology.viscosity_rate_slope(p_mean, gd);
    let coef = newton_weight * 4.0 * dmu / gd * el.measure;
    let eps = [[exx, exz], [exz, ezz]];
    // w_(i,a) = eps(N_i e_a) : eps = sum_d b_i[d] eps[a][d].
    let mut w = [0.0; 9];
    for i in 0..3 {
        for a in 0..2 {
            w[3 * i + a] = el.grad[i][0] * eps[a][0] + el.grad[i][1] * eps[a][1];
        }
    }
    // d mu / d p'_j = (d mu / d p') / 3 for each node j (the yield stress uses the element
    // mean of p'_s), zero in tension where the yield stress is clipped.
    let dmu_dp = if pressure_coupled && p_mean > 0.0 {
        problem.rheology.viscosity_pressure_slope(p_mean, gd) / 3.0
    } else {
        0.0
    };
    match dual {
        None => {
            for r in 0..9 {
                if r % 3 == 2 {
                    continue;
                }
                for c in 0..9 {
                    t.e[(r, c)] = if c % 3 == 2 {
                        2.0 * el.measure * w[r] * dmu_dp
                    } else {
                        coef * w[r] * w[c]
                    };
                }
            }
        }
        Some(s) => {
            let rh = &problem.rheology;
            // With n = 2 eps / gamma_dot, n : eps(N_i e_a) = 2 w / gamma_dot, and
            // S : eps(N_i e_a) = sigma (the same contraction with S for eps).
            let sm = [[s[0], s[2]], [s[2], s[1]]];
            let mut sigma = [0.0; 9];
            for i in 0..3 {
                for a in 0..2 {
                    sigma[3 * i + a] = el.grad[i][0] * sm[a][0] + el.grad[i][1] * sm[a][1];
                }
            }
            let tau0 = rh.yield_stress(p_mean);
            let psi_slope = rh.mobilised_fraction_slope(gd);
            let (flow_rate, flow_pressure) = rh.flow_slopes(p_mean, gd);
            let gd2 = gd * gd;
            // d tau_0 / d p'_j (the element mean: a third each), zero in tension.
            let (dtau0_dp, dflow_dp) = if pressure_coupled && p_mean > 0.0 {
                (rh.yield_stress_slope(p_mean) / 3.0, flow_pressure / 3.0)
            } else {
                (0.0, 0.0)
            };
            for r in 0..9 {
                if r % 3 == 2 {
                    continue;
                }
                for c in 0..9 {
                    t.e[(r, c)] = if c % 3 == 2 {
                        el.measure * (dtau0_dp * sigma[r] + 2.0 * w[r] * dflow_dp)
                    } else {
                        newton_weight
                            * el.measure
                            * (tau0
                                * (4.0 * psi_slope * w[r] * w[c]
                                    - (sigma[r] * w[c] + w[r] * sigma[c]))
                                / gd2
                                + 4.0 * flow_rate / gd * w[r] * w[c])
                    };
                }
            }
        }
    }
    for r in 0..9 {
        t.ex[r] = (0..9).map(|c| t.e[(r, c)] * t.xk[c]).sum();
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
    use crate::fem::element::{element, element_system, strain_rate};
    use crate::fem::simplex::element_residual;
    use crate::fem::{Previous, Problem};
    use crate::rheology::{shear_rate, AngleToSlope, BartonKjaernsli, Laws, MuI, Rheology};

    /// The largest misfit of the exact and of the partial (no PSPG term) tangent against
    /// central differences of the element residual, and m gamma_dot at x0.
    fn misfits(rheology: Rheology, x0: [f64; 9]) -> (f64, f64, f64) {
        misfits_with(rheology, rheology, x0)
    }

    /// The exact tangent's misfit when the tangent is taken from another law than the
    /// residual (to show that the check sees a missing derivative).
    fn misfit_with_tangent_of(law: Rheology, tangent_law: Rheology, x0: [f64; 9]) -> f64 {
        misfits_with(law, tangent_law, x0).0
    }

    fn misfits_with(rheology: Rheology, tangent_law: Rheology, x0: [f64; 9]) -> (f64, f64, f64) {
        let nodes = [[0.0, 0.0], [0.03, 0.004], [0.011, 0.027]];
        let tri = [0, 1, 2];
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
            element_residual(&k, &f, &nalgebra::SVector::from(*x))
        };
        let (u0, p0) = split(&x0);
        let (mu0, gd0) = mu_at(&u0, &p0);
        let m_gd = rheology.regularisation * gd0;
        let jacobian = |with_pspg: bool| {
            let tangent_problem = Problem {
                rheology: tangent_law,
                ..problem
            };
            let mut t = viscous_tangent(&tangent_problem, &el, tri, &u0, &p0, &p0, true, 1.0, None);
            if !with_pspg {
                t.dmu = nalgebra::SVector::zeros();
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
        let worst = |j: &nalgebra::SMatrix<f64, 9, 9>| {
            let mut worst: f64 = 0.0;
            for rows in [0, 2] {
                for cols in [0, 2] {
                    let top = block_max(&fd, rows, cols);
                    for r in (0..9).filter(|r| (r % 3 == 2) == (rows == 2)) {
                        for c in (0..9).filter(|c| (c % 3 == 2) == (cols == 2)) {
                            worst = worst.max((j[(r, c)] - fd[r][c]).abs() / top);
                        }
                    }
                }
            }
            worst
        };
        (worst(&jacobian(true)), worst(&jacobian(false)), m_gd)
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

    /// Unknowns on an element in the yield transition (m gamma_dot about 1).
    fn transition() -> [f64; 9] {
        [
            1.0e-3, -2.0e-4, 620.0, 1.00043e-3, -2.008e-4, 470.0, 1.00083e-3, -1.983e-4, 690.0,
        ]
    }

    /// Unknowns on a flowing element (gamma_dot 5.5 1/s, m gamma_dot 5.5e4).
    fn flowing() -> [f64; 9] {
        [1.0e-3, -2.0e-4, 620.0, 0.1, 0.01, 470.0, 0.02, 0.05, 690.0]
    }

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
        let (exact, partial, m_gd) = misfits(bingham(), transition());
        assert!((0.5..3.0).contains(&m_gd), "m gamma_dot {m_gd}");
        eprintln!(
            "largest relative misfit: exact {exact:.2e}, without the PSPG term {partial:.2e}"
        );
        assert!(exact < 5e-6, "exact tangent misfit {exact:.3e}");
        assert!(partial > 1e-3, "partial tangent misfit {partial:.3e}");
    }

    /// The mu(I) law of the tangent tests: the glass beads' rise and I_0 (Jop et al.).
    fn test_mu_i() -> MuI {
        MuI {
            friction_rise: 32.76f64.to_radians().tan() - 20.9f64.to_radians().tan(),
            inertial_number_scale: 0.279,
            grain_diameter: 0.035,
            grain_density: 2650.0,
        }
    }

    /// The Barton-Kjaernsli envelope of the tangent tests (phi_b 30, R 8, S 100 kPa, cap 60).
    fn test_barton_kjaernsli() -> BartonKjaernsli {
        BartonKjaernsli {
            basic_angle: 30f64.to_radians(),
            roughness: 8f64.to_radians(),
            strength: 1.0e5,
            max_angle: 60f64.to_radians(),
            slope: AngleToSlope::Tan,
        }
    }

    /// The laws of docs/decisions/0013 in the same check: mu(I) (Jop et al.'s glass-bead
    /// constants, d = 35 mm) added to the Bingham law, and the Barton-Kjaernsli angle (phi_b
    /// = 30, R = 8 degrees, S = 100 kPa: on the envelope at these p' of about 600 Pa, phi' =
    /// 47.8 degrees), alone and together, in the yield transition and flowing (m gamma_dot
    /// 5.5e4, I about 0.4, where the mu(I) term is most of the viscosity). Same tolerance as
    /// the Bingham law's, 5e-6; measured 6.0e-7 to 8.7e-7 in the transition, 1.9e-8 to
    /// 2.6e-8 flowing. A tangent without the mu(I) term misses the flowing element by 0.44,
    /// one without the envelope's dphi/dp' term the transition element by 0.17 (checked
    /// above 1e-2 and 1e-3): the test sees each law's derivative.
    #[test]
    fn the_exact_tangent_holds_with_the_mu_i_and_barton_kjaernsli_laws() {
        let (mu_i, bk) = (test_mu_i(), test_barton_kjaernsli());
        let with = |friction, flow| Rheology {
            laws: Laws { friction, flow },
            ..bingham()
        };
        for (name, law) in [
            ("mu(I)", with(None, Some(mu_i))),
            ("Barton-Kjaernsli", with(Some(bk), None)),
            ("both", with(Some(bk), Some(mu_i))),
        ] {
            for (state, x0) in [("transition", transition()), ("flowing", flowing())] {
                let (exact, partial, m_gd) = misfits(law, x0);
                eprintln!("{name}, {state} (m gamma_dot {m_gd:.3e}): exact {exact:.2e}, without the PSPG term {partial:.2e}");
                assert!(
                    exact < 5e-6,
                    "{name} {state}: exact tangent misfit {exact:.3e}"
                );
            }
        }
        // The same check must fail when a law's derivative is left out: the element with
        // mu(I) against the Bingham tangent (residual of the mu(I) law, tangent without
        // it), and the envelope against a tangent that takes k for d(p' k)/dp'.
        let missing_mu_i = misfit_with_tangent_of(with(None, Some(mu_i)), bingham(), flowing());
        let k_only = Rheology {
            tan_friction: bk.yield_slope(593.0),
            ..bingham()
        };
        let missing_dphi = misfit_with_tangent_of(with(Some(bk), None), k_only, transition());
        eprintln!(
            "without the mu(I) derivative {missing_mu_i:.2e}, without dphi/dp' {missing_dphi:.2e}"
        );
        assert!(missing_mu_i > 1e-2, "{missing_mu_i:.3e}");
        assert!(missing_dphi > 1e-3, "{missing_dphi:.3e}");
    }

    /// The stress-velocity tangent with the consistent S = 2 phi(gamma_dot) eps is the
    /// primal one, entry by entry (velocity and p'_s columns), to 1e-12 of the largest entry
    /// (the two evaluate the same terms in a different order; measured 1.1e-16 to 3.9e-16), for the
    /// Bingham law and with mu(I) and the Barton-Kjaernsli angle, in the transition and
    /// flowing. With S lagging behind (half the consistent S, an element passing from rigid
    /// to yielded) it differs by more than 1e-2 of the largest entry (measured 0.46-1.09) and
    /// stays symmetric in its velocity block to 1e-12: the test sees the dual variable.
    #[test]
    fn the_stress_velocity_tangent_with_the_consistent_stress_is_the_primal_one() {
        let nodes = [[0.0, 0.0], [0.03, 0.004], [0.011, 0.027]];
        let tri = [0, 1, 2];
        let el = element(&nodes, tri).unwrap();
        let (mu_i, bk) = (test_mu_i(), test_barton_kjaernsli());
        let both = Rheology {
            laws: Laws {
                friction: Some(bk),
                flow: Some(mu_i),
            },
            ..bingham()
        };
        for law in [bingham(), both] {
            for x0 in [transition(), flowing()] {
                let problem = Problem {
                    nodes: &nodes,
                    triangles: &[tri],
                    fixed: &[[false; 2]; 3],
                    pressure_fixed: &[false; 3],
                    density: 1490.0,
                    rheology: law,
                    nodal_force: &[[0.0; 2]; 3],
                    element_force: &[[0.0; 2]],
                };
                let u: Vec<[f64; 2]> = (0..3).map(|i| [x0[3 * i], x0[3 * i + 1]]).collect();
                let p: Vec<f64> = (0..3).map(|i| x0[3 * i + 2]).collect();
                let e = strain_rate(&el, tri, &u);
                let phi = law.regularised_factor(shear_rate(e[0], e[1], e[2]));
                let s = e.map(|c| 2.0 * phi * c);
                let tangent =
                    |dual| viscous_tangent(&problem, &el, tri, &u, &p, &p, true, 1.0, dual);
                let (primal, dual, lagging) = (
                    tangent(None),
                    tangent(Some(s)),
                    tangent(Some(s.map(|c| 0.5 * c))),
                );
                let top = primal.e.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                let miss = |t: &super::Tangent<9>| {
                    (0..81).fold(0.0f64, |a, k| {
                        a.max((t.e[(k / 9, k % 9)] - primal.e[(k / 9, k % 9)]).abs())
                    }) / top
                };
                let asym = (0..81)
                    .filter(|k| k / 9 % 3 != 2 && k % 9 % 3 != 2)
                    .fold(0.0f64, |a, k| {
                        a.max((lagging.e[(k / 9, k % 9)] - lagging.e[(k % 9, k / 9)]).abs())
                    })
                    / top;
                eprintln!(
                    "consistent S: {:.2e}, lagging S: {:.2e}, asymmetry {asym:.2e}",
                    miss(&dual),
                    miss(&lagging)
                );
                assert!(miss(&dual) < 1e-12, "{:.3e}", miss(&dual));
                assert!(miss(&lagging) > 1e-2, "{:.3e}", miss(&lagging));
                assert!(asym < 1e-12, "{asym:.3e}");
                assert_eq!(dual.dmu, primal.dmu);
            }
        }
    }
}
