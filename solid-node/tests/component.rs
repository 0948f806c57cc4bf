//! The solid component on the contract: parameters, variables, mesh versions, the rigid
//! model, checkpoints, and a resting dam that never remeshes.

use schemas::wire::{Call, ReplyData};
use schemas::{Component, Field, Location, ModelError, Value};
use serde_json::json;
use solid_node::SolidModel;
use std::collections::BTreeMap;

mod common;
use common::{case_a, started};

fn get(c: &mut Component<SolidModel>, name: &str) -> Value {
    match c
        .call(Call::Get {
            names: vec![name.into()],
        })
        .unwrap()
    {
        ReplyData::Values { mut values } => values.remove(name).unwrap(),
        other => panic!("unexpected reply {other:?}"),
    }
}

fn scalar(c: &mut Component<SolidModel>, name: &str) -> f64 {
    get(c, name).as_f64().unwrap()
}

fn field(c: &mut Component<SolidModel>, name: &str) -> Field {
    get(c, name).into_field().unwrap()
}

fn step(c: &mut Component<SolidModel>, t: f64, dt: f64) {
    c.call(Call::DoStep { t, dt }).unwrap();
}

#[test]
fn case_a_mesh_and_variables() {
    let mut c = started(case_a("pfem", 3400));
    let tris = get(&mut c, "triangles");
    let tris = tris.as_indices().unwrap();
    assert_eq!(tris.components, 3);
    assert_eq!(tris.location, Location::SolidTriangles);
    let nt = tris.data.len() / 3;
    assert!((3060..=3740).contains(&nt), "{nt} triangles");
    let nodes = field(&mut c, "nodes");
    assert_eq!(
        (nodes.components, nodes.location),
        (2, Location::SolidNodes)
    );
    let n = nodes.data.len() / 2;
    assert!(tris.data.iter().all(|&i| (i as usize) < n));
    // Counter-clockwise triangles.
    for t in tris.data.chunks_exact(3) {
        let p = |k: usize| {
            [
                nodes.data[2 * t[k] as usize],
                nodes.data[2 * t[k] as usize + 1],
            ]
        };
        assert!(solid_node::mesh::signed_area(p(0), p(1), p(2)) > 0.0);
    }
    assert!((scalar(&mut c, "body_area") - 1.9).abs() < 1e-9);
    assert_eq!(field(&mut c, "apparent_viscosity").data.len(), nt);
    assert_eq!(scalar(&mut c, "advance_of_failure"), 0.0);
    // The initial effective pressure is the rest state: positive inside, at most the
    // lithostatic value of the full height (rho_s g H = 14.6 kPa), zero on the surface.
    let p = field(&mut c, "effective_pressure");
    let pmax = p.data.iter().cloned().fold(f64::MIN, f64::max);
    assert!(
        pmax > 5.0e3 && pmax < 1490.0 * 9.81 * 1.0 * 1.03,
        "max p' {pmax}"
    );
}

#[test]
fn parameters_are_checked() {
    // Instantiating with `bad` must fail with a BadParameter that names `key`.
    let rejected_naming = |bad: serde_json::Value, key: &str| {
        let err = Component::new(SolidModel::new())
            .call(Call::Instantiate { params: bad })
            .unwrap_err();
        assert!(
            matches!(&err, ModelError::BadParameter(m) if m.contains(key)),
            "{key}: {err}"
        );
    };
    let mut bad = case_a("pfem", 200);
    bad["material"]["frction_angle_deg"] = json!(30.0);
    rejected_naming(bad, "frction_angle_deg");
    let mut bad = case_a("pfem", 200);
    bad["model"] = json!("elastic");
    assert!(matches!(
        Component::new(SolidModel::new()).call(Call::Instantiate { params: bad }),
        Err(ModelError::BadParameter(_))
    ));
    let mut bad = case_a("pfem", 200);
    bad["material"]["porosity"] = json!(1.2);
    rejected_naming(bad, "porosity");
    let mut bad = case_a("pfem", 200);
    bad["material"]["cohesion"] = json!(-10.0);
    rejected_naming(bad, "material.cohesion");
    let mut bad = case_a("pfem", 200);
    bad["polygon"] = json!([[0.0, 0.0], [1.0, 0.0]]);
    assert!(matches!(
        Component::new(SolidModel::new()).call(Call::Instantiate { params: bad }),
        Err(ModelError::BadParameter(_))
    ));
}

#[test]
fn inputs_must_match_node_count_and_mesh_version() {
    let mut c = started(case_a("pfem", 200));
    let n = field(&mut c, "nodes").data.len() / 2;
    let set = |c: &mut Component<SolidModel>, f: Field| {
        let mut values = BTreeMap::new();
        values.insert("node_pressure".to_string(), Value::Field(f));
        c.call(Call::Set { values })
    };
    assert!(set(&mut c, Field::scalar(Location::SolidNodes, 0, vec![0.0; n])).is_ok());
    let wrong_len = set(
        &mut c,
        Field::scalar(Location::SolidNodes, 0, vec![0.0; n + 1]),
    );
    assert!(matches!(wrong_len, Err(ModelError::BadValue(_))));
    let wrong_version = set(&mut c, Field::scalar(Location::SolidNodes, 7, vec![0.0; n]));
    assert!(
        matches!(&wrong_version, Err(ModelError::BadValue(m)) if m.contains("version")),
        "{wrong_version:?}"
    );
}

/// The rigid rockfill never moves, reports B = 0, and its effective pressure follows the
/// loads: hydrostatic water over the dam (level 1.2 m) reduces the largest p' by the
/// buoyancy (1 - n) rho_f g depth, to (1490 - 590) / 1490 of the dry value (tolerance 1 %:
/// both states are exact rest solutions on the same mesh, the ratio is exact up to the
/// clipping of the shallowest nodes, none of which holds the maximum).
#[test]
fn rigid_model_stays_put_and_feels_buoyancy() {
    let mut c = started(case_a("rigid", 400));
    let p_dry = field(&mut c, "effective_pressure")
        .data
        .iter()
        .cloned()
        .fold(f64::MIN, f64::max);
    let nodes = field(&mut c, "nodes");
    let water: Vec<f64> = nodes
        .data
        .chunks_exact(2)
        .map(|x| 1000.0 * 9.81 * (1.2 - x[1]))
        .collect();
    let mut values = BTreeMap::new();
    values.insert(
        "node_pressure".to_string(),
        Value::Field(Field::scalar(Location::SolidNodes, 0, water)),
    );
    c.call(Call::Set { values }).unwrap();
    for k in 0..3 {
        step(&mut c, k as f64 * 0.1, 0.1);
    }
    let d = field(&mut c, "displacement");
    assert!(d.data.iter().all(|&v| v == 0.0));
    assert_eq!(field(&mut c, "nodes"), nodes);
    assert_eq!(scalar(&mut c, "advance_of_failure"), 0.0);
    let p_wet = field(&mut c, "effective_pressure")
        .data
        .iter()
        .cloned()
        .fold(f64::MIN, f64::max);
    let expected = (1490.0 - 0.59 * 1000.0) / 1490.0;
    assert!(
        (p_wet / p_dry - expected).abs() < 0.01 * expected,
        "ratio {} vs {expected}",
        p_wet / p_dry
    );
}

/// Checkpoint and restore are byte-exact: the continuation from a restored state gives the
/// same bytes as the uninterrupted run.
#[test]
fn state_round_trip_is_byte_exact() {
    let mut c = started(case_a("pfem", 200));
    step(&mut c, 0.0, 0.05);
    let saved = match c.call(Call::GetState).unwrap() {
        ReplyData::State { state } => state,
        other => panic!("{other:?}"),
    };
    step(&mut c, 0.05, 0.05);
    step(&mut c, 0.1, 0.05);
    let a = match c.call(Call::GetState).unwrap() {
        ReplyData::State { state } => state,
        other => panic!("{other:?}"),
    };
    c.call(Call::SetState {
        state: saved.clone(),
    })
    .unwrap();
    let again = match c.call(Call::GetState).unwrap() {
        ReplyData::State { state } => state,
        other => panic!("{other:?}"),
    };
    assert_eq!(again, saved);
    step(&mut c, 0.05, 0.05);
    step(&mut c, 0.1, 0.05);
    let b = match c.call(Call::GetState).unwrap() {
        ReplyData::State { state } => state,
        other => panic!("{other:?}"),
    };
    assert_eq!(a, b);
    assert!(matches!(
        c.call(Call::SetState {
            state: saved[..saved.len() - 3].to_vec()
        }),
        Err(ModelError::BadState(_))
    ));
}

/// Case A at rest (dry, phi' = 41 degrees on 33.7 degree slopes) over 2 s: it creeps by a
/// fraction of a millimetre, never remeshes (the mesh version stays 0), B stays 0.
#[test]
fn resting_dam_never_remeshes() {
    let mut c = started(case_a("pfem", 600));
    for k in 0..40 {
        step(&mut c, k as f64 * 0.05, 0.05);
    }
    assert_eq!(scalar(&mut c, "remesh_count"), 0.0);
    assert_eq!(scalar(&mut c, "mesh_version"), 0.0);
    assert_eq!(scalar(&mut c, "advance_of_failure"), 0.0);
    let d = field(&mut c, "displacement")
        .data
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    eprintln!("resting Case A: largest displacement component {d:.3e} m after 2 s");
    assert!(d < 1e-3, "displacement {d}");
}

/// A step that cannot converge is an error naming the time and the nodes, and the component
/// moves to its failed state (here: one iteration allowed, no halving, a failing slope).
#[test]
fn non_convergence_is_a_step_error_naming_time_and_nodes() {
    let mut p = case_a("pfem", 300);
    p["material"]["friction_angle_deg"] = json!(20.0);
    p["numerics"] = json!({ "picard_max_iterations": 1, "max_step_halvings": 0 });
    let mut c = started(p);
    let err = c.call(Call::DoStep { t: 0.0, dt: 0.05 }).unwrap_err();
    match &err {
        ModelError::StepFailed(m) => {
            assert!(m.contains("t = 0 s") && m.contains("nodes"), "{m}");
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(c.state(), schemas::State::Failed);
}

/// Same case, same bytes: two runs of a failing slope (rayon in the assembly, remeshing)
/// give identical states.
#[test]
fn runs_are_deterministic() {
    let run = || {
        let mut p = case_a("pfem", 300);
        p["material"]["friction_angle_deg"] = json!(25.0);
        let mut c = started(p);
        for k in 0..6 {
            step(&mut c, k as f64 * 0.05, 0.05);
        }
        match c.call(Call::GetState).unwrap() {
            ReplyData::State { state } => state,
            other => panic!("{other:?}"),
        }
    };
    assert_eq!(run(), run());
}

/// Case B: the shoulder against the fixed core (an obstacle): nodes on the core face slide
/// along it (u_x = 0 exactly, u_z free), the body rests without remeshing, the rest-state
/// p' on the core face grows with depth.
#[test]
fn case_b_shoulder_slides_along_the_core_face_only() {
    let params = json!({
        "polygon": [[0.0, 0.0], [1.8, 0.0], [0.3, 1.0], [0.0, 1.0]],
        "target_triangles": 800,
        "obstacles": [{ "x_min": -0.1, "x_max": 0.0, "z_min": 0.0, "z_max": 1.0 }],
        "x_toe": 1.8
    });
    let mut c = started(params);
    for k in 0..10 {
        step(&mut c, k as f64 * 0.05, 0.05);
    }
    assert_eq!(scalar(&mut c, "remesh_count"), 0.0);
    let nodes = field(&mut c, "nodes");
    let u = field(&mut c, "velocity");
    let on_face: Vec<usize> = (0..nodes.data.len() / 2)
        .filter(|&i| nodes.data[2 * i].abs() < 1e-12 && nodes.data[2 * i + 1] > 1e-9)
        .collect();
    assert!(
        on_face.len() > 5,
        "{} nodes on the core face",
        on_face.len()
    );
    assert!(on_face.iter().all(|&i| u.data[2 * i] == 0.0));
    // The body creeps: some velocity somewhere, and along the face at least one node moves
    // vertically (slip, not a fixed wall).
    assert!(on_face.iter().any(|&i| u.data[2 * i + 1] != 0.0));
    let p = field(&mut c, "effective_pressure");
    let low = on_face
        .iter()
        .min_by(|&&a, &&b| nodes.data[2 * a + 1].total_cmp(&nodes.data[2 * b + 1]))
        .copied();
    let high = on_face
        .iter()
        .max_by(|&&a, &&b| nodes.data[2 * a + 1].total_cmp(&nodes.data[2 * b + 1]))
        .copied();
    let (low, high) = (low.unwrap(), high.unwrap());
    assert!(
        p.data[low] > p.data[high],
        "p' {} at the bottom of the face, {} at the top",
        p.data[low],
        p.data[high]
    );
}

/// `yield_slope = "sin_phi"` against `tan_phi` on Case A: at phi' = 31 degrees the slip
/// planes mobilise atan(sin 31) = 27.2 degrees with `sin_phi`, and the 33.7 degree faces fail
/// by the model's own measure (a node displaced by more than the 3 cm threshold, B > 0)
/// within 1 s, while with the default `tan_phi` (31 degrees on the slip planes; a finite dry
/// face flips at about 30-31, see tests/dry_slope.rs) nothing fails (B = 0, under 1 cm).
/// Long (about 20 s): behind `--ignored`.
#[test]
#[ignore = "long (about 20 s of Case A at two yield slopes)"]
fn sin_phi_fails_the_faces_that_tan_phi_holds_at_31_degrees() {
    let run = |slope: &str| {
        let mut p = case_a("pfem", 400);
        p["material"]["friction_angle_deg"] = json!(31.0);
        p["material"]["yield_slope"] = json!(slope);
        let mut c = started(p);
        for k in 0..20 {
            step(&mut c, k as f64 * 0.05, 0.05);
        }
        let d = field(&mut c, "displacement")
            .data
            .chunks_exact(2)
            .map(|v| v[0].hypot(v[1]))
            .fold(0.0, f64::max);
        (d, scalar(&mut c, "advance_of_failure"))
    };
    let ((d_sin, b_sin), (d_tan, b_tan)) = (run("sin_phi"), run("tan_phi"));
    eprintln!("phi 31 over 1 s: sin_phi {d_sin:.3e} m (B {b_sin:.3} m), tan_phi {d_tan:.3e} m (B {b_tan})");
    assert!(d_sin > 0.03 && b_sin > 0.0, "sin_phi moved only {d_sin}");
    assert!(d_tan < 0.01 && b_tan == 0.0, "tan_phi moved {d_tan}");
}
