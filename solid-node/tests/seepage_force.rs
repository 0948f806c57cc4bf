//! Uniform steady seepage through a rockfill block: the total force the water puts on the
//! skeleton is buoyancy plus the seepage force of soil mechanics, j = -grad(p_e) per unit
//! volume, i.e. the pressure drop times the section (docs/MODEL.md section 2, "Drag
//! exchange", decided). Checked through the component's public API (`SolidModel` behind
//! `schemas::Model`: instantiate, set the water's fields, step, get `water_force_x/z`), for
//! the rigid and the PFEM rockfill.
//!
//! The water fields are those of steady uniform seepage as the fluid gives them: the
//! pressure p = rho_f g (h_w - z) + p_e with p_e linear, and the fluid's steady momentum
//! balance n grad p - rho_f n g + n D = 0, so D = -grad p + rho_f g = -grad(p_e) = j,
//! uniform. The solid receives -(1 - n) grad p per unit volume plus n D
//! (`momentum_consistent`, the default): in total (1 - n) rho_f g upward and j. With the
//! source's printed exchange (the solid receives D) it is buoyancy plus (2 - n) j.

use schemas::{Field, Location, Model, ModelError, Value};
use serde_json::json;
use solid_node::SolidModel;

const RHO_F: f64 = 1000.0;
const G: f64 = 9.81;
const POROSITY: f64 = 0.41;
/// Dry bulk density of the rockfill [kg/m3].
const RHO_S: f64 = 1490.0;
/// The block [m]: 1 m long, 0.5 m high, on the flume bottom between two slip walls (so that
/// the PFEM block stays at rest: a free vertical face of a cohesionless body would collapse).
const L: f64 = 1.0;
const H: f64 = 0.5;
/// Water level above the bottom [m]: the block is submerged.
const WATER_LEVEL: f64 = 0.8;

/// The relative tolerance of the force checks. The pressure is linear and the drag uniform,
/// so P1 elements carry them exactly and the sum is exact to round-off (1e-14 measured);
/// 1e-6 is the bound, far above round-off and far below the 59 % by which the
/// source's exchange overshoots the seepage force.
const FORCE_TOLERANCE: f64 = 1e-6;

fn block(model: &str, extra: serde_json::Value) -> serde_json::Value {
    let mut p = json!({
        "model": model,
        "material": { "density": RHO_S, "porosity": POROSITY, "friction_angle_deg": 41.0 },
        "fluid_density": RHO_F,
        "gravity": G,
        "polygon": [[0.0, 0.0], [L, 0.0], [L, H], [0.0, H]],
        "target_triangles": 400,
        "obstacles": [
            { "x_min": -0.2, "x_max": 0.0, "z_min": 0.0, "z_max": 1.0 },
            { "x_min": L, "x_max": L + 0.2, "z_min": 0.0, "z_max": 1.0 }
        ],
        "bounding_box": { "x_min": -0.2, "x_max": L + 0.2, "z_min": -0.1, "z_max": 1.0 },
        "x_toe": L
    });
    if let (Some(p), Some(extra)) = (p.as_object_mut(), extra.as_object()) {
        for (k, v) in extra {
            p.insert(k.clone(), v.clone());
        }
    }
    p
}

/// Steady uniform seepage with the seepage force j [N/m3] (the fluid's drag D = j): the
/// water pressure at a point and the drag.
struct Seepage {
    j: [f64; 2],
}

impl Seepage {
    /// p = rho_f g (h_w - z) + p_e, p_e = -j . x (plus a constant, so that p_e = 0 where the
    /// water leaves the block at x = L, z = H).
    fn pressure(&self, x: [f64; 2]) -> f64 {
        RHO_F * G * (WATER_LEVEL - x[1]) - self.j[0] * (x[0] - L) - self.j[1] * (x[1] - H)
    }
}

fn nodes_and_version(m: &mut SolidModel) -> (Vec<[f64; 2]>, u64) {
    let f = m
        .get("nodes")
        .expect("nodes")
        .into_field()
        .expect("a field");
    let nodes = f.data.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    (nodes, f.mesh_version)
}

/// Map the water's fields to the current nodes, as the mapper does every coupling step.
fn set_water(m: &mut SolidModel, s: &Seepage) {
    let (nodes, version) = nodes_and_version(m);
    let p: Vec<f64> = nodes.iter().map(|&x| s.pressure(x)).collect();
    let d: Vec<f64> = nodes.iter().flat_map(|_| s.j).collect();
    m.set(
        "node_pressure",
        Value::Field(Field::scalar(Location::SolidNodes, version, p)),
    )
    .expect("node_pressure");
    m.set(
        "node_darcy_force",
        Value::Field(Field::vector(Location::SolidNodes, version, 2, d)),
    )
    .expect("node_darcy_force");
}

fn scalar(m: &mut SolidModel, name: &str) -> f64 {
    m.get(name)
        .unwrap_or_else(|e| panic!("{name}: {e}"))
        .as_f64()
        .unwrap_or_else(|| panic!("{name} is not a scalar"))
}

/// Instantiate, load with the seepage, initialise, take `steps` steps of 0.1 s (remapping
/// the water to the nodes before each), and return the water force [N/m] and the body's
/// area [m2/m].
fn water_force_after(params: serde_json::Value, s: &Seepage, steps: usize) -> ([f64; 2], f64) {
    let mut m = SolidModel::new();
    m.instantiate(&params).expect("instantiate");
    m.enter_initialization(0.0, 10.0).expect("enter");
    set_water(&mut m, s);
    m.exit_initialization().expect("exit");
    let dt = 0.1;
    for k in 0..steps {
        set_water(&mut m, s);
        m.do_step(k as f64 * dt, dt).expect("step");
    }
    set_water(&mut m, s);
    (
        [
            scalar(&mut m, "water_force_x"),
            scalar(&mut m, "water_force_z"),
        ],
        scalar(&mut m, "body_area"),
    )
}

/// Horizontal seepage at hydraulic gradient i = 0.5: j = rho_f g i e_x.
fn horizontal() -> Seepage {
    Seepage {
        j: [RHO_F * G * 0.5, 0.0],
    }
}

/// Buoyancy plus the pressure drop times the section: (dp_e H, (1 - n) rho_f g L H), with
/// dp_e = j L the drop of the excess pressure from x = 0 to x = L.
fn buoyancy_plus_seepage(s: &Seepage) -> [f64; 2] {
    let drop = s.pressure([0.0, 0.0]) - s.pressure([L, 0.0]);
    [drop * H, (1.0 - POROSITY) * RHO_F * G * L * H]
}

fn relative_error(f: [f64; 2], expected: [f64; 2]) -> f64 {
    (f[0] - expected[0]).hypot(f[1] - expected[1]) / expected[0].hypot(expected[1])
}

/// The check of this file: the water force of uniform seepage is buoyancy plus the pressure
/// drop times the section, for the rigid rockfill (one step) and the PFEM one (5 steps, the
/// fields remapped to the moved nodes before each, as in a coupled run).
fn assert_buoyancy_plus_seepage(extra: serde_json::Value) {
    let s = horizontal();
    let expected = buoyancy_plus_seepage(&s);
    for (model, steps) in [("rigid", 1), ("pfem", 5)] {
        let (f, area) = water_force_after(block(model, extra.clone()), &s, steps);
        let err = relative_error(f, expected);
        eprintln!(
            "{model} {extra}: water force ({:.6}, {:.6}) N/m, buoyancy + seepage ({:.6}, {:.6}) N/m, \
             relative error {err:.3e}, x force / (pressure drop x section) = {:.6}, area {area:.12} m2",
            f[0], f[1], expected[0], expected[1], f[0] / expected[0]
        );
        assert!(
            err < FORCE_TOLERANCE,
            "{model}: water force ({}, {}) N/m is not buoyancy plus the seepage force ({}, {}) N/m: \
             relative error {err:.3e}, x force {:.4} times the pressure drop times the section",
            f[0],
            f[1],
            expected[0],
            expected[1],
            f[0] / expected[0]
        );
    }
}

#[test]
fn uniform_seepage_loads_the_skeleton_with_buoyancy_plus_the_seepage_force() {
    assert_buoyancy_plus_seepage(json!({}));
    // The same through the named default formulation and the explicit key.
    assert_buoyancy_plus_seepage(json!({ "formulation": "default" }));
    assert_buoyancy_plus_seepage(json!({ "drag_exchange": "momentum_consistent" }));
}

/// The same check with the source's printed exchange fails: the skeleton gets D where the
/// fluid loses n D, and the x force is (2 - n) = 1.59 times the pressure drop times the
/// section (relative error 0.38 of the whole force here).
#[test]
#[should_panic(expected = "is not buoyancy plus the seepage force")]
fn the_same_check_fails_with_the_as_printed_formulation() {
    assert_buoyancy_plus_seepage(json!({ "formulation": "as_printed" }));
}

/// What the source's exchange gives instead: buoyancy plus (2 - n) j, the figure that fails
/// the check above (1.59 j for n = 0.41). Pinned so that the option stays what it says.
#[test]
fn the_source_exchange_gives_two_minus_n_times_the_seepage_force() {
    let s = horizontal();
    let expected = buoyancy_plus_seepage(&s);
    for extra in [
        json!({ "formulation": "as_printed" }),
        json!({ "drag_exchange": "source" }),
        json!({ "formulation": "as_printed", "drag_exchange": "source" }),
    ] {
        for (model, steps) in [("rigid", 1), ("pfem", 5)] {
            let (f, _) = water_force_after(block(model, extra.clone()), &s, steps);
            let ratio = f[0] / expected[0];
            eprintln!("{model} {extra}: x force / (pressure drop x section) = {ratio:.9}");
            assert!(
                (ratio - (2.0 - POROSITY)).abs() < FORCE_TOLERANCE,
                "{model} {extra}: ratio {ratio}"
            );
            assert!((f[1] / expected[1] - 1.0).abs() < FORCE_TOLERANCE);
        }
    }
}

/// Upward seepage at gradient i through the block: the effective pressure is reduced by
/// the seepage force, p' = (gamma' - i gamma_w)(H - z) with gamma' = (rho_s - (1 - n)
/// rho_f) g, so the skeleton goes weightless (heave) at the critical gradient
/// i_c = gamma' / gamma_w = 0.90 of soil mechanics; with the source's exchange it would be
/// (gamma' - (2 - n) i gamma_w)(H - z), heave at i = 0.57. The rigid model's rest state is
/// exact for a uniform load (1e-9 of the base pressure); the PFEM state after 5 steps is
/// held to 3 % of it (as `resting_layer`: the PSPG term and the creep perturb it), which
/// separates the two exchanges (they differ by 50 % of the base pressure at i = 0.5).
#[test]
fn upward_seepage_reduces_the_effective_pressure_by_the_seepage_force() {
    let i = 0.5;
    let s = Seepage {
        j: [0.0, RHO_F * G * i],
    };
    let gamma_sub = (RHO_S - (1.0 - POROSITY) * RHO_F) * G;
    let unit = gamma_sub - i * RHO_F * G;
    let source_unit = gamma_sub - (2.0 - POROSITY) * i * RHO_F * G;
    for (model, steps, tolerance) in [("rigid", 1, 1e-9), ("pfem", 5, 0.03)] {
        let mut m = SolidModel::new();
        m.instantiate(&block(model, json!({})))
            .expect("instantiate");
        m.enter_initialization(0.0, 10.0).expect("enter");
        set_water(&mut m, &s);
        m.exit_initialization().expect("exit");
        for k in 0..steps {
            set_water(&mut m, &s);
            m.do_step(k as f64 * 0.1, 0.1).expect("step");
        }
        let (nodes, _) = nodes_and_version(&mut m);
        let p = m
            .get("effective_pressure")
            .expect("p'")
            .into_field()
            .expect("field")
            .data;
        let worst = |u: f64| {
            nodes
                .iter()
                .zip(&p)
                .map(|(x, p)| (p - u * (H - x[1])).abs() / (unit * H))
                .fold(0.0, f64::max)
        };
        let (err, err_source) = (worst(unit), worst(source_unit));
        eprintln!(
            "{model}: p' against (gamma' - i gamma_w)(H - z): {err:.3e} of the base value; \
             against the source's (gamma' - (2 - n) i gamma_w)(H - z): {err_source:.3}"
        );
        assert!(err < tolerance, "{model}: relative error {err}");
        assert!(err_source > 10.0 * tolerance.max(0.03));
    }
}

/// The preset and the exchange are checked by name: an unknown value names its key, and an
/// explicit `drag_exchange` that contradicts `formulation = "as_printed"` is an error naming
/// both (it would otherwise silently win or lose).
#[test]
fn formulation_and_drag_exchange_are_checked_by_name() {
    let rejected = |extra: serde_json::Value| -> String {
        match SolidModel::new().instantiate(&block("rigid", extra.clone())) {
            Err(ModelError::BadParameter(msg)) => msg,
            other => panic!("{extra}: expected BadParameter, got {other:?}"),
        }
    };
    let msg = rejected(json!({ "formulation": "printed" }));
    assert!(msg.contains("`formulation`"), "{msg}");
    let msg = rejected(json!({ "drag_exchange": "sauce" }));
    assert!(msg.contains("`drag_exchange`"), "{msg}");
    let msg =
        rejected(json!({ "formulation": "as_printed", "drag_exchange": "momentum_consistent" }));
    assert!(
        msg.contains("`drag_exchange`") && msg.contains("`formulation`"),
        "{msg}"
    );
    // Under the default formulation either exchange may be chosen on its own.
    for exchange in ["source", "momentum_consistent"] {
        SolidModel::new()
            .instantiate(&block(
                "rigid",
                json!({ "formulation": "default", "drag_exchange": exchange }),
            ))
            .unwrap_or_else(|e| panic!("{exchange}: {e}"));
    }
}
