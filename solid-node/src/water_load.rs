//! The total force the water puts on the skeleton, as the solid applies it: buoyancy and
//! pore-pressure gradient -(1 - n) grad p per element, and the drag the exchange gives the
//! skeleton (D or n D, docs/MODEL.md section 2) at the nodes.
//!
//! It is summed from the same load vectors the step assembles ([`Body::forces`]), with the
//! step's quadrature (each triangle's load is its area times its element load plus the mean
//! of its nodal loads), so it measures what the solver applies, not a separate formula. In
//! uniform steady seepage it is (1 - n) rho_f g A upward plus the seepage force j A,
//! j = -grad(p_e), with the momentum-consistent exchange, and buoyancy plus (2 - n) j A
//! with the source's.

use crate::body::Body;
use crate::fem;

/// Total force of the water on the skeleton per metre of width [N/m], (x, z).
pub fn total_water_force(body: &Body) -> [f64; 2] {
    let (nodal, element) = body.forces();
    // The nodal loads carry the skeleton's weight; the water's share is what is left.
    let weight = body.config.density * body.config.gravity;
    let mut total = [0.0; 2];
    for (e, t) in body.triangles.iter().enumerate() {
        // An inverted or flat element carries no load in the step either.
        let Some(el) = fem::element(&body.nodes, *t) else {
            continue;
        };
        let area = el.measure;
        let mut load = element[e];
        for &k in t {
            load[0] += nodal[k][0] / 3.0;
            load[1] += (nodal[k][1] + weight) / 3.0;
        }
        total[0] += area * load[0];
        total[1] += area * load[1];
    }
    total
}
