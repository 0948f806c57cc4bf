//! A resting layer under gravity: the effective pressure is lithostatic, and buoyancy reduces
//! it by (1 - n) rho_f g depth when the layer is submerged (docs/MODEL.md section 2).

use solid_node::body::{Body, BodyConfig, Rect};
use solid_node::mesh::mesh_polygon;

const H: f64 = 0.5;

fn layer() -> Body {
    let poly = [[0.0, 0.0], [1.0, 0.0], [1.0, H], [0.0, H]];
    let mesh = mesh_polygon(&poly, 400).unwrap();
    let mut config = BodyConfig::reference();
    // Side walls: the layer is confined laterally (slip), as an infinite layer would be.
    config.obstacles = vec![
        Rect {
            x_min: -0.2,
            x_max: 0.0,
            z_min: 0.0,
            z_max: 1.0,
        },
        Rect {
            x_min: 1.0,
            x_max: 1.2,
            z_min: 0.0,
            z_max: 1.0,
        },
    ];
    Body::new(mesh, config).unwrap()
}

/// Largest error relative to the pressure at the base.
fn worst_relative_error(body: &Body, unit_weight: f64) -> f64 {
    let base = unit_weight * H;
    body.nodes
        .iter()
        .zip(&body.pressure)
        .map(|(x, p)| (p - unit_weight * (H - x[1])).abs() / base)
        .fold(0.0, f64::max)
}

/// The rest-state solve (rigid model and initial state): P1 holds the linear lithostatic
/// field exactly, so the error is round-off (1e-9 of the base pressure). The issue asks
/// for 3 %; we hold the rest state to round-off because nothing but a bug can spoil it.
#[test]
fn rest_pressure_is_lithostatic() {
    let mut body = layer();
    body.compute_rest_pressure().unwrap();
    let c = body.config.clone();
    let err = worst_relative_error(&body, c.density * c.gravity);
    assert!(err < 1e-9, "relative error {err}");
}

/// After PFEM steps from the rest state the monolithic (u, p') solve keeps the lithostatic
/// pressure within 3 % of the base pressure (the tolerance: the PSPG term and the
/// creep of the regularised law perturb it), and the confined layer does not move (below
/// 0.1 mm over 1 s).
#[test]
fn pfem_layer_stays_lithostatic_and_at_rest() {
    let mut body = layer();
    body.compute_rest_pressure().unwrap();
    for _ in 0..10 {
        body.advance(0.1).unwrap();
    }
    let c = body.config.clone();
    let err = worst_relative_error(&body, c.density * c.gravity);
    assert!(err < 0.03, "relative error {err}");
    let d = body.max_displacement();
    assert!(d < 1e-4, "displacement {d}");
    assert_eq!(body.remesh_count, 0, "a resting body must not remesh");
}

/// Submerged under hydrostatic water up to z = 0.8 m: p' = (rho_s - (1 - n) rho_f) g (H - z),
/// the lithostatic pressure reduced by the buoyancy (1 - n) rho_f g depth. The water pressure
/// is linear, so the rest state is again exact to round-off; the PFEM state within 3 %.
#[test]
fn submerged_layer_pressure_is_reduced_by_buoyancy() {
    let mut body = layer();
    let c = body.config.clone();
    let water_level = 0.8;
    body.water_pressure = body
        .nodes
        .iter()
        .map(|x| c.fluid_density * c.gravity * (water_level - x[1]))
        .collect();
    body.compute_rest_pressure().unwrap();
    let unit_weight = (c.density - (1.0 - c.porosity) * c.fluid_density) * c.gravity;
    let err = worst_relative_error(&body, unit_weight);
    assert!(err < 1e-9, "rest relative error {err}");
    // The dry answer is far off (the buoyancy is 40 % of the dry weight): the test can fail.
    assert!(worst_relative_error(&body, c.density * c.gravity) > 0.3);
    for _ in 0..5 {
        body.advance(0.1).unwrap();
    }
    let err = worst_relative_error(&body, unit_weight);
    assert!(err < 0.03, "pfem relative error {err}");
}

/// The drag exchange option: a uniform downward drag D on the resting layer adds to its
/// weight in full (`source`, the solid receives D) or times n (`momentum_consistent`).
/// The rest state is exact for a uniform load: 1e-9.
#[test]
fn drag_exchange_scales_the_drag_by_porosity() {
    use solid_node::body::DragExchange;
    let drag = 5000.0;
    for (exchange, factor) in [
        (DragExchange::Source, 1.0),
        (DragExchange::MomentumConsistent, 0.41),
    ] {
        let mut body = layer();
        body.config.drag_exchange = exchange;
        body.darcy_force = vec![[0.0, -drag]; body.nodes.len()];
        body.compute_rest_pressure().unwrap();
        let c = body.config.clone();
        let err = worst_relative_error(&body, c.density * c.gravity + factor * drag);
        assert!(err < 1e-9, "{exchange:?}: relative error {err}");
    }
}
