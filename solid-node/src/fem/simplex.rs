//! The P1 simplex of the P1-P1 (u_s, p'_s) discretisation in D dimensions, one source for the
//! triangle (D = 2) and the tetrahedron (D = 3): its geometry (measure and the gradients of
//! its N = D + 1 linear shape functions), the velocity gradient of a P1 field on it, and its
//! element system of M = N (D + 1) unknowns, node-major (the D velocity components of a node,
//! then its p'_s).
//!
//! Only the geometry differs between the two dimensions; the system is written once. Its
//! sums run in the order the triangle's were first written in, so that the triangle's bits
//! do not depend on the code being generic.

use nalgebra::{SMatrix, SVector};

/// A P1 simplex: its measure (area in 2D, volume in 3D) \[m^D\] and the gradients of its
/// linear shape functions \[1/m\].
#[derive(Debug, Clone, Copy)]
pub struct Simplex<const D: usize, const N: usize> {
    pub measure: f64,
    pub grad: [SVector<f64, D>; N],
}

/// The triangle of the 2D body.
pub type Triangle = Simplex<2, 3>;
/// The tetrahedron of the 3D body.
pub type Tetrahedron = Simplex<3, 4>;

/// `x . y`, the first product first (as the triangle's code wrote `x0 y0 + x1 y1`).
#[inline]
pub(crate) fn dot<const D: usize>(x: &[f64], y: &[f64]) -> f64 {
    let mut s = x[0] * y[0];
    for d in 1..D {
        s += x[d] * y[d];
    }
    s
}

impl Triangle {
    /// The triangle (a, b, c), counter-clockwise; None when its area is not positive.
    pub fn new([a, b, c]: [[f64; 2]; 3]) -> Option<Self> {
        let two_area = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
        if !(two_area > 0.0) {
            return None;
        }
        let p = [a, b, c];
        let grad = std::array::from_fn(|i| {
            let (j, k) = (p[(i + 1) % 3], p[(i + 2) % 3]);
            SVector::from([(j[1] - k[1]) / two_area, (k[0] - j[0]) / two_area])
        });
        Some(Simplex {
            measure: 0.5 * two_area,
            grad,
        })
    }
}

impl Tetrahedron {
    /// The tetrahedron (a, b, c, d) with `(b - a) . ((c - a) x (d - a)) > 0`; None when its
    /// volume is not positive.
    pub fn new([a, b, c, d]: [[f64; 3]; 4]) -> Option<Self> {
        let edge = |p: [f64; 3]| SVector::<f64, 3>::from([p[0] - a[0], p[1] - a[1], p[2] - a[2]]);
        let (e1, e2, e3) = (edge(b), edge(c), edge(d));
        let six_volume = e1.dot(&e2.cross(&e3));
        if !(six_volume > 0.0) {
            return None;
        }
        // The rows of the inverse of [e1 e2 e3] are the gradients of the shape functions of
        // b, c and d; a's is minus their sum (the four sum to one).
        let gb = e2.cross(&e3) / six_volume;
        let gc = e3.cross(&e1) / six_volume;
        let gd = e1.cross(&e2) / six_volume;
        Some(Simplex {
            measure: six_volume / 6.0,
            grad: [-(gb + gc + gd), gb, gc, gd],
        })
    }
}

impl<const D: usize, const N: usize> Simplex<D, N> {
    /// The square of the side of the regular simplex of this measure \[m2\]: the element
    /// size of the PSPG time scale (the equilateral triangle's 4 A / sqrt(3); the regular
    /// tetrahedron's (6 sqrt(2) V)^(2/3)).
    #[inline]
    pub fn size_squared(&self) -> f64 {
        match D {
            2 => 4.0 * self.measure / 3f64.sqrt(),
            _ => (6.0 * 2f64.sqrt() * self.measure).powf(2.0 / 3.0),
        }
    }

    /// The velocity gradient `g[(a, b)] = d u_a / d x_b` of the P1 field with the nodal
    /// values `velocity` \[1/s\].
    pub fn velocity_gradient(&self, velocity: &[[f64; D]; N]) -> SMatrix<f64, D, D> {
        let mut g = SMatrix::<f64, D, D>::zeros();
        for k in 0..N {
            let u = velocity[k];
            for a in 0..D {
                for b in 0..D {
                    g[(a, b)] += u[a] * self.grad[k][b];
                }
            }
        }
        g
    }
}

/// What an element's system needs of its nodes and of the step, gathered by the caller.
#[derive(Debug, Clone, Copy)]
pub struct SimplexLoads<const D: usize, const N: usize> {
    /// Body force per unit volume at the element's nodes \[N/m3\] (gravity and drag).
    pub nodal_force: [[f64; D]; N],
    /// Body force per unit volume constant on the element \[N/m3\] (the pore-pressure
    /// gradient term).
    pub element_force: [f64; D],
    /// Velocity and acceleration of the element's nodes at the start of the step.
    pub velocity: [[f64; D]; N],
    pub acceleration: [[f64; D]; N],
}

/// The step's constants of the element system: bulk density rho_s \[kg/m3\], the Bossak
/// coefficients of u^{n+1} and a^n in the inertia, and the time step \[s\].
#[derive(Debug, Clone, Copy)]
pub struct StepConstants {
    pub density: f64,
    pub c_mass: f64,
    pub c_acc: f64,
    pub dt: f64,
}

/// Newton's correction of an element's viscous term (see `super::tangent`): the extra
/// matrix `e`, `ex` = E x_k, the derivative `dmu` of the element's apparent viscosity with
/// respect to its unknowns, and `xk` the unknowns at the iterate.
#[derive(Debug, Clone, Copy)]
pub struct Tangent<const M: usize> {
    pub e: SMatrix<f64, M, M>,
    pub ex: SVector<f64, M>,
    pub dmu: SVector<f64, M>,
    pub xk: SVector<f64, M>,
}

impl<const M: usize> Tangent<M> {
    /// No correction, at the unknowns `xk`.
    pub fn zero(xk: SVector<f64, M>) -> Self {
        Tangent {
            e: SMatrix::zeros(),
            ex: SVector::zeros(),
            dmu: SVector::zeros(),
            xk,
        }
    }
}

/// The element residual K x - f of an element system at its unknowns x.
pub fn element_residual<const M: usize>(
    k: &SMatrix<f64, M, M>,
    f: &SVector<f64, M>,
    x: &SVector<f64, M>,
) -> SVector<f64, M> {
    SVector::from_fn(|a, _| (0..M).map(|b| k[(a, b)] * x[b]).sum::<f64>() - f[a])
}

/// The element matrix and right-hand side. Momentum rows: lumped Bossak inertia, viscous 2
/// mu eps:eps, -p div v, body forces. Continuity rows, multiplied by -1 so that the system is
/// symmetric apart from the PSPG inertia coupling: -q div u - tau grad q.(rho a + grad p - f).
/// `mu` is the element's apparent viscosity. With `symmetric` and the iterate's nodal
/// velocities `iterate`, the PSPG inertia coupling goes to the right-hand side (the LDLT
/// form); `tangent` adds Newton's correction.
#[allow(clippy::too_many_arguments)]
pub fn simplex_system<const D: usize, const N: usize, const M: usize>(
    el: &Simplex<D, N>,
    loads: &SimplexLoads<D, N>,
    step: &StepConstants,
    mu: f64,
    tangent: Option<Tangent<M>>,
    symmetric: bool,
    iterate: Option<&[[f64; D]; N]>,
) -> (SMatrix<f64, M, M>, SVector<f64, M>) {
    const { assert!(N == D + 1 && M == N * N) };
    let StepConstants {
        density: rho,
        c_mass,
        c_acc,
        dt,
    } = *step;
    let n = N as f64;
    let a = el.measure;
    let b = &el.grad;
    // PSPG time scale from the local apparent viscosity, which spans orders of magnitude:
    // tau = (rho / dt + 4 mu / h^2)^-1, h the side of the regular simplex of this measure.
    let h2 = el.size_squared();
    let tau = 1.0 / (rho / dt + 4.0 * mu / h2);
    let mut k = SMatrix::<f64, M, M>::zeros();
    let mut f = SVector::<f64, M>::zeros();
    let mut f_mean = loads.element_force;
    for force in &loads.nodal_force {
        for c in 0..D {
            f_mean[c] += force[c] / n;
        }
    }
    // f + rho (c_mass u^n + c_acc a^n): the known part of the element's momentum residual.
    let mut known = f_mean;
    for (u, acc) in loads.velocity.iter().zip(&loads.acceleration) {
        for c in 0..D {
            known[c] += rho * (c_mass * u[c] + c_acc * acc[c]) / n;
        }
    }
    // Unknown of node i's component c (c = D: its p'_s).
    let at = |i: usize, c: usize| N * i + c;
    for i in 0..N {
        let m_i = rho * a / n;
        for c in 0..D {
            let r = at(i, c);
            k[(r, r)] += m_i * c_mass;
            f[r] += a / n * (loads.nodal_force[i][c] + loads.element_force[c])
                + m_i * (c_mass * loads.velocity[i][c] + c_acc * loads.acceleration[i][c]);
        }
        for j in 0..N {
            let bij = dot::<D>(b[i].as_slice(), b[j].as_slice());
            for ca in 0..D {
                for cb in 0..D {
                    let delta = if ca == cb { bij } else { 0.0 };
                    k[(at(i, ca), at(j, cb))] += mu * a * (delta + b[i][cb] * b[j][ca]);
                }
                // -int p div v and its transpose -int q div u.
                k[(at(i, ca), at(j, D))] += -a / n * b[i][ca];
                k[(at(j, D), at(i, ca))] += -a / n * b[i][ca];
                // PSPG inertia: -tau int grad q_i . rho c_mass N_j u_j (lumped: N_j -> 1/N).
                // The symmetric (LDLT) system takes it to the right-hand side with the current
                // iterate: the converged solution is the same, the matrix stays symmetric.
                let coupling = -tau * rho * c_mass * a / n * b[i][ca];
                match iterate {
                    Some(u) if symmetric => f[at(i, D)] -= coupling * u[j][ca],
                    _ => k[(at(i, D), at(j, ca))] += coupling,
                }
            }
            k[(at(i, D), at(j, D))] += -tau * a * bij;
        }
        f[at(i, D)] += -tau * a * dot::<D>(b[i].as_slice(), &known);
    }
    if let Some(t) = tangent {
        for r in 0..M {
            f[r] += t.ex[r];
            for c in 0..M {
                k[(r, c)] += t.e[(r, c)];
            }
        }
        // The PSPG rows depend on mu through tau: R_i = -tau a grad q_i . r, with r = grad p +
        // rho c_mass u_mean - known the element's momentum residual (the viscous term of P1
        // vanishes). Their Newton derivative -a (grad q_i . r) dtau/dmu dmu/dx is not
        // symmetric, so the symmetric system leaves it out. Without it Newton converges only
        // linearly (by a factor 0.6-0.75 an iteration on recorded A2.1 sliding steps) where
        // yielded and rigid elements meet, mu spanning five decades.
        if !symmetric {
            let mut r = [0.0; D];
            for (j, bj) in b.iter().enumerate() {
                for c in 0..D {
                    r[c] += bj[c] * t.xk[at(j, D)] + rho * c_mass * t.xk[at(j, c)] / n;
                }
            }
            let r: [f64; D] = std::array::from_fn(|c| r[c] - known[c]);
            let dtau_dmu = -tau * tau * 4.0 / h2;
            let dmu_x: f64 = (0..M).map(|c| t.dmu[c] * t.xk[c]).sum();
            for (i, bi) in b.iter().enumerate() {
                let s_i = -a * dot::<D>(bi.as_slice(), &r) * dtau_dmu;
                for c in 0..M {
                    k[(at(i, D), c)] += s_i * t.dmu[c];
                }
                f[at(i, D)] += s_i * dmu_x;
            }
        }
    }
    (k, f)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tetrahedron of no particular symmetry, positively oriented.
    const TET: [[f64; 3]; 4] = [
        [0.01, 0.02, -0.01],
        [0.05, 0.01, 0.0],
        [0.02, 0.06, 0.01],
        [0.025, 0.03, 0.045],
    ];

    fn tet() -> Tetrahedron {
        Tetrahedron::new(TET).expect("positive tetrahedron")
    }

    /// A velocity gradient with a trace (so that the continuity rows see it) and a rotation.
    const G: [[f64; 3]; 3] = [[0.3, -0.7, 0.2], [0.5, -0.1, 0.4], [-0.6, 0.9, 0.25]];

    fn linear_field(points: &[[f64; 3]; 4], g: [[f64; 3]; 3], c: [f64; 3]) -> [[f64; 3]; 4] {
        points.map(|x| std::array::from_fn(|a| c[a] + (0..3).map(|b| g[a][b] * x[b]).sum::<f64>()))
    }

    /// The P1 gradients reproduce linear fields: sum_i grad N_i = 0 and sum_i x_i (x) grad N_i
    /// = I, to round-off (1e-12 of 1 for gradients of order 1/h, h of order 1 cm); the
    /// measure is the determinant over 6; an inverted or flat tetrahedron is refused.
    #[test]
    fn the_tetrahedron_reproduces_linear_fields() {
        let t = tet();
        let [a, b, c, d] = TET;
        let e = |p: [f64; 3]| [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
        let (e1, e2, e3) = (e(b), e(c), e(d));
        let det = e1[0] * (e2[1] * e3[2] - e2[2] * e3[1]) - e1[1] * (e2[0] * e3[2] - e2[2] * e3[0])
            + e1[2] * (e2[0] * e3[1] - e2[1] * e3[0]);
        assert!((t.measure - det / 6.0).abs() < 1e-15 * t.measure);
        let sum: SVector<f64, 3> = t.grad.iter().sum();
        assert!(sum.norm() < 1e-12, "{sum}");
        for r in 0..3 {
            for s in 0..3 {
                let m: f64 = (0..4).map(|i| TET[i][r] * t.grad[i][s]).sum();
                let want = if r == s { 1.0 } else { 0.0 };
                assert!((m - want).abs() < 1e-12, "({r}, {s}): {m}");
            }
        }
        assert!(Tetrahedron::new([a, c, b, d]).is_none(), "inverted");
        let flat = [
            a,
            b,
            c,
            [
                0.5 * (a[0] + b[0]),
                0.5 * (a[1] + b[1]),
                0.5 * (a[2] + b[2]),
            ],
        ];
        assert!(Tetrahedron::new(flat).is_none(), "flat");
    }

    /// The velocity gradient of a linear field is its matrix, in 3D and 2D.
    #[test]
    fn the_velocity_gradient_of_a_linear_field_is_exact() {
        let t = tet();
        let g = t.velocity_gradient(&linear_field(&TET, G, [1.0, -2.0, 0.5]));
        for a in 0..3 {
            for b in 0..3 {
                assert!((g[(a, b)] - G[a][b]).abs() < 1e-12, "({a}, {b})");
            }
        }
        let tri = [[0.0, 0.0], [0.03, 0.004], [0.011, 0.027]];
        let el = Triangle::new(tri).unwrap();
        let g2 = [[0.3, -0.7], [0.5, -0.1]];
        let u = tri.map(|x| std::array::from_fn(|a| 0.1 + g2[a][0] * x[0] + g2[a][1] * x[1]));
        let g = el.velocity_gradient(&u);
        for a in 0..2 {
            for b in 0..2 {
                assert!((g[(a, b)] - g2[a][b]).abs() < 1e-12, "2D ({a}, {b})");
            }
        }
    }

    /// The element size of the PSPG time scale is the side of the regular simplex: an
    /// equilateral triangle and a regular tetrahedron of side 2 cm give (2 cm)^2.
    #[test]
    fn the_element_size_is_the_side_of_the_regular_simplex() {
        let l: f64 = 0.02;
        let tri = Triangle::new([[0.0, 0.0], [l, 0.0], [0.5 * l, 0.5 * 3f64.sqrt() * l]]).unwrap();
        assert!((tri.size_squared() - l * l).abs() < 1e-14 * l * l);
        let s = l / 2f64.sqrt();
        // Alternate corners of a cube of side s: a regular tetrahedron of side s sqrt(2).
        let reg = Tetrahedron::new([[0.0, 0.0, 0.0], [s, s, 0.0], [s, 0.0, s], [0.0, s, s]])
            .or_else(|| Tetrahedron::new([[0.0, 0.0, 0.0], [s, 0.0, s], [s, s, 0.0], [0.0, s, s]]))
            .unwrap();
        assert!(
            (reg.size_squared() - l * l).abs() < 1e-12 * l * l,
            "{}",
            reg.size_squared()
        );
    }

    const RHO: f64 = 1490.0;
    const MU: f64 = 37.0;

    fn step(c_mass: f64) -> StepConstants {
        StepConstants {
            density: RHO,
            c_mass,
            c_acc: -0.4,
            dt: 0.01,
        }
    }

    fn at_rest() -> SimplexLoads<3, 4> {
        SimplexLoads {
            nodal_force: [[0.0; 3]; 4],
            element_force: [0.0; 3],
            velocity: [[0.0; 3]; 4],
            acceleration: [[0.0; 3]; 4],
        }
    }

    /// The unknowns of nodal velocities u and pressures p, node-major.
    fn unknowns(u: &[[f64; 3]; 4], p: [f64; 4]) -> SVector<f64, 16> {
        SVector::from_fn(|r, _| {
            if r % 4 == 3 {
                p[r / 4]
            } else {
                u[r / 4][r % 4]
            }
        })
    }

    /// The tetrahedron's system without inertia: a rigid motion (translation and rotation)
    /// costs nothing (every row of K x vanishes), the viscous work of a linear field is 2 mu
    /// V eps : eps, and the continuity rows add up to -V div u (the sign the triangle's
    /// rows have). A missing factor 2 in the viscous term, or a transposed gradient, fails
    /// the work by tens of percent; the tolerances are round-off's.
    #[test]
    fn the_tetrahedron_system_is_the_viscous_work_and_the_divergence() {
        let t = tet();
        let (k, f) = simplex_system::<3, 4, 16>(&t, &at_rest(), &step(0.0), MU, None, false, None);
        assert_eq!(f.norm(), 0.0);
        let w = [[0.0, -0.8, 0.3], [0.8, 0.0, -0.5], [-0.3, 0.5, 0.0]];
        let rigid = unknowns(&linear_field(&TET, w, [0.2, -0.1, 0.05]), [0.0; 4]);
        let kx = k * rigid;
        assert!(kx.norm() < 1e-12 * (k.norm() * rigid.norm()), "{kx}");
        let u = linear_field(&TET, G, [0.0; 3]);
        let x = unknowns(&u, [0.0; 4]);
        let kx = k * x;
        let work: f64 = (0..16).filter(|r| r % 4 != 3).map(|r| x[r] * kx[r]).sum();
        let eps_eps: f64 = (0..3)
            .flat_map(|a| (0..3).map(move |b| (a, b)))
            .map(|(a, b)| (0.5 * (G[a][b] + G[b][a])).powi(2))
            .sum();
        let want = 2.0 * MU * t.measure * eps_eps;
        assert!((work - want).abs() < 1e-12 * want, "{work} vs {want}");
        let divergence = G[0][0] + G[1][1] + G[2][2];
        let continuity: f64 = (0..4).map(|i| kx[4 * i + 3]).sum();
        let want = -t.measure * divergence;
        assert!(
            (continuity - want).abs() < 1e-12 * want.abs(),
            "{continuity} vs {want}"
        );
    }

    /// Inertia and loads: the lumped mass of the tetrahedron adds up to rho V (a translation
    /// at U with mu = 0 gives momentum rows summing to rho V c_mass U), and uniform nodal and
    /// element forces give a total load of V (f_n + f_e) on the momentum rows.
    #[test]
    fn the_tetrahedron_system_has_the_mass_and_the_load_of_its_volume() {
        let t = tet();
        let c_mass = 150.0;
        let (k, _) =
            simplex_system::<3, 4, 16>(&t, &at_rest(), &step(c_mass), 0.0, None, false, None);
        let u_rigid = [0.3, -0.2, 0.1];
        let x = unknowns(&[u_rigid; 4], [0.0; 4]);
        let kx = k * x;
        for c in 0..3 {
            let sum: f64 = (0..4).map(|i| kx[4 * i + c]).sum();
            let want = RHO * t.measure * c_mass * u_rigid[c];
            assert!((sum - want).abs() < 1e-12 * want.abs(), "component {c}");
        }
        let loads = SimplexLoads {
            nodal_force: [[0.0, 0.0, -1.46e4]; 4],
            element_force: [2.0e3, 0.0, 4.0e3],
            ..at_rest()
        };
        let (_, f) = simplex_system::<3, 4, 16>(&t, &loads, &step(c_mass), MU, None, false, None);
        let want = [2.0e3, 0.0, 4.0e3 - 1.46e4].map(|v| v * t.measure);
        for c in 0..3 {
            let sum: f64 = (0..4).map(|i| f[4 * i + c]).sum();
            assert!(
                (sum - want[c]).abs() < 1e-12 * 1.46e4 * t.measure,
                "component {c}"
            );
        }
    }

    /// The symmetric (LDLT) form is symmetric in 3D, and the PSPG inertia coupling it moves
    /// to the right-hand side gives the same residual at the iterate as the full form.
    #[test]
    fn the_symmetric_form_is_symmetric_with_the_same_residual_at_the_iterate() {
        let t = tet();
        let loads = SimplexLoads {
            nodal_force: [[0.0, 0.0, -1.46e4]; 4],
            velocity: linear_field(&TET, G, [1e-3, 0.0, -2e-3]).map(|v| v.map(|c| 1e-3 * c)),
            ..at_rest()
        };
        let u = linear_field(&TET, G, [0.0; 3]).map(|v| v.map(|c| 1e-2 * c));
        let x = unknowns(&u, [600.0, 450.0, 700.0, 520.0]);
        let (ks, fs) =
            simplex_system::<3, 4, 16>(&t, &loads, &step(150.0), MU, None, true, Some(&u));
        let (kf, ff) = simplex_system::<3, 4, 16>(&t, &loads, &step(150.0), MU, None, false, None);
        let asym = (ks - ks.transpose()).norm() / ks.norm();
        assert!(asym < 1e-14, "asymmetry {asym:.3e}");
        let (rs, rf) = (
            element_residual(&ks, &fs, &x),
            element_residual(&kf, &ff, &x),
        );
        assert!((rs - rf).norm() < 1e-10 * rf.norm(), "{rs} vs {rf}");
        // The full form is not symmetric: the test would see the coupling left in.
        assert!((kf - kf.transpose()).norm() > 1e-6 * kf.norm());
    }
}
