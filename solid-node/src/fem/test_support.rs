//! What the unit tests of the step share: a sliding slope taking a Newton iteration.

use crate::body::{Body, BodyConfig, Rect};
use crate::fem::Problem;

/// A 1.5H:1V slope at phi' = 25 degrees (it slides) against a wall, at its rest-state
/// pressure, with a small velocity field, so that the strain rates sit in the yield
/// transition (m gamma_dot of order 1) rather than at the kink of gamma_dot at zero.
pub(crate) fn sliding_slope() -> (Body, Vec<[f64; 2]>) {
    let poly = [[0.0, 0.0], [1.5, 0.0], [0.0, 1.0]];
    let mesh = crate::mesh::mesh_polygon(&poly, 300).unwrap();
    let mut config = BodyConfig::reference();
    config.rheology.tan_friction = 25f64.to_radians().tan();
    config.obstacles = vec![Rect {
        x_min: -0.2,
        x_max: 0.0,
        z_min: 0.0,
        z_max: 1.5,
    }];
    let mut body = Body::new(mesh, config).unwrap();
    body.compute_rest_pressure().unwrap();
    let velocity = body
        .nodes
        .iter()
        .zip(&body.fixed)
        .map(|(p, f)| {
            let u = [1e-4 * p[1] * p[0], -5e-5 * p[1]];
            [if f[0] { 0.0 } else { u[0] }, if f[1] { 0.0 } else { u[1] }]
        })
        .collect();
    (body, velocity)
}

/// The step's problem of `body` with its loads (`Body::forces`).
pub(crate) fn problem_of<'a>(
    body: &'a Body,
    nodal: &'a [[f64; 2]],
    element: &'a [[f64; 2]],
) -> Problem<'a> {
    Problem {
        nodes: &body.nodes,
        triangles: &body.triangles,
        fixed: &body.fixed,
        pressure_fixed: &body.pressure_fixed,
        density: body.config.density,
        rheology: body.config.rheology,
        nodal_force: nodal,
        element_force: element,
    }
}

/// One Newton iteration from (`velocity`, `pressure`) with the yield stress of the iterate,
/// the PSPG time scale's derivative in the tangent or not, solved by a fresh LU: the new
/// iterate (3 unknowns a node) and the system's scaling.
pub(crate) fn newton_iterate(
    geo: &crate::fem::assembly::StepGeometry,
    pattern: &crate::fem::assembly::Pattern,
    velocity: &[[f64; 2]],
    pressure: &[f64],
    pspg_tangent: bool,
) -> (Vec<f64>, Vec<f64>) {
    let system = crate::fem::assembly::assemble(
        geo,
        pattern,
        velocity,
        pressure,
        &crate::fem::assembly::Linearisation {
            yield_pressure: pressure,
            newton: true,
            weight: 1.0,
            symmetric: false,
            pressure_coupled: true,
            pspg_tangent,
            dual: None,
        },
    );
    let scale = system.scale.clone();
    let x = crate::fem::linear::solve_iteration(
        geo,
        pattern,
        system,
        velocity,
        pressure,
        false,
        f64::INFINITY,
        &mut None,
        &mut crate::fem::Cost::default(),
    )
    .unwrap();
    (x, scale)
}
