//! What the solid tests share: Case A's section, a started component, a body's largest speed.
// Each test crate that includes this module uses part of it.
#![allow(dead_code)]

use schemas::wire::Call;
use schemas::Component;
use serde_json::json;
use solid_node::SolidModel;

/// Case A's dam section as the solid's parameters, with the body model `model`.
pub fn case_a(model: &str, triangles: usize) -> serde_json::Value {
    json!({
        "model": model,
        "material": { "density": 1490.0, "porosity": 0.41, "friction_angle_deg": 41.0, "mu_s": 50.0, "m": 1.0e4 },
        "polygon": [[0.0, 0.0], [3.4, 0.0], [1.9, 1.0], [1.5, 1.0]],
        "target_triangles": triangles,
        "bounding_box": { "x_min": -1.0, "x_max": 5.5, "z_min": -0.1, "z_max": 1.6 },
        "x_toe": 3.4,
        "obstacles": []
    })
}

/// A solid component instantiated with `params` and initialised over 0-100 s.
pub fn started(params: serde_json::Value) -> Component<SolidModel> {
    let mut c = Component::new(SolidModel::new());
    c.call(Call::Instantiate { params }).unwrap();
    c.call(Call::EnterInitialization {
        start_time: 0.0,
        stop_time: 100.0,
    })
    .unwrap();
    c.call(Call::ExitInitialization).unwrap();
    c
}

/// The largest nodal speed of a solid's body [m/s].
pub fn largest_speed(model: &SolidModel) -> f64 {
    model
        .body()
        .unwrap()
        .velocity
        .iter()
        .map(|v| v[0].hypot(v[1]))
        .fold(0.0, f64::max)
}
