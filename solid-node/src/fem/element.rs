//! The triangles of the 2D body: each one's geometry, strain rate, apparent viscosity and
//! 9x9 system (lumped Bossak inertia, viscous term, PSPG), from the dimension-generic
//! simplex ([`crate::fem::Simplex`]) and the step's [`Problem`].

use super::simplex::{simplex_system, SimplexLoads, StepConstants, Tangent, Triangle};
use super::{Previous, Problem};
use crate::rheology::shear_rate;
use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

/// The triangle of the 2D body (see [`crate::fem::Simplex`]).
pub type Element = Triangle;

/// The triangle `tri` of `nodes`; None when it is degenerate or inverted.
pub fn element(nodes: &[[f64; 2]], tri: [usize; 3]) -> Option<Element> {
    Triangle::new(tri.map(|i| nodes[i]))
}

/// Strain rate (eps_xx, eps_zz, eps_xz) of a P1 velocity field on one element [1/s].
pub fn strain_rate(el: &Element, tri: [usize; 3], velocity: &[[f64; 2]]) -> [f64; 3] {
    let g = el.velocity_gradient(&tri.map(|i| velocity[i]));
    [g[(0, 0)], g[(1, 1)], 0.5 * (g[(0, 1)] + g[(1, 0)])]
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

/// The element system of triangle `tri` of `problem` (see [`crate::fem::simplex_system`]).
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
    tangent: Option<Tangent<9>>,
    symmetric: bool,
    iterate: Option<&[[f64; 2]]>,
) -> (SMatrix<f64, 9, 9>, SVector<f64, 9>) {
    let loads = SimplexLoads {
        nodal_force: tri.map(|i| problem.nodal_force[i]),
        element_force,
        velocity: tri.map(|i| prev.velocity[i]),
        acceleration: tri.map(|i| prev.acceleration[i]),
    };
    let step = StepConstants {
        density: problem.density,
        c_mass,
        c_acc,
        dt,
    };
    let iterate = iterate.map(|u| tri.map(|i| u[i]));
    simplex_system(el, &loads, &step, mu, tangent, symmetric, iterate.as_ref())
}
